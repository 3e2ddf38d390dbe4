//! Building blocks of task reproduction (sec. 8.1.2, eq. 8.17-8.28): map each constraint's
//! Gaussian into joint space and multiply the Gaussians to get the most likely next
//! configuration.
//!
//! The thesis maps a task-space constraint (desired end-effector displacement Δ, covariance
//! Σ) to joint space with damped least squares, `J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹`,
//! `Δ̃ = J⁺Δ`, `Σ̃ = J⁺ΣJ⁺ᵀ` (eq. 8.19-8.20). For a redundant arm Σ̃ is singular (rank of the
//! task space), so its "inverse" in eq. 8.23-8.24 is taken here as the pseudo-inverse: the
//! constraint says nothing about null-space motion. All products are therefore done in
//! information form ([`InformationTerm`]), where rank-deficient factors are natural; the
//! fused precision must be invertible, which a joint constraint or a prior guarantees.
//! [`InformationTerm::from_task_linearized`] is the exact linear-Gaussian alternative
//! (JᵀΣ⁻¹J, JᵀΣ⁻¹Δ) to the damped mapping.
//!
//! The Jacobian is supplied by the caller (this crate knows no robot).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::constraints::{ConstraintKind, TaskModel};
use crate::error::{Result, TeachError, non_negative, positive};

/// Relative eigenvalue below which a covariance direction counts as unconstrained (its
/// precision is set to 0) — well above f64 rounding of JΣJᵀ products, well below any
/// physically meaningful variance ratio.
const RANK_TOLERANCE: f64 = 1e-10;

/// A Gaussian N(mean, cov); cov is symmetric positive semi-definite (possibly singular).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gaussian {
    pub mean: DVector<f64>,
    pub cov: DMatrix<f64>,
}

impl Gaussian {
    pub fn new(mean: DVector<f64>, cov: DMatrix<f64>) -> Result<Self> {
        if cov.nrows() != mean.len() || cov.ncols() != mean.len() {
            return Err(TeachError::DimensionMismatch {
                what: "covariance size vs mean length",
                expected: mean.len(),
                got: cov.nrows().max(cov.ncols()),
            });
        }
        if let Some((dim, &value)) = mean.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(TeachError::NonFiniteValue {
                what: "Gaussian mean",
                index: 0,
                dim,
                value,
            });
        }
        if let Some((idx, &value)) = cov.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(TeachError::NonFiniteValue {
                what: "Gaussian covariance (index = row, dim = column)",
                index: idx % mean.len(),
                dim: idx / mean.len(),
                value,
            });
        }
        let scale = cov.amax().max(f64::MIN_POSITIVE);
        if (&cov - cov.transpose()).amax() > 1e-9 * scale {
            return Err(TeachError::NotPositiveDefinite {
                what: "covariance (not symmetric)",
            });
        }
        let min_eig = cov.clone().symmetric_eigen().eigenvalues.min();
        if min_eig < -1e-9 * scale {
            return Err(TeachError::NotPositiveDefinite {
                what: "covariance (negative eigenvalue)",
            });
        }
        Ok(Self { mean, cov })
    }

    /// Isotropic Gaussian, e.g. for a prior or an obstacle constraint.
    pub fn isotropic(mean: DVector<f64>, variance: f64) -> Result<Self> {
        non_negative("variance", variance)?;
        let n = mean.len();
        Self::new(mean, DMatrix::identity(n, n) * variance)
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Squared Mahalanobis distance of `x` (eq. 8.28); needs a positive definite cov.
    pub fn mahalanobis_sq(&self, x: &DVector<f64>) -> Result<f64> {
        if x.len() != self.dim() {
            return Err(TeachError::DimensionMismatch {
                what: "point vs Gaussian dimension",
                expected: self.dim(),
                got: x.len(),
            });
        }
        let chol = self
            .cov
            .clone()
            .cholesky()
            .ok_or(TeachError::NotPositiveDefinite {
                what: "covariance of the Mahalanobis distance",
            })?;
        let d = x - &self.mean;
        Ok(d.dot(&chol.solve(&d)))
    }
}

