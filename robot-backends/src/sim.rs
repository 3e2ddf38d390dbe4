//! The simulation thread: owns the MjModel/MjData, executes commands in order.

use std::sync::mpsc;

use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion};
use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::api::*;
use crate::handle::{Command, ControllerRun};
use crate::models::ComposedModel;
use crate::python::{PyResultExt, py_error};
use crate::{BackendError, SimConfig};

pub(crate) const IMAGE_WIDTH: usize = 640;
pub(crate) const IMAGE_HEIGHT: usize = 480;

/// Yields before the idle simulation thread parks.
const YIELDS: usize = 20;
/// Physics steps between two divergence checks (a check costs a few µs).
const CHECK_EVERY_STEPS: usize = 100;
/// While the base moves, its base-frame velocity command is re-rotated into the world
/// frame this often.
const BASE_UPDATE_STEPS: usize = 5;

// mjtObj
pub(crate) const OBJ_BODY: i32 = 1;
pub(crate) const OBJ_JOINT: i32 = 3;
pub(crate) const OBJ_GEOM: i32 = 5;
pub(crate) const OBJ_SITE: i32 = 6;
pub(crate) const OBJ_CAMERA: i32 = 7;
pub(crate) const OBJ_ACTUATOR: i32 = 19;
pub(crate) const OBJ_SENSOR: i32 = 20;
// mjtJoint
pub(crate) const JNT_SLIDE: usize = 2;
pub(crate) const JNT_HINGE: usize = 3;

pub(crate) fn run_thread(
    cfg: SimConfig,
    composed: ComposedModel,
    rx: mpsc::Receiver<Command>,
    ready: mpsc::SyncSender<Result<RobotDescription, BackendError>>,
) {
    Python::attach(|py| {
        let mut sim = match Sim::load(py, &cfg, &composed) {
            Ok(sim) => sim,
            Err(e) => {
                let _ = ready.send(Err(e));
                return;
            }
        };
        let _ = ready.send(Ok(sim.desc.clone()));
        drop(ready);
        let mut rx = rx;
        loop {
            // Waiting for work must not hold the GIL: other sessions' threads need it.
            // A queued command is taken without giving up the GIL; only an empty queue waits.
            let (cmd, back) = match rx.try_recv() {
                Ok(cmd) => (Ok(cmd), rx),
                Err(mpsc::TryRecvError::Disconnected) => (Err(mpsc::RecvError), rx),
                Err(mpsc::TryRecvError::Empty) => py.detach(move || {
                    // Control loops send the next command right after a reply: offer the core
                    // a few times before parking (cheap when idle, no busy spinning).
                    for _ in 0..YIELDS {
                        match rx.try_recv() {
                            Ok(cmd) => return (Ok(cmd), rx),
                            Err(mpsc::TryRecvError::Disconnected) => {
                                return (Err(mpsc::RecvError), rx);
                            }
                            Err(mpsc::TryRecvError::Empty) => std::thread::yield_now(),
                        }
                    }
                    (rx.recv(), rx)
                }),
            };
            rx = back;
            let Ok(cmd) = cmd else { break };
            if !sim.execute(cmd) {
                break;
            }
        }
        sim.close();
    });
}

