//! Reproductions of the thesis's experiments on priors and loops (sec. 4.4.2-4.4.3), as pure
//! functions over fixed-seed synthetic objects returning result rows; callers print and time
//! them (`mantis bench articulation`, `examples/repro_closed.rs`). The synthetic multi-part
//! objects they use are here too.
//!
//! - [`prior_prediction_experiment`] (Fig. 4.15): priors learned by Algorithm 2 from full door
//!   and drawer trajectories; a new door is observed up to 30-70 % of its range and the rest of
//!   its trajectory is predicted with and without the priors (eq. 4.46).
//! - [`loop_search_experiment`] (Fig. 4.18): on a closed four-bar linkage, the spanning tree,
//!   the neighbourhood search and the exhaustive enumeration of all graphs, with
//!   their BICs and the number of graphs each evaluates.

use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::closed::{
    ObjectFrames, enumerate_graphs, evaluate_graph, fit_pairs, neighbourhood_search,
};
use crate::cluster::{align_to_start, cluster_trajectories, fit_with_priors};
use crate::config::FitConfig;
use crate::error::ArticulationError;
use crate::fit::{fit_and_select, fit_model};
use crate::kinds::ModelKind;
use crate::likelihood::NoiseModel;
use crate::model::LinkModel;
use crate::pose::{Observation, Pose, perturb};
use crate::spanning_tree::minimum_spanning_tree;
use crate::synth::{SampleSpec, Truth, prediction_error, sample};

pub use crate::objects::{
    cabinet, four_bar, open_yardstick, structure_config, yardstick, yardstick_track,
};

/// One row of the Fig. 4.15 reproduction.
#[derive(Clone, Debug, Serialize)]
pub struct PriorRow {
    /// Fraction of the new door's opening range that was observed.
    pub observed_fraction: f64,
    pub runs: usize,
    /// Mean (over runs) of the mean distance of the unobserved rest of the trajectory
    /// (noise-free) to the model learned from the observed part alone.
    pub error_no_prior_m: f64,
    pub sd_no_prior_m: f64,
    /// The same with the learned priors (eq. 4.46).
    pub error_prior_m: f64,
    pub sd_prior_m: f64,
    /// Runs in which the partial track was merged into a prior cluster.
    pub merged_runs: usize,
    /// error_no_prior_m / error_prior_m.
    pub improvement: f64,
}

/// Noise of the prior experiment's end-effector positions.
pub const PRIOR_NOISE_POS_M: f64 = 0.01;
/// σ_pos assumed when fitting them: the thesis's fixed 0.05 m for Cody, which absorbs the
/// variations of the grasp point and of the start point the tracks are aligned to (a 1-2 cm
/// offset between runs would otherwise split one mechanism into several priors).
pub const PRIOR_SIGMA_POS_M: f64 = 0.03;
/// Observations per trajectory in the prior experiment.
pub const PRIOR_TRACK_LEN: usize = 40;

/// Handle positions (no orientation, as from Cody's hook) seen by a robot facing +x: a door of
/// `radius_m` opened by 90° towards the robot about a vertical hinge at `hinge`, whose handle
/// starts at `hinge − sign·radius·y` (`sign` +1 for a hinge on the left, −1 on the right), or a
/// drawer at `hinge` pulled 0.4 m towards the robot when `radius_m` is `None`.
pub fn opening_positions(
    radius_m: Option<f64>,
    sign: f64,
    hinge: Vector3<f64>,
    n: usize,
) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|k| {
            let u = k as f64 / (n.max(2) - 1) as f64;
            match radius_m {
                Some(r) => {
                    let a = u * std::f64::consts::FRAC_PI_2;
                    hinge + Vector3::new(-r * a.sin(), -sign * r * a.cos(), 0.0)
                }
                None => hinge + Vector3::new(-0.4 * u, 0.0, 0.0),
            }
        })
        .collect()
}

