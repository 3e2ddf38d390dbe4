//! Settings of learning, control and adaptation, each with the thesis's values as defaults
//! and a `validate` that names the offending field.

use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::gp::Kernel;

/// Largest action subset a local model may depend on: its regressor has `3^k` basis
/// functions, so 4 (81) is already far beyond what tens of samples constrain.
pub const MAX_COMPLEXITY: usize = 4;

/// How local models are learned and tested, and how the structure is searched.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearnConfig {
    /// Standard deviation of each observed part position, per axis (thesis: 0.044 m).
    pub sigma_pos_m: f64,
    /// Standard deviation of each observed part orientation, per axis (15°: 3σ = 45°,
    /// sec. 3.4.2).
    pub sigma_orient_rad: f64,
    /// Largest |Q_ij| Algorithm 1 searches.
    pub max_complexity: usize,
    /// The reference part; `None`: the part observed most often (lowest index on ties).
    pub root: Option<usize>,
    /// The validity rule of eq. 3.8: a held-out residual counts as consistent with a model if
    /// it lies within `valid_sigma` standard deviations on every axis on average (3σ rule).
    pub valid_sigma: f64,
    /// Share of a model's samples that may be inconsistent (outliers) before the model is
    /// invalid. Observations with outliers at rate p give pairs with about 2p.
    pub max_outlier_fraction: f64,
    /// Refits after dropping inconsistent samples (0: plain least squares on everything).
    pub robust_iterations: usize,
    /// Candidate noise levels of the regressor, as multiples of the relative pose's expected
    /// noise; the marginal likelihood picks one per model (small factors serve noise-free
    /// data).
    pub noise_factors: Vec<f64>,
    /// A model on k actions is trained only with at least `min_samples + k *
    /// min_samples_per_action` samples in which both its parts are seen.
    pub min_samples: usize,
    pub min_samples_per_action: usize,
    /// With the periodic kernel, a model on k actions is also trained only with at least
    /// `3^k + basis_margin` samples: fewer than its basis functions fit any data, so its
    /// held-out residuals say little and a wrong model can look valid.
    pub basis_margin: usize,
    /// Covariance function of the local models.
    pub kernel: Kernel,
}

impl Default for LearnConfig {
    fn default() -> Self {
        Self {
            sigma_pos_m: 0.044,
            sigma_orient_rad: 15f64.to_radians(),
            max_complexity: 3,
            root: None,
            valid_sigma: 3.0,
            max_outlier_fraction: 0.25,
            robust_iterations: 3,
            noise_factors: vec![1.0, 0.3, 0.1, 1e-2, 1e-3, 1e-4, 1e-5],
            min_samples: 3,
            min_samples_per_action: 2,
            basis_margin: 1,
            kernel: Kernel::Periodic,
        }
    }
}

pub(crate) fn positive(field: &'static str, value: f64) -> Result<(), LearnError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(LearnError::InvalidConfig {
            field,
            value,
            reason: "must be finite and > 0",
        })
    }
}

fn fraction(field: &'static str, value: f64) -> Result<(), LearnError> {
    if (0.0..1.0).contains(&value) {
        Ok(())
    } else {
        Err(LearnError::InvalidConfig {
            field,
            value,
            reason: "must be in [0, 1)",
        })
    }
}

fn at_least(field: &'static str, value: usize, min: usize) -> Result<(), LearnError> {
    if value >= min {
        Ok(())
    } else {
        Err(LearnError::InvalidConfig {
            field,
            value: value as f64,
            reason: "too small",
        })
    }
}

impl LearnConfig {
    pub fn validate(&self) -> Result<(), LearnError> {
        positive("sigma_pos_m", self.sigma_pos_m)?;
        positive("sigma_orient_rad", self.sigma_orient_rad)?;
        positive("valid_sigma", self.valid_sigma)?;
        fraction("max_outlier_fraction", self.max_outlier_fraction)?;
        if self.max_complexity > MAX_COMPLEXITY {
            return Err(LearnError::InvalidConfig {
                field: "max_complexity",
                value: self.max_complexity as f64,
                reason: "at most 4 (a model on k actions has 3^k basis functions)",
            });
        }
        if self.noise_factors.is_empty() {
            return Err(LearnError::InvalidConfig {
                field: "noise_factors",
                value: 0.0,
                reason: "needs at least one factor",
            });
        }
        for &f in &self.noise_factors {
            positive("noise_factors", f)?;
        }
        at_least("min_samples", self.min_samples, 2)?;
        if let Kernel::SquaredExponential { length_scales_rad } = &self.kernel {
            if length_scales_rad.is_empty() {
                return Err(LearnError::InvalidConfig {
                    field: "kernel.length_scales_rad",
                    value: 0.0,
                    reason: "needs at least one length scale",
                });
            }
            for &l in length_scales_rad {
                positive("kernel.length_scales_rad", l)?;
            }
        }
        Ok(())
    }

    /// Samples a model on `k` actions needs before it is trained.
    pub fn min_samples_for(&self, k: usize) -> usize {
        let base = self.min_samples + k * self.min_samples_per_action;
        match self.kernel {
            Kernel::Periodic => base.max(crate::gp::basis_len(k) + self.basis_margin),
            Kernel::SquaredExponential { .. } => base,
        }
    }
}

