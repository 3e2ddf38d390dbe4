//! The fit of the nonparametric link model (eq. 4.23-4.25): the latent configuration of the
//! stored observations by PCA or LLE, and the GP's hyper-parameters by maximising the marginal
//! likelihood (the noise is the known observation noise). Every latent method and dimension is
//! a variant; the one with the lowest BIC is the fit.

use nalgebra::{DMatrix, Quaternion, SymmetricEigen, UnitQuaternion, Vector3, Vector4};

use crate::config::FitConfig;
use crate::error::{ArticulationError, Inapplicable};
use crate::evaluate::{FittedModel, evaluate};
use crate::kinds::{Config, LatentMethod, MAX_DOFS, ModelKind};
use crate::likelihood::NoiseModel;
use crate::model::{Feat, GpModel, LinkModel, MAX_FEAT, dist2, features, weights_for};
use crate::pose::{Observation, Pose};

/// Most stored points the marginal likelihood is evaluated on during the hyper-parameter search.
const EVIDENCE_POINTS: usize = 25;

/// Negative log marginal likelihood of the position outputs for hyper-parameters
/// `p = [log σ_f, log l_1 … log l_d]`.
struct Evidence<'a> {
    q: &'a [Config],
    y: &'a DMatrix<f64>,
    d: usize,
    noise2: f64,
}

fn se_gram(q: &[Config], d: usize, sf2: f64, ls: &[f64], noise2: f64) -> DMatrix<f64> {
    let m = q.len();
    let mut inv_l = [0.0; MAX_DOFS];
    for c in 0..d {
        inv_l[c] = 1.0 / ls[c];
    }
    // Symmetric: each kernel value (one exp) is computed once.
    let mut k = DMatrix::zeros(m, m);
    for j in 0..m {
        k[(j, j)] = sf2 + noise2;
        for i in j + 1..m {
            let mut s = 0.0;
            for c in 0..d {
                let t = (q[i][c] - q[j][c]) * inv_l[c];
                s += t * t;
            }
            let v = sf2 * (-0.5 * s).exp();
            k[(i, j)] = v;
            k[(j, i)] = v;
        }
    }
    k
}

impl Evidence<'_> {
    fn cost(&self, p: &[f64]) -> f64 {
        let sf2 = (2.0 * p[0].clamp(-20.0, 10.0)).exp();
        let mut ls = [1.0; MAX_DOFS];
        for (l, x) in ls.iter_mut().zip(&p[1..]) {
            *l = x.clamp(-15.0, 10.0).exp();
        }
        let k = se_gram(self.q, self.d, sf2, &ls, self.noise2);
        let Some(ch) = k.cholesky() else {
            return 1e300;
        };
        let l = ch.l_dirty();
        let m = l.nrows();
        let logdet: f64 = l.diagonal().iter().map(|x| x.ln()).sum::<f64>() * 2.0;
        let cols = self.y.ncols() as f64;
        // yᵀK⁻¹y = ‖L⁻¹y‖²: one forward substitution per column, by columns of L.
        let mut fit = 0.0;
        let mut x = [0.0; EVIDENCE_POINTS];
        for c in 0..self.y.ncols() {
            x[..m].copy_from_slice(self.y.column(c).as_slice());
            for k in 0..m {
                let xk = x[k] / l[(k, k)];
                x[k] = xk;
                fit += xk * xk;
                let col = l.column(k);
                for i in k + 1..m {
                    x[i] -= col[i] * xk;
                }
            }
        }
        0.5 * fit + 0.5 * cols * logdet
    }
}

