//! The baseline a user would otherwise pick: a task-parameterized Gaussian mixture model
//! (TP-GMM, Calinon 2016) with Gaussian mixture regression (GMR), translation-only frames.
//!
//! Why it is here: the thesis's method learns one time-indexed Gaussian per constraint and
//! multiplies them at reproduction; TP-GMM instead fits K Gaussians over [t, x − b_j] jointly
//! in every task frame j (shared responsibilities: a data point's likelihood is the product of
//! its frames' likelihoods), then at reproduction regresses x on t in each frame, moves each
//! frame's Gaussian to the frame's new origin and multiplies them. Both end in a product of
//! Gaussians per time step, so the two can be compared on the same recordings.
//!
//! Each object's position is a frame (a pure translation, fixed per demonstration). Positions
//! are 3-D; planar data is used with z = 0 (the regularisation keeps that direction
//! invertible). EM starts from an equal split of the time range (deterministic).

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Result, TeachError, positive};

/// Per-frame data dimension: time plus a 3-D position.
const FRAME_DIM: usize = 4;

/// Settings of [`fit_tpgmm`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TpGmmConfig {
    /// Number of Gaussians K.
    pub components: usize,
    /// Most EM iterations; EM stops earlier once the mean log-likelihood per point improves
    /// by less than 1e-9.
    pub iterations: usize,
    /// Added to every covariance diagonal (s² and m²) after each M step.
    pub reg: f64,
}

impl Default for TpGmmConfig {
    fn default() -> Self {
        Self {
            components: 5,
            iterations: 100,
            reg: 1e-6,
        }
    }
}

impl TpGmmConfig {
    pub fn validate(&self) -> Result<()> {
        if self.components == 0 {
            return Err(TeachError::TooFew {
                what: "TP-GMM components",
                count: 0,
                min: 1,
            });
        }
        if self.iterations == 0 {
            return Err(TeachError::TooFew {
                what: "TP-GMM iterations",
                count: 0,
                min: 1,
            });
        }
        positive("reg", self.reg)
    }
}

/// A task frame: translation only.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    pub origin_m: [f64; 3],
}

/// A fitted TP-GMM: per component k a prior and, per frame j, a Gaussian over
/// [t (s), x − b_j (m)].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TpGmm {
    pub priors: Vec<f64>,
    /// `means[k][j]`, 4 entries: t, x, y, z.
    pub means: Vec<Vec<DVector<f64>>>,
    /// `covariances[k][j]`, 4×4.
    pub covariances: Vec<Vec<DMatrix<f64>>>,
    /// Mean log-likelihood per data point after the last EM iteration.
    pub log_likelihood: f64,
    /// EM iterations run.
    pub iterations: usize,
}

/// One demonstration: time stamps (s), hand positions (m), one frame per task frame.
pub type TpGmmDemo = (Vec<f64>, Vec<[f64; 3]>, Vec<Frame>);

/// log N(x | μ, Σ) from a Cholesky factor.
fn log_normal(
    x: &DVector<f64>,
    mean: &DVector<f64>,
    chol: &nalgebra::Cholesky<f64, nalgebra::Dyn>,
) -> f64 {
    let d = x - mean;
    let maha = d.dot(&chol.solve(&d));
    let log_det: f64 = chol.l().diagonal().iter().map(|v| 2.0 * v.ln()).sum();
    -0.5 * (maha + log_det + d.len() as f64 * (std::f64::consts::TAU).ln())
}

fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

fn cholesky(m: &DMatrix<f64>) -> Result<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
    m.clone().cholesky().ok_or(TeachError::NotPositiveDefinite {
        what: "TP-GMM component covariance",
    })
}

