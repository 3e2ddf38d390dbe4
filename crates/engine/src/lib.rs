//! The actions engine of Mantis: one typed [`Action`] per operation and one [`Engine`] that
//! executes them, so the console and the HTTP server are thin front ends over the same
//! behaviour. The engine owns the sessions; each session owns its own simulation (an
//! isolated MuJoCo instance behind a [`mantis_backends::SimHandle`]) and runs on its own
//! tokio task, so no action ever blocks its caller on the physics. Session kinds: `teleop`
//! (the live robot: the simulation advances in real time while jog, gripper and base
//! commands act on it) and `reach` (the smoke session: the base is placed in front of each
//! handle and the robot's own arm model touches it). Emergency stop freezes motion at once;
//! telemetry (robot links, scene geometry, object joints) goes to a sink that can be
//! swapped at run time.

mod action;
mod engine;
mod error;
pub mod plan;
mod reach;
mod record;
mod sensors;
mod session;
mod teleop;
mod viz;

pub use action::{
    Action, ActionKind, EngineEvent, EngineSnapshot, Outcome, RecordView, SESSION_KINDS,
    SensorReading, SensorStreams, SessionId, SessionInfo, SessionSpec, SessionStatus, SessionView,
};
pub use engine::{Engine, EngineConfig, TELEMETRY_APP_ID};
pub use error::EngineError;
pub use reach::REACHED_TOLERANCE_M;
pub use record::Records;
// Stored records, re-exported for the front ends that show them.
pub use mantis_store::{SessionRecord, StoreError, StreamInfo, TrackInfo};

// The vocabulary actions carry, re-exported so front ends need not name the backend crate.
pub use mantis_backends::api::{
    Fault, Frame, RobotDescription, RobotState, SensorKind, SimFailure,
};