/// Nelder–Mead simplex minimisation (standard coefficients) from `x0` with initial edge
/// `step`, until the standard deviation of the vertex costs falls below `sd_tol` or after
/// `max_iters` iterations. The search space has 2-3 dimensions, so a plain implementation
/// without allocations per step is cheaper than a general solver.
fn nelder_mead(
    f: impl Fn(&[f64]) -> f64,
    x0: &[f64],
    step: f64,
    sd_tol: f64,
    max_iters: usize,
) -> Vec<f64> {
    let n = x0.len();
    let mut pts: Vec<Vec<f64>> = std::iter::once(x0.to_vec())
        .chain((0..n).map(|i| {
            let mut v = x0.to_vec();
            v[i] += step;
            v
        }))
        .collect();
    let mut fs: Vec<f64> = pts.iter().map(|p| f(p)).collect();
    let mut centroid = vec![0.0; n];
    let mut trial = vec![0.0; n];
    let mut trial2 = vec![0.0; n];
    let along = |c: &[f64], w: &[f64], t: f64, out: &mut Vec<f64>| {
        for i in 0..n {
            out[i] = c[i] + t * (w[i] - c[i]);
        }
    };
    for _ in 0..max_iters {
        // Order best first.
        let mut order: Vec<usize> = (0..=n).collect();
        order.sort_by(|&a, &b| fs[a].total_cmp(&fs[b]));
        pts = order.iter().map(|&i| pts[i].clone()).collect();
        fs = order.iter().map(|&i| fs[i]).collect();
        let mean = fs.iter().sum::<f64>() / (n + 1) as f64;
        let sd = (fs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n + 1) as f64).sqrt();
        if sd < sd_tol {
            break;
        }
        for (i, c) in centroid.iter_mut().enumerate() {
            *c = pts[..n].iter().map(|p| p[i]).sum::<f64>() / n as f64;
        }
        let worst = pts[n].clone();
        along(&centroid, &worst, -1.0, &mut trial);
        let fr = f(&trial);
        if fr < fs[0] {
            along(&centroid, &worst, -2.0, &mut trial2);
            let fe = f(&trial2);
            if fe < fr {
                pts[n].clone_from(&trial2);
                fs[n] = fe;
            } else {
                pts[n].clone_from(&trial);
                fs[n] = fr;
            }
        } else if fr < fs[n - 1] {
            pts[n].clone_from(&trial);
            fs[n] = fr;
        } else {
            // Contract towards the better of the worst vertex and its reflection.
            let (t, fw) = if fr < fs[n] { (-0.5, fr) } else { (0.5, fs[n]) };
            along(&centroid, &worst, t, &mut trial2);
            let fc = f(&trial2);
            if fc < fw {
                pts[n].clone_from(&trial2);
                fs[n] = fc;
            } else {
                // Shrink towards the best vertex.
                let (best, rest) = pts.split_at_mut(1);
                for (p, fk) in rest.iter_mut().zip(fs.iter_mut().skip(1)) {
                    for (x, b) in p.iter_mut().zip(&best[0]) {
                        *x = b + 0.5 * (*x - b);
                    }
                    *fk = f(p);
                }
            }
        }
    }
    let best = (0..=n)
        .min_by(|&a, &b| fs[a].total_cmp(&fs[b]))
        .unwrap_or(0);
    pts.swap_remove(best)
}

/// Diagonal of K⁻¹ from the Cholesky factor L (K = L·Lᵀ): the squared column norms of L⁻¹,
/// found by forward substitution below the diagonal only (a sixth of a full inverse).
fn inverse_diagonal(l: &DMatrix<f64>) -> Vec<f64> {
    let m = l.nrows();
    let mut out = vec![0.0; m];
    let mut x = vec![0.0; m];
    for (j, o) in out.iter_mut().enumerate() {
        for i in j..m {
            let mut s = if i == j { 1.0 } else { 0.0 };
            for k in j..i {
                s -= l[(i, k)] * x[k];
            }
            x[i] = s / l[(i, i)];
        }
        *o = x[j..].iter().map(|v| v * v).sum();
    }
    out
}

fn even_indices(n: usize, m: usize) -> Vec<usize> {
    if n <= m {
        return (0..n).collect();
    }
    (0..m)
        .map(|i| ((i as f64) * (n - 1) as f64 / (m - 1) as f64).round() as usize)
        .collect()
}

struct Latent {
    feat_mean: Feat,
    basis: Vec<Feat>,
    train_q: Vec<Config>,
}

