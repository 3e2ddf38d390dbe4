//! One session's shared state, whatever its kind: what front ends read (status, progress,
//! latest state, log, report) and the control flags the session's task obeys (pause, stop,
//! emergency stop). The engine and every session kind build on it; it knows no kind.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock, RwLock};
use std::time::{Duration, Instant};

use mantis_backends::BackendError;
use mantis_backends::api::{RobotDescription, RobotState};
use mantis_robot::{EmergencyStop, JointLimits, Robot};
use mantis_telemetry::Telemetry;
use tokio::sync::{Notify, broadcast, watch};

use crate::action::{
    EngineEvent, SensorReading, SensorStreams, SessionId, SessionInfo, SessionSpec, SessionStatus,
    SessionView,
};
use crate::error::EngineError;
use crate::record::{Recording, Records};
use crate::report::SessionReport;

/// How many log lines each session keeps for the snapshot.
const LOG_LINES_KEPT: usize = 200;

pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // Every critical section here only assigns plain data; a panic cannot leave it torn.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The engine's current telemetry sink, swappable at run time. Sessions read it at every
/// logging tick; `epoch` tells them when to send the static geometry again.
pub(crate) struct TelemetrySlot {
    sink: RwLock<Arc<dyn Telemetry>>,
    epoch: AtomicU64,
}

impl TelemetrySlot {
    pub fn new(sink: Arc<dyn Telemetry>) -> TelemetrySlot {
        TelemetrySlot {
            sink: RwLock::new(sink),
            epoch: AtomicU64::new(0),
        }
    }
    pub fn get(&self) -> Arc<dyn Telemetry> {
        self.sink
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }
    pub fn epoch(&self) -> u64 {
        self.epoch.load(Ordering::Acquire)
    }
    pub fn swap(&self, new: Arc<dyn Telemetry>) -> Arc<dyn Telemetry> {
        let old = std::mem::replace(
            &mut *self
                .sink
                .write()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
            new,
        );
        self.epoch.fetch_add(1, Ordering::AcqRel);
        old
    }
}

/// The robot a session drives: its backend inside the joint limits (clamped, as the servos'
/// own ranges always did) and the emergency stop, so every backend gets both.
pub(crate) type SessionRobot = EmergencyStop<JointLimits<Arc<dyn Robot>>>;

/// Why a session body returned early.
#[derive(Debug)]
pub(crate) enum SessionEnd {
    Stopped,
    Failed(EngineError),
}

impl From<BackendError> for SessionEnd {
    fn from(e: BackendError) -> Self {
        SessionEnd::Failed(e.into())
    }
}

impl From<EngineError> for SessionEnd {
    fn from(e: EngineError) -> Self {
        SessionEnd::Failed(e)
    }
}

struct Mutable {
    status: SessionStatus,
    progress: f64,
    message: Option<String>,
    result: Option<SessionReport>,
    started_at_sim_s: f64,
    sim_time_s: f64,
}

pub(crate) struct SessionCtx {
    pub id: SessionId,
    pub spec: SessionSpec,
    created: Instant,
    m: Mutex<Mutable>,
    state: Mutex<Option<Arc<RobotState>>>,
    description: OnceLock<Arc<RobotDescription>>,
    log: Mutex<VecDeque<String>>,
    robot: Mutex<Option<Arc<SessionRobot>>>,
    estop: AtomicBool,
    paused: AtomicBool,
    stop: AtomicBool,
    wake: Notify,
    /// Held while motion commands are sent, so an emergency stop cannot interleave with a
    /// half-sent jog: after `estop()` returns, no earlier motion command is still in flight.
    pub motion_gate: tokio::sync::Mutex<()>,
    status_tx: watch::Sender<SessionStatus>,
    /// The error that ended the session, for `StartSession` to return.
    failure: Mutex<Option<EngineError>>,
    events: broadcast::Sender<EngineEvent>,
    pub telemetry: Arc<TelemetrySlot>,
    /// What `StreamSensors` asked for; read by the session's sensor logger each tick.
    pub streams: Mutex<SensorStreams>,
    sensors: Mutex<Vec<SensorReading>>,
    /// The engine's store, when it has one.
    pub records: Option<Arc<Records>>,
    /// This session's row in the store.
    record_id: OnceLock<i64>,
    /// The recorders while the session runs.
    pub recording: Mutex<Option<Recording>>,
}

