//! Poses in SE(3) and observations of a link (full pose or position only), the angle helpers
//! the models share, and Gaussian perturbations for synthetic observations.

use nalgebra::{Quaternion, Unit, UnitQuaternion, Vector3, Vector4};
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use crate::error::{ArticulationError, ObservationError};

/// A rigid transform `parent_from_child`: rotate by `rotation`, then translate by `translation_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub translation_m: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
}

impl Pose {
    pub fn identity() -> Self {
        Self {
            translation_m: Vector3::zeros(),
            rotation: UnitQuaternion::identity(),
        }
    }

    pub fn new(translation_m: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        Self {
            translation_m,
            rotation,
        }
    }

    /// `self ⊕ other`: composition of `a_from_b` with `b_from_c`.
    #[must_use]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            translation_m: self.translation_m + self.rotation * other.translation_m,
            rotation: self.rotation * other.rotation,
        }
    }

    #[must_use]
    pub fn inverse(&self) -> Pose {
        let r_inv = self.rotation.inverse();
        Pose {
            translation_m: -(r_inv * self.translation_m),
            rotation: r_inv,
        }
    }

    /// `self ⊖ other` = self⁻¹ · other (the thesis's inverse composition).
    #[must_use]
    pub fn between(&self, other: &Pose) -> Pose {
        self.inverse().compose(other)
    }
}

/// One observation of the moving part in the frame of the fixed part. `rotation` is `None`
/// for position-only tracks (e.g. a hook that cannot sense orientation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    pub position_m: Vector3<f64>,
    pub rotation: Option<UnitQuaternion<f64>>,
}

/// How far a quaternion's norm may be from 1 and still be normalised rather than rejected.
const QUATERNION_NORM_TOLERANCE: f64 = 0.01;

impl Observation {
    pub fn position(position_m: Vector3<f64>) -> Self {
        Self {
            position_m,
            rotation: None,
        }
    }

    pub fn pose(pose: &Pose) -> Self {
        Self {
            position_m: pose.translation_m,
            rotation: Some(pose.rotation),
        }
    }

    /// `[x, y, z]` or `[x, y, z, qx, qy, qz, qw]`; the quaternion is normalised when its norm is
    /// within `QUATERNION_NORM_TOLERANCE` (0.01) of 1, rejected otherwise.
    pub fn from_slice(values: &[f64]) -> Result<Observation, ArticulationError> {
        const NAMES: [&str; 7] = ["x", "y", "z", "qx", "qy", "qz", "qw"];
        if values.len() != 3 && values.len() != 7 {
            return Err(ObservationError::ValueCount { got: values.len() }.into());
        }
        for (&value, field) in values.iter().zip(NAMES) {
            if !value.is_finite() {
                return Err(ObservationError::NotFinite { field, value }.into());
            }
        }
        let position_m = Vector3::new(values[0], values[1], values[2]);
        if values.len() == 3 {
            return Ok(Self::position(position_m));
        }
        let rotation = unit_quaternion_xyzw([values[3], values[4], values[5], values[6]])?;
        Ok(Self {
            position_m,
            rotation: Some(rotation),
        })
    }

    pub fn has_rotation(&self) -> bool {
        self.rotation.is_some()
    }
}

/// Normalise `[qx, qy, qz, qw]` if its norm is within tolerance of 1.
fn unit_quaternion_xyzw(q: [f64; 4]) -> Result<UnitQuaternion<f64>, ObservationError> {
    let quat = Quaternion::new(q[3], q[0], q[1], q[2]);
    let norm = quat.norm();
    if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(ObservationError::QuaternionNorm {
            norm,
            tolerance: QUATERNION_NORM_TOLERANCE,
        });
    }
    Ok(UnitQuaternion::from_quaternion(quat))
}

/// Geodesic angle between two rotations, radians in [0, π].
pub fn rotation_angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let d = a.quaternion().dot(b.quaternion()).abs().min(1.0);
    2.0 * acos_near_one(d)
}

