//! The over-parametrised pose of sec. 3.2.1: a transform as its 12 free matrix entries
//! (rotation column-major, then translation), and the way back by re-orthonormalising the
//! rotation with an SVD, plus the two error measures every test of a local model uses.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Entries 0-8: the rotation matrix column by column; 9-11: the translation (m).
pub(crate) type Entries = [f64; 12];

pub(crate) fn entries(iso: &Isometry3<f64>) -> Entries {
    let r = iso.rotation.to_rotation_matrix();
    let m = r.matrix();
    let t = iso.translation.vector;
    [
        m[(0, 0)],
        m[(1, 0)],
        m[(2, 0)],
        m[(0, 1)],
        m[(1, 1)],
        m[(2, 1)],
        m[(0, 2)],
        m[(1, 2)],
        m[(2, 2)],
        t.x,
        t.y,
        t.z,
    ]
}

/// The nearest rigid transform to 12 regressed entries: the rotation part is projected onto
/// SO(3) by an SVD (`U Vᵀ`, with the sign of the last singular vector flipped if that would
/// be a reflection), since the entries are learned independently and drift off the group.
/// Returns `None` if the entries are not finite.
pub(crate) fn from_entries(e: &Entries) -> Option<Isometry3<f64>> {
    if e.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let m = Matrix3::new(e[0], e[3], e[6], e[1], e[4], e[7], e[2], e[5], e[8]);
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut rot = u * v_t;
    if rot.determinant() < 0.0 {
        let mut u = u;
        u.column_mut(2).neg_mut();
        rot = u * v_t;
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
    Some(Isometry3::from_parts(
        Translation3::from(Vector3::new(e[9], e[10], e[11])),
        rotation,
    ))
}

/// Position error (m) and orientation error (rad) of `predicted` against `observed`.
pub(crate) fn pose_errors(predicted: &Isometry3<f64>, observed: &Isometry3<f64>) -> (f64, f64) {
    (
        (predicted.translation.vector - observed.translation.vector).norm(),
        predicted.rotation.angle_to(&observed.rotation),
    )
}

pub(crate) fn is_finite_iso(iso: &Isometry3<f64>) -> bool {
    iso.translation.vector.iter().all(|v| v.is_finite())
        && iso.rotation.coords.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_round_trip_and_svd_projection() {
        let iso = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -1.2, 2.0),
        );
        let back = from_entries(&entries(&iso)).unwrap();
        let (dp, dr) = pose_errors(&iso, &back);
        assert!(dp < 1e-12 && dr < 1e-9);
        // A perturbed matrix comes back as the nearest rotation, not a reflection.
        let mut e = entries(&iso);
        e[0] += 0.05;
        e[4] -= 0.03;
        let near = from_entries(&e).unwrap();
        assert!(pose_errors(&iso, &near).1 < 0.05);
        assert!(from_entries(&[f64::NAN; 12]).is_none());
    }
}
