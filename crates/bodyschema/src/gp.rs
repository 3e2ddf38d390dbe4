//! The regressor of a local model: Gaussian-process regression of the 12 entries of
//! `z_ij = y_i⁻¹ y_j` from the model's action subset Q (sec. 3.2.1).
//!
//! The kernel is the product, over the actions of Q, of a first-order periodic kernel:
//! `k(q, q') = Π_a (1 + cos(q_a − q'_a))`. Since `1 + cos(q − q') = [1, cos q, sin q] ·
//! [1, cos q', sin q']`, this GP is exactly Bayesian linear regression on the tensor-product
//! basis `⊗_a [1, cos q_a, sin q_a]` (3^k functions), which is the function space of every
//! chain of revolute joints: each entry of `Δ_ij(Q)` is multi-affine in the cosines and sines
//! of its joint angles. The thesis uses a squared-exponential kernel on the raw angles; this
//! kernel is periodic, reaches the noise floor with a handful of samples, and lets everything
//! be computed in weight space (`O(n·9^k)` instead of `O(n³)`), which keeps the structure
//! search over hundreds of candidate models fast. Prismatic actions over a small range are
//! approximated well by the `sin` term but not exactly.
//!
//! The rotation entries and the translation entries share the basis but each group has its
//! own noise level, chosen from a grid by the marginal likelihood (so noise-free data get a
//! tiny one), and its own prior scale. Leave-one-out predictions come in closed form from the
//! hat matrix, `r_{-i} = r_i / (1 − h_ii)`, so a model's likelihood is always judged on
//! samples it was not trained on.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Isometry3};
use serde::{Deserialize, Serialize};

use crate::pose::{Entries, from_entries};

/// Number of basis functions of a model on `k` actions.
pub(crate) fn basis_len(k: usize) -> usize {
    3usize.pow(k as u32)
}

/// `⊗_a [1, cos q_a, sin q_a]` for the values of the model's actions, written into `out`
/// (length `3^k`); index digits in base 3, the first action the least significant.
pub(crate) fn basis(q_sub: &[f64], out: &mut [f64]) {
    out[0] = 1.0;
    let mut len = 1;
    for &q in q_sub {
        let (s, c) = q.sin_cos();
        for i in 0..len {
            let v = out[i];
            out[len + i] = v * c;
            out[2 * len + i] = v * s;
        }
        len *= 3;
    }
}

/// Which covariance function local models use.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Kernel {
    /// `Π_a (1 + cos(q_a − q'_a))`, computed in weight space (the default).
    #[default]
    Periodic,
    /// The thesis's kernel, `σ_f² exp(−|q − q'|² / 2ℓ²)` on the raw action values with a
    /// constant mean, the length scale chosen from `length_scales_rad` by the marginal
    /// likelihood. Function space: `O(n³)` per model, for comparison on small robots.
    SquaredExponential { length_scales_rad: Vec<f64> },
}

