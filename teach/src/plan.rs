//! Reproduction planners for a real arm (sec. 8.1.2, eq. 8.17-8.28): the incremental
//! (local) reproduction with reactive obstacle attractors, and the global optimisation of the
//! whole horizon on a sampled roadmap.
//!
//! Why both: the incremental product of Gaussians ([`Incremental`]) is cheap (well under a
//! millisecond per step on a 7-DOF arm) and reacts to moving objects, but obstacle attractors
//! (eq. 8.25-8.26) are local: a U-shaped obstacle whose pocket faces the arm cancels the
//! lateral pushes and traps it in front of the pocket's back wall. [`plan_global`] instead
//! samples, per time step, configurations around that step's combined Gaussian (and steered
//! towards perturbed, obstacle-lifted tool positions), drops colliding ones, and finds the
//! cheapest sequence under the Mahalanobis cost of eq. 8.28 over the layered roadmap.
//!
//! The robot enters only through [`Kinematics`] (forward kinematics, Jacobian, limits, points
//! along the arm for collision checks); obstacles are axis-aligned boxes ([`Obstacle`]).
//! Object positions, tool positions and obstacles share one frame, the frame of the
//! kinematics' base. Demonstrations are positions only, so a gripper that must keep its grasp
//! orientation gets it as one more constraint ([`PlannerConfig::hold_orientation`]).

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Isometry3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng, rngs::StdRng};
use serde::{Deserialize, Serialize};

use crate::constraints::{ConstraintKind, TaskModel};
use crate::error::{Result, TeachError, non_negative, positive};
use crate::reproduce::{Gaussian, InformationTerm, task_to_joint_dls};

/// Step of the forward differences in the default body-point Jacobians, rad (or m).
const FD_STEP: f64 = 1e-6;
/// Ideal tool positions evaluated over the lookahead of the steered samples (plus t_k).
const LOOKAHEAD_SAMPLES: usize = 5;
/// Joint-step comparisons tolerate this much rounding, rad.
const STEP_TOLERANCE_RAD: f64 = 1e-9;

/// The arm as the planners see it. Poses and points are in the base frame shared with the
/// objects and obstacles; angles in radians (metres for prismatic joints).
pub trait Kinematics {
    /// Number of joints n the planners command.
    fn dof(&self) -> usize;
    /// `base_from_tool` at `q_rad`.
    fn tool_pose(&self, q_rad: &[f64]) -> Isometry3<f64>;
    /// Geometric Jacobian of the tool, 6×n: rows 0-2 linear velocity of the tool point in the
    /// base frame, rows 3-5 angular velocity in the base frame.
    fn tool_jacobian(&self, q_rad: &[f64]) -> DMatrix<f64>;
    /// (lower, upper) per joint; ±∞ for continuous joints.
    fn limits_rad(&self) -> Vec<(f64, f64)>;
    /// Points along the arm checked against obstacles, *including the tool* (default: only
    /// the tool). Adding the wrist, elbow and points along the forearm makes collision
    /// checks and obstacle attractors cover the whole arm.
    fn body_points(&self, q_rad: &[f64]) -> Vec<[f64; 3]> {
        let t = self.tool_pose(q_rad).translation.vector;
        vec![[t.x, t.y, t.z]]
    }
    /// 3×n position Jacobian of every body point, in [`Kinematics::body_points`] order.
    /// Default: forward differences of `body_points`.
    fn body_point_jacobians(&self, q_rad: &[f64]) -> Vec<DMatrix<f64>> {
        let base = self.body_points(q_rad);
        let n = q_rad.len();
        let mut jacs = vec![DMatrix::zeros(3, n); base.len()];
        let mut q = q_rad.to_vec();
        for j in 0..n {
            q[j] += FD_STEP;
            let moved = self.body_points(&q);
            q[j] = q_rad[j];
            for (jac, (a, b)) in jacs.iter_mut().zip(base.iter().zip(&moved)) {
                for r in 0..3 {
                    jac[(r, j)] = (b[r] - a[r]) / FD_STEP;
                }
            }
        }
        jacs
    }
}

/// An axis-aligned box obstacle in the base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    pub name: String,
    pub center_m: [f64; 3],
    pub half_extents_m: [f64; 3],
}

impl Obstacle {
    /// A box; half extents must be finite and ≥ 0, the centre finite.
    pub fn cuboid(
        name: impl Into<String>,
        center_m: [f64; 3],
        half_extents_m: [f64; 3],
    ) -> Result<Self> {
        for &c in &center_m {
            if !c.is_finite() {
                return Err(TeachError::InvalidConfig {
                    field: "obstacle center_m",
                    value: c,
                    reason: "must be finite",
                });
            }
        }
        for &h in &half_extents_m {
            non_negative("obstacle half_extents_m", h)?;
        }
        Ok(Self {
            name: name.into(),
            center_m,
            half_extents_m,
        })
    }

    /// The point of the box (surface or inside) closest to `point`; `point` itself if inside.
    pub fn closest_point(&self, point: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| {
            point[i].clamp(
                self.center_m[i] - self.half_extents_m[i],
                self.center_m[i] + self.half_extents_m[i],
            )
        })
    }

    /// Euclidean distance from `point` to the box, 0 inside.
    pub fn distance_m(&self, point: [f64; 3]) -> f64 {
        let c = self.closest_point(point);
        ((point[0] - c[0]).powi(2) + (point[1] - c[1]).powi(2) + (point[2] - c[2]).powi(2)).sqrt()
    }

    /// Height of the top face, m.
    pub fn top_m(&self) -> f64 {
        self.center_m[2] + self.half_extents_m[2]
    }
}

