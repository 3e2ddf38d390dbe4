//! The teaching session (thesis chapter 8): the robot learns a task from demonstrations and
//! reproduces it in situations it was never shown. The demonstrations come from the store
//! (recorded by teleoperation in a `record` session, or imported) or from the seeded
//! human-like demonstrator; `mantis-teach` smooths them, aligns them in time and learns,
//! per time step, where the hand is relative to every object and how tightly the teacher
//! kept it there. Each trial arranges the workshop anew (objects placed within the
//! demonstrated range, tables swapped, a board of another size, an obstacle across the
//! path), reproduces the task with the robot's arm in MuJoCo — incrementally (a product of
//! Gaussians per step), globally (a roadmap over the whole horizon), or by the TP-GMM
//! baseline — and scores what the simulation did: where the mug ended, what the sponge
//! wiped, how close the arm came to the obstacle.
//!
//! A stored demonstration is replayed by [`replay`] (its own session kind, sharing the
//! workshop and the scoring).
//!
//! By concept: [`options`], [`scene`] (the workshop arranged, objects and obstacles read
//! back), [`kinematics`] (the arm for the planners), [`viz`], [`report`].

mod kinematics;
pub(crate) mod options;
pub(crate) mod replay;
pub(crate) mod report;
pub(crate) mod scene;
mod viz;

use std::sync::Mutex;
use std::time::Instant;

use mantis_backends::api::{BasePose, RobotDescription};
use mantis_robot::Robot;
use mantis_teach::{
    GlobalConfig, Incremental, Kinematics, Layout, LayoutRanges, Obstacle, PlannerConfig,
    Recording, Skill, SkillConfig, TaskKind, TeacherConfig, TpGmm, TpGmmConfig, demonstrate,
    learn_skill, placement_error_m, plan_global, random_layout, scale_board, swap_tables,
    wipe_coverage,
};
use nalgebra::{DVector, Isometry3, UnitQuaternion, Vector3};

use self::kinematics::ArmKinematics;
use self::options::{DemoSource, ObstacleKind, Planner, TeachOptions};
use self::report::{ConstraintPhases, TaskModelView, TeachReport, TeachTrial};
use super::reach::approach::{CHUNK_S, Runner};
use super::reach::arm::{ArmModel, arm_models, chain_q, solve};
use crate::action::{Action, ActionKind, Outcome};
use crate::error::EngineError;
use crate::motion::world_from_base;
use crate::plugin::{BoxFuture, SessionPlugin};
use crate::report::{ObjectModel, SessionReport};
use crate::session::{SessionCtx, SessionEnd, lock};

/// Seeds the demonstrator apart from the trials' layouts.
const DEMO_SEED: u64 = 0xDE30_0000_0000_0001;
const TRIAL_SEED: u64 = 0x7E57_0000_0000_0002;
/// Where the tool waits before a reproduction, from the reproducing arm's shoulder (m):
/// ahead of it, above the tables and clear of an obstacle between them.
const START_TOOL_FROM_SHOULDER_M: [f64; 3] = [0.35, 0.15, 0.1];
/// Where that start is out of reach, it moves ahead in these steps, at most this many.
const START_AHEAD_STEP_M: f64 = 0.05;
const START_AHEAD_STEPS: u32 = 8;
/// Where the arm cannot reach the task's key poses from its place, the base stands back in
/// these steps, at most this many.
const BASE_BACK_STEP_M: f64 = 0.05;
const BASE_BACK_STEPS: u32 = 12;
/// The headings about the vertical a pick-and-place key pose may take (rad).
const KEY_HEADINGS_RAD: [f64; 5] = [0.0, 0.5, -0.5, 1.0, -1.0];
/// Where PR2's other arm waits, out of the way.
const TUCK_TOOL_M: [f64; 3] = [0.15, 0.50, 1.10];
pub(crate) const GRIPPER_OPEN_M: f64 = 0.09;
/// A mug this close to the closing gripper counts as grasped (held by the planners).
const GRASP_RADIUS_M: f64 = 0.05;
/// Pick-and-place succeeds with the mug upright on table_b within this distance of its
/// centre (a 40 cm table: inside its middle fifth).
const PLACE_TOLERANCE_M: f64 = 0.05;
/// Wiping: the sponge's radius (a 10 cm sponge), how close to the board counts as touching,
/// the share of the teacher's own coverage a success needs (the teacher's three strokes
/// leave about a tenth of the area dry too; an obstacle on the board keeps its part dry),
/// and how far past the markers it may stray.
const SPONGE_RADIUS_M: f64 = 0.05;
const CONTACT_TOLERANCE_M: f64 = 0.025;
const WIPE_COVERAGE: f64 = 0.9;
const WIPE_COVERAGE_WITH_OBSTACLE: f64 = 0.7;
const WIPE_STRAY_M: f64 = 0.03;
/// With an obstacle, a mug that ends this far from its place was held up on the way.
const STUCK_M: f64 = 0.1;
/// Robot seconds per second of the task's time base: a teacher's arm moves at up to 1 m/s,
/// faster than the robot's servos track a moving target, so the robot reproduces the task
/// at half the teacher's pace (the thesis's robots did the same at their own speed).
const TIME_SCALE: f64 = 2.0;
/// Largest joint change per reproduction step (0.75 rad/s at the time scale).
const MAX_JOINT_STEP_RAD: f64 = 0.15;
/// Pick-and-place: the hand point is this far behind the fingertips, so a grasp holds the
/// mug between the finger pads (a grasp at the tips squeezes it out). Wiping presses the
/// fingertips themselves to the board.
const GRASP_DEPTH_M: f64 = 0.012;

/// Wiping: the hand point is at the front of the finger pads, 1.5 cm ahead of the tool
/// frame (the pads end 2 cm ahead), so following the board's plane presses them 5 mm into
/// it rather than 2 cm, which the board's friction would hold back.
const WIPE_REACH_M: f64 = 0.015;

/// Where the task's hand is on the robot's tool, behind its tool frame (m).
pub(crate) fn hand_depth_m(task: TaskKind) -> f64 {
    match task {
        TaskKind::PickPlace => GRASP_DEPTH_M,
        TaskKind::Wipe => -WIPE_REACH_M,
    }
}

/// The gripper acts once the hand is this close to where the task wants it then, waiting
/// at most [`EVENT_WAIT_S`] of robot time.
const EVENT_TOLERANCE_M: f64 = 0.015;
const EVENT_WAIT_S: f64 = 3.0;
/// The arm keeps this far from obstacles (the global planner's collision margin), and
/// obstacle attractors act on body points within [`INFLUENCE_M`]: wider, and a box beside
/// the path pushes the forearm off the mug during the grasp.
const CLEARANCE_M: f64 = 0.03;
const INFLUENCE_M: f64 = 0.10;
/// Components of the TP-GMM baseline: one per phase of a pick-and-place (approach, grasp,
/// lift, carry, place, retreat) and then some.
const TPGMM_COMPONENTS: usize = 8;
/// Largest joint change per step while following a plan (0.4 rad/s at the time scale).
const PLAN_FOLLOW_STEP_RAD: f64 = 0.08;
/// A global plan has this many layers per step of the task, each up to
/// [`MAX_JOINT_STEP_RAD`] from the last: its arm may move at twice the task's pace, so that
/// after a detour the demonstrations never needed (around an obstacle) it is back in time
/// for the task's next event rather than late for it. It is followed layer by layer at the
/// same bounded joint speed, the task's clock waiting meanwhile.
const GLOBAL_LAYERS_PER_STEP: usize = 2;
/// How far a global plan lets a carried mug's grasp turn about the vertical per layer (rad):
/// the mug is round, only its tilt matters.
const GLOBAL_HEADING_SIGMA_RAD: f64 = 0.05;
/// Robot time after the horizon for the mug to settle.
const SETTLE_S: f64 = 0.8;
/// The hand's radius for the global planner's collision checks: the open fingers' outer
/// faces (half the opening, plus the finger pads).
const HAND_RADIUS_M: f64 = 0.5 * GRIPPER_OPEN_M + 0.01;