/// Position observations of `clean` with isotropic Gaussian noise.
pub fn noisy_positions(clean: &[Vector3<f64>], sigma: f64, rng: &mut StdRng) -> Vec<Observation> {
    clean
        .iter()
        .map(|p| {
            Observation::position(
                perturb(&Pose::new(*p, UnitQuaternion::identity()), sigma, 0.0, rng).translation_m,
            )
        })
        .collect()
}

/// Mean distance of the `truth` positions to their projections onto `model`.
pub fn projection_error(model: &LinkModel, noise: &NoiseModel, truth: &[Vector3<f64>]) -> f64 {
    let s: f64 = truth
        .iter()
        .map(|p| model.residual(&Observation::position(*p), noise).e_pos_m)
        .sum();
    s / truth.len().max(1) as f64
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Fig. 4.15: per run, priors are learned (Algorithm 2, randomized order) from the full
/// trajectories of a left-opening door (three runs), a right-opening door and a drawer (two
/// runs), each aligned to start at the origin; as with Cody's hook, the grasp point varies
/// between runs (radius 0.40 ± 0.005 m). A new run of the left door is then observed over
/// 30, 40, …, 70 % of its range, and the rest of its trajectory is predicted by projection onto
/// the model fitted with and without the priors.
pub fn prior_prediction_experiment(seed: u64, runs: usize) -> Vec<PriorRow> {
    let fractions = [0.3, 0.4, 0.5, 0.6, 0.7];
    let cfg = FitConfig {
        sigma_pos_m: PRIOR_SIGMA_POS_M,
        models: vec![ModelKind::Rigid, ModelKind::Prismatic, ModelKind::Revolute],
        ..FitConfig::default()
    };
    let n = PRIOR_TRACK_LEN;
    let mut without = vec![Vec::new(); fractions.len()];
    let mut with = vec![Vec::new(); fractions.len()];
    let mut merged = vec![0usize; fractions.len()];
    for run in 0..runs {
        let mut rng = StdRng::seed_from_u64(seed.wrapping_add(run as u64 * 7919));
        let mut hinge = || {
            Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(0.3..1.2),
            )
        };
        let mut kinds: Vec<(Option<f64>, f64, Vector3<f64>)> = Vec::new();
        for _ in 0..3 {
            kinds.push((Some(0.0), 1.0, hinge()));
        }
        kinds.push((Some(0.0), -1.0, hinge()));
        kinds.push((None, 1.0, hinge()));
        kinds.push((None, 1.0, hinge()));
        let new_hinge = hinge();
        let mut train: Vec<Vec<Observation>> = kinds
            .iter()
            .map(|&(r, sign, h)| {
                let r = r.map(|_| 0.40 + rng.random_range(-0.005..0.005));
                align_to_start(&noisy_positions(
                    &opening_positions(r, sign, h, n),
                    PRIOR_NOISE_POS_M,
                    &mut rng,
                ))
            })
            .collect();
        for k in (1..train.len()).rev() {
            let j = rng.random_range(0..=k);
            train.swap(k, j);
        }
        let Ok(priors) = cluster_trajectories(&train, &cfg) else {
            continue;
        };
        let radius = 0.40 + rng.random_range(-0.005..0.005);
        let truth = opening_positions(Some(radius), 1.0, new_hinge, n);
        let obs = noisy_positions(&truth, PRIOR_NOISE_POS_M, &mut rng);
        let origin = obs[0].position_m;
        let aligned = align_to_start(&obs);
        let truth: Vec<Vector3<f64>> = truth.iter().map(|p| p - origin).collect();
        for (fi, &f) in fractions.iter().enumerate() {
            let m = ((f * n as f64).round() as usize).clamp(3, n - 1);
            let partial = &aligned[..m];
            let rest = &truth[m..];
            let (Ok((alone, _)), Ok(pf)) = (
                fit_and_select(partial, &cfg),
                fit_with_priors(partial, &priors, &cfg),
            ) else {
                continue;
            };
            without[fi].push(projection_error(&alone.model, &alone.noise, rest));
            with[fi].push(projection_error(&pf.model.model, &pf.model.noise, rest));
            merged[fi] += usize::from(pf.merged_with.is_some());
        }
    }
    fractions
        .iter()
        .enumerate()
        .map(|(fi, &f)| {
            let (a, sa) = mean_sd(&without[fi]);
            let (b, sb) = mean_sd(&with[fi]);
            PriorRow {
                observed_fraction: f,
                runs: without[fi].len(),
                error_no_prior_m: a,
                sd_no_prior_m: sa,
                error_prior_m: b,
                sd_prior_m: sb,
                merged_runs: merged[fi],
                improvement: a / b.max(1e-12),
            }
        })
        .collect()
}

