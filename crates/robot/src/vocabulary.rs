//! The backend-neutral vocabulary: what a robot is, what it reports, what it is told.
//!
//! Every type here is plain data (serde, `Send`), so the engine, the HTTP server and the
//! console share them with every backend. Frames are in the names: `world_from_ee` maps
//! end-effector coordinates to world coordinates.

use serde::{Deserialize, Serialize};

/// A rigid transform stored as translation (metres) + unit quaternion `[qx, qy, qz, qw]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position_m: [f64; 3],
    pub orientation_xyzw: [f64; 4],
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        position_m: [0.0; 3],
        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
    };

    pub fn to_isometry(&self) -> nalgebra::Isometry3<f64> {
        let [x, y, z] = self.position_m;
        let [qx, qy, qz, qw] = self.orientation_xyzw;
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(x, y, z),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz)),
        )
    }

    pub fn from_isometry(iso: &nalgebra::Isometry3<f64>) -> Pose {
        let t = iso.translation.vector;
        let q = iso.rotation.coords; // nalgebra stores [i, j, k, w]
        Pose {
            position_m: [t.x, t.y, t.z],
            orientation_xyzw: [q.x, q.y, q.z, q.w],
        }
    }
}

/// Revolute or prismatic: the same type the kinematic chains use.
pub use mantis_math::JointKind;

/// One actuated degree of freedom of the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointInfo {
    pub name: String,
    pub kind: JointKind,
    /// Which group the joint belongs to: `base`, `torso`, `r_arm`, `l_arm`, `arm`, `head`,
    /// `r_gripper`, `l_gripper`, `gripper`.
    pub group: String,
    /// `None` for continuous joints. Radians or metres by `kind`.
    pub limits: Option<[f64; 2]>,
    pub max_velocity: Option<f64>,
    pub max_effort: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorKind {
    RgbCamera,
    DepthCamera,
    Markers,
    ForceTorque,
    Tactile,
    Gripper,
    Accelerometer,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorInfo {
    pub name: String,
    pub kind: SensorKind,
    /// Shape of one reading, e.g. `[480, 640, 3]` for an RGB image or `[6, 14]` for a
    /// tactile array.
    pub shape: Vec<usize>,
    /// Units of the values, e.g. `"N"`, `"m/s^2"`, `"m"`, `"u8 rgb"`.
    pub units: String,
}

/// An end effector the robot can place: a tool frame on an arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EndEffectorInfo {
    /// `r_arm`, `l_arm` or `arm`.
    pub arm: String,
    /// `gripper` or `hook`.
    pub tool: String,
    /// Joint names of the chain from the base to this end effector, in order.
    pub chain_joints: Vec<String>,
    /// Where the arm waits for an operator: one position per `chain_joints` entry (radians,
    /// or metres for prismatic joints such as PR2's torso lift), inside the limits, with the
    /// tool in front of the robot (see [`crate::definitions`]). Empty for an arm without a
    /// kinematic model.
    #[serde(default)]
    pub ready_q: Vec<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseKind {
    /// Moves in x, y and yaw independently (PR2, Cody's Segway omni base).
    Holonomic,
    /// Forward speed and yaw rate only (Zora's B21R).
    DifferentialDrive,
}

/// An articulated object of the scene: a door, a drawer, a tray.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectInfo {
    pub name: String,
    pub kind: JointKind,
    /// Joint range, radians or metres.
    pub limits: [f64; 2],
    /// Where a hook or a gripper holds it, with the joint at its closed position.
    pub world_from_handle: Pose,
    /// The joint's axis in the world (unit; opening is positive motion about or along it).
    #[serde(default)]
    pub axis_world: [f64; 3],
    /// A point on the joint's axis in the world, metres (a hinge's line; a slide's anchor).
    #[serde(default)]
    pub anchor_world_m: [f64; 3],
}

/// What a backend knows about its robot and scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotDescription {
    pub robot: String,
    pub scene: String,
    pub base: BaseKind,
    pub joints: Vec<JointInfo>,
    pub links: Vec<String>,
    pub end_effectors: Vec<EndEffectorInfo>,
    pub sensors: Vec<SensorInfo>,
    pub objects: Vec<ObjectInfo>,
    /// Every collision/visual primitive, so viewers can draw robot and scene.
    pub geoms: Vec<GeomInfo>,
    /// The visual markers on the robot's body that its cameras can see (self-calibration).
    #[serde(default)]
    pub markers: Vec<MarkerInfo>,
    pub timestep_s: f64,
}

/// A visual marker on the robot's body, as the robot's engineers placed it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerInfo {
    /// The marker's name, as [`MarkerObservation::link`] reports it (`arm_3_link`, `tool`).
    pub name: String,
    /// The nearest link at or above the marker that a joint moves (or the base).
    pub link: String,
    pub link_from_marker: Pose,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GeomShape {
    Plane,
    Sphere,
    Capsule,
    Cylinder,
    Box,
    Mesh,
}

