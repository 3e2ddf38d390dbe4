//! Kalman filtering and Rauch-Tung-Striebel smoothing of tracked positions (sec. 8.1.1: the
//! thesis tracks 3-D marker positions at 5 Hz with a Kalman filter before learning).
//!
//! Model, per axis and independent across axes (exact for isotropic noise): state
//! `[p, v]`, constant velocity driven by continuous white-noise acceleration with spectral
//! density `q`, so over a step of `dt` seconds `F = [[1, dt], [0, 1]]` and
//! `Q = q [[dt³/3, dt²/2], [dt²/2, dt]]`; measurement `z = p + noise(σ²)`.
//! Time steps may be irregular, and [`kalman_smooth_with_gaps`] skips samples whose marker
//! was not seen.
//!
//! The prior on the first state is diffuse (nothing is known before the first measurement).
//! We run the filter in information form so that this is exact rather than approximated by a
//! large initial covariance; consequently noise-free constant-velocity data are reproduced
//! exactly from the second sample on, and the smoother equals the batch least-squares
//! solution of the whole track.

use nalgebra::{DMatrix, Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::demonstration::Demonstration;
use crate::error::{Result, TeachError, positive};

/// Noise model of the tracker. Units follow the tracked signal: metres for positions (the
/// names say so), radians if joint angles are filtered.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KalmanConfig {
    /// Standard deviation of one position measurement.
    pub measurement_sigma_m: f64,
    /// Spectral density of the white-noise acceleration, (m/s²)²/Hz = m²/s³.
    pub accel_noise_density_m2_per_s3: f64,
}

impl Default for KalmanConfig {
    /// Monocular fiducial markers at arm's length are good to about a centimetre; a human
    /// hand changes velocity by about 1 m/s within a second, hence q ≈ 1 m²/s³.
    fn default() -> Self {
        Self {
            measurement_sigma_m: 0.01,
            accel_noise_density_m2_per_s3: 1.0,
        }
    }
}

impl KalmanConfig {
    pub fn validate(&self) -> Result<()> {
        positive("measurement_sigma_m", self.measurement_sigma_m)?;
        positive(
            "accel_noise_density_m2_per_s3",
            self.accel_noise_density_m2_per_s3,
        )
    }
}

/// Estimated positions and velocities, one row per sample, one column per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KalmanTrack {
    pub time_s: Vec<f64>,
    pub position: DMatrix<f64>,
    pub velocity: DMatrix<f64>,
    pub position_var: DMatrix<f64>,
    /// Infinite for the first sample of a *filtered* track: one measurement says nothing
    /// about velocity. Finite everywhere after smoothing.
    pub velocity_var: DMatrix<f64>,
}

impl KalmanTrack {
    /// The estimated positions as a demonstration on the original time base.
    pub fn positions(&self) -> Result<Demonstration> {
        Demonstration::new(self.time_s.clone(), self.position.clone())
    }
}

/// Causal estimate: each sample uses only the measurements up to it.
pub fn kalman_filter(track: &Demonstration, config: &KalmanConfig) -> Result<KalmanTrack> {
    run(track, None, config, false)
}

/// Non-causal estimate: each sample uses the whole track (use this for learning from
/// recorded demonstrations).
pub fn kalman_smooth(track: &Demonstration, config: &KalmanConfig) -> Result<KalmanTrack> {
    run(track, None, config, true)
}

/// [`kalman_smooth`] for a track with missing measurements (occluded markers, dropped
/// frames): rows of `positions` whose `observed` flag is false are ignored (they may hold
/// NaN) and their states are interpolated by the motion model. At least two samples must
/// be observed.
pub fn kalman_smooth_with_gaps(
    time_s: &[f64],
    positions: &DMatrix<f64>,
    observed: &[bool],
    config: &KalmanConfig,
) -> Result<KalmanTrack> {
    if observed.len() != positions.nrows() {
        return Err(TeachError::DimensionMismatch {
            what: "observed flags vs samples",
            expected: positions.nrows(),
            got: observed.len(),
        });
    }
    let seen = observed.iter().filter(|&&o| o).count();
    if seen < 2 {
        return Err(TeachError::TooFew {
            what: "observed samples",
            count: seen,
            min: 2,
        });
    }
    // Unobserved rows are zeroed so that the usual validation (time base, finite values)
    // applies to the observed ones only.
    let mut values = positions.clone();
    for (k, &o) in observed.iter().enumerate() {
        if !o {
            values.row_mut(k).fill(0.0);
        }
    }
    let track = Demonstration::new(time_s.to_vec(), values)?;
    run(&track, Some(observed), config, true)
}

