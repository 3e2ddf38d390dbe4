//! What sessions tell the telemetry sink: the scene's static primitives once, then body
//! transforms and object joint states as the simulation advances (CONTRACT.md roots:
//! `world/<session>/<body>` for poses and geometry, `metrics/<session>/...` for scalar
//! series). Each session is its own subtree, so concurrent sessions never overwrite each
//! other's entities in one recording.

use mantis_backends::api::{GeomShape, Pose, RobotDescription, RobotState};
use mantis_telemetry::{Shape, Telemetry, TelemetryEvent};

/// A path segment that cannot break the entity hierarchy.
pub(crate) fn segment(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c == '/' || c.is_whitespace() {
                '_'
            } else {
                c
            }
        })
        .collect();
    if s.is_empty() { "_".to_owned() } else { s }
}

fn shape_of(shape: GeomShape, size_m: [f64; 3]) -> Option<Shape> {
    let [a, b, c] = size_m;
    Some(match shape {
        GeomShape::Box => Shape::Box {
            half_size_m: [a, b, c],
        },
        GeomShape::Sphere => Shape::Sphere { radius_m: a },
        GeomShape::Capsule => Shape::Capsule {
            radius_m: a,
            half_length_m: b,
        },
        GeomShape::Cylinder => Shape::Cylinder {
            radius_m: a,
            half_length_m: b,
        },
        // MuJoCo's zero plane size means "infinite": draw a generous floor instead.
        GeomShape::Plane => Shape::Plane {
            half_size_m: [if a > 0.0 { a } else { 5.0 }, if b > 0.0 { b } else { 5.0 }],
        },
        GeomShape::Mesh => return None,
    })
}

/// Every primitive of robot and scene, static, under `world/<session>/<body>/<geom>`.
pub(crate) fn log_geometry(tel: &dyn Telemetry, d: &RobotDescription, session: &str) {
    for (i, g) in d.geoms.iter().enumerate() {
        let Some(shape) = shape_of(g.shape, g.size_m) else {
            continue;
        };
        let name = if g.name.is_empty() {
            format!("geom_{i}")
        } else {
            segment(&g.name)
        };
        tel.log(TelemetryEvent::Primitive {
            entity: format!("world/{session}/{}/{}", segment(&g.body), name),
            shape,
            rgba: g.rgba,
            local_translation_m: g.body_from_geom.position_m,
            local_rotation_xyzw: g.body_from_geom.orientation_xyzw,
        });
    }
}

fn transform(entity: String, t: f64, p: &Pose) -> TelemetryEvent {
    TelemetryEvent::Transform {
        entity,
        sim_time_s: t,
        translation_m: p.position_m,
        rotation_xyzw: p.orientation_xyzw,
    }
}

/// Body transforms (`world/<session>/<body>`), tool frames (`world/<session>/tools/<arm>`),
/// object joint positions (`metrics/<session>/objects/<object>/q`) and the base pose
/// (`metrics/<session>/base/...`).
pub(crate) fn log_state(tel: &dyn Telemetry, state: &RobotState, session: &str) {
    let t = state.sim_time_s;
    for (body, pose) in &state.world_from_bodies {
        if body == "world" {
            continue;
        }
        tel.log(transform(
            format!("world/{session}/{}", segment(body)),
            t,
            pose,
        ));
    }
    for (arm, pose) in &state.world_from_ee {
        tel.log(transform(
            format!("world/{session}/tools/{}", segment(arm)),
            t,
            pose,
        ));
    }
    for o in &state.objects {
        tel.log(TelemetryEvent::Scalar {
            entity: format!("metrics/{session}/objects/{}/q", segment(&o.name)),
            sim_time_s: t,
            value: o.q,
        });
    }
    for (name, value) in [
        ("x_m", state.base.x_m),
        ("y_m", state.base.y_m),
        ("yaw_rad", state.base.yaw_rad),
    ] {
        tel.log(TelemetryEvent::Scalar {
            entity: format!("metrics/{session}/base/{name}"),
            sim_time_s: t,
            value,
        });
    }
}

/// Logs a state at most once per `period_s` of simulated time, and the static geometry
/// again whenever the engine's sink changed.
pub(crate) struct StateLogger {
    session: String,
    period_s: f64,
    last_sim_s: f64,
    epoch: Option<u64>,
}

impl StateLogger {
    pub fn new(period_s: f64, session: &str) -> StateLogger {
        StateLogger {
            session: segment(session),
            period_s,
            last_sim_s: f64::NEG_INFINITY,
            epoch: None,
        }
    }

    pub fn maybe_log(
        &mut self,
        slot: &crate::session::TelemetrySlot,
        d: &RobotDescription,
        state: &RobotState,
        force: bool,
        next_step_s: f64,
    ) {
        let epoch = slot.epoch();
        let tel = slot.get();
        if self.epoch != Some(epoch) {
            log_geometry(tel.as_ref(), d, &self.session);
            self.epoch = Some(epoch);
            self.last_sim_s = f64::NEG_INFINITY;
        }
        // Log now if waiting for the next step (about `next_step_s`) would leave a gap
        // longer than the period: the gaps stay within the period whatever the step size.
        let since_s = state.sim_time_s - self.last_sim_s;
        if force || since_s + next_step_s > self.period_s * 1.0001 {
            log_state(tel.as_ref(), state, &self.session);
            self.last_sim_s = state.sim_time_s;
        }
    }
}
