//! Replaying one stored demonstration in MuJoCo (session kind `replay`): the workshop is
//! arranged as it stood when the demonstration was shown, and the arm goes through it
//! again, frame by frame, while the stream shows the demonstrated hand path beside the
//! tool's. A demonstration recorded on this robot replays its joint angles (what the
//! operator did, exactly); any other (a person's tracked hand, the generated teacher, another
//! robot) is followed by the hand: damped least squares towards each frame's hand position,
//! the gripper closing and opening where the teacher's did. The report says how closely the
//! arm followed and whether the replay itself does the task, judged as a teach trial is, so
//! a take that cannot work (the mug knocked over, a grasp that misses) shows before anything
//! learns from it.

use mantis_backends::api::RobotState;
use mantis_robot::Robot;
use mantis_teach::{Kinematics as _, Layout, Recording, TaskKind};
use mantis_telemetry::TelemetryEvent;
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::kinematics::ArmKinematics;
use super::options::{ObstacleKind, TeachOptions};
use super::report::TeachTrial;
use super::{
    Run, SETTLE_S, dist, dls_track, hand_depth_m, heading_rad, pick_arm, prepare, scene, score,
    teacher_coverage, v3, viz,
};
use crate::error::EngineError;
use crate::plugin::{BoxFuture, SessionPlugin};
use crate::report::SessionReport;
use crate::session::{SessionCtx, SessionEnd};
use crate::sessions::reach::approach::{CHUNK_S, Runner};
use crate::sessions::reach::arm::{ArmModel, chain_q};
use crate::table::{Column, ReportTable};
use crate::viz::segment;

/// Replays run between a tenth and four times the demonstration's pace.
const SPEED_RANGE: (f64, f64) = (0.1, 4.0);
/// The gripper counts as closed above half closure.
const CLOSED_ABOVE: f64 = 0.5;
/// A person's hand moves faster than the robot's servos track a moving target: followed by
/// the hand, a replay runs at half the teacher's pace unless told otherwise (as teach
/// sessions reproduce).
const HAND_SPEED: f64 = 0.5;

/// What to replay (`"replay": {…}` of a session).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ReplayOptions {
    /// The store id of the demonstration.
    pub demo: i64,
    /// The demonstration's pace times this (0.1..4); default 1 for joint angles recorded
    /// on this robot, 0.5 when the arm follows the hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// The arm that replays; default: the one that recorded it, else the first with a
    /// gripper.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
}

impl ReplayOptions {
    pub fn validate(&self) -> Result<(), EngineError> {
        if self.demo < 1 {
            return Err(EngineError::InvalidArgument {
                field: "replay.demo".into(),
                reason: format!("{}: a demonstration id is 1 or more", self.demo),
            });
        }
        if let Some(s) = self.speed
            && !(s.is_finite() && (SPEED_RANGE.0..=SPEED_RANGE.1).contains(&s))
        {
            return Err(EngineError::InvalidArgument {
                field: "replay.speed".into(),
                reason: format!("{s}: must be in {}..={}", SPEED_RANGE.0, SPEED_RANGE.1),
            });
        }
        Ok(())
    }
}

/// How the arm went through the demonstration.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ReplayMode {
    /// The recorded joint angles, as position targets.
    Joints,
    /// The recorded hand positions, by damped least squares.
    Hand,
}

impl std::fmt::Display for ReplayMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ReplayMode::Joints => "joints",
            ReplayMode::Hand => "hand",
        })
    }
}

/// What a replay reports (`{"kind": "replay", …}`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ReplayReport {
    pub robot: String,
    pub arm: String,
    pub demo: i64,
    pub task: String,
    /// The robot the demonstration was shown to (empty: not recorded).
    pub demo_robot: String,
    pub mode: ReplayMode,
    pub speed: f64,
    pub frames: usize,
    /// The demonstration's own length (s).
    pub demo_duration_s: f64,
    /// How far the tool's hand point was from the demonstrated hand at each frame: median
    /// and largest (m).
    pub tracking_error_median_m: f64,
    pub tracking_error_max_m: f64,
    /// The replay judged as a teach trial is (success, the mug's distance from its place
    /// or the sponge's stray, the duration, the failure).
    pub outcome: TeachTrial,
}

