//! Demonstrations in the store: list them, delete bad takes (ids, or one whole task; asked
//! first: without `confirm=true` nothing goes and the 409 says what would), trim their idle
//! ends, and replay one in the workshop (a `replay` session, streamed like any other).

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use mantis_engine::{Action, Outcome, ReplayOptions, SessionKind, SessionSpec};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::sessions::Session;
use super::{api_view, run, unexpected};
use crate::AppState;
use crate::error::{ApiError, ApiJson, ApiPath, ApiQuery, ErrorBody};

/// A stored demonstration.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct Demonstration {
    pub id: i64,
    #[schema(example = "pick_place")]
    pub task: String,
    /// The robot it was shown to (empty: imported without one).
    #[schema(example = "pr2")]
    pub robot: String,
    /// The recording session it came from.
    #[schema(required = true)]
    pub session_id: Option<i64>,
    pub frames: usize,
    pub duration_s: f64,
    /// The objects it tracks.
    #[schema(example = json!(["mug", "table_a", "table_b"]))]
    pub objects: Vec<String>,
    /// The joints it recorded.
    pub joints: Vec<String>,
    /// `teleop`, `generated`, an imported file's name.
    #[schema(required = true, example = "teleop")]
    pub source: Option<String>,
    pub created_at_unix_s: f64,
}

#[derive(Serialize, Deserialize, ToSchema)]
pub struct DemonstrationList {
    pub demonstrations: Vec<Demonstration>,
}

#[derive(Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    /// Only this task's.
    pub task: Option<String>,
}

/// Stored demonstrations (of one task, or all), oldest first.
#[utoipa::path(get, path = "/api/v1/demonstrations", tag = "demonstrations", operation_id = "list_demonstrations",
    params(ListQuery),
    responses(
        (status = 200, description = "the demonstrations", body = DemonstrationList),
        (status = 400, description = "bad query", body = ErrorBody),
        (status = 409, description = "the server records nothing", body = ErrorBody),
    ))]
pub async fn list(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<ListQuery>,
) -> Result<Json<DemonstrationList>, ApiError> {
    match run(&state, Action::ListDemonstrations { task: q.task }).await? {
        Outcome::Demonstrations(d) => Ok(Json(DemonstrationList {
            demonstrations: api_view(&d)?,
        })),
        other => Err(unexpected("list_demonstrations", &other)),
    }
}

#[derive(Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct DeleteQuery {
    /// Comma-separated ids (`3,5`), or leave out and name a `task`.
    #[param(example = "3,5")]
    pub ids: Option<String>,
    /// Every demonstration of this task.
    pub task: Option<String>,
    /// `true` deletes; anything else only answers (409) what would be deleted.
    pub confirm: Option<bool>,
}

#[derive(Serialize, Deserialize, ToSchema)]
pub struct Deleted {
    pub deleted: Vec<Demonstration>,
}

/// Delete demonstrations by ids or one whole task (there is no delete-all), all or nothing.
/// Without `confirm=true` nothing is deleted: the 409 names what would be.
#[utoipa::path(delete, path = "/api/v1/demonstrations", tag = "demonstrations", operation_id = "delete_demonstrations",
    params(DeleteQuery),
    responses(
        (status = 200, description = "deleted", body = Deleted),
        (status = 400, description = "bad query (an id that is not an integer)", body = ErrorBody),
        (status = 404, description = "an id is not in the store: nothing deleted", body = ErrorBody),
        (status = 409, description = "`confirmation_required` (what would go), or the server records nothing", body = ErrorBody),
        (status = 422, description = "neither ids nor a task, both, or a task without demonstrations", body = ErrorBody),
    ))]
pub async fn delete(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<DeleteQuery>,
) -> Result<Json<Deleted>, ApiError> {
    let ids = match q.ids.as_deref() {
        None => Vec::new(),
        Some(list) => list
            .split(',')
            .map(|s| {
                s.trim().parse::<i64>().map_err(|_| {
                    ApiError::bad_request(
                        "invalid_query",
                        format!("ids: '{s}' is not an integer (ids=3,5)"),
                    )
                })
            })
            .collect::<Result<_, _>>()?,
    };
    let action = Action::DeleteDemonstrations {
        ids,
        task: q.task,
        confirm: q.confirm.unwrap_or(false),
    };
    match run(&state, action).await? {
        Outcome::Deleted(d) => Ok(Json(Deleted {
            deleted: api_view(&d)?,
        })),
        other => Err(unexpected("delete_demonstrations", &other)),
    }
}

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TrimBody {
    pub ids: Vec<i64>,
    /// Idle below this hand speed (m/s); default 0.01.
    #[serde(default)]
    pub speed_threshold_m_s: Option<f64>,
    /// Only answer what would be cut.
    #[serde(default)]
    pub dry_run: bool,
}

