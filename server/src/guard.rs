//! What every request passes before a handler sees it: the bearer token, a bound on the
//! requests in flight, a deadline, and the body limit. Each refusal answers in the API's
//! error shape (`unauthorized` 401, `overloaded` 503, `timeout` 503, `body_too_large` 413).

use std::sync::Arc;
use std::time::Duration;

use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use tokio::sync::Semaphore;

use crate::error::ApiError;

/// Limits of one server. The defaults suit a workstation: a 16 MiB body holds a track of
/// ~200 k poses; 30 s covers the slowest action (a fit of a large track, a session stop).
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Largest request body accepted, bytes; more answers 413.
    pub max_body_bytes: usize,
    /// Longest a request may take; beyond it the request is dropped with 503 `timeout`.
    pub request_timeout: Duration,
    /// Requests handled at once; more wait (up to the timeout) for a slot.
    pub max_in_flight: usize,
    /// When set, every request must carry `Authorization: Bearer <token>`.
    pub token: Option<String>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            max_body_bytes: 16 * 1024 * 1024,
            request_timeout: Duration::from_secs(30),
            max_in_flight: 256,
            token: None,
        }
    }
}

/// Why a [`ServerConfig`] cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("invalid server setting {field}: {reason}")]
pub struct ConfigError {
    pub field: &'static str,
    pub reason: String,
}

impl ServerConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field, reason: &str| {
            Err(ConfigError {
                field,
                reason: reason.to_owned(),
            })
        };
        if self.max_body_bytes == 0 {
            return bad("max_body_bytes", "must be at least 1 byte");
        }
        if self.request_timeout.is_zero() {
            return bad("request_timeout", "must be longer than 0 s");
        }
        if self.max_in_flight == 0 {
            return bad("max_in_flight", "must be at least 1");
        }
        if let Some(t) = &self.token {
            check_token(t).map_err(|reason| ConfigError {
                field: "token",
                reason,
            })?;
        }
        Ok(())
    }
}

/// A token must be long enough not to be guessed and fit in an HTTP header.
pub fn check_token(token: &str) -> Result<(), String> {
    if token.len() < 16 {
        return Err(format!(
            "is {} characters long; use at least 16 (e.g. `openssl rand -hex 32`)",
            token.len()
        ));
    }
    if !token.bytes().all(|b| b.is_ascii_graphic()) {
        return Err("must be printable ASCII without spaces".into());
    }
    Ok(())
}

#[derive(Clone)]
pub(crate) struct Guard {
    token: Option<Arc<str>>,
    slots: Arc<Semaphore>,
    timeout: Duration,
}

impl Guard {
    pub fn new(cfg: &ServerConfig) -> Guard {
        Guard {
            token: cfg.token.as_deref().map(Arc::from),
            slots: Arc::new(Semaphore::new(cfg.max_in_flight)),
            timeout: cfg.request_timeout,
        }
    }
}

/// Token, then a slot, then the handler under the deadline.
pub(crate) async fn guard(State(g): State<Guard>, req: Request, next: Next) -> Response {
    if let Some(token) = &g.token
        && !authorized(&req, token)
    {
        let mut resp = ApiError::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "this server needs `Authorization: Bearer <token>` (the token of its --token-file)",
        )
        .into_response();
        resp.headers_mut()
            .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        return resp;
    }
    let deadline = tokio::time::Instant::now() + g.timeout;
    let Ok(Ok(permit)) = tokio::time::timeout_at(deadline, g.slots.clone().acquire_owned()).await
    else {
        return ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "overloaded",
            "too many requests in flight; retry later",
        )
        .into_response();
    };
    let resp = match tokio::time::timeout_at(deadline, next.run(req)).await {
        Ok(resp) => resp,
        Err(_) => ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "timeout",
            format!(
                "the request took longer than {:.0} s and was abandoned",
                g.timeout.as_secs_f64()
            ),
        )
        .into_response(),
    };
    drop(permit);
    resp
}

fn authorized(req: &Request, token: &str) -> bool {
    let Some(given) = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
    else {
        return false;
    };
    constant_time_eq(given.trim().as_bytes(), token.as_bytes())
}

/// Comparison whose time does not depend on where the first difference is.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_exactly() {
        assert!(constant_time_eq(b"abcdef", b"abcdef"));
        assert!(!constant_time_eq(b"abcdef", b"abcdeg"));
        assert!(!constant_time_eq(b"abc", b"abcdef"));
    }

    #[test]
    fn short_or_spaced_tokens_are_refused() {
        assert!(check_token("short").is_err());
        assert!(check_token("has a space in it, long enough").is_err());
        assert!(check_token("0123456789abcdef").is_ok());
        let cfg = ServerConfig {
            max_in_flight: 0,
            ..ServerConfig::default()
        };
        assert_eq!(cfg.validate().unwrap_err().field, "max_in_flight");
    }
}
