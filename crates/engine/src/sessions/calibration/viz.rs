//! What a calibration session shows (CONTRACT.md roots), in the world frame beside the
//! robot: under `models/<session>/body_schema/` the markers the camera saw (`observed`),
//! where the learned body schema puts every part for the current action (`predicted`, with
//! a sphere as large as the prediction's error so far), and the learned kinematic graph
//! (`graph/<parent>-<child>`: a line per edge, green while valid, red once flagged); under
//! `metrics/<session>/calibration/` the prediction error, the validity, and the models
//! sampled as time series.

use mantis_telemetry::{Layout, LayoutView, Shape, Telemetry, TelemetryEvent, ViewKind};
use nalgebra::Isometry3;

use crate::viz::segment;

const PREDICTED_RGBA: [f32; 4] = [0.2, 0.6, 1.0, 0.5];
const VALID_RGBA: [f32; 4] = [0.1, 0.8, 0.3, 1.0];
const FLAGGED_RGBA: [f32; 4] = [0.9, 0.15, 0.1, 1.0];

pub(super) fn models_path(session: &str, what: &str) -> String {
    format!("models/{}/body_schema/{what}", segment(session))
}

fn metrics_path(session: &str, what: &str) -> String {
    format!("metrics/{}/calibration/{what}", segment(session))
}

pub(super) fn show_layout(tel: &dyn Telemetry, session: &str) {
    let s = segment(session);
    let series = |name: &str, what: &str| LayoutView {
        kind: ViewKind::TimeSeries,
        name: name.to_owned(),
        contents: vec![format!("+ /{}", metrics_path(session, what))],
    };
    tel.show_layout(Layout {
        views: vec![
            LayoutView {
                kind: ViewKind::Spatial3D,
                name: "robot, observed markers and the learned body schema".to_owned(),
                contents: vec![
                    format!("+ /world/{s}/**"),
                    format!("- /world/{s}/world/floor"),
                    format!("+ /models/{s}/**"),
                ],
            },
            LayoutView {
                kind: ViewKind::TimeSeries,
                name: "prediction error of the end part: babbling, then the test (m)".to_owned(),
                contents: vec![
                    format!("+ /{}", metrics_path(session, "prediction_error_m")),
                    format!("+ /{}", metrics_path(session, "test_prediction_error_m")),
                ],
            },
            series("body schema valid (1) or not (0)", "valid"),
            series("local models sampled", "models_sampled"),
        ],
    });
}

/// One sample as the viewer shows it.
pub(super) struct Frame<'a> {
    pub sim_time_s: f64,
    pub parts: &'a [String],
    /// World poses of what the camera reported (None: not seen).
    pub world_from_observed: Vec<Option<Isometry3<f64>>>,
    /// World poses the learned schema predicts (None: not in the tree yet).
    pub world_from_predicted: Vec<Option<Isometry3<f64>>>,
    /// (parent, child, valid) of every edge.
    pub edges: Vec<(usize, usize, bool)>,
    pub prediction_error_m: Option<f64>,
    pub valid: bool,
    pub models_sampled: u32,
}

pub(super) fn log_frame(tel: &dyn Telemetry, session: &str, f: &Frame<'_>) {
    let t = f.sim_time_s;
    let points = |poses: &[Option<Isometry3<f64>>]| -> Vec<[f64; 3]> {
        poses
            .iter()
            .flatten()
            .map(|p| {
                let v = p.translation.vector;
                [v.x, v.y, v.z]
            })
            .collect()
    };
    tel.log(TelemetryEvent::Points {
        entity: models_path(session, "observed"),
        sim_time_s: t,
        points_m: points(&f.world_from_observed),
        radius_m: 0.015,
    });
    tel.log(TelemetryEvent::Points {
        entity: models_path(session, "predicted"),
        sim_time_s: t,
        points_m: points(&f.world_from_predicted),
        radius_m: 0.02,
    });
    // The end part's uncertainty: a sphere at its prediction, as large as its latest
    // prediction error (resized only when a new error is known, moved with every frame).
    if let Some(Some(end)) = f.world_from_predicted.last() {
        let v = end.translation.vector;
        tel.log(TelemetryEvent::Transform {
            entity: models_path(session, "uncertainty"),
            sim_time_s: t,
            translation_m: [v.x, v.y, v.z],
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        });
        if let Some(err) = f.prediction_error_m {
            tel.log(TelemetryEvent::primitive(
                models_path(session, "uncertainty/sphere"),
                Shape::Sphere {
                    radius_m: err.clamp(0.005, 0.5),
                },
                PREDICTED_RGBA,
            ));
        }
    }
    for &(a, b, valid) in &f.edges {
        let (Some(Some(pa)), Some(Some(pb))) =
            (f.world_from_predicted.get(a), f.world_from_predicted.get(b))
        else {
            continue;
        };
        let (va, vb) = (pa.translation.vector, pb.translation.vector);
        tel.log(TelemetryEvent::LineStrip {
            entity: models_path(
                session,
                &format!("graph/{}-{}", segment(&f.parts[a]), segment(&f.parts[b])),
            ),
            sim_time_s: t,
            points_m: vec![[va.x, va.y, va.z], [vb.x, vb.y, vb.z]],
            radius_m: 0.008,
            rgba: if valid { VALID_RGBA } else { FLAGGED_RGBA },
        });
    }
    if let Some(err) = f.prediction_error_m {
        scalar(tel, session, "prediction_error_m", t, err);
    }
    scalar(tel, session, "valid", t, f64::from(u8::from(f.valid)));
    scalar(
        tel,
        session,
        "models_sampled",
        t,
        f64::from(f.models_sampled),
    );
}

pub(super) fn scalar(tel: &dyn Telemetry, session: &str, what: &str, t: f64, value: f64) {
    tel.log(TelemetryEvent::Scalar {
        entity: metrics_path(session, what),
        sim_time_s: t,
        value,
    });
}
