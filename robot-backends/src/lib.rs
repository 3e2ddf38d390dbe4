//! Robot backends: the MuJoCo simulator driven from Rust through pyo3.
//!
//! Each [`SimHandle`] owns one MuJoCo model and data on its own OS thread
//! (`mantis-sim-<robot>`), which stays attached to the embedded Python interpreter for its
//! whole life; callers send commands over a channel and get answers as [`Pending`] replies,
//! so nothing outside [`Pending::wait`] ever blocks on the physics, and several handles run
//! side by side (MuJoCo releases the GIL while it steps). Robot and scene MJCF files are
//! embedded in the binary (see `models/`) and composed at load time; `procedural-<seed>`
//! scenes are generated then (see [`procedural`]). The interpreter is
//! started once per process from the project's venv (baked in at build time, overridable
//! with `MANTIS_VENV`); a missing venv or `mujoco` module is a
//! [`BackendError::PythonEnvironment`] naming the repair command. Everything a caller sees
//! is the plain data of [`api`] (the vocabulary of `mantis-robot`, re-exported), and
//! [`SimHandle`] implements every capability trait of `mantis-robot` (`StateReader`,
//! `JointArm`, `CartesianArm`, `Gripper`, `MobileBase`, `Sensors`, `Faults`,
//! `Simulation`), so its safety wrappers and sessions written against the traits drive it.
//!
//! Layers, each importing only those below: `handle` (the caller's side) and `sim` (the
//! simulation thread, itself layered) over `command` (the messages between them), `models`
//! (embedded MJCF) over `procedural` (scenes generated from a seed, plain Rust), `robots`
//! (MJCF names of the tool frames), `mujoco` (helpers over the bindings) and `python` (the
//! interpreter and its errors); `capabilities` maps the traits onto the handle, and `bench`
//! measures it.
//!
//! Names the models provide (see `RobotDescription` for the full lists):
//!
//! | robot | arms (tool) | cameras | other sensors |
//! |---|---|---|---|
//! | `pr2` | `r_arm`, `l_arm` (gripper) | `head_camera` | accelerometers `r_gripper_accel`, `l_gripper_accel`; tactile `{r,l}_gripper_{l,r}_finger_tactile` (5x3); grippers `r_arm`, `l_arm` |
//! | `cody` | `r_arm` (hook), `l_arm` (stub) | - | force-torque `r_wrist_ft` |
//! | `zora` | `arm` (gripper) | `external_camera` (also sees the `marker_*` sites: `base_link`, `arm_1_link` … `arm_7_link`, `tool`) | tactile `l_finger_tactile`, `r_finger_tactile` (6x14); gripper `arm` |
//!
//! Conventions:
//! - Freshly loaded, every servo holds the pose the model starts in.
//! - `step` rounds to whole physics steps and carries the remainder to the next call.
//! - A NaN/inf state or a MuJoCo instability warning ends in [`BackendError::Diverged`];
//!   the handle then refuses to step until [`SimHandle::reset`].
//! - Marker poses are in MuJoCo's camera frame (x right, y up, looking along -z).
//!   Position noise is N(0, σ) per axis; orientation noise is a rotation vector with
//!   N(0, σ) per component, applied on the world side; outliers are uniform over the view
//!   volume 0.3-3 m deep and over rotations.
//! - Depth images are linear metres; pixels that see nothing read the far clipping plane.
//! - Tactile forces: the pad's touch-sensor force shared among taxels in proportion to how
//!   deep MuJoCo's tactile sensor says each is pressed.
//! - Gripper opening is the sum of the finger joints (the distance the pads moved apart).
//! - Faults: `BlockJoint` jams the joint (motor off, huge damping and friction);
//!   `BendLink` rotates whatever follows the joint's link about an axis perpendicular to
//!   it; `SwapTool { length_m }` moves the tool frame `length_m` further along its x
//!   (approach) axis (negative: a shorter tool), and the tool's marker (`marker_tool`) with it. The robots' own chains (mantis-math, used by
//!   `set_ee_target`) do not know about faults: noticing them is the learner's job.
//!   `SimulationFailure` breaks the simulation itself (a Python exception at the next
//!   step, a NaN state, the thread's death) so the layers above can prove they survive it.

pub mod api;
pub mod bench;
mod capabilities;
mod command;
mod handle;
mod models;
mod mujoco;
pub mod procedural;
mod python;
mod robots;
mod sim;

pub use api::*;
pub use handle::SimHandle;
/// The backend's errors are the robot capabilities' errors.
pub use mantis_robot::RobotError as BackendError;
pub use mantis_robot::{
    CartesianArm, EmergencyStop, Faults, Gripper, JointArm, JointLimits, LimitPolicy, MobileBase,
    Pending, Robot, Sensors, Simulation, StateReader,
};

use serde::{Deserialize, Serialize};

/// Which robot in which scene, and the seed of every random draw (sensor noise, outliers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    pub robot: String,
    pub scene: String,
    pub seed: u64,
    /// Physics timestep override, seconds (None: the model's own, 2 ms for the shipped
    /// models). A 1 kHz controller needs 1 ms or less.
    pub timestep_s: Option<f64>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            robot: "pr2".into(),
            scene: "kitchen".into(),
            seed: 0,
            timestep_s: None,
        }
    }
}

/// The robots this backend can simulate.
pub fn robots() -> &'static [&'static str] {
    &mantis_robot::definitions::ROBOTS
}

/// The scenes embedded in the binary (`models/scenes/*.xml`). Procedural scenes
/// (`procedural-<seed>`, `procedural-<seed>-locked`, `procedural-<seed>-rigid`, see
/// [`procedural`]) are valid too, wherever a scene name is accepted, but are not listed.
pub fn scenes() -> &'static [&'static str] {
    models::scene_names()
}

/// The articulated objects of a scene (body `<o>`, joint `<o>_joint`, site `<o>_handle`),
/// read from the embedded or generated MJCF without starting a simulation.
pub fn scene_objects(scene: &str) -> Result<Vec<String>, BackendError> {
    let xml = models::scene_xml(scene)?;
    Ok(models::objects_in_xml(&xml))
}

/// What a procedural scene holds (for a trial's record): `Ok(None)` for an embedded scene,
/// an error for an unknown or malformed scene name.
pub fn procedural_mechanism(scene: &str) -> Result<Option<procedural::Mechanism>, BackendError> {
    match procedural::parse_scene_name(scene)? {
        Some((seed, variant)) => Ok(Some(procedural::Mechanism::generate(seed, variant))),
        None => models::scene_xml(scene).map(|_| None),
    }
}
