//! What a teaching session shows (CONTRACT.md roots), in the world frame beside the robot:
//! under `models/<session>/task/` the demonstrations' hand paths (`demos/<k>`), per
//! constraint the hand path it asks for in this trial's layout with its ±σ envelope
//! (`<constraint>/{mean,plus_sigma,minus_sigma}`, drawn thicker where the teacher enforced
//! it), the reproduction as it runs (`reproduction`) and the obstacles (`obstacles/<box>`);
//! under `metrics/<session>/teach/` each constraint's relevance over the task's time and
//! the hand's distance to the obstacle.

use mantis_teach::{ConstraintKind, Obstacle, Skill};
use mantis_telemetry::{Layout, LayoutView, Shape, Telemetry, TelemetryEvent, ViewKind};

use crate::viz::segment;

const DEMO_RGBA: [f32; 4] = [0.6, 0.6, 0.65, 0.8];
const MEAN_RGBA: [f32; 4] = [0.1, 0.5, 1.0, 1.0];
const SIGMA_RGBA: [f32; 4] = [0.1, 0.5, 1.0, 0.35];
const REPRO_RGBA: [f32; 4] = [0.1, 0.8, 0.3, 1.0];
const OBSTACLE_RGBA: [f32; 4] = [0.85, 0.2, 0.15, 0.8];

pub(super) fn models_path(session: &str, what: &str) -> String {
    format!("models/{}/task/{what}", segment(session))
}

fn metrics_path(session: &str, what: &str) -> String {
    format!("metrics/{}/teach/{what}", segment(session))
}

pub(super) fn show_layout(tel: &dyn Telemetry, session: &str) {
    let s = segment(session);
    tel.show_layout(Layout {
        views: vec![
            LayoutView {
                kind: ViewKind::Spatial3D,
                name: "robot, demonstrations, learned constraints and the reproduction".into(),
                contents: vec![
                    format!("+ /world/{s}/**"),
                    format!("- /world/{s}/world/floor"),
                    format!("+ /models/{s}/**"),
                ],
            },
            LayoutView {
                kind: ViewKind::TimeSeries,
                name: "constraint relevance over the task (1 = tightest)".into(),
                contents: vec![format!("+ /{}/**", metrics_path(session, "relevance"))],
            },
            LayoutView {
                kind: ViewKind::TimeSeries,
                name: "arm's distance to the obstacle (m)".into(),
                contents: vec![format!(
                    "+ /{}",
                    metrics_path(session, "obstacle_distance_m")
                )],
            },
        ],
    });
}

pub(super) fn log_demos(tel: &dyn Telemetry, session: &str, hands: &[Vec<[f64; 3]>]) {
    for (k, path) in hands.iter().enumerate() {
        tel.log(TelemetryEvent::LineStrip {
            entity: models_path(session, &format!("demos/{k}")),
            sim_time_s: 0.0,
            points_m: path.clone(),
            radius_m: 0.003,
            rgba: DEMO_RGBA,
        });
    }
}

/// Every object constraint's hand path in the trial's layout (object − mean), ±σ, and the
/// relevance curves.
pub(super) fn log_constraints(
    tel: &dyn Telemetry,
    session: &str,
    skill: &Skill,
    objects: &[(String, [f64; 3])],
    sim_time_s: f64,
) {
    let dt = skill.dt_s.max(0.05);
    let steps = (skill.duration_s / dt).ceil() as usize;
    for c in &skill.model.constraints {
        if c.kind != ConstraintKind::ObjectRelative {
            continue;
        }
        let Some((_, at)) = objects.iter().find(|(n, _)| *n == c.name) else {
            continue;
        };
        let (mut mean, mut plus, mut minus) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..=steps {
            let t = k as f64 * dt;
            let Ok(g) = c.gaussian_at(t, 1e-8) else {
                continue;
            };
            if g.mean.len() != 3 {
                continue;
            }
            let m = [0, 1, 2].map(|i| at[i] - g.mean[i]);
            let s = [0, 1, 2].map(|i| g.cov[(i, i)].max(0.0).sqrt());
            mean.push(m);
            plus.push([0, 1, 2].map(|i| m[i] + s[i]));
            minus.push([0, 1, 2].map(|i| m[i] - s[i]));
        }
        for (what, pts, rgba, r) in [
            ("mean", mean, MEAN_RGBA, 0.004),
            ("plus_sigma", plus, SIGMA_RGBA, 0.002),
            ("minus_sigma", minus, SIGMA_RGBA, 0.002),
        ] {
            tel.log(TelemetryEvent::LineStrip {
                entity: models_path(session, &format!("{}/{what}", segment(&c.name))),
                sim_time_s,
                points_m: pts,
                radius_m: r,
                rgba,
            });
        }
    }
    for k in 0..=steps {
        let t = k as f64 * dt;
        for (name, r) in skill.relevance(t) {
            tel.log(TelemetryEvent::Scalar {
                entity: metrics_path(session, &format!("relevance/{}", segment(&name))),
                sim_time_s: sim_time_s + t,
                value: r,
            });
        }
    }
}

pub(super) fn log_obstacles(tel: &dyn Telemetry, session: &str, obstacles: &[Obstacle]) {
    for o in obstacles {
        let entity = models_path(session, &format!("obstacles/{}", segment(&o.name)));
        tel.log(TelemetryEvent::Transform {
            entity: entity.clone(),
            sim_time_s: 0.0,
            translation_m: o.center_m,
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        });
        tel.log(TelemetryEvent::primitive(
            format!("{entity}/box"),
            Shape::Box {
                half_size_m: o.half_extents_m,
            },
            OBSTACLE_RGBA,
        ));
    }
}

pub(super) fn log_reproduction(
    tel: &dyn Telemetry,
    session: &str,
    sim_time_s: f64,
    path: &[[f64; 3]],
    obstacle_distance_m: Option<f64>,
) {
    tel.log(TelemetryEvent::LineStrip {
        entity: models_path(session, "reproduction"),
        sim_time_s,
        points_m: path.to_vec(),
        radius_m: 0.005,
        rgba: REPRO_RGBA,
    });
    if let Some(d) = obstacle_distance_m {
        tel.log(TelemetryEvent::Scalar {
            entity: metrics_path(session, "obstacle_distance_m"),
            sim_time_s,
            value: d,
        });
    }
}