/// A U-shaped obstacle of three vertical walls seen from above: a back wall and two side
/// walls, the pocket between them opening towards `opening_towards` (a horizontal axis
/// direction: ±x or ±y, because the walls are axis-aligned boxes). `center` is the centre of
/// the U's bounding box; `width_m` is across the opening (outer), `depth_m` along it (outer),
/// `height_m` the walls' height, `wall_m` their thickness. Names: `{name}_back`,
/// `{name}_left`, `{name}_right`.
pub fn u_shape(
    name: &str,
    center: [f64; 3],
    opening_towards: [f64; 3],
    width_m: f64,
    depth_m: f64,
    height_m: f64,
    wall_m: f64,
) -> Result<Vec<Obstacle>> {
    positive("u_shape width_m", width_m)?;
    positive("u_shape depth_m", depth_m)?;
    positive("u_shape height_m", height_m)?;
    positive("u_shape wall_m", wall_m)?;
    if 2.0 * wall_m >= width_m || wall_m >= depth_m {
        return Err(TeachError::InvalidConfig {
            field: "u_shape wall_m",
            value: wall_m,
            reason: "walls leave no pocket (need 2·wall < width and wall < depth)",
        });
    }
    let o = opening_towards;
    let axis = if o[2].abs() < 1e-9 && (o[0].abs() - 1.0).abs() < 1e-9 && o[1].abs() < 1e-9 {
        0
    } else if o[2].abs() < 1e-9 && (o[1].abs() - 1.0).abs() < 1e-9 && o[0].abs() < 1e-9 {
        1
    } else {
        return Err(TeachError::InvalidConfig {
            field: "u_shape opening_towards",
            value: o[0].hypot(o[1]).hypot(o[2]),
            reason: "must be a unit horizontal axis direction (±x or ±y) for axis-aligned walls",
        });
    };
    let lateral = 1 - axis;
    let sign = o[axis].signum();
    let mut back_c = center;
    back_c[axis] -= sign * (depth_m - wall_m) / 2.0;
    let mut back_h = [0.0, 0.0, height_m / 2.0];
    back_h[axis] = wall_m / 2.0;
    back_h[lateral] = width_m / 2.0;
    let mut side_h = [0.0, 0.0, height_m / 2.0];
    side_h[axis] = depth_m / 2.0;
    side_h[lateral] = wall_m / 2.0;
    let side = |s: f64| {
        let mut c = center;
        c[lateral] += s * (width_m - wall_m) / 2.0;
        c
    };
    Ok(vec![
        Obstacle::cuboid(format!("{name}_back"), back_c, back_h)?,
        Obstacle::cuboid(format!("{name}_left"), side(1.0), side_h)?,
        Obstacle::cuboid(format!("{name}_right"), side(-1.0), side_h)?,
    ])
}

/// Settings shared by [`Incremental`] and [`plan_global`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerConfig {
    /// Time between two commanded configurations, s.
    pub dt_s: f64,
    /// λ of the damped least squares (eq. 8.19-8.20), m (rad for the orientation rows).
    pub damping: f64,
    /// Added to every learned object-constraint variance, m².
    pub position_variance_floor_m2: f64,
    /// Added to every learned joint-constraint variance, rad².
    pub joint_variance_floor_rad2: f64,
    /// Off by default: the teacher's joints are not the robot's (sec. 8.2.1).
    pub use_joint_constraints: bool,
    /// Keep the tool at this orientation (base frame), e.g. the grasp orientation.
    pub hold_orientation: Option<UnitQuaternion<f64>>,
    /// Standard deviation of the orientation hold, rad.
    pub orientation_sigma_rad: f64,
    /// α of eq. 8.25: how far each obstacle attractor asks the body point to retreat, m.
    pub obstacle_alpha_m: f64,
    /// β of eq. 8.26, m²: variance scale of the obstacle attractors (smaller = stronger).
    pub obstacle_beta: f64,
    /// Distance the arm keeps from obstacles, m: the global planner treats every body point
    /// closer than this as a collision.
    pub clearance_m: f64,
    /// Body points closer than this to an obstacle get an attractor in the incremental
    /// planner, m (≥ `clearance_m`, so the push starts before the clearance is violated).
    pub influence_m: f64,
    /// Largest change of any joint per `dt_s`, rad.
    pub max_joint_step_rad: f64,
    /// σ of the weak prior "stay at the current q" (rad per step): makes the product of
    /// Gaussians invertible in the arm's null space without moving its optimum.
    pub joint_prior_sigma_rad: f64,
    /// Consensus gate (squared Mahalanobis distance, 3 degrees of freedom): an object
    /// constraint whose demanded tool position contradicts the product of the others by
    /// more than this is left out of the step. A Gaussian product weighs a far-off demand
    /// by its variance only, so an object that did not matter at that moment of the
    /// demonstrations, but moved little between them (table_b while grasping), still pulls
    /// the hand by its full displacement times a small weight: with the tables swapped,
    /// 1.2 m × 2 % = 3-5 cm off the mug. `None`: the plain product of the thesis.
    pub consensus_gate_chi2: Option<f64>,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.1,
            damping: 0.05,
            position_variance_floor_m2: 1e-4,
            joint_variance_floor_rad2: 1e-4,
            use_joint_constraints: false,
            hold_orientation: None,
            orientation_sigma_rad: 0.01,
            obstacle_alpha_m: 0.05,
            obstacle_beta: 1e-5,
            clearance_m: 0.05,
            influence_m: 0.15,
            max_joint_step_rad: 0.1,
            joint_prior_sigma_rad: 1.0,
            // χ²(3) at 99.9 %.
            consensus_gate_chi2: Some(16.27),
        }
    }
}

impl PlannerConfig {
    pub fn validate(&self) -> Result<()> {
        positive("dt_s", self.dt_s)?;
        non_negative("damping", self.damping)?;
        positive(
            "position_variance_floor_m2",
            self.position_variance_floor_m2,
        )?;
        positive("joint_variance_floor_rad2", self.joint_variance_floor_rad2)?;
        positive("orientation_sigma_rad", self.orientation_sigma_rad)?;
        positive("obstacle_alpha_m", self.obstacle_alpha_m)?;
        positive("obstacle_beta", self.obstacle_beta)?;
        non_negative("clearance_m", self.clearance_m)?;
        positive("influence_m", self.influence_m)?;
        if self.influence_m < self.clearance_m {
            return Err(TeachError::InvalidConfig {
                field: "influence_m",
                value: self.influence_m,
                reason: "must be >= clearance_m",
            });
        }
        positive("max_joint_step_rad", self.max_joint_step_rad)?;
        positive("joint_prior_sigma_rad", self.joint_prior_sigma_rad)?;
        if let Some(g) = self.consensus_gate_chi2 {
            positive("consensus_gate_chi2", g)?;
        }
        if let Some(q) = &self.hold_orientation
            && !q.coords.iter().all(|v| v.is_finite())
        {
            return Err(TeachError::InvalidConfig {
                field: "hold_orientation",
                value: f64::NAN,
                reason: "quaternion must be finite",
            });
        }
        Ok(())
    }
}

/// The combined Gaussian of one step: N(q̂, Λ⁻¹) with the displacement q̂ − q.
struct Combined {
    q_hat: DVector<f64>,
    delta: DVector<f64>,
    precision: DMatrix<f64>,
    chol: Cholesky<f64, Dyn>,
}

impl Combined {
    /// Squared Mahalanobis distance of `q` (eq. 8.28).
    fn mahalanobis_sq(&self, q: &DVector<f64>) -> f64 {
        let d = q - &self.q_hat;
        d.dot(&(&self.precision * &d))
    }
}

