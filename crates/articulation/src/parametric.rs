//! Parametric link models (eq. 4.18-4.22) and the screw model: forward kinematics q → pose,
//! inverse q(pose), minimal-sample hypotheses for MLESAC and weighted closed-form estimates
//! (the Levenberg–Marquardt refinement and its Jacobians are in [`crate::lm`]).

use nalgebra::{Matrix3, SymmetricEigen, UnitQuaternion, Vector3};

use crate::likelihood::NoiseModel;
use crate::pose::{Observation, Pose, axis_angle, unwrap_near, wrap_angle};

/// Weighted mean rotation (sign-aligned quaternion average, the chordal L2 mean).
pub fn mean_rotation(obs: &[Observation], weights: &[f64]) -> UnitQuaternion<f64> {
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
pub fn sorted_eigen(cov: &Matrix3<f64>) -> ([f64; 3], [Vector3<f64>; 3]) {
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

// ---------------------------------------------------------------------------------------------

/// A fixed transform (k = 6).
#[derive(Clone, Debug, PartialEq)]
pub struct Rigid {
    pub pose: Pose,
}

impl Rigid {
    pub fn from_sample(z: &Observation) -> Self {
        Self {
            pose: Pose::new(
                z.position_m,
                z.rotation.unwrap_or_else(UnitQuaternion::identity),
            ),
        }
    }

    /// The maximum-likelihood estimate given inlier weights: weighted means.
    pub fn weighted_fit(obs: &[Observation], weights: &[f64]) -> Self {
        let (mean, _) = weighted_mean_cov(obs, weights);
        Self {
            pose: Pose::new(mean, mean_rotation(obs, weights)),
        }
    }

    pub fn forward(&self) -> Pose {
        self.pose
    }
}

// ---------------------------------------------------------------------------------------------

/// Translation along a unit axis from an origin pose: f(q) = (origin + q·axis, R_origin) (k = 9).
#[derive(Clone, Debug, PartialEq)]
pub struct Prismatic {
    pub origin: Pose,
    pub axis: Vector3<f64>,
}

impl Prismatic {
    pub fn from_samples(a: &Observation, b: &Observation) -> Option<Self> {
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
    pub fn weighted_fit(obs: &[Observation], weights: &[f64]) -> Option<Self> {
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

    pub fn forward(&self, q: f64) -> Pose {
        Pose::new(
            self.origin.translation_m + self.axis * q,
            self.origin.rotation,
        )
    }

    pub fn inverse(&self, z: &Observation) -> f64 {
        self.axis.dot(&(z.position_m - self.origin.translation_m))
    }

    /// Move the origin to the point of the axis at configuration `q`.
    pub fn shifted(&self, q: f64) -> Self {
        Self {
            origin: self.forward(q),
            axis: self.axis,
        }
    }
}

// ---------------------------------------------------------------------------------------------

/// Rotation about an axis (through `axis_point`, direction `axis`) applied to a reference pose:
/// f(q) = (c + R_u(q)(t0 − c), R_u(q)·R0) (k = 12). A helical joint adds `pitch_m_per_rad`·q·u.
#[derive(Clone, Debug, PartialEq)]
pub struct Screw {
    pub axis_point: Vector3<f64>,
    pub axis: Vector3<f64>,
    /// Pose of the moving part at q = 0.
    pub reference: Pose,
    /// 0 for a revolute joint.
    pub pitch_m_per_rad: f64,
}

/// Travel per turn, in σ_pos, above which a screw's observations are assigned to turns by
/// their travel along the axis.
const MIN_TURN_TRAVEL_SIGMAS: f64 = 6.0;

/// A projection onto a screw with the terms its residual reuses.
struct Projection {
    q: f64,
    /// In-plane offsets from the axis of the reference position and of the observation.
    v0p: Vector3<f64>,
    vp: Vector3<f64>,
    /// Travel of the observation along the axis from the reference position.
    along_m: f64,
    /// `(w, imag·u)` of z·R0⁻¹ when the orientation is used.
    twist: Option<(f64, f64)>,
}

impl Screw {
    /// Circle through three positions (the thesis's minimal sample for revolute links).
    pub fn from_three_points(a: &Observation, b: &Observation, c: &Observation) -> Option<Self> {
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
    pub fn from_two_poses(a: &Observation, b: &Observation, helical: bool) -> Option<Self> {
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
    pub fn weighted_circle_fit(obs: &[Observation], weights: &[f64]) -> Option<Self> {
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

    /// Distance from the axis to the reference position.
    pub fn radius_m(&self) -> f64 {
        let v = self.reference.translation_m - self.axis_point;
        (v - self.axis * self.axis.dot(&v)).norm()
    }

    /// The foot of the perpendicular from the reference position onto the axis.
    pub fn axis_foot(&self) -> Vector3<f64> {
        let v = self.reference.translation_m - self.axis_point;
        self.axis_point + self.axis * self.axis.dot(&v)
    }

    pub fn forward(&self, q: f64) -> Pose {
        let r = axis_angle(&self.axis, q);
        let t = self.axis_point
            + r * (self.reference.translation_m - self.axis_point)
            + self.axis * (self.pitch_m_per_rad * q);
        Pose::new(t, r * self.reference.rotation)
    }

    /// Projection onto the model: the configuration that best explains `z`, combining the
    /// angle seen in the position (precise when far from the axis), in the orientation and,
    /// for a screw, in the travel along the axis.
    pub fn inverse(&self, z: &Observation, noise: &NoiseModel) -> f64 {
        self.project(z, noise).q
    }

    /// [`Self::inverse`] and the residual of `z` at that configuration: `(q, e_pos_m,
    /// e_rot_rad)`, the same as comparing `z` with [`Self::forward`] of it, from the
    /// projection's own terms (the position error splits into the travel along the axis and
    /// the in-plane part; the quaternion dot product with R_u(q)·R0 is the one with R_u(q) of
    /// z·R0⁻¹). This is the hot loop of MLESAC and of the refinement.
    pub fn residual(&self, z: &Observation, noise: &NoiseModel) -> (f64, f64, f64) {
        let p = self.project(z, noise);
        let (s2, c2) = (0.5 * p.q).sin_cos();
        let (s, c) = (2.0 * s2 * c2, (c2 - s2) * (c2 + s2));
        let w = self.axis.cross(&p.v0p);
        let in_plane = p.vp - p.v0p * c - w * s;
        let along = p.along_m - self.pitch_m_per_rad * p.q;
        let e_pos_m = (along * along + in_plane.norm_squared()).sqrt();
        let e_rot_rad = match p.twist {
            Some((dw, du)) => 2.0 * crate::pose::acos_near_one((dw * c2 + du * s2).abs().min(1.0)),
            None => 0.0,
        };
        (p.q, e_pos_m, e_rot_rad)
    }

    fn project(&self, z: &Observation, noise: &NoiseModel) -> Projection {
        let u = self.axis;
        let v0 = self.reference.translation_m - self.axis_point;
        let v0p = v0 - u * u.dot(&v0);
        let v = z.position_m - self.axis_point;
        let along_v = u.dot(&v);
        let vp = v - u * along_v;
        let r0 = v0p.norm();
        let sp2 = noise.sigma_pos_m * noise.sigma_pos_m;
        let mut w_sum = 0.0;
        let mut q_sum = 0.0;
        let mut q_ref = 0.0;
        if r0 > 1e-9 && vp.norm() > 1e-9 {
            let q_p = u.dot(&v0p.cross(&vp)).atan2(v0p.dot(&vp));
            let w = r0 * r0 / sp2;
            q_sum += w * q_p;
            w_sum += w;
            q_ref = q_p;
        }
        let mut twist = None;
        if let (Some(zr), true) = (z.rotation, noise.with_rotation) {
            // The twist of z·R0⁻¹ about u (swing–twist: 2·atan2(imag·u, w)), keeping its terms.
            let d = (zr * self.reference.rotation.inverse()).into_inner();
            let du = d.imag().dot(&u);
            twist = Some((d.w, du));
            let q_r = wrap_angle(2.0 * du.atan2(d.w));
            let q_r = if w_sum > 0.0 {
                unwrap_near(q_r, q_ref)
            } else {
                q_r
            };
            let w = 1.0 / (noise.sigma_orient_rad * noise.sigma_orient_rad);
            q_sum += w * q_r;
            w_sum += w;
        }
        let mut q = if w_sum > 0.0 { q_sum / w_sum } else { 0.0 };
        let along_m = along_v - u.dot(&v0);
        if self.pitch_m_per_rad != 0.0 {
            let q_ax = along_m / self.pitch_m_per_rad;
            let w_ax = self.pitch_m_per_rad * self.pitch_m_per_rad / sp2;
            // Several turns: the travel along the axis tells which one, but only when turns are
            // far apart (6σ) compared with the noise; otherwise picking the turn per
            // observation would fit the noise along the axis. Picking it still folds that
            // noise into ±half a turn, so a fit whose turns' angles are never seen (a drawer
            // as a fine thread) is ruled out afterwards (`fit::implausible_screw`).
            if w_sum > 0.0
                && self.pitch_m_per_rad.abs() * std::f64::consts::TAU
                    > MIN_TURN_TRAVEL_SIGMAS * noise.sigma_pos_m
            {
                q = unwrap_near(q, q_ax);
            } else {
                q = wrap_angle(q);
            }
            // Combine with the travel only near the chosen turn.
            if (q - q_ax).abs() < std::f64::consts::PI {
                q = (w_sum * q + w_ax * q_ax) / (w_sum + w_ax);
            }
        } else {
            q = wrap_angle(q);
        }
        Projection {
            q,
            v0p,
            vp,
            along_m,
            twist,
        }
    }

    /// Re-base the reference pose at configuration `q` (same motion, shifted q).
    pub fn shifted(&self, q: f64) -> Self {
        Self {
            reference: self.forward(q),
            ..self.clone()
        }
    }

    /// Flip the axis (q → −q) so that q grows along the observed motion.
    pub fn flipped(&self) -> Self {
        // Rotating by −q about −u is the same motion; the travel h·q·u keeps its sign.
        Self {
            axis: -self.axis,
            ..self.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::rotation_angle_between;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    /// The residual from the projection's terms equals comparing the observation with the
    /// forward kinematics at the projected configuration, for hinges and screws, poses and
    /// positions, near and far from the model, and on the axis.
    #[test]
    fn screw_residual_matches_forward_kinematics() {
        let mut rng = StdRng::seed_from_u64(3);
        for case in 0..400 {
            let axis = crate::synth::random_rotation(&mut rng) * Vector3::z();
            let screw = Screw {
                axis_point: Vector3::new(rng.random_range(-1.0..1.0), 0.3, -0.2),
                axis,
                reference: Pose::new(
                    Vector3::new(rng.random_range(-1.0..1.0), 0.5, 0.1),
                    crate::synth::random_rotation(&mut rng),
                ),
                pitch_m_per_rad: if case % 2 == 0 { 0.0 } else { 0.05 },
            };
            let q = rng.random_range(-3.0..3.0);
            let spread = [0.0, 1e-3, 0.1, 1.0][case % 4];
            let truth = screw.forward(q);
            let mut z = Observation::pose(&crate::synth::perturb(&truth, spread, spread, &mut rng));
            if case % 8 == 5 {
                z.position_m = screw.axis_point + axis * 0.3;
            }
            for with_rotation in [true, false] {
                let noise = NoiseModel::new(0.01, 0.05, with_rotation);
                let (q_hat, e_pos, e_rot) = screw.residual(&z, &noise);
                assert_eq!(q_hat, screw.inverse(&z, &noise));
                let p = screw.forward(q_hat);
                let e_pos_ref = (z.position_m - p.translation_m).norm();
                let e_rot_ref = if with_rotation {
                    rotation_angle_between(&z.rotation.unwrap(), &p.rotation)
                } else {
                    0.0
                };
                assert!(
                    (e_pos - e_pos_ref).abs() < 1e-12,
                    "case {case}: {e_pos} vs {e_pos_ref}"
                );
                assert!(
                    (e_rot - e_rot_ref).abs() < 1e-7,
                    "case {case}: {e_rot} vs {e_rot_ref}"
                );
            }
        }
    }
}
