//! The recording session: an operator teaches a task by teleoperating the arm in the
//! workshop, one episode at a time, with the controls people know from robot-learning
//! recorders (start an episode, end it early, re-record it, discard it; stopping the
//! session ends the recording). It is the live robot of the teleop kind — jog, gripper and
//! base commands act on it in real time — plus an episode recorder that samples the tool,
//! the gripper, the arm's joints and every object of the task at the demonstration rate.
//! Each episode starts from a fresh arrangement of the task's objects (placed within the
//! range the teaching session is later tested on) and is stored as a demonstration of the
//! task when it ends, with the objects' layout and the robot's kinematics, so a `teach`
//! session with `source: stored` learns from it.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use mantis_backends::api::{RobotDescription, RobotState};
use mantis_robot::{Robot, StateReader as _};
use mantis_teach::{Layout, LayoutRanges, Recording, random_layout};
use serde::{Deserialize, Serialize};

use super::reach::arm::{ArmModel, chain_q};
use super::teach::options::{ObstacleKind, TeachOptions};
use super::teach::{GRIPPER_OPEN_M, check_workshop, end_error, pick_arm, prepare, scene};
use super::teleop::Teleop;
use crate::action::{Action, ActionKind, Outcome};
use crate::error::EngineError;
use crate::plugin::{BoxFuture, SessionPlugin};
use crate::report::{ObjectModel, SessionReport};
use crate::session::{SessionCtx, SessionEnd, lock};

/// Demonstrations are sampled at this rate (robot time), the generated teacher's.
const RATE_HZ: f64 = 10.0;
/// An episode shorter than this is no demonstration.
const MIN_FRAMES: usize = 10;
const EPISODE_SEED: u64 = 0xE915_0DE0_0000_0003;

/// What an operator does with the current episode.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeCommand {
    /// Arrange the task anew and start sampling.
    Start,
    /// End the episode now and store it as a demonstration.
    End,
    /// Throw the episode away and start it again from the same arrangement.
    Rerecord,
    /// Throw the episode away.
    Discard,
}

/// Where a recording session stands (the answer to every episode command, and its model).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct EpisodeStatus {
    pub task: String,
    /// The episode being recorded (or the next one), from 1.
    pub episode: u32,
    pub recording: bool,
    pub frames: usize,
    pub duration_s: f64,
    /// The store's ids of the demonstrations saved so far.
    pub saved: Vec<i64>,
    pub discarded: u32,
    /// What the last command did, in words.
    pub last: String,
}

impl EpisodeStatus {
    pub fn table(all: &[&EpisodeStatus]) -> crate::table::ReportTable {
        use crate::table::{Column, ReportTable};
        let mut t = ReportTable::new(
            "recording".to_owned(),
            vec![
                Column::text("task"),
                Column::number("episode", "n"),
                Column::text("recording"),
                Column::number("frames", "n"),
                Column::number("duration", "s"),
                Column::number("saved", "n"),
                Column::text("last"),
            ],
        );
        for e in all {
            t.push_row(vec![
                e.task.clone(),
                e.episode.to_string(),
                if e.recording { "yes" } else { "no" }.into(),
                e.frames.to_string(),
                format!("{:.1}", e.duration_s),
                e.saved.len().to_string(),
                e.last.clone(),
            ]);
        }
        t
    }
}

/// The episode being sampled.
struct Active {
    layout: Layout,
    seed: u64,
    /// How far the base stood back for the arm to reach (stored: a replay stands there).
    base_back_m: f64,
    recording: Recording,
    next_sample_s: f64,
}

#[derive(Default)]
struct Episodes {
    active: Option<Active>,
    status: EpisodeStatus,
    /// The arm's joints (name, index in the state) and the tool's arm.
    arm: Option<(String, Vec<(String, usize)>)>,
    objects: Vec<String>,
    /// The task's hand point behind the tool frame (m).
    hand_depth_m: f64,
}

