//! The engine: the session registry and the one `execute` entry point. It runs what every
//! session shares (the simulation's life, pause, resume, stop, the emergency stop, faults,
//! sensors, recording) and hands the rest to the session's kind plug-in; it names no kind.

use std::collections::VecDeque;
use std::str::FromStr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mantis_robot::{EmergencyStop, Faults, JointLimits, LimitPolicy, StateReader};
use mantis_store::{DemoSelection, DemoSummary};
use mantis_telemetry::{NoopTelemetry, SinkSpec, Telemetry};
use tokio::sync::broadcast;

use crate::action::{
    Action, EngineEvent, EngineSnapshot, Outcome, RecordView, SessionInfo, SessionSpec,
    SessionStatus,
};
use crate::backend::{Backend, MujocoBackend};
use crate::error::EngineError;
use crate::kind::SessionKind;
use crate::plugin::SessionPlugin;
use crate::record::{self, Records};
use crate::report::Models;
use crate::session::{SessionCtx, SessionEnd, TelemetrySlot, lock};
use crate::sessions;

/// The application id the telemetry sinks show in the viewer.
pub const TELEMETRY_APP_ID: &str = "mantis";

pub struct EngineConfig {
    pub telemetry: Arc<dyn Telemetry>,
    /// How many sessions may run (starting, running or paused) at once.
    pub max_sessions: usize,
    /// Where sessions are recorded; `None` records nothing.
    pub records: Option<Arc<Records>>,
    /// Opens each session's robot: MuJoCo unless told otherwise.
    pub backend: Arc<dyn Backend>,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            telemetry: Arc::new(NoopTelemetry),
            max_sessions: 8,
            records: None,
            backend: Arc::new(MujocoBackend),
        }
    }
}

/// One session: the state every session has, and its kind's plug-in.
#[derive(Clone)]
struct Live {
    ctx: Arc<SessionCtx>,
    plugin: Arc<dyn SessionPlugin>,
}

/// Owns the sessions; each session owns its own simulation (an isolated MuJoCo instance)
/// and runs on its own tokio task.
pub struct Engine {
    max_sessions: usize,
    telemetry: Arc<TelemetrySlot>,
    stream: Mutex<String>,
    sessions: Mutex<Vec<Live>>,
    next_id: AtomicU64,
    events: broadcast::Sender<EngineEvent>,
    log: Mutex<VecDeque<String>>,
    runtime: tokio::runtime::Handle,
    records: Option<Arc<Records>>,
    backend: Arc<dyn Backend>,
}

/// Most trials one session may run (a typo of a few digits must not queue days of work).
pub const MAX_TRIALS: u32 = 1000;

/// Most stored sessions one `ListRecords` returns.
pub const MAX_RECORDS_LISTED: u32 = 10_000;

impl Engine {
    /// Must be called inside a tokio runtime (sessions are spawned on it).
    pub fn new(cfg: EngineConfig) -> Arc<Engine> {
        let (events, _) = broadcast::channel(1024);
        Arc::new(Engine {
            max_sessions: cfg.max_sessions.max(1),
            telemetry: Arc::new(TelemetrySlot::new(cfg.telemetry)),
            stream: Mutex::new("as configured".to_owned()),
            sessions: Mutex::new(Vec::new()),
            next_id: AtomicU64::new(1),
            events,
            log: Mutex::new(VecDeque::new()),
            runtime: tokio::runtime::Handle::current(),
            records: cfg.records,
            backend: cfg.backend,
        })
    }

    /// The store sessions are recorded in.
    pub fn records(&self) -> Option<&Arc<Records>> {
        self.records.as_ref()
    }

    pub fn subscribe(&self) -> broadcast::Receiver<EngineEvent> {
        self.events.subscribe()
    }

    pub fn snapshot(&self) -> EngineSnapshot {
        let sessions = lock(&self.sessions).clone();
        EngineSnapshot {
            sessions: sessions.iter().map(|s| s.ctx.view()).collect(),
            stream: lock(&self.stream).clone(),
            log: lock(&self.log).iter().cloned().collect(),
        }
    }

