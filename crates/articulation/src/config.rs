//! Fitting options with validated defaults.

use crate::error::ArticulationError;
use crate::kinds::{LatentMethod, MAX_DOFS, ModelKind};

/// What [`FitConfig::validate`] accepts for `gp_max_latent_dims` (1..=[`MAX_DOFS`]).
const LATENT_DIMS_VALID: &str = "1..=4";

/// The names [`FitConfig::parse_models`] accepts.
const MODEL_NAMES: &str =
    "rigid, prismatic, revolute (rotational), helical (screw), gp (pca_gp, lle_gp)";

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
    /// w in p(γ) ∝ exp(−w·γ), the prior on a track's outlier ratio (entering its likelihood
    /// once, [`crate::likelihood::gamma_log_prior_cost`]). The default makes a 5 % outlier
    /// ratio 100× less likely a priori than none (ln 100 / 0.05), the original articulation
    /// stack's value.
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
    /// lower bound of [`crate::bic_lower_bound`]) is above the best BIC already found.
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
    pub fn validate(&self) -> Result<(), ArticulationError> {
        let bad = |field: &'static str, value: String, valid: &'static str| {
            Err(ArticulationError::BadConfig {
                field,
                value,
                valid,
            })
        };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.sigma_pos_m) {
            return bad(
                "sigma_pos_m",
                self.sigma_pos_m.to_string(),
                "a finite number > 0",
            );
        }
        if !positive(self.sigma_orient_rad) {
            return bad(
                "sigma_orient_rad",
                self.sigma_orient_rad.to_string(),
                "a finite number > 0",
            );
        }
        if self.models.is_empty() {
            return bad("models", "[]".into(), "at least one model");
        }
        if self.mlesac_iterations == 0 {
            return bad("mlesac_iterations", "0".into(), ">= 1");
        }
        if !(self.outlier_prior_weight.is_finite() && self.outlier_prior_weight >= 0.0) {
            return bad(
                "outlier_prior_weight",
                self.outlier_prior_weight.to_string(),
                "a finite number >= 0",
            );
        }
        if self.gp_max_points < 3 {
            return bad("gp_max_points", self.gp_max_points.to_string(), ">= 3");
        }
        if !(1..=MAX_DOFS).contains(&self.gp_max_latent_dims) {
            return bad(
                "gp_max_latent_dims",
                self.gp_max_latent_dims.to_string(),
                LATENT_DIMS_VALID,
            );
        }
        if self.gp_latent_methods.is_empty() && self.models.contains(&ModelKind::Gp) {
            return bad(
                "gp_latent_methods",
                "[]".into(),
                "at least one method when gp is a candidate",
            );
        }
        if self.lle_neighbours < 2 {
            return bad("lle_neighbours", self.lle_neighbours.to_string(), ">= 2");
        }
        Ok(())
    }

    /// Parse a comma list such as `rigid,prismatic,revolute`.
    pub fn parse_models(list: &str) -> Result<Vec<ModelKind>, ArticulationError> {
        let mut out = Vec::new();
        for item in list.split(',').filter(|s| !s.trim().is_empty()) {
            let kind = ModelKind::parse(item).ok_or_else(|| ArticulationError::BadConfig {
                field: "models",
                value: format!("'{}'", item.trim()),
                valid: MODEL_NAMES,
            })?;
            if !out.contains(&kind) {
                out.push(kind);
            }
        }
        if out.is_empty() {
            return Err(ArticulationError::BadConfig {
                field: "models",
                value: format!("'{list}'"),
                valid: "a comma list of at least one model",
            });
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_valid_latent_dimensions_are_those_of_max_dofs() {
        assert_eq!(LATENT_DIMS_VALID, format!("1..={MAX_DOFS}"));
    }

    #[test]
    fn bad_values_are_named_with_their_range() {
        let cfg = FitConfig {
            sigma_pos_m: -1.0,
            ..FitConfig::default()
        };
        assert_eq!(
            cfg.validate(),
            Err(ArticulationError::BadConfig {
                field: "sigma_pos_m",
                value: "-1".into(),
                valid: "a finite number > 0",
            })
        );
        let e = FitConfig::parse_models("rigid,door").unwrap_err();
        assert!(e.to_string().contains("'door'"), "{e}");
        assert!(matches!(
            FitConfig::parse_models(" ,"),
            Err(ArticulationError::BadConfig {
                field: "models",
                ..
            })
        ));
    }
}