/// The recording plug-in of one session.
#[derive(Default)]
pub(crate) struct Record {
    teleop: Teleop,
    episodes: Mutex<Episodes>,
    /// The gripper as last commanded: closed below half its opening.
    closed: AtomicBool,
    /// True once the session has arranged the workshop: an episode that began before would
    /// have its own arrangement undone by the session's.
    set_up: tokio::sync::watch::Sender<bool>,
}

/// How long an episode start waits for the session to arrange the workshop.
const SET_UP_WAIT: std::time::Duration = std::time::Duration::from_mins(1);
/// How often that wait looks whether the session ended meanwhile.
const SET_UP_POLL: std::time::Duration = std::time::Duration::from_millis(100);

fn options(ctx: &SessionCtx) -> TeachOptions {
    ctx.spec.teach.as_deref().cloned().unwrap_or_default()
}

impl SessionPlugin for Record {
    fn ends_by_itself(&self) -> bool {
        false
    }

    fn accepts(&self) -> &'static [ActionKind] {
        &[
            ActionKind::JogEndEffector,
            ActionKind::SetGripper,
            ActionKind::DriveBase,
            ActionKind::Episode,
        ]
    }

    fn check(&self, ctx: &SessionCtx, d: &RobotDescription) -> Result<(), EngineError> {
        check_workshop(ctx, d, "demonstrations are recorded")
    }

    fn run<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        robot: &'a dyn Robot,
    ) -> BoxFuture<'a, Result<SessionReport, SessionEnd>> {
        Box::pin(async move {
            let d = robot.description().clone();
            let opts = options(ctx);
            let arm = pick_arm(&d, &opts)?;
            {
                let mut e = lock(&self.episodes);
                e.arm = Some((
                    arm.arm.clone(),
                    arm.chain
                        .joints
                        .iter()
                        .map(|j| j.name.clone())
                        .zip(arm.joint_index.iter().copied())
                        .collect(),
                ));
                e.objects = opts
                    .task
                    .objects()
                    .iter()
                    .map(|o| (*o).to_owned())
                    .collect();
                e.hand_depth_m = super::teach::hand_depth_m(opts.task);
                e.status = EpisodeStatus {
                    task: opts.task.to_string(),
                    episode: 1,
                    last: "ready: start an episode".into(),
                    ..EpisodeStatus::default()
                };
            }
            let state = robot.state().wait_async().await?;
            let layout = random_layout(
                opts.task,
                &LayoutRanges::default(),
                ctx.spec.seed ^ EPISODE_SEED,
            );
            prepare(
                ctx,
                robot,
                &d,
                &arm,
                &state,
                opts.task,
                &layout,
                ObstacleKind::None,
                ctx.spec.seed,
                None,
            )
            .await?;
            self.set_up.send_replace(true);
            let hook = |s: &RobotState| self.sample(s);
            let result = self.teleop.run_live(ctx, robot, false, Some(&hook)).await;
            if lock(&self.episodes).active.take().is_some() {
                ctx.log_line("the episode being recorded when the session stopped was discarded");
            }
            result
        })
    }

    fn command<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        action: Action,
    ) -> BoxFuture<'a, Result<Outcome, EngineError>> {
        Box::pin(async move {
            match action {
                Action::Episode { command, .. } => self.episode(ctx, command).await,
                Action::SetGripper { opening_m, .. } => {
                    let out = self.teleop.execute(ctx, action).await?;
                    self.closed
                        .store(opening_m < 0.5 * GRIPPER_OPEN_M, Ordering::Release);
                    Ok(out)
                }
                other => self.teleop.execute(ctx, other).await,
            }
        })
    }

    fn on_emergency_stop(&self) {
        self.teleop.on_emergency_stop();
    }

    fn models(&self) -> Vec<ObjectModel> {
        let e = lock(&self.episodes);
        if e.arm.is_none() {
            return Vec::new();
        }
        vec![ObjectModel::Episodes(e.status.clone())]
    }
}

