//! The reach session (the smoke test of robot, scene and kinematics): for each object the
//! base is placed in front of the handle, the robot's own arm chain (mantis-math) is solved
//! for a pre-grasp and a touch pose, the joint targets are commanded and the simulation
//! runs until the arm settles; then the simulated tool frame is compared with the handle.

use std::collections::HashMap;

use mantis_backends::SimHandle;
use mantis_backends::api::{BasePose, ObjectInfo, RobotDescription, RobotState};
use mantis_math::{IkConfig, IkError, IkSolution, IkTarget, KinematicChain};
use nalgebra::{Isometry3, Point3, Unit, Vector3};
use serde_json::json;

use crate::engine::ee_pose;
use crate::plan::{self, PlacedGeom};
use crate::sensors::SensorLogger;
use crate::session::{SessionCtx, SessionEnd};
use crate::viz::StateLogger;

/// Touching means the tool frame is this close to the handle site.
pub const REACHED_TOLERANCE_M: f64 = 0.02;
/// The pre-grasp pose stands this far back from the handle along the approach.
const PRE_GRASP_BACK_OFF_M: f64 = 0.12;
/// Bounded settling of each commanded motion, simulated seconds.
const SETTLE_MAX_S: f64 = 3.0;
const SETTLE_MIN_S: f64 = 0.3;
/// Settled when no arm joint moves faster than this (rad/s or m/s).
const SETTLE_QD: f64 = 0.01;
/// Stepping chunk while settling (telemetry gets >= 30 Hz of simulated time).
const CHUNK_S: f64 = 1.0 / 30.0;
/// While the base moves, the tool waits this far ahead of the base centre (metres).
const RETRACT_AHEAD_M: f64 = 0.35;
/// Joint speeds of the commanded ramps (rad/s, m/s): position servos given a step would
/// swing the arm hard enough to shove the base.
/// Retract back-offs from the handle to try, metres (NaN: the one that puts the tool
/// `RETRACT_AHEAD_M` ahead of the base centre).
const RETRACT_BACK_OFFS_M: [f64; 4] = [f64::NAN, 0.30, 0.25, 0.20];
const RAMP_SPEED_REVOLUTE: f64 = 0.8;
const RAMP_SPEED_PRISMATIC: f64 = 0.1;
/// Closed-loop corrections of the touch target by the measured tool error.
const CORRECTIONS: usize = 3;

/// How the tool is asked to meet the handle.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Approach {
    /// Full pose: approach axis into the handle, fingers closing across the bar.
    Pose,
    /// Approach axis only; roll about it is free.
    Axis,
    /// A J hook: full pose with the bar across the hook's plane, entering the cradle over
    /// the lip (see [`hook_poses`]).
    Hook,
}

/// One way of standing and touching that the arm's own model can reach.
struct Plan {
    arm: String,
    base: BasePose,
    world_from_base: Isometry3<f64>,
    approach: Approach,
    /// Tool pulled back towards the base (same orientation): safe while the base is moved.
    q_retract: Vec<f64>,
    q_pre: Vec<f64>,
    /// Waypoints between pre-grasp and touch (a hook's way over its lip), in order.
    q_via: Vec<Vec<f64>>,
    q_touch: Vec<f64>,
    /// The chain's touch target in the base frame, kept for corrections.
    target: IkTarget,
    ik_pos_error_m: f64,
}

struct ArmModel {
    arm: String,
    tool: String,
    chain: KinematicChain,
    /// Index into `RobotDescription::joints` of each chain joint.
    joint_index: Vec<usize>,
}

