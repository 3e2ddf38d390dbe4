//! The HTTP API of Mantis (version 1, under `/api/v1`): a thin front end over the actions
//! engine, so every operation the console offers is one request here. Each handler turns
//! its request into one [`mantis_engine::Action`], awaits [`Engine::execute`] and shapes
//! the [`mantis_engine::Outcome`] into JSON; `POST /api/v1/actions` takes any serialized
//! action, so nothing the engine offers is out of reach. The OpenAPI document is generated
//! from the handlers' own annotations and the API's own request and answer types (utoipa),
//! so it cannot drift from the routes; every answer body is a named schema and every
//! operation has its own id, so client generators take it as it is.
//! Every error, including axum's own rejections and unknown routes, answers
//! `{"error": {"code": "snake_case", "message": "…"}}`; a 5xx hides its cause from the
//! client and hands it to the server's log.
//!
//! Every request first passes the guard ([`ServerConfig`]): the bearer token when the
//! server has one (401), a bound on requests in flight and a deadline (503), and the
//! body limit (413, 16 MiB by default).
//!
//! ```no_run
//! # async fn demo(engine: std::sync::Arc<mantis_engine::Engine>) -> std::io::Result<()> {
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:7878").await?;
//! mantis_server::serve(listener, mantis_server::app(engine), std::future::pending()).await
//! # }
//! ```

mod error;
mod guard;
mod routes;

use std::future::Future;
use std::sync::Arc;

use axum::Router;
use axum::extract::State;
use axum::response::Response;
use mantis_engine::{ActionKind, Engine};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;

use error::{ErrorBody, ErrorDetail};
pub use guard::{ConfigError, ServerConfig, check_token};

/// Where the server reports what it does not tell clients (the causes of 5xx answers).
pub type LogFn = Arc<dyn Fn(String) + Send + Sync>;

/// Shared by every handler.
#[derive(Clone)]
pub(crate) struct AppState {
    pub(crate) engine: Arc<Engine>,
    pub(crate) log: LogFn,
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "Mantis HTTP API",
        description = "Operate simulated mobile manipulators and learn their models. Every \
                       error is `{\"error\": {\"code\", \"message\"}}`.",
    ),
    // `Pose` is named by the pose lists of `RobotState`, whose schema is written by hand.
    components(schemas(ErrorBody, ErrorDetail, routes::state::Pose)),
    tags(
        (name = "meta", description = "health and this document"),
        (name = "catalog", description = "robots, scenes, objects, session kinds"),
        (name = "sessions", description = "start, inspect, pause, resume, stop sessions"),
        (name = "teleop", description = "jog, gripper, base, faults of a running session"),
        (name = "safety", description = "emergency stop and its release"),
        (name = "telemetry", description = "where the live stream goes"),
        (name = "actions", description = "any engine action, serialized"),
        (name = "articulation", description = "fit link models to a track of poses"),
        (name = "records", description = "sessions recorded in the store, with their tracks and streams"),
        (name = "demonstrations", description = "stored demonstrations: list, delete, trim, replay"),
    )
)]
struct ApiDoc;

/// The API with the default limits, no token, errors logged to stderr.
pub fn app(engine: Arc<Engine>) -> Router {
    app_with(engine, &ServerConfig::default(), stderr_log())
}

/// Where `app` reports hidden 5xx causes.
pub fn stderr_log() -> LogFn {
    Arc::new(|line| eprintln!("mantis-server: {line}"))
}

/// The API under `cfg`'s limits and token, reporting hidden 5xx causes to `log` (the
/// console passes its log pane) (validate `cfg` first: see
/// [`ServerConfig::validate`]).
pub fn app_with(engine: Arc<Engine>, cfg: &ServerConfig, log: LogFn) -> Router {
    let (router, _doc) = api_router().split_for_parts();
    let state = AppState { engine, log };
    router
        .fallback(error::route_not_found)
        .method_not_allowed_fallback(error::method_not_allowed)
        .layer(axum::extract::DefaultBodyLimit::max(cfg.max_body_bytes))
        .layer(axum::middleware::from_fn_with_state(
            guard::Guard::new(cfg),
            guard::guard,
        ))
        // Outermost, so refusals of the guard are logged like any other answer.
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
    env!("CARGO_PKG_VERSION").clone_into(&mut doc.info.version);
    let mut router = OpenApiRouter::with_openapi(doc)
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
        .routes(routes!(routes::record::episode))
        .routes(routes!(routes::record::place_obstacle))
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
            routes::actions::list_actions
        ))
        .routes(routes!(routes::articulation::fit))
        .routes(routes!(routes::records::list))
        .routes(routes!(routes::records::get))
        .routes(routes!(
            routes::demonstrations::list,
            routes::demonstrations::delete
        ))
        .routes(routes!(routes::demonstrations::trim))
        .routes(routes!(routes::demonstrations::replay));
    document_common_answers(router.get_openapi_mut());
    router
}

