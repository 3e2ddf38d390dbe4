//! Fitting (sec. 4.1.1): MLESAC from minimal sample sets, refinement by Levenberg–Marquardt
//! on the robustly weighted residuals with γ by EM (see [`crate::lm`]), evaluation by projection onto the model (eq. 4.26-4.32) and BIC
//! selection (eq. 4.34).

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::config::{FitConfig, ModelKind};
use crate::likelihood::{
    NoiseModel, Score, bic, em_outlier_ratio, em_outlier_ratio_with, mixture_ll_from_ratios,
    outlier_responsibility, score,
};
use crate::model::{Config, LinkModel, ModelParams};
use crate::parametric::{Prismatic, Rigid, Screw};
use crate::pose::{Observation, rotation_angle_between};
use crate::{FitError, gp};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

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
pub fn noise_for(obs: &[Observation], cfg: &FitConfig) -> NoiseModel {
    let with_rotation = !obs.is_empty() && obs.iter().all(Observation::has_rotation);
    NoiseModel::new(cfg.sigma_pos_m, cfg.sigma_orient_rad, with_rotation)
}

fn log_ratio_of(model: &LinkModel, z: &Observation, noise: &NoiseModel) -> f64 {
    let r = model.residual(z, noise);
    noise.log_ratio(r.e_pos_m, r.e_rot_rad)
}

fn log_ratios(model: &LinkModel, obs: &[Observation], noise: &NoiseModel, out: &mut Vec<f64>) {
    out.clear();
    out.extend(obs.iter().map(|z| log_ratio_of(model, z, noise)));
}

