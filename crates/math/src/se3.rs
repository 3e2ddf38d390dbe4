//! Rigid transforms on nalgebra's `Isometry3<f64>`: URDF-style construction, quaternion
//! conversions in the `[x, y, z, w]` order the rest of the project stores, distances and the
//! small SO(3) exponential / logarithm used by the IK error terms.

use nalgebra::{Isometry3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3, Vector6};

/// URDF `<origin xyz rpy>`: rotation `Rz(yaw) * Ry(pitch) * Rx(roll)` (fixed axes x, y, z),
/// then the translation. nalgebra's `from_euler_angles` uses exactly this convention.
pub fn iso_from_xyz_rpy(xyz_m: [f64; 3], rpy_rad: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz_m[0], xyz_m[1], xyz_m[2]),
        UnitQuaternion::from_euler_angles(rpy_rad[0], rpy_rad[1], rpy_rad[2]),
    )
}

/// A pure translation.
pub fn iso_from_xyz(xyz_m: [f64; 3]) -> Isometry3<f64> {
    Isometry3::translation(xyz_m[0], xyz_m[1], xyz_m[2])
}

/// Roll, pitch, yaw (URDF convention) of a rotation; the inverse of the rotation part of
/// [`iso_from_xyz_rpy`] away from pitch = ±90°.
pub fn rpy_from_rotation(rotation: &UnitQuaternion<f64>) -> [f64; 3] {
    let (r, p, y) = rotation.euler_angles();
    [r, p, y]
}

/// Quaternion from `[x, y, z, w]`; normalised, so slightly denormalised input is accepted.
/// Returns `None` for a zero or non-finite quaternion.
pub fn quat_from_xyzw(xyzw: [f64; 4]) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(xyzw[3], xyzw[0], xyzw[1], xyzw[2]);
    let norm = q.norm();
    if !norm.is_finite() || norm < 1e-12 {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(q))
}

/// `[x, y, z, w]` of a unit quaternion, with `w >= 0` so equal rotations print equally.
pub fn quat_to_xyzw(rotation: &UnitQuaternion<f64>) -> [f64; 4] {
    let c = rotation.coords; // nalgebra stores [i, j, k, w]
    let s = if c.w < 0.0 { -1.0 } else { 1.0 };
    [s * c.x, s * c.y, s * c.z, s * c.w]
}

/// Isometry from a position (metres) and an `[x, y, z, w]` quaternion.
pub fn iso_from_position_xyzw(position_m: [f64; 3], xyzw: [f64; 4]) -> Option<Isometry3<f64>> {
    let rotation = quat_from_xyzw(xyzw)?;
    Some(Isometry3::from_parts(
        Translation3::new(position_m[0], position_m[1], position_m[2]),
        rotation,
    ))
}

/// Position (metres) and `[x, y, z, w]` quaternion of an isometry.
pub fn iso_to_position_xyzw(iso: &Isometry3<f64>) -> ([f64; 3], [f64; 4]) {
    let t = iso.translation.vector;
    ([t.x, t.y, t.z], quat_to_xyzw(&iso.rotation))
}

/// Angle (radians, in `[0, π]`) of the rotation that takes `a` to `b`.
pub fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

/// Euclidean distance between the origins of two frames, metres.
pub fn position_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
}

/// Angle between the orientations of two frames, radians.
pub fn rotation_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    angle_between(&a.rotation, &b.rotation)
}

/// SO(3) exponential: rotation by `|w|` about `w / |w|`.
pub fn exp_so3(w_rad: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*w_rad)
}

/// SO(3) logarithm: the rotation vector (axis × angle, angle in `[0, π]`).
pub fn log_so3(rotation: &UnitQuaternion<f64>) -> Vector3<f64> {
    rotation.scaled_axis()
}

/// Rotation about a unit axis by an angle.
pub fn rotation_about(axis: &Unit<Vector3<f64>>, angle_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(axis, angle_rad)
}

/// The twist (linear then angular, both expressed in the frame both poses are given in) that
/// moves `current` onto `target` to first order: position difference and the rotation vector
/// of `target.rotation * current.rotation⁻¹`.
pub fn pose_error(current: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dw = log_so3(&(target.rotation * current.rotation.inverse()));
    Vector6::new(dp.x, dp.y, dp.z, dw.x, dw.y, dw.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn rpy_matches_urdf_fixed_axis_convention() {
        // URDF: R = Rz(y) Ry(p) Rx(r); check on a vector against explicit matrices.
        let (r, p, y) = (0.3, -0.7, 1.1);
        let iso = iso_from_xyz_rpy([0.0; 3], [r, p, y]);
        let rx = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), r);
        let ry = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), p);
        let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), y);
        let v = Vector3::new(0.2, -1.0, 0.5);
        let expected = rz * ry * rx * v;
        assert!((iso.rotation * v - expected).norm() < 1e-12);
        let back = rpy_from_rotation(&iso.rotation);
        assert!(
            (back[0] - r).abs() < 1e-12
                && (back[1] - p).abs() < 1e-12
                && (back[2] - y).abs() < 1e-12
        );
    }

    #[test]
    fn xyzw_round_trip_and_sign() {
        let q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let xyzw = quat_to_xyzw(&q);
        let back = quat_from_xyzw(xyzw).unwrap();
        assert!(angle_between(&q, &back) < 1e-12);
        let neg = quat_from_xyzw([-xyzw[0], -xyzw[1], -xyzw[2], -xyzw[3]]).unwrap();
        assert_eq!(quat_to_xyzw(&neg), xyzw);
        assert!(quat_from_xyzw([0.0; 4]).is_none());
        assert!(quat_from_xyzw([f64::NAN, 0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn exp_log_and_pose_error() {
        let w = Vector3::new(0.3, -0.2, 0.9);
        assert!((log_so3(&exp_so3(&w)) - w).norm() < 1e-12);
        let a = iso_from_xyz_rpy([1.0, 2.0, 3.0], [0.0, 0.0, 0.0]);
        let b = iso_from_xyz_rpy([1.5, 2.0, 3.0], [0.0, 0.0, FRAC_PI_2]);
        let e = pose_error(&a, &b);
        assert!((e - Vector6::new(0.5, 0.0, 0.0, 0.0, 0.0, FRAC_PI_2)).norm() < 1e-12);
        assert!((position_distance(&a, &b) - 0.5).abs() < 1e-12);
        assert!((rotation_distance(&a, &b) - FRAC_PI_2).abs() < 1e-12);
    }
}
