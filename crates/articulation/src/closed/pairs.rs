//! The link model of every pair of parts, selected as for one track, with a GP that is known
//! to be selected left pending until a scored graph needs it.

use crate::config::FitConfig;
use crate::error::{ArticulationError, StructureError};
use crate::evaluate::{FittedModel, candidate_bic_lower_bound, least_complexity, noise_for};
use crate::fit::{fit_all, fit_and_select, select, selection_score};
use crate::gp::{fit_gp_evaluated, fit_gp_sketch, fit_gp_until};
use crate::kinds::ModelKind;
use crate::multitrack::{MultiTrack, relative_config};
use crate::par;
use crate::pose::Observation;
use crate::spanning_tree::{find_root, lazy_kruskal};

/// Graphs are sets of pair indices; 128 pairs allow 16 parts.
pub type GraphMask = u128;

/// Largest number of parts a graph mask can hold.
pub const MAX_PARTS: usize = 16;

/// The selected model of one pair of parts, for z_ij = y_i ⊖ y_j with i < j. When the GP is
/// known to be selected before its hyper-parameter search (its estimate without the search
/// already beats every parametric candidate), the search runs only once the model is asked for:
/// most pairs of a large object are never in a graph the structure search scores.
#[derive(Clone, Debug)]
pub struct PairModel {
    pub i: usize,
    pub j: usize,
    model: std::sync::OnceLock<FittedModel>,
    pending: Option<Box<PendingGp>>,
}

/// A GP selected for a pair, not yet fitted: what its fit needs and what is known before it.
#[derive(Clone, Debug)]
struct PendingGp {
    z: Vec<Observation>,
    cfg: FitConfig,
    /// The first of the GP's variants (in the fit's order, the one without the hyper-parameter
    /// search first) that beat every parametric candidate: one of the variants the fit
    /// compares, so the selected GP's BIC is at most this one's.
    sketch: FittedModel,
    /// The GP's perfect-fit BIC bound ((`candidate_bic_lower_bound`)) and its fewest
    /// parameters (one latent dimension).
    min_bic: f64,
    min_params: usize,
}

impl PairModel {
    /// A pair whose model is already selected.
    fn fitted(i: usize, j: usize, model: FittedModel) -> Self {
        Self {
            i,
            j,
            model: model.into(),
            pending: None,
        }
    }

    /// The selected model (the GP's hyper-parameter search runs here the first time, when it
    /// was left pending).
    pub fn model(&self) -> &FittedModel {
        self.model.get_or_init(|| {
            let p = self
                .pending
                .as_ref()
                .expect("a pair without a model has a pending GP");
            let noise = noise_for(&p.z, &p.cfg);
            // The fit `fit_and_select` runs; with its variants it cannot fail.
            fit_gp_evaluated(&p.z, &noise, &p.cfg).unwrap_or_else(|_| p.sketch.clone())
        })
    }

    /// The BIC the search orders candidate edges by: the selected model's, or for a pending GP
    /// that of the variant that showed it wins (an upper bound), so the order does not depend
    /// on which pairs were fitted so far.
    pub(crate) fn order_bic(&self) -> f64 {
        match &self.pending {
            Some(p) => p.sketch.bic,
            None => self.model().bic,
        }
    }

    /// A lower bound on the selected model's BIC that needs no fit.
    pub(crate) fn bic_lower_bound(&self) -> f64 {
        match &self.pending {
            Some(p) => p.min_bic,
            None => self.model().bic,
        }
    }

    /// Lower bounds on the selected model's parameter count and DOFs that need no fit.
    pub(crate) fn min_params(&self) -> usize {
        match &self.pending {
            Some(p) => p.min_params,
            None => self.model().params_count,
        }
    }

    pub(crate) fn min_dofs(&self) -> usize {
        match &self.pending {
            Some(_) => 1,
            None => self.model().dofs(),
        }
    }