fn arm_models(d: &RobotDescription) -> Result<Vec<ArmModel>, SessionEnd> {
    let chains = mantis_math::robots::arms(&d.robot).unwrap_or_default();
    let mut out = Vec::new();
    // Hooks first (Cody's right arm carries the hook that operates handles), then the
    // description's order.
    let mut ees: Vec<_> = d.end_effectors.iter().collect();
    ees.sort_by_key(|e| if e.tool == "hook" { 0 } else { 1 });
    for ee in ees {
        let Some((_, chain)) = chains.iter().find(|(a, _)| *a == ee.arm) else {
            continue;
        };
        let mut joint_index = Vec::new();
        for j in &chain.joints {
            let Some(i) = d.joints.iter().position(|dj| dj.name == j.name) else {
                return Err(SessionEnd::Failed(crate::EngineError::InvalidArgument {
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
        return Err(SessionEnd::Failed(crate::EngineError::InvalidArgument {
            field: "robot".into(),
            reason: format!("{} has no arm with a kinematic model", d.robot),
        }));
    }
    Ok(out)
}

fn chain_q(arm: &ArmModel, state: &RobotState) -> Vec<f64> {
    let mut q: Vec<f64> = arm.joint_index.iter().map(|&i| state.q[i]).collect();
    arm.chain.clamp_to_limits(&mut q);
    q
}

fn targets(arm: &ArmModel, q: &[f64]) -> Vec<(String, f64)> {
    arm.chain
        .joints
        .iter()
        .zip(q)
        .map(|(j, q)| (j.name.clone(), *q))
        .collect()
}

fn body_pose(state: &RobotState, body: &str) -> Option<Isometry3<f64>> {
    state
        .world_from_bodies
        .iter()
        .chain(state.world_from_links.iter())
        .find(|(b, _)| b == body)
        .map(|(_, p)| p.to_isometry())
}

/// The object's primitives placed in the world (its own body and bodies named after it).
fn object_geoms(d: &RobotDescription, state: &RobotState, object: &str) -> Vec<PlacedGeom> {
    let prefix = format!("{object}_");
    d.geoms
        .iter()
        .filter(|g| g.body == object || g.body.starts_with(&prefix))
        .filter_map(|g| {
            let w_b = body_pose(state, &g.body)?;
            Some(PlacedGeom {
                world_from_geom: w_b * g.body_from_geom.to_isometry(),
                shape: g.shape,
                size_m: g.size_m,
            })
        })
        .collect()
}

/// The bar axis of the handle: the long axis of the object's primitive nearest the handle
/// site, if that primitive is clearly elongated (a bar, not a panel).
fn handle_bar_axis(handle: &Point3<f64>, geoms: &[PlacedGeom]) -> Option<Vector3<f64>> {
    let nearest = geoms.iter().min_by(|a, b| {
        let da = (Point3::from(a.world_from_geom.translation.vector) - handle).norm();
        let db = (Point3::from(b.world_from_geom.translation.vector) - handle).norm();
        da.total_cmp(&db)
    })?;
    let mut h: Vec<f64> = nearest.half_extents_m().iter().copied().collect();
    h.sort_by(f64::total_cmp);
    (h[2] > 2.5 * h[1]).then(|| nearest.long_axis())
}

fn handle_now(state: &RobotState, obj: &ObjectInfo) -> Isometry3<f64> {
    state
        .objects
        .iter()
        .find(|o| o.name == obj.name)
        .map(|o| o.world_from_handle.to_isometry())
        .unwrap_or_else(|| obj.world_from_handle.to_isometry())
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

fn solve(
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

fn ik_target(approach: Approach, base_from_tool: &Isometry3<f64>) -> IkTarget {
    match approach {
        Approach::Pose | Approach::Hook => IkTarget::Pose(*base_from_tool),
        Approach::Axis => IkTarget::PositionAxis {
            position: base_from_tool.translation.vector,
            tool_axis: Vector3::x_axis(),
            direction: Unit::new_normalize(base_from_tool.rotation * Vector3::x()),
        },
    }
}

/// Where the bar sits relative to the hook's cradle before it drops in: this far towards
/// the wrist (above the lip's top, clear of the crank), metres.
const HOOK_ABOVE_LIP_M: [f64; 2] = [0.045, 0.035];
/// Sideways clearance of the lip from the bar before the hook slides under it, metres.
const HOOK_LIP_CLEAR_M: f64 = 0.07;
/// Shaft tilts towards the panel to try, radians: 0 lays the shaft along the panel (the lip
/// then needs the least room behind the bar), larger angles keep the forearm off the panel.
const HOOK_TILTS_RAD: [f64; 7] = [0.785, 1.047, 0.262, 0.12, 0.0, 0.524, 1.309];
/// Hook plans tried per object (each a different base, side or tilt).
const HOOK_ATTEMPTS: usize = 4;

/// World poses of a hook's tool frame (`r_hook_tip`: x along the shaft, z from shaft to
/// lip, origin in the cradle) that hook a bar along `bar` on a panel facing away from
/// `into`: returns (pre-grasp, [beside the bar, under it], touch). The bar lies along the
/// tool's y, so it crosses the hook's plane; the lip passes between bar and panel.
fn hook_poses(
    handle: &Point3<f64>,
    into: &Vector3<f64>,
    bar: &Vector3<f64>,
    tilt_rad: f64,
    above_lip_m: f64,
) -> Option<(Isometry3<f64>, [Isometry3<f64>; 2], Isometry3<f64>)> {
    // The bar and the approach must be perpendicular for the hook's plane to exist.
    let into = (into - bar * bar.dot(into)).try_normalize(1e-6)?;
    let along_panel = bar.cross(&into);
    let x = along_panel * tilt_rad.cos() + into * tilt_rad.sin();
    let y = *bar;
    let z = x.cross(&y);
    let rot = nalgebra::UnitQuaternion::from_rotation_matrix(
        &nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]),
    );
    let at = |p: Vector3<f64>| Isometry3::from_parts(nalgebra::Translation3::from(p), rot);
    let touch = handle.coords;
    let under = touch + x * above_lip_m;
    let beside = under - z * HOOK_LIP_CLEAR_M;
    let pre = beside - into * PRE_GRASP_BACK_OFF_M;
    Some((at(pre), [at(beside), at(under)], at(touch)))
}

/// Base placements and hook orientations for a hook arm, first plan whose pre-grasp,
/// waypoints and touch all solve on the arm's own chain.
#[allow(clippy::too_many_arguments)]
fn plan_hook(
    arm: &ArmModel,
    q_home: &[f64],
    base_link_offset: &Isometry3<f64>,
    handle_p: &Point3<f64>,
    outward: &Vector3<f64>,
    bar: &Vector3<f64>,
    aheads: &[f64],
    laterals: &[f64],
    skip: usize,
    seed: u64,
) -> Option<Plan> {
    let into = -outward;
    let mut best: Option<Plan> = None;
    let mut feasible = 0;
    for &ahead in aheads {
        for &left in laterals {
            let base = plan::base_pose_facing(handle_p, outward, ahead, left);
            let world_from_base = plan::world_from_base(&base) * base_link_offset;
            let inv = world_from_base.inverse();
            let shoulder =
                world_from_base * Point3::from(arm.chain.fk_all(q_home)[0].translation.vector);
            // The shaft points away from the shoulder first: the wrist then stays on the
            // robot's side of the bar.
            let mut signs = [1.0, -1.0];
            if let Some((_, _, t)) =
                hook_poses(handle_p, &into, bar, HOOK_TILTS_RAD[0], HOOK_ABOVE_LIP_M[0])
            {
                let x = t.rotation * Vector3::x();
                if x.dot(&(handle_p - shoulder)) < 0.0 {
                    signs = [-1.0, 1.0];
                }
            }
            for sign in signs {
                for (&tilt, &above) in HOOK_TILTS_RAD
                    .iter()
                    .flat_map(|t| HOOK_ABOVE_LIP_M.iter().map(move |a| (t, a)))
                {
                    let Some((pre, vias, touch)) =
                        hook_poses(handle_p, &into, &(bar * sign), tilt, above)
                    else {
                        continue;
                    };
                    let Ok(pre_sol) = solve(&arm.chain, &IkTarget::Pose(inv * pre), q_home, seed)
                    else {
                        continue;
                    };
                    let mut q = pre_sol.q.clone();
                    let mut q_via = Vec::new();
                    let mut ok = true;
                    for via in &vias {
                        match solve(&arm.chain, &IkTarget::Pose(inv * via), &q, seed) {
                            Ok(s) => {
                                q = s.q.clone();
                                q_via.push(s.q);
                            }
                            Err(_) => {
                                ok = false;
                                break;
                            }
                        }
                    }
                    if !ok {
                        continue;
                    }
                    let q_retract = RETRACT_BACK_OFFS_M
                        .iter()
                        .map(|&back| {
                            if back.is_nan() {
                                ahead - RETRACT_AHEAD_M
                            } else {
                                back
                            }
                        })
                        .filter(|&back| back > 0.0)
                        .find_map(|back| {
                            let mut w_r = pre;
                            w_r.translation.vector -= into * back;
                            solve(&arm.chain, &IkTarget::Pose(inv * w_r), &pre_sol.q, seed).ok()
                        })
                        .map(|s| s.q)
                        .unwrap_or_else(|| pre_sol.q.clone());
                    let target = IkTarget::Pose(inv * touch);
                    let (touch_q, err, solved) = match solve(&arm.chain, &target, &q, seed) {
                        Ok(t) => (t.q, t.pos_error_m, true),
                        Err(t) => (t.q, t.pos_error_m, false),
                    };
                    let plan = Plan {
                        arm: arm.arm.clone(),
                        base,
                        world_from_base,
                        approach: Approach::Hook,
                        q_retract,
                        q_pre: pre_sol.q,
                        q_via,
                        q_touch: touch_q,
                        target,
                        ik_pos_error_m: err,
                    };
                    if solved {
                        if feasible == skip {
                            return Some(plan);
                        }
                        feasible += 1;
                        continue;
                    }
                    if best.as_ref().is_none_or(|b| err < b.ik_pos_error_m) {
                        best = Some(plan);
                    }
                }
            }
        }
    }
    // The closest unsolved plan is offered once, as a last resort.
    if feasible == skip { best } else { None }
}

/// Searches base placements and approach styles in a fixed order and returns the first
/// plan whose pre-grasp and touch both solve on the arm's own chain.
#[allow(clippy::too_many_arguments)]
fn plan_reach(
    arm: &ArmModel,
    state: &RobotState,
    base_link_offset: &Isometry3<f64>,
    handle: &Isometry3<f64>,
    outward: &Vector3<f64>,
    bar_axis: Option<Vector3<f64>>,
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
        .map(|i| frames[i].translation.y)
        .unwrap_or(0.0);
    let into = -outward;
    let up = bar_axis.unwrap_or_else(Vector3::z);
    let up = if up.dot(&Vector3::z()) < 0.0 { -up } else { up };
    let aheads = [0.55, 0.65, 0.45, 0.75, 0.35, 0.85, 0.95, 1.05];
    let laterals = [shoulder_y, shoulder_y * 0.5, shoulder_y * 1.6, 0.0];
    if arm.tool == "hook" {
        // The shoulder's sideways offset: the widest of the first frames (Cody's torso
        // frame sits on the body axis, the shoulder one joint further out).
        let shoulder_y = frames
            .iter()
            .take(3)
            .map(|f| f.translation.y)
            .fold(0.0, |a: f64, y| if y.abs() > a.abs() { y } else { a });
        let laterals = [0.0, shoulder_y * 0.5, shoulder_y, -shoulder_y * 0.5];
        return plan_hook(
            arm,
            &q_home,
            base_link_offset,
            &handle_p,
            outward,
            &up,
            &aheads,
            &laterals,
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
                let base = plan::base_pose_facing(&handle_p, outward, ahead, left);
                let world_from_base = plan::world_from_base(&base) * base_link_offset;
                let world_from_touch = plan::tool_pose_toward(&handle_p, &into, &up, 0.0);
                let world_from_pre =
                    plan::tool_pose_toward(&handle_p, &into, &up, PRE_GRASP_BACK_OFF_M);
                let inv = world_from_base.inverse();
                let pre_target = ik_target(approach, &(inv * world_from_pre));
                let Ok(pre) = solve(&arm.chain, &pre_target, &q_home, seed) else {
                    continue;
                };
                // The farthest pulled-back pose the arm can hold; the base moves with it.
                let q_retract = RETRACT_BACK_OFFS_M
                    .iter()
                    .map(|&back| {
                        if back.is_nan() {
                            ahead - RETRACT_AHEAD_M
                        } else {
                            back
                        }
                    })
                    .filter(|&back| back > PRE_GRASP_BACK_OFF_M)
                    .find_map(|back| {
                        let w_r = plan::tool_pose_toward(&handle_p, &into, &up, back);
                        solve(&arm.chain, &ik_target(approach, &(inv * w_r)), &pre.q, seed).ok()
                    })
                    .map(|s| s.q)
                    .unwrap_or_else(|| pre.q.clone());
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
                    q_touch: touch.q,
                    target: touch_target,
                    ik_pos_error_m: touch.pos_error_m,
                });
            }
        }
    }
    best
}

struct Runner<'a> {
    ctx: &'a SessionCtx,
    sim: &'a SimHandle,
    d: RobotDescription,
    logger: StateLogger,
    sensors: SensorLogger,
}

impl Runner<'_> {
    async fn step(&mut self, duration_s: f64) -> Result<std::sync::Arc<RobotState>, SessionEnd> {
        self.ctx.checkpoint().await?;
        let s = self.sim.step(duration_s).wait_async().await?;
        let s = self.ctx.publish_state(s, true);
        self.logger
            .maybe_log(&self.ctx.telemetry, &self.d, &s, false, duration_s);
        self.sensors
            .tick(self.ctx, self.sim, &self.d, s.sim_time_s)
            .await?;
        Ok(s)
    }

    /// Steps until the arm's joints stop moving (bounded).
    async fn settle(&mut self, arm: &ArmModel) -> Result<std::sync::Arc<RobotState>, SessionEnd> {
        let mut t = 0.0;
        loop {
            let s = self.step(CHUNK_S).await?;
            t += CHUNK_S;
            let moving = arm
                .joint_index
                .iter()
                .map(|&i| s.qd[i].abs())
                .fold(0.0, f64::max);
            if (t >= SETTLE_MIN_S && moving < SETTLE_QD) || t >= SETTLE_MAX_S {
                return Ok(s);
            }
        }
    }

    async fn command(&mut self, arm: &ArmModel, q: &[f64]) -> Result<(), SessionEnd> {
        self.ctx.checkpoint().await?;
        let _gate = self.ctx.motion_gate.lock().await;
        self.sim
            .set_joint_targets(targets(arm, q))
            .wait_async()
            .await?;
        Ok(())
    }

    /// Ramps the joint targets from the current configuration to `q` at bounded joint
    /// speeds, then settles.
    async fn move_to(
        &mut self,
        arm: &ArmModel,
        q: &[f64],
    ) -> Result<std::sync::Arc<RobotState>, SessionEnd> {
        let start = match self.ctx.latest_state() {
            Some(s) => chain_q(arm, &s),
            None => q.to_vec(),
        };
        let duration_s = arm
            .chain
            .joints
            .iter()
            .zip(start.iter().zip(q))
            .map(|(j, (a, b))| {
                let speed = match j.kind {
                    mantis_math::JointKind::Revolute => RAMP_SPEED_REVOLUTE,
                    mantis_math::JointKind::Prismatic => RAMP_SPEED_PRISMATIC,
                };
                (b - a).abs() / speed
            })
            .fold(0.1, f64::max);
        let n = (duration_s / CHUNK_S).ceil() as usize;
        for k in 1..=n {
            let s = k as f64 / n as f64;
            // Smoothstep: zero velocity at both ends.
            let w = s * s * (3.0 - 2.0 * s);
            let qk: Vec<f64> = start.iter().zip(q).map(|(a, b)| a + (b - a) * w).collect();
            self.command(arm, &qk).await?;
            self.step(CHUNK_S).await?;
        }
        self.settle(arm).await
    }

    async fn place_base(&mut self, base: BasePose) -> Result<(), SessionEnd> {
        self.ctx.checkpoint().await?;
        let _gate = self.ctx.motion_gate.lock().await;
        self.sim
            .set_base_velocity(0.0, 0.0, 0.0)
            .wait_async()
            .await?;
        self.sim.set_base_pose(base).wait_async().await?;
        Ok(())
    }
}

