//! The vocabulary of the link models: which kinds there are, how many configuration
//! dimensions they may have, and which dimensionality reductions the GP may use.

use std::fmt;

use serde::Serialize;

/// Largest configuration dimension any model uses.
pub const MAX_DOFS: usize = 4;

/// A link configuration; only the first `dofs()` entries of the model are meaningful.
pub type Config = [f64; MAX_DOFS];

/// The candidate link models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    Rigid,
    Prismatic,
    Revolute,
    /// Screw joint: rotation about an axis coupled with translation along it (not in the thesis).
    Helical,
    /// Gaussian process over a latent configuration found by PCA or LLE.
    Gp,
}

impl ModelKind {
    pub const ALL: [ModelKind; 5] = [
        ModelKind::Rigid,
        ModelKind::Prismatic,
        ModelKind::Revolute,
        ModelKind::Helical,
        ModelKind::Gp,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Rigid => "rigid",
            ModelKind::Prismatic => "prismatic",
            ModelKind::Revolute => "revolute",
            ModelKind::Helical => "helical",
            ModelKind::Gp => "gp",
        }
    }

    /// Accepts the thesis's and the original stack's synonyms too.
    pub fn parse(s: &str) -> Option<ModelKind> {
        match s.trim().to_ascii_lowercase().as_str() {
            "rigid" => Some(ModelKind::Rigid),
            "prismatic" => Some(ModelKind::Prismatic),
            "revolute" | "rotational" => Some(ModelKind::Revolute),
            "helical" | "screw" => Some(ModelKind::Helical),
            "gp" | "pca_gp" | "lle_gp" => Some(ModelKind::Gp),
            _ => None,
        }
    }

    /// Fewest observations from which the model can be estimated.
    pub fn min_observations(self) -> usize {
        match self {
            ModelKind::Rigid => 1,
            ModelKind::Prismatic => 2,
            ModelKind::Revolute | ModelKind::Gp => 3,
            ModelKind::Helical => 4,
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Which dimensionality reductions the GP candidate tries for its latent configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LatentMethod {
    Pca,
    Lle,
}
