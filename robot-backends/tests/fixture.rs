//! The backend's mechanics on a tiny test robot (tests/fixtures): commands, errors,
//! divergence, Python exceptions. Real MuJoCo on a model small enough to load in
//! milliseconds, independent of the shipped robots.

use mantis_backends::*;

fn spawn(seed: u64) -> SimHandle {
    spawn_with_timestep(seed, None)
}

fn spawn_with_timestep(seed: u64, timestep_s: Option<f64>) -> SimHandle {
    SimHandle::spawn_with_models(
        SimConfig {
            robot: "fixture".into(),
            scene: "fixture_scene".into(),
            seed,
            timestep_s,
        },
        vec![
            (
                "robots/fixture.xml".into(),
                include_str!("fixtures/robot.xml").into(),
            ),
            (
                "scenes/fixture_scene.xml".into(),
                include_str!("fixtures/scene.xml").into(),
            ),
        ],
    )
    .expect("fixture loads")
}

#[test]
fn describes_joints_objects_and_sensors() {
    let sim = spawn(0);
    let d = sim.description();
    let names: Vec<&str> = d.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "base_x",
            "base_y",
            "base_yaw",
            "arm_1",
            "arm_2",
            "gripper_l_finger_joint",
            "gripper_r_finger_joint"
        ]
    );
    let group = |n: &str| d.joints.iter().find(|j| j.name == n).unwrap().group.clone();
    assert_eq!(group("base_yaw"), "base");
    assert_eq!(group("arm_2"), "arm");
    assert_eq!(group("gripper_r_finger_joint"), "gripper");
    assert_eq!(d.joints[3].limits, Some([-2.0, 2.0]));
    assert_eq!(d.objects.len(), 1);
    assert_eq!(d.objects[0].name, "door");
    assert_eq!(d.objects[0].kind, JointKind::Revolute);
    assert!(d.links.contains(&"hand".to_string()));
    let kinds: Vec<(String, SensorKind)> =
        d.sensors.iter().map(|s| (s.name.clone(), s.kind)).collect();
    for want in [
        ("external_camera", SensorKind::RgbCamera),
        ("external_camera", SensorKind::DepthCamera),
        ("external_camera", SensorKind::Markers),
        ("wrist_ft", SensorKind::ForceTorque),
        ("gripper_accel", SensorKind::Accelerometer),
        ("arm", SensorKind::Gripper),
    ] {
        assert!(
            kinds.contains(&(want.0.to_string(), want.1)),
            "missing {want:?} in {kinds:?}"
        );
    }
    assert!(
        d.geoms
            .iter()
            .any(|g| g.name == "floor" && g.shape == GeomShape::Plane && g.body == "world")
    );
    assert!((d.timestep_s - 0.002).abs() < 1e-12);
}

/// A proportional velocity controller on the simulation thread: every period it reads the
/// joints and moves `arm_1`'s target a bounded step towards a goal.
struct RampTo {
    joint: usize,
    goal_rad: f64,
    max_step_rad: f64,
    calls: usize,
    last_t_s: f64,
}

impl JointController for RampTo {
    fn update(&mut self, t_s: f64, q: &[f64], _qd: &[f64], targets: &mut [f64]) {
        assert!(t_s >= self.last_t_s, "time runs forward");
        self.last_t_s = t_s;
        self.calls += 1;
        let e = self.goal_rad - q[self.joint];
        targets[self.joint] = q[self.joint] + e.clamp(-self.max_step_rad, self.max_step_rad);
    }
}

