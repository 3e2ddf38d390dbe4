//! Procedural scenes (`procedural-<seed>[-locked|-rigid]`): their names, the generator's
//! determinism and spread (plain Rust), and in real MuJoCo with the shipped robots: each
//! scene loads with exactly one object where the generator says it is, nothing touches the
//! robot at its start pose, a pull at the handle opens the mechanism over its range, and
//! locked and rigid mechanisms do not give.

use mantis_backends::procedural::{
    HANDLE_HEIGHT_M, HandleOrientation, HingeSide, JointFeel, Mechanism, MechanismKind, OBJECT,
    Side, SpringRole, Variant,
};
use mantis_backends::*;

fn spawn(robot: &str, scene: &str) -> SimHandle {
    SimHandle::spawn(SimConfig {
        robot: robot.into(),
        scene: scene.into(),
        seed: 0,
        timestep_s: None,
    })
    .unwrap_or_else(|e| panic!("{robot} + {scene} loads: {e}"))
}

fn mechanism(scene: &str) -> Mechanism {
    procedural_mechanism(scene).unwrap().unwrap()
}

#[test]
fn procedural_names_are_scenes_and_bad_ones_say_what_is_wrong() {
    for scene in ["procedural-5", "procedural-5-locked", "procedural-5-rigid"] {
        assert_eq!(scene_objects(scene).unwrap(), [OBJECT], "{scene}");
        assert_eq!(mechanism(scene).scene, scene);
    }
    assert_eq!(procedural_mechanism("kitchen").unwrap(), None);
    // Not listed (there are 2^64 of them), but named where an unknown scene is reported.
    assert!(!scenes().iter().any(|s| s.starts_with("procedural")));
    let e = procedural_mechanism("moon").unwrap_err();
    assert!(matches!(e, BackendError::UnknownScene { .. }), "{e}");
    assert!(e.to_string().contains("procedural-<seed>"), "{e}");
    for (bad, says) in [
        ("procedural-x", "seed `x`"),
        ("procedural-1-foo", "unknown variant `foo`"),
        ("procedural", "no seed"),
    ] {
        for e in [
            procedural_mechanism(bad).unwrap_err(),
            scene_objects(bad).unwrap_err(),
            SimHandle::spawn(SimConfig {
                scene: bad.into(),
                ..SimConfig::default()
            })
            .unwrap_err(),
        ] {
            assert!(matches!(e, BackendError::InvalidArgument { .. }), "{e}");
            assert!(e.to_string().contains(says), "{bad}: {e}");
            assert!(e.to_string().contains(bad), "{bad}: {e}");
        }
    }
}

#[test]
fn a_seed_always_draws_the_same_mechanism() {
    for seed in [0, 1, 77, u64::MAX] {
        let a = Mechanism::generate(seed, Variant::Normal);
        assert_eq!(a, Mechanism::generate(seed, Variant::Normal));
        assert_eq!(
            a.scene_xml(),
            Mechanism::generate(seed, Variant::Normal).scene_xml()
        );
        // The record round-trips through JSON.
        let json = serde_json::to_string(&a).unwrap();
        assert_eq!(serde_json::from_str::<Mechanism>(&json).unwrap(), a);
        // The variants change no draw: same furniture, same handle.
        let locked = Mechanism::generate(seed, Variant::Locked);
        let rigid = Mechanism::generate(seed, Variant::Rigid);
        assert_eq!(locked.range, a.range);
        assert_eq!(rigid.range, [0.0, 0.0]);
        for v in [&locked, &rigid] {
            assert_eq!(
                (v.kind, v.width_m, v.mass_kg, &v.handle, &v.carcass),
                (a.kind, a.width_m, a.mass_kg, &a.handle, &a.carcass)
            );
            assert!(v.scene_xml().contains("mechanism_lock"));
        }
        assert!(!a.scene_xml().contains("mechanism_lock"));
    }
    assert_ne!(
        Mechanism::generate(1, Variant::Normal),
        Mechanism::generate(2, Variant::Normal)
    );
    // Pinned: a change here changes every recorded trial's mechanism, so it must come with
    // a new `GENERATOR_VERSION`.
    let m = Mechanism::generate(0, Variant::Normal);
    assert_eq!(m.generator_version, 2);
    assert_eq!(
        m.kind,
        MechanismKind::CabinetDoor {
            hinge: HingeSide::Right
        }
    );
    assert_eq!(
        (m.width_m, m.height_m, m.range[1]),
        (0.5643, 0.8228, 1.5395)
    );
    assert_eq!(m.handle.position_world_m, [1.7866, 0.0152, 0.5795]);
}