/// The teaching plug-in of one session: the learned task and the trials so far.
#[derive(Default)]
pub(crate) struct Teach {
    live: Mutex<Option<TaskModelView>>,
    /// An obstacle an operator placed while the session runs, for the next step to take up.
    placed: Mutex<Option<(ObstacleKind, Option<[f64; 3]>)>>,
}

fn options(ctx: &SessionCtx) -> TeachOptions {
    ctx.spec.teach.as_deref().cloned().unwrap_or_default()
}

fn teach_error(field: &str, e: impl std::fmt::Display) -> SessionEnd {
    SessionEnd::Failed(EngineError::InvalidArgument {
        field: format!("teach.{field}"),
        reason: e.to_string(),
    })
}

/// A start that ended as the error it stands for.
pub(crate) fn end_error(e: SessionEnd) -> EngineError {
    match e {
        SessionEnd::Failed(e) => e,
        SessionEnd::Stopped => EngineError::InvalidArgument {
            field: "session".into(),
            reason: "the session was stopped".into(),
        },
    }
}

/// The options, the scene (the workshop's tables, mug and board) and the arm of a teach or
/// record session; `doing` says what happens there (`teaching runs`).
pub(crate) fn check_workshop(
    ctx: &SessionCtx,
    d: &RobotDescription,
    doing: &str,
) -> Result<(), EngineError> {
    let opts = options(ctx);
    opts.validate()?;
    in_workshop(d, doing)?;
    pick_arm(d, &opts).map(|_| ()).map_err(end_error)
}

/// The robot `d` was opened in the workshop; `doing` says what happens there.
pub(crate) fn in_workshop(d: &RobotDescription, doing: &str) -> Result<(), EngineError> {
    if d.scene == scene::SCENE {
        return Ok(());
    }
    Err(EngineError::InvalidArgument {
        field: "scene".into(),
        reason: format!(
            "{doing} in the {} scene (its tables, mug and board), not {}",
            scene::SCENE,
            d.scene
        ),
    })
}

/// The arm that reproduces: the one asked for, or the first with a gripper.
pub(crate) fn pick_arm(d: &RobotDescription, opts: &TeachOptions) -> Result<ArmModel, SessionEnd> {
    let arms = arm_models(d)?;
    let valid: Vec<String> = arms.iter().map(|a| a.arm.clone()).collect();
    let found = match &opts.arm {
        Some(name) => arms.into_iter().find(|a| a.arm == *name),
        None => arms.into_iter().find(|a| a.tool == "gripper"),
    };
    found.ok_or_else(|| {
        SessionEnd::Failed(match &opts.arm {
            Some(name) => EngineError::UnknownArm {
                name: name.clone(),
                valid,
            },
            None => EngineError::InvalidArgument {
                field: "robot".into(),
                reason: format!("{} has no arm with a gripper to teach", d.robot),
            },
        })
    })
}

impl SessionPlugin for Teach {
    fn ends_by_itself(&self) -> bool {
        true
    }

    fn check(&self, ctx: &SessionCtx, d: &RobotDescription) -> Result<(), EngineError> {
        check_workshop(ctx, d, "teaching runs")
    }

    fn accepts(&self) -> &'static [ActionKind] {
        &[ActionKind::PlaceObstacle]
    }

    fn command<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        action: Action,
    ) -> BoxFuture<'a, Result<Outcome, EngineError>> {
        let _ = ctx;
        Box::pin(async move {
            match action {
                Action::PlaceObstacle { obstacle, at_m, .. } => {
                    if let Some(p) = at_m {
                        crate::motion::check_finite("at_m", &p)?;
                    }
                    *lock(&self.placed) = Some((obstacle, at_m));
                    Ok(Outcome::Ack)
                }
                other => Err(EngineError::InvalidArgument {
                    field: "action".into(),
                    reason: format!("{} is not a teach command", other.kind()),
                }),
            }
        })
    }

    fn run<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        robot: &'a dyn Robot,
    ) -> BoxFuture<'a, Result<SessionReport, SessionEnd>> {
        Box::pin(async move {
            self.session(ctx, robot)
                .await
                .map(|r| SessionReport::Teach(Box::new(r)))
        })
    }

    fn models(&self) -> Vec<ObjectModel> {
        lock(&self.live)
            .iter()
            .cloned()
            .map(ObjectModel::Task)
            .collect()
    }
}

/// The demonstrations and where they are stored.
struct Demos {
    recordings: Vec<Recording>,
    ids: Vec<i64>,
}

/// The session's own demonstrations: generated and stored, or the store's latest.
async fn demonstrations(
    ctx: &SessionCtx,
    opts: &TeachOptions,
    robot_name: &str,
) -> Result<Demos, SessionEnd> {
    let task = opts.task.to_string();
    match opts.source {
        DemoSource::Generated => {
            let ranges = LayoutRanges::default();
            let teacher = TeacherConfig::default();
            let mut recordings = Vec::new();
            let mut ids = Vec::new();
            for k in 0..u64::from(opts.demos) {
                let seed = ctx.spec.seed.wrapping_mul(1_000).wrapping_add(k) ^ DEMO_SEED;
                let layout = random_layout(opts.task, &ranges, seed);
                let rec = demonstrate(opts.task, &layout, &teacher, seed)
                    .map_err(|e| teach_error("demos", e))?;
                if let Some(records) = &ctx.records {
                    let new = mantis_store::NewDemonstration {
                        task: task.clone(),
                        robot: robot_name.to_owned(),
                        session_id: ctx.record_id(),
                        track_ids: Vec::new(),
                        data: serde_json::json!({
                            "columns": rec.columns(),
                            "t_s": rec.time_s,
                            "rows": rec.rows(),
                            "source": "generated",
                            "seed": seed,
                            "objects": rec.objects.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
                            "joints": rec.joints,
                            "layout": layout.objects,
                            "kinematics": {"kind": "human_arm", "joints": rec.joints,
                                "upper_arm_m": 0.30, "forearm_m": 0.27, "hand_m": 0.08,
                                "shoulder_m": teacher.shoulder_m},
                            "rate_hz": teacher.rate_hz,
                        }),
                    };
                    match records.with(move |s| s.save_demonstration(&new)).await {
                        Ok(id) => ids.push(id),
                        Err(e) => ctx.log_line(format!("demonstration not stored: {e}")),
                    }
                }
                recordings.push(rec);
            }
            Ok(Demos { recordings, ids })
        }
        DemoSource::Stored => {
            let Some(records) = &ctx.records else {
                return Err(SessionEnd::Failed(EngineError::NoStore));
            };
            let t = task.clone();
            let mut stored = records
                .with(move |s| s.list_demonstrations(Some(&t)))
                .await
                .map_err(|e| SessionEnd::Failed(EngineError::Store(std::sync::Arc::new(e))))?;
            stored.sort_by_key(|d| std::cmp::Reverse(d.id));
            stored.truncate(opts.demos as usize);
            if stored.is_empty() {
                return Err(teach_error(
                    "source",
                    format!(
                        "the store has no demonstrations of {task}: record or import some, or use the generated ones"
                    ),
                ));
            }
            let mut recordings = Vec::new();
            let mut ids = Vec::new();
            for d in &stored {
                let series = mantis_store::series_of(d)
                    .map_err(|e| teach_error("source", format!("demonstration {}: {e}", d.id)))?;
                let rec = Recording::from_columns(&series.columns, &series.t_s, &series.rows)
                    .map_err(|e| teach_error("source", format!("demonstration {}: {e}", d.id)))?;
                recordings.push(rec);
                ids.push(d.id);
            }
            Ok(Demos { recordings, ids })
        }
    }
}

