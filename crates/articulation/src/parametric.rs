//! Estimates of the parametric link models from observations (eq. 4.18-4.22): the minimal
//! samples MLESAC draws its hypotheses from and the weighted closed-form fits of the inliers.
//! What the models are is in `model`; their refinement by Levenberg–Marquardt in `lm`.

use nalgebra::{Matrix3, SymmetricEigen, UnitQuaternion, Vector3};

use crate::model::{Prismatic, Rigid, Screw};
use crate::pose::{Observation, Pose};

/// Weighted mean rotation (sign-aligned quaternion average, the chordal L2 mean).
pub(crate) fn mean_rotation(obs: &[Observation], weights: &[f64]) -> UnitQuaternion<f64> {
    let mut acc = nalgebra::Vector4::zeros();
    let mut reference: Option<nalgebra::Vector4<f64>> = None;
    for (o, &w) in obs.iter().zip(weights) {
        if let Some(r) = o.rotation {
            let c = r.quaternion().coords;
            let rf = *reference.get_or_insert(c);
            let c = if c.dot(&rf) < 0.0 { -c } else { c };
            acc += c * w;
        }
    }
    if acc.norm() < 1e-12 {
        return UnitQuaternion::identity();
    }
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(acc))
}

fn weighted_mean_cov(obs: &[Observation], weights: &[f64]) -> (Vector3<f64>, Matrix3<f64>) {
    let sw: f64 = weights.iter().sum::<f64>().max(1e-12);
    let mut mean = Vector3::zeros();
    for (o, &w) in obs.iter().zip(weights) {
        mean += o.position_m * w;
    }
    mean /= sw;
    let mut cov = Matrix3::zeros();
    for (o, &w) in obs.iter().zip(weights) {
        let d = o.position_m - mean;
        cov += d * d.transpose() * w;
    }
    (mean, cov / sw)
}

/// Eigen-decomposition sorted by descending eigenvalue.
pub(crate) fn sorted_eigen(cov: &Matrix3<f64>) -> ([f64; 3], [Vector3<f64>; 3]) {
    let e = SymmetricEigen::new(*cov);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let vals = [
        e.eigenvalues[idx[0]],
        e.eigenvalues[idx[1]],
        e.eigenvalues[idx[2]],
    ];
    let vecs = [
        e.eigenvectors.column(idx[0]).into_owned(),
        e.eigenvectors.column(idx[1]).into_owned(),
        e.eigenvectors.column(idx[2]).into_owned(),
    ];
    (vals, vecs)
}

impl Rigid {
    pub(crate) fn from_sample(z: &Observation) -> Self {
        Self {
            pose: Pose::new(
                z.position_m,
                z.rotation.unwrap_or_else(UnitQuaternion::identity),
            ),
        }
    }

    /// The maximum-likelihood estimate given inlier weights: weighted means.
    pub(crate) fn weighted_fit(obs: &[Observation], weights: &[f64]) -> Self {
        let (mean, _) = weighted_mean_cov(obs, weights);
        Self {
            pose: Pose::new(mean, mean_rotation(obs, weights)),
        }
    }
}

impl Prismatic {
    pub(crate) fn from_samples(a: &Observation, b: &Observation) -> Option<Self> {
        let d = b.position_m - a.position_m;
        let n = d.norm();
        if n < 1e-9 {
            return None;
        }
        Some(Self {
            origin: Pose::new(
                a.position_m,
                a.rotation.unwrap_or_else(UnitQuaternion::identity),
            ),
            axis: d / n,
        })
    }

    /// Weighted total least squares line through the positions.
    pub(crate) fn weighted_fit(obs: &[Observation], weights: &[f64]) -> Option<Self> {
        let (mean, cov) = weighted_mean_cov(obs, weights);
        let (vals, vecs) = sorted_eigen(&cov);
        if vals[0] <= 1e-18 {
            return None;
        }
        let mut axis = vecs[0];
        // Point the axis along the direction of motion so q grows with the track.
        if let (Some(first), Some(last)) = (obs.first(), obs.last())
            && (last.position_m - first.position_m).dot(&axis) < 0.0
        {
            axis = -axis;
        }
        Some(Self {
            origin: Pose::new(mean, mean_rotation(obs, weights)),
            axis,
        })
    }
}