#[test]
fn two_hundred_fifty_six_seeds_cover_every_kind_within_the_documented_ranges() {
    let all: Vec<Mechanism> = (0..256)
        .map(|s| Mechanism::generate(s, Variant::Normal))
        .collect();
    let count = |f: &dyn Fn(&Mechanism) -> bool| all.iter().filter(|m| f(m)).count();
    let door = |h| move |m: &Mechanism| m.kind == MechanismKind::CabinetDoor { hinge: h };
    let sliding = |s| move |m: &Mechanism| m.kind == MechanismKind::SlidingDoor { slides: s };
    for (what, n, at_least) in [
        ("door hinged left", count(&door(HingeSide::Left)), 30),
        ("door hinged right", count(&door(HingeSide::Right)), 30),
        ("door hinged below", count(&door(HingeSide::Below)), 20),
        ("drawer", count(&|m| m.kind == MechanismKind::Drawer), 40),
        ("sliding left", count(&sliding(Side::Left)), 15),
        ("sliding right", count(&sliding(Side::Right)), 15),
        ("stiff", count(&|m| m.feel == JointFeel::Stiff), 30),
        ("sticky", count(&|m| m.feel == JointFeel::Sticky), 30),
        (
            "latch",
            count(&|m| m.spring.is_some_and(|s| s.role == SpringRole::Latch)),
            20,
        ),
        (
            "horizontal handle on a side-hinged door",
            count(&|m| {
                matches!(
                    m.kind,
                    MechanismKind::CabinetDoor {
                        hinge: HingeSide::Left | HingeSide::Right
                    }
                ) && m.handle.orientation == HandleOrientation::Horizontal
            }),
            10,
        ),
    ] {
        assert!(n >= at_least, "{n} × {what} in 256 seeds");
    }
    for m in &all {
        let h = &m.handle;
        let p = h.position_world_m;
        let ctx = m.summary();
        assert!(
            (HANDLE_HEIGHT_M[0]..=HANDLE_HEIGHT_M[1]).contains(&h.height_m),
            "{ctx}"
        );
        assert_eq!(h.height_m, p[2]);
        // In front of the carcass, within the kitchen's distances of the start pose.
        assert!((1.68..=1.91).contains(&p[0]), "{ctx}");
        assert!(p[1].abs() < 1.0, "{ctx}");
        assert!((0.035..=0.07).contains(&h.standoff_m), "{ctx}");
        assert!(
            h.bar_length_m >= 0.1 && h.bar_length_m <= m.width_m,
            "{ctx}"
        );
        assert!(
            m.carcass.front_x_m + m.carcass.depth_m <= 2.48 + 1e-9,
            "{ctx}"
        );
        assert!(
            m.bottom_m >= 0.03 && m.mass_kg > 0.5 && m.mass_kg < 20.0,
            "{ctx}"
        );
        let (lo, hi) = match (m.kind, m.joint) {
            (
                MechanismKind::CabinetDoor {
                    hinge: HingeSide::Below,
                },
                _,
            ) => (1.2, std::f64::consts::FRAC_PI_2),
            (_, JointKind::Revolute) => (1.5, 2.1),
            (_, JointKind::Prismatic) => (0.25, 0.64),
        };
        assert!(
            m.range[0] == 0.0 && (lo..=hi).contains(&m.range[1]),
            "{ctx}"
        );
        assert!(m.damping > 0.0 && m.frictionloss > 0.0, "{ctx}");
        // What the robot must overcome at the handle stays within what it can pull.
        let lever = m.lever_m.unwrap_or(1.0);
        assert!(m.frictionloss / lever <= 20.0 + 1e-9, "{ctx}");
    }
}

/// Pulls the handle along its direction of opening for up to `duration_s` with `force_n`,
/// whenever the handle moves slower than 0.3 m/s (a robot pulling steadily, not a kick),
/// and stops once the joint has travelled `stop_fraction` of its range. Returns the joint
/// travel, how far the handle site moved, the seconds it took, and the bodies the moving
/// part pressed into (more than 1 mm).
const PULL: &str = r#"
o = m.body("mechanism").id
j = m.joint("mechanism_joint")
s = m.site("mechanism_handle").id
qa, hinge = j.qposadr[0], j.type[0] == mujoco.mjtJoint.mjJNT_HINGE
q0, p0, lo, hi = d.qpos[qa], d.site_xpos[s].copy(), j.range[0], j.range[1]
touched, vel, t = set(), np.zeros(6), 0.0
for i in range(int(DURATION / m.opt.timestep)):
    d.qfrc_applied[:] = 0
    p = d.site_xpos[s].copy()
    if hinge:
        u = np.cross(d.xaxis[j.id], p - d.xanchor[j.id])
        u /= np.linalg.norm(u)
    else:
        u = d.xaxis[j.id].copy()
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, s, vel, 0)
    if vel[3:] @ u < 0.3:
        mujoco.mj_applyFT(m, d, FORCE * u, np.zeros(3), p, o, d.qfrc_applied)
    mujoco.mj_step(m, d)
    t += m.opt.timestep
    if i % 10 == 0:
        for c in d.contact[:d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if o in (b1, b2) and c.dist < -1e-3:
                touched.add(m.body(b2 if b1 == o else b1).name or "world")
    if hi > lo and d.qpos[qa] - q0 > STOP * (hi - lo):
        break
d.qfrc_applied[:] = 0
result = (float(d.qpos[qa] - q0), float(np.linalg.norm(d.site_xpos[s] - p0)), t, sorted(touched))
"#;

fn pull(sim: &SimHandle, force_n: f64, duration_s: f64, stop_fraction: f64) -> (f64, f64, f64) {
    let code = PULL
        .replace("DURATION", &duration_s.to_string())
        .replace("FORCE", &force_n.to_string())
        .replace("STOP", &stop_fraction.to_string());
    let out = sim.exec_python(&code).wait().unwrap();
    // repr of (float, float, float, [names]).
    let (nums, touched) = out
        .trim_start_matches('(')
        .trim_end_matches(')')
        .split_once(", [")
        .unwrap();
    let v: Vec<f64> = nums.split(", ").map(|x| x.parse().unwrap()).collect();
    assert_eq!(touched, "]", "the moving part pressed into [{touched}");
    (v[0], v[1], v[2])
}

/// Every contact now, as a Python list of `geom/geom` names (`[]`: none).
fn contacts(sim: &SimHandle) -> String {
    sim.exec_python(
        "mujoco.mj_forward(m, d)\n\
         result = [f'{m.geom(c.geom1).name}/{m.geom(c.geom2).name}' for c in d.contact[:d.ncon]]",
    )
    .wait()
    .unwrap()
}

/// The description's object is the generated one, where the generator says.
fn check_description(sim: &SimHandle, m: &Mechanism) {
    let d = sim.description();
    assert_eq!(d.objects.len(), 1, "{}", m.summary());
    let o = &d.objects[0];
    assert_eq!(o.name, OBJECT);
    assert_eq!(o.kind, m.joint);
    assert_eq!(o.limits, m.range);
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-5);
    assert!(
        close(o.world_from_handle.position_m, m.handle.position_world_m),
        "{:?} vs {:?}",
        o.world_from_handle.position_m,
        m.handle.position_world_m
    );
    assert!(close(o.axis_world, m.axis_world), "{}", m.summary());
    assert!(close(o.anchor_world_m, m.anchor_world_m), "{}", m.summary());
}