impl Record {
    /// One sample per demonstration period while an episode runs.
    fn sample(&self, s: &RobotState) {
        let closed = self.closed.load(Ordering::Acquire);
        let mut guard = lock(&self.episodes);
        let e = &mut *guard;
        let (Some(active), Some((arm, joints))) = (e.active.as_mut(), e.arm.as_ref()) else {
            return;
        };
        if s.sim_time_s + 1e-9 < active.next_sample_s {
            return;
        }
        active.next_sample_s = s.sim_time_s + 1.0 / RATE_HZ;
        let Some(tool) = s.world_from_ee.iter().find(|(a, _)| a == arm) else {
            return;
        };
        let hand = tool.1.to_isometry() * nalgebra::Point3::new(-e.hand_depth_m, 0.0, 0.0);
        let objects = scene::objects(s, &e.objects);
        let r = &mut active.recording;
        r.time_s.push(s.sim_time_s);
        r.hand_m.push([hand.x, hand.y, hand.z]);
        r.gripper.push(if closed { 1.0 } else { 0.0 });
        r.q_rad.push(joints.iter().map(|(_, i)| s.q[*i]).collect());
        for (name, track) in &mut r.objects {
            if let Some((_, p)) = objects.iter().find(|(n, _)| n == name) {
                track.push(*p);
            } else if let Some(last) = track.last().copied() {
                track.push(last);
            }
        }
        e.status.frames = r.time_s.len();
        e.status.duration_s = r.time_s.last().unwrap_or(&0.0) - r.time_s.first().unwrap_or(&0.0);
    }

    async fn episode(
        &self,
        ctx: &SessionCtx,
        command: EpisodeCommand,
    ) -> Result<Outcome, EngineError> {
        if ctx.estopped() {
            return Err(EngineError::EmergencyStopped {
                session: ctx.id.clone(),
            });
        }
        let opts = options(ctx);
        match command {
            EpisodeCommand::Start => {
                if lock(&self.episodes).active.is_some() {
                    return Err(EngineError::InvalidArgument {
                        field: "command".into(),
                        reason: "an episode is being recorded: end, re-record or discard it first"
                            .into(),
                    });
                }
                let n = lock(&self.episodes).status.episode;
                let seed =
                    ctx.spec.seed.wrapping_mul(1_000).wrapping_add(u64::from(n)) ^ EPISODE_SEED;
                let layout = random_layout(opts.task, &LayoutRanges::default(), seed);
                self.begin(ctx, &opts, layout, seed).await?;
                Ok(self.status(format!("episode {n} recording")))
            }
            EpisodeCommand::Rerecord => {
                let Some(active) = lock(&self.episodes).active.take() else {
                    return Err(no_episode());
                };
                lock(&self.episodes).status.discarded += 1;
                self.begin(ctx, &opts, active.layout, active.seed).await?;
                let n = lock(&self.episodes).status.episode;
                Ok(self.status(format!("episode {n} re-recording")))
            }
            EpisodeCommand::Discard => {
                let Some(_) = lock(&self.episodes).active.take() else {
                    return Err(no_episode());
                };
                let mut e = lock(&self.episodes);
                e.status.discarded += 1;
                e.status.recording = false;
                e.status.frames = 0;
                drop(e);
                Ok(self.status("episode discarded".into()))
            }
            EpisodeCommand::End => {
                let Some(active) = lock(&self.episodes).active.take() else {
                    return Err(no_episode());
                };
                let frames = active.recording.time_s.len();
                if frames < MIN_FRAMES {
                    lock(&self.episodes).active = Some(active);
                    return Err(EngineError::InvalidArgument {
                        field: "command".into(),
                        reason: format!(
                            "the episode has {frames} frames, fewer than {MIN_FRAMES} ({:.1} s at {RATE_HZ} Hz): record longer or discard it",
                            MIN_FRAMES as f64 / RATE_HZ
                        ),
                    });
                }
                let id = self.save(ctx, &opts, active).await?;
                let mut e = lock(&self.episodes);
                e.status.saved.push(id);
                e.status.episode += 1;
                e.status.recording = false;
                e.status.frames = 0;
                drop(e);
                Ok(self.status(format!("stored as demonstration {id}")))
            }
        }
    }

