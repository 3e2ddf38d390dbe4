//! The time-indexed constraint model of sec. 8.1.1 (eq. 8.10-8.16): for every step of the
//! common time base, a Gaussian over each constraint — object constraints r_i (position of
//! object i relative to the end effector) and joint constraints r̃ (joint angles) — estimated
//! from the aligned demonstrations with a Parzen window in time.
//!
//! Weights (eq. 8.10-8.12): sample (t′, g) counts for step t with
//! `w = K((t′ − t)/h) / η`, `K(d) = exp(−d²/2)`, η normalising over all demonstrations g and
//! samples t′. The mean is eq. 8.13/8.15. Covariances are diagonal, as in the thesis's
//! experiments (sec. 8.2: more robust with few demonstrations).
//!
//! Two readings of the covariance are offered ([`SpreadEstimator`]). Eq. 8.14 taken
//! literally pools all samples in the window around the window mean, so it also measures how
//! far the demonstrations *move* within ±h — a fast but perfectly repeated motion looks
//! "unimportant". The default instead smooths, with the same weights, the spread *across
//! demonstrations* at each sample, which is what the thesis says the variance is for ("how
//! accurately the demonstrator enforced a particular constraint"): identical demonstrations
//! give exactly zero variance.

use std::ops::Range;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::demonstration::{Demonstration, check_columns, same_time_base};
use crate::error::{Result, TeachError, non_negative, positive};
use crate::reproduce::Gaussian;

/// What a constraint's dimensions mean; reproduction treats the two kinds differently
/// (object constraints go through the Jacobian, joint constraints do not).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ConstraintKind {
    /// r_i = x_i − x_E, object position relative to the end effector (eq. 8.6), metres.
    ObjectRelative,
    /// r̃ = q, joint angles of the demonstrator (eq. 8.8), radians.
    Joint,
}

/// One constraint: which columns of the (aligned) demonstrations carry it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintSpec {
    pub name: String,
    pub kind: ConstraintKind,
    pub columns: Range<usize>,
}

/// How the per-step variance is computed; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SpreadEstimator {
    /// Parzen-smoothed unbiased variance across demonstrations at each sample. Needs ≥ 2
    /// demonstrations.
    AcrossDemonstrations,
    /// Eq. 8.14 literally: weighted variance of all window samples around the window mean,
    /// with the unbiased weighted correction 1/(1 − Σw²).
    ParzenWindow,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConstraintConfig {
    /// Parzen window size h (eq. 8.10); the thesis found 0.2 s empirically.
    pub window_s: f64,
    pub estimator: SpreadEstimator,
}

impl Default for ConstraintConfig {
    fn default() -> Self {
        Self {
            window_s: 0.2,
            estimator: SpreadEstimator::AcrossDemonstrations,
        }
    }
}

impl ConstraintConfig {
    pub fn validate(&self) -> Result<()> {
        positive("window_s", self.window_s)
    }
}

/// The learned Gaussians of one constraint, one row per step of the common time base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintModel {
    pub name: String,
    pub kind: ConstraintKind,
    pub time_s: Vec<f64>,
    /// μ^t (eq. 8.13 / 8.15), one row per step.
    pub mean: DMatrix<f64>,
    /// Diagonal of Σ^t (eq. 8.14 / 8.16), one row per step, in squared signal units.
    pub variance: DMatrix<f64>,
}

impl ConstraintModel {
    pub fn dim(&self) -> usize {
        self.mean.ncols()
    }

    /// Mean over dimensions of the variance at each step.
    pub fn mean_variance(&self) -> Vec<f64> {
        self.variance.row_iter().map(|r| r.mean()).collect()
    }

    /// How strongly the constraint was enforced at each step: the precision
    /// `1 / (mean variance + variance_floor)`. Low variance = important. The floor (in
    /// squared signal units, e.g. the tracker's noise variance) keeps perfectly repeated
    /// steps finite.
    pub fn relevance(&self, variance_floor: f64) -> Result<Vec<f64>> {
        positive("variance_floor", variance_floor)?;
        Ok(self
            .mean_variance()
            .into_iter()
            .map(|v| 1.0 / (v + variance_floor))
            .collect())
    }

    /// [`ConstraintModel::relevance`] scaled so that the most relevant step is 1.
    pub fn normalized_relevance(&self, variance_floor: f64) -> Result<Vec<f64>> {
        let r = self.relevance(variance_floor)?;
        let max = r.iter().copied().fold(0.0, f64::max);
        Ok(r.into_iter().map(|v| v / max).collect())
    }

    /// The Gaussian at `t_s` (linear interpolation between steps, clamped at the ends),
    /// with `variance_floor` added to the diagonal so that it is invertible.
    pub fn gaussian_at(&self, t_s: f64, variance_floor: f64) -> Result<Gaussian> {
        non_negative("variance_floor", variance_floor)?;
        let interp = |m: &DMatrix<f64>| -> Result<DVector<f64>> {
            Ok(Demonstration::new(self.time_s.clone(), m.clone())?.interpolate(t_s))
        };
        let mean = interp(&self.mean)?;
        let var = interp(&self.variance)?.add_scalar(variance_floor);
        Gaussian::new(mean, DMatrix::from_diagonal(&var))
    }
}

