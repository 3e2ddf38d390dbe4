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
    /// Spheres `(centre, radius)` that cover the arm, for [`plan_global`]'s collision checks
    /// (default: the body points as spheres of radius 0). A body point keeps `clearance_m`
    /// from an obstacle, but a link between two of them, or thicker than the clearance,
    /// may still sweep through a thin wall: an arm whose links are that thick covers them
    /// with spheres here.
    fn collision_spheres(&self, q_rad: &[f64]) -> Vec<([f64; 3], f64)> {
        self.body_points(q_rad)
            .into_iter()
            .map(|p| (p, 0.0))
            .collect()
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
    /// `Some(σ)`: the hold keeps the tool's tilt, but the tool may turn about the vertical
    /// (the base frame's z) by about σ per step, rad, wherever the arm finds that easier (a
    /// round object held upright); `None`: the heading is held like the rest.
    #[serde(default)]
    pub heading_sigma_rad: Option<f64>,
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
    /// Joints closer than this to a limit get a Gaussian on their step that pushes them back
    /// to this margin (σ the margin, rad), so the arm's redundancy keeps them off their
    /// stops: a step clamped at a stop turns the rest of the motion aside (PR2's wrist at its
    /// stop turned the hand's rise after a place into a sweep that tipped the mug). Used by
    /// the incremental steps; the roadmap of [`plan_global`] keeps its samples within the
    /// limits itself. `None`: off (the thesis's product).
    #[serde(default = "default_joint_limit_margin")]
    pub joint_limit_margin_rad: Option<f64>,
    /// Consensus gate (squared Mahalanobis distance, 3 degrees of freedom): an object
    /// constraint whose demanded tool position contradicts the product of the others by
    /// more than this is left out of the step. A Gaussian product weighs a far-off demand
    /// by its variance only, so an object that did not matter at that moment of the
    /// demonstrations, but moved little between them (table_b while grasping), still pulls
    /// the hand by its full displacement times a small weight: with the tables swapped,
    /// 1.2 m × 2 % = 3-5 cm off the mug. `None`: the plain product of the thesis.
    pub consensus_gate_chi2: Option<f64>,
}

