//! Reads the loaded model into a [`RobotDescription`](crate::api::RobotDescription) and the
//! index tables of [`Sim`], by the models' naming conventions (`models/README.md`) and the
//! robots' definitions of `mantis-robot`.

use mantis_robot::definitions;
use numpy::PyArrayMethods;
use pyo3::prelude::*;

use super::model::{ArmSlot, IMAGE_HEIGHT, IMAGE_WIDTH, JointSlot, ObjectSlot, Sim, TactileSlot};
use crate::BackendError;
use crate::api::{
    BaseKind, EndEffectorInfo, GeomInfo, GeomShape, JointInfo, JointKind, MarkerInfo, ObjectInfo,
    Pose, SensorInfo, SensorKind,
};
use crate::mujoco::{
    JNT_HINGE, JNT_SLIDE, OBJ_GEOM, enum_value, iso_from_xpos_xmat, model_f64s,
    pose_from_xpos_xquat,
};
use crate::python::PyResultExt;
use crate::robots;

fn model_error(detail: String) -> BackendError {
    BackendError::invalid("robot model", detail)
}

impl Sim<'_> {
    /// Fills the description and the slots of the loaded model.
    pub(super) fn describe(&mut self, np: &Bound<'_, PyModule>) -> Result<(), BackendError> {
        describe(self, np)
    }
}

