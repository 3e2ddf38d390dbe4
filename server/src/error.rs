//! One error shape for every failure: `{"error": {"code": "snake_case", "message": "..."}}`.
//!
//! Engine errors carry their own code; the HTTP status of each is decided here
//! ([`status_of`]). axum's rejections (bad JSON, bad path, unknown route, wrong method) are
//! turned into the same shape by the extractors and fallbacks here. A 5xx never shows its
//! cause to the client: the cause goes to the server's log and the client sees a generic
//! message.

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::StatusCode;
use axum::http::request::Parts;
use axum::response::{IntoResponse, Response};
use mantis_engine::{BackendError, EngineError, UnknownKind};
use serde::Serialize;
use serde::de::DeserializeOwned;
use utoipa::ToSchema;

/// The body of every error response.
#[derive(Serialize, ToSchema, Debug)]
pub struct ErrorBody {
    pub error: ErrorDetail,
}

#[derive(Serialize, ToSchema, Debug)]
pub struct ErrorDetail {
    /// Stable, snake_case, machine-readable (`unknown_session`, `invalid_json`, ...).
    pub code: String,
    /// For people; for 4xx it names what was wrong and what would be valid.
    pub message: String,
}

/// A failed request: a status, a code and a message fit for the client.
#[derive(Debug, Clone)]
pub struct ApiError {
    pub status: StatusCode,
    pub code: String,
    pub message: String,
    /// What really happened behind a 5xx; logged, never sent.
    pub internal: Option<String>,
}

impl ApiError {
    pub fn new(status: StatusCode, code: impl Into<String>, message: impl Into<String>) -> Self {
        ApiError {
            status,
            code: code.into(),
            message: message.into(),
            internal: None,
        }
    }

    pub fn bad_request(code: impl Into<String>, message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, code, message)
    }

    pub fn unprocessable(code: impl Into<String>, message: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, code, message)
    }

    pub fn not_found(code: impl Into<String>, message: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, code, message)
    }

    /// A failure of ours: the client learns only that it happened.
    pub fn internal(detail: impl Into<String>) -> Self {
        ApiError {
            status: StatusCode::INTERNAL_SERVER_ERROR,
            code: "internal".into(),
            message: "internal error; the server log has the details".into(),
            internal: Some(detail.into()),
        }
    }

    pub fn body(&self) -> ErrorBody {
        ErrorBody {
            error: ErrorDetail {
                code: self.code.clone(),
                message: self.message.clone(),
            },
        }
    }
}

/// The HTTP status an engine error answers with: 404 for unknown ids, 422 for bad names
/// and values (a joint target outside its limits among them), 409 for a request the
/// session's state refuses (an engaged emergency stop among them), 429 when the engine is
/// full, 5xx for failures of the machinery.
pub fn status_of(e: &EngineError) -> StatusCode {
    match e {
        EngineError::UnknownSession { .. }
        | EngineError::UnknownRecord { .. }
        | EngineError::UnknownDemonstration { .. } => StatusCode::NOT_FOUND,
        EngineError::UnknownKind { .. }
        | EngineError::UnknownRobot { .. }
        | EngineError::UnknownScene { .. }
        | EngineError::UnknownObject { .. }
        | EngineError::UnknownArm { .. }
        | EngineError::InvalidArgument { .. }
        | EngineError::InvalidStreamTarget { .. }
        | EngineError::WrongKind { .. } => StatusCode::UNPROCESSABLE_ENTITY,
        EngineError::EmergencyStopped { .. }
        | EngineError::NotRunning { .. }
        | EngineError::NoStore
        | EngineError::ConfirmationRequired { .. } => StatusCode::CONFLICT,
        EngineError::Busy { .. } => StatusCode::TOO_MANY_REQUESTS,
        EngineError::Telemetry(_) => StatusCode::BAD_GATEWAY,
        EngineError::Backend(b) => match b {
            BackendError::UnknownJoint { .. }
            | BackendError::UnknownSensor { .. }
            | BackendError::OutOfLimit { .. } => StatusCode::UNPROCESSABLE_ENTITY,
            // The robot's own emergency stop refused a motion: the session's state, as above.
            BackendError::EmergencyStopped { .. } => StatusCode::CONFLICT,
            BackendError::PythonEnvironment { .. } => StatusCode::SERVICE_UNAVAILABLE,
            BackendError::Timeout { .. } => StatusCode::GATEWAY_TIMEOUT,
            _ => StatusCode::INTERNAL_SERVER_ERROR,
        },
        // Task failures, the store, and whatever the engine adds before this server knows it.
        _ => StatusCode::INTERNAL_SERVER_ERROR,
    }
}

impl From<EngineError> for ApiError {
    fn from(e: EngineError) -> Self {
        let status = status_of(&e);
        if status.is_server_error() {
            // The engine's message may hold Python tracebacks or file paths.
            ApiError {
                status,
                code: e.code().to_string(),
                message: format!(
                    "{} (code {}); the server log has the details",
                    status.canonical_reason().unwrap_or("server error"),
                    e.code()
                ),
                internal: Some(e.to_string()),
            }
        } else {
            ApiError::new(status, e.code(), e.to_string())
        }
    }
}

impl From<UnknownKind> for ApiError {
    fn from(e: UnknownKind) -> Self {
        ApiError::from(EngineError::from(e))
    }
}

/// Marks a response as a failure so the logging layer can find the hidden cause.
#[derive(Clone, Debug)]
pub struct InternalCause(pub String);

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut resp = (self.status, axum::Json(self.body())).into_response();
        if let Some(cause) = self.internal {
            resp.extensions_mut().insert(InternalCause(cause));
        }
        resp
    }
}

