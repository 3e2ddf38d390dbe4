//! One opening on the simulation: perceive the handle (or take the operator's), start about
//! a metre away, drive the base to a placement the arm's own model can work from (arriving
//! with odometry error), hook or grasp the handle, soften the arm, and pull by equilibrium
//! point control while the model is re-learned from the hand's trajectory; then judge the
//! trial against the scene's true joint.
//!
//! What the robot knows is kept apart from what the simulation knows: the robot's
//! observations of its hand come through its believed base pose (the planned one) and its
//! forward model; the true joint and handle serve only to referee (ending a trial whose hook
//! came visibly off the handle) and to score.

use std::sync::Arc;

use mantis_articulation::{Cluster, FitConfig, ModelKind, Observation};
use mantis_backends::api::{BasePose, JointKind, ObjectInfo, Pose, RobotState, SensorKind};
use mantis_math::IkTarget;
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

use super::Door;
use super::epc::{self, EpcConfig};
use super::learn::{self, Learned, MIN_FIT_SAMPLES, MIN_FIT_TRAVEL_M};
use super::options::DoorOptions;
use super::report::{ArticulationModel, DoorEnd, DoorFailure, DoorTrial, SUCCESS_M, SUCCESS_RAD};
use super::viz;
use crate::motion::{ee_pose, world_from_base, world_from_planar_base};
use crate::session::SessionEnd;
use crate::sessions::reach::approach::{CHUNK_S, Runner, base_command};
use crate::sessions::reach::arm::{ArmModel, chain_q, shift, solve};
use crate::sessions::reach::geometry::base_pose_facing;
use crate::sessions::reach::handle::{HandleView, NEIGHBOUR_RADIUS_M, distance, neighbours};
use crate::sessions::reach::hook::{self, HOOK_ATTEMPTS};
use crate::sessions::reach::placement::plan_reach;

/// Where the robot starts, metres in front of the handle (thesis: about 1 m).
const START_DISTANCE_M: f64 = 1.0;
/// One equilibrium point update per this much simulated time.
const PERIOD_S: f64 = 0.1;
/// Most periods of one pulling (40 s).
const MAX_PERIODS: usize = 400;
/// Stop once the learned model says the object is open this far (revolute, prismatic; a GP
/// by the hand's path length).
const GOAL_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;
const GOAL_M: f64 = 0.5;
/// The mechanism has stopped when the hand moved less than this over the last periods.
const STALL_M: f64 = 0.004;
const STALL_PERIODS: usize = 12;
/// The equilibrium point never runs further ahead of the hand than this (no wind-up).
const MAX_LEAD_M: f64 = 0.06;
/// Most the pulling direction turns per period, radians (a 0.4 m door turns 1.4° per
/// centimetre).
const MAX_DIRECTION_TURN_RAD: f64 = 0.25;
/// Nor further than this across the direction of motion (the hook term's few newtons
/// need about a centimetre of a soft arm's spring).
const MAX_SIDE_LEAD_M: f64 = 0.015;
/// Force on the hand that ends the pulling, newtons, over this many periods in a row.
const FORCE_LIMIT_N: f64 = 60.0;
const FORCE_LIMIT_PERIODS: usize = 3;
/// Above this force the equilibrium point stops advancing, newtons.
const HOLD_FORCE_N: f64 = 0.6 * FORCE_LIMIT_N;
/// The tool counts as on the handle when pulling begins within this distance of it, metres:
/// an object that then did not move resisted the pull (locked, or not articulated at all).
const HELD_M: f64 = 0.03;
/// The referee calls a slip when the tool is this far from the handle.
const SLIP_M: f64 = 0.06;
/// An object that moved less than this did not catch (radians, metres).
const CAUGHT_RAD: f64 = 0.035;
const CAUGHT_M: f64 = 0.01;
/// White noise of the hand's observed position (the forward model and encoders), metres.
const HAND_NOISE_M: f64 = 0.002;
/// Cartesian stiffness of an arm at full servo stiffness, N/m: with the deflection of the
/// hand from its equilibrium point, the force estimate of an arm without a wrist sensor.
const FULL_CARTESIAN_STIFFNESS_N_M: f64 = 4000.0;
/// The base backs away once the hand has come this much closer than at the start, metres.
const BASE_SLACK_M: f64 = 0.01;
/// At most this much per period (the arm's targets are set for the base where it was).
const MAX_BACK_PER_PERIOD_M: f64 = 0.01;
/// The base turns to keep the hand as far to the side as at the start once it has drifted
/// this far sideways, metres; at most this much per period, radians.
const LATERAL_SLACK_M: f64 = 0.03;
const MAX_TURN_PER_PERIOD_RAD: f64 = 0.02;
/// Looks again at the handle after the touch this many times at most, until the tool is
/// within the tolerance of where the handle is seen.
const TOUCH_CORRECTIONS: usize = 3;
const TOUCH_TOLERANCE_M: f64 = 0.01;
/// Most a joint's target moves per period (radians): a 1 cm step needs a few hundredths; more
/// means the chain flipped to another configuration near the edge of its workspace.
const MAX_JOINT_STEP_RAD: f64 = 0.1;
/// The hook's way off the handle: out of the cradle, off the bar, back (metres).
const HOOK_LIFT_M: f64 = 0.05;
const HOOK_ASIDE_M: f64 = 0.07;
const HOOK_BACK_M: f64 = 0.1;
/// The gripper closed to less than this holds nothing.
const GRASP_MIN_OPENING_M: f64 = 0.004;

/// A hook turns with a learned hinge when its bar lies (|bar z| below this) along the
/// hinge's axis (|cos| above this).
const HOOK_TURN_MAX_BAR_Z: f64 = 0.5;
const HOOK_TURN_MIN_AXIS_DOT: f64 = 0.9;

/// The torso lift joins the pulling once the arm alone misses the equilibrium point by
/// more than this, metres.
const LIFT_NEEDED_M: f64 = 0.005;

/// Seeds the draws of the neighbouring handles' perception error.
const NEIGHBOUR_STREAM: u64 = 0x6e65_6967_6862_6f72;

/// Heading error of the perceived initial pulling direction, degrees (σ).
const PULL_HEADING_NOISE_DEG: f64 = 10.0;

