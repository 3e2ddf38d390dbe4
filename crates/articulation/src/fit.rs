//! Fitting (sec. 4.1.1): MLESAC from minimal sample sets, refinement by Levenberg–Marquardt
//! on the robustly weighted residuals with γ by EM (see [`crate::lm`]), evaluation by projection onto the model (eq. 4.26-4.32) and BIC
//! selection (eq. 4.34).

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::config::{FitConfig, ModelKind};
use crate::likelihood::{
    NoiseModel, Score, bic, em_outlier_ratio, em_outlier_ratio_with, mixture_ll,
    outlier_responsibility, score,
};
use crate::model::{Config, LinkModel, ModelParams};
use crate::parametric::{Prismatic, Rigid, Screw};
use crate::pose::Observation;
use crate::{FitError, gp};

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
    let ll_of = |h: &LinkModel, set: &[Observation], buf: &mut Vec<f64>, ratios: &mut Vec<f64>| {
        log_ratios(h, set, noise, buf);
        let gamma = em_outlier_ratio_with(buf, 0.5, 10, ratios);
        let ll = mixture_ll(buf, noise.outlier_ll(), gamma)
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
        let Some(h) = hypothesis(rng, attempts) else {
            continue;
        };
        it += 1;
        let (ll, gamma) = ll_of(&h, scored, &mut buf, &mut ratios);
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
        .map(|(h, _, _)| {
            let (ll, g) = ll_of(&h, obs, &mut buf, &mut ratios);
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

fn better(
    a: LinkModel,
    b: Option<LinkModel>,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
) -> LinkModel {
    match b {
        Some(b) if data_ll(&b, obs, noise, cfg) > data_ll(&a, obs, noise, cfg) => b,
        _ => a,
    }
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
    // EM: the ML estimate for given responsibilities is the weighted mean.
    let mut current = best;
    for _ in 0..5 {
        let w = inlier_weights(&current, obs, noise);
        if w.iter().sum::<f64>() < 0.5 {
            break;
        }
        let next = LinkModel::Rigid(Rigid::weighted_fit(obs, &w));
        current = better(current, Some(next), obs, noise, cfg);
    }
    current
}

fn fit_prismatic(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
) -> Option<LinkModel> {
    let n = obs.len();
    let (h, _) = mlesac(
        obs,
        noise,
        cfg,
        2,
        |r, _| {
            let [i, j] = spread_indices::<2>(r, obs, 4.0 * noise.sigma_pos_m);
            Prismatic::from_samples(&obs[i], &obs[j]).map(LinkModel::Prismatic)
        },
        rng,
    )?;
    let w = inlier_weights(&h, obs, noise);
    let ls = Prismatic::weighted_fit(obs, &w).map(LinkModel::Prismatic);
    let all = Prismatic::weighted_fit(obs, &vec![1.0; n]).map(LinkModel::Prismatic);
    let start = better(better(h, ls, obs, noise, cfg), all, obs, noise, cfg);
    Some(normalise(refine(start, obs, noise, cfg), obs, noise))
}

fn fit_revolute(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
) -> Option<LinkModel> {
    let n = obs.len();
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
    let w = inlier_weights(&h, obs, noise);
    let ls = Screw::weighted_circle_fit(obs, &w).map(LinkModel::Revolute);
    let all = Screw::weighted_circle_fit(obs, &vec![1.0; n]).map(LinkModel::Revolute);
    let start = better(better(h, ls, obs, noise, cfg), all, obs, noise, cfg);
    Some(normalise(refine(start, obs, noise, cfg), obs, noise))
}

fn fit_helical(
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
    revolute: Option<&LinkModel>,
) -> Option<LinkModel> {
    // Start from the revolute fit with the least-squares pitch of the travel along its axis.
    let from_revolute = revolute.and_then(|m| match m {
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
    });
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
    let refined = match (from_revolute, sampled) {
        (Some(a), Some(b)) => better(
            refine(a, obs, noise, cfg),
            Some(refine(b, obs, noise, cfg)),
            obs,
            noise,
            cfg,
        ),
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
    fit_kind(kind, obs, &noise, cfg, &mut rng, None)
}

fn fit_kind(
    kind: ModelKind,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
    revolute: Option<&LinkModel>,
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
        ModelKind::Rigid => fit_rigid(obs, noise, cfg, rng),
        ModelKind::Prismatic => fit_prismatic(obs, noise, cfg, rng).ok_or_else(degenerate)?,
        ModelKind::Revolute => fit_revolute(obs, noise, cfg, rng).ok_or_else(degenerate)?,
        ModelKind::Helical => {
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
        ModelKind::Gp => LinkModel::Gp(Box::new(gp::fit_gp(obs, noise, cfg)?)),
    };
    let fitted = evaluate(model, obs, noise, cfg);
    // A screw whose travel along its axis over the observed range is within the noise is a
    // hinge fitted to noise: only the revolute model may claim it.
    if let (LinkModel::Helical(s), Some(r)) = (&fitted.model, fitted.config_range.first()) {
        let travel_m = s.pitch_m_per_rad.abs() * (r[1] - r[0]).abs();
        if travel_m < 2.0 * noise.sigma_pos_m {
            return Err(FitError::NotApplicable {
                model: kind.name(),
                reason: format!(
                    "travel along the axis {travel_m:.4} m is below twice the position noise: a hinge"
                ),
            });
        }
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
    for kind in kinds {
        let mut rng = StdRng::seed_from_u64(cfg.seed ^ (kind as u64).wrapping_mul(0x9e37_79b9));
        match fit_kind(kind, obs, &noise, cfg, &mut rng, revolute.as_ref()) {
            Ok(f) => {
                if kind == ModelKind::Revolute {
                    revolute = Some(f.model.clone());
                }
                // The screw's estimate with zero pitch seeds the hinge too: each refinement
                // only finds a local optimum, and the hinge must never lose to a screw merely
                // for having started worse. (When the screw explains no more than the hinge,
                // the hinge already wins on parameters and the reseed is skipped.)
                if let (ModelKind::Helical, LinkModel::Helical(s)) = (kind, &f.model)
                    && let Some(Candidate::Fitted(rev)) =
                        out.iter_mut().find(|c| c.kind() == ModelKind::Revolute)
                    && f.score.data_ll > rev.score.data_ll
                {
                    let seed = LinkModel::Revolute(Screw {
                        pitch_m_per_rad: 0.0,
                        ..s.clone()
                    });
                    let alt = normalise(refine(seed, obs, &noise, cfg), obs, &noise);
                    let alt = evaluate(alt, obs, &noise, cfg);
                    if alt.bic < rev.bic {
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

/// The candidate with the lowest BIC (eq. 4.35).
pub fn select(candidates: &[Candidate]) -> Option<&FittedModel> {
    candidates
        .iter()
        .filter_map(Candidate::fitted)
        .filter(|f| f.bic.is_finite())
        .min_by(|a, b| a.bic.total_cmp(&b.bic))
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
