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
    let sc = score(&a, noise, model.dofs(), cfg.outlier_prior_weight, gamma);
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

/// The lowest BIC a model with `dofs` DOFs and `params` parameters can reach on `n`
/// observations: every residual zero and γ = 0, so each observation contributes
/// [`NoiseModel::peak_ll`] (the mixture and the γ prior can only lower it), minus the
/// configuration prior n·d·log n (eq. 4.27).
pub fn bic_lower_bound(noise: &NoiseModel, n: usize, dofs: usize, params: usize) -> f64 {
    let nf = n as f64;
    let config_prior = if n > 1 {
        nf * dofs as f64 * nf.ln()
    } else {
        0.0
    };
    bic(nf * noise.peak_ll() - config_prior, params, n)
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
    let (dofs, params) = least_complexity(kind, obs.len(), &noise, cfg);
    bic_lower_bound(&noise, obs.len(), dofs, params)
}

/// DOFs and parameter count of a candidate known before fitting it (for the GP the fewest:
/// one latent dimension and all the points it will store).
pub(crate) fn least_complexity(
    kind: ModelKind,
    n: usize,
    noise: &NoiseModel,
    cfg: &FitConfig,
) -> (usize, usize) {
    match kind {
        ModelKind::Rigid => (0, 6),
        ModelKind::Prismatic => (1, 9),
        ModelKind::Revolute => (1, 12),
        ModelKind::Helical => (1, 13),
        ModelKind::Gp => (1, 2 + noise.dims() * n.min(cfg.gp_max_points)),
    }
}