/// Damped least-squares control of one part's position with a body schema.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReachConfig {
    pub max_iterations: usize,
    /// Stop once the predicted position is this close to the target.
    pub tolerance_m: f64,
    /// Damping λ of `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e` (m).
    pub damping_m: f64,
    /// Largest change of any action per iteration.
    pub max_step_rad: f64,
    /// Step of the central differences of the Jacobian (eq. 3.19).
    pub jacobian_step_rad: f64,
    /// Further starts drawn uniformly within the limits when the first does not converge
    /// (the greedy descent can stall in a local minimum of the distance or at a limit).
    pub restarts: usize,
    /// Seed of those starts, so control is reproducible.
    pub seed: u64,
}

impl Default for ReachConfig {
    fn default() -> Self {
        Self {
            max_iterations: 300,
            tolerance_m: 1e-4,
            damping_m: 0.02,
            max_step_rad: 0.2,
            jacobian_step_rad: 1e-5,
            restarts: 8,
            seed: 0,
        }
    }
}

impl ReachConfig {
    pub fn validate(&self) -> Result<(), LearnError> {
        at_least("max_iterations", self.max_iterations, 1)?;
        positive("tolerance_m", self.tolerance_m)?;
        positive("damping_m", self.damping_m)?;
        positive("max_step_rad", self.max_step_rad)?;
        positive("jacobian_step_rad", self.jacobian_step_rad)
    }
}

/// Life-long adaptation (sec. 3.3, 3.4.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptConfig {
    /// How replacement models are trained (noise, complexity, robustness).
    pub learn: LearnConfig,
    /// Most recent samples every model is tested on (thesis: 15).
    pub test_window: usize,
    /// Most recent samples new models are trained on (thesis: 30).
    pub train_window: usize,
    /// 3σ_z of the relative pose's position: an edge whose mean position error on the test
    /// set exceeds it (with the orientation, see below) is flagged (thesis: 0.150 m).
    pub flag_pos_m: f64,
    /// 3σ_z of the orientation (thesis: 45°). An edge is flagged when the mean of
    /// `(e_pos / flag_pos_m)² + (e_orient / flag_orient_rad)²` over the test set exceeds 1,
    /// i.e. its errors leave the 3σ ellipse.
    pub flag_orient_rad: f64,
    /// Hysteresis: a flagged edge stays flagged until that score falls to this value, so a
    /// fault whose errors hover at the bound does not flicker between valid and invalid (and
    /// keep resetting the patience).
    pub release_score: f64,
    /// Test samples an edge needs before it can be judged.
    pub min_test_samples: usize,
    /// New models are trained only after no valid tree existed for this many consecutive
    /// steps (thesis: 15, the time to replace the test set).
    pub patience_steps: usize,
    /// Candidate models trained per step at most, once the patience is used up.
    pub max_models_per_step: usize,
    /// Models kept for recall (oldest dropped first).
    pub history_limit: usize,
    /// Refinement while the schema stays valid: Algorithm 1 is re-run on the samples the
    /// schema rests on (those since it was last changed, at most this many) and the better
    /// schema installed, so models keep learning from every sample. 0 turns it off.
    pub refine_window: usize,
    /// Refine after every push while the schema rests on fewer samples than this, …
    pub refine_dense_until: usize,
    /// … and after every `refine_interval`-th push later (bounded cost per push).
    pub refine_interval: usize,
}

impl Default for AdaptConfig {
    fn default() -> Self {
        Self {
            learn: LearnConfig::default(),
            test_window: 15,
            train_window: 30,
            flag_pos_m: 0.150,
            flag_orient_rad: 45f64.to_radians(),
            release_score: 0.5,
            min_test_samples: 5,
            patience_steps: 15,
            max_models_per_step: 64,
            history_limit: 64,
            refine_window: 200,
            refine_dense_until: 40,
            refine_interval: 5,
        }
    }
}

impl AdaptConfig {
    pub fn validate(&self) -> Result<(), LearnError> {
        self.learn.validate()?;
        at_least("test_window", self.test_window, 1)?;
        at_least("train_window", self.train_window, 2)?;
        positive("flag_pos_m", self.flag_pos_m)?;
        positive("flag_orient_rad", self.flag_orient_rad)?;
        if !(self.release_score > 0.0 && self.release_score <= 1.0) {
            return Err(LearnError::InvalidConfig {
                field: "release_score",
                value: self.release_score,
                reason: "must be in (0, 1]",
            });
        }
        at_least("min_test_samples", self.min_test_samples, 1)?;
        at_least("max_models_per_step", self.max_models_per_step, 1)?;
        at_least("refine_interval", self.refine_interval, 1)?;
        at_least("history_limit", self.history_limit, 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_fields_are_named() {
        assert!(LearnConfig::default().validate().is_ok());
        assert!(ReachConfig::default().validate().is_ok());
        assert!(AdaptConfig::default().validate().is_ok());
        let bad = LearnConfig {
            sigma_pos_m: f64::NAN,
            ..LearnConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(LearnError::InvalidConfig {
                field: "sigma_pos_m",
                ..
            })
        ));
        let bad = LearnConfig {
            max_complexity: 9,
            ..LearnConfig::default()
        };
        assert!(bad.validate().is_err());
    }
}