#[test]
fn generated_scenes_load_with_every_robot_and_leave_it_untouched() {
    for robot in robots() {
        for seed in 0..16 {
            for v in ["", "-locked", "-rigid"] {
                let scene = format!("procedural-{seed}{v}");
                let sim = spawn(robot, &scene);
                check_description(&sim, &mechanism(&scene));
                assert_eq!(contacts(&sim), "[]", "{robot} in {scene}");
                sim.step(0.5).wait().unwrap();
                assert_eq!(contacts(&sim), "[]", "{robot} in {scene} after 0.5 s");
            }
        }
    }
}

#[test]
fn sixty_four_generated_mechanisms_open_under_a_pull_at_the_handle() {
    let t0 = std::time::Instant::now();
    for seed in 0..64 {
        // Both robots the door session drives, alternately.
        let robot = if seed % 2 == 0 { "pr2" } else { "cody" };
        let scene = format!("procedural-{seed}");
        let m = mechanism(&scene);
        let sim = spawn(robot, &scene);
        check_description(&sim, &m);
        assert_eq!(contacts(&sim), "[]", "{robot} in {scene}");
        let (travel, _, t) = pull(&sim, 50.0, 4.0, 0.95);
        assert!(
            travel > 0.9 * m.range[1],
            "{}: opened {travel:.3} of {} in {t:.2} s",
            m.summary(),
            m.range[1]
        );
        // Its state follows: the handle moved with the joint.
        let s = sim.state().wait().unwrap();
        assert!((s.objects[0].q - travel).abs() < 0.01, "{}", s.objects[0].q);
    }
    eprintln!("64 pulls: {:.1} s", t0.elapsed().as_secs_f64());
}

#[test]
fn locked_and_rigid_mechanisms_do_not_give_under_a_sixty_newton_pull() {
    for seed in 0..16 {
        for variant in ["locked", "rigid"] {
            let scene = format!("procedural-{seed}-{variant}");
            let m = mechanism(&scene);
            let sim = spawn("cody", &scene);
            if variant == "rigid" {
                assert_eq!(sim.description().objects[0].limits, [0.0, 0.0]);
            }
            let (travel, moved_m, _) = pull(&sim, 60.0, 2.0, 2.0);
            assert!(
                travel.abs() < 0.005 && moved_m < 0.003,
                "{}: travelled {travel:.4}, handle moved {:.1} mm",
                m.summary(),
                moved_m * 1e3
            );
        }
    }
}

#[test]
fn pr2_reaches_generated_handles_from_half_a_metre() {
    for seed in 0..64 {
        let scene = format!("procedural-{seed}");
        let m = mechanism(&scene);
        let sim = spawn("pr2", &scene);
        let h = m.handle.position_world_m;
        // As for the kitchen (models/README.md): 0.5 m in front, shifted toward the arm.
        sim.set_base_pose(BasePose {
            x_m: h[0] - 0.5,
            y_m: h[1] + 0.2,
            yaw_rad: 0.0,
        })
        .wait()
        .unwrap();
        let target = sim.description().objects[0].world_from_handle;
        let ik = sim.set_ee_target("r_arm", target).wait().unwrap();
        assert!(
            ik.converged && ik.pos_error_m < 0.005,
            "{}: {ik:?}",
            m.summary()
        );
    }
}
