//! A model on a track (eq. 4.26-4.32): each observation projected onto the model, the outlier
//! ratio γ by EM, the likelihood with the configuration prior, the BIC, the errors and the
//! configuration range; and the lowest BIC a candidate could reach, known before fitting it.

use crate::config::FitConfig;
use crate::kinds::{Config, ModelKind};
use crate::likelihood::{NoiseModel, Score, bic, em_outlier_ratio, outlier_responsibility, score};
use crate::model::LinkModel;
use crate::pose::Observation;

/// One model fitted to one track, with its evaluation.
#[derive(Clone, Debug)]
pub struct FittedModel {
    pub model: LinkModel,
    pub noise: NoiseModel,
    pub n: usize,
    pub score: Score,
    pub bic: f64,
    pub params_count: usize,
    /// Mean position error of the projections of all observations onto the model.
    pub pos_error_m: f64,
    /// Mean orientation error; `None` for position-only tracks.
    pub orient_error_rad: Option<f64>,
    /// Observed range of each configuration dimension (inliers only).
    pub config_range: Vec<[f64; 2]>,
    pub configurations: Vec<Config>,
    /// Posterior probability that each observation is an outlier.
    pub outlier_prob: Vec<f64>,
    /// Not refined, because even a perfect fit could not have been selected (see
    /// [`FitConfig::prune_hopeless`]): the model is a cheap closed-form estimate.
    pub pruned: bool,
}

impl FittedModel {
    pub fn kind(&self) -> ModelKind {
        self.model.kind()
    }

    pub fn dofs(&self) -> usize {
        self.model.dofs()
    }
}

/// The noise model a track implies: orientation is used only when every observation has it.
pub(crate) fn noise_for(obs: &[Observation], cfg: &FitConfig) -> NoiseModel {
    let with_rotation = !obs.is_empty() && obs.iter().all(Observation::has_rotation);
    NoiseModel::new(cfg.sigma_pos_m, cfg.sigma_orient_rad, with_rotation)
}

fn log_ratio_of(model: &LinkModel, z: &Observation, noise: &NoiseModel) -> f64 {
    let r = model.residual(z, noise);
    noise.log_ratio(r.e_pos_m, r.e_rot_rad)
}

pub(crate) fn log_ratios(
    model: &LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
    out: &mut Vec<f64>,
) {
    out.clear();
    out.extend(obs.iter().map(|z| log_ratio_of(model, z, noise)));
}

/// Evaluate a model on a track: EM for γ, likelihood, BIC, errors and configuration range.
pub(crate) fn evaluate(
    model: LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
) -> FittedModel {
    let n = obs.len();
    let residuals: Vec<_> = obs
        .iter()
        .enumerate()
        .map(|(i, z)| model.training_residual(i, n, z, noise))
        .collect();
    let a: Vec<f64> = residuals
        .iter()
        .map(|r| noise.log_ratio(r.e_pos_m, r.e_rot_rad))
        .collect();
    let gamma = em_outlier_ratio(&a, 0.5, 50);
    let params_count = model.params_count(noise);
    let outlier_prob: Vec<f64> = a
        .iter()
        .map(|&x| outlier_responsibility(x, gamma))
        .collect();
    let nf = n.max(1) as f64;
    let pos_error_m = residuals.iter().map(|r| r.e_pos_m).sum::<f64>() / nf;
    let orient_error_rad = noise
        .with_rotation
        .then(|| residuals.iter().map(|r| r.e_rot_rad).sum::<f64>() / nf);
    let d = model.dofs();
    let mut config_range = vec![[f64::INFINITY, f64::NEG_INFINITY]; d];
    let any_inlier = outlier_prob.iter().any(|&p| p < 0.5);
    for (r, &p) in residuals.iter().zip(&outlier_prob) {
        if any_inlier && p >= 0.5 {
            continue;
        }
        for (range, &q) in config_range.iter_mut().zip(&r.q) {
            range[0] = range[0].min(q);
            range[1] = range[1].max(q);
        }
    }
    let config_ll = -configuration_cost(&model, &residuals, &outlier_prob, &config_range, noise);
    let sc = score(&a, noise, config_ll, cfg.outlier_prior_weight, gamma);
    FittedModel {
        bic: bic(sc.log_likelihood, params_count, n),
        model,
        noise: *noise,
        n,
        score: sc,
        params_count,
        pos_error_m,
        orient_error_rad,
        config_range,
        configurations: residuals.iter().map(|r| r.q).collect(),
        outlier_prob,
        pruned: false,
    }
}

