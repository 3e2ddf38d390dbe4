//! Loading: the composed MJCF into MuJoCo, the index tables read once, the description
//! built, the servos set to hold the start pose.

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use rand::SeedableRng;
use rand::rngs::StdRng;

use super::model::{IMAGE_HEIGHT, IMAGE_WIDTH, Meta, Sim};
use crate::api::{BaseKind, RobotDescription};
use crate::models::ComposedModel;
use crate::mujoco::{
    OBJ_ACTUATOR, OBJ_BODY, OBJ_CAMERA, OBJ_JOINT, OBJ_SENSOR, OBJ_SITE, array, chunks, copy_f64,
    copy_usize, names,
};
use crate::python::PyResultExt;
use crate::{BackendError, SimConfig};

impl<'py> Sim<'py> {
    /// Loads `composed` on this thread, which then owns the model and data.
    pub(super) fn load(
        py: Python<'py>,
        cfg: &SimConfig,
        composed: &ComposedModel,
    ) -> Result<Self, BackendError> {
        let mj = py.import("mujoco").py_err(py)?;
        let np = py.import("numpy").py_err(py)?;
        let assets = PyDict::new(py);
        for (k, v) in &composed.assets {
            assets
                .set_item(k, PyBytes::new(py, v.as_bytes()))
                .py_err(py)?;
        }
        let model_cls = mj.getattr("MjModel").py_err(py)?;
        let m = model_cls
            .call_method1("from_xml_string", (composed.xml.as_str(), assets))
            .py_err(py)?;
        // A diverging simulation must stay diverged so we can report it, instead of MuJoCo
        // silently resetting the data.
        (|| -> PyResult<()> {
            let opt = m.getattr("opt")?;
            let flags: i64 = opt.getattr("disableflags")?.extract()?;
            let bit: i64 = mj
                .getattr("mjtDisableBit")?
                .getattr("mjDSBL_AUTORESET")?
                .call_method0("__int__")?
                .extract()?;
            opt.setattr("disableflags", flags | bit)?;
            let glob = m.getattr("vis")?.getattr("global_")?;
            let w: i64 = glob.getattr("offwidth")?.extract()?;
            let h: i64 = glob.getattr("offheight")?.extract()?;
            glob.setattr("offwidth", w.max(IMAGE_WIDTH as i64))?;
            glob.setattr("offheight", h.max(IMAGE_HEIGHT as i64))?;
            m.getattr("vis")?
                .getattr("quality")?
                .setattr("offsamples", 0)?;
            Ok(())
        })()
        .py_err(py)?;
        let d = mj.getattr("MjData").py_err(py)?.call1((&m,)).py_err(py)?;
        let nkey: usize = m.getattr("nkey").py_err(py)?.extract().py_err(py)?;
        if nkey > 0 {
            mj.call_method1("mj_resetDataKeyframe", (&m, &d, 0))
                .py_err(py)?;
        }
        mj.call_method1("mj_forward", (&m, &d)).py_err(py)?;

        let meta = read_meta(&mj, &np, &m).py_err(py)?;
        if let Some(dt) = cfg.timestep_s {
            if !(dt.is_finite() && dt > 0.0 && dt <= 0.01) {
                return Err(BackendError::invalid(
                    "timestep",
                    format!("{dt} s (must be in (0, 0.01])"),
                ));
            }
            m.getattr("opt")
                .and_then(|o| o.setattr("timestep", dt))
                .py_err(py)?;
        }
        let timestep_s: f64 = m
            .getattr("opt")
            .and_then(|o| o.getattr("timestep"))
            .and_then(|t| t.extract())
            .py_err(py)?;

        let get = |o: &Bound<'py, PyAny>, n: &str| array(o, n).py_err(py);
        let bad_warnings = ["mjWARN_BADQACC", "mjWARN_BADQVEL", "mjWARN_BADQPOS"]
            .iter()
            .map(|w| -> PyResult<(&'static str, Bound<'py, PyAny>)> {
                let i = mj
                    .getattr("mjtWarning")?
                    .getattr(*w)?
                    .call_method0("__int__")?;
                Ok((*w, d.getattr("warning")?.get_item(i)?))
            })
            .collect::<PyResult<Vec<_>>>()
            .py_err(py)?;
        let mut sim = Sim {
            py,
            step_fn: mj.getattr("mj_step").py_err(py)?,
            forward_fn: mj.getattr("mj_forward").py_err(py)?,
            qpos: get(&d, "qpos")?,
            qvel: get(&d, "qvel")?,
            ctrl: get(&d, "ctrl")?,
            qfrc_actuator: get(&d, "qfrc_actuator")?,
            xpos: get(&d, "xpos")?,
            xquat: get(&d, "xquat")?,
            site_xpos: get(&d, "site_xpos")?,
            site_xmat: get(&d, "site_xmat")?,
            cam_xpos: get(&d, "cam_xpos")?,
            cam_xmat: get(&d, "cam_xmat")?,
            sensordata: get(&d, "sensordata")?,
            mj,
            m,
            d,
            meta,
            desc: RobotDescription {
                robot: cfg.robot.clone(),
                scene: cfg.scene.clone(),
                base: BaseKind::Holonomic,
                joints: vec![],
                links: vec![],
                end_effectors: vec![],
                sensors: vec![],
                objects: vec![],
                geoms: vec![],
                markers: vec![],
                timestep_s,
            },
            timestep_s,
            joints: vec![],
            base_body: 0,
            base_q: None,
            base_acts: [None; 3],
            base_cmd: [0.0; 3],
            arms: vec![],
            objects: vec![],
            link_bodies: vec![],
            named_bodies: vec![],
            renderer: None,
            tactile: vec![],
            force_helper: None,
            bad_warnings,
            rng: StdRng::seed_from_u64(cfg.seed),
            saved: vec![],
            blocked: vec![],
            initial_qpos: vec![],
            initial_ctrl: vec![],
            diverged: None,
            raise_on_step: false,
            servo_nominal: std::collections::HashMap::new(),
            time_carry_s: 0.0,
        };
        sim.describe(&np)?;
        if nkey == 0 {
            sim.hold_position()?;
        }
        sim.initial_qpos = sim.read(&sim.qpos)?;
        sim.initial_ctrl = sim.read(&sim.ctrl)?;
        Ok(sim)
    }