/// What a trial needs besides the object.
pub(crate) struct Setup<'a> {
    pub arm: &'a ArmModel,
    pub home_q: &'a [f64],
    pub base_link_offset: &'a Isometry3<f64>,
    pub opts: &'a DoorOptions,
    pub cfg: &'a FitConfig,
    pub priors: &'a [Cluster],
    pub seed: u64,
}

/// A trial's outcome, the trajectory its model was learned from (robot's frame) and the
/// final fit (`fit` JSON).
pub(crate) struct Opening {
    pub trial: DoorTrial,
    pub track: Vec<Observation>,
    pub fit: Option<serde_json::Value>,
}

/// How far a hook on a lying bar turns with the handle: the learned rotation from the first
/// observation to `now`, when the model turns about the bar (a flap hinged below its bar).
/// The handle's posts and panel turn with the flap, so a hook held still would meet the panel
/// with its lip as the flap tips towards the robot; turned with it, the lip stays where it went
/// in, between bar and panel. A standing bar is left alone: the hook turns with the base.
fn hook_turn(
    l: &Learned,
    bar: &Vector3<f64>,
    first: &Observation,
    now: &Observation,
) -> UnitQuaternion<f64> {
    if bar.z.abs() > HOOK_TURN_MAX_BAR_Z || l.model.kind() != ModelKind::Revolute {
        return UnitQuaternion::identity();
    }
    let model = &l.model.model;
    let q_now = model.inverse(&l.aligned(now), &l.model.noise)[0];
    let q_first = model.inverse(&l.aligned(first), &l.model.noise)[0];
    let j = model.jacobian(&[q_now]);
    let w = Vector3::new(j[0][3], j[0][4], j[0][5]);
    match w.try_normalize(1e-9) {
        Some(axis) if axis.dot(bar).abs() > HOOK_TURN_MIN_AXIS_DOT => {
            UnitQuaternion::from_scaled_axis(axis * (q_now - q_first) * w.norm())
        }
        _ => UnitQuaternion::identity(),
    }
}

