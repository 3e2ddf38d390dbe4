//! Reads the loaded model into a [`RobotDescription`] and the index tables of [`Sim`].

use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;

use crate::BackendError;
use crate::api::*;
use crate::python::PyResultExt;
use crate::robots;
use crate::sim::{ArmSlot, JNT_HINGE, JNT_SLIDE, JointSlot, ObjectSlot, Sim, iso_from_xpos_xmat};

fn model_error(detail: String) -> BackendError {
    BackendError::invalid("robot model", detail)
}

fn f64s(
    np: &Bound<'_, PyModule>,
    m: &Bound<'_, PyAny>,
    name: &str,
) -> Result<Vec<f64>, BackendError> {
    let py = m.py();
    (|| -> PyResult<Vec<f64>> {
        let a = np.call_method1("ascontiguousarray", (m.getattr(name)?, "float64"))?;
        let a = a.call_method0("ravel")?.cast_into::<PyArrayDyn<f64>>()?;
        let ro = a.readonly();
        Ok(ro.as_slice().map(<[f64]>::to_vec).unwrap_or_default())
    })()
    .py_err(py)
}

fn enum_value(
    mj: &Bound<'_, PyModule>,
    enum_name: &str,
    value: &str,
) -> Result<usize, BackendError> {
    let py = mj.py();
    mj.getattr(enum_name)
        .and_then(|e| e.getattr(value))
        .and_then(|v| v.call_method0("__int__"))
        .and_then(|v| v.extract())
        .py_err(py)
}