#[allow(clippy::unnecessary_wraps)]
fn default_joint_limit_margin() -> Option<f64> {
    Some(0.4)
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
            heading_sigma_rad: None,
            orientation_sigma_rad: 0.01,
            obstacle_alpha_m: 0.05,
            obstacle_beta: 1e-5,
            clearance_m: 0.05,
            influence_m: 0.15,
            max_joint_step_rad: 0.1,
            joint_prior_sigma_rad: 1.0,
            joint_limit_margin_rad: default_joint_limit_margin(),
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
        if let Some(h) = self.heading_sigma_rad {
            positive("heading_sigma_rad", h)?;
        }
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
        if let Some(m) = self.joint_limit_margin_rad {
            positive("joint_limit_margin_rad", m)?;
        }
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

/// Which way a tool points in the horizontal plane (its x axis, or its z axis when x is
/// vertical), rad.
fn heading_rad(r: &UnitQuaternion<f64>) -> f64 {
    let x = r * Vector3::x();
    let a = if x.xy().norm() > 1e-6 {
        x
    } else {
        r * Vector3::z()
    };
    a.y.atan2(a.x)
}

/// The orientation-hold term: the rotation vector from the current to the held orientation
/// (base frame; with [`PlannerConfig::heading_sigma_rad`] turned to the current heading, and
/// the turn about the vertical that loose) as a desired angular displacement, mapped
/// through the angular rows.
fn orientation_term(
    pose: &Isometry3<f64>,
    jac: &DMatrix<f64>,
    config: &PlannerConfig,
) -> Result<Option<InformationTerm>> {
    let Some(target) = &config.hold_orientation else {
        return Ok(None);
    };
    let variance = config.orientation_sigma_rad.powi(2);
    let task = match config.heading_sigma_rad {
        None => {
            let err = (target * pose.rotation.inverse()).scaled_axis();
            Gaussian::isotropic(DVector::from_column_slice(err.as_slice()), variance)?
        }
        Some(h) => {
            let turned = UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                heading_rad(&pose.rotation) - heading_rad(target),
            ) * target;
            let err = (turned * pose.rotation.inverse()).scaled_axis();
            let cov = DVector::from_column_slice(&[variance, variance, h * h]);
            Gaussian::new(
                DVector::from_column_slice(err.as_slice()),
                DMatrix::from_diagonal(&cov),
            )?
        }
    };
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
    left_out: &dyn Fn(&str) -> bool,
    config: &PlannerConfig,
) -> Result<Vec<String>> {
    let Some(gate) = config.consensus_gate_chi2 else {
        return Ok(Vec::new());
    };
    let mut active: Vec<(String, Vector3<f64>, Vector3<f64>)> = Vec::new();
    for c in &model.constraints {
        if c.kind != ConstraintKind::ObjectRelative || left_out(&c.name) {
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

/// Per joint closer than `margin_rad` to a limit, a Gaussian on its step with the missing
/// margin as mean (toward the middle of a range narrower than two margins) and the margin as
/// σ (see [`PlannerConfig::joint_limit_margin_rad`]).
fn limit_terms(q: &[f64], limits: &[(f64, f64)], margin_rad: f64) -> Vec<InformationTerm> {
    let n = q.len();
    let precision = 1.0 / (margin_rad * margin_rad);
    q.iter()
        .zip(limits)
        .enumerate()
        .filter_map(|(j, (&qj, &(lo, hi)))| {
            // A range narrower than two margins: toward its middle.
            let push = if hi - lo < 2.0 * margin_rad {
                let mid = 0.5 * (lo + hi);
                if (qj - mid).abs() < 1e-12 {
                    return None;
                }
                mid - qj
            } else if qj - lo < margin_rad {
                margin_rad - (qj - lo)
            } else if hi - qj < margin_rad {
                -(margin_rad - (hi - qj))
            } else {
                return None;
            };
            let mut p = DMatrix::<f64>::zeros(n, n);
            p[(j, j)] = precision;
            let mut information = DVector::<f64>::zeros(n);
            information[j] = push * precision;
            Some(InformationTerm {
                precision: p,
                information,
            })
        })
        .collect()
}

/// Eq. 8.17-8.26 at one configuration: N(q̂, Σ̂) of the next step.
#[allow(clippy::too_many_arguments)]
fn combined_step(
    model: &TaskModel,
    t_s: f64,
    q: &[f64],
    kin: &dyn Kinematics,
    objects: &[(String, [f64; 3])],
    left_out: &dyn Fn(&str) -> bool,
    obstacles: &[Obstacle],
    config: &PlannerConfig,
) -> Result<Combined> {
    let pose = kin.tool_pose(q);
    let jac = checked_jacobian(kin, q)?;
    let jp = jac.rows(0, 3).into_owned();
    let x = pose.translation.vector;
    let x = DVector::from_column_slice(x.as_slice());
    let qv = DVector::from_column_slice(q);
    let gated = gated_out(model, t_s, objects, left_out, config)?;
    let mut terms = Vec::new();
    for c in &model.constraints {
        match c.kind {
            ConstraintKind::ObjectRelative => {
                if left_out(&c.name) || gated.contains(&c.name) {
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
    if let Some(margin) = config.joint_limit_margin_rad {
        terms.extend(limit_terms(q, &kin.limits_rad(), margin));
    }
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
    focus: Option<String>,
}

impl Incremental {
    pub fn new(model: &TaskModel, config: PlannerConfig) -> Result<Self> {
        config.validate()?;
        check_model(model)?;
        Ok(Self {
            model: model.clone(),
            config,
            held: None,
            focus: None,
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

    /// While set, of the object constraints only this object's guides the hand (with the
    /// orientation hold, the obstacles and the prior): the last approach to what the gripper
    /// is about to take or put down closes in on that object alone. A product of Gaussians
    /// weighs an object that did not matter then by its variance only, and one that moved
    /// little between the demonstrations (the table the mug stood on) pulls the hand by its
    /// displacement in the new layout: a centimetre or two, enough for fingers with a few
    /// millimetres to spare around the mug to land on its rim.
    pub fn set_focus(&mut self, name: Option<&str>) {
        self.focus = name.map(str::to_owned);
    }

    pub fn focus(&self) -> Option<&str> {
        self.focus.as_deref()
    }

    /// Object constraints left out now: the held object's, and all but the focus's.
    fn skipped(&self) -> impl Fn(&str) -> bool + '_ {
        move |name: &str| {
            self.held.as_deref() == Some(name) || self.focus.as_deref().is_some_and(|f| f != name)
        }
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
        let skipped = self.skipped();
        let gated = gated_out(&self.model, t_s, objects, &skipped, &self.config)?;
        let skip = |n: &str| skipped(n) || gated.iter().any(|g| g == n);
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
        let skipped = self.skipped();
        let c = combined_step(
            &self.model,
            t_s,
            q_rad,
            kin,
            objects,
            &skipped,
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
    /// The shapes of the objects the arm carries (while `held` says an object is held, its
    /// spheres move with the tool and are checked against the obstacles like the arm): a mug
    /// hangs below the hand, and a plan that keeps only the hand clear drags it over the top
    /// of what it passes.
    #[serde(default)]
    pub held_shapes: Vec<HeldShape>,
    /// Plan from this time of the task on (`q0_rad` is the arm then), e.g. to plan the rest
    /// again after the arm left the plan; `None`: from the model's first time stamp.
    #[serde(default)]
    pub from_s: Option<f64>,
}

/// A carried object's shape for [`plan_global`]'s collision checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldShape {
    /// The object, named as in `held`.
    pub object: String,
    /// Spheres in the tool frame (the frame of [`Kinematics::tool_pose`]): centre x, y, z
    /// and radius, m.
    pub spheres_tool_m: Vec<[f64; 4]>,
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
            held_shapes: Vec::new(),
            from_s: None,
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
        non_negative("lookahead_s", self.lookahead_s)?;
        if let Some(t) = self.from_s
            && !t.is_finite()
        {
            return Err(TeachError::InvalidConfig {
                field: "from_s",
                value: t,
                reason: "must be finite",
            });
        }
        for shape in &self.held_shapes {
            for s in &shape.spheres_tool_m {
                for &v in &s[..3] {
                    if !v.is_finite() {
                        return Err(TeachError::InvalidConfig {
                            field: "held_shapes spheres_tool_m",
                            value: v,
                            reason: "sphere centres must be finite",
                        });
                    }
                }
                non_negative("held_shapes sphere radius", s[3])?;
            }
        }
        Ok(())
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

/// The arm's collision spheres at `q`, and the spheres of the objects it holds (tool frame),
/// in the base frame.
fn spheres(kin: &dyn Kinematics, q: &[f64], held: &[[f64; 4]]) -> Vec<([f64; 3], f64)> {
    let mut out = kin.collision_spheres(q);
    if !held.is_empty() {
        let tool = kin.tool_pose(q);
        out.extend(held.iter().map(|s| {
            let c = tool * nalgebra::Point3::new(s[0], s[1], s[2]);
            ([c.x, c.y, c.z], s[3])
        }));
    }
    out
}

fn collides(
    kin: &dyn Kinematics,
    q: &[f64],
    obstacles: &[Obstacle],
    clearance_m: f64,
    held: &[[f64; 4]],
) -> bool {
    first_collision(kin, q, obstacles, clearance_m, held).is_some()
}

fn first_collision<'a>(
    kin: &dyn Kinematics,
    q: &[f64],
    obstacles: &'a [Obstacle],
    clearance_m: f64,
    held: &[[f64; 4]],
) -> Option<&'a Obstacle> {
    if obstacles.is_empty() {
        return None;
    }
    let spheres = spheres(kin, q, held);
    obstacles.iter().find(|o| {
        spheres
            .iter()
            .any(|(p, r)| o.distance_m(*p) < clearance_m + r)
    })
}

fn segment_collides(
    kin: &dyn Kinematics,
    a: &DVector<f64>,
    b: &DVector<f64>,
    obstacles: &[Obstacle],
    clearance_m: f64,
    held: &[[f64; 4]],
    checks: usize,
) -> bool {
    (1..=checks).any(|i| {
        let s = i as f64 / (checks + 1) as f64;
        let q = a + (b - a) * s;
        collides(kin, q.as_slice(), obstacles, clearance_m, held)
    })
}

/// The spheres (tool frame) of the objects held at `t_s`.
fn held_spheres(held: &[(f64, f64, String)], shapes: &[HeldShape], t_s: f64) -> Vec<[f64; 4]> {
    shapes
        .iter()
        .filter(|shape| {
            held.iter()
                .any(|(from, to, h)| *h == shape.object && *from <= t_s && t_s <= *to)
        })
        .flat_map(|shape| shape.spheres_tool_m.iter().copied())
        .collect()
}

fn standard_normal(rng: &mut StdRng) -> f64 {
    // Box-Muller; 1 − u keeps the logarithm finite.
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Per obstacle, the bounding box of the group it belongs to: boxes closer to each other than
/// `gap_m` (directly or through others) are one group. The walls of a U are passed as one
/// obstacle: going around one wall alone leads into the pocket.
fn obstacle_groups(obstacles: &[Obstacle], gap_m: f64) -> Vec<Obstacle> {
    let n = obstacles.len();
    let mut group: Vec<usize> = (0..n).collect();
    let box_gap = |a: &Obstacle, b: &Obstacle| {
        (0..3)
            .map(|i| {
                let d = (a.center_m[i] - b.center_m[i]).abs()
                    - a.half_extents_m[i]
                    - b.half_extents_m[i];
                d.max(0.0).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    };
    // Label propagation until no two close boxes carry different labels.
    let mut changed = true;
    while changed {
        changed = false;
        for i in 0..n {
            for j in 0..n {
                if group[j] < group[i] && box_gap(&obstacles[i], &obstacles[j]) < gap_m {
                    group[i] = group[j];
                    changed = true;
                }
            }
        }
    }
    (0..n)
        .map(|i| {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for (o, _) in obstacles
                .iter()
                .zip(&group)
                .filter(|(_, g)| **g == group[i])
            {
                for k in 0..3 {
                    lo[k] = lo[k].min(o.center_m[k] - o.half_extents_m[k]);
                    hi[k] = hi[k].max(o.center_m[k] + o.half_extents_m[k]);
                }
            }
            Obstacle {
                name: obstacles[i].name.clone(),
                center_m: std::array::from_fn(|k| 0.5 * (lo[k] + hi[k])),
                half_extents_m: std::array::from_fn(|k| 0.5 * (hi[k] - lo[k])),
            }
        })
        .collect()
}

/// Moves `target` out of the obstacles met on the straight tool path from `from`: the group
/// (`groups`, see [`obstacle_groups`]) of the first obstacle on the path (grown by the larger
/// margin) is passed over its top (`over_m` above it) or (with probability ½) around its
/// nearest vertical face across the direction of travel, or one the tool is beyond and
/// moving away from (`side_m` beside it), from the last point of the path before it.
fn lift_target(
    from: Vector3<f64>,
    target: Vector3<f64>,
    obstacles: &[Obstacle],
    groups: &[Obstacle],
    (over_m, side_m): (f64, f64),
    rng: &mut StdRng,
) -> Vector3<f64> {
    const PROBES: usize = 10;
    // A tool this close to a face (or the top) is at it.
    const AT_FACE_M: f64 = 0.01;
    let margin = over_m.max(side_m);
    let travel = target - from;
    let dir = travel.try_normalize(1e-12).unwrap_or_else(Vector3::zeros);
    // The detour starts where the path is still clear: sideways or up first, then across
    // (moving sideways where the path already meets a U leads into its pocket).
    let mut p = from;
    for i in 1..=PROBES {
        let probe = from + travel * (i as f64 / PROBES as f64);
        let pa = [probe.x, probe.y, probe.z];
        if let Some(k) = obstacles.iter().position(|o| o.distance_m(pa) < margin) {
            let o = &groups[k];
            let mut out = p;
            let mut best: Option<(f64, usize, f64)> = None;
            if rng.random::<bool>() {
                for axis in 0..2 {
                    for s in [-1.0, 1.0] {
                        // Faces whose normal is across the travel (going around, not
                        // through), or that the tool is already beyond and moving away
                        // from (rounding a corner).
                        let bound = o.center_m[axis] + s * o.half_extents_m[axis];
                        let beyond = s * (from[axis] - bound) > 0.0 && s * dir[axis] > 0.0;
                        if dir[axis].abs() > 0.5 && !beyond {
                            continue;
                        }
                        let face = bound + s * side_m;
                        let d = (face - p[axis]).abs();
                        if best.is_none_or(|b| d < b.0) {
                            best = Some((d, axis, face));
                        }
                    }
                }
            }
            // Once there, along the face (or over the top) towards the target.
            if let Some((_, axis, face)) = best {
                let s = (face - o.center_m[axis]).signum();
                if s * (from[axis] - face) >= -AT_FACE_M {
                    out = target;
                }
                out[axis] = face;
            } else {
                let top = o.top_m() + over_m;
                if from.z >= top - AT_FACE_M {
                    out = target;
                }
                out.z = out.z.max(top);
            }
            return out;
        }
        p = probe;
    }
    target
}

/// The ideal tool path bent around what blocks it, two ways: where it runs within the
/// margins (`margins[k]`: over the top, beside a face) of an obstacle group's hull, raised
/// over the hull, and moved beside the hull's face across the travel through it that is
/// nearest; elsewhere the ideal path itself (`None` where it is).
fn detours(
    ideal: &[Option<Vector3<f64>>],
    margins: &[(f64, f64)],
    hulls: &[Obstacle],
) -> [Vec<Option<Vector3<f64>>>; 2] {
    let mut over = ideal.to_vec();
    let mut around = ideal.to_vec();
    let blocked = |k: usize| {
        let p = ideal[k]?;
        let m = margins[k].0.max(margins[k].1);
        hulls.iter().position(|h| h.distance_m([p.x, p.y, p.z]) < m)
    };
    let mut k = 0;
    while k < ideal.len() {
        let Some(h) = blocked(k) else {
            k += 1;
            continue;
        };
        let start = k;
        while k < ideal.len() && blocked(k) == Some(h) {
            k += 1;
        }
        let hull = &hulls[h];
        for (j, p) in over.iter_mut().enumerate().take(k).skip(start) {
            if let Some(p) = p {
                p.z = p.z.max(hull.top_m() + margins[j].0);
            }
        }
        // The travel through the hull, from before it to after it.
        let before = ideal[start.saturating_sub(1)];
        let after = ideal[k.min(ideal.len() - 1)];
        let (Some(a), Some(b)) = (before, after) else {
            continue;
        };
        let travel = (b - a).xy();
        let Some(dir) = travel.try_normalize(1e-2) else {
            continue;
        };
        let mut best: Option<(f64, usize, f64)> = None;
        for axis in 0..2 {
            if dir[axis].abs() > 0.5 {
                continue;
            }
            for sign in [-1.0, 1.0] {
                let bound = hull.center_m[axis] + sign * hull.half_extents_m[axis];
                let cost: f64 = (start..k)
                    .filter_map(|j| Some((ideal[j]?[axis] - bound - sign * margins[j].1).abs()))
                    .sum();
                if best.is_none_or(|b| cost < b.0) {
                    best = Some((cost, axis, sign));
                }
            }
        }
        if let Some((_, axis, sign)) = best {
            let bound = hull.center_m[axis] + sign * hull.half_extents_m[axis];
            for (j, p) in around.iter_mut().enumerate().take(k).skip(start) {
                if let Some(p) = p {
                    let face = bound + sign * margins[j].1;
                    p[axis] = if sign > 0.0 {
                        p[axis].max(face)
                    } else {
                        p[axis].min(face)
                    };
                }
            }
        }
    }
    [over, around]
}

/// Eq. 8.27-8.28: the whole horizon of `model` (from its first time stamp, or
/// [`GlobalConfig::from_s`], to its last, every `config.dt_s`) planned at once on a layered
/// roadmap.
///
/// Per time step t_k the planner evaluates, for every node of layer k−1, the combined
/// Gaussian N(q̂, Σ̂) of the incremental step *without* obstacle attractors (obstacles are
/// handled by collision checks). Layer k is then sampled from: the limited incremental step
/// of the `parents_per_step` cheapest nodes; the cheapest node staying where it is (a layer
/// that finds no way on waits for a detour to open rather than cutting the roadmap);
/// samples around a parent's q̂ with covariance `sample_inflation²·Σ̂` (parents taken in a
/// shuffled cycle, so a detour's few nodes are not crowded out by the cheap ones); and
/// steps of a parent towards a perturbed tool position ahead (N(x*, target_sigma²)) on one
/// of three guide paths — the ideal tool path, and the same raised over and bent beside
/// the hulls of the obstacle groups it runs through ([`obstacle_groups`]: a U's walls are
/// passed as one) — lifted over or around what still blocks the straight way there — all
/// limited to `max_joint_step_rad` and the joint limits. Samples with a collision sphere of
/// the arm ([`Kinematics::collision_spheres`]) or of what it holds then
/// ([`GlobalConfig::held_shapes`]) closer than `clearance_m` to an obstacle are dropped.
/// Each node connects to every node of layer k−1 within `max_joint_step_rad` per joint whose
/// joint-space segment is free (checked at `segment_checks` interpolants); the edge cost is
/// the squared Mahalanobis distance of the node under the parent's combined Gaussian. The roadmap is a DAG in time,
/// so the search is Dijkstra with heuristic 0 processed in topological (layer) order: every
/// node's cost-to-come is exact on the roadmap, and the plan ends at the cheapest node of
/// the last layer.
///
/// `held` lists (from_s, to_s, object): while an object is held its constraint is dropped,
/// and its shape, if [`GlobalConfig::held_shapes`] has one, is kept clear of the obstacles.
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
    let t_end = *model.time_s.last().unwrap_or(&model.time_s[0]);
    let t0 = global.from_s.map_or(model.time_s[0], |t| t.min(t_end));
    let held0 = held_spheres(held, &global.held_shapes, t0);
    if let Some(o) = first_collision(kin, q0_rad, obstacles, config.clearance_m, &held0) {
        return Err(TeachError::StartInCollision {
            obstacle: o.name.clone(),
        });
    }
    let steps = ((t_end - t0) / config.dt_s - 1e-9).ceil().max(0.0) as usize;
    let times: Vec<f64> = (0..=steps)
        .map(|k| (t0 + k as f64 * config.dt_s).min(t_end))
        .collect();
    let mut rng = StdRng::seed_from_u64(global.seed);
    let max_step = config.max_joint_step_rad;
    let grown = config.clearance_m + global.lift_margin_m;
    let groups = obstacle_groups(obstacles, 2.0 * grown);
    // The tool's own thickness: the spheres that contain the tool point.
    let tool_radius = {
        let x = kin.tool_pose(q0_rad).translation.vector;
        kin.collision_spheres(q0_rad)
            .iter()
            .filter(|(c, r)| (Vector3::from(*c) - x).norm() <= *r)
            .map(|(_, r)| *r)
            .fold(0.0, f64::max)
    };
    // A held object stays where the hand lets it go: where the task wants the hand then,
    // plus where the object was relative to the hand.
    let mut placed: Vec<(f64, &str, [f64; 3])> = Vec::new();
    for (_, to, name) in held {
        let holding = |n: &str| n == name.as_str();
        let Some(hand) = ideal_tool_position(model, *to, objects, &holding, config)? else {
            continue;
        };
        let Some(c) = model.constraint(name) else {
            continue;
        };
        let r = c.gaussian_at(*to, config.position_variance_floor_m2)?.mean;
        placed.push((*to, name, [hand.x + r[0], hand.y + r[1], hand.z + r[2]]));
    }
    let objects_at = |t: f64| -> Vec<(String, [f64; 3])> {
        let mut out = objects.to_vec();
        for (to, name, p) in &placed {
            if t > *to
                && let Some(o) = out.iter_mut().find(|(n, _)| n == name)
            {
                o.1 = *p;
            }
        }
        out
    };

    // The ideal tool path over the horizon, and the same bent over and around what blocks
    // it: steered samples follow one of the three, so that a detour is begun in time (the
    // lookahead) and continued the same way from layer to layer.
    let holding_at = |t: f64| {
        move |name: &str| {
            held.iter()
                .any(|(from, to, h)| h == name && *from <= t && t <= *to)
        }
    };
    let ideal_path = times
        .iter()
        .map(|&t| ideal_tool_position(model, t, &objects_at(t), &holding_at(t), config))
        .collect::<Result<Vec<_>>>()?;
    let start_rotation = kin.tool_pose(q0_rad).rotation;
    let margins_at = |t: f64, rotation: &UnitQuaternion<f64>| {
        let (below, beside) = held_spheres(held, &global.held_shapes, t).iter().fold(
            (0.0f64, 0.0f64),
            |(b, s), h| {
                let c = rotation * Vector3::new(h[0], h[1], h[2]);
                (b.max(h[3] - c.z), s.max(c.xy().norm() + h[3]))
            },
        );
        (
            grown + tool_radius.max(below),
            grown + tool_radius.max(beside),
        )
    };
    let mut hulls: Vec<Obstacle> = Vec::new();
    for g in &groups {
        if !hulls.contains(g) {
            hulls.push(g.clone());
        }
    }
    let path_margins: Vec<(f64, f64)> = times
        .iter()
        .map(|&t| margins_at(t, &start_rotation))
        .collect();
    let [over_path, around_path] = detours(&ideal_path, &path_margins, &hulls);
    let guides = [&ideal_path, &over_path, &around_path];
    let ahead_steps = (global.lookahead_s / config.dt_s).round() as usize;
    let roadmap_config = PlannerConfig {
        joint_limit_margin_rad: None,
        ..config.clone()
    };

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
        // What the arm carries now: a target lifted over or around an obstacle leaves room
        // for it under and beside the hand.
        let carried = held_spheres(held, &global.held_shapes, t);
        let objects = objects_at(t);
        let objects = objects.as_slice();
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
                    &roadmap_config,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        expanded += prev.len();
        let mut order: Vec<usize> = (0..prev.len()).collect();
        order.sort_by(|&a, &b| prev[a].cost.total_cmp(&prev[b].cost));
        let best = &order[..global.parents_per_step.min(order.len())];
        // Each guide's tool positions from t_k to t_k + lookahead, for the steered samples.
        let ahead: Vec<Option<Vec<Vector3<f64>>>> = guides
            .iter()
            .map(|g| {
                (0..=LOOKAHEAD_SAMPLES)
                    .map(|i| g[(k + ahead_steps * i / LOOKAHEAD_SAMPLES).min(steps)])
                    .collect()
            })
            .collect();

        let mut samples: Vec<DVector<f64>> = Vec::with_capacity(global.nodes_per_step + 1);
        for &i in best {
            samples.push(limited_step(
                &prev[i].q,
                &combined[i].delta,
                &limits,
                max_step,
            ));
        }
        // The cheapest node may also wait where it is (always free): a layer that finds no
        // way on keeps the roadmap alive until a detour opens, rather than cutting it.
        samples.push(prev[best[0]].q.clone());
        let mut slot = 0usize;
        // Parents in a shuffled cycle, so that every node of the layer gets its children
        // before any gets a second (drawn at random, a detour's few nodes die out by chance
        // while the cheap ones crowd the layer), a quarter of them from the cheapest.
        let mut cycle: Vec<usize> = (0..prev.len()).collect();
        for i in (1..cycle.len()).rev() {
            cycle.swap(i, rng.random_range(0..=i));
        }
        let mut next_parent = cycle.into_iter().cycle();
        while samples.len() <= global.nodes_per_step {
            slot += 1;
            let parent = if rng.random_range(0..4) == 0 {
                best[rng.random_range(0..best.len())]
            } else {
                next_parent.next().unwrap_or(best[0])
            };
            let q_parent = &prev[parent].q;
            let c = &combined[parent];
            match &ahead[(slot / 2) % guides.len()] {
                Some(ahead) if slot.is_multiple_of(2) => {
                    let x_star = ahead[rng.random_range(0..ahead.len())];
                    let pose = kin.tool_pose(q_parent.as_slice());
                    let x = pose.translation.vector;
                    let noise = Vector3::from_fn(|_, _| standard_normal(&mut rng));
                    let target = x_star + noise * global.target_sigma_m;
                    let margins = margins_at(t, &pose.rotation);
                    let target = lift_target(x, target, obstacles, &groups, margins, &mut rng);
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
            if collides(kin, q.as_slice(), obstacles, config.clearance_m, &carried) {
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
                    &carried,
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
        // Without the push off the limits (q3 = 0.1 is within 0.4 rad of its ±0.2).
        let config = PlannerConfig {
            joint_limit_margin_rad: None,
            ..PlannerConfig::default()
        };
        let mut inc = Incremental::new(&model, config).unwrap();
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
    fn a_joint_near_its_limit_is_pushed_back_to_the_margin() {
        let limits = [(-1.0, 1.0), (-1.0, 1.0)];
        let terms = limit_terms(&[0.0, 0.9], &limits, 0.4);
        assert_eq!(terms.len(), 1);
        assert!((terms[0].precision[(1, 1)] - 1.0 / 0.16).abs() < 1e-9);
        // Mean step −0.3 rad: back to 0.6, 0.4 from the limit.
        assert!((terms[0].information[1] / terms[0].precision[(1, 1)] + 0.3).abs() < 1e-12);
        assert!(limit_terms(&[-0.95, 0.0], &limits, 0.4)[0].information[0] > 0.0);
        assert!(limit_terms(&[0.0, 0.0], &limits, 0.4).is_empty());
        // With nothing else to do, a held arm's joint near its stop moves off it and no other.
        let mut inc = Incremental::new(&point_task(0.0), PlannerConfig::default()).unwrap();
        inc.set_held(Some("goal"));
        let next = inc.step(0.5, &[0.3, 0.4, 0.15], &Planar, &[], &[]).unwrap();
        assert_eq!(&next[..2], &[0.3, 0.4]);
        assert!(next[2] < 0.15, "{next:?}");
        let bad = PlannerConfig {
            joint_limit_margin_rad: Some(0.0),
            ..PlannerConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn a_focus_leaves_the_other_objects_out_of_the_approach() {
        use crate::constraints::ConstraintModel;
        // The mug's demand is tight, the table's loose and 6 cm from it (within the consensus
        // gate): the product lands 5 mm off the mug, the focus on it.
        let time_s: Vec<f64> = (0..=10).map(|k| k as f64 * 0.1).collect();
        let object = |name: &str, var: f64| ConstraintModel {
            name: name.into(),
            kind: ConstraintKind::ObjectRelative,
            time_s: time_s.clone(),
            mean: DMatrix::zeros(11, 3),
            variance: DMatrix::from_element(11, 3, var),
        };
        let model = TaskModel {
            time_s: time_s.clone(),
            demonstrations: 4,
            constraints: vec![object("mug", 1e-5), object("table", 1e-3)],
        };
        let objects = vec![
            ("mug".to_string(), [0.5, 1.5, 0.0]),
            ("table".to_string(), [0.56, 1.5, 0.0]),
        ];
        let mut inc = Incremental::new(&model, PlannerConfig::default()).unwrap();
        let fused = inc.target_position(0.5, &objects).unwrap().unwrap();
        assert!(fused[0] > 0.503 && fused[0] < 0.51, "{fused:?}");
        inc.set_focus(Some("mug"));
        assert_eq!(inc.focus(), Some("mug"));
        let focused = inc.target_position(0.5, &objects).unwrap().unwrap();
        assert!((focused[0] - 0.5).abs() < 1e-9, "{focused:?}");
        // The steps follow the focus: the hand ends on the mug.
        let mut q = vec![0.2, 0.5, 0.0];
        for _ in 0..80 {
            q = inc.step(0.5, &q, &Planar, &objects, &[]).unwrap();
        }
        let x = Planar.tool_pose(&q).translation.vector;
        assert!(
            (x.x - 0.5).abs() < 5e-3 && (x.y - 1.5).abs() < 5e-3,
            "{x:?}"
        );
        inc.set_focus(None);
        assert_eq!(inc.target_position(0.5, &objects).unwrap().unwrap(), fused);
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
    /// cavity narrower than one step: every move collides, so the arm waits where it is;
    /// once it takes an object into the hand that does not fit the cavity, not even waiting
    /// is free, and the roadmap is cut there.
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
        assert!(!collides(&arm, &q0, &walls, config.clearance_m, &[]));
        let objects = vec![("goal".to_string(), [0.5, 2.2, 0.0])];
        let global = |held_shapes| GlobalConfig {
            nodes_per_step: 10,
            parents_per_step: 2,
            held_shapes,
            ..GlobalConfig::default()
        };
        let plan = |held: &[(f64, f64, String)], shapes| {
            plan_global(
                &point_task(0.0),
                &arm,
                &q0,
                &objects,
                &walls,
                held,
                &config,
                &global(shapes),
            )
        };
        let waited = plan(&[], Vec::new()).unwrap();
        assert!(waited.q_rad.iter().all(|q| q == &q0), "{waited:?}");
        let held = [(0.45, 1.0, "goal".to_string())];
        let thick = vec![HeldShape {
            object: "goal".into(),
            spheres_tool_m: vec![[0.0, 0.0, 0.0, 0.01]],
        }];
        assert_eq!(
            plan(&held, thick),
            Err(TeachError::RoadmapCut {
                step: 5,
                time_s: 0.5
            })
        );
    }

    fn cuboid(name: &str, lo: [f64; 3], hi: [f64; 3]) -> Obstacle {
        Obstacle::cuboid(
            name,
            std::array::from_fn(|i| 0.5 * (lo[i] + hi[i])),
            std::array::from_fn(|i| 0.5 * (hi[i] - lo[i])),
        )
        .unwrap()
    }

    #[test]
    fn a_us_walls_are_passed_as_one_hull_and_a_far_box_alone() {
        let walls = u_shape("u", [1.0, 0.0, 0.5], [-1.0, 0.0, 0.0], 0.4, 0.3, 0.2, 0.02).unwrap();
        let mut all = walls.clone();
        all.push(cuboid("far", [3.0, 3.0, 0.0], [3.2, 3.2, 0.2]));
        let groups = obstacle_groups(&all, 0.05);
        assert_eq!(groups.len(), all.len());
        // Every wall stands for the U's whole bounding box.
        let (lo, hi) = walls.iter().fold(
            ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
            |(lo, hi), w| {
                (
                    std::array::from_fn(|i| lo[i].min(w.center_m[i] - w.half_extents_m[i])),
                    std::array::from_fn(|i| hi[i].max(w.center_m[i] + w.half_extents_m[i])),
                )
            },
        );
        for g in &groups[..walls.len()] {
            for i in 0..3 {
                assert!(
                    (g.center_m[i] - 0.5 * (lo[i] + hi[i])).abs() < 1e-12,
                    "{g:?}"
                );
                assert!((g.half_extents_m[i] - 0.5 * (hi[i] - lo[i])).abs() < 1e-12);
            }
        }
        assert_eq!(groups[walls.len()], all[walls.len()]);
        // Boxes further apart than the gap stay apart.
        let apart = [
            cuboid("a", [0.0; 3], [0.1; 3]),
            cuboid("b", [0.2, 0.0, 0.0], [0.3, 0.1, 0.1]),
        ];
        assert_eq!(obstacle_groups(&apart, 0.05), apart.to_vec());
        assert_ne!(obstacle_groups(&apart, 0.15)[0], apart[0]);
    }

    #[test]
    fn detours_bend_only_the_blocked_part_of_the_path_over_and_beside_the_hull() {
        // A straight path along +x at z = 0.5 through a box 0.4-0.6 in x, ±0.1 in y, up to
        // z = 0.6; margins 0.05 over the top, 0.08 beside.
        let hull = cuboid("box", [0.4, -0.1, 0.0], [0.6, 0.1, 0.6]);
        let ideal: Vec<Option<Vector3<f64>>> = (0..=10)
            .map(|k| Some(Vector3::new(k as f64 * 0.1, 0.02, 0.5)))
            .collect();
        let margins = vec![(0.05, 0.08); ideal.len()];
        let [over, around] = detours(&ideal, &margins, std::slice::from_ref(&hull));
        for k in 0..ideal.len() {
            let p = ideal[k].unwrap();
            let blocked = hull.distance_m([p.x, p.y, p.z]) < 0.08;
            let (o, a) = (over[k].unwrap(), around[k].unwrap());
            if blocked {
                assert!((o.z - 0.65).abs() < 1e-12 && o.xy() == p.xy(), "{k}: {o:?}");
                // Beside the nearer face (+y: the path runs 2 cm off the middle towards it).
                assert!(
                    (a.y - 0.18).abs() < 1e-12 && a.x == p.x && a.z == p.z,
                    "{k}: {a:?}"
                );
            } else {
                assert_eq!((o, a), (p, p), "{k}");
            }
        }
        assert!((4..=6).all(|k| over[k].unwrap().z > 0.6) && over[3].unwrap().z == 0.5);
        // Nowhere blocked, nothing bent; an unknown point stays unknown.
        let mut free = ideal.clone();
        free[0] = None;
        let [o, a] = detours(&free, &margins, &[cuboid("far", [5.0; 3], [6.0; 3])]);
        assert_eq!((o, a), (free.clone(), free));
    }

    #[test]
    fn held_shapes_count_only_while_their_object_is_held() {
        let shapes = vec![HeldShape {
            object: "mug".into(),
            spheres_tool_m: vec![[0.0, 0.0, -0.1, 0.03], [0.0, 0.0, -0.15, 0.03]],
        }];
        let held = vec![(1.0, 2.0, "mug".to_string())];
        assert!(held_spheres(&held, &shapes, 0.5).is_empty());
        assert_eq!(held_spheres(&held, &shapes, 1.5).len(), 2);
        assert!(held_spheres(&held, &shapes, 2.5).is_empty());
        let other = vec![(1.0, 2.0, "cup".to_string())];
        assert!(held_spheres(&other, &shapes, 1.5).is_empty());
        let bad = GlobalConfig {
            held_shapes: vec![HeldShape {
                object: "mug".into(),
                spheres_tool_m: vec![[f64::NAN, 0.0, 0.0, 0.03]],
            }],
            ..GlobalConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    /// What the arm holds is checked like the arm: a start whose held object (a sphere 0.3
    /// beside the planar arm's tool) is inside a box is refused by the box's name, though
    /// the arm alone is clear of it.
    #[test]
    fn a_held_object_in_an_obstacle_is_a_collision_of_the_arm() {
        let q0 = [0.2, 0.5, 0.0];
        let tool = Planar.tool_pose(&q0);
        let beside = tool * nalgebra::Point3::new(0.0, 0.3, 0.0);
        let wall = Obstacle::cuboid("wall", [beside.x, beside.y, 0.0], [0.05; 3]).unwrap();
        let config = PlannerConfig::default();
        let model = point_task(0.0);
        let objects = vec![("goal".to_string(), [0.5, 2.2, 0.0])];
        let global = |held_shapes: Vec<HeldShape>| GlobalConfig {
            nodes_per_step: 10,
            parents_per_step: 3,
            held_shapes,
            ..GlobalConfig::default()
        };
        let held = vec![(0.0, 1.0, "goal".to_string())];
        let shape = HeldShape {
            object: "goal".into(),
            spheres_tool_m: vec![[0.0, 0.3, 0.0, 0.02]],
        };
        let walls = std::slice::from_ref(&wall);
        let plan = |shapes| {
            plan_global(
                &model,
                &Planar,
                &q0,
                &objects,
                walls,
                &held,
                &config,
                &global(shapes),
            )
        };
        assert!(plan(vec![]).is_ok());
        assert_eq!(
            plan(vec![shape]).unwrap_err(),
            TeachError::StartInCollision {
                obstacle: "wall".into()
            }
        );
    }

    #[test]
    fn a_loose_heading_lets_the_tool_turn_about_the_vertical_only() {
        let held = UnitQuaternion::from_euler_angles(0.0, 0.3, 0.0);
        let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7) * held;
        assert!((heading_rad(&turned) - heading_rad(&held) - 0.7).abs() < 1e-12);
        // A tool pointing straight down has its heading from its z axis.
        let down = UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0);
        assert!(heading_rad(&down).is_finite());
        let bad = PlannerConfig {
            heading_sigma_rad: Some(-0.1),
            ..PlannerConfig::default()
        };
        assert!(bad.validate().is_err());
    }
}
