//! Observation model (eq. 4.13-4.15): Gaussian noise on position and orientation mixed with
//! uniform outliers; the outlier ratio γ is estimated by EM and scored with the prior
//! p(γ) ∝ exp(−w·γ), once per track.

/// The 99.7 % quantile of χ² with 3 (position only) or 6 (full pose) degrees of freedom: the
/// squared Mahalanobis radius within which the Gaussian expects its observations.
const CHI2_997_DOF3: f64 = 14.16;
const CHI2_997_DOF6: f64 = 20.06;

/// Volume (m³) over which outlier positions are uniform (eq. 4.13): a mechanism's
/// surroundings, such as a cabinet's front or a door's swing, seen by the robot.
const OUTLIER_VOLUME_M3: f64 = 1.0;
/// Volume of SO(3) in rotation-vector coordinates (the Haar measure normalised to agree with
/// them at the identity, where the orientation noise's density is written): outlier
/// orientations are uniform over it.
const SO3_VOLUME: f64 = 8.0 * std::f64::consts::PI * std::f64::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    pub sigma_pos_m: f64,
    pub sigma_orient_rad: f64,
    /// Whether orientation is observed (full poses) or not (position-only tracks).
    pub with_rotation: bool,
}

impl NoiseModel {
    pub fn new(sigma_pos_m: f64, sigma_orient_rad: f64, with_rotation: bool) -> Self {
        Self {
            sigma_pos_m,
            sigma_orient_rad,
            with_rotation,
        }
    }

    /// Number of observed components per observation (3 or 6).
    pub fn dims(&self) -> usize {
        if self.with_rotation { 6 } else { 3 }
    }

    fn log_norm(&self) -> f64 {
        let tau = std::f64::consts::TAU;
        let mut l = -1.5 * (tau * self.sigma_pos_m * self.sigma_pos_m).ln();
        if self.with_rotation {
            l += -1.5 * (tau * self.sigma_orient_rad * self.sigma_orient_rad).ln();
        }
        l
    }

    /// The largest log-likelihood one observation can have (a zero residual, no outliers):
    /// the mixture and the γ prior only lower it.
    pub fn peak_ll(&self) -> f64 {
        self.log_norm()
    }

    /// Squared Mahalanobis distance of a residual.
    fn mahalanobis2(&self, e_pos_m: f64, e_rot_rad: f64) -> f64 {
        let mut m = (e_pos_m / self.sigma_pos_m).powi(2);
        if self.with_rotation {
            m += (e_rot_rad / self.sigma_orient_rad).powi(2);
        }
        m
    }

    /// log p(z | v = 0), the uniform outlier density: uniform over [`OUTLIER_VOLUME_M3`] (and
    /// SO(3) for full poses), but never above the inlier density at the 99.7 % radius, so
    /// that an observation the Gaussian expects is never better explained as an outlier (at
    /// several centimetres of noise the volume holds few noise ellipsoids).
    ///
    /// The density must be that of real outliers: tied to σ alone, at the 99.7 % radius, an
    /// outlier cost only ~7 nats more than a perfect inlier, less than a moving link's
    /// configuration prior (log n) and residuals, so a rigid link calling the whole track
    /// outliers came within a few nats of a drawer's line or a garage door's GP.
    pub fn outlier_ll(&self) -> f64 {
        let mut uniform = -OUTLIER_VOLUME_M3.ln();
        if self.with_rotation {
            uniform -= SO3_VOLUME.ln();
        }
        uniform.min(self.log_norm() - 0.5 * self.inlier_radius2())
    }

    /// log p(z | inlier, zero residual) − log p(z | outlier): half the squared Mahalanobis
    /// radius beyond which an observation is more likely an outlier.
    fn outlier_gap(&self) -> f64 {
        self.log_norm() - self.outlier_ll()
    }

    /// Squared Mahalanobis radius within which the Gaussian expects its observations (99.7 %).
    pub fn inlier_radius2(&self) -> f64 {
        if self.with_rotation {
            CHI2_997_DOF6
        } else {
            CHI2_997_DOF3
        }
    }

    /// log p(z | inlier) − log p(z | outlier) for one residual: the per-observation evidence
    /// for "inlier".
    pub fn log_ratio(&self, e_pos_m: f64, e_rot_rad: f64) -> f64 {
        self.outlier_gap() - 0.5 * self.mahalanobis2(e_pos_m, e_rot_rad)
    }
}

fn log_add_exp(a: f64, b: f64) -> f64 {
    if a == f64::NEG_INFINITY {
        return b;
    }
    if b == f64::NEG_INFINITY {
        return a;
    }
    let m = a.max(b);
    m + ((a - m).exp() + (b - m).exp()).ln()
}

