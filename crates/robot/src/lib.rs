//! The robot as Mantis sees it, whatever drives it: the vocabulary every backend speaks
//! ([`RobotDescription`], [`RobotState`], [`Fault`], …), small capability traits in the
//! manner of openrr's `arci` ([`StateReader`], [`JointArm`], [`CartesianArm`], [`Gripper`],
//! [`MobileBase`], [`Sensors`], [`Faults`], [`Simulation`], and [`Robot`] for all of them),
//! commands answered through [`Pending`] replies, one error type ([`RobotError`]), the robots'
//! definitions (base, arms, tools, ready poses), and safety wrappers that give any backend
//! joint limits ([`JointLimits`]) and an emergency stop ([`EmergencyStop`]).
//!
//! [`KinematicRobot`] implements every capability in plain Rust (the arms' chains of
//! `mantis-math`, joints moving at their speed limits on a simulated clock), so sessions can
//! be tested without Python. The MuJoCo backend (`mantis-backends`) is the product; it
//! implements the same traits. This crate links no Python, no Rerun and does no IO; its one
//! runtime dependency is tokio's oneshot channel behind [`Pending`].

mod capabilities;
pub mod definitions;
mod error;
mod ik;
mod kinematic;
mod pending;
mod safety;
mod vocabulary;

pub use capabilities::{
    CartesianArm, Faults, Gripper, JointArm, MobileBase, Robot, Sensors, Simulation, StateReader,
};
pub use error::RobotError;
pub use ik::solve_ee_target;
pub use kinematic::{EMPTY_SCENE, KINEMATIC_TIMESTEP_S, KinematicRobot};
pub use pending::{Pending, Reply};
pub use safety::{EmergencyStop, JointLimits, LimitPolicy};
pub use vocabulary::*;