/// One drawable primitive attached to a body (a robot link or a scene body).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeomInfo {
    pub name: String,
    /// The body it is attached to; its pose comes with `RobotState::world_from_bodies`.
    pub body: String,
    pub shape: GeomShape,
    /// MuJoCo's size convention: half-extents for boxes, radius (+ half-length) otherwise.
    pub size_m: [f64; 3],
    pub body_from_geom: Pose,
    pub rgba: [f32; 4],
}

/// The planar pose of the mobile base in the world.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BasePose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectState {
    pub name: String,
    /// Joint position, radians or metres from the closed position.
    pub q: f64,
    pub world_from_handle: Pose,
}

/// One snapshot of the robot and its scene, read between steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    pub sim_time_s: f64,
    /// Same order as `RobotDescription::joints`.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub effort: Vec<f64>,
    pub base: BasePose,
    /// Every link of the robot, named as in `RobotDescription::links`.
    pub world_from_links: Vec<(String, Pose)>,
    /// Every body of the scene that moves (object doors, drawers, ...) and every robot
    /// link, for drawing `GeomInfo`s.
    pub world_from_bodies: Vec<(String, Pose)>,
    /// Tool frames by arm name.
    pub world_from_ee: Vec<(String, Pose)>,
    pub objects: Vec<ObjectState>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    World,
    Base,
    Tool,
}

/// Camera image kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageKind {
    Rgb,
    Depth,
}

/// A rendered image: RGB as `u8` triples or depth as `f32` metres, row-major.
#[derive(Clone, Debug, PartialEq)]
pub enum Image {
    Rgb {
        width: usize,
        height: usize,
        data: Vec<u8>,
    },
    Depth {
        width: usize,
        height: usize,
        data_m: Vec<f32>,
    },
}

/// How a camera that watches visual markers errs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerNoise {
    pub sigma_pos_m: f64,
    pub sigma_orient_rad: f64,
    /// Probability that a visible marker is reported at a uniformly random pose.
    pub outlier_ratio: f64,
    /// Markers hidden behind geometry are not reported.
    pub occlusion: bool,
}

impl Default for MarkerNoise {
    fn default() -> Self {
        MarkerNoise {
            sigma_pos_m: 0.0,
            sigma_orient_rad: 0.0,
            outlier_ratio: 0.0,
            occlusion: true,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerObservation {
    /// The link the marker sits on.
    pub link: String,
    pub camera_from_marker: Pose,
    pub outlier: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// In the sensor's frame.
    pub force_n: [f64; 3],
    pub torque_nm: [f64; 3],
    /// The sensor's frame in the world when it was read, to turn the wrench into the world.
    #[serde(default = "identity_pose")]
    pub world_from_sensor: Pose,
}

fn identity_pose() -> Pose {
    Pose::IDENTITY
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TactileArray {
    pub name: String,
    pub rows: usize,
    pub cols: usize,
    /// Normal force per taxel, newtons, row-major.
    pub force_n: Vec<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GripperState {
    pub opening_m: f64,
    pub velocity_m_s: f64,
    pub force_n: f64,
}

/// Faults a session can inject to test failure awareness (thesis sec. 3.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "fault", rename_all = "snake_case")]
pub enum Fault {
    /// The joint stops moving at its current position.
    BlockJoint { joint: String },
    /// The link after `joint` is bent by `angle_rad` about an axis perpendicular to it.
    BendLink { joint: String, angle_rad: f64 },
    /// The end effector of `arm` gets a tool of another length (metres along the tool axis).
    SwapTool { arm: String, length_m: f64 },
    /// The simulation itself breaks, to test that a session fails cleanly and keeps its
    /// data: see [`SimFailure`].
    SimulationFailure { failure: SimFailure },
}

/// How an injected [`Fault::SimulationFailure`] breaks the simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SimFailure {
    /// The next step raises a Python exception ([`RobotError::Python`](crate::RobotError::Python)).
    PythonException,
    /// The joint positions become NaN; the next step reports [`RobotError::Diverged`](crate::RobotError::Diverged).
    NanState,
    /// The simulation thread ends at once; every later command gets [`RobotError::Stopped`](crate::RobotError::Stopped).
    ThreadDeath,
}

/// What inverse kinematics achieved for a Cartesian end-effector target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IkReport {
    pub converged: bool,
    /// Joint targets that were sent to the position servos (also when not converged: the
    /// closest configuration found).
    pub q_target: Vec<(String, f64)>,
    pub pos_error_m: f64,
    pub orient_error_rad: f64,
    pub iterations: usize,
}

/// A joint-space controller that a backend calls once per control period, next to the
/// servos (the MuJoCo backend: on its simulation thread).
pub trait JointController: Send {
    /// `q` and `qd` follow [`RobotDescription::joints`]. `targets` (same order) holds the
    /// current position-servo targets, NaN for joints without a position servo; entries left
    /// unchanged keep their target, NaN written to a servoed joint is ignored.
    fn update(&mut self, sim_time_s: f64, q: &[f64], qd: &[f64], targets: &mut [f64]);
}

/// What a [`JointController`] run did.
#[derive(Clone, Debug)]
pub struct ControllerReport {
    /// Control periods executed.
    pub periods: usize,
    /// Physics steps per control period (the period rounded to whole steps).
    pub steps_per_period: usize,
    /// The state after the last period.
    pub state: RobotState,
}
