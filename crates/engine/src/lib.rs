//! The actions engine of Mantis: one typed [`Action`] per operation and one [`Engine`] that
//! executes them, so the console and the HTTP server are thin front ends over the same
//! behaviour. The engine owns the sessions; each session owns its own simulation (an
//! isolated MuJoCo instance by default, any [`Backend`] of the `mantis-robot` capabilities
//! inside its joint limits and emergency stop) and runs on its own
//! tokio task, so no action ever blocks its caller on the physics. Each [`SessionKind`] is
//! a plug-in (its body, the actions only it accepts, what an emergency stop drops, its
//! models, its typed [`SessionReport`]): `teleop` (the live robot: the simulation advances
//! in real time while jog, gripper and base commands act on it), `reach` (the smoke
//! session: the base is placed in front of each handle and the robot's own arm model
//! touches it) and `door` (doors and drawers opened by equilibrium point control along the
//! articulation model learned while pulling, thesis sec. 4.3). Emergency stop freezes motion at once; telemetry (robot links, scene
//! geometry, object joints) goes to a sink that can be swapped at run time.
//!
//! Layers, each file importing only those below it: the vocabulary (`kind`, `table`, the
//! kinds' report types such as `sessions/reach/report.rs`, then `report`, `action`,
//! `error`); where robots come from (`backend`); the shared session state (`session`, with `record`) and leaf helpers
//! (`motion`, `viz`, `sensors`); the plug-in trait (`plugin`); the kinds
//! (`sessions/teleop.rs`, `sessions/reach/`, `sessions/door/`) and their registry (`sessions/mod.rs`); the
//! engine (`engine`).

mod action;
mod backend;
mod engine;
mod error;
mod kind;
mod motion;
mod plugin;
mod record;
mod report;
mod sensors;
mod session;
mod sessions;
mod table;
mod viz;

pub use action::{
    Action, ActionKind, CalibrationOptions, DemoSource, DoorOptions, EngineEvent, EngineSnapshot,
    EpisodeCommand, EpisodeStatus, FaultChange, ObstacleKind, Outcome, PartRef, Planner,
    RecordView, ScheduledFault, SensorReading, SensorStreams, SessionId, SessionInfo, SessionSpec,
    SessionStatus, SessionView, StartModel, TeachOptions,
};
pub use action::{ReplayMode, ReplayOptions, ReplayReport};
pub use backend::{Backend, KinematicBackend, MujocoBackend};
pub use engine::{Engine, EngineConfig, MAX_RECORDS_LISTED, MAX_TRIALS, TELEMETRY_APP_ID};
pub use error::EngineError;
pub use kind::{SessionKind, UnknownKind};
pub use record::Records;
pub use report::{Models, ObjectModel, SessionReport};
pub use sessions::calibration::report::{
    BodySchemaModel, CalibrationDiagnostics, CalibrationReport, CalibrationSummary,
    CalibrationTrial, CurvePoint, Recovery, SchemaEdge, Stat, Structure,
};
pub use sessions::door::report::{
    ArticulationModel, DoorEnd, DoorFailure, DoorReport, DoorTrial, PriorBenefit,
};
pub use sessions::reach::report::{Approach, HandleModel, ReachObject, ReachReport, ReachTrial};
pub use sessions::teach::report::{ConstraintPhases, TaskModelView, TeachReport, TeachTrial};
pub use table::{Align, Column, ReportTable, TableLines};
// Stored records, re-exported for the front ends that show them.
pub use mantis_store::{SessionRecord, StoreError, StreamInfo, TrackInfo};

// The vocabulary actions carry, re-exported so front ends need not name the backend crate.
pub use mantis_backends::BackendError;
pub use mantis_backends::api::{
    BasePose, Fault, Frame, Pose, RobotDescription, RobotState, SensorKind, SimFailure,
};
