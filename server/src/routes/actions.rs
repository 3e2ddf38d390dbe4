//! The generic action endpoint, the list of actions, and the telemetry stream target.

use axum::Json;
use axum::extract::State;
use mantis_engine::{Action, ActionKind, Outcome};
use serde::Deserialize;
use serde_json::{Value, json};
use utoipa::ToSchema;

use super::run;
use crate::AppState;
use crate::error::{ApiError, ApiJson, ErrorBody};

/// The JSON of an outcome as the dedicated routes answer it: lists under their name
/// (`{"robots": […]}`), a session or a state as itself, `{"ok": true}` for a bare ack.
pub fn outcome_json(outcome: Outcome) -> Value {
    match outcome {
        Outcome::Robots(v) => json!({ "robots": v }),
        Outcome::Scenes(v) => json!({ "scenes": v }),
        Outcome::Objects(v) => json!({ "objects": v }),
        Outcome::Kinds(v) => json!({ "kinds": v }),
        Outcome::Sessions(v) => json!({ "sessions": v }),
        Outcome::Session(info) => serde_json::to_value(info).unwrap_or_default(),
        Outcome::State(state) => serde_json::to_value(state.as_ref()).unwrap_or_default(),
        Outcome::Models(v) => v,
        Outcome::Records(v) => json!({ "records": v }),
        Outcome::Record(v) => serde_json::to_value(v).unwrap_or_default(),
        Outcome::Ack => json!({ "ok": true }),
    }
}

/// Run any engine action, given as its JSON (`{"action": "jog_end_effector",
/// "session": "s1", …}`; `GET /api/v1/actions` lists the action names). Answers the
/// engine's outcome: `{"outcome": "session", "data": {…}}`.
#[utoipa::path(post, path = "/api/v1/actions", tag = "actions",
    request_body(content = Object, description = "an `Action`",
        example = json!({"action": "drive_base", "session": "s1", "vx_m_s": 0.2, "duration_s": 1.0})),
    responses(
        (status = 200, description = "`{\"outcome\": …, \"data\": …}`", body = Object),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 422, description = "unknown action or bad fields; the message lists the valid names", body = ErrorBody),
    ))]
pub async fn execute(
    State(state): State<AppState>,
    ApiJson(body): ApiJson<Value>,
) -> Result<Json<Value>, ApiError> {
    let action = parse_action(body)?;
    let outcome = run(&state, action).await?;
    Ok(Json(serde_json::to_value(&outcome).unwrap_or_default()))
}

/// The field a rejected action fails on. Serde buffers internally tagged enums, so its
/// error carries no path; the culprit is the field whose removal turns the error into
/// "missing field" for that very field (or makes the action parse).
fn culprit(body: &Value) -> Option<String> {
    let fields = body.as_object()?;
    fields.keys().filter(|k| *k != "action").find_map(|k| {
        let mut without = fields.clone();
        without.remove(k);
        match serde_json::from_value::<Action>(Value::Object(without)) {
            Ok(_) => Some(k.clone()),
            Err(e) if e.to_string().starts_with(&format!("missing field `{k}`")) => Some(k.clone()),
            Err(_) => None,
        }
    })
}

/// Serde's message for an unknown tag lists the variants; one missing tag says nothing,
/// so that case is answered here with the names.
fn parse_action(body: Value) -> Result<Action, ApiError> {
    let valid = || {
        ActionKind::ALL
            .iter()
            .map(|k| k.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match body.get("action") {
        Some(Value::String(tag)) => {
            if tag.parse::<ActionKind>().is_err() {
                return Err(ApiError::unprocessable(
                    "unknown_action",
                    format!("unknown action '{tag}' (valid: {})", valid()),
                ));
            }
        }
        _ => {
            return Err(ApiError::unprocessable(
                "invalid_body",
                format!(
                    "the body needs a string field \"action\" (valid: {})",
                    valid()
                ),
            ));
        }
    }
    serde_json::from_value(body.clone()).map_err(|e| {
        let field = culprit(&body).map_or_else(String::new, |f| format!("field `{f}`: "));
        ApiError::unprocessable("invalid_body", format!("invalid action: {field}{e}"))
    })
}

/// Every action the engine offers, with its dedicated route.
#[utoipa::path(get, path = "/api/v1/actions", tag = "actions",
    responses((status = 200, description = "`{\"actions\": [{\"action\", \"method\", \"path\"}, …]}`", body = Object)))]
pub async fn list_kinds() -> Json<Value> {
    let actions: Vec<Value> = ActionKind::ALL
        .iter()
        .map(|k| {
            let (method, path) = crate::route_of(*k);
            json!({ "action": k.as_str(), "method": method.to_uppercase(), "path": path })
        })
        .collect();
    Json(json!({ "actions": actions }))
}

#[derive(Deserialize, ToSchema)]
pub struct StreamBody {
    /// `off`, `spawn`, `connect[=URL]` or `save=FILE.rrd`.
    #[schema(example = "save=/tmp/mantis.rrd")]
    pub target: String,
}

/// Where the live telemetry stream goes from now on.
#[utoipa::path(put, path = "/api/v1/stream", tag = "telemetry",
    request_body = StreamBody,
    responses(
        (status = 200, description = "`{\"ok\": true, \"stream\": target}`", body = Object),
        (status = 422, description = "bad target", body = ErrorBody),
        (status = 502, description = "the sink could not be opened (no viewer listening, …)", body = ErrorBody),
    ))]
pub async fn stream(
    State(state): State<AppState>,
    ApiJson(b): ApiJson<StreamBody>,
) -> Result<Json<Value>, ApiError> {
    run(&state, Action::SetStream { target: b.target }).await?;
    Ok(Json(
        json!({ "ok": true, "stream": state.engine.snapshot().stream }),
    ))
}