/// A Gaussian factor in information form: precision Λ = Σ⁻¹ (possibly singular) and
/// information vector η = Λμ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InformationTerm {
    pub precision: DMatrix<f64>,
    pub information: DVector<f64>,
}

impl InformationTerm {
    /// Λ = Σ⁺ (pseudo-inverse): directions of zero variance in a *singular* Σ come from a
    /// rank-deficient mapping and carry no information; a full-rank Σ is inverted exactly.
    pub fn from_gaussian(g: &Gaussian) -> Self {
        let precision = symmetric_pseudo_inverse(&g.cov);
        let information = &precision * &g.mean;
        Self {
            precision,
            information,
        }
    }

    /// Exact information of a task-space constraint `J·Δq ~ N(Δ, Σ)` on the joint
    /// displacement Δq: Λ = JᵀΣ⁻¹J, η = JᵀΣ⁻¹Δ. Σ must be positive definite.
    pub fn from_task_linearized(jacobian: &DMatrix<f64>, task: &Gaussian) -> Result<Self> {
        check_jacobian(jacobian, task.dim())?;
        let chol = task
            .cov
            .clone()
            .cholesky()
            .ok_or(TeachError::NotPositiveDefinite {
                what: "task-space covariance",
            })?;
        let si_j = chol.solve(jacobian);
        let si_d = chol.solve(&task.mean);
        let precision = jacobian.transpose() * &si_j;
        Ok(Self {
            precision: (&precision + precision.transpose()) * 0.5,
            information: jacobian.transpose() * si_d,
        })
    }
}

fn symmetric_pseudo_inverse(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = m.clone().symmetric_eigen();
    let max = eig.eigenvalues.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let inv = eig.eigenvalues.map(|v| {
        if max > 0.0 && v > RANK_TOLERANCE * max {
            1.0 / v
        } else {
            0.0
        }
    });
    let p = &eig.eigenvectors * DMatrix::from_diagonal(&inv) * eig.eigenvectors.transpose();
    (&p + p.transpose()) * 0.5
}

fn check_jacobian(jacobian: &DMatrix<f64>, task_dim: usize) -> Result<()> {
    if jacobian.nrows() != task_dim {
        return Err(TeachError::DimensionMismatch {
            what: "Jacobian rows vs task-space dimension",
            expected: task_dim,
            got: jacobian.nrows(),
        });
    }
    if let Some((idx, &value)) = jacobian.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(TeachError::NonFiniteValue {
            what: "Jacobian (index = row, dim = column)",
            index: idx % jacobian.nrows(),
            dim: idx / jacobian.nrows(),
            value,
        });
    }
    Ok(())
}

/// The product of Gaussian factors in information form, normalised: N(μ, Σ) with
/// Σ = (Σ Λ_i)⁻¹, μ = Σ Σ η_i. Fails if the summed precision is singular.
pub fn fuse(terms: &[InformationTerm]) -> Result<Gaussian> {
    let first = terms.first().ok_or(TeachError::TooFew {
        what: "Gaussian factors",
        count: 0,
        min: 1,
    })?;
    let n = first.information.len();
    let mut precision = DMatrix::<f64>::zeros(n, n);
    let mut information = DVector::<f64>::zeros(n);
    for term in terms {
        if term.information.len() != n || term.precision.shape() != (n, n) {
            return Err(TeachError::DimensionMismatch {
                what: "factor dimension",
                expected: n,
                got: term.information.len(),
            });
        }
        precision += &term.precision;
        information += &term.information;
    }
    let min_eigenvalue = precision.clone().symmetric_eigen().eigenvalues.min();
    let scale = precision.amax();
    let chol = if min_eigenvalue > RANK_TOLERANCE * scale {
        precision.clone().cholesky()
    } else {
        None
    };
    let chol = chol.ok_or(TeachError::Underconstrained { min_eigenvalue })?;
    let cov = chol.inverse();
    let mean = &cov * information;
    Gaussian::new(mean, (&cov + cov.transpose()) * 0.5)
}

/// The normalised product of Gaussians (Calinon & Billard 2008; eq. 8.23-8.24).
pub fn product_of_gaussians(factors: &[Gaussian]) -> Result<Gaussian> {
    let terms: Vec<_> = factors.iter().map(InformationTerm::from_gaussian).collect();
    fuse(&terms)
}

