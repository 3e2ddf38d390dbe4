//! The real robots in the real kitchen: simulated kinematics equal the robots' own
//! mantis-math chains, every sensor answers in its documented shape and units, faults change
//! behaviour, IK reaches.

use mantis_backends::*;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn spawn(robot: &str) -> SimHandle {
    SimHandle::spawn(SimConfig {
        robot: robot.into(),
        scene: "kitchen".into(),
        seed: 7,
        timestep_s: None,
    })
    .unwrap_or_else(|e| panic!("{robot} + kitchen loads: {e}"))
}

fn pose_of<'a>(list: &'a [(String, Pose)], name: &str) -> &'a Pose {
    &list
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no pose for {name}"))
        .1
}

fn angle(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

#[test]
fn kinematics_match_the_robots_own_chains() {
    let mut rng = StdRng::seed_from_u64(2026);
    let mut checked = 0;
    for robot in robots() {
        let sim = spawn(robot);
        let desc = sim.description().clone();
        let arms = mantis_math::robots::arms(robot).unwrap();
        if *robot != "cody" {
            let arm_joint = desc
                .joints
                .iter()
                .find(|j| j.group.ends_with("arm"))
                .unwrap();
            assert!(
                arm_joint.max_velocity.is_some_and(|v| v > 1.0),
                "{arm_joint:?}"
            );
        }
        assert_eq!(desc.end_effectors.len(), arms.len(), "{robot}");
        for (arm, chain) in &arms {
            let ee = desc.end_effectors.iter().find(|e| e.arm == *arm).unwrap();
            assert_eq!(ee.chain_joints, chain.joint_names(), "{robot} {arm}");
            for _ in 0..20 {
                let q = chain.random_config(&mut rng);
                let base = BasePose {
                    x_m: rand::RngExt::random_range(&mut rng, -1.0..1.0),
                    y_m: rand::RngExt::random_range(&mut rng, -1.0..1.0),
                    yaw_rad: rand::RngExt::random_range(&mut rng, -3.0..3.0),
                };
                sim.set_base_pose(base).wait().unwrap();
                let named: Vec<(String, f64)> = chain
                    .joint_names()
                    .iter()
                    .map(ToString::to_string)
                    .zip(q.iter().copied())
                    .collect();
                sim.set_joint_positions(named).wait().unwrap();
                let s = sim.state().wait().unwrap();
                let world_from_base = pose_of(&s.world_from_links, "base_link").to_isometry();
                for (joint, base_from_link) in chain.joints.iter().zip(chain.fk_all(&q)) {
                    let sim_link = pose_of(&s.world_from_links, &joint.child_link).to_isometry();
                    let model = world_from_base * base_from_link;
                    let dp = (sim_link.translation.vector - model.translation.vector).norm();
                    let da = angle(&sim_link.rotation, &model.rotation);
                    assert!(
                        dp < 1e-3 && da < 0.1f64.to_radians(),
                        "{robot} {} at {q:?}: {dp} m, {da} rad",
                        joint.child_link
                    );
                }
                let sim_tool = pose_of(&s.world_from_ee, arm).to_isometry();
                let model = world_from_base * chain.fk(&q).unwrap();
                let dp = (sim_tool.translation.vector - model.translation.vector).norm();
                let da = angle(&sim_tool.rotation, &model.rotation);
                assert!(
                    dp < 1e-3 && da < 0.1f64.to_radians(),
                    "{robot} {arm} tool: {dp} m, {da} rad"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 20 * 5);
}

#[test]
fn zora_chain_matches_the_schunk_joint_table() {
    let path = mantis_testdata::data("robots/schunk_lwa_joint_table.txt");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let rows = mantis_math::joint_table::parse_schunk_table(&text).unwrap();
    let chain = mantis_math::robots::zora_arm();
    assert_eq!(rows.len(), chain.len());
    for (row, j) in rows.iter().zip(&chain.joints) {
        assert_eq!(row.name, j.name);
        let table = mantis_math::se3::iso_from_xyz_rpy(row.xyz_m, row.rpy_rad);
        assert!(
            (table.translation.vector - j.parent_from_joint.translation.vector).norm() < 1e-9,
            "{}",
            j.name
        );
        assert!(
            table.rotation.angle_to(&j.parent_from_joint.rotation) < 1e-9,
            "{}",
            j.name
        );
        assert_eq!(Some(row.limits), j.limits);
        assert!((j.axis.into_inner() - Vector3::z()).norm() < 1e-12);
    }
}

#[test]
fn kitchen_objects_are_listed_without_a_sim() {
    let objects = scene_objects("kitchen").unwrap();
    for o in [
        "cabinet_door_left",
        "cabinet_door_right",
        "dishwasher_door",
        "drawer",
        "sliding_door",
        "fridge_door",
        "dishwasher_tray",
        "microwave_door",
    ] {
        assert!(
            objects.iter().any(|x| x == o),
            "{o} missing from {objects:?}"
        );
    }
    assert!(scenes().contains(&"kitchen"));
}

/// The Gaussian noise the marker camera adds, estimated from many draws of one marker.
fn noise_stats(sim: &SimHandle, noise: &MarkerNoise, draws: usize) -> (f64, f64, usize) {
    let truth = sim
        .markers("external_camera", MarkerNoise::default())
        .wait()
        .unwrap();
    let (mut sp, mut so, mut n, mut outliers) = (0.0, 0.0, 0usize, 0usize);
    for _ in 0..draws {
        for obs in sim
            .markers("external_camera", noise.clone())
            .wait()
            .unwrap()
        {
            if obs.outlier {
                outliers += 1;
                continue;
            }
            let t = truth.iter().find(|t| t.link == obs.link).unwrap();
            let (a, b) = (
                obs.camera_from_marker.to_isometry(),
                t.camera_from_marker.to_isometry(),
            );
            let dp = a.translation.vector - b.translation.vector;
            let dr = (a.rotation * b.rotation.inverse()).scaled_axis();
            sp += dp.norm_squared();
            so += dr.norm_squared();
            n += 3;
        }
    }
    ((sp / n as f64).sqrt(), (so / n as f64).sqrt(), outliers)
}

#[test]
fn zora_sensors_cameras_markers_tactile_gripper() {
    let sim = spawn("zora");
    let d = sim.description().clone();
    assert_eq!(d.base, BaseKind::DifferentialDrive);
    // A differential drive ignores sideways commands and drives along its heading.
    sim.set_base_pose(BasePose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.5,
    })
    .wait()
    .unwrap();
    sim.set_base_velocity(0.0, 0.5, 0.0).wait().unwrap();
    let s = sim.step(0.5).wait().unwrap();
    assert!(s.base.x_m.hypot(s.base.y_m) < 0.01, "{:?}", s.base);
    sim.set_base_velocity(0.4, 0.0, 0.0).wait().unwrap();
    let s = sim.step(1.0).wait().unwrap();
    sim.set_base_velocity(0.0, 0.0, 0.0).wait().unwrap();
    assert!(s.base.x_m.hypot(s.base.y_m) > 0.3, "{:?}", s.base);
    assert!(
        (s.base.y_m.atan2(s.base.x_m) - 0.5).abs() < 0.05,
        "{:?}",
        s.base
    );
    sim.reset(7).wait().unwrap();
    let tactile_infos: Vec<&SensorInfo> = d
        .sensors
        .iter()
        .filter(|s| s.kind == SensorKind::Tactile)
        .collect();
    assert_eq!(tactile_infos.len(), 2);
    assert!(
        tactile_infos
            .iter()
            .all(|s| s.shape == [6, 14] && s.units == "N")
    );

    let Image::Rgb {
        width,
        height,
        data,
    } = sim
        .render("external_camera", ImageKind::Rgb)
        .wait()
        .unwrap()
    else {
        panic!("not rgb")
    };
    assert_eq!((width, height, data.len()), (640, 480, 640 * 480 * 3));
    let bright = data.iter().filter(|&&v| v > 30).count();
    assert!(bright > data.len() / 10, "image mostly black: {bright}");
    let Image::Depth { data_m, .. } = sim
        .render("external_camera", ImageKind::Depth)
        .wait()
        .unwrap()
    else {
        panic!("not depth")
    };
    assert_eq!(data_m.len(), 640 * 480);
    // Pixels that see nothing read the far clipping plane (zfar x model extent, ~325 m here).
    assert!(
        data_m
            .iter()
            .all(|v| v.is_finite() && *v > 0.01 && *v < 1000.0)
    );
    assert!(data_m.iter().filter(|v| **v < 10.0).count() > data_m.len() / 10);
    // The arm is 1.5-3 m from the camera; the centre of the image sees it or the kitchen behind.
    let centre = data_m[240 * 640 + 320];
    assert!((0.5..15.0).contains(&centre), "{centre}");

    let truth = sim
        .markers("external_camera", MarkerNoise::default())
        .wait()
        .unwrap();
    assert!(truth.len() >= 3, "{truth:?}");
    assert!(
        truth
            .iter()
            .all(|m| !m.outlier && m.camera_from_marker.position_m[2] < 0.0)
    );
    // Noise-free markers are exactly where the links put them.
    let noise = MarkerNoise {
        sigma_pos_m: 0.01,
        sigma_orient_rad: 0.02,
        outlier_ratio: 0.0,
        occlusion: true,
    };
    let (sp, so, _) = noise_stats(&sim, &noise, 200);
    assert!((sp - 0.01).abs() < 0.001, "position sigma {sp}");
    assert!((so - 0.02).abs() < 0.002, "orientation sigma {so}");
    let with_outliers = MarkerNoise {
        outlier_ratio: 0.3,
        ..noise
    };
    let (_, _, outliers) = noise_stats(&sim, &with_outliers, 100);
    let rate = outliers as f64 / (100 * truth.len()) as f64;
    assert!((rate - 0.3).abs() < 0.06, "outlier rate {rate}");

    // Same seed, same draws.
    let a = sim
        .reset(3)
        .wait()
        .map(|_| {
            sim.markers("external_camera", noise.clone())
                .wait()
                .unwrap()
        })
        .unwrap();
    let b = sim
        .reset(3)
        .wait()
        .map(|_| {
            sim.markers("external_camera", noise.clone())
                .wait()
                .unwrap()
        })
        .unwrap();
    assert_eq!(a, b);

    // Gripper opening follows the command.
    sim.set_gripper("arm", 0.05).wait().unwrap();
    sim.step(1.5).wait().unwrap();
    let g = sim.gripper_state("arm").wait().unwrap();
    assert!((g.opening_m - 0.05).abs() < 0.003, "{g:?}");
    assert!(g.velocity_m_s.abs() < 0.01);
    let t = sim.tactile().wait().unwrap();
    assert_eq!(t.len(), 2);
    assert!(
        t.iter()
            .all(|a| a.rows == 6 && a.cols == 14 && a.force_n.len() == 84)
    );
    assert!(
        t.iter().all(|a| a.force_n.iter().all(|f| *f == 0.0)),
        "touching nothing"
    );
}

#[test]
fn zora_tactile_reacts_to_a_squeeze() {
    // A fixed block between Zora's fingers at the start pose.
    let probe = spawn("zora");
    let s = probe.state().wait().unwrap();
    let palm = pose_of(&s.world_from_links, "gripper_palm_link").to_isometry();
    let p = palm * nalgebra::Point3::new(0.0, 0.0, -0.095);
    let q = palm.rotation.quaternion();
    probe.shutdown();
    let scene = format!(
        r#"<mujoco><worldbody><light pos="0 0 3"/><geom name="floor" type="plane" size="5 5 0.1"/>
           <body name="block" pos="{} {} {}" quat="{} {} {} {}">
             <geom type="box" size="0.012 0.03 0.03" contype="1" conaffinity="3"/></body>
           </worldbody></mujoco>"#,
        p.x, p.y, p.z, q.w, q.i, q.j, q.k
    );
    let sim = SimHandle::spawn_with_models(
        SimConfig {
            robot: "zora".into(),
            scene: "squeeze".into(),
            seed: 0,
            timestep_s: None,
        },
        vec![("scenes/squeeze.xml".into(), scene)],
    )
    .unwrap();
    sim.set_gripper("arm", 0.06).wait().unwrap();
    sim.step(1.0).wait().unwrap();
    let open: f64 = sim
        .tactile()
        .wait()
        .unwrap()
        .iter()
        .flat_map(|a| a.force_n.clone())
        .sum();
    sim.set_gripper("arm", 0.0).wait().unwrap();
    sim.step(1.0).wait().unwrap();
    let t = sim.tactile().wait().unwrap();
    let per_pad: Vec<f64> = t.iter().map(|a| a.force_n.iter().sum()).collect();
    let g = sim.gripper_state("arm").wait().unwrap();
    assert!(open < 1e-6, "open gripper feels {open} N");
    assert!(
        per_pad.iter().all(|f| *f > 1.0),
        "squeeze not felt: {per_pad:?}"
    );
    assert!(
        t.iter()
            .all(|a| a.force_n.iter().filter(|f| **f > 0.0).count() >= 4)
    );
    assert!(
        (g.opening_m - 0.024).abs() < 0.004 && g.force_n > 1.0,
        "{g:?}"
    );
}

#[test]
fn pr2_and_cody_sensors() {
    let pr2 = spawn("pr2");
    let cody = spawn("cody");
    // Accelerometers read gravity at rest (proper acceleration: 9.81 m/s^2 up).
    pr2.step(0.5).wait().unwrap();
    for s in ["r_gripper_accel", "l_gripper_accel"] {
        let a = pr2.accelerometer(s).wait().unwrap();
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        assert!((n - 9.81).abs() < 0.2, "{s}: {a:?}");
    }
    let Image::Rgb { data, .. } = pr2.render("head_camera", ImageKind::Rgb).wait().unwrap() else {
        panic!()
    };
    assert!(data.iter().any(|v| *v > 30));
    let t = pr2.tactile().wait().unwrap();
    assert_eq!(t.len(), 4);
    assert!(
        t.iter()
            .all(|a| a.rows * a.cols == a.force_n.len() && a.rows >= 3 && a.cols >= 3),
        "{:?}",
        t.iter().map(|a| (a.rows, a.cols)).collect::<Vec<_>>()
    );
    let g = pr2.gripper_state("r_arm").wait().unwrap();
    assert!(g.opening_m.is_finite());

    cody.step(0.5).wait().unwrap();
    let w = cody.wrench("r_wrist_ft").wait().unwrap();
    let f = Vector3::from(w.force_n).norm();
    assert!(
        f > 0.1 && f < 100.0,
        "hook weight through the FT sensor: {w:?}"
    );
    assert_eq!(cody.wrench("r_wrist_ft_force").wait().unwrap(), w);
    // The reading comes with the sensor's frame: in the world, the wrist holds the hanging
    // hook up against its weight (MuJoCo: the force the parent exerts on the child).
    let state = cody.state().wait().unwrap();
    let hook = pose_of(&state.world_from_links, "r_hook");
    let [x, y, z, qw] = w.world_from_sensor.orientation_xyzw;
    let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, x, y, z));
    let [hx, hy, hz, hw] = hook.orientation_xyzw;
    let rh = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(hw, hx, hy, hz));
    assert!(
        angle(&r, &rh) < 1e-6,
        "sensor frame = the hook's body frame"
    );
    let f_world = r * Vector3::from(w.force_n);
    assert!(
        f_world.z > 0.5 && f_world.xy().norm() < 0.3 * f_world.z,
        "weight in the world: {f_world}"
    );
    assert!(matches!(
        cody.gripper_state("r_arm").wait(),
        Err(BackendError::UnknownSensor { .. })
    ));
}

