//! Emergency stop: one session or all of them, and the release. A stopped session keeps
//! its arm targets frozen and its base still, and refuses motion until released.

use axum::Json;
use axum::extract::State;
use mantis_engine::{Action, Outcome};
use serde_json::Value;

use super::{run, unexpected};
use crate::AppState;
use crate::error::{ApiError, ApiPath, ErrorBody};
use crate::routes::actions::outcome_json;
use crate::routes::sessions::session_json;

/// Emergency-stop one session.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/estop", tag = "safety",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "the session (`estopped: true`)", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn estop_session(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    one_session(&state, Action::EmergencyStop { session: Some(id) }).await
}

/// Release the emergency stop of one session.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/release", tag = "safety",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "the session (`estopped: false`)", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn release_session(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    one_session(&state, Action::ReleaseStop { session: Some(id) }).await
}

/// Emergency-stop every session.
#[utoipa::path(post, path = "/api/v1/estop", tag = "safety",
    responses((status = 200, description = "`{\"sessions\": [...]}`, each `estopped`", body = Object)))]
pub async fn estop_all(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(
        run(&state, Action::EmergencyStop { session: None }).await?,
    )))
}

/// Release the emergency stop of every session.
#[utoipa::path(post, path = "/api/v1/release", tag = "safety",
    responses((status = 200, description = "`{\"sessions\": [...]}`", body = Object)))]
pub async fn release_all(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(
        run(&state, Action::ReleaseStop { session: None }).await?,
    )))
}

async fn one_session(state: &AppState, action: Action) -> Result<Json<Value>, ApiError> {
    let kind = action.kind();
    match run(state, action).await? {
        Outcome::Sessions(infos) if infos.len() == 1 => Ok(Json(session_json(&infos[0]))),
        Outcome::Session(info) => Ok(Json(session_json(&info))),
        other => Err(unexpected(kind.as_str(), &other)),
    }
}
