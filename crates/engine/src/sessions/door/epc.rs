//! Equilibrium point control (thesis eq. 4.57-4.59, after Jain and Kemp): every period the
//! Cartesian equilibrium point (CEP) of a compliant arm moves by `s` along the Jacobian of
//! the *learned* model at the handle's current configuration, plus a hook-keeping term: a
//! proportional controller on the wrist force that keeps the hook pressing the handle with
//! a few newtons across the direction of motion, so it does not slip off. The arm's servos
//! are soft springs towards the joint configuration of the CEP, so the mechanism, not the
//! controller, decides where the hand really goes; the model learns from where it went.

use mantis_articulation::{FittedModel, NoiseModel, Observation};
use nalgebra::Vector3;

/// The controller's settings; the defaults are the thesis's (s = 0.01 m, 5 N).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct EpcConfig {
    /// Length of the mechanism term per period, metres (eq. 4.58's `s`).
    pub step_m: f64,
    /// Force the hook keeps on the handle across the motion, newtons.
    pub hook_force_n: f64,
    /// Proportional gain of the hook term, metres per newton of force error.
    pub hook_gain_m_per_n: f64,
    /// Longest hook term per period, metres.
    pub max_hook_step_m: f64,
    /// The mechanism term yields to a handle's force against it from this force on, and
    /// fully at `yield_full_n`, newtons (see [`yield_to`]).
    pub yield_from_n: f64,
    pub yield_full_n: f64,
}

impl Default for EpcConfig {
    fn default() -> Self {
        EpcConfig {
            step_m: 0.01,
            hook_force_n: 5.0,
            hook_gain_m_per_n: 0.0015,
            max_hook_step_m: 0.004,
            yield_from_n: 15.0,
            yield_full_n: 36.0,
        }
    }
}

/// The unit direction that continues opening the mechanism from observation `now` (eq.
/// 4.59: the model's Jacobian ∂f/∂q at `now`'s configuration), signed so that it continues
/// the way the configuration has moved since `first`. `None` when the model does not move
/// (rigid) or has not moved along its configuration yet: the caller keeps its last
/// direction.
pub(crate) fn mechanism_direction(
    model: &FittedModel,
    first: &Observation,
    now: &Observation,
) -> Option<Vector3<f64>> {
    if model.dofs() == 0 {
        return None;
    }
    let noise: &NoiseModel = &model.noise;
    let q_first = model.model.inverse(first, noise);
    let q_now = model.model.inverse(now, noise);
    let dq = q_now[0] - q_first[0];
    if dq.abs() < 1e-9 {
        return None;
    }
    let j = model.model.jacobian(&q_now);
    let v = Vector3::new(j[0][0], j[0][1], j[0][2]) * dq.signum();
    v.try_normalize(1e-9)
}

/// The unit direction `from` turned towards the unit direction `to` by at most `max_rad`.
pub(crate) fn turn_towards(from: &Vector3<f64>, to: &Vector3<f64>, max_rad: f64) -> Vector3<f64> {
    let angle = from.dot(to).clamp(-1.0, 1.0).acos();
    if angle <= max_rad {
        return *to;
    }
    match from.cross(to).try_normalize(1e-12) {
        Some(axis) => {
            nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), max_rad)
                * from
        }
        None => *from,
    }
}

/// The direction the hook can push the handle with, made perpendicular to the motion: a J
/// hook presses a bar with its curl, towards the tool's −x; `None` when that direction is
/// nearly along the motion (then there is nothing to keep).
pub(crate) fn hook_contact_direction(
    motion: &Vector3<f64>,
    tool_x_world: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let c = -tool_x_world;
    (c - motion * motion.dot(&c)).try_normalize(0.2)
}

/// The hook-keeping term of eq. 4.57: how far to move the CEP along `contact` so that the
/// hook presses the handle with the configured force. `force_on_tool_n` is the force the
/// handle exerts on the hook (world frame); the hook presses the handle with its opposite.
pub(crate) fn hook_term(
    contact: &Vector3<f64>,
    force_on_tool_n: &Vector3<f64>,
    cfg: &EpcConfig,
) -> Vector3<f64> {
    let pressing_n = -force_on_tool_n.dot(contact);
    let v = contact * (cfg.hook_gain_m_per_n * (cfg.hook_force_n - pressing_n));
    v.cap_magnitude(cfg.max_hook_step_m)
}