fn check_q(kin: &dyn Kinematics, q_rad: &[f64]) -> Result<()> {
    if q_rad.len() != kin.dof() {
        return Err(TeachError::DimensionMismatch {
            what: "configuration vs kinematics dof",
            expected: kin.dof(),
            got: q_rad.len(),
        });
    }
    if let Some((dim, &value)) = q_rad.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(TeachError::NonFiniteValue {
            what: "configuration",
            index: 0,
            dim,
            value,
        });
    }
    Ok(())
}

fn check_model(model: &TaskModel) -> Result<()> {
    if model.time_s.is_empty() {
        return Err(TeachError::TooFew {
            what: "time steps of the task model",
            count: 0,
            min: 1,
        });
    }
    for c in &model.constraints {
        if c.kind == ConstraintKind::ObjectRelative && c.dim() != 3 {
            return Err(TeachError::DimensionMismatch {
                what: "object constraint dimension (3-D positions)",
                expected: 3,
                got: c.dim(),
            });
        }
    }
    Ok(())
}

fn v3(p: [f64; 3]) -> DVector<f64> {
    DVector::from_column_slice(&p)
}

fn find_object<'a>(objects: &'a [(String, [f64; 3])], name: &str) -> Result<&'a [f64; 3]> {
    objects
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, x)| x)
        .ok_or_else(|| TeachError::MissingObject {
            constraint: name.to_owned(),
        })
}

/// The tool position demanded by the task at `t_s`: the product of the active object
/// constraints' Gaussians over x_E = x_i − r_i. `None` if no object constraint is active.
fn ideal_tool_position(
    model: &TaskModel,
    t_s: f64,
    objects: &[(String, [f64; 3])],
    is_held: &dyn Fn(&str) -> bool,
    config: &PlannerConfig,
) -> Result<Option<Vector3<f64>>> {
    let mut precision = Vector3::zeros();
    let mut info = Vector3::zeros();
    for c in &model.constraints {
        if c.kind != ConstraintKind::ObjectRelative || is_held(&c.name) {
            continue;
        }
        let obj = find_object(objects, &c.name)?;
        let g = c.gaussian_at(t_s, config.position_variance_floor_m2)?;
        for i in 0..3 {
            let p = 1.0 / g.cov[(i, i)];
            precision[i] += p;
            info[i] += p * (obj[i] - g.mean[i]);
        }
    }
    if precision.iter().all(|&p| p > 0.0) {
        Ok(Some(info.component_div(&precision)))
    } else {
        Ok(None)
    }
}

/// Sum of information terms plus the prior → N(q̂, Λ⁻¹) around `q`.
fn fuse_at(q: &DVector<f64>, terms: &[InformationTerm], prior_sigma: f64) -> Result<Combined> {
    let n = q.len();
    let mut precision = DMatrix::<f64>::identity(n, n) / (prior_sigma * prior_sigma);
    let mut info = DVector::<f64>::zeros(n);
    for t in terms {
        precision += &t.precision;
        info += &t.information;
    }
    let precision = (&precision + precision.transpose()) * 0.5;
    let chol = precision
        .clone()
        .cholesky()
        .ok_or(TeachError::NotPositiveDefinite {
            what: "fused joint-space precision",
        })?;
    let delta = chol.solve(&info);
    if let Some((dim, &value)) = delta.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(TeachError::NonFiniteValue {
            what: "fused joint displacement",
            index: 0,
            dim,
            value,
        });
    }
    Ok(Combined {
        q_hat: q + &delta,
        delta,
        precision,
        chol,
    })
}

fn checked_jacobian(kin: &dyn Kinematics, q: &[f64]) -> Result<DMatrix<f64>> {
    let j = kin.tool_jacobian(q);
    if j.shape() != (6, q.len()) {
        return Err(TeachError::DimensionMismatch {
            what: "tool Jacobian columns (must be 6×dof)",
            expected: q.len(),
            got: j.ncols(),
        });
    }
    Ok(j)
}

/// The orientation-hold term: the rotation vector from the current to the held orientation
/// (base frame) as a desired angular displacement, mapped through the angular rows.
fn orientation_term(
    pose: &Isometry3<f64>,
    jac: &DMatrix<f64>,
    config: &PlannerConfig,
) -> Result<Option<InformationTerm>> {
    let Some(target) = &config.hold_orientation else {
        return Ok(None);
    };
    let err = (target * pose.rotation.inverse()).scaled_axis();
    let task = Gaussian::isotropic(
        DVector::from_column_slice(err.as_slice()),
        config.orientation_sigma_rad.powi(2),
    )?;
    let jw = jac.rows(3, 3).into_owned();
    let mapped = task_to_joint_dls(&jw, &task, config.damping)?;
    Ok(Some(InformationTerm::from_gaussian(&mapped)))
}

/// Eq. 8.25-8.26 for a box: the attractor α·n̂ away from the box's closest point (the
/// thesis's x_O) with covariance β·exp(d²)·I, d the distance to the surface. Inside the box
/// the closest point is the body point itself, so it retreats from the box centre instead;
/// `None` at the centre (no direction).
fn attractor(o: &Obstacle, p: [f64; 3], config: &PlannerConfig) -> Result<Option<Gaussian>> {
    let p = Vector3::from(p);
    let c = Vector3::from(o.closest_point([p.x, p.y, p.z]));
    let d = (p - c).norm();
    let Some(dir) = (p - c)
        .try_normalize(1e-12)
        .or_else(|| (p - Vector3::from(o.center_m)).try_normalize(1e-12))
    else {
        return Ok(None);
    };
    let variance = config.obstacle_beta * (d * d).exp();
    Ok(Some(Gaussian::isotropic(
        DVector::from_column_slice((dir * config.obstacle_alpha_m).as_slice()),
        variance,
    )?))
}

/// Obstacle attractors (eq. 8.25-8.26) for every body point within `influence_m` of an
/// obstacle, at the obstacle's closest point, mapped through that point's Jacobian.
fn obstacle_terms(
    kin: &dyn Kinematics,
    q: &[f64],
    obstacles: &[Obstacle],
    config: &PlannerConfig,
) -> Result<Vec<InformationTerm>> {
    let points = kin.body_points(q);
    let mut near = Vec::new();
    for (pi, p) in points.iter().enumerate() {
        for o in obstacles {
            if o.distance_m(*p) < config.influence_m {
                near.push((pi, o));
            }
        }
    }
    if near.is_empty() {
        return Ok(Vec::new());
    }
    let jacs = kin.body_point_jacobians(q);
    if jacs.len() != points.len() {
        return Err(TeachError::DimensionMismatch {
            what: "body point Jacobians vs body points",
            expected: points.len(),
            got: jacs.len(),
        });
    }
    let mut terms = Vec::with_capacity(near.len());
    for (pi, o) in near {
        let Some(g) = attractor(o, points[pi], config)? else {
            continue;
        };
        if jacs[pi].shape() != (3, q.len()) {
            return Err(TeachError::DimensionMismatch {
                what: "body point Jacobian columns (must be 3×dof)",
                expected: q.len(),
                got: jacs[pi].ncols(),
            });
        }
        let mapped = task_to_joint_dls(&jacs[pi], &g, config.damping)?;
        terms.push(InformationTerm::from_gaussian(&mapped));
    }
    Ok(terms)
}