fn distance(state: &RobotState, arm: &str, obj: &ObjectInfo) -> (f64, Vector3<f64>) {
    let handle = handle_now(state, obj).translation.vector;
    match ee_pose(state, arm) {
        Some(p) => {
            let e = handle - Vector3::from(p.position_m);
            (e.norm(), e)
        }
        None => (f64::INFINITY, Vector3::zeros()),
    }
}

pub(crate) async fn run(
    ctx: &SessionCtx,
    sim: &SimHandle,
) -> Result<serde_json::Value, SessionEnd> {
    let d = sim.description().clone();
    let arms = arm_models(&d)?;
    let objects: Vec<ObjectInfo> = d
        .objects
        .iter()
        .filter(|o| ctx.spec.object.as_ref().is_none_or(|n| *n == o.name))
        .cloned()
        .collect();
    let mut runner = Runner {
        ctx,
        sim,
        d: d.clone(),
        logger: StateLogger::new(CHUNK_S, &ctx.id),
        sensors: SensorLogger::new(&ctx.id),
    };
    let start = runner.step(CHUNK_S).await?;
    let home_q: HashMap<String, Vec<f64>> = arms
        .iter()
        .map(|a| (a.arm.clone(), chain_q(a, &start)))
        .collect();
    // base_link relative to the planar base pose (its height above the floor).
    let base_link_offset =
        plan::world_from_base(&start.base).inverse() * crate::teleop::world_from_base(&start);
    model_check(ctx, &arms, &start, &base_link_offset);

    let mut results = Vec::new();
    for (k, obj) in objects.iter().enumerate() {
        ctx.set_progress(
            k as f64 / objects.len().max(1) as f64,
            Some(format!("reaching {}", obj.name)),
        );
        let r = reach_object(&mut runner, &arms, &home_q, &base_link_offset, obj).await?;
        ctx.log_line(format!(
            "{}: {} ({:.4} m{})",
            obj.name,
            if r["reached"] == true {
                "reached"
            } else {
                "NOT reached"
            },
            r["distance_m"].as_f64().unwrap_or(f64::NAN),
            r["note"]
                .as_str()
                .map(|n| format!(", {n}"))
                .unwrap_or_default()
        ));
        results.push(r);
    }
    let reached = results.iter().filter(|r| r["reached"] == true).count();
    Ok(json!({
        "kind": "reach",
        "robot": d.robot,
        "scene": d.scene,
        "objects": results,
        "reached_count": reached,
        "total": objects.len(),
        "tolerance_m": REACHED_TOLERANCE_M,
    }))
}