pub(crate) fn describe(sim: &mut Sim<'_>, np: &Bound<'_, PyModule>) -> Result<(), BackendError> {
    let meta = &sim.meta;
    let robot = sim.desc.robot.clone();
    let base_body = meta
        .body("base_link")
        .ok_or_else(|| model_error(format!("robot `{robot}` has no body `base_link`")))?;
    let spec = robots::spec(&robot);

    // Joints of the robot, in model order.
    let mut joints = Vec::new();
    let mut infos = Vec::new();
    let act_forcerange = f64s(np, &sim.m, "actuator_forcerange")?;
    let act_forcelimited = f64s(np, &sim.m, "actuator_forcelimited")?;
    let chains: Vec<(&'static str, mantis_math::KinematicChain)> =
        mantis_math::robots::arms(&robot).unwrap_or_default();
    for j in 0..meta.jnt_names.len() {
        let t = meta.jnt_type[j];
        if (t != JNT_HINGE && t != JNT_SLIDE) || !meta.is_below(meta.jnt_bodyid[j], base_body) {
            continue;
        }
        let name = meta.jnt_names[j].clone();
        let pos_act = meta.actuator(&format!("{name}_pos"));
        let group = chains
            .iter()
            .find(|(_, c)| c.joint_index(&name).is_some() && name != "torso_lift_joint")
            .map(|(arm, _)| arm.to_string())
            .unwrap_or_else(|| robots::group_of(&name));
        let max_effort = pos_act
            .filter(|a| act_forcelimited.get(*a).is_some_and(|v| *v != 0.0))
            .map(|a| {
                act_forcerange[2 * a]
                    .abs()
                    .max(act_forcerange[2 * a + 1].abs())
            });
        infos.push(JointInfo {
            name: name.clone(),
            kind: if t == JNT_HINGE {
                JointKind::Revolute
            } else {
                JointKind::Prismatic
            },
            group,
            limits: meta.jnt_limited[j].then_some(meta.jnt_range[j]),
            max_velocity: robots::max_velocity(&robot, &name),
            max_effort,
        });
        joints.push(JointSlot {
            name,
            jnt: j,
            qadr: meta.jnt_qposadr[j],
            dadr: meta.jnt_dofadr[j],
            pos_act,
        });
    }

    let base_names = ["base_x", "base_y", "base_yaw"];
    let base_q = {
        let found: Vec<usize> = base_names
            .iter()
            .filter_map(|n| joints.iter().find(|j| j.name == *n).map(|j| j.qadr))
            .collect();
        (found.len() == 3).then(|| [found[0], found[1], found[2]])
    };
    let base_acts = [
        meta.actuator("base_x_vel"),
        meta.actuator("base_y_vel"),
        meta.actuator("base_yaw_vel"),
    ];

    // Links: every body of the robot subtree.
    let link_bodies: Vec<usize> = (0..meta.body_names.len())
        .filter(|&b| meta.is_below(b, base_body) && !meta.body_names[b].is_empty())
        .collect();
    let named_bodies: Vec<usize> = (0..meta.body_names.len())
        .filter(|&b| !meta.body_names[b].is_empty())
        .collect();

    // Arms.
    let mut arms = Vec::new();
    let mut end_effectors = Vec::new();
    let arm_specs: Vec<(String, String, String)> = match &spec {
        Some(s) => s
            .arms
            .iter()
            .map(|a| {
                (
                    a.arm.to_string(),
                    a.tool_site.to_string(),
                    a.tool.to_string(),
                )
            })
            .collect(),
        // Unknown (test) robots: one arm if there is a tool frame of the conventional name.
        None => meta
            .site("gripper_tool_frame")
            .map(|_| {
                vec![(
                    "arm".to_string(),
                    "gripper_tool_frame".to_string(),
                    "gripper".to_string(),
                )]
            })
            .unwrap_or_default(),
    };
    for (arm, site, tool) in arm_specs {
        let tool_site = meta.site(&site).ok_or_else(|| {
            model_error(format!(
                "robot `{robot}` has no tool site `{site}` for arm `{arm}`"
            ))
        })?;
        let chain = chains
            .iter()
            .find(|(a, _)| *a == arm)
            .map(|(_, c)| c.clone());
        let mut chain_slots = Vec::new();
        if let Some(c) = &chain {
            for jn in c.joint_names() {
                let slot = joints.iter().position(|j| j.name == jn).ok_or_else(|| {
                    model_error(format!(
                        "robot `{robot}` lacks joint `{jn}` of the `{arm}` chain"
                    ))
                })?;
                chain_slots.push(slot);
            }
        }
        let gripper_group = match arm.strip_suffix("arm") {
            Some(side) => format!("{side}gripper"),
            None => format!("{arm}_gripper"),
        };
        let fingers: Vec<usize> = infos
            .iter()
            .enumerate()
            .filter(|(_, j)| j.group == gripper_group)
            .map(|(i, _)| i)
            .collect();
        let finger_acts = fingers.iter().filter_map(|&i| joints[i].pos_act).collect();
        let gripper_act = meta.actuator(&format!("{gripper_group}_pos"));
        end_effectors.push(EndEffectorInfo {
            arm: arm.clone(),
            tool,
            chain_joints: chain
                .as_ref()
                .map(|c| c.joint_names().iter().map(|s| s.to_string()).collect())
                .unwrap_or_default(),
        });
        arms.push(ArmSlot {
            arm,
            tool_site,
            chain,
            chain_slots,
            fingers,
            gripper_act,
            finger_acts,
        });
    }

    // Objects of the scene: body <o>, joint <o>_joint, site <o>_handle.
    let mut objects = Vec::new();
    let mut object_infos = Vec::new();
    let qpos0 = f64s(np, &sim.m, "qpos0")?;
    {
        let sp = sim.site_xpos.readonly();
        let sm = sim.site_xmat.readonly();
        let (sp, sm) = (sp.as_slice().unwrap_or(&[]), sm.as_slice().unwrap_or(&[]));
        for b in 0..meta.body_names.len() {
            let name = &meta.body_names[b];
            if name.is_empty() || meta.is_below(b, base_body) {
                continue;
            }
            let (Some(j), Some(s)) = (
                meta.joint(&format!("{name}_joint")),
                meta.site(&format!("{name}_handle")),
            ) else {
                continue;
            };
            let qadr = meta.jnt_qposadr[j];
            object_infos.push(ObjectInfo {
                name: name.clone(),
                kind: if meta.jnt_type[j] == JNT_HINGE {
                    JointKind::Revolute
                } else {
                    JointKind::Prismatic
                },
                limits: meta.jnt_range[j],
                world_from_handle: Pose::from_isometry(&iso_from_xpos_xmat(
                    &sp[3 * s..3 * s + 3],
                    &sm[9 * s..9 * s + 9],
                )),
            });
            objects.push(ObjectSlot {
                name: name.clone(),
                qadr,
                dadr: meta.jnt_dofadr[j],
                q_closed: qpos0[qadr],
                handle_site: s,
            });
        }
    }

    // Sensors.
    let mut sensors = Vec::new();
    let has_markers = meta.site_names.iter().any(|s| s.starts_with("marker_"));
    for cam in &meta.cam_names {
        if cam.is_empty() {
            continue;
        }
        sensors.push(SensorInfo {
            name: cam.clone(),
            kind: SensorKind::RgbCamera,
            shape: vec![crate::sim::IMAGE_HEIGHT, crate::sim::IMAGE_WIDTH, 3],
            units: "u8 rgb".into(),
        });
        sensors.push(SensorInfo {
            name: cam.clone(),
            kind: SensorKind::DepthCamera,
            shape: vec![crate::sim::IMAGE_HEIGHT, crate::sim::IMAGE_WIDTH],
            units: "m".into(),
        });
        if has_markers {
            sensors.push(SensorInfo {
                name: cam.clone(),
                kind: SensorKind::Markers,
                shape: vec![
                    meta.site_names
                        .iter()
                        .filter(|s| s.starts_with("marker_"))
                        .count(),
                    7,
                ],
                units: "m, quaternion xyzw (camera frame)".into(),
            });
        }
    }
    let sensor_type = f64s(np, &sim.m, "sensor_type")?;
    let accel_type = enum_value(&sim.mj, "mjtSensor", "mjSENS_ACCELEROMETER")?;
    for (i, name) in meta.sensor_names.iter().enumerate() {
        if let Some(base) = name.strip_suffix("_force")
            && meta.sensor(&format!("{base}_torque")).is_some()
        {
            sensors.push(SensorInfo {
                name: base.to_string(),
                kind: SensorKind::ForceTorque,
                shape: vec![6],
                units: "N, N m (sensor frame)".into(),
            });
        }
        if sensor_type[i] as usize == accel_type {
            sensors.push(SensorInfo {
                name: name.clone(),
                kind: SensorKind::Accelerometer,
                shape: vec![3],
                units: "m/s^2 (sensor frame)".into(),
            });
        }
    }
    let tactile = crate::sensors::discover_tactile(sim, np)?;
    for t in &tactile {
        sensors.push(SensorInfo {
            name: t.name.clone(),
            kind: SensorKind::Tactile,
            shape: vec![t.rows, t.cols],
            units: "N".into(),
        });
    }
    for a in &arms {
        if !a.fingers.is_empty() {
            sensors.push(SensorInfo {
                name: a.arm.clone(),
                kind: SensorKind::Gripper,
                shape: vec![3],
                units: "m, m/s, N (opening, opening rate, grip force)".into(),
            });
        }
    }

    // Geoms.
    let geoms = read_geoms(sim, np)?;

    sim.desc.base = spec.map(|s| s.base).unwrap_or(BaseKind::Holonomic);
    sim.desc.joints = infos;
    sim.desc.links = link_bodies
        .iter()
        .map(|&b| meta.body_names[b].clone())
        .collect();
    sim.desc.end_effectors = end_effectors;
    sim.desc.sensors = sensors;
    sim.desc.objects = object_infos;
    sim.desc.geoms = geoms;
    sim.arms = arms;
    sim.objects = objects;
    sim.tactile = tactile;
    sim.set_layout(
        joints,
        base_body,
        base_q,
        base_acts,
        link_bodies,
        named_bodies,
    );
    Ok(())
}

fn read_geoms(sim: &Sim<'_>, np: &Bound<'_, PyModule>) -> Result<Vec<GeomInfo>, BackendError> {
    let m = &sim.m;
    let meta = &sim.meta;
    let gtype = f64s(np, m, "geom_type")?;
    let size = f64s(np, m, "geom_size")?;
    let pos = f64s(np, m, "geom_pos")?;
    let quat = f64s(np, m, "geom_quat")?;
    let rgba = f64s(np, m, "geom_rgba")?;
    let mut names = Vec::new();
    let f = sim.mj.getattr("mj_id2name").py_err(sim.py)?;
    for g in 0..gtype.len() {
        let n: Option<String> = f
            .call1((m, crate::sim::OBJ_GEOM, g))
            .and_then(|n| n.extract())
            .py_err(sim.py)?;
        names.push(n);
    }
    let mut out = Vec::new();
    for g in 0..gtype.len() {
        let shape = match gtype[g] as usize {
            0 => GeomShape::Plane,
            2 | 4 => GeomShape::Sphere,
            3 => GeomShape::Capsule,
            5 => GeomShape::Cylinder,
            6 => GeomShape::Box,
            7 => GeomShape::Mesh,
            _ => continue,
        };
        let c: [f32; 4] = std::array::from_fn(|i| rgba[4 * g + i] as f32);
        if c[3] == 0.0 {
            continue;
        }
        let body = meta.body_names[meta.geom_bodyid[g]].clone();
        let body = if body.is_empty() {
            "world".to_string()
        } else {
            body
        };
        out.push(GeomInfo {
            name: names[g]
                .clone()
                .unwrap_or_else(|| format!("{body}_geom{g}")),
            body,
            shape,
            size_m: [size[3 * g], size[3 * g + 1], size[3 * g + 2]],
            body_from_geom: crate::sim::pose_from_xpos_xquat(
                &pos[3 * g..3 * g + 3],
                &quat[4 * g..4 * g + 4],
            ),
            rgba: c,
        });
    }
    Ok(out)
}