impl ReplayReport {
    pub fn headline(&self) -> String {
        format!(
            "replay of demonstration {} ({}) on {}: {} by {}, tracking error median {:.1} mm, max {:.1} mm",
            self.demo,
            self.task,
            self.robot,
            match (&self.outcome.success, &self.outcome.failure) {
                (true, _) => "task done".to_owned(),
                (false, Some(f)) => format!("task not done ({f})"),
                (false, None) => "task not done".to_owned(),
            },
            self.mode,
            self.tracking_error_median_m * 1e3,
            self.tracking_error_max_m * 1e3,
        )
    }

    pub fn tables(&self) -> Vec<ReportTable> {
        let mut t = ReportTable::new(
            format!("replay of demonstration {}", self.demo),
            vec![
                Column::text("task"),
                Column::text("mode"),
                Column::number("frames", "n"),
                Column::number("speed", "x"),
                Column::number("tracking median", "mm"),
                Column::number("tracking max", "mm"),
                Column::text("success"),
                Column::number("final error", "mm"),
                Column::text("failure"),
            ],
        );
        t.push_row(vec![
            self.task.clone(),
            self.mode.to_string(),
            self.frames.to_string(),
            format!("{:.2}", self.speed),
            format!("{:.1}", self.tracking_error_median_m * 1e3),
            format!("{:.1}", self.tracking_error_max_m * 1e3),
            if self.outcome.success { "yes" } else { "no" }.into(),
            if self.outcome.final_error_m.is_finite() {
                format!("{:.1}", self.outcome.final_error_m * 1e3)
            } else {
                "-".into()
            },
            self.outcome.failure.clone().unwrap_or_else(|| "-".into()),
        ]);
        t.notes.push(format!(
            "shown to {}, {:.1} s long; replayed by {}'s {}",
            if self.demo_robot.is_empty() {
                "-"
            } else {
                &self.demo_robot
            },
            self.demo_duration_s,
            self.robot,
            self.arm
        ));
        vec![t]
    }
}

/// The replay plug-in.
#[derive(Default)]
pub(crate) struct Replay;

fn replay_options(ctx: &SessionCtx) -> Result<ReplayOptions, EngineError> {
    let opts = ctx
        .spec
        .replay
        .as_deref()
        .cloned()
        .ok_or_else(|| EngineError::InvalidArgument {
            field: "replay".into(),
            reason: "a replay names its demonstration: {\"replay\": {\"demo\": ID}} (ids: list_demonstrations)".into(),
        })?;
    opts.validate()?;
    Ok(opts)
}

impl SessionPlugin for Replay {
    fn ends_by_itself(&self) -> bool {
        true
    }

    fn check(
        &self,
        ctx: &SessionCtx,
        d: &mantis_backends::api::RobotDescription,
    ) -> Result<(), EngineError> {
        replay_options(ctx)?;
        if ctx.records.is_none() {
            return Err(EngineError::NoStore);
        }
        super::in_workshop(d, "demonstrations replay")
    }

    fn run<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        robot: &'a dyn Robot,
    ) -> BoxFuture<'a, Result<SessionReport, SessionEnd>> {
        Box::pin(async move {
            replay(ctx, robot)
                .await
                .map(|r| SessionReport::Replay(Box::new(r)))
        })
    }
}

/// The demonstration as stored, parsed.
struct Stored {
    task: TaskKind,
    robot: String,
    recording: Recording,
    layout: Layout,
    /// Where the base stood when it was recorded on a robot.
    base_back_m: Option<f64>,
}

