//! Moving a teleop session's robot: jog the tool, set the gripper, drive the base, and
//! inject or clear faults.

use axum::Json;
use axum::extract::State;
use mantis_engine::{Action, Fault, Frame};
use serde::Deserialize;
use utoipa::ToSchema;

use super::{Ack, run_ack};
use crate::AppState;
use crate::error::{ApiError, ApiJson, ApiPath, ErrorBody};

/// Cartesian velocity of one arm's tool for a while; a new jog of the same arm replaces
/// the running one.
#[derive(Deserialize, ToSchema)]
pub struct JogBody {
    /// `r_arm`, `l_arm` (PR2, Cody) or `arm` (Zora).
    #[schema(example = "r_arm")]
    pub arm: String,
    /// `world` (default), `base` or `tool`.
    #[serde(default = "world")]
    #[schema(value_type = String, example = "base")]
    pub frame: Frame,
    #[serde(default)]
    #[schema(example = json!([0.05, 0.0, 0.0]))]
    pub linear_m_s: [f64; 3],
    #[serde(default)]
    #[schema(example = json!([0.0, 0.0, 0.0]))]
    pub angular_rad_s: [f64; 3],
    /// Simulated seconds the velocity lasts.
    #[schema(example = 0.5)]
    pub duration_s: f64,
}

fn world() -> Frame {
    Frame::World
}

#[derive(Deserialize, ToSchema)]
pub struct GripperBody {
    #[schema(example = "r_arm")]
    pub arm: String,
    /// Distance between the fingers, metres.
    #[schema(example = 0.08)]
    pub opening_m: f64,
}

/// Base-frame velocity for a while (a differential drive ignores `vy_m_s`).
#[derive(Deserialize, ToSchema)]
#[allow(
    clippy::struct_field_names,
    reason = "the JSON keys name their units, as every key of the API does"
)]
pub struct BaseBody {
    #[serde(default)]
    #[schema(example = 0.2)]
    pub vx_m_s: f64,
    #[serde(default)]
    pub vy_m_s: f64,
    #[serde(default)]
    pub wz_rad_s: f64,
    #[schema(example = 1.0)]
    pub duration_s: f64,
}

/// Jog the tool of one arm (teleop sessions).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/jog", tag = "teleop", operation_id = "jog_end_effector",
    params(("id" = String, Path, description = "session id")),
    request_body = JogBody,
    responses(
        (status = 200, description = "accepted", body = Ack),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 409, description = "emergency-stopped or not running", body = ErrorBody),
        (status = 422, description = "unknown arm or bad numbers", body = ErrorBody),
    ))]
pub async fn jog(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiJson(b): ApiJson<JogBody>,
) -> Result<Json<Ack>, ApiError> {
    let action = Action::JogEndEffector {
        session: id,
        arm: b.arm,
        frame: b.frame,
        linear_m_s: b.linear_m_s,
        angular_rad_s: b.angular_rad_s,
        duration_s: b.duration_s,
    };
    run_ack(&state, action).await
}

/// Open or close a gripper (teleop sessions).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/gripper", tag = "teleop", operation_id = "set_gripper",
    params(("id" = String, Path, description = "session id")),
    request_body = GripperBody,
    responses(
        (status = 200, description = "accepted", body = Ack),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 409, description = "emergency-stopped or not running", body = ErrorBody),
        (status = 422, description = "unknown arm or bad opening", body = ErrorBody),
    ))]
pub async fn gripper(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiJson(b): ApiJson<GripperBody>,
) -> Result<Json<Ack>, ApiError> {
    let action = Action::SetGripper {
        session: id,
        arm: b.arm,
        opening_m: b.opening_m,
    };
    run_ack(&state, action).await
}

/// Drive the mobile base (teleop sessions).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/base", tag = "teleop", operation_id = "drive_base",
    params(("id" = String, Path, description = "session id")),
    request_body = BaseBody,
    responses(
        (status = 200, description = "accepted", body = Ack),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 409, description = "emergency-stopped or not running", body = ErrorBody),
        (status = 422, description = "bad numbers", body = ErrorBody),
    ))]
pub async fn base(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiJson(b): ApiJson<BaseBody>,
) -> Result<Json<Ack>, ApiError> {
    let action = Action::DriveBase {
        session: id,
        vx_m_s: b.vx_m_s,
        vy_m_s: b.vy_m_s,
        wz_rad_s: b.wz_rad_s,
        duration_s: b.duration_s,
    };
    run_ack(&state, action).await
}

/// Inject a fault: `{"fault": "block_joint", "joint": …}`,
/// `{"fault": "bend_link", "joint": …, "angle_rad": …}` or
/// `{"fault": "swap_tool", "arm": …, "length_m": …}`, or to break the simulation itself
/// `{"fault": "simulation_failure", "failure": "python_exception|nan_state|thread_death"}`
/// (the session then fails and keeps its recorded data).
#[utoipa::path(post, path = "/api/v1/sessions/{id}/faults", tag = "teleop", operation_id = "inject_fault",
    params(("id" = String, Path, description = "session id")),
    request_body(content = Object, description = "a `Fault`",
        example = json!({"fault": "block_joint", "joint": "r_elbow_flex_joint"})),
    responses(
        (status = 200, description = "accepted", body = Ack),
        (status = 404, description = "unknown session", body = ErrorBody),
        (status = 422, description = "unknown fault, joint or arm", body = ErrorBody),
    ))]
pub async fn inject_fault(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiJson(fault): ApiJson<Fault>,
) -> Result<Json<Ack>, ApiError> {
    let action = Action::InjectFault { session: id, fault };
    run_ack(&state, action).await
}

/// Clear every injected fault of a session.
#[utoipa::path(delete, path = "/api/v1/sessions/{id}/faults", tag = "teleop", operation_id = "clear_faults",
    params(("id" = String, Path, description = "session id")),
    responses(
        (status = 200, description = "accepted", body = Ack),
        (status = 404, description = "unknown session", body = ErrorBody),
    ))]
pub async fn clear_faults(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Ack>, ApiError> {
    run_ack(&state, Action::ClearFaults { session: id }).await
}
