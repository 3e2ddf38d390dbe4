//! The simulation as the thread holds it: MuJoCo's model and data, live views of the arrays
//! the commands read and write, and where each joint, arm, object and sensor of the
//! description lives in them. The bottom layer of the simulation; every other module of it
//! adds methods to [`Sim`].

use nalgebra::Isometry3;
use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use rand::rngs::StdRng;

use crate::BackendError;
use crate::api::RobotDescription;
use crate::mujoco::iso_from_xpos_xquat;
use crate::python::PyResultExt;

pub(super) const IMAGE_WIDTH: usize = 640;
pub(super) const IMAGE_HEIGHT: usize = 480;

/// Plain-Rust copy of the model's index tables, read once at load.
pub(super) struct Meta {
    pub body_names: Vec<String>,
    pub body_parent: Vec<usize>,
    pub jnt_names: Vec<String>,
    pub jnt_type: Vec<usize>,
    pub jnt_qposadr: Vec<usize>,
    pub jnt_dofadr: Vec<usize>,
    pub jnt_bodyid: Vec<usize>,
    pub jnt_range: Vec<[f64; 2]>,
    pub jnt_limited: Vec<bool>,
    pub jnt_axis: Vec<[f64; 3]>,
    pub act_names: Vec<String>,
    pub site_names: Vec<String>,
    pub site_bodyid: Vec<usize>,
    pub cam_names: Vec<String>,
    pub cam_bodyid: Vec<usize>,
    pub cam_fovy_deg: Vec<f64>,
    pub sensor_names: Vec<String>,
    pub sensor_adr: Vec<usize>,
    pub geom_bodyid: Vec<usize>,
    /// Each body's row in `mocap_pos` / `mocap_quat`, if it is a mocap body.
    pub body_mocapid: Vec<Option<usize>>,
}

impl Meta {
    fn id(names: &[String], name: &str) -> Option<usize> {
        names.iter().position(|n| n == name)
    }
    pub fn body(&self, name: &str) -> Option<usize> {
        Self::id(&self.body_names, name)
    }
    pub fn joint(&self, name: &str) -> Option<usize> {
        Self::id(&self.jnt_names, name)
    }
    pub fn actuator(&self, name: &str) -> Option<usize> {
        Self::id(&self.act_names, name)
    }
    pub fn site(&self, name: &str) -> Option<usize> {
        Self::id(&self.site_names, name)
    }
    pub fn camera(&self, name: &str) -> Option<usize> {
        Self::id(&self.cam_names, name)
    }
    pub fn sensor(&self, name: &str) -> Option<usize> {
        Self::id(&self.sensor_names, name)
    }
    /// Is `body` equal to or below `ancestor`?
    pub fn is_below(&self, mut body: usize, ancestor: usize) -> bool {
        loop {
            if body == ancestor {
                return true;
            }
            if body == 0 {
                return false;
            }
            body = self.body_parent[body];
        }
    }
}

/// A joint of `RobotDescription::joints` and where it lives in the MuJoCo arrays.
pub(super) struct JointSlot {
    pub name: String,
    pub jnt: usize,
    pub qadr: usize,
    pub dadr: usize,
    /// The `<joint>_pos` position servo, if any.
    pub pos_act: Option<usize>,
}

pub(super) struct ArmSlot {
    pub arm: String,
    pub tool_site: usize,
    pub chain: Option<mantis_math::KinematicChain>,
    /// For each chain joint: index into `Sim::joints`.
    pub chain_slots: Vec<usize>,
    /// Finger joints (indices into `Sim::joints`).
    pub fingers: Vec<usize>,
    /// The `<gripper group>_pos` servo, whose control is the opening itself (a tendon summing
    /// the finger joints), if the model has one.
    pub gripper_act: Option<usize>,
    /// Otherwise the fingers' own `<joint>_pos` servos, each taking its share of the opening.
    pub finger_acts: Vec<usize>,
}

pub(super) struct ObjectSlot {
    pub name: String,
    pub qadr: usize,
    pub dadr: usize,
    pub q_closed: f64,
    pub handle_site: usize,
}

/// A MuJoCo `tactile` sensor: depth per taxel, turned into forces with the contact force
/// on the pad's body.
pub(super) struct TactileSlot {
    pub name: String,
    pub rows: usize,
    pub cols: usize,
    pub adr: usize,
    /// Body whose contacts load this pad.
    pub pad_body: usize,
    /// `<name without _tactile>_touch`: the pad's total normal force, if the model has it.
    pub touch_adr: Option<usize>,
}

/// A model parameter changed by a fault, to restore on `clear_faults`.
pub(super) struct Saved {
    pub array: &'static str,
    pub index: usize,
    pub values: Vec<f64>,
}

