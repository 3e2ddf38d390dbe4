//! The emergency stop: once engaged, the robot holds where it is and refuses to move until
//! it is released.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::capabilities::{CartesianArm, Gripper, JointArm, MobileBase, Simulation};
use crate::vocabulary::{
    BasePose, ControllerReport, GripperState, IkReport, JointController, Pose, RobotState,
};
use crate::{Pending, RobotError};

/// Wraps a robot with an emergency stop. [`EmergencyStop::engage`] stops the base and makes
/// every servo hold its joint's current position at once (commands run in order, so the
/// hold follows whatever was sent before); from then on every motion command (joint,
/// Cartesian, gripper, base, controller, robot teleports) is refused with
/// [`RobotError::EmergencyStopped`] until [`EmergencyStop::release`]. A controller already
/// running holds the pose it had when the stop was engaged for the rest of its run. Time
/// still passes (`step`), the state and the sensors still answer, a zero base velocity is
/// accepted, and scene objects may still be moved between trials.
pub struct EmergencyStop<R> {
    inner: R,
    engaged: Arc<AtomicBool>,
    /// Checking the flag and sending a command happen under this lock, and so does sending
    /// the stop's hold, so no motion command checked before the stop reaches the robot after
    /// its hold.
    gate: Mutex<()>,
}

impl<R> EmergencyStop<R> {
    /// Released to begin with.
    pub fn new(inner: R) -> Self {
        EmergencyStop {
            inner,
            engaged: Arc::new(AtomicBool::new(false)),
            gate: Mutex::new(()),
        }
    }

    pub fn is_engaged(&self) -> bool {
        self.engaged.load(Ordering::SeqCst)
    }

    /// Motion commands are accepted again; the robot keeps holding until told otherwise.
    pub fn release(&self) {
        let _gate = self.gate();
        self.engaged.store(false, Ordering::SeqCst);
    }

    /// The wrapped robot.
    pub fn inner(&self) -> &R {
        &self.inner
    }

    pub fn into_inner(self) -> R {
        self.inner
    }

    fn gate(&self) -> MutexGuard<'_, ()> {
        // The guarded data is `()`: a panic elsewhere cannot have left it inconsistent.
        self.gate.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Sends a motion command unless the stop is engaged.
    fn motion<T>(&self, command: &'static str, send: impl FnOnce(&R) -> Pending<T>) -> Pending<T> {
        let _gate = self.gate();
        if self.is_engaged() {
            return Pending::ready(Err(RobotError::EmergencyStopped { command }));
        }
        send(&self.inner)
    }
}

impl<R: JointArm + MobileBase> EmergencyStop<R> {
    /// Engages the stop: the base velocity becomes zero and every servo holds its joint's
    /// current position. The reply is the hold's.
    pub fn engage(&self) -> Pending<()> {
        // The flag first, outside the gate: a backend that executes a command while it is
        // sent (a controller run on the kinematic robot) holds the gate for the whole run,
        // and must see the flag to stop. A motion command that checked the flag before it
        // was set still holds the gate, so the hold below follows it.
        self.engaged.store(true, Ordering::SeqCst);
        let _gate = self.gate();
        // Commands run in order, so once the hold has answered the base has stopped too (a
        // robot without a base accepts a zero velocity).
        drop(self.inner.set_base_velocity(0.0, 0.0, 0.0));
        self.inner.hold_position()
    }
}

/// A controller that holds the pose it saw when the stop was engaged, from then on.
struct StopAware {
    inner: Box<dyn JointController>,
    engaged: Arc<AtomicBool>,
    hold: Option<Vec<f64>>,
}

impl JointController for StopAware {
    fn update(&mut self, sim_time_s: f64, q: &[f64], qd: &[f64], targets: &mut [f64]) {
        if self.hold.is_none() && self.engaged.load(Ordering::SeqCst) {
            self.hold = Some(q.to_vec());
        }
        match &self.hold {
            Some(hold) => {
                for (target, q) in targets.iter_mut().zip(hold) {
                    // NaN marks a joint without a position servo: nothing to hold there.
                    if target.is_finite() {
                        *target = *q;
                    }
                }
            }
            None => self.inner.update(sim_time_s, q, qd, targets),
        }
    }
}

impl<R: JointArm> JointArm for EmergencyStop<R> {
    fn set_joint_targets(&self, targets: Vec<(String, f64)>) -> Pending<()> {
        self.motion("set_joint_targets", |r| r.set_joint_targets(targets))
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
        let engaged = self.engaged.clone();
        self.motion("run_controller", |r| {
            let aware = StopAware {
                inner: controller,
                engaged,
                hold: None,
            };
            r.run_controller(duration_s, period_s, Box::new(aware))
        })
    }
}

impl<R: CartesianArm> CartesianArm for EmergencyStop<R> {
    fn set_ee_target(&self, arm: &str, world_from_ee: Pose) -> Pending<IkReport> {
        self.motion("set_ee_target", |r| r.set_ee_target(arm, world_from_ee))
    }
}

impl<R: Gripper> Gripper for EmergencyStop<R> {
    fn set_gripper(&self, arm: &str, opening_m: f64) -> Pending<()> {
        self.motion("set_gripper", |r| r.set_gripper(arm, opening_m))
    }
    fn gripper_state(&self, arm: &str) -> Pending<GripperState> {
        self.inner.gripper_state(arm)
    }
}

impl<R: MobileBase> MobileBase for EmergencyStop<R> {
    fn set_base_velocity(&self, vx_m_s: f64, vy_m_s: f64, wz_rad_s: f64) -> Pending<()> {
        if vx_m_s == 0.0 && vy_m_s == 0.0 && wz_rad_s == 0.0 {
            return self.inner.set_base_velocity(0.0, 0.0, 0.0);
        }
        self.motion("set_base_velocity", |r| {
            r.set_base_velocity(vx_m_s, vy_m_s, wz_rad_s)
        })
    }
}

impl<R: Simulation> Simulation for EmergencyStop<R> {
    fn step(&self, duration_s: f64) -> Pending<RobotState> {
        self.inner.step(duration_s)
    }
    fn reset(&self, seed: u64) -> Pending<RobotState> {
        self.inner.reset(seed)
    }
    fn set_joint_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        self.motion("set_joint_positions", |r| r.set_joint_positions(q))
    }
    fn set_base_pose(&self, pose: BasePose) -> Pending<()> {
        self.motion("set_base_pose", |r| r.set_base_pose(pose))
    }
    fn set_object_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        self.inner.set_object_positions(q)
    }
    fn set_body_pose(&self, body: &str, world_from_body: Pose) -> Pending<()> {
        self.inner.set_body_pose(body, world_from_body)
    }
}

super::pass_through!(EmergencyStop);