/// All constraints of one task on the common time base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskModel {
    pub time_s: Vec<f64>,
    pub demonstrations: usize,
    pub constraints: Vec<ConstraintModel>,
}

impl TaskModel {
    pub fn constraint(&self, name: &str) -> Option<&ConstraintModel> {
        self.constraints.iter().find(|c| c.name == name)
    }
}

/// Fits one constraint from demonstrations already aligned on one time base.
pub fn fit_constraint(
    aligned: &[Demonstration],
    spec: &ConstraintSpec,
    config: &ConstraintConfig,
) -> Result<ConstraintModel> {
    config.validate()?;
    let first = aligned.first().ok_or(TeachError::TooFew {
        what: "aligned demonstrations",
        count: 0,
        min: 1,
    })?;
    let g = aligned.len();
    if config.estimator == SpreadEstimator::AcrossDemonstrations && g < 2 {
        return Err(TeachError::TooFew {
            what: "demonstrations for the across-demonstration spread",
            count: g,
            min: 2,
        });
    }
    for demo in aligned {
        same_time_base(first.time_s(), demo.time_s())?;
        check_columns(&spec.columns, demo.dim())?;
    }
    let time_s = first.time_s();
    let n = time_s.len();
    let cols = spec.columns.clone();
    let k = cols.end - cols.start;
    let gf = g as f64;

    // Per sample t′: mean over demonstrations, and (for the default estimator) the
    // unbiased variance across them.
    let mut demo_mean = DMatrix::<f64>::zeros(n, k);
    let mut demo_var = DMatrix::<f64>::zeros(n, k);
    for tp in 0..n {
        for (c, col) in cols.clone().enumerate() {
            // Shifted by the first demonstration: exact (zero spread) for identical
            // demonstrations and free of cancellation for large offsets.
            let x0 = first.values()[(tp, col)];
            let dev: Vec<f64> = aligned.iter().map(|d| d.values()[(tp, col)] - x0).collect();
            let dm = dev.iter().sum::<f64>() / gf;
            demo_mean[(tp, c)] = x0 + dm;
            if g > 1 {
                demo_var[(tp, c)] = dev.iter().map(|e| (e - dm).powi(2)).sum::<f64>() / (gf - 1.0);
            }
        }
    }

    let h = config.window_s;
    let mut mean = DMatrix::<f64>::zeros(n, k);
    let mut variance = DMatrix::<f64>::zeros(n, k);
    let mut kernel = vec![0.0; n];
    for t in 0..n {
        // Weights are equal across demonstrations on a shared time base, so η = G·Σ_t′ K
        // and each (t′, g) weight is K(t′)/η.
        for (tp, w) in kernel.iter_mut().enumerate() {
            let d = (time_s[tp] - time_s[t]) / h;
            *w = (-0.5 * d * d).exp();
        }
        let sum_k: f64 = kernel.iter().sum();
        for c in 0..k {
            let mu: f64 = (0..n)
                .map(|tp| kernel[tp] * demo_mean[(tp, c)])
                .sum::<f64>()
                / sum_k;
            mean[(t, c)] = mu;
            variance[(t, c)] = match config.estimator {
                SpreadEstimator::AcrossDemonstrations => {
                    (0..n).map(|tp| kernel[tp] * demo_var[(tp, c)]).sum::<f64>() / sum_k
                }
                SpreadEstimator::ParzenWindow => {
                    let col = cols.start + c;
                    let mut weighted = 0.0;
                    for (tp, k_tp) in kernel.iter().enumerate() {
                        let w = k_tp / (sum_k * gf);
                        weighted += aligned
                            .iter()
                            .map(|d| w * (d.values()[(tp, col)] - mu).powi(2))
                            .sum::<f64>();
                    }
                    let sum_w2: f64 = kernel
                        .iter()
                        .map(|w| (w / (sum_k * gf)).powi(2))
                        .sum::<f64>()
                        * gf;
                    // Σw² = 1 only for a single sample in total, excluded by MIN_SAMPLES.
                    weighted / (1.0 - sum_w2)
                }
            };
        }
    }
    Ok(ConstraintModel {
        name: spec.name.clone(),
        kind: spec.kind,
        time_s: time_s.to_vec(),
        mean,
        variance,
    })
}

