//! The `fit` JSON of CONTRACT.md: the selected model and every candidate.

use serde::Serialize;

use crate::config::FitConfig;
use crate::error::ArticulationError;
use crate::evaluate::FittedModel;
use crate::model::ModelParams;
use crate::pose::Observation;

use super::select::{Candidate, fit_and_select};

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
    fn from_candidate(c: &Candidate) -> Self {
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
                reason: Some(reason.to_string()),
                pruned: false,
            },
        }
    }
}

/// Fit, select and report (the library side of `mantis fit` and `POST /api/v1/articulation/fit`).
pub fn fit_report(
    observations: &[Observation],
    cfg: &FitConfig,
) -> Result<FitReport, ArticulationError> {
    fit_and_report(observations, cfg).map(|(_, report)| report)
}

/// The selected model and its report from one fit, for callers that use both (the door
/// session drives the arm by the model and shows the report).
pub fn fit_and_report(
    observations: &[Observation],
    cfg: &FitConfig,
) -> Result<(FittedModel, FitReport), ArticulationError> {
    let (best, candidates) = fit_and_select(observations, cfg)?;
    let report = FitReport {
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
    };
    Ok((best, report))
}

impl FitReport {
    /// The report of a track that was shifted by `-by` before fitting (to start at the
    /// origin), told in the track's own frame: every model's positions moved by `by`.
    #[must_use]
    pub fn translated(mut self, by: &nalgebra::Vector3<f64>) -> FitReport {
        self.params = self.params.translated(by);
        for c in &mut self.candidates {
            c.params = c.params.as_ref().map(|p| p.translated(by));
        }
        self
    }
}
