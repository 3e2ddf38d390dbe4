//! `POST /api/v1/articulation/fit`: the `mantis fit` JSON for a track given in the body.

use axum::Json;
use mantis_articulation::{FitConfig, FitError, Observation};
use serde::Deserialize;
use serde_json::Value;
use utoipa::ToSchema;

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

/// Fit the candidate link models (rigid, prismatic, revolute, …) and select one by BIC.
#[utoipa::path(post, path = "/api/v1/articulation/fit", tag = "articulation",
    request_body = FitBody,
    responses(
        (status = 200, description = "`{\"selected\", \"dofs\", \"params\", \"config_range\", \"candidates\": […]}`", body = Object),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 422, description = "bad pose, bad noise or no model applies", body = ErrorBody),
    ))]
pub async fn fit(ApiJson(body): ApiJson<FitBody>) -> Result<Json<Value>, ApiError> {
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
    serde_json::to_value(&report)
        .map(Json)
        .map_err(|e| ApiError::internal(format!("fit report: {e}")))
}

fn fit_error(e: FitError) -> ApiError {
    let code = match &e {
        FitError::BadConfig(_) => "invalid_config",
        FitError::BadObservation(_) => "invalid_pose",
        FitError::NoObservations => "no_observations",
        FitError::NotApplicable { .. } | FitError::NoApplicableModel { .. } => {
            "no_applicable_model"
        }
        #[allow(unreachable_patterns)] // a variant added later still answers 422
        _ => "invalid_body",
    };
    ApiError::unprocessable(code, e.to_string())
}