/// A JSON body whose every failure answers in the API's error shape: unparsable JSON is
/// 400 `invalid_json`, well-formed JSON of the wrong shape is 422 `invalid_body` (serde's
/// message names the field and, for enums, the valid variants).
///
/// The content type is not checked: `curl -d` sends form encoding by default and the
/// body is JSON either way.
pub struct ApiJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let bytes = Bytes::from_request(req, state)
            .await
            .map_err(|e: BytesRejection| {
                if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                    ApiError::new(
                        e.status(),
                        "body_too_large",
                        "the request body is larger than this server accepts (mantis serve --max-body-mib)",
                    )
                } else {
                    ApiError::new(e.status(), "invalid_body", e.body_text())
                }
            })?;
        parse_json(&bytes).map(ApiJson)
    }
}

/// Parses a request body, classifying serde's error into the API's codes. A wrong value
/// is reported with the path of its field (`spec.frame: unknown variant ...`).
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    use serde_json::error::Category;
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    let parsed: Result<T, _> = serde_path_to_error::deserialize(&mut *de);
    if parsed.is_ok() {
        // Trailing garbage after the value is malformed JSON too.
        de.end()
            .map_err(|e| ApiError::bad_request("invalid_json", format!("malformed JSON: {e}")))?;
    }
    parsed.map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        match inner.classify() {
            Category::Data if path == "." || path.is_empty() => {
                ApiError::unprocessable("invalid_body", format!("invalid request body: {inner}"))
            }
            Category::Data => ApiError::unprocessable(
                "invalid_body",
                format!("invalid request body: field `{path}`: {inner}"),
            ),
            Category::Syntax | Category::Eof | Category::Io => {
                ApiError::bad_request("invalid_json", format!("malformed JSON: {inner}"))
            }
        }
    })
}

/// A query string extractor with the API's error shape.
pub struct ApiQuery<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Send> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|q| ApiQuery(q.0))
            .map_err(|e| ApiError::bad_request("invalid_query", e.body_text()))
    }
}

/// A path parameter extractor with the API's error shape.
pub struct ApiPath<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Send> FromRequestParts<S> for ApiPath<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        axum::extract::Path::<T>::from_request_parts(parts, state)
            .await
            .map(|p| ApiPath(p.0))
            .map_err(|e| ApiError::bad_request("invalid_path", e.body_text()))
    }
}

pub async fn route_not_found(uri: axum::http::Uri) -> ApiError {
    ApiError::not_found(
        "not_found",
        format!(
            "no route {}; GET /api/v1/openapi.json lists every endpoint",
            uri.path()
        ),
    )
}

pub async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        format!(
            "{method} is not allowed on {}; GET /api/v1/openapi.json lists the methods of every endpoint",
            uri.path()
        ),
    )
}

#[cfg(test)]
mod tests {
    use mantis_engine::SessionKind;

    use super::*;

    #[test]
    fn the_server_decides_the_status_of_each_engine_error() {
        let cases = [
            (
                EngineError::UnknownSession {
                    id: "s9".into(),
                    valid: vec!["s1".into()],
                },
                StatusCode::NOT_FOUND,
            ),
            (
                EngineError::from("fly".parse::<SessionKind>().unwrap_err()),
                StatusCode::UNPROCESSABLE_ENTITY,
            ),
            (
                EngineError::EmergencyStopped {
                    session: "s1".into(),
                },
                StatusCode::CONFLICT,
            ),
            (
                EngineError::Busy {
                    reason: "full".into(),
                },
                StatusCode::TOO_MANY_REQUESTS,
            ),
            (
                EngineError::Backend(BackendError::Stopped),
                StatusCode::INTERNAL_SERVER_ERROR,
            ),
            (
                EngineError::Backend(BackendError::Timeout {
                    what: "state".into(),
                }),
                StatusCode::GATEWAY_TIMEOUT,
            ),
            (
                EngineError::from(BackendError::OutOfLimit {
                    joint: "r_elbow_flex_joint".into(),
                    target: 1.0,
                    limits: [-2.3, 0.0],
                }),
                StatusCode::UNPROCESSABLE_ENTITY,
            ),
            (
                EngineError::from(BackendError::EmergencyStopped {
                    command: "set_joint_targets",
                }),
                StatusCode::CONFLICT,
            ),
        ];
        for (e, status) in cases {
            assert_eq!(status_of(&e), status, "{e}");
            // Client errors are the engine's bad input, and the other way round.
            assert_eq!(
                status.is_client_error() && status != StatusCode::TOO_MANY_REQUESTS,
                e.is_bad_input(),
                "{e}"
            );
        }
    }

    #[test]
    fn an_unknown_kind_answers_unknown_kind_with_the_valid_names() {
        let err = ApiError::from("fly".parse::<SessionKind>().unwrap_err());
        assert_eq!(
            (err.status, err.code.as_str()),
            (StatusCode::UNPROCESSABLE_ENTITY, "unknown_kind")
        );
        assert!(err.message.contains("teleop, reach"), "{}", err.message);
        let err = ApiError::from(EngineError::Backend(BackendError::Stopped));
        assert_eq!(err.status, StatusCode::INTERNAL_SERVER_ERROR);
        assert!(!err.message.contains("thread"), "{}", err.message);
        assert!(err.internal.is_some_and(|c| c.contains("thread")));
    }
}
