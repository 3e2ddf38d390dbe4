//! The one error type of every robot capability. Each message is a single line that names
//! what was wrong and, where there is a choice, the valid names.

/// What can go wrong when talking to a robot, simulated or kinematic.
#[non_exhaustive]
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum RobotError {
    #[error("unknown robot `{name}`; valid robots: {}", .valid.join(", "))]
    UnknownRobot { name: String, valid: Vec<String> },
    #[error("unknown scene `{name}`; valid scenes: {}", .valid.join(", "))]
    UnknownScene { name: String, valid: Vec<String> },
    #[error("unknown object `{name}`; valid objects: {}", .valid.join(", "))]
    UnknownObject { name: String, valid: Vec<String> },
    #[error("unknown joint `{name}`; valid joints: {}", .valid.join(", "))]
    UnknownJoint { name: String, valid: Vec<String> },
    /// An unknown sensor, camera, or arm (of a gripper or an end-effector target).
    #[error("unknown sensor `{name}`; valid names: {}", .valid.join(", "))]
    UnknownSensor { name: String, valid: Vec<String> },
    #[error("invalid {what}: {reason}")]
    InvalidArgument { what: String, reason: String },
    /// A target outside the joint's range, refused by [`crate::JointLimits`] under
    /// [`crate::LimitPolicy::Refuse`]. Radians or metres by the joint's kind.
    #[error("target {target} of `{joint}` is outside its limits [{}, {}]", .limits[0], .limits[1])]
    OutOfLimit {
        joint: String,
        target: f64,
        limits: [f64; 2],
    },
    /// A motion command sent while [`crate::EmergencyStop`] is engaged.
    #[error("emergency stop engaged: `{command}` is refused until it is released")]
    EmergencyStopped { command: &'static str },
    #[error("simulation diverged at t = {sim_time_s:.4} s: {detail}; reset the simulation")]
    Diverged { sim_time_s: f64, detail: String },
    /// An exception in the simulator's Python layer, with its traceback.
    #[error("Python error: {}", one_line(.message))]
    Python { message: String, traceback: String },
    /// The simulator's Python environment cannot start; `fix` is the command that repairs it.
    #[error("Python environment not usable ({detail}); run `{fix}` to repair it")]
    PythonEnvironment { detail: String, fix: String },
    #[error("the simulation thread has stopped")]
    Stopped,
    #[error("timed out waiting for {what}")]
    Timeout { what: String },
}

/// Multi-line messages (MuJoCo's XML errors) squeezed onto one line for Display; the full
/// text stays in the fields.
fn one_line(s: &str) -> String {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

impl RobotError {
    /// [`RobotError::InvalidArgument`] from its two parts.
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        RobotError::InvalidArgument {
            what: what.into(),
            reason: reason.into(),
        }
    }
}