fn tool(sim: &SimHandle, arm: &str) -> Isometry3<f64> {
    pose_of(&sim.state().wait().unwrap().world_from_ee, arm).to_isometry()
}

#[test]
fn zora_faults_and_ik() {
    let sim = spawn("zora");
    let s0 = sim.step(0.2).wait().unwrap();
    let idx = |n: &str| {
        sim.description()
            .joints
            .iter()
            .position(|j| j.name == n)
            .unwrap()
    };
    let (i2, i4) = (idx("arm_2"), idx("arm_4"));

    // Blocked joint: commanded, does not move; the others still do.
    sim.inject_fault(Fault::BlockJoint {
        joint: "arm_2".into(),
    })
    .wait()
    .unwrap();
    sim.set_joint_targets(vec![
        ("arm_2".into(), s0.q[i2] + 0.5),
        ("arm_4".into(), s0.q[i4] + 0.5),
    ])
    .wait()
    .unwrap();
    let s1 = sim.step(1.5).wait().unwrap();
    assert!(
        (s1.q[i2] - s0.q[i2]).abs() < 0.01,
        "blocked joint moved {}",
        s1.q[i2] - s0.q[i2]
    );
    assert!(
        (s1.q[i4] - s0.q[i4] - 0.5).abs() < 0.03,
        "free joint did not follow"
    );
    sim.clear_faults().wait().unwrap();
    let s2 = sim.step(2.0).wait().unwrap();
    assert!(
        (s2.q[i2] - s0.q[i2] - 0.5).abs() < 0.03,
        "cleared joint did not follow {}",
        s2.q[i2] - s0.q[i2]
    );

    // Bent link: same joints, the tool turns by the bend angle; clear restores it.
    let q_now: Vec<(String, f64)> = sim
        .description()
        .joints
        .iter()
        .zip(&s2.q)
        .map(|(j, q)| (j.name.clone(), *q))
        .collect();
    sim.set_joint_positions(q_now.clone()).wait().unwrap();
    let before = tool(&sim, "arm");
    sim.inject_fault(Fault::BendLink {
        joint: "arm_4".into(),
        angle_rad: 0.1,
    })
    .wait()
    .unwrap();
    sim.set_joint_positions(q_now.clone()).wait().unwrap();
    let bent = tool(&sim, "arm");
    assert!((before.rotation.angle_to(&bent.rotation) - 0.1).abs() < 1e-6);
    assert!((before.translation.vector - bent.translation.vector).norm() > 0.01);
    sim.clear_faults().wait().unwrap();
    sim.set_joint_positions(q_now.clone()).wait().unwrap();
    let restored = tool(&sim, "arm");
    assert!((before.translation.vector - restored.translation.vector).norm() < 1e-9);

    // Swapped tool: the tool frame moves along its own x (approach) axis.
    sim.inject_fault(Fault::SwapTool {
        arm: "arm".into(),
        length_m: 0.05,
    })
    .wait()
    .unwrap();
    let longer = tool(&sim, "arm");
    let shift =
        before.inverse_transform_vector(&(longer.translation.vector - before.translation.vector));
    assert!(
        (shift - Vector3::new(0.05, 0.0, 0.0)).norm() < 1e-9,
        "{shift:?}"
    );
    sim.reset(0).wait().unwrap();
    let s = sim.state().wait().unwrap();
    assert!(
        (pose_of(&s.world_from_ee, "arm")
            .to_isometry()
            .translation
            .vector
            - pose_of(&s0.world_from_ee, "arm")
                .to_isometry()
                .translation
                .vector)
            .norm()
            < 0.01
    );

    // IK on the robot's own chain: 5 cm to the side and down, same orientation.
    let start = tool(&sim, "arm");
    let goal = Isometry3::from_parts(
        (start.translation.vector + Vector3::new(0.0, 0.05, -0.05)).into(),
        start.rotation,
    );
    let report = sim
        .set_ee_target("arm", Pose::from_isometry(&goal))
        .wait()
        .unwrap();
    assert!(report.converged && report.pos_error_m < 1e-3, "{report:?}");
    assert_eq!(report.q_target.len(), 7);
    sim.step(3.0).wait().unwrap();
    let reached = tool(&sim, "arm");
    let err = (reached.translation.vector - goal.translation.vector).norm();
    assert!(err < 0.01, "servos left the tool {err} m from the IK goal");
    assert!(matches!(
        sim.set_ee_target("leg", Pose::IDENTITY).wait(),
        Err(BackendError::UnknownSensor { .. })
    ));
}

