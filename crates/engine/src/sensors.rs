//! A session's sensors beyond the joint state: a few readings per simulated second of the
//! cheap ones (force-torque, gripper, accelerometer, tactile summaries) for the console,
//! and on request (`StreamSensors`) full readings, camera and depth images included, to
//! the telemetry sink under `sensors/<session>/<sensor>/…` on the `sim_time` timeline.

use std::collections::HashSet;

use mantis_backends::api::{Image, ImageKind, RobotDescription, SensorKind, TactileArray};
use mantis_robot::Robot;
use mantis_telemetry::TelemetryEvent;

use crate::action::{SensorReading, SensorStreams};
use crate::error::EngineError;
use crate::session::{SessionCtx, SessionEnd, lock};
use crate::viz::segment;

/// How often the console's readings are refreshed, simulated seconds.
const READING_PERIOD_S: f64 = 0.2;
/// Highest stream rate, readings per simulated second (a 640x480 render costs ~10 ms).
pub(crate) const MAX_STREAM_RATE_HZ: f64 = 30.0;

/// The serde name of a sensor kind (`rgb_camera`, `tactile`, …).
pub(crate) fn kind_name(kind: SensorKind) -> &'static str {
    match kind {
        SensorKind::RgbCamera => "rgb_camera",
        SensorKind::DepthCamera => "depth_camera",
        SensorKind::Markers => "markers",
        SensorKind::ForceTorque => "force_torque",
        SensorKind::Tactile => "tactile",
        SensorKind::Gripper => "gripper",
        SensorKind::Accelerometer => "accelerometer",
    }
}

/// Marker observations need a noise model and a consumer (calibration); they are not a
/// stream of their own.
fn streamable(kind: SensorKind) -> bool {
    kind != SensorKind::Markers
}

/// Resolves `name` or `name:kind` entries against the robot's sensors.
pub(crate) fn resolve(
    d: &RobotDescription,
    requested: &[String],
    rate_hz: f64,
) -> Result<SensorStreams, EngineError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= MAX_STREAM_RATE_HZ) {
        return Err(EngineError::InvalidArgument {
            field: "rate_hz".into(),
            reason: format!(
                "{rate_hz} (must be in (0, {MAX_STREAM_RATE_HZ}] per simulated second)"
            ),
        });
    }
    let valid: Vec<String> = d
        .sensors
        .iter()
        .filter(|s| streamable(s.kind))
        .map(|s| format!("{}:{}", s.name, kind_name(s.kind)))
        .collect();
    let mut out: Vec<String> = Vec::new();
    for entry in requested {
        let (name, kind) = match entry.split_once(':') {
            Some((n, k)) => (n, Some(k)),
            None => (entry.as_str(), None),
        };
        let matched: Vec<String> = d
            .sensors
            .iter()
            .filter(|s| streamable(s.kind) && s.name == name)
            .filter(|s| kind.is_none_or(|k| k == kind_name(s.kind)))
            .map(|s| format!("{}:{}", s.name, kind_name(s.kind)))
            .collect();
        if matched.is_empty() {
            return Err(EngineError::InvalidArgument {
                field: "sensors".into(),
                reason: format!(
                    "no streamable sensor '{entry}' on {} (valid: {})",
                    d.robot,
                    valid.join(", ")
                ),
            });
        }
        for m in matched {
            if !out.contains(&m) {
                out.push(m);
            }
        }
    }
    Ok(SensorStreams {
        sensors: out,
        rate_hz,
    })
}

fn tactile_summary(a: &TactileArray) -> Vec<f64> {
    let total: f64 = a.force_n.iter().sum();
    let max = a.force_n.iter().copied().fold(0.0, f64::max);
    let active = a.force_n.iter().filter(|f| **f > 1e-3).count();
    vec![total, max, active as f64]
}

/// Per session: when readings and streams were last taken, and sensors that failed (each
/// failure is logged once, then that sensor is left alone).
pub(crate) struct SensorLogger {
    session: String,
    last_reading_s: f64,
    last_stream_s: f64,
    failed: HashSet<String>,
}

impl SensorLogger {
    pub fn new(session: &str) -> SensorLogger {
        SensorLogger {
            session: segment(session),
            last_reading_s: f64::NEG_INFINITY,
            last_stream_s: f64::NEG_INFINITY,
            failed: HashSet::new(),
        }
    }

    fn failed_once(&mut self, ctx: &SessionCtx, key: &str, e: impl std::fmt::Display) {
        if self.failed.insert(key.to_owned()) {
            ctx.log_line(format!("sensor {key}: {e}; no further readings from it"));
        }
    }

    /// Call after each step with the new simulated time.
    pub async fn tick(
        &mut self,
        ctx: &SessionCtx,
        robot: &dyn Robot,
        d: &RobotDescription,
        t_s: f64,
    ) -> Result<(), SessionEnd> {
        if t_s - self.last_reading_s >= READING_PERIOD_S * 0.99 {
            self.last_reading_s = t_s;
            let readings = self.readings(ctx, robot, d, t_s).await?;
            ctx.set_sensor_readings(readings);
        }
        let streams = lock(&ctx.streams).clone();
        if !streams.sensors.is_empty() && t_s - self.last_stream_s >= 0.99 / streams.rate_hz {
            self.last_stream_s = t_s;
            self.stream(ctx, robot, &streams, t_s).await?;
        }
        Ok(())
    }

