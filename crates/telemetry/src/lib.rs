//! The telemetry interface of Mantis: what the engine, the sessions and the learners tell
//! the outside world about a running simulation (robot link poses, scene geometry, camera
//! and depth images, tactile arrays, learned models, scalar metrics, log lines), and the
//! sinks that receive it. Producers depend only on the [`Telemetry`] trait and the plain
//! [`TelemetryEvent`] values, so pure crates and tests never compile a visualiser:
//! [`NoopTelemetry`] costs nothing, [`MemoryTelemetry`] records events for assertions, and
//! the Rerun sink (cargo feature `rerun`) streams to a viewer or an `.rrd` file. The
//! binary chooses the sink from `--rerun off|spawn|connect[=URL]|save=FILE.rrd` through
//! [`SinkSpec`] and [`open_sink`].
//!
//! Entity paths must start with one of the roots fixed by the project contract
//! ([`ENTITY_ROOTS`]: `world`, `sensors`, `models`, `metrics`). An event that breaks this
//! rule, or whose payload size does not match its declared dimensions, is a bug in the
//! caller: every sink panics on it in debug builds (so tests catch it) and, in release
//! builds, drops it and counts it in [`Telemetry::rejected_events`] instead of taking the
//! application down. The same rule covers a negative or non-finite `sim_time_s`.
//!
//! The Rerun sink (`RerunTelemetry`, feature `rerun`): `log` validates and enqueues (a
//! bounded queue; a full queue drops and counts in [`Telemetry::dropped_events`], it never
//! blocks the simulation); one worker thread logs to the Rerun SDK on the `sim_time`
//! timeline (a duration in seconds) plus the SDK's wall-clock `log_time`. Mapping:
//! transform → `Transform3D` (translation + quaternion), primitives → static `Boxes3D` /
//! `Ellipsoids3D` / `Capsules3D` / `Cylinders3D` (a plane is a flat box), RGB → `Image`,
//! depth → `DepthImage` (meter = 1), tactile → a `row × col` `Tensor`, scalar → `Scalars`,
//! points → `Points3D`, line strips → `LineStrips3D`, text → `TextLog`. `connect` first probes the viewer's TCP port
//! (1.5 s at most) and fails with [`TelemetryError::NoViewer`], which says how to start
//! one; `spawn` starts `MANTIS_RERUN_BIN`, else the `rerun` binary of the project venv
//! (`MANTIS_VENV`, default `<workspace>/.venv`), else `rerun` on `PATH`, on port 9876
//! (reusing a viewer already there), and refuses early on a machine with no display.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

#[cfg(feature = "rerun")]
mod rerun_sink;
#[cfg(feature = "rerun")]
pub use rerun_sink::{RerunTelemetry, rerun_cli_path};

/// The roots every entity path must start with (project contract).
pub const ENTITY_ROOTS: [&str; 4] = ["world", "sensors", "models", "metrics"];

/// The name of the simulated-time timeline (seconds); wall-clock log time is added by the
/// sink itself.
pub const SIM_TIME_TIMELINE: &str = "sim_time";

/// The default address of a Rerun viewer's gRPC proxy.
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Receives telemetry. Implementations are cheap to call from any thread and never block
/// the caller on a slow viewer.
pub trait Telemetry: Send + Sync {
    /// Records one event. Never fails: telemetry must not stop a simulation.
    fn log(&self, event: TelemetryEvent);

    /// Asks the viewer to show `layout` (sinks without a viewer ignore it).
    fn show_layout(&self, layout: Layout) {
        let _ = layout;
    }

    /// Pushes buffered events to their destination (file, viewer).
    fn flush(&self) -> Result<(), TelemetryError> {
        Ok(())
    }

    /// How many events were dropped because they broke the entity-root or payload-size
    /// rules (only ever non-zero in release builds; debug builds panic instead).
    fn rejected_events(&self) -> u64 {
        0
    }

    /// How many valid events were dropped because the sink could not keep up (a full
    /// queue in front of a slow viewer).
    fn dropped_events(&self) -> u64 {
        0
    }
}