pub(super) struct Sim<'py> {
    pub py: Python<'py>,
    pub mj: Bound<'py, PyModule>,
    pub m: Bound<'py, PyAny>,
    pub d: Bound<'py, PyAny>,
    pub step_fn: Bound<'py, PyAny>,
    pub forward_fn: Bound<'py, PyAny>,
    pub qpos: Bound<'py, PyArrayDyn<f64>>,
    pub qvel: Bound<'py, PyArrayDyn<f64>>,
    pub ctrl: Bound<'py, PyArrayDyn<f64>>,
    pub qfrc_actuator: Bound<'py, PyArrayDyn<f64>>,
    pub xpos: Bound<'py, PyArrayDyn<f64>>,
    pub xquat: Bound<'py, PyArrayDyn<f64>>,
    pub site_xpos: Bound<'py, PyArrayDyn<f64>>,
    pub site_xmat: Bound<'py, PyArrayDyn<f64>>,
    pub cam_xpos: Bound<'py, PyArrayDyn<f64>>,
    pub cam_xmat: Bound<'py, PyArrayDyn<f64>>,
    pub sensordata: Bound<'py, PyArrayDyn<f64>>,
    pub meta: Meta,
    pub desc: RobotDescription,
    pub timestep_s: f64,
    pub joints: Vec<JointSlot>,
    pub base_body: usize,
    /// qpos addresses of base_x, base_y, base_yaw.
    pub base_q: Option<[usize; 3]>,
    pub base_acts: [Option<usize>; 3],
    /// Base-frame velocity command.
    pub base_cmd: [f64; 3],
    pub arms: Vec<ArmSlot>,
    pub objects: Vec<ObjectSlot>,
    pub link_bodies: Vec<usize>,
    pub named_bodies: Vec<usize>,
    pub renderer: Option<Bound<'py, PyAny>>,
    pub tactile: Vec<TactileSlot>,
    pub force_helper: Option<Bound<'py, PyAny>>,
    /// Live views of MuJoCo's instability warnings (`d.warning[mjWARN_BAD*]`).
    pub bad_warnings: Vec<(&'static str, Bound<'py, PyAny>)>,
    pub rng: StdRng,
    pub saved: Vec<Saved>,
    pub blocked: Vec<usize>,
    /// Servo gains as built (`kp`, `kv`) by actuator, noted when a stiffness scale first
    /// changes them.
    pub servo_nominal: std::collections::HashMap<usize, [f64; 2]>,
    pub initial_qpos: Vec<f64>,
    pub initial_ctrl: Vec<f64>,
    pub diverged: Option<BackendError>,
    /// An injected `SimFailure::PythonException` waiting for the next step.
    pub raise_on_step: bool,
    /// Simulated time asked for but not yet stepped (less than one timestep).
    pub time_carry_s: f64,
}

// Every access to MuJoCo's arrays goes through the simulation that owns them; for `view`
// the borrow of `self` is what keeps the unchecked slice from outliving a step.
#[allow(
    clippy::unused_self,
    reason = "array access is tied to the owning simulation's borrow"
)]
impl<'py> Sim<'py> {
    /// A MuJoCo array without numpy's dynamic borrow tracking, which costs about as much as
    /// building a whole `RobotState`.
    pub fn view<'a>(
        &'a self,
        a: &'a Bound<'py, PyArrayDyn<f64>>,
    ) -> Result<&'a [f64], BackendError> {
        // SAFETY: the arrays are views into this thread's MjModel/MjData, which live as long
        // as `self`, and only this thread touches them. Nothing writes them while a returned
        // slice is alive: slices are used within one read-only query (a state snapshot, a
        // finiteness check) and dropped before anything steps or modifies the simulation.
        unsafe { a.as_slice() }.map_err(|e| BackendError::invalid("MuJoCo array", e.to_string()))
    }

    pub fn read(&self, a: &Bound<'py, PyArrayDyn<f64>>) -> Result<Vec<f64>, BackendError> {
        let ro = a.readonly();
        ro.as_slice()
            .map(<[f64]>::to_vec)
            .map_err(|e| BackendError::invalid("MuJoCo array", e.to_string()))
    }

    /// Runs `f` over a mutable view of a MuJoCo array.
    pub fn write<R>(
        &self,
        a: &Bound<'py, PyArrayDyn<f64>>,
        f: impl FnOnce(&mut [f64]) -> R,
    ) -> Result<R, BackendError> {
        let mut rw = a.readwrite();
        let s = rw
            .as_slice_mut()
            .map_err(|e| BackendError::invalid("MuJoCo array", e.to_string()))?;
        Ok(f(s))
    }

    pub fn forward(&self) -> Result<(), BackendError> {
        self.forward_fn.call1((&self.m, &self.d)).py_err(self.py)?;
        Ok(())
    }

    pub fn sim_time(&self) -> f64 {
        self.d
            .getattr("time")
            .and_then(|t| t.extract())
            .unwrap_or(f64::NAN)
    }

    pub fn joint_slot(&self, name: &str) -> Result<usize, BackendError> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| BackendError::UnknownJoint {
                name: name.to_string(),
                valid: self.joints.iter().map(|j| j.name.clone()).collect(),
            })
    }

    /// The arm named `arm`; an unknown one lists the valid arms.
    pub fn arm_index(&self, arm: &str) -> Result<usize, BackendError> {
        self.arms
            .iter()
            .position(|a| a.arm == arm)
            .ok_or_else(|| BackendError::UnknownSensor {
                name: arm.to_string(),
                valid: self.arms.iter().map(|a| a.arm.clone()).collect(),
            })
    }

    /// The pose of `base_link` in the world.
    pub fn base_iso(&self) -> Isometry3<f64> {
        let xp = self.xpos.readonly();
        let xq = self.xquat.readonly();
        let (p, q) = (xp.as_slice().unwrap_or(&[]), xq.as_slice().unwrap_or(&[]));
        let b = self.base_body;
        if p.len() < 3 * b + 3 {
            return Isometry3::identity();
        }
        iso_from_xpos_xquat(&p[3 * b..3 * b + 3], &q[4 * b..4 * b + 4])
    }
}
