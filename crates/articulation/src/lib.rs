//! Kinematic models of articulated objects, after chapter 4 of the thesis (Sturm 2011):
//! from a track of poses (or positions) of a moving part relative to a fixed one, fit the
//! candidate link models (rigid, prismatic, revolute, a helical screw beyond the thesis, and a
//! Gaussian process over a PCA/LLE latent configuration) by MLESAC and Levenberg–Marquardt
//! (analytic Jacobians) on a likelihood with Gaussian noise and uniform outliers (γ by EM),
//! select one by BIC, find the kinematic structure of multi-part objects (spanning tree,
//! closed chains by a pose graph and a neighbourhood search, DOFs), and learn priors by
//! sequential clustering of trajectories. Pure computation: no IO; the structure search spreads
//! its independent fits over scoped threads ([`par`]), with results that do not depend on the
//! number of threads.

pub mod closed;
pub mod cluster;
pub mod config;
mod dense;
pub mod experiments;
pub mod fit;
pub mod gp;
pub mod likelihood;
pub mod lm;
pub mod model;
pub mod par;
pub mod parametric;
pub mod pose;
pub mod structure;
pub mod synth;

/// Re-exported so callers (the CLI's benchmarks) use the same versions.
pub use nalgebra;
pub use rand;

pub use config::{FitConfig, LatentMethod, ModelKind};
pub use fit::{
    Candidate, CandidateReport, FitReport, FittedModel, evaluate, fit_all, fit_and_select,
    fit_model, fit_report, select,
};
pub use likelihood::NoiseModel;
pub use model::{Config, LinkModel, MAX_DOFS, ModelParams};
pub use pose::{Observation, Pose};

/// Why a fit could not be made. Messages carry what was wrong and with which numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("bad configuration: {0}")]
    BadConfig(String),
    #[error("bad observation: {0}")]
    BadObservation(String),
    #[error("no observations")]
    NoObservations,
    #[error("model {model} not applicable: {reason}")]
    NotApplicable { model: &'static str, reason: String },
    #[error("no candidate model applies to {n} observations ({reasons})")]
    NoApplicableModel { n: usize, reasons: String },
    #[error("bad structure input: {0}")]
    BadStructure(String),
}
