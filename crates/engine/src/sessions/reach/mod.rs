//! The reach session, the smoke test of robot, scene and kinematics: for each object the
//! base is placed in front of the handle, the robot's own arm chain (mantis-math) is solved
//! for a pre-grasp and a touch pose, the joint targets are commanded and the simulation
//! runs until the arm settles; then the simulated tool frame is compared with the handle.
//! `trials` sweeps run with seeds `seed`, `seed + 1`, …, the scene put back in between.
//!
//! By concept: [`geometry`] (which way a handle faces, where a base stands), [`arm`] (the
//! arm models and their inverse kinematics), [`handle`] (the handle as seen in a state),
//! [`plan`], [`placement`] and [`hook`] (how to stand and touch: grippers, J hooks),
//! [`approach`] (carrying a plan out on the simulation), [`report`] (what the session
//! reports and models).

pub(crate) mod approach;
pub(crate) mod arm;
pub(crate) mod geometry;
pub(crate) mod handle;
pub(crate) mod hook;
pub(crate) mod placement;
pub(crate) mod plan;
pub(crate) mod report;

use std::collections::HashMap;
use std::sync::Mutex;

use mantis_backends::api::{ObjectInfo, RobotState};
use mantis_robot::Robot;
use nalgebra::{Isometry3, Vector3};

use self::approach::{CHUNK_S, Runner, execute_plan};
use self::arm::{ArmModel, arm_models, chain_q};
use self::handle::{HandleView, NEIGHBOUR_RADIUS_M, distance, neighbours};
use self::hook::HOOK_ATTEMPTS;
use self::placement::plan_reach;
use self::report::{HandleModel, REACHED_TOLERANCE_M, ReachObject, ReachReport, ReachTrial};
use crate::motion::{ee_pose, world_from_base, world_from_planar_base};
use crate::plugin::{BoxFuture, SessionPlugin};
use crate::report::{ObjectModel, SessionReport};
use crate::session::{SessionCtx, SessionEnd, lock};

/// The reach plug-in of one session: the handles found so far are its models.
#[derive(Default)]
pub(crate) struct Reach {
    handles: Mutex<Vec<HandleModel>>,
}

impl SessionPlugin for Reach {
    fn ends_by_itself(&self) -> bool {
        true
    }

    fn run<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        robot: &'a dyn Robot,
    ) -> BoxFuture<'a, Result<SessionReport, SessionEnd>> {
        Box::pin(async move { self.sweeps(ctx, robot).await.map(SessionReport::Reach) })
    }

    fn models(&self) -> Vec<ObjectModel> {
        lock(&self.handles)
            .iter()
            .cloned()
            .map(ObjectModel::Handle)
            .collect()
    }
}

impl Reach {
    /// Keeps the latest sight of each handle (by object), in the order first seen.
    fn note_handle(&self, model: HandleModel) {
        let mut handles = lock(&self.handles);
        match handles.iter_mut().find(|h| h.object == model.object) {
            Some(h) => *h = model,
            None => handles.push(model),
        }
    }

    /// Adds the outcome of an attempt to the handle it was made on.
    fn note_outcome(&self, r: &ReachObject) {
        if let Some(h) = lock(&self.handles)
            .iter_mut()
            .find(|h| h.object == r.object)
        {
            h.reached = Some(r.reached);
            h.distance_m = Some(r.distance_m);
        }
    }

    async fn sweeps(&self, ctx: &SessionCtx, robot: &dyn Robot) -> Result<ReachReport, SessionEnd> {
        let d = robot.description().clone();
        let arms = arm_models(&d)?;
        let objects: Vec<ObjectInfo> = d
            .objects
            .iter()
            .filter(|o| ctx.spec.object.as_ref().is_none_or(|n| *n == o.name))
            .cloned()
            .collect();
        let mut runner = Runner::new(ctx, robot, d.clone());
        let start = runner.step(CHUNK_S).await?;
        // A hook reaches with the torso where it is (see `ArmModel::with_lift_fixed`).
        let arms: Vec<ArmModel> = arms
            .into_iter()
            .map(|a| {
                if a.tool == "hook" {
                    a.with_lift_fixed(&chain_q(&a, &start))
                } else {
                    a
                }
            })
            .collect();
        let home_q: HashMap<String, Vec<f64>> = arms
            .iter()
            .map(|a| (a.arm.clone(), chain_q(a, &start)))
            .collect();
        // base_link relative to the planar base pose (its height above the floor).
        let base_link_offset =
            world_from_planar_base(&start.base).inverse() * world_from_base(&start);
        model_check(ctx, &arms, &start, &base_link_offset);

        let seeds: Vec<u64> = ctx.spec.trial_seeds().collect();
        let steps = (seeds.len() * objects.len()).max(1) as f64;
        let mut trials = Vec::new();
        for (t, &seed) in seeds.iter().enumerate() {
            if t > 0 {
                runner.restore(&start).await?;
                ctx.log_line(format!("trial {} of {} (seed {seed})", t + 1, seeds.len()));
            }
            runner.seed = seed;
            let mut results = Vec::new();
            for (k, obj) in objects.iter().enumerate() {
                ctx.set_progress(
                    (t * objects.len() + k) as f64 / steps,
                    Some(format!("reaching {}", obj.name)),
                );
                if let Some(seen) = ctx.latest_state() {
                    self.note_handle(HandleView::of(&d, &seen, obj).model(&obj.name));
                }
                let r = reach_object(&mut runner, &arms, &home_q, &base_link_offset, obj).await?;
                ctx.log_line(format!(
                    "{}: {} ({:.4} m{})",
                    obj.name,
                    if r.reached { "reached" } else { "NOT reached" },
                    r.distance_m,
                    r.note
                        .as_ref()
                        .map(|n| format!(", {n}"))
                        .unwrap_or_default()
                ));
                self.note_outcome(&r);
                results.push(r);
            }
            trials.push(ReachTrial {
                seed,
                reached_count: results.iter().filter(|r| r.reached).count(),
                objects: results,
            });
        }
        Ok(ReachReport::from_trials(&d.robot, &d.scene, trials))
    }
}