#[test]
fn every_arm_waits_in_its_ready_pose_ahead_of_the_robot() {
    for robot in robots() {
        let sim = spawn(robot);
        let d = sim.description().clone();
        let mut ready = Vec::new();
        for ee in &d.end_effectors {
            assert_eq!(
                ee.ready_q.len(),
                ee.chain_joints.len(),
                "{robot} {}",
                ee.arm
            );
            ready.extend(
                ee.chain_joints
                    .iter()
                    .cloned()
                    .zip(ee.ready_q.iter().copied()),
            );
        }
        sim.set_joint_positions(ready.clone()).wait().unwrap();
        // The servos hold it: nothing sags, nothing collides at the start pose.
        let s = sim.step(1.0).wait().unwrap();
        for (name, q) in &ready {
            let k = d.joints.iter().position(|j| j.name == *name).unwrap();
            assert!(
                (s.q[k] - q).abs() < 0.01,
                "{robot} {name}: {} != {q}",
                s.q[k]
            );
        }
        let world_from_base = pose_of(&s.world_from_links, "base_link").to_isometry();
        for (arm, chain) in mantis_math::robots::arms(robot).unwrap() {
            let ee = d.end_effectors.iter().find(|e| e.arm == arm).unwrap();
            let base_from_tool =
                world_from_base.inverse() * pose_of(&s.world_from_ee, arm).to_isometry();
            let model = chain.fk(&ee.ready_q).unwrap();
            assert!(
                (base_from_tool.translation.vector - model.translation.vector).norm() < 0.01,
                "{robot} {arm}"
            );
            assert!(
                base_from_tool.translation.x > 0.4,
                "{robot} {arm}: {base_from_tool}"
            );
        }
    }
}

