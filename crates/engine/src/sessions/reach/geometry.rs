//! Pure geometry of the reach session: which way a handle faces, where the base stands in
//! front of it, and the tool poses that approach and touch it.

use mantis_backends::api::{BasePose, GeomShape};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// One primitive of an object, posed in the world.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlacedGeom {
    pub(crate) world_from_geom: Isometry3<f64>,
    pub(crate) shape: GeomShape,
    pub(crate) size_m: [f64; 3],
}

impl PlacedGeom {
    /// Half-extents along the geom's own axes (capsules/cylinders: radius, radius, half-length).
    pub(crate) fn half_extents_m(&self) -> Vector3<f64> {
        let [a, b, c] = self.size_m;
        match self.shape {
            GeomShape::Sphere => Vector3::new(a, a, a),
            GeomShape::Capsule => Vector3::new(a, a, b + a),
            GeomShape::Cylinder => Vector3::new(a, a, b),
            GeomShape::Box | GeomShape::Plane | GeomShape::Mesh => Vector3::new(a, b, c),
        }
    }

    fn volume_proxy(&self) -> f64 {
        let h = self.half_extents_m();
        h.x * h.y * h.z
    }

    /// The world direction of the geom's longest axis.
    pub(crate) fn long_axis(&self) -> Vector3<f64> {
        let h = self.half_extents_m();
        let i = if h.x >= h.y && h.x >= h.z {
            0
        } else if h.y >= h.z {
            1
        } else {
            2
        };
        self.world_from_geom.rotation * Vector3::ith(i, 1.0)
    }
}

/// Unit horizontal part of `v`, if it has one worth trusting.
pub(crate) fn horizontal(v: &Vector3<f64>) -> Option<Vector3<f64>> {
    let h = Vector3::new(v.x, v.y, 0.0);
    let n = h.norm();
    (n > 0.3 * v.norm().max(1e-12) && n > 1e-9).then(|| h / n)
}

/// Which way the handle faces: the horizontal unit vector from the object towards the
/// free space a robot stands in. A door or a drawer front is the object's flattest large
/// box; its thinnest axis is the face normal and the handle sits on the outer side of it.
/// Objects without such a panel (a tray) face along handle − object centre.
pub(crate) fn outward_direction(
    handle_world: &Point3<f64>,
    geoms: &[PlacedGeom],
) -> Option<Vector3<f64>> {
    let panel = geoms
        .iter()
        .filter(|g| g.shape == GeomShape::Box)
        .max_by(|a, b| a.volume_proxy().total_cmp(&b.volume_proxy()));
    if let Some(p) = panel {
        let h = p.half_extents_m();
        let thin = if h.x <= h.y && h.x <= h.z {
            0
        } else if h.y <= h.z {
            1
        } else {
            2
        };
        let others = [h.x, h.y, h.z];
        let second_smallest = {
            let mut s = others;
            s.sort_by(f64::total_cmp);
            s[1]
        };
        // Only a real panel: clearly thinner than it is wide.
        if others[thin] < 0.5 * second_smallest {
            let normal = p.world_from_geom.rotation * Vector3::ith(thin, 1.0);
            if let Some(n) = horizontal(&normal) {
                let to_handle = handle_world - Point3::from(p.world_from_geom.translation.vector);
                return Some(if to_handle.dot(&n) >= 0.0 { n } else { -n });
            }
        }
    }
    // Fall back on the direction from the geometric centre of the object to its handle.
    if geoms.is_empty() {
        return None;
    }
    let centre = geoms.iter().fold(Vector3::zeros(), |acc, g| {
        acc + g.world_from_geom.translation.vector
    }) / geoms.len() as f64;
    horizontal(&(handle_world.coords - centre))
}

/// The base pose from which the handle appears at `(ahead_m, left_m)` in the base frame,
/// with the robot facing against `outward` (towards the object).
pub(crate) fn base_pose_facing(
    handle_world: &Point3<f64>,
    outward: &Vector3<f64>,
    ahead_m: f64,
    left_m: f64,
) -> BasePose {
    let yaw_rad = (-outward.y).atan2(-outward.x);
    let forward = Vector3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0);
    let left = Vector3::new(-yaw_rad.sin(), yaw_rad.cos(), 0.0);
    let base = handle_world.coords - forward * ahead_m - left * left_m;
    BasePose {
        x_m: base.x,
        y_m: base.y,
        yaw_rad,
    }
}

