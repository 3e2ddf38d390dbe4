//! The store: sessions recorded by this server and by other processes sharing its data
//! folder, with their tracks and streams (`mantis store` reads the same database from the
//! command line).

use axum::Json;
use axum::extract::State;
use mantis_engine::{Action, Outcome};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::{IntoParams, ToSchema};

use super::{api_view, run, unexpected};
use crate::AppState;
use crate::error::{ApiError, ApiPath, ApiQuery, ErrorBody};

#[derive(Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    /// At most this many sessions, newest first (default 50).
    #[param(minimum = 1, maximum = 10000)]
    pub limit: Option<u32>,
}

/// One recorded session.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct SessionRecord {
    /// The store id.
    pub id: i64,
    #[schema(required = true)]
    pub label: Option<String>,
    #[schema(example = "teleop")]
    pub kind: String,
    #[schema(example = "pr2")]
    pub robot: String,
    #[schema(example = "kitchen")]
    pub scene: String,
    /// What the session was started with.
    #[schema(value_type = Object)]
    pub params: Value,
    /// `running`, `stopped`, `completed`, `failed`, …
    #[schema(example = "completed")]
    pub status: String,
    /// The session's report, when it left one.
    #[schema(required = true, value_type = Option<Object>)]
    pub outcome: Option<Value>,
    /// Why the session failed.
    #[schema(required = true)]
    pub error: Option<String>,
    pub started_at_unix_s: f64,
    #[schema(required = true)]
    pub finished_at_unix_s: Option<f64>,
    /// Simulated seconds the session ran.
    #[schema(required = true)]
    pub sim_duration_s: Option<f64>,
}

/// Recorded sessions, newest first.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct RecordList {
    pub records: Vec<SessionRecord>,
}

/// A track of poses a session recorded (or that was imported).
#[derive(Serialize, Deserialize, ToSchema)]
pub struct TrackInfo {
    pub id: i64,
    #[schema(required = true)]
    pub session_id: Option<i64>,
    /// `ee/<arm>` (a tool frame) or `base`.
    #[schema(example = "ee/r_arm")]
    pub name: String,
    /// Where it came from: `recorded`, `api`, or the imported file's name.
    #[schema(required = true)]
    pub source: Option<String>,
    pub created_at_unix_s: f64,
    /// False while recording, and forever if the recording process died.
    pub complete: bool,
    pub samples: i64,
    pub with_orientation: bool,
    #[schema(required = true)]
    pub t_first_s: Option<f64>,
    #[schema(required = true)]
    pub t_last_s: Option<f64>,
}

/// A stream of scalar or vector samples a session recorded.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct StreamInfo {
    pub id: i64,
    pub session_id: i64,
    /// `q` (joint positions) or `sensor/<name>`.
    #[schema(example = "q")]
    pub name: String,
    #[schema(required = true)]
    pub unit: Option<String>,
    pub created_at_unix_s: f64,
    /// False while recording, and forever if the recording process died.
    pub complete: bool,
    pub samples: i64,
    #[schema(required = true)]
    pub t_first_s: Option<f64>,
    #[schema(required = true)]
    pub t_last_s: Option<f64>,
}

/// One recorded session with what it recorded.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct RecordDetail {
    pub session: SessionRecord,
    pub tracks: Vec<TrackInfo>,
    pub streams: Vec<StreamInfo>,
}

/// Recorded sessions, newest first: kind, robot, scene, parameters, status, outcome,
/// error, timings.
#[utoipa::path(get, path = "/api/v1/records", tag = "records", operation_id = "list_records",
    params(ListQuery),
    responses(
        (status = 200, description = "the recorded sessions", body = RecordList),
        (status = 400, description = "bad query", body = ErrorBody),
        (status = 409, description = "the server records nothing", body = ErrorBody),
        (status = 422, description = "`limit` out of range", body = ErrorBody),
    ))]
pub async fn list(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<ListQuery>,
) -> Result<Json<RecordList>, ApiError> {
    match run(&state, Action::ListRecords { limit: q.limit }).await? {
        Outcome::Records(rows) => Ok(Json(RecordList {
            records: api_view(&rows)?,
        })),
        other => Err(unexpected("list_records", &other)),
    }
}

/// One recorded session with its tracks (`ee/<arm>`, `base`) and streams (`q`,
/// `sensor/<name>`).
#[utoipa::path(get, path = "/api/v1/records/{record}", tag = "records", operation_id = "get_record",
    params(("record" = i64, Path, description = "the store id (`record` of a session)")),
    responses(
        (status = 200, description = "the record", body = RecordDetail),
        (status = 400, description = "the id is not an integer", body = ErrorBody),
        (status = 404, description = "no such record", body = ErrorBody),
        (status = 409, description = "the server records nothing", body = ErrorBody),
    ))]
pub async fn get(
    State(state): State<AppState>,
    ApiPath(record): ApiPath<i64>,
) -> Result<Json<RecordDetail>, ApiError> {
    match run(&state, Action::GetRecord { record }).await? {
        Outcome::Record(view) => Ok(Json(api_view(&view)?)),
        other => Err(unexpected("get_record", &other)),
    }
}