    /// What the snapshot shows as the stream target until the first `SetStream` (e.g. the
    /// `--rerun` value the sink was opened from).
    pub fn set_stream_label(&self, label: impl Into<String>) {
        *lock(&self.stream) = label.into();
    }

    /// The telemetry sink sessions log to now.
    pub fn telemetry(&self) -> Arc<dyn Telemetry> {
        self.telemetry.get()
    }

    /// Waits until the session reaches a final status and returns its info.
    pub async fn wait_finished(&self, session: &str) -> Result<SessionInfo, EngineError> {
        let ctx = self.session(session)?.ctx;
        ctx.wait_status(SessionStatus::is_final).await;
        Ok(ctx.info())
    }

    fn engine_log(&self, line: String) {
        {
            let mut log = lock(&self.log);
            if log.len() >= 200 {
                log.pop_front();
            }
            log.push_back(line.clone());
        }
        let _ = self.events.send(EngineEvent::LogLine {
            session: None,
            line,
        });
    }

    fn session(&self, id: &str) -> Result<Live, EngineError> {
        let sessions = lock(&self.sessions);
        sessions
            .iter()
            .find(|s| s.ctx.id == id)
            .cloned()
            .ok_or_else(|| EngineError::UnknownSession {
                id: id.to_owned(),
                valid: sessions.iter().map(|s| s.ctx.id.clone()).collect(),
            })
    }

    fn ctx(&self, id: &str) -> Result<Arc<SessionCtx>, EngineError> {
        self.session(id).map(|s| s.ctx)
    }