/// −log of the configuration prior of a track's inliers (eq. 4.26-4.28), the integral over
/// the latent configuration taken in full rather than as the thesis's n^−d.
///
/// By Laplace, p(z | M) = ∫ p(z | q) p(q) dq ≈ p(z | q̂)·p(q̂)·√(2π)·σ_q, where σ_q =
/// 1/‖∂f/∂q‖_Σ is how precisely one observation fixes q: what an inlier pays is −log of the
/// prior mass of its noise-wide cell of configurations. n^−d charges log n for it whatever
/// the range, which (1) lets a model reach outliers for free by stretching its range past
/// the inliers (a hinge whose arc runs on from a drawer's line to a stray point pays nothing
/// more for it), and (2) overcharges dense tracks: 80 observations of a 0.4 m drawer at
/// σ = 5 cm hold ~3 cells, not 80, and the fixed part calling its ends outliers beat the line.
///
/// Where the configurations lie within their observed range is not known in advance: a
/// drawer pulled steadily spreads them evenly, a joint opened in a few frames and then left
/// still piles them in one cell. The prior over the range's K cells is therefore a
/// categorical distribution with Jeffreys' Dirichlet(½) prior on its weights, integrated out
/// (the Krichevsky–Trofimov marginal): n spread over K ≫ n cells pay ≈ log K each (a uniform
/// prior over the range), n piled in one cell pay ≈ ½·log n for the whole range's existence
/// and nearly nothing each.
///
/// Each DOF is costed on its own column of ∂f/∂q (the Hadamard bound of the determinant of
/// the Laplace approximation's JᵀΣ⁻¹J, equal when the columns are orthogonal), with cells of
/// the track's mean precision; a range within one cell is as cheap as a fixed configuration;
/// each observation counts with its inlier responsibility (an outlier has no configuration).
/// Rigid links pay nothing.
fn configuration_cost(
    model: &LinkModel,
    residuals: &[crate::model::Residual],
    outlier_prob: &[f64],
    config_range: &[[f64; 2]],
    noise: &NoiseModel,
) -> f64 {
    if model.dofs() == 0 {
        return 0.0;
    }
    let sqrt_tau = std::f64::consts::TAU.sqrt();
    let (ip, ir) = (
        noise.sigma_pos_m.powi(-2),
        if noise.with_rotation {
            noise.sigma_orient_rad.powi(-2)
        } else {
            0.0
        },
    );
    let inliers: Vec<(&crate::model::Residual, f64, Vec<[f64; 6]>)> = residuals
        .iter()
        .zip(outlier_prob)
        .filter(|(_, p)| **p < 1.0)
        .map(|(r, p)| (r, 1.0 - p, model.jacobian(&r.q)))
        .collect();
    let total: f64 = inliers.iter().map(|(_, w, _)| w).sum();
    if total <= 0.0 {
        return 0.0;
    }
    config_range
        .iter()
        .enumerate()
        .map(|(j, range)| {
            let precision = inliers
                .iter()
                .map(|(_, w, jac)| {
                    let c = &jac[j];
                    let v2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
                    let w2 = c[3] * c[3] + c[4] * c[4] + c[5] * c[5];
                    w * (v2 * ip + w2 * ir).sqrt()
                })
                .sum::<f64>()
                / total;
            let cell = sqrt_tau / precision;
            let width = range[1] - range[0];
            if width <= cell || width.is_nan() || !cell.is_finite() {
                return 0.0;
            }
            let k = width / cell;
            // Only the occupied cells enter the marginal beside K: sort the cell indices.
            let mut cells: Vec<(f64, f64)> = inliers
                .iter()
                .map(|(r, w, _)| {
                    (
                        ((r.q[j] - range[0]) / cell)
                            .floor()
                            .clamp(0.0, k.ceil() - 1.0),
                        *w,
                    )
                })
                .collect();
            cells.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut counts: Vec<f64> = Vec::new();
            let mut last = f64::NAN;
            for (c, w) in cells {
                if c == last {
                    *counts.last_mut().unwrap() += w;
                } else {
                    counts.push(w);
                    last = c;
                }
            }
            let even = total * k.ln();
            let adaptive = dirichlet_categorical_cost(&counts, k, 0.5);
            // −log(½·e^−even + ½·e^−adaptive)
            even.min(adaptive) - (0.5 + 0.5 * (-(even - adaptive).abs()).exp()).ln()
        })
        .sum()
}

