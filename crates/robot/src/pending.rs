//! A reply from a robot that may not have arrived yet.

use std::time::{Duration, Instant};

use tokio::sync::oneshot;

use crate::RobotError;

const YIELDS: usize = 20;

/// The sending half of a [`Pending`]: whoever executes the command answers through it.
pub type Reply<T> = oneshot::Sender<Result<T, RobotError>>;

/// A reply that has not arrived yet. Dropping it discards the answer, not the command:
/// commands are executed in the order they were sent.
#[must_use = "a command's result (and its error) arrives through this Pending"]
pub struct Pending<T>(oneshot::Receiver<Result<T, RobotError>>);

impl<T> Pending<T> {
    /// A reply to be sent later through the [`Reply`]. Dropping the `Reply` unanswered makes
    /// the `Pending` report [`RobotError::Stopped`].
    pub fn channel() -> (Reply<T>, Pending<T>) {
        let (tx, rx) = oneshot::channel();
        (tx, Pending(rx))
    }

    /// A reply that is already known: a synchronous backend's answer, or an argument
    /// rejected before it reached the robot.
    pub fn ready(value: Result<T, RobotError>) -> Pending<T> {
        let (tx, rx) = oneshot::channel();
        // The receiver is alive until this function returns, so the send cannot fail.
        let _ = tx.send(value);
        Pending(rx)
    }

    /// Blocks until the reply arrives. Do not call from inside a tokio runtime thread; use
    /// [`Pending::wait_async`] there.
    pub fn wait(mut self) -> Result<T, RobotError> {
        // Short replies come back within microseconds: offer the core to the executing
        // thread a few times before paying for a park/unpark.
        for _ in 0..YIELDS {
            match self.0.try_recv() {
                Ok(result) => return result,
                Err(oneshot::error::TryRecvError::Closed) => return Err(RobotError::Stopped),
                Err(oneshot::error::TryRecvError::Empty) => std::thread::yield_now(),
            }
        }
        self.0.blocking_recv().unwrap_or(Err(RobotError::Stopped))
    }

    pub async fn wait_async(self) -> Result<T, RobotError> {
        self.0.await.unwrap_or(Err(RobotError::Stopped))
    }

    /// Blocks at most `timeout`. The command keeps running where it was sent.
    pub fn wait_timeout(mut self, timeout: Duration) -> Result<T, RobotError> {
        let deadline = Instant::now() + timeout;
        // tokio's oneshot has no blocking receive with a deadline; back off from spinning
        // to short sleeps so quick replies stay quick and slow ones cost no CPU.
        let mut pause = Duration::from_micros(5);
        loop {
            match self.0.try_recv() {
                Ok(result) => return result,
                Err(oneshot::error::TryRecvError::Closed) => return Err(RobotError::Stopped),
                Err(oneshot::error::TryRecvError::Empty) => {}
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(RobotError::Timeout {
                    what: format!("a robot reply after {:.3} s", timeout.as_secs_f64()),
                });
            }
            std::thread::sleep(pause.min(deadline - now));
            pause = (pause * 2).min(Duration::from_millis(2));
        }
    }
}

impl<T> std::fmt::Debug for Pending<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Pending")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replies_arrive_through_every_wait() {
        assert_eq!(Pending::ready(Ok(3)).wait(), Ok(3));
        let (reply, pending) = Pending::channel();
        std::thread::spawn(move || reply.send(Ok("late")));
        assert_eq!(pending.wait_timeout(Duration::from_secs(10)), Ok("late"));
        let runtime = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let (reply, pending) = Pending::<u8>::channel();
        reply.send(Err(RobotError::invalid("x", "y"))).unwrap();
        assert_eq!(
            runtime.block_on(pending.wait_async()),
            Err(RobotError::invalid("x", "y"))
        );
    }

    #[test]
    fn an_unanswered_reply_is_stopped_or_timed_out() {
        let (reply, pending) = Pending::<()>::channel();
        drop(reply);
        assert_eq!(pending.wait(), Err(RobotError::Stopped));
        let (_reply, pending) = Pending::<()>::channel();
        assert!(matches!(
            pending.wait_timeout(Duration::from_millis(5)),
            Err(RobotError::Timeout { .. })
        ));
    }
}