/// Damped-least-squares pseudo-inverse `Jᵀ(JJᵀ + λ²I)⁻¹` (Buss & Kim 2005); λ = 0 gives the
/// Moore-Penrose pseudo-inverse of a full-row-rank J.
pub fn dls_pseudo_inverse(jacobian: &DMatrix<f64>, damping: f64) -> Result<DMatrix<f64>> {
    non_negative("damping", damping)?;
    check_jacobian(jacobian, jacobian.nrows())?;
    let m = jacobian.nrows();
    let jjt = jacobian * jacobian.transpose() + DMatrix::identity(m, m) * damping * damping;
    let chol = jjt.cholesky().ok_or(TeachError::NotPositiveDefinite {
        what: "J·Jᵀ + λ²I (singular Jacobian with zero damping)",
    })?;
    Ok(chol.solve(jacobian).transpose())
}

/// Eq. 8.19-8.20: a task-space displacement Gaussian mapped to joint space.
pub fn task_to_joint_dls(
    jacobian: &DMatrix<f64>,
    task: &Gaussian,
    damping: f64,
) -> Result<Gaussian> {
    check_jacobian(jacobian, task.dim())?;
    let pinv = dls_pseudo_inverse(jacobian, damping)?;
    let cov = &pinv * &task.cov * pinv.transpose();
    Gaussian::new(&pinv * &task.mean, (&cov + cov.transpose()) * 0.5)
}

/// The end-effector displacement that satisfies an object constraint: with r = x_i − x_E and
/// desired r = μ_i, the end effector must move by (x_i − x_E) − μ_i. (Eq. 8.18 writes the
/// opposite sign, μ_i − (x_i − x_E), which is the change of r, not of x_E.)
pub fn object_constraint_displacement(
    mean_relative: &DVector<f64>,
    object_position: &DVector<f64>,
    end_effector_position: &DVector<f64>,
) -> Result<DVector<f64>> {
    let n = mean_relative.len();
    for (what, v) in [
        ("object position", object_position),
        ("end-effector position", end_effector_position),
    ] {
        if v.len() != n {
            return Err(TeachError::DimensionMismatch {
                what,
                expected: n,
                got: v.len(),
            });
        }
    }
    Ok(object_position - end_effector_position - mean_relative)
}

/// Eq. 8.21: joint displacement towards the joint constraint's mean.
pub fn joint_constraint_displacement(
    mean_q_rad: &DVector<f64>,
    q_rad: &DVector<f64>,
) -> Result<DVector<f64>> {
    if mean_q_rad.len() != q_rad.len() {
        return Err(TeachError::DimensionMismatch {
            what: "joint constraint vs configuration",
            expected: q_rad.len(),
            got: mean_q_rad.len(),
        });
    }
    Ok(mean_q_rad - q_rad)
}

/// Eq. 8.25-8.26: an obstacle as an attractor on the far side of the end effector:
/// displacement −α·(x_O − x_E)/‖x_O − x_E‖ with covariance β·exp(‖x_O − x_E‖²)·I, so that the
/// pull fades quickly with distance (the exponent is in m², as in the thesis).
pub fn obstacle_attractor(
    obstacle_position: &DVector<f64>,
    end_effector_position: &DVector<f64>,
    alpha_m: f64,
    beta: f64,
) -> Result<Gaussian> {
    positive("alpha_m", alpha_m)?;
    positive("beta", beta)?;
    if obstacle_position.len() != end_effector_position.len() {
        return Err(TeachError::DimensionMismatch {
            what: "obstacle vs end-effector position",
            expected: end_effector_position.len(),
            got: obstacle_position.len(),
        });
    }
    let away = obstacle_position - end_effector_position;
    let dist = away.norm();
    if dist.is_nan() || dist == 0.0 {
        return Err(TeachError::InvalidConfig {
            field: "obstacle distance",
            value: dist,
            reason: "obstacle coincides with the end effector: no direction to retreat",
        });
    }
    let variance = beta * (dist * dist).exp();
    if !variance.is_finite() {
        return Err(TeachError::InvalidConfig {
            field: "obstacle distance",
            value: dist,
            reason: "so far that exp(d²) overflows: the obstacle has no influence, leave it out",
        });
    }
    Gaussian::isotropic(-alpha_m * away / dist, variance)
}

