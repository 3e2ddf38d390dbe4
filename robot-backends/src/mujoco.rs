//! Small helpers over MuJoCo's Python bindings shared by the simulation code: MuJoCo's enum
//! values, model arrays copied into Rust, and MuJoCo poses as Rust ones. Depends only on
//! [`crate::python`].

use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion};
use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;

use crate::BackendError;
use crate::api::Pose;
use crate::python::PyResultExt;

// mjtObj
pub(crate) const OBJ_BODY: i32 = 1;
pub(crate) const OBJ_JOINT: i32 = 3;
pub(crate) const OBJ_GEOM: i32 = 5;
pub(crate) const OBJ_SITE: i32 = 6;
pub(crate) const OBJ_CAMERA: i32 = 7;
pub(crate) const OBJ_ACTUATOR: i32 = 19;
pub(crate) const OBJ_SENSOR: i32 = 20;
// mjtJoint
pub(crate) const JNT_SLIDE: usize = 2;
pub(crate) const JNT_HINGE: usize = 3;

/// A live `float64` array attribute of an `MjModel` or `MjData` (a view, not a copy).
pub(crate) fn array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    Ok(obj.getattr(name)?.cast_into::<PyArrayDyn<f64>>()?)
}

/// Any numeric array attribute, flattened and copied as f64 (load time only).
pub(crate) fn copy_f64(
    np: &Bound<'_, PyModule>,
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<Vec<f64>> {
    let a = np.call_method1("ascontiguousarray", (obj.getattr(name)?, "float64"))?;
    let a = a.call_method0("ravel")?.cast_into::<PyArrayDyn<f64>>()?;
    let ro = a.readonly();
    Ok(ro.as_slice().map(<[f64]>::to_vec).unwrap_or_default())
}

/// [`copy_f64`] with a Python failure as a [`BackendError`].
pub(crate) fn model_f64s(
    np: &Bound<'_, PyModule>,
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> Result<Vec<f64>, BackendError> {
    copy_f64(np, obj, name).py_err(obj.py())
}

/// An index array attribute (ids, addresses, types) as `usize`; negative ids become 0.
pub(crate) fn copy_usize(
    np: &Bound<'_, PyModule>,
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<Vec<usize>> {
    Ok(copy_f64(np, obj, name)?
        .into_iter()
        .map(|v| v.max(0.0) as usize)
        .collect())
}

/// A flat array as rows of `N`.
pub(crate) fn chunks<const N: usize>(v: &[f64]) -> Vec<[f64; N]> {
    v.chunks_exact(N)
        .map(|c| std::array::from_fn(|i| c[i]))
        .collect()
}

/// The names of the model's objects of type `obj` (`mjtObj`), `count` of them (`nbody`, …);
/// unnamed objects get an empty name.
pub(crate) fn names(
    mj: &Bound<'_, PyModule>,
    m: &Bound<'_, PyAny>,
    obj: i32,
    count: &str,
) -> PyResult<Vec<String>> {
    let n: usize = m.getattr(count)?.extract()?;
    let f = mj.getattr("mj_id2name")?;
    (0..n)
        .map(|i| {
            Ok(f.call1((m, obj, i))?
                .extract::<Option<String>>()?
                .unwrap_or_default())
        })
        .collect()
}

/// The integer value of a MuJoCo enum member, e.g. `("mjtSensor", "mjSENS_TACTILE")`.
pub(crate) fn enum_value(
    mj: &Bound<'_, PyModule>,
    enum_name: &str,
    value: &str,
) -> Result<usize, BackendError> {
    mj.getattr(enum_name)
        .and_then(|e| e.getattr(value))
        .and_then(|v| v.call_method0("__int__"))
        .and_then(|v| v.extract())
        .py_err(mj.py())
}

/// A MuJoCo position and `wxyz` quaternion as a [`Pose`].
pub(crate) fn pose_from_xpos_xquat(p: &[f64], q_wxyz: &[f64]) -> Pose {
    Pose {
        position_m: [p[0], p[1], p[2]],
        orientation_xyzw: [q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]],
    }
}

/// A MuJoCo position and row-major rotation matrix as an isometry.
pub(crate) fn iso_from_xpos_xmat(p: &[f64], r: &[f64]) -> Isometry3<f64> {
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(&r[..9]));
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// A MuJoCo position and `wxyz` quaternion as an isometry.
pub(crate) fn iso_from_xpos_xquat(p: &[f64], q_wxyz: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(
            q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3],
        )),
    )
}
