//! The simulation thread's side of a [`crate::SimHandle`]: one `Sim` per thread owns the
//! MuJoCo model and data and executes commands in order.
//!
//! Layers, each module importing only those below it:
//!
//! ```text
//! thread        the command loop
//! load          MuJoCo model and data, the index tables, the start pose
//! describe      the RobotDescription and the slots, by the models' naming conventions
//! control       stepping, controllers, servos, base, teleports, reset   (uses state, faults)
//! state | faults | sensors | arm | diagnostics
//! model         Sim: MuJoCo's arrays and where each joint, arm, object, sensor lives
//! ```
//!
//! Below them all: `crate::mujoco` (helpers over the bindings), `crate::python`
//! (interpreter and errors), `crate::command` (the messages).

mod arm;
mod control;
mod describe;
mod diagnostics;
mod faults;
mod load;
mod model;
mod sensors;
mod state;
mod thread;

pub(crate) use thread::run_thread;