/// One thing to show. Lengths in metres, times in seconds of simulated time, quaternions
/// in `[x, y, z, w]` order.
#[derive(Debug, Clone, PartialEq)]
pub enum TelemetryEvent {
    /// Pose of `entity` in the frame of its parent entity path at `sim_time_s`.
    Transform {
        entity: String,
        sim_time_s: f64,
        translation_m: [f64; 3],
        rotation_xyzw: [f64; 4],
    },
    /// Static geometry attached to `entity`, placed by the local pose inside the entity's
    /// frame (a link whose collision box is not centred on the joint, for example).
    /// Build it with [`TelemetryEvent::primitive`] when there is no local offset.
    /// One entity shows one primitive: a second primitive of the same kind logged to the
    /// same path replaces the first, so give each geom its own child path
    /// (`world/pr2/r_forearm_link/geom_0`), which then moves with the link's transform.
    Primitive {
        entity: String,
        shape: Shape,
        rgba: [f32; 4],
        local_translation_m: [f64; 3],
        local_rotation_xyzw: [f64; 4],
    },
    /// One sample of a scalar time series.
    Scalar {
        entity: String,
        sim_time_s: f64,
        value: f64,
    },
    /// Row-major RGB8 image, `data.len() == width * height * 3`.
    ImageRgb {
        entity: String,
        sim_time_s: f64,
        width: usize,
        height: usize,
        data: Vec<u8>,
    },
    /// Row-major depth image in metres, `data_m.len() == width * height`.
    Depth {
        entity: String,
        sim_time_s: f64,
        width: usize,
        height: usize,
        data_m: Vec<f32>,
    },
    /// Row-major taxel grid, `values.len() == rows * cols` (pressure, force or depth; the
    /// unit is the producer's and belongs in the entity name).
    Tactile {
        entity: String,
        sim_time_s: f64,
        rows: usize,
        cols: usize,
        values: Vec<f64>,
    },
    /// A point cloud in the entity's frame.
    Points {
        entity: String,
        sim_time_s: f64,
        points_m: Vec<[f64; 3]>,
        radius_m: f32,
    },
    /// A polyline in the entity's frame (a model's arc or axis, a trajectory), one colour.
    LineStrip {
        entity: String,
        sim_time_s: f64,
        points_m: Vec<[f64; 3]>,
        radius_m: f32,
        rgba: [f32; 4],
    },
    /// A log line.
    Text {
        entity: String,
        sim_time_s: f64,
        text: String,
    },
}

/// Geometry of a [`TelemetryEvent::Primitive`], centred on its local origin. Capsules and
/// cylinders run along the local z axis; a plane lies in the local x-y plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Box {
        half_size_m: [f64; 3],
    },
    Sphere {
        radius_m: f64,
    },
    /// `half_length_m` is half the distance between the centres of the two end caps.
    Capsule {
        radius_m: f64,
        half_length_m: f64,
    },
    Cylinder {
        radius_m: f64,
        half_length_m: f64,
    },
    Plane {
        half_size_m: [f64; 2],
    },
}

