//! MLESAC (sec. 4.1.1): hypotheses from minimal samples, scored by their data likelihood with
//! γ by EM, until a sample of all inliers has been drawn with 99 % probability.

use rand::RngExt;
use rand::rngs::StdRng;

use crate::config::FitConfig;
use crate::evaluate::log_ratios;
use crate::likelihood::{
    NoiseModel, em_outlier_ratio_with, gamma_log_prior_cost, mixture_ll_from_ratios,
};
use crate::model::LinkModel;
use crate::pose::Observation;

/// Hypotheses are scored on at most this many evenly spaced observations (preemptive
/// scoring); the best few are then re-scored on the whole track. Tracks are time-ordered, so an
/// even thinning keeps the whole motion.
const MLESAC_SUBSET: usize = 64;
const MLESAC_FINALISTS: usize = 3;

/// MLESAC: keep the hypothesis with the highest data likelihood (γ by EM for each), stop
/// adaptively once a sample of all inliers has been drawn with 99 % probability.
pub(super) fn mlesac(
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
            - gamma_log_prior_cost(cfg.outlier_prior_weight, gamma);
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
pub(super) fn spread_indices<const K: usize>(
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
