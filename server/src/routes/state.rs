//! The API types of a robot's state (`GET /api/v1/sessions/{id}/state`), with the same
//! JSON as the engine's `RobotState`.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;
use utoipa::openapi::Ref;
use utoipa::openapi::schema::{Array, ArrayBuilder, ObjectBuilder, OneOfBuilder, Type};

/// A rigid transform: translation (metres) and unit quaternion.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct Pose {
    #[schema(example = json!([0.6, -0.2, 0.8]))]
    pub position_m: [f64; 3],
    /// `[qx, qy, qz, qw]`.
    #[schema(example = json!([0.0, 0.0, 0.0, 1.0]))]
    pub orientation_xyzw: [f64; 4],
}

/// The planar pose of the mobile base in the world.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct BasePose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

/// One articulated object of the scene.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct ObjectState {
    #[schema(example = "drawer")]
    pub name: String,
    /// Joint position, radians or metres from the closed position.
    pub q: f64,
    pub world_from_handle: Pose,
}

/// One snapshot of the robot and its scene, read between simulation steps.
#[derive(Serialize, Deserialize, ToSchema)]
pub struct RobotState {
    /// Simulated time of the snapshot.
    pub sim_time_s: f64,
    /// Joint positions (radians or metres), in the order of the robot's joints.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Joint efforts (N m or N).
    pub effort: Vec<f64>,
    pub base: BasePose,
    #[schema(schema_with = link_poses)]
    pub world_from_links: Vec<(String, Pose)>,
    #[schema(schema_with = body_poses)]
    pub world_from_bodies: Vec<(String, Pose)>,
    #[schema(schema_with = tool_poses)]
    pub world_from_ee: Vec<(String, Pose)>,
    pub objects: Vec<ObjectState>,
}

fn link_poses() -> Array {
    named_poses("`[name, pose]` of every link of the robot.")
}

fn body_poses() -> Array {
    named_poses(
        "`[name, pose]` of every body that moves: the objects' parts and the robot's links.",
    )
}

fn tool_poses() -> Array {
    named_poses("`[arm, pose]` of each arm's tool frame.")
}

/// `[[name, pose], …]`. Spelled out as pairs whose items are a name or a pose, because the
/// exact tuple schema (`prefixItems` with `items: false`) is rejected by common client
/// generators.
fn named_poses(description: &str) -> Array {
    let pair = ArrayBuilder::new()
        .items(
            OneOfBuilder::new()
                .item(ObjectBuilder::new().schema_type(Type::String))
                .item(Ref::from_schema_name("Pose")),
        )
        .min_items(Some(2))
        .max_items(Some(2));
    ArrayBuilder::new()
        .items(pair)
        .description(Some(description))
        .build()
}