/// The answers any route can give besides its own: the guard's (401, 503, 413), the body
/// and path extractors' (400, 422), and for routes about one session what the session's
/// state or simulation can answer (404, 409, 500). Added here once, so the document lists
/// every status a client can meet (schemathesis checks it) without each handler repeating
/// them.
fn document_common_answers(doc: &mut utoipa::openapi::OpenApi) {
    use utoipa::openapi::{ContentBuilder, Ref, RefOr, ResponseBuilder};
    let answer = |description: &str| {
        RefOr::T(
            ResponseBuilder::new()
                .description(description)
                .content(
                    "application/json",
                    ContentBuilder::new()
                        .schema(Some(Ref::from_schema_name("ErrorBody")))
                        .build(),
                )
                .build(),
        )
    };
    for (path, item) in &mut doc.paths.paths {
        let ops = [
            &mut item.get,
            &mut item.put,
            &mut item.post,
            &mut item.delete,
            &mut item.patch,
        ];
        for op in ops.into_iter().flatten() {
            let mut common: Vec<(&str, &str)> = vec![
                (
                    "401",
                    "`unauthorized`: the server has a token and the request lacks it",
                ),
                (
                    "503",
                    "`overloaded` (too many requests in flight) or `timeout`",
                ),
            ];
            if op.request_body.is_some() {
                common.extend([
                    ("400", "`invalid_json`: the body is not JSON"),
                    (
                        "413",
                        "`body_too_large`: the body exceeds the server's limit",
                    ),
                    (
                        "422",
                        "`invalid_body`: a field has the wrong type or value (named)",
                    ),
                ]);
            }
            if path.contains('{') {
                common.extend([
                    ("400", "`invalid_path`: a path parameter is malformed"),
                    (
                        "404",
                        "no such session, scene or record; the message lists valid ones",
                    ),
                ]);
            }
            if path.contains("{id}") || path == "/api/v1/actions" {
                common.extend([
                    ("409", "the session is not running or is emergency-stopped"),
                    (
                        "500",
                        "the session's simulation failed (the server log has details)",
                    ),
                ]);
            }
            if path == "/api/v1/actions" {
                common.extend([
                    ("404", "the action names an unknown session or record"),
                    ("429", "too many sessions are active"),
                    ("502", "the telemetry sink could not be opened"),
                    ("504", "the simulation did not answer in time"),
                ]);
            }
            for (status, description) in common {
                op.responses
                    .responses
                    .entry(status.to_owned())
                    .or_insert_with(|| answer(description));
            }
        }
    }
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
        ActionKind::Episode => ("post", "/api/v1/sessions/{id}/episode"),
        ActionKind::PlaceObstacle => ("post", "/api/v1/sessions/{id}/obstacle"),
        ActionKind::DriveBase => ("post", "/api/v1/sessions/{id}/base"),
        ActionKind::InjectFault => ("post", "/api/v1/sessions/{id}/faults"),
        ActionKind::ClearFaults => ("delete", "/api/v1/sessions/{id}/faults"),
        ActionKind::EmergencyStop => ("post", "/api/v1/estop"),
        ActionKind::ReleaseStop => ("post", "/api/v1/release"),
        ActionKind::SetStream => ("put", "/api/v1/stream"),
        ActionKind::StreamSensors => ("put", "/api/v1/sessions/{id}/sensors"),
        ActionKind::ListRecords => ("get", "/api/v1/records"),
        ActionKind::GetRecord => ("get", "/api/v1/records/{record}"),
        ActionKind::ListDemonstrations => ("get", "/api/v1/demonstrations"),
        ActionKind::DeleteDemonstrations => ("delete", "/api/v1/demonstrations"),
        ActionKind::TrimDemonstrations => ("post", "/api/v1/demonstrations/trim"),
    }
}
