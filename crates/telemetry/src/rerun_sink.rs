//! The Rerun sink: turns [`TelemetryEvent`]s into Rerun archetypes on a
//! [`rerun::RecordingStream`] (file, running viewer, or a viewer this process starts).

use std::net::{TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use rerun::{RecordingStream, RecordingStreamBuilder};

use crate::{
    DEFAULT_CONNECT_URL, Gate, Layout, LayoutView, RejectPolicy, SIM_TIME_TIMELINE, Shape,
    SinkSpec, Telemetry, TelemetryError, TelemetryEvent, ViewKind,
};

/// How long `open` waits for a TCP answer from a viewer before saying none is listening.
const PROBE_TIMEOUT: Duration = Duration::from_millis(1500);
/// How long a spawned viewer may take to bind its port.
const SPAWN_BIND_TIMEOUT: Duration = Duration::from_secs(15);
/// Upper bound of [`Telemetry::flush`]; a stalled viewer must not stall the program.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(5);
/// Port the spawned viewer listens on (Rerun's default, so `rerun` users find it).
const SPAWN_PORT: u16 = 9876;

/// Streams telemetry to Rerun. Times go on the `sim_time` timeline (a duration in
/// seconds); the SDK adds the wall-clock `log_time` timeline itself.
///
/// [`Telemetry::log`] only validates the event and hands it to a bounded queue: one
/// worker thread converts events to Rerun archetypes and logs them, in order, so the
/// simulation thread never pays for serialisation and never blocks on a slow viewer. When
/// the queue is full the event is dropped and counted ([`Telemetry::dropped_events`]).
/// Dropping the sink drains the queue and closes the stream (an `.rrd` file is complete
/// when `drop` returns).
pub struct RerunTelemetry {
    rec: RecordingStream,
    tx: Option<mpsc::SyncSender<Command>>,
    worker: Option<std::thread::JoinHandle<()>>,
    gate: Gate,
    /// Where the stream goes, for error messages.
    target: String,
    shared: Arc<Shared>,
    overflowed: AtomicU64,
}

/// Events waiting for the worker; at 1 kHz of link transforms this is seconds of slack.
const QUEUE_CAPACITY: usize = 8192;

enum Command {
    Event(TelemetryEvent),
    Layout(Layout),
    Flush(mpsc::Sender<Result<(), String>>),
}

#[derive(Default)]
struct Shared {
    sink_errors: AtomicU64,
    last_sink_error: Mutex<Option<String>>,
}

impl Shared {
    fn record(&self, entity: &str, err: &rerun::RecordingStreamError) {
        self.sink_errors.fetch_add(1, Ordering::Relaxed);
        *self
            .last_sink_error
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(format!("{entity}: {err}"));
    }
}

impl RerunTelemetry {
    /// Opens the Rerun destination `spec` names. `SinkSpec::Off` gives a disabled stream
    /// (prefer [`crate::NoopTelemetry`], which is cheaper).
    pub fn open(spec: &SinkSpec, app_id: &str) -> Result<Self, TelemetryError> {
        let app = rerun::ApplicationId::try_new(app_id).map_err(|e| TelemetryError::Sink {
            detail: format!("invalid application id {app_id:?}: {e}"),
        })?;
        // A stray RERUN=off in the environment must not silently swallow an explicit --rerun.
        let builder = RecordingStreamBuilder::new(app).enabled(!matches!(spec, SinkSpec::Off));
        let (rec, target) = match spec {
            SinkSpec::Off => (RecordingStream::disabled(), "off".to_owned()),
            SinkSpec::Save(path) => {
                check_save_path(path)?;
                let rec = builder.save(path).map_err(|e| TelemetryError::Save {
                    path: path.clone(),
                    detail: e.to_string(),
                })?;
                (rec, format!("file {}", path.display()))
            }
            SinkSpec::Connect(url) => {
                let url = url.as_deref().unwrap_or(DEFAULT_CONNECT_URL);
                let (host, port) = parse_proxy_url(url)?;
                probe_viewer(url, &host, port)?;
                let rec =
                    builder
                        .connect_grpc_opts(url)
                        .map_err(|e| TelemetryError::InvalidUrl {
                            url: url.to_owned(),
                            reason: e.to_string(),
                        })?;
                (rec, format!("viewer at {url}"))
            }
            SinkSpec::Spawn => {
                let url = spawn_viewer()?;
                let rec = builder.connect_grpc_opts(url.as_str()).map_err(|e| {
                    TelemetryError::SpawnFailed {
                        detail: format!("could not connect to {url}: {e}"),
                    }
                })?;
                (rec, format!("spawned viewer at {url}"))
            }
        };
        Self::from_stream(rec, target)
    }

    /// Wraps a stream the caller configured itself (several sinks, a memory sink, ...).
    pub fn from_stream(
        rec: RecordingStream,
        target: impl Into<String>,
    ) -> Result<Self, TelemetryError> {
        let (tx, rx) = mpsc::sync_channel(QUEUE_CAPACITY);
        let shared = Arc::new(Shared::default());
        let worker = {
            let rec = rec.clone();
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("mantis-rerun".into())
                .spawn(move || run_worker(rec, rx, &shared))
                .map_err(|e| TelemetryError::Sink {
                    detail: format!("cannot start the logging thread: {e}"),
                })?
        };
        Ok(RerunTelemetry {
            rec,
            tx: Some(tx),
            worker: Some(worker),
            gate: Gate::new(RejectPolicy::DebugPanic),
            target: target.into(),
            shared,
            overflowed: AtomicU64::new(0),
        })
    }

    /// The underlying stream, for Rerun features this crate does not wrap (blueprints).
    /// Data logged here bypasses the queue, so it may overtake queued events.
    pub fn recording(&self) -> &RecordingStream {
        &self.rec
    }

    /// How many admitted events the SDK failed to serialise.
    pub fn sink_errors(&self) -> u64 {
        self.shared.sink_errors.load(Ordering::Relaxed)
    }
}

fn run_worker(rec: RecordingStream, rx: mpsc::Receiver<Command>, shared: &Shared) {
    for command in rx {
        match command {
            Command::Event(event) => {
                if let Err((entity, err)) = log_event(&rec, event) {
                    shared.record(&entity, &err);
                }
            }
            Command::Layout(layout) => {
                if let Err(err) = blueprint_of(&layout).send(
                    &rec,
                    rerun::blueprint::BlueprintActivation {
                        make_active: true,
                        make_default: true,
                    },
                ) {
                    shared.record("blueprint", &err);
                }
            }
            Command::Flush(reply) => {
                let result = rec
                    .flush_with_timeout(FLUSH_TIMEOUT)
                    .map_err(|e| e.to_string());
                let _ = reply.send(result);
            }
        }
    }
    // Last handle of the worker: dropping it flushes the batcher into the sink.
    drop(rec);
}

/// The Rerun blueprint of a layout: the first view on the left, the others stacked right.
fn blueprint_of(layout: &Layout) -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{ContainerLike, Horizontal, Spatial3DView, TimeSeriesView, Vertical};
    let view = |v: &LayoutView| -> ContainerLike {
        match v.kind {
            ViewKind::Spatial3D => Spatial3DView::new(v.name.as_str())
                .with_origin("/")
                .with_contents(v.contents.iter().map(String::as_str))
                .into(),
            ViewKind::TimeSeries => TimeSeriesView::new(v.name.as_str())
                .with_origin("/")
                .with_contents(v.contents.iter().map(String::as_str))
                .into(),
        }
    };
    let mut views = layout.views.iter().map(view);
    let root: ContainerLike = match views.next() {
        Some(first) => {
            let rest: Vec<ContainerLike> = views.collect();
            if rest.is_empty() {
                first
            } else {
                Horizontal::new([first, Vertical::new(rest).into()])
                    .with_column_shares([0.6, 0.4])
                    .into()
            }
        }
        None => Vertical::new(Vec::<ContainerLike>::new()).into(),
    };
    rerun::blueprint::Blueprint::new(root)
        .with_auto_layout(false)
        .with_auto_views(false)
}

