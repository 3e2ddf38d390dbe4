//! A Cartesian tool target turned into joint targets on an arm's own chain: the one
//! solution every backend's [`crate::CartesianArm`] uses, so they answer alike.

use mantis_math::KinematicChain;
use nalgebra::Isometry3;

use crate::RobotError;
use crate::vocabulary::{IkReport, Pose};

/// Solves `world_from_ee` for `chain` mounted at `world_from_base`, starting from the arm's
/// current positions `q_now` (clamped into the limits first, in case the robot drifted
/// slightly past one). Not converging is not an error: the report says so and carries the
/// closest configuration found, within the limits.
pub fn solve_ee_target(
    chain: &KinematicChain,
    world_from_base: &Isometry3<f64>,
    world_from_ee: &Pose,
    q_now: &[f64],
) -> Result<IkReport, RobotError> {
    if !world_from_ee
        .position_m
        .iter()
        .chain(world_from_ee.orientation_xyzw.iter())
        .all(|v| v.is_finite())
    {
        return Err(RobotError::invalid(
            "end-effector target",
            "pose is not finite",
        ));
    }
    let target = world_from_base.inverse() * world_from_ee.to_isometry();
    let seed: Vec<f64> = chain
        .joints
        .iter()
        .zip(q_now)
        .map(|(j, &q)| j.limits.map_or(q, |[lo, hi]| q.clamp(lo, hi)))
        .collect();
    let config = mantis_math::IkConfig::default();
    let (sol, converged) =
        match mantis_math::solve_ik(chain, &mantis_math::IkTarget::Pose(target), &seed, &config) {
            Ok(sol) => (sol, true),
            Err(mantis_math::IkError::NotConverged { best, .. }) => (best, false),
            Err(e) => return Err(RobotError::invalid("end-effector target", e.to_string())),
        };
    Ok(IkReport {
        converged,
        q_target: chain
            .joints
            .iter()
            .zip(&sol.q)
            .map(|(j, q)| (j.name.clone(), *q))
            .collect(),
        pos_error_m: sol.pos_error_m,
        orient_error_rad: sol.orient_error_rad,
        iterations: sol.iterations,
    })
}