#[test]
fn controllers_run_on_the_sim_thread_once_per_period() {
    let sim = spawn_with_timestep(0, Some(0.001));
    assert_eq!(sim.description().timestep_s, 0.001);
    let joint = sim
        .description()
        .joints
        .iter()
        .position(|j| j.name == "arm_1")
        .unwrap();
    let report = sim
        .run_controller(
            2.0,
            0.001,
            Box::new(RampTo {
                joint,
                goal_rad: 0.6,
                max_step_rad: 0.05,
                calls: 0,
                last_t_s: 0.0,
            }),
        )
        .wait()
        .unwrap();
    assert_eq!(report.periods, 2000);
    assert_eq!(report.steps_per_period, 1);
    assert!((report.state.sim_time_s - 2.0).abs() < 1e-9);
    assert!(
        (report.state.q[joint] - 0.6).abs() < 0.02,
        "{:?}",
        report.state.q
    );

    // 2 ms periods take two physics steps each.
    let r = sim
        .run_controller(
            0.1,
            0.002,
            Box::new(RampTo {
                joint,
                goal_rad: 0.0,
                max_step_rad: 0.01,
                calls: 0,
                last_t_s: 0.0,
            }),
        )
        .wait()
        .unwrap();
    assert_eq!((r.periods, r.steps_per_period), (50, 2));

    // The default 2 ms timestep cannot run a 1 kHz controller: refused, not slowed down.
    let coarse = spawn(0);
    let e = coarse
        .run_controller(
            1.0,
            0.001,
            Box::new(RampTo {
                joint,
                goal_rad: 0.0,
                max_step_rad: 0.01,
                calls: 0,
                last_t_s: 0.0,
            }),
        )
        .wait()
        .unwrap_err();
    assert!(
        e.to_string().contains("shorter than the physics timestep"),
        "{e}"
    );
    let e = coarse
        .run_controller(
            f64::NAN,
            0.01,
            Box::new(RampTo {
                joint,
                goal_rad: 0.0,
                max_step_rad: 0.0,
                calls: 0,
                last_t_s: 0.0,
            }),
        )
        .wait()
        .unwrap_err();
    assert!(e.to_string().contains("controller duration"), "{e}");
}

#[test]
fn servos_teleport_base_and_objects() {
    let sim = spawn(0);
    sim.set_joint_targets(vec![("arm_1".into(), 0.5), ("arm_2".into(), -0.3)])
        .wait()
        .unwrap();
    let s = sim.step(2.0).wait().unwrap();
    assert!((s.sim_time_s - 2.0).abs() < 1e-9, "{}", s.sim_time_s);
    assert!(
        (s.q[3] - 0.5).abs() < 0.02 && (s.q[4] + 0.3).abs() < 0.05,
        "{:?}",
        s.q
    );

    // Fractions of a timestep carry over instead of being lost.
    for _ in 0..4 {
        sim.step(0.001).wait().unwrap();
    }
    let s = sim.state().wait().unwrap();
    assert!((s.sim_time_s - 2.004).abs() < 1e-9, "{}", s.sim_time_s);

    sim.set_joint_positions(vec![("arm_1".into(), -1.0)])
        .wait()
        .unwrap();
    let s = sim.state().wait().unwrap();
    assert_eq!(s.q[3], -1.0);
    assert_eq!(s.qd[3], 0.0);

    sim.set_base_pose(BasePose {
        x_m: 1.0,
        y_m: -0.5,
        yaw_rad: 0.3,
    })
    .wait()
    .unwrap();
    let s = sim.state().wait().unwrap();
    assert_eq!((s.base.x_m, s.base.y_m, s.base.yaw_rad), (1.0, -0.5, 0.3));
    let base = s
        .world_from_links
        .iter()
        .find(|(n, _)| n == "base_link")
        .unwrap()
        .1;
    assert!((base.position_m[0] - 1.0).abs() < 1e-9 && (base.position_m[1] + 0.5).abs() < 1e-9);

    // Forward in the base frame while facing +y moves along world +y.
    sim.set_base_pose(BasePose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: std::f64::consts::FRAC_PI_2,
    })
    .wait()
    .unwrap();
    sim.set_base_velocity(0.2, 0.0, 0.0).wait().unwrap();
    let s = sim.step(1.0).wait().unwrap();
    assert!(s.base.y_m > 0.15 && s.base.x_m.abs() < 0.02, "{:?}", s.base);
    sim.set_base_velocity(0.0, 0.0, 0.0).wait().unwrap();

    assert_eq!(s.objects.len(), 1);
    assert!(s.objects[0].q.abs() < 1e-6);
    sim.set_object_positions(vec![("door".into(), 0.7)])
        .wait()
        .unwrap();
    let s = sim.state().wait().unwrap();
    assert!((s.objects[0].q - 0.7).abs() < 1e-12);
    let closed = sim.description().objects[0].world_from_handle.to_isometry();
    let open = s.objects[0].world_from_handle.to_isometry();
    assert!((closed.rotation.angle_to(&open.rotation) - 0.7).abs() < 1e-9);
    let e = sim
        .set_object_positions(vec![("window".into(), 0.1)])
        .wait()
        .unwrap_err();
    assert!(
        matches!(&e, BackendError::UnknownObject { valid, .. } if valid == &["door".to_string()]),
        "{e}"
    );
    assert!(s.world_from_ee.iter().any(|(a, _)| a == "arm"));
}