fn log_event(
    rec: &RecordingStream,
    event: TelemetryEvent,
) -> Result<(), (String, rerun::RecordingStreamError)> {
    if let Some(t) = event.sim_time_s() {
        rec.set_duration_secs(SIM_TIME_TIMELINE, t);
    }
    let result = match &event {
        TelemetryEvent::Transform {
            entity,
            translation_m,
            rotation_xyzw,
            ..
        } => rec.log(
            entity.as_str(),
            &rerun::Transform3D::from_translation_rotation(
                f32x3(translation_m),
                rerun::Quaternion::from_xyzw(f32x4(rotation_xyzw)),
            ),
        ),
        TelemetryEvent::Primitive {
            entity,
            shape,
            rgba,
            local_translation_m,
            local_rotation_xyzw,
        } => log_primitive(
            rec,
            entity,
            shape,
            rgba,
            local_translation_m,
            local_rotation_xyzw,
        ),
        TelemetryEvent::Scalar { entity, value, .. } => {
            rec.log(entity.as_str(), &rerun::Scalars::single(*value))
        }
        TelemetryEvent::ImageRgb {
            entity,
            width,
            height,
            data,
            ..
        } => rec.log(
            entity.as_str(),
            &rerun::Image::from_rgb24(data.clone(), [*width as u32, *height as u32]),
        ),
        TelemetryEvent::Depth {
            entity,
            width,
            height,
            data_m,
            ..
        } => {
            let bytes: Vec<u8> = data_m.iter().flat_map(|d| d.to_le_bytes()).collect();
            rec.log(
                entity.as_str(),
                &rerun::DepthImage::from_data_type_and_bytes(
                    bytes,
                    [*width as u32, *height as u32],
                    rerun::ChannelDatatype::F32,
                )
                .with_meter(1.0),
            )
        }
        TelemetryEvent::Tactile {
            entity,
            rows,
            cols,
            values,
            ..
        } => {
            let data = rerun::TensorData::new(
                vec![*rows as u64, *cols as u64],
                rerun::TensorBuffer::F64(values.clone().into()),
            )
            .with_dim_names(["row", "col"]);
            rec.log(entity.as_str(), &rerun::Tensor::new(data))
        }
        TelemetryEvent::Points {
            entity,
            points_m,
            radius_m,
            ..
        } => rec.log(
            entity.as_str(),
            &rerun::Points3D::new(points_m.iter().map(f32x3)).with_radii([*radius_m]),
        ),
        TelemetryEvent::LineStrip {
            entity,
            points_m,
            radius_m,
            rgba,
            ..
        } => rec.log(
            entity.as_str(),
            &rerun::LineStrips3D::new([points_m.iter().map(f32x3).collect::<Vec<_>>()])
                .with_radii([*radius_m])
                .with_colors([to_color(rgba)]),
        ),
        TelemetryEvent::Text { entity, text, .. } => {
            rec.log(entity.as_str(), &rerun::TextLog::new(text.as_str()))
        }
    };
    result.map_err(|e| (event.entity().to_owned(), e))
}

