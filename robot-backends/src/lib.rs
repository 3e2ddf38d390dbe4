//! Robot backends: the MuJoCo simulator driven from Rust through pyo3.
//!
//! Each [`SimHandle`] owns one MuJoCo model and data on its own OS thread, which stays
//! attached to the embedded Python interpreter for its whole life; callers send commands
//! over a channel and get answers as [`Pending`] replies, so nothing outside
//! [`Pending::wait`] ever blocks on the physics. Robot and scene MJCF files are embedded in
//! the binary (see `models/`) and composed at load time. The interpreter is started once per
//! process from the project's venv (baked at build time, overridable with `MANTIS_VENV`).
//! Everything a caller sees is the plain data of [`api`].

pub mod api;
pub mod bench;
mod describe;
mod error;
mod faults;
mod handle;
mod models;
mod pending;
mod python;
mod robots;
mod sensors;
mod sim;

pub use api::*;
pub use error::BackendError;
pub use handle::SimHandle;
pub use pending::Pending;

use serde::{Deserialize, Serialize};

/// Which robot in which scene, and the seed of every random draw (sensor noise, outliers).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SimConfig {
    pub robot: String,
    pub scene: String,
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            robot: "pr2".into(),
            scene: "kitchen".into(),
            seed: 0,
        }
    }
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

/// The robots this backend can simulate.
pub fn robots() -> &'static [&'static str] {
    &["pr2", "cody", "zora"]
}

/// The scenes embedded in the binary (`models/scenes/*.xml`).
pub fn scenes() -> &'static [&'static str] {
    models::scene_names()
}

/// The articulated objects of a scene (body `<o>`, joint `<o>_joint`, site `<o>_handle`),
/// read from the embedded MJCF without starting a simulation.
pub fn scene_objects(scene: &str) -> Result<Vec<String>, BackendError> {
    let xml = models::scene_xml(scene)?;
    Ok(models::objects_in_xml(xml))
}
