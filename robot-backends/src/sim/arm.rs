//! The arms' tools: Cartesian targets through the robot's own chain, and the grippers.

use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;

use super::model::Sim;
use crate::BackendError;
use crate::api::{GripperState, IkReport, Pose};
use crate::python::PyResultExt;

impl Sim<'_> {
    /// IK on the arm's own chain (mantis-math) from the current configuration; the answer
    /// becomes the arm's servo targets, also when it did not converge.
    pub(super) fn set_ee_target(
        &mut self,
        arm: &str,
        world_from_ee: &Pose,
    ) -> Result<IkReport, BackendError> {
        let a = self.arm_index(arm)?;
        let Some(chain) = &self.arms[a].chain else {
            return Err(BackendError::invalid(
                format!("end-effector target for `{arm}`"),
                "this arm has no kinematic model",
            ));
        };
        let qpos = self.read(&self.qpos)?;
        let q_now: Vec<f64> = self.arms[a]
            .chain_slots
            .iter()
            .map(|&s| qpos[self.joints[s].qadr])
            .collect();
        let report = mantis_robot::solve_ee_target(chain, &self.base_iso(), world_from_ee, &q_now)?;
        let acts: Vec<(usize, f64)> = self.arms[a]
            .chain_slots
            .iter()
            .zip(&report.q_target)
            .filter_map(|(&s, (_, q))| self.joints[s].pos_act.map(|act| (act, *q)))
            .collect();
        self.write(&self.ctrl, |ctrl| {
            for (act, q) in acts {
                ctrl[act] = q;
            }
        })?;
        Ok(report)
    }

    /// Scales the arm's joint servos: `kp · scale`, `kv · √scale` (MuJoCo's position
    /// actuator: gain `kp`, bias `-kp·q - kv·q̇`). Jammed joints keep their zero gains.
    pub(super) fn set_stiffness(&mut self, arm: &str, scale: f64) -> Result<(), BackendError> {
        let a = self.arm_index(arm)?;
        if !(scale.is_finite() && scale > 0.0 && scale <= 1.0) {
            return Err(BackendError::invalid(
                "stiffness scale",
                format!("{scale} (must be in (0, 1]: 1 is the arm as built)"),
            ));
        }
        let acts: Vec<usize> = self.arms[a]
            .chain_slots
            .iter()
            .filter(|s| !self.blocked.contains(s))
            .filter_map(|&s| self.joints[s].pos_act)
            .collect();
        let gain = self.model_array("actuator_gainprm")?;
        let bias = self.model_array("actuator_biasprm")?;
        let mut gain = gain.readwrite();
        let mut bias = bias.readwrite();
        let g = gain
            .as_slice_mut()
            .map_err(|e| BackendError::invalid("actuator_gainprm", e.to_string()))?;
        let b = bias
            .as_slice_mut()
            .map_err(|e| BackendError::invalid("actuator_biasprm", e.to_string()))?;
        for act in acts {
            let [kp, kv] = *self
                .servo_nominal
                .entry(act)
                .or_insert([g[10 * act], -b[10 * act + 2]]);
            g[10 * act] = kp * scale;
            b[10 * act + 1] = -kp * scale;
            b[10 * act + 2] = -kv * scale.sqrt();
        }
        Ok(())
    }

    fn gripper_arm(&self, arm: &str) -> Result<usize, BackendError> {
        let i = self.arm_index(arm)?;
        if self.arms[i].fingers.is_empty() {
            return Err(BackendError::UnknownSensor {
                name: arm.to_string(),
                valid: self
                    .arms
                    .iter()
                    .filter(|a| !a.fingers.is_empty())
                    .map(|a| a.arm.clone())
                    .collect(),
            });
        }
        Ok(i)
    }

    /// Finger opening range: the sum of the finger joints' ranges.
    fn opening_range(&self, arm: usize) -> [f64; 2] {
        let mut lo = 0.0;
        let mut hi = 0.0;
        for &f in &self.arms[arm].fingers {
            let r = self.meta.jnt_range[self.joints[f].jnt];
            lo += r[0];
            hi += r[1];
        }
        [lo, hi]
    }

    pub(super) fn set_gripper(&mut self, arm: &str, opening_m: f64) -> Result<(), BackendError> {
        let i = self.gripper_arm(arm)?;
        if !opening_m.is_finite() {
            return Err(BackendError::invalid(
                "gripper opening",
                format!("{opening_m} is not finite"),
            ));
        }
        let [lo, hi] = self.opening_range(i);
        let opening = opening_m.clamp(lo, hi);
        // Every finger joint moves outward by its share of the opening.
        let arm = &self.arms[i];
        if let Some(a) = arm.gripper_act {
            return self.write(&self.ctrl, |ctrl| ctrl[a] = opening);
        }
        let share = opening / arm.fingers.len() as f64;
        self.write(&self.ctrl, |ctrl| {
            for &a in &arm.finger_acts {
                ctrl[a] = share;
            }
        })
    }

    pub(super) fn gripper_state(&self, arm: &str) -> Result<GripperState, BackendError> {
        let i = self.gripper_arm(arm)?;
        let qpos = self.read(&self.qpos)?;
        let qvel = self.read(&self.qvel)?;
        let a = &self.arms[i];
        let opening_m = a.fingers.iter().map(|&f| qpos[self.joints[f].qadr]).sum();
        let velocity_m_s = a.fingers.iter().map(|&f| qvel[self.joints[f].dadr]).sum();
        let force = self.d.getattr("actuator_force").py_err(self.py)?;
        let force = force
            .cast_into::<PyArrayDyn<f64>>()
            .map_err(|e| BackendError::invalid("actuator_force", e.to_string()))?;
        let ro = force.readonly();
        let f = ro
            .as_slice()
            .map_err(|e| BackendError::invalid("actuator_force", e.to_string()))?;
        // Squeezing drives the fingers inward: the grip force is the servo force toward closing.
        let force_n = a
            .gripper_act
            .into_iter()
            .chain(a.finger_acts.iter().copied())
            .map(|act| (-f[act]).max(0.0))
            .fold(0.0, f64::max);
        Ok(GripperState {
            opening_m,
            velocity_m_s,
            force_n,
        })
    }
}