    async fn readings(
        &mut self,
        ctx: &SessionCtx,
        robot: &dyn Robot,
        d: &RobotDescription,
        t_s: f64,
    ) -> Result<Vec<SensorReading>, SessionEnd> {
        let mut out = Vec::new();
        let mut tactile: Option<Vec<TactileArray>> = None;
        for s in &d.sensors {
            let key = format!("{}:{}", s.name, kind_name(s.kind));
            if self.failed.contains(&key) {
                continue;
            }
            let values = match s.kind {
                SensorKind::ForceTorque => robot.wrench(&s.name).wait_async().await.map(|w| {
                    let [fx, fy, fz] = w.force_n;
                    let [tx, ty, tz] = w.torque_nm;
                    vec![fx, fy, fz, tx, ty, tz]
                }),
                SensorKind::Gripper => robot
                    .gripper_state(&s.name)
                    .wait_async()
                    .await
                    .map(|g| vec![g.opening_m, g.velocity_m_s, g.force_n]),
                SensorKind::Accelerometer => robot
                    .accelerometer(&s.name)
                    .wait_async()
                    .await
                    .map(|a| a.to_vec()),
                SensorKind::Tactile => {
                    if tactile.is_none() {
                        match robot.tactile().wait_async().await {
                            Ok(t) => tactile = Some(t),
                            Err(e) => {
                                self.failed_once(ctx, &key, e);
                                continue;
                            }
                        }
                    }
                    match tactile.iter().flatten().find(|a| a.name == s.name) {
                        Some(a) => Ok(tactile_summary(a)),
                        None => continue,
                    }
                }
                SensorKind::RgbCamera | SensorKind::DepthCamera | SensorKind::Markers => continue,
            };
            match values {
                Ok(values) => out.push(SensorReading {
                    name: s.name.clone(),
                    kind: s.kind,
                    sim_time_s: t_s,
                    values,
                }),
                Err(e @ mantis_backends::BackendError::Diverged { .. }) => return Err(e.into()),
                Err(e) => self.failed_once(ctx, &key, e),
            }
        }
        Ok(out)
    }

    async fn stream(
        &mut self,
        ctx: &SessionCtx,
        robot: &dyn Robot,
        streams: &SensorStreams,
        t_s: f64,
    ) -> Result<(), SessionEnd> {
        let tel = ctx.telemetry.get();
        let root = format!("sensors/{}", self.session);
        let mut tactile: Option<Vec<TactileArray>> = None;
        for key in &streams.sensors {
            if self.failed.contains(key) {
                continue;
            }
            let Some((name, kind)) = key.split_once(':') else {
                continue;
            };
            let base = format!("{root}/{}", segment(name));
            let scalars = |suffixes: &[&str], values: &[f64]| {
                for (s, v) in suffixes.iter().zip(values) {
                    tel.log(TelemetryEvent::Scalar {
                        entity: format!("{base}/{s}"),
                        sim_time_s: t_s,
                        value: *v,
                    });
                }
            };
            let result: Result<(), mantis_backends::BackendError> = match kind {
                "rgb_camera" | "depth_camera" => {
                    let image_kind = if kind == "rgb_camera" {
                        ImageKind::Rgb
                    } else {
                        ImageKind::Depth
                    };
                    robot
                        .render(name, image_kind)
                        .wait_async()
                        .await
                        .map(|img| {
                            tel.log(match img {
                                Image::Rgb {
                                    width,
                                    height,
                                    data,
                                } => TelemetryEvent::ImageRgb {
                                    entity: format!("{base}/rgb"),
                                    sim_time_s: t_s,
                                    width,
                                    height,
                                    data,
                                },
                                Image::Depth {
                                    width,
                                    height,
                                    data_m,
                                } => TelemetryEvent::Depth {
                                    entity: format!("{base}/depth_m"),
                                    sim_time_s: t_s,
                                    width,
                                    height,
                                    data_m,
                                },
                            });
                        })
                }
                "tactile" => {
                    if tactile.is_none() {
                        tactile = Some(robot.tactile().wait_async().await.unwrap_or_default());
                    }
                    if let Some(a) = tactile.iter().flatten().find(|a| a.name == name) {
                        tel.log(TelemetryEvent::Tactile {
                            entity: format!("{base}/force_n"),
                            sim_time_s: t_s,
                            rows: a.rows,
                            cols: a.cols,
                            values: a.force_n.clone(),
                        });
                    }
                    Ok(())
                }
                "force_torque" => robot.wrench(name).wait_async().await.map(|w| {
                    scalars(&["force_x_n", "force_y_n", "force_z_n"], &w.force_n);
                    scalars(&["torque_x_nm", "torque_y_nm", "torque_z_nm"], &w.torque_nm);
                }),
                "gripper" => robot.gripper_state(name).wait_async().await.map(|g| {
                    scalars(
                        &["opening_m", "velocity_m_s", "force_n"],
                        &[g.opening_m, g.velocity_m_s, g.force_n],
                    );
                }),
                "accelerometer" => robot
                    .accelerometer(name)
                    .wait_async()
                    .await
                    .map(|a| scalars(&["x_m_s2", "y_m_s2", "z_m_s2"], &a)),
                _ => Ok(()),
            };
            match result {
                Ok(()) => {}
                Err(e @ mantis_backends::BackendError::Diverged { .. }) => return Err(e.into()),
                Err(e) => self.failed_once(ctx, key, e),
            }
        }
        Ok(())
    }
}