impl SessionCtx {
    pub fn new(
        id: SessionId,
        spec: SessionSpec,
        events: broadcast::Sender<EngineEvent>,
        telemetry: Arc<TelemetrySlot>,
        records: Option<Arc<Records>>,
    ) -> SessionCtx {
        SessionCtx {
            id,
            spec,
            created: Instant::now(),
            m: Mutex::new(Mutable {
                status: SessionStatus::Starting,
                progress: 0.0,
                message: None,
                result: None,
                started_at_sim_s: 0.0,
                sim_time_s: 0.0,
            }),
            state: Mutex::new(None),
            description: OnceLock::new(),
            log: Mutex::new(VecDeque::new()),
            robot: Mutex::new(None),
            estop: AtomicBool::new(false),
            paused: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            wake: Notify::new(),
            motion_gate: tokio::sync::Mutex::new(()),
            status_tx: watch::channel(SessionStatus::Starting).0,
            failure: Mutex::new(None),
            events,
            telemetry,
            streams: Mutex::new(SensorStreams::default()),
            sensors: Mutex::new(Vec::new()),
            records,
            record_id: OnceLock::new(),
            recording: Mutex::new(None),
        }
    }

    pub fn info(&self) -> SessionInfo {
        let m = lock(&self.m);
        SessionInfo {
            id: self.id.clone(),
            spec: self.spec.clone(),
            status: m.status,
            progress: m.progress,
            message: m.message.clone(),
            estopped: self.estop.load(Ordering::Acquire),
            result: m.result.clone(),
            started_at_sim_s: m.started_at_sim_s,
            sim_time_s: m.sim_time_s,
            wall_elapsed_s: self.created.elapsed().as_secs_f64(),
            record: self.record_id(),
        }
    }

    pub fn view(&self) -> SessionView {
        SessionView {
            info: self.info(),
            state: lock(&self.state).clone(),
            description: self.description.get().cloned(),
            log: lock(&self.log).iter().cloned().collect(),
            sensors: lock(&self.sensors).clone(),
            streams: lock(&self.streams).clone(),
        }
    }

    pub fn set_sensor_readings(&self, readings: Vec<SensorReading>) {
        self.record(|r| r.push_readings(&readings));
        *lock(&self.sensors) = readings;
    }

    pub fn record_id(&self) -> Option<i64> {
        self.record_id.get().copied()
    }

    pub fn set_record_id(&self, id: i64) {
        let _ = self.record_id.set(id);
    }

    /// Feeds the recording; the first failure ends it (logged once), not the session.
    fn record(&self, f: impl FnOnce(&mut Recording) -> Result<(), mantis_store::StoreError>) {
        let mut slot = lock(&self.recording);
        if let Some(rec) = slot.as_mut()
            && let Err(e) = f(rec)
        {
            *slot = None;
            drop(slot);
            self.log_line(format!("recording stopped: {e}"));
        }
    }

    pub fn status(&self) -> SessionStatus {
        lock(&self.m).status
    }

    pub fn emit(&self, event: EngineEvent) {
        // No subscriber is fine.
        let _ = self.events.send(event);
    }

    pub fn set_status(&self, status: SessionStatus) {
        {
            let mut m = lock(&self.m);
            if m.status == status || m.status.is_final() {
                return;
            }
            m.status = status;
        }
        self.status_tx.send_replace(status);
        self.emit(EngineEvent::SessionStatusChanged {
            session: self.id.clone(),
            status,
        });
        if status.is_final() {
            self.emit(EngineEvent::SessionFinished { info: self.info() });
        }
    }

    /// Keeps `err` as the reason the session is failing (for whoever waits on the start);
    /// the status follows with [`set_status`](Self::set_status) once the end is recorded.
    pub fn note_failure(&self, err: EngineError) {
        let msg = err.to_string();
        self.log_line(format!("failed: {msg}"));
        lock(&self.m).message = Some(msg);
        *lock(&self.failure) = Some(err);
    }

