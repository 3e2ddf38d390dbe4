//! The one error type of the backend. Every message is a single line that names what was
//! wrong and, where there is a choice, the valid names.

/// What can go wrong when talking to a simulated robot.
#[non_exhaustive]
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum BackendError {
    #[error("unknown robot `{name}`; valid robots: {}", .valid.join(", "))]
    UnknownRobot { name: String, valid: Vec<String> },
    #[error("unknown scene `{name}`; valid scenes: {}", .valid.join(", "))]
    UnknownScene { name: String, valid: Vec<String> },
    #[error("unknown object `{name}`; valid objects: {}", .valid.join(", "))]
    UnknownObject { name: String, valid: Vec<String> },
    #[error("unknown joint `{name}`; valid joints: {}", .valid.join(", "))]
    UnknownJoint { name: String, valid: Vec<String> },
    #[error("unknown sensor `{name}`; valid names: {}", .valid.join(", "))]
    UnknownSensor { name: String, valid: Vec<String> },
    #[error("invalid {what}: {reason}")]
    InvalidArgument { what: String, reason: String },
    #[error("simulation diverged at t = {sim_time_s:.4} s: {detail}; reset the simulation")]
    Diverged { sim_time_s: f64, detail: String },
    #[error("Python error: {}", one_line(.message))]
    Python { message: String, traceback: String },
    #[error("Python environment not usable ({detail}); run `{fix}` to repair it")]
    PythonEnvironment { detail: String, fix: String },
    #[error("the simulation thread has stopped")]
    Stopped,
    #[error("timed out waiting for {what}")]
    Timeout { what: String },
}

/// Multi-line Python messages (MuJoCo's XML errors) squeezed onto one line for Display;
/// the full text stays in the fields.
fn one_line(s: &str) -> String {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

impl BackendError {
    pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        BackendError::InvalidArgument {
            what: what.into(),
            reason: reason.into(),
        }
    }

    /// The environment error, with `detail` squeezed onto one line.
    pub(crate) fn environment(detail: impl AsRef<str>) -> Self {
        let detail = detail
            .as_ref()
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ");
        BackendError::PythonEnvironment {
            detail,
            fix: "scripts/dev setup".to_string(),
        }
    }
}
