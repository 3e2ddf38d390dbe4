//! The HTTP API of Mantis (version 1, under `/api/v1`): a thin front end over the actions
//! engine, so every operation the console offers is one request here. Each handler turns
//! its request into one [`mantis_engine::Action`], awaits [`Engine::execute`] and shapes
//! the [`mantis_engine::Outcome`] into JSON; `POST /api/v1/actions` takes any serialized
//! action, so nothing the engine offers is out of reach. The OpenAPI document is generated
//! from the handlers' own annotations (utoipa), so it cannot drift from the routes.
//! Every error, including axum's own rejections and unknown routes, answers
//! `{"error": {"code": "snake_case", "message": "…"}}`; a 5xx hides its cause from the
//! client and hands it to the server's log.
//!
//! ```no_run
//! # async fn demo(engine: std::sync::Arc<mantis_engine::Engine>) -> std::io::Result<()> {
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:7878").await?;
//! mantis_server::serve(listener, mantis_server::app(engine), std::future::pending()).await
//! # }
//! ```

mod error;
mod routes;

use std::future::Future;
use std::sync::Arc;

use axum::Router;
use axum::extract::State;
use axum::response::Response;
use mantis_engine::{ActionKind, Engine};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;

pub use error::{ApiError, ErrorBody, ErrorDetail};
pub use routes::actions::outcome_json;

/// Where the server reports what it does not tell clients (the causes of 5xx answers).
pub type LogFn = Arc<dyn Fn(String) + Send + Sync>;

/// Shared by every handler.
#[derive(Clone)]
pub struct AppState {
    pub engine: Arc<Engine>,
    pub log: LogFn,
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "Mantis HTTP API",
        description = "Operate simulated mobile manipulators and learn their models. Every \
                       error is `{\"error\": {\"code\", \"message\"}}`.",
    ),
    components(schemas(ErrorBody, ErrorDetail)),
    tags(
        (name = "meta", description = "health and this document"),
        (name = "catalog", description = "robots, scenes, objects, session kinds"),
        (name = "sessions", description = "start, inspect, pause, resume, stop sessions"),
        (name = "teleop", description = "jog, gripper, base, faults of a running session"),
        (name = "safety", description = "emergency stop and its release"),
        (name = "telemetry", description = "where the live stream goes"),
        (name = "actions", description = "any engine action, serialized"),
        (name = "articulation", description = "fit link models to a track of poses"),
    )
)]
struct ApiDoc;

/// The API with errors logged to stderr.
pub fn app(engine: Arc<Engine>) -> Router {
    app_with_log(engine, Arc::new(|line| eprintln!("mantis-server: {line}")))
}

/// The API, reporting hidden 5xx causes to `log` (the console passes its log pane).
pub fn app_with_log(engine: Arc<Engine>, log: LogFn) -> Router {
    let (router, _doc) = api_router().split_for_parts();
    let state = AppState { engine, log };
    router
        .fallback(error::route_not_found)
        .method_not_allowed_fallback(error::method_not_allowed)
        .layer(axum::middleware::map_response_with_state(
            state.clone(),
            log_hidden_causes,
        ))
        .with_state(state)
}

/// The OpenAPI document of every route (the same one `GET /api/v1/openapi.json` serves).
pub fn openapi() -> utoipa::openapi::OpenApi {
    api_router().split_for_parts().1
}