/// Plain-Rust copy of the model's index tables, read once at load.
pub(crate) struct Meta {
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
pub(crate) struct JointSlot {
    pub name: String,
    pub jnt: usize,
    pub qadr: usize,
    pub dadr: usize,
    /// The `<joint>_pos` position servo, if any.
    pub pos_act: Option<usize>,
}

pub(crate) struct ArmSlot {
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

pub(crate) struct ObjectSlot {
    pub name: String,
    pub qadr: usize,
    pub dadr: usize,
    pub q_closed: f64,
    pub handle_site: usize,
}

/// A model parameter changed by a fault, to restore on `clear_faults`.
pub(crate) struct Saved {
    pub array: &'static str,
    pub index: usize,
    pub values: Vec<f64>,
}

pub(crate) struct Sim<'py> {
    pub py: Python<'py>,
    pub mj: Bound<'py, PyModule>,
    pub m: Bound<'py, PyAny>,
    pub d: Bound<'py, PyAny>,
    step_fn: Bound<'py, PyAny>,
    forward_fn: Bound<'py, PyAny>,
    pub qpos: Bound<'py, PyArrayDyn<f64>>,
    pub qvel: Bound<'py, PyArrayDyn<f64>>,
    pub ctrl: Bound<'py, PyArrayDyn<f64>>,
    qfrc_actuator: Bound<'py, PyArrayDyn<f64>>,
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
    base_q: Option<[usize; 3]>,
    base_acts: [Option<usize>; 3],
    /// Base-frame velocity command.
    base_cmd: [f64; 3],
    pub arms: Vec<ArmSlot>,
    pub objects: Vec<ObjectSlot>,
    link_bodies: Vec<usize>,
    named_bodies: Vec<usize>,
    pub renderer: Option<Bound<'py, PyAny>>,
    pub tactile: Vec<crate::sensors::TactileSlot>,
    pub force_helper: Option<Bound<'py, PyAny>>,
    /// Live views of MuJoCo's instability warnings (`d.warning[mjWARN_BAD*]`).
    bad_warnings: Vec<(&'static str, Bound<'py, PyAny>)>,
    pub rng: StdRng,
    pub saved: Vec<Saved>,
    pub blocked: Vec<usize>,
    initial_qpos: Vec<f64>,
    initial_ctrl: Vec<f64>,
    diverged: Option<BackendError>,
    /// An injected `SimFailure::PythonException` waiting for the next step.
    pub raise_on_step: bool,
    /// Simulated time asked for but not yet stepped (less than one timestep).
    time_carry_s: f64,
}

fn arr<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    Ok(obj.getattr(name)?.cast_into::<PyArrayDyn<f64>>()?)
}

/// Any numeric model array, flattened, as f64 (load time only).
fn vec_f64(np: &Bound<'_, PyModule>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let a = np.call_method1("ascontiguousarray", (obj.getattr(name)?, "float64"))?;
    let a = a.call_method0("ravel")?;
    let a = a.cast_into::<PyArrayDyn<f64>>()?;
    let ro = a.readonly();
    Ok(ro.as_slice().map(<[f64]>::to_vec).unwrap_or_default())
}

fn vec_usize(np: &Bound<'_, PyModule>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<usize>> {
    Ok(vec_f64(np, obj, name)?
        .into_iter()
        .map(|v| v.max(0.0) as usize)
        .collect())
}

fn chunks<const N: usize>(v: &[f64]) -> Vec<[f64; N]> {
    v.chunks_exact(N)
        .map(|c| std::array::from_fn(|i| c[i]))
        .collect()
}

pub(crate) fn pose_from_xpos_xquat(p: &[f64], q_wxyz: &[f64]) -> Pose {
    Pose {
        position_m: [p[0], p[1], p[2]],
        orientation_xyzw: [q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]],
    }
}

pub(crate) fn iso_from_xpos_xmat(p: &[f64], r: &[f64]) -> Isometry3<f64> {
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(&r[..9]));
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

pub(crate) fn iso_from_xpos_xquat(p: &[f64], q: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
    )
}