/// Logs how far the arm chains' forward kinematics are from the simulated tool frames:
/// the robot's own model and the simulation should agree before anything is reached.
fn model_check(
    ctx: &SessionCtx,
    arms: &[ArmModel],
    state: &RobotState,
    base_link_offset: &Isometry3<f64>,
) {
    let world_from_base = plan::world_from_base(&state.base) * base_link_offset;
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

async fn reach_object(
    r: &mut Runner<'_>,
    arms: &[ArmModel],
    home_q: &HashMap<String, Vec<f64>>,
    base_link_offset: &Isometry3<f64>,
    obj: &ObjectInfo,
) -> Result<serde_json::Value, SessionEnd> {
    let mut best: Option<serde_json::Value> = None;
    let mut best_distance = f64::INFINITY;
    let mut state = r.step(CHUNK_S).await?;
    for arm in arms {
        // A hook may clip a free-running part (a sliding door) on its way in: the next
        // attempt plans again from where the handle is now, with the next way of hooking.
        let attempts = if arm.tool == "hook" { HOOK_ATTEMPTS } else { 1 };
        for attempt in 0..attempts {
            if attempt > 0 {
                state = r.step(CHUNK_S).await?;
            }
            let handle = handle_now(&state, obj);
            let handle_p = Point3::from(handle.translation.vector);
            let geoms = object_geoms(&r.d, &state, &obj.name);
            let outward = plan::outward_direction(&handle_p, &geoms)
                .or_else(|| plan::horizontal(&(handle.rotation * Vector3::x())))
                .unwrap_or_else(|| -Vector3::x());
            let bar = handle_bar_axis(&handle_p, &geoms);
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
                &handle,
                &outward,
                bar,
                attempt,
                r.ctx.spec.seed,
            ) else {
                break;
            };
            let (distance_m, ik_err) = execute_plan(r, arm, &plan, obj).await?;
            let reached = distance_m <= REACHED_TOLERANCE_M;
            let mut v = json!({
                "object": obj.name,
                "reached": reached,
                "distance_m": distance_m,
                "arm": plan.arm,
                "approach": format!("{:?}", plan.approach).to_lowercase(),
                "base": {"x_m": plan.base.x_m, "y_m": plan.base.y_m, "yaw_rad": plan.base.yaw_rad},
                "ik_pos_error_m": ik_err,
                "outward": [outward.x, outward.y],
            });
            if !reached && plan.ik_pos_error_m > 1e-3 {
                v["note"] = json!(format!(
                    "the arm's own model cannot reach the handle (IK residual {:.3} m)",
                    plan.ik_pos_error_m
                ));
            } else if !reached {
                v["note"] = json!(format!(
                    "IK solved; the tool stopped {distance_m:.3} m from the handle site (in contact with the handle or the scene)"
                ));
            }
            if reached {
                return Ok(v);
            }
            if distance_m < best_distance {
                best_distance = distance_m;
                best = Some(v);
            }
        }
    }
    Ok(best.unwrap_or_else(|| {
        json!({
            "object": obj.name,
            "reached": false,
            "distance_m": distance(&state, &arms[0].arm, obj).0,
            "note": "no base placement lets any arm's own model reach the handle",
        })
    }))
}