/// Fits a TP-GMM by EM on the demonstrations' points [t, x − b_j] in every frame j.
pub fn fit_tpgmm(demos: &[TpGmmDemo], config: &TpGmmConfig) -> Result<TpGmm> {
    config.validate()?;
    let first = demos.first().ok_or(TeachError::TooFew {
        what: "TP-GMM demonstrations",
        count: 0,
        min: 1,
    })?;
    let frames = first.2.len();
    if frames == 0 {
        return Err(TeachError::TooFew {
            what: "task frames",
            count: 0,
            min: 1,
        });
    }
    // data[j][n]: point n in frame j.
    let mut data: Vec<Vec<DVector<f64>>> = vec![Vec::new(); frames];
    for (time_s, hand, fr) in demos {
        if fr.len() != frames {
            return Err(TeachError::DimensionMismatch {
                what: "frames per demonstration",
                expected: frames,
                got: fr.len(),
            });
        }
        if hand.len() != time_s.len() {
            return Err(TeachError::DimensionMismatch {
                what: "hand positions vs time stamps",
                expected: time_s.len(),
                got: hand.len(),
            });
        }
        for (i, (&t, x)) in time_s.iter().zip(hand).enumerate() {
            if !t.is_finite() {
                return Err(TeachError::NonFiniteTime { index: i, t_s: t });
            }
            for (j, f) in fr.iter().enumerate() {
                let mut p = DVector::zeros(FRAME_DIM);
                p[0] = t;
                for d in 0..3 {
                    let v = x[d] - f.origin_m[d];
                    if !v.is_finite() {
                        return Err(TeachError::NonFiniteValue {
                            what: "hand position relative to a frame",
                            index: i,
                            dim: d,
                            value: v,
                        });
                    }
                    p[d + 1] = v;
                }
                data[j].push(p);
            }
        }
    }
    let n = data[0].len();
    let k_count = config.components;
    if n < k_count {
        return Err(TeachError::TooFewSamples {
            what: "TP-GMM data",
            samples: n,
            min: k_count,
        });
    }

    // Initial responsibilities: equal split of the time range.
    let (t_min, t_max) = data[0]
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p[0]), hi.max(p[0]))
        });
    let span = (t_max - t_min).max(f64::MIN_POSITIVE);
    let mut resp = DMatrix::<f64>::zeros(n, k_count);
    for (i, p) in data[0].iter().enumerate() {
        let k = (((p[0] - t_min) / span) * k_count as f64).floor() as usize;
        resp[(i, k.min(k_count - 1))] = 1.0;
    }

    let mut model = TpGmm {
        priors: vec![0.0; k_count],
        means: vec![vec![DVector::zeros(FRAME_DIM); frames]; k_count],
        covariances: vec![vec![DMatrix::zeros(FRAME_DIM, FRAME_DIM); frames]; k_count],
        log_likelihood: f64::NEG_INFINITY,
        iterations: 0,
    };
    let mut previous = f64::NEG_INFINITY;
    for iteration in 1..=config.iterations {
        // M step.
        for k in 0..k_count {
            let weight: f64 = resp.column(k).sum();
            let weight = weight.max(1e-12);
            model.priors[k] = weight / n as f64;
            for (j, points) in data.iter().enumerate() {
                let mut mean = DVector::zeros(FRAME_DIM);
                for (i, p) in points.iter().enumerate() {
                    mean += p * resp[(i, k)];
                }
                mean /= weight;
                let mut cov = DMatrix::zeros(FRAME_DIM, FRAME_DIM);
                for (i, p) in points.iter().enumerate() {
                    let d = p - &mean;
                    cov += &d * d.transpose() * resp[(i, k)];
                }
                cov /= weight;
                cov += DMatrix::identity(FRAME_DIM, FRAME_DIM) * config.reg;
                model.means[k][j] = mean;
                model.covariances[k][j] = (&cov + cov.transpose()) * 0.5;
            }
        }
        // E step.
        let chols = model
            .covariances
            .iter()
            .map(|per_frame| per_frame.iter().map(cholesky).collect::<Result<Vec<_>>>())
            .collect::<Result<Vec<_>>>()?;
        let mut total = 0.0;
        let mut logs = vec![0.0; k_count];
        for i in 0..n {
            for k in 0..k_count {
                logs[k] = model.priors[k].ln()
                    + (0..frames)
                        .map(|j| log_normal(&data[j][i], &model.means[k][j], &chols[k][j]))
                        .sum::<f64>();
            }
            let norm = log_sum_exp(&logs);
            total += norm;
            for k in 0..k_count {
                resp[(i, k)] = (logs[k] - norm).exp();
            }
        }
        model.log_likelihood = total / n as f64;
        model.iterations = iteration;
        if !model.log_likelihood.is_finite() {
            return Err(TeachError::TpGmm {
                reason: "EM log-likelihood is not finite (increase reg)",
            });
        }
        if (model.log_likelihood - previous).abs() < 1e-9 {
            break;
        }
        previous = model.log_likelihood;
    }
    Ok(model)
}

impl TpGmm {
    pub fn frames(&self) -> usize {
        self.means.first().map_or(0, Vec::len)
    }

    pub fn components(&self) -> usize {
        self.priors.len()
    }

    /// GMR of x on t in frame `j`: mean (frame coordinates) and covariance.
    fn gmr(&self, j: usize, t: f64) -> Result<(Vector3<f64>, Matrix3<f64>)> {
        let k_count = self.components();
        let mut log_h = vec![0.0; k_count];
        let mut cond = Vec::with_capacity(k_count);
        for (k, log_hk) in log_h.iter_mut().enumerate() {
            let mu = &self.means[k][j];
            let s = &self.covariances[k][j];
            let var_t = s[(0, 0)];
            let d = t - mu[0];
            *log_hk = self.priors[k].ln()
                - 0.5 * (d * d / var_t + var_t.ln() + std::f64::consts::TAU.ln());
            let s_xt = Vector3::new(s[(1, 0)], s[(2, 0)], s[(3, 0)]);
            let s_xx = Matrix3::from_fn(|r, c| s[(r + 1, c + 1)]);
            let mean = Vector3::new(mu[1], mu[2], mu[3]) + s_xt * (d / var_t);
            let cov = s_xx - s_xt * s_xt.transpose() / var_t;
            cond.push((mean, cov));
        }
        let norm = log_sum_exp(&log_h);
        if !norm.is_finite() {
            return Err(TeachError::TpGmm {
                reason: "time far outside every component (GMR weights vanish)",
            });
        }
        let h: Vec<f64> = log_h.iter().map(|l| (l - norm).exp()).collect();
        let mean: Vector3<f64> = cond.iter().zip(&h).map(|((m, _), w)| m * *w).sum();
        // Law of total covariance over the mixture.
        let cov: Matrix3<f64> = cond
            .iter()
            .zip(&h)
            .map(|((m, c), w)| (c + m * m.transpose()) * *w)
            .sum::<Matrix3<f64>>()
            - mean * mean.transpose();
        Ok((mean, (cov + cov.transpose()) * 0.5))
    }

