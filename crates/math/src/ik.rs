//! Inverse kinematics by damped least squares (Levenberg-Marquardt style) with joint limits.
//!
//! Each iteration solves `(J Jᵀ + λ² I) y = e`, steps `Δq = Jᵀ y` plus a pull toward the middle
//! of the joint ranges projected into the (damped) null space of the task, limits the largest
//! joint step, then clamps to the limits. Clamping keeps every iterate feasible, so the answer
//! always respects the limits; random restarts (seeded) recover from local minima that
//! clamping creates.

use crate::chain::{ChainError, JointKind, KinematicChain};
use crate::se3::log_so3;
use nalgebra::{Isometry3, Matrix3, Matrix6, Unit, Vector3, Vector6};
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

/// What the tool frame should reach, in the chain's base frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum IkTarget {
    /// Full pose `base_from_tool`.
    Pose(Isometry3<f64>),
    /// Tool origin only (a hook senses and controls only its tip position).
    Position(Vector3<f64>),
    /// Tool origin plus the direction of one tool axis (rotation about that axis is free):
    /// `tool_axis` in the tool frame should point along `direction` in the base frame.
    PositionAxis {
        position: Vector3<f64>,
        tool_axis: Unit<Vector3<f64>>,
        direction: Unit<Vector3<f64>>,
    },
}

impl IkTarget {
    /// Where the tool's origin should be (base frame).
    pub fn position(&self) -> Vector3<f64> {
        match self {
            IkTarget::Pose(p) => p.translation.vector,
            IkTarget::Position(p) | IkTarget::PositionAxis { position: p, .. } => *p,
        }
    }

    fn is_finite(&self) -> bool {
        match self {
            IkTarget::Pose(p) => p
                .translation
                .vector
                .iter()
                .chain(p.rotation.coords.iter())
                .all(|v| v.is_finite()),
            IkTarget::Position(p) => p.iter().all(|v| v.is_finite()),
            IkTarget::PositionAxis {
                position,
                tool_axis,
                direction,
            } => position
                .iter()
                .chain(tool_axis.iter())
                .chain(direction.iter())
                .all(|v| v.is_finite()),
        }
    }
}

/// Solver settings. `Default` is tuned for 7-8 DOF arms: sub-millimetre, sub-0.1° answers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IkConfig {
    /// Converged when the tool origin is this close, metres.
    pub pos_tolerance_m: f64,
    /// ... and the orientation (or the tool axis) this close, radians.
    pub orient_tolerance_rad: f64,
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// λ of the damped least squares, in metres (= radians of orientation error).
    pub damping: f64,
    /// Largest change of one joint in one iteration, radians or metres.
    pub max_step: f64,
    /// Gain of the pull toward mid-range (per iteration, fraction of the distance).
    pub null_space_gain: f64,
    /// Further attempts from random in-limit configurations after the first one fails.
    pub restarts: usize,
    /// Seed of those random configurations (same seed, same answer).
    pub seed: u64,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            pos_tolerance_m: 1e-4,
            orient_tolerance_rad: 1e-3,
            max_iterations: 100,
            damping: 0.01,
            max_step: 0.3,
            null_space_gain: 0.02,
            restarts: 12,
            seed: 0,
        }
    }
}

impl IkConfig {
    pub fn validate(&self) -> Result<(), IkError> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(IkError::InvalidConfig {
                    field,
                    reason: format!("must be finite and > 0, got {v}"),
                })
            }
        };
        positive("pos_tolerance_m", self.pos_tolerance_m)?;
        positive("orient_tolerance_rad", self.orient_tolerance_rad)?;
        positive("damping", self.damping)?;
        positive("max_step", self.max_step)?;
        if !(self.null_space_gain.is_finite() && (0.0..1.0).contains(&self.null_space_gain)) {
            return Err(IkError::InvalidConfig {
                field: "null_space_gain",
                reason: format!("must be in [0, 1), got {}", self.null_space_gain),
            });
        }
        if self.max_iterations == 0 {
            return Err(IkError::InvalidConfig {
                field: "max_iterations",
                reason: "must be >= 1".into(),
            });
        }
        Ok(())
    }
}

/// A joint configuration and how well it reaches the target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IkSolution {
    pub q: Vec<f64>,
    pub pos_error_m: f64,
    /// Orientation error for `Pose`, tool-axis angle for `PositionAxis`, 0 for `Position`.
    pub orient_error_rad: f64,
    /// Iterations over all attempts.
    pub iterations: usize,
}