/// Σ log((1−γ)·p_in + γ·p_out) given the per-observation log ratios `a = log p_in − log p_out`.
pub fn mixture_ll(log_ratios: &[f64], outlier_ll: f64, gamma: f64) -> f64 {
    let s = if gamma <= 0.0 {
        log_ratios.iter().sum()
    } else if gamma >= 1.0 {
        0.0
    } else {
        let (lg, l1g) = (gamma.ln(), (1.0 - gamma).ln());
        // log(γ + (1−γ)·e^a): one exp and one log per observation; a ≤ χ²/2 for real
        // residuals, the guarded branch is for callers passing anything else.
        log_ratios
            .iter()
            .map(|&a| {
                if a < 30.0 {
                    (gamma + (1.0 - gamma) * a.exp()).ln()
                } else {
                    log_add_exp(lg, l1g + a)
                }
            })
            .sum()
    };
    s + outlier_ll * log_ratios.len() as f64
}

/// [`mixture_ll`] from the likelihood ratios e^a that [`em_outlier_ratio_with`] leaves in its
/// buffer: one log per observation and no exp.
pub fn mixture_ll_from_ratios(ratios: &[f64], outlier_ll: f64, gamma: f64) -> f64 {
    let s: f64 = if gamma >= 1.0 {
        0.0
    } else {
        let g = gamma.max(0.0);
        ratios.iter().map(|&e| (g + (1.0 - g) * e).ln()).sum()
    };
    s + outlier_ll * ratios.len() as f64
}