/// One incremental reproduction step (eq. 8.23-8.24): from configuration `q_rad` and the
/// joint-space displacement factors of all constraints, the most likely next configuration
/// q̂ = q + (Σ Λ_i)⁻¹ Σ η_i and its covariance Σ̂. To include the previous Σ̂ as in eq. 8.24,
/// pass it as a zero-displacement factor; note that this makes the arm ever stiffer.
pub fn incremental_step(
    q_rad: &DVector<f64>,
    displacement_terms: &[InformationTerm],
) -> Result<Gaussian> {
    let step = fuse(displacement_terms)?;
    if step.dim() != q_rad.len() {
        return Err(TeachError::DimensionMismatch {
            what: "displacement factors vs configuration",
            expected: q_rad.len(),
            got: step.dim(),
        });
    }
    Gaussian::new(q_rad + step.mean, step.cov)
}

/// Settings of [`reproduction_step`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReproductionConfig {
    /// λ of the damped least squares (eq. 8.19-8.20), in metres: keeps steps bounded near
    /// singular configurations at the price of slower convergence.
    pub damping: f64,
    /// Added to every learned object-constraint variance, m² (≈ tracking noise), so that a
    /// perfectly repeated constraint does not get infinite weight.
    pub position_variance_floor_m2: f64,
    /// The same for joint constraints, rad².
    pub joint_variance_floor_rad2: f64,
    /// Joint constraints only make sense when the demonstrator's and robot's kinematics
    /// match; the thesis disables them for its 6-DOF manipulator (sec. 8.2.1).
    pub use_joint_constraints: bool,
}

impl Default for ReproductionConfig {
    fn default() -> Self {
        Self {
            damping: 0.05,
            position_variance_floor_m2: 1e-4,
            joint_variance_floor_rad2: 1e-4,
            use_joint_constraints: true,
        }
    }
}

impl ReproductionConfig {
    pub fn validate(&self) -> Result<()> {
        non_negative("damping", self.damping)?;
        positive(
            "position_variance_floor_m2",
            self.position_variance_floor_m2,
        )?;
        positive("joint_variance_floor_rad2", self.joint_variance_floor_rad2)
    }
}

/// The robot's state at one reproduction step, as seen by [`reproduction_step`].
#[derive(Debug, Clone, Copy)]
pub struct RobotState<'a> {
    pub q_rad: &'a DVector<f64>,
    /// x_E, the end-effector position in the frame of the object positions.
    pub end_effector_position: &'a DVector<f64>,
    /// ∂x_E/∂q at `q_rad` (rows: position dimensions, columns: joints).
    pub position_jacobian: &'a DMatrix<f64>,
}

