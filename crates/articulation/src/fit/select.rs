//! Selection (eq. 4.34-4.35): every candidate fitted in the order rigid, prismatic, revolute,
//! helical, GP, those that cannot beat the best BIC so far even with a perfect fit left at
//! their cheap estimate, and the lowest BIC (a screw's raised by its prior) selected.

use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::config::FitConfig;
use crate::error::{ArticulationError, Inapplicable};
use crate::evaluate::{FittedModel, bic_lower_bound, evaluate, least_complexity, noise_for};
use crate::kinds::ModelKind;
use crate::model::{LinkModel, Screw};
use crate::pose::Observation;

use super::candidates::{fit_kind, normalise, refine_towards};

/// Outcome for one candidate: fitted, or not applicable with the reason.
#[derive(Clone, Debug)]
pub enum Candidate {
    Fitted(Box<FittedModel>),
    NotApplicable {
        kind: ModelKind,
        reason: Inapplicable,
    },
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

/// Fit every candidate of `cfg.models`; candidates that cannot be fitted are reported as such.
pub(crate) fn fit_all(
    obs: &[Observation],
    cfg: &FitConfig,
) -> Result<Vec<Candidate>, ArticulationError> {
    cfg.validate()?;
    if obs.is_empty() {
        return Err(ArticulationError::NoObservations);
    }
    let noise = noise_for(obs, cfg);
    let mut kinds = cfg.models.clone();
    kinds.sort();
    let mut out: Vec<Candidate> = Vec::with_capacity(kinds.len());
    let mut revolute: Option<LinkModel> = None;
    let mut best_bic = f64::INFINITY;
    for kind in kinds {
        let mut rng = StdRng::seed_from_u64(cfg.seed ^ (kind as u64).wrapping_mul(0x9e37_79b9));
        let params = least_complexity(kind, obs.len(), &noise, cfg);
        let pruned = cfg.prune_hopeless && bic_lower_bound(&noise, obs.len(), params) > best_bic;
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
            Err(ArticulationError::NotApplicable { reason, .. }) => {
                out.push(Candidate::NotApplicable { kind, reason });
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
pub(crate) const SCREW_PRIOR_BIC: f64 = 8.0;

/// BIC plus the model prior ([`SCREW_PRIOR_BIC`]): what [`select`] minimises.
pub(crate) fn selection_score(f: &FittedModel) -> f64 {
    match f.kind() {
        ModelKind::Helical => f.bic + SCREW_PRIOR_BIC,
        _ => f.bic,
    }
}

/// The candidate with the lowest BIC (eq. 4.35), a screw's raised by [`SCREW_PRIOR_BIC`].
pub(crate) fn select(candidates: &[Candidate]) -> Option<&FittedModel> {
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
) -> Result<(FittedModel, Vec<Candidate>), ArticulationError> {
    let candidates = fit_all(obs, cfg)?;
    let best =
        select(&candidates)
            .cloned()
            .ok_or_else(|| ArticulationError::NoApplicableModel {
                n: obs.len(),
                reasons: candidates
                    .iter()
                    .filter_map(|c| match c {
                        Candidate::NotApplicable { kind, reason } => Some((*kind, *reason)),
                        Candidate::Fitted(_) => None,
                    })
                    .collect(),
            })?;
    Ok((best, candidates))
}