fn seed_for(seed: u64, object: &str) -> u64 {
    object.bytes().fold(seed ^ 0x9e37_79b9_7f4a_7c15, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

fn gaussian(rng: &mut StdRng, sigma: f64) -> f64 {
    Normal::new(0.0, sigma.max(0.0)).map_or(0.0, |n| n.sample(rng))
}

/// The direction the handle at `handle_m` moves in when the object starts to open (its
/// joint's coordinate grows from the closed position).
fn initial_motion(obj: &ObjectInfo, handle_m: &Vector3<f64>) -> Option<Vector3<f64>> {
    let axis = Vector3::from(obj.axis_world);
    match obj.kind {
        JointKind::Prismatic => axis.try_normalize(1e-9),
        JointKind::Revolute => axis
            .cross(&(handle_m - Vector3::from(obj.anchor_world_m)))
            .try_normalize(1e-9),
    }
}

/// Base steps at most at the pre-grasp when the handle is seen out of the arm's reach.
const BASE_STEPS: usize = 2;
/// Odometry error of such a short step, per axis, as a fraction of its length.
const BASE_STEP_ERROR: f64 = 0.1;

/// `base` moved by (`dx_m`, `dy_m`) in its own frame, heading kept.
fn moved(base: &BasePose, dx_m: f64, dy_m: f64) -> BasePose {
    let (c, s) = (base.yaw_rad.cos(), base.yaw_rad.sin());
    BasePose {
        x_m: base.x_m + c * dx_m - s * dy_m,
        y_m: base.y_m + s * dx_m + c * dy_m,
        yaw_rad: base.yaw_rad,
    }
}

/// Looks the robot takes at a handle from close by, averaged.
const CLOSE_LOOKS: usize = 3;

/// Where the robot sees the handle of `obj` from close by, in its base frame (as the arm's
/// chain has it): relative to its own body, so the base's odometry error does not enter;
/// [`CLOSE_LOOKS`] looks with perception error `sigma_m` per axis, averaged.
fn handle_from_base(
    d: &mantis_backends::api::RobotDescription,
    state: &RobotState,
    obj: &ObjectInfo,
    rng: &mut StdRng,
    sigma_m: f64,
) -> Vector3<f64> {
    let handle = HandleView::of(d, state, obj)
        .world_from_handle
        .translation
        .vector;
    let noise = (0..CLOSE_LOOKS).fold(Vector3::zeros(), |sum, _| {
        sum + Vector3::from_fn(|_, _| gaussian(rng, sigma_m))
    }) / CLOSE_LOOKS as f64;
    (world_from_base(state).inverse() * Point3::from(handle + noise)).coords
}

fn object_q(state: &RobotState, name: &str) -> f64 {
    state
        .objects
        .iter()
        .find(|o| o.name == name)
        .map_or(0.0, |o| o.q)
}

/// Opens `obj` once; `Err` only when the session ends (stop, e-stop, a dead simulation).
pub(crate) async fn open_object(
    door: &Door,
    r: &mut Runner<'_>,
    s: &Setup<'_>,
    obj: &ObjectInfo,
) -> Result<Opening, SessionEnd> {
    let mut rng = StdRng::seed_from_u64(seed_for(s.seed, &obj.name));
    let arm = s.arm;
    r.base_hold = None;
    let state = r.step(CHUNK_S).await?;
    let t_start = state.sim_time_s;
    let view = HandleView::of(&r.d, &state, obj);
    let true_handle = view.world_from_handle.translation.vector;
    // What the robot is told or perceives.
    let seen = s.opts.handle_m.map_or_else(
        || true_handle + Vector3::from_fn(|_, _| gaussian(&mut rng, s.opts.handle_noise_m)),
        Vector3::from,
    );
    // The way the handle starts to move: the operator's, else what a perception system
    // makes of the mechanism, off by a heading error. The base faces the panel either way.
    let pull = s
        .opts
        .pull_direction
        .map(Vector3::from)
        .and_then(|d| d.try_normalize(1e-9))
        .unwrap_or_else(|| {
            let heading_error = gaussian(&mut rng, PULL_HEADING_NOISE_DEG.to_radians());
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading_error)
                * initial_motion(obj, &true_handle).unwrap_or(view.outward)
        });
    let outward = view.outward;
    let mut perceived = view.world_from_handle;
    perceived.translation = Translation3::from(seen);

    door.publish(live(obj, "approach", None, 0, 0.0));
    let mut trial = DoorTrial {
        object: obj.name.clone(),
        seed: s.seed,
        opened_unit: if obj.kind == JointKind::Revolute {
            "rad"
        } else {
            "m"
        }
        .into(),
        arm: Some(arm.arm.clone()),
        ..DoorTrial::default()
    };
    let wall_start = std::time::Instant::now();

    // Start about a metre in front of the handle, arm at home.
    r.move_to(arm, s.home_q).await?;
    r.place_base(base_pose_facing(
        &Point3::from(seen),
        &outward,
        START_DISTANCE_M,
        0.0,
    ))
    .await?;
    let state = r.step(CHUNK_S).await?;

    // A placement whose poses the arm's own chain solves (hooks try several ways).
    let mut seeded = (*state).clone();
    for (k, &i) in arm.joint_index.iter().enumerate() {
        seeded.q[i] = s.home_q[k];
    }
    // The other handles nearby, seen with the same error (drawn apart from the trial's
    // other draws).
    let mut seen_rng = StdRng::seed_from_u64(seed_for(s.seed, &obj.name) ^ NEIGHBOUR_STREAM);
    let neighbours = neighbours(&r.d, &state, obj, NEIGHBOUR_RADIUS_M, || {
        Vector3::from_fn(|_, _| gaussian(&mut seen_rng, s.opts.handle_noise_m))
    });
    // A hook goes onto the handle with the torso where it is (see
    // `ArmModel::with_lift_fixed`); only the pulling moves it.
    let fixed;
    let approach_arm = if arm.tool == "hook" {
        fixed = arm.with_lift_fixed(s.home_q);
        &fixed
    } else {
        arm
    };
    let ways = if arm.tool == "hook" { HOOK_ATTEMPTS } else { 1 };
    let plan_from = |first: usize, perceived: &Isometry3<f64>, view: &HandleView| {
        (first..ways).find_map(|way| {
            plan_reach(
                approach_arm,
                &seeded,
                s.base_link_offset,
                perceived,
                &view.outward,
                view.bar_axis,
                Some(pull),
                &neighbours,
                way,
                s.seed,
            )
            .map(|p| (way, p))
        })
    };
    let Some(mut next) = plan_from(0, &perceived, &view) else {
        return ended_early(door, r, obj, trial, DoorFailure::Unreachable, t_start).await;
    };
    let ft = if arm.tool == "hook" {
        r.d.sensors
            .iter()
            .find(|x| x.kind == SensorKind::ForceTorque)
            .map(|x| x.name.clone())
    } else {
        None
    };
    // Hooks that the robot sees off the handle after the touch back out and try the next
    // way in, from where the handle is then.
    let (plan, tare) = loop {
        trial.attempts += 1;
        let (way, mut plan) = next;
        let (state, q_via, tare) = go_onto(
            door,
            r,
            s,
            obj,
            approach_arm,
            &mut plan,
            ft.as_deref(),
            &mut rng,
        )
        .await?;
        if arm.tool == "hook"
            && s.opts.handle_m.is_none()
            && trial.attempts < MAX_HOOKINGS
            && !hooked(
                &r.d,
                &state,
                obj,
                approach_arm,
                &mut rng,
                s.opts.handle_noise_m,
            )
        {
            let now = HandleView::of(&r.d, &state, obj);
            let mut seen_now = now.world_from_handle;
            seen_now.translation.vector +=
                Vector3::from_fn(|_, _| gaussian(&mut rng, s.opts.handle_noise_m));
            if let Some(again) = plan_from(way + 1, &seen_now, &now) {
                r.ctx.log_line(format!(
                    "{}: the hook is not on the handle; backing out to try another way in",
                    obj.name
                ));
                for q in q_via.iter().rev().chain(std::iter::once(&plan.q_pre)) {
                    r.move_to(approach_arm, q).await?;
                }
                next = again;
                continue;
            }
        }
        break (plan, tare);
    };
    if arm.tool == "gripper" {
        let _ = r.robot.set_gripper(&arm.arm, 0.0).wait_async().await;
        r.step(0.6).await?;
        let g = r.robot.gripper_state(&arm.arm).wait_async().await?;
        if g.opening_m < GRASP_MIN_OPENING_M {
            return ended_early(door, r, obj, trial, DoorFailure::GraspMissed, t_start).await;
        }
    }

    // What the robot believes about its base, and the true one: their difference is the
    // odometry error its observations of the hand carry.
    let state = r.step(CHUNK_S).await?;
    let believed_from_true = plan.world_from_base * world_from_base(&state).inverse();

    // Soft arm: the servo targets become equilibrium points.
    {
        let _gate = r.ctx.motion_gate.lock().await;
        r.robot.hold_position().wait_async().await?;
        if arm.tool == "gripper" {
            // Holding the pose also holds the fingers where they are: squeeze again.
            r.robot.set_gripper(&arm.arm, 0.0).wait_async().await?;
        }
        r.robot
            .set_stiffness(&arm.arm, s.opts.stiffness)
            .wait_async()
            .await?;
    }
    let pulled = pull_loop(
        door,
        r,
        s,
        obj,
        &state,
        &believed_from_true,
        &(believed_from_true.rotation * pull),
        view.bar_axis,
        ft.as_deref(),
        tare.as_ref(),
        &mut rng,
    )
    .await;
    // Whatever happened, the arm is stiff again and lets go.
    {
        let _gate = r.ctx.motion_gate.lock().await;
        let _ = r.robot.set_stiffness(&arm.arm, 1.0).wait_async().await;
        r.robot.hold_position().wait_async().await?;
        if arm.tool == "gripper" {
            let _ = r.robot.set_gripper(&arm.arm, 0.08).wait_async().await;
        }
    }
    let pulled = pulled?;
    let end_state = r.step(CHUNK_S).await?;
    // Scored where the pulling left it; letting go may nudge a free-running part.
    if arm.tool == "hook" {
        unhook(r, arm, &outward, s.seed).await?;
    }
    r.base_hold = None;

    // Score against the true joint.
    // From the closed position (the scene's joints read 0 there), as the thesis counts.
    let opened = object_q(&end_state, &obj.name);
    let range = (obj.limits[1] - obj.limits[0]).abs().max(1e-9);
    trial.opened = opened;
    trial.opened_fraction = opened / range;
    // Hooking in may nudge the object (a sliding door even all the way): what counts is
    // that the pulling moved it.
    let moved = opened - pulled.q_at_start;
    let caught = match obj.kind {
        JointKind::Revolute => moved.abs() > CAUGHT_RAD,
        JointKind::Prismatic => moved.abs() > CAUGHT_M,
    };
    trial.success = caught
        && match obj.kind {
            JointKind::Revolute => opened > SUCCESS_RAD,
            JointKind::Prismatic => opened > SUCCESS_M,
        };
    trial.success_range_90 = caught && trial.opened_fraction >= 0.9;
    trial.success_hinge_0_3_rad =
        (obj.kind == JointKind::Revolute).then_some(caught && opened > 0.3);
    trial.samples = pulled.track.len();
    trial.periods = pulled.periods;
    trial.peak_force_n = pulled.peak_force_n;
    trial.end = Some(pulled.end);
    trial.duration_s = end_state.sim_time_s - t_start;
    trial.real_time_factor = trial.duration_s / wall_start.elapsed().as_secs_f64().max(1e-9);
    let mut refits = pulled.refit_ms.clone();
    refits.sort_by(f64::total_cmp);
    trial.refit_ms_median = refits.get(refits.len() / 2).copied().unwrap_or(0.0);
    trial.refit_ms_max = refits.last().copied().unwrap_or(0.0);
    trial.control_hz = pulled.control_hz;
    if !trial.success {
        trial.failure = Some(if caught {
            match pulled.end {
                DoorEnd::Slipped => DoorFailure::Slipped,
                DoorEnd::ForceLimit => DoorFailure::ForceLimit,
                DoorEnd::Timeout => DoorFailure::Timeout,
                DoorEnd::Opened | DoorEnd::Stalled => DoorFailure::Stalled,
            }
        } else if pulled.start_distance_m <= HELD_M {
            DoorFailure::Immovable
        } else if arm.tool == "hook" {
            DoorFailure::HookMissed
        } else {
            DoorFailure::GraspMissed
        });
    }
    let mut fit = None;
    if let Some(learned) = &pulled.learned {
        // The truth in the robot's frame, where its model lives.
        let truth: Vec<Vector3<f64>> = pulled
            .truth_m
            .iter()
            .map(|p| (believed_from_true * Point3::from(*p)).coords)
            .collect();
        let mut obj_believed = obj.clone();
        let axis = believed_from_true.rotation * Vector3::from(obj.axis_world);
        let anchor = believed_from_true * Point3::from(obj.anchor_world_m);
        obj_believed.axis_world = [axis.x, axis.y, axis.z];
        obj_believed.anchor_world_m = [anchor.x, anchor.y, anchor.z];
        let t = learn::compare(learned, &obj_believed, &truth);
        trial.model = Some(learned.selected().to_owned());
        trial.radius_error_m = t.radius_error_m;
        trial.axis_error_deg = t.axis_error_deg;
        trial.model_error_m = Some(t.model_error_m);
        trial.used_prior = learned.prior.is_some();
        fit = serde_json::to_value(&learned.report).ok();
    }
    door.publish(live(
        obj,
        "done",
        pulled.learned.as_ref(),
        pulled.track.len(),
        pulled.last_force_n,
    ));
    Ok(Opening {
        trial,
        track: pulled.track,
        fit,
    })
}

/// The most ways onto a handle one opening tries.
const MAX_HOOKINGS: usize = 3;
/// The hook holds the bar when the robot sees it this close to the cradle, across the bar
/// (metres); along the bar it may sit anywhere between the posts.
const HOOKED_M: f64 = 0.025;

/// Whether the robot, looking from close by, sees the handle in its hook's cradle: the
/// handle's position from [`handle_from_base`] in the tool frame of the arm's own forward
/// model, across the bar (tool x and z: the bar lies along the tool's y).
fn hooked(
    d: &mantis_backends::api::RobotDescription,
    state: &RobotState,
    obj: &ObjectInfo,
    arm: &ArmModel,
    rng: &mut StdRng,
    sigma_m: f64,
) -> bool {
    let seen = handle_from_base(d, state, obj, rng, sigma_m);
    let Ok(base_from_tool) = arm.chain.fk(&chain_q(arm, state)) else {
        return true;
    };
    let off = base_from_tool.inverse() * Point3::from(seen);
    off.x.hypot(off.z) <= HOOKED_M
}

/// Goes onto the handle along `plan`: the arm pulled in, the base drives (arriving with
/// odometry error), the pre-grasp, a hook's way in corrected from a close look, the touch
/// and the looks after it. Returns the state at the touch, the waypoints taken and the
/// force-torque sensor's tare (in free space at the pre-grasp, at the orientation the hook
/// keeps).
#[allow(
    clippy::too_many_arguments,
    reason = "the trial's setup, object, arm, plan, sensor and noise, each used once"
)]
async fn go_onto(
    door: &Door,
    r: &mut Runner<'_>,
    s: &Setup<'_>,
    obj: &ObjectInfo,
    arm: &ArmModel,
    plan: &mut crate::sessions::reach::plan::Plan,
    ft: Option<&str>,
    rng: &mut StdRng,
) -> Result<
    (
        Arc<RobotState>,
        Vec<Vec<f64>>,
        Option<mantis_backends::api::Wrench>,
    ),
    SessionEnd,