/// An upper bound on the data log-likelihood `mixture_ll(a, o, γ) − w·γ` over every
/// γ ∈ [0, 1] that `n = ratios.len() + unseen` observations can reach, given the likelihood
/// ratios e^a of those seen so far and the largest log ratio `a_max` any other can have (a
/// perfect fit). Each term log(γ + (1−γ)·e^a) is concave in γ and so is the sum; its maximum is
/// bracketed by bisection on the derivative and bounded by the tangent at the bracket's left
/// end, so the bound holds however the rest of the observations turn out.
pub fn mixture_ll_upper_bound(
    ratios: &[f64],
    unseen: usize,
    a_max: f64,
    outlier_ll: f64,
    w: f64,
) -> f64 {
    let n = (ratios.len() + unseen) as f64;
    let (e_max, r) = (a_max.min(700.0).exp(), unseen as f64);
    let value = |g: f64| {
        ratios
            .iter()
            .map(|&e| (g + (1.0 - g) * e).ln())
            .sum::<f64>()
            + r * (g + (1.0 - g) * e_max).ln()
            - gamma_log_prior_cost(w, g)
    };
    let slope = |g: f64| {
        ratios
            .iter()
            .map(|&e| (1.0 - e) / (g + (1.0 - g) * e))
            .sum::<f64>()
            + r * (1.0 - e_max) / (g + (1.0 - g) * e_max)
            - w
    };
    let base = outlier_ll * n;
    if slope(0.0) <= 0.0 {
        return base + value(0.0);
    }
    if slope(1.0) >= 0.0 {
        return base + value(1.0);
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if slope(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    base + value(lo) + slope(lo) * (hi - lo)
}

/// −log p(γ) (up to a constant) of the outlier ratio γ of one track: w·γ.
///
/// The prior is on the ratio, one parameter of the track, so it enters the track's likelihood
/// once. Applied to every observation (p(γ)ⁿ, w·γ·n, as the original stack did), it made each
/// observation called an outlier cost w ≈ 92 nats on top of the mixture: a bend of the model
/// through one outlier then outweighed any BIC penalty for the parameters that bend it, so
/// the models with more freedom won on outliers alone (a 5 m hinge through a drawer's stray
/// point, a circle through a fixed part and two detections elsewhere, a GP through the run of
/// a slipped hook). With the prior once, an outlier costs what the mixture says it does,
/// −log γ plus the gap to the inlier density, and the prior only breaks near-ties towards
/// fewer outliers.
pub fn gamma_log_prior_cost(w: f64, gamma: f64) -> f64 {
    w * gamma
}

/// Posterior probability that each observation is an outlier.
pub fn outlier_responsibility(a: f64, gamma: f64) -> f64 {
    if gamma <= 0.0 {
        return 0.0;
    }
    if gamma >= 1.0 {
        return 1.0;
    }
    // γ / (γ + (1−γ)·e^a), written to avoid overflow.
    let x = ((1.0 - gamma) / gamma).ln() + a;
    if x > 40.0 { 0.0 } else { 1.0 / (1.0 + x.exp()) }
}

/// Maximum-likelihood γ by EM (the prior is applied to the score, as in the original stack,
/// so the estimate tracks the true ratio).
pub fn em_outlier_ratio(log_ratios: &[f64], gamma0: f64, max_iter: usize) -> f64 {
    let mut ratios = Vec::new();
    em_outlier_ratio_with(log_ratios, gamma0, max_iter, &mut ratios)
}

/// [`em_outlier_ratio`] with a caller-owned buffer for the likelihood ratios e^a: each
/// iteration then costs one division per observation instead of an exp and a log.
pub fn em_outlier_ratio_with(
    log_ratios: &[f64],
    gamma0: f64,
    max_iter: usize,
    ratios: &mut Vec<f64>,
) -> f64 {
    if log_ratios.is_empty() {
        return 0.0;
    }
    ratios.clear();
    // e^a saturates harmlessly: a ≥ 700 makes the responsibility 0 either way.
    ratios.extend(log_ratios.iter().map(|&a| a.min(700.0).exp()));
    let n = log_ratios.len() as f64;
    let mut gamma = gamma0.clamp(1e-3, 1.0 - 1e-3);
    for _ in 0..max_iter {
        // Responsibility γ / (γ + (1−γ)·e^a).
        let g = ratios
            .iter()
            .map(|&e| gamma / (gamma + (1.0 - gamma) * e))
            .sum::<f64>()
            / n;
        let done = (g - gamma).abs() < 1e-4;
        gamma = g;
        if done {
            break;
        }
    }
    gamma
}

/// Data log-likelihood of one model on one track: mixture likelihood, outlier prior and
/// the configuration prior of the inliers (`crate::evaluate`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    pub gamma: f64,
    /// Σ log p(z | Δ̂, γ) − w·γ (without the configuration prior): used for clustering.
    pub data_ll: f64,
    /// `data_ll` with the configuration prior: the log-likelihood in the BIC (eq. 4.31-4.34).
    pub log_likelihood: f64,
}

/// The [`Score`] of log ratios at outlier ratio `gamma`, with `config_ll` the log of the
/// configuration prior (0 for a rigid link, or where only the data likelihood matters).
pub fn score(log_ratios: &[f64], noise: &NoiseModel, config_ll: f64, w: f64, gamma: f64) -> Score {
    let data_ll =
        mixture_ll(log_ratios, noise.outlier_ll(), gamma) - gamma_log_prior_cost(w, gamma);
    Score {
        gamma,
        data_ll,
        log_likelihood: data_ll + config_ll,
    }
}

pub fn bic(log_likelihood: f64, params: usize, n: usize) -> f64 {
    -2.0 * log_likelihood + params as f64 * (n.max(1) as f64).ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn em_recovers_outlier_fraction_of_separated_mixture() {
        // 70 clear inliers (a = +7), 30 clear outliers (a = -50).
        let mut a = vec![7.0; 70];
        a.extend(std::iter::repeat_n(-50.0, 30));
        let g = em_outlier_ratio(&a, 0.5, 100);
        assert!((g - 0.3).abs() < 0.01, "{g}");
    }

    /// The bound is never below the likelihood at any γ, whatever the unseen observations
    /// are, and it is tight once every observation has been seen.
    #[test]
    fn mixture_upper_bound_holds_and_is_tight() {
        let noise = NoiseModel::new(0.01, 0.1, true);
        let (o, w) = (noise.outlier_ll(), 92.0);
        let a_max = noise.log_ratio(0.0, 0.0);
        let all: Vec<f64> = (0..60)
            .map(|k| match k % 5 {
                0 => -300.0 + k as f64,
                1 => a_max - 0.3 * k as f64,
                _ => a_max - 0.05 * k as f64,
            })
            .collect();
        let exact = |a: &[f64]| {
            (0..=20_000)
                .map(|i| {
                    let g = i as f64 / 20_000.0;
                    mixture_ll(a, o, g) - gamma_log_prior_cost(w, g)
                })
                .fold(f64::NEG_INFINITY, f64::max)
        };
        for seen in [0, 1, 7, 30, 59, 60] {
            let ratios: Vec<f64> = all[..seen].iter().map(|a| a.exp()).collect();
            let bound = mixture_ll_upper_bound(&ratios, all.len() - seen, a_max, o, w);
            // The unseen ones as bad as in `all`, or perfect: the bound covers both.
            let mut perfect = all[..seen].to_vec();
            perfect.resize(all.len(), a_max);
            for a in [&all, &perfect] {
                assert!(
                    bound >= exact(a) - 1e-9,
                    "seen {seen}: {bound} < {}",
                    exact(a)
                );
            }
            if seen == all.len() {
                assert!(bound - exact(&all) < 1e-3, "{bound} vs {}", exact(&all));
            }
        }
    }

    #[test]
    fn mixture_is_between_pure_components() {
        let noise = NoiseModel::new(0.01, 0.1, false);
        let a = [noise.log_ratio(0.0, 0.0)];
        let l = mixture_ll(&a, noise.outlier_ll(), 0.5);
        // The inlier density at a zero residual is the peak.
        assert!(l < noise.peak_ll() && l > noise.outlier_ll());
    }
}
