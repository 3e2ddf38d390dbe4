//! What a robot can do, one small trait per concern (in the manner of openrr's `arci`): a
//! session asks for the capabilities it uses, a backend implements those it has, and the
//! safety wrappers ([`crate::JointLimits`], [`crate::EmergencyStop`]) implement them all
//! around any backend.
//!
//! Every command returns a [`Pending`] at once; a backend executes commands in the order they
//! were sent, so a caller may send several and wait only for the last.

use std::sync::Arc;

use crate::Pending;
use crate::vocabulary::{
    BasePose, ControllerReport, Fault, GripperState, IkReport, Image, ImageKind, JointController,
    MarkerNoise, MarkerObservation, Pose, RobotDescription, RobotState, TactileArray, Wrench,
};

/// What the robot is and where it is now.
pub trait StateReader: Send + Sync {
    /// Robot, scene, joints, links, sensors, objects, geoms. No round trip.
    fn description(&self) -> &RobotDescription;
    /// One snapshot of the robot and its scene.
    fn state(&self) -> Pending<RobotState>;
}

/// The arm in joint space: position servos by joint name.
pub trait JointArm: Send + Sync {
    /// Position-servo targets by joint name (radians or metres by the joint's kind).
    fn set_joint_targets(&self, targets: Vec<(String, f64)>) -> Pending<()>;
    /// Every servo's target becomes its joint's current position (grippers included), so
    /// the robot holds the pose it is in.
    fn hold_position(&self) -> Pending<()>;
    /// Runs `controller` next to the servos every `period_s` of robot time for
    /// `duration_s`, without a round trip per period.
    fn run_controller(
        &self,
        duration_s: f64,
        period_s: f64,
        controller: Box<dyn JointController>,
    ) -> Pending<ControllerReport>;
    /// Scales the stiffness of `arm`'s joint servos: 1 is the arm as built, below 1 a
    /// compliant arm whose servo targets are equilibrium points (equilibrium point
    /// control); damping scales with the square root, keeping the damping ratio.
    fn set_stiffness(&self, arm: &str, scale: f64) -> Pending<()>;
}

/// The arm in Cartesian space: a tool pose reached through the robot's own kinematics.
pub trait CartesianArm: Send + Sync {
    /// Inverse kinematics on `arm`'s chain from the current configuration; the answer
    /// becomes the arm's joint targets (a jog sends one such target per period).
    fn set_ee_target(&self, arm: &str, world_from_ee: Pose) -> Pending<IkReport>;
}

/// A parallel gripper on an arm.
pub trait Gripper: Send + Sync {
    /// Opening between the fingers, metres (clamped to the gripper's range).
    fn set_gripper(&self, arm: &str, opening_m: f64) -> Pending<()>;
    fn gripper_state(&self, arm: &str) -> Pending<GripperState>;
}

/// A mobile base driven by velocity.
pub trait MobileBase: Send + Sync {
    /// Velocity in the base frame. A differential drive ignores `vy_m_s`.
    fn set_base_velocity(&self, vx_m_s: f64, vy_m_s: f64, wz_rad_s: f64) -> Pending<()>;
}

/// Cameras, force-torque, tactile arrays and accelerometers.
pub trait Sensors: Send + Sync {
    /// An image of `camera`: RGB, or depth in metres.
    fn render(&self, camera: &str, kind: ImageKind) -> Pending<Image>;
    /// The visual markers `camera` sees, with noise and outliers drawn from the robot's
    /// seeded random stream.
    fn markers(&self, camera: &str, noise: MarkerNoise) -> Pending<Vec<MarkerObservation>>;
    /// Force-torque reading in the sensor frame.
    fn wrench(&self, sensor: &str) -> Pending<Wrench>;
    /// Every tactile array of the robot.
    fn tactile(&self) -> Pending<Vec<TactileArray>>;
    /// Linear acceleration in the sensor frame, m/s^2 (gravity included).
    fn accelerometer(&self, sensor: &str) -> Pending<[f64; 3]>;
}

/// Changes to the robot's body (thesis sec. 3.3) and failures of the machinery, for tests of
/// failure awareness.
pub trait Faults: Send + Sync {
    fn inject_fault(&self, fault: Fault) -> Pending<()>;
    fn clear_faults(&self) -> Pending<()>;
}

