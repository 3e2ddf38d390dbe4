//! Sessions: start one, list them, look at one, pause, resume, stop it, read its state
//! and its learned models.

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use mantis_engine::{Action, Outcome, SessionSpec};
use serde::Deserialize;
use serde_json::Value;
use utoipa::ToSchema;

use super::{run, unexpected};
use crate::AppState;
use crate::error::{ApiError, ApiJson, ApiPath, ErrorBody};
use crate::routes::actions::outcome_json;

/// The body of `POST /api/v1/sessions` (the engine's `SessionSpec`).
#[derive(Deserialize, ToSchema)]
#[allow(dead_code)] // documents the shape; the handler parses `SessionSpec` itself
pub struct CreateSession {
    /// Session kind: `teleop`, `reach`, … (`GET /api/v1/kinds`).
    #[schema(example = "reach")]
    pub kind: String,
    /// Robot name (`GET /api/v1/robots`); default `pr2`.
    #[schema(example = "cody")]
    pub robot: Option<String>,
    /// Scene name (`GET /api/v1/scenes`); default `kitchen`.
    #[schema(example = "kitchen")]
    pub scene: Option<String>,
    /// Restrict the session to one object of the scene.
    #[schema(example = "drawer")]
    pub object: Option<String>,
    /// Random seed of the session's simulation; default 0.
    pub seed: Option<u64>,
    /// Trials for kinds that repeat; default 1.
    #[schema(minimum = 1, maximum = 1000)]
    pub trials: Option<u32>,
}

/// Start a session; it runs on its own simulation until it completes or is stopped.
#[utoipa::path(post, path = "/api/v1/sessions", tag = "sessions",
    request_body = CreateSession,
    responses(
        (status = 201, description = "the new session (`id`, `spec`, `status`, `progress`, …)", body = Object),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 422, description = "unknown kind, robot, scene or object; the message lists the valid names", body = ErrorBody),
        (status = 429, description = "too many sessions are active", body = ErrorBody),
    ))]
pub async fn create(
    State(state): State<AppState>,
    ApiJson(spec): ApiJson<SessionSpec>,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    match run(&state, Action::StartSession(spec)).await? {
        Outcome::Session(info) => Ok((StatusCode::CREATED, Json(session_json(&info)))),
        other => Err(unexpected("start_session", &other)),
    }
}

/// Every session, running or finished.
#[utoipa::path(get, path = "/api/v1/sessions", tag = "sessions",
    responses((status = 200, description = "`{\"sessions\": [...]}`", body = Object)))]
pub async fn list(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(run(&state, Action::ListSessions).await?)))
}

/// One session: status, progress, message, e-stop flag and, once it has one, its result.
#[utoipa::path(get, path = "/api/v1/sessions/{id}", tag = "sessions",
    params(("id" = String, Path, description = "session id, e.g. `s1`")),
    responses(
        (status = 200, description = "the session", body = Object),
        (status = 404, description = "unknown session; the message lists the valid ids", body = ErrorBody),
    ))]
pub async fn get(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    session_outcome(&state, Action::GetSession { session: id }).await
}

/// Pause a running session (its simulation stops advancing).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/pause", tag = "sessions",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "the session", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 409, description = "the session is not running", body = ErrorBody),
    ))]
pub async fn pause(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    session_outcome(&state, Action::PauseSession { session: id }).await
}

/// Resume a paused session.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/resume", tag = "sessions",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "the session", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 409, description = "the session is finished", body = ErrorBody),
    ))]
pub async fn resume(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    session_outcome(&state, Action::ResumeSession { session: id }).await
}

/// Stop a session for good; answers once it has stopped.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/stop", tag = "sessions",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "the session", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn stop(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    session_outcome(&state, Action::StopSession { session: id }).await
}

/// The latest robot state of a session: joints, base pose, tool frames, objects.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/state", tag = "sessions",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "`RobotState` (`sim_time_s`, `q`, `qd`, `effort`, `base`, …)", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn state(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(
        run(&state, Action::GetState { session: id }).await?,
    )))
}

/// What the session has learned so far (articulation models, body schema, …).
#[utoipa::path(get, path = "/api/v1/sessions/{id}/models", tag = "sessions",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "the session's models", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn models(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(
        run(&state, Action::GetModels { session: id }).await?,
    )))
}

pub(crate) fn session_json(info: &mantis_engine::SessionInfo) -> Value {
    serde_json::to_value(info).unwrap_or_default()
}

async fn session_outcome(state: &AppState, action: Action) -> Result<Json<Value>, ApiError> {
    let kind = action.kind();
    match run(state, action).await? {
        Outcome::Session(info) => Ok(Json(session_json(&info))),
        other => Err(unexpected(kind.as_str(), &other)),
    }
}

/// Which sensors to stream to the telemetry sink, and how often.
#[derive(Deserialize, ToSchema)]
pub struct SensorsBody {
    /// Sensor names (every streamable kind of that name) or `name:kind`
    /// (`rgb_camera`, `depth_camera`, `tactile`, `force_torque`, `gripper`,
    /// `accelerometer`); empty stops streaming.
    #[serde(default)]
    #[schema(example = json!(["head_camera", "r_gripper_l_finger_tactile"]))]
    pub sensors: Vec<String>,
    /// Readings per simulated second, at most 30; default 5.
    #[serde(default = "default_rate_hz")]
    #[schema(example = 5.0)]
    pub rate_hz: f64,
}

fn default_rate_hz() -> f64 {
    5.0
}

/// Stream a session's sensors (camera and depth images, tactile arrays, forces) to the
/// telemetry sink under `sensors/<session>/…`.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/sensors", tag = "sessions",
    params(("id" = String, Path, description = "session id")),
    request_body = SensorsBody,
    responses(
        (status = 200, description = "`{\"streams\": {...}, \"readings\": [...]}`", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 422, description = "unknown sensor (the valid ones are listed) or bad rate", body = ErrorBody),
    ))]
pub async fn sensors(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiJson(b): ApiJson<SensorsBody>,
) -> Result<Json<Value>, ApiError> {
    run(
        &state,
        Action::StreamSensors {
            session: id.clone(),
            sensors: b.sensors,
            rate_hz: b.rate_hz,
        },
    )
    .await?;
    Ok(Json(sensors_json(&state, &id)))
}

/// The session's latest sensor readings and what it streams.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/sensors", tag = "sessions",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "`{\"streams\": {...}, \"readings\": [{name, kind, sim_time_s, values}]}`", body = Object),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn sensor_readings(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    // Unknown ids get the engine's own 404 with the valid ids.
    run(
        &state,
        Action::GetSession {
            session: id.clone(),
        },
    )
    .await?;
    Ok(Json(sensors_json(&state, &id)))
}

fn sensors_json(state: &AppState, id: &str) -> Value {
    let snap = state.engine.snapshot();
    let view = snap.sessions.iter().find(|v| v.info.id == id);
    serde_json::json!({
        "session": id,
        "streams": view.map(|v| serde_json::to_value(&v.streams).unwrap_or_default()),
        "readings": view.map(|v| serde_json::to_value(&v.sensors).unwrap_or_default()),
    })
}
