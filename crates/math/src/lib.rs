//! Pure geometry for Mantis: SE(3) helpers on nalgebra's `Isometry3<f64>`, serial kinematic
//! chains (forward kinematics of every link, geometric Jacobians, joint limits), a damped
//! least-squares inverse-kinematics solver that respects joint limits, the arms of the PR2,
//! Cody and Zora as chains, and parsers for the joint tables those chains are transcribed
//! from. No IO, no threads: everything is plain functions over plain data, so the simulator
//! backend, the learning crates and tests can share one definition of each robot's kinematics.

pub mod chain;
pub mod ik;
pub mod joint_table;
pub mod robots;
pub mod se3;

pub use chain::{ChainError, ChainJoint, JointKind, KinematicChain};
pub use ik::{IkConfig, IkError, IkSolution, IkTarget, solve as solve_ik};
pub use robots::Side;
