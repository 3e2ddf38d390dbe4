//! Recording sessions into the store: one `sessions` row per session, and while it runs a
//! track per tool frame (`ee/<arm>`, world frame), a track of the base (`base`), the joint
//! positions (`q`) and every sensor reading the console shows (`sensor/<name>`). Samples
//! go to the session's one store writer (one thread, one connection), which commits every
//! 50 ms and creates new tracks and streams itself, so the session's loops never wait for
//! SQLite and a crash loses at most the last ~100 ms.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};

use mantis_backends::api::{RobotDescription, RobotState, SensorKind};
use mantis_store::{
    NewSession, SessionEnd, SessionRecorder, Store, StoreError, StreamRecorder, StreamSample,
    TrackRecorder, TrackSample,
};

use crate::action::{SensorReading, SessionStatus};
use crate::session::{SessionCtx, lock};

/// States closer than this in simulated time are not recorded again (the teleop loop
/// publishes every sub-step).
const RECORD_PERIOD_S: f64 = 0.01;

/// The engine's store. Calls are short SQLite transactions, made from blocking tasks.
pub struct Records {
    store: Mutex<Store>,
}

impl Records {
    /// Opens (creating and migrating as needed) the store under `data_dir`.
    pub fn open(data_dir: &Path) -> Result<Arc<Records>, StoreError> {
        let store = Store::open(data_dir)?;
        Ok(Arc::new(Records {
            store: Mutex::new(store),
        }))
    }

    /// Runs `f` on the store from a blocking task.
    pub async fn with<T: Send + 'static>(
        self: &Arc<Self>,
        f: impl FnOnce(&Store) -> Result<T, StoreError> + Send + 'static,
    ) -> Result<T, StoreError> {
        let me = self.clone();
        tokio::task::spawn_blocking(move || f(&lock(&me.store)))
            .await
            .unwrap_or_else(|e| {
                Err(StoreError::Invalid {
                    field: "store task".into(),
                    message: format!("ended abnormally: {e}"),
                })
            })
    }
}

/// The recorders of one running session, all fed to its one writer.
pub(crate) struct Recording {
    writer: SessionRecorder,
    ee: Vec<(String, TrackRecorder)>,
    base: Option<TrackRecorder>,
    q: StreamRecorder,
    sensors: BTreeMap<String, StreamRecorder>,
    last_t_s: f64,
}

impl Recording {
    /// Starts the session's writer and its tracks and streams (blocking: the writer opens
    /// a connection).
    fn open(
        records: &Arc<Records>,
        record_id: i64,
        d: &RobotDescription,
    ) -> Result<Recording, StoreError> {
        let mut writer = lock(&records.store).session_recorder(Some(record_id))?;
        let mut ee = Vec::new();
        for e in &d.end_effectors {
            ee.push((e.arm.clone(), writer.track(&format!("ee/{}", e.arm))?));
        }
        let base = d
            .joints
            .iter()
            .any(|j| j.group == "base")
            .then(|| writer.track("base"))
            .transpose()?;
        let q = writer.stream("q", Some("rad|m"))?;
        Ok(Recording {
            writer,
            ee,
            base,
            q,
            sensors: BTreeMap::new(),
            last_t_s: f64::NEG_INFINITY,
        })
    }

    /// Queues one state; returns the first error (the caller stops recording on it).
    pub fn push_state(&mut self, s: &RobotState) -> Result<(), StoreError> {
        if s.sim_time_s - self.last_t_s < RECORD_PERIOD_S {
            return Ok(());
        }
        self.last_t_s = s.sim_time_s;
        let t_s = Some(s.sim_time_s);
        for (arm, rec) in &mut self.ee {
            if let Some((_, p)) = s.world_from_ee.iter().find(|(a, _)| a == arm) {
                rec.push(TrackSample {
                    t_s,
                    position_m: p.position_m,
                    orientation_xyzw: Some(p.orientation_xyzw),
                })?;
            }
        }
        if let Some(rec) = &mut self.base {
            let half = 0.5 * s.base.yaw_rad;
            rec.push(TrackSample {
                t_s,
                position_m: [s.base.x_m, s.base.y_m, 0.0],
                orientation_xyzw: Some([0.0, 0.0, half.sin(), half.cos()]),
            })?;
        }
        self.q.push(StreamSample {
            t_s: s.sim_time_s,
            values: s.q.clone(),
        })
    }