/// The trial's situation: objects placed within the demonstrated range, then changed as asked.
fn trial_layout(opts: &TeachOptions, seed: u64) -> Result<Layout, SessionEnd> {
    let mut layout = random_layout(opts.task, &LayoutRanges::default(), seed ^ TRIAL_SEED);
    if opts.swap_tables {
        layout = swap_tables(&layout);
    }
    if opts.board_scale != 1.0 {
        layout =
            scale_board(&layout, opts.board_scale).map_err(|e| teach_error("board_scale", e))?;
    }
    Ok(layout)
}

fn v3(p: &Vector3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Joint targets that put the tool at `world_p` with `world_r` (the chain's own IK).
fn ik_world(
    arm: &ArmModel,
    world_from_base: &Isometry3<f64>,
    world_p: [f64; 3],
    world_r: UnitQuaternion<f64>,
    seed_q: &[f64],
    seed: u64,
) -> Option<Vec<f64>> {
    let world_from_tool = Isometry3::from_parts(Vector3::from(world_p).into(), world_r);
    let target = mantis_math::IkTarget::Pose(world_from_base.inverse() * world_from_tool);
    solve(&arm.chain, &target, seed_q, seed).ok().map(|s| s.q)
}

/// A few damped least-squares steps of the free joints towards a tool position and
/// orientation (how the baseline's hand path is followed).
fn dls_track(kin: &ArmKinematics, q: &[f64], p: [f64; 3], r: &UnitQuaternion<f64>) -> Vec<f64> {
    let mut q = q.to_vec();
    let limits = kin.limits_rad();
    for _ in 0..8 {
        let now = kin.tool_pose(&q);
        let e_p = Vector3::from(p) - now.translation.vector;
        let e_r = (r * now.rotation.inverse()).scaled_axis();
        let mut e = DVector::zeros(6);
        e.fixed_rows_mut::<3>(0).copy_from(&e_p);
        e.fixed_rows_mut::<3>(3).copy_from(&(e_r * 0.3));
        let Ok(pinv) = mantis_teach::dls_pseudo_inverse(&kin.tool_jacobian(&q), 0.05) else {
            break;
        };
        let dq = pinv * e;
        let step = dq.amax();
        let scale = if step > 0.1 { 0.1 / step } else { 1.0 };
        for (i, v) in q.iter_mut().enumerate() {
            *v = (*v + scale * dq[i]).clamp(limits[i].0, limits[i].1);
        }
        if e_p.norm() < 1e-3 {
            break;
        }
    }
    q
}

/// The arm's closest approach to the obstacles (tool, wrist, elbow; the mug when held).
fn obstacle_distance(
    kin: &ArmKinematics,
    q: &[f64],
    held_mug: Option<[f64; 3]>,
    obstacles: &[Obstacle],
) -> Option<f64> {
    if obstacles.is_empty() {
        return None;
    }
    let mut pts = kin.body_points(q);
    pts.extend(held_mug);
    pts.iter()
        .flat_map(|p| obstacles.iter().map(move |o| o.distance_m(*p)))
        .reduce(f64::min)
}

/// The global planner of a reproduction, ready to plan the task from any moment of it.
struct GlobalPlanner {
    /// The arm with its volume.
    kin: ArmKinematics,
    config: PlannerConfig,
    global: GlobalConfig,
    /// When the task holds the mug (pick-and-place), on its time base.
    grasp: Option<(f64, f64)>,
}

impl GlobalPlanner {
    /// A plan from `q0` at `from_s` of the task to its end, the objects where they stand
    /// now; `holding`: the mug is in the hand now (held until the task lets it go), else it
    /// is held from the grasp on if that is still to come.
    #[allow(clippy::too_many_arguments)]
    async fn plan(
        &self,
        skill: &Skill,
        q0: &[f64],
        from_s: f64,
        objects: &[(String, [f64; 3])],
        obstacles: &[Obstacle],
        holding: bool,
    ) -> Result<Result<mantis_teach::GlobalPlan, mantis_teach::TeachError>, SessionEnd> {
        let held = match self.grasp {
            Some((_, b)) if holding => vec![(from_s.min(b), b, "mug".to_owned())],
            Some((a, b)) if from_s <= a => vec![(a, b, "mug".to_owned())],
            _ => Vec::new(),
        };
        let global = GlobalConfig {
            from_s: Some(from_s),
            ..self.global.clone()
        };
        let (model, kin, q0, objects, obstacles, config) = (
            skill.model.clone(),
            self.kin.clone(),
            q0.to_vec(),
            objects.to_vec(),
            obstacles.to_vec(),
            self.config.clone(),
        );
        tokio::task::spawn_blocking(move || {
            plan_global(
                &model, &kin, &q0, &objects, &obstacles, &held, &config, &global,
            )
        })
        .await
        .map_err(|e| {
            SessionEnd::Failed(EngineError::TaskFailed {
                what: "global planning".into(),
                source: std::sync::Arc::new(e),
            })
        })
    }
}

/// The mug as the global planner carries it (tool frame): a stack of spheres over its
/// cylinder, upright, centred where the demonstrations held it relative to the hand when the
/// gripper closed (`grasp_s`), with the tool at `rot`, the orientation the plan holds.
fn held_mug_shape(
    skill: &Skill,
    grasp_s: f64,
    rot: &UnitQuaternion<f64>,
) -> Option<mantis_teach::plan::HeldShape> {
    let r = skill
        .model
        .constraint("mug")?
        .gaussian_at(grasp_s, 1e-6)
        .ok()?
        .mean;
    let centre = Vector3::new(r[0], r[1], r[2]);
    let spheres_tool_m =
        kinematics::cover_segment(scene::MUG_HALF_HEIGHT_M, mantis_teach::task::MUG_RADIUS_M)
            .into_iter()
            .map(|(s, radius)| {
                let c = rot.inverse() * (centre + Vector3::z() * s);
                [c.x, c.y, c.z, radius]
            })
            .collect();
    Some(mantis_teach::plan::HeldShape {
        object: "mug".into(),
        spheres_tool_m,
    })
}

/// When the learned gripper closes and opens again, on the task's time base.
fn grasp_interval(skill: &Skill) -> Option<(f64, f64)> {
    let dt = skill.dt_s.max(0.02);
    let steps = (skill.duration_s / dt).ceil() as usize;
    let mut close = None;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let c = skill.gripper_closed_at(t);
        match (close, c) {
            (None, true) => close = Some(t),
            (Some(a), false) => return Some((a, t)),
            _ => {}
        }
    }
    close.map(|a| (a, skill.duration_s))
}

/// Joint constraints hold the robot's joints where the teacher's were, which means something
/// only when the teacher was this arm: every demonstration must have recorded the arm's
/// moving joints (a recording session on this robot does), which are kept in the order
/// the planners use; a teacher of other kinematics (a person, the generated teacher, another
/// robot) is refused by name.
fn in_arm_joints(
    arm: &ArmModel,
    robot: &str,
    recordings: &mut [Recording],
) -> Result<(), SessionEnd> {
    let names: Vec<String> = arm
        .chain
        .joints
        .iter()
        .filter(|j| j.kind == mantis_math::JointKind::Revolute)
        .map(|j| j.name.clone())
        .collect();
    for (k, r) in recordings.iter_mut().enumerate() {
        let columns: Option<Vec<usize>> = names
            .iter()
            .map(|n| r.joints.iter().position(|j| j == n))
            .collect();
        let Some(columns) = columns else {
            return Err(teach_error(
                "joint_constraints",
                format!(
                    "demonstration {} tracks the joints [{}], not {robot}'s {} [{}]: joint constraints need demonstrations recorded on this arm (a record session); leave them off for a teacher of other kinematics",
                    k + 1,
                    r.joints.join(", "),
                    arm.arm,
                    names.join(", ")
                ),
            ));
        };
        r.q_rad = r
            .q_rad
            .iter()
            .map(|q| columns.iter().map(|&c| q[c]).collect())
            .collect();
        r.joints.clone_from(&names);
    }
    Ok(())
}

fn phases(skill: &Skill) -> Vec<ConstraintPhases> {
    skill
        .tight_phases()
        .into_iter()
        .map(|(constraint, spans)| ConstraintPhases {
            constraint,
            tight_s: spans.into_iter().map(|(a, b)| [a, b]).collect(),
        })
        .collect()
}

/// What one reproduction did, before it is scored.
struct Run {
    tool_path: Vec<[f64; 3]>,
    min_obstacle_m: Option<f64>,
    duration_s: f64,
    planning_s: f64,
    no_plan: Option<String>,
    mug_lifted: bool,
    /// The obstacle in the scene at the end (the session's, or one an operator placed).
    obstacle: ObstacleKind,
}

impl Teach {
    fn show(&self, f: impl FnOnce(&mut TaskModelView)) {
        if let Some(v) = lock(&self.live).as_mut() {
            f(v);
        }
    }

    async fn session(
        &self,
        ctx: &SessionCtx,
        robot: &dyn Robot,
    ) -> Result<TeachReport, SessionEnd> {
        let d = robot.description().clone();
        let opts = options(ctx);
        opts.validate()?;
        let arm = pick_arm(&d, &opts)?;
        let tel = ctx.telemetry.get();
        viz::show_layout(tel.as_ref(), &ctx.id);
        ctx.set_progress(0.0, Some("demonstrations".into()));
        let mut demos = demonstrations(ctx, &opts, &d.robot).await?;
        if opts.joint_constraints {
            in_arm_joints(&arm, &d.robot, &mut demos.recordings)?;
        }
        viz::log_demos(
            tel.as_ref(),
            &ctx.id,
            &demos
                .recordings
                .iter()
                .map(|r| r.hand_m.clone())
                .collect::<Vec<_>>(),
        );
        ctx.set_progress(0.02, Some("learning".into()));
        let started = Instant::now();
        let (task, recs) = (opts.task, demos.recordings.clone());
        let skill =
            tokio::task::spawn_blocking(move || learn_skill(task, &recs, &SkillConfig::default()))
                .await
                .map_err(|e| {
                    SessionEnd::Failed(EngineError::TaskFailed {
                        what: "learning the task".into(),
                        source: std::sync::Arc::new(e),
                    })
                })?
                .map_err(|e| teach_error("demos", e))?;
        let learning_s = started.elapsed().as_secs_f64();
        let constraints = phases(&skill);
        ctx.log_line(format!(
            "learned {} from {} demonstrations in {:.0} ms: horizon {:.1} s, constraints {}",
            opts.task,
            demos.recordings.len(),
            learning_s * 1e3,
            skill.duration_s,
            skill
                .model
                .constraints
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
        *lock(&self.live) = Some(TaskModelView {
            task: opts.task.to_string(),
            demos: opts.demos,
            horizon_s: skill.duration_s,
            phase: "learned".into(),
            time_s: 0.0,
            relevance: skill.relevance(0.0),
            constraints: constraints.clone(),
            trials_done: 0,
            successes: 0,
        });
        let tpgmm = if opts.planner == Planner::Tpgmm {
            Some(fit_baseline(&skill, &demos.recordings)?)
        } else {
            None
        };
        let reference_coverage =
            (opts.task == TaskKind::Wipe).then(|| teacher_coverage(&demos.recordings));
        let mut runner = Runner::new(ctx, robot, d.clone());
        let seeds: Vec<u64> = ctx.spec.trial_seeds().collect();
        let mut trials = Vec::new();
        for (k, &seed) in seeds.iter().enumerate() {
            ctx.set_progress(
                0.05 + 0.95 * k as f64 / seeds.len() as f64,
                Some(format!("trial {} of {}", k + 1, seeds.len())),
            );
            runner.seed = seed;
            let trial = self
                .trial(
                    &mut runner,
                    &arm,
                    &opts,
                    &skill,
                    tpgmm.as_ref(),
                    seed,
                    reference_coverage,
                )
                .await?;
            ctx.log_line(format!(
                "trial {} (seed {seed}): {}, error {:.1} mm{}{}",
                k + 1,
                if trial.success { "success" } else { "failed" },
                trial.final_error_m * 1e3,
                trial
                    .min_obstacle_distance_m
                    .map_or_else(String::new, |m| format!(", obstacle {:.0} mm", m * 1e3)),
                trial
                    .failure
                    .as_ref()
                    .map_or_else(String::new, |f| format!(" ({f})")),
            ));
            let ok = trial.success;
            self.show(|v| {
                v.trials_done += 1;
                v.successes += u32::from(ok);
            });
            trials.push(trial);
        }
        self.show(|v| v.phase = "done".into());
        let success_rate = if trials.is_empty() {
            0.0
        } else {
            trials.iter().filter(|t| t.success).count() as f64 / trials.len() as f64
        };
        let report = TeachReport {
            robot: d.robot.clone(),
            arm: arm.arm.clone(),
            task: opts.task.to_string(),
            demos: demos.recordings.len() as u32,
            source: opts.source.to_string(),
            planner: opts.planner.to_string(),
            obstacle: opts.obstacle.to_string(),
            swap_tables: opts.swap_tables,
            board_scale: opts.board_scale,
            trials,
            success_rate,
            constraints,
            learning_s,
            horizon_s: skill.duration_s,
            demonstration_ids: demos.ids,
            teacher_coverage: reference_coverage,
        };
        store_task(ctx, &report, &skill).await;
        Ok(report)
    }

    #[allow(clippy::too_many_arguments)]
    async fn trial(
        &self,
        runner: &mut Runner<'_>,
        arm: &ArmModel,
        opts: &TeachOptions,
        skill: &Skill,
        tpgmm: Option<&TpGmm>,
        seed: u64,
        reference_coverage: Option<f64>,
    ) -> Result<TeachTrial, SessionEnd> {
        let (ctx, robot) = (runner.ctx, runner.robot);
        let layout = trial_layout(opts, seed)?;
        {
            let _gate = ctx.motion_gate.lock().await;
            robot.reset(seed).wait_async().await?;
        }
        let state = runner.step(CHUNK_S).await?;
        if prepare(
            ctx,
            robot,
            &runner.d,
            arm,
            &state,
            opts.task,
            &layout,
            opts.obstacle,
            seed,
            None,
        )
        .await?
        .is_none()
        {
            return Ok(TeachTrial {
                seed,
                failure: Some("unreachable".into()),
                layout: layout.objects.clone(),
                ..TeachTrial::default()
            });
        }
        let state = runner.step(0.3).await?;
        runner.base_hold = Some(state.base);
        let world_from_base = world_from_base(&state);
        let kin = ArmKinematics::new(
            arm.chain.clone(),
            world_from_base,
            chain_q(arm, &state),
            hand_depth_m(opts.task),
        );
        let objects0 = scene::objects(&state, &skill.objects);
        let obstacles = scene::obstacles(&runner.d, &state, opts.obstacle);
        let tel = ctx.telemetry.get();
        viz::log_constraints(tel.as_ref(), &ctx.id, skill, &objects0, state.sim_time_s);
        viz::log_obstacles(tel.as_ref(), &ctx.id, &obstacles);
        self.show(|v| v.phase = "reproducing".into());
        let run = self
            .reproduce(
                runner, arm, &kin, opts, skill, tpgmm, obstacles, &layout, seed,
            )
            .await?;
        let state = runner.step(SETTLE_S).await?;
        let mut trial = score(opts, &layout, &state, run, reference_coverage);
        trial.seed = seed;
        Ok(trial)
    }

    #[allow(clippy::too_many_arguments)]
    async fn reproduce(
        &self,
        runner: &mut Runner<'_>,
        arm: &ArmModel,
        kin: &ArmKinematics,
        opts: &TeachOptions,
        skill: &Skill,
        tpgmm: Option<&TpGmm>,
        mut obstacles: Vec<Obstacle>,
        layout: &Layout,
        seed: u64,
    ) -> Result<Run, SessionEnd> {
        let ctx = runner.ctx;
        let robot = runner.robot;
        let dt = skill.dt_s.clamp(0.02, 0.2);
        let steps = (skill.duration_s / dt).ceil() as usize;
        // The task's clock ticks once per step of its time base, or once per layer of a
        // global plan.
        let layers = if opts.planner == Planner::Global {
            GLOBAL_LAYERS_PER_STEP
        } else {
            1
        };
        let tick = dt / layers as f64;
        let ticks = steps * layers;
        let state = runner.step(0.0).await?;
        let q_start = kin.free_of(&chain_q(arm, &state));
        let start_rot = kin.tool_pose(&q_start).rotation;
        let config = PlannerConfig {
            use_joint_constraints: opts.joint_constraints,
            hold_orientation: Some(start_rot),
            dt_s: dt,
            max_joint_step_rad: MAX_JOINT_STEP_RAD,
            clearance_m: CLEARANCE_M,
            influence_m: INFLUENCE_M,
            ..PlannerConfig::default()
        };
        let objects0 = scene::objects(&state, &skill.objects);
        let planning = Instant::now();
        let mut planning_s = 0.0;
        // The whole horizon planned first (global, baseline) or step by step (incremental).
        let mut plan: Option<Vec<Vec<f64>>> = None;
        // The task's step the plan's first configuration is for (a global plan made again
        // from where the arm is starts later), and how to plan again.
        let mut plan_k0 = 0usize;
        let mut global: Option<GlobalPlanner> = None;
        // Steps incrementally (the incremental planner), and for every planner says where
        // the task wants the hand when the gripper is to act, bringing it there.
        let mut local = Incremental::new(
            &skill.model,
            PlannerConfig {
                max_joint_step_rad: MAX_JOINT_STEP_RAD / layers as f64,
                ..config.clone()
            },
        )
        .map_err(|e| teach_error("planner", e))?;
        match opts.planner {
            Planner::Incremental => {}
            Planner::Global => {
                // What the arm carries is kept clear of the obstacles too, and the arm by
                // its links' volume, not only its joints.
                let grasp = match opts.task {
                    TaskKind::PickPlace => grasp_interval(skill),
                    TaskKind::Wipe => None,
                };
                let g = GlobalPlanner {
                    kin: kin.clone().with_volume(&runner.d.geoms, HAND_RADIUS_M),
                    // A mug is round: as in the incremental steps, the grasp keeps its tilt
                    // but may turn about the vertical.
                    config: PlannerConfig {
                        dt_s: tick,
                        heading_sigma_rad: (opts.task == TaskKind::PickPlace)
                            .then_some(GLOBAL_HEADING_SIGMA_RAD),
                        ..config.clone()
                    },
                    global: GlobalConfig {
                        seed,
                        held_shapes: grasp
                            .and_then(|(a, _)| held_mug_shape(skill, a, &start_rot))
                            .into_iter()
                            .collect(),
                        ..GlobalConfig::default()
                    },
                    grasp,
                };
                let result = g
                    .plan(skill, &q_start, 0.0, &objects0, &obstacles, false)
                    .await?;
                planning_s = planning.elapsed().as_secs_f64();
                match result {
                    Ok(p) => {
                        plan = Some(p.q_rad);
                        global = Some(g);
                    }
                    Err(e) => {
                        ctx.log_line(format!("no global plan: {e}"));
                        return Ok(Run {
                            tool_path: Vec::new(),
                            min_obstacle_m: None,
                            duration_s: 0.0,
                            planning_s,
                            no_plan: Some(e.to_string()),
                            mug_lifted: false,
                            obstacle: opts.obstacle,
                        });
                    }
                }
            }
            Planner::Tpgmm => {
                let Some(model) = tpgmm else {
                    return Err(teach_error("planner", "the baseline was not fitted"));
                };
                let frames: Vec<mantis_teach::Frame> = skill
                    .objects
                    .iter()
                    .map(|n| mantis_teach::Frame {
                        origin_m: objects0
                            .iter()
                            .find(|(o, _)| o == n)
                            .map_or([0.0; 3], |(_, p)| *p),
                    })
                    .collect();
                let times: Vec<f64> = (0..=steps).map(|k| k as f64 * dt).collect();
                let path = model
                    .reproduce(&frames, &times)
                    .map_err(|e| teach_error("planner", e))?;
                let mut q = q_start.clone();
                let mut out = Vec::with_capacity(path.len());
                for p in &path {
                    q = dls_track(kin, &q, *p, &start_rot);
                    out.push(q.clone());
                }
                planning_s = planning.elapsed().as_secs_f64();
                plan = Some(out);
            }
        }
        let mut closed = false;
        let mut held = false;
        let mut mug_lifted = false;
        let mut tool_path = Vec::with_capacity(steps + 1);
        let mut min_obstacle_m: Option<f64> = None;
        let t0 = state.sim_time_s;
        let mut last_state = state;
        // The task's clock: it waits while the hand is not yet where the gripper is to act.
        let mut k = 0usize;
        let mut waited_s = 0.0;
        // Robot time spent catching up with the plan's current layer.
        let mut follow_s = 0.0;
        let mut obstacle = opts.obstacle;
        while k <= ticks {
            let t = k as f64 * tick;
            let placed = lock(&self.placed).take();
            if let Some((kind, at_m)) = placed {
                {
                    let _gate = ctx.motion_gate.lock().await;
                    scene::place_obstacle(robot, opts.task, layout, kind, at_m).await?;
                }
                let s = runner.step(0.0).await?;
                obstacles = scene::obstacles(&runner.d, &s, kind);
                obstacle = kind;
                viz::log_obstacles(ctx.telemetry.get().as_ref(), &ctx.id, &obstacles);
                if plan.take().is_some() {
                    ctx.log_line(format!(
                        "obstacle {kind} placed: the plan made without it gives way to incremental steps"
                    ));
                } else {
                    ctx.log_line(format!("obstacle {kind} placed at {t:.1} s of the task"));
                }
            }
            let state = last_state.clone();
            let q = kin.free_of(&chain_q(arm, &state));
            let tool = v3(&kin.tool_pose(&q).translation.vector);
            tool_path.push(tool);
            let objects = scene::objects(&state, &skill.objects);
            let mug = objects.iter().find(|(n, _)| n == "mug").map(|(_, p)| *p);
            if let Some(m) = mug
                && held
                && m[2] > scene::TABLE_TOP_M + scene::MUG_HALF_HEIGHT_M + 0.05
            {
                mug_lifted = true;
            }
            let dmin = obstacle_distance(kin, &q, if held { mug } else { None }, &obstacles);
            if let Some(dm) = dmin {
                min_obstacle_m = Some(min_obstacle_m.map_or(dm, |m: f64| m.min(dm)));
            }
            let want_closed = skill.gripper_closed_at(t);
            // Local steps only: a global plan is followed as planned, but the steps that bring
            // the hand to a grasp it waits for close in the same way.
            local.set_focus(if closed { None } else { grasp_focus(skill, t) }.as_deref());
            let mut advance = true;
            if want_closed != closed {
                // Grasp and release where the task wants the hand, not merely when.
                let target = local.target_position(t, &objects).ok().flatten();
                let off_m = target.map_or(0.0, |p| dist(p, tool));
                if off_m > EVENT_TOLERANCE_M && waited_s < EVENT_WAIT_S {
                    advance = false;
                    waited_s += tick * TIME_SCALE;
                }
            }
            if want_closed != closed && advance {
                // The hand had to be brought there off the plan: the plan lags behind.
                let late = waited_s > 0.0;
                waited_s = 0.0;
                closed = want_closed;
                {
                    let _gate = ctx.motion_gate.lock().await;
                    robot
                        .set_gripper(&arm.arm, if closed { 0.0 } else { GRIPPER_OPEN_M })
                        .wait_async()
                        .await?;
                }
                held = closed && mug.is_some_and(|m| dist(m, tool) < GRASP_RADIUS_M);
                local.set_held(held.then_some("mug"));
                // Rejoining a plan the arm left would sweep the hand back through what it
                // just grasped or placed: the rest is planned again from here.
                if late && let (Some(g), Some(_)) = (&global, &plan) {
                    let started = Instant::now();
                    let result = g.plan(skill, &q, t, &objects, &obstacles, held).await?;
                    planning_s += started.elapsed().as_secs_f64();
                    match result {
                        Ok(p) => {
                            plan = Some(p.q_rad);
                            plan_k0 = k;
                        }
                        Err(e) => {
                            ctx.log_line(format!(
                                "no global plan from {t:.1} s: {e}; incremental steps go on"
                            ));
                            plan = None;
                        }
                    }
                }
            }
            // A plan is followed; while the gripper waits for the hand, the local step
            // places it.
            let next = match &plan {
                Some(p) if advance => {
                    // A plan's layers may be far apart (it jumps over an obstacle in a
                    // step); the arm follows it at a bounded joint speed, a held mug would
                    // slip out of a faster swing, and the task's clock waits meanwhile.
                    let goal = p
                        .get(k.saturating_sub(plan_k0).min(p.len().saturating_sub(1)))
                        .cloned()
                        .unwrap_or(q.clone());
                    let far = goal
                        .iter()
                        .zip(&q)
                        .map(|(g, c)| (g - c).abs())
                        .fold(0.0, f64::max);
                    let bound = PLAN_FOLLOW_STEP_RAD / layers as f64;
                    if far > bound && follow_s < EVENT_WAIT_S {
                        advance = false;
                        follow_s += tick * TIME_SCALE;
                        let s = bound / far;
                        q.iter().zip(&goal).map(|(c, g)| c + s * (g - c)).collect()
                    } else {
                        follow_s = 0.0;
                        goal
                    }
                }
                _ => {
                    let p = &mut local;
                    if opts.task == TaskKind::PickPlace {
                        // A mug is round: the grasp keeps its tilt but may turn about the
                        // vertical, wherever the arm finds that easier.
                        let now = kin.tool_pose(&q).rotation;
                        p.set_hold_orientation(Some(
                            UnitQuaternion::from_axis_angle(
                                &Vector3::z_axis(),
                                heading_rad(&now) - heading_rad(&start_rot),
                            ) * start_rot,
                        ));
                    }
                    let started = Instant::now();
                    let next = p.step(t, &q, kin, &objects, &obstacles);
                    planning_s += started.elapsed().as_secs_f64();
                    match next {
                        Ok(n) => n,
                        Err(e) => {
                            ctx.log_line(format!("reproduction step at {t:.1} s failed: {e}"));
                            q.clone()
                        }
                    }
                }
            };
            runner.command(arm, &kin.full(&next)).await?;
            last_state = runner.step(tick * TIME_SCALE).await?;
            if advance {
                k += 1;
            }
            self.show(|v| {
                v.time_s = t;
                v.relevance = skill.relevance(t);
            });
            if k.is_multiple_of(5) {
                viz::log_reproduction(
                    ctx.telemetry.get().as_ref(),
                    &ctx.id,
                    last_state.sim_time_s,
                    &tool_path,
                    dmin,
                );
            }
        }
        Ok(Run {
            duration_s: last_state.sim_time_s - t0,
            tool_path,
            min_obstacle_m,
            planning_s,
            no_plan: None,
            mug_lifted,
            obstacle,
        })
    }
}

/// The workshop made ready for one demonstration or reproduction: every other arm tucked
/// away, the arm at its start with its gripper open, the layout arranged. The base stands
/// back `stand_back_m` (a demonstration's, to go through it again where it was recorded),
/// else as little as lets the arm reach. Returns how far it stands back; `None`: the start
/// or the task's key poses are out of the arm's reach. Call between steps (takes the motion
/// gate).
#[allow(clippy::too_many_arguments)]
pub(crate) async fn prepare(
    ctx: &SessionCtx,
    robot: &dyn Robot,
    d: &RobotDescription,
    arm: &ArmModel,
    state: &mantis_backends::api::RobotState,
    task: TaskKind,
    layout: &Layout,
    obstacle: ObstacleKind,
    seed: u64,
    stand_back_m: Option<f64>,
) -> Result<Option<f64>, SessionEnd> {
    // The tool keeps the orientation of the arm's ready pose (pointing ahead), turned about
    // its pointing axis so that the fingers close horizontally: around a standing mug.
    let ready_q = d
        .end_effectors
        .iter()
        .find(|e| e.arm == arm.arm && e.ready_q.len() == arm.chain.len())
        .map(|e| e.ready_q.clone());
    let ready_rot = ready_q
        .as_ref()
        .and_then(|q| arm.chain.fk(q).ok())
        .map_or_else(UnitQuaternion::identity, |t| t.rotation);
    let closing = mantis_robot::definitions::definition(&d.robot)
        .and_then(|r| r.arm(&arm.arm))
        .and_then(|a| a.closing_axis_in_tool);
    let start_rot = closing.map_or(ready_rot, |a| level_fingers(ready_rot, Vector3::from(a)));
    // The base stands so that the arm's shoulder faces the middle of the work area (y = 0),
    // where the teacher stood, as close to the tables as its body clears them and lets the
    // arm reach its start and the task's key poses with the tool pointing ahead (a long arm
    // stands back).
    let shoulder_y = shoulder_in_base(arm, &chain_q(arm, state))[1];
    let at = |back_m: f64| BasePose {
        x_m: -back_m,
        y_m: -shoulder_y,
        yaw_rad: 0.0,
    };
    {
        let _gate = ctx.motion_gate.lock().await;
        robot.set_base_pose(at(0.0)).wait_async().await?;
    }
    let state = &ctx.publish_state(robot.state().wait_async().await?, false);
    // The start is solved from the arm's ready pose, not from wherever the last trial left
    // the arm: a trial must not depend on the one before (nor a shard on the others), and
    // the ready pose is the arm's comfortable branch (elbow and wrist away from limits).
    let q0 = ready_q.unwrap_or_else(|| chain_q(arm, state));
    let keys = key_poses(task, layout);
    // Pick-and-place turns the tool about the vertical as it likes (the mug is round).
    let headings: &[f64] = match task {
        TaskKind::PickPlace => &KEY_HEADINGS_RAD,
        TaskKind::Wipe => &[0.0],
    };
    let backs: Vec<f64> = if let Some(b) = stand_back_m {
        vec![b]
    } else {
        let clear_m = scene::base_clearance_back_m(d, state, task, layout)?;
        (0..=BASE_BACK_STEPS)
            .map(|k| clear_m + f64::from(k) * BASE_BACK_STEP_M)
            .collect()
    };
    let placed = backs.into_iter().find_map(|back_m| {
        let world_from_base = Isometry3::translation(-back_m, 0.0, 0.0) * world_from_base(state);
        let shoulder_world = world_from_base * nalgebra::Point3::from(shoulder_in_base(arm, &q0));
        // The nearest start ahead of the shoulder the arm reaches: an arm with a long hand
        // (Zora's) folds its elbow past its limits close in.
        let start_q = (0..=START_AHEAD_STEPS).find_map(|j| {
            let mut p = [0, 1, 2].map(|i| shoulder_world[i] + START_TOOL_FROM_SHOULDER_M[i]);
            p[0] += f64::from(j) * START_AHEAD_STEP_M;
            ik_world(arm, &world_from_base, p, start_rot, &q0, seed)
        })?;
        keys.iter()
            .all(|p| {
                headings.iter().any(|h| {
                    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), *h) * start_rot;
                    ik_world(arm, &world_from_base, *p, r, &start_q, seed)
                        .is_some_and(|q| clear_of_limits(&arm.chain, &q))
                })
            })
            .then_some((back_m, world_from_base, start_q))
    });
    let Some((back_m, world_from_base, start_q)) = placed else {
        return Ok(None);
    };
    if back_m > 0.0 {
        ctx.log_line(format!(
            "the base stands {back_m:.2} m back so the arm reaches its start and the task's key poses clear of its joint limits"
        ));
        let _gate = ctx.motion_gate.lock().await;
        robot.set_base_pose(at(back_m)).wait_async().await?;
    }
    let mut teleport = Vec::new();
    for other in arm_models(d)?.iter().filter(|a| a.arm != arm.arm) {
        let q0 = chain_q(other, state);
        if let Some(q) = ik_world(other, &world_from_base, TUCK_TOOL_M, start_rot, &q0, seed) {
            teleport.extend(super::reach::arm::targets(other, &q));
        }
    }
    teleport.extend(super::reach::arm::targets(arm, &start_q));
    let _gate = ctx.motion_gate.lock().await;
    if ctx.estopped() {
        return Err(SessionEnd::Failed(EngineError::EmergencyStopped {
            session: ctx.id.clone(),
        }));
    }
    robot
        .set_joint_positions(teleport.clone())
        .wait_async()
        .await?;
    robot.set_joint_targets(teleport).wait_async().await?;
    robot
        .set_gripper(&arm.arm, GRIPPER_OPEN_M)
        .wait_async()
        .await?;
    scene::arrange(robot, task, layout, obstacle).await?;
    // Published before the gate opens: what runs next (a jog, a recording's first frame)
    // starts from the arranged robot, not from a state before the teleport.
    ctx.publish_state(robot.state().wait_async().await?, false);
    Ok(Some(back_m))
}

/// Where the tool must get to for the task, in the layout (world, m): pick-and-place the mug
/// and its place on table_b, wiping the middle of the marked area.
fn key_poses(task: TaskKind, layout: &Layout) -> Vec<[f64; 3]> {
    match task {
        TaskKind::PickPlace => ["mug", "table_b"]
            .iter()
            .filter_map(|n| layout.get(n))
            .map(|p| {
                [
                    p[0],
                    p[1],
                    p[2].max(scene::TABLE_TOP_M + scene::MUG_HALF_HEIGHT_M),
                ]
            })
            .collect(),
        TaskKind::Wipe => {
            let markers: Vec<[f64; 3]> = mantis_teach::task::MARKERS
                .iter()
                .filter_map(|n| layout.get(n))
                .collect();
            if markers.is_empty() {
                return Vec::new();
            }
            let n = markers.len() as f64;
            vec![[0, 1, 2].map(|i| markers.iter().map(|m| m[i]).sum::<f64>() / n)]
        }
    }
}

/// `rot` turned about its own x axis (the way the tool points) by the smallest angle that
/// makes the finger closing direction `closing` (tool frame, across x) horizontal.
fn level_fingers(rot: UnitQuaternion<f64>, closing: Vector3<f64>) -> UnitQuaternion<f64> {
    // The world's up in the tool frame; the closing axis turned by θ about x is level when
    // c·(u_y a_y + u_z a_z) + s·(u_z a_y − u_y a_z) = 0.
    let u = rot.inverse() * Vector3::z();
    let (p, q) = (
        u.y * closing.y + u.z * closing.z,
        u.z * closing.y - u.y * closing.z,
    );
    let theta = (-p).atan2(q);
    // Of the two solutions θ and θ ± π, the smaller turn.
    let theta = if theta > std::f64::consts::FRAC_PI_2 {
        theta - std::f64::consts::PI
    } else if theta < -std::f64::consts::FRAC_PI_2 {
        theta + std::f64::consts::PI
    } else {
        theta
    };
    rot * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), theta)
}