    /// Whether the selected model is a GP (known without fitting it).
    pub(crate) fn is_gp(&self) -> bool {
        self.pending.is_some() || self.model().kind() == ModelKind::Gp
    }

    /// Whether the pair's GP was left pending (whether or not it has been fitted since).
    pub(super) fn has_pending_gp(&self) -> bool {
        self.pending.is_some()
    }

    /// Whether the selected model is known without a fit still to run.
    pub fn is_fitted(&self) -> bool {
        self.model.get().is_some()
    }
}

/// The link model of every pair of parts that is observed together.
#[derive(Clone, Debug)]
pub struct PairModels {
    pub parts: usize,
    pub pairs: Vec<PairModel>,
}

impl PairModels {
    /// `(i, j, BIC)` of every pair, for the spanning tree (every pending GP is fitted).
    pub fn costs(&self) -> Vec<(usize, usize, f64)> {
        self.pairs
            .iter()
            .map(|e| (e.i, e.j, e.model().bic))
            .collect()
    }

    /// The selected model of pair `e`.
    pub fn model(&self, e: usize) -> &FittedModel {
        self.pairs[e].model()
    }

    /// [`crate::minimum_spanning_tree`] over the pair BICs, fitting a pending GP only
    /// when Kruskal's algorithm reaches its lower bound (the same tree, see
    /// [`crate::lazy_spanning_tree`]).
    pub fn spanning_tree(&self) -> Vec<usize> {
        let endpoints: Vec<(usize, usize)> = self.pairs.iter().map(|pm| (pm.i, pm.j)).collect();
        lazy_kruskal(
            self.parts,
            &endpoints,
            |e| {
                let pm = &self.pairs[e];
                if pm.pending.is_none() || pm.is_fitted() {
                    (pm.model().bic, true)
                } else {
                    (pm.bic_lower_bound(), false)
                }
            },
            |e| self.model(e).bic,
        )
    }

    pub fn mask_of(&self, pair_indices: &[usize]) -> GraphMask {
        pair_indices.iter().fold(0, |m, &e| m | (1 << e))
    }

    pub fn edges_of(&self, mask: GraphMask) -> Vec<usize> {
        (0..self.pairs.len())
            .filter(|&e| mask >> e & 1 == 1)
            .collect()
    }

    /// Whether the edges of `mask` connect all parts.
    pub(crate) fn connects(&self, mask: GraphMask) -> bool {
        let mut parent: Vec<usize> = (0..self.parts).collect();
        let mut groups = self.parts;
        for e in self.edges_of(mask) {
            let (a, b) = (
                find_root(&mut parent, self.pairs[e].i),
                find_root(&mut parent, self.pairs[e].j),
            );
            if a != b {
                parent[a] = b;
                groups -= 1;
            }
        }
        groups <= 1
    }

    /// Every graph over the fitted pairs that connects all parts (exhaustive; small objects).
    pub fn connected_graphs(&self) -> Result<Vec<GraphMask>, ArticulationError> {
        let m = self.pairs.len();
        if m > 20 {
            return Err(StructureError::TooManyPairs { pairs: m, max: 20 }.into());
        }
        Ok((1..(1u128 << m)).filter(|&g| self.connects(g)).collect())
    }
}

/// Fit and select a link model for every pair of parts seen together in at least 2 frames.
pub fn fit_pairs(track: &MultiTrack, cfg: &FitConfig) -> Result<PairModels, ArticulationError> {
    let p = track.parts.len();
    if p > MAX_PARTS {
        return Err(StructureError::TooManyParts {
            parts: p,
            max: MAX_PARTS,
        }
        .into());
    }
    let observed = track.observed_pairs();
    // In pair order, so the first error is the one a sequential loop would meet.
    let fitted = par::map(observed.len(), par::threads(cfg.threads), |k| {
        let z = &observed[k].2;
        select_pair(z, &relative_config(z, cfg))
    });
    let pairs = observed
        .iter()
        .zip(fitted)
        .map(|(&(i, j, _), selected)| {
            Ok(match selected? {
                Ok(model) => PairModel::fitted(i, j, model),
                Err(pending) => PairModel {
                    i,
                    j,
                    model: std::sync::OnceLock::new(),
                    pending: Some(pending),
                },
            })
        })
        .collect::<Result<_, ArticulationError>>()?;
    Ok(PairModels { parts: p, pairs })
}

