//! Fitting options with validated defaults.

use serde::Serialize;

use crate::FitError;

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
            ModelKind::Revolute => 3,
            ModelKind::Helical => 4,
            ModelKind::Gp => 3,
        }
    }
}

/// Which dimensionality reductions the GP candidate tries for its latent configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LatentMethod {
    Pca,
    Lle,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FitConfig {
    /// Standard deviation of the position noise of one observation.
    pub sigma_pos_m: f64,
    /// Standard deviation of the orientation noise of one observation.
    pub sigma_orient_rad: f64,
    pub models: Vec<ModelKind>,
    /// Upper bound on MLESAC hypotheses per model (adaptive stopping usually ends earlier).
    pub mlesac_iterations: usize,
    /// Lower bound on MLESAC hypotheses before adaptive stopping may end the search.
    pub mlesac_min_iterations: usize,
    /// Offer the helical model on position-only tracks too (off by default: without
    /// orientation the pitch soaks up the systematic errors of end-effector tracks).
    pub helical_position_only: bool,
    /// Most Levenberg–Marquardt steps of the refinement of a parametric model (0: none).
    pub refine_iterations: u64,
    /// w in p(γ) ∝ exp(−w·γ·n): the log-prior cost, in nats, of each observation called an
    /// outlier. The default makes a 5 % outlier ratio 100× less likely a priori than none
    /// (ln 100 / 0.05), as in the original articulation stack.
    pub outlier_prior_weight: f64,
    pub seed: u64,
    /// The GP stores at most this many training points (evenly thinned); its parameter count
    /// in the BIC counts the points it stores.
    pub gp_max_points: usize,
    pub gp_max_latent_dims: usize,
    pub gp_latent_methods: Vec<LatentMethod>,
    pub lle_neighbours: usize,
    /// Skip the refinement (MLESAC, Levenberg–Marquardt, the GP's hyper-parameter search) of
    /// candidates that cannot be selected: those whose BIC even with every residual zero (the
    /// lower bound of [`crate::fit::bic_lower_bound`]) is above the best BIC already found.
    /// The selection is the same either way; such candidates are reported with a cheap
    /// closed-form estimate and `pruned: true`. Off for experiments that compare every
    /// candidate's own optimum.
    pub prune_hopeless: bool,
    /// Worker threads of the structure estimate (pair fits, graph scores); 0: every core.
    /// The results are the same for any number.
    pub threads: usize,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            sigma_pos_m: 0.01,
            sigma_orient_rad: 10f64.to_radians(),
            models: ModelKind::ALL.to_vec(),
            mlesac_iterations: 100,
            mlesac_min_iterations: 10,
            helical_position_only: false,
            refine_iterations: 15,
            outlier_prior_weight: 100f64.ln() / 0.05,
            seed: 0x5eed,
            gp_max_points: 50,
            gp_max_latent_dims: 2,
            gp_latent_methods: vec![LatentMethod::Pca, LatentMethod::Lle],
            lle_neighbours: 8,
            prune_hopeless: true,
            threads: 0,
        }
    }
}

impl FitConfig {
    pub fn validate(&self) -> Result<(), FitError> {
        let bad = |m: String| Err(FitError::BadConfig(m));
        if !(self.sigma_pos_m.is_finite() && self.sigma_pos_m > 0.0) {
            return bad(format!("sigma_pos_m must be > 0, got {}", self.sigma_pos_m));
        }
        if !(self.sigma_orient_rad.is_finite() && self.sigma_orient_rad > 0.0) {
            return bad(format!(
                "sigma_orient_rad must be > 0, got {}",
                self.sigma_orient_rad
            ));
        }
        if self.models.is_empty() {
            return bad("models must not be empty".into());
        }
        if self.mlesac_iterations == 0 {
            return bad("mlesac_iterations must be >= 1".into());
        }
        if !(self.outlier_prior_weight.is_finite() && self.outlier_prior_weight >= 0.0) {
            return bad("outlier_prior_weight must be >= 0".into());
        }
        if self.gp_max_points < 3 {
            return bad("gp_max_points must be >= 3".into());
        }
        if !(1..=crate::MAX_DOFS).contains(&self.gp_max_latent_dims) {
            return bad(format!(
                "gp_max_latent_dims must be in 1..={}",
                crate::MAX_DOFS
            ));
        }
        if self.gp_latent_methods.is_empty() && self.models.contains(&ModelKind::Gp) {
            return bad("gp_latent_methods must not be empty when gp is a candidate".into());
        }
        if self.lle_neighbours < 2 {
            return bad("lle_neighbours must be >= 2".into());
        }
        Ok(())
    }

    /// Parse a comma list such as `rigid,prismatic,revolute`.
    pub fn parse_models(list: &str) -> Result<Vec<ModelKind>, FitError> {
        let mut out = Vec::new();
        for item in list.split(',').filter(|s| !s.trim().is_empty()) {
            let kind = ModelKind::parse(item).ok_or_else(|| {
                FitError::BadConfig(format!(
                    "unknown model '{}' (known: rigid, prismatic, revolute, helical, gp)",
                    item.trim()
                ))
            })?;
            if !out.contains(&kind) {
                out.push(kind);
            }
        }
        if out.is_empty() {
            return Err(FitError::BadConfig("empty model list".into()));
        }
        Ok(out)
    }
}
