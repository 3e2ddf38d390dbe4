//! Why an action failed: structured variants carrying the valid names, the wrapped backend,
//! store and telemetry errors as their sources, and a stable snake_case code. How a front
//! end answers an error (an HTTP status, an exit code) is the front end's to decide; the
//! engine only says whether the input was at fault ([`EngineError::is_bad_input`]).

use std::sync::Arc;

use mantis_backends::BackendError;
use mantis_store::StoreError;
use mantis_telemetry::TelemetryError;
use tokio::task::JoinError;

use crate::action::{ActionKind, SessionId, SessionStatus};
use crate::kind::{SessionKind, UnknownKind};

#[non_exhaustive]
#[derive(thiserror::Error, Debug, Clone)]
pub enum EngineError {
    #[error("unknown session '{id}' (valid: {})", list(valid))]
    UnknownSession { id: String, valid: Vec<String> },
    #[error("unknown session kind '{name}' (valid: {})", list(valid))]
    UnknownKind { name: String, valid: Vec<String> },
    #[error("unknown robot '{name}' (valid: {})", list(valid))]
    UnknownRobot { name: String, valid: Vec<String> },
    #[error("unknown scene '{name}' (valid: {})", list(valid))]
    UnknownScene { name: String, valid: Vec<String> },
    #[error("unknown object '{name}' (valid: {})", list(valid))]
    UnknownObject { name: String, valid: Vec<String> },
    #[error("unknown arm '{name}' (valid: {})", list(valid))]
    UnknownArm { name: String, valid: Vec<String> },
    #[error("invalid {field}: {reason}")]
    InvalidArgument { field: String, reason: String },
    /// An action that only some kinds of session accept, sent to a session of another kind.
    #[error(
        "{session} is a {kind} session; {action} needs a session of kind {}",
        list_kinds(accepted_by)
    )]
    WrongKind {
        session: SessionId,
        kind: SessionKind,
        action: ActionKind,
        accepted_by: Vec<SessionKind>,
    },
    #[error("invalid stream target '{target}': {source}")]
    InvalidStreamTarget {
        target: String,
        #[source]
        source: Arc<TelemetryError>,
    },
    #[error("session {session} is emergency-stopped; release the stop first")]
    EmergencyStopped { session: SessionId },
    #[error("session {session} is {status}, not running")]
    NotRunning {
        session: SessionId,
        status: SessionStatus,
    },
    #[error("busy: {reason}")]
    Busy { reason: String },
    #[error("telemetry: {0}")]
    Telemetry(#[source] Arc<TelemetryError>),
    #[error("{}", backend_message(.0))]
    Backend(#[source] BackendError),
    /// A task of the engine (a session's body, a blocking call) panicked or was cancelled.
    #[error("{what} ended abnormally: {source}")]
    TaskFailed {
        what: String,
        #[source]
        source: Arc<JoinError>,
    },
    #[error("this engine records no sessions (it was started without a store)")]
    NoStore,
    #[error("no recorded session {id} in the store")]
    UnknownRecord { id: i64 },
    #[error("no demonstration {id} in the store (list_demonstrations lists them)")]
    UnknownDemonstration { id: i64 },
    /// A destructive request that asks first: `what` says what would go.
    #[error("{what}: repeat with confirm to go ahead")]
    ConfirmationRequired { what: String },
    #[error("store: {0}")]
    Store(#[source] Arc<StoreError>),
}

impl From<UnknownKind> for EngineError {
    fn from(e: UnknownKind) -> Self {
        EngineError::UnknownKind {
            name: e.name,
            valid: e.valid,
        }
    }
}

impl From<StoreError> for EngineError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::NotFound {
                what: "demonstration",
                id,
            } => EngineError::UnknownDemonstration { id },
            StoreError::NotFound { id, .. } => EngineError::UnknownRecord { id },
            other => EngineError::Store(Arc::new(other)),
        }
    }
}

impl From<TelemetryError> for EngineError {
    fn from(e: TelemetryError) -> Self {
        EngineError::Telemetry(Arc::new(e))
    }
}

impl EngineError {
    /// A task that did not finish: `what` names it (`session s1`, `opening the sink`).
    pub(crate) fn task(what: impl Into<String>, source: JoinError) -> EngineError {
        EngineError::TaskFailed {
            what: what.into(),
            source: Arc::new(source),
        }
    }
}

fn list(valid: &[String]) -> String {
    if valid.is_empty() {
        "none".to_owned()
    } else {
        valid.join(", ")
    }
}

fn list_kinds(kinds: &[SessionKind]) -> String {
    list(&kinds.iter().map(ToString::to_string).collect::<Vec<_>>())
}

fn backend_message(e: &BackendError) -> String {
    match e {
        // The fix is the point of this error: keep it on the one line users see.
        BackendError::PythonEnvironment { detail, fix } => format!("{detail}; fix: {fix}"),
        other => other.to_string(),
    }
}

impl From<BackendError> for EngineError {
    fn from(e: BackendError) -> Self {
        match e {
            BackendError::UnknownRobot { name, valid } => EngineError::UnknownRobot { name, valid },
            BackendError::UnknownScene { name, valid } => EngineError::UnknownScene { name, valid },
            BackendError::UnknownObject { name, valid } => {
                EngineError::UnknownObject { name, valid }
            }
            BackendError::InvalidArgument { what, reason } => EngineError::InvalidArgument {
                field: what,
                reason,
            },
            other => EngineError::Backend(other),
        }
    }
}

