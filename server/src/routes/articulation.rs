//! `POST /api/v1/articulation/fit`: the `mantis fit` JSON for a track given in the body.

use axum::Json;
use mantis_articulation::{ArticulationError, FitConfig, Observation};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

use super::api_view;
use crate::error::{ApiError, ApiJson, ErrorBody};

/// One track of the moving part in the frame of the fixed part.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FitBody {
    /// `[x, y, z]` (position only) or `[x, y, z, qx, qy, qz, qw]`, metres.
    #[schema(example = json!([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]]))]
    pub poses: Vec<Vec<f64>>,
    /// Position noise, metres (default 0.01).
    pub sigma_pos: Option<f64>,
    /// Orientation noise, degrees (default 10).
    pub sigma_orient_deg: Option<f64>,
    /// Candidate models, e.g. `["rigid", "prismatic", "revolute"]` (default: all).
    pub models: Option<Vec<String>>,
    /// Random seed of the robust estimation.
    pub seed: Option<u64>,
}

/// The selected link model and every candidate (the `mantis fit --format json` report).
#[derive(Serialize, Deserialize, ToSchema)]
pub struct FitReport {
    /// The model chosen by BIC: `rigid`, `prismatic`, `revolute`, `gp`, …
    #[schema(example = "prismatic")]
    pub selected: String,
    /// Degrees of freedom of the selected model.
    pub dofs: u32,
    /// The selected model's parameters (rigid: `position`, `orientation`; prismatic:
    /// `origin`, `axis_dir`; revolute: `axis_point`, `axis_dir`, `radius`; gp:
    /// `latent_dims`), metres and radians.
    #[schema(value_type = Object)]
    pub params: Value,
    /// `[q_min, q_max]` of the observed configurations (metres or radians).
    pub config_range: [f64; 2],
    pub candidates: Vec<FitCandidate>,
    /// Observations fitted.
    pub observations: u64,
    /// Whether the track has orientations.
    pub with_orientation: bool,
    pub sigma_pos_m: f64,
    pub sigma_orient_deg: f64,
}

/// One candidate model and how well it fits; the numbers are absent when it does not
/// apply.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct FitCandidate {
    #[schema(example = "revolute")]
    pub model: String,
    pub applicable: bool,
    #[schema(required = true)]
    pub bic: Option<f64>,
    #[schema(required = true)]
    pub log_likelihood: Option<f64>,
    #[schema(required = true)]
    pub params_count: Option<u32>,
    #[schema(required = true)]
    pub outlier_ratio: Option<f64>,
    #[schema(required = true)]
    pub pos_error_m: Option<f64>,
    #[schema(required = true)]
    pub orient_error_deg: Option<f64>,
    #[schema(required = true)]
    pub dofs: Option<u32>,
    #[schema(required = true)]
    pub config_range: Option<[f64; 2]>,
    #[schema(required = true, value_type = Option<Object>)]
    pub params: Option<Value>,
    /// Why the model does not apply.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Not refined, because it could not have been selected: its numbers are those of a
    /// cheap estimate.
    pub pruned: bool,
}

/// Fit the candidate link models (rigid, prismatic, revolute, …) and select one by BIC.
#[utoipa::path(post, path = "/api/v1/articulation/fit", tag = "articulation", operation_id = "fit_articulation",
    request_body = FitBody,
    responses(
        (status = 200, description = "the selected model and every candidate", body = FitReport),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 422, description = "bad pose, bad noise or no model applies", body = ErrorBody),
    ))]
pub async fn fit(ApiJson(body): ApiJson<FitBody>) -> Result<Json<FitReport>, ApiError> {
    let mut cfg = FitConfig::default();
    if let Some(s) = body.sigma_pos {
        cfg.sigma_pos_m = s;
    }
    if let Some(d) = body.sigma_orient_deg {
        cfg.sigma_orient_rad = d.to_radians();
    }
    if let Some(models) = &body.models {
        cfg.models = FitConfig::parse_models(&models.join(",")).map_err(fit_error)?;
    }
    if let Some(seed) = body.seed {
        cfg.seed = seed;
    }
    cfg.validate().map_err(fit_error)?;
    let observations = body
        .poses
        .iter()
        .enumerate()
        .map(|(i, p)| {
            Observation::from_slice(p)
                .map_err(|e| ApiError::unprocessable("invalid_pose", format!("poses[{i}]: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    // Fitting takes up to seconds of CPU; keep it off the async workers.
    let report =
        tokio::task::spawn_blocking(move || mantis_articulation::fit_report(&observations, &cfg))
            .await
            .map_err(|e| ApiError::internal(format!("fit task: {e}")))?
            .map_err(fit_error)?;
    Ok(Json(api_view(&report)?))
}

fn fit_error(e: ArticulationError) -> ApiError {
    let code = match &e {
        ArticulationError::BadConfig { .. } => "invalid_config",
        ArticulationError::BadObservation(_) => "invalid_pose",
        ArticulationError::NoObservations => "no_observations",
        ArticulationError::NotApplicable { .. } | ArticulationError::NoApplicableModel { .. } => {
            "no_applicable_model"
        }
        ArticulationError::BadStructure(_) => "invalid_body",
    };
    ApiError::unprocessable(code, e.to_string())
}