    fn status(&self, last: String) -> Outcome {
        let mut e = lock(&self.episodes);
        e.status.last = last;
        Outcome::Episode(e.status.clone())
    }

    async fn begin(
        &self,
        ctx: &SessionCtx,
        opts: &TeachOptions,
        layout: Layout,
        seed: u64,
    ) -> Result<(), EngineError> {
        let not_running = || EngineError::NotRunning {
            session: ctx.id.clone(),
            status: ctx.status(),
        };
        let mut set_up = self.set_up.subscribe();
        let waited = std::time::Instant::now();
        while !*set_up.borrow_and_update() {
            if ctx.status().is_final() || waited.elapsed() > SET_UP_WAIT {
                return Err(not_running());
            }
            let _ = tokio::time::timeout(SET_UP_POLL, set_up.changed()).await;
        }
        let robot = ctx.robot()?;
        let d = ctx.description().ok_or_else(not_running)?;
        let arm: ArmModel = pick_arm(&d, opts).map_err(end_error)?;
        let state = robot.state().wait_async().await?;
        let base_back_m = prepare(
            ctx,
            robot.as_ref(),
            &d,
            &arm,
            &state,
            opts.task,
            &layout,
            ObstacleKind::None,
            seed,
            None,
        )
        .await
        .map_err(end_error)?
        .unwrap_or(0.0);
        self.teleop.forget_targets();
        self.closed.store(false, Ordering::Release);
        let q0 = chain_q(&arm, &state);
        let mut e = lock(&self.episodes);
        let objects = e.objects.clone();
        e.active = Some(Active {
            layout,
            seed,
            base_back_m,
            recording: Recording {
                time_s: Vec::new(),
                hand_m: Vec::new(),
                gripper: Vec::new(),
                joints: arm.chain.joints.iter().map(|j| j.name.clone()).collect(),
                q_rad: Vec::with_capacity(q0.len()),
                objects: objects.into_iter().map(|o| (o, Vec::new())).collect(),
            },
            next_sample_s: 0.0,
        });
        e.status.recording = true;
        e.status.frames = 0;
        e.status.duration_s = 0.0;
        Ok(())
    }

    async fn save(
        &self,
        ctx: &SessionCtx,
        opts: &TeachOptions,
        active: Active,
    ) -> Result<i64, EngineError> {
        let Some(records) = &ctx.records else {
            return Err(EngineError::NoStore);
        };
        let d = ctx.description();
        let rec = &active.recording;
        let t0 = rec.time_s.first().copied().unwrap_or(0.0);
        let new = mantis_store::NewDemonstration {
            task: opts.task.to_string(),
            robot: ctx.spec.robot.clone(),
            session_id: ctx.record_id(),
            track_ids: Vec::new(),
            data: serde_json::json!({
                "columns": rec.columns(),
                "t_s": rec.time_s.iter().map(|t| t - t0).collect::<Vec<_>>(),
                "rows": rec.rows(),
                "source": "teleop",
                "objects": rec.objects.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
                "joints": rec.joints,
                "layout": active.layout.objects,
                "base_back_m": active.base_back_m,
                "kinematics": {"kind": "robot", "robot": ctx.spec.robot,
                    "chain": d.as_ref().map(|d| d.robot.clone())},
                "rate_hz": RATE_HZ,
            }),
        };
        records
            .with(move |s| s.save_demonstration(&new))
            .await
            .map_err(|e| EngineError::Store(std::sync::Arc::new(e)))
    }
}

fn no_episode() -> EngineError {
    EngineError::InvalidArgument {
        field: "command".into(),
        reason: "no episode is being recorded: start one first".into(),
    }
}