/// Places base and arm, moves through pre-grasp to touch, corrects the touch target by the
/// measured error, retracts. Returns the measured distance and the last IK residual.
async fn execute_plan(
    r: &mut Runner<'_>,
    arm: &ArmModel,
    plan: &Plan,
    obj: &ObjectInfo,
) -> Result<(f64, f64), SessionEnd> {
    // Pull the arm in where it is, move the base, then approach.
    r.move_to(arm, &plan.q_retract).await?;
    r.place_base(plan.base).await?;
    if arm.tool == "gripper" {
        // Open so the handle bar fits between the fingers; a robot without a gripper
        // actuator on this arm simply has nothing to open.
        let _ = r.sim.set_gripper(&arm.arm, 0.08).wait_async().await;
    }
    r.step(0.2).await?;
    r.move_to(arm, &plan.q_pre).await?;
    for q in &plan.q_via {
        r.move_to(arm, q).await?;
    }
    let mut state = r.move_to(arm, &plan.q_touch).await?;
    let (mut dist, _) = distance(&state, &arm.arm, obj);
    let mut ik_err = plan.ik_pos_error_m;
    let mut target = plan.target.clone();
    let mut q = plan.q_touch.clone();
    // Servo sag under gravity leaves the tool short of the model's answer: shift the
    // target by the measured error (in the base frame) and solve again.
    for _ in 0..CORRECTIONS {
        if dist <= REACHED_TOLERANCE_M * 0.5 {
            break;
        }
        let (_, err_world) = distance(&state, &arm.arm, obj);
        let err_base = plan.world_from_base.inverse().rotation * err_world;
        target = shift(&target, &err_base);
        let sol = match solve(&arm.chain, &target, &q, r.ctx.spec.seed) {
            Ok(s) | Err(s) => s,
        };
        ik_err = sol.pos_error_m;
        q = sol.q;
        state = r.move_to(arm, &q).await?;
        let (d, _) = distance(&state, &arm.arm, obj);
        if d >= dist {
            dist = dist.min(d);
            break;
        }
        dist = d;
    }
    // Back off the way it came so the next placement does not drag this object along.
    for q in plan.q_via.iter().rev() {
        r.move_to(arm, q).await?;
    }
    r.move_to(arm, &plan.q_pre).await?;
    r.move_to(arm, &plan.q_retract).await?;
    Ok((dist, ik_err))
}

fn shift(target: &IkTarget, by: &Vector3<f64>) -> IkTarget {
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
