//! The caller's side of a simulation: a channel to the sim thread and a cached description.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use mantis_robot::{Pending, Reply};

use crate::api::{
    BasePose, ControllerReport, Fault, GripperState, IkReport, Image, ImageKind, JointController,
    MarkerNoise, MarkerObservation, Pose, RobotDescription, RobotState, TactileArray, Wrench,
};
use crate::command::{Command, ControllerRun};
use crate::{BackendError, SimConfig};

struct Inner {
    tx: mpsc::Sender<Command>,
    thread: Mutex<Option<JoinHandle<()>>>,
}

impl Drop for Inner {
    fn drop(&mut self) {
        let _ = self.tx.send(Command::Shutdown);
        if let Some(t) = self.thread.lock().ok().and_then(|mut t| t.take()) {
            let _ = t.join();
        }
    }
}

/// A running simulation of one robot in one scene. Cheap to clone; the simulation thread
/// stops when the last clone is dropped (or on [`SimHandle::shutdown`]).
#[derive(Clone)]
pub struct SimHandle {
    inner: Arc<Inner>,
    description: Arc<RobotDescription>,
}

impl std::fmt::Debug for SimHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimHandle")
            .field("robot", &self.description.robot)
            .field("scene", &self.description.scene)
            .finish_non_exhaustive()
    }
}

impl SimHandle {
    /// Starts the simulation thread (one per handle; it stays attached to the Python
    /// interpreter and owns the MjModel/MjData), loads robot + scene and returns once they
    /// are loaded. Blocking (~0.1-0.5 s); async callers use `spawn_blocking`.
    pub fn spawn(cfg: SimConfig) -> Result<SimHandle, BackendError> {
        Self::spawn_with_models(cfg, Vec::new())
    }

    /// Like [`SimHandle::spawn`], with `files` (paths relative to `models/`, e.g.
    /// `robots/test.xml`) added to or replacing the embedded MJCF files. For model
    /// development and tests.
    pub fn spawn_with_models(
        cfg: SimConfig,
        files: Vec<(String, String)>,
    ) -> Result<SimHandle, BackendError> {
        let composed = crate::models::compose(&cfg.robot, &cfg.scene, &files)?;
        crate::python::ensure_interpreter()?;
        let (tx, rx) = mpsc::channel::<Command>();
        let (ready_tx, ready_rx) = mpsc::sync_channel::<Result<RobotDescription, BackendError>>(1);
        let name = format!("mantis-sim-{}", cfg.robot);
        let thread = std::thread::Builder::new()
            .name(name)
            .spawn(move || crate::sim::run_thread(cfg, composed, rx, ready_tx))
            .map_err(|e| BackendError::invalid("simulation thread", e.to_string()))?;
        match ready_rx.recv() {
            Ok(Ok(description)) => Ok(SimHandle {
                inner: Arc::new(Inner {
                    tx,
                    thread: Mutex::new(Some(thread)),
                }),
                description: Arc::new(description),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let _ = thread.join();
                Err(BackendError::Stopped)
            }
        }
    }

    fn send<T>(&self, make: impl FnOnce(Reply<T>) -> Command) -> Pending<T> {
        let (reply, pending) = Pending::channel();
        // A failed send drops the reply sender, so the Pending reports Stopped.
        let _ = self.inner.tx.send(make(reply));
        pending
    }

    /// Robot, scene, joints, links, sensors, objects, geoms. Cached: no round trip.
    pub fn description(&self) -> &RobotDescription {
        &self.description
    }

    pub fn state(&self) -> Pending<RobotState> {
        self.send(Command::State)
    }

    /// Advances simulated time by `duration_s` (rounded to whole physics steps, carrying
    /// the remainder over to the next call) and returns the state after it.
    pub fn step(&self, duration_s: f64) -> Pending<RobotState> {
        if !duration_s.is_finite() || duration_s < 0.0 {
            return Pending::ready(Err(BackendError::invalid(
                "step duration",
                format!("{duration_s} s (must be finite and >= 0)"),
            )));
        }
        self.send(|r| Command::Step(duration_s, r))
    }

    /// Runs `controller` on the simulation thread every `period_s` of simulated time for
    /// `duration_s`: a control loop without a channel round trip per period (a 1 kHz loop
    /// driven from another thread spends most of its time in the hand-off). Returns the
    /// state after the run and how many periods ran.
    pub fn run_controller(
        &self,
        duration_s: f64,
        period_s: f64,
        controller: Box<dyn JointController>,
    ) -> Pending<ControllerReport> {
        if !duration_s.is_finite() || duration_s < 0.0 {
            return Pending::ready(Err(BackendError::invalid(
                "controller duration",
                format!("{duration_s} s (must be finite and >= 0)"),
            )));
        }
        if !period_s.is_finite() || period_s <= 0.0 {
            return Pending::ready(Err(BackendError::invalid(
                "controller period",
                format!("{period_s} s (must be finite and > 0)"),
            )));
        }
        self.send(|r| {
            Command::RunController(
                ControllerRun {
                    duration_s,
                    period_s,
                    controller,
                },
                r,
            )
        })
    }

    /// Position-servo targets by joint name (radians or metres).
    pub fn set_joint_targets(&self, targets: Vec<(String, f64)>) -> Pending<()> {
        self.send(|r| Command::SetJointTargets(targets, r))
    }

    /// Every servo's target becomes its joint's current position (gripper openings
    /// included), so the robot holds the pose it is in.
    pub fn hold_position(&self) -> Pending<()> {
        self.send(Command::HoldPosition)
    }

    /// Teleports joints (velocities zeroed, servo targets set to the same positions).
    pub fn set_joint_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        self.send(|r| Command::SetJointPositions(q, r))
    }