> {
    r.move_to(arm, &plan.q_retract).await?;
    let arrive = BasePose {
        x_m: plan.base.x_m + gaussian(rng, s.opts.odometry_noise_m),
        y_m: plan.base.y_m + gaussian(rng, s.opts.odometry_noise_m),
        yaw_rad: plan.base.yaw_rad + gaussian(rng, s.opts.odometry_noise_deg.to_radians()),
    };
    drive_base(r, arrive).await?;
    if arm.tool == "gripper" {
        let _ = r.robot.set_gripper(&arm.arm, 0.08).wait_async().await;
    }
    r.step(0.2).await?;
    let mut at_pre = r.move_to(arm, &plan.q_pre).await?;
    // From the pre-grasp the handle is a hand's length away. Looked at again, relative to
    // the hand (so the odometry's error drops out; a few looks averaged while the arm holds
    // still), the hook's way in is moved to where the handle is: its lip passes under the
    // bar with a couple of centimetres to spare, less than perception and odometry together
    // are off. Where the moved way is out of the arm's reach (plans stand near the edge of
    // the workspace), the base steps by the difference and the robot looks again.
    let mut refined = None;
    if arm.tool == "hook" && s.opts.handle_m.is_none() {
        for _ in 0..BASE_STEPS {
            let seen = handle_from_base(&r.d, &at_pre, obj, rng, s.opts.handle_noise_m);
            let by = seen - plan.target.position();
            refined = hook::shifted_way_in(arm, plan, &by, s.seed);
            if refined.is_some() {
                break;
            }
            let planar = s.base_link_offset.rotation * Vector3::new(by.x, by.y, 0.0);
            let noise_m = BASE_STEP_ERROR * planar.norm();
            plan.base = moved(&plan.base, planar.x, planar.y);
            plan.world_from_base = world_from_planar_base(&plan.base) * s.base_link_offset;
            let arrive = moved(
                &at_pre.base,
                planar.x + gaussian(rng, noise_m),
                planar.y + gaussian(rng, noise_m),
            );
            drive_base(r, arrive).await?;
            at_pre = r.step(CHUNK_S).await?;
        }
    }
    let (q_via, q_touch, touch_target) = refined.unwrap_or_else(|| {
        (
            plan.q_via.clone(),
            plan.q_touch.clone(),
            plan.target.clone(),
        )
    });
    let tare = match ft {
        Some(name) => Some(r.robot.wrench(name).wait_async().await?),
        None => None,
    };
    door.publish(live(obj, "hooking", None, 0, 0.0));
    for q in &q_via {
        r.move_to(arm, q).await?;
    }
    let mut state = r.move_to(arm, &q_touch).await?;
    // Look again (with fresh perception error) and move the tool onto the handle where it
    // is now: hooking in nudges a free-swinging door.
    if s.opts.handle_m.is_none() {
        let mut target = touch_target;
        let mut q = q_touch;
        for _ in 0..TOUCH_CORRECTIONS {
            let now = HandleView::of(&r.d, &state, obj)
                .world_from_handle
                .translation
                .vector
                + Vector3::from_fn(|_, _| gaussian(rng, s.opts.handle_noise_m));
            let Some(tool) = ee_pose(&state, &arm.arm) else {
                break;
            };
            let err_world = now - Vector3::from(tool.position_m);
            if err_world.norm() < TOUCH_TOLERANCE_M {
                break;
            }
            let err_base = plan.world_from_base.inverse().rotation * err_world;
            target = shift(&target, &err_base);
            q = match solve(&arm.chain, &target, &q, s.seed) {
                Ok(sol) | Err(sol) => sol.q,
            };
            state = r.move_to(arm, &q).await?;
        }
    }
    Ok((state, q_via, tare))
}