impl EngineError {
    /// Stable machine-readable code (the HTTP error body's `code`).
    pub fn code(&self) -> &'static str {
        match self {
            EngineError::UnknownSession { .. } => "unknown_session",
            EngineError::UnknownKind { .. } => "unknown_kind",
            EngineError::UnknownRobot { .. } => "unknown_robot",
            EngineError::UnknownScene { .. } => "unknown_scene",
            EngineError::UnknownObject { .. } => "unknown_object",
            EngineError::UnknownArm { .. } => "unknown_arm",
            EngineError::InvalidArgument { .. }
            | EngineError::InvalidStreamTarget { .. }
            | EngineError::WrongKind { .. } => "invalid_argument",
            EngineError::EmergencyStopped { .. } => "emergency_stopped",
            EngineError::NotRunning { .. } => "session_not_running",
            EngineError::Busy { .. } => "busy",
            EngineError::Telemetry(_) => "telemetry_error",
            EngineError::TaskFailed { .. } => "task_failed",
            EngineError::NoStore => "no_store",
            EngineError::UnknownRecord { .. } => "unknown_record",
            EngineError::UnknownDemonstration { .. } => "unknown_demonstration",
            EngineError::ConfirmationRequired { .. } => "confirmation_required",
            EngineError::Store(_) => "store_error",
            EngineError::Backend(b) => match b {
                BackendError::UnknownJoint { .. } => "unknown_joint",
                BackendError::UnknownSensor { .. } => "unknown_sensor",
                BackendError::Diverged { .. } => "simulation_diverged",
                BackendError::Python { .. } => "simulation_error",
                BackendError::PythonEnvironment { .. } => "python_environment",
                BackendError::Stopped => "simulation_stopped",
                BackendError::Timeout { .. } => "timeout",
                BackendError::OutOfLimit { .. } => "out_of_limit",
                BackendError::EmergencyStopped { .. } => "emergency_stopped",
                _ => "backend_error",
            },
        }
    }

    /// Bad usage or input (a name, a value or a request that cannot be served in the
    /// session's state) rather than a failure of the machinery or a full engine.
    pub fn is_bad_input(&self) -> bool {
        match self {
            EngineError::UnknownSession { .. }
            | EngineError::UnknownKind { .. }
            | EngineError::UnknownRobot { .. }
            | EngineError::UnknownScene { .. }
            | EngineError::UnknownObject { .. }
            | EngineError::UnknownArm { .. }
            | EngineError::InvalidArgument { .. }
            | EngineError::InvalidStreamTarget { .. }
            | EngineError::WrongKind { .. }
            | EngineError::EmergencyStopped { .. }
            | EngineError::NotRunning { .. }
            | EngineError::NoStore
            | EngineError::UnknownRecord { .. }
            | EngineError::UnknownDemonstration { .. }
            | EngineError::ConfirmationRequired { .. } => true,
            EngineError::Backend(b) => matches!(
                b,
                BackendError::UnknownJoint { .. }
                    | BackendError::UnknownSensor { .. }
                    | BackendError::OutOfLimit { .. }
                    | BackendError::EmergencyStopped { .. }
            ),
            EngineError::Busy { .. }
            | EngineError::Telemetry(_)
            | EngineError::TaskFailed { .. }
            | EngineError::Store(_) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::error::Error as _;

    use super::*;

    #[test]
    fn unknown_names_list_the_valid_ones_and_count_as_bad_input() {
        let e = EngineError::from("fly".parse::<SessionKind>().unwrap_err());
        assert_eq!(
            e.to_string(),
            "unknown session kind 'fly' (valid: teleop, reach, door, calibration, teach, record, replay)"
        );
        assert_eq!(e.code(), "unknown_kind");
        assert!(e.is_bad_input());
        let e = EngineError::UnknownSession {
            id: "s9".into(),
            valid: vec!["s1".into()],
        };
        assert_eq!(e.code(), "unknown_session");
        let e: EngineError = BackendError::UnknownRobot {
            name: "r2d2".into(),
            valid: vec!["pr2".into()],
        }
        .into();
        assert_eq!(e.code(), "unknown_robot");
        let e = EngineError::WrongKind {
            session: "s2".into(),
            kind: SessionKind::Reach,
            action: ActionKind::JogEndEffector,
            accepted_by: vec![SessionKind::Teleop],
        };
        assert_eq!(
            e.to_string(),
            "s2 is a reach session; jog_end_effector needs a session of kind teleop"
        );
        assert_eq!(e.code(), "invalid_argument");
        assert!(e.is_bad_input());
    }

    #[test]
    fn wrapped_errors_keep_their_source() {
        let diverged = BackendError::Diverged {
            sim_time_s: 1.0,
            detail: "nan".into(),
        };
        let e: EngineError = diverged.clone().into();
        assert_eq!(e.code(), "simulation_diverged");
        assert!(!e.is_bad_input());
        let source = e.source().and_then(|s| s.downcast_ref::<BackendError>());
        assert_eq!(source, Some(&diverged));

        let e: EngineError = StoreError::Invalid {
            field: "limit".into(),
            message: "too large".into(),
        }
        .into();
        assert_eq!(e.code(), "store_error");
        assert!(
            e.source()
                .and_then(|s| s.downcast_ref::<Arc<StoreError>>())
                .is_some()
        );
        let e: EngineError = StoreError::NotFound {
            what: "session",
            id: 7,
        }
        .into();
        assert!(matches!(e, EngineError::UnknownRecord { id: 7 }), "{e}");
    }
}