    /// The one entry point. Never blocks the caller's thread on the simulation.
    pub async fn execute(&self, action: Action) -> Result<Outcome, EngineError> {
        match action {
            Action::ListRobots => Ok(Outcome::Robots(owned(mantis_backends::robots()))),
            Action::ListScenes => Ok(Outcome::Scenes(owned(mantis_backends::scenes()))),
            Action::ListObjects { scene } => {
                Ok(Outcome::Objects(mantis_backends::scene_objects(&scene)?))
            }
            Action::ListKinds => Ok(Outcome::Kinds(SessionKind::names())),
            Action::StartSession(spec) => self.start(spec).await.map(Outcome::Session),
            Action::PauseSession { session } => {
                let ctx = self.ctx(&session)?;
                match ctx.status() {
                    SessionStatus::Running => {
                        ctx.set_paused(true);
                        ctx.set_status(SessionStatus::Paused);
                        ctx.log_line("paused");
                    }
                    SessionStatus::Paused => {}
                    status => return Err(EngineError::NotRunning { session, status }),
                }
                Ok(Outcome::Session(ctx.info()))
            }
            Action::ResumeSession { session } => {
                let ctx = self.ctx(&session)?;
                match ctx.status() {
                    SessionStatus::Paused => {
                        ctx.set_status(SessionStatus::Running);
                        ctx.set_paused(false);
                        ctx.log_line("resumed");
                    }
                    SessionStatus::Running => {}
                    status => return Err(EngineError::NotRunning { session, status }),
                }
                Ok(Outcome::Session(ctx.info()))
            }
            Action::StopSession { session } => {
                let ctx = self.ctx(&session)?;
                if !ctx.status().is_final() {
                    ctx.request_stop();
                    // The task ends at its next tick; a wedged simulation must not hang
                    // the caller.
                    let _ = tokio::time::timeout(
                        Duration::from_secs(10),
                        ctx.wait_status(SessionStatus::is_final),
                    )
                    .await;
                }
                Ok(Outcome::Session(ctx.info()))
            }
            Action::ListSessions => Ok(Outcome::Sessions(
                lock(&self.sessions).iter().map(|s| s.ctx.info()).collect(),
            )),
            Action::GetSession { session } => Ok(Outcome::Session(self.ctx(&session)?.info())),
            Action::GetState { session } => {
                let ctx = self.ctx(&session)?;
                if let Some(state) = ctx.latest_state() {
                    return Ok(Outcome::State(state));
                }
                let state = ctx.robot()?.state().wait_async().await?;
                Ok(Outcome::State(ctx.publish_state(state, false)))
            }
            action @ (Action::JogEndEffector { .. }
            | Action::SetGripper { .. }
            | Action::DriveBase { .. }
            | Action::Episode { .. }
            | Action::PlaceObstacle { .. }) => self.kind_command(action).await,
            Action::EmergencyStop { session } => {
                let targets = self.targets(session.as_deref())?;
                let mut infos = Vec::new();
                for live in targets {
                    if !live.ctx.status().is_final() {
                        estop(&live).await?;
                    }
                    infos.push(live.ctx.info());
                }
                Ok(Outcome::Sessions(infos))
            }
            Action::ReleaseStop { session } => {
                let targets = self.targets(session.as_deref())?;
                let mut infos = Vec::new();
                for Live { ctx, .. } in targets {
                    if ctx.estopped() {
                        if let Ok(robot) = ctx.robot() {
                            robot.release();
                        }
                        ctx.set_estop(false);
                        ctx.log_line("emergency stop released");
                    }
                    infos.push(ctx.info());
                }
                Ok(Outcome::Sessions(infos))
            }
            Action::InjectFault { session, fault } => {
                let ctx = self.ctx(&session)?;
                let robot = ctx.robot()?;
                let text = serde_json::to_string(&fault).unwrap_or_default();
                robot.inject_fault(fault).wait_async().await?;
                ctx.log_line(format!("fault injected: {text}"));
                Ok(Outcome::Ack)
            }
            Action::StreamSensors {
                session,
                sensors,
                rate_hz,
            } => {
                let ctx = self.ctx(&session)?;
                let d = ctx
                    .description()
                    .ok_or_else(|| EngineError::InvalidArgument {
                        field: "session".into(),
                        reason: format!("session {session} has not loaded its robot yet"),
                    })?;
                let streams = crate::sensors::resolve(&d, &sensors, rate_hz)?;
                ctx.log_line(if streams.sensors.is_empty() {
                    "sensor streams off".to_owned()
                } else {
                    format!(
                        "streaming {} at {} Hz",
                        streams.sensors.join(", "),
                        streams.rate_hz
                    )
                });
                *lock(&ctx.streams) = streams;
                Ok(Outcome::Ack)
            }
            Action::ClearFaults { session } => {
                let ctx = self.ctx(&session)?;
                ctx.robot()?.clear_faults().wait_async().await?;
                ctx.log_line("faults cleared");
                Ok(Outcome::Ack)
            }
            Action::GetModels { session } => {
                let Live { ctx, plugin } = self.session(&session)?;
                Ok(Outcome::Models(Models {
                    session: ctx.id.clone(),
                    kind: ctx.spec.kind,
                    robot: ctx.spec.robot.clone(),
                    objects: plugin.models(),
                }))
            }
            Action::ListRecords { limit } => {
                let records = self.records.clone().ok_or(EngineError::NoStore)?;
                let limit = limit.unwrap_or(50);
                if !(1..=MAX_RECORDS_LISTED).contains(&limit) {
                    return Err(EngineError::InvalidArgument {
                        field: "limit".into(),
                        reason: format!("must be in 1..={MAX_RECORDS_LISTED}, got {limit}"),
                    });
                }
                let rows = records.with(move |s| s.recent_sessions(limit)).await?;
                Ok(Outcome::Records(rows))
            }
            Action::GetRecord { record } => {
                let records = self.records.clone().ok_or(EngineError::NoStore)?;
                let view = records
                    .with(move |s| {
                        Ok(RecordView {
                            session: s.get_session(record)?,
                            tracks: s.list_tracks(Some(record))?,
                            streams: s.list_streams(record)?,
                        })
                    })
                    .await?;
                Ok(Outcome::Record(view))
            }
            Action::ListDemonstrations { task } => {
                let records = self.records.clone().ok_or(EngineError::NoStore)?;
                let demos = records
                    .with(move |s| s.list_demonstrations(task.as_deref()))
                    .await?;
                Ok(Outcome::Demonstrations(
                    demos.iter().map(DemoSummary::of).collect(),
                ))
            }
            Action::DeleteDemonstrations { ids, task, confirm } => {
                let records = self.records.clone().ok_or(EngineError::NoStore)?;
                let sel = DemoSelection::new(&ids, task.as_deref()).map_err(judged_input)?;
                let deleted = records
                    .with(move |s| {
                        let demos = s.select_demonstrations(&sel)?;
                        if confirm {
                            let ids: Vec<i64> = demos.iter().map(|d| d.id).collect();
                            s.delete_demonstrations(&ids)?;
                        }
                        Ok(demos.iter().map(DemoSummary::of).collect::<Vec<_>>())
                    })
                    .await
                    .map_err(judged_input)?;
                if !confirm {
                    return Err(EngineError::ConfirmationRequired {
                        what: deletion_question(&deleted),
                    });
                }
                self.engine_log(format!(
                    "deleted {} demonstration{}: {}",
                    deleted.len(),
                    if deleted.len() == 1 { "" } else { "s" },
                    id_list(&deleted)
                ));
                Ok(Outcome::Deleted(deleted))
            }
            Action::TrimDemonstrations {
                ids,
                speed_threshold_m_s,
                dry_run,
            } => {
                let records = self.records.clone().ok_or(EngineError::NoStore)?;
                let threshold = speed_threshold_m_s.unwrap_or(mantis_store::DEFAULT_IDLE_SPEED);
                let trimmed = records
                    .with(move |s| s.trim_demonstrations(&ids, threshold, dry_run))
                    .await
                    .map_err(judged_input)?;
                Ok(Outcome::Trimmed(trimmed))
            }
            Action::SetStream { target } => {
                let spec =
                    SinkSpec::from_str(&target).map_err(|e| EngineError::InvalidStreamTarget {
                        target: target.clone(),
                        source: Arc::new(e),
                    })?;
                // Spawning a viewer or connecting can take seconds.
                let sink = tokio::task::spawn_blocking(move || {
                    mantis_telemetry::open_sink(&spec, TELEMETRY_APP_ID)
                })
                .await
                .map_err(|e| EngineError::task("opening the telemetry sink", e))??;
                let old = self.telemetry.swap(sink);
                lock(&self.stream).clone_from(&target);
                tokio::task::spawn_blocking(move || {
                    let _ = old.flush();
                });
                self.engine_log(format!("telemetry stream: {target}"));
                Ok(Outcome::Ack)
            }
        }
    }

