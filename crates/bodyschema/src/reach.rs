//! Control with a learned body schema (sec. 3.2.3): damped least squares on the position of
//! one part, with the Jacobian of the forward model (eq. 3.19), within joint limits.

use nalgebra::{Matrix3, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::config::ReachConfig;
use crate::error::SchemaError;
use crate::model::BodySchema;

/// Where control ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReachResult {
    /// The action to send (within the limits).
    pub action: Vec<f64>,
    /// Distance between the target and the position the schema predicts for `action` (m).
    pub predicted_error_m: f64,
    pub iterations: usize,
    /// Whether the predicted error fell below the tolerance.
    pub converged: bool,
}

/// Gradient / damped-least-squares control of `part` to the position `target_root_m` (in the
/// root part's frame) with the learned model, from `start`, keeping every action within
/// `limits` (`[lower, upper]` per action). Returns the best action found even if it did not
/// converge (a local minimum of the distance, or a target out of reach).
pub fn reach(
    schema: &BodySchema,
    part: usize,
    target_root_m: Vector3<f64>,
    start: &[f64],
    limits: &[[f64; 2]],
    cfg: &ReachConfig,
) -> Result<ReachResult, SchemaError> {
    cfg.validate()?;
    if limits.len() != schema.n_actions() {
        return Err(SchemaError::LimitsLength {
            expected: schema.n_actions(),
            got: limits.len(),
        });
    }
    if let Some((action, &[lower, upper])) = limits
        .iter()
        .enumerate()
        .find(|(_, [lo, hi])| !(lo.is_finite() && hi.is_finite() && lo <= hi))
    {
        return Err(SchemaError::BadLimits {
            action,
            lower,
            upper,
        });
    }
    if !target_root_m.iter().all(|v| v.is_finite()) {
        return Err(SchemaError::NonFiniteTarget {
            target: [target_root_m.x, target_root_m.y, target_root_m.z],
        });
    }
    schema.check_action(start)?;
    let mut best = descend(schema, part, &target_root_m, start, limits, cfg)?;
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    for _ in 0..cfg.restarts {
        if best.converged {
            break;
        }
        let q0: Vec<f64> = limits
            .iter()
            .map(|&[lo, hi]| {
                if hi > lo {
                    rng.random_range(lo..hi)
                } else {
                    lo
                }
            })
            .collect();
        let trial = descend(schema, part, &target_root_m, &q0, limits, cfg)?;
        let iterations = best.iterations + trial.iterations;
        if trial.predicted_error_m < best.predicted_error_m {
            best = trial;
        }
        best.iterations = iterations;
    }
    Ok(best)
}

/// One damped least-squares descent from `start`.
fn descend(
    schema: &BodySchema,
    part: usize,
    target_root_m: &Vector3<f64>,
    start: &[f64],
    limits: &[[f64; 2]],
    cfg: &ReachConfig,
) -> Result<ReachResult, SchemaError> {
    let mut q: Vec<f64> = start
        .iter()
        .zip(limits)
        .map(|(v, [lo, hi])| v.clamp(*lo, *hi))
        .collect();
    let error_at = |q: &[f64]| -> Result<Vector3<f64>, SchemaError> {
        Ok(target_root_m - schema.predict(q, part)?.translation.vector)
    };
    let mut e = error_at(&q)?;
    let mut best = (e.norm(), q.clone());
    let mut damping2 = cfg.damping_m.powi(2);
    let mut iterations = 0;
    while iterations < cfg.max_iterations && best.0 > cfg.tolerance_m {
        iterations += 1;
        let jac = schema.position_jacobian_with_step(&q, part, cfg.jacobian_step_rad)?;
        let jjt: Matrix3<f64> = &jac * jac.transpose() + Matrix3::identity() * damping2;
        let Some(solved) = jjt.cholesky().map(|c| c.solve(&e)) else {
            break;
        };
        let mut dq = jac.transpose() * solved;
        let largest = dq.amax();
        if largest > cfg.max_step_rad {
            dq *= cfg.max_step_rad / largest;
        }
        let trial: Vec<f64> = q
            .iter()
            .zip(dq.iter())
            .zip(limits)
            .map(|((v, d), [lo, hi])| (v + d).clamp(*lo, *hi))
            .collect();
        let e_trial = error_at(&trial)?;
        if e_trial.norm() < e.norm() {
            // A stationary point of the distance (the target is off the reachable surface, or
            // a local minimum): more iterations would not move.
            let stalled = e.norm() - e_trial.norm() < 1e-9;
            q = trial;
            e = e_trial;
            damping2 = (damping2 * 0.5).max(1e-8);
            if e.norm() < best.0 {
                best = (e.norm(), q.clone());
            }
            if stalled {
                break;
            }
        } else {
            // A step that does not help: damp more (towards a short gradient step).
            damping2 *= 4.0;
            if damping2 > 1e6 {
                break;
            }
        }
    }
    Ok(ReachResult {
        converged: best.0 <= cfg.tolerance_m,
        predicted_error_m: best.0,
        action: best.1,
        iterations,
    })
}