impl Telemetry for RerunTelemetry {
    fn log(&self, event: TelemetryEvent) {
        if !self.gate.admit(&event) {
            return;
        }
        let Some(tx) = &self.tx else { return };
        // Full or gone: never block the producer; count instead.
        if tx.try_send(Command::Event(event)).is_err() {
            self.overflowed.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn show_layout(&self, layout: Layout) {
        let Some(tx) = &self.tx else { return };
        // Unlike an event, a layout is sent once and a recording without it opens on the
        // viewer's heuristics: it waits for room in a queue full of events rather than being
        // dropped (the worker only ever waits on the SDK, which does not block on I/O).
        if tx.send(Command::Layout(layout)).is_err() {
            self.overflowed.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn flush(&self) -> Result<(), TelemetryError> {
        let failed = |detail: String| TelemetryError::Sink {
            detail: format!("flushing to {} failed: {detail}", self.target),
        };
        let tx = self
            .tx
            .as_ref()
            .ok_or_else(|| failed("the sink is closed".into()))?;
        let (reply_tx, reply_rx) = mpsc::channel();
        // Blocking send: the worker only ever waits on the SDK, which does not block on I/O.
        tx.send(Command::Flush(reply_tx))
            .map_err(|_| failed("the logging thread is gone".into()))?;
        match reply_rx.recv_timeout(2 * FLUSH_TIMEOUT) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(failed(e)),
            Err(_) => return Err(failed(format!("no answer within {:?}", 2 * FLUSH_TIMEOUT))),
        }
        let last = self
            .shared
            .last_sink_error
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take();
        match last {
            Some(detail) => Err(TelemetryError::Sink {
                detail: format!(
                    "{} event(s) could not be logged so far; last: {detail}",
                    self.sink_errors()
                ),
            }),
            None => Ok(()),
        }
    }

    fn rejected_events(&self) -> u64 {
        self.gate.rejected()
    }

    fn dropped_events(&self) -> u64 {
        self.overflowed.load(Ordering::Relaxed)
    }
}

impl Drop for RerunTelemetry {
    fn drop(&mut self) {
        // Closing the queue ends the worker once it has logged everything queued.
        drop(self.tx.take());
        if let Some(worker) = self.worker.take() {
            let _ = worker.join();
        }
    }
}

impl std::fmt::Debug for RerunTelemetry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RerunTelemetry")
            .field("target", &self.target)
            .finish_non_exhaustive()
    }
}

fn log_primitive(
    rec: &RecordingStream,
    entity: &str,
    shape: &Shape,
    rgba: &[f32; 4],
    local_translation_m: &[f64; 3],
    local_rotation_xyzw: &[f64; 4],
) -> rerun::RecordingStreamResult<()> {
    let color = to_color(rgba);
    let center = f32x3(local_translation_m);
    let quat = rerun::Quaternion::from_xyzw(f32x4(local_rotation_xyzw));
    let solid = rerun::FillMode::Solid;
    match *shape {
        Shape::Box { half_size_m } => rec.log_static(
            entity,
            &rerun::Boxes3D::from_centers_and_half_sizes([center], [f32x3(&half_size_m)])
                .with_quaternions([quat])
                .with_colors([color])
                .with_fill_mode(solid),
        ),
        Shape::Plane {
            half_size_m: [hx, hy],
        } => rec.log_static(
            entity,
            &rerun::Boxes3D::from_centers_and_half_sizes([center], [[hx as f32, hy as f32, 0.0]])
                .with_quaternions([quat])
                .with_colors([color])
                .with_fill_mode(solid),
        ),
        Shape::Sphere { radius_m } => {
            let r = radius_m as f32;
            rec.log_static(
                entity,
                &rerun::Ellipsoids3D::from_centers_and_half_sizes([center], [[r, r, r]])
                    .with_quaternions([quat])
                    .with_colors([color])
                    .with_fill_mode(solid),
            )
        }
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => {
            // Rerun's capsule starts at its origin and runs to +z; ours is centred.
            let start = rotate(local_rotation_xyzw, [0.0, 0.0, -half_length_m]);
            let origin = [
                local_translation_m[0] + start[0],
                local_translation_m[1] + start[1],
                local_translation_m[2] + start[2],
            ];
            rec.log_static(
                entity,
                &rerun::Capsules3D::from_lengths_and_radii(
                    [(2.0 * half_length_m) as f32],
                    [radius_m as f32],
                )
                .with_translations([f32x3(&origin)])
                .with_quaternions([quat])
                .with_colors([color])
                .with_fill_mode(solid),
            )
        }
        Shape::Cylinder {
            radius_m,
            half_length_m,
        } => rec.log_static(
            entity,
            &rerun::Cylinders3D::from_lengths_and_radii(
                [(2.0 * half_length_m) as f32],
                [radius_m as f32],
            )
            .with_centers([center])
            .with_quaternions([quat])
            .with_colors([color])
            .with_fill_mode(solid),
        ),
    }
}

fn f32x3(v: &[f64; 3]) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

fn f32x4(v: &[f64; 4]) -> [f32; 4] {
    [v[0] as f32, v[1] as f32, v[2] as f32, v[3] as f32]
}

fn to_color(rgba: &[f32; 4]) -> rerun::Color {
    let c = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    rerun::Color::from_unmultiplied_rgba(c(rgba[0]), c(rgba[1]), c(rgba[2]), c(rgba[3]))
}

/// Rotates `v` by the (normalised) quaternion `q` = `[x, y, z, w]`.
fn rotate(q: &[f64; 4], v: [f64; 3]) -> [f64; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n == 0.0 || !n.is_finite() {
        return v;
    }
    let (x, y, z, w) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    // v' = v + 2w (u × v) + 2 u × (u × v), with u the vector part.
    let u = [x, y, z];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let uv = cross(u, v);
    let uuv = cross(u, uv);
    [
        v[0] + 2.0 * (w * uv[0] + uuv[0]),
        v[1] + 2.0 * (w * uv[1] + uuv[1]),
        v[2] + 2.0 * (w * uv[2] + uuv[2]),
    ]
}

fn check_save_path(path: &Path) -> Result<(), TelemetryError> {
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(TelemetryError::Save {
            path: path.to_owned(),
            detail: format!("folder {} does not exist", parent.display()),
        });
    }
    Ok(())
}