/// Evaluate a model on a track: EM for γ, likelihood, BIC, errors and configuration range.
pub fn evaluate(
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
pub fn candidate_bic_lower_bound(kind: ModelKind, obs: &[Observation], cfg: &FitConfig) -> f64 {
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

/// Hypotheses are scored on at most this many evenly spaced observations (preemptive
/// scoring); the best few are then re-scored on the whole track. Tracks are time-ordered, so an
/// even thinning keeps the whole motion.
const MLESAC_SUBSET: usize = 64;
const MLESAC_FINALISTS: usize = 3;

/// MLESAC: keep the hypothesis with the highest data likelihood (γ by EM for each), stop
/// adaptively once a sample of all inliers has been drawn with 99 % probability.
fn mlesac(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    sample_size: usize,
    mut hypothesis: impl FnMut(&mut StdRng, usize) -> Option<LinkModel>,
    rng: &mut StdRng,
) -> Option<(LinkModel, f64)> {
    let subset: Vec<Observation>;
    let scored: &[Observation] = if obs.len() > MLESAC_SUBSET {
        let n = obs.len();
        subset = (0..MLESAC_SUBSET)
            .map(|i| obs[i * (n - 1) / (MLESAC_SUBSET - 1)])
            .collect();
        &subset
    } else {
        obs
    };
    let (mut buf, mut ratios) = (Vec::with_capacity(scored.len()), Vec::new());
    // EM starts from the best hypothesis's γ: the likelihood is concave in γ, and good
    // hypotheses have similar ratios, so fewer of the 10 iterations are needed.
    let ll_of = |h: &LinkModel,
                 set: &[Observation],
                 gamma0: f64,
                 buf: &mut Vec<f64>,
                 ratios: &mut Vec<f64>| {
        log_ratios(h, set, noise, buf);
        let gamma = em_outlier_ratio_with(buf, gamma0, 10, ratios);
        let ll = mixture_ll_from_ratios(ratios, noise.outlier_ll(), gamma)
            - cfg.outlier_prior_weight * gamma * set.len() as f64;
        (ll, gamma)
    };
    // Best first: (hypothesis, γ, ll on the scored set).
    let mut best: Vec<(LinkModel, f64, f64)> = Vec::with_capacity(MLESAC_FINALISTS + 1);
    let mut needed = cfg.mlesac_iterations;
    let mut it = 0;
    let mut attempts = 0;
    while it < needed.min(cfg.mlesac_iterations) && attempts < 3 * cfg.mlesac_iterations {
        attempts += 1;
        // `None`: no model through the sample, or none that has every sample point as an
        // inlier (it would not be all-inlier, so another is drawn).
        let Some(h) = hypothesis(rng, attempts) else {
            continue;
        };
        it += 1;
        let gamma0 = best.first().map_or(0.5, |b| b.1);
        let (ll, gamma) = ll_of(&h, scored, gamma0, &mut buf, &mut ratios);
        if !ll.is_finite() {
            continue;
        }
        let pos = best.iter().position(|b| ll > b.2).unwrap_or(best.len());
        if pos >= MLESAC_FINALISTS {
            continue;
        }
        if pos == 0 {
            let inlier = (1.0 - gamma).clamp(1e-6, 1.0 - 1e-12);
            let p_good = inlier.powi(sample_size as i32);
            needed = if p_good >= 1.0 - 1e-12 {
                1
            } else {
                ((0.01f64).ln() / (1.0 - p_good).ln()).ceil().max(1.0) as usize
            };
            needed = needed.max(cfg.mlesac_min_iterations);
        }
        best.insert(pos, (h, gamma, ll));
        best.truncate(MLESAC_FINALISTS);
    }
    if scored.len() == obs.len() {
        return best.into_iter().next().map(|(h, g, _)| (h, g));
    }
    best.into_iter()
        .map(|(h, g0, _)| {
            let (ll, g) = ll_of(&h, obs, g0, &mut buf, &mut ratios);
            (h, g, ll)
        })
        .max_by(|a, b| a.2.total_cmp(&b.2))
        .map(|(h, g, _)| (h, g))
}

fn distinct_indices<const K: usize>(rng: &mut StdRng, n: usize) -> [usize; K] {
    let mut idx = [0usize; K];
    for i in 0..K {
        loop {
            let c = rng.random_range(0..n);
            if !idx[..i].contains(&c) {
                idx[i] = c;
                break;
            }
        }
    }
    idx
}

/// A minimal sample whose positions are pairwise farther apart than a few σ: samples from
/// one cluster of a track that rests in place (common in real logs) give degenerate models.
fn spread_indices<const K: usize>(
    rng: &mut StdRng,
    obs: &[Observation],
    min_dist_m: f64,
) -> [usize; K] {
    let mut idx = distinct_indices::<K>(rng, obs.len());
    for _ in 0..20 {
        let ok = (0..K).all(|a| {
            (a + 1..K)
                .all(|b| (obs[idx[a]].position_m - obs[idx[b]].position_m).norm() > min_dist_m)
        });
        if ok {
            break;
        }
        idx = distinct_indices::<K>(rng, obs.len());
    }
    idx
}

fn refine(model: LinkModel, obs: &[Observation], noise: &NoiseModel, cfg: &FitConfig) -> LinkModel {
    crate::lm::refine(
        model,
        obs,
        noise,
        cfg.outlier_prior_weight,
        cfg.refine_iterations as usize,
    )
}

/// [`refine`] of a start that is kept only if it ends above `target_ll`.
fn refine_towards(
    model: LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    target_ll: f64,
) -> LinkModel {
    crate::lm::refine_towards(
        model,
        obs,
        noise,
        cfg.outlier_prior_weight,
        cfg.refine_iterations as usize,
        Some(target_ll),
    )
}

fn inlier_weights(model: &LinkModel, obs: &[Observation], noise: &NoiseModel) -> Vec<f64> {
    let mut buf = Vec::new();
    log_ratios(model, obs, noise, &mut buf);
    let gamma = em_outlier_ratio(&buf, 0.5, 20);
    buf.iter()
        .map(|&a| 1.0 - outlier_responsibility(a, gamma))
        .collect()
}

fn data_ll(model: &LinkModel, obs: &[Observation], noise: &NoiseModel, cfg: &FitConfig) -> f64 {
    let mut buf = Vec::new();
    log_ratios(model, obs, noise, &mut buf);
    let gamma = em_outlier_ratio(&buf, 0.5, 20);
    score(&buf, noise, 0, cfg.outlier_prior_weight, gamma).data_ll
}

/// [`data_ll`] and [`inlier_weights`] from one pass over the track.
fn assess(
    model: &LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
) -> (f64, Vec<f64>) {
    let mut buf = Vec::new();
    log_ratios(model, obs, noise, &mut buf);
    let gamma = em_outlier_ratio(&buf, 0.5, 20);
    let ll = score(&buf, noise, 0, cfg.outlier_prior_weight, gamma).data_ll;
    for a in &mut buf {
        *a = 1.0 - outlier_responsibility(*a, gamma);
    }
    (ll, buf)
}

/// The start with the highest data likelihood among a sampled hypothesis and the
/// closed-form fits (`fit` of inlier weights) on its inliers and on all observations.
fn best_start(
    h: LinkModel,
    fit: impl Fn(&[f64]) -> Option<LinkModel>,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
) -> LinkModel {
    let (h_ll, w) = assess(&h, obs, noise, cfg);
    let mut best = (h, h_ll);
    let all = vec![1.0; obs.len()];
    for cand in [fit(&w), fit(&all)].into_iter().flatten() {
        let ll = data_ll(&cand, obs, noise, cfg);
        if ll > best.1 {
            best = (cand, ll);
        }
    }
    best.0
}

/// Make q grow along the track and start at 0 at the first inlier, so configuration ranges
/// read naturally (e.g. a door opening from 0 to 1.4 rad).
fn normalise(model: LinkModel, obs: &[Observation], noise: &NoiseModel) -> LinkModel {
    let w = inlier_weights(&model, obs, noise);
    let first = obs.iter().zip(&w).find(|(_, w)| **w > 0.5).map(|(o, _)| *o);
    let last = obs
        .iter()
        .zip(&w)
        .rev()
        .find(|(_, w)| **w > 0.5)
        .map(|(o, _)| *o);
    let (Some(first), Some(last)) = (first, last) else {
        return model;
    };
    match model {
        LinkModel::Prismatic(p) => {
            let p = if p.inverse(&last) < p.inverse(&first) {
                Prismatic { axis: -p.axis, ..p }
            } else {
                p
            };
            let q0 = p.inverse(&first);
            LinkModel::Prismatic(p.shifted(q0))
        }
        LinkModel::Revolute(s) => LinkModel::Revolute(normalise_screw(s, &first, &last, noise)),
        LinkModel::Helical(s) => LinkModel::Helical(normalise_screw(s, &first, &last, noise)),
        other => other,
    }
}

fn normalise_screw(s: Screw, first: &Observation, last: &Observation, noise: &NoiseModel) -> Screw {
    let s = if s.inverse(last, noise) < s.inverse(first, noise) {
        s.flipped()
    } else {
        s
    };
    let q0 = s.inverse(first, noise);
    s.shifted(q0)
}

fn fit_rigid(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
) -> LinkModel {
    let n = obs.len();
    let best = mlesac(
        obs,
        noise,
        cfg,
        1,
        |r, _| {
            Some(LinkModel::Rigid(Rigid::from_sample(
                &obs[r.random_range(0..n)],
            )))
        },
        rng,
    )
    .map(|(m, _)| m)
    .unwrap_or_else(|| LinkModel::Rigid(Rigid::from_sample(&obs[0])));
    // EM: the ML estimate for given responsibilities is the weighted mean. A step that does
    // not raise the likelihood would be repeated unchanged, so it ends the loop.
    let mut current = best;
    let (mut ll, mut w) = assess(&current, obs, noise, cfg);
    for _ in 0..5 {
        if w.iter().sum::<f64>() < 0.5 {
            break;
        }
        let next = LinkModel::Rigid(Rigid::weighted_fit(obs, &w));
        let (ll2, w2) = assess(&next, obs, noise, cfg);
        if ll2 <= ll {
            break;
        }
        (current, ll, w) = (next, ll2, w2);
    }
    current
}

fn fit_prismatic(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
) -> Option<LinkModel> {
    let max_turn_rad = 2.0 * noise.inlier_radius2().sqrt() * noise.sigma_orient_rad;
    let h = mlesac(
        obs,
        noise,
        cfg,
        2,
        |r, _| {
            let [i, j] = spread_indices::<2>(r, obs, 4.0 * noise.sigma_pos_m);
            // A prismatic link keeps its orientation: two inliers differ in it by at most twice
            // the inlier radius.
            if let (true, Some(a), Some(b)) =
                (noise.with_rotation, obs[i].rotation, obs[j].rotation)
                && rotation_angle_between(&a, &b) > max_turn_rad
            {
                return None;
            }
            Prismatic::from_samples(&obs[i], &obs[j]).map(LinkModel::Prismatic)
        },
        rng,
    )
    .map(|(m, _)| m)
    // Every sample may turn too much (a hinge's track): the closed-form line through all
    // observations is then the start.
    .or_else(|| Prismatic::weighted_fit(obs, &vec![1.0; obs.len()]).map(LinkModel::Prismatic))?;
    let start = best_start(
        h,
        |w| Prismatic::weighted_fit(obs, w).map(LinkModel::Prismatic),
        obs,
        noise,
        cfg,
    );
    Some(normalise(refine(start, obs, noise, cfg), obs, noise))
}

fn fit_revolute(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
) -> Option<LinkModel> {
    let full = noise.with_rotation;
    let (h, _) = mlesac(
        obs,
        noise,
        cfg,
        3,
        |r, attempt| {
            if full && attempt % 2 == 0 {
                let [i, j] = spread_indices::<2>(r, obs, 4.0 * noise.sigma_pos_m);
                Screw::from_two_poses(&obs[i], &obs[j], false).map(LinkModel::Revolute)
            } else {
                let [i, j, k] = spread_indices::<3>(r, obs, 4.0 * noise.sigma_pos_m);
                Screw::from_three_points(&obs[i], &obs[j], &obs[k]).map(LinkModel::Revolute)
            }
        },
        rng,
    )?;
    let start = best_start(
        h,
        |w| Screw::weighted_circle_fit(obs, w).map(LinkModel::Revolute),
        obs,
        noise,
        cfg,
    );
    Some(normalise(refine(start, obs, noise, cfg), obs, noise))
}

/// The revolute fit with the least-squares pitch of the travel along its axis.
fn helical_from_revolute(
    m: &LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
) -> Option<LinkModel> {
    match m {
        LinkModel::Revolute(s) => {
            let w = inlier_weights(m, obs, noise);
            let (mut num, mut den) = (0.0, 0.0);
            for (z, w) in obs.iter().zip(&w) {
                let q = s.inverse(z, noise);
                let travel = s.axis.dot(&(z.position_m - s.reference.translation_m));
                num += w * q * travel;
                den += w * q * q;
            }
            let pitch = if den > 1e-12 { num / den } else { 0.0 };
            let pitch = if pitch == 0.0 { 1e-9 } else { pitch };
            Some(LinkModel::Helical(Screw {
                pitch_m_per_rad: pitch,
                ..s.clone()
            }))
        }
        _ => None,
    }
}

fn fit_helical(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
    revolute: Option<&LinkModel>,
) -> Option<LinkModel> {
    let from_revolute = revolute.and_then(|m| helical_from_revolute(m, obs, noise));
    let sampled = if noise.with_rotation {
        mlesac(
            obs,
            noise,
            cfg,
            2,
            |r, _| {
                let [i, j] = spread_indices::<2>(r, obs, 4.0 * noise.sigma_pos_m);
                Screw::from_two_poses(&obs[i], &obs[j], true)
                    .filter(|s| s.pitch_m_per_rad != 0.0)
                    .map(LinkModel::Helical)
            },
            rng,
        )
        .map(|(m, _)| m)
    } else {
        None
    };
    // Both starts are refined: the turn each observation is projected onto makes the
    // likelihood of a screw piecewise smooth, and either start can sit in the better basin.
    // The revolute start usually converges in a few steps; the sampled one is then only
    // followed while it can still overtake it.
    let refined = match (from_revolute, sampled) {
        (Some(a), Some(b)) => {
            let a = refine(a, obs, noise, cfg);
            let target = data_ll(&a, obs, noise, cfg);
            let b = refine_towards(b, obs, noise, cfg, target);
            if data_ll(&b, obs, noise, cfg) > target {
                b
            } else {
                a
            }
        }
        (Some(a), None) | (None, Some(a)) => refine(a, obs, noise, cfg),
        (None, None) => return None,
    };
    // A pitch of exactly 0 would make the model a revolute one.
    let refined = match refined {
        LinkModel::Helical(s) if s.pitch_m_per_rad == 0.0 => LinkModel::Helical(Screw {
            pitch_m_per_rad: 1e-12,
            ..s
        }),
        m => m,
    };
    Some(normalise(refined, obs, noise))
}

/// Outcome for one candidate: fitted, or not applicable with the reason.
#[derive(Clone, Debug)]
pub enum Candidate {
    Fitted(Box<FittedModel>),
    NotApplicable { kind: ModelKind, reason: String },
}

impl Candidate {
    pub fn kind(&self) -> ModelKind {
        match self {
            Candidate::Fitted(f) => f.kind(),
            Candidate::NotApplicable { kind, .. } => *kind,
        }
    }

    pub fn fitted(&self) -> Option<&FittedModel> {
        match self {
            Candidate::Fitted(f) => Some(f),
            Candidate::NotApplicable { .. } => None,
        }
    }
}

/// Fit one kind of model.
pub fn fit_model(
    kind: ModelKind,
    obs: &[Observation],
    cfg: &FitConfig,
) -> Result<FittedModel, FitError> {
    cfg.validate()?;
    let noise = noise_for(obs, cfg);
    let mut rng = StdRng::seed_from_u64(cfg.seed ^ kind as u64);
    fit_kind(kind, obs, &noise, cfg, &mut rng, None, false)
}

/// The cheap estimate of a candidate that cannot be selected: the closed-form fit on all
/// observations (the helical one from the revolute), without sampling or refinement.
fn sketch(
    kind: ModelKind,
    obs: &[Observation],
    noise: &NoiseModel,
    revolute: Option<&LinkModel>,
) -> Option<LinkModel> {
    let ones = vec![1.0; obs.len()];
    let m = match kind {
        ModelKind::Rigid => LinkModel::Rigid(Rigid::weighted_fit(obs, &ones)),
        ModelKind::Prismatic => LinkModel::Prismatic(Prismatic::weighted_fit(obs, &ones)?),
        ModelKind::Revolute => LinkModel::Revolute(Screw::weighted_circle_fit(obs, &ones)?),
        ModelKind::Helical => helical_from_revolute(revolute?, obs, noise)?,
        ModelKind::Gp => return None,
    };
    Some(normalise(m, obs, noise))
}

/// Travel along the axis over the observed range, in σ_pos, below which a screw is a hinge.
const MIN_SCREW_TRAVEL_SIGMAS: f64 = 3.0;

/// Why a fitted screw is not one, if it is not:
/// - its travel along the axis over the observed range is within the noise: a hinge fitted to
///   noise, which only the revolute model may claim (at 2σ, BIC's one-parameter margin still
///   let a hinge of a 20-50 frame four-bar pass for a screw in ~3 % of links);
/// - it spans several turns yet shows every observation at about the same angle of the turn:
///   a translation that the choice of turn per observation has folded onto a thread. Turns are
///   only believed when the turn's angles are seen too.
fn implausible_screw(fitted: &FittedModel, noise: &NoiseModel) -> Option<String> {
    let (LinkModel::Helical(s), Some(r)) = (&fitted.model, fitted.config_range.first()) else {
        return None;
    };
    let travel_m = s.pitch_m_per_rad.abs() * (r[1] - r[0]).abs();
    if travel_m < MIN_SCREW_TRAVEL_SIGMAS * noise.sigma_pos_m {
        return Some(format!(
            "travel along the axis {travel_m:.4} m is below {MIN_SCREW_TRAVEL_SIGMAS} times the \
             position noise: a hinge"
        ));
    }
    let turn = std::f64::consts::TAU;
    if r[1] - r[0] <= turn {
        return None;
    }
    let mut angles: Vec<f64> = fitted
        .configurations
        .iter()
        .zip(&fitted.outlier_prob)
        .filter(|(_, p)| **p < 0.5)
        .map(|(q, _)| q[0].rem_euclid(turn))
        .collect();
    angles.sort_by(f64::total_cmp);
    let wrap_gap = angles
        .first()
        .zip(angles.last())
        .map_or(turn, |(a, b)| a + turn - b);
    let gap = angles
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(wrap_gap, f64::max);
    (gap > std::f64::consts::PI).then(|| {
        format!(
            "spans {:.1} turns but leaves {:.0}° of the turn unobserved: a translation folded \
             onto a thread",
            (r[1] - r[0]) / turn,
            gap.to_degrees()
        )
    })
}

/// Observations a screw's axial travel is estimated on before fitting (evenly thinned).
const TRAVEL_CHECK_POINTS: usize = 64;

/// Standard errors above the estimated pitch that bound it. Three let one screw of 3240 test
/// tracks (3σ of travel over 1.5 rad at 0.25 m, σ 5 mm) be ruled out that the fit selects by
/// 87 BIC: the axis and the line are estimated from the same noisy observations.
const TRAVEL_BOUND_SE: f64 = 4.0;

/// An upper bound (three standard errors) on the travel along the axis that a screw through
/// `obs` shows over the observed turn, from the observations alone: for a screw about u,
/// z_R·R_ref⁻¹ is a rotation about u by q − q_ref and u·z_p = c + h·q, so the rotations give the
/// axis and each configuration, and a robust line through (q, u·z_p) gives the pitch h. Its
/// error counts the noise of the line and the axis's own error, which tilts the circle of the
/// positions into u·z_p (over a short arc the positions alone cannot tell that tilt from
/// pitch; the orientations can). The angles are unwrapped along the track, so the turn may span
/// several revolutions. `None` when the observations do not settle it: no orientations, a turn
/// within the orientation noise, neighbours more than a quarter turn apart, or fewer than half
/// of the observations agreeing on one axis and line.
fn screw_travel_bound_m(obs: &[Observation], noise: &NoiseModel) -> Option<f64> {
    if !noise.with_rotation || obs.len() < 8 {
        return None;
    }
    let n = obs.len();
    let m = n.min(TRAVEL_CHECK_POINTS);
    let sub: Vec<&Observation> = (0..m).map(|i| &obs[i * (n - 1) / (m - 1)]).collect();
    let rots: Vec<UnitQuaternion<f64>> = sub.iter().map(|o| o.rotation).collect::<Option<_>>()?;
    // Two observations' relative rotation carries the noise of both.
    let pair_sigma_rad = std::f64::consts::SQRT_2 * noise.sigma_orient_rad;
    let tol_rad = 4.0 * pair_sigma_rad;
    let need = (m / 2).max(8);
    // Rotation vectors relative to a reference observation and the axis most of them share
    // (each long enough vector proposes its direction; the one most agree with wins). The
    // reference is the one of five that most agree with, so that an outlier is not taken for it.
    let relative_to = |r: usize| {
        let inv = rots[r].inverse();
        let w: Vec<Vector3<f64>> = rots.iter().map(|q| (q * inv).scaled_axis()).collect();
        // Whether rotation vector v lies along axis u, within the noise.
        let along = |u: &Vector3<f64>, v: &Vector3<f64>| (v - u * u.dot(v)).norm() <= tol_rad;
        let agree = |u: &Vector3<f64>| -> Vec<bool> { w.iter().map(|v| along(u, v)).collect() };
        let count = |k: &[bool]| k.iter().filter(|k| **k).count();
        // Proposals are only counted (m² tests, no allocation); the winner's set is built once.
        let proposal = w
            .iter()
            .filter(|v| v.norm() > tol_rad)
            .map(|v| v.normalize())
            .max_by_key(|u| w.iter().filter(|v| along(u, v)).count())?;
        let keep = agree(&proposal);
        let cov = w
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .fold(Matrix3::zeros(), |c, (v, _)| c + v * v.transpose());
        let u = crate::parametric::sorted_eigen(&cov).1[0];
        let keep = agree(&u);
        Some((count(&keep), w, u, keep))
    };
    let (_, w, u, keep) = [0, m / 4, m / 2, 3 * m / 4, m - 1]
        .into_iter()
        .filter_map(relative_to)
        .max_by_key(|c| c.0)?;
    // (q, travel along u, in-plane position) of the observations on the axis, q unwrapped along
    // the track (its observations are in time order): a rotation vector only gives the angle
    // within ±half a turn. A step of more than a quarter turn between neighbours leaves the
    // turn unknown (too sparse a track, or an outlier along the axis): no bound then.
    // Within ±0.9 of half a turn of the reference the angles are taken as they are, in any
    // order.
    let mut pts: Vec<(f64, f64, Vector3<f64>)> = w
        .iter()
        .zip(&sub)
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|((v, o), _)| {
            let t = u.dot(&o.position_m);
            (u.dot(v), t, o.position_m - u * t)
        })
        .collect();
    let turn = std::f64::consts::TAU;
    if pts.iter().any(|p| p.0.abs() > 0.45 * turn) {
        for k in 1..pts.len() {
            let prev = pts[k - 1].0;
            let q = &mut pts[k].0;
            *q += turn * ((prev - *q) / turn).round();
            if (*q - prev).abs() > 0.25 * turn {
                return None;
            }
        }
    }
    if pts.len() < need {
        return None;
    }
    let (q_min, q_max) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let span_rad = q_max - q_min;
    if span_rad < 4.0 * pair_sigma_rad {
        return None;
    }
    let median = |v: &mut Vec<f64>| {
        let mid = v.len() / 2;
        *v.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    // Theil–Sen slope and chord radius over pairs a quarter of the span apart (robust to ~29 %
    // outliers).
    let mut slopes = Vec::with_capacity(pts.len() * pts.len() / 2);
    let mut radii = Vec::with_capacity(pts.len() * pts.len() / 2);
    for (a, pa) in pts.iter().enumerate() {
        for pb in &pts[a + 1..] {
            let dq = pb.0 - pa.0;
            if dq.abs() >= 0.25 * span_rad {
                slopes.push((pb.1 - pa.1) / dq);
                // A chord across about a whole turn says little about the radius.
                let half_chord = (0.5 * dq).sin().abs();
                if dq.abs() <= std::f64::consts::PI || half_chord >= 0.25 {
                    radii.push((pb.2 - pa.2).norm() / (2.0 * half_chord));
                }
            }
        }
    }
    if slopes.is_empty() {
        return None;
    }
    if radii.is_empty() {
        return None;
    }
    let pitch = median(&mut slopes);
    let radius_m = median(&mut radii);
    let res: Vec<f64> = pts.iter().map(|(q, t, _)| t - pitch * q).collect();
    let centre = median(&mut res.clone());
    let scale_m = 1.4826 * median(&mut res.iter().map(|r| (r - centre).abs()).collect());
    let inliers: Vec<f64> = pts
        .iter()
        .zip(&res)
        .filter(|(_, r)| (*r - centre).abs() <= 4.0 * scale_m + 1e-12)
        .map(|(p, _)| p.0)
        .collect();
    if inliers.len() < need {
        return None;
    }
    let k = inliers.len() as f64;
    let mean_q = inliers.iter().sum::<f64>() / k;
    let sd_q = (inliers.iter().map(|q| (q - mean_q).powi(2)).sum::<f64>() / k).sqrt();
    if sd_q <= 0.0 {
        return None;
    }
    // The line's noise (Theil–Sen is ~90 % as efficient as least squares on Gaussian noise)
    // and the axis's: each of its two tilts, σ_r·√2 / (sd_q·√k), moves u·z_p by up to the
    // radius per radian.
    let se_line = 1.1 * scale_m / (sd_q * k.sqrt());
    let se_tilt = radius_m * pair_sigma_rad / (sd_q * k.sqrt()) * std::f64::consts::SQRT_2;
    let se_pitch = se_line.hypot(se_tilt);
    Some((pitch.abs() + TRAVEL_BOUND_SE * se_pitch) * span_rad)
}

fn fit_kind(
    kind: ModelKind,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
    revolute: Option<&LinkModel>,
    pruned: bool,
) -> Result<FittedModel, FitError> {
    if kind == ModelKind::Helical && !noise.with_rotation && !cfg.helical_position_only {
        return Err(FitError::NotApplicable {
            model: kind.name(),
            reason: "needs orientations: from positions alone the systematic errors of \
                     end-effector tracks pass for pitch (enable with helical_position_only)"
                .into(),
        });
    }
    let need = kind.min_observations();
    if obs.len() < need {
        return Err(FitError::NotApplicable {
            model: kind.name(),
            reason: format!("needs at least {need} observations, got {}", obs.len()),
        });
    }
    let degenerate = || FitError::NotApplicable {
        model: kind.name(),
        reason: "no non-degenerate minimal sample (the observations do not move)".into(),
    };
    let model = match kind {
        ModelKind::Gp if pruned => {
            let mut f = gp::fit_gp_sketch(obs, noise, cfg)?;
            f.pruned = true;
            return Ok(f);
        }
        _ if pruned => sketch(kind, obs, noise, revolute).ok_or_else(degenerate)?,
        ModelKind::Rigid => fit_rigid(obs, noise, cfg, rng),
        ModelKind::Prismatic => fit_prismatic(obs, noise, cfg, rng).ok_or_else(degenerate)?,
        ModelKind::Revolute => fit_revolute(obs, noise, cfg, rng).ok_or_else(degenerate)?,
        ModelKind::Helical => {
            // Most tracks are hinges, drawers or links of a structure's pairs, which the check
            // after the fit would rule out anyway: settled from the observations, they skip it.
            if let Some(bound_m) = screw_travel_bound_m(obs, noise)
                && bound_m < MIN_SCREW_TRAVEL_SIGMAS * noise.sigma_pos_m
            {
                return Err(FitError::NotApplicable {
                    model: kind.name(),
                    reason: format!(
                        "travel along the rotation axis over the observed turn is at most \
                         {bound_m:.4} m, below {MIN_SCREW_TRAVEL_SIGMAS} times the position \
                         noise: a hinge"
                    ),
                });
            }
            let own;
            let rev = match revolute {
                Some(r) => Some(r),
                None => {
                    own = fit_revolute(obs, noise, cfg, rng);
                    own.as_ref()
                }
            };
            fit_helical(obs, noise, cfg, rng, rev).ok_or_else(degenerate)?
        }
        ModelKind::Gp => return gp::fit_gp_evaluated(obs, noise, cfg),
    };
    let mut fitted = evaluate(model, obs, noise, cfg);
    fitted.pruned = pruned;
    if let Some(reason) = implausible_screw(&fitted, noise) {
        return Err(FitError::NotApplicable {
            model: kind.name(),
            reason,
        });
    }
    Ok(fitted)
}

/// Fit every candidate of `cfg.models`; candidates that cannot be fitted are reported as such.
pub fn fit_all(obs: &[Observation], cfg: &FitConfig) -> Result<Vec<Candidate>, FitError> {
    cfg.validate()?;
    if obs.is_empty() {
        return Err(FitError::NoObservations);
    }
    let noise = noise_for(obs, cfg);
    let mut kinds = cfg.models.clone();
    kinds.sort();
    let mut out: Vec<Candidate> = Vec::with_capacity(kinds.len());
    let mut revolute: Option<LinkModel> = None;
    let mut best_bic = f64::INFINITY;
    for kind in kinds {
        let mut rng = StdRng::seed_from_u64(cfg.seed ^ (kind as u64).wrapping_mul(0x9e37_79b9));
        let (dofs, params) = least_complexity(kind, obs.len(), &noise, cfg);
        let pruned =
            cfg.prune_hopeless && bic_lower_bound(&noise, obs.len(), dofs, params) > best_bic;
        match fit_kind(kind, obs, &noise, cfg, &mut rng, revolute.as_ref(), pruned) {
            Ok(f) => {
                if kind == ModelKind::Revolute {
                    revolute = Some(f.model.clone());
                }
                if !f.pruned && f.bic.is_finite() {
                    best_bic = best_bic.min(selection_score(&f));
                }
                // The screw's estimate with zero pitch seeds the hinge too: each refinement
                // only finds a local optimum, and the hinge must never lose to a screw merely
                // for having started worse. (When the screw explains no more than the hinge,
                // the hinge already wins on parameters and the reseed is skipped.)
                if let (ModelKind::Helical, LinkModel::Helical(s), false) =
                    (kind, &f.model, f.pruned)
                    && let Some(Candidate::Fitted(rev)) =
                        out.iter_mut().find(|c| c.kind() == ModelKind::Revolute)
                    && f.score.data_ll > rev.score.data_ll
                {
                    let seed = LinkModel::Revolute(Screw {
                        pitch_m_per_rad: 0.0,
                        ..s.clone()
                    });
                    let target = rev.score.data_ll;
                    let alt =
                        normalise(refine_towards(seed, obs, &noise, cfg, target), obs, &noise);
                    let alt = evaluate(alt, obs, &noise, cfg);
                    if alt.bic < rev.bic {
                        best_bic = best_bic.min(alt.bic);
                        **rev = alt;
                    }
                }
                out.push(Candidate::Fitted(Box::new(f)));
            }
            Err(FitError::NotApplicable { reason, .. }) => {
                out.push(Candidate::NotApplicable { kind, reason })
            }
            Err(e) => return Err(e),
        }
    }
    Ok(out)
}

/// Prior odds against a screw, as a BIC offset (2·4 nats: hinges taken ~50× more common than
/// screws). A screw nests the hinge with one more parameter, and over a short arc a hinge's
/// tilted plane is matched to within the noise by a screw about a slightly tilted axis, so
/// BIC's one-parameter margin alone took ~1 in 12 hinges for screws; a real screw's travel over
/// its turns wins by far more.
pub const SCREW_PRIOR_BIC: f64 = 8.0;

/// BIC plus the model prior ([`SCREW_PRIOR_BIC`]): what [`select`] minimises.
pub fn selection_score(f: &FittedModel) -> f64 {
    match f.kind() {
        ModelKind::Helical => f.bic + SCREW_PRIOR_BIC,
        _ => f.bic,
    }
}

/// The candidate with the lowest BIC (eq. 4.35), a screw's raised by [`SCREW_PRIOR_BIC`].
pub fn select(candidates: &[Candidate]) -> Option<&FittedModel> {
    candidates
        .iter()
        .filter_map(Candidate::fitted)
        .filter(|f| f.bic.is_finite())
        .min_by(|a, b| selection_score(a).total_cmp(&selection_score(b)))
}

/// Fit all candidates and select one.
pub fn fit_and_select(
    obs: &[Observation],
    cfg: &FitConfig,
) -> Result<(FittedModel, Vec<Candidate>), FitError> {
    let candidates = fit_all(obs, cfg)?;
    let best = select(&candidates)
        .cloned()
        .ok_or_else(|| FitError::NoApplicableModel {
            n: obs.len(),
            reasons: candidates
                .iter()
                .filter_map(|c| match c {
                    Candidate::NotApplicable { kind, reason } => {
                        Some(format!("{}: {reason}", kind.name()))
                    }
                    Candidate::Fitted(_) => None,
                })
                .collect::<Vec<_>>()
                .join("; "),
        })?;
    Ok((best, candidates))
}

/// The `fit` JSON of CONTRACT.md (extra keys are additions).
#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    pub selected: &'static str,
    pub dofs: usize,
    pub params: ModelParams,
    pub config_range: [f64; 2],
    pub candidates: Vec<CandidateReport>,
    pub observations: usize,
    pub with_orientation: bool,
    pub sigma_pos_m: f64,
    pub sigma_orient_deg: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct CandidateReport {
    pub model: &'static str,
    pub applicable: bool,
    pub bic: Option<f64>,
    pub log_likelihood: Option<f64>,
    pub params_count: Option<usize>,
    pub outlier_ratio: Option<f64>,
    pub pos_error_m: Option<f64>,
    pub orient_error_deg: Option<f64>,
    pub dofs: Option<usize>,
    pub config_range: Option<[f64; 2]>,
    pub params: Option<ModelParams>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The candidate could not have been selected (its BIC lower bound was above the winner's)
    /// and was not refined: its numbers are those of a cheap estimate.
    pub pruned: bool,
}

fn range0(f: &FittedModel) -> [f64; 2] {
    f.config_range
        .first()
        .copied()
        .filter(|r| r[0] <= r[1])
        .unwrap_or([0.0, 0.0])
}

impl CandidateReport {
    pub fn from_candidate(c: &Candidate) -> Self {
        match c {
            Candidate::Fitted(f) => Self {
                model: f.kind().name(),
                applicable: true,
                bic: Some(f.bic),
                log_likelihood: Some(f.score.log_likelihood),
                params_count: Some(f.params_count),
                outlier_ratio: Some(f.score.gamma),
                pos_error_m: Some(f.pos_error_m),
                orient_error_deg: f.orient_error_rad.map(f64::to_degrees),
                dofs: Some(f.dofs()),
                config_range: Some(range0(f)),
                params: Some(f.model.params()),
                reason: None,
                pruned: f.pruned,
            },
            Candidate::NotApplicable { kind, reason } => Self {
                model: kind.name(),
                applicable: false,
                bic: None,
                log_likelihood: None,
                params_count: None,
                outlier_ratio: None,
                pos_error_m: None,
                orient_error_deg: None,
                dofs: None,
                config_range: None,
                params: None,
                reason: Some(reason.clone()),
                pruned: false,
            },
        }
    }
}

/// Fit, select and report (the library side of `mantis fit` and `POST /api/v1/articulation/fit`).
pub fn fit_report(observations: &[Observation], cfg: &FitConfig) -> Result<FitReport, FitError> {
    let (best, candidates) = fit_and_select(observations, cfg)?;
    Ok(FitReport {
        selected: best.kind().name(),
        dofs: best.dofs(),
        params: best.model.params(),
        config_range: range0(&best),
        candidates: candidates
            .iter()
            .map(CandidateReport::from_candidate)
            .collect(),
        observations: observations.len(),
        with_orientation: best.noise.with_rotation,
        sigma_pos_m: cfg.sigma_pos_m,
        sigma_orient_deg: cfg.sigma_orient_rad.to_degrees(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::Pose;
    use crate::synth::{SampleSpec, perturb, random_rotation};

    /// `n` observations of a screw at `radius_m` from its axis turned over `span_rad`, with
    /// noise and a share of gross outliers (anywhere within half a metre, any orientation).
    fn screw_track(
        pitch_m_per_rad: f64,
        span_rad: f64,
        radius_m: f64,
        spec: &SampleSpec,
        rng: &mut StdRng,
    ) -> Vec<Observation> {
        let axis = Vector3::new(0.1, -0.2, 1.0).normalize();
        let axis_point = Vector3::new(0.2, 0.1, 0.0);
        let (b1, _) = crate::pose::orthonormal_basis(&axis);
        let s = Screw {
            axis_point,
            axis,
            reference: Pose::new(
                axis_point + b1 * radius_m + axis * 0.3,
                UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
            ),
            pitch_m_per_rad,
        };
        // Beyond half a turn the track sweeps in time order, as a turned valve's does (the check
        // unwraps the angles along the track); within it the angles come in any order.
        let n = spec.n as f64;
        (0..spec.n)
            .map(|k| {
                let pose = if rng.random::<f64>() < spec.outlier_ratio {
                    let t = axis_point
                        + Vector3::new(
                            rng.random_range(-0.5..0.5),
                            rng.random_range(-0.5..0.5),
                            rng.random_range(-0.2..0.8),
                        );
                    Pose::new(t, random_rotation(rng))
                } else {
                    let q = if span_rad > std::f64::consts::PI {
                        span_rad * (k as f64 + rng.random::<f64>()) / n
                    } else {
                        rng.random_range(0.0..span_rad)
                    };
                    perturb(&s.forward(q), spec.sigma_pos_m, spec.sigma_orient_rad, rng)
                };
                Observation::pose(&pose)
            })
            .collect()
    }

    /// The selection score of the full screw fit (as it ran before the travel check), `None`
    /// when its screw is implausible.
    fn full_screw_fit(obs: &[Observation], cfg: &FitConfig) -> Option<f64> {
        let noise = noise_for(obs, cfg);
        let mut rng = StdRng::seed_from_u64(cfg.seed);
        let rev = fit_revolute(obs, &noise, cfg, &mut rng);
        let f = evaluate(
            fit_helical(obs, &noise, cfg, &mut rng, rev.as_ref())?,
            obs,
            &noise,
            cfg,
        );
        implausible_screw(&f, &noise)
            .is_none()
            .then(|| selection_score(&f))
    }

    fn rules_out(obs: &[Observation], noise: &NoiseModel) -> bool {
        screw_travel_bound_m(obs, noise)
            .is_some_and(|b| b < MIN_SCREW_TRAVEL_SIGMAS * noise.sigma_pos_m)
    }

    /// The travel check never rules out a screw that the full fit would have selected: screws
    /// with 1-20 σ of travel over 0.5 rad to two turns, 5 cm to 1 m from the axis, at three noise
    /// levels, 12-100 observations, with and without 20 % outliers. (Ruling out any other
    /// track can only remove a wrong screw.)
    #[test]
    fn travel_check_rules_out_no_screw_the_fit_would_select() {
        let mut wrong = Vec::new();
        let (mut screws, mut ruled_out) = (0, 0);
        for (sigma, deg) in [(0.002, 0.5), (0.005, 1.0), (0.02, 4.0)] {
            for n in [12usize, 30, 100] {
                for outliers in [0.0, 0.2] {
                    let spec = SampleSpec {
                        n,
                        sigma_pos_m: sigma,
                        sigma_orient_rad: f64::to_radians(deg),
                        outlier_ratio: outliers,
                        ..SampleSpec::default()
                    };
                    let cfg = spec.fit_config();
                    let noise = noise_for(&[Observation::pose(&Pose::identity())], &cfg);
                    for seed in 1..=3u64 {
                        let mut rng = StdRng::seed_from_u64(seed * 31 + n as u64);
                        for travel_sigmas in [1.0, 3.0, 5.0, 20.0] {
                            for span_rad in [0.5, 1.5, 3.0, 6.0, 12.0] {
                                for radius_m in [0.05, 0.25, 1.0] {
                                    let pitch = travel_sigmas * sigma / span_rad;
                                    let obs =
                                        screw_track(pitch, span_rad, radius_m, &spec, &mut rng);
                                    screws += 1;
                                    if !rules_out(&obs, &noise) {
                                        continue;
                                    }
                                    ruled_out += 1;
                                    let Some(screw) = full_screw_fit(&obs, &cfg) else {
                                        continue;
                                    };
                                    let others = FitConfig {
                                        models: vec![
                                            ModelKind::Rigid,
                                            ModelKind::Prismatic,
                                            ModelKind::Revolute,
                                            ModelKind::Gp,
                                        ],
                                        ..cfg.clone()
                                    };
                                    let best = fit_and_select(&obs, &others)
                                        .map_or(f64::INFINITY, |b| selection_score(&b.0));
                                    if screw < best {
                                        wrong.push(format!(
                                            "{travel_sigmas}σ over {span_rad} rad at {radius_m} m, σ \
                                             {sigma}, n {n}, γ {outliers}, seed {seed}: screw \
                                             {screw:.1} < {best:.1}"
                                        ));
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        assert!(
            wrong.is_empty(),
            "{} ruled out wrongly:\n{}",
            wrong.len(),
            wrong.join("\n")
        );
        // Not vacuous: some screws of 1σ are ruled out (36 of the 3240 tracks; the check is
        // conservative on single tracks, and settles structure pairs, below).
        assert!(ruled_out >= 20, "{ruled_out} of {screws} ruled out");
    }

    /// The pairs of a 10-part yardstick (hinges, and pairs that turn about the same axis without
    /// travel) are mostly settled before the screw is fitted: the speed-up of the structure.
    #[test]
    fn travel_check_settles_most_pairs_of_a_yardstick() {
        let mut rng = StdRng::seed_from_u64(8);
        let mt = crate::synth::yardstick_track(10, 100, &mut rng);
        let cfg = FitConfig {
            sigma_pos_m: 0.002,
            sigma_orient_rad: 1f64.to_radians(),
            ..FitConfig::default()
        };
        let pairs = mt.observed_pairs();
        let settled = pairs
            .iter()
            .filter(|(_, _, z)| {
                let c = crate::structure::relative_config(z, &cfg);
                rules_out(z, &noise_for(z, &c))
            })
            .count();
        assert!(
            settled * 3 >= pairs.len() * 2,
            "{settled} of {} pairs",
            pairs.len()
        );
    }
}
