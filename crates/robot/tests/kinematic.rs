//! The kinematic robot: joints reach their targets at their speed limits on the simulated
//! clock, tool poses are the chains' forward kinematics, the base integrates its velocity,
//! Cartesian targets are solved on the robot's own chain, faults act as the simulator's do.

use mantis_robot::{
    BasePose, CartesianArm, Fault, Faults, Gripper, JointArm, JointController, KinematicRobot,
    MobileBase, Pose, RobotError, Sensors, SimFailure, Simulation, StateReader,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn slot(robot: &KinematicRobot, joint: &str) -> usize {
    robot
        .description()
        .joints
        .iter()
        .position(|j| j.name == joint)
        .unwrap_or_else(|| panic!("no joint {joint}"))
}

fn tool(robot: &KinematicRobot, arm: &str) -> Isometry3<f64> {
    let s = robot.state().wait().unwrap();
    s.world_from_ee
        .iter()
        .find(|(a, _)| a == arm)
        .unwrap()
        .1
        .to_isometry()
}

#[test]
fn describes_every_robot_like_the_simulator() {
    for name in mantis_robot::definitions::ROBOTS {
        let robot = KinematicRobot::new(name).unwrap();
        let d = robot.description();
        assert_eq!(d.robot, name);
        let names: Vec<&str> = d.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names[..3], ["base_x", "base_y", "base_yaw"]);
        for (arm, chain) in mantis_math::robots::arms(name).unwrap() {
            let ee = d.end_effectors.iter().find(|e| e.arm == arm).unwrap();
            assert_eq!(ee.chain_joints, chain.joint_names(), "{name} {arm}");
            assert_eq!(ee.ready_q.len(), chain.len(), "{name} {arm}");
            for j in chain.joint_names() {
                assert!(names.contains(&j), "{name}: {j}");
                assert!(
                    d.links
                        .iter()
                        .any(|l| *l == chain.joints[chain.joint_index(j).unwrap()].child_link)
                );
            }
        }
        let s = robot.state().wait().unwrap();
        assert_eq!(s.q.len(), d.joints.len());
        assert_eq!(s.world_from_links.len(), d.links.len());
        assert!(s.q.iter().all(|q| *q == 0.0));
    }
    let pr2 = KinematicRobot::new("pr2").unwrap();
    let group = |n: &str| pr2.description().joints[slot(&pr2, n)].group.clone();
    assert_eq!(group("torso_lift_joint"), "torso");
    assert_eq!(group("l_wrist_roll_joint"), "l_arm");
    assert_eq!(group("r_gripper_l_finger_joint"), "r_gripper");
    let e = KinematicRobot::new("r2d2").unwrap_err();
    assert!(
        matches!(&e, RobotError::UnknownRobot { valid, .. } if valid.len() == 3),
        "{e}"
    );
}

