//! Where the base stands and how a gripper meets the handle: base placements in front of
//! the handle (distances ahead, offsets along the shoulder line) and approach styles are
//! searched in a fixed order until the arm's own chain solves the pre-grasp and the touch.
//! Hook arms search their own way ([`hook`](super::hook)).

use mantis_backends::api::RobotState;
use nalgebra::{Isometry3, Point3, Vector3};

use super::arm::{ArmModel, chain_q, ik_target, solve};
use super::geometry;
use super::hook;
use super::plan::{PRE_GRASP_BACK_OFF_M, Plan, retract_back_offs};
use super::report::Approach;
use crate::motion::world_from_planar_base;

/// Searches base placements and approach styles in a fixed order and returns the first
/// plan whose pre-grasp and touch both solve on the arm's own chain.
#[allow(
    clippy::too_many_arguments,
    reason = "the handle's facts and the arm's state, each used once"
)]
pub(crate) fn plan_reach(
    arm: &ArmModel,
    state: &RobotState,
    base_link_offset: &Isometry3<f64>,
    handle: &Isometry3<f64>,
    outward: &Vector3<f64>,
    bar_axis: Option<Vector3<f64>>,
    opening: Option<Vector3<f64>>,
    neighbours: &[hook::Neighbour],
    skip: usize,
    seed: u64,
) -> Option<Plan> {
    let q_home = chain_q(arm, state);
    let handle_p = Point3::from(handle.translation.vector);
    // Lateral offset: the arm's shoulder line (the frame after the first revolute joint).
    let frames = arm.chain.fk_all(&q_home);
    let shoulder_y = arm
        .chain
        .joints
        .iter()
        .position(|j| j.kind == mantis_math::JointKind::Revolute)
        .map_or(0.0, |i| frames[i].translation.y);
    let into = -outward;
    let up = bar_axis.unwrap_or_else(Vector3::z);
    let up = if up.dot(&Vector3::z()) < 0.0 { -up } else { up };
    let aheads = [0.55, 0.65, 0.45, 0.75, 0.35, 0.85, 0.95, 1.05];
    let laterals = [shoulder_y, shoulder_y * 0.5, shoulder_y * 1.6, 0.0];
    if arm.tool == "hook" {
        // The shoulder's sideways offset: the widest of the first arm frames (Cody's torso
        // frame sits on the body axis, the shoulder one joint further out; the lift below
        // them does not count).
        let shoulder_y = frames
            .iter()
            .zip(&arm.chain.joints)
            .filter(|(_, j)| j.kind == mantis_math::JointKind::Revolute)
            .map(|(f, _)| f)
            .take(3)
            .map(|f| f.translation.y)
            .fold(0.0, |a: f64, y| if y.abs() > a.abs() { y } else { a });
        let laterals = [0.0, shoulder_y * 0.5, shoulder_y, -shoulder_y * 0.5];
        return hook::plan_hook(
            arm,
            &q_home,
            base_link_offset,
            &handle_p,
            outward,
            &up,
            &aheads,
            &laterals,
            opening,
            neighbours,
            skip,
            seed,
        );
    }
    if skip > 0 {
        return None;
    }
    let approaches: &[Approach] = &[Approach::Pose, Approach::Axis];
    let mut best: Option<Plan> = None;
    for &approach in approaches {
        for &ahead in &aheads {
            for &left in &laterals {
                let base = geometry::base_pose_facing(&handle_p, outward, ahead, left);
                let world_from_base = world_from_planar_base(&base) * base_link_offset;
                let world_from_touch = geometry::tool_pose_toward(&handle_p, &into, &up, 0.0);
                let world_from_pre =
                    geometry::tool_pose_toward(&handle_p, &into, &up, PRE_GRASP_BACK_OFF_M);
                let inv = world_from_base.inverse();
                let pre_target = ik_target(approach, &(inv * world_from_pre));
                let Ok(pre) = solve(&arm.chain, &pre_target, &q_home, seed) else {
                    continue;
                };
                // The farthest pulled-back pose the arm can hold; the base moves with it.
                let q_retract = retract_back_offs(ahead, PRE_GRASP_BACK_OFF_M)
                    .find_map(|back| {
                        let w_r = geometry::tool_pose_toward(&handle_p, &into, &up, back);
                        solve(&arm.chain, &ik_target(approach, &(inv * w_r)), &pre.q, seed).ok()
                    })
                    .map_or_else(|| pre.q.clone(), |s| s.q);
                let touch_target = ik_target(approach, &(inv * world_from_touch));
                let touch = match solve(&arm.chain, &touch_target, &pre.q, seed) {
                    Ok(t) => t,
                    Err(t) => {
                        if best
                            .as_ref()
                            .is_none_or(|b| t.pos_error_m < b.ik_pos_error_m)
                        {
                            best = Some(Plan {
                                arm: arm.arm.clone(),
                                base,
                                world_from_base,
                                approach,
                                q_retract: q_retract.clone(),
                                q_pre: pre.q.clone(),
                                q_via: Vec::new(),
                                via_targets: Vec::new(),
                                q_touch: t.q.clone(),
                                target: touch_target,
                                ik_pos_error_m: t.pos_error_m,
                            });
                        }
                        continue;
                    }
                };
                return Some(Plan {
                    arm: arm.arm.clone(),
                    base,
                    world_from_base,
                    approach,
                    q_retract,
                    q_pre: pre.q,
                    q_via: Vec::new(),
                    via_targets: Vec::new(),
                    q_touch: touch.q,
                    target: touch_target,
                    ik_pos_error_m: touch.pos_error_m,
                });
            }
        }
    }
    best
}