/// A trial that ended before any pulling, for `failure`.
async fn ended_early(
    door: &Door,
    r: &mut Runner<'_>,
    obj: &ObjectInfo,
    mut trial: DoorTrial,
    failure: DoorFailure,
    t_start: f64,
) -> Result<Opening, SessionEnd> {
    trial.failure = Some(failure);
    trial.duration_s = r.step(CHUNK_S).await?.sim_time_s - t_start;
    door.publish(live(obj, "done", None, 0, 0.0));
    Ok(Opening {
        trial,
        track: Vec::new(),
        fit: None,
    })
}

/// The live model of an object in a phase.
fn live(
    obj: &ObjectInfo,
    phase: &str,
    learned: Option<&Learned>,
    samples: usize,
    force_n: f64,
) -> ArticulationModel {
    ArticulationModel {
        object: obj.name.clone(),
        phase: phase.into(),
        fit: learned.and_then(|l| serde_json::to_value(&l.report).ok()),
        driving_model: learned.map(|l| l.selected().to_owned()),
        used_prior: learned.is_some_and(|l| l.prior.is_some()),
        opening_estimate: learned.map(|l| l.opening),
        samples,
        force_n,
    }
}

/// Takes the hook off the handle the way it came on, from where the pulling left it (in the
/// hook's own frame: out of the cradle towards the wrist, sideways off the bar, back), so
/// the next opening does not start by dragging this one's door.
async fn unhook(
    r: &mut Runner<'_>,
    arm: &ArmModel,
    outward: &Vector3<f64>,
    seed: u64,
) -> Result<(), SessionEnd> {
    let state = r.step(CHUNK_S).await?;
    let mut q = chain_q(arm, &state);
    let Ok(base_from_tool) = arm.chain.fk(&q) else {
        return Ok(());
    };
    let back_base = world_from_base(&state).inverse().rotation * outward;
    let lift = base_from_tool * Translation3::new(HOOK_LIFT_M, 0.0, 0.0);
    let aside = lift * Translation3::new(0.0, 0.0, -HOOK_ASIDE_M);
    let mut away = aside;
    away.translation.vector += back_base * HOOK_BACK_M;
    for pose in [lift, aside, away] {
        q = match solve(&arm.chain, &IkTarget::Pose(pose), &q, seed) {
            Ok(sol) | Err(sol) => sol.q,
        };
        r.move_to(arm, &q).await?;
    }
    Ok(())
}

/// Drives the base (velocity commands in its own frame, a proportional controller on its
/// pose) to `target`, then holds it there.
async fn drive_base(r: &mut Runner<'_>, target: BasePose) -> Result<(), SessionEnd> {
    const MAX_S: f64 = 25.0;
    r.base_hold = None;
    let mut t = 0.0;
    let mut now = r.step(CHUNK_S).await?.base;
    loop {
        let (v, there) = base_command(&now, &target);
        if there || t >= MAX_S {
            break;
        }
        r.ctx.checkpoint().await?;
        {
            let _gate = r.ctx.motion_gate.lock().await;
            r.robot
                .set_base_velocity(v[0], v[1], v[2])
                .wait_async()
                .await?;
        }
        now = r.step(CHUNK_S).await?.base;
        t += CHUNK_S;
    }
    r.base_hold = Some(target);
    r.step(0.2).await?;
    Ok(())
}