/// A viewer layout a session asks for: the first view on the left, the others stacked on
/// the right. Views select entities with Rerun's filter expressions (`+ /world/s1/**`,
/// `- /world/s1/world/floor`).
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub views: Vec<LayoutView>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LayoutView {
    pub kind: ViewKind,
    /// The view's title.
    pub name: String,
    pub contents: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewKind {
    Spatial3D,
    TimeSeries,
}

/// The identity rotation in `[x, y, z, w]` order.
pub const IDENTITY_XYZW: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

impl TelemetryEvent {
    /// A primitive with no local offset from the entity's frame.
    pub fn primitive(entity: impl Into<String>, shape: Shape, rgba: [f32; 4]) -> Self {
        TelemetryEvent::Primitive {
            entity: entity.into(),
            shape,
            rgba,
            local_translation_m: [0.0; 3],
            local_rotation_xyzw: IDENTITY_XYZW,
        }
    }

    /// The entity path the event is logged to.
    pub fn entity(&self) -> &str {
        match self {
            TelemetryEvent::Transform { entity, .. }
            | TelemetryEvent::Primitive { entity, .. }
            | TelemetryEvent::Scalar { entity, .. }
            | TelemetryEvent::ImageRgb { entity, .. }
            | TelemetryEvent::Depth { entity, .. }
            | TelemetryEvent::Tactile { entity, .. }
            | TelemetryEvent::Points { entity, .. }
            | TelemetryEvent::LineStrip { entity, .. }
            | TelemetryEvent::Text { entity, .. } => entity,
        }
    }

    /// Simulated time of the event; `None` for static geometry.
    pub fn sim_time_s(&self) -> Option<f64> {
        match self {
            TelemetryEvent::Primitive { .. } => None,
            TelemetryEvent::Transform { sim_time_s, .. }
            | TelemetryEvent::Scalar { sim_time_s, .. }
            | TelemetryEvent::ImageRgb { sim_time_s, .. }
            | TelemetryEvent::Depth { sim_time_s, .. }
            | TelemetryEvent::Tactile { sim_time_s, .. }
            | TelemetryEvent::Points { sim_time_s, .. }
            | TelemetryEvent::LineStrip { sim_time_s, .. }
            | TelemetryEvent::Text { sim_time_s, .. } => Some(*sim_time_s),
        }
    }

    /// Checks the rules every sink enforces: a contract root, a finite non-negative
    /// simulated time and payload sizes that match the declared dimensions.
    pub fn validate(&self) -> Result<(), TelemetryError> {
        validate_entity(self.entity())?;
        if let Some(t) = self.sim_time_s()
            && !(t.is_finite() && t >= 0.0)
        {
            return Err(TelemetryError::InvalidTime {
                entity: self.entity().to_owned(),
                sim_time_s: t,
            });
        }
        let size = |expected: Option<usize>, actual: usize, what: &str| match expected {
            Some(e) if e == actual => Ok(()),
            _ => Err(TelemetryError::PayloadSize {
                entity: self.entity().to_owned(),
                detail: format!(
                    "{what}: {actual} values for declared dimensions (expected {expected:?})"
                ),
            }),
        };
        match self {
            TelemetryEvent::ImageRgb {
                width,
                height,
                data,
                ..
            } => size(
                width.checked_mul(*height).and_then(|n| n.checked_mul(3)),
                data.len(),
                "RGB8 image",
            ),
            TelemetryEvent::Depth {
                width,
                height,
                data_m,
                ..
            } => size(width.checked_mul(*height), data_m.len(), "depth image"),
            TelemetryEvent::Tactile {
                rows, cols, values, ..
            } => size(rows.checked_mul(*cols), values.len(), "tactile grid"),
            _ => Ok(()),
        }
    }
}

/// Checks that `path` (with or without a leading `/`) starts with one of
/// [`ENTITY_ROOTS`] and has no empty segment.
pub fn validate_entity(path: &str) -> Result<(), TelemetryError> {
    let trimmed = path.strip_prefix('/').unwrap_or(path);
    let root = trimmed.split('/').next().unwrap_or("");
    let ok = ENTITY_ROOTS.contains(&root) && trimmed.split('/').all(|seg| !seg.is_empty());
    if ok {
        Ok(())
    } else {
        Err(TelemetryError::InvalidEntity {
            path: path.to_owned(),
        })
    }
}

/// What a sink does with an event that breaks the rules of [`TelemetryEvent::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RejectPolicy {
    /// Panic in debug builds (a caller bug surfaces in tests), drop and count in release.
    #[default]
    DebugPanic,
    /// Always drop and count; for tests of the release behaviour.
    Drop,
}

/// Shared gatekeeper of the sinks: validates and counts.
#[derive(Debug, Default)]
pub(crate) struct Gate {
    policy: RejectPolicy,
    rejected: AtomicU64,
}

