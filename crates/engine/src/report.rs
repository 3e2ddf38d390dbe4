//! What sessions hand back: the typed report a finished session leaves (its `result`),
//! and the models a session has built so far (`GetModels`). Each kind owns its types (in
//! its folder under `sessions/`); these enums name them, with the tables front ends show.

use serde::{Deserialize, Serialize};

use crate::kind::SessionKind;
use crate::sessions::calibration::report::{BodySchemaModel, CalibrationReport};
use crate::sessions::door::report::{ArticulationModel, DoorReport};
use crate::sessions::reach::report::{HandleModel, ReachReport};
use crate::sessions::teach::replay::ReplayReport;
use crate::sessions::teach::report::{TaskModelView, TeachReport};
use crate::table::ReportTable;

/// A finished session's result. JSON: the kind's report with `"kind"` naming the kind
/// (reach: `{"kind": "reach", "objects": [{"object", "reached", "distance_m", …}, …], …}`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SessionReport {
    Reach(ReachReport),
    Door(DoorReport),
    /// Boxed: the calibration report is many times the size of the others.
    Calibration(Box<CalibrationReport>),
    Teach(Box<TeachReport>),
    Replay(Box<ReplayReport>),
}

impl SessionReport {
    /// The kind that wrote the report.
    pub fn kind(&self) -> SessionKind {
        match self {
            SessionReport::Reach(_) => SessionKind::Reach,
            SessionReport::Door(_) => SessionKind::Door,
            SessionReport::Calibration(_) => SessionKind::Calibration,
            SessionReport::Teach(_) => SessionKind::Teach,
            SessionReport::Replay(_) => SessionKind::Replay,
        }
    }

    /// One line for logs and status bars.
    pub fn headline(&self) -> String {
        match self {
            SessionReport::Reach(r) => r.headline(),
            SessionReport::Door(r) => r.headline(),
            SessionReport::Calibration(r) => r.headline(),
            SessionReport::Teach(r) => r.headline(),
            SessionReport::Replay(r) => r.headline(),
        }
    }

    /// The report as tables, as `mantis run --format text` prints it and the console draws it.
    pub fn tables(&self) -> Vec<ReportTable> {
        match self {
            SessionReport::Reach(r) => r.tables(),
            SessionReport::Door(r) => r.tables(),
            SessionReport::Calibration(r) => r.tables(),
            SessionReport::Teach(r) => r.tables(),
            SessionReport::Replay(r) => r.tables(),
        }
    }
}

/// One model a session has built of an object of the scene. JSON: `{"model": "handle", …}`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum ObjectModel {
    /// Where a handle is and which way it faces (reach).
    Handle(HandleModel),
    /// The articulation model learned while opening an object (door).
    Articulation(ArticulationModel),
    /// The robot's own body as a calibration session has learned it.
    BodySchema(BodySchemaModel),
    /// The task a teaching session has learned, and how its reproductions go.
    Task(TaskModelView),
    /// A recording session's episodes: the one being recorded, the demonstrations stored.
    Episodes(crate::sessions::record::EpisodeStatus),
}

/// What a session has modelled so far (`GetModels`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Models {
    /// The session's id (`s1`).
    pub session: String,
    pub kind: SessionKind,
    pub robot: String,
    /// In the order the session built them; empty for kinds that model nothing (teleop).
    pub objects: Vec<ObjectModel>,
}

impl Models {
    pub fn tables(&self) -> Vec<ReportTable> {
        let mut handles = Vec::new();
        let mut articulations = Vec::new();
        let mut schemas = Vec::new();
        let mut tasks = Vec::new();
        let mut episodes = Vec::new();
        for m in &self.objects {
            match m {
                ObjectModel::Handle(h) => handles.push(h),
                ObjectModel::Articulation(a) => articulations.push(a),
                ObjectModel::BodySchema(b) => schemas.push(b),
                ObjectModel::Task(t) => tasks.push(t),
                ObjectModel::Episodes(e) => episodes.push(e),
            }
        }
        let mut tables = Vec::new();
        if !handles.is_empty() {
            tables.push(HandleModel::table(&handles));
        }
        if !articulations.is_empty() {
            tables.push(ArticulationModel::table(&articulations));
        }
        if !schemas.is_empty() {
            tables.push(BodySchemaModel::table(&schemas));
        }
        if !tasks.is_empty() {
            tables.push(TaskModelView::table(&tasks));
        }
        if !episodes.is_empty() {
            tables.push(crate::sessions::record::EpisodeStatus::table(&episodes));
        }
        tables
    }
}