impl<'py> Sim<'py> {
    fn load(
        py: Python<'py>,
        cfg: &SimConfig,
        composed: &ComposedModel,
    ) -> Result<Self, BackendError> {
        let mj = py.import("mujoco").py_err(py)?;
        let np = py.import("numpy").py_err(py)?;
        let assets = PyDict::new(py);
        for (k, v) in &composed.assets {
            assets
                .set_item(k, PyBytes::new(py, v.as_bytes()))
                .py_err(py)?;
        }
        let model_cls = mj.getattr("MjModel").py_err(py)?;
        let m = model_cls
            .call_method1("from_xml_string", (composed.xml.as_str(), assets))
            .py_err(py)?;
        // A diverging simulation must stay diverged so we can report it, instead of MuJoCo
        // silently resetting the data.
        (|| -> PyResult<()> {
            let opt = m.getattr("opt")?;
            let flags: i64 = opt.getattr("disableflags")?.extract()?;
            let bit: i64 = mj
                .getattr("mjtDisableBit")?
                .getattr("mjDSBL_AUTORESET")?
                .call_method0("__int__")?
                .extract()?;
            opt.setattr("disableflags", flags | bit)?;
            let glob = m.getattr("vis")?.getattr("global_")?;
            let w: i64 = glob.getattr("offwidth")?.extract()?;
            let h: i64 = glob.getattr("offheight")?.extract()?;
            glob.setattr("offwidth", w.max(IMAGE_WIDTH as i64))?;
            glob.setattr("offheight", h.max(IMAGE_HEIGHT as i64))?;
            m.getattr("vis")?
                .getattr("quality")?
                .setattr("offsamples", 0)?;
            Ok(())
        })()
        .py_err(py)?;
        let d = mj.getattr("MjData").py_err(py)?.call1((&m,)).py_err(py)?;
        let nkey: usize = m.getattr("nkey").py_err(py)?.extract().py_err(py)?;
        if nkey > 0 {
            mj.call_method1("mj_resetDataKeyframe", (&m, &d, 0))
                .py_err(py)?;
        }
        mj.call_method1("mj_forward", (&m, &d)).py_err(py)?;

        let meta = read_meta(py, &mj, &np, &m).py_err(py)?;
        if let Some(dt) = cfg.timestep_s {
            if !(dt.is_finite() && dt > 0.0 && dt <= 0.01) {
                return Err(BackendError::invalid(
                    "timestep",
                    format!("{dt} s (must be in (0, 0.01])"),
                ));
            }
            m.getattr("opt")
                .and_then(|o| o.setattr("timestep", dt))
                .py_err(py)?;
        }
        let timestep_s: f64 = m
            .getattr("opt")
            .and_then(|o| o.getattr("timestep"))
            .and_then(|t| t.extract())
            .py_err(py)?;

        let get = |o: &Bound<'py, PyAny>, n: &str| arr(o, n).py_err(py);
        let bad_warnings = ["mjWARN_BADQACC", "mjWARN_BADQVEL", "mjWARN_BADQPOS"]
            .iter()
            .map(|w| -> PyResult<(&'static str, Bound<'py, PyAny>)> {
                let i = mj
                    .getattr("mjtWarning")?
                    .getattr(*w)?
                    .call_method0("__int__")?;
                Ok((*w, d.getattr("warning")?.get_item(i)?))
            })
            .collect::<PyResult<Vec<_>>>()
            .py_err(py)?;
        let mut sim = Sim {
            py,
            step_fn: mj.getattr("mj_step").py_err(py)?,
            forward_fn: mj.getattr("mj_forward").py_err(py)?,
            qpos: get(&d, "qpos")?,
            qvel: get(&d, "qvel")?,
            ctrl: get(&d, "ctrl")?,
            qfrc_actuator: get(&d, "qfrc_actuator")?,
            xpos: get(&d, "xpos")?,
            xquat: get(&d, "xquat")?,
            site_xpos: get(&d, "site_xpos")?,
            site_xmat: get(&d, "site_xmat")?,
            cam_xpos: get(&d, "cam_xpos")?,
            cam_xmat: get(&d, "cam_xmat")?,
            sensordata: get(&d, "sensordata")?,
            mj,
            m,
            d,
            meta,
            desc: RobotDescription {
                robot: cfg.robot.clone(),
                scene: cfg.scene.clone(),
                base: BaseKind::Holonomic,
                joints: vec![],
                links: vec![],
                end_effectors: vec![],
                sensors: vec![],
                objects: vec![],
                geoms: vec![],
                timestep_s,
            },
            timestep_s,
            joints: vec![],
            base_body: 0,
            base_q: None,
            base_acts: [None; 3],
            base_cmd: [0.0; 3],
            arms: vec![],
            objects: vec![],
            link_bodies: vec![],
            named_bodies: vec![],
            renderer: None,
            tactile: vec![],
            force_helper: None,
            bad_warnings,
            rng: StdRng::seed_from_u64(cfg.seed),
            saved: vec![],
            blocked: vec![],
            initial_qpos: vec![],
            initial_ctrl: vec![],
            diverged: None,
            raise_on_step: false,
            time_carry_s: 0.0,
        };
        crate::describe::describe(&mut sim, &np)?;
        if nkey == 0 {
            sim.hold_current_pose()?;
        }
        sim.initial_qpos = sim.read(&sim.qpos)?;
        sim.initial_ctrl = sim.read(&sim.ctrl)?;
        Ok(sim)
    }