impl Kernel {
    /// The squared-exponential kernel with a grid of length scales.
    pub fn squared_exponential() -> Self {
        Self::SquaredExponential {
            length_scales_rad: vec![0.5, 1.0, 2.0, 4.0],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum Form {
    /// Posterior mean weights, one row of 12 entries per basis function.
    Basis { weights: Vec<[f64; 12]> },
    /// Training inputs, `K⁻¹ (y − mean)`, the mean, and per group (rotation, translation) the
    /// length scale and signal variance.
    SquaredExponential {
        inputs: Vec<Vec<f64>>,
        alpha: Vec<[f64; 12]>,
        mean: [f64; 12],
        length_rad: [f64; 2],
        signal_var: [f64; 2],
    },
}

/// A trained regressor of the 12 entries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpModel {
    form: Form,
    /// Number of actions it reads.
    k: usize,
    /// Noise standard deviation chosen for the rotation entries and the translation entries
    /// (m).
    noise_rot: f64,
    noise_pos_m: f64,
    /// Samples it was trained on.
    n_train: usize,
}

impl GpModel {
    /// Number of action signals the model reads.
    pub fn complexity(&self) -> usize {
        self.k
    }

    pub fn n_train(&self) -> usize {
        self.n_train
    }

    /// Chosen noise standard deviations (rotation entries, translation entries in m).
    pub fn noise(&self) -> (f64, f64) {
        (self.noise_rot, self.noise_pos_m)
    }

    pub(crate) fn predict_entries(&self, q_sub: &[f64]) -> Entries {
        let mut e = [0.0; 12];
        match &self.form {
            Form::Basis { weights } => {
                let mut phi = [0.0; 81];
                let p = weights.len();
                basis(q_sub, &mut phi[..p]);
                for (w, &f) in weights.iter().zip(&phi[..p]) {
                    for (ei, wi) in e.iter_mut().zip(w) {
                        *ei += f * wi;
                    }
                }
            }
            Form::SquaredExponential {
                inputs,
                alpha,
                mean,
                length_rad,
                signal_var,
            } => {
                e = *mean;
                for (x, a) in inputs.iter().zip(alpha) {
                    let d2: f64 = x.iter().zip(q_sub).map(|(u, v)| (u - v).powi(2)).sum();
                    for (g, range) in GROUPS.iter().enumerate() {
                        let kv = signal_var[g] * (-0.5 * d2 / length_rad[g].powi(2)).exp();
                        for c in range.clone() {
                            e[c] += kv * a[c];
                        }
                    }
                }
            }
        }
        e
    }

    /// `parent_from_child` at the values of the model's actions (in the model's order);
    /// `None` if the prediction is not finite.
    pub fn predict(&self, q_sub: &[f64]) -> Option<Isometry3<f64>> {
        from_entries(&self.predict_entries(q_sub))
    }
}

/// The rotation entries and the translation entries.
const GROUPS: [std::ops::Range<usize>; 2] = [0..9, 9..12];

/// Noise scales and priors a fit starts from.
pub(crate) struct FitSpec<'a> {
    /// Expected noise std of one rotation-matrix entry and one translation entry (m).
    pub rot: f64,
    pub pos_m: f64,
    /// Candidate multiples of those.
    pub factors: &'a [f64],
}

/// A fit on the rows of `phi` selected by `mask`: the model, and for every row a held-out
/// prediction (leave-one-out for rows in the mask, the plain prediction for the others).
pub(crate) struct Fitted {
    pub model: GpModel,
    pub held_out: Vec<Entries>,
}

/// Trains on the masked rows of `phi` (n × p) and `targets`. `None` if fewer than two rows
/// are masked or the normal equations are singular.
pub(crate) fn fit(
    phi: &DMatrix<f64>,
    targets: &[Entries],
    mask: &[bool],
    spec: &FitSpec<'_>,
) -> Option<Fitted> {
    let n = phi.nrows();
    let p = phi.ncols();
    let rows: Vec<usize> = (0..n).filter(|&i| mask[i]).collect();
    if rows.len() < 2 {
        return None;
    }
    let m = rows.len();
    let sub = DMatrix::from_fn(m, p, |r, c| phi[(rows[r], c)]);
    let gram = sub.transpose() * &sub;
    let y = DMatrix::from_fn(m, 12, |r, c| targets[rows[r]][c]);
    let b = sub.transpose() * &y; // p × 12

    // Prior variance of each weight: rotation entries are at most 1 in size; translations
    // are scaled by the data.
    let mean_sq_t = rows
        .iter()
        .map(|&i| targets[i][9..].iter().map(|v| v * v).sum::<f64>() / 3.0)
        .sum::<f64>()
        / m as f64;
    let prior_var = [1.0, mean_sq_t + 0.01];
    let groups = GROUPS;
    let base_noise = [spec.rot, spec.pos_m];

    let mut weights = vec![[0.0; 12]; p];
    let mut chosen = [0.0; 2];
    let mut hat_diag_by_group: [Vec<f64>; 2] = [vec![0.0; m], vec![0.0; m]];
    for g in 0..2 {
        let mut best: Option<(f64, f64, Cholesky<f64, Dyn>)> = None;
        for &factor in spec.factors {
            let s2 = (factor * base_noise[g]).powi(2);
            let lambda = s2 / prior_var[g];
            let mut a = gram.clone();
            for d in 0..p {
                a[(d, d)] += lambda;
            }
            let Some(chol) = a.cholesky() else { continue };
            let log_det_a: f64 = chol.l_dirty().diagonal().iter().map(|v| 2.0 * v.ln()).sum();
            let mut log_ml = 0.0;
            for c in groups[g].clone() {
                let bc = b.column(c).into_owned();
                let yy = y.column(c).norm_squared();
                let quad = (yy - bc.dot(&chol.solve(&bc))) / s2;
                log_ml -= 0.5 * quad;
            }
            let outputs = groups[g].len() as f64;
            log_ml -= 0.5
                * outputs
                * (m as f64 * s2.ln() + p as f64 * (prior_var[g] / s2).ln() + log_det_a);
            if log_ml.is_finite() && best.as_ref().is_none_or(|(l, _, _)| log_ml > *l) {
                best = Some((log_ml, factor * base_noise[g], chol));
            }
        }
        let (_, noise, chol) = best?;
        chosen[g] = noise;
        for c in groups[g].clone() {
            let w: DVector<f64> = chol.solve(&b.column(c).into_owned());
            for d in 0..p {
                weights[d][c] = w[d];
            }
        }
        // Diagonal of the hat matrix for the leave-one-out residuals.
        let inv = chol.inverse();
        for (r, h) in hat_diag_by_group[g].iter_mut().enumerate() {
            let row = sub.row(r);
            *h = (row * &inv * row.transpose())[(0, 0)];
        }
    }
    let k = {
        let mut k = 0;
        while basis_len(k) < p {
            k += 1;
        }
        k
    };
    let model = GpModel {
        form: Form::Basis { weights },
        k,
        noise_rot: chosen[0],
        noise_pos_m: chosen[1],
        n_train: m,
    };
    let Form::Basis { weights } = &model.form else {
        unreachable!("built above")
    };
    let mut held_out = Vec::with_capacity(n);
    let mut in_mask = 0;
    for i in 0..n {
        let mut e = [0.0; 12];
        for (d, w) in weights.iter().enumerate() {
            let f = phi[(i, d)];
            for (ei, wi) in e.iter_mut().zip(w) {
                *ei += f * wi;
            }
        }
        if mask[i] {
            for (g, range) in groups.iter().enumerate() {
                let h = hat_diag_by_group[g][in_mask].min(1.0 - 1e-9);
                for c in range.clone() {
                    // y − r/(1−h) with r = y − ŷ.
                    let y_i = targets[i][c];
                    e[c] = y_i - (y_i - e[c]) / (1.0 - h);
                }
            }
            in_mask += 1;
        }
        held_out.push(e);
    }
    Some(Fitted { model, held_out })
}

/// The squared-exponential GP of the thesis on the masked rows of `inputs` (each the values
/// of the model's actions); the same contract as [`fit`]. Leave-one-out predictions are
/// `y_i − [K⁻¹y]_i / [K⁻¹]_ii`.
pub(crate) fn fit_squared_exponential(
    inputs: &[Vec<f64>],
    targets: &[Entries],
    mask: &[bool],
    spec: &FitSpec<'_>,
    length_scales_rad: &[f64],
) -> Option<Fitted> {
    let n = inputs.len();
    let rows: Vec<usize> = (0..n).filter(|&i| mask[i]).collect();
    let m = rows.len();
    if m < 2 || length_scales_rad.is_empty() {
        return None;
    }
    let k = inputs.first().map_or(0, Vec::len);
    let mut mean = [0.0; 12];
    for &r in &rows {
        for c in 0..12 {
            mean[c] += targets[r][c] / m as f64;
        }
    }
    let d2 = DMatrix::from_fn(m, m, |a, b| {
        inputs[rows[a]]
            .iter()
            .zip(&inputs[rows[b]])
            .map(|(u, v)| (u - v).powi(2))
            .sum::<f64>()
    });
    let y = DMatrix::from_fn(m, 12, |r, c| targets[rows[r]][c] - mean[c]);
    let base_noise = [spec.rot, spec.pos_m];
    let mut alpha = vec![[0.0; 12]; m];
    let mut length_rad = [0.0; 2];
    let mut signal_var = [0.0; 2];
    let mut chosen = [0.0; 2];
    let mut loo_scale: [Vec<f64>; 2] = [vec![0.0; m], vec![0.0; m]];
    for (g, range) in GROUPS.iter().enumerate() {
        let outputs = range.len() as f64;
        let var = range
            .clone()
            .map(|c| y.column(c).norm_squared())
            .sum::<f64>()
            / (m as f64 * outputs);
        let sf2 = var + 1e-6;
        let mut best: Option<(f64, f64, f64, Cholesky<f64, Dyn>)> = None;
        for &ell in length_scales_rad {
            for &factor in spec.factors {
                let s2 = (factor * base_noise[g]).powi(2);
                let mut kmat = d2.map(|d| sf2 * (-0.5 * d / (ell * ell)).exp());
                for d in 0..m {
                    kmat[(d, d)] += s2;
                }
                let Some(chol) = kmat.cholesky() else {
                    continue;
                };
                let log_det: f64 = chol.l_dirty().diagonal().iter().map(|v| 2.0 * v.ln()).sum();
                let mut log_ml = -0.5 * outputs * log_det;
                for c in range.clone() {
                    let yc = y.column(c).into_owned();
                    log_ml -= 0.5 * yc.dot(&chol.solve(&yc));
                }
                if log_ml.is_finite() && best.as_ref().is_none_or(|b| log_ml > b.0) {
                    best = Some((log_ml, ell, factor * base_noise[g], chol));
                }
            }
        }
        let (_, ell, noise, chol) = best?;
        length_rad[g] = ell;
        signal_var[g] = sf2;
        chosen[g] = noise;
        let inv = chol.inverse();
        for c in range.clone() {
            let a = chol.solve(&y.column(c).into_owned());
            for r in 0..m {
                alpha[r][c] = a[r];
            }
        }
        for r in 0..m {
            loo_scale[g][r] = 1.0 / inv[(r, r)];
        }
    }
    let model = GpModel {
        form: Form::SquaredExponential {
            inputs: rows.iter().map(|&r| inputs[r].clone()).collect(),
            alpha: alpha.clone(),
            mean,
            length_rad,
            signal_var,
        },
        k,
        noise_rot: chosen[0],
        noise_pos_m: chosen[1],
        n_train: m,
    };
    let mut held_out = Vec::with_capacity(n);
    let mut in_mask = 0;
    for i in 0..n {
        if mask[i] {
            let mut e = [0.0; 12];
            for (g, range) in GROUPS.iter().enumerate() {
                for c in range.clone() {
                    e[c] = targets[i][c] - alpha[in_mask][c] * loo_scale[g][in_mask];
                }
            }
            in_mask += 1;
            held_out.push(e);
        } else {
            held_out.push(model.predict_entries(&inputs[i]));
        }
    }
    Some(Fitted { model, held_out })
}

/// The basis of every sample's action subset, as an `n × 3^k` matrix.
pub(crate) fn design(actions: &[&[f64]], subset: &[usize]) -> DMatrix<f64> {
    let p = basis_len(subset.len());
    let mut phi = DMatrix::zeros(actions.len(), p);
    let mut q_sub = [0.0; 8];
    let mut row = [0.0; 81];
    for (r, a) in actions.iter().enumerate() {
        for (k, &ai) in subset.iter().enumerate() {
            q_sub[k] = a[ai];
        }
        basis(&q_sub[..subset.len()], &mut row[..p]);
        for c in 0..p {
            phi[(r, c)] = row[c];
        }
    }
    phi
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::entries;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    #[test]
    fn basis_is_the_kernel() {
        let (a, b) = ([0.3, -1.1], [2.0, 0.4]);
        let (mut pa, mut pb) = ([0.0; 9], [0.0; 9]);
        basis(&a, &mut pa);
        basis(&b, &mut pb);
        let dot: f64 = pa.iter().zip(&pb).map(|(x, y)| x * y).sum();
        let kernel = (1.0 + (a[0] - b[0]).cos()) * (1.0 + (a[1] - b[1]).cos());
        assert!((dot - kernel).abs() < 1e-12);
    }

    #[test]
    fn a_revolute_joint_is_learned_exactly_and_loo_is_held_out() {
        let f = |q: f64| {
            Isometry3::from_parts(
                Translation3::new(0.1, 0.0, 0.05),
                UnitQuaternion::identity(),
            ) * Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q),
            ) * Isometry3::translation(0.3, 0.0, 0.0)
        };
        let qs: Vec<[f64; 1]> = (0..8).map(|i| [-2.0 + 0.55 * i as f64]).collect();
        let acts: Vec<&[f64]> = qs.iter().map(|q| &q[..]).collect();
        let targets: Vec<Entries> = qs.iter().map(|q| entries(&f(q[0]))).collect();
        let phi = design(&acts, &[0]);
        let spec = FitSpec {
            rot: 0.1,
            pos_m: 0.05,
            factors: &[1.0, 1e-3, 1e-5],
        };
        let fitted = fit(&phi, &targets, &[true; 8], &spec).unwrap();
        let pred = fitted.model.predict(&[0.77]).unwrap();
        let truth = f(0.77);
        assert!((pred.translation.vector - truth.translation.vector).norm() < 1e-6);
        assert_eq!(fitted.model.complexity(), 1);
        // Leave-one-out of a wrong (constant) model is far off; of the right one it is not.
        let phi0 = design(&acts, &[]);
        let wrong = fit(&phi0, &targets, &[true; 8], &spec).unwrap();
        let err = |e: &Entries, t: &Entries| (e[9] - t[9]).hypot(e[10] - t[10]);
        assert!(err(&wrong.held_out[0], &targets[0]) > 0.1);
        assert!(err(&fitted.held_out[0], &targets[0]) < 1e-4);
    }
}
