//! The workshop, where robots are taught tasks: every robot loads in it, its loose and
//! arrangeable bodies can be placed, and PR2's gripper really picks up the mug.

use mantis_backends::*;

fn spawn(robot: &str) -> SimHandle {
    SimHandle::spawn(SimConfig {
        robot: robot.into(),
        scene: "workshop".into(),
        seed: 3,
        timestep_s: None,
    })
    .unwrap_or_else(|e| panic!("{robot} + workshop loads: {e}"))
}

fn body<'a>(s: &'a RobotState, name: &str) -> &'a Pose {
    &s.world_from_bodies
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no body {name}"))
        .1
}

fn at(p: [f64; 3]) -> Pose {
    Pose {
        position_m: p,
        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
    }
}

#[test]
fn bodies_are_placed_and_bad_names_list_the_placeable_ones() {
    let sim = spawn("pr2");
    raise_arm(&sim);
    sim.set_body_pose("table_a", at([0.6, 0.25, 0.0]))
        .wait()
        .unwrap();
    sim.set_body_pose("mug", at([0.6, 0.25, 0.75]))
        .wait()
        .unwrap();
    sim.set_body_pose("obstacle_box", at([0.5, 0.0, 0.9]))
        .wait()
        .unwrap();
    let s = sim.step(0.5).wait().unwrap();
    let mug = body(&s, "mug").position_m;
    // Settles on the table top (0.70) with its centre 5 cm above.
    assert!(
        (mug[0] - 0.6).abs() < 0.005 && (mug[1] - 0.25).abs() < 0.005,
        "{mug:?}"
    );
    assert!((mug[2] - 0.75).abs() < 0.005, "{mug:?}");
    assert!((body(&s, "obstacle_box").position_m[2] - 0.9).abs() < 1e-9);
    let e = sim.set_body_pose("floor", at([0.0; 3])).wait().unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("floor") && text.contains("mug") && text.contains("table_b"),
        "{text}"
    );
    let bad = Pose {
        position_m: [f64::NAN, 0.0, 0.0],
        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
    };
    assert!(sim.set_body_pose("mug", bad).wait().is_err());
}

/// Out of the tables' way: PR2 spawns with its arms stretched forward at table height.
fn raise_arm(sim: &SimHandle) {
    let r = sim
        .set_ee_target("r_arm", at([0.45, -0.2, 0.95]))
        .wait()
        .unwrap();
    assert!(r.pos_error_m < 0.01, "{r:?}");
    sim.set_joint_positions(r.q_target.clone()).wait().unwrap();
    let l = sim
        .set_ee_target("l_arm", at([0.2, 0.45, 1.1]))
        .wait()
        .unwrap();
    sim.set_joint_positions(l.q_target.clone()).wait().unwrap();
}

fn tool(s: &RobotState) -> [f64; 3] {
    s.world_from_ee
        .iter()
        .find(|(a, _)| a == "r_arm")
        .unwrap()
        .1
        .position_m
}

/// Moves the tool in straight steps of 1 cm through IK, letting the servos follow.
fn move_tool(sim: &SimHandle, to: [f64; 3]) -> RobotState {
    let from = tool(&sim.step(0.0).wait().unwrap());
    let d = ((0..3).map(|i| (to[i] - from[i]).powi(2)).sum::<f64>()).sqrt();
    let n = (d / 0.01).ceil().max(1.0) as usize;
    for k in 1..=n {
        let u = k as f64 / n as f64;
        let p = [0, 1, 2].map(|i| from[i] + u * (to[i] - from[i]));
        sim.set_ee_target("r_arm", at(p)).wait().unwrap();
        sim.step(0.04).wait().unwrap();
    }
    sim.step(0.5).wait().unwrap()
}

#[test]
fn pr2_picks_up_the_mug_with_its_gripper() {
    let sim = spawn("pr2");
    raise_arm(&sim);
    sim.set_body_pose("mug", at([0.55, 0.1, 0.75]))
        .wait()
        .unwrap();
    sim.set_body_pose("table_a", at([0.55, 0.1, 0.0]))
        .wait()
        .unwrap();
    sim.set_gripper("r_arm", 0.09).wait().unwrap();
    move_tool(&sim, [0.55, 0.1, 0.90]);
    let s = move_tool(&sim, [0.55, 0.1, 0.76]);
    eprintln!(
        "tool at grasp {:?}, mug {:?}",
        tool(&s),
        body(&s, "mug").position_m
    );
    sim.set_gripper("r_arm", 0.0).wait().unwrap();
    sim.step(0.8).wait().unwrap();
    let s = move_tool(&sim, [0.55, 0.0, 0.92]);
    let mug = body(&s, "mug").position_m;
    eprintln!("tool lifted {:?}, mug {mug:?}", tool(&s));
    assert!(mug[2] > 0.85, "the mug was lifted: {mug:?}");
}

#[test]
fn every_robot_loads_in_the_workshop() {
    for robot in ["pr2", "zora", "cody"] {
        let sim = spawn(robot);
        let s = sim.step(0.2).wait().unwrap();
        assert!(s.sim_time_s > 0.19, "{robot}");
    }
}