/// Which way a tool points in the horizontal plane (its x axis), rad.
fn heading_rad(r: &UnitQuaternion<f64>) -> f64 {
    let x = r * Vector3::x();
    x.y.atan2(x.x)
}

/// A key pose the arm reaches only with a joint at its limit (Zora's elbow folded all the
/// way) is not one it can work in: the incremental steps pin the joint there and lose the
/// grasp's orientation. Revolute joints keep this far inside their limits (rad).
const KEY_POSE_LIMIT_MARGIN_RAD: f64 = 0.35;

fn clear_of_limits(chain: &mantis_math::KinematicChain, q: &[f64]) -> bool {
    chain
        .joints
        .iter()
        .zip(q)
        .all(|(j, q)| match (j.kind, j.limits) {
            (mantis_math::JointKind::Revolute, Some([lo, hi]))
                if hi - lo > 4.0 * KEY_POSE_LIMIT_MARGIN_RAD =>
            {
                (lo + KEY_POSE_LIMIT_MARGIN_RAD..=hi - KEY_POSE_LIMIT_MARGIN_RAD).contains(q)
            }
            _ => true,
        })
}

/// The arm's shoulder (its first revolute joint) in the base frame.
fn shoulder_in_base(arm: &ArmModel, q: &[f64]) -> [f64; 3] {
    // With the lifting joints (PR2's torso) at their lowest: a start placed from the
    // shoulder must not depend on where the previous trial or episode left the torso.
    let q: Vec<f64> = arm
        .chain
        .joints
        .iter()
        .zip(q)
        .map(|(j, q)| match (j.kind, j.limits) {
            (mantis_math::JointKind::Prismatic, Some([lower, _])) => lower,
            _ => *q,
        })
        .collect();
    let links = arm.chain.fk_all(&q);
    let first = arm
        .chain
        .joints
        .iter()
        .position(|j| j.kind == mantis_math::JointKind::Revolute)
        .unwrap_or(0);
    let p = links
        .get(first)
        .map_or(arm.chain.base_from_root.translation.vector, |l| {
            l.translation.vector
        });
    [p.x, p.y, p.z]
}

