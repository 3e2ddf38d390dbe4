//! A reply from the simulation thread that may not have arrived yet.

use std::time::{Duration, Instant};

use tokio::sync::oneshot;

use crate::BackendError;

const YIELDS: usize = 20;

pub(crate) type Reply<T> = oneshot::Sender<Result<T, BackendError>>;

/// A reply that has not arrived yet. Dropping it discards the answer, not the command:
/// commands are executed in the order they were sent.
#[must_use = "a command's result (and its error) arrives through this Pending"]
pub struct Pending<T>(pub(crate) oneshot::Receiver<Result<T, BackendError>>);

impl<T> Pending<T> {
    pub(crate) fn channel() -> (Reply<T>, Pending<T>) {
        let (tx, rx) = oneshot::channel();
        (tx, Pending(rx))
    }

    /// A reply that is already known, e.g. an argument rejected before it reached the sim.
    pub(crate) fn ready(value: Result<T, BackendError>) -> Pending<T> {
        let (tx, rx) = oneshot::channel();
        let _ = tx.send(value);
        Pending(rx)
    }

    /// Blocks until the reply arrives. Do not call from inside a tokio runtime thread; use
    /// [`Pending::wait_async`] there.
    pub fn wait(mut self) -> Result<T, BackendError> {
        // Short replies come back within microseconds: offer the core to the simulation
        // thread a few times before paying for a park/unpark.
        for _ in 0..YIELDS {
            match self.0.try_recv() {
                Ok(result) => return result,
                Err(oneshot::error::TryRecvError::Closed) => return Err(BackendError::Stopped),
                Err(oneshot::error::TryRecvError::Empty) => std::thread::yield_now(),
            }
        }
        self.0.blocking_recv().unwrap_or(Err(BackendError::Stopped))
    }

    pub async fn wait_async(self) -> Result<T, BackendError> {
        self.0.await.unwrap_or(Err(BackendError::Stopped))
    }

    /// Blocks at most `timeout`. The command keeps running in the simulation thread.
    pub fn wait_timeout(mut self, timeout: Duration) -> Result<T, BackendError> {
        let deadline = Instant::now() + timeout;
        // tokio's oneshot has no blocking receive with a deadline; back off from spinning
        // to short sleeps so quick replies stay quick and slow ones cost no CPU.
        let mut pause = Duration::from_micros(5);
        loop {
            match self.0.try_recv() {
                Ok(result) => return result,
                Err(oneshot::error::TryRecvError::Closed) => return Err(BackendError::Stopped),
                Err(oneshot::error::TryRecvError::Empty) => {}
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(BackendError::Timeout {
                    what: format!("a simulation reply after {:.3} s", timeout.as_secs_f64()),
                });
            }
            std::thread::sleep(pause.min(deadline - now));
            pause = (pause * 2).min(Duration::from_millis(2));
        }
    }
}
