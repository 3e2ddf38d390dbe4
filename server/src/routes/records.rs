//! The store: sessions recorded by this server and earlier runs, with their tracks and
//! streams (`mantis store` reads the same database from the command line).

use axum::Json;
use axum::extract::State;
use mantis_engine::Action;
use serde::Deserialize;
use serde_json::Value;
use utoipa::IntoParams;

use super::run;
use crate::AppState;
use crate::error::{ApiError, ApiPath, ApiQuery, ErrorBody};
use crate::routes::actions::outcome_json;

#[derive(Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    /// At most this many sessions, newest first (default 50).
    #[param(minimum = 1, maximum = 10000)]
    pub limit: Option<u32>,
}

/// Recorded sessions, newest first: kind, robot, scene, parameters, status, outcome,
/// error, timings.
#[utoipa::path(get, path = "/api/v1/records", tag = "records",
    params(ListQuery),
    responses(
        (status = 200, description = "`{\"records\": [{\"id\", \"label\", \"kind\", \"status\", \"outcome\", …}]}`", body = Object),
        (status = 400, description = "bad query", body = ErrorBody),
        (status = 409, description = "the server records nothing", body = ErrorBody),
    ))]
pub async fn list(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<ListQuery>,
) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(
        run(&state, Action::ListRecords { limit: q.limit }).await?,
    )))
}

/// One recorded session with its tracks (`ee/<arm>`, `base`) and streams (`q`,
/// `sensor/<name>`).
#[utoipa::path(get, path = "/api/v1/records/{record}", tag = "records",
    params(("record" = i64, Path, description = "the store id (`record` of a session)")),
    responses(
        (status = 200, description = "`{\"session\": {…}, \"tracks\": […], \"streams\": […]}`", body = Object),
        (status = 400, description = "the id is not an integer", body = ErrorBody),
        (status = 404, description = "no such record", body = ErrorBody),
        (status = 409, description = "the server records nothing", body = ErrorBody),
    ))]
pub async fn get(
    State(state): State<AppState>,
    ApiPath(record): ApiPath<i64>,
) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(
        run(&state, Action::GetRecord { record }).await?,
    )))
}