/// How much of the marked area the teacher's own strokes covered, on average over the
/// demonstrations (each in its own layout, read from where the markers were tracked).
fn teacher_coverage(recs: &[Recording]) -> f64 {
    let covs: Vec<f64> = recs
        .iter()
        .map(|r| {
            let layout = Layout {
                objects: r
                    .objects
                    .iter()
                    .filter_map(|(n, track)| Some((n.clone(), *track.first()?)))
                    .collect(),
            };
            wipe_coverage(&layout, &r.hand_m, SPONGE_RADIUS_M, CONTACT_TOLERANCE_M).fraction
        })
        .collect();
    if covs.is_empty() {
        1.0
    } else {
        covs.iter().sum::<f64>() / covs.len() as f64
    }
}

/// The TP-GMM baseline fitted on the same demonstrations, prepared as TP-GMM pipelines
/// prepare theirs: idle frames trimmed as for the thesis's method, every demonstration's
/// time normalised to the task's horizon (TP-GMM regresses on time, so speed differences
/// would blur its components); each object's first position is a task frame.
fn fit_baseline(skill: &Skill, recs: &[Recording]) -> Result<TpGmm, SessionEnd> {
    let trim = SkillConfig::default().trim_speed_m_s;
    let recs: Vec<Recording> = recs
        .iter()
        .map(|r| trim.map_or_else(|| r.clone(), |v| mantis_teach::trim_idle(r, v)))
        .collect();
    let demos: Vec<mantis_teach::TpGmmDemo> = recs
        .iter()
        .map(|r| {
            let t0 = r.time_s.first().copied().unwrap_or(0.0);
            let span = (r.time_s.last().copied().unwrap_or(t0) - t0).max(1e-6);
            let scale = skill.duration_s / span;
            let frames = skill
                .objects
                .iter()
                .map(|n| mantis_teach::Frame {
                    origin_m: r
                        .objects
                        .iter()
                        .find(|(o, _)| o == n)
                        .and_then(|(_, p)| p.first().copied())
                        .unwrap_or([0.0; 3]),
                })
                .collect();
            (
                r.time_s.iter().map(|t| (t - t0) * scale).collect(),
                r.hand_m.clone(),
                frames,
            )
        })
        .collect();
    let config = TpGmmConfig {
        components: TPGMM_COMPONENTS,
        ..TpGmmConfig::default()
    };
    mantis_teach::fit_tpgmm(&demos, &config).map_err(|e| teach_error("planner", e))
}

