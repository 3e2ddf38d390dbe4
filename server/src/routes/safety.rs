//! Emergency stop: one session or all of them, and the release. A stopped session keeps
//! its arm targets frozen and its base still, and refuses motion until released.

use axum::Json;
use axum::extract::State;
use mantis_engine::{Action, Outcome};

use super::sessions::{Session, SessionList};
use super::{api_view, run, unexpected};
use crate::AppState;
use crate::error::{ApiError, ApiPath, ErrorBody};

/// Emergency-stop one session.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/estop", tag = "safety", operation_id = "emergency_stop_session",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "the session (`estopped: true`)", body = Session),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn estop_session(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Session>, ApiError> {
    one_session(&state, Action::EmergencyStop { session: Some(id) }).await
}

/// Release the emergency stop of one session.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/release", tag = "safety", operation_id = "release_stop_session",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "the session (`estopped: false`)", body = Session),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn release_session(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Session>, ApiError> {
    one_session(&state, Action::ReleaseStop { session: Some(id) }).await
}

/// Emergency-stop every session.
#[utoipa::path(post, path = "/api/v1/estop", tag = "safety", operation_id = "emergency_stop",
    responses((status = 200, description = "every session, each `estopped`", body = SessionList)))]
pub async fn estop_all(State(state): State<AppState>) -> Result<Json<SessionList>, ApiError> {
    all_sessions(&state, Action::EmergencyStop { session: None }).await
}

/// Release the emergency stop of every session.
#[utoipa::path(post, path = "/api/v1/release", tag = "safety", operation_id = "release_stop",
    responses((status = 200, description = "every session", body = SessionList)))]
pub async fn release_all(State(state): State<AppState>) -> Result<Json<SessionList>, ApiError> {
    all_sessions(&state, Action::ReleaseStop { session: None }).await
}

async fn one_session(state: &AppState, action: Action) -> Result<Json<Session>, ApiError> {
    let kind = action.kind();
    match run(state, action).await? {
        Outcome::Sessions(infos) if infos.len() == 1 => Ok(Json(api_view(&infos[0])?)),
        Outcome::Session(info) => Ok(Json(api_view(&info)?)),
        other => Err(unexpected(kind.as_str(), &other)),
    }
}

async fn all_sessions(state: &AppState, action: Action) -> Result<Json<SessionList>, ApiError> {
    let kind = action.kind();
    match run(state, action).await? {
        Outcome::Sessions(infos) => Ok(Json(SessionList {
            sessions: api_view(&infos)?,
        })),
        other => Err(unexpected(kind.as_str(), &other)),
    }
}
