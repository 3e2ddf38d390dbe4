//! What can be started: robots, scenes, their objects, session kinds.

use axum::Json;
use axum::extract::State;
use mantis_engine::{Action, Outcome};
use serde::Serialize;
use utoipa::ToSchema;

use super::{run, unexpected};
use crate::AppState;
use crate::error::{ApiError, ApiPath, ErrorBody};

/// The robots the simulator knows.
#[derive(Serialize, ToSchema)]
pub struct RobotList {
    #[schema(example = json!(["pr2", "cody", "zora"]))]
    pub robots: Vec<String>,
}

/// The scenes the simulator knows.
#[derive(Serialize, ToSchema)]
pub struct SceneList {
    #[schema(example = json!(["kitchen"]))]
    pub scenes: Vec<String>,
}

/// The articulated objects of one scene.
#[derive(Serialize, ToSchema)]
pub struct ObjectList {
    #[schema(example = "kitchen")]
    pub scene: String,
    #[schema(example = json!(["drawer", "fridge_door"]))]
    pub objects: Vec<String>,
}

/// The session kinds the engine can start, in the order they are offered.
#[derive(Serialize, ToSchema)]
pub struct KindList {
    #[schema(example = json!(["teleop", "reach"]))]
    pub kinds: Vec<String>,
}

/// The robots the simulator knows.
#[utoipa::path(get, path = "/api/v1/robots", tag = "catalog", operation_id = "list_robots",
    responses((status = 200, description = "robot names", body = RobotList)))]
pub async fn robots(State(state): State<AppState>) -> Result<Json<RobotList>, ApiError> {
    match run(&state, Action::ListRobots).await? {
        Outcome::Robots(robots) => Ok(Json(RobotList { robots })),
        other => Err(unexpected("list_robots", &other)),
    }
}

/// The scenes the simulator knows.
#[utoipa::path(get, path = "/api/v1/scenes", tag = "catalog", operation_id = "list_scenes",
    responses((status = 200, description = "scene names", body = SceneList)))]
pub async fn scenes(State(state): State<AppState>) -> Result<Json<SceneList>, ApiError> {
    match run(&state, Action::ListScenes).await? {
        Outcome::Scenes(scenes) => Ok(Json(SceneList { scenes })),
        other => Err(unexpected("list_scenes", &other)),
    }
}

/// The articulated objects of one scene.
#[utoipa::path(get, path = "/api/v1/scenes/{scene}/objects", tag = "catalog", operation_id = "list_objects",
    params(("scene" = String, Path, description = "scene name, e.g. `kitchen`")),
    responses(
        (status = 200, description = "the scene's objects", body = ObjectList),
        (status = 422, description = "unknown scene; the message lists the valid ones", body = ErrorBody),
    ))]
pub async fn objects(
    State(state): State<AppState>,
    ApiPath(scene): ApiPath<String>,
) -> Result<Json<ObjectList>, ApiError> {
    let outcome = run(
        &state,
        Action::ListObjects {
            scene: scene.clone(),
        },
    )
    .await?;
    match outcome {
        Outcome::Objects(objects) => Ok(Json(ObjectList { scene, objects })),
        other => Err(unexpected("list_objects", &other)),
    }
}

/// The session kinds the engine can start.
#[utoipa::path(get, path = "/api/v1/kinds", tag = "catalog", operation_id = "list_kinds",
    responses((status = 200, description = "session kind names", body = KindList)))]
pub async fn kinds(State(state): State<AppState>) -> Result<Json<KindList>, ApiError> {
    match run(&state, Action::ListKinds).await? {
        Outcome::Kinds(kinds) => Ok(Json(KindList { kinds })),
        other => Err(unexpected("list_kinds", &other)),
    }
}
