//! Why an action failed, with a stable snake_case code and an HTTP status for the server.

use mantis_backends::BackendError;

use crate::action::{SessionId, SessionStatus};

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
    Telemetry(String),
    #[error("{}", backend_message(.0))]
    Backend(BackendError),
    #[error("session {session} failed: {message}")]
    SessionFailed { session: SessionId, message: String },
    #[error("this engine records no sessions (it was started without a store)")]
    NoStore,
    #[error("no recorded session {id} in the store")]
    UnknownRecord { id: i64 },
    #[error("store: {0}")]
    Store(String),
}

impl From<mantis_store::StoreError> for EngineError {
    fn from(e: mantis_store::StoreError) -> Self {
        match e {
            mantis_store::StoreError::NotFound { id, .. } => EngineError::UnknownRecord { id },
            other => EngineError::Store(other.to_string()),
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
            EngineError::InvalidArgument { .. } => "invalid_argument",
            EngineError::EmergencyStopped { .. } => "emergency_stopped",
            EngineError::NotRunning { .. } => "session_not_running",
            EngineError::Busy { .. } => "busy",
            EngineError::Telemetry(_) => "telemetry_error",
            EngineError::SessionFailed { .. } => "session_failed",
            EngineError::NoStore => "no_store",
            EngineError::UnknownRecord { .. } => "unknown_record",
            EngineError::Store(_) => "store_error",
            EngineError::Backend(b) => match b {
                BackendError::UnknownJoint { .. } => "unknown_joint",
                BackendError::UnknownSensor { .. } => "unknown_sensor",
                BackendError::Diverged { .. } => "simulation_diverged",
                BackendError::Python { .. } => "simulation_error",
                BackendError::PythonEnvironment { .. } => "python_environment",
                BackendError::Stopped => "simulation_stopped",
                BackendError::Timeout { .. } => "timeout",
                _ => "backend_error",
            },
        }
    }

    pub fn http_status(&self) -> u16 {
        match self {
            EngineError::UnknownSession { .. } => 404,
            EngineError::UnknownKind { .. }
            | EngineError::UnknownRobot { .. }
            | EngineError::UnknownScene { .. }
            | EngineError::UnknownObject { .. }
            | EngineError::UnknownArm { .. }
            | EngineError::InvalidArgument { .. } => 422,
            EngineError::EmergencyStopped { .. } | EngineError::NotRunning { .. } => 409,
            EngineError::Busy { .. } => 429,
            EngineError::Telemetry(_) => 502,
            EngineError::SessionFailed { .. } => 500,
            EngineError::NoStore => 409,
            EngineError::UnknownRecord { .. } => 404,
            EngineError::Store(_) => 500,
            EngineError::Backend(b) => match b {
                BackendError::UnknownJoint { .. } | BackendError::UnknownSensor { .. } => 422,
                BackendError::PythonEnvironment { .. } => 503,
                BackendError::Timeout { .. } => 504,
                _ => 500,
            },
        }
    }

    /// Bad usage or input (CLI exit code 2) rather than a failure of the machinery.
    pub fn is_bad_input(&self) -> bool {
        (400..500).contains(&self.http_status()) && !matches!(self, EngineError::Busy { .. })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_names_list_the_valid_ones_and_map_to_client_errors() {
        let e = EngineError::UnknownKind {
            name: "fly".into(),
            valid: vec!["teleop".into(), "reach".into()],
        };
        assert_eq!(
            e.to_string(),
            "unknown session kind 'fly' (valid: teleop, reach)"
        );
        assert_eq!((e.code(), e.http_status()), ("unknown_kind", 422));
        assert!(e.is_bad_input());
        let e = EngineError::UnknownSession {
            id: "s9".into(),
            valid: vec!["s1".into()],
        };
        assert_eq!((e.code(), e.http_status()), ("unknown_session", 404));
        let e: EngineError = BackendError::UnknownRobot {
            name: "r2d2".into(),
            valid: vec!["pr2".into()],
        }
        .into();
        assert_eq!(e.code(), "unknown_robot");
        let e: EngineError = BackendError::Diverged {
            sim_time_s: 1.0,
            detail: "nan".into(),
        }
        .into();
        assert_eq!((e.code(), e.http_status()), ("simulation_diverged", 500));
        assert!(!e.is_bad_input());
    }
}