    /// Servo targets = the current joint positions (and gripper openings), so a freshly
    /// loaded robot stays where the model put it instead of flopping to zero.
    fn hold_current_pose(&mut self) -> Result<(), BackendError> {
        let qpos = self.read(&self.qpos)?;
        let mut targets: Vec<(usize, f64)> = self
            .joints
            .iter()
            .filter_map(|j| j.pos_act.map(|a| (a, qpos[j.qadr])))
            .collect();
        for arm in &self.arms {
            if let Some(a) = arm.gripper_act {
                targets.push((
                    a,
                    arm.fingers.iter().map(|&f| qpos[self.joints[f].qadr]).sum(),
                ));
            }
        }
        self.write(&self.ctrl, |ctrl| {
            for (a, v) in targets {
                ctrl[a] = v;
            }
        })
    }

    fn close(&mut self) {
        if let Some(r) = self.renderer.take() {
            let _ = r.call_method0("close");
        }
    }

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

    /// Executes one command; false when the thread should stop.
    fn execute(&mut self, cmd: Command) -> bool {
        match cmd {
            Command::State(r) => drop(r.send(self.state())),
            Command::Step(dt, r) => drop(r.send(self.step(dt))),
            Command::RunController(run, r) => drop(r.send(self.run_controller(run))),
            Command::SetJointTargets(t, r) => drop(r.send(self.set_joint_targets(&t))),
            Command::SetJointPositions(q, r) => drop(r.send(self.set_joint_positions(&q))),
            Command::SetObjectPositions(q, r) => drop(r.send(self.set_object_positions(&q))),
            Command::SetBaseVelocity(v, r) => drop(r.send(self.set_base_velocity(v))),
            Command::SetBasePose(p, r) => drop(r.send(self.set_base_pose(p))),
            Command::SetGripper(arm, o, r) => drop(r.send(self.set_gripper(&arm, o))),
            Command::SetEeTarget(arm, p, r) => drop(r.send(self.set_ee_target(&arm, &p))),
            Command::Render(cam, kind, r) => drop(r.send(self.render(&cam, kind))),
            Command::Markers(cam, noise, r) => drop(r.send(self.markers(&cam, &noise))),
            Command::Wrench(s, r) => drop(r.send(self.wrench(&s))),
            Command::Tactile(r) => drop(r.send(self.tactile())),
            Command::GripperState(arm, r) => drop(r.send(self.gripper_state(&arm))),
            Command::Accelerometer(s, r) => drop(r.send(self.accelerometer(&s))),
            Command::InjectFault(
                Fault::SimulationFailure {
                    failure: SimFailure::ThreadDeath,
                },
                r,
            ) => {
                // Acknowledged, then the thread is gone: as if it had crashed.
                drop(r.send(Ok(())));
                return false;
            }
            Command::InjectFault(f, r) => drop(r.send(self.inject_fault(&f))),
            Command::ClearFaults(r) => drop(r.send(self.clear_faults())),
            Command::Reset(seed, r) => drop(r.send(self.reset(seed))),
            Command::ExecPython(code, r) => drop(r.send(self.exec_python(&code))),
            Command::PythonStepRate(n, r) => drop(r.send(self.python_step_rate(n))),
            Command::Shutdown => return false,
        }
        true
    }