#[test]
fn a_softened_arm_gives_way_and_bad_stiffness_is_refused() {
    // The same step of one joint's target, stiff and soft: the soft servo (an equilibrium
    // point controller's spring) lags behind.
    let moved = |scale: f64| {
        let sim = spawn("cody");
        sim.step(0.2).wait().unwrap();
        let d = sim.description().clone();
        let j = d.joints.iter().position(|j| j.name == "r_arm_j1").unwrap();
        let q0 = sim.state().wait().unwrap().q[j];
        sim.set_stiffness("r_arm", scale).wait().unwrap();
        sim.set_joint_targets(vec![("r_arm_j1".into(), q0 + 0.3)])
            .wait()
            .unwrap();
        let q = sim.step(0.1).wait().unwrap().q[j];
        q - q0
    };
    let (stiff, soft) = (moved(1.0), moved(0.05));
    assert!(stiff > 0.1, "the stiff servo follows: {stiff}");
    assert!(soft < 0.6 * stiff, "the soft one lags: {soft} vs {stiff}");
    let sim = spawn("cody");
    for bad in [0.0, -0.5, 1.5, f64::NAN] {
        let err = sim.set_stiffness("r_arm", bad).wait().unwrap_err();
        assert!(err.to_string().contains("stiffness"), "{bad}: {err}");
    }
    assert!(matches!(
        sim.set_stiffness("tentacle", 0.5).wait(),
        Err(BackendError::UnknownSensor { .. })
    ));
}

