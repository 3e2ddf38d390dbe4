//! Refinement of the parametric link models (prismatic, revolute, helical) by
//! Levenberg–Marquardt on the robustly weighted residuals, with analytic Jacobians.
//!
//! The objective is the data log-likelihood of the mixture model (eq. 4.13-4.15) with γ by EM.
//! Its gradient is that of the least-squares cost weighted by each observation's inlier
//! responsibility, so every iteration is an EM step: responsibilities at the current model,
//! then one damped Gauss–Newton step on the weighted residuals. A step is kept only when the
//! true mixture likelihood rises. Each observation's configuration q_i is eliminated by its
//! Schur complement and re-projected (eq. 4.29) after the step (variable projection), so the
//! step accounts for how the projections move with the model. The normal equations are
//! 12 × 12 fixed-size matrices; no allocation happens per observation.

use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

use crate::likelihood::{
    NoiseModel, em_outlier_ratio_with, gamma_log_prior_cost, mixture_ll_from_ratios,
    outlier_responsibility,
};
use crate::model::{LinkModel, Prismatic, Screw};
use crate::pose::{Observation, axis_angle, orthonormal_basis};

/// Largest parameter count (helical with orientation: 2 axis point, 2 axis direction,
/// 3 reference position, 3 reference orientation, 1 pitch).
const NP: usize = 11;
type Hess = SMatrix<f64, NP, NP>;
type Grad = SVector<f64, NP>;
type Jac = SMatrix<f64, 6, NP>;
type Res = SVector<f64, 6>;

/// Per-observation log ratios and projected configurations of one model.
#[derive(Default)]
struct Eval {
    a: Vec<f64>,
    q: Vec<f64>,
}

/// Data log-likelihood (mixture with EM γ, minus the γ prior) of `model`, and γ; fills `out`.
fn objective(
    model: &LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
    prior_w: f64,
    gamma0: f64,
    out: &mut Eval,
    ratios: &mut Vec<f64>,
) -> (f64, f64) {
    out.a.clear();
    out.q.clear();
    for z in obs {
        let r = model.residual(z, noise);
        out.a.push(noise.log_ratio(r.e_pos_m, r.e_rot_rad));
        out.q.push(r.q[0]);
    }
    // Warm-started: the likelihood is concave in γ, so the start only changes the iterations.
    let gamma = em_outlier_ratio_with(&out.a, gamma0, 30, ratios);
    let ll = mixture_ll_from_ratios(ratios, noise.outlier_ll(), gamma)
        - gamma_log_prior_cost(prior_w, gamma);
    let ll = if ll.is_finite() { ll } else { f64::MIN };
    (ll, gamma)
}