    pub fn state(&self) -> Result<RobotState, BackendError> {
        let (qpos, qvel, qfrc) = (
            self.view(&self.qpos)?,
            self.view(&self.qvel)?,
            self.view(&self.qfrc_actuator)?,
        );
        let (xpos, xquat) = (self.view(&self.xpos)?, self.view(&self.xquat)?);
        let (site_xpos, site_xmat) = (self.view(&self.site_xpos)?, self.view(&self.site_xmat)?);
        let body_pose =
            |b: usize| pose_from_xpos_xquat(&xpos[3 * b..3 * b + 3], &xquat[4 * b..4 * b + 4]);
        let site_iso = |s: usize| {
            iso_from_xpos_xmat(&site_xpos[3 * s..3 * s + 3], &site_xmat[9 * s..9 * s + 9])
        };
        let base = match self.base_q {
            Some([x, y, yaw]) => BasePose {
                x_m: qpos[x],
                y_m: qpos[y],
                yaw_rad: qpos[yaw],
            },
            None => BasePose::default(),
        };
        Ok(RobotState {
            sim_time_s: self.sim_time(),
            q: self.joints.iter().map(|j| qpos[j.qadr]).collect(),
            qd: self.joints.iter().map(|j| qvel[j.dadr]).collect(),
            effort: self.joints.iter().map(|j| qfrc[j.dadr]).collect(),
            base,
            world_from_links: self
                .link_bodies
                .iter()
                .map(|&b| (self.meta.body_names[b].clone(), body_pose(b)))
                .collect(),
            world_from_bodies: self
                .named_bodies
                .iter()
                .map(|&b| (self.meta.body_names[b].clone(), body_pose(b)))
                .collect(),
            world_from_ee: self
                .arms
                .iter()
                .map(|a| (a.arm.clone(), Pose::from_isometry(&site_iso(a.tool_site))))
                .collect(),
            objects: self
                .objects
                .iter()
                .map(|o| ObjectState {
                    name: o.name.clone(),
                    q: qpos[o.qadr] - o.q_closed,
                    world_from_handle: Pose::from_isometry(&site_iso(o.handle_site)),
                })
                .collect(),
        })
    }

    fn step(&mut self, duration_s: f64) -> Result<RobotState, BackendError> {
        if let Some(e) = &self.diverged {
            return Err(e.clone());
        }
        if std::mem::take(&mut self.raise_on_step) {
            self.py
                .run(
                    c"raise RuntimeError('injected fault: simulation_failure python_exception')",
                    None,
                    None,
                )
                .py_err(self.py)?;
        }
        let total = self.time_carry_s + duration_s;
        let mut remaining = (total / self.timestep_s + 1e-9).floor() as usize;
        self.time_carry_s = (total - remaining as f64 * self.timestep_s).max(0.0);
        let base_moving = self.base_cmd.iter().any(|v| *v != 0.0);
        let chunk = if base_moving {
            BASE_UPDATE_STEPS
        } else {
            CHECK_EVERY_STEPS
        };
        while remaining > 0 {
            let n = remaining.min(chunk);
            if base_moving {
                self.apply_base_velocity()?;
            }
            self.step_fn.call1((&self.m, &self.d, n)).py_err(self.py)?;
            remaining -= n;
            self.check_divergence()?;
        }
        self.state()
    }

    fn run_controller(&mut self, mut run: ControllerRun) -> Result<ControllerReport, BackendError> {
        if let Some(e) = &self.diverged {
            return Err(e.clone());
        }
        // A period shorter than a physics step would silently run slower than asked.
        if run.period_s < self.timestep_s * (1.0 - 1e-9) {
            return Err(BackendError::invalid(
                "controller period",
                format!(
                    "{} s is shorter than the physics timestep {} s (spawn with a smaller timestep_s)",
                    run.period_s, self.timestep_s
                ),
            ));
        }
        let steps_per_period = ((run.period_s / self.timestep_s).round() as usize).max(1);
        let periods = ((run.duration_s / (steps_per_period as f64 * self.timestep_s)) + 1e-9)
            .floor() as usize;
        let n = self.joints.len();
        let (mut q, mut qd) = (vec![0.0; n], vec![0.0; n]);
        let mut targets = vec![f64::NAN; n];
        {
            let ctrl = self.view(&self.ctrl)?;
            for (t, j) in targets.iter_mut().zip(&self.joints) {
                if let Some(a) = j.pos_act {
                    *t = ctrl[a];
                }
            }
        }
        let base_moving = self.base_cmd.iter().any(|v| *v != 0.0);
        let mut since_check = 0;
        for _ in 0..periods {
            {
                let (qpos, qvel) = (self.view(&self.qpos)?, self.view(&self.qvel)?);
                for (k, j) in self.joints.iter().enumerate() {
                    q[k] = qpos[j.qadr];
                    qd[k] = qvel[j.dadr];
                }
            }
            run.controller
                .update(self.sim_time(), &q, &qd, &mut targets);
            let joints = &self.joints;
            self.write(&self.ctrl, |ctrl| {
                for (t, j) in targets.iter().zip(joints) {
                    if let (Some(a), true) = (j.pos_act, t.is_finite()) {
                        ctrl[a] = *t;
                    }
                }
            })?;
            if base_moving {
                self.apply_base_velocity()?;
            }
            self.step_fn
                .call1((&self.m, &self.d, steps_per_period))
                .py_err(self.py)?;
            since_check += steps_per_period;
            if since_check >= CHECK_EVERY_STEPS {
                since_check = 0;
                self.check_divergence()?;
            }
        }
        self.check_divergence()?;
        Ok(ControllerReport {
            periods,
            steps_per_period,
            state: self.state()?,
        })
    }

