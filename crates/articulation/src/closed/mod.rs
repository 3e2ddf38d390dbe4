//! Kinematic graphs with closed chains (sec. 4.2, eq. 4.47-4.56): the whole-object likelihood
//! of a graph of link models, the neighbourhood search over graphs that starts from
//! the spanning tree, and the exhaustive enumeration it is checked against.
//!
//! Per frame the part poses are found by a pose-graph least-squares problem (Levenberg–Marquardt):
//! the root pose and the object configuration are the unknowns, the part poses follow along the
//! graph's minimum spanning tree over pair BICs (its best links), every observed part pose is a
//! factor (eq. 4.47-4.49), and every other edge closes a loop as a factor between the two part
//! poses it links. The configuration
//! is the stacked link configuration of eq. 4.55, restricted for graphs with loops to the
//! D-dimensional PCA subspace of eq. 4.56. Trees have D = Σ d_ij (their links move
//! independently, as the thesis states); for loops D minimises the BIC. The whole-object
//! log-likelihood is Σ log p(y | x̂) − n·D·log n (eq. 4.50-4.54) with the same
//! Gaussian/uniform-outlier mixture as the links, and the BIC counts the link parameters plus
//! D·D_links for the projection.
//!
//! Because the configuration is fitted jointly with the poses, a redundant edge that agrees
//! with the rest (two drawers that slide in parallel) leaves the likelihood unchanged and only
//! costs parameters, while an edge that closes a real loop pays for itself by removing DOFs.
//!
//! By concept, each file importing only those before it: the pair models ([`pairs`]), one
//! frame's pose graph ([`pose_graph`]), a graph's score ([`score`]) and the search over graphs
//! ([`search`]).

mod pairs;
mod pose_graph;
mod score;
mod search;

pub use pairs::{GraphMask, PairModel, PairModels, fit_pairs};
pub use pose_graph::ObjectFrames;
pub(crate) use score::evaluate_graph_from;
pub use score::{GraphScore, evaluate_graph};
pub(crate) use search::independent_configurations_tree;
pub use search::{SearchResult, enumerate_graphs, neighbourhood_search};