/// A simulated robot: its clock and the teleports a real robot does not offer.
pub trait Simulation: Send + Sync {
    /// Advances robot time by `duration_s` (whole steps; the remainder carries over to the
    /// next call) and returns the state after it.
    fn step(&self, duration_s: f64) -> Pending<RobotState>;
    /// Back to the initial state (faults cleared, targets at the start pose) with a new seed.
    fn reset(&self, seed: u64) -> Pending<RobotState>;
    /// Teleports joints: velocities zeroed, servo targets set to the same positions.
    fn set_joint_positions(&self, q: Vec<(String, f64)>) -> Pending<()>;
    /// Teleports the base; its velocity is zeroed.
    fn set_base_pose(&self, pose: BasePose) -> Pending<()>;
    /// Teleports scene objects' joints (from the closed position, radians or metres).
    fn set_object_positions(&self, q: Vec<(String, f64)>) -> Pending<()>;
    /// Places a loose scene body (one with a free joint, velocities zeroed) or a fixed one
    /// the scene lets sessions arrange (a mocap body: tables, boards, obstacles).
    fn set_body_pose(&self, body: &str, world_from_body: Pose) -> Pending<()>;
}

/// Every capability: what a session needs of the robot it runs on. Implemented for every
/// type that has them all, so `Arc<dyn Robot>` holds any backend, wrapped or not.
pub trait Robot:
    StateReader + JointArm + CartesianArm + Gripper + MobileBase + Sensors + Faults + Simulation
{
}

impl<T> Robot for T where
    T: StateReader
        + JointArm
        + CartesianArm
        + Gripper
        + MobileBase
        + Sensors
        + Faults
        + Simulation
        + ?Sized
{
}

// A shared robot has the capabilities of the robot it shares, so `Arc<dyn Robot>` and
// `Arc<SimHandle>` can be wrapped like the robot itself.

impl<T: StateReader + ?Sized> StateReader for Arc<T> {
    fn description(&self) -> &RobotDescription {
        (**self).description()
    }
    fn state(&self) -> Pending<RobotState> {
        (**self).state()
    }
}

impl<T: JointArm + ?Sized> JointArm for Arc<T> {
    fn set_joint_targets(&self, targets: Vec<(String, f64)>) -> Pending<()> {
        (**self).set_joint_targets(targets)
    }
    fn hold_position(&self) -> Pending<()> {
        (**self).hold_position()
    }
    fn set_stiffness(&self, arm: &str, scale: f64) -> Pending<()> {
        (**self).set_stiffness(arm, scale)
    }
    fn run_controller(
        &self,
        duration_s: f64,
        period_s: f64,
        controller: Box<dyn JointController>,
    ) -> Pending<ControllerReport> {
        (**self).run_controller(duration_s, period_s, controller)
    }
}

impl<T: CartesianArm + ?Sized> CartesianArm for Arc<T> {
    fn set_ee_target(&self, arm: &str, world_from_ee: Pose) -> Pending<IkReport> {
        (**self).set_ee_target(arm, world_from_ee)
    }
}

impl<T: Gripper + ?Sized> Gripper for Arc<T> {
    fn set_gripper(&self, arm: &str, opening_m: f64) -> Pending<()> {
        (**self).set_gripper(arm, opening_m)
    }
    fn gripper_state(&self, arm: &str) -> Pending<GripperState> {
        (**self).gripper_state(arm)
    }
}

impl<T: MobileBase + ?Sized> MobileBase for Arc<T> {
    fn set_base_velocity(&self, vx_m_s: f64, vy_m_s: f64, wz_rad_s: f64) -> Pending<()> {
        (**self).set_base_velocity(vx_m_s, vy_m_s, wz_rad_s)
    }
}

impl<T: Sensors + ?Sized> Sensors for Arc<T> {
    fn render(&self, camera: &str, kind: ImageKind) -> Pending<Image> {
        (**self).render(camera, kind)
    }
    fn markers(&self, camera: &str, noise: MarkerNoise) -> Pending<Vec<MarkerObservation>> {
        (**self).markers(camera, noise)
    }
    fn wrench(&self, sensor: &str) -> Pending<Wrench> {
        (**self).wrench(sensor)
    }
    fn tactile(&self) -> Pending<Vec<TactileArray>> {
        (**self).tactile()
    }
    fn accelerometer(&self, sensor: &str) -> Pending<[f64; 3]> {
        (**self).accelerometer(sensor)
    }
}

impl<T: Faults + ?Sized> Faults for Arc<T> {
    fn inject_fault(&self, fault: Fault) -> Pending<()> {
        (**self).inject_fault(fault)
    }
    fn clear_faults(&self) -> Pending<()> {
        (**self).clear_faults()
    }
}

impl<T: Simulation + ?Sized> Simulation for Arc<T> {
    fn step(&self, duration_s: f64) -> Pending<RobotState> {
        (**self).step(duration_s)
    }
    fn reset(&self, seed: u64) -> Pending<RobotState> {
        (**self).reset(seed)
    }
    fn set_joint_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        (**self).set_joint_positions(q)
    }
    fn set_base_pose(&self, pose: BasePose) -> Pending<()> {
        (**self).set_base_pose(pose)
    }
    fn set_object_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        (**self).set_object_positions(q)
    }
    fn set_body_pose(&self, body: &str, world_from_body: Pose) -> Pending<()> {
        (**self).set_body_pose(body, world_from_body)
    }
}