/// What trimming did to one demonstration.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct TrimmedDemo {
    pub id: i64,
    pub frames_before: usize,
    pub frames_after: usize,
    pub trimmed_front: usize,
    pub trimmed_back: usize,
    /// False: nothing moves that fast; left whole.
    pub moving: bool,
}

#[derive(Serialize, Deserialize, ToSchema)]
pub struct TrimAnswer {
    pub trimmed: Vec<TrimmedDemo>,
}

/// Cut the idle start and end of demonstrations, all checked before any is written.
#[utoipa::path(post, path = "/api/v1/demonstrations/trim", tag = "demonstrations", operation_id = "trim_demonstrations",
    request_body = TrimBody,
    responses(
        (status = 200, description = "what was (or would be) cut", body = TrimAnswer),
        (status = 404, description = "an id is not in the store: nothing trimmed", body = ErrorBody),
        (status = 409, description = "the server records nothing", body = ErrorBody),
        (status = 422, description = "no ids, or a threshold that is not a positive speed", body = ErrorBody),
    ))]
pub async fn trim(
    State(state): State<AppState>,
    ApiJson(b): ApiJson<TrimBody>,
) -> Result<Json<TrimAnswer>, ApiError> {
    let action = Action::TrimDemonstrations {
        ids: b.ids,
        speed_threshold_m_s: b.speed_threshold_m_s,
        dry_run: b.dry_run,
    };
    match run(&state, action).await? {
        Outcome::Trimmed(t) => Ok(Json(TrimAnswer {
            trimmed: api_view(&t)?,
        })),
        other => Err(unexpected("trim_demonstrations", &other)),
    }
}

#[derive(Deserialize, ToSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct ReplayBody {
    /// The robot that replays; default: the one it was shown to, else `pr2`.
    #[serde(default)]
    #[schema(example = "pr2")]
    pub robot: Option<String>,
    /// The demonstration's pace times this (0.1..4); default 1 for joint angles recorded on
    /// this robot, 0.5 when the arm follows the hand.
    #[serde(default)]
    pub speed: Option<f64>,
    /// The arm that replays.
    #[serde(default)]
    pub arm: Option<String>,
}

/// Replay one demonstration in the workshop: a `replay` session (its report says how
/// closely the arm followed and whether the task got done).
#[utoipa::path(post, path = "/api/v1/demonstrations/{demo}/replay", tag = "demonstrations", operation_id = "replay_demonstration",
    params(("demo" = i64, Path, description = "the demonstration's store id")),
    request_body(content = ReplayBody, description = "optional; `{}` takes the defaults"),
    responses(
        (status = 201, description = "the replay session, started", body = Session),
        (status = 404, description = "no such demonstration", body = ErrorBody),
        (status = 409, description = "the server records nothing", body = ErrorBody),
        (status = 422, description = "bad speed, unknown robot or arm", body = ErrorBody),
        (status = 429, description = "too many sessions are active", body = ErrorBody),
    ))]
pub async fn replay(
    State(state): State<AppState>,
    ApiPath(demo): ApiPath<i64>,
    ApiJson(b): ApiJson<ReplayBody>,
) -> Result<(StatusCode, Json<Session>), ApiError> {
    let robot = match b.robot {
        Some(r) => r,
        None => shown_to(&state, demo).await?,
    };
    let mut spec = SessionSpec::new(
        SessionKind::Replay,
        &robot,
        SessionKind::Replay.default_scene(),
    );
    spec.replay = Some(Box::new(ReplayOptions {
        demo,
        speed: b.speed,
        arm: b.arm,
    }));
    match run(&state, Action::StartSession(spec)).await? {
        Outcome::Session(info) => Ok((StatusCode::CREATED, Json(api_view(&info)?))),
        other => Err(unexpected("start_session", &other)),
    }
}

/// The robot demonstration `demo` was shown to, else `pr2`; an unknown id is a 404 here.
async fn shown_to(state: &AppState, demo: i64) -> Result<String, ApiError> {
    match run(state, Action::ListDemonstrations { task: None }).await? {
        Outcome::Demonstrations(all) => match all.into_iter().find(|d| d.id == demo) {
            Some(d) if !d.robot.is_empty() => Ok(d.robot),
            Some(_) => Ok("pr2".into()),
            None => Err(ApiError::from(
                mantis_engine::EngineError::UnknownDemonstration { id: demo },
            )),
        },
        other => Err(unexpected("list_demonstrations", &other)),
    }
}