/// One incremental step of eq. 8.17-8.24 for a learned task: every object constraint at
/// `time_s` becomes a desired end-effector displacement mapped to joint space by damped
/// least squares, every joint constraint a displacement towards its mean; `extra` factors
/// (obstacles, a previous Σ̂) join the product. `object_positions` gives, by constraint
/// name, the current position of each object-constraint's object. Returns N(q̂, Σ̂).
pub fn reproduction_step(
    model: &TaskModel,
    time_s: f64,
    robot: RobotState<'_>,
    object_positions: &[(&str, DVector<f64>)],
    extra: &[InformationTerm],
    config: &ReproductionConfig,
) -> Result<Gaussian> {
    config.validate()?;
    let mut terms: Vec<InformationTerm> = extra.to_vec();
    for constraint in &model.constraints {
        match constraint.kind {
            ConstraintKind::ObjectRelative => {
                let object = object_positions
                    .iter()
                    .find(|(name, _)| *name == constraint.name)
                    .map(|(_, x)| x)
                    .ok_or_else(|| TeachError::MissingObject {
                        constraint: constraint.name.clone(),
                    })?;
                let learned = constraint.gaussian_at(time_s, config.position_variance_floor_m2)?;
                let delta = object_constraint_displacement(
                    &learned.mean,
                    object,
                    robot.end_effector_position,
                )?;
                let task = Gaussian::new(delta, learned.cov)?;
                let mapped = task_to_joint_dls(robot.position_jacobian, &task, config.damping)?;
                terms.push(InformationTerm::from_gaussian(&mapped));
            }
            ConstraintKind::Joint if config.use_joint_constraints => {
                let learned = constraint.gaussian_at(time_s, config.joint_variance_floor_rad2)?;
                let delta = joint_constraint_displacement(&learned.mean, robot.q_rad)?;
                terms.push(InformationTerm::from_gaussian(&Gaussian::new(
                    delta,
                    learned.cov,
                )?));
            }
            ConstraintKind::Joint => {}
        }
    }
    incremental_step(robot.q_rad, &terms)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(x)
    }

    #[test]
    fn product_of_two_1d_gaussians_is_the_closed_form() {
        let (m1, s1, m2, s2) = (1.0, 0.5f64, -2.0, 1.5f64);
        let g = product_of_gaussians(&[
            Gaussian::isotropic(v(&[m1]), s1 * s1).unwrap(),
            Gaussian::isotropic(v(&[m2]), s2 * s2).unwrap(),
        ])
        .unwrap();
        let var = s1 * s1 * s2 * s2 / (s1 * s1 + s2 * s2);
        let mean = (m1 * s2 * s2 + m2 * s1 * s1) / (s1 * s1 + s2 * s2);
        assert!((g.cov[(0, 0)] - var).abs() < 1e-14);
        assert!((g.mean[0] - mean).abs() < 1e-14);
    }

    #[test]
    fn product_of_a_gaussian_with_itself_halves_the_covariance() {
        let cov = DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 0.5]);
        let g = Gaussian::new(v(&[0.4, -1.0]), cov.clone()).unwrap();
        let p = product_of_gaussians(&[g.clone(), g.clone()]).unwrap();
        assert!((p.cov - cov * 0.5).amax() < 1e-12);
        assert!((p.mean - g.mean).amax() < 1e-12);
    }

    #[test]
    fn dls_without_damping_inverts_a_square_jacobian() {
        let j = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, -0.5, 3.0]);
        let pinv = dls_pseudo_inverse(&j, 0.0).unwrap();
        assert!((pinv - j.clone().try_inverse().unwrap()).amax() < 1e-12);
        let singular = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        assert!(dls_pseudo_inverse(&singular, 0.0).is_err());
        assert!(
            dls_pseudo_inverse(&singular, 0.1)
                .unwrap()
                .iter()
                .all(|x| x.is_finite())
        );
    }

    #[test]
    fn dls_mapping_and_linearized_information_agree_for_a_square_jacobian() {
        let j = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, -0.5, 1.3]);
        let task = Gaussian::new(
            v(&[0.1, -0.2]),
            DMatrix::from_row_slice(2, 2, &[0.04, 0.01, 0.01, 0.09]),
        )
        .unwrap();
        let via_dls = InformationTerm::from_gaussian(&task_to_joint_dls(&j, &task, 0.0).unwrap());
        let exact = InformationTerm::from_task_linearized(&j, &task).unwrap();
        assert!((via_dls.precision - exact.precision).amax() < 1e-8);
        assert!((via_dls.information - exact.information).amax() < 1e-9);
    }

    /// A 3-joint planar arm with a 2-D position constraint: the mapped covariance is rank 2,
    /// alone it leaves the null space free; a joint constraint closes it.
    #[test]
    fn redundant_arm_needs_a_joint_constraint() {
        let j = DMatrix::from_row_slice(2, 3, &[-1.0, -0.6, -0.2, 0.4, 0.9, 0.3]);
        let task = Gaussian::isotropic(v(&[0.05, 0.02]), 1e-4).unwrap();
        let mapped = task_to_joint_dls(&j, &task, 0.01).unwrap();
        let term = InformationTerm::from_gaussian(&mapped);
        assert!(matches!(
            fuse(std::slice::from_ref(&term)),
            Err(TeachError::Underconstrained { .. })
        ));
        let joint =
            InformationTerm::from_gaussian(&Gaussian::isotropic(v(&[0.0, 0.0, 0.0]), 1.0).unwrap());
        let step = fuse(&[term, joint]).unwrap();
        // The tight task constraint dominates: J·Δq ≈ Δ.
        let err = (&j * &step.mean - &task.mean).amax();
        assert!(err < 2e-3, "task residual {err}");
    }

    /// Incremental reproduction with a planar 2-link arm reaches an object constraint, which
    /// also pins the sign of the object displacement.
    #[test]
    fn planar_arm_converges_to_an_object_constraint() {
        let fk = |q: &DVector<f64>| {
            v(&[
                q[0].cos() + (q[0] + q[1]).cos(),
                q[0].sin() + (q[0] + q[1]).sin(),
            ])
        };
        let jac = |q: &DVector<f64>| {
            let (s1, c1, s12, c12) = (
                q[0].sin(),
                q[0].cos(),
                (q[0] + q[1]).sin(),
                (q[0] + q[1]).cos(),
            );
            DMatrix::from_row_slice(2, 2, &[-s1 - s12, -s12, c1 + c12, c12])
        };
        let object = v(&[1.0, 1.1]);
        // Learned: end effector 0.1 m below the object.
        let mean_relative = v(&[0.0, 0.1]);
        let mut q = v(&[0.2, 0.6]);
        for _ in 0..60 {
            let delta = object_constraint_displacement(&mean_relative, &object, &fk(&q)).unwrap();
            // Cap the step so the linearisation holds.
            let delta = if delta.norm() > 0.1 {
                delta.normalize() * 0.1
            } else {
                delta
            };
            let task = Gaussian::isotropic(delta, 1e-4).unwrap();
            let mapped = task_to_joint_dls(&jac(&q), &task, 0.05).unwrap();
            q = incremental_step(&q, &[InformationTerm::from_gaussian(&mapped)])
                .unwrap()
                .mean;
        }
        assert!((fk(&q) - (&object - &mean_relative)).norm() < 1e-6);
    }

    #[test]
    fn obstacle_attractor_points_away_and_fades_with_distance() {
        let ee = v(&[0.0, 0.0, 0.0]);
        let near = obstacle_attractor(&v(&[0.1, 0.0, 0.0]), &ee, 0.05, 0.01).unwrap();
        let far = obstacle_attractor(&v(&[0.0, 2.0, 0.0]), &ee, 0.05, 0.01).unwrap();
        assert!((near.mean - v(&[-0.05, 0.0, 0.0])).amax() < 1e-15);
        assert!((near.cov[(0, 0)] - 0.01 * 0.01f64.exp()).abs() < 1e-15);
        assert!(far.cov[(1, 1)] > 50.0 * near.cov[(1, 1)]);
        assert!(obstacle_attractor(&ee, &ee, 0.05, 0.01).is_err());
        assert!(obstacle_attractor(&v(&[30.0, 0.0, 0.0]), &ee, 0.05, 0.01).is_err());
    }

    #[test]
    fn mahalanobis_and_validation() {
        let g = Gaussian::new(v(&[1.0, 0.0]), DMatrix::from_diagonal(&v(&[4.0, 1.0]))).unwrap();
        assert!((g.mahalanobis_sq(&v(&[3.0, 1.0])).unwrap() - 2.0).abs() < 1e-14);
        assert!(
            Gaussian::new(
                v(&[0.0, 0.0]),
                DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])
            )
            .is_err()
        );
        assert!(Gaussian::new(v(&[0.0]), DMatrix::from_diagonal(&v(&[1.0, 1.0]))).is_err());
        let singular =
            Gaussian::new(v(&[0.0, 0.0]), DMatrix::from_diagonal(&v(&[1.0, 0.0]))).unwrap();
        assert!(singular.mahalanobis_sq(&v(&[0.0, 0.0])).is_err());
        assert!(matches!(
            joint_constraint_displacement(&v(&[0.0]), &v(&[0.0, 1.0])),
            Err(TeachError::DimensionMismatch { .. })
        ));
    }
}
