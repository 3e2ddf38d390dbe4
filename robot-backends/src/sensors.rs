//! Cameras, markers, force-torque, tactile arrays, accelerometers and grippers.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use rand::RngExt;
use rand_distr::{Distribution, Normal};

use crate::BackendError;
use crate::api::*;
use crate::python::PyResultExt;
use crate::sim::{IMAGE_HEIGHT, IMAGE_WIDTH, Sim, iso_from_xpos_xmat};

/// A MuJoCo `tactile` sensor: depth per taxel, turned into forces with the contact force
/// on the pad's body.
pub(crate) struct TactileSlot {
    pub name: String,
    pub rows: usize,
    pub cols: usize,
    pub adr: usize,
    /// Body whose contacts load this pad.
    pub pad_body: usize,
    /// `<name without _tactile>_touch`: the pad's total normal force, if the model has it.
    pub touch_adr: Option<usize>,
}

pub(crate) fn discover_tactile(
    sim: &Sim<'_>,
    np: &Bound<'_, PyModule>,
) -> Result<Vec<TactileSlot>, BackendError> {
    let py = sim.py;
    let m = &sim.m;
    let tactile_type: usize = sim
        .mj
        .getattr("mjtSensor")
        .and_then(|e| e.getattr("mjSENS_TACTILE"))
        .and_then(|v| v.call_method0("__int__"))
        .and_then(|v| v.extract())
        .py_err(py)?;
    let read = |name: &str| -> Result<Vec<f64>, BackendError> {
        (|| -> PyResult<Vec<f64>> {
            let a = np.call_method1("ascontiguousarray", (m.getattr(name)?, "float64"))?;
            let a = a.call_method0("ravel")?.cast_into::<PyArrayDyn<f64>>()?;
            let ro = a.readonly();
            Ok(ro.as_slice().map(<[f64]>::to_vec).unwrap_or_default())
        })()
        .py_err(py)
    };
    let stype = read("sensor_type")?;
    let objid = read("sensor_objid")?;
    let refid = read("sensor_refid")?;
    let vertadr = read("mesh_vertadr")?;
    let vertnum = read("mesh_vertnum")?;
    let vert = read("mesh_vert")?;
    let geom_body = &sim.meta.geom_bodyid;
    let mut out = Vec::new();
    for (i, name) in sim.meta.sensor_names.iter().enumerate() {
        if stype[i] as usize != tactile_type {
            continue;
        }
        let mesh = objid[i] as usize;
        let (va, vn) = (vertadr[mesh] as usize, vertnum[mesh] as usize);
        let v = |k: usize, c: usize| vert[3 * (va + k) + c];
        // A builtin plate lists its taxels row by row: the first row is the run of vertices
        // that share the coordinate vertices 0 and 1 have in common.
        let cols = (0..3)
            .filter(|&c| vn > 1 && (v(0, c) - v(1, c)).abs() < 1e-12)
            .map(|c| {
                (1..vn)
                    .find(|&k| (v(k, c) - v(0, c)).abs() > 1e-12)
                    .unwrap_or(vn)
            })
            .min()
            .unwrap_or(vn)
            .max(1);
        let rows = vn / cols;
        let pad_geom = refid[i].max(0.0) as usize;
        out.push(TactileSlot {
            name: name.clone(),
            rows,
            cols,
            adr: sim.meta.sensor_adr[i],
            pad_body: geom_body.get(pad_geom).copied().unwrap_or(0),
            touch_adr: name
                .strip_suffix("_tactile")
                .and_then(|b| sim.meta.sensor(&format!("{b}_touch")))
                .map(|t| sim.meta.sensor_adr[t]),
        });
    }
    Ok(out)
}

const FORCE_HELPER: &str = r#"
def _mantis_body_normal_force(m, d, body, _buf=np.zeros(6)):
    total = 0.0
    gb = m.geom_bodyid
    for i in range(d.ncon):
        c = d.contact[i]
        if gb[c.geom[0]] == body or gb[c.geom[1]] == body:
            mujoco.mj_contactForce(m, d, i, _buf)
            total += abs(_buf[0])
    return total