    pub fn failure(&self) -> Option<EngineError> {
        lock(&self.failure).clone()
    }

    pub fn set_progress(&self, progress: f64, message: Option<String>) {
        {
            let mut m = lock(&self.m);
            m.progress = progress.clamp(0.0, 1.0);
            if message.is_some() {
                m.message.clone_from(&message);
            }
        }
        self.emit(EngineEvent::SessionProgress {
            session: self.id.clone(),
            progress,
            message,
        });
    }

    pub fn set_result(&self, result: SessionReport) {
        lock(&self.m).result = Some(result);
    }

    pub fn set_started_at(&self, sim_time_s: f64) {
        let mut m = lock(&self.m);
        m.started_at_sim_s = sim_time_s;
        m.sim_time_s = sim_time_s;
    }

    pub fn log_line(&self, line: impl Into<String>) {
        let line = line.into();
        {
            let mut log = lock(&self.log);
            if log.len() >= LOG_LINES_KEPT {
                log.pop_front();
            }
            log.push_back(line.clone());
        }
        self.emit(EngineEvent::LogLine {
            session: Some(self.id.clone()),
            line,
        });
    }

    /// Stores the latest state; broadcasts it when `broadcast` (callers throttle).
    pub fn publish_state(&self, state: RobotState, broadcast: bool) -> Arc<RobotState> {
        let state = Arc::new(state);
        self.record(|r| r.push_state(&state));
        lock(&self.m).sim_time_s = state.sim_time_s;
        *lock(&self.state) = Some(state.clone());
        if broadcast {
            self.emit(EngineEvent::StateUpdated {
                session: self.id.clone(),
                state: state.clone(),
            });
        }
        state
    }

    pub fn latest_state(&self) -> Option<Arc<RobotState>> {
        lock(&self.state).clone()
    }

    pub fn set_description(&self, d: RobotDescription) {
        let _ = self.description.set(Arc::new(d));
    }

    pub fn description(&self) -> Option<Arc<RobotDescription>> {
        self.description.get().cloned()
    }

    pub fn set_robot(&self, robot: Arc<SessionRobot>) {
        *lock(&self.robot) = Some(robot);
    }

    pub fn take_robot(&self) -> Option<Arc<SessionRobot>> {
        lock(&self.robot).take()
    }

    /// The session's robot, while it has one.
    pub fn robot(&self) -> Result<Arc<SessionRobot>, EngineError> {
        lock(&self.robot)
            .clone()
            .ok_or_else(|| EngineError::NotRunning {
                session: self.id.clone(),
                status: self.status(),
            })
    }

    pub fn estopped(&self) -> bool {
        self.estop.load(Ordering::Acquire)
    }
    pub fn set_estop(&self, on: bool) {
        self.estop.store(on, Ordering::Release);
        self.wake.notify_waiters();
    }
    pub fn paused(&self) -> bool {
        self.paused.load(Ordering::Acquire)
    }
    pub fn set_paused(&self, on: bool) {
        self.paused.store(on, Ordering::Release);
        self.wake.notify_waiters();
    }
    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Acquire)
    }
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Release);
        self.wake.notify_waiters();
    }

    /// Returns once the session may move (not paused, not e-stopped), or `Stopped`.
    pub async fn checkpoint(&self) -> Result<(), SessionEnd> {
        loop {
            if self.stop_requested() {
                return Err(SessionEnd::Stopped);
            }
            if !self.paused() && !self.estopped() {
                return Ok(());
            }
            // Bounded wait: a notification between the check and the wait is not lost for long.
            let _ = tokio::time::timeout(Duration::from_millis(50), self.wake.notified()).await;
        }
    }

    /// Waits until the status satisfies `done`.
    pub async fn wait_status(&self, done: impl Fn(SessionStatus) -> bool) -> SessionStatus {
        let mut rx = self.status_tx.subscribe();
        loop {
            let s = *rx.borrow_and_update();
            if done(s) {
                return s;
            }
            if rx.changed().await.is_err() {
                return self.status();
            }
        }
    }
}