/// The object constraints that contradict the others at `t_s` (see
/// [`PlannerConfig::consensus_gate_chi2`]): each one's demanded tool position is compared
/// with the product of the others' (squared Mahalanobis distance under the sum of both
/// covariances, diagonal); while the worst exceeds the gate and two or more remain, it is
/// left out (of two that disagree, the looser).
fn gated_out(
    model: &TaskModel,
    t_s: f64,
    objects: &[(String, [f64; 3])],
    is_held: &dyn Fn(&str) -> bool,
    config: &PlannerConfig,
) -> Result<Vec<String>> {
    let Some(gate) = config.consensus_gate_chi2 else {
        return Ok(Vec::new());
    };
    let mut active: Vec<(String, Vector3<f64>, Vector3<f64>)> = Vec::new();
    for c in &model.constraints {
        if c.kind != ConstraintKind::ObjectRelative || is_held(&c.name) {
            continue;
        }
        let obj = find_object(objects, &c.name)?;
        let g = c.gaussian_at(t_s, config.position_variance_floor_m2)?;
        let want = Vector3::new(obj[0] - g.mean[0], obj[1] - g.mean[1], obj[2] - g.mean[2]);
        let var = Vector3::new(g.cov[(0, 0)], g.cov[(1, 1)], g.cov[(2, 2)]);
        active.push((c.name.clone(), want, var));
    }
    let mut out = Vec::new();
    while active.len() >= 2 {
        let mut worst: Option<(usize, f64, f64)> = None;
        for i in 0..active.len() {
            let mut precision = Vector3::zeros();
            let mut info = Vector3::zeros();
            for (j, (_, want, var)) in active.iter().enumerate() {
                if j != i {
                    precision += var.map(|v| 1.0 / v);
                    info += want.component_div(var);
                }
            }
            let others = info.component_div(&precision);
            let (_, want, var) = &active[i];
            let d2: f64 = (0..3)
                .map(|k| (want[k] - others[k]).powi(2) / (var[k] + 1.0 / precision[k]))
                .sum();
            let looseness = var.sum();
            let worse = worst.is_none_or(|(_, w, l)| {
                d2 > w * (1.0 + 1e-9) || (d2 >= w * (1.0 - 1e-9) && looseness > l)
            });
            if worse {
                worst = Some((i, d2, looseness));
            }
        }
        match worst {
            Some((i, d2, _)) if d2 > gate => out.push(active.remove(i).0),
            _ => break,
        }
    }
    Ok(out)
}

/// Eq. 8.17-8.26 at one configuration: N(q̂, Σ̂) of the next step.
#[allow(clippy::too_many_arguments)]
fn combined_step(
    model: &TaskModel,
    t_s: f64,
    q: &[f64],
    kin: &dyn Kinematics,
    objects: &[(String, [f64; 3])],
    is_held: &dyn Fn(&str) -> bool,
    obstacles: &[Obstacle],
    config: &PlannerConfig,
) -> Result<Combined> {
    let pose = kin.tool_pose(q);
    let jac = checked_jacobian(kin, q)?;
    let jp = jac.rows(0, 3).into_owned();
    let x = pose.translation.vector;
    let x = DVector::from_column_slice(x.as_slice());
    let qv = DVector::from_column_slice(q);
    let gated = gated_out(model, t_s, objects, is_held, config)?;
    let mut terms = Vec::new();
    for c in &model.constraints {
        match c.kind {
            ConstraintKind::ObjectRelative => {
                if is_held(&c.name) || gated.contains(&c.name) {
                    continue;
                }
                let obj = v3(*find_object(objects, &c.name)?);
                let learned = c.gaussian_at(t_s, config.position_variance_floor_m2)?;
                let delta = obj - &x - &learned.mean;
                let task = Gaussian::new(delta, learned.cov)?;
                let mapped = task_to_joint_dls(&jp, &task, config.damping)?;
                terms.push(InformationTerm::from_gaussian(&mapped));
            }
            ConstraintKind::Joint if config.use_joint_constraints => {
                if c.dim() != q.len() {
                    return Err(TeachError::DimensionMismatch {
                        what: "joint constraint vs robot dof",
                        expected: q.len(),
                        got: c.dim(),
                    });
                }
                let learned = c.gaussian_at(t_s, config.joint_variance_floor_rad2)?;
                let delta = &learned.mean - &qv;
                terms.push(InformationTerm::from_gaussian(&Gaussian::new(
                    delta,
                    learned.cov,
                )?));
            }
            ConstraintKind::Joint => {}
        }
    }
    if let Some(term) = orientation_term(&pose, &jac, config)? {
        terms.push(term);
    }
    terms.extend(obstacle_terms(kin, q, obstacles, config)?);
    fuse_at(&qv, &terms, config.joint_prior_sigma_rad)
}

/// `q + delta`, the step scaled so that no joint moves more than `max_step`, then clamped to
/// the limits.
fn limited_step(
    q: &DVector<f64>,
    delta: &DVector<f64>,
    limits: &[(f64, f64)],
    max_step: f64,
) -> DVector<f64> {
    let largest = delta.amax();
    let scale = if largest > max_step {
        max_step / largest
    } else {
        1.0
    };
    let mut next = q + delta * scale;
    for (v, &(lo, hi)) in next.iter_mut().zip(limits) {
        *v = v.clamp(lo, hi);
    }
    next
}

fn checked_limits(kin: &dyn Kinematics) -> Result<Vec<(f64, f64)>> {
    let limits = kin.limits_rad();
    if limits.len() != kin.dof() {
        return Err(TeachError::DimensionMismatch {
            what: "joint limits vs dof",
            expected: kin.dof(),
            got: limits.len(),
        });
    }
    for &(lo, hi) in &limits {
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return Err(TeachError::InvalidConfig {
                field: "joint limits",
                value: lo,
                reason: "lower limit must not exceed the upper one",
            });
        }
    }
    Ok(limits)
}

