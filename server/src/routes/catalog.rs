//! What can be started: robots, scenes, their objects, session kinds.

use axum::Json;
use axum::extract::State;
use mantis_engine::Action;
use serde_json::Value;

use super::{run, unexpected};
use crate::AppState;
use crate::error::{ApiError, ApiPath, ErrorBody};
use crate::routes::actions::outcome_json;

/// The robots the simulator knows.
#[utoipa::path(get, path = "/api/v1/robots", tag = "catalog",
    responses((status = 200, description = "`{\"robots\": [\"pr2\", …]}`", body = Object)))]
pub async fn robots(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(run(&state, Action::ListRobots).await?)))
}

/// The scenes the simulator knows.
#[utoipa::path(get, path = "/api/v1/scenes", tag = "catalog",
    responses((status = 200, description = "`{\"scenes\": [\"kitchen\", …]}`", body = Object)))]
pub async fn scenes(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(run(&state, Action::ListScenes).await?)))
}

/// The articulated objects of one scene.
#[utoipa::path(get, path = "/api/v1/scenes/{scene}/objects", tag = "catalog",
    params(("scene" = String, Path, description = "scene name, e.g. `kitchen`")),
    responses(
        (status = 200, description = "`{\"scene\": …, \"objects\": [\"drawer\", …]}`", body = Object),
        (status = 422, description = "unknown scene; the message lists the valid ones", body = ErrorBody),
    ))]
pub async fn objects(
    State(state): State<AppState>,
    ApiPath(scene): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    let outcome = run(
        &state,
        Action::ListObjects {
            scene: scene.clone(),
        },
    )
    .await?;
    match outcome {
        mantis_engine::Outcome::Objects(objects) => Ok(Json(
            serde_json::json!({ "scene": scene, "objects": objects }),
        )),
        other => Err(unexpected("list_objects", &other)),
    }
}

/// The session kinds the engine can start.
#[utoipa::path(get, path = "/api/v1/kinds", tag = "catalog",
    responses((status = 200, description = "`{\"kinds\": [\"teleop\", \"reach\", …]}`", body = Object)))]
pub async fn kinds(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    Ok(Json(outcome_json(run(&state, Action::ListKinds).await?)))
}
