//! What the handle sends the simulation thread: one message per command, each with the
//! [`Reply`] its answer goes back through. Shared by both sides, below both.

use mantis_robot::Reply;

use crate::api::{
    BasePose, ControllerReport, Fault, GripperState, IkReport, Image, ImageKind, JointController,
    MarkerNoise, MarkerObservation, Pose, RobotState, TactileArray, Wrench,
};

/// A controller to run on the simulation thread (see `SimHandle::run_controller`).
pub(crate) struct ControllerRun {
    pub duration_s: f64,
    pub period_s: f64,
    pub controller: Box<dyn JointController>,
}

/// One message to the simulation thread; answers come back through the `Reply`.
pub(crate) enum Command {
    State(Reply<RobotState>),
    Step(f64, Reply<RobotState>),
    RunController(ControllerRun, Reply<ControllerReport>),
    SetJointTargets(Vec<(String, f64)>, Reply<()>),
    HoldPosition(Reply<()>),
    SetStiffness(String, f64, Reply<()>),
    SetJointPositions(Vec<(String, f64)>, Reply<()>),
    SetObjectPositions(Vec<(String, f64)>, Reply<()>),
    SetBodyPose(String, Pose, Reply<()>),
    SetBaseVelocity([f64; 3], Reply<()>),
    SetBasePose(BasePose, Reply<()>),
    SetGripper(String, f64, Reply<()>),
    SetEeTarget(String, Pose, Reply<IkReport>),
    Render(String, ImageKind, Reply<Image>),
    Markers(String, MarkerNoise, Reply<Vec<MarkerObservation>>),
    Wrench(String, Reply<Wrench>),
    Tactile(Reply<Vec<TactileArray>>),
    GripperState(String, Reply<GripperState>),
    Accelerometer(String, Reply<[f64; 3]>),
    InjectFault(Fault, Reply<()>),
    ClearFaults(Reply<()>),
    Reset(u64, Reply<RobotState>),
    ExecPython(String, Reply<String>),
    PythonStepRate(usize, Reply<f64>),
    Shutdown,
}
