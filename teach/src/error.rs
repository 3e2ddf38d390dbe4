//! The one error type of the crate.

/// Everything that can go wrong when building, aligning or fitting demonstrations.
/// Each variant carries the values needed to find the offending input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TeachError {
    #[error("{what} has {samples} samples; at least {min} are needed")]
    TooFewSamples {
        what: &'static str,
        samples: usize,
        min: usize,
    },
    #[error("{what}: {count} given; at least {min} are needed")]
    TooFew {
        what: &'static str,
        count: usize,
        min: usize,
    },
    #[error("time stamps must increase strictly: t[{index}] = {t_s} s follows t[{}] = {prev_s} s", index - 1)]
    NonMonotoneTime { index: usize, prev_s: f64, t_s: f64 },
    #[error("time stamp {index} is not finite ({t_s})")]
    NonFiniteTime { index: usize, t_s: f64 },
    #[error("{what}: value {value} at sample {index}, dimension {dim} is not finite")]
    NonFiniteValue {
        what: &'static str,
        index: usize,
        dim: usize,
        value: f64,
    },
    #[error("{what}: expected {expected}, got {got}")]
    DimensionMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("time stamps differ at sample {index}: {a_s} s vs {b_s} s")]
    TimeMismatch { index: usize, a_s: f64, b_s: f64 },
    #[error("invalid config: {field} = {value} ({reason})")]
    InvalidConfig {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("index {index} out of range for {count} {what}")]
    IndexOutOfRange {
        what: &'static str,
        index: usize,
        count: usize,
    },
    #[error("no position given for the object of constraint {constraint:?}")]
    MissingObject { constraint: String },
    #[error("columns {start}..{end} are empty or outside the {dim} dimensions")]
    ColumnsOutOfRange {
        start: usize,
        end: usize,
        dim: usize,
    },
    #[error("{what} is not symmetric positive definite")]
    NotPositiveDefinite { what: &'static str },
    #[error(
        "fused precision is singular (smallest eigenvalue {min_eigenvalue:e}): the constraints leave a direction unconstrained"
    )]
    Underconstrained { min_eigenvalue: f64 },
    #[error(
        "the start configuration is in collision with obstacle {obstacle:?} (clearance included)"
    )]
    StartInCollision { obstacle: String },
    #[error(
        "no collision-free configuration reachable at time step {step} (t = {time_s} s): the roadmap was cut there"
    )]
    RoadmapCut { step: usize, time_s: f64 },
    #[error("TP-GMM: {reason}")]
    TpGmm { reason: &'static str },
}

pub type Result<T> = std::result::Result<T, TeachError>;

/// Shared check for strictly positive, finite configuration values.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(TeachError::InvalidConfig {
            field,
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Shared check for finite, non-negative configuration values.
pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(TeachError::InvalidConfig {
            field,
            value,
            reason: "must be finite and >= 0",
        })
    }
}