fn transition(dt: f64) -> Matrix2<f64> {
    Matrix2::new(1.0, dt, 0.0, 1.0)
}

fn process_noise(q: f64, dt: f64) -> Matrix2<f64> {
    let dt2 = dt * dt;
    q * Matrix2::new(dt2 * dt / 3.0, dt2 / 2.0, dt2 / 2.0, dt)
}

fn inverse(m: &Matrix2<f64>, what: &'static str) -> Result<Matrix2<f64>> {
    m.try_inverse()
        .ok_or(TeachError::NotPositiveDefinite { what })
}

fn run(
    track: &Demonstration,
    observed: Option<&[bool]>,
    config: &KalmanConfig,
    smooth: bool,
) -> Result<KalmanTrack> {
    config.validate()?;
    let n = track.len();
    let dims = track.dim();
    let time_s = track.time_s();
    let r = config.measurement_sigma_m.powi(2);
    let q = config.accel_noise_density_m2_per_s3;
    let is_observed = |k: usize| observed.is_none_or(|o| o[k]);
    let h_info = |k: usize| {
        if is_observed(k) {
            Matrix2::new(1.0 / r, 0.0, 0.0, 0.0)
        } else {
            Matrix2::zeros()
        }
    };

    let mut out = KalmanTrack {
        time_s: time_s.to_vec(),
        position: DMatrix::zeros(n, dims),
        velocity: DMatrix::zeros(n, dims),
        position_var: DMatrix::zeros(n, dims),
        velocity_var: DMatrix::zeros(n, dims),
    };
    // Q⁻¹ and F depend only on the step, not the axis.
    let mut q_inv = Vec::with_capacity(n - 1);
    for k in 1..n {
        let dt = time_s[k] - time_s[k - 1];
        q_inv.push(inverse(&process_noise(q, dt), "process noise Q")?);
    }

    for d in 0..dims {
        let z = track.values().column(d);
        let z_info = |k: usize| {
            if is_observed(k) {
                Vector2::new(z[k] / r, 0.0)
            } else {
                Vector2::zeros()
            }
        };
        // Filtered information matrices Y = P⁻¹ and vectors y = P⁻¹ x.
        let mut info_y: Vec<Matrix2<f64>> = Vec::with_capacity(n);
        let mut info_v: Vec<Vector2<f64>> = Vec::with_capacity(n);
        info_y.push(h_info(0));
        info_v.push(z_info(0));
        for k in 1..n {
            let dt = time_s[k] - time_s[k - 1];
            // Information-form prediction; valid for a singular (diffuse) Y.
            let f_inv = transition(-dt);
            let m = f_inv.transpose() * info_y[k - 1] * f_inv;
            let c = m * inverse(&(m + q_inv[k - 1]), "M + Q⁻¹")?;
            let i_c = Matrix2::identity() - c;
            let y_pred = i_c * m;
            let v_pred = i_c * f_inv.transpose() * info_v[k - 1];
            // Symmetrise: repeated products drift by rounding.
            let y_post = y_pred + h_info(k);
            info_y.push((y_post + y_post.transpose()) * 0.5);
            info_v.push(v_pred + z_info(k));
        }

        let mut mean: Vec<Vector2<f64>> = vec![Vector2::zeros(); n];
        let mut cov: Vec<Matrix2<f64>> = vec![Matrix2::zeros(); n];
        // The smoother needs only the last filtered state; the filter (no gaps) all of them.
        let first_moment = if smooth { n - 1 } else { 1 };
        for k in first_moment..n {
            cov[k] = inverse(&info_y[k], "filtered information (too few observations)")?;
            mean[k] = cov[k] * info_v[k];
        }
        if !smooth {
            mean[0] = Vector2::new(z[0], 0.0);
            cov[0] = Matrix2::new(r, 0.0, 0.0, f64::INFINITY);
        }

        if smooth {
            // RTS in the form x_k = (Y_k + FᵀQ⁻¹F)⁻¹ (y_k + FᵀQ⁻¹ x_{k+1}), which needs no
            // inverse of the (possibly diffuse) filtered covariance.
            for k in (0..n - 1).rev() {
                let f = transition(time_s[k + 1] - time_s[k]);
                let ft_qi = f.transpose() * q_inv[k];
                let s = inverse(&(info_y[k] + ft_qi * f), "Y + FᵀQ⁻¹F")?;
                let gain = s * ft_qi;
                mean[k] = s * (info_v[k] + ft_qi * mean[k + 1]);
                let p = s + gain * cov[k + 1] * gain.transpose();
                cov[k] = (p + p.transpose()) * 0.5;
            }
        }

        for k in 0..n {
            out.position[(k, d)] = mean[k][0];
            out.velocity[(k, d)] = mean[k][1];
            out.position_var[(k, d)] = cov[k][(0, 0)];
            out.velocity_var[(k, d)] = cov[k][(1, 1)];
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;
    use rand::{RngExt, SeedableRng, rngs::StdRng};

    fn gaussian(rng: &mut StdRng) -> f64 {
        // Box-Muller; 1 - u keeps the logarithm finite.
        let u: f64 = 1.0 - rng.random::<f64>();
        let v: f64 = rng.random::<f64>();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// Irregular 5 Hz-ish time base (tracker dropouts).
    fn times() -> Vec<f64> {
        let mut t = vec![0.0];
        for k in 1..25 {
            let dt = if k % 7 == 0 { 0.4 } else { 0.2 };
            t.push(t[k - 1] + dt);
        }
        t
    }

    #[test]
    fn noise_free_constant_velocity_is_exact() {
        let t = times();
        let (p0, v) = ([0.3, -1.0, 2.0], [0.5, 0.0, -1.25]);
        let rows: Vec<Vec<f64>> = t
            .iter()
            .map(|&t| (0..3).map(|d| p0[d] + v[d] * t).collect())
            .collect();
        let demo = Demonstration::from_rows(t.clone(), &rows).unwrap();
        let cfg = KalmanConfig::default();
        let filtered = kalman_filter(&demo, &cfg).unwrap();
        let smoothed = kalman_smooth(&demo, &cfg).unwrap();
        for (k, row) in rows.iter().enumerate() {
            for d in 0..3 {
                assert!((filtered.position[(k, d)] - row[d]).abs() < 1e-9);
                assert!((smoothed.position[(k, d)] - row[d]).abs() < 1e-9);
                assert!((smoothed.velocity[(k, d)] - v[d]).abs() < 1e-7);
                if k > 0 {
                    assert!((filtered.velocity[(k, d)] - v[d]).abs() < 1e-7);
                }
            }
        }
        assert!(filtered.velocity_var[(0, 0)].is_infinite());
        assert!(
            smoothed
                .velocity_var
                .iter()
                .all(|v| v.is_finite() && *v > 0.0)
        );
    }

    /// The smoother must equal the batch MAP estimate: minimise
    /// Σ_observed (z_k − p_k)²/R + Σ e_kᵀ Q_k⁻¹ e_k with e_k = x_{k+1} − F x_k, no prior on x_0.
    fn check_against_batch_least_squares(observed: &[bool]) {
        let mut rng = StdRng::seed_from_u64(7);
        let t: Vec<f64> = times().into_iter().take(observed.len()).collect();
        let n = t.len();
        let z: Vec<f64> = t
            .iter()
            .map(|&t| (2.0 * t).sin() + 0.05 * gaussian(&mut rng))
            .collect();
        let cfg = KalmanConfig {
            measurement_sigma_m: 0.05,
            accel_noise_density_m2_per_s3: 3.0,
        };
        let r = cfg.measurement_sigma_m.powi(2);
        let mut hess = DMatrix::<f64>::zeros(2 * n, 2 * n);
        let mut grad = DVector::<f64>::zeros(2 * n);
        for k in (0..n).filter(|&k| observed[k]) {
            hess[(2 * k, 2 * k)] += 1.0 / r;
            grad[2 * k] += z[k] / r;
        }
        for k in 0..n - 1 {
            let dt = t[k + 1] - t[k];
            let qi = process_noise(cfg.accel_noise_density_m2_per_s3, dt)
                .try_inverse()
                .unwrap();
            // e = A x with A = [-F, I] over the stacked (x_k, x_{k+1}).
            let mut a = DMatrix::<f64>::zeros(2, 4);
            let f = transition(dt);
            for i in 0..2 {
                for j in 0..2 {
                    a[(i, j)] = -f[(i, j)];
                }
                a[(i, 2 + i)] = 1.0;
            }
            let qi_d = DMatrix::from_fn(2, 2, |i, j| qi[(i, j)]);
            let block = a.transpose() * qi_d * a;
            for i in 0..4 {
                for j in 0..4 {
                    hess[(2 * k + i, 2 * k + j)] += block[(i, j)];
                }
            }
        }
        let cov = hess.clone().try_inverse().unwrap();
        let x = &cov * grad;
        // Unobserved samples carry garbage that must be ignored.
        let z_in: Vec<f64> = (0..n)
            .map(|k| if observed[k] { z[k] } else { f64::NAN })
            .collect();
        let values = DMatrix::from_column_slice(n, 1, &z_in);
        let s = kalman_smooth_with_gaps(&t, &values, observed, &cfg).unwrap();
        if observed.iter().all(|&o| o) {
            let demo = Demonstration::new(t.clone(), values.clone()).unwrap();
            assert_eq!(kalman_smooth(&demo, &cfg).unwrap(), s);
        }
        for k in 0..n {
            assert!((s.position[(k, 0)] - x[2 * k]).abs() < 1e-9, "p at {k}");
            assert!((s.velocity[(k, 0)] - x[2 * k + 1]).abs() < 1e-7, "v at {k}");
            assert!((s.position_var[(k, 0)] - cov[(2 * k, 2 * k)]).abs() < 1e-10);
            assert!((s.velocity_var[(k, 0)] - cov[(2 * k + 1, 2 * k + 1)]).abs() < 1e-7);
        }
    }

    #[test]
    fn smoother_equals_batch_least_squares() {
        check_against_batch_least_squares(&[true; 9]);
        // Gaps at the start, in the middle and at the end.
        check_against_batch_least_squares(&[
            false, true, true, false, false, true, true, true, false, false,
        ]);
    }

    #[test]
    fn gaps_need_two_observations() {
        let t = [0.0, 0.2, 0.4];
        let v = DMatrix::from_column_slice(3, 1, &[0.0, 1.0, 2.0]);
        let cfg = KalmanConfig::default();
        assert!(matches!(
            kalman_smooth_with_gaps(&t, &v, &[false, true, false], &cfg),
            Err(TeachError::TooFew { .. })
        ));
        assert!(kalman_smooth_with_gaps(&t, &v, &[true, true], &cfg).is_err());
        let s = kalman_smooth_with_gaps(&t, &v, &[true, false, true], &cfg).unwrap();
        assert!((s.position[(1, 0)] - 1.0).abs() < 1e-12);
        assert!((s.velocity[(1, 0)] - 5.0).abs() < 1e-9);
    }

    #[test]
    fn smoothing_reduces_noise_on_a_curved_track() {
        let mut rng = StdRng::seed_from_u64(11);
        let n = 100;
        let t: Vec<f64> = (0..n).map(|k| 0.2 * k as f64).collect();
        let truth: Vec<f64> = t.iter().map(|&t| 0.5 * (0.5 * t).sin()).collect();
        let sigma = 0.02;
        let z: Vec<f64> = truth
            .iter()
            .map(|p| p + sigma * gaussian(&mut rng))
            .collect();
        let demo = Demonstration::new(t, DMatrix::from_column_slice(n, 1, &z)).unwrap();
        let cfg = KalmanConfig {
            measurement_sigma_m: sigma,
            accel_noise_density_m2_per_s3: 0.05,
        };
        let rmse = |est: &dyn Fn(usize) -> f64| {
            ((0..n).map(|k| (est(k) - truth[k]).powi(2)).sum::<f64>() / n as f64).sqrt()
        };
        let raw = rmse(&|k| z[k]);
        let f = kalman_filter(&demo, &cfg).unwrap();
        let s = kalman_smooth(&demo, &cfg).unwrap();
        let filt = rmse(&|k| f.position[(k, 0)]);
        let smooth = rmse(&|k| s.position[(k, 0)]);
        assert!(
            filt < raw && smooth < filt,
            "raw {raw} filtered {filt} smoothed {smooth}"
        );
        for k in 0..n {
            assert!(s.position_var[(k, 0)] <= f.position_var[(k, 0)] + 1e-15);
        }
    }

    #[test]
    fn config_validation() {
        assert!(KalmanConfig::default().validate().is_ok());
        let bad = KalmanConfig {
            measurement_sigma_m: 0.0,
            ..KalmanConfig::default()
        };
        assert!(bad.validate().is_err());
    }
}