/// Host and port of a `rerun[+http|+https]://HOST[:PORT]/proxy` URL.
fn parse_proxy_url(url: &str) -> Result<(String, u16), TelemetryError> {
    let bad = |reason: &str| TelemetryError::InvalidUrl {
        url: url.to_owned(),
        reason: reason.to_owned(),
    };
    let (rest, default_port) = if let Some(r) = url.strip_prefix("rerun+https://") {
        (r, 443)
    } else if let Some(r) = url
        .strip_prefix("rerun+http://")
        .or_else(|| url.strip_prefix("rerun://"))
    {
        (r, SPAWN_PORT)
    } else {
        return Err(bad(
            "the scheme must be rerun+http://, rerun+https:// or rerun://",
        ));
    };
    let (authority, path) = rest.split_once('/').unwrap_or((rest, ""));
    if path.trim_end_matches('/') != "proxy" {
        return Err(bad("the path must be /proxy"));
    }
    let (host, port) = if let Some(h) = authority.strip_prefix('[') {
        // [IPv6]:port
        let (h, tail) = h
            .split_once(']')
            .ok_or_else(|| bad("unclosed [ in the host"))?;
        (h.to_owned(), tail.strip_prefix(':'))
    } else {
        match authority.rsplit_once(':') {
            Some((h, p)) => (h.to_owned(), Some(p)),
            None => (authority.to_owned(), None),
        }
    };
    if host.is_empty() {
        return Err(bad("the host is empty"));
    }
    let port = match port {
        Some(p) => p
            .parse::<u16>()
            .map_err(|_| bad("the port is not a number in 1..=65535"))?,
        None => default_port,
    };
    Ok((host, port))
}

