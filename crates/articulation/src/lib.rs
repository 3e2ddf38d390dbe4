//! Kinematic models of articulated objects, after chapter 4 of the thesis (Sturm 2011):
//! from a track of poses (or positions) of a moving part relative to a fixed one, fit the
//! candidate link models (rigid, prismatic, revolute, a helical screw beyond the thesis, and a
//! Gaussian process over a PCA/LLE latent configuration) by MLESAC and Levenberg–Marquardt
//! (analytic Jacobians) on a likelihood with Gaussian noise and uniform outliers (γ by EM),
//! select one by BIC, find the kinematic structure of multi-part objects (spanning tree,
//! closed chains by a pose graph and a neighbourhood search, DOFs), and learn priors by
//! sequential clustering of trajectories. Pure computation: no IO; the structure search spreads
//! its independent fits over scoped threads, with results that do not depend on the number of
//! threads.
//!
//! The modules are private and form layers: each imports only modules before it in this order
//! (leaves first); modules named on one line without "then" do not import each other. Inside
//! `fit` and `closed` the files keep the order their module comments give.
//!
//! 1. leaves: `kinds` (model kinds, `MAX_DOFS`), then `error`, then `config`, `pose`,
//!    `likelihood`; `dense` and `par` (numerical and threading helpers) stand alone;
//! 2. `model`: what each link model is (forward and inverse kinematics, residuals);
//! 3. `synth` (synthetic single links) and `evaluate` (a model scored on a track);
//! 4. `parametric`, `gp`, `lm`: estimating the models from observations;
//! 5. `fit`: fitting and selecting the candidates of one track (MLESAC, the screw travel
//!    check, one candidate, selection, report);
//! 6. `multitrack`, then `spanning_tree`; `cluster` (learned priors);
//! 7. `objects`: synthetic multi-part objects;
//! 8. `closed`: closed chains (pair models, pose graph, graph score, graph search);
//! 9. `structure`: the structure estimate and its report;
//! 10. `experiments`: the thesis's experiments.
//!
//! The public surface is re-exported here; [`synth`] and [`experiments`] stay namespaces for
//! the tests, examples and benchmarks.

mod closed;
mod cluster;
mod config;
mod dense;
mod error;
mod evaluate;
pub mod experiments;
mod fit;
mod gp;
mod kinds;
mod likelihood;
mod lm;
mod model;
mod multitrack;
mod objects;
mod par;
mod parametric;
mod pose;
mod spanning_tree;
mod structure;
pub mod synth;

/// Re-exported so callers (the CLI's benchmarks) seed the same generator.
pub use rand;

pub use closed::{
    GraphMask, GraphScore, ObjectFrames, PairModel, PairModels, SearchResult, enumerate_graphs,
    evaluate_graph, fit_pairs, neighbourhood_search,
};
pub use cluster::{
    Cluster, ClusterReport, ClusterReportEntry, PriorFit, align_to_start, cluster_trajectories,
    fit_with_priors,
};
pub use config::FitConfig;
pub use error::{ArticulationError, Inapplicable, ObservationError, StructureError};
pub use evaluate::{FittedModel, bic_lower_bound};
pub use fit::{
    Candidate, CandidateReport, FitReport, fit_and_report, fit_and_select, fit_model, fit_report,
};
pub use kinds::{Config, LatentMethod, MAX_DOFS, ModelKind};
pub use likelihood::{NoiseModel, Score};
pub use model::{GpModel, LinkModel, ModelParams, Prismatic, Residual, Rigid, Screw};
pub use multitrack::{MultiTrack, relative_config};
pub use pose::{Observation, Pose, PoseJson};
pub use spanning_tree::{
    LazySpanningTree, brute_force_spanning_tree, lazy_spanning_tree, minimum_spanning_tree,
};
pub use structure::{
    EdgeReport, Structure, StructureEdge, StructureReport, estimate_structure, search_frames,
};