/// The mechanism term's direction once the mechanism resists it: the part of `direction`
/// against the handle's force on the tool is taken out, in proportion as the force grows
/// from `yield_from_n` to `yield_full_n` (after Niemeyer and Slotine's door opening: a
/// joint's constraint force stands across its motion, so the way it can move lies across
/// the force). A model that has not seen its path curve yet (a flap's first 40° read as a
/// slide at the hook's noise) pulls the handle into its hinge; yielding lets the mechanism
/// turn the hand onto its arc, and the track then shows it. Not normalised: resisted head
/// on (a locked door), the step shrinks to nothing.
pub(crate) fn yield_to(
    direction: &Vector3<f64>,
    force_on_tool_n: &Vector3<f64>,
    cfg: &EpcConfig,
) -> Vector3<f64> {
    let force_n = force_on_tool_n.norm();
    if force_n <= cfg.yield_from_n || force_on_tool_n.dot(direction) >= 0.0 {
        return *direction;
    }
    let w = ((force_n - cfg.yield_from_n) / (cfg.yield_full_n - cfg.yield_from_n)).clamp(0.0, 1.0);
    let f = force_on_tool_n / force_n;
    direction - f * (f.dot(direction) * w)
}

/// Eq. 4.57-4.58: the next CEP from the last, the unit mechanism direction and the hook term.
pub(crate) fn next_cep(
    cep: &Vector3<f64>,
    direction: &Vector3<f64>,
    hook: &Vector3<f64>,
    cfg: &EpcConfig,
) -> Vector3<f64> {
    cep + direction * cfg.step_m + hook
}

#[cfg(test)]
mod tests {
    use mantis_articulation::{FitConfig, ModelKind, fit_and_select};

    use super::*;

    fn arc(radius_m: f64, angles_rad: impl Iterator<Item = f64>) -> Vec<Observation> {
        // A door hinged at the origin about +z, handle starting on +x, opening counter-clockwise.
        angles_rad
            .map(|a| {
                Observation::position(Vector3::new(radius_m * a.cos(), radius_m * a.sin(), 0.8))
            })
            .collect()
    }

    #[test]
    fn the_direction_is_the_learned_arcs_tangent_onwards() {
        let obs = arc(0.4, (0..25).map(|k| f64::from(k) * 0.03));
        let cfg = FitConfig {
            sigma_pos_m: 0.005,
            ..FitConfig::default()
        };
        let (model, _) = fit_and_select(&obs, &cfg).unwrap();
        assert_eq!(model.kind(), ModelKind::Revolute);
        let now = obs.last().unwrap();
        let d = mechanism_direction(&model, &obs[0], now).unwrap();
        let a = 24.0 * 0.03_f64;
        let tangent = Vector3::new(-a.sin(), a.cos(), 0.0);
        assert!(d.dot(&tangent) > 0.999, "{d} vs {tangent}");
        // Walked backwards, the same model says to go the other way.
        let back = mechanism_direction(&model, now, &obs[0]).unwrap();
        let t0 = Vector3::new(0.0, -1.0, 0.0);
        assert!(back.dot(&t0) > 0.999, "{back}");
    }

    #[test]
    fn a_drawer_is_pulled_along_its_axis_and_a_rigid_model_gives_no_direction() {
        let obs: Vec<Observation> = (0..20)
            .map(|k| Observation::position(Vector3::new(1.8 - 0.01 * f64::from(k), 0.2, 0.7)))
            .collect();
        let (model, _) = fit_and_select(&obs, &FitConfig::default()).unwrap();
        assert_eq!(model.kind(), ModelKind::Prismatic);
        let d = mechanism_direction(&model, &obs[0], &obs[19]).unwrap();
        assert!(d.dot(&-Vector3::x()) > 0.999, "{d}");
        let still = vec![Observation::position(Vector3::new(1.8, 0.2, 0.7)); 10];
        let (rigid, _) = fit_and_select(&still, &FitConfig::default()).unwrap();
        assert!(mechanism_direction(&rigid, &still[0], &still[9]).is_none());
    }