/// The incremental (local) reproduction of eq. 8.17-8.26, one step per call.
///
/// Obstacle attractors only push along the normal of the closest surface, so the arm gets
/// around small obstacles (tested: a 6 cm cube across the path of PR2's tool) but stops in
/// front of anything wide and tall across its way (a 10 cm × 24 cm box face, a U-shape):
/// use [`plan_global`] there.
#[derive(Debug, Clone)]
pub struct Incremental {
    model: TaskModel,
    config: PlannerConfig,
    held: Option<String>,
}

impl Incremental {
    pub fn new(model: &TaskModel, config: PlannerConfig) -> Result<Self> {
        config.validate()?;
        check_model(model)?;
        Ok(Self {
            model: model.clone(),
            config,
            held: None,
        })
    }

    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The object now held by the gripper (its constraint is dropped: it moves with the
    /// hand), or `None`.
    pub fn set_held(&mut self, name: Option<&str>) {
        self.held = name.map(str::to_owned);
    }

    /// Changes the orientation the tool keeps from now on (e.g. a grasp that may turn about
    /// the vertical keeps only its tilt: the caller passes the current heading with it).
    pub fn set_hold_orientation(&mut self, hold: Option<UnitQuaternion<f64>>) {
        self.config.hold_orientation = hold;
    }

    /// Where the task wants the tool at `t_s`: the product of the active object constraints
    /// (held and gated-out ones left out). `None` when no object constraint is active.
    pub fn target_position(
        &self,
        t_s: f64,
        objects: &[(String, [f64; 3])],
    ) -> Result<Option<[f64; 3]>> {
        let held = self.held.clone();
        let gated = gated_out(
            &self.model,
            t_s,
            objects,
            &|n| held.as_deref() == Some(n),
            &self.config,
        )?;
        let skip = |n: &str| held.as_deref() == Some(n) || gated.iter().any(|g| g == n);
        Ok(
            ideal_tool_position(&self.model, t_s, objects, &skip, &self.config)?
                .map(|p| [p.x, p.y, p.z]),
        )
    }

    pub fn held(&self) -> Option<&str> {
        self.held.as_deref()
    }

    /// The next configuration for time `t_s` from `q_rad`: every object constraint at `t_s`
    /// (objects by constraint name; a missing one is an error naming it), the orientation
    /// hold, obstacle attractors for body points within `influence_m`, and the weak prior,
    /// multiplied; the mean step is scaled to `max_joint_step_rad` and clamped to the limits.
    pub fn step(
        &mut self,
        t_s: f64,
        q_rad: &[f64],
        kin: &dyn Kinematics,
        objects: &[(String, [f64; 3])],
        obstacles: &[Obstacle],
    ) -> Result<Vec<f64>> {
        check_q(kin, q_rad)?;
        let limits = checked_limits(kin)?;
        let held = self.held.clone();
        let is_held = |name: &str| held.as_deref() == Some(name);
        let c = combined_step(
            &self.model,
            t_s,
            q_rad,
            kin,
            objects,
            &is_held,
            obstacles,
            &self.config,
        )?;
        let q = DVector::from_column_slice(q_rad);
        Ok(
            limited_step(&q, &c.delta, &limits, self.config.max_joint_step_rad)
                .as_slice()
                .to_vec(),
        )
    }
}

/// Settings of [`plan_global`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalConfig {
    /// Configurations sampled per time step (before collision filtering).
    pub nodes_per_step: usize,
    /// Seed of the sampler: equal seeds give equal plans.
    pub seed: u64,
    /// How many of the previous layer's cheapest nodes seed the next layer with their
    /// incremental step (the rest of the samples come from random parents too).
    pub parents_per_step: usize,
    /// Scale of the combined covariance Σ̂ when sampling around q̂ (> 1 explores more).
    pub sample_inflation: f64,
    /// σ of the perturbation of the ideal tool position for steered samples, m.
    pub target_sigma_m: f64,
    /// Extra margin above `clearance_m` when lifting a target over (or around) an obstacle, m.
    pub lift_margin_m: f64,
    /// Interpolants checked on each joint-space edge, besides its end nodes.
    pub segment_checks: usize,
    /// Steered samples aim at the ideal tool position up to this far ahead in time, s, so
    /// that the way around an obstacle starts before the arm reaches it.
    pub lookahead_s: f64,
}

impl Default for GlobalConfig {
    fn default() -> Self {
        Self {
            nodes_per_step: 40,
            seed: 0,
            parents_per_step: 6,
            sample_inflation: 1.0,
            target_sigma_m: 0.05,
            lift_margin_m: 0.05,
            segment_checks: 3,
            lookahead_s: 2.0,
        }
    }
}

impl GlobalConfig {
    pub fn validate(&self) -> Result<()> {
        if self.nodes_per_step == 0 {
            return Err(TeachError::TooFew {
                what: "nodes_per_step",
                count: 0,
                min: 1,
            });
        }
        if self.parents_per_step == 0 || self.parents_per_step > self.nodes_per_step {
            return Err(TeachError::InvalidConfig {
                field: "parents_per_step",
                value: self.parents_per_step as f64,
                reason: "must be in 1..=nodes_per_step",
            });
        }
        positive("sample_inflation", self.sample_inflation)?;
        non_negative("target_sigma_m", self.target_sigma_m)?;
        non_negative("lift_margin_m", self.lift_margin_m)?;
        non_negative("lookahead_s", self.lookahead_s)
    }
}

/// The result of [`plan_global`]: one configuration per time step, the first being q0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalPlan {
    pub time_s: Vec<f64>,
    pub q_rad: Vec<Vec<f64>>,
    /// Sum over steps of the squared Mahalanobis distance (eq. 8.28).
    pub cost: f64,
    /// Collision-free nodes in the roadmap (q0 included).
    pub nodes: usize,
    /// Nodes whose outgoing edges were evaluated.
    pub expanded: usize,
}

struct Node {
    q: DVector<f64>,
    cost: f64,
    parent: usize,
}

fn collides(kin: &dyn Kinematics, q: &[f64], obstacles: &[Obstacle], clearance_m: f64) -> bool {
    kin.body_points(q)
        .iter()
        .any(|p| obstacles.iter().any(|o| o.distance_m(*p) < clearance_m))
}

fn first_collision<'a>(
    kin: &dyn Kinematics,
    q: &[f64],
    obstacles: &'a [Obstacle],
    clearance_m: f64,
) -> Option<&'a Obstacle> {
    let points = kin.body_points(q);
    obstacles
        .iter()
        .find(|o| points.iter().any(|p| o.distance_m(*p) < clearance_m))
}

fn segment_collides(
    kin: &dyn Kinematics,
    a: &DVector<f64>,
    b: &DVector<f64>,
    obstacles: &[Obstacle],
    clearance_m: f64,
    checks: usize,
) -> bool {
    (1..=checks).any(|i| {
        let s = i as f64 / (checks + 1) as f64;
        let q = a + (b - a) * s;
        collides(kin, q.as_slice(), obstacles, clearance_m)
    })
}

