//! The robot's own arm models as the reach session uses them: each arm's kinematic chain
//! (mantis-math) matched to the simulation's joints, and inverse kinematics with the
//! session's tolerances and seed.

use mantis_backends::api::{RobotDescription, RobotState};
use mantis_math::{IkConfig, IkError, IkSolution, IkTarget, KinematicChain};
use nalgebra::{Isometry3, Unit, Vector3};

use super::report::Approach;
use crate::error::EngineError;
use crate::session::SessionEnd;

/// One arm: its name, its tool (`gripper`, `hook`), its chain and where the chain's joints
/// sit in the simulation's joint list.
pub(crate) struct ArmModel {
    pub arm: String,
    pub tool: String,
    pub chain: KinematicChain,
    /// Index into `RobotDescription::joints` of each chain joint.
    pub joint_index: Vec<usize>,
}

/// The arms that have a kinematic model, hooks first (Cody's right arm carries the hook
/// that operates handles), then in the description's order.
pub(crate) fn arm_models(d: &RobotDescription) -> Result<Vec<ArmModel>, SessionEnd> {
    let chains = mantis_math::robots::arms(&d.robot).unwrap_or_default();
    let mut out = Vec::new();
    let mut ees: Vec<_> = d.end_effectors.iter().collect();
    ees.sort_by_key(|e| e.tool != "hook");
    for ee in ees {
        let Some((_, chain)) = chains.iter().find(|(a, _)| *a == ee.arm) else {
            continue;
        };
        let mut joint_index = Vec::new();
        for j in &chain.joints {
            let Some(i) = d.joints.iter().position(|dj| dj.name == j.name) else {
                return Err(SessionEnd::Failed(EngineError::InvalidArgument {
                    field: "model".into(),
                    reason: format!(
                        "the {} chain of {} names joint {} that the simulation lacks",
                        ee.arm, d.robot, j.name
                    ),
                }));
            };
            joint_index.push(i);
        }
        out.push(ArmModel {
            arm: ee.arm.clone(),
            tool: ee.tool.clone(),
            chain: chain.clone(),
            joint_index,
        });
    }
    if out.is_empty() {
        return Err(SessionEnd::Failed(EngineError::InvalidArgument {
            field: "robot".into(),
            reason: format!("{} has no arm with a kinematic model", d.robot),
        }));
    }
    Ok(out)
}

/// The arm's joint positions in a state, clamped to the chain's limits.
pub(crate) fn chain_q(arm: &ArmModel, state: &RobotState) -> Vec<f64> {
    let mut q: Vec<f64> = arm.joint_index.iter().map(|&i| state.q[i]).collect();
    arm.chain.clamp_to_limits(&mut q);
    q
}

/// Position targets of the arm's joints.
pub(crate) fn targets(arm: &ArmModel, q: &[f64]) -> Vec<(String, f64)> {
    arm.chain
        .joints
        .iter()
        .zip(q)
        .map(|(j, q)| (j.name.clone(), *q))
        .collect()
}

fn ik_config(seed: u64) -> IkConfig {
    IkConfig {
        pos_tolerance_m: 1e-3,
        orient_tolerance_rad: 1e-2,
        restarts: 16,
        seed,
        ..IkConfig::default()
    }
}

/// Inverse kinematics on the arm's own chain: the solution, or the best try when it did
/// not converge.
pub(crate) fn solve(
    chain: &KinematicChain,
    target: &IkTarget,
    seed_q: &[f64],
    seed: u64,
) -> Result<IkSolution, IkSolution> {
    match mantis_math::solve_ik(chain, target, seed_q, &ik_config(seed)) {
        Ok(s) => Ok(s),
        Err(IkError::NotConverged { best, .. }) => Err(best),
        Err(_) => Err(IkSolution {
            q: seed_q.to_vec(),
            pos_error_m: f64::INFINITY,
            orient_error_rad: f64::INFINITY,
            iterations: 0,
        }),
    }
}

/// The chain's target for a tool pose in the base frame, as the approach asks for it.
pub(crate) fn ik_target(approach: Approach, base_from_tool: &Isometry3<f64>) -> IkTarget {
    match approach {
        Approach::Pose | Approach::Hook => IkTarget::Pose(*base_from_tool),
        Approach::Axis => IkTarget::PositionAxis {
            position: base_from_tool.translation.vector,
            tool_axis: Vector3::x_axis(),
            direction: Unit::new_normalize(base_from_tool.rotation * Vector3::x()),
        },
    }
}

/// The target moved by `by` (base frame), orientation kept.
pub(crate) fn shift(target: &IkTarget, by: &Vector3<f64>) -> IkTarget {
    match target {
        IkTarget::Pose(p) => {
            let mut p = *p;
            p.translation.vector += by;
            IkTarget::Pose(p)
        }
        IkTarget::Position(p) => IkTarget::Position(p + by),
        IkTarget::PositionAxis {
            position,
            tool_axis,
            direction,
        } => IkTarget::PositionAxis {
            position: position + by,
            tool_axis: *tool_axis,
            direction: *direction,
        },
    }
}