/// Residual `[(z_p − f_p)/σ_p, log(z_R·f_R⁻¹)/σ_r]` of one observation at configuration `q`,
/// its Jacobian in the model's local parameters and its derivative in q.
fn linearize(
    model: &LinkModel,
    z: &Observation,
    noise: &NoiseModel,
    q: f64,
    basis: &(Vector3<f64>, Vector3<f64>),
) -> (Res, Jac, Res) {
    let ip = 1.0 / noise.sigma_pos_m;
    let ir = 1.0 / noise.sigma_orient_rad;
    let (b1, b2) = basis;
    let mut r = Res::zeros();
    let mut j = Jac::zeros();
    let mut jq = Res::zeros();
    let rot = z.rotation.filter(|_| noise.with_rotation);
    let set_p = |j: &mut Jac, col: usize, v: &Vector3<f64>| {
        for k in 0..3 {
            j[(k, col)] = -v[k] * ip;
        }
    };
    match model {
        LinkModel::Prismatic(m) => {
            let p = m.origin.translation_m + m.axis * q;
            r.fixed_rows_mut::<3>(0)
                .copy_from(&((z.position_m - p) * ip));
            set_p(&mut j, 0, b1);
            set_p(&mut j, 1, b2);
            set_p(&mut j, 2, &(b1 * q));
            set_p(&mut j, 3, &(b2 * q));
            jq.fixed_rows_mut::<3>(0).copy_from(&(-m.axis * ip));
            if let Some(zr) = rot {
                let e = (zr * m.origin.rotation.inverse()).scaled_axis();
                r.fixed_rows_mut::<3>(3).copy_from(&(e * ir));
                for k in 0..3 {
                    j[(3 + k, 4 + k)] = -ir;
                }
            }
        }
        LinkModel::Revolute(s) | LinkModel::Helical(s) => {
            let u = s.axis;
            let rq = axis_angle(&u, q);
            let rm: Matrix3<f64> = rq.to_rotation_matrix().into_inner();
            let v = rm * (s.reference.translation_m - s.axis_point);
            let h = s.pitch_m_per_rad;
            let p = s.axis_point + v + u * (h * q);
            r.fixed_rows_mut::<3>(0)
                .copy_from(&((z.position_m - p) * ip));
            let id_minus_r = Matrix3::identity() - rm;
            set_p(&mut j, 0, &(id_minus_r * b1));
            set_p(&mut j, 1, &(id_minus_r * b2));
            // Tilting the axis towards b rotates the part by ω = sin q·b + (1 − cos q)·u×b
            // (the left Jacobian of SO(3) at q·u applied to q·b).
            let (sq, cq) = q.sin_cos();
            let w1 = b1 * sq + u.cross(b1) * (1.0 - cq);
            let w2 = b2 * sq + u.cross(b2) * (1.0 - cq);
            set_p(&mut j, 2, &(w1.cross(&v) + b1 * (h * q)));
            set_p(&mut j, 3, &(w2.cross(&v) + b2 * (h * q)));
            for c in 0..3 {
                set_p(&mut j, 4 + c, &rm.column(c).into_owned());
            }
            if matches!(model, LinkModel::Helical(_)) {
                set_p(&mut j, 10, &(u * q));
            }
            jq.fixed_rows_mut::<3>(0)
                .copy_from(&(-(u.cross(&v) + u * h) * ip));
            if let Some(zr) = rot {
                let rf = rq * s.reference.rotation;
                let e = (zr * rf.inverse()).scaled_axis();
                r.fixed_rows_mut::<3>(3).copy_from(&(e * ir));
                for k in 0..3 {
                    j[(3 + k, 2)] = -w1[k] * ir;
                    j[(3 + k, 3)] = -w2[k] * ir;
                    for c in 0..3 {
                        j[(3 + k, 7 + c)] = -rm[(k, c)] * ir;
                    }
                    jq[3 + k] = -u[k] * ir;
                }
            }
        }
        _ => {}
    }
    (r, j, jq)
}

/// The model moved by the local step `d` (same layout as [`linearize`]).
fn retract(
    model: &LinkModel,
    d: &Grad,
    basis: &(Vector3<f64>, Vector3<f64>),
    with_rotation: bool,
) -> LinkModel {
    let (b1, b2) = basis;
    let rot3 = |o: usize, r: &UnitQuaternion<f64>| {
        if with_rotation {
            UnitQuaternion::from_scaled_axis(Vector3::new(d[o], d[o + 1], d[o + 2])) * r
        } else {
            *r
        }
    };
    match model {
        LinkModel::Prismatic(m) => {
            let mut origin = m.origin;
            origin.translation_m += b1 * d[0] + b2 * d[1];
            origin.rotation = rot3(4, &m.origin.rotation);
            LinkModel::Prismatic(Prismatic {
                origin,
                axis: (m.axis + b1 * d[2] + b2 * d[3]).normalize(),
            })
        }
        LinkModel::Revolute(s) | LinkModel::Helical(s) => {
            let helical = matches!(model, LinkModel::Helical(_));
            let mut reference = s.reference;
            reference.translation_m += Vector3::new(d[4], d[5], d[6]);
            reference.rotation = rot3(7, &s.reference.rotation);
            let next = Screw {
                axis_point: s.axis_point + b1 * d[0] + b2 * d[1],
                axis: (s.axis + b1 * d[2] + b2 * d[3]).normalize(),
                reference,
                pitch_m_per_rad: if helical {
                    s.pitch_m_per_rad + d[10]
                } else {
                    s.pitch_m_per_rad
                },
            };
            if helical {
                LinkModel::Helical(next)
            } else {
                LinkModel::Revolute(next)
            }
        }
        other => other.clone(),
    }
}

fn axis_of(model: &LinkModel) -> Option<Vector3<f64>> {
    match model {
        LinkModel::Prismatic(m) => Some(m.axis),
        LinkModel::Revolute(s) | LinkModel::Helical(s) => Some(s.axis),
        _ => None,
    }
}

/// Levenberg–Marquardt refinement of a prismatic, revolute or helical model; other models
/// are returned unchanged. At most `max_iters` accepted steps; the result never has a lower
/// data likelihood than the start.
pub(crate) fn refine(
    model: LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
    prior_w: f64,
    max_iters: usize,
) -> LinkModel {
    refine_towards(model, obs, noise, prior_w, max_iters, None)
}

/// Below this estimated remaining gain (nats) the refinement stops: a twentieth of a nat is far
/// below the log n / 2 that one parameter costs in the BIC, so no selection can turn on it.
const REMAINING_GAIN_TOL: f64 = 0.05;