/// One run of the Fig. 4.18 reproduction.
#[derive(Clone, Debug, Serialize)]
pub struct LoopSearchRow {
    pub run: usize,
    /// Frames of the four-bar observed.
    pub n: usize,
    /// Whole-object BIC of the spanning tree, the neighbourhood search and the optimum.
    pub tree_bic: f64,
    pub search_bic: f64,
    pub optimum_bic: f64,
    /// (BIC − optimum) / |optimum|, the thesis's "% worse than optimal".
    pub tree_gap: f64,
    pub search_gap: f64,
    pub search_optimal: bool,
    pub search_evaluations: usize,
    pub full_evaluations: usize,
    pub search_is_loop: bool,
    pub search_dofs: usize,
}

/// Observation counts of the loop experiment's runs, cycled.
pub const LOOP_SAMPLE_COUNTS: [usize; 4] = [10, 20, 30, 40];

/// Fig. 4.18: for each run a closed four-bar with n = 10, 20, 30, 40 frames (cycled), the
/// spanning tree, the neighbourhood search from it, and the exhaustive enumeration
/// of all 38 connected graphs.
pub fn loop_search_experiment(seed: u64, runs: usize) -> Vec<LoopSearchRow> {
    let mut rows = Vec::new();
    for run in 0..runs {
        let n = LOOP_SAMPLE_COUNTS[run % LOOP_SAMPLE_COUNTS.len()];
        let mut rng = StdRng::seed_from_u64(seed.wrapping_add(run as u64 * 104_729));
        let (mt, sigma) = four_bar(n, &mut rng);
        let cfg = structure_config(sigma);
        let Ok(pairs) = fit_pairs(&mt, &cfg) else {
            continue;
        };
        let frames = ObjectFrames::new(&mt, &cfg);
        let tree = pairs.mask_of(&minimum_spanning_tree(pairs.parts, &pairs.costs()));
        let (Some(search), Ok(Some(full))) = (
            neighbourhood_search(&frames, &pairs, tree, seed ^ run as u64, usize::MAX),
            enumerate_graphs(&frames, &pairs, tree),
        ) else {
            continue;
        };
        // The search starts a graph's pose graphs from its neighbour's solution; the graph it
        // selects is scored again as the enumeration scores every graph, so the two compare on
        // the same optimisation.
        let Some(search_best) = evaluate_graph(&frames, &pairs, search.best.mask) else {
            continue;
        };
        let opt = full.best.bic;
        let gap = |b: f64| (b - opt) / opt.abs().max(1e-12);
        rows.push(LoopSearchRow {
            run,
            n,
            tree_bic: search.start.bic,
            search_bic: search_best.bic,
            optimum_bic: opt,
            tree_gap: gap(search.start.bic),
            search_gap: gap(search_best.bic),
            search_optimal: search.best.mask == full.best.mask || search_best.bic <= opt + 1e-9,
            search_evaluations: search.evaluations,
            full_evaluations: full.evaluations,
            search_is_loop: search.best.is_loop,
            search_dofs: search.best.dofs,
        });
    }
    rows
}

/// Every `step`-th observation, so that each track keeps about `max_len`.
pub fn thin_track(track: &[Observation], max_len: usize) -> Vec<Observation> {
    let n = track.len();
    if n <= max_len || max_len < 2 {
        return track.to_vec();
    }
    (0..max_len)
        .map(|k| track[k * (n - 1) / (max_len - 1)])
        .collect()
}