    #[test]
    fn the_hook_term_holds_five_newtons_and_is_bounded() {
        let cfg = EpcConfig::default();
        let contact = Vector3::y();
        // Not pressing: move towards the handle.
        let v = hook_term(&contact, &Vector3::zeros(), &cfg);
        assert!(v.y > 0.0 && v.x == 0.0);
        assert!((v.norm() - (cfg.hook_gain_m_per_n * 5.0).min(cfg.max_hook_step_m)).abs() < 1e-12);
        // Pressing exactly 5 N (the handle pushes the hook back with 5 N): stay.
        let v = hook_term(&contact, &Vector3::new(3.0, -5.0, 0.0), &cfg);
        assert!(v.norm() < 1e-12, "{v}");
        // Pressing 50 N: back off, at most the bound.
        let v = hook_term(&contact, &Vector3::new(0.0, -50.0, 0.0), &cfg);
        assert!(v.y < 0.0 && (v.norm() - cfg.max_hook_step_m).abs() < 1e-12);
        // The contact direction is made perpendicular to the motion.
        let c = hook_contact_direction(&Vector3::x(), &Vector3::new(0.5, -1.0, 0.0)).unwrap();
        assert!(c.dot(&Vector3::x()).abs() < 1e-12 && c.y > 0.99);
        assert!(hook_contact_direction(&Vector3::x(), &-Vector3::x()).is_none());
        let next = next_cep(&Vector3::zeros(), &Vector3::x(), &Vector3::zeros(), &cfg);
        assert!((next - Vector3::new(0.01, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn the_direction_turns_at_most_the_bound_per_period() {
        let x = Vector3::x();
        let near = Vector3::new(0.2_f64.cos(), 0.2_f64.sin(), 0.0);
        assert_eq!(turn_towards(&x, &near, 0.25), near);
        let far = Vector3::y();
        let t = turn_towards(&x, &far, 0.25);
        assert!((t.norm() - 1.0).abs() < 1e-12);
        assert!((t.dot(&x).acos() - 0.25).abs() < 1e-12, "{t}");
        assert!(t.y > 0.0 && t.z.abs() < 1e-12, "{t}");
        // Straight back: no plane to turn in, the direction stays.
        assert_eq!(turn_towards(&x, &-x, 0.25), x);
    }

    #[test]
    fn the_step_yields_to_a_mechanism_that_resists_it() {
        let cfg = EpcConfig::default();
        let pull = Vector3::x();
        // A light door, or one that pushes along: the model's way, unchanged.
        assert_eq!(yield_to(&pull, &Vector3::new(-10.0, 3.0, 0.0), &cfg), pull);
        assert_eq!(yield_to(&pull, &Vector3::new(40.0, 0.0, 0.0), &cfg), pull);
        // A hinge pulling back at 45° with the full force: the step runs across the force,
        // the way the handle can go, and keeps none of its part against it.
        let f = Vector3::new(-1.0, -1.0, 0.0).normalize() * cfg.yield_full_n;
        let d = yield_to(&pull, &f, &cfg);
        assert!(d.dot(&f).abs() < 1e-12, "{d}");
        assert!((d - Vector3::new(0.5, -0.5, 0.0)).norm() < 1e-12, "{d}");
        // Halfway between the thresholds, half of the part against the force is taken out.
        let f = Vector3::new(-1.0, 0.0, 0.0) * (0.5 * (cfg.yield_from_n + cfg.yield_full_n));
        assert!((yield_to(&pull, &f, &cfg) - pull * 0.5).norm() < 1e-12);
        // Head on at the full force (a locked door): nothing left to step.
        assert!(yield_to(&pull, &(-pull * 50.0), &cfg).norm() < 1e-12);
    }
}