#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum IkError {
    #[error("invalid IK config: {field} {reason}")]
    InvalidConfig { field: &'static str, reason: String },
    #[error(transparent)]
    Chain(#[from] ChainError),
    #[error("IK target is not finite")]
    NonFiniteTarget,
    #[error(
        "IK did not converge after {attempts} attempts: best residual {:.4} m, {:.4} rad",
        best.pos_error_m, best.orient_error_rad
    )]
    NotConverged { best: IkSolution, attempts: usize },
}

/// Solves IK for `chain` from `q_seed`. On failure the error carries the best configuration
/// found (always within the limits).
pub fn solve(
    chain: &KinematicChain,
    target: &IkTarget,
    q_seed: &[f64],
    config: &IkConfig,
) -> Result<IkSolution, IkError> {
    config.validate()?;
    chain.check_q(q_seed)?;
    if !target.is_finite() {
        return Err(IkError::NonFiniteTarget);
    }
    let mut rng = StdRng::seed_from_u64(config.seed);
    let mut best: Option<(f64, IkSolution)> = None;
    let mut iterations = 0;
    for attempt in 0..=config.restarts {
        let start = if attempt == 0 {
            q_seed.to_vec()
        } else {
            chain.random_config(&mut rng)
        };
        let (sol, converged) = attempt_solve(chain, target, start, config);
        iterations += sol.iterations;
        let cost = sol.pos_error_m / config.pos_tolerance_m
            + sol.orient_error_rad / config.orient_tolerance_rad;
        if converged {
            return Ok(IkSolution { iterations, ..sol });
        }
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, sol));
        }
    }
    let (_, best) = best.expect("at least one attempt runs");
    Err(IkError::NotConverged {
        best: IkSolution { iterations, ..best },
        attempts: config.restarts + 1,
    })
}

/// Tool pose and geometric Jacobian columns (linear, angular in the base frame) without
/// allocating: the solver's inner loop.
fn fk_and_jacobian(chain: &KinematicChain, q: &[f64], cols: &mut [Vector6<f64>]) -> Isometry3<f64> {
    let mut base_from_link = chain.base_from_root;
    for (i, (joint, &qi)) in chain.joints.iter().zip(q).enumerate() {
        let base_from_joint = base_from_link * joint.parent_from_joint;
        let a = base_from_joint.rotation * joint.axis.into_inner();
        let o = base_from_joint.translation.vector;
        // Store the origin in the linear part for now; it becomes a × (tool - o) below.
        cols[i] = match joint.kind {
            JointKind::Revolute => Vector6::new(o.x, o.y, o.z, a.x, a.y, a.z),
            JointKind::Prismatic => Vector6::new(a.x, a.y, a.z, 0.0, 0.0, 0.0),
        };
        base_from_link = base_from_joint * joint.motion(qi);
    }
    let tool = base_from_link * chain.last_from_tool;
    let p = tool.translation.vector;
    for (col, joint) in cols.iter_mut().zip(&chain.joints) {
        if joint.kind == JointKind::Revolute {
            let o = Vector3::new(col[0], col[1], col[2]);
            let a = Vector3::new(col[3], col[4], col[5]);
            let lin = a.cross(&(p - o));
            col[0] = lin.x;
            col[1] = lin.y;
            col[2] = lin.z;
        }
    }
    tool
}