#[test]
fn joints_move_toward_their_targets_at_their_speed_limits() {
    let robot = KinematicRobot::new("pr2").unwrap();
    let elbow = slot(&robot, "r_elbow_flex_joint");
    let torso = slot(&robot, "torso_lift_joint");
    robot
        .set_joint_targets(vec![
            ("r_elbow_flex_joint".into(), -1.0),
            ("torso_lift_joint".into(), 0.2),
        ])
        .wait()
        .unwrap();
    // The elbow's limit is 3.3 rad/s: 0.1 s covers 0.33 rad of the way.
    let s = robot.step(0.1).wait().unwrap();
    assert!((s.sim_time_s - 0.1).abs() < 1e-9);
    assert!((s.q[elbow] + 0.33).abs() < 1e-6, "{}", s.q[elbow]);
    assert!((s.qd[elbow] + 3.3).abs() < 1e-6, "{}", s.qd[elbow]);
    // The torso lifts at 0.013 m/s.
    assert!((s.q[torso] - 0.0013).abs() < 1e-9, "{}", s.q[torso]);
    let s = robot.step(1.0).wait().unwrap();
    assert_eq!(s.q[elbow], -1.0);
    assert_eq!(s.qd[elbow], 0.0);

    // Fractions of a step carry over to the next call.
    for _ in 0..4 {
        robot.step(0.001).wait().unwrap();
    }
    assert!((robot.state().wait().unwrap().sim_time_s - 1.104).abs() < 1e-9);

    // The tool is where the chain puts it.
    let (_, chain) = mantis_math::robots::arms("pr2").unwrap().remove(0);
    let s = robot.state().wait().unwrap();
    let q: Vec<f64> = chain
        .joint_names()
        .iter()
        .map(|n| s.q[slot(&robot, n)])
        .collect();
    let world_from_base =
        Isometry3::translation(0.0, 0.0, mantis_math::robots::PR2_BASE_LINK_HEIGHT_M);
    let want = world_from_base * chain.fk(&q).unwrap();
    assert!((tool(&robot, "r_arm").translation.vector - want.translation.vector).norm() < 1e-12);

    robot.hold_position().wait().unwrap();
    robot
        .set_joint_positions(vec![("r_elbow_flex_joint".into(), -2.0)])
        .wait()
        .unwrap();
    let s = robot.step(0.5).wait().unwrap();
    assert_eq!(s.q[elbow], -2.0, "a teleport also moves the target");

    let e = robot
        .set_joint_targets(vec![("base_x".into(), 1.0)])
        .wait()
        .unwrap_err();
    assert!(
        matches!(&e, RobotError::UnknownJoint { valid, .. } if !valid.contains(&"base_x".to_string()) && valid.contains(&"r_elbow_flex_joint".to_string())),
        "{e}"
    );
    assert!(matches!(
        robot
            .set_joint_targets(vec![("r_elbow_flex_joint".into(), f64::NAN)])
            .wait(),
        Err(RobotError::InvalidArgument { .. })
    ));
    assert!(matches!(
        robot.step(-1.0).wait(),
        Err(RobotError::InvalidArgument { .. })
    ));
}

#[test]
fn the_base_drives_in_its_own_frame() {
    let pr2 = KinematicRobot::new("pr2").unwrap();
    pr2.set_base_pose(BasePose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: std::f64::consts::FRAC_PI_2,
    })
    .wait()
    .unwrap();
    pr2.set_base_velocity(0.2, 0.1, 0.0).wait().unwrap();
    let s = pr2.step(1.0).wait().unwrap();
    // Facing +y: forward is world +y, left is world -x.
    assert!(
        (s.base.y_m - 0.2).abs() < 1e-9 && (s.base.x_m + 0.1).abs() < 1e-9,
        "{:?}",
        s.base
    );
    let base_link = &s.world_from_links[0];
    assert_eq!(base_link.0, "base_link");
    assert!((base_link.1.position_m[1] - 0.2).abs() < 1e-9);

    // A differential drive ignores sideways commands and turns while it drives.
    let zora = KinematicRobot::new("zora").unwrap();
    zora.set_base_velocity(0.0, 0.5, 0.0).wait().unwrap();
    let s = zora.step(1.0).wait().unwrap();
    assert_eq!((s.base.x_m, s.base.y_m), (0.0, 0.0));
    zora.set_base_velocity(0.5, 0.0, 0.5).wait().unwrap();
    let s = zora.step(1.0).wait().unwrap();
    assert!((s.base.yaw_rad - 0.5).abs() < 1e-9);
    assert!(s.base.y_m > 0.05 && s.base.x_m > 0.4, "{:?}", s.base);
    zora.set_base_velocity(0.0, 0.0, 0.0).wait().unwrap();
    let s0 = zora.step(0.5).wait().unwrap();
    assert_eq!(s0.base, s.base);
}