fn pca_latent(feats: &[Feat], dims: usize, d: usize) -> Latent {
    let m = feats.len() as f64;
    let mut mean = [0.0; MAX_FEAT];
    for f in feats {
        for i in 0..dims {
            mean[i] += f[i] / m;
        }
    }
    let mut cov = DMatrix::zeros(dims, dims);
    for f in feats {
        for a in 0..dims {
            for b in 0..dims {
                cov[(a, b)] += (f[a] - mean[a]) * (f[b] - mean[b]) / m;
            }
        }
    }
    let e: SymmetricEigen<f64, nalgebra::Dyn> = SymmetricEigen::new(cov);
    let mut order: Vec<usize> = (0..dims).collect();
    order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let basis: Vec<Feat> = order[..d]
        .iter()
        .map(|&c| {
            let mut v = [0.0; MAX_FEAT];
            for (i, vi) in v.iter_mut().enumerate().take(dims) {
                *vi = e.eigenvectors[(i, c)];
            }
            v
        })
        .collect();
    let train_q = feats
        .iter()
        .map(|f| {
            let mut q = [0.0; MAX_DOFS];
            for (j, b) in basis.iter().enumerate() {
                q[j] = (0..dims).map(|i| b[i] * (f[i] - mean[i])).sum();
            }
            q
        })
        .collect();
    Latent {
        feat_mean: mean,
        basis,
        train_q,
    }
}

/// LLE (Roweis & Saul 2000) on the stored points; coordinates scaled to the spread of the data
/// so the GP length scales start in sensible units.
fn lle_latent(feats: &[Feat], dims: usize, d: usize, k: usize) -> Option<Latent> {
    let m = feats.len();
    if m < d + 2 || k < d + 1 {
        return None;
    }
    let mut w = DMatrix::<f64>::zeros(m, m);
    for i in 0..m {
        let mut nn: Vec<(f64, usize)> = (0..m)
            .filter(|&j| j != i)
            .map(|j| (dist2(&feats[i], &feats[j], dims), j))
            .collect();
        let kk = k.min(nn.len());
        nn.select_nth_unstable_by(kk - 1, |a, b| a.0.total_cmp(&b.0));
        let idx: Vec<usize> = nn[..kk].iter().map(|x| x.1).collect();
        for (j, wj) in weights_for(&feats[i], feats, &idx, dims) {
            w[(i, j)] = wj;
        }
    }
    let iw = DMatrix::<f64>::identity(m, m) - w;
    let mm = iw.transpose() * iw;
    let e: SymmetricEigen<f64, nalgebra::Dyn> = SymmetricEigen::new(mm);
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    // Skip the bottom (constant) eigenvector.
    let pca = pca_latent(feats, dims, 1);
    let spread = (pca.train_q.iter().map(|q| q[0] * q[0]).sum::<f64>() / m as f64)
        .sqrt()
        .max(1e-9);
    let mut train_q = vec![[0.0; MAX_DOFS]; m];
    for j in 0..d {
        let c = order[j + 1];
        let col = e.eigenvectors.column(c);
        let norm = (col.iter().map(|x| x * x).sum::<f64>() / m as f64)
            .sqrt()
            .max(1e-300);
        for i in 0..m {
            train_q[i][j] = col[i] / norm * spread;
        }
    }
    Some(Latent {
        feat_mean: [0.0; MAX_FEAT],
        basis: Vec::new(),
        train_q,
    })
}

/// The indices of the stored (evenly thinned) observations and their features.
fn stored_features(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
) -> (Vec<usize>, Vec<Feat>) {
    let ref_rot = obs[0].rotation.unwrap_or_else(UnitQuaternion::identity);
    let rot_scale = noise.sigma_pos_m / noise.sigma_orient_rad;
    let idx = even_indices(obs.len(), cfg.gp_max_points);
    let feats = idx
        .iter()
        .map(|&i| features(&obs[i], noise.with_rotation, &ref_rot, rot_scale))
        .collect();
    (idx, feats)
}