    fn check_divergence(&mut self) -> Result<(), BackendError> {
        let finite = |a: &Bound<'py, PyArrayDyn<f64>>| {
            self.view(a)
                .map(|s| s.iter().all(|v| v.is_finite()))
                .unwrap_or(false)
        };
        let detail = if !finite(&self.qpos) {
            Some("joint positions are not finite".to_string())
        } else if !finite(&self.qvel) {
            Some("joint velocities are not finite".to_string())
        } else {
            // MuJoCo flags numerically bad states even before NaN reaches qpos.
            self.bad_warnings.iter().find_map(|(name, w)| {
                let n: i64 = w.getattr("number").and_then(|n| n.extract()).unwrap_or(0);
                (n > 0).then(|| format!("MuJoCo reported an unstable simulation ({name})"))
            })
        };
        if let Some(mut detail) = detail {
            if let Some(w) = crate::python::take_warnings(self.py).first() {
                detail = format!("{detail} (MuJoCo: {w})");
            }
            let e = BackendError::Diverged {
                sim_time_s: self.sim_time(),
                detail,
            };
            self.diverged = Some(e.clone());
            return Err(e);
        }
        Ok(())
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

    fn set_joint_targets(&mut self, targets: &[(String, f64)]) -> Result<(), BackendError> {
        let mut acts = Vec::with_capacity(targets.len());
        for (name, v) in targets {
            let slot = self.joint_slot(name)?;
            let Some(a) = self.joints[slot].pos_act else {
                return Err(BackendError::UnknownJoint {
                    name: name.clone(),
                    valid: self
                        .joints
                        .iter()
                        .filter(|j| j.pos_act.is_some())
                        .map(|j| j.name.clone())
                        .collect(),
                });
            };
            if !v.is_finite() {
                return Err(BackendError::invalid(
                    format!("target of {name}"),
                    format!("{v} is not finite"),
                ));
            }
            acts.push((a, *v));
        }
        self.write(&self.ctrl, |ctrl| {
            for (a, v) in acts {
                ctrl[a] = v;
            }
        })
    }

    fn set_joint_positions(&mut self, q: &[(String, f64)]) -> Result<(), BackendError> {
        let mut slots = Vec::with_capacity(q.len());
        for (name, v) in q {
            let slot = self.joint_slot(name)?;
            if !v.is_finite() {
                return Err(BackendError::invalid(
                    format!("position of {name}"),
                    format!("{v} is not finite"),
                ));
            }
            slots.push((slot, *v));
        }
        self.write(&self.qpos, |qpos| {
            for &(s, v) in &slots {
                qpos[self.joints[s].qadr] = v;
            }
        })?;
        self.write(&self.qvel, |qvel| {
            for &(s, _) in &slots {
                qvel[self.joints[s].dadr] = 0.0;
            }
        })?;
        self.write(&self.ctrl, |ctrl| {
            for &(s, v) in &slots {
                if let Some(a) = self.joints[s].pos_act {
                    ctrl[a] = v;
                }
            }
        })?;
        self.forward()
    }