    /// Reproduction for new frames: per time step, GMR in every frame, each frame's Gaussian
    /// moved to its origin, and their product.
    pub fn reproduce(&self, frames: &[Frame], time_s: &[f64]) -> Result<Vec<[f64; 3]>> {
        Ok(self
            .reproduce_with_covariance(frames, time_s)?
            .into_iter()
            .map(|(m, _)| m)
            .collect())
    }

    /// [`TpGmm::reproduce`] with the product's covariance (m²) per step.
    pub fn reproduce_with_covariance(
        &self,
        frames: &[Frame],
        time_s: &[f64],
    ) -> Result<Vec<([f64; 3], Matrix3<f64>)>> {
        if frames.len() != self.frames() {
            return Err(TeachError::DimensionMismatch {
                what: "frames for reproduction",
                expected: self.frames(),
                got: frames.len(),
            });
        }
        let mut out = Vec::with_capacity(time_s.len());
        for (i, &t) in time_s.iter().enumerate() {
            if !t.is_finite() {
                return Err(TeachError::NonFiniteTime { index: i, t_s: t });
            }
            let mut precision = Matrix3::zeros();
            let mut info = Vector3::zeros();
            for (j, f) in frames.iter().enumerate() {
                let (mean, cov) = self.gmr(j, t)?;
                let p = cov.try_inverse().ok_or(TeachError::NotPositiveDefinite {
                    what: "GMR covariance",
                })?;
                info += p * (mean + Vector3::from(f.origin_m));
                precision += p;
            }
            let cov = precision
                .try_inverse()
                .ok_or(TeachError::NotPositiveDefinite {
                    what: "product of the frames' Gaussians",
                })?;
            let m = cov * info;
            out.push(([m.x, m.y, m.z], cov));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Demonstrations from a fixed start to a goal frame placed differently each time: the
    /// end of the reproduction must follow a new goal frame.
    #[test]
    fn reproduction_follows_a_moved_goal_frame() {
        let start = [0.0, 0.0, 0.0];
        let demo = |goal: [f64; 3]| -> TpGmmDemo {
            let t: Vec<f64> = (0..=50).map(|k| k as f64 * 0.02).collect();
            let x = t
                .iter()
                .map(|&t| {
                    let s = t * t * (3.0 - 2.0 * t);
                    std::array::from_fn(|d| start[d] + (goal[d] - start[d]) * s)
                })
                .collect();
            (
                t,
                x,
                vec![Frame { origin_m: start }, Frame { origin_m: goal }],
            )
        };
        let demos = [
            demo([0.5, 0.2, 0.0]),
            demo([0.4, -0.3, 0.1]),
            demo([0.6, 0.0, -0.1]),
            demo([0.3, 0.1, 0.05]),
        ];
        let model = fit_tpgmm(&demos, &TpGmmConfig::default()).unwrap();
        assert_eq!(model.components(), 5);
        let goal = [0.45, 0.15, -0.05];
        let frames = [Frame { origin_m: start }, Frame { origin_m: goal }];
        let path = model.reproduce(&frames, &[0.0, 1.0]).unwrap();
        let err = |a: [f64; 3], b: [f64; 3]| (Vector3::from(a) - Vector3::from(b)).norm();
        assert!(err(path[0], start) < 0.01, "{:?}", path[0]);
        assert!(err(path[1], goal) < 0.01, "{:?}", path[1]);
        assert!(model.reproduce(&frames[..1], &[0.0]).is_err());
    }

    #[test]
    fn config_and_input_errors() {
        assert!(
            TpGmmConfig {
                components: 0,
                ..TpGmmConfig::default()
            }
            .validate()
            .is_err()
        );
        assert!(fit_tpgmm(&[], &TpGmmConfig::default()).is_err());
        let bad: TpGmmDemo = (
            vec![0.0, 1.0],
            vec![[0.0; 3]],
            vec![Frame { origin_m: [0.0; 3] }],
        );
        assert!(matches!(
            fit_tpgmm(&[bad], &TpGmmConfig::default()),
            Err(TeachError::DimensionMismatch { .. })
        ));
        let few: TpGmmDemo = (
            vec![0.0, 1.0],
            vec![[0.0; 3]; 2],
            vec![Frame { origin_m: [0.0; 3] }],
        );
        assert!(matches!(
            fit_tpgmm(&[few], &TpGmmConfig::default()),
            Err(TeachError::TooFewSamples { .. })
        ));
    }
}