    pub fn push_readings(&mut self, readings: &[SensorReading]) -> Result<(), StoreError> {
        for r in readings {
            if r.values.is_empty() {
                continue;
            }
            let rec = match self.sensors.entry(r.name.clone()) {
                std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
                std::collections::btree_map::Entry::Vacant(v) => v.insert(
                    self.writer
                        .stream(&format!("sensor/{}", r.name), Some(reading_units(r.kind)))?,
                ),
            };
            rec.push(StreamSample {
                t_s: r.sim_time_s,
                values: r.values.clone(),
            })?;
        }
        Ok(())
    }

    /// Commits what is left and marks every track and stream complete (blocking).
    fn finish(self) -> Result<(), StoreError> {
        let Recording {
            writer,
            ee,
            base,
            q,
            sensors,
            ..
        } = self;
        let done = writer.finish();
        // Closed by the writer already: dropping them only lets it end.
        drop((ee, base, q, sensors));
        done
    }
}

/// The units of a [`SensorReading`]'s values, `|`-separated as they come.
fn reading_units(kind: SensorKind) -> &'static str {
    match kind {
        SensorKind::ForceTorque => "N|N|N|N m|N m|N m",
        SensorKind::Gripper => "m|m/s|N",
        SensorKind::Accelerometer => "m/s^2",
        SensorKind::Tactile => "N|N|taxels",
        SensorKind::RgbCamera | SensorKind::DepthCamera | SensorKind::Markers => "",
    }
}

/// Adds the session's row; its store id goes into the session's info.
pub(crate) async fn begin(records: &Arc<Records>, ctx: &SessionCtx) -> Result<i64, StoreError> {
    let row = NewSession {
        label: Some(ctx.id.clone()),
        kind: ctx.spec.kind.to_string(),
        robot: ctx.spec.robot.clone(),
        scene: ctx.spec.scene.clone(),
        params: serde_json::to_value(&ctx.spec).unwrap_or_default(),
    };
    records.with(move |s| s.begin_session(&row)).await
}

/// Starts the recorders once the robot is known. A store that fails here costs the
/// recording, not the session: the failure is logged.
pub(crate) async fn start(ctx: &Arc<SessionCtx>, d: RobotDescription) {
    let (Some(records), Some(id)) = (ctx.records.clone(), ctx.record_id()) else {
        return;
    };
    let opened = {
        let records = records.clone();
        tokio::task::spawn_blocking(move || Recording::open(&records, id, &d)).await
    };
    match opened {
        Ok(Ok(rec)) => *lock(&ctx.recording) = Some(rec),
        Ok(Err(e)) => ctx.log_line(format!("not recording: {e}")),
        Err(e) => ctx.log_line(format!("not recording: {e}")),
    }
}

/// Closes the recorders and stores how the session ended (its data so far is kept
/// whatever the ending).
pub(crate) async fn finish(ctx: &Arc<SessionCtx>, status: SessionStatus) {
    let (Some(records), Some(id)) = (ctx.records.clone(), ctx.record_id()) else {
        return;
    };
    let recording = lock(&ctx.recording).take();
    let info = ctx.info();
    let status = match status {
        SessionStatus::Completed => "completed",
        SessionStatus::Stopped => "stopped",
        _ => "failed",
    };
    let end = SessionEnd {
        status: status.to_owned(),
        outcome: info
            .result
            .as_ref()
            .and_then(|r| serde_json::to_value(r).ok()),
        error: (status == "failed").then(|| {
            info.message
                .clone()
                .unwrap_or_else(|| "ended without a result".into())
        }),
        sim_duration_s: Some((info.sim_time_s - info.started_at_sim_s).max(0.0)),
    };
    let done = records
        .with(move |s| {
            let flushed = recording.map_or(Ok(()), Recording::finish);
            s.finish_session(id, &end)?;
            flushed
        })
        .await;
    if let Err(e) = done {
        ctx.log_line(format!("recording incomplete: {e}"));
    }
}