    fn set_object_positions(&mut self, q: &[(String, f64)]) -> Result<(), BackendError> {
        let mut moves = Vec::with_capacity(q.len());
        for (name, v) in q {
            let Some(o) = self.objects.iter().position(|o| o.name == *name) else {
                return Err(BackendError::UnknownObject {
                    name: name.clone(),
                    valid: self.objects.iter().map(|o| o.name.clone()).collect(),
                });
            };
            if !v.is_finite() {
                return Err(BackendError::invalid(
                    format!("position of {name}"),
                    format!("{v} is not finite"),
                ));
            }
            moves.push((o, *v));
        }
        let dofs: Vec<usize> = moves.iter().map(|(o, _)| self.objects[*o].dadr).collect();
        self.write(&self.qpos, |qpos| {
            for &(o, v) in &moves {
                let obj = &self.objects[o];
                qpos[obj.qadr] = obj.q_closed + v;
            }
        })?;
        self.write(&self.qvel, |qvel| {
            for d in dofs {
                qvel[d] = 0.0;
            }
        })?;
        self.forward()
    }

    fn set_base_velocity(&mut self, v: [f64; 3]) -> Result<(), BackendError> {
        if v.iter().any(|x| !x.is_finite()) {
            return Err(BackendError::invalid(
                "base velocity",
                format!("{v:?} is not finite"),
            ));
        }
        self.base_cmd = v;
        if self.desc.base == BaseKind::DifferentialDrive {
            // A differential drive cannot move sideways.
            self.base_cmd[1] = 0.0;
        }
        self.apply_base_velocity()
    }

    /// Base-frame command → world-frame velocity servos (the base joints slide along world x/y).
    fn apply_base_velocity(&self) -> Result<(), BackendError> {
        let Some([_, _, yaw_adr]) = self.base_q else {
            return Ok(());
        };
        let yaw = self.view(&self.qpos)?[yaw_adr];
        let [vx, vy, wz] = self.base_cmd;
        let (s, c) = yaw.sin_cos();
        let world = [c * vx - s * vy, s * vx + c * vy, wz];
        self.write(&self.ctrl, |ctrl| {
            for (act, v) in self.base_acts.iter().zip(world) {
                if let Some(a) = act {
                    ctrl[*a] = v;
                }
            }
        })
    }

    fn set_base_pose(&mut self, p: BasePose) -> Result<(), BackendError> {
        let Some(adrs) = self.base_q else {
            return Err(BackendError::invalid(
                "base pose",
                "this robot has no mobile base joints",
            ));
        };
        if ![p.x_m, p.y_m, p.yaw_rad].iter().all(|v| v.is_finite()) {
            return Err(BackendError::invalid(
                "base pose",
                format!("{p:?} is not finite"),
            ));
        }
        let names: Vec<(String, f64)> = adrs
            .iter()
            .zip([p.x_m, p.y_m, p.yaw_rad])
            .map(|(adr, v)| {
                let j = self
                    .joints
                    .iter()
                    .find(|j| j.qadr == *adr)
                    .expect("base joints are robot joints");
                (j.name.clone(), v)
            })
            .collect();
        self.set_joint_positions(&names)
    }

    fn reset(&mut self, seed: u64) -> Result<RobotState, BackendError> {
        self.clear_faults()?;
        self.mj
            .call_method1("mj_resetData", (&self.m, &self.d))
            .py_err(self.py)?;
        let (q0, c0) = (self.initial_qpos.clone(), self.initial_ctrl.clone());
        self.write(&self.qpos, |q| q.copy_from_slice(&q0))?;
        self.write(&self.ctrl, |c| c.copy_from_slice(&c0))?;
        self.base_cmd = [0.0; 3];
        self.rng = StdRng::seed_from_u64(seed);
        self.diverged = None;
        self.time_carry_s = 0.0;
        crate::python::take_warnings(self.py);
        self.forward()?;
        self.state()
    }

