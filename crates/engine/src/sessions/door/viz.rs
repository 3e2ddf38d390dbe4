//! What a door session shows (CONTRACT.md roots): under `models/<session>/door/<object>/`
//! the hand's trajectory, the equilibrium points, the learned model over the configurations
//! seen (`model`: an arc or a line), its predicted continuation (`prediction`) and its axis;
//! under `metrics/<session>/door/<object>/` the force on the hand, the opening the model
//! says, and every candidate's BIC (`bic/<model>`) as time series.

use mantis_articulation::{ModelKind, Observation};
use mantis_telemetry::{Layout, LayoutView, Telemetry, TelemetryEvent, ViewKind};
use nalgebra::Vector3;

use super::learn::Learned;
use crate::viz::segment;

const MODEL_RGBA: [f32; 4] = [0.1, 0.8, 0.3, 1.0];
const PREDICTION_RGBA: [f32; 4] = [0.95, 0.75, 0.1, 1.0];
const AXIS_RGBA: [f32; 4] = [0.9, 0.2, 0.2, 1.0];
/// Samples of a drawn model curve.
const CURVE_POINTS: usize = 40;
/// How far the prediction runs past the configurations seen (radians, metres, latent units
/// as a share of the range seen).
const PREDICT_RAD: f64 = 0.6;
const PREDICT_M: f64 = 0.2;

fn models_path(session: &str, object: &str, what: &str) -> String {
    format!(
        "models/{}/door/{}/{what}",
        segment(session),
        segment(object)
    )
}

fn metrics_path(session: &str, object: &str, what: &str) -> String {
    format!(
        "metrics/{}/door/{}/{what}",
        segment(session),
        segment(object)
    )
}

fn xyz(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The viewer's layout while `object` is opened: the robot and the mechanism with the
/// learned model (the floor left out, so the view frames the robot and the furniture), and
/// the opening, every candidate's BIC and the force as titled plots.
pub(super) fn show_layout(tel: &dyn Telemetry, session: &str, object: &str) {
    let s = segment(session);
    let series = |name: &str, what: &str| LayoutView {
        kind: ViewKind::TimeSeries,
        name: name.to_owned(),
        contents: vec![format!("+ /{}", metrics_path(session, object, what))],
    };
    tel.show_layout(Layout {
        views: vec![
            LayoutView {
                kind: ViewKind::Spatial3D,
                name: format!("{object}: robot, mechanism and learned model"),
                contents: vec![
                    format!("+ /world/{s}/**"),
                    format!("- /world/{s}/world/floor"),
                    format!("+ /models/{s}/**"),
                ],
            },
            series("opening (the model's configuration range)", "opening"),
            series("BIC of each candidate", "bic/**"),
            series("force on the hand (N)", "force_n"),
        ],
    });
}

pub(super) fn log_force(tel: &dyn Telemetry, session: &str, object: &str, t_s: f64, force_n: f64) {
    tel.log(TelemetryEvent::Scalar {
        entity: metrics_path(session, object, "force_n"),
        sim_time_s: t_s,
        value: force_n,
    });
}

/// The model's curve from configuration `a` to `b` (world).
fn curve(l: &Learned, a: f64, b: f64) -> Vec<[f64; 3]> {
    (0..CURVE_POINTS)
        .map(|k| {
            let q = a + (b - a) * k as f64 / (CURVE_POINTS - 1) as f64;
            xyz(&(l.model.model.forward(&[q]).translation_m + l.origin_m))
        })
        .collect()
}

fn strip(entity: String, t_s: f64, points_m: Vec<[f64; 3]>, rgba: [f32; 4]) -> TelemetryEvent {
    TelemetryEvent::LineStrip {
        entity,
        sim_time_s: t_s,
        points_m,
        radius_m: 0.006,
        rgba,
    }
}

/// The current model, its continuation, its axis, the BICs and the trajectory.
pub(super) fn log_model(
    tel: &dyn Telemetry,
    session: &str,
    object: &str,
    t_s: f64,
    l: &Learned,
    track: &[Observation],
) {
    for c in &l.report.candidates {
        if let Some(bic) = c.bic.filter(|b| b.is_finite()) {
            tel.log(TelemetryEvent::Scalar {
                entity: metrics_path(session, object, &format!("bic/{}", c.model)),
                sim_time_s: t_s,
                value: bic,
            });
        }
    }
    tel.log(TelemetryEvent::Points {
        entity: models_path(session, object, "trajectory"),
        sim_time_s: t_s,
        points_m: track.iter().map(|o| xyz(&o.position_m)).collect(),
        radius_m: 0.008,
    });
    if l.model.dofs() == 0 {
        return;
    }
    let Some(&[lo, hi]) = l.model.config_range.first() else {
        return;
    };
    // The side the trajectory went: the configuration of its last point.
    let q_last = track.last().map_or(hi, |o| {
        l.model.model.inverse(&l.aligned(o), &l.model.noise)[0]
    });
    let (from, to) = if (q_last - lo).abs() < (q_last - hi).abs() {
        (hi, lo)
    } else {
        (lo, hi)
    };
    let ahead = match l.model.kind() {
        ModelKind::Revolute | ModelKind::Helical => PREDICT_RAD,
        ModelKind::Prismatic => PREDICT_M,
        ModelKind::Gp | ModelKind::Rigid => 0.5 * (hi - lo).abs(),
    } * (to - from).signum();
    tel.log(strip(
        models_path(session, object, "model"),
        t_s,
        curve(l, from, to),
        MODEL_RGBA,
    ));
    tel.log(strip(
        models_path(session, object, "prediction"),
        t_s,
        curve(l, to, to + ahead),
        PREDICTION_RGBA,
    ));
    let opening = (to - from).abs();
    tel.log(TelemetryEvent::Scalar {
        entity: metrics_path(session, object, "opening"),
        sim_time_s: t_s,
        value: opening,
    });
    if let mantis_articulation::ModelParams::Revolute {
        axis_point,
        axis_dir,
        ..
    } = l.report.params
    {
        let (p, d) = (Vector3::from(axis_point), Vector3::from(axis_dir));
        tel.log(strip(
            models_path(session, object, "axis"),
            t_s,
            vec![xyz(&(p - d * 0.6)), xyz(&(p + d * 0.6))],
            AXIS_RGBA,
        ));
    }
}

/// The equilibrium points so far.
pub(super) fn log_cep(
    tel: &dyn Telemetry,
    session: &str,
    object: &str,
    t_s: f64,
    cep: &[[f64; 3]],
) {
    tel.log(TelemetryEvent::Points {
        entity: models_path(session, object, "equilibrium_points"),
        sim_time_s: t_s,
        points_m: cep.to_vec(),
        radius_m: 0.005,
    });
}

/// The whole trajectory and equilibrium points at the end of a pulling.
pub(super) fn log_trail(
    tel: &dyn Telemetry,
    session: &str,
    object: &str,
    t_s: f64,
    track: &[Observation],
    cep: &[[f64; 3]],
) {
    tel.log(TelemetryEvent::Points {
        entity: models_path(session, object, "trajectory"),
        sim_time_s: t_s,
        points_m: track.iter().map(|o| xyz(&o.position_m)).collect(),
        radius_m: 0.008,
    });
    log_cep(tel, session, object, t_s, cep);
}