async fn load(ctx: &SessionCtx, id: i64) -> Result<Stored, SessionEnd> {
    let records = ctx.records.clone().ok_or(EngineError::NoStore)?;
    let d = records
        .with(move |s| s.get_demonstration(id))
        .await
        .map_err(|e| SessionEnd::Failed(EngineError::from(e)))?;
    let bad = |reason: String| {
        SessionEnd::Failed(EngineError::InvalidArgument {
            field: "replay.demo".into(),
            reason: format!("demonstration {id}: {reason}"),
        })
    };
    let task: TaskKind = d.task.parse().map_err(|e| bad(format!("{e}")))?;
    let series = mantis_store::series_of(&d).map_err(|e| bad(e.to_string()))?;
    let recording = Recording::from_columns(&series.columns, &series.t_s, &series.rows)
        .map_err(|e| bad(e.to_string()))?;
    if recording.len() < 2 {
        return Err(bad("has fewer than two frames".into()));
    }
    // The layout the recording session stored, else where the objects were first tracked.
    let layout = serde_json::from_value::<Vec<(String, [f64; 3])>>(d.data["layout"].clone())
        .ok()
        .filter(|l| !l.is_empty())
        .map_or_else(
            || Layout {
                objects: recording
                    .objects
                    .iter()
                    .filter_map(|(n, track)| Some((n.clone(), *track.first()?)))
                    .collect(),
            },
            |objects| Layout { objects },
        );
    for name in task.objects() {
        if layout.get(name).is_none() {
            return Err(bad(format!(
                "a {task} demonstration must track {name} (it tracks {})",
                layout
                    .objects
                    .iter()
                    .map(|(n, _)| n.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    Ok(Stored {
        task,
        robot: d.robot,
        recording,
        layout,
        base_back_m: d.data["base_back_m"].as_f64().filter(|b| b.is_finite()),
    })
}

/// The arm's joint angles of each frame, when the demonstration recorded every one of them.
fn recorded_joints(arm: &ArmModel, rec: &Recording) -> Option<Vec<usize>> {
    arm.chain
        .joints
        .iter()
        .map(|j| rec.joints.iter().position(|n| *n == j.name))
        .collect()
}

/// The task's hand point of `arm` in the world (`depth_m` behind its tool frame), from the
/// tool frame the simulation reports, as a recording measures it.
fn hand_in_world(state: &RobotState, arm: &str, depth_m: f64) -> Option<[f64; 3]> {
    let (_, p) = state.world_from_ee.iter().find(|(a, _)| a == arm)?;
    let h = p.to_isometry() * nalgebra::Point3::new(-depth_m, 0.0, 0.0);
    Some([h.x, h.y, h.z])
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

async fn replay(ctx: &SessionCtx, robot: &dyn Robot) -> Result<ReplayReport, SessionEnd> {
    let opts = replay_options(ctx)?;
    ctx.set_progress(0.0, Some(format!("loading demonstration {}", opts.demo)));
    let stored = load(ctx, opts.demo).await?;
    let d = robot.description().clone();
    let teach = TeachOptions {
        task: stored.task,
        arm: opts.arm.clone(),
        ..TeachOptions::default()
    };
    let arm = pick_arm(&d, &teach)?;
    let rec = &stored.recording;
    let columns = recorded_joints(&arm, rec).filter(|_| stored.robot == d.robot);
    let mode = if columns.is_some() {
        ReplayMode::Joints
    } else {
        ReplayMode::Hand
    };
    let speed = opts.speed.unwrap_or(match mode {
        ReplayMode::Joints => 1.0,
        ReplayMode::Hand => HAND_SPEED,
    });
    let tel = ctx.telemetry.get();
    viz::show_layout(tel.as_ref(), &ctx.id);
    viz::log_demos(tel.as_ref(), &ctx.id, std::slice::from_ref(&rec.hand_m));
    ctx.log_line(format!(
        "replaying demonstration {} ({}, {} frames, {:.1} s) by {mode} at {speed:.2}x",
        opts.demo,
        stored.task,
        rec.len(),
        rec.duration_s()
    ));
    let mut runner = Runner::new(ctx, robot, d.clone());
    let state = runner.step(CHUNK_S).await?;
    let mut report = ReplayReport {
        robot: d.robot.clone(),
        arm: arm.arm.clone(),
        demo: opts.demo,
        task: stored.task.to_string(),
        demo_robot: stored.robot.clone(),
        mode,
        speed,
        frames: rec.len(),
        demo_duration_s: rec.duration_s(),
        tracking_error_median_m: f64::NAN,
        tracking_error_max_m: f64::NAN,
        outcome: TeachTrial {
            layout: stored.layout.objects.clone(),
            ..TeachTrial::default()
        },
    };
    // Joint angles replay where the base stood when they were recorded.
    let stand_back_m = stored.base_back_m.filter(|_| mode == ReplayMode::Joints);
    if prepare(
        ctx,
        robot,
        &d,
        &arm,
        &state,
        stored.task,
        &stored.layout,
        ObstacleKind::None,
        ctx.spec.seed,
        stand_back_m,
    )
    .await?
    .is_none()
    {
        report.outcome.failure = Some("unreachable".into());
        return Ok(report);
    }
    // Joint angles start where the recording started (the start pose's IK solution need
    // not be the operator's: jumping between the two swings the arm through the table).
    if let Some(cols) = columns.as_deref() {
        let q0: Vec<f64> = cols.iter().map(|&c| rec.q_rad[0][c]).collect();
        let first = crate::sessions::reach::arm::targets(&arm, &q0);
        let _gate = ctx.motion_gate.lock().await;
        robot
            .set_joint_positions(first.clone())
            .wait_async()
            .await?;
        robot.set_joint_targets(first).wait_async().await?;
    }
    let state = runner.step(0.3).await?;
    runner.base_hold = Some(state.base);
    let kin = ArmKinematics::new(
        arm.chain.clone(),
        crate::motion::world_from_base(&state),
        chain_q(&arm, &state),
        hand_depth_m(stored.task),
    );
    let q0 = kin.free_of(&chain_q(&arm, &state));
    let start_rot = kin.tool_pose(&q0).rotation;
    let (errors, run, end) = follow(
        &mut runner,
        &arm,
        &kin,
        &stored,
        columns.as_deref(),
        speed,
        start_rot,
    )
    .await?;
    report.tracking_error_max_m = errors.iter().copied().fold(0.0, f64::max);
    report.tracking_error_median_m = median(errors);
    let reference =
        (stored.task == TaskKind::Wipe).then(|| teacher_coverage(std::slice::from_ref(rec)));
    let mut outcome = score(&teach, &stored.layout, &end, run, reference);
    outcome.seed = ctx.spec.seed;
    report.outcome = outcome;
    ctx.log_line(report.headline());
    Ok(report)
}

/// Goes through the frames; returns the tracking error of each, the run to score and the
/// settled state at the end.
async fn follow(
    runner: &mut Runner<'_>,
    arm: &ArmModel,
    kin: &ArmKinematics,
    stored: &Stored,
    joint_columns: Option<&[usize]>,
    speed: f64,
    start_rot: UnitQuaternion<f64>,
) -> Result<(Vec<f64>, Run, std::sync::Arc<RobotState>), SessionEnd> {
    let ctx = runner.ctx;
    let rec = &stored.recording;
    let depth_m = hand_depth_m(stored.task);
    let mut state = runner.step(0.0).await?;
    let t0 = state.sim_time_s;
    let mut closed = false;
    let mut held = false;
    let mut mug_lifted = false;
    let mut errors = Vec::with_capacity(rec.len());
    let mut tool_path = Vec::with_capacity(rec.len());
    let frames = rec.len();
    for k in 0..frames {
        let q = kin.free_of(&chain_q(arm, &state));
        let hand = rec.hand_m[k];
        // Recorded joints go back whole (PR2's torso too); a hand path moves the arm's
        // free joints.
        let target = if let Some(cols) = joint_columns {
            cols.iter().map(|&c| rec.q_rad[k][c]).collect::<Vec<_>>()
        } else {
            // A mug is round: the tool keeps its tilt and turns about the vertical as the
            // arm finds easier (as reproductions do).
            let now = kin.tool_pose(&q).rotation;
            let r = UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                heading_rad(&now) - heading_rad(&start_rot),
            ) * start_rot;
            kin.full(&dls_track(kin, &q, hand, &r))
        };
        runner.command(arm, &target).await?;
        let want_closed = rec.gripper.get(k).is_some_and(|g| *g > CLOSED_ABOVE);
        if want_closed != closed {
            closed = want_closed;
            let tool = hand_in_world(&state, &arm.arm, depth_m)
                .unwrap_or_else(|| v3(&kin.tool_pose(&q).translation.vector));
            let mug = scene::objects(&state, &["mug".to_owned()])
                .first()
                .map(|(_, p)| *p);
            let _gate = ctx.motion_gate.lock().await;
            runner
                .robot
                .set_gripper(&arm.arm, if closed { 0.0 } else { super::GRIPPER_OPEN_M })
                .wait_async()
                .await?;
            held = closed && mug.is_some_and(|m| dist(m, tool) < super::GRASP_RADIUS_M);
        }
        let dt_s = if k + 1 < frames {
            (rec.time_s[k + 1] - rec.time_s[k]) / speed
        } else {
            CHUNK_S
        };
        state = runner.step(dt_s.max(1e-3)).await?;
        let q = kin.free_of(&chain_q(arm, &state));
        let tool = hand_in_world(&state, &arm.arm, depth_m)
            .unwrap_or_else(|| v3(&kin.tool_pose(&q).translation.vector));
        tool_path.push(tool);
        errors.push(dist(tool, hand));
        if held
            && let Some((_, m)) = scene::objects(&state, &["mug".to_owned()]).first()
            && m[2] > scene::TABLE_TOP_M + scene::MUG_HALF_HEIGHT_M + 0.05
        {
            mug_lifted = true;
        }
        ctx.set_progress(
            (k + 1) as f64 / frames as f64,
            Some(format!("frame {} of {frames}", k + 1)),
        );
        if k % 10 == 0 || k + 1 == frames {
            let tel = ctx.telemetry.get();
            viz::log_reproduction(tel.as_ref(), &ctx.id, state.sim_time_s, &tool_path, None);
            tel.log(TelemetryEvent::Scalar {
                entity: format!("metrics/{}/teach/replay_error_m", segment(&ctx.id)),
                sim_time_s: state.sim_time_s,
                value: errors[k],
            });
        }
    }
    let duration_s = state.sim_time_s - t0;
    let end = runner.step(SETTLE_S).await?;
    Ok((
        errors,
        Run {
            tool_path,
            min_obstacle_m: None,
            duration_s,
            planning_s: 0.0,
            no_plan: None,
            mug_lifted,
            obstacle: ObstacleKind::None,
        },
        end,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_name_a_demonstration_and_a_sane_speed() {
        let ok = ReplayOptions {
            demo: 3,
            speed: None,
            arm: None,
        };
        assert!(ok.validate().is_ok());
        for (demo, speed) in [
            (0, None),
            (3, Some(0.0)),
            (3, Some(9.0)),
            (3, Some(f64::NAN)),
        ] {
            let e = ReplayOptions {
                demo,
                speed,
                arm: None,
            }
            .validate()
            .unwrap_err();
            assert!(e.to_string().contains("replay."), "{e}");
        }
        let e = serde_json::from_value::<ReplayOptions>(serde_json::json!({"demo": 1, "sped": 2}))
            .unwrap_err();
        assert!(e.to_string().contains("sped"), "{e}");
    }

    #[test]
    fn median_of_errors() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert!(median(Vec::new()).is_nan());
    }
}