"#;

impl<'py> Sim<'py> {
    fn sensor_slice(&self, adr: usize, dim: usize) -> Result<Vec<f64>, BackendError> {
        let ro = self.sensordata.readonly();
        let s = ro
            .as_slice()
            .map_err(|e| BackendError::invalid("sensordata", e.to_string()))?;
        Ok(s[adr..adr + dim].to_vec())
    }

    fn sensor_names_of(&self, kind: SensorKind) -> Vec<String> {
        self.desc
            .sensors
            .iter()
            .filter(|s| s.kind == kind)
            .map(|s| s.name.clone())
            .collect()
    }

    fn camera_id(&self, camera: &str) -> Result<usize, BackendError> {
        self.meta
            .camera(camera)
            .ok_or_else(|| BackendError::UnknownSensor {
                name: camera.to_string(),
                valid: self
                    .meta
                    .cam_names
                    .iter()
                    .filter(|n| !n.is_empty())
                    .cloned()
                    .collect(),
            })
    }

    fn renderer(&mut self) -> Result<Bound<'py, PyAny>, BackendError> {
        if let Some(r) = &self.renderer {
            return Ok(r.clone());
        }
        let py = self.py;
        let r = (|| -> PyResult<Bound<'py, PyAny>> {
            let r = self
                .mj
                .getattr("Renderer")?
                .call1((&self.m, IMAGE_HEIGHT, IMAGE_WIDTH))?;
            // Shadows and reflections cost ~10x the frame time on a software renderer.
            let flags = r.getattr("scene")?.getattr("flags")?;
            let rnd = self.mj.getattr("mjtRndFlag")?;
            for f in ["mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX"] {
                flags.set_item(rnd.getattr(f)?, false)?;
            }
            Ok(r)
        })()
        .py_err(py)?;
        self.renderer = Some(r.clone());
        Ok(r)
    }

    pub(crate) fn render(&mut self, camera: &str, kind: ImageKind) -> Result<Image, BackendError> {
        self.camera_id(camera)?;
        let r = self.renderer()?;
        let py = self.py;
        (|| -> PyResult<Image> {
            if kind == ImageKind::Depth {
                r.call_method0("enable_depth_rendering")?;
            }
            let kwargs = pyo3::types::PyDict::new(py);
            kwargs.set_item("camera", camera)?;
            r.call_method("update_scene", (&self.d,), Some(&kwargs))?;
            let px = r.call_method0("render");
            if kind == ImageKind::Depth {
                r.call_method0("disable_depth_rendering")?;
            }
            let px = px?;
            Ok(match kind {
                ImageKind::Rgb => {
                    let a = px.cast_into::<PyArrayDyn<u8>>()?;
                    let ro = a.readonly();
                    Image::Rgb {
                        width: IMAGE_WIDTH,
                        height: IMAGE_HEIGHT,
                        data: ro.as_slice()?.to_vec(),
                    }
                }
                ImageKind::Depth => {
                    let a = px.cast_into::<PyArrayDyn<f32>>()?;
                    let ro = a.readonly();
                    Image::Depth {
                        width: IMAGE_WIDTH,
                        height: IMAGE_HEIGHT,
                        data_m: ro.as_slice()?.to_vec(),
                    }
                }
            })
        })()
        .py_err(py)
    }

    /// `world_from_camera` in MuJoCo's camera convention: x right, y up, looking along -z.
    pub(crate) fn world_from_camera(&self, cam: usize) -> Result<Isometry3<f64>, BackendError> {
        let p = self.read(&self.cam_xpos)?;
        let r = self.read(&self.cam_xmat)?;
        Ok(iso_from_xpos_xmat(
            &p[3 * cam..3 * cam + 3],
            &r[9 * cam..9 * cam + 9],
        ))
    }

    pub(crate) fn markers(
        &mut self,
        camera: &str,
        noise: &MarkerNoise,
    ) -> Result<Vec<MarkerObservation>, BackendError> {
        let cam = self.camera_id(camera)?;
        for (what, v) in [
            ("sigma_pos_m", noise.sigma_pos_m),
            ("sigma_orient_rad", noise.sigma_orient_rad),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(BackendError::invalid(
                    format!("marker noise {what}"),
                    format!("{v} (must be >= 0)"),
                ));
            }
        }
        if !(0.0..=1.0).contains(&noise.outlier_ratio) {
            return Err(BackendError::invalid(
                "marker noise outlier_ratio",
                format!("{} (must be in [0, 1])", noise.outlier_ratio),
            ));
        }
        let world_from_cam = self.world_from_camera(cam)?;
        let cam_from_world = world_from_cam.inverse();
        let tan_y = (self.meta.cam_fovy_deg[cam].to_radians() / 2.0).tan();
        let tan_x = tan_y * IMAGE_WIDTH as f64 / IMAGE_HEIGHT as f64;
        let sp = self.read(&self.site_xpos)?;
        let sm = self.read(&self.site_xmat)?;
        let cam_body = self.meta.cam_bodyid[cam];
        let pos_noise = Normal::new(0.0, noise.sigma_pos_m)
            .map_err(|e| BackendError::invalid("sigma_pos_m", e.to_string()))?;
        let rot_noise = Normal::new(0.0, noise.sigma_orient_rad)
            .map_err(|e| BackendError::invalid("sigma_orient_rad", e.to_string()))?;
        let mut out = Vec::new();
        let marker_sites: Vec<(usize, String)> = self
            .meta
            .site_names
            .iter()
            .enumerate()
            .filter_map(|(s, n)| Some((s, n.strip_prefix("marker_")?.to_string())))
            .collect();
        for (s, link) in marker_sites {
            let world_from_marker =
                iso_from_xpos_xmat(&sp[3 * s..3 * s + 3], &sm[9 * s..9 * s + 9]);
            let cam_from_marker = cam_from_world * world_from_marker;
            let p = cam_from_marker.translation.vector;
            let depth = -p.z;
            if depth <= 0.01 || (p.x / depth).abs() > tan_x || (p.y / depth).abs() > tan_y {
                continue;
            }
            if noise.occlusion
                && self.occluded(
                    world_from_marker.translation.vector,
                    world_from_cam.translation.vector,
                    self.meta.site_bodyid[s],
                    cam_body,
                )?
            {
                continue;
            }
            let outlier =
                noise.outlier_ratio > 0.0 && self.rng.random::<f64>() < noise.outlier_ratio;
            let observed = if outlier {
                // Uniform over the camera's view volume (0.3-3 m deep) and over rotations.
                let z = self.rng.random_range(0.3..3.0);
                let x = self.rng.random_range(-1.0..1.0) * tan_x * z;
                let y = self.rng.random_range(-1.0..1.0) * tan_y * z;
                Isometry3::from_parts(Translation3::new(x, y, -z), self.uniform_rotation())
            } else {
                let dp = Vector3::new(
                    pos_noise.sample(&mut self.rng),
                    pos_noise.sample(&mut self.rng),
                    pos_noise.sample(&mut self.rng),
                );
                let dr = Vector3::new(
                    rot_noise.sample(&mut self.rng),
                    rot_noise.sample(&mut self.rng),
                    rot_noise.sample(&mut self.rng),
                );
                Isometry3::from_parts(
                    Translation3::from(p + dp),
                    UnitQuaternion::from_scaled_axis(dr) * cam_from_marker.rotation,
                )
            };
            out.push(MarkerObservation {
                link,
                camera_from_marker: Pose::from_isometry(&observed),
                outlier,
            });
        }
        Ok(out)
    }

    fn uniform_rotation(&mut self) -> UnitQuaternion<f64> {
        // Shoemake's method.
        let (u1, u2, u3): (f64, f64, f64) =
            (self.rng.random(), self.rng.random(), self.rng.random());
        let tau = std::f64::consts::TAU;
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            b * (tau * u3).cos(),
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
        ))
    }

    /// Is the straight line from a marker to the camera blocked by any geom other than
    /// those of the marker's and the camera's bodies?
    fn occluded(
        &self,
        marker: Vector3<f64>,
        camera: Vector3<f64>,
        marker_body: usize,
        cam_body: usize,
    ) -> Result<bool, BackendError> {
        let py = self.py;
        let pnt = PyArray1::from_slice(py, marker.as_slice());
        let dir = camera - marker;
        let vec = PyArray1::from_slice(py, dir.as_slice());
        let geomid = PyArray1::<i32>::zeros(py, 1, false);
        let x: f64 = self
            .mj
            .call_method1(
                "mj_ray",
                (
                    &self.m,
                    &self.d,
                    pnt,
                    vec,
                    py.None(),
                    true,
                    marker_body as i32,
                    &geomid,
                ),
            )
            .and_then(|x| x.extract())
            .py_err(py)?;
        if !(0.0..1.0 - 1e-6).contains(&x) {
            return Ok(false);
        }
        let g = geomid.readonly().as_slice().map(|s| s[0]).unwrap_or(-1);
        let hit_body = usize::try_from(g)
            .ok()
            .and_then(|g| self.meta.geom_bodyid.get(g).copied());
        Ok(hit_body != Some(cam_body))
    }

    pub(crate) fn wrench(&self, sensor: &str) -> Result<Wrench, BackendError> {
        let base = sensor.strip_suffix("_force").unwrap_or(sensor);
        let (Some(f), Some(t)) = (
            self.meta.sensor(&format!("{base}_force")),
            self.meta.sensor(&format!("{base}_torque")),
        ) else {
            return Err(BackendError::UnknownSensor {
                name: sensor.to_string(),
                valid: self.sensor_names_of(SensorKind::ForceTorque),
            });
        };
        let fv = self.sensor_slice(self.meta.sensor_adr[f], 3)?;
        let tv = self.sensor_slice(self.meta.sensor_adr[t], 3)?;
        Ok(Wrench {
            force_n: [fv[0], fv[1], fv[2]],
            torque_nm: [tv[0], tv[1], tv[2]],
        })
    }

    pub(crate) fn accelerometer(&self, sensor: &str) -> Result<[f64; 3], BackendError> {
        let valid = self.sensor_names_of(SensorKind::Accelerometer);
        let Some(s) = valid
            .iter()
            .any(|v| v == sensor)
            .then(|| self.meta.sensor(sensor))
            .flatten()
        else {
            return Err(BackendError::UnknownSensor {
                name: sensor.to_string(),
                valid,
            });
        };
        let v = self.sensor_slice(self.meta.sensor_adr[s], 3)?;
        Ok([v[0], v[1], v[2]])
    }

    pub(crate) fn tactile(&mut self) -> Result<Vec<TactileArray>, BackendError> {
        if self.tactile.is_empty() {
            return Ok(Vec::new());
        }
        let py = self.py;
        if self.force_helper.is_none() && self.tactile.iter().any(|t| t.touch_adr.is_none()) {
            let globals = pyo3::types::PyDict::new(py);
            (|| -> PyResult<()> {
                globals.set_item("mujoco", &self.mj)?;
                globals.set_item("np", py.import("numpy")?)?;
                let code = std::ffi::CString::new(FORCE_HELPER)?;
                py.run(&code, Some(&globals), None)
            })()
            .py_err(py)?;
            self.force_helper = globals.get_item("_mantis_body_normal_force").py_err(py)?;
        }
        let mut out = Vec::new();
        for t in &self.tactile {
            let n = t.rows * t.cols;
            let depth = self.sensor_slice(t.adr, n)?;
            let total_n: f64 = match (t.touch_adr, &self.force_helper) {
                (Some(adr), _) => self.sensor_slice(adr, 1)?[0],
                (None, Some(helper)) => helper
                    .call1((&self.m, &self.d, t.pad_body))
                    .and_then(|f| f.extract())
                    .py_err(py)?,
                (None, None) => 0.0,
            };
            // MuJoCo reports how deep each taxel is pressed; the pad's contact force is
            // shared among taxels in proportion to that depth.
            let sum: f64 = depth.iter().map(|d| d.max(0.0)).sum();
            let force_n = depth
                .iter()
                .map(|d| {
                    if sum > 0.0 {
                        total_n * d.max(0.0) / sum
                    } else {
                        0.0
                    }
                })
                .collect();
            out.push(TactileArray {
                name: t.name.clone(),
                rows: t.rows,
                cols: t.cols,
                force_n,
            });
        }
        Ok(out)
    }

    fn arm_index(&self, arm: &str) -> Result<usize, BackendError> {
        self.arms
            .iter()
            .position(|a| a.arm == arm)
            .ok_or_else(|| BackendError::UnknownSensor {
                name: arm.to_string(),
                valid: self.arms.iter().map(|a| a.arm.clone()).collect(),
            })
    }

    fn gripper_arm(&self, arm: &str) -> Result<usize, BackendError> {
        let i = self.arm_index(arm)?;
        if self.arms[i].fingers.is_empty() {
            return Err(BackendError::UnknownSensor {
                name: arm.to_string(),
                valid: self
                    .arms
                    .iter()
                    .filter(|a| !a.fingers.is_empty())
                    .map(|a| a.arm.clone())
                    .collect(),
            });
        }
        Ok(i)
    }

    /// Finger opening range: the sum of the finger joints' ranges.
    fn opening_range(&self, arm: usize) -> [f64; 2] {
        let mut lo = 0.0;
        let mut hi = 0.0;
        for &f in &self.arms[arm].fingers {
            let r = self.meta.jnt_range[self.joints[f].jnt];
            lo += r[0];
            hi += r[1];
        }
        [lo, hi]
    }

    pub(crate) fn set_gripper(&mut self, arm: &str, opening_m: f64) -> Result<(), BackendError> {
        let i = self.gripper_arm(arm)?;
        if !opening_m.is_finite() {
            return Err(BackendError::invalid(
                "gripper opening",
                format!("{opening_m} is not finite"),
            ));
        }
        let [lo, hi] = self.opening_range(i);
        let opening = opening_m.clamp(lo, hi);
        // Every finger joint moves outward by its share of the opening.
        let arm = &self.arms[i];
        if let Some(a) = arm.gripper_act {
            return self.write(&self.ctrl, |ctrl| ctrl[a] = opening);
        }
        let share = opening / arm.fingers.len() as f64;
        self.write(&self.ctrl, |ctrl| {
            for &a in &arm.finger_acts {
                ctrl[a] = share;
            }
        })
    }

    pub(crate) fn gripper_state(&self, arm: &str) -> Result<GripperState, BackendError> {
        let i = self.gripper_arm(arm)?;
        let qpos = self.read(&self.qpos)?;
        let qvel = self.read(&self.qvel)?;
        let a = &self.arms[i];
        let opening_m = a.fingers.iter().map(|&f| qpos[self.joints[f].qadr]).sum();
        let velocity_m_s = a.fingers.iter().map(|&f| qvel[self.joints[f].dadr]).sum();
        let force = self.d.getattr("actuator_force").py_err(self.py)?;
        let force = force
            .cast_into::<PyArrayDyn<f64>>()
            .map_err(|e| BackendError::invalid("actuator_force", e.to_string()))?;
        let ro = force.readonly();
        let f = ro
            .as_slice()
            .map_err(|e| BackendError::invalid("actuator_force", e.to_string()))?;
        // Squeezing drives the fingers inward: the grip force is the servo force toward closing.
        let force_n = a
            .gripper_act
            .into_iter()
            .chain(a.finger_acts.iter().copied())
            .map(|act| (-f[act]).max(0.0))
            .fold(0.0, f64::max);
        Ok(GripperState {
            opening_m,
            velocity_m_s,
            force_n,
        })
    }
}