#[test]
fn unknown_names_list_valid_names() {
    let sim = spawn(0);
    let e = sim
        .set_joint_targets(vec![("elbow".into(), 0.1)])
        .wait()
        .unwrap_err();
    match &e {
        BackendError::UnknownJoint { name, valid } => {
            assert_eq!(name, "elbow");
            assert!(valid.contains(&"arm_1".to_string()));
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("arm_1"), "{e}");
    let e = sim.render("nope", ImageKind::Rgb).wait().unwrap_err();
    assert!(
        matches!(&e, BackendError::UnknownSensor { valid, .. } if valid == &["external_camera".to_string()]),
        "{e}"
    );
    let e = sim.wrench("ankle_ft").wait().unwrap_err();
    assert!(e.to_string().contains("wrist_ft"), "{e}");
    let e = sim.accelerometer("x").wait().unwrap_err();
    assert!(e.to_string().contains("gripper_accel"), "{e}");
    assert!(matches!(
        sim.step(-1.0).wait(),
        Err(BackendError::InvalidArgument { .. })
    ));
    assert!(matches!(
        sim.set_joint_targets(vec![("arm_1".into(), f64::NAN)])
            .wait(),
        Err(BackendError::InvalidArgument { .. })
    ));

    let e = SimHandle::spawn(SimConfig {
        robot: "r2d2".into(),
        scene: "kitchen".into(),
        seed: 0,
        timestep_s: None,
    })
    .unwrap_err();
    assert!(
        matches!(&e, BackendError::UnknownRobot { valid, .. } if valid.iter().any(|v| v == "zora")),
        "{e}"
    );
    let e = scene_objects("moon").unwrap_err();
    assert!(matches!(e, BackendError::UnknownScene { .. }));
    assert_eq!(robots(), ["pr2", "cody", "zora"]);
}

#[test]
fn nan_state_ends_in_diverged_until_reset() {
    let sim = spawn(0);
    sim.step(0.1).wait().unwrap();
    sim.exec_python("d.qvel[3] = float('nan')").wait().unwrap();
    let e = sim
        .step(0.5)
        .wait_timeout(std::time::Duration::from_secs(10))
        .unwrap_err();
    match &e {
        BackendError::Diverged { detail, .. } => assert!(detail.contains("unstable"), "{detail}"),
        other => panic!("{other:?}"),
    }
    // The handle refuses to go on until reset...
    assert!(matches!(
        sim.step(0.01).wait(),
        Err(BackendError::Diverged { .. })
    ));
    // ... but still answers other questions.
    sim.state().wait().unwrap();
    let s = sim.reset(1).wait().unwrap();
    assert_eq!(s.sim_time_s, 0.0);
    assert!(s.q.iter().all(|v| v.is_finite()));
    sim.step(0.1).wait().unwrap();
}

#[test]
fn python_exceptions_are_typed_with_a_traceback() {
    let sim = spawn(0);
    let e = sim
        .exec_python("def f():\n    raise ValueError('boom')\nf()")
        .wait()
        .unwrap_err();
    match e {
        BackendError::Python { message, traceback } => {
            assert!(
                message.contains("ValueError") && message.contains("boom"),
                "{message}"
            );
            assert!(
                traceback.contains("Traceback") && traceback.contains("in f"),
                "{traceback}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(sim.exec_python("result = m.nq").wait().unwrap(), "8");
}

#[test]
fn handles_coexist_and_shut_down() {
    let a = spawn(0);
    let b = spawn(1);
    a.set_joint_targets(vec![("arm_1".into(), 1.0)])
        .wait()
        .unwrap();
    let pa = a.step(1.0);
    let pb = b.step(1.0);
    let (sa, sb) = (pa.wait().unwrap(), pb.wait().unwrap());
    assert!(sa.q[3] > 0.5 && sb.q[3].abs() < 1e-3);
    let a2 = a.clone();
    a.shutdown();
    assert!(matches!(a2.state().wait(), Err(BackendError::Stopped)));
    b.state().wait().unwrap();
}

#[test]
fn markers_in_view_unless_occluded() {
    let sim = spawn(0);
    let seen = sim
        .markers("external_camera", MarkerNoise::default())
        .wait()
        .unwrap();
    let mut links: Vec<&str> = seen.iter().map(|m| m.link.as_str()).collect();
    links.sort_unstable();
    assert_eq!(links, ["link_1", "link_2"]);
    // The noise-free marker pose is the site pose seen from the camera (MuJoCo camera frame:
    // looking along -z).
    assert!(
        seen.iter()
            .all(|m| m.camera_from_marker.position_m[2] < -1.0)
    );
    sim.exec_python("d.mocap_pos[0] = [1.0, 0.0, 0.5]\nmujoco.mj_forward(m, d)")
        .wait()
        .unwrap();
    assert!(
        sim.markers("external_camera", MarkerNoise::default())
            .wait()
            .unwrap()
            .is_empty()
    );
    let through = MarkerNoise {
        occlusion: false,
        ..MarkerNoise::default()
    };
    assert_eq!(
        sim.markers("external_camera", through.clone())
            .wait()
            .unwrap()
            .len(),
        2
    );
    // Turned away from the camera, the arm's markers leave the field of view.
    sim.exec_python("d.mocap_pos[0] = [0.0, 0.0, -5.0]\nmujoco.mj_forward(m, d)")
        .wait()
        .unwrap();
    sim.set_base_pose(BasePose {
        x_m: 0.0,
        y_m: 3.0,
        yaw_rad: 0.0,
    })
    .wait()
    .unwrap();
    assert!(
        sim.markers("external_camera", through)
            .wait()
            .unwrap()
            .is_empty()
    );
}

#[test]
fn async_waits_do_not_block_the_runtime() {
    let sim = spawn(0);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let ticks = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    rt.block_on(async {
        let counter = ticks.clone();
        let ticker = tokio::spawn(async move {
            let mut every = tokio::time::interval(std::time::Duration::from_millis(5));
            loop {
                every.tick().await;
                counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        });
        let t0 = std::time::Instant::now();
        let s = sim.step(20.0).wait_async().await.unwrap();
        let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
        ticker.abort();
        assert!((s.sim_time_s - 20.0).abs() < 1e-9);
        // While the simulation thread stepped, the single runtime worker kept ticking.
        let n = ticks.load(std::sync::atomic::Ordering::Relaxed) as f64;
        assert!(n >= (wall_ms / 5.0) * 0.3, "{n} ticks in {wall_ms} ms");
    });
    let p = sim.step(30.0);
    assert!(matches!(
        p.wait_timeout(std::time::Duration::from_micros(1)),
        Err(BackendError::Timeout { .. })
    ));
    sim.state().wait().unwrap();
}

#[test]
fn a_broken_model_is_a_python_error_naming_the_problem() {
    let broken = include_str!("fixtures/robot.xml")
        .replace("<joint name=\"arm_2\"", "<joint name=\"arm_2\" bogus=\"1\"");
    let e = SimHandle::spawn_with_models(
        SimConfig {
            robot: "fixture".into(),
            scene: "fixture_scene".into(),
            seed: 0,
            timestep_s: None,
        },
        vec![
            ("robots/fixture.xml".into(), broken),
            (
                "scenes/fixture_scene.xml".into(),
                include_str!("fixtures/scene.xml").into(),
            ),
        ],
    )
    .unwrap_err();
    assert!(!e.to_string().contains('\n'), "{e}");
    match e {
        BackendError::Python { message, traceback } => {
            assert!(message.contains("bogus"), "{message}");
            assert!(
                traceback.contains("Traceback") || traceback.contains("Error"),
                "{traceback}"
            );
        }
        other => panic!("{other:?}"),
    }
}