/// Fig. 4.15 on recorded tracks, by leave-one-out as in the thesis: each of the first
/// `held_out` tracks (or all when `None`) in turn is the new trajectory, the priors are
/// clustered (Algorithm 2) from all other tracks in a random order, and the model learned from
/// the first 30-70 % of the new track, with and without the priors, predicts the rest of it.
/// Tracks are aligned to start at the origin; the error is the mean distance of the remaining
/// observations (noisy: there is no ground truth) to the model.
pub fn prior_prediction_leave_one_out(
    tracks: &[Vec<Observation>],
    held_out: Option<usize>,
    cfg: &FitConfig,
    seed: u64,
) -> Result<Vec<PriorRow>, ArticulationError> {
    let fractions = [0.3, 0.4, 0.5, 0.6, 0.7];
    let aligned: Vec<Vec<Observation>> = tracks.iter().map(|t| align_to_start(t)).collect();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut without = vec![Vec::new(); fractions.len()];
    let mut with = vec![Vec::new(); fractions.len()];
    let mut merged = vec![0usize; fractions.len()];
    for h in 0..held_out.unwrap_or(tracks.len()).min(tracks.len()) {
        let mut train: Vec<Vec<Observation>> = aligned
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != h)
            .map(|(_, t)| t.clone())
            .collect();
        for k in (1..train.len()).rev() {
            let j = rng.random_range(0..=k);
            train.swap(k, j);
        }
        let priors = cluster_trajectories(&train, cfg)?;
        let test = &aligned[h];
        let n = test.len();
        // Three observations to learn from and one to predict, at the least.
        if n < 4 {
            continue;
        }
        let noise = NoiseModel::new(cfg.sigma_pos_m, cfg.sigma_orient_rad, false);
        for (fi, &f) in fractions.iter().enumerate() {
            let m = ((f * n as f64).round() as usize).clamp(3, n - 1);
            if m >= n {
                continue;
            }
            let partial = &test[..m];
            let rest: Vec<Vector3<f64>> = test[m..].iter().map(|o| o.position_m).collect();
            let alone = fit_and_select(partial, cfg)?.0;
            let pf = fit_with_priors(partial, &priors, cfg)?;
            without[fi].push(projection_error(&alone.model, &noise, &rest));
            with[fi].push(projection_error(&pf.model.model, &noise, &rest));
            merged[fi] += usize::from(pf.merged_with.is_some());
        }
    }
    Ok(fractions
        .iter()
        .enumerate()
        .map(|(fi, &f)| {
            let (a, sa) = mean_sd(&without[fi]);
            let (b, sb) = mean_sd(&with[fi]);
            PriorRow {
                observed_fraction: f,
                runs: without[fi].len(),
                error_no_prior_m: a,
                sd_no_prior_m: sa,
                error_prior_m: b,
                sd_prior_m: sb,
                merged_runs: merged[fi],
                improvement: a / b.max(1e-12),
            }
        })
        .collect())
}

/// The middle value (the upper one of an even count); NaN for none.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// One cell of the outlier sweep (Fig. 4.21-4.22): `kind` fitted to 100 samples of the
/// standard `truth` mechanism at σ 0.01 m with outlier ratio `gamma`; the medians over `runs`
/// (seeds 200, 201, …) of the estimated γ and of the prediction error against the noise-free
/// truth. None for an unknown truth name.
pub fn outlier_cell(truth: &str, kind: ModelKind, gamma: f64, runs: usize) -> Option<(f64, f64)> {
    let t = Truth::standard(truth)?;
    let (mut g, mut e) = (Vec::new(), Vec::new());
    for r in 0..runs {
        let mut rng = StdRng::seed_from_u64(200 + r as u64);
        let spec = SampleSpec {
            n: 100,
            sigma_pos_m: 0.01,
            outlier_ratio: gamma,
            ..SampleSpec::default()
        };
        let obs = sample(&t, &spec, &mut rng);
        if let Ok(f) = fit_model(kind, &obs, &spec.fit_config()) {
            g.push(f.score.gamma);
            e.push(prediction_error(&f.model, &t, &f.noise, 100, &mut rng).0);
        }
    }
    Some((median(g), median(e)))
}
