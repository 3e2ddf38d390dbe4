//! One module per group of endpoints (the OpenAPI tags), each with the API types of its
//! requests and answers.
//!
//! The engine's types carry no OpenAPI schema; the API's own types do. An engine value
//! reaches the client through its API type ([`api_view`]), so the document describes
//! exactly what is sent, and the JSON keys stay the engine's (the API types use the same
//! names). Free-form parts that each session kind defines (a session's `result`, its
//! models) stay objects in the document, so a new kind needs no change here.

pub mod actions;
pub mod articulation;
pub mod catalog;
pub mod demonstrations;
pub mod meta;
pub mod record;
pub mod records;
pub mod safety;
pub mod sessions;
pub mod state;
pub mod teleop;

use mantis_engine::{Action, Outcome};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::AppState;
use crate::error::ApiError;

/// Runs one action on the engine; engine errors become API errors.
pub(crate) async fn run(state: &AppState, action: Action) -> Result<Outcome, ApiError> {
    state.engine.execute(action).await.map_err(ApiError::from)
}

/// An outcome of the wrong variant is a bug of ours, not of the client.
pub(crate) fn unexpected(what: &str, got: &Outcome) -> ApiError {
    ApiError::internal(format!("{what}: unexpected outcome {got:?}"))
}

/// `value` (an engine type) as the API type `T`, through its JSON. A value that does not
/// fit `T` is a bug of ours: a 500 naming the type and the field.
pub(crate) fn api_view<T: DeserializeOwned>(value: &impl Serialize) -> Result<T, ApiError> {
    serde_json::to_value(value)
        .and_then(serde_json::from_value)
        .map_err(|e| {
            ApiError::internal(format!(
                "the engine's answer does not fit the API type {}: {e}",
                std::any::type_name::<T>()
            ))
        })
}

/// `{"ok": true}`: the action was accepted.
#[derive(Serialize, utoipa::ToSchema)]
pub struct Ack {
    /// Always `true`.
    pub ok: bool,
}

impl Ack {
    pub(crate) const YES: Ack = Ack { ok: true };
}

/// Runs an action that answers nothing but its acceptance.
pub(crate) async fn run_ack(state: &AppState, action: Action) -> Result<axum::Json<Ack>, ApiError> {
    let kind = action.kind();
    acked(kind.as_str(), &run(state, action).await?)?;
    Ok(axum::Json(Ack::YES))
}

/// Checks that `what` answered its acceptance.
pub(crate) fn acked(what: &str, outcome: &Outcome) -> Result<(), ApiError> {
    match outcome {
        Outcome::Ack => Ok(()),
        other => Err(unexpected(what, other)),
    }
}