#[test]
fn grippers_open_and_report_their_opening() {
    let robot = KinematicRobot::new("zora").unwrap();
    robot.set_gripper("arm", 1.0).wait().unwrap();
    let g = robot.gripper_state("arm").wait().unwrap();
    assert_eq!(g.opening_m, 0.0);
    robot.step(0.1).wait().unwrap();
    let g = robot.gripper_state("arm").wait().unwrap();
    assert!(g.velocity_m_s > 0.0 && g.opening_m > 0.0);
    robot.step(2.0).wait().unwrap();
    // Clamped to the gripper's 68 mm.
    let g = robot.gripper_state("arm").wait().unwrap();
    assert!((g.opening_m - 0.068).abs() < 1e-12, "{g:?}");
    let cody = KinematicRobot::new("cody").unwrap();
    let e = cody.set_gripper("r_arm", 0.05).wait().unwrap_err();
    assert!(
        matches!(&e, RobotError::UnknownSensor { valid, .. } if valid.is_empty()),
        "{e}"
    );
    assert!(cody.description().sensors.is_empty());
    assert!(matches!(
        robot
            .render("external_camera", mantis_robot::ImageKind::Rgb)
            .wait(),
        Err(RobotError::UnknownSensor { .. })
    ));
    assert!(robot.tactile().wait().unwrap().is_empty());
}

#[test]
fn cartesian_targets_are_reached_through_the_chain() {
    let robot = KinematicRobot::new("zora").unwrap();
    let ready: Vec<(String, f64)> = {
        let ee = &robot.description().end_effectors[0];
        ee.chain_joints
            .iter()
            .cloned()
            .zip(ee.ready_q.iter().copied())
            .collect()
    };
    robot.set_joint_positions(ready).wait().unwrap();
    robot
        .set_base_pose(BasePose {
            x_m: 1.0,
            y_m: -0.5,
            yaw_rad: 0.4,
        })
        .wait()
        .unwrap();
    let start = tool(&robot, "arm");
    let goal = Isometry3::from_parts(
        Translation3::from(start.translation.vector + Vector3::new(0.05, 0.1, 0.05)),
        UnitQuaternion::from_euler_angles(0.0, 0.2, 0.0) * start.rotation,
    );
    let report = robot
        .set_ee_target("arm", Pose::from_isometry(&goal))
        .wait()
        .unwrap();
    assert!(report.converged, "{report:?}");
    assert_eq!(report.q_target.len(), 7);
    robot.step(2.0).wait().unwrap();
    let reached = tool(&robot, "arm");
    assert!((reached.translation.vector - goal.translation.vector).norm() < 1e-3);
    assert!(reached.rotation.angle_to(&goal.rotation) < 1e-2);
    let e = robot
        .set_ee_target("l_arm", Pose::from_isometry(&goal))
        .wait()
        .unwrap_err();
    assert!(matches!(&e, RobotError::UnknownSensor { valid, .. } if valid == &["arm".to_string()]));
    assert!(matches!(
        robot
            .set_ee_target(
                "arm",
                Pose {
                    position_m: [f64::NAN; 3],
                    orientation_xyzw: [0.0, 0.0, 0.0, 1.0]
                }
            )
            .wait(),
        Err(RobotError::InvalidArgument { .. })
    ));
}

/// Moves one joint's target a bounded step toward a goal every period.
struct RampTo {
    joint: usize,
    goal: f64,
    step: f64,
    calls: usize,
}

impl JointController for RampTo {
    fn update(&mut self, _t_s: f64, q: &[f64], _qd: &[f64], targets: &mut [f64]) {
        self.calls += 1;
        targets[self.joint] =
            q[self.joint] + (self.goal - q[self.joint]).clamp(-self.step, self.step);
        assert!(targets[0].is_nan(), "the base has no position servo");
    }
}

#[test]
fn controllers_run_once_per_period() {
    let robot = KinematicRobot::with_timestep("cody", 0.001).unwrap();
    let joint = slot(&robot, "r_arm_j3");
    let report = robot
        .run_controller(
            1.0,
            0.002,
            Box::new(RampTo {
                joint,
                goal: 1.0,
                step: 0.01,
                calls: 0,
            }),
        )
        .wait()
        .unwrap();
    assert_eq!((report.periods, report.steps_per_period), (500, 2));
    assert!((report.state.sim_time_s - 1.0).abs() < 1e-9);
    assert!((report.state.q[joint] - 1.0).abs() < 1e-9);
    let coarse = KinematicRobot::new("cody").unwrap();
    let e = coarse
        .run_controller(
            1.0,
            0.001,
            Box::new(RampTo {
                joint,
                goal: 0.0,
                step: 0.0,
                calls: 0,
            }),
        )
        .wait()
        .unwrap_err();
    assert!(e.to_string().contains("shorter than the step"), "{e}");
}