/// The first `d` coordinates of an LLE embedding computed for more: the same eigenvectors,
/// so the same coordinates as an embedding computed for `d` alone.
fn truncated(l: &Latent, d: usize) -> Latent {
    Latent {
        feat_mean: l.feat_mean,
        basis: l.basis.clone(),
        train_q: l
            .train_q
            .iter()
            .map(|q| {
                let mut t = [0.0; MAX_DOFS];
                t[..d].copy_from_slice(&q[..d]);
                t
            })
            .collect(),
    }
}

#[allow(clippy::too_many_arguments)]
fn fit_variant(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    method: LatentMethod,
    d: usize,
    warm: Option<&[f64]>,
    search: bool,
    lle: Option<&(usize, Latent)>,
) -> Option<(GpModel, Vec<f64>)> {
    let with_rotation = noise.with_rotation;
    let ref_rot = obs[0].rotation.unwrap_or_else(UnitQuaternion::identity);
    let rot_scale = noise.sigma_pos_m / noise.sigma_orient_rad;
    let feat_dims = if with_rotation { 6 } else { 3 };
    let (idx, feats) = stored_features(obs, noise, cfg);
    let stored: Vec<Observation> = idx.iter().map(|&i| obs[i]).collect();
    let lle_k = cfg.lle_neighbours.min(stored.len().saturating_sub(1));
    let latent = match (method, lle) {
        (LatentMethod::Pca, _) => pca_latent(&feats, feat_dims, d),
        (LatentMethod::Lle, Some((d_max, l))) if d <= *d_max => truncated(l, d),
        (LatentMethod::Lle, _) => lle_latent(&feats, feat_dims, d, lle_k)?,
    };
    let m = stored.len();
    let mean_pos = stored.iter().map(|z| z.position_m).sum::<Vector3<f64>>() / m as f64;
    let ypos = DMatrix::from_fn(m, 3, |i, c| stored[i].position_m[c] - mean_pos[c]);
    // Quaternions sign-aligned with the reference so the outputs vary smoothly.
    let quats: Vec<Vector4<f64>> = stored
        .iter()
        .map(|z| {
            let c = z
                .rotation
                .unwrap_or_else(UnitQuaternion::identity)
                .quaternion()
                .coords;
            if c.dot(&ref_rot.quaternion().coords) < 0.0 {
                -c
            } else {
                c
            }
        })
        .collect();
    let mean_quat = quats.iter().sum::<Vector4<f64>>() / m as f64;
    let yrot = DMatrix::from_fn(m, 4, |i, c| quats[i][c] - mean_quat[c]);

    // Initial hyper-parameters: signal = spread of the positions, length = spread of q.
    let var_pos =
        (ypos.iter().map(|x| x * x).sum::<f64>() / (3 * m) as f64).max(noise.sigma_pos_m.powi(2));
    let mut p0 = vec![0.5 * var_pos.ln()];
    for j in 0..d {
        let (lo, hi) = latent
            .train_q
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(q[j]), hi.max(q[j]))
            });
        p0.push((0.3 * (hi - lo)).max(1e-6).ln());
    }
    let noise2 = noise.sigma_pos_m.powi(2);
    // The hyper-parameters are searched on at most EVIDENCE_POINTS evenly spaced stored
    // points: each evaluation is a Cholesky factorisation, and a smooth curve's length and
    // signal scale are as well determined from every other point.
    let sub = even_indices(m, EVIDENCE_POINTS);
    let q_sub: Vec<Config> = sub.iter().map(|&i| latent.train_q[i]).collect();
    let y_sub = DMatrix::from_fn(sub.len(), 3, |i, c| ypos[(sub[i], c)]);
    let evidence = Evidence {
        q: &q_sub,
        y: &y_sub,
        d,
        noise2,
    };
    // A warm start (the other latent method's optimum at this dimension; LLE coordinates are
    // scaled to the PCA spread) starts from a smaller simplex.
    let (start, step) = match warm {
        Some(w) if w.len() == p0.len() => (w.to_vec(), 0.3),
        _ => (p0, 1.0),
    };
    let p = if search {
        nelder_mead(|x| evidence.cost(x), &start, step, 0.02, 30)
    } else {
        start
    };
    let sf2_pos = (2.0 * p[0].clamp(-20.0, 10.0)).exp();
    let mut length_scales = [1.0; MAX_DOFS];
    for j in 0..d {
        length_scales[j] = p[1 + j].clamp(-15.0, 10.0).exp();
    }
    let kpos = se_gram(&latent.train_q, d, sf2_pos, &length_scales, noise2);
    let chol_pos = kpos.cholesky()?;
    let alpha_pos = chol_pos.solve(&ypos);
    let kinv_pos = inverse_diagonal(chol_pos.l_dirty());
    let (sf2_rot, alpha_rot, kinv_rot) = if with_rotation {
        let var_rot = (yrot.iter().map(|x| x * x).sum::<f64>() / (4 * m) as f64).max(1e-8);
        let nr2 = (0.5 * noise.sigma_orient_rad).powi(2);
        let k = se_gram(&latent.train_q, d, var_rot, &length_scales, nr2);
        let ch = k.cholesky()?;
        (
            var_rot,
            ch.solve(&yrot),
            Some(inverse_diagonal(ch.l_dirty())),
        )
    } else {
        (0.0, DMatrix::zeros(m, 4), None)
    };
    // Leave-one-out means (Rasmussen & Williams eq. 5.12): y_i − [K⁻¹y]_i / [K⁻¹]_ii.
    let mut loo = vec![None; obs.len()];
    for (s_i, &oi) in idx.iter().enumerate() {
        let pos = Vector3::from_fn(|c, _| {
            mean_pos[c] + ypos[(s_i, c)] - alpha_pos[(s_i, c)] / kinv_pos[s_i]
        });
        let rot = match &kinv_rot {
            Some(kr) => {
                let qv = Vector4::from_fn(|c, _| {
                    mean_quat[c] + yrot[(s_i, c)] - alpha_rot[(s_i, c)] / kr[s_i]
                });
                if qv.norm() > 1e-9 {
                    UnitQuaternion::from_quaternion(Quaternion::from(qv))
                } else {
                    UnitQuaternion::identity()
                }
            }
            None => UnitQuaternion::identity(),
        };
        loo[oi] = Some(Pose::new(pos, rot));
    }
    Some((
        GpModel {
            method,
            d,
            with_rotation,
            feat_dims,
            rot_scale,
            ref_rot,
            feat_mean: latent.feat_mean,
            basis: latent.basis,
            train_feat: feats,
            train_q: latent.train_q,
            lle_k,
            length_scales,
            sf2_pos,
            sf2_rot,
            mean_pos,
            mean_quat,
            alpha_pos,
            alpha_rot,
            n_fit: obs.len(),
            loo,
        },
        p,
    ))
}

