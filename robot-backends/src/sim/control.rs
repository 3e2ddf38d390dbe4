//! Stepping and the servos: advancing time (in chunks, with divergence checks), controllers
//! on the simulation thread, joint targets and holds, the base's velocity, teleports of
//! joints, base and objects, and the reset.

use numpy::PyArrayDyn;
use pyo3::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;

use super::model::Sim;
use crate::BackendError;
use crate::api::{BaseKind, BasePose, ControllerReport, Pose, RobotState};
use crate::command::ControllerRun;
use crate::mujoco::array;
use crate::python::PyResultExt;

/// Physics steps between two divergence checks (a check costs a few µs).
const CHECK_EVERY_STEPS: usize = 100;
/// While the base moves, its base-frame velocity command is re-rotated into the world
/// frame this often.
const BASE_UPDATE_STEPS: usize = 5;

impl<'py> Sim<'py> {
    /// Servo targets = the current joint positions (and gripper openings): a freshly loaded
    /// robot stays where the model put it instead of flopping to zero, and a stopped one
    /// stays where it stopped.
    pub(super) fn hold_position(&mut self) -> Result<(), BackendError> {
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

    pub(super) fn step(&mut self, duration_s: f64) -> Result<RobotState, BackendError> {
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

    pub(super) fn run_controller(
        &mut self,
        mut run: ControllerRun,
    ) -> Result<ControllerReport, BackendError> {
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
            self.view(a).is_ok_and(|s| s.iter().all(|v| v.is_finite()))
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

    pub(super) fn set_joint_targets(
        &mut self,
        targets: &[(String, f64)],
    ) -> Result<(), BackendError> {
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

    pub(super) fn set_joint_positions(&mut self, q: &[(String, f64)]) -> Result<(), BackendError> {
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

    pub(super) fn set_object_positions(&mut self, q: &[(String, f64)]) -> Result<(), BackendError> {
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

    /// A free joint's qpos is position then quaternion (w, x, y, z); a mocap body's pose
    /// lives in `mocap_pos` / `mocap_quat` rows of its own.
    pub(super) fn set_body_pose(&mut self, body: &str, pose: &Pose) -> Result<(), BackendError> {
        let placeable =
            |b: usize| self.meta.body_mocapid[b].is_some() || self.free_joint_of(b).is_some();
        let Some(b) = self
            .meta
            .body_names
            .iter()
            .position(|n| n == body)
            .filter(|&b| placeable(b))
        else {
            return Err(BackendError::UnknownObject {
                name: body.to_owned(),
                valid: (0..self.meta.body_names.len())
                    .filter(|&b| placeable(b))
                    .map(|b| self.meta.body_names[b].clone())
                    .collect(),
            });
        };
        let [x, y, z] = pose.position_m;
        let [qx, qy, qz, qw] = pose.orientation_xyzw;
        let norm = (qx * qx + qy * qy + qz * qz + qw * qw).sqrt();
        if ![x, y, z, norm].iter().all(|v| v.is_finite()) || norm < 1e-9 {
            return Err(BackendError::invalid(
                format!("pose of {body}"),
                format!("{pose:?} is not a finite position and non-zero quaternion"),
            ));
        }
        let quat = [qw / norm, qx / norm, qy / norm, qz / norm];
        if let Some(row) = self.meta.body_mocapid[b] {
            let mocap_pos = array(&self.d, "mocap_pos").py_err(self.py)?;
            let mocap_quat = array(&self.d, "mocap_quat").py_err(self.py)?;
            self.write(&mocap_pos, |p| {
                p[3 * row..3 * row + 3].copy_from_slice(&[x, y, z]);
            })?;
            self.write(&mocap_quat, |q| {
                q[4 * row..4 * row + 4].copy_from_slice(&quat);
            })?;
        } else if let Some(j) = self.free_joint_of(b) {
            let (qadr, dadr) = (self.meta.jnt_qposadr[j], self.meta.jnt_dofadr[j]);
            self.write(&self.qpos, |q| {
                q[qadr..qadr + 3].copy_from_slice(&[x, y, z]);
                q[qadr + 3..qadr + 7].copy_from_slice(&quat);
            })?;
            self.write(&self.qvel, |v| v[dadr..dadr + 6].fill(0.0))?;
        }
        self.forward()
    }

    /// The free joint (MuJoCo type 0) that moves body `b`, if any.
    fn free_joint_of(&self, b: usize) -> Option<usize> {
        (0..self.meta.jnt_bodyid.len())
            .find(|&j| self.meta.jnt_bodyid[j] == b && self.meta.jnt_type[j] == 0)
    }

    pub(super) fn set_base_velocity(&mut self, v: [f64; 3]) -> Result<(), BackendError> {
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

    pub(super) fn set_base_pose(&mut self, p: BasePose) -> Result<(), BackendError> {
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

    pub(super) fn reset(&mut self, seed: u64) -> Result<RobotState, BackendError> {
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
}
