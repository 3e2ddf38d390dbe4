//! What a session kind plugs into the engine. The engine owns what every session shares
//! (the simulation's life, pause, stop, the emergency stop's freeze, faults, sensors,
//! recording); a kind adds its body, the actions only it accepts, what an emergency stop
//! drops from its own state, and the models it builds. One value per session holds the
//! kind's state, so nothing of one kind lives in the shared [`SessionCtx`].

use std::future::Future;
use std::pin::Pin;

use mantis_robot::{Robot, RobotDescription};

use crate::action::{Action, ActionKind, Outcome};
use crate::error::EngineError;
use crate::report::{ObjectModel, SessionReport};
use crate::session::{SessionCtx, SessionEnd};

/// A future a plug-in returns (trait objects cannot have `async fn`s).
pub(crate) type BoxFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// One session's kind-specific behaviour and state (see `sessions/` for the kinds).
pub(crate) trait SessionPlugin: Send + Sync {
    /// Whether a session of this kind ends by itself (a headless run waits for it) rather
    /// than running until stopped.
    fn ends_by_itself(&self) -> bool;

    /// The session-scoped actions this kind handles in [`command`](Self::command), beyond
    /// those every session answers.
    fn accepts(&self) -> &'static [ActionKind] {
        &[]
    }

    /// Checks the session's options against the robot just opened (its joints, markers,
    /// cameras), before the session runs: an error fails the start, and `StartSession`
    /// answers with it.
    fn check(&self, ctx: &SessionCtx, d: &RobotDescription) -> Result<(), EngineError> {
        let _ = (ctx, d);
        Ok(())
    }

    /// The session's body once its simulation runs (status `running`, state published):
    /// its report, or why it ended early. Obeys pause, stop and emergency stop through
    /// [`SessionCtx::checkpoint`] and the motion gate.
    fn run<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        robot: &'a dyn Robot,
    ) -> BoxFuture<'a, Result<SessionReport, SessionEnd>>;

    /// One of the [`accepts`](Self::accepts) actions, addressed to this session while it
    /// runs and is not emergency-stopped.
    fn command<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        action: Action,
    ) -> BoxFuture<'a, Result<Outcome, EngineError>> {
        let _ = ctx;
        let err = EngineError::InvalidArgument {
            field: "action".into(),
            reason: format!("{} is not a command of this session", action.kind()),
        };
        Box::pin(async move { Err(err) })
    }

    /// Called under the motion gate when the session is emergency-stopped, before the
    /// engine freezes the robot: drop every queued motion.
    fn on_emergency_stop(&self) {}

    /// What the session has modelled so far.
    fn models(&self) -> Vec<ObjectModel> {
        Vec::new()
    }
}