fn describe(sim: &mut Sim<'_>, np: &Bound<'_, PyModule>) -> Result<(), BackendError> {
    let meta = &sim.meta;
    let robot = sim.desc.robot.clone();
    let base_body = meta
        .body("base_link")
        .ok_or_else(|| model_error(format!("robot `{robot}` has no body `base_link`")))?;
    let definition = definitions::definition(&robot);

    // Joints of the robot, in model order.
    let mut joints = Vec::new();
    let mut infos = Vec::new();
    let act_forcerange = model_f64s(np, &sim.m, "actuator_forcerange")?;
    let act_forcelimited = model_f64s(np, &sim.m, "actuator_forcelimited")?;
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
            .map_or_else(
                || definitions::joint_group(&name),
                |(arm, _)| arm.to_string(),
            );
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
            max_velocity: definitions::max_joint_velocity(&robot, &name),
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
    let arm_specs: Vec<(String, String, String)> = match definition {
        Some(d) => d
            .arms
            .iter()
            .map(|a| {
                let site = robots::tool_site(&robot, a.arm).unwrap_or_default();
                (a.arm.to_string(), site.to_string(), a.tool.to_string())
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
        let gripper_group = definitions::gripper_group(&arm);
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
                .map(|c| c.joint_names().iter().map(ToString::to_string).collect())
                .unwrap_or_default(),
            ready_q: definition
                .and_then(|d| d.arm(&arm))
                .map(|a| a.ready_q)
                .filter(|q| chain.as_ref().is_some_and(|c| c.len() == q.len()))
                .map(<[f64]>::to_vec)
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
    let qpos0 = model_f64s(np, &sim.m, "qpos0")?;
    let xaxis = model_f64s(np, &sim.d, "xaxis")?;
    let xanchor = model_f64s(np, &sim.d, "xanchor")?;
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
                axis_world: [xaxis[3 * j], xaxis[3 * j + 1], xaxis[3 * j + 2]],
                anchor_world_m: [xanchor[3 * j], xanchor[3 * j + 1], xanchor[3 * j + 2]],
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
            shape: vec![IMAGE_HEIGHT, IMAGE_WIDTH, 3],
            units: "u8 rgb".into(),
        });
        sensors.push(SensorInfo {
            name: cam.clone(),
            kind: SensorKind::DepthCamera,
            shape: vec![IMAGE_HEIGHT, IMAGE_WIDTH],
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
    let sensor_type = model_f64s(np, &sim.m, "sensor_type")?;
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
    let tactile = discover_tactile(sim, np)?;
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
    let markers = read_markers(sim, np, base_body)?;

    sim.desc.base = definition.map_or(BaseKind::Holonomic, |d| d.base);
    sim.desc.joints = infos;
    sim.desc.links = link_bodies
        .iter()
        .map(|&b| meta.body_names[b].clone())
        .collect();
    sim.desc.end_effectors = end_effectors;
    sim.desc.sensors = sensors;
    sim.desc.objects = object_infos;
    sim.desc.geoms = geoms;
    sim.desc.markers = markers;
    sim.arms = arms;
    sim.objects = objects;
    sim.tactile = tactile;
    sim.joints = joints;
    sim.base_body = base_body;
    sim.base_q = base_q;
    sim.base_acts = base_acts;
    sim.link_bodies = link_bodies;
    sim.named_bodies = named_bodies;
    Ok(())
}

fn read_geoms(sim: &Sim<'_>, np: &Bound<'_, PyModule>) -> Result<Vec<GeomInfo>, BackendError> {
    let m = &sim.m;
    let meta = &sim.meta;
    let gtype = model_f64s(np, m, "geom_type")?;
    let size = model_f64s(np, m, "geom_size")?;
    let pos = model_f64s(np, m, "geom_pos")?;
    let quat = model_f64s(np, m, "geom_quat")?;
    let rgba = model_f64s(np, m, "geom_rgba")?;
    let mut names = Vec::new();
    let f = sim.mj.getattr("mj_id2name").py_err(sim.py)?;
    for g in 0..gtype.len() {
        let n: Option<String> = f
            .call1((m, OBJ_GEOM, g))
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
            body_from_geom: pose_from_xpos_xquat(&pos[3 * g..3 * g + 3], &quat[4 * g..4 * g + 4]),
            rgba: c,
        });
    }
    Ok(out)
}

/// Every `marker_*` site on the robot, placed in the nearest body at or above it that a
/// joint moves (the base for the trunk's marker), as the model's fixed offsets say.
fn read_markers(
    sim: &Sim<'_>,
    np: &Bound<'_, PyModule>,
    base_body: usize,
) -> Result<Vec<MarkerInfo>, BackendError> {
    let meta = &sim.meta;
    let (site_pos, site_quat) = (
        model_f64s(np, &sim.m, "site_pos")?,
        model_f64s(np, &sim.m, "site_quat")?,
    );
    let (body_pos, body_quat) = (
        model_f64s(np, &sim.m, "body_pos")?,
        model_f64s(np, &sim.m, "body_quat")?,
    );
    let moved_by_joint = |b: usize| meta.jnt_bodyid.contains(&b);
    let mut out = Vec::new();
    for (s, name) in meta.site_names.iter().enumerate() {
        let Some(marker) = name.strip_prefix("marker_") else {
            continue;
        };
        let mut body = meta.site_bodyid[s];
        if !meta.is_below(body, base_body) {
            continue;
        }
        let mut link_from_marker =
            pose_from_xpos_xquat(&site_pos[3 * s..3 * s + 3], &site_quat[4 * s..4 * s + 4])
                .to_isometry();
        while body != base_body && !moved_by_joint(body) {
            let parent_from_body = pose_from_xpos_xquat(
                &body_pos[3 * body..3 * body + 3],
                &body_quat[4 * body..4 * body + 4],
            )
            .to_isometry();
            link_from_marker = parent_from_body * link_from_marker;
            body = meta.body_parent[body];
        }
        out.push(MarkerInfo {
            name: marker.to_owned(),
            link: meta.body_names[body].clone(),
            link_from_marker: Pose::from_isometry(&link_from_marker),
        });
    }
    Ok(out)
}

fn discover_tactile(
    sim: &Sim<'_>,
    np: &Bound<'_, PyModule>,
) -> Result<Vec<TactileSlot>, BackendError> {
    let m = &sim.m;
    let tactile_type = enum_value(&sim.mj, "mjtSensor", "mjSENS_TACTILE")?;
    let read = |name: &str| model_f64s(np, m, name);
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
