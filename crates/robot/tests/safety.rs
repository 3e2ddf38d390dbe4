//! The safety wrappers on the kinematic robot: limits clamp or refuse, the emergency stop
//! holds at once, refuses motion until released, and stops a controller already running.

use std::sync::Arc;
use std::time::Duration;

use mantis_robot::{
    CartesianArm, EmergencyStop, Gripper, JointArm, JointController, JointLimits, KinematicRobot,
    LimitPolicy, MobileBase, Pose, Robot, RobotError, Simulation, StateReader,
};

fn slot(robot: &impl StateReader, joint: &str) -> usize {
    robot
        .description()
        .joints
        .iter()
        .position(|j| j.name == joint)
        .unwrap()
}

fn assert_robot(_: &impl Robot) {}

#[test]
fn limits_clamp_or_refuse_targets_and_teleports() {
    let clamp = JointLimits::new(KinematicRobot::new("pr2").unwrap(), LimitPolicy::Clamp);
    let elbow = slot(&clamp, "r_elbow_flex_joint");
    let roll = slot(&clamp, "r_forearm_roll_joint");
    clamp
        .set_joint_targets(vec![
            ("r_elbow_flex_joint".into(), 0.5),
            // A continuous joint has no limits to keep.
            ("r_forearm_roll_joint".into(), 7.0),
        ])
        .wait()
        .unwrap();
    let s = clamp.step(3.0).wait().unwrap();
    assert_eq!(s.q[elbow], 0.0, "clamped to the elbow's upper limit");
    assert_eq!(s.q[roll], 7.0);
    clamp
        .set_joint_positions(vec![("r_elbow_flex_joint".into(), -9.0)])
        .wait()
        .unwrap();
    assert_eq!(clamp.state().wait().unwrap().q[elbow], -2.3213);

    let refuse = JointLimits::new(KinematicRobot::new("pr2").unwrap(), LimitPolicy::Refuse);
    let e = refuse
        .set_joint_targets(vec![
            ("r_shoulder_pan_joint".into(), 0.1),
            ("r_elbow_flex_joint".into(), 0.5),
        ])
        .wait()
        .unwrap_err();
    assert_eq!(
        e,
        RobotError::OutOfLimit {
            joint: "r_elbow_flex_joint".into(),
            target: 0.5,
            limits: [-2.3213, 0.0]
        }
    );
    assert!(e.to_string().contains("r_elbow_flex_joint"), "{e}");
    // Refused as a whole: the valid target was not sent either.
    let s = refuse.step(1.0).wait().unwrap();
    assert_eq!(s.q[slot(&refuse, "r_shoulder_pan_joint")], 0.0);
    assert!(matches!(
        refuse
            .set_joint_positions(vec![("torso_lift_joint".into(), 0.5)])
            .wait(),
        Err(RobotError::OutOfLimit { .. })
    ));
    // Names it does not know are the robot's to judge.
    assert!(matches!(
        refuse.set_joint_targets(vec![("elbow".into(), 0.0)]).wait(),
        Err(RobotError::UnknownJoint { .. })
    ));
    assert_robot(&refuse);
}

/// Drives one joint's target far past its limit.
struct Overshoot(usize);

impl JointController for Overshoot {
    fn update(&mut self, _t_s: f64, _q: &[f64], _qd: &[f64], targets: &mut [f64]) {
        targets[self.0] = 10.0;
    }
}

#[test]
fn controllers_are_clamped_into_the_limits() {
    let robot = JointLimits::new(KinematicRobot::new("zora").unwrap(), LimitPolicy::Refuse);
    let joint = slot(&robot, "arm_2");
    let report = robot
        .run_controller(2.0, 0.01, Box::new(Overshoot(joint)))
        .wait()
        .unwrap();
    assert_eq!(report.state.q[joint], 1.97);
}

#[test]
fn the_emergency_stop_holds_and_refuses_motion_until_released() {
    let robot = EmergencyStop::new(JointLimits::new(
        KinematicRobot::new("pr2").unwrap(),
        LimitPolicy::Clamp,
    ));
    assert_robot(&robot);
    let elbow = slot(&robot, "r_elbow_flex_joint");
    robot
        .set_joint_targets(vec![("r_elbow_flex_joint".into(), -2.0)])
        .wait()
        .unwrap();
    robot.set_base_velocity(0.3, 0.0, 0.0).wait().unwrap();
    let moving = robot.step(0.2).wait().unwrap();
    assert!(moving.q[elbow] < -0.5 && moving.base.x_m > 0.05);

    robot.engage().wait().unwrap();
    assert!(robot.is_engaged());
    let held = robot.step(1.0).wait().unwrap();
    assert_eq!(held.q[elbow], moving.q[elbow], "the arm stops where it was");
    assert_eq!(held.base, moving.base, "and so does the base");

    let refused = [
        robot
            .set_joint_targets(vec![("r_elbow_flex_joint".into(), 0.0)])
            .wait(),
        robot.set_gripper("r_arm", 0.05).wait(),
        robot.set_base_velocity(0.1, 0.0, 0.0).wait(),
        robot
            .set_joint_positions(vec![("r_elbow_flex_joint".into(), 0.0)])
            .wait(),
    ];
    for r in refused {
        assert!(
            matches!(r, Err(RobotError::EmergencyStopped { .. })),
            "{r:?}"
        );
    }
    let e = robot
        .set_ee_target("r_arm", Pose::IDENTITY)
        .wait()
        .unwrap_err();
    assert_eq!(
        e,
        RobotError::EmergencyStopped {
            command: "set_ee_target"
        }
    );
    assert!(e.to_string().contains("released"), "{e}");
    // Stopping stays possible, and time, state and gripper readings go on.
    robot.set_base_velocity(0.0, 0.0, 0.0).wait().unwrap();
    robot.gripper_state("r_arm").wait().unwrap();
    assert_eq!(robot.step(0.5).wait().unwrap().q[elbow], moving.q[elbow]);

    robot.release();
    assert!(!robot.is_engaged());
    robot
        .set_joint_targets(vec![("r_elbow_flex_joint".into(), -2.0)])
        .wait()
        .unwrap();
    assert_eq!(robot.step(1.0).wait().unwrap().q[elbow], -2.0);
}

/// Ramps one joint toward a goal, slowly in wall-clock time so a stop can arrive mid-run.
struct SlowRamp(usize);

impl JointController for SlowRamp {
    fn update(&mut self, _t_s: f64, q: &[f64], _qd: &[f64], targets: &mut [f64]) {
        std::thread::sleep(Duration::from_millis(1));
        targets[self.0] = q[self.0] + 0.002;
    }
}

#[test]
fn the_emergency_stop_halts_a_running_controller() {
    let robot = Arc::new(EmergencyStop::new(KinematicRobot::new("zora").unwrap()));
    let joint = slot(&*robot, "arm_2");
    let runner = {
        let robot = robot.clone();
        std::thread::spawn(move || {
            // 1000 periods of 0.002 rad: unstopped, the joint would end 2 rad further.
            robot
                .run_controller(2.0, 0.002, Box::new(SlowRamp(joint)))
                .wait()
                .unwrap()
        })
    };
    std::thread::sleep(Duration::from_millis(100));
    let hold = robot.engage();
    let report = runner.join().unwrap();
    hold.wait().unwrap();
    let q = report.state.q[joint];
    assert!(q > 0.0 && q < 1.4, "the run held at {q} after the stop");
    assert!(matches!(
        robot
            .run_controller(0.1, 0.002, Box::new(SlowRamp(joint)))
            .wait(),
        Err(RobotError::EmergencyStopped { .. })
    ));
}