    fn targets(&self, session: Option<&str>) -> Result<Vec<Live>, EngineError> {
        match session {
            Some(id) => Ok(vec![self.session(id)?]),
            None => Ok(lock(&self.sessions).clone()),
        }
    }

    /// An action only some kinds accept: to the session's plug-in, once the session runs,
    /// is not emergency-stopped (for motion) and is of a kind that accepts it.
    async fn kind_command(&self, action: Action) -> Result<Outcome, EngineError> {
        let kind = action.kind();
        let id = action.session().unwrap_or_default().to_owned();
        let Live { ctx, plugin } = self.session(&id)?;
        if kind.is_motion() && ctx.estopped() {
            return Err(EngineError::EmergencyStopped { session: id });
        }
        let status = ctx.status();
        if status != SessionStatus::Running {
            return Err(EngineError::NotRunning {
                session: id,
                status,
            });
        }
        if !plugin.accepts().contains(&kind) {
            return Err(EngineError::WrongKind {
                session: id,
                kind: ctx.spec.kind,
                action: kind,
                accepted_by: SessionKind::accepting(kind),
            });
        }
        plugin.command(&ctx, action).await
    }

    fn validate(spec: &SessionSpec) -> Result<(), EngineError> {
        if !mantis_backends::robots().contains(&spec.robot.as_str()) {
            return Err(EngineError::UnknownRobot {
                name: spec.robot.clone(),
                valid: owned(mantis_backends::robots()),
            });
        }
        let objects = mantis_backends::scene_objects(&spec.scene)?;
        if let Some(o) = &spec.object
            && !objects.contains(o)
        {
            return Err(EngineError::UnknownObject {
                name: o.clone(),
                valid: objects,
            });
        }
        if !(1..=MAX_TRIALS).contains(&spec.trials) {
            return Err(EngineError::InvalidArgument {
                field: "trials".into(),
                reason: format!("must be in 1..={MAX_TRIALS}, got {}", spec.trials),
            });
        }
        if let Some(door) = &spec.door {
            if spec.kind != SessionKind::Door {
                return Err(EngineError::InvalidArgument {
                    field: "door".into(),
                    reason: format!("door options belong to door sessions, not {}", spec.kind),
                });
            }
            door.validate()?;
        }
        if let Some(cal) = &spec.calibration {
            if spec.kind != SessionKind::Calibration {
                return Err(EngineError::InvalidArgument {
                    field: "calibration".into(),
                    reason: format!(
                        "calibration options belong to calibration sessions, not {}",
                        spec.kind
                    ),
                });
            }
            cal.validate()?;
        }
        if let Some(teach) = &spec.teach {
            if !matches!(spec.kind, SessionKind::Teach | SessionKind::Record) {
                return Err(EngineError::InvalidArgument {
                    field: "teach".into(),
                    reason: format!(
                        "teach options belong to teach and record sessions, not {}",
                        spec.kind
                    ),
                });
            }
            teach.validate()?;
        }
        match (&spec.replay, spec.kind) {
            (Some(r), SessionKind::Replay) => r.validate()?,
            (None, SessionKind::Replay) => {
                return Err(EngineError::InvalidArgument {
                    field: "replay".into(),
                    reason: "a replay names its demonstration: {\"replay\": {\"demo\": ID}} (list_demonstrations lists them)".into(),
                });
            }
            (Some(_), kind) => {
                return Err(EngineError::InvalidArgument {
                    field: "replay".into(),
                    reason: format!("replay options belong to replay sessions, not {kind}"),
                });
            }
            (None, _) => {}
        }
        Ok(())
    }

