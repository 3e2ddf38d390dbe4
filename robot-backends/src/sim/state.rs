//! The state readout: one [`RobotState`] from MuJoCo's arrays, read between steps.

use super::model::Sim;
use crate::BackendError;
use crate::api::{BasePose, ObjectState, Pose, RobotState};
use crate::mujoco::{iso_from_xpos_xmat, pose_from_xpos_xquat};

impl Sim<'_> {
    pub(super) fn state(&self) -> Result<RobotState, BackendError> {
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
}
