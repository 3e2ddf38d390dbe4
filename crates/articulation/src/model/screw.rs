//! The revolute and helical links: rotation about an axis applied to a reference pose
//! (eq. 4.20-4.22), with travel along the axis for a screw.

use nalgebra::Vector3;

use crate::likelihood::NoiseModel;
use crate::pose::{Observation, Pose, acos_near_one, axis_angle, unwrap_near, wrap_angle};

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
            Some((dw, du)) => 2.0 * acos_near_one((dw * c2 + du * s2).abs().min(1.0)),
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
        if self.pitch_m_per_rad == 0.0 {
            q = wrap_angle(q);
        } else {
            let q_ax = along_m / self.pitch_m_per_rad;
            let w_ax = self.pitch_m_per_rad * self.pitch_m_per_rad / sp2;
            // Several turns: the travel along the axis tells which one, but only when turns are
            // far apart (6σ) compared with the noise; otherwise picking the turn per
            // observation would fit the noise along the axis. Picking it still folds that
            // noise into ±half a turn, so a fit whose turns' angles are never seen (a drawer
            // as a fine thread) is ruled out afterwards (`fit::travel::implausible_screw`).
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
    #[must_use]
    pub fn shifted(&self, q: f64) -> Self {
        Self {
            reference: self.forward(q),
            ..self.clone()
        }
    }

    /// Flip the axis (q → −q) so that q grows along the observed motion.
    #[must_use]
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
    use crate::pose::{perturb, random_rotation, rotation_angle_between};
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    /// The residual from the projection's terms equals comparing the observation with the
    /// forward kinematics at the projected configuration, for hinges and screws, poses and
    /// positions, near and far from the model, and on the axis.
    #[test]
    fn screw_residual_matches_forward_kinematics() {
        let mut rng = StdRng::seed_from_u64(3);
        for case in 0..400 {
            let axis = random_rotation(&mut rng) * Vector3::z();
            let screw = Screw {
                axis_point: Vector3::new(rng.random_range(-1.0..1.0), 0.3, -0.2),
                axis,
                reference: Pose::new(
                    Vector3::new(rng.random_range(-1.0..1.0), 0.5, 0.1),
                    random_rotation(&mut rng),
                ),
                pitch_m_per_rad: if case % 2 == 0 { 0.0 } else { 0.05 },
            };
            let q = rng.random_range(-3.0..3.0);
            let spread = [0.0, 1e-3, 0.1, 1.0][case % 4];
            let truth = screw.forward(q);
            let mut z = Observation::pose(&perturb(&truth, spread, spread, &mut rng));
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
