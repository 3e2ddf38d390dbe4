//! The classical alternative to learning a body schema: calibrate the parameters of a known
//! nominal structure by nonlinear least squares. Every connection gets two rigid corrections,
//! one before its joint motion and one after (`parent_from_joint · exp(δ_a) · motion(q) ·
//! exp(δ_b) · joint_from_child`), which covers offsets of the joint, of its zero angle and of
//! the markers; the two share a rotation about and a translation along the axis, a gauge that
//! Levenberg–Marquardt's damping keeps small. The residuals are each observed part's pose
//! relative to the observed root part, in units of the noise. It needs the structure (which
//! part hangs off which joint); the body schema learns it.

use nalgebra::{DMatrix, DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::positive;
use crate::error::LearnError;
use crate::sample::{Sample, check_samples};
use crate::synthetic::SyntheticRobot;

/// Levenberg–Marquardt settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationConfig {
    /// Per-axis noise of the observations, to weigh positions against orientations.
    pub sigma_pos_m: f64,
    pub sigma_orient_rad: f64,
    pub max_iterations: usize,
    pub initial_damping: f64,
    /// Stop when the cost improves by less than this fraction.
    pub relative_tolerance: f64,
    /// Step of the forward differences.
    pub step: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            sigma_pos_m: 0.044,
            sigma_orient_rad: 15f64.to_radians(),
            max_iterations: 50,
            initial_damping: 1e-3,
            relative_tolerance: 1e-10,
            step: 1e-6,
        }
    }
}

impl CalibrationConfig {
    pub fn validate(&self) -> Result<(), LearnError> {
        positive("sigma_pos_m", self.sigma_pos_m)?;
        positive("sigma_orient_rad", self.sigma_orient_rad)?;
        positive("initial_damping", self.initial_damping)?;
        positive("step", self.step)
    }
}

/// The calibrated robot (nominal structure, corrected parameters).
pub type Calibrated = SyntheticRobot;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationResult {
    pub robot: Calibrated,
    pub iterations: usize,
    /// Root-mean-square residual in units of the noise, before and after.
    pub initial_rms_sigma: f64,
    pub final_rms_sigma: f64,
    /// Residual terms (6 per observed non-root part with the root seen).
    pub n_residuals: usize,
    pub n_parameters: usize,
}

fn exp_se3(d: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(d[0], d[1], d[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5])),
    )
}

fn apply(nominal: &SyntheticRobot, x: &DVector<f64>) -> SyntheticRobot {
    let mut robot = nominal.clone();
    for (i, j) in robot.joints.iter_mut().enumerate() {
        let before = exp_se3(&x.as_slice()[12 * i..12 * i + 6]);
        let after = exp_se3(&x.as_slice()[12 * i + 6..12 * i + 12]);
        j.joint.parent_from_joint *= before;
        j.joint_from_child = after * j.joint_from_child;
    }
    robot
}

fn residuals(
    robot: &SyntheticRobot,
    samples: &[Sample],
    cfg: &CalibrationConfig,
    out: &mut Vec<f64>,
) {
    out.clear();
    for s in samples {
        let Some(Some(cam_from_root)) = s.observed.first() else {
            continue;
        };
        let poses = robot.root_from_parts(&s.action);
        for (p, obs) in s.observed.iter().enumerate().skip(1) {
            let Some(cam_from_part) = obs else { continue };
            let observed = cam_from_root.inv_mul(cam_from_part);
            let err = poses[p].inv_mul(&observed);
            let t = err.translation.vector / cfg.sigma_pos_m;
            let w = err.rotation.scaled_axis() / cfg.sigma_orient_rad;
            out.extend_from_slice(&[t.x, t.y, t.z, w.x, w.y, w.z]);
        }
    }
}

/// Calibrates `nominal` (its structure is taken as known, part 0 the root) on `samples`.
pub fn calibrate(
    nominal: &SyntheticRobot,
    samples: &[Sample],
    cfg: &CalibrationConfig,
) -> Result<CalibrationResult, LearnError> {
    cfg.validate()?;
    let shape = check_samples(samples)?;
    if shape.n_parts != nominal.n_parts || shape.n_actions != nominal.n_actions {
        return Err(LearnError::SchemaShape {
            n_parts: shape.n_parts,
            n_actions: shape.n_actions,
            schema_parts: nominal.n_parts,
            schema_actions: nominal.n_actions,
        });
    }
    let n_par = 12 * nominal.joints.len();
    let mut x = DVector::zeros(n_par);
    let mut r = Vec::new();
    residuals(nominal, samples, cfg, &mut r);
    let m = r.len();
    if m == 0 {
        return Err(LearnError::RootUnobserved { root: 0 });
    }
    let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut c = cost(&r);
    let initial_rms_sigma = (c / m as f64).sqrt();
    let mut mu = cfg.initial_damping;
    let mut iterations = 0;
    let mut r_plus = Vec::new();
    for _ in 0..cfg.max_iterations {
        iterations += 1;
        let robot = apply(nominal, &x);
        residuals(&robot, samples, cfg, &mut r);
        let mut jac = DMatrix::zeros(m, n_par);
        for k in 0..n_par {
            let mut xp = x.clone();
            xp[k] += cfg.step;
            residuals(&apply(nominal, &xp), samples, cfg, &mut r_plus);
            for i in 0..m {
                jac[(i, k)] = (r_plus[i] - r[i]) / cfg.step;
            }
        }
        let rv = DVector::from_column_slice(&r);
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * rv;
        let mut improved = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for d in 0..n_par {
                a[(d, d)] += mu * (jtj[(d, d)] + 1e-9);
            }
            let Some(chol) = a.cholesky() else {
                mu *= 10.0;
                continue;
            };
            let dx = chol.solve(&(-&jtr));
            let trial = &x + dx;
            residuals(&apply(nominal, &trial), samples, cfg, &mut r_plus);
            let c_trial = cost(&r_plus);
            if c_trial < c {
                let gain = (c - c_trial) / c.max(1e-300);
                x = trial;
                c = c_trial;
                mu = (mu * 0.3).max(1e-12);
                improved = gain > cfg.relative_tolerance;
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Ok(CalibrationResult {
        robot: apply(nominal, &x),
        iterations,
        initial_rms_sigma,
        final_rms_sigma: (c / m as f64).sqrt(),
        n_residuals: m,
        n_parameters: n_par,
    })
}