    fn exec_python(&mut self, code: &str) -> Result<String, BackendError> {
        let py = self.py;
        let globals = PyDict::new(py);
        let run = || -> PyResult<String> {
            globals.set_item("mujoco", &self.mj)?;
            globals.set_item("np", py.import("numpy")?)?;
            globals.set_item("m", &self.m)?;
            globals.set_item("d", &self.d)?;
            let code = std::ffi::CString::new(code)
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
            py.run(&code, Some(&globals), None)?;
            match globals.get_item("result")? {
                Some(r) => Ok(r.repr()?.to_string()),
                None => Ok(String::new()),
            }
        };
        run().map_err(|e| py_error(py, e))
    }

    /// Steps/s of a plain Python loop of `mujoco.mj_step(m, d2)` on a copy of the data.
    fn python_step_rate(&mut self, steps: usize) -> Result<f64, BackendError> {
        let code = format!(
            "import time, copy\n\
             d2 = copy.copy(d)\n\
             step = mujoco.mj_step\n\
             t0 = time.perf_counter()\n\
             for _ in range({steps}):\n    step(m, d2)\n\
             result = {steps} / (time.perf_counter() - t0)\n"
        );
        let r = self.exec_python(&code)?;
        r.parse::<f64>()
            .map_err(|e| BackendError::invalid("benchmark result", format!("{r}: {e}")))
    }
}

fn names(
    mj: &Bound<'_, PyModule>,
    m: &Bound<'_, PyAny>,
    obj: i32,
    count: &str,
) -> PyResult<Vec<String>> {
    let n: usize = m.getattr(count)?.extract()?;
    let f = mj.getattr("mj_id2name")?;
    (0..n)
        .map(|i| {
            Ok(f.call1((m, obj, i))?
                .extract::<Option<String>>()?
                .unwrap_or_default())
        })
        .collect()
}

fn read_meta(
    _py: Python<'_>,
    mj: &Bound<'_, PyModule>,
    np: &Bound<'_, PyModule>,
    m: &Bound<'_, PyAny>,
) -> PyResult<Meta> {
    Ok(Meta {
        body_names: names(mj, m, OBJ_BODY, "nbody")?,
        body_parent: vec_usize(np, m, "body_parentid")?,
        jnt_names: names(mj, m, OBJ_JOINT, "njnt")?,
        jnt_type: vec_usize(np, m, "jnt_type")?,
        jnt_qposadr: vec_usize(np, m, "jnt_qposadr")?,
        jnt_dofadr: vec_usize(np, m, "jnt_dofadr")?,
        jnt_bodyid: vec_usize(np, m, "jnt_bodyid")?,
        jnt_range: chunks::<2>(&vec_f64(np, m, "jnt_range")?),
        jnt_limited: vec_f64(np, m, "jnt_limited")?
            .into_iter()
            .map(|v| v != 0.0)
            .collect(),
        jnt_axis: chunks::<3>(&vec_f64(np, m, "jnt_axis")?),
        act_names: names(mj, m, OBJ_ACTUATOR, "nu")?,
        site_names: names(mj, m, OBJ_SITE, "nsite")?,
        site_bodyid: vec_usize(np, m, "site_bodyid")?,
        cam_names: names(mj, m, OBJ_CAMERA, "ncam")?,
        cam_bodyid: vec_usize(np, m, "cam_bodyid")?,
        cam_fovy_deg: vec_f64(np, m, "cam_fovy")?,
        sensor_names: names(mj, m, OBJ_SENSOR, "nsensor")?,
        sensor_adr: vec_usize(np, m, "sensor_adr")?,
        geom_bodyid: vec_usize(np, m, "geom_bodyid")?,
    })
}

/// Used by `describe` to fill the slots it discovers.
impl<'py> Sim<'py> {
    pub(crate) fn set_layout(
        &mut self,
        joints: Vec<JointSlot>,
        base_body: usize,
        base_q: Option<[usize; 3]>,
        base_acts: [Option<usize>; 3],
        link_bodies: Vec<usize>,
        named_bodies: Vec<usize>,
    ) {
        self.joints = joints;
        self.base_body = base_body;
        self.base_q = base_q;
        self.base_acts = base_acts;
        self.link_bodies = link_bodies;
        self.named_bodies = named_bodies;
    }

    pub(crate) fn base_iso(&self) -> Isometry3<f64> {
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