/// Fails fast, and says so, when nothing accepts TCP connections at the viewer's address:
/// the SDK itself would only notice in a flush, seconds later.
fn probe_viewer(url: &str, host: &str, port: u16) -> Result<(), TelemetryError> {
    let no_viewer = |detail: String| TelemetryError::NoViewer {
        url: url.to_owned(),
        port,
        detail,
    };
    let addrs: Vec<_> = (host, port)
        .to_socket_addrs()
        .map_err(|e| no_viewer(format!("cannot resolve {host}: {e}")))?
        .collect();
    let mut last_err = None;
    for addr in &addrs {
        match TcpStream::connect_timeout(addr, PROBE_TIMEOUT) {
            Ok(_) => return Ok(()),
            Err(e) => last_err = Some(format!("{addr}: {e}")),
        }
    }
    Err(no_viewer(last_err.unwrap_or_else(|| {
        format!("{host} resolves to no address")
    })))
}

/// The `rerun` viewer binary to start: `MANTIS_RERUN_BIN`, else the one the project's
/// virtual environment ships (`MANTIS_VENV`, default `<workspace>/.venv`; the native
/// binary rather than the Python wrapper, so killing it stops the viewer), else `rerun`
/// on `PATH`.
pub fn rerun_cli_path() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("MANTIS_RERUN_BIN") {
        return Some(PathBuf::from(p));
    }
    let venv = std::env::var_os("MANTIS_VENV").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv"),
        PathBuf::from,
    );
    if let Some(p) = venv_rerun_cli(&venv) {
        return Some(p);
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("rerun"))
        .find(|p| p.is_file())
}

