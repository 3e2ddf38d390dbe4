//! Cameras, markers, force-torque, tactile arrays and accelerometers.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use rand::RngExt;
use rand_distr::{Distribution, Normal};

use super::model::{IMAGE_HEIGHT, IMAGE_WIDTH, Sim};
use crate::BackendError;
use crate::api::{
    Image, ImageKind, MarkerNoise, MarkerObservation, Pose, SensorKind, TactileArray, Wrench,
};
use crate::mujoco::iso_from_xpos_xmat;
use crate::python::PyResultExt;

const FORCE_HELPER: &str = r"
def _mantis_body_normal_force(m, d, body, _buf=np.zeros(6)):
    total = 0.0
    gb = m.geom_bodyid
    for i in range(d.ncon):
        c = d.contact[i]
        if gb[c.geom[0]] == body or gb[c.geom[1]] == body:
            mujoco.mj_contactForce(m, d, i, _buf)
            total += abs(_buf[0])
    return total
";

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

    pub(super) fn render(&mut self, camera: &str, kind: ImageKind) -> Result<Image, BackendError> {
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
    pub(super) fn world_from_camera(&self, cam: usize) -> Result<Isometry3<f64>, BackendError> {
        let p = self.read(&self.cam_xpos)?;
        let r = self.read(&self.cam_xmat)?;
        Ok(iso_from_xpos_xmat(
            &p[3 * cam..3 * cam + 3],
            &r[9 * cam..9 * cam + 9],
        ))
    }

    pub(super) fn markers(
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
        let g = geomid.readonly().as_slice().map_or(-1, |s| s[0]);
        let hit_body = usize::try_from(g)
            .ok()
            .and_then(|g| self.meta.geom_bodyid.get(g).copied());
        Ok(hit_body != Some(cam_body))
    }

    pub(super) fn wrench(&self, sensor: &str) -> Result<Wrench, BackendError> {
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
        // The sensor's site is named like the sensor without `_force` (the models' rule).
        let world_from_sensor = match self.meta.site(base) {
            Some(s) => {
                let (sp, sm) = (self.view(&self.site_xpos)?, self.view(&self.site_xmat)?);
                Pose::from_isometry(&iso_from_xpos_xmat(
                    &sp[3 * s..3 * s + 3],
                    &sm[9 * s..9 * s + 9],
                ))
            }
            None => Pose::IDENTITY,
        };
        Ok(Wrench {
            force_n: [fv[0], fv[1], fv[2]],
            torque_nm: [tv[0], tv[1], tv[2]],
            world_from_sensor,
        })
    }

    pub(super) fn accelerometer(&self, sensor: &str) -> Result<[f64; 3], BackendError> {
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

    pub(super) fn tactile(&mut self) -> Result<Vec<TactileArray>, BackendError> {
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
}