/// The trunk's marker, the arm links' and the tool's: their described placements with the
/// nominal chain give the relative poses the noise-free camera sees (the engineered body
/// schema a calibration can start from), and a tool change carries the tool's marker.
#[test]
fn zora_marker_placements_and_the_nominal_chain_predict_the_camera() {
    let sim = spawn("zora");
    let d = sim.description().clone();
    let names: Vec<&str> = d.markers.iter().map(|m| m.name.as_str()).collect();
    for want in [
        "base_link",
        "arm_1_link",
        "arm_4_link",
        "arm_7_link",
        "tool",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let tool = d.markers.iter().find(|m| m.name == "tool").unwrap();
    assert_eq!(
        tool.link, "arm_7_link",
        "the palm has no joint: its marker sits on arm_7"
    );
    let chain = mantis_math::robots::zora_arm();
    let base_from_marker = |q: &[f64], name: &str| -> Isometry3<f64> {
        let m = d.markers.iter().find(|m| m.name == name).unwrap();
        let base_from_link = if m.link == "base_link" {
            Isometry3::identity()
        } else {
            let k = chain
                .joints
                .iter()
                .position(|j| j.child_link == m.link)
                .unwrap();
            chain.fk_all(q)[k]
        };
        base_from_link * m.link_from_marker.to_isometry()
    };
    let truth = MarkerNoise {
        occlusion: false,
        ..MarkerNoise::default()
    };
    let mut rng = StdRng::seed_from_u64(11);
    let mut compared = 0;
    for _ in 0..5 {
        let q = chain.random_config(&mut rng);
        let named: Vec<(String, f64)> = chain
            .joints
            .iter()
            .map(|j| j.name.clone())
            .zip(q.iter().copied())
            .collect();
        sim.set_joint_positions(named).wait().unwrap();
        let seen = sim
            .markers("external_camera", truth.clone())
            .wait()
            .unwrap();
        let cam = |name: &str| {
            seen.iter()
                .find(|o| o.link == name)
                .map(|o| o.camera_from_marker.to_isometry())
        };
        let Some(cam_from_base) = cam("base_link") else {
            continue;
        };
        for name in ["arm_2_link", "arm_5_link", "arm_7_link", "tool"] {
            let Some(cam_from_m) = cam(name) else {
                continue;
            };
            let seen_rel = cam_from_base.inverse() * cam_from_m;
            let nominal = base_from_marker(&q, "base_link").inverse() * base_from_marker(&q, name);
            let dp = (seen_rel.translation.vector - nominal.translation.vector).norm();
            let dr = seen_rel.rotation.angle_to(&nominal.rotation);
            assert!(dp < 1e-4 && dr < 1e-4, "{name} at {q:?}: {dp} m, {dr} rad");
            compared += 1;
        }
    }
    assert!(compared >= 10, "only {compared} markers compared");

    // A longer tool: the tool's marker moves 0.1 m along the approach axis, arm_7's stays.
    let rel = |seen: &[MarkerObservation], a: &str, b: &str| {
        let f = |n: &str| {
            seen.iter()
                .find(|o| o.link == n)
                .unwrap()
                .camera_from_marker
                .to_isometry()
        };
        f(a).inverse() * f(b)
    };
    let before = sim
        .markers("external_camera", truth.clone())
        .wait()
        .unwrap();
    sim.inject_fault(Fault::SwapTool {
        arm: "arm".into(),
        length_m: 0.1,
    })
    .wait()
    .unwrap();
    let after = sim
        .markers("external_camera", truth.clone())
        .wait()
        .unwrap();
    let moved = (rel(&after, "arm_7_link", "tool").translation.vector
        - rel(&before, "arm_7_link", "tool").translation.vector)
        .norm();
    assert!((moved - 0.1).abs() < 1e-6, "tool marker moved {moved} m");
    let still = (rel(&after, "base_link", "arm_7_link").translation.vector
        - rel(&before, "base_link", "arm_7_link").translation.vector)
        .norm();
    assert!(still < 1e-9, "arm_7 marker moved {still} m");
    sim.clear_faults().wait().unwrap();
    let back = sim.markers("external_camera", truth).wait().unwrap();
    let restored = (rel(&back, "arm_7_link", "tool").translation.vector
        - rel(&before, "arm_7_link", "tool").translation.vector)
        .norm();
    assert!(restored < 1e-9, "tool marker not restored: {restored} m");
}