/// How long before the gripper closes the hand closes in on what it is to take alone (task
/// time, s): the teacher's last approach, the descent onto the mug, takes 0.9 s.
const APPROACH_S: f64 = 1.0;

/// The object the hand closes in on at task time `t_s` with the gripper open: with a grasp
/// within [`APPROACH_S`], the object constraint most relevant when it closes; `None`
/// otherwise. Only grasps: focusing the descent of a place on the table alone let PR2's hand
/// drift off while it lowered the mug (5 of 60 trials misplaced, none with the product).
fn grasp_focus(skill: &Skill, t_s: f64) -> Option<String> {
    const SCAN_S: f64 = 0.05;
    let closes_s = (0..=(APPROACH_S / SCAN_S).round() as usize)
        .map(|i| t_s + i as f64 * SCAN_S)
        .find(|&t| skill.gripper_closed_at(t))?;
    skill
        .relevance(closes_s)
        .into_iter()
        .filter(|(n, _)| skill.objects.contains(n))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(n, _)| n)
}

/// What the simulation did, judged by the task's criterion.
fn score(
    opts: &TeachOptions,
    layout: &Layout,
    state: &mantis_backends::api::RobotState,
    run: Run,
    reference_coverage: Option<f64>,
) -> TeachTrial {
    let mut trial = TeachTrial {
        seed: 0,
        duration_s: run.duration_s,
        min_obstacle_distance_m: run.min_obstacle_m,
        layout: layout.objects.clone(),
        planning_s: run.planning_s,
        ..TeachTrial::default()
    };
    if run.no_plan.is_some() {
        trial.failure = Some("no_plan".into());
        trial.final_error_m = f64::NAN;
        return trial;
    }
    let collided = run.min_obstacle_m.is_some_and(|d| d <= 0.0);
    match opts.task {
        TaskKind::PickPlace => {
            let mug = state
                .world_from_bodies
                .iter()
                .find(|(n, _)| n == "mug")
                .map(|(_, p)| p.to_isometry());
            let Some(mug) = mug else {
                trial.failure = Some("dropped".into());
                return trial;
            };
            let p = v3(&mug.translation.vector);
            trial.final_error_m = placement_error_m(layout, p);
            let upright = (mug.rotation * Vector3::z()).z > 20f64.to_radians().cos();
            let on_table = (p[2] - (scene::TABLE_TOP_M + scene::MUG_HALF_HEIGHT_M)).abs() < 0.02;
            trial.success =
                !collided && upright && on_table && trial.final_error_m <= PLACE_TOLERANCE_M;
            trial.failure = if trial.success {
                None
            } else if collided {
                Some("collision".into())
            } else if !run.mug_lifted {
                Some("missed".into())
            } else if run.obstacle != ObstacleKind::None && trial.final_error_m > STUCK_M {
                // Carried, but let go far from table_b: the obstacle held the hand up.
                Some("stuck".into())
            } else if !upright {
                Some("tipped".into())
            } else if !on_table {
                Some("dropped".into())
            } else {
                Some("misplaced".into())
            };
        }
        TaskKind::Wipe => {
            let cov = wipe_coverage(layout, &run.tool_path, SPONGE_RADIUS_M, CONTACT_TOLERANCE_M);
            trial.coverage = Some(cov.fraction);
            trial.final_error_m = cov.outside_max_m;
            let need = reference_coverage.unwrap_or(1.0)
                * if run.obstacle == ObstacleKind::None {
                    WIPE_COVERAGE
                } else {
                    WIPE_COVERAGE_WITH_OBSTACLE
                };
            trial.success = !collided && cov.fraction >= need && cov.outside_max_m <= WIPE_STRAY_M;
            trial.failure = if trial.success {
                None
            } else if collided {
                Some("collision".into())
            } else if cov.outside_max_m > WIPE_STRAY_M {
                Some("strayed".into())
            } else {
                Some("uncovered".into())
            };
        }
    }
    trial
}

