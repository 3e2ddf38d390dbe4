//! Typed errors. Each variant carries what a caller needs to act on it: which part, which edge,
//! how many samples, which value.

/// Why samples or a configuration cannot be learned from.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum LearnError {
    #[error("no samples were given")]
    NoSamples,
    #[error("sample {sample} has {got} action values, the first sample has {expected}")]
    ActionLength {
        sample: usize,
        expected: usize,
        got: usize,
    },
    #[error("sample {sample} observes {got} parts, the first sample observes {expected}")]
    PartCount {
        sample: usize,
        expected: usize,
        got: usize,
    },
    #[error("sample {sample}: action {action} is not finite ({value})")]
    NonFiniteAction {
        sample: usize,
        action: usize,
        value: f64,
    },
    #[error("sample {sample}: the pose of part {part} is not finite")]
    NonFinitePose { sample: usize, part: usize },
    #[error("invalid configuration: `{field}` = {value} ({reason})")]
    InvalidConfig {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error(
        "the schema has {schema_parts} parts and {schema_actions} actions, expected \
         {n_parts} and {n_actions}"
    )]
    SchemaShape {
        n_parts: usize,
        n_actions: usize,
        schema_parts: usize,
        schema_actions: usize,
    },
    #[error("root part {root} is out of range (the samples have {n_parts} parts)")]
    RootOutOfRange { root: usize, n_parts: usize },
    #[error("root part {root} is never observed")]
    RootUnobserved { root: usize },
    #[error("fewer than two parts are observed (observed: {observed:?})")]
    TooFewObservedParts { observed: Vec<usize> },
    #[error(
        "no spanning tree of valid local models up to complexity {max_complexity}: the observed \
         parts fall into {} components {components:?}", components.len()
    )]
    NoSpanningTree {
        max_complexity: usize,
        components: Vec<Vec<usize>>,
        /// Local models that were trained and tested, all layers.
        models_evaluated: usize,
    },
}

/// Why a query of a body schema (prediction, Jacobian, control) failed.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SchemaError {
    #[error("part {part} is not in the schema (its parts: {parts:?})")]
    PartNotInSchema { part: usize, parts: Vec<usize> },
    #[error("{got} action values were given, the schema has {expected} action signals")]
    ActionLength { expected: usize, got: usize },
    #[error("action {action} is not finite ({value})")]
    NonFiniteAction { action: usize, value: f64 },
    #[error("edge {edge} ({parent} -> {child}) uses action {action}, but there are {n_actions}")]
    ActionOutOfRange {
        edge: usize,
        parent: usize,
        child: usize,
        action: usize,
        n_actions: usize,
    },
    #[error("the edges do not form a tree rooted at part {root}: {reason} (edge {edge})")]
    NotATree {
        root: usize,
        edge: usize,
        reason: &'static str,
    },
    #[error("edge {edge} ({parent} -> {child}) predicted a non-finite pose")]
    NonFinitePrediction {
        edge: usize,
        parent: usize,
        child: usize,
    },
    #[error("{got} joint limits were given for {expected} action signals")]
    LimitsLength { expected: usize, got: usize },
    #[error("limits of action {action} are not an interval: [{lower}, {upper}]")]
    BadLimits {
        action: usize,
        lower: f64,
        upper: f64,
    },
    #[error("the target is not finite: {target:?}")]
    NonFiniteTarget { target: [f64; 3] },
    #[error(transparent)]
    Config(#[from] LearnError),
}