impl Screw {
    /// Circle through three positions (the thesis's minimal sample for revolute links).
    pub(crate) fn from_three_points(
        a: &Observation,
        b: &Observation,
        c: &Observation,
    ) -> Option<Self> {
        let (p1, p2, p3) = (a.position_m, b.position_m, c.position_m);
        let u = p1 - p3;
        let v = p2 - p3;
        let w = u.cross(&v);
        let w2 = w.norm_squared();
        if w2 < 1e-16 * u.norm_squared().max(1e-12) * v.norm_squared().max(1e-12) || w2 < 1e-18 {
            return None;
        }
        let center = p3 + (v * u.norm_squared() - u * v.norm_squared()).cross(&w) / (2.0 * w2);
        let mut axis = w / w2.sqrt();
        // Orient the axis so that going a → b is a positive rotation.
        let ra = p1 - center;
        let rb = p2 - center;
        if axis.dot(&ra.cross(&rb)) < 0.0 {
            axis = -axis;
        }
        if !center.iter().all(|x| x.is_finite()) {
            return None;
        }
        Some(Self {
            axis_point: center,
            axis,
            reference: Pose::new(p1, a.rotation.unwrap_or_else(UnitQuaternion::identity)),
            pitch_m_per_rad: 0.0,
        })
    }

    /// The screw axis relating two full poses (Chasles): exact for revolute and helical links.
    pub(crate) fn from_two_poses(a: &Observation, b: &Observation, helical: bool) -> Option<Self> {
        let (ra, rb) = (a.rotation?, b.rotation?);
        let r = rb * ra.inverse();
        let t = b.position_m - r * a.position_m;
        let (axis, angle) = r.axis_angle()?;
        if angle.abs() < 1e-3 {
            return None;
        }
        let axis = axis.into_inner();
        let d = axis.dot(&t);
        let t_perp = t - axis * d;
        let point = 0.5 * (t_perp + axis.cross(&t_perp) / (0.5 * angle).tan());
        Some(Self {
            axis_point: point,
            axis,
            reference: Pose::new(a.position_m, ra),
            pitch_m_per_rad: if helical { d / angle } else { 0.0 },
        })
    }

    /// Algebraic (Kåsa) circle fit in the weighted best-fit plane of the positions.
    pub(crate) fn weighted_circle_fit(obs: &[Observation], weights: &[f64]) -> Option<Self> {
        let (mean, cov) = weighted_mean_cov(obs, weights);
        let (vals, vecs) = sorted_eigen(&cov);
        if vals[1] <= 1e-14 {
            return None;
        }
        let (e1, e2, normal) = (vecs[0], vecs[1], vecs[2]);
        // Solve x² + y² = 2a·x + 2b·y + c in the plane, weighted.
        let mut ata = Matrix3::zeros();
        let mut atb = Vector3::zeros();
        for (o, &w) in obs.iter().zip(weights) {
            let d = o.position_m - mean;
            let (x, y) = (d.dot(&e1), d.dot(&e2));
            let row = Vector3::new(2.0 * x, 2.0 * y, 1.0);
            ata += row * row.transpose() * w;
            atb += row * ((x * x + y * y) * w);
        }
        let sol = ata.lu().solve(&atb)?;
        let center = mean + e1 * sol.x + e2 * sol.y;
        let first = obs
            .iter()
            .zip(weights)
            .find(|(_, w)| **w > 0.5)
            .map(|(o, _)| *o)?;
        let last = obs
            .iter()
            .zip(weights)
            .rev()
            .find(|(_, w)| **w > 0.5)
            .map(|(o, _)| *o)?;
        let mut axis = normal;
        if axis.dot(&(first.position_m - center).cross(&(last.position_m - center))) < 0.0 {
            axis = -axis;
        }
        if !center.iter().all(|x| x.is_finite()) {
            return None;
        }
        Some(Self {
            axis_point: center,
            axis,
            reference: Pose::new(
                first.position_m,
                first.rotation.unwrap_or_else(UnitQuaternion::identity),
            ),
            pitch_m_per_rad: 0.0,
        })
    }
}
