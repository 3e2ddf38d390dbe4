//! The MuJoCo simulation has every capability of `mantis-robot`: each trait method is the
//! [`SimHandle`] method of the same name, so code written against the traits (and the
//! safety wrappers around them) drives the simulator unchanged.

use mantis_robot::{
    CartesianArm, Faults, Gripper, JointArm, MobileBase, Pending, Sensors, Simulation, StateReader,
};

use crate::SimHandle;
use crate::api::{
    BasePose, ControllerReport, Fault, GripperState, IkReport, Image, ImageKind, JointController,
    MarkerNoise, MarkerObservation, Pose, RobotDescription, RobotState, TactileArray, Wrench,
};

impl StateReader for SimHandle {
    fn description(&self) -> &RobotDescription {
        SimHandle::description(self)
    }
    fn state(&self) -> Pending<RobotState> {
        SimHandle::state(self)
    }
}

impl JointArm for SimHandle {
    fn set_joint_targets(&self, targets: Vec<(String, f64)>) -> Pending<()> {
        SimHandle::set_joint_targets(self, targets)
    }
    fn hold_position(&self) -> Pending<()> {
        SimHandle::hold_position(self)
    }
    fn set_stiffness(&self, arm: &str, scale: f64) -> Pending<()> {
        SimHandle::set_stiffness(self, arm, scale)
    }
    fn run_controller(
        &self,
        duration_s: f64,
        period_s: f64,
        controller: Box<dyn JointController>,
    ) -> Pending<ControllerReport> {
        SimHandle::run_controller(self, duration_s, period_s, controller)
    }
}

impl CartesianArm for SimHandle {
    fn set_ee_target(&self, arm: &str, world_from_ee: Pose) -> Pending<IkReport> {
        SimHandle::set_ee_target(self, arm, world_from_ee)
    }
}

impl Gripper for SimHandle {
    fn set_gripper(&self, arm: &str, opening_m: f64) -> Pending<()> {
        SimHandle::set_gripper(self, arm, opening_m)
    }
    fn gripper_state(&self, arm: &str) -> Pending<GripperState> {
        SimHandle::gripper_state(self, arm)
    }
}

impl MobileBase for SimHandle {
    fn set_base_velocity(&self, vx_m_s: f64, vy_m_s: f64, wz_rad_s: f64) -> Pending<()> {
        SimHandle::set_base_velocity(self, vx_m_s, vy_m_s, wz_rad_s)
    }
}

impl Sensors for SimHandle {
    fn render(&self, camera: &str, kind: ImageKind) -> Pending<Image> {
        SimHandle::render(self, camera, kind)
    }
    fn markers(&self, camera: &str, noise: MarkerNoise) -> Pending<Vec<MarkerObservation>> {
        SimHandle::markers(self, camera, noise)
    }
    fn wrench(&self, sensor: &str) -> Pending<Wrench> {
        SimHandle::wrench(self, sensor)
    }
    fn tactile(&self) -> Pending<Vec<TactileArray>> {
        SimHandle::tactile(self)
    }
    fn accelerometer(&self, sensor: &str) -> Pending<[f64; 3]> {
        SimHandle::accelerometer(self, sensor)
    }
}

impl Faults for SimHandle {
    fn inject_fault(&self, fault: Fault) -> Pending<()> {
        SimHandle::inject_fault(self, fault)
    }
    fn clear_faults(&self) -> Pending<()> {
        SimHandle::clear_faults(self)
    }
}

impl Simulation for SimHandle {
    fn step(&self, duration_s: f64) -> Pending<RobotState> {
        SimHandle::step(self, duration_s)
    }
    fn reset(&self, seed: u64) -> Pending<RobotState> {
        SimHandle::reset(self, seed)
    }
    fn set_joint_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        SimHandle::set_joint_positions(self, q)
    }
    fn set_base_pose(&self, pose: BasePose) -> Pending<()> {
        SimHandle::set_base_pose(self, pose)
    }
    fn set_object_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        SimHandle::set_object_positions(self, q)
    }
    fn set_body_pose(&self, body: &str, world_from_body: Pose) -> Pending<()> {
        SimHandle::set_body_pose(self, body, world_from_body)
    }
}