/// What the pulling produced.
struct Pulled {
    /// The object's joint when the pulling began.
    q_at_start: f64,
    /// How far the tool was from the handle when the pulling began (the truth), metres.
    start_distance_m: f64,
    /// Wall-clock milliseconds of each re-fit.
    refit_ms: Vec<f64>,
    /// Periods per wall-clock second.
    control_hz: f64,
    track: Vec<Observation>,
    truth_m: Vec<Vector3<f64>>,
    learned: Option<Learned>,
    periods: usize,
    peak_force_n: f64,
    last_force_n: f64,
    end: DoorEnd,
}

fn unit(q: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]))
}

/// The equilibrium point control loop (eq. 4.57-4.59) with the model re-learned each period
/// from the trajectory so far.
#[allow(
    clippy::too_many_arguments,
    reason = "the frames, sensor and noise of one trial, each used once"
)]
async fn pull_loop(
    door: &Door,
    r: &mut Runner<'_>,
    s: &Setup<'_>,
    obj: &ObjectInfo,
    start: &Arc<RobotState>,
    believed_from_true: &Isometry3<f64>,
    pull: &Vector3<f64>,
    bar_axis: Option<Vector3<f64>>,
    ft: Option<&str>,
    tare: Option<&mantis_backends::api::Wrench>,
    rng: &mut StdRng,
) -> Result<Pulled, SessionEnd> {
    let arm = s.arm;
    // The step yields fully where it starts to wait for a resisting mechanism.
    let epc_cfg = EpcConfig {
        yield_full_n: HOLD_FORCE_N,
        ..EpcConfig::default()
    };
    let hook = arm.tool == "hook";
    let session = r.ctx.id.clone();
    let tel = r.ctx.telemetry.get();
    let tool0 = *ee_pose(start, &arm.arm).ok_or_else(|| {
        SessionEnd::Failed(crate::error::EngineError::InvalidArgument {
            field: "arm".into(),
            reason: format!("{} reports no tool frame", arm.arm),
        })
    })?;
    let observe = |p: &Pose, rng: &mut StdRng| -> (Observation, Vector3<f64>) {
        let iso = believed_from_true * p.to_isometry();
        let pos = iso.translation.vector + Vector3::from_fn(|_, _| gaussian(rng, HAND_NOISE_M));
        // Positions only, for the gripper too: a gripper turns only once the model says the
        // handle turns, so its early orientations would argue for a slide.
        (Observation::position(pos), Vector3::from(p.position_m))
    };
    let (first, _) = observe(&tool0, rng);
    let mut cep_pos = first.position_m;
    let cep_rot0 = (believed_from_true * tool0.to_isometry()).rotation;
    let mut cep_rot = cep_rot0;
    // A gripper's fingers close across the bar, along its tool z: the bar's axis (believed
    // world), signed as the gripper holds it now. A hook keeps its whole orientation (free
    // about the bar it would roll off it).
    let bar_tool_axis = bar_axis.filter(|_| !hook).map(|bar| {
        let tool_axis = Vector3::z_axis();
        let along = cep_rot * tool_axis.into_inner();
        let bar = believed_from_true.rotation * bar;
        (tool_axis, if along.dot(&bar) < 0.0 { -bar } else { bar })
    });
    let mut dir = *pull;
    let mut track: Vec<Observation> = Vec::new();
    let mut truth_m: Vec<Vector3<f64>> = Vec::new();
    let mut learned: Option<Learned> = None;
    let mut fitted_at_m = 0.0;
    let mut travel_m = 0.0;
    let mut peak_force_n: f64 = 0.0;
    let mut over_limit = 0;
    let mut cep_trail: Vec<[f64; 3]> = Vec::new();
    let mut q_seed = chain_q(arm, start);
    let mut state = start.clone();
    let stiffness_n_m = FULL_CARTESIAN_STIFFNESS_N_M * s.opts.stiffness;
    let mut last_force_n = 0.0;
    let hand0_base = world_from_base(start).inverse() * Point3::from(tool0.position_m);
    let (ahead0_m, lateral0_m) = (hand0_base.x, hand0_base.y);
    let q_at_start = object_q(start, &obj.name);
    let start_distance_m = distance(start, &arm.arm, obj).0;
    let loop_start = std::time::Instant::now();
    let mut refit_ms: Vec<f64> = Vec::new();
    let mut ended = None;
    door.publish(live(obj, "pulling", None, 0, 0.0));
    viz::show_layout(tel.as_ref(), &session, &obj.name);
    for period in 0..MAX_PERIODS {
        let Some(tool) = ee_pose(&state, &arm.arm).copied() else {
            break;
        };
        let (obs, truth) = observe(&tool, rng);
        if let Some(prev) = track.last() {
            travel_m += (obs.position_m - prev.position_m).norm();
        }
        track.push(obs);
        truth_m.push(truth);

        // The force on the hand: the wrist sensor's (tared, in the world), else the arm's
        // deflection from its equilibrium point times its stiffness.
        let force_world = match (ft, tare) {
            (Some(name), Some(tare)) => {
                let w = r.robot.wrench(name).wait_async().await?;
                let f = Vector3::from(w.force_n) - Vector3::from(tare.force_n);
                // The sensor reads the wrist's force on the hook; with the hook's weight
                // tared away, the handle's force on the hook is its opposite.
                -(believed_from_true.rotation * unit(&w.world_from_sensor.orientation_xyzw) * f)
            }
            _ => (cep_pos - obs.position_m) * -stiffness_n_m,
        };
        let force_n = force_world.norm();
        last_force_n = force_n;
        peak_force_n = peak_force_n.max(force_n);
        let t_s = state.sim_time_s;
        viz::log_force(tel.as_ref(), &session, &obj.name, t_s, force_n);

        // Re-learn the model as the trajectory grows.
        if track.len() >= MIN_FIT_SAMPLES
            && travel_m >= MIN_FIT_TRAVEL_M
            && travel_m - fitted_at_m >= 0.01
        {
            fitted_at_m = travel_m;
            let (t, p, c) = (track.clone(), s.priors.to_vec(), s.cfg.clone());
            let fit_start = std::time::Instant::now();
            let fitted = tokio::task::spawn_blocking(move || learn::learn(&t, &p, &c)).await;
            refit_ms.push(fit_start.elapsed().as_secs_f64() * 1e3);
            match fitted {
                Ok(Ok(l)) => {
                    viz::log_model(tel.as_ref(), &session, &obj.name, t_s, &l, &track);
                    door.publish(live(obj, "pulling", Some(&l), track.len(), force_n));
                    learned = Some(l);
                }
                Ok(Err(e)) => r.ctx.log_line(format!("{}: fit failed: {e}", obj.name)),
                Err(e) => r.ctx.log_line(format!("{}: fit failed: {e}", obj.name)),
            }
        }
        // Eq. 4.59: along the learned model onwards. A model that says to turn back, from
        // the last direction or against the way the handle has gone so far, is not trusted
        // over the motion; and the direction turns a little per period, so that an early
        // fit's swing (a GP on a few centimetres of track) cannot walk it round in steps.
        if let Some(l) = &learned
            && let Some(d) =
                epc::mechanism_direction(&l.model, &l.aligned(&track[0]), &l.aligned(&obs))
            && d.dot(&dir) > 0.0
            && d.dot(&(obs.position_m - track[0].position_m)) > 0.0
        {
            dir = epc::turn_towards(&dir, &d, MAX_DIRECTION_TURN_RAD);
        }

        // Ends.
        let state_now = &state;
        let end = if learned.as_ref().is_some_and(|l| match l.model.kind() {
            ModelKind::Revolute | ModelKind::Helical => l.opening >= GOAL_RAD,
            ModelKind::Prismatic => l.opening >= GOAL_M,
            ModelKind::Gp => travel_m >= GOAL_M * 1.2,
            ModelKind::Rigid => false,
        }) {
            Some(DoorEnd::Opened)
        } else if track.len() > STALL_PERIODS
            && (obs.position_m - track[track.len() - 1 - STALL_PERIODS].position_m).norm() < STALL_M
        {
            Some(DoorEnd::Stalled)
        } else if distance(state_now, &arm.arm, obj).0 > SLIP_M {
            Some(DoorEnd::Slipped)
        } else {
            over_limit = if force_n > FORCE_LIMIT_N {
                over_limit + 1
            } else {
                0
            };
            (over_limit >= FORCE_LIMIT_PERIODS).then_some(DoorEnd::ForceLimit)
        };
        if let Some(end) = end {
            ended = Some((end, period, t_s));
            break;
        }

        // Eq. 4.57-4.58 and the hook term.
        let tool_x = believed_from_true.rotation * unit(&tool.orientation_xyzw) * Vector3::x();
        let hook_v = if hook {
            epc::hook_contact_direction(&dir, &tool_x).map_or_else(Vector3::zeros, |c| {
                epc::hook_term(&c, &force_world, &epc_cfg)
            })
        } else {
            Vector3::zeros()
        };
        // Near the force limit the equilibrium point waits for a mechanism that resists
        // instead of winding the spring up further (a locked door is not pulled harder and
        // harder). One that runs ahead of the hand (a flap past its balance, falling open)
        // is not held back: the equilibrium point catches up with the hand.
        let resisting = force_world.dot(&dir) < 0.0;
        let step = if force_n > HOLD_FORCE_N && resisting {
            0.0
        } else {
            1.0
        };
        let ahead_m = (obs.position_m - cep_pos).dot(&dir);
        if ahead_m > 0.0 {
            cep_pos += dir * ahead_m;
        }
        let towards = epc::yield_to(&dir, &force_world, &epc_cfg);
        let next = epc::next_cep(&cep_pos, &(towards * step), &(hook_v * step), &epc_cfg);
        let lead = next - obs.position_m;
        // Across the motion the equilibrium point stays close to the hand: a lead there
        // pulls the handle off its path (into its hinge, or up against a flap that falls
        // open beneath the hook) instead of along it.
        let along_m = lead.dot(&dir);
        let across = (lead - dir * along_m).cap_magnitude(MAX_SIDE_LEAD_M);
        cep_pos = obs.position_m + (dir * along_m + across).cap_magnitude(MAX_LEAD_M);
        // A hook turns with the base about a standing bar (a turn about the bar is free for
        // it), so the base's turning after the handle does not wind the wrist to its limits.
        if hook && let Some(bar) = bar_axis.map(|b| believed_from_true.rotation * b) {
            let turned_rad = state.base.yaw_rad - start.base.yaw_rad;
            cep_rot = UnitQuaternion::from_scaled_axis(bar * bar.z * turned_rad)
                * learned.as_ref().map_or_else(UnitQuaternion::identity, |l| {
                    hook_turn(l, &bar, &track[0], &obs)
                })
                * cep_rot0;
        }
        // A gripper turns with the handle: the model's rotation over the step.
        if !hook && let Some(l) = &learned {
            let now = l.aligned(&obs);
            let q = l.model.model.inverse(&now, &l.model.noise);
            let j = l.model.model.jacobian(&q);
            let v = Vector3::new(j[0][0], j[0][1], j[0][2]);
            let w = Vector3::new(j[0][3], j[0][4], j[0][5]);
            if v.norm() > 1e-9 {
                let dq = epc_cfg.step_m / v.norm() * v.dot(&dir).signum();
                cep_rot = UnitQuaternion::from_scaled_axis(w * dq) * cep_rot;
            }
        }
        cep_trail.push([cep_pos.x, cep_pos.y, cep_pos.z]);
        // Base and arm together (after Jain and Kemp): the base backs away as the handle
        // comes towards it, keeping the hand as far ahead as at the start, so a door
        // swinging open does not run into the robot and the arm stays in its workspace.
        let world_from_base_now = world_from_base(&state);
        let hand_base = world_from_base_now.inverse() * Point3::from(truth);
        if let Some(hold) = r.base_hold {
            let back = (ahead0_m - hand_base.x - BASE_SLACK_M).clamp(0.0, MAX_BACK_PER_PERIOD_M);
            // A door swings its handle sideways too: turning after it keeps the arm
            // reaching ahead instead of across its body, where it runs out of joints.
            // Turning by a small angle moves the hand sideways by its distance ahead times it.
            // A handle that runs in a straight line (a sliding door's) is followed sideways
            // instead: the arm then holds its configuration however far the door slides.
            let drift_m = hand_base.y - lateral0_m;
            let excess_m = if drift_m.abs() > LATERAL_SLACK_M {
                drift_m - LATERAL_SLACK_M * drift_m.signum()
            } else {
                0.0
            };
            let straight = learned
                .as_ref()
                .is_some_and(|l| l.model.kind() == ModelKind::Prismatic);
            let (side, turn) = if straight {
                (
                    excess_m.clamp(-MAX_BACK_PER_PERIOD_M, MAX_BACK_PER_PERIOD_M),
                    0.0,
                )
            } else {
                let turn = (excess_m / hand_base.x.max(0.2))
                    .clamp(-MAX_TURN_PER_PERIOD_RAD, MAX_TURN_PER_PERIOD_RAD);
                (0.0, turn)
            };
            if back > 0.0 || side != 0.0 || turn != 0.0 {
                let mut next = moved(&hold, -back, side);
                next.yaw_rad += turn;
                r.base_hold = Some(next);
            }
        }
        let base_from_believed = (believed_from_true * world_from_base_now).inverse();
        let base_from_cep =
            base_from_believed * Isometry3::from_parts(Translation3::from(cep_pos), cep_rot);
        let target = match bar_tool_axis {
            // The handle turns in the grasp about its bar: the tool's bar axis is kept along
            // the bar and the turn about it is left to the mechanism.
            Some((tool_axis, bar_believed)) => IkTarget::PositionAxis {
                position: base_from_cep.translation.vector,
                tool_axis,
                direction: Unit::new_normalize(base_from_believed.rotation * bar_believed),
            },
            None => IkTarget::Pose(base_from_cep),
        };
        // The torso lift moves only where the arm alone cannot follow the equilibrium
        // point (a flap's handle going down to the floor): a free lift drifts toward
        // mid-range with every solve and lowers the shoulders under a soft arm that hangs
        // on the handle, pulling the hook off it.
        let fixed = arm.with_lift_fixed(&q_seed);
        let lifts = arm.chain.len() - fixed.chain.len();
        let q = match solve(&fixed.chain, &target, &q_seed[lifts..], s.seed) {
            Ok(sol) | Err(sol) if sol.pos_error_m <= LIFT_NEEDED_M => {
                q_seed[..lifts].iter().copied().chain(sol.q).collect()
            }
            _ => match solve(&arm.chain, &target, &q_seed, s.seed) {
                Ok(sol) | Err(sol) => sol.q,
            },
        };
        // A solution on another branch is approached a little per period, so the soft
        // arm does not swing through the flip with the handle in its hand.
        let q: Vec<f64> = q
            .iter()
            .zip(&q_seed)
            .map(|(a, b)| b + (a - b).clamp(-MAX_JOINT_STEP_RAD, MAX_JOINT_STEP_RAD))
            .collect();
        q_seed.clone_from(&q);
        r.command(arm, &q).await?;
        let steps = (PERIOD_S / CHUNK_S).round() as usize;
        for _ in 0..steps {
            state = r.step(CHUNK_S).await?;
        }
        viz::log_cep(
            tel.as_ref(),
            &session,
            &obj.name,
            state.sim_time_s,
            &cep_trail,
        );
    }
    let (end, periods, t_s) = ended.unwrap_or((DoorEnd::Timeout, MAX_PERIODS, state.sim_time_s));
    viz::log_trail(tel.as_ref(), &session, &obj.name, t_s, &track, &cep_trail);
    Ok(Pulled {
        q_at_start,
        start_distance_m,
        control_hz: periods as f64 / loop_start.elapsed().as_secs_f64().max(1e-9),
        refit_ms,
        track,
        truth_m,
        learned,
        periods,
        peak_force_n,
        last_force_n,
        end,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flap hinged along y at the origin, its handle 0.5 m up, tipping toward -x.
    fn flap_track(to_rad: f64, n: usize) -> Vec<Observation> {
        (0..n)
            .map(|k| {
                let a = k as f64 * to_rad / (n - 1) as f64;
                Observation::position(Vector3::new(-0.5 * a.sin(), 0.0, 0.5 * a.cos()))
            })
            .collect()
    }

    #[test]
    fn a_hook_on_a_flaps_lying_bar_turns_with_the_learned_hinge() {
        let track = flap_track(1.2, 30);
        let l = learn::learn(&track, &[], &learn::fit_config("hook", 0)).unwrap();
        assert_eq!(l.model.kind(), ModelKind::Revolute);
        let (first, now) = (&track[0], &track[29]);
        let turn = hook_turn(&l, &Vector3::y(), first, now);
        // The turn carries the handle's lever from the hinge along with the flap.
        let moved = turn * first.position_m;
        assert!(
            (moved - now.position_m).norm() < 0.01,
            "{moved} vs {}",
            now.position_m
        );
        assert!((turn.angle() - 1.2).abs() < 0.02, "{}", turn.angle());
        // A standing bar is left to the base's turn, and a bar across the hinge too.
        assert_eq!(
            hook_turn(&l, &Vector3::z(), first, now),
            UnitQuaternion::identity()
        );
        assert_eq!(
            hook_turn(&l, &Vector3::x(), first, now),
            UnitQuaternion::identity()
        );
    }

    #[test]
    fn a_hook_on_a_drawer_keeps_its_orientation() {
        let track: Vec<Observation> = (0..20)
            .map(|k| Observation::position(Vector3::new(1.8 - 0.01 * f64::from(k), 0.2, 0.7)))
            .collect();
        let l = learn::learn(&track, &[], &learn::fit_config("hook", 0)).unwrap();
        assert_eq!(l.model.kind(), ModelKind::Prismatic);
        let turn = hook_turn(&l, &Vector3::y(), &track[0], &track[19]);
        assert_eq!(turn, UnitQuaternion::identity());
    }
}