    async fn start(&self, spec: SessionSpec) -> Result<SessionInfo, EngineError> {
        Self::validate(&spec)?;
        let live = {
            let mut sessions = lock(&self.sessions);
            let active = sessions
                .iter()
                .filter(|s| !s.ctx.status().is_final())
                .count();
            if active >= self.max_sessions {
                return Err(EngineError::Busy {
                    reason: format!(
                        "{active} sessions are active (at most {}); stop one first",
                        self.max_sessions
                    ),
                });
            }
            let id = format!("s{}", self.next_id.fetch_add(1, Ordering::Relaxed));
            let plugin: Arc<dyn SessionPlugin> = Arc::from(sessions::open(spec.kind));
            let ctx = Arc::new(SessionCtx::new(
                id,
                spec,
                self.events.clone(),
                self.telemetry.clone(),
                self.records.clone(),
            ));
            sessions.push(Live {
                ctx: ctx.clone(),
                plugin: plugin.clone(),
            });
            Live { ctx, plugin }
        };
        let Live { ctx, plugin } = live;
        if let Some(records) = &self.records {
            match record::begin(records, &ctx).await {
                Ok(id) => ctx.set_record_id(id),
                Err(e) => ctx.log_line(format!("not recording: {e}")),
            }
        }
        ctx.emit(EngineEvent::SessionStarted { info: ctx.info() });
        ctx.log_line(format!(
            "starting {} on {} in {}",
            ctx.spec.kind, ctx.spec.robot, ctx.spec.scene
        ));
        let body = self
            .runtime
            .spawn(run_session(ctx.clone(), plugin, self.backend.clone()));
        let watcher_ctx = ctx.clone();
        // A panicking session body must still end as `failed`, not vanish.
        self.runtime.spawn(async move {
            if let Err(e) = body.await {
                let err = EngineError::task(format!("session {}", watcher_ctx.id), e);
                end_session(&watcher_ctx, SessionStatus::Failed, Some(err)).await;
                if let Some(robot) = watcher_ctx.take_robot() {
                    let _ = tokio::task::spawn_blocking(move || drop(robot)).await;
                }
            }
        });
        let status = ctx.wait_status(|s| s != SessionStatus::Starting).await;
        if status == SessionStatus::Failed
            && let Some(err) = ctx.failure()
        {
            return Err(err);
        }
        Ok(ctx.info())
    }
}

fn owned(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| (*s).to_owned()).collect()
}