fn standard_normal(rng: &mut StdRng) -> f64 {
    // Box-Muller; 1 − u keeps the logarithm finite.
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Moves `target` out of the obstacles met on the straight tool path from `from`: the first
/// obstacle (grown by `margin`) on the path is passed over its top or (with probability ½)
/// around its nearest vertical face across the direction of travel, at the point where the
/// path meets it.
fn lift_target(
    from: Vector3<f64>,
    target: Vector3<f64>,
    obstacles: &[Obstacle],
    margin: f64,
    rng: &mut StdRng,
) -> Vector3<f64> {
    const PROBES: usize = 10;
    let travel = target - from;
    let dir = travel.try_normalize(1e-12).unwrap_or_else(Vector3::zeros);
    for i in 1..=PROBES {
        let p = from + travel * (i as f64 / PROBES as f64);
        let pa = [p.x, p.y, p.z];
        if let Some(o) = obstacles.iter().find(|o| o.distance_m(pa) < margin) {
            let mut out = p;
            let mut best: Option<(f64, usize, f64)> = None;
            if rng.random::<bool>() {
                for axis in 0..2 {
                    // Faces whose normal is across the travel: going around, not through.
                    if dir[axis].abs() > 0.5 {
                        continue;
                    }
                    for s in [-1.0, 1.0] {
                        let face = o.center_m[axis] + s * (o.half_extents_m[axis] + margin);
                        let d = (face - p[axis]).abs();
                        if best.is_none_or(|b| d < b.0) {
                            best = Some((d, axis, face));
                        }
                    }
                }
            }
            match best {
                Some((_, axis, face)) => out[axis] = face,
                None => out.z = o.top_m() + margin,
            }
            return out;
        }
    }
    target
}

/// Eq. 8.27-8.28: the whole horizon of `model` (from its first to its last time stamp, every
/// `config.dt_s`) planned at once on a layered roadmap.
///
/// Per time step t_k the planner evaluates, for every node of layer k−1, the combined
/// Gaussian N(q̂, Σ̂) of the incremental step *without* obstacle attractors (obstacles are
/// handled by collision checks). Layer k is then sampled from: the limited incremental step
/// of the `parents_per_step` cheapest nodes; samples around a parent's q̂ with covariance
/// `sample_inflation²·Σ̂`; and steps of a parent towards a perturbed ideal tool position
/// (N(x*, target_sigma²)) lifted over or around the obstacles that block the straight tool
/// path — all limited to `max_joint_step_rad` and the joint limits. Samples with a body point
/// closer than `clearance_m` to an obstacle are dropped. Each node connects to every node of
/// layer k−1 within `max_joint_step_rad` per joint whose joint-space segment is free
/// (checked at `segment_checks` interpolants); the edge cost is the squared Mahalanobis
/// distance of the node under the parent's combined Gaussian. The roadmap is a DAG in time,
/// so the search is Dijkstra with heuristic 0 processed in topological (layer) order: every
/// node's cost-to-come is exact on the roadmap, and the plan ends at the cheapest node of
/// the last layer.
///
/// `held` lists (from_s, to_s, object): while an object is held its constraint is dropped.
#[allow(clippy::too_many_arguments)]
pub fn plan_global(
    model: &TaskModel,
    kin: &dyn Kinematics,
    q0_rad: &[f64],
    objects: &[(String, [f64; 3])],
    obstacles: &[Obstacle],
    held: &[(f64, f64, String)],
    config: &PlannerConfig,
    global: &GlobalConfig,
) -> Result<GlobalPlan> {
    config.validate()?;
    global.validate()?;
    check_model(model)?;
    check_q(kin, q0_rad)?;
    let limits = checked_limits(kin)?;
    if let Some(o) = first_collision(kin, q0_rad, obstacles, config.clearance_m) {
        return Err(TeachError::StartInCollision {
            obstacle: o.name.clone(),
        });
    }
    let t0 = model.time_s[0];
    let t_end = *model.time_s.last().unwrap_or(&t0);
    let steps = ((t_end - t0) / config.dt_s - 1e-9).ceil().max(0.0) as usize;
    let times: Vec<f64> = (0..=steps)
        .map(|k| (t0 + k as f64 * config.dt_s).min(t_end))
        .collect();
    let mut rng = StdRng::seed_from_u64(global.seed);
    let max_step = config.max_joint_step_rad;
    let grown = config.clearance_m + global.lift_margin_m;

    let mut layers: Vec<Vec<Node>> = vec![vec![Node {
        q: DVector::from_column_slice(q0_rad),
        cost: 0.0,
        parent: 0,
    }]];
    let mut expanded = 0;
    for (k, &t) in times.iter().enumerate().skip(1) {
        let is_held = |name: &str| {
            held.iter()
                .any(|(from, to, h)| h == name && *from <= t && t <= *to)
        };
        let prev = &layers[k - 1];
        let combined = prev
            .iter()
            .map(|n| {
                combined_step(
                    model,
                    t,
                    n.q.as_slice(),
                    kin,
                    objects,
                    &is_held,
                    &[],
                    config,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        expanded += prev.len();
        let mut order: Vec<usize> = (0..prev.len()).collect();
        order.sort_by(|&a, &b| prev[a].cost.total_cmp(&prev[b].cost));
        let best = &order[..global.parents_per_step.min(order.len())];
        // The ideal tool positions from t_k to t_k + lookahead, for the steered samples.
        let ideal = (0..=LOOKAHEAD_SAMPLES)
            .map(|i| {
                let ahead = global.lookahead_s * i as f64 / LOOKAHEAD_SAMPLES as f64;
                ideal_tool_position(model, (t + ahead).min(t_end), objects, &is_held, config)
            })
            .collect::<Result<Option<Vec<_>>>>()?;

        let mut samples: Vec<DVector<f64>> = Vec::with_capacity(global.nodes_per_step);
        for &i in best {
            samples.push(limited_step(
                &prev[i].q,
                &combined[i].delta,
                &limits,
                max_step,
            ));
        }
        let mut slot = 0usize;
        while samples.len() < global.nodes_per_step {
            slot += 1;
            let parent = if rng.random_range(0..4) == 0 {
                best[rng.random_range(0..best.len())]
            } else {
                rng.random_range(0..prev.len())
            };
            let q_parent = &prev[parent].q;
            let c = &combined[parent];
            match &ideal {
                Some(ahead) if slot.is_multiple_of(2) => {
                    let x_star = ahead[rng.random_range(0..ahead.len())];
                    let pose = kin.tool_pose(q_parent.as_slice());
                    let x = pose.translation.vector;
                    let noise = Vector3::from_fn(|_, _| standard_normal(&mut rng));
                    let target = x_star + noise * global.target_sigma_m;
                    let target = lift_target(x, target, obstacles, grown, &mut rng);
                    let delta = steer(kin, q_parent.as_slice(), &pose, target, config)?;
                    samples.push(limited_step(q_parent, &delta, &limits, max_step));
                }
                _ => {
                    let z = DVector::from_fn(q_parent.len(), |_, _| standard_normal(&mut rng));
                    // Λ = L·Lᵀ ⇒ L⁻ᵀz ~ N(0, Λ⁻¹ = Σ̂).
                    let l_t = c.chol.l().transpose();
                    let offset = l_t.solve_upper_triangular(&z).unwrap_or(z);
                    let delta = &c.delta + offset * global.sample_inflation;
                    samples.push(limited_step(q_parent, &delta, &limits, max_step));
                }
            }
        }

        let mut layer = Vec::with_capacity(samples.len());
        for q in samples {
            if collides(kin, q.as_slice(), obstacles, config.clearance_m) {
                continue;
            }
            let mut candidates: Vec<(f64, usize)> = prev
                .iter()
                .enumerate()
                .filter(|(_, p)| (&q - &p.q).amax() <= max_step + STEP_TOLERANCE_RAD)
                .map(|(i, p)| (p.cost + combined[i].mahalanobis_sq(&q), i))
                .collect();
            candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
            let found = candidates.into_iter().find(|&(_, i)| {
                !segment_collides(
                    kin,
                    &prev[i].q,
                    &q,
                    obstacles,
                    config.clearance_m,
                    global.segment_checks,
                )
            });
            if let Some((cost, parent)) = found {
                layer.push(Node { q, cost, parent });
            }
        }
        if layer.is_empty() {
            return Err(TeachError::RoadmapCut { step: k, time_s: t });
        }
        layers.push(layer);
    }

    let nodes = layers.iter().map(Vec::len).sum();
    let last = layers.last().map_or(&[][..], Vec::as_slice);
    let (mut index, cost) = last
        .iter()
        .enumerate()
        .map(|(i, n)| (i, n.cost))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0));
    let mut q_rad = vec![Vec::new(); layers.len()];
    for k in (0..layers.len()).rev() {
        let node = &layers[k][index];
        q_rad[k] = node.q.as_slice().to_vec();
        index = node.parent;
    }
    Ok(GlobalPlan {
        time_s: times,
        q_rad,
        cost,
        nodes,
        expanded,
    })
}

/// Joint displacement that moves the tool towards `target` (DLS through the position rows,
/// with the orientation hold and the weak prior).
fn steer(
    kin: &dyn Kinematics,
    q: &[f64],
    pose: &Isometry3<f64>,
    target: Vector3<f64>,
    config: &PlannerConfig,
) -> Result<DVector<f64>> {
    let jac = checked_jacobian(kin, q)?;
    let jp = jac.rows(0, 3).into_owned();
    let dx = target - pose.translation.vector;
    let task = Gaussian::isotropic(
        DVector::from_column_slice(dx.as_slice()),
        config.position_variance_floor_m2,
    )?;
    let mut terms = vec![InformationTerm::from_gaussian(&task_to_joint_dls(
        &jp,
        &task,
        config.damping,
    )?)];
    if let Some(term) = orientation_term(pose, &jac, config)? {
        terms.push(term);
    }
    let c = fuse_at(
        &DVector::from_column_slice(q),
        &terms,
        config.joint_prior_sigma_rad,
    )?;
    Ok(c.delta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obstacle_geometry() {
        let o = Obstacle::cuboid("b", [1.0, 0.0, 0.0], [0.5, 0.5, 0.5]).unwrap();
        assert_eq!(o.closest_point([3.0, 0.2, -2.0]), [1.5, 0.2, -0.5]);
        assert!((o.distance_m([2.5, 0.0, 0.0]) - 1.0).abs() < 1e-15);
        assert_eq!(o.distance_m([1.2, 0.1, 0.1]), 0.0);
        assert!(Obstacle::cuboid("b", [0.0; 3], [-1.0, 0.0, 0.0]).is_err());
        assert!(Obstacle::cuboid("b", [f64::NAN, 0.0, 0.0], [1.0; 3]).is_err());
    }

    #[test]
    fn u_shape_walls_enclose_a_pocket_open_towards_the_given_side() {
        let walls = u_shape("u", [1.0, 0.0, 0.5], [-1.0, 0.0, 0.0], 0.4, 0.3, 0.2, 0.02).unwrap();
        assert_eq!(walls.len(), 3);
        let inside = |p: [f64; 3]| walls.iter().any(|w| w.distance_m(p) == 0.0);
        // Back wall on the far (+x) side, side walls at y = ±0.19, nothing at the opening.
        assert!(inside([1.14, 0.0, 0.5]));
        assert!(inside([1.0, 0.19, 0.5]));
        assert!(inside([1.0, -0.19, 0.5]));
        assert!(!inside([1.0, 0.0, 0.5]));
        assert!(!inside([0.86, 0.0, 0.5]));
        assert!(!inside([1.0, 0.0, 0.65]));
        let min_x = walls
            .iter()
            .map(|w| w.center_m[0] - w.half_extents_m[0])
            .fold(f64::INFINITY, f64::min);
        assert!((min_x - 0.85).abs() < 1e-12);
        assert!(u_shape("u", [0.0; 3], [0.6, 0.8, 0.0], 0.4, 0.3, 0.2, 0.02).is_err());
        assert!(u_shape("u", [0.0; 3], [0.0, 0.0, 1.0], 0.4, 0.3, 0.2, 0.02).is_err());
        assert!(u_shape("u", [0.0; 3], [0.0, 1.0, 0.0], 0.04, 0.3, 0.2, 0.02).is_err());
    }

    #[test]
    fn config_validation() {
        assert!(PlannerConfig::default().validate().is_ok());
        for bad in [
            PlannerConfig {
                dt_s: 0.0,
                ..PlannerConfig::default()
            },
            PlannerConfig {
                influence_m: 0.01,
                ..PlannerConfig::default()
            },
            PlannerConfig {
                max_joint_step_rad: f64::NAN,
                ..PlannerConfig::default()
            },
        ] {
            assert!(bad.validate().is_err());
        }
        assert!(GlobalConfig::default().validate().is_ok());
        assert!(
            GlobalConfig {
                nodes_per_step: 0,
                ..GlobalConfig::default()
            }
            .validate()
            .is_err()
        );
    }

    /// A planar 3-link arm in the x-y plane (unit links), to exercise the step limits.
    struct Planar;

    impl Kinematics for Planar {
        fn dof(&self) -> usize {
            3
        }
        fn tool_pose(&self, q: &[f64]) -> Isometry3<f64> {
            let (mut x, mut y, mut a) = (0.0, 0.0, 0.0);
            for qi in q {
                a += qi;
                x += a.cos();
                y += a.sin();
            }
            Isometry3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, a))
        }
        fn tool_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
            let mut j = DMatrix::zeros(6, 3);
            let mut angles = [0.0; 3];
            let mut a = 0.0;
            for (i, qi) in q.iter().enumerate() {
                a += qi;
                angles[i] = a;
            }
            for col in 0..3 {
                for angle in &angles[col..] {
                    j[(0, col)] -= angle.sin();
                    j[(1, col)] += angle.cos();
                }
                j[(5, col)] = 1.0;
            }
            j
        }
        fn limits_rad(&self) -> Vec<(f64, f64)> {
            vec![(-3.0, 3.0), (-2.5, 2.5), (-0.2, 0.2)]
        }
    }

    fn point_task(goal_relative_var: f64) -> TaskModel {
        use crate::constraints::ConstraintModel;
        let time_s: Vec<f64> = (0..=10).map(|k| k as f64 * 0.1).collect();
        TaskModel {
            time_s: time_s.clone(),
            demonstrations: 2,
            constraints: vec![ConstraintModel {
                name: "goal".into(),
                kind: ConstraintKind::ObjectRelative,
                time_s,
                mean: DMatrix::zeros(11, 3),
                variance: DMatrix::from_element(11, 3, goal_relative_var),
            }],
        }
    }

    #[test]
    fn incremental_step_is_limited_and_errors_name_the_missing_object() {
        let model = point_task(0.0);
        let mut inc = Incremental::new(&model, PlannerConfig::default()).unwrap();
        let q = [0.3, 0.4, 0.1];
        let objects = vec![("goal".to_string(), [-1.0, 1.5, 0.0])];
        let next = inc.step(0.5, &q, &Planar, &objects, &[]).unwrap();
        let largest = next
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(largest <= 0.1 + 1e-12, "step {largest}");
        assert!((-0.2..=0.2).contains(&next[2]));
        assert_eq!(
            inc.step(0.5, &q, &Planar, &[], &[]),
            Err(TeachError::MissingObject {
                constraint: "goal".into()
            })
        );
        // Held: the constraint is dropped and only the prior is left, so the arm stays.
        inc.set_held(Some("goal"));
        assert_eq!(inc.step(0.5, &q, &Planar, &[], &[]).unwrap(), q.to_vec());
        assert!(matches!(
            inc.step(0.5, &q[..2], &Planar, &objects, &[]),
            Err(TeachError::DimensionMismatch { .. })
        ));
    }

    #[test]
    fn planar_incremental_converges_and_global_plans_the_same_free_task() {
        let model = point_task(0.0);
        let config = PlannerConfig::default();
        let goal = [0.5, 2.2, 0.0];
        let objects = vec![("goal".to_string(), goal)];
        let mut inc = Incremental::new(&model, config.clone()).unwrap();
        let mut q = vec![0.2, 0.5, 0.0];
        for _ in 0..60 {
            q = inc.step(1.0, &q, &Planar, &objects, &[]).unwrap();
        }
        let x = Planar.tool_pose(&q).translation.vector;
        assert!((x - Vector3::from(goal)).norm() < 1e-3, "{x:?}");

        let model = TaskModel {
            time_s: (0..=40).map(|k| k as f64 * 0.1).collect(),
            constraints: vec![crate::constraints::ConstraintModel {
                time_s: (0..=40).map(|k| k as f64 * 0.1).collect(),
                mean: DMatrix::zeros(41, 3),
                variance: DMatrix::from_element(41, 3, 0.0),
                ..model.constraints[0].clone()
            }],
            ..model
        };
        let plan = plan_global(
            &model,
            &Planar,
            &[0.2, 0.5, 0.0],
            &objects,
            &[],
            &[],
            &config,
            &GlobalConfig {
                nodes_per_step: 10,
                parents_per_step: 3,
                ..GlobalConfig::default()
            },
        )
        .unwrap();
        assert_eq!(plan.q_rad.len(), 41);
        let end = Planar
            .tool_pose(plan.q_rad.last().unwrap())
            .translation
            .vector;
        assert!((end - Vector3::from(goal)).norm() < 0.01, "{end:?}");
        for w in plan.q_rad.windows(2) {
            let d = w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(d <= 0.1 + 1e-9);
        }
    }

    /// Only the last joint of the planar arm may move, and the tool sits in a box-shaped
    /// cavity narrower than one step: every sample collides, so the roadmap is cut at step 1.
    #[test]
    fn a_roadmap_without_free_samples_is_reported_where_it_was_cut() {
        struct LastJointOnly([f64; 3]);
        impl Kinematics for LastJointOnly {
            fn dof(&self) -> usize {
                3
            }
            fn tool_pose(&self, q: &[f64]) -> Isometry3<f64> {
                Planar.tool_pose(q)
            }
            fn tool_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
                Planar.tool_jacobian(q)
            }
            fn limits_rad(&self) -> Vec<(f64, f64)> {
                vec![(self.0[0], self.0[0]), (self.0[1], self.0[1]), (-3.0, 3.0)]
            }
        }
        let q0 = [0.2, 0.5, 0.0];
        let arm = LastJointOnly(q0);
        let x = arm.tool_pose(&q0).translation.vector;
        let config = PlannerConfig::default();
        let gap = config.clearance_m + 0.0005;
        let walls: Vec<Obstacle> = (0..3)
            .flat_map(|axis| {
                [-1.0, 1.0].map(|s| {
                    let mut c = [x.x, x.y, x.z];
                    c[axis] += s * (gap + 0.01);
                    let mut h = [gap + 0.02; 3];
                    h[axis] = 0.01;
                    Obstacle::cuboid(format!("wall{axis}{s}"), c, h).unwrap()
                })
            })
            .collect();
        assert!(!collides(&arm, &q0, &walls, config.clearance_m));
        let objects = vec![("goal".to_string(), [0.5, 2.2, 0.0])];
        assert_eq!(
            plan_global(
                &point_task(0.0),
                &arm,
                &q0,
                &objects,
                &walls,
                &[],
                &config,
                &GlobalConfig {
                    nodes_per_step: 10,
                    parents_per_step: 2,
                    ..GlobalConfig::default()
                },
            ),
            Err(TeachError::RoadmapCut {
                step: 1,
                time_s: 0.1
            })
        );
    }
}