/// Fit the GP candidate: every configured latent method and dimension 1..=max, keeping the
/// variant with the lowest BIC, with its evaluation (every variant is evaluated to compare
/// them, so the caller need not evaluate the winner again). The variant without the
/// hyper-parameter search ([`fit_gp_sketch`]) competes too: the search maximises the marginal
/// likelihood, not the BIC, so its start can be the better model.
pub(crate) fn fit_gp_evaluated(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
) -> Result<FittedModel, ArticulationError> {
    let sketch = fit_gp_sketch(obs, noise, cfg).ok();
    fit_gp_until(obs, noise, cfg, sketch, f64::NEG_INFINITY).map(|(f, _)| f)
}

/// [`fit_gp_evaluated`] from its `sketch`, stopping at the first variant whose BIC is below
/// `stop_below`, for a caller that only asks whether the GP gets there: the best variant so far
/// and whether every variant was evaluated (then it is the fit's result).
pub(crate) fn fit_gp_until(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    sketch: Option<FittedModel>,
    stop_below: f64,
) -> Result<(FittedModel, bool), ArticulationError> {
    let mut best: Option<FittedModel> = sketch;
    let reached = |b: &Option<FittedModel>| b.as_ref().is_some_and(|b| b.bic < stop_below);
    let max_d = cfg.gp_max_latent_dims.min(noise.dims());
    // One LLE eigen-decomposition serves every latent dimension (made when first needed).
    let shares_lle = cfg.gp_latent_methods.contains(&LatentMethod::Lle) && max_d > 1;
    let mut lle: Option<Option<(usize, Latent)>> = None;
    let shared_lle = || {
        let (idx, feats) = stored_features(obs, noise, cfg);
        let k = cfg.lle_neighbours.min(idx.len().saturating_sub(1));
        let dims = if noise.with_rotation { 6 } else { 3 };
        (1..=max_d)
            .rev()
            .find_map(|d| lle_latent(&feats, dims, d, k).map(|l| (d, l)))
    };
    if !reached(&best) {
        'dims: for d in 1..=max_d {
            // A higher-dimensional latent space is tried only when the lower one leaves
            // observations unexplained (it pays n·log n per extra dimension in the likelihood).
            if d > 1 && best.as_ref().is_some_and(|b| b.score.gamma < 0.05) {
                break;
            }
            if obs.len() < d + 2 {
                break;
            }
            let mut warm: Option<Vec<f64>> = None;
            for &method in &cfg.gp_latent_methods {
                let shared = if shares_lle && method == LatentMethod::Lle {
                    lle.get_or_insert_with(shared_lle).as_ref()
                } else {
                    None
                };
                let Some((g, p)) =
                    fit_variant(obs, noise, cfg, method, d, warm.as_deref(), true, shared)
                else {
                    continue;
                };
                warm.get_or_insert(p);
                let ev = evaluate(LinkModel::Gp(Box::new(g)), obs, noise, cfg);
                if best.as_ref().is_none_or(|b| ev.bic < b.bic) {
                    best = Some(ev);
                }
                if reached(&best) {
                    break 'dims;
                }
            }
        }
    }
    let complete = !reached(&best);
    best.map(|b| (b, complete))
        .ok_or(ArticulationError::NotApplicable {
            model: ModelKind::Gp,
            reason: Inapplicable::NoLatentEmbedding,
        })
}