    /// Teleports scene objects' joints (`q` from the closed position, radians or metres;
    /// velocities zeroed), e.g. to close every door between trials.
    pub fn set_object_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        self.send(|r| Command::SetObjectPositions(q, r))
    }

    /// Places a scene body that has a free joint (velocities zeroed) or is a mocap body.
    pub fn set_body_pose(&self, body: &str, world_from_body: Pose) -> Pending<()> {
        let body = body.to_owned();
        self.send(|r| Command::SetBodyPose(body, world_from_body, r))
    }

    /// Base velocity in the base frame. A differential drive ignores `vy_m_s`.
    pub fn set_base_velocity(&self, vx_m_s: f64, vy_m_s: f64, wz_rad_s: f64) -> Pending<()> {
        self.send(|r| Command::SetBaseVelocity([vx_m_s, vy_m_s, wz_rad_s], r))
    }

    /// Teleports the base (its velocity is zeroed).
    pub fn set_base_pose(&self, pose: BasePose) -> Pending<()> {
        self.send(|r| Command::SetBasePose(pose, r))
    }

    /// Scales the stiffness of `arm`'s joint servos (1 = as built, in (0, 1]); damping
    /// scales with the square root. A jammed (blocked) joint stays jammed.
    pub fn set_stiffness(&self, arm: &str, scale: f64) -> Pending<()> {
        let arm = arm.to_string();
        self.send(|r| Command::SetStiffness(arm, scale, r))
    }

    /// Opening between the fingers, metres (clamped to the gripper's range).
    pub fn set_gripper(&self, arm: &str, opening_m: f64) -> Pending<()> {
        let arm = arm.to_string();
        self.send(|r| Command::SetGripper(arm, opening_m, r))
    }

    /// IK on the robot's own kinematic chain (mantis-math) from the current state; the
    /// result becomes the arm's joint targets.
    pub fn set_ee_target(&self, arm: &str, world_from_ee: Pose) -> Pending<IkReport> {
        let arm = arm.to_string();
        self.send(|r| Command::SetEeTarget(arm, world_from_ee, r))
    }

    /// A 640x480 image of `camera`: RGB, or depth in metres.
    pub fn render(&self, camera: &str, kind: ImageKind) -> Pending<Image> {
        let camera = camera.to_string();
        self.send(|r| Command::Render(camera, kind, r))
    }

    /// Every `marker_*` site `camera` sees, with noise and outliers drawn from the seeded RNG.
    pub fn markers(&self, camera: &str, noise: MarkerNoise) -> Pending<Vec<MarkerObservation>> {
        let camera = camera.to_string();
        self.send(|r| Command::Markers(camera, noise, r))
    }

    /// Force-torque sensor reading in the sensor frame (`r_wrist_ft`).
    pub fn wrench(&self, sensor: &str) -> Pending<Wrench> {
        let sensor = sensor.to_string();
        self.send(|r| Command::Wrench(sensor, r))
    }

    /// Every tactile array of the robot.
    pub fn tactile(&self) -> Pending<Vec<TactileArray>> {
        self.send(Command::Tactile)
    }

    pub fn gripper_state(&self, arm: &str) -> Pending<GripperState> {
        let arm = arm.to_string();
        self.send(|r| Command::GripperState(arm, r))
    }

    /// Linear acceleration in the sensor frame, m/s^2 (includes gravity: ~9.81 up at rest).
    pub fn accelerometer(&self, sensor: &str) -> Pending<[f64; 3]> {
        let sensor = sensor.to_string();
        self.send(|r| Command::Accelerometer(sensor, r))
    }

    pub fn inject_fault(&self, fault: Fault) -> Pending<()> {
        self.send(|r| Command::InjectFault(fault, r))
    }

    pub fn clear_faults(&self) -> Pending<()> {
        self.send(Command::ClearFaults)
    }

    /// Back to the initial state (faults cleared, targets at home) with a new RNG seed.
    pub fn reset(&self, seed: u64) -> Pending<RobotState> {
        self.send(|r| Command::Reset(seed, r))
    }

    /// Diagnostics hook: runs Python `code` on the simulation thread with `mujoco`, `np`,
    /// `m` (MjModel) and `d` (MjData) in scope and returns `repr(result)` if the code sets
    /// a variable `result`, else an empty string. Tests use it to break the physics.
    pub fn exec_python(&self, code: &str) -> Pending<String> {
        let code = code.to_string();
        self.send(|r| Command::ExecPython(code, r))
    }

    /// Benchmark hook: steps per second of a plain Python `mujoco.mj_step` loop over a
    /// copy of this model's data, on the simulation thread.
    pub fn python_step_rate(&self, steps: usize) -> Pending<f64> {
        self.send(|r| Command::PythonStepRate(steps, r))
    }

    /// Stops the simulation thread now; other clones then get `BackendError::Stopped`.
    pub fn shutdown(self) {
        let _ = self.inner.tx.send(Command::Shutdown);
    }
}