/// [`fit_and_select`] of one pair, except that a GP which its estimate without the
/// hyper-parameter search already shows to be selected is left pending (`Err`).
fn select_pair(
    z: &[Observation],
    cfg: &FitConfig,
) -> Result<Result<FittedModel, Box<PendingGp>>, ArticulationError> {
    let eager = || fit_and_select(z, cfg).map(|(m, _)| Ok(m));
    let parametric: Vec<ModelKind> = cfg
        .models
        .iter()
        .copied()
        .filter(|&k| k != ModelKind::Gp)
        .collect();
    if !cfg.models.contains(&ModelKind::Gp) || parametric.is_empty() || !cfg.prune_hopeless {
        return eager();
    }
    // The parametric candidates are fitted exactly as `fit_all` fits them before the GP.
    let param_cfg = FitConfig {
        models: parametric,
        ..cfg.clone()
    };
    let Ok(candidates) = fit_all(z, &param_cfg) else {
        return eager();
    };
    let param = select(&candidates).cloned();
    let param_score = param.as_ref().map_or(f64::INFINITY, selection_score);
    let noise = noise_for(z, cfg);
    let min_bic = candidate_bic_lower_bound(ModelKind::Gp, z, cfg);
    if min_bic > param_score {
        // `fit_all` prunes the GP; its estimate cannot be selected either.
        return Ok(Ok(param.expect("a finite score has a model")));
    }
    // The GP's variants in the fit's order (the one without the search first), until one beats
    // the parametric candidates: the GP is then selected, and the rest can wait.
    let sketch = fit_gp_sketch(z, &noise, cfg).ok();
    match fit_gp_until(z, &noise, cfg, sketch, param_score) {
        Ok((gp, true)) if gp.bic < param_score => Ok(Ok(gp)),
        Ok((gp, false)) => {
            let min_params = least_complexity(ModelKind::Gp, z.len(), &noise, cfg);
            Ok(Err(Box::new(PendingGp {
                z: z.to_vec(),
                cfg: cfg.clone(),
                sketch: gp,
                min_bic,
                min_params,
            })))
        }
        Ok(_) if param.is_some() => Ok(Ok(param.expect("checked"))),
        _ => eager(),
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    use super::*;
    use crate::fit::{MIN_SCREW_TRAVEL_SIGMAS, screw_travel_bound_m};
    use crate::objects::yardstick_track;

    /// The pairs of a 10-part yardstick (hinges, and pairs that turn about the same axis without
    /// travel) are mostly settled before the screw is fitted: the speed-up of the structure.
    #[test]
    fn travel_check_settles_most_pairs_of_a_yardstick() {
        let mut rng = StdRng::seed_from_u64(8);
        let mt = yardstick_track(10, 100, &mut rng);
        let cfg = FitConfig {
            sigma_pos_m: 0.002,
            sigma_orient_rad: 1f64.to_radians(),
            ..FitConfig::default()
        };
        let pairs = mt.observed_pairs();
        let settled = pairs
            .iter()
            .filter(|(_, _, z)| {
                let noise = noise_for(z, &relative_config(z, &cfg));
                screw_travel_bound_m(z, &noise)
                    .is_some_and(|b| b < MIN_SCREW_TRAVEL_SIGMAS * noise.sigma_pos_m)
            })
            .count();
        assert!(
            settled * 3 >= pairs.len() * 2,
            "{settled} of {} pairs",
            pairs.len()
        );
    }
}