/// The likelihood still to be gained if the per-step gains keep shrinking geometrically at the
/// ratio of the last two (Aitken's estimate); `None` while they do not shrink clearly.
fn remaining_gain(prev: f64, last: f64) -> Option<f64> {
    let rho = last / prev;
    (rho > 0.0 && rho < 0.9).then(|| last * rho / (1.0 - rho))
}

/// [`refine`] of a second start that only matters if it ends above `target_ll` (the data
/// likelihood another start already reached): it is abandoned once its gains shrink
/// geometrically and even ten times their extrapolated remainder would leave it more than a
/// nat short.
pub(crate) fn refine_towards(
    model: LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
    prior_w: f64,
    max_iters: usize,
    target_ll: Option<f64>,
) -> LinkModel {
    if max_iters == 0 || obs.is_empty() {
        return model;
    }
    let Some(_) = axis_of(&model) else {
        return model;
    };
    let n = obs.len();
    let buffers = || Eval {
        a: Vec::with_capacity(n),
        q: Vec::with_capacity(n),
    };
    let (mut now, mut next) = (buffers(), buffers());
    let mut ratios = Vec::with_capacity(n);
    let mut cur = model;
    let (mut ll, mut gamma) = objective(&cur, obs, noise, prior_w, 0.5, &mut now, &mut ratios);
    let mut lambda = 1e-3;
    let mut last_gain = f64::NAN;
    // Rows of one observation's residual and parameter columns the model has.
    let rows = if noise.with_rotation { 6 } else { 3 };
    let cols = match cur {
        LinkModel::Prismatic(_) => 7,
        LinkModel::Revolute(_) => 10,
        _ => NP,
    };
    for _ in 0..max_iters {
        let basis = orthonormal_basis(&axis_of(&cur).expect("parametric"));
        let mut hess = Hess::zeros();
        let mut grad = Grad::zeros();
        for ((z, &ai), &qi) in obs.iter().zip(&now.a).zip(&now.q) {
            let w = 1.0 - outlier_responsibility(ai, gamma);
            if w < 1e-9 {
                continue;
            }
            let (mut r, mut j, jq) = linearize(&cur, z, noise, qi, &basis);
            let hqq = jq.norm_squared();
            if hqq > 1e-12 {
                // Eliminate q_i by projecting its direction out of the rows: with
                // P = I − j_q·j_qᵀ/h_qq, (PJ)ᵀ(PJ) = JᵀJ − b·bᵀ/h_qq and (PJ)ᵀ(Pr) = Jᵀr − b·g_q/h_qq,
                // b = Jᵀ·j_q (the Schur complement), at a quarter of the flops of forming both.
                let gq = jq.dot(&r) / hqq;
                for c in 0..cols {
                    let bc = (0..rows).map(|k| j[(k, c)] * jq[k]).sum::<f64>() / hqq;
                    for k in 0..rows {
                        j[(k, c)] -= jq[k] * bc;
                    }
                }
                for k in 0..rows {
                    r[k] -= jq[k] * gq;
                }
            }
            // Upper triangle only, over the rows and columns this model and track use.
            for a in 0..cols {
                let ja = j.column(a);
                grad[a] += w * (0..rows).map(|k| ja[k] * r[k]).sum::<f64>();
                for b in a..cols {
                    let jb = j.column(b);
                    hess[(a, b)] += w * (0..rows).map(|k| ja[k] * jb[k]).sum::<f64>();
                }
            }
        }
        for a in 0..cols {
            for b in a + 1..cols {
                hess[(b, a)] = hess[(a, b)];
            }
        }
        let trace = hess.trace().max(1e-300);
        let mut accepted = false;
        let mut converged = false;
        for _ in 0..10 {
            let mut damped = hess;
            let mut rhs = -grad;
            for i in 0..NP {
                if hess[(i, i)] <= 1e-14 * trace {
                    // A parameter this model or track does not use.
                    damped[(i, i)] = 1.0;
                    rhs[i] = 0.0;
                } else {
                    damped[(i, i)] += lambda * hess[(i, i)] + 1e-12 * trace;
                }
            }
            let Some(ch) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.solve(&rhs);
            let cand = retract(&cur, &step, &basis, noise.with_rotation);
            let (ll2, gamma2) =
                objective(&cand, obs, noise, prior_w, gamma, &mut next, &mut ratios);
            if ll2 > ll {
                // Below a hundredth of a nat the BIC cannot change its mind; on the slow,
                // linear tail (a hinge fitted to a line keeps growing its radius) the
                // extrapolated rest of the gains decides.
                let gain = ll2 - ll;
                let rest = remaining_gain(last_gain, gain);
                converged = gain < 1e-2 || rest.is_some_and(|r| r < REMAINING_GAIN_TOL);
                // A second start that cannot catch up is abandoned.
                if let (Some(t), Some(r)) = (target_ll, rest)
                    && ll2 + 10.0 * r.max(gain) + 1.0 < t
                {
                    converged = true;
                }
                last_gain = gain;
                cur = cand;
                ll = ll2;
                gamma = gamma2;
                std::mem::swap(&mut now, &mut next);
                lambda = (lambda * 0.2).max(1e-9);
                accepted = true;
                break;
            }
            lambda *= 8.0;
            if lambda > 1e8 {
                break;
            }
        }
        if !accepted || converged {
            break;
        }
    }
    cur
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::Pose;

    /// The analytic Jacobian columns match central differences of the residual through
    /// `retract` (at an observation on the model, where the orientation part is exact).
    fn check(model: &LinkModel) {
        let noise = NoiseModel::new(0.01, 0.05, true);
        let axis = axis_of(model).unwrap();
        let basis = orthonormal_basis(&axis);
        let q = 0.4;
        let mut z = Observation::pose(&model.forward(&[q]));
        z.position_m += Vector3::new(0.003, -0.002, 0.001);
        let (_, j, jq) = linearize(model, &z, &noise, q, &basis);
        let h = 1e-6;
        let res_at = |m: &LinkModel, q: f64| linearize(m, &z, &noise, q, &basis).0;
        for k in 0..NP {
            let mut d = Grad::zeros();
            d[k] = h;
            let plus = res_at(&retract(model, &d, &basis, true), q);
            d[k] = -h;
            let minus = res_at(&retract(model, &d, &basis, true), q);
            let fd = (plus - minus) / (2.0 * h);
            let err = (fd - j.column(k)).norm();
            assert!(
                err < 1e-4 * (1.0 + fd.norm()),
                "{:?} column {k}: {fd} vs {}",
                model.kind(),
                j.column(k)
            );
        }
        let fd = (res_at(model, q + h) - res_at(model, q - h)) / (2.0 * h);
        assert!(
            (fd - jq).norm() < 1e-4 * (1.0 + fd.norm()),
            "{:?} q: {fd} vs {jq}",
            model.kind()
        );
    }

    #[test]
    fn analytic_jacobians_match_finite_differences() {
        let rot = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5);
        let screw = Screw {
            axis_point: Vector3::new(0.2, -0.1, 0.3),
            axis: Vector3::new(0.1, 0.2, 1.0).normalize(),
            reference: Pose::new(Vector3::new(0.7, 0.1, 0.5), rot),
            pitch_m_per_rad: 0.0,
        };
        check(&LinkModel::Revolute(screw.clone()));
        check(&LinkModel::Helical(Screw {
            pitch_m_per_rad: 0.03,
            ..screw
        }));
        check(&LinkModel::Prismatic(Prismatic {
            origin: Pose::new(Vector3::new(0.4, 0.1, 0.7), rot),
            axis: Vector3::new(1.0, 0.2, 0.05).normalize(),
        }));
    }

    #[test]
    fn refinement_never_lowers_the_likelihood_and_recovers_a_perturbed_hinge() {
        use crate::synth::{SampleSpec, Truth, sample};
        use rand::SeedableRng;
        let t = Truth::standard("revolute").unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let obs = sample(&t, &SampleSpec::default(), &mut rng);
        let noise = NoiseModel::new(0.005, 1f64.to_radians(), true);
        let Truth::Revolute(truth) = t else { panic!() };
        let start = LinkModel::Revolute(Screw {
            axis_point: truth.axis_point + Vector3::new(0.03, -0.02, 0.0),
            axis: (truth.axis + Vector3::new(0.05, 0.0, 0.0)).normalize(),
            ..truth.clone()
        });
        let (mut e, mut ratios) = (Eval::default(), Vec::new());
        let w = 100f64.ln() / 0.05;
        let ll0 = objective(&start, &obs, &noise, w, 0.5, &mut e, &mut ratios).0;
        let fitted = refine(start, &obs, &noise, w, 15);
        let ll1 = objective(&fitted, &obs, &noise, w, 0.5, &mut e, &mut ratios).0;
        assert!(ll1 >= ll0, "{ll0} -> {ll1}");
        let LinkModel::Revolute(s) = fitted else {
            panic!()
        };
        assert!(s.axis.dot(&truth.axis) > 0.9999, "{}", s.axis);
        assert!(
            (s.radius_m() - truth.radius_m()).abs() < 0.003,
            "{}",
            s.radius_m()
        );
    }
}