impl Gate {
    pub(crate) fn new(policy: RejectPolicy) -> Self {
        Gate {
            policy,
            rejected: AtomicU64::new(0),
        }
    }

    /// True when the event may be logged.
    pub(crate) fn admit(&self, event: &TelemetryEvent) -> bool {
        match event.validate() {
            Ok(()) => true,
            Err(e) => {
                if self.policy == RejectPolicy::DebugPanic {
                    debug_assert!(false, "telemetry caller bug: {e}");
                }
                self.rejected.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    pub(crate) fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }
}

/// Discards everything. In debug builds it still checks events so that code paths that
/// run with telemetry off cannot hide a bad entity path.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoopTelemetry;

impl Telemetry for NoopTelemetry {
    #[inline]
    fn log(&self, event: TelemetryEvent) {
        #[cfg(debug_assertions)]
        if let Err(e) = event.validate() {
            panic!("telemetry caller bug: {e}");
        }
        #[cfg(not(debug_assertions))]
        drop(event);
    }
}

/// Keeps every admitted event in memory, in order; for tests.
#[derive(Debug, Default)]
pub struct MemoryTelemetry {
    events: Mutex<Vec<TelemetryEvent>>,
    layouts: Mutex<Vec<Layout>>,
    gate: Gate,
}

impl MemoryTelemetry {
    pub fn new() -> Self {
        Self::default()
    }

    /// A memory sink with an explicit policy for rule-breaking events.
    pub fn with_policy(policy: RejectPolicy) -> Self {
        MemoryTelemetry {
            events: Mutex::new(Vec::new()),
            layouts: Mutex::new(Vec::new()),
            gate: Gate::new(policy),
        }
    }

    /// A copy of the events recorded so far.
    pub fn events(&self) -> Vec<TelemetryEvent> {
        self.lock().clone()
    }

    /// Number of events recorded so far.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    pub fn is_empty(&self) -> bool {
        self.lock().is_empty()
    }

    /// The layouts asked for so far, in order.
    pub fn layouts(&self) -> Vec<Layout> {
        self.layouts
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    /// Removes and returns the recorded events.
    pub fn take(&self) -> Vec<TelemetryEvent> {
        std::mem::take(&mut *self.lock())
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<TelemetryEvent>> {
        // A panic while holding the lock cannot leave the Vec half-written.
        self.events
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl Telemetry for MemoryTelemetry {
    fn log(&self, event: TelemetryEvent) {
        if self.gate.admit(&event) {
            self.lock().push(event);
        }
    }

    fn show_layout(&self, layout: Layout) {
        self.layouts
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push(layout);
    }

    fn rejected_events(&self) -> u64 {
        self.gate.rejected()
    }
}

impl<T: Telemetry + ?Sized> Telemetry for Arc<T> {
    fn log(&self, event: TelemetryEvent) {
        (**self).log(event);
    }
    fn show_layout(&self, layout: Layout) {
        (**self).show_layout(layout);
    }
    fn flush(&self) -> Result<(), TelemetryError> {
        (**self).flush()
    }
    fn rejected_events(&self) -> u64 {
        (**self).rejected_events()
    }
    fn dropped_events(&self) -> u64 {
        (**self).dropped_events()
    }
}

/// Where the live stream goes: the value of `--rerun`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum SinkSpec {
    #[default]
    Off,
    /// Start a Rerun viewer and stream to it.
    Spawn,
    /// Stream to a running viewer; `None` means [`DEFAULT_CONNECT_URL`].
    Connect(Option<String>),
    /// Write an `.rrd` file.
    Save(PathBuf),
}

/// The accepted forms of `--rerun`, for error messages and help text.
pub const SINK_SPEC_FORMS: &str = "off | spawn | connect | connect=URL | save=FILE.rrd";

impl FromStr for SinkSpec {
    type Err = TelemetryError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| TelemetryError::InvalidSinkSpec {
            given: s.to_owned(),
            reason: reason.to_owned(),
        };
        match s {
            "off" => return Ok(SinkSpec::Off),
            "spawn" => return Ok(SinkSpec::Spawn),
            "connect" => return Ok(SinkSpec::Connect(None)),
            _ => {}
        }
        if let Some(url) = s.strip_prefix("connect=") {
            if url.is_empty() {
                return Err(bad(
                    "connect= needs a URL, e.g. connect=rerun+http://127.0.0.1:9876/proxy",
                ));
            }
            if !url.contains("://") {
                return Err(bad(
                    "the URL needs a scheme, e.g. rerun+http://HOST:PORT/proxy",
                ));
            }
            return Ok(SinkSpec::Connect(Some(url.to_owned())));
        }
        if let Some(file) = s.strip_prefix("save=") {
            if file.is_empty() {
                return Err(bad("save= needs a file name, e.g. save=run.rrd"));
            }
            return Ok(SinkSpec::Save(PathBuf::from(file)));
        }
        Err(bad("unknown form"))
    }
}

impl fmt::Display for SinkSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SinkSpec::Off => f.write_str("off"),
            SinkSpec::Spawn => f.write_str("spawn"),
            SinkSpec::Connect(None) => f.write_str("connect"),
            SinkSpec::Connect(Some(url)) => write!(f, "connect={url}"),
            SinkSpec::Save(path) => write!(f, "save={}", path.display()),
        }
    }
}