/// acos(d) for d in [0, 1]. Residual rotations are mostly small, where
/// acos(1 − x) = √(2x)·Σ_k C(2k, k)/(4^k·(2k+1))·(x/2)^k converges by a factor x/2 per term:
/// seven terms reach double precision for x < 0.01 (angles below 16°) at a fraction of the
/// cost of `acos`, which is most of a residual's time.
pub(crate) fn acos_near_one(d: f64) -> f64 {
    const C: [f64; 7] = [
        1.0,
        1.0 / 12.0,
        3.0 / 160.0,
        5.0 / 896.0,
        35.0 / 18432.0,
        63.0 / 90112.0,
        231.0 / 851_968.0,
    ];
    let x = 1.0 - d;
    if x >= 0.01 {
        return d.acos();
    }
    let poly = C.iter().rev().fold(0.0, |acc, &c| acc * x + c);
    (2.0 * x).sqrt() * poly
}

/// Rotation by `angle_rad` about the unit `axis`.
pub fn axis_angle(axis: &Vector3<f64>, angle_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Unit::new_unchecked(*axis), angle_rad)
}

/// Two unit vectors orthogonal to `u` and to each other.
pub fn orthonormal_basis(u: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if u.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let b1 = u.cross(&helper).normalize();
    let b2 = u.cross(&b1);
    (b1, b2)
}

pub fn wrap_angle(a: f64) -> f64 {
    // `%` is the identity below 2π (and a call to fmod): skip it for the usual case.
    let mut a = if a.abs() < std::f64::consts::TAU {
        a
    } else {
        a % std::f64::consts::TAU
    };
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

/// `a` shifted by a multiple of 2π to lie closest to `reference`.
pub fn unwrap_near(a: f64, reference: f64) -> f64 {
    let turns = (reference - a) / std::f64::consts::TAU;
    // Rounds to 0 exactly when |turns| < ½: the usual case, without the call to `round`.
    if turns.abs() < 0.5 {
        return a;
    }
    a + std::f64::consts::TAU * turns.round()
}

/// Quaternion as `[qx, qy, qz, qw]`.
pub fn quat_xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let q = q.quaternion();
    [q.i, q.j, q.k, q.w]
}

/// Serialisable 3-vector helper.
pub fn vec3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A pose as serialised in reports.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PoseJson {
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

impl From<&Pose> for PoseJson {
    fn from(p: &Pose) -> Self {
        Self {
            position: vec3(&p.translation_m),
            orientation: quat_xyzw(&p.rotation),
        }
    }
}

/// A rotation drawn uniformly from SO(3) (a normalised Gaussian quaternion).
pub fn random_rotation(rng: &mut StdRng) -> UnitQuaternion<f64> {
    let n = Normal::new(0.0, 1.0).expect("unit normal");
    let v = Vector4::new(n.sample(rng), n.sample(rng), n.sample(rng), n.sample(rng));
    UnitQuaternion::from_quaternion(Quaternion::from(v.normalize()))
}

/// Gaussian perturbation of a pose (isotropic in position and in rotation vector).
pub fn perturb(pose: &Pose, sigma_pos_m: f64, sigma_orient_rad: f64, rng: &mut StdRng) -> Pose {
    let np = Normal::new(0.0, sigma_pos_m.max(0.0)).expect("sigma >= 0");
    let nr = Normal::new(0.0, sigma_orient_rad.max(0.0)).expect("sigma >= 0");
    let dt = Vector3::new(np.sample(rng), np.sample(rng), np.sample(rng));
    let dr = Vector3::new(nr.sample(rng), nr.sample(rng), nr.sample(rng));
    Pose::new(
        pose.translation_m + dt,
        UnitQuaternion::from_scaled_axis(dr) * pose.rotation,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series agrees with `acos` to a few ulps across its range and at the switch to it.
    #[test]
    fn acos_near_one_matches_acos() {
        let mut worst = 0.0f64;
        for k in 0..=200_000 {
            // x = 1 − d from 0 up to past the switch at 0.01, denser near 0.
            let x = 0.0102 * (k as f64 / 200_000.0).powi(3);
            let d = 1.0 - x;
            let (a, b) = (acos_near_one(d), d.acos());
            worst = worst.max((a - b).abs() / b.max(1e-300));
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b + 1e-300,
                "d = {d}: {a} vs {b}"
            );
        }
        assert!(worst < 1e-15, "{worst}");
        assert_eq!(acos_near_one(1.0), 0.0);
        assert_eq!(acos_near_one(0.0), 0.0f64.acos());
    }
}