/// Logs how far the arm chains' forward kinematics are from the simulated tool frames:
/// the robot's own model and the simulation should agree before anything is reached.
fn model_check(
    ctx: &SessionCtx,
    arms: &[ArmModel],
    state: &RobotState,
    base_link_offset: &Isometry3<f64>,
) {
    let world_from_base = world_from_planar_base(&state.base) * base_link_offset;
    for arm in arms {
        let q = chain_q(arm, state);
        let (Ok(b_t), Some(sim)) = (arm.chain.fk(&q), ee_pose(state, &arm.arm)) else {
            continue;
        };
        let err =
            ((world_from_base * b_t).translation.vector - Vector3::from(sim.position_m)).norm();
        ctx.log_line(format!(
            "{}: model vs simulation tool frame {:.4} m",
            arm.arm, err
        ));
    }
}

/// Tries each arm (a hook several times) on one object and keeps the closest attempt; the
/// first that reaches ends the search.
async fn reach_object(
    r: &mut Runner<'_>,
    arms: &[ArmModel],
    home_q: &HashMap<String, Vec<f64>>,
    base_link_offset: &Isometry3<f64>,
    obj: &ObjectInfo,
) -> Result<ReachObject, SessionEnd> {
    let mut best: Option<ReachObject> = None;
    let mut state = r.step(CHUNK_S).await?;
    for arm in arms {
        r.tuck_idle_arms(arm, arms).await?;
        // A hook may clip a free-running part (a sliding door) on its way in: the next
        // attempt plans again from where the handle is now, with the next way of hooking.
        let attempts = if arm.tool == "hook" { HOOK_ATTEMPTS } else { 1 };
        for attempt in 0..attempts {
            if attempt > 0 {
                state = r.step(CHUNK_S).await?;
            }
            let handle = HandleView::of(&r.d, &state, obj);
            // Every attempt starts from the arm's home configuration.
            let home = &home_q[&arm.arm];
            let mut seeded = (*state).clone();
            for (k, &i) in arm.joint_index.iter().enumerate() {
                seeded.q[i] = home[k];
            }
            let Some(plan) = plan_reach(
                arm,
                &seeded,
                base_link_offset,
                &handle.world_from_handle,
                &handle.outward,
                handle.bar_axis,
                None,
                &neighbours(&r.d, &state, obj, NEIGHBOUR_RADIUS_M, Vector3::zeros),
                attempt,
                r.seed,
            ) else {
                break;
            };
            let (distance_m, ik_err) = execute_plan(r, arm, &plan, obj).await?;
            let reached = distance_m <= REACHED_TOLERANCE_M;
            let note = if reached {
                None
            } else if plan.ik_pos_error_m > 1e-3 {
                Some(format!(
                    "the arm's own model cannot reach the handle (IK residual {:.3} m)",
                    plan.ik_pos_error_m
                ))
            } else {
                Some(format!(
                    "IK solved; the tool stopped {distance_m:.3} m from the handle site (in contact with the handle or the scene)"
                ))
            };
            let attempt = ReachObject {
                object: obj.name.clone(),
                reached,
                distance_m,
                arm: Some(plan.arm.clone()),
                approach: Some(plan.approach),
                base: Some(plan.base),
                ik_pos_error_m: Some(ik_err),
                outward: Some([handle.outward.x, handle.outward.y]),
                note,
            };
            if reached {
                return Ok(attempt);
            }
            if distance_m < best.as_ref().map_or(f64::INFINITY, |b| b.distance_m) {
                best = Some(attempt);
            }
        }
    }
    Ok(best.unwrap_or_else(|| ReachObject {
        object: obj.name.clone(),
        reached: false,
        distance_m: distance(&state, &arms[0].arm, obj).0,
        arm: None,
        approach: None,
        base: None,
        ik_pos_error_m: None,
        outward: None,
        note: Some("no base placement lets any arm's own model reach the handle".into()),
    }))
}
