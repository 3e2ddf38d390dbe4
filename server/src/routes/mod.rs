//! One module per group of endpoints (the OpenAPI tags).

pub mod actions;
pub mod articulation;
pub mod catalog;
pub mod meta;
pub mod records;
pub mod safety;
pub mod sessions;
pub mod teleop;

use mantis_engine::{Action, Outcome};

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