/// −log of the marginal probability of (soft) counts over `k` categories (`counts` those of
/// the occupied ones) under a symmetric Dirichlet(α) prior on the categorical weights.
fn dirichlet_categorical_cost(counts: &[f64], k: f64, alpha: f64) -> f64 {
    let n: f64 = counts.iter().sum();
    let ka = alpha * k;
    let lg_alpha = ln_gamma(alpha);
    ln_gamma(n + ka)
        - ln_gamma(ka)
        - counts
            .iter()
            .filter(|&&c| c > 0.0)
            .map(|&c| ln_gamma(c + alpha) - lg_alpha)
            .sum::<f64>()
}

/// log Γ(x) for x > 0 (Stirling's series after shifting x above 8).
fn ln_gamma(mut x: f64) -> f64 {
    let mut shift = 0.0;
    while x < 8.0 {
        shift -= x.ln();
        x += 1.0;
    }
    let inv = 1.0 / x;
    let inv2 = inv * inv;
    shift + (x - 0.5) * x.ln() - x
        + 0.5 * std::f64::consts::TAU.ln()
        + inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 * (1.0 / 1260.0 - inv2 / 1680.0)))
}

/// The lowest BIC a model with `params` parameters can reach on `n` observations: every
/// residual zero and γ = 0, so each observation contributes [`NoiseModel::peak_ll`] (the
/// mixture and the γ prior can only lower it), and a range within the noise, so the
/// configuration prior costs nothing ([`configuration_cost`]).
pub fn bic_lower_bound(noise: &NoiseModel, n: usize, params: usize) -> f64 {
    bic(n as f64 * noise.peak_ll(), params, n)
}

/// The lowest BIC a candidate of `kind` could reach on `obs` ([`bic_lower_bound`] at its least
/// complexity: for the GP one latent dimension and all the points it will store), without
/// fitting it.
pub(crate) fn candidate_bic_lower_bound(
    kind: ModelKind,
    obs: &[Observation],
    cfg: &FitConfig,
) -> f64 {
    let noise = noise_for(obs, cfg);
    let params = least_complexity(kind, obs.len(), &noise, cfg);
    bic_lower_bound(&noise, obs.len(), params)
}

/// Parameter count of a candidate known before fitting it (for the GP the fewest: one latent
/// dimension and all the points it will store).
pub(crate) fn least_complexity(
    kind: ModelKind,
    n: usize,
    _noise: &NoiseModel,
    cfg: &FitConfig,
) -> usize {
    match kind {
        ModelKind::Rigid => 6,
        ModelKind::Prismatic => 9,
        ModelKind::Revolute => 12,
        ModelKind::Helical => 13,
        ModelKind::Gp => 2 + n.min(cfg.gp_max_points),
    }
}

#[cfg(test)]
mod tests {
    use super::{dirichlet_categorical_cost, ln_gamma};

    #[test]
    fn ln_gamma_matches_known_values() {
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-9);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-9);
        assert!((ln_gamma(30.5) - ln_gamma(29.5) - 29.5f64.ln()).abs() < 1e-10);
    }

    /// Configurations spread over many cells pay about log K each, as under a uniform prior;
    /// piled in one cell they pay little beyond the range's existence.
    #[test]
    fn dirichlet_cost_is_uniform_when_spread_and_cheap_when_piled() {
        let spread = dirichlet_categorical_cost(&[1.0; 10], 1000.0, 0.5);
        assert!((spread - 10.0 * 1000f64.ln()).abs() < 1.0, "{spread}");
        let piled = dirichlet_categorical_cost(&[60.0], 50.0, 0.5);
        assert!(piled < 0.5 * 50.0 * 60f64.ln() && piled < 60.0 * 50f64.ln() / 4.0);
    }
}
