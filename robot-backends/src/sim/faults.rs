//! Faults (thesis sec. 3.3: the robot must notice that its body changed): model parameters
//! patched, remembered, and restored.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;

use super::model::{Saved, Sim};
use crate::BackendError;
use crate::api::{Fault, SimFailure};
use crate::python::PyResultExt;

/// Damping and friction loss that pin a blocked joint (N m s/rad, N m): far beyond what any
/// servo of these robots can produce.
const BLOCK_DAMPING: f64 = 1e4;
const BLOCK_FRICTIONLOSS: f64 = 1e4;
/// The site of a marker that sits on the tool and moves with it when the tool changes.
const TOOL_MARKER: &str = "marker_tool";

impl<'py> Sim<'py> {
    pub(super) fn model_array(
        &self,
        name: &str,
    ) -> Result<Bound<'py, PyArrayDyn<f64>>, BackendError> {
        self.m
            .getattr(name)
            .py_err(self.py)?
            .cast_into::<PyArrayDyn<f64>>()
            .map_err(|e| BackendError::invalid(format!("model array {name}"), e.to_string()))
    }

    /// Remembers `array[index..index+len]` (once per fault) and overwrites it with `values`.
    fn patch(
        &mut self,
        array: &'static str,
        index: usize,
        values: &[f64],
    ) -> Result<(), BackendError> {
        let a = self.model_array(array)?;
        let mut rw = a.readwrite();
        let s = rw
            .as_slice_mut()
            .map_err(|e| BackendError::invalid(array, e.to_string()))?;
        self.saved.push(Saved {
            array,
            index,
            values: s[index..index + values.len()].to_vec(),
        });
        s[index..index + values.len()].copy_from_slice(values);
        Ok(())
    }

    fn model_values(
        &self,
        array: &str,
        index: usize,
        len: usize,
    ) -> Result<Vec<f64>, BackendError> {
        let a = self.model_array(array)?;
        let ro = a.readonly();
        let s = ro
            .as_slice()
            .map_err(|e| BackendError::invalid(array.to_string(), e.to_string()))?;
        Ok(s[index..index + len].to_vec())
    }

    pub(super) fn inject_fault(&mut self, fault: &Fault) -> Result<(), BackendError> {
        match fault {
            Fault::BlockJoint { joint } => {
                let slot = self.joint_slot(joint)?;
                let (dof, act) = (self.joints[slot].dadr, self.joints[slot].pos_act);
                self.patch("dof_damping", dof, &[BLOCK_DAMPING])?;
                self.patch("dof_frictionloss", dof, &[BLOCK_FRICTIONLOSS])?;
                if let Some(a) = act {
                    // The motor is jammed: it no longer pushes at all.
                    self.patch("actuator_gainprm", 10 * a, &[0.0])?;
                    self.patch("actuator_biasprm", 10 * a, &[0.0, 0.0, 0.0])?;
                }
                self.write(&self.qvel, |v| v[dof] = 0.0)?;
                self.blocked.push(slot);
            }
            Fault::BendLink { joint, angle_rad } => {
                let slot = self.joint_slot(joint)?;
                if !angle_rad.is_finite() {
                    return Err(BackendError::invalid(
                        "bend angle",
                        format!("{angle_rad} is not finite"),
                    ));
                }
                self.bend(slot, *angle_rad)?;
            }
            Fault::SwapTool { arm, length_m } => {
                let a = self.arm_index(arm)?;
                if !length_m.is_finite() {
                    return Err(BackendError::invalid(
                        "tool length",
                        format!("{length_m} is not finite"),
                    ));
                }
                let site = self.arms[a].tool_site;
                let pos = self.model_values("site_pos", 3 * site, 3)?;
                let q = self.model_values("site_quat", 4 * site, 4)?;
                // The tool frame's x axis is the approach direction for every robot.
                let rot = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
                let x = rot * Vector3::x();
                let shift = *length_m * x;
                let new: Vec<f64> = (0..3).map(|i| pos[i] + shift[i]).collect();
                self.patch("site_pos", 3 * site, &new)?;
                // A marker on the tool (`marker_tool` on the tool frame's body) is carried
                // with it, so a camera sees the change as a self-calibrating robot would.
                let body = self.meta.site_bodyid[site];
                if let Some(m) = self
                    .meta
                    .site(TOOL_MARKER)
                    .filter(|&m| self.meta.site_bodyid[m] == body)
                {
                    let mp = self.model_values("site_pos", 3 * m, 3)?;
                    let moved: Vec<f64> = (0..3).map(|i| mp[i] + shift[i]).collect();
                    self.patch("site_pos", 3 * m, &moved)?;
                }
            }
            Fault::SimulationFailure { failure } => match failure {
                SimFailure::PythonException => self.raise_on_step = true,
                SimFailure::NanState => self.write(&self.qpos, |q| q.fill(f64::NAN))?,
                // The command loop ends the thread before it gets here.
                SimFailure::ThreadDeath => {}
            },
        }
        self.forward()
    }

    /// Rotates everything after joint `slot`'s link by `angle` about an axis perpendicular
    /// to that link, pivoting at the joint.
    fn bend(&mut self, slot: usize, angle: f64) -> Result<(), BackendError> {
        let jnt = self.joints[slot].jnt;
        let body = self.meta.jnt_bodyid[jnt];
        let axis_j = {
            let a = self.meta.jnt_axis[jnt];
            Vector3::new(a[0], a[1], a[2])
        };
        // The next element along the arm: the child body on the way to a tool frame, or the
        // tool site itself when it sits on this very body.
        let mut target: Option<(&'static str, &'static str, usize)> = None;
        for arm in &self.arms {
            let site_body = self.meta.site_bodyid[arm.tool_site];
            if site_body == body {
                target = Some(("site_pos", "site_quat", arm.tool_site));
                break;
            }
            if self.meta.is_below(site_body, body) {
                let mut b = site_body;
                while self.meta.body_parent[b] != body {
                    b = self.meta.body_parent[b];
                }
                target = Some(("body_pos", "body_quat", b));
                break;
            }
        }
        if target.is_none() {
            target = (0..self.meta.body_names.len())
                .find(|&b| b != 0 && self.meta.body_parent[b] == body)
                .map(|b| ("body_pos", "body_quat", b));
        }
        let Some((pos_name, quat_name, idx)) = target else {
            return Err(BackendError::invalid(
                "bend fault",
                format!("nothing follows joint `{}`", self.joints[slot].name),
            ));
        };
        let p = self.model_values(pos_name, 3 * idx, 3)?;
        let q = self.model_values(quat_name, 4 * idx, 4)?;
        let link = Vector3::new(p[0], p[1], p[2]);
        let mut axis = link.cross(&axis_j);
        if link.norm() < 1e-6 || axis.norm() < 1e-6 * link.norm().max(1.0) {
            // Coincident joints: bend about an axis perpendicular to the joint axis.
            let e = if axis_j.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            axis = axis_j.cross(&e);
        }
        let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
        let new_p = r * link;
        let new_q = r * UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
        let c = new_q.quaternion().coords; // [i, j, k, w]
        self.patch(pos_name, 3 * idx, &[new_p.x, new_p.y, new_p.z])?;
        self.patch(quat_name, 4 * idx, &[c[3], c[0], c[1], c[2]])?;
        Ok(())
    }

    pub(super) fn clear_faults(&mut self) -> Result<(), BackendError> {
        while let Some(s) = self.saved.pop() {
            let a = self.model_array(s.array)?;
            let mut rw = a.readwrite();
            let v = rw
                .as_slice_mut()
                .map_err(|e| BackendError::invalid(s.array, e.to_string()))?;
            v[s.index..s.index + s.values.len()].copy_from_slice(&s.values);
        }
        self.blocked.clear();
        self.raise_on_step = false;
        self.forward()
    }
}