fn venv_rerun_cli(venv: &Path) -> Option<PathBuf> {
    let lib = std::fs::read_dir(venv.join("lib")).ok()?;
    lib.filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with("python"))
        .map(|e| e.path().join("site-packages/rerun_sdk/rerun_cli/rerun"))
        .find(|p| p.is_file())
}

/// Starts a viewer (or reuses one already on the default port) and returns its URL.
fn spawn_viewer() -> Result<String, TelemetryError> {
    let url = format!("rerun+http://127.0.0.1:{SPAWN_PORT}/proxy");
    let addr = std::net::SocketAddr::from(([127, 0, 0, 1], SPAWN_PORT));
    if TcpStream::connect_timeout(&addr, PROBE_TIMEOUT).is_ok() {
        return Ok(url);
    }
    #[cfg(all(unix, not(target_os = "macos")))]
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        return Err(TelemetryError::SpawnFailed {
            detail: "there is no graphical display (DISPLAY and WAYLAND_DISPLAY are unset); on a headless machine use --rerun save=FILE.rrd or start a viewer elsewhere and use --rerun connect=URL".to_owned(),
        });
    }
    let exe = rerun_cli_path().ok_or_else(|| TelemetryError::SpawnFailed {
        detail: "no `rerun` executable found (MANTIS_RERUN_BIN, the project venv, PATH)".to_owned(),
    })?;
    let opts = rerun::SpawnOptions {
        port: SPAWN_PORT,
        executable_path: Some(exe.to_string_lossy().into_owned()),
        // The SDK's own wait debug-asserts on a slow start; this module waits instead.
        wait_for_bind: false,
        hide_welcome_screen: true,
        ..Default::default()
    };
    let info = rerun::spawn(&opts).map_err(|e| TelemetryError::SpawnFailed {
        detail: format!("{}: {e}", exe.display()),
    })?;
    let addr = std::net::SocketAddr::from(([127, 0, 0, 1], info.port));
    let start = Instant::now();
    while start.elapsed() < SPAWN_BIND_TIMEOUT {
        if TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok() {
            return Ok(format!("rerun+http://127.0.0.1:{}/proxy", info.port));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Err(TelemetryError::SpawnFailed {
        detail: format!(
            "{} started but did not listen on port {} within {SPAWN_BIND_TIMEOUT:?}",
            exe.display(),
            info.port
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proxy_urls_parse() {
        assert_eq!(
            parse_proxy_url("rerun+http://127.0.0.1:9876/proxy").unwrap(),
            ("127.0.0.1".into(), 9876)
        );
        assert_eq!(
            parse_proxy_url("rerun+http://viewer.lan/proxy").unwrap(),
            ("viewer.lan".into(), 9876)
        );
        assert_eq!(
            parse_proxy_url("rerun+https://[::1]:4000/proxy").unwrap(),
            ("::1".into(), 4000)
        );
        for bad in [
            "http://x/proxy",
            "rerun+http://:9/proxy",
            "rerun+http://h:99999/proxy",
            "rerun+http://h:1/other",
        ] {
            assert!(
                matches!(parse_proxy_url(bad), Err(TelemetryError::InvalidUrl { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn rotation_of_capsule_offset() {
        // 90° about x maps -z to +y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let v = rotate(&[h, 0.0, 0.0, h], [0.0, 0.0, -1.0]);
        assert!(
            (v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12 && v[2].abs() < 1e-12,
            "{v:?}"
        );
    }
}
