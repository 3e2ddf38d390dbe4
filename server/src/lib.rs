//! The HTTP API (axum) over the actions engine.