/// Freezes a session: the kind drops its queued motion, then the robot's emergency stop is
/// engaged (base velocity 0, every servo holding its joint's current position, motion
/// refused until released).
async fn estop(live: &Live) -> Result<(), EngineError> {
    let ctx = &live.ctx;
    ctx.set_estop(true);
    let _gate = ctx.motion_gate.lock().await;
    live.plugin.on_emergency_stop();
    let Ok(robot) = ctx.robot() else {
        // Still starting: the robot just opened holds still, and the session body checks
        // the flag before it moves.
        return Ok(());
    };
    robot.engage().wait_async().await?;
    let state = robot.state().wait_async().await?;
    ctx.publish_state(state, true);
    ctx.log_line("EMERGENCY STOP: motion frozen");
    Ok(())
}

/// The life of one session: open the robot, run the kind's body, record the end.
async fn run_session(
    ctx: Arc<SessionCtx>,
    plugin: Arc<dyn SessionPlugin>,
    backend: Arc<dyn Backend>,
) {
    let spec = ctx.spec.clone();
    let robot = match tokio::task::spawn_blocking(move || backend.open(&spec)).await {
        Ok(Ok(robot)) => robot,
        Ok(Err(e)) => return end_session(&ctx, SessionStatus::Failed, Some(e.into())).await,
        Err(e) => {
            let err = EngineError::task(format!("the simulation start-up of {}", ctx.id), e);
            return end_session(&ctx, SessionStatus::Failed, Some(err)).await;
        }
    };
    // Clamped, as the servos' own ranges did before the limits were checked here.
    let robot = Arc::new(EmergencyStop::new(JointLimits::new(
        robot,
        LimitPolicy::Clamp,
    )));
    ctx.set_description(robot.description().clone());
    record::start(&ctx, robot.description().clone()).await;
    ctx.set_robot(robot.clone());
    // Options that only the opened robot can judge fail the start, not a running session.
    let checked = plugin.check(&ctx, robot.description());
    let end = async {
        checked?;
        let state = robot.state().wait_async().await?;
        ctx.set_started_at(state.sim_time_s);
        ctx.publish_state(state, true);
        ctx.set_status(if ctx.paused() {
            SessionStatus::Paused
        } else {
            SessionStatus::Running
        });
        ctx.log_line(format!("{} running", ctx.spec.kind));
        plugin.run(&ctx, &*robot).await
    }
    .await;
    match end {
        Ok(result) => {
            ctx.set_result(result);
            ctx.set_progress(1.0, Some("completed".into()));
            ctx.log_line("completed");
            end_session(&ctx, SessionStatus::Completed, None).await;
        }
        Err(SessionEnd::Stopped) => {
            ctx.log_line("stopped");
            end_session(&ctx, SessionStatus::Stopped, None).await;
        }
        Err(SessionEnd::Failed(e)) => end_session(&ctx, SessionStatus::Failed, Some(e)).await,
    }
    drop(robot);
    // The last handle shuts the robot down, which may wait for its thread.
    if let Some(robot) = ctx.take_robot() {
        let _ = tokio::task::spawn_blocking(move || drop(robot)).await;
    }
}

/// Records how the session ended, then publishes its final status: whoever sees the
/// status can already read the stored row.
async fn end_session(ctx: &Arc<SessionCtx>, status: SessionStatus, failure: Option<EngineError>) {
    if let Some(err) = failure {
        ctx.note_failure(err);
    }
    record::finish(ctx, status).await;
    ctx.set_status(status);
}

#[cfg(test)]
#[path = "engine_tests.rs"]
mod tests;

/// What a delete would remove, as the confirmation asks it.
fn deletion_question(demos: &[DemoSummary]) -> String {
    let mut tasks: Vec<&str> = demos.iter().map(|d| d.task.as_str()).collect();
    tasks.sort_unstable();
    tasks.dedup();
    format!(
        "would delete {} demonstration{} of {} (ids {})",
        demos.len(),
        if demos.len() == 1 { "" } else { "s" },
        tasks.join(", "),
        id_list(demos)
    )
}

fn id_list(demos: &[DemoSummary]) -> String {
    demos
        .iter()
        .map(|d| d.id.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// A store error of a curation request: the store judged a value the user gave (a
/// selection, a threshold), which is bad input, not a failure of the store.
fn judged_input(e: mantis_store::StoreError) -> EngineError {
    match e {
        mantis_store::StoreError::Invalid { field, message } => EngineError::InvalidArgument {
            field,
            reason: message,
        },
        other => other.into(),
    }
}