/// Task error (6 rows; unused rows are zero) with the Jacobian columns rewritten to the task
/// rows in place, and the (position, orientation) residuals.
fn task(
    chain: &KinematicChain,
    target: &IkTarget,
    q: &[f64],
    cols: &mut [Vector6<f64>],
) -> (Vector6<f64>, f64, f64) {
    let tool = fk_and_jacobian(chain, q, cols);
    let p = tool.translation.vector;
    match target {
        IkTarget::Position(goal) => {
            let e = goal - p;
            for c in cols.iter_mut() {
                c.fixed_rows_mut::<3>(3).fill(0.0);
            }
            (Vector6::new(e.x, e.y, e.z, 0.0, 0.0, 0.0), e.norm(), 0.0)
        }
        IkTarget::Pose(goal) => {
            let dp = goal.translation.vector - p;
            let dw = log_so3(&(goal.rotation * tool.rotation.inverse()));
            (
                Vector6::new(dp.x, dp.y, dp.z, dw.x, dw.y, dw.z),
                dp.norm(),
                dw.norm(),
            )
        }
        IkTarget::PositionAxis {
            position,
            tool_axis,
            direction,
        } => {
            let dp = position - p;
            let a = tool.rotation * tool_axis.into_inner();
            let d = direction.into_inner();
            let angle = a.dot(&d).clamp(-1.0, 1.0).acos();
            let c = a.cross(&d);
            let w = if c.norm() > 1e-9 {
                c.normalize() * angle
            } else if angle > 1.0 {
                // Antiparallel: any axis perpendicular to `a` turns it toward `d`.
                a.cross(&if a.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                })
                .normalize()
                    * angle
            } else {
                Vector3::zeros()
            };
            // Rotation about the tool axis itself is free: project it out of the angular rows.
            let proj = Matrix3::identity() - a * a.transpose();
            for col in cols.iter_mut() {
                let ang = proj * Vector3::new(col[3], col[4], col[5]);
                col.fixed_rows_mut::<3>(3).copy_from(&ang);
            }
            (
                Vector6::new(dp.x, dp.y, dp.z, w.x, w.y, w.z),
                dp.norm(),
                angle,
            )
        }
    }
}

fn attempt_solve(
    chain: &KinematicChain,
    target: &IkTarget,
    mut q: Vec<f64>,
    config: &IkConfig,
) -> (IkSolution, bool) {
    chain.clamp_to_limits(&mut q);
    let n = q.len();
    let mid = chain.mid_range();
    let limits = chain.limits();
    let lambda2 = config.damping * config.damping;
    let mut cols = vec![Vector6::zeros(); n];
    let mut dq = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut free = vec![true; n];
    let mut best_q = q.clone();
    let mut best = (f64::INFINITY, f64::INFINITY);
    let mut best_cost = f64::INFINITY;
    let mut iterations = 0;
    for it in 0..=config.max_iterations {
        let (e, pos_err, orient_err) = task(chain, target, &q, &mut cols);
        let cost = pos_err / config.pos_tolerance_m + orient_err / config.orient_tolerance_rad;
        if cost < best_cost {
            best_cost = cost;
            best = (pos_err, orient_err);
            best_q.clone_from(&q);
        }
        iterations = it;
        if pos_err <= config.pos_tolerance_m && orient_err <= config.orient_tolerance_rad {
            break;
        }
        if it == config.max_iterations {
            break;
        }
        let pull = config.null_space_gain > 0.0 && pos_err > 20.0 * config.pos_tolerance_m;
        free.fill(true);
        // Active set: a joint at a limit that the step pushes further out is frozen and the
        // step recomputed, so clamping does not waste the whole iteration.
        for _pass in 0..4 {
            let mut a = Matrix6::identity() * lambda2;
            for (c, &f) in cols.iter().zip(&free) {
                if f {
                    a += c * c.transpose();
                }
            }
            let Some(chol) = a.cholesky() else { break };
            let y = chol.solve(&e);
            for i in 0..n {
                dq[i] = if free[i] { cols[i].dot(&y) } else { 0.0 };
            }
            if pull {
                let mut jz = Vector6::zeros();
                for i in 0..n {
                    z[i] = if free[i] && limits[i].is_some() {
                        config.null_space_gain * (mid[i] - q[i])
                    } else {
                        0.0
                    };
                    jz += cols[i] * z[i];
                }
                let yz = chol.solve(&jz);
                for i in 0..n {
                    if free[i] {
                        dq[i] += z[i] - cols[i].dot(&yz);
                    }
                }
            }
            let mut changed = false;
            for i in 0..n {
                if let (true, Some([lo, hi])) = (free[i], limits[i])
                    && ((q[i] <= lo && dq[i] < 0.0) || (q[i] >= hi && dq[i] > 0.0))
                {
                    free[i] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let largest = dq.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let scale = if largest > config.max_step {
            config.max_step / largest
        } else {
            1.0
        };
        for (qi, d) in q.iter_mut().zip(&dq) {
            *qi += d * scale;
        }
        chain.clamp_to_limits(&mut q);
    }
    let converged = best.0 <= config.pos_tolerance_m && best.1 <= config.orient_tolerance_rad;
    (
        IkSolution {
            q: best_q,
            pos_error_m: best.0,
            orient_error_rad: best.1,
            iterations: iterations.max(1),
        },
        converged,
    )
}
