//! Safety as wrappers around any robot (in the manner of openrr's
//! `joint_position_limiter`): each implements every capability of the robot it wraps,
//! checks what it guards and passes the rest through, so every backend gets the same limits
//! and the same emergency stop, and wrappers nest (`EmergencyStop<JointLimits<R>>`).

/// The capabilities a wrapper does not guard, passed to the robot it wraps unchanged:
/// state, sensors and faults (declared before the wrappers that use it).
macro_rules! pass_through {
    ($wrapper:ident) => {
        impl<R: $crate::StateReader> $crate::StateReader for $wrapper<R> {
            fn description(&self) -> &$crate::RobotDescription {
                self.inner.description()
            }
            fn state(&self) -> $crate::Pending<$crate::RobotState> {
                self.inner.state()
            }
        }

        impl<R: $crate::Sensors> $crate::Sensors for $wrapper<R> {
            fn render(
                &self,
                camera: &str,
                kind: $crate::ImageKind,
            ) -> $crate::Pending<$crate::Image> {
                self.inner.render(camera, kind)
            }
            fn markers(
                &self,
                camera: &str,
                noise: $crate::MarkerNoise,
            ) -> $crate::Pending<Vec<$crate::MarkerObservation>> {
                self.inner.markers(camera, noise)
            }
            fn wrench(&self, sensor: &str) -> $crate::Pending<$crate::Wrench> {
                self.inner.wrench(sensor)
            }
            fn tactile(&self) -> $crate::Pending<Vec<$crate::TactileArray>> {
                self.inner.tactile()
            }
            fn accelerometer(&self, sensor: &str) -> $crate::Pending<[f64; 3]> {
                self.inner.accelerometer(sensor)
            }
        }

        impl<R: $crate::Faults> $crate::Faults for $wrapper<R> {
            fn inject_fault(&self, fault: $crate::Fault) -> $crate::Pending<()> {
                self.inner.inject_fault(fault)
            }
            fn clear_faults(&self) -> $crate::Pending<()> {
                self.inner.clear_faults()
            }
        }
    };
}
use pass_through;

mod estop;
mod limits;

pub use estop::EmergencyStop;
pub use limits::{JointLimits, LimitPolicy};
