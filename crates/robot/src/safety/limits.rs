//! Joint targets kept inside the joint ranges of the robot's description.

use crate::capabilities::{CartesianArm, Gripper, JointArm, MobileBase, Simulation, StateReader};
use crate::vocabulary::{
    BasePose, ControllerReport, GripperState, IkReport, JointController, Pose, RobotState,
};
use crate::{Pending, RobotError};

/// What [`JointLimits`] does with a target outside its joint's range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitPolicy {
    /// Moves it to the nearest limit and sends it.
    Clamp,
    /// Refuses the whole command with [`RobotError::OutOfLimit`]; nothing is sent.
    Refuse,
}

/// Wraps a robot so that joint targets and joint teleports stay inside the limits of its
/// description. Controllers' targets are always clamped (a control loop cannot be refused
/// period by period). Cartesian targets pass through: inverse kinematics already answers
/// within the chain's limits. Joints without limits (continuous joints, the base) and
/// names the description does not know pass through unchanged, for the robot to judge.
pub struct JointLimits<R> {
    inner: R,
    policy: LimitPolicy,
    /// Name and range of every joint of the description, in its order.
    limits: Vec<(String, Option<[f64; 2]>)>,
}

impl<R: StateReader> JointLimits<R> {
    pub fn new(inner: R, policy: LimitPolicy) -> Self {
        let limits = inner
            .description()
            .joints
            .iter()
            .map(|j| (j.name.clone(), j.limits))
            .collect();
        JointLimits {
            inner,
            policy,
            limits,
        }
    }
}

impl<R> JointLimits<R> {
    pub fn policy(&self) -> LimitPolicy {
        self.policy
    }

    /// The wrapped robot.
    pub fn inner(&self) -> &R {
        &self.inner
    }

    pub fn into_inner(self) -> R {
        self.inner
    }

    /// `targets` inside the limits (clamped), or the first one outside them (refused).
    fn limit(&self, mut targets: Vec<(String, f64)>) -> Result<Vec<(String, f64)>, RobotError> {
        for (name, value) in &mut targets {
            let Some([lo, hi]) = self
                .limits
                .iter()
                .find(|(n, _)| n == name)
                .and_then(|(_, l)| *l)
            else {
                continue;
            };
            // NaN compares false both ways and is left for the robot to reject.
            if *value < lo || *value > hi {
                match self.policy {
                    LimitPolicy::Clamp => *value = value.clamp(lo, hi),
                    LimitPolicy::Refuse => {
                        return Err(RobotError::OutOfLimit {
                            joint: name.clone(),
                            target: *value,
                            limits: [lo, hi],
                        });
                    }
                }
            }
        }
        Ok(targets)
    }

    fn send(
        &self,
        targets: Vec<(String, f64)>,
        send: impl FnOnce(&R, Vec<(String, f64)>) -> Pending<()>,
    ) -> Pending<()> {
        match self.limit(targets) {
            Ok(targets) => send(&self.inner, targets),
            Err(e) => Pending::ready(Err(e)),
        }
    }
}

/// A controller whose every target is clamped into its joint's range.
struct ClampedController {
    inner: Box<dyn JointController>,
    limits: Vec<Option<[f64; 2]>>,
}

impl JointController for ClampedController {
    fn update(&mut self, sim_time_s: f64, q: &[f64], qd: &[f64], targets: &mut [f64]) {
        self.inner.update(sim_time_s, q, qd, targets);
        for (target, limits) in targets.iter_mut().zip(&self.limits) {
            if let Some([lo, hi]) = limits
                && target.is_finite()
            {
                *target = target.clamp(*lo, *hi);
            }
        }
    }
}

impl<R: JointArm> JointArm for JointLimits<R> {
    fn set_joint_targets(&self, targets: Vec<(String, f64)>) -> Pending<()> {
        self.send(targets, JointArm::set_joint_targets)
    }
    fn hold_position(&self) -> Pending<()> {
        self.inner.hold_position()
    }
    fn set_stiffness(&self, arm: &str, scale: f64) -> Pending<()> {
        self.inner.set_stiffness(arm, scale)
    }
    fn run_controller(
        &self,
        duration_s: f64,
        period_s: f64,
        controller: Box<dyn JointController>,
    ) -> Pending<ControllerReport> {
        let clamped = ClampedController {
            inner: controller,
            limits: self.limits.iter().map(|(_, l)| *l).collect(),
        };
        self.inner
            .run_controller(duration_s, period_s, Box::new(clamped))
    }
}

impl<R: CartesianArm> CartesianArm for JointLimits<R> {
    fn set_ee_target(&self, arm: &str, world_from_ee: Pose) -> Pending<IkReport> {
        self.inner.set_ee_target(arm, world_from_ee)
    }
}

impl<R: Gripper> Gripper for JointLimits<R> {
    fn set_gripper(&self, arm: &str, opening_m: f64) -> Pending<()> {
        self.inner.set_gripper(arm, opening_m)
    }
    fn gripper_state(&self, arm: &str) -> Pending<GripperState> {
        self.inner.gripper_state(arm)
    }
}

impl<R: MobileBase> MobileBase for JointLimits<R> {
    fn set_base_velocity(&self, vx_m_s: f64, vy_m_s: f64, wz_rad_s: f64) -> Pending<()> {
        self.inner.set_base_velocity(vx_m_s, vy_m_s, wz_rad_s)
    }
}

impl<R: Simulation> Simulation for JointLimits<R> {
    fn step(&self, duration_s: f64) -> Pending<RobotState> {
        self.inner.step(duration_s)
    }
    fn reset(&self, seed: u64) -> Pending<RobotState> {
        self.inner.reset(seed)
    }
    fn set_joint_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        self.send(q, Simulation::set_joint_positions)
    }
    fn set_base_pose(&self, pose: BasePose) -> Pending<()> {
        self.inner.set_base_pose(pose)
    }
    fn set_object_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        self.inner.set_object_positions(q)
    }
    fn set_body_pose(&self, body: &str, world_from_body: Pose) -> Pending<()> {
        self.inner.set_body_pose(body, world_from_body)
    }
}

super::pass_through!(JointLimits);
