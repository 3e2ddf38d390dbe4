//! The safety wrappers of `mantis-robot` around the real simulator (the tiny fixture robot):
//! the handle has every capability, limits refuse or clamp before anything reaches MuJoCo,
//! and the emergency stop holds the servos where the joints are, also under a controller
//! running on the simulation thread.

use std::sync::Arc;
use std::time::Duration;

use mantis_backends::*;

fn spawn() -> SimHandle {
    SimHandle::spawn_with_models(
        SimConfig {
            robot: "fixture".into(),
            scene: "fixture_scene".into(),
            seed: 0,
            timestep_s: Some(0.001),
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

fn assert_robot(_: &impl Robot) {}

const ARM_1: usize = 3;

#[test]
fn limits_keep_the_simulator_inside_the_joint_ranges() {
    let sim = spawn();
    assert_robot(&sim);
    assert_eq!(sim.description().joints[ARM_1].name, "arm_1");
    let refuse = JointLimits::new(sim.clone(), LimitPolicy::Refuse);
    let e = refuse
        .set_joint_targets(vec![("arm_1".into(), 2.5)])
        .wait()
        .unwrap_err();
    assert_eq!(
        e,
        BackendError::OutOfLimit {
            joint: "arm_1".into(),
            target: 2.5,
            limits: [-2.0, 2.0]
        }
    );
    let s = Simulation::step(&refuse, 0.5).wait().unwrap();
    assert!(s.q[ARM_1].abs() < 1e-3, "nothing was sent: {}", s.q[ARM_1]);

    // MuJoCo itself would teleport the joint past its range.
    let clamp = JointLimits::new(sim, LimitPolicy::Clamp);
    Simulation::set_joint_positions(&clamp, vec![("arm_1".into(), 2.5)])
        .wait()
        .unwrap();
    assert_eq!(StateReader::state(&clamp).wait().unwrap().q[ARM_1], 2.0);
}

#[test]
fn the_emergency_stop_holds_the_simulated_arm() {
    let robot = EmergencyStop::new(spawn());
    robot
        .set_joint_targets(vec![("arm_1".into(), 1.5)])
        .wait()
        .unwrap();
    let moving = Simulation::step(&robot, 0.1).wait().unwrap();
    assert!(moving.q[ARM_1] > 0.1, "{}", moving.q[ARM_1]);
    robot.engage().wait().unwrap();
    let held = Simulation::step(&robot, 1.0).wait().unwrap();
    // The servo brakes from its speed at the stop: a small overshoot, not the way to 1.5.
    assert!(
        (held.q[ARM_1] - moving.q[ARM_1]).abs() < 0.1,
        "{} -> {}",
        moving.q[ARM_1],
        held.q[ARM_1]
    );
    assert!(matches!(
        robot.set_gripper("arm", 0.02).wait(),
        Err(BackendError::EmergencyStopped { .. })
    ));
    assert!(matches!(
        robot.set_base_velocity(0.2, 0.0, 0.0).wait(),
        Err(BackendError::EmergencyStopped { .. })
    ));
    robot.release();
    robot
        .set_joint_targets(vec![("arm_1".into(), 1.5)])
        .wait()
        .unwrap();
    let s = Simulation::step(&robot, 2.0).wait().unwrap();
    assert!((s.q[ARM_1] - 1.5).abs() < 0.02, "{}", s.q[ARM_1]);
}

/// Ramps `arm_1` up, slowly in wall-clock time so a stop can arrive mid-run.
struct SlowRamp;

impl JointController for SlowRamp {
    fn update(&mut self, _t_s: f64, q: &[f64], _qd: &[f64], targets: &mut [f64]) {
        std::thread::sleep(Duration::from_millis(1));
        targets[ARM_1] = q[ARM_1] + 0.01;
    }
}

#[test]
fn the_emergency_stop_halts_a_controller_on_the_simulation_thread() {
    let robot = Arc::new(EmergencyStop::new(spawn()));
    let runner = {
        let robot = robot.clone();
        // 1000 periods of 1 ms, ramping 0.01 rad per period: unstopped, the joint would
        // reach its limit of 2 rad.
        std::thread::spawn(move || {
            robot
                .run_controller(1.0, 0.001, Box::new(SlowRamp))
                .wait()
                .unwrap()
        })
    };
    std::thread::sleep(Duration::from_millis(150));
    robot.engage().wait().unwrap();
    let report = runner.join().unwrap();
    let q = report.state.q[ARM_1];
    assert!(q < 1.5, "the run held at {q} after the stop");
    assert!(matches!(
        robot.run_controller(0.1, 0.001, Box::new(SlowRamp)).wait(),
        Err(BackendError::EmergencyStopped { .. })
    ));
}