/// A tool pose whose x axis (the approach axis of PR2's and Zora's gripper frames) points
/// along `approach` and whose z axis is as close as possible to `up_hint` (for a gripper:
/// along the handle bar, so the fingers close across it), placed `back_off_m` before
/// `target` along the approach.
pub(crate) fn tool_pose_toward(
    target: &Point3<f64>,
    approach: &Vector3<f64>,
    up_hint: &Vector3<f64>,
    back_off_m: f64,
) -> Isometry3<f64> {
    let x = approach.normalize();
    let mut z = up_hint - x * x.dot(up_hint);
    if z.norm() < 1e-6 {
        // Approach along the hint: any perpendicular does.
        z = x.cross(&Vector3::y());
        if z.norm() < 1e-6 {
            z = x.cross(&Vector3::x());
        }
    }
    let z = z.normalize();
    let y = z.cross(&x);
    let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
    let position = target - x * back_off_m;
    Isometry3::from_parts(
        Translation3::from(position.coords),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::world_from_planar_base;
    use std::f64::consts::FRAC_PI_2;

    fn door_facing_minus_x() -> Vec<PlacedGeom> {
        // A door panel 0.02 thick (x), 0.5 wide (y), 0.7 high (z) centred at (2, 0, 0.5).
        vec![PlacedGeom {
            world_from_geom: Isometry3::translation(2.0, 0.0, 0.5),
            shape: GeomShape::Box,
            size_m: [0.01, 0.25, 0.35],
        }]
    }

    #[test]
    fn panel_normal_points_to_the_handle_side() {
        let geoms = door_facing_minus_x();
        let handle = Point3::new(1.95, 0.2, 0.8);
        let n = outward_direction(&handle, &geoms).unwrap();
        assert!((n - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-9, "{n}");
        // Rotate the door by 90 degrees about z: the normal follows.
        let rot = Isometry3::rotation(Vector3::new(0.0, 0.0, FRAC_PI_2));
        let rotated: Vec<_> = geoms
            .iter()
            .map(|g| PlacedGeom {
                world_from_geom: rot * g.world_from_geom,
                ..*g
            })
            .collect();
        let n = outward_direction(&(rot * handle), &rotated).unwrap();
        assert!((n - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-9, "{n}");
    }

    #[test]
    fn a_tray_faces_from_its_centre_to_its_handle() {
        let tray = vec![PlacedGeom {
            world_from_geom: Isometry3::translation(0.0, 2.0, 0.4),
            shape: GeomShape::Box,
            size_m: [0.25, 0.25, 0.01],
        }];
        let n = outward_direction(&Point3::new(0.0, 1.7, 0.42), &tray).unwrap();
        assert!((n - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-9, "{n}");
    }

    #[test]
    fn base_sees_the_handle_where_asked() {
        let handle = Point3::new(1.95, 0.2, 0.8);
        let out = Vector3::new(-1.0, 0.0, 0.0);
        for (ahead, left) in [(0.6, -0.19), (0.5, 0.0), (0.7, 0.3)] {
            let base = base_pose_facing(&handle, &out, ahead, left);
            let h_base = world_from_planar_base(&base).inverse() * handle;
            assert!((h_base.x - ahead).abs() < 1e-12 && (h_base.y - left).abs() < 1e-12);
            assert!(base.yaw_rad.abs() < 1e-12);
        }
        let base = base_pose_facing(&handle, &Vector3::new(0.0, 1.0, 0.0), 0.6, 0.0);
        assert!((base.yaw_rad + FRAC_PI_2).abs() < 1e-12);
        assert!((base.y_m - 0.8).abs() < 1e-12);
    }

    #[test]
    fn tool_pose_points_its_x_axis_at_the_target() {
        let target = Point3::new(1.0, 2.0, 0.9);
        let approach = Vector3::new(1.0, 1.0, 0.0).normalize();
        let pose = tool_pose_toward(&target, &approach, &Vector3::z(), 0.1);
        let x = pose.rotation * Vector3::x();
        let z = pose.rotation * Vector3::z();
        assert!((x - approach).norm() < 1e-12);
        assert!((z - Vector3::z()).norm() < 1e-12);
        let ahead = pose * Point3::new(0.1, 0.0, 0.0);
        assert!((ahead - target).norm() < 1e-12);
        // A right-handed frame even when the hint is parallel to the approach.
        let pose = tool_pose_toward(&target, &Vector3::z(), &Vector3::z(), 0.0);
        assert!((pose.rotation.to_rotation_matrix().matrix().determinant() - 1.0).abs() < 1e-9);
    }
}
