//! The generic action endpoint, the list of actions, and the telemetry stream target.

use axum::Json;
use axum::extract::State;
use mantis_engine::{Action, ActionKind};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

use super::{acked, api_view, run};
use crate::AppState;
use crate::error::{ApiError, ApiJson, ErrorBody};

/// What an action returned: `outcome` names it, `data` holds it (absent for `ack`).
#[derive(Serialize, Deserialize, ToSchema)]
pub struct ActionOutcome {
    /// `robots`, `scenes`, `objects`, `kinds`, `session`, `sessions`, `state`, `models`,
    /// `records`, `record` or `ack`.
    #[schema(example = "session")]
    pub outcome: String,
    /// The outcome's value: a list of names, a session, a state, …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<Value>,
}

/// Run any engine action, given as its JSON (`{"action": "jog_end_effector",
/// "session": "s1", …}`; `GET /api/v1/actions` lists the action names). Answers the
/// engine's outcome: `{"outcome": "session", "data": {…}}`.
#[utoipa::path(post, path = "/api/v1/actions", tag = "actions", operation_id = "execute_action",
    request_body(content = Object, description = "an `Action`",
        example = json!({"action": "drive_base", "session": "s1", "vx_m_s": 0.2, "duration_s": 1.0})),
    responses(
        (status = 200, description = "the action's outcome", body = ActionOutcome),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 422, description = "unknown action or bad fields; the message lists the valid names", body = ErrorBody),
    ))]
pub async fn execute(
    State(state): State<AppState>,
    ApiJson(body): ApiJson<Value>,
) -> Result<Json<ActionOutcome>, ApiError> {
    let action = parse_action(body)?;
    let outcome = run(&state, action).await?;
    Ok(Json(api_view(&outcome)?))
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

/// One engine action and its dedicated route.
#[derive(Serialize, ToSchema)]
pub struct ActionRoute {
    #[schema(example = "jog_end_effector")]
    pub action: &'static str,
    #[schema(example = "POST")]
    pub method: String,
    #[schema(example = "/api/v1/sessions/{id}/jog")]
    pub path: &'static str,
}

/// Every action the engine offers.
#[derive(Serialize, ToSchema)]
pub struct ActionList {
    pub actions: Vec<ActionRoute>,
}

/// Every action the engine offers, with its dedicated route.
#[utoipa::path(get, path = "/api/v1/actions", tag = "actions", operation_id = "list_actions",
    responses((status = 200, description = "the actions and their routes", body = ActionList)))]
pub async fn list_actions() -> Json<ActionList> {
    let actions = ActionKind::ALL
        .iter()
        .map(|k| {
            let (method, path) = crate::route_of(*k);
            ActionRoute {
                action: k.as_str(),
                method: method.to_uppercase(),
                path,
            }
        })
        .collect();
    Json(ActionList { actions })
}

#[derive(Deserialize, ToSchema)]
pub struct StreamBody {
    /// `off`, `spawn`, `connect[=URL]` or `save=FILE.rrd`.
    #[schema(example = "save=recording.rrd")]
    pub target: String,
}

/// Where the live stream goes now.
#[derive(Serialize, ToSchema)]
pub struct StreamTarget {
    /// Always `true`.
    pub ok: bool,
    /// The target as set (`off`, `spawn`, `connect=…`, `save=…`).
    #[schema(example = "save=recording.rrd")]
    pub stream: String,
}

/// Where the live telemetry stream goes from now on.
#[utoipa::path(put, path = "/api/v1/stream", tag = "telemetry", operation_id = "set_stream",
    request_body = StreamBody,
    responses(
        (status = 200, description = "the new target", body = StreamTarget),
        (status = 422, description = "bad target", body = ErrorBody),
        (status = 502, description = "the sink could not be opened (no viewer listening, …)", body = ErrorBody),
    ))]
pub async fn stream(
    State(state): State<AppState>,
    ApiJson(b): ApiJson<StreamBody>,
) -> Result<Json<StreamTarget>, ApiError> {
    let outcome = run(&state, Action::SetStream { target: b.target }).await?;
    acked("set_stream", &outcome)?;
    Ok(Json(StreamTarget {
        ok: true,
        stream: state.engine.snapshot().stream,
    }))
}
