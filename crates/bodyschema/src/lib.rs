//! Body schema learning after chapter 3 of the thesis (Sturm 2011): a robot learns its own
//! kinematic model from motor babbling and visual self-observation, without being told its
//! structure, and keeps it valid over its life.
//!
//! Each sample pairs the requested action (one value per action signal) with the camera's view
//! of each body part (`camera_from_part`, or nothing). A *local model* M_ij(Q) predicts the
//! relative pose `z_ij = y_i⁻¹ y_j` of two parts from a subset Q of the actions: Gaussian-process
//! regression of the 12 free matrix entries, re-orthonormalised by an SVD (sec. 3.2.1). The
//! kernel is by default a product of first-order periodic kernels, which spans exactly the
//! functions of a chain of revolute joints and is computed in weight space; the thesis's
//! squared-exponential kernel is the alternative ([`Kernel`]). A model is *valid* when its
//! leave-one-out residuals stay within 3σ of the expected noise of the relative pose on all but
//! an allowed share of outliers (eq. 3.8), and its quality is its held-out log-likelihood minus a complexity
//! penalty (eq. 3.11). [`learn`] runs Algorithm 1: models of complexity k = 0, 1, 2, … are
//! trained until the valid ones span the observed parts, and the minimum spanning tree on −q
//! is the structure; parts never seen are left out, and occluded ones are bridged by models on
//! several actions. The [`BodySchema`] predicts every part's pose by chaining its local models
//! from the root (eq. 3.17), gives the positional Jacobian (eq. 3.19) and [`reach`] controls a
//! part to a target with it. [`Adaptive`] keeps a schema valid as the body changes (sec. 3.3):
//! local models are tested on a sliding window, invalid ones are replaced by recalled or newly
//! trained ones, and while the schema stays valid it keeps learning: Algorithm 1 is re-run
//! and the learned edges refitted on the samples it rests on, on a schedule of bounded cost. [`calibrate`] is the classical alternative, nonlinear least squares on the
//! parameters of a known structure; [`diagnose`] reports what the data do not constrain.
//!
//! Pure computation: no IO, no threads, no printing. Modules are private and form layers,
//! each importing only those before it: `error`, `pose`; `gp`; `config`, `sample`; `model`;
//! `learn`; `reach`, `diagnose`, `adapt`; `synthetic`; `baseline`; `experiments`. The
//! synthetic robots and the experiments are public namespaces for tests, benches and the CLI.

mod adapt;
mod baseline;
mod config;
mod diagnose;
mod error;
pub mod experiments;

mod gp;
mod learn;
mod model;
mod pose;
mod reach;
mod sample;
pub mod synthetic;

/// Re-exported so callers seed the same generator.
pub use rand;

pub use adapt::{
    AdaptStep, Adaptive, FlagReason, FlaggedEdge, HistoryEntry, HistoryReport, Origin, Replacement,
};
pub use baseline::{Calibrated, CalibrationConfig, CalibrationResult, calibrate};
pub use config::{AdaptConfig, LearnConfig, MAX_COMPLEXITY, ReachConfig};
pub use diagnose::{
    ActionCoverage, Diagnostics, EdgeResiduals, PartDiagnostics, UnderConstrained, diagnose,
};
pub use error::{LearnError, SchemaError};
pub use gp::{GpModel, Kernel};
pub use learn::learn;
pub use model::{
    BodySchema, EdgeReport, EngineeredFn, LocalModel, ModelQuality, Regressor, RegressorKind,
    SchemaReport,
};
pub use reach::{ReachResult, reach};
pub use sample::Sample;
