//! Health and the OpenAPI document.

use std::sync::OnceLock;

use axum::Json;
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

#[derive(Serialize, ToSchema)]
pub struct Health {
    /// Always `ok` when the server answers.
    pub status: &'static str,
    /// The server's version (the crate version).
    pub version: &'static str,
}

/// An OpenAPI 3.1 document.
#[derive(Serialize, ToSchema)]
#[serde(transparent)]
#[schema(value_type = Object)]
pub struct OpenApiDocument(Value);

/// Is the server up?
#[utoipa::path(get, path = "/api/v1/health", tag = "meta", operation_id = "health",
    responses((status = 200, description = "the server is up", body = Health)))]
pub async fn health() -> Json<Health> {
    Json(Health {
        status: "ok",
        version: env!("CARGO_PKG_VERSION"),
    })
}

/// This document: every endpoint, generated from the handlers.
#[utoipa::path(get, path = "/api/v1/openapi.json", tag = "meta", operation_id = "get_openapi",
    responses((status = 200, description = "the OpenAPI document of this API", body = OpenApiDocument)))]
pub async fn openapi_doc() -> Json<OpenApiDocument> {
    static DOC: OnceLock<Value> = OnceLock::new();
    let doc = DOC.get_or_init(|| serde_json::to_value(crate::openapi()).unwrap_or_default());
    Json(OpenApiDocument(doc.clone()))
}