#[test]
fn faults_change_the_body_not_the_chain() {
    let robot = KinematicRobot::new("pr2").unwrap();
    let elbow = slot(&robot, "r_elbow_flex_joint");
    robot
        .inject_fault(Fault::BlockJoint {
            joint: "r_elbow_flex_joint".into(),
        })
        .wait()
        .unwrap();
    robot
        .set_joint_targets(vec![("r_elbow_flex_joint".into(), -1.0)])
        .wait()
        .unwrap();
    assert_eq!(robot.step(0.5).wait().unwrap().q[elbow], 0.0);
    robot.clear_faults().wait().unwrap();
    assert!(robot.step(0.5).wait().unwrap().q[elbow] < -0.9);

    let before = tool(&robot, "r_arm");
    robot
        .inject_fault(Fault::SwapTool {
            arm: "r_arm".into(),
            length_m: 0.1,
        })
        .wait()
        .unwrap();
    let longer = tool(&robot, "r_arm");
    let moved = longer.translation.vector - before.translation.vector;
    assert!((moved - 0.1 * (before.rotation * Vector3::x())).norm() < 1e-12);
    // Inverse kinematics still believes in the old tool: aiming the tool at where it is
    // now lands the real tool 0.1 m beyond.
    let report = robot
        .set_ee_target("r_arm", Pose::from_isometry(&longer))
        .wait()
        .unwrap();
    assert!(report.converged);
    // Long enough for the torso, which lifts at 0.013 m/s.
    robot.step(30.0).wait().unwrap();
    let after = tool(&robot, "r_arm");
    assert!(((after.translation.vector - longer.translation.vector).norm() - 0.1).abs() < 2e-3);
    robot.clear_faults().wait().unwrap();

    let before = tool(&robot, "r_arm");
    robot
        .inject_fault(Fault::BendLink {
            joint: "r_elbow_flex_joint".into(),
            angle_rad: 0.2,
        })
        .wait()
        .unwrap();
    let bent = tool(&robot, "r_arm");
    assert!((bent.rotation.angle_to(&before.rotation) - 0.2).abs() < 1e-9);
    assert!(matches!(
        robot
            .inject_fault(Fault::BendLink {
                joint: "base_x".into(),
                angle_rad: 0.2
            })
            .wait(),
        Err(RobotError::InvalidArgument { .. })
    ));
}

#[test]
fn simulation_failures_break_the_robot_like_a_simulator() {
    let robot = KinematicRobot::new("zora").unwrap();
    robot
        .inject_fault(Fault::SimulationFailure {
            failure: SimFailure::PythonException,
        })
        .wait()
        .unwrap();
    assert!(matches!(
        robot.step(0.1).wait(),
        Err(RobotError::Python { .. })
    ));
    robot.step(0.1).wait().unwrap();

    robot
        .inject_fault(Fault::SimulationFailure {
            failure: SimFailure::NanState,
        })
        .wait()
        .unwrap();
    let e = robot.step(0.1).wait().unwrap_err();
    assert!(matches!(&e, RobotError::Diverged { .. }), "{e}");
    assert!(matches!(
        robot.step(0.1).wait(),
        Err(RobotError::Diverged { .. })
    ));
    robot.state().wait().unwrap();
    let s = robot.reset(3).wait().unwrap();
    assert_eq!(s.sim_time_s, 0.0);
    assert!(s.q.iter().all(|q| *q == 0.0));
    robot.step(0.1).wait().unwrap();

    let clone = robot.clone();
    robot
        .inject_fault(Fault::SimulationFailure {
            failure: SimFailure::ThreadDeath,
        })
        .wait()
        .unwrap();
    assert_eq!(clone.state().wait().unwrap_err(), RobotError::Stopped);
    assert_eq!(clone.reset(0).wait().unwrap_err(), RobotError::Stopped);
}