fn api_router() -> OpenApiRouter<AppState> {
    use utoipa_axum::routes;
    let mut doc = ApiDoc::openapi();
    doc.info.version = env!("CARGO_PKG_VERSION").to_owned();
    OpenApiRouter::with_openapi(doc)
        .routes(routes!(routes::meta::health))
        .routes(routes!(routes::meta::openapi_doc))
        .routes(routes!(routes::catalog::robots))
        .routes(routes!(routes::catalog::scenes))
        .routes(routes!(routes::catalog::objects))
        .routes(routes!(routes::catalog::kinds))
        .routes(routes!(routes::sessions::create, routes::sessions::list))
        .routes(routes!(routes::sessions::get))
        .routes(routes!(routes::sessions::pause))
        .routes(routes!(routes::sessions::resume))
        .routes(routes!(routes::sessions::stop))
        .routes(routes!(routes::sessions::state))
        .routes(routes!(routes::sessions::models))
        .routes(routes!(routes::teleop::jog))
        .routes(routes!(routes::teleop::gripper))
        .routes(routes!(routes::teleop::base))
        .routes(routes!(
            routes::teleop::inject_fault,
            routes::teleop::clear_faults
        ))
        .routes(routes!(routes::safety::estop_session))
        .routes(routes!(routes::safety::release_session))
        .routes(routes!(routes::safety::estop_all))
        .routes(routes!(routes::safety::release_all))
        .routes(routes!(routes::actions::stream))
        .routes(routes!(
            routes::sessions::sensors,
            routes::sessions::sensor_readings
        ))
        .routes(routes!(
            routes::actions::execute,
            routes::actions::list_kinds
        ))
        .routes(routes!(routes::articulation::fit))
}

async fn log_hidden_causes(State(state): State<AppState>, resp: Response) -> Response {
    if let Some(cause) = resp.extensions().get::<error::InternalCause>() {
        (state.log)(format!("{} answered: {}", resp.status(), cause.0));
    }
    resp
}

/// Serves `router` on `listener` until `shutdown` resolves.
pub async fn serve(
    listener: tokio::net::TcpListener,
    router: Router,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    use axum::serve::ListenerExt;
    // Small JSON answers must not wait for Nagle's algorithm (it added ~4 ms per request).
    let listener = listener.tap_io(|tcp| {
        let _ = tcp.set_nodelay(true);
    });
    axum::serve(listener, router)
        .with_graceful_shutdown(shutdown)
        .await
}

/// The dedicated route of each engine action: `(method, path)` as in the OpenAPI
/// document. `POST /api/v1/actions` reaches every action as well.
pub fn route_of(kind: ActionKind) -> (&'static str, &'static str) {
    match kind {
        ActionKind::ListRobots => ("get", "/api/v1/robots"),
        ActionKind::ListScenes => ("get", "/api/v1/scenes"),
        ActionKind::ListObjects => ("get", "/api/v1/scenes/{scene}/objects"),
        ActionKind::ListKinds => ("get", "/api/v1/kinds"),
        ActionKind::StartSession => ("post", "/api/v1/sessions"),
        ActionKind::ListSessions => ("get", "/api/v1/sessions"),
        ActionKind::GetSession => ("get", "/api/v1/sessions/{id}"),
        ActionKind::PauseSession => ("post", "/api/v1/sessions/{id}/pause"),
        ActionKind::ResumeSession => ("post", "/api/v1/sessions/{id}/resume"),
        ActionKind::StopSession => ("post", "/api/v1/sessions/{id}/stop"),
        ActionKind::GetState => ("get", "/api/v1/sessions/{id}/state"),
        ActionKind::GetModels => ("get", "/api/v1/sessions/{id}/models"),
        ActionKind::JogEndEffector => ("post", "/api/v1/sessions/{id}/jog"),
        ActionKind::SetGripper => ("post", "/api/v1/sessions/{id}/gripper"),
        ActionKind::DriveBase => ("post", "/api/v1/sessions/{id}/base"),
        ActionKind::InjectFault => ("post", "/api/v1/sessions/{id}/faults"),
        ActionKind::ClearFaults => ("delete", "/api/v1/sessions/{id}/faults"),
        ActionKind::EmergencyStop => ("post", "/api/v1/estop"),
        ActionKind::ReleaseStop => ("post", "/api/v1/release"),
        ActionKind::SetStream => ("put", "/api/v1/stream"),
        ActionKind::StreamSensors => ("put", "/api/v1/sessions/{id}/sensors"),
    }
}