/// A GP without the hyper-parameter search (the initial signal and length scales, the first
/// latent method, d = 1): the cheap estimate reported for a candidate that cannot be selected.
pub(crate) fn fit_gp_sketch(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
) -> Result<FittedModel, ArticulationError> {
    cfg.gp_latent_methods
        .iter()
        .find_map(|&m| fit_variant(obs, noise, cfg, m, 1, None, false, None))
        .map(|(g, _)| evaluate(LinkModel::Gp(Box::new(g)), obs, noise, cfg))
        .ok_or(ArticulationError::NotApplicable {
            model: ModelKind::Gp,
            reason: Inapplicable::NoLatentEmbedding,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nelder_mead_finds_the_minimum_of_a_rotated_quadratic() {
        let f = |x: &[f64]| {
            let (a, b) = (x[0] - 1.5, x[1] + 0.5);
            (a + 0.5 * b).powi(2) + 3.0 * (b - 0.2 * a).powi(2)
        };
        let p = nelder_mead(f, &[0.0, 0.0], 1.0, 1e-12, 200);
        assert!(
            (p[0] - 1.5).abs() < 1e-4 && (p[1] + 0.5).abs() < 1e-4,
            "{p:?}"
        );
    }

    #[test]
    fn inverse_diagonal_matches_the_full_inverse() {
        let q: Vec<Config> = (0..12)
            .map(|i| {
                let mut c = [0.0; MAX_DOFS];
                c[0] = 0.3 * i as f64;
                c
            })
            .collect();
        let k = se_gram(&q, 1, 0.7, &[0.8], 0.01);
        let full = k.clone().cholesky().unwrap().inverse();
        let l = k.cholesky().unwrap().l();
        for (i, d) in inverse_diagonal(&l).iter().enumerate() {
            assert!((d - full[(i, i)]).abs() < 1e-9 * full[(i, i)].abs(), "{i}");
        }
    }
}