    /// Releases the renderer (its GL context belongs to this thread).
    pub(super) fn close(&mut self) {
        if let Some(r) = self.renderer.take() {
            let _ = r.call_method0("close");
        }
    }
}

fn read_meta(
    mj: &Bound<'_, PyModule>,
    np: &Bound<'_, PyModule>,
    m: &Bound<'_, PyAny>,
) -> PyResult<Meta> {
    Ok(Meta {
        body_names: names(mj, m, OBJ_BODY, "nbody")?,
        body_parent: copy_usize(np, m, "body_parentid")?,
        jnt_names: names(mj, m, OBJ_JOINT, "njnt")?,
        jnt_type: copy_usize(np, m, "jnt_type")?,
        jnt_qposadr: copy_usize(np, m, "jnt_qposadr")?,
        jnt_dofadr: copy_usize(np, m, "jnt_dofadr")?,
        jnt_bodyid: copy_usize(np, m, "jnt_bodyid")?,
        jnt_range: chunks::<2>(&copy_f64(np, m, "jnt_range")?),
        jnt_limited: copy_f64(np, m, "jnt_limited")?
            .into_iter()
            .map(|v| v != 0.0)
            .collect(),
        jnt_axis: chunks::<3>(&copy_f64(np, m, "jnt_axis")?),
        act_names: names(mj, m, OBJ_ACTUATOR, "nu")?,
        site_names: names(mj, m, OBJ_SITE, "nsite")?,
        site_bodyid: copy_usize(np, m, "site_bodyid")?,
        cam_names: names(mj, m, OBJ_CAMERA, "ncam")?,
        cam_bodyid: copy_usize(np, m, "cam_bodyid")?,
        cam_fovy_deg: copy_f64(np, m, "cam_fovy")?,
        sensor_names: names(mj, m, OBJ_SENSOR, "nsensor")?,
        sensor_adr: copy_usize(np, m, "sensor_adr")?,
        geom_bodyid: copy_usize(np, m, "geom_bodyid")?,
        body_mocapid: copy_f64(np, m, "body_mocapid")?
            .into_iter()
            .map(|v| (v >= 0.0).then_some(v as usize))
            .collect(),
    })
}
