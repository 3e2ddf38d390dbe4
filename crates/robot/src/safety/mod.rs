//! Safety as wrappers around any robot (in the manner of openrr's
//! `joint_position_limiter`): each implements every capability of the robot it wraps,
//! checks what it guards and passes the rest through, so every backend gets the same limits
//! and the same emergency stop, and wrappers nest (`EmergencyStop<JointLimits<R>>`).

mod estop;
mod limits;

pub use estop::EmergencyStop;
pub use limits::{JointLimits, LimitPolicy};
