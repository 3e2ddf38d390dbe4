//! Fitting one candidate model (sec. 4.1.1): MLESAC from minimal samples, the best start among
//! its hypothesis and the closed-form fits of its inliers, refinement by Levenberg–Marquardt
//! with γ by EM (`crate::lm`), and the configuration made to grow along the track. A candidate
//! that cannot be selected gets its closed-form estimate only.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::config::FitConfig;
use crate::error::{ArticulationError, Inapplicable};
use crate::evaluate::{FittedModel, evaluate, log_ratios, noise_for};
use crate::gp::{fit_gp_evaluated, fit_gp_sketch};
use crate::kinds::ModelKind;
use crate::likelihood::{NoiseModel, em_outlier_ratio, outlier_responsibility, score};
use crate::lm;
use crate::model::{LinkModel, Prismatic, Rigid, Screw};
use crate::pose::{Observation, rotation_angle_between};

use super::mlesac::{mlesac, spread_indices};
use super::travel::{
    MIN_SCREW_TRAVEL_SIGMAS, implausible_screw, screw_travel_bound_m, straight_hinge,
};

fn refine(model: LinkModel, obs: &[Observation], noise: &NoiseModel, cfg: &FitConfig) -> LinkModel {
    lm::refine(
        model,
        obs,
        noise,
        cfg.outlier_prior_weight,
        cfg.refine_iterations as usize,
    )
}

/// [`refine`] of a start that is kept only if it ends above `target_ll`.
pub(super) fn refine_towards(
    model: LinkModel,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    target_ll: f64,
) -> LinkModel {
    lm::refine_towards(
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
    score(&buf, noise, 0.0, cfg.outlier_prior_weight, gamma).data_ll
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
    let ll = score(&buf, noise, 0.0, cfg.outlier_prior_weight, gamma).data_ll;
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
pub(super) fn normalise(model: LinkModel, obs: &[Observation], noise: &NoiseModel) -> LinkModel {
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
    .map_or_else(|| LinkModel::Rigid(Rigid::from_sample(&obs[0])), |(m, _)| m);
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

pub(super) fn fit_revolute(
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

pub(super) fn fit_helical(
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

/// Fit one kind of model.
pub fn fit_model(
    kind: ModelKind,
    obs: &[Observation],
    cfg: &FitConfig,
) -> Result<FittedModel, ArticulationError> {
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

/// Fit `kind` to `obs` with the track's noise, reusing the revolute fit for the screw's start
/// when there is one; `pruned`: the candidate cannot be selected, so only its cheap estimate is
/// made.
pub(super) fn fit_kind(
    kind: ModelKind,
    obs: &[Observation],
    noise: &NoiseModel,
    cfg: &FitConfig,
    rng: &mut StdRng,
    revolute: Option<&LinkModel>,
    pruned: bool,
) -> Result<FittedModel, ArticulationError> {
    let inapplicable = |reason| ArticulationError::NotApplicable {
        model: kind,
        reason,
    };
    if kind == ModelKind::Helical && !noise.with_rotation && !cfg.helical_position_only {
        return Err(inapplicable(Inapplicable::NeedsOrientations));
    }
    let need = kind.min_observations();
    if obs.len() < need {
        return Err(inapplicable(Inapplicable::TooFewObservations {
            need,
            got: obs.len(),
        }));
    }
    let degenerate = || inapplicable(Inapplicable::Degenerate);
    let model = match kind {
        ModelKind::Gp if pruned => {
            let mut f = fit_gp_sketch(obs, noise, cfg)?;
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
                return Err(inapplicable(Inapplicable::TravelBoundBelowNoise {
                    bound_m,
                    sigmas: MIN_SCREW_TRAVEL_SIGMAS,
                }));
            }
            let own;
            let rev = if revolute.is_some() {
                revolute
            } else {
                own = fit_revolute(obs, noise, cfg, rng);
                own.as_ref()
            };
            fit_helical(obs, noise, cfg, rng, rev).ok_or_else(degenerate)?
        }
        ModelKind::Gp => return fit_gp_evaluated(obs, noise, cfg),
    };
    let mut fitted = evaluate(model, obs, noise, cfg);
    fitted.pruned = pruned;
    if let Some(reason) =
        implausible_screw(&fitted, noise).or_else(|| straight_hinge(&fitted, noise))
    {
        return Err(inapplicable(reason));
    }
    Ok(fitted)
}
