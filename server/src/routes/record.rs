//! Recording demonstrations: the episode controls of a `record` session (start an episode,
//! end it early and store it, re-record it, discard it). The arm itself moves through the
//! teleop routes.

use axum::Json;
use axum::extract::State;
use mantis_engine::{Action, EpisodeCommand, Outcome};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::{api_view, run, unexpected};
use crate::AppState;
use crate::error::{ApiError, ApiJson, ApiPath, ErrorBody};

#[derive(Deserialize, ToSchema)]
pub struct EpisodeBody {
    /// `start`, `end` (store it as a demonstration), `rerecord` or `discard`.
    #[schema(value_type = String, example = "end")]
    pub command: EpisodeCommand,
}

/// Where a recording session's episodes stand.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct EpisodeStatus {
    #[schema(example = "pick_place")]
    pub task: String,
    /// The episode being recorded (or the next one), from 1.
    pub episode: u32,
    pub recording: bool,
    pub frames: usize,
    pub duration_s: f64,
    /// The store's ids of the demonstrations saved so far.
    pub saved: Vec<i64>,
    pub discarded: u32,
    /// What the last command did, in words.
    pub last: String,
}

/// Start, end, re-record or discard an episode (recording sessions).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/episode", tag = "teleop", operation_id = "episode",
    params(("id" = String, Path, description = "session id")),
    request_body = EpisodeBody,
    responses(
        (status = 200, description = "the episodes now", body = EpisodeStatus),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 409, description = "emergency-stopped, not running, or not a recording session", body = ErrorBody),
        (status = 422, description = "no episode to end, one already recording, too short", body = ErrorBody),
    ))]
pub async fn episode(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiJson(b): ApiJson<EpisodeBody>,
) -> Result<Json<EpisodeStatus>, ApiError> {
    match run(
        &state,
        Action::Episode {
            session: id,
            command: b.command,
        },
    )
    .await?
    {
        Outcome::Episode(s) => Ok(Json(api_view(&s)?)),
        other => Err(unexpected("episode", &other)),
    }
}

#[derive(Deserialize, ToSchema)]
pub struct ObstacleBody {
    /// `box`, `u_shape`, or `none` to take it away.
    #[schema(value_type = String, example = "box")]
    pub obstacle: mantis_engine::ObstacleKind,
    /// Where its centre goes (world, m); default: across the demonstrated path.
    #[serde(default)]
    #[schema(example = json!([0.55, 0.0, 0.82]))]
    pub at_m: Option<[f64; 3]>,
}

/// Place an obstacle the teacher never saw while a teach session reproduces its task.
#[utoipa::path(post, path = "/api/v1/sessions/{id}/obstacle", tag = "teleop", operation_id = "place_obstacle",
    params(("id" = String, Path, description = "session id")),
    request_body = ObstacleBody,
    responses(
        (status = 200, description = "placed: the next step avoids it", body = super::Ack),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 409, description = "emergency-stopped, not running, or not a teach session", body = ErrorBody),
        (status = 422, description = "unknown obstacle or bad position", body = ErrorBody),
    ))]
pub async fn place_obstacle(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiJson(b): ApiJson<ObstacleBody>,
) -> Result<Json<super::Ack>, ApiError> {
    super::run_ack(
        &state,
        Action::PlaceObstacle {
            session: id,
            obstacle: b.obstacle,
            at_m: b.at_m,
        },
    )
    .await
}
