//! Where a session's robot comes from. The engine asks its [`Backend`] for one robot per
//! session and wraps it in the joint limits and the emergency stop itself, so every backend
//! gets the same safety. MuJoCo is the product; the kinematic robot runs sessions without
//! Python (the engine's own tests use it).

use std::sync::Arc;

use mantis_backends::{BackendError, SimConfig, SimHandle};
use mantis_robot::{KinematicRobot, Robot};

use crate::action::SessionSpec;

/// Opens the robot a session drives. Called on a blocking thread: opening may take seconds.
/// The robot shuts down when its last handle is dropped.
pub trait Backend: Send + Sync {
    /// The robot and scene of `spec`, seeded with `spec.seed`.
    ///
    /// # Errors
    /// The backend's error when the robot cannot be opened (unknown robot or scene, a
    /// simulator that does not start).
    fn open(&self, spec: &SessionSpec) -> Result<Arc<dyn Robot>, BackendError>;
}

/// One MuJoCo simulation per session, in its own thread.
#[derive(Clone, Copy, Debug, Default)]
pub struct MujocoBackend;

impl Backend for MujocoBackend {
    fn open(&self, spec: &SessionSpec) -> Result<Arc<dyn Robot>, BackendError> {
        let sim = SimHandle::spawn(SimConfig {
            robot: spec.robot.clone(),
            scene: spec.scene.clone(),
            seed: spec.seed,
            timestep_s: None,
        })?;
        Ok(Arc::new(sim))
    }
}

/// The pure-Rust kinematic robot of `mantis-robot`: joints move at their speed limits, no
/// physics and no scene objects (the scene is not loaded), no Python.
#[derive(Clone, Copy, Debug, Default)]
pub struct KinematicBackend;

impl Backend for KinematicBackend {
    fn open(&self, spec: &SessionSpec) -> Result<Arc<dyn Robot>, BackendError> {
        Ok(Arc::new(KinematicRobot::new(&spec.robot)?))
    }
}
