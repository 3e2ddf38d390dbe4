//! The simulation thread: loads the model, then executes commands in the order they
//! arrive until the handle shuts it down. The top layer of the simulation.

use std::sync::mpsc;

use pyo3::prelude::*;

use super::model::Sim;
use crate::api::{Fault, RobotDescription, SimFailure};
use crate::command::Command;
use crate::models::ComposedModel;
use crate::{BackendError, SimConfig};

/// Yields before the idle simulation thread parks.
const YIELDS: usize = 20;

/// The thread's body: loads robot and scene, answers `ready` with the description (or why
/// it could not load), then serves `rx` until it closes or a command ends the thread.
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

impl Sim<'_> {
    /// Executes one command; false when the thread should stop.
    fn execute(&mut self, cmd: Command) -> bool {
        match cmd {
            Command::State(r) => drop(r.send(self.state())),
            Command::Step(dt, r) => drop(r.send(self.step(dt))),
            Command::RunController(run, r) => drop(r.send(self.run_controller(run))),
            Command::SetJointTargets(t, r) => drop(r.send(self.set_joint_targets(&t))),
            Command::HoldPosition(r) => drop(r.send(self.hold_position())),
            Command::SetStiffness(arm, k, r) => drop(r.send(self.set_stiffness(&arm, k))),
            Command::SetJointPositions(q, r) => drop(r.send(self.set_joint_positions(&q))),
            Command::SetObjectPositions(q, r) => drop(r.send(self.set_object_positions(&q))),
            Command::SetBodyPose(b, p, r) => drop(r.send(self.set_body_pose(&b, &p))),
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
}