/// Fits every constraint of a task.
pub fn fit_task_model(
    aligned: &[Demonstration],
    specs: &[ConstraintSpec],
    config: &ConstraintConfig,
) -> Result<TaskModel> {
    let constraints = specs
        .iter()
        .map(|spec| fit_constraint(aligned, spec, config))
        .collect::<Result<Vec<_>>>()?;
    Ok(TaskModel {
        time_s: aligned
            .first()
            .map(|d| d.time_s().to_vec())
            .unwrap_or_default(),
        demonstrations: aligned.len(),
        constraints,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn times(n: usize) -> Vec<f64> {
        (0..n).map(|k| 0.05 * k as f64).collect()
    }

    fn demo(f: impl Fn(f64) -> Vec<f64>, n: usize) -> Demonstration {
        let t = times(n);
        Demonstration::from_rows(t.clone(), &t.iter().map(|&t| f(t)).collect::<Vec<_>>()).unwrap()
    }

    fn spec(columns: Range<usize>) -> ConstraintSpec {
        ConstraintSpec {
            name: "c".into(),
            kind: ConstraintKind::ObjectRelative,
            columns,
        }
    }

    #[test]
    fn identical_demonstrations_have_zero_variance() {
        let d = demo(|t| vec![t.sin(), 2.0 * t], 200);
        let m = fit_constraint(
            &[d.clone(), d.clone(), d],
            &spec(0..2),
            &ConstraintConfig::default(),
        )
        .unwrap();
        assert!(m.variance.iter().all(|&v| v == 0.0));
        // The mean is the Parzen-smoothed signal: exact for a straight line away from the
        // ends, where the window is symmetric.
        for t in 40..160 {
            assert!((m.mean[(t, 1)] - 2.0 * 0.05 * t as f64).abs() < 1e-9);
        }
    }

    #[test]
    fn across_demonstration_variance_of_offset_copies() {
        // Offsets −a, 0, +a around one signal: unbiased variance (a² + 0 + a²)/2 = a² at
        // every sample, so any smoothing of it is a² too.
        let a = 0.1;
        let demos: Vec<_> = [-a, 0.0, a]
            .into_iter()
            .map(|o| demo(move |t| vec![(3.0 * t).cos() + o], 30))
            .collect();
        let m = fit_constraint(&demos, &spec(0..1), &ConstraintConfig::default()).unwrap();
        for t in 0..30 {
            assert!((m.variance[(t, 0)] - a * a).abs() < 1e-12);
        }
        assert!(
            m.relevance(1e-6)
                .unwrap()
                .iter()
                .all(|r| (r - 1.0 / (a * a + 1e-6)).abs() < 1e-6)
        );
    }

    #[test]
    fn parzen_window_estimator_matches_eq_8_14_by_hand() {
        let demos = [
            demo(|t| vec![t * t, 1.0], 12),
            demo(|t| vec![1.0 - t, 1.0], 12),
        ];
        let cfg = ConstraintConfig {
            window_s: 0.2,
            estimator: SpreadEstimator::ParzenWindow,
        };
        let m = fit_constraint(&demos, &spec(0..2), &cfg).unwrap();
        let t = times(12);
        let step = 4;
        let mut w = Vec::new();
        let mut x = Vec::new();
        for d in &demos {
            for tp in 0..12 {
                let dist = (t[tp] - t[step]) / 0.2;
                w.push((-0.5 * dist * dist).exp());
                x.push(d.values()[(tp, 0)]);
            }
        }
        let eta: f64 = w.iter().sum();
        let w: Vec<f64> = w.iter().map(|v| v / eta).collect();
        let mu: f64 = w.iter().zip(&x).map(|(w, x)| w * x).sum();
        let s2: f64 = w.iter().map(|w| w * w).sum();
        let var = w
            .iter()
            .zip(&x)
            .map(|(w, x)| w * (x - mu).powi(2))
            .sum::<f64>()
            / (1.0 - s2);
        assert!((m.mean[(step, 0)] - mu).abs() < 1e-12);
        assert!((m.variance[(step, 0)] - var).abs() < 1e-12);
        // A constant dimension has no spread under either reading.
        assert!(m.variance.column(1).iter().all(|v| v.abs() < 1e-24));
    }

    #[test]
    fn input_errors() {
        let d = demo(|t| vec![t], 10);
        let cfg = ConstraintConfig::default();
        assert!(matches!(
            fit_constraint(std::slice::from_ref(&d), &spec(0..1), &cfg),
            Err(TeachError::TooFew { .. })
        ));
        assert!(matches!(
            fit_constraint(&[d.clone(), d.clone()], &spec(0..2), &cfg),
            Err(TeachError::ColumnsOutOfRange { .. })
        ));
        let other = demo(|t| vec![t], 11);
        assert!(fit_constraint(&[d.clone(), other], &spec(0..1), &cfg).is_err());
        let bad = ConstraintConfig {
            window_s: -1.0,
            ..cfg
        };
        assert!(fit_constraint(&[d.clone(), d], &spec(0..1), &bad).is_err());
    }

    #[test]
    fn gaussian_at_interpolates_and_floors() {
        let demos: Vec<_> = [0.0, 0.2]
            .into_iter()
            .map(|o| demo(move |t| vec![t + o], 20))
            .collect();
        let m = fit_constraint(&demos, &spec(0..1), &ConstraintConfig::default()).unwrap();
        let g = m.gaussian_at(0.5, 1e-4).unwrap();
        assert!((g.cov[(0, 0)] - (0.02 + 1e-4)).abs() < 1e-12);
        assert!((g.mean[0] - m.mean[(10, 0)]).abs() < 1e-12);
    }
}