/// The learned task as a store model, naming the demonstrations it came from.
async fn store_task(ctx: &SessionCtx, report: &TeachReport, skill: &Skill) {
    let Some(records) = &ctx.records else {
        return;
    };
    let model = mantis_store::NewModel {
        kind: "task".into(),
        name: Some(report.task.clone()),
        session_id: ctx.record_id(),
        track_ids: Vec::new(),
        settings: serde_json::json!({
            "task": report.task,
            "demos": report.demos,
            "demonstration_ids": report.demonstration_ids,
            "source": report.source,
        }),
        model: serde_json::json!({
            "horizon_s": skill.duration_s,
            "dt_s": skill.dt_s,
            "objects": skill.objects,
            "constraints": report.constraints,
            "success_rate": report.success_rate,
        }),
    };
    if let Err(e) = records.with(move |store| store.save_model(&model)).await {
        ctx.log_line(format!("task model not stored: {e}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_approach_to_a_grasp_focuses_on_the_mug() {
        use mantis_teach::{LayoutRanges, TeacherConfig, demonstrate, random_layout};
        let recs: Vec<Recording> = (0..4)
            .map(|i| {
                let layout = random_layout(TaskKind::PickPlace, &LayoutRanges::default(), 10 + i);
                demonstrate(
                    TaskKind::PickPlace,
                    &layout,
                    &TeacherConfig::default(),
                    100 + i,
                )
                .unwrap()
            })
            .collect();
        let skill =
            mantis_teach::learn_skill(TaskKind::PickPlace, &recs, &SkillConfig::default()).unwrap();
        let closes_s = skill
            .model
            .time_s
            .iter()
            .copied()
            .find(|&t| skill.gripper_closed_at(t))
            .unwrap();
        assert_eq!(grasp_focus(&skill, closes_s - 0.5).as_deref(), Some("mug"));
        assert_eq!(grasp_focus(&skill, closes_s - APPROACH_S - 0.2), None);
        assert_eq!(grasp_focus(&skill, 0.0), None);
    }

    #[test]
    fn a_pose_with_a_joint_at_its_limit_is_not_clear_of_limits() {
        let chain = mantis_math::robots::zora_arm();
        let mut q = chain.mid_range();
        assert!(clear_of_limits(&chain, &q));
        // Zora's elbow (arm_4) folded to its limit, then just inside the margin.
        let [lo, _] = chain.joints[3].limits.unwrap();
        q[3] = lo + 0.01;
        assert!(!clear_of_limits(&chain, &q));
        q[3] = lo + KEY_POSE_LIMIT_MARGIN_RAD + 0.01;
        assert!(clear_of_limits(&chain, &q));
        // PR2's torso is prismatic: its lowest is a fine place to be.
        let pr2 = mantis_math::robots::pr2_arm(mantis_math::Side::Right);
        let mut q = pr2.mid_range();
        q[0] = 0.0;
        assert!(clear_of_limits(&pr2, &q));
    }
}
