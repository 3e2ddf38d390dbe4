//! Small facts about a robot's state and commands that the engine and every session kind
//! share: frames read from a state, which backend errors end a simulation, and the checks a
//! motion command's arguments pass.

use mantis_backends::BackendError;
use mantis_backends::api::{BasePose, Pose, RobotDescription, RobotState};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::error::EngineError;

/// The longest a jog or a base drive may last in one action.
pub(crate) const MAX_COMMAND_DURATION_S: f64 = 60.0;

/// The arm's tool frame in a state, if reported.
pub(crate) fn ee_pose<'a>(state: &'a RobotState, arm: &str) -> Option<&'a Pose> {
    state
        .world_from_ee
        .iter()
        .find(|(a, _)| a == arm)
        .map(|(_, p)| p)
}

/// The planar base pose as a transform (on the floor, turned about world z).
pub(crate) fn world_from_planar_base(base: &BasePose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(base.x_m, base.y_m, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), base.yaw_rad),
    )
}

/// The base frame in the world: the `base_link` pose, else the planar base pose.
pub(crate) fn world_from_base(state: &RobotState) -> Isometry3<f64> {
    state
        .world_from_links
        .iter()
        .find(|(l, _)| l == "base_link")
        .map_or_else(
            || world_from_planar_base(&state.base),
            |(_, p)| p.to_isometry(),
        )
}

/// Errors after which the simulation cannot go on.
pub(crate) fn is_fatal(e: &BackendError) -> bool {
    matches!(
        e,
        BackendError::Diverged { .. }
            | BackendError::Stopped
            | BackendError::Python { .. }
            | BackendError::PythonEnvironment { .. }
    )
}

/// `arm` is one of the robot's arms (unchecked while the robot is not loaded yet).
pub(crate) fn check_arm(d: Option<&RobotDescription>, arm: &str) -> Result<(), EngineError> {
    let Some(d) = d else {
        return Ok(());
    };
    if d.end_effectors.iter().any(|e| e.arm == arm) {
        return Ok(());
    }
    Err(EngineError::UnknownArm {
        name: arm.to_owned(),
        valid: d.end_effectors.iter().map(|e| e.arm.clone()).collect(),
    })
}

pub(crate) fn check_finite(field: &str, values: &[f64]) -> Result<(), EngineError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(EngineError::InvalidArgument {
            field: field.to_owned(),
            reason: "every component must be a finite number".into(),
        })
    }
}

pub(crate) fn check_duration(duration_s: f64) -> Result<(), EngineError> {
    if duration_s.is_finite() && duration_s > 0.0 && duration_s <= MAX_COMMAND_DURATION_S {
        Ok(())
    } else {
        Err(EngineError::InvalidArgument {
            field: "duration_s".into(),
            reason: format!("must be in (0, {MAX_COMMAND_DURATION_S}] seconds, got {duration_s}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_and_components_are_checked() {
        assert!(check_duration(0.5).is_ok());
        for bad in [0.0, -1.0, f64::NAN, MAX_COMMAND_DURATION_S + 1.0] {
            let err = check_duration(bad).unwrap_err();
            assert_eq!(err.code(), "invalid_argument", "{bad}");
        }
        assert!(check_finite("v", &[1.0, -2.0]).is_ok());
        let err = check_finite("linear_m_s", &[0.0, f64::INFINITY]).unwrap_err();
        assert!(err.to_string().contains("linear_m_s"), "{err}");
    }

    #[test]
    fn the_planar_base_turns_about_world_z() {
        let w_b = world_from_planar_base(&BasePose {
            x_m: 1.0,
            y_m: 2.0,
            yaw_rad: std::f64::consts::FRAC_PI_2,
        });
        let p = w_b * nalgebra::Point3::new(1.0, 0.0, 0.5);
        assert!(
            (p.coords - Vector3::new(1.0, 3.0, 0.5)).norm() < 1e-12,
            "{p}"
        );
    }
}