/// Opens the sink `spec` names. `app_id` names the application in the viewer.
///
/// `Off` always works. The others need the cargo feature `rerun`; without it they return
/// [`TelemetryError::RerunNotCompiled`].
pub fn open_sink(spec: &SinkSpec, app_id: &str) -> Result<Arc<dyn Telemetry>, TelemetryError> {
    match spec {
        SinkSpec::Off => Ok(Arc::new(NoopTelemetry)),
        #[cfg(feature = "rerun")]
        other => Ok(Arc::new(RerunTelemetry::open(other, app_id)?)),
        #[cfg(not(feature = "rerun"))]
        other => {
            let _ = app_id;
            Err(TelemetryError::RerunNotCompiled {
                spec: other.to_string(),
            })
        }
    }
}

/// Errors of the telemetry layer; messages say what to do.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TelemetryError {
    #[error("invalid --rerun value {given:?}: {reason}; valid forms: {SINK_SPEC_FORMS}")]
    InvalidSinkSpec { given: String, reason: String },

    #[error(
        "entity path {path:?} must start with one of world/, sensors/, models/, metrics/ and have no empty segment"
    )]
    InvalidEntity { path: String },

    #[error("event for {entity:?} has sim_time_s = {sim_time_s}; it must be finite and >= 0")]
    InvalidTime { entity: String, sim_time_s: f64 },

    #[error("event for {entity:?} has a payload of the wrong size: {detail}")]
    PayloadSize { entity: String, detail: String },

    #[error(
        "--rerun {spec} needs the Rerun sink, which this build does not include; rebuild with the cargo feature `rerun` of mantis-telemetry, or use --rerun off"
    )]
    RerunNotCompiled { spec: String },

    #[error(
        "no Rerun viewer is listening at {url} ({detail}); start one with `rerun --port {port}` (pip install rerun-sdk==0.36.3), use --rerun spawn, or --rerun save=FILE.rrd"
    )]
    NoViewer {
        url: String,
        port: u16,
        detail: String,
    },

    #[error("invalid Rerun URL {url:?}: {reason}; expected rerun+http://HOST:PORT/proxy")]
    InvalidUrl { url: String, reason: String },

    #[error(
        "could not start a Rerun viewer: {detail}; install it with `pip install rerun-sdk==0.36.3` (the `rerun` command must be on PATH or in MANTIS_VENV), or use --rerun save=FILE.rrd"
    )]
    SpawnFailed { detail: String },

    #[error("could not write Rerun recording {path}: {detail}")]
    Save { path: PathBuf, detail: String },

    #[error("Rerun sink error: {detail}")]
    Sink { detail: String },
}
