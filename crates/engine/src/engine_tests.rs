//! The engine on the kinematic robot of `mantis-robot`: sessions, their commands and the
//! safety wrappers, without Python (the MuJoCo behaviour is covered by `tests/`).

use std::sync::Arc;
use std::time::Duration;

use mantis_backends::api::{Frame, RobotState};
use mantis_robot::{Gripper, JointArm, RobotError, StateReader};

use super::*;
use crate::backend::KinematicBackend;
use crate::kind::SessionKind;

fn kinematic_engine() -> Arc<Engine> {
    Engine::new(EngineConfig {
        backend: Arc::new(KinematicBackend),
        ..EngineConfig::default()
    })
}

async fn start_teleop(engine: &Engine, robot: &str) -> SessionInfo {
    let spec = SessionSpec::new(SessionKind::Teleop, robot, "kitchen");
    match engine.execute(Action::StartSession(spec)).await.unwrap() {
        Outcome::Session(info) => info,
        other => panic!("unexpected {other:?}"),
    }
}

async fn state(engine: &Engine, id: &str) -> Arc<RobotState> {
    match engine
        .execute(Action::GetState { session: id.into() })
        .await
        .unwrap()
    {
        Outcome::State(s) => s,
        other => panic!("unexpected {other:?}"),
    }
}

/// Waits until the session's clock has advanced by `dt_s` (the kinematic robot runs in real
/// time under teleop).
async fn run_for(engine: &Engine, id: &str, dt_s: f64) -> Arc<RobotState> {
    let t0_s = state(engine, id).await.sim_time_s;
    for _ in 0..1000 {
        tokio::time::sleep(Duration::from_millis(10)).await;
        let s = state(engine, id).await;
        if s.sim_time_s >= t0_s + dt_s {
            return s;
        }
    }
    panic!("the clock of {id} did not advance by {dt_s} s");
}

fn tool_m(s: &RobotState, arm: &str) -> [f64; 3] {
    s.world_from_ee
        .iter()
        .find(|(a, _)| a == arm)
        .map(|(_, p)| p.position_m)
        .unwrap()
}

fn distance_m(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn jog_forward(id: &str) -> Action {
    Action::JogEndEffector {
        session: id.into(),
        arm: "r_arm".into(),
        frame: Frame::Base,
        linear_m_s: [0.05, 0.0, 0.0],
        angular_rad_s: [0.0; 3],
        duration_s: 1.0,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_teleop_session_on_the_kinematic_robot_jogs_grips_drives_and_stops() {
    let engine = kinematic_engine();
    let info = start_teleop(&engine, "pr2").await;
    assert_eq!(info.status, SessionStatus::Running);
    let id = info.id;
    let ctx = engine.ctx(&id).unwrap();
    let robot = ctx.robot().unwrap();

    // Jog: the tool moves forward in the base frame.
    let before = run_for(&engine, &id, 0.1).await;
    engine.execute(jog_forward(&id)).await.unwrap();
    let after = run_for(&engine, &id, 1.3).await;
    let dx_m = tool_m(&after, "r_arm")[0] - tool_m(&before, "r_arm")[0];
    assert!(dx_m > 0.03, "the tool moved {dx_m} m forward");

    // Gripper: the opening follows the command.
    engine
        .execute(Action::SetGripper {
            session: id.clone(),
            arm: "r_arm".into(),
            opening_m: 0.02,
        })
        .await
        .unwrap();
    run_for(&engine, &id, 1.0).await;
    let g = robot.gripper_state("r_arm").wait_async().await.unwrap();
    assert!(
        (g.opening_m - 0.02).abs() < 2e-3,
        "opening {} m",
        g.opening_m
    );

    // Base drive: the base moves forward.
    let x0_m = state(&engine, &id).await.base.x_m;
    engine
        .execute(Action::DriveBase {
            session: id.clone(),
            vx_m_s: 0.2,
            vy_m_s: 0.0,
            wz_rad_s: 0.0,
            duration_s: 0.5,
        })
        .await
        .unwrap();
    let driven = run_for(&engine, &id, 1.0).await;
    let dx_m = driven.base.x_m - x0_m;
    assert!(dx_m > 0.05, "the base moved {dx_m} m");

    // GetModels answers the session's own models (teleop models nothing).
    let Outcome::Models(models) = engine
        .execute(Action::GetModels {
            session: id.clone(),
        })
        .await
        .unwrap()
    else {
        panic!("GetModels answers models");
    };
    assert_eq!(models.session, id);
    assert_eq!(models.kind, SessionKind::Teleop);
    assert!(models.objects.is_empty());

    engine
        .execute(Action::StopSession {
            session: id.clone(),
        })
        .await
        .unwrap();
    let end = engine.wait_finished(&id).await.unwrap();
    assert_eq!(end.status, SessionStatus::Stopped);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_emergency_stop_is_the_wrappers_and_refuses_motion_until_released() {
    let engine = kinematic_engine();
    let id = start_teleop(&engine, "pr2").await.id;
    let robot = engine.ctx(&id).unwrap().robot().unwrap();
    // The first ticks put the arm in its ready pose.
    run_for(&engine, &id, 0.1).await;

    let Outcome::Sessions(stopped) = engine
        .execute(Action::EmergencyStop {
            session: Some(id.clone()),
        })
        .await
        .unwrap()
    else {
        panic!("EmergencyStop answers sessions");
    };
    assert!(stopped[0].estopped);
    assert!(robot.is_engaged(), "the engine's stop engages the wrapper");

    // Refused by the engine (a session command) and by the robot itself (any caller).
    let err = engine
        .execute(Action::SetGripper {
            session: id.clone(),
            arm: "r_arm".into(),
            opening_m: 0.0,
        })
        .await
        .unwrap_err();
    assert_eq!(err.code(), "emergency_stopped", "{err}");
    let name = robot.description().joints[3].name.clone();
    let err = robot
        .set_joint_targets(vec![(name, 0.1)])
        .wait_async()
        .await
        .unwrap_err();
    assert!(
        matches!(err, RobotError::EmergencyStopped { .. }),
        "{err:?}"
    );
    // The tool stays where the stop froze it, and a jog is refused.
    let frozen = run_for(&engine, &id, 0.1).await;
    let err = engine.execute(jog_forward(&id)).await.unwrap_err();
    assert_eq!(err.code(), "emergency_stopped", "{err}");
    let still = run_for(&engine, &id, 0.5).await;
    let moved_m = distance_m(tool_m(&still, "r_arm"), tool_m(&frozen, "r_arm"));
    assert!(moved_m < 1e-6, "the tool moved {moved_m} m while stopped");

    engine
        .execute(Action::ReleaseStop {
            session: Some(id.clone()),
        })
        .await
        .unwrap();
    assert!(!robot.is_engaged(), "release releases the wrapper");
    let before = run_for(&engine, &id, 0.1).await;
    engine.execute(jog_forward(&id)).await.unwrap();
    let after = run_for(&engine, &id, 1.3).await;
    let dx_m = tool_m(&after, "r_arm")[0] - tool_m(&before, "r_arm")[0];
    assert!(dx_m > 0.03, "after release the tool moved {dx_m} m forward");

    engine
        .execute(Action::StopSession { session: id })
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_joint_target_beyond_its_limits_is_clamped() {
    let engine = kinematic_engine();
    let id = start_teleop(&engine, "pr2").await.id;
    let robot = engine.ctx(&id).unwrap().robot().unwrap();
    let d = robot.description();
    let (index, joint) = d
        .joints
        .iter()
        .enumerate()
        .find(|(_, j)| j.group.ends_with("arm") && j.limits.is_some())
        .expect("an arm joint with limits");
    let [_, hi] = joint.limits.unwrap();
    // Once the clock runs, the session has put its arms in their ready pose, which would
    // otherwise overwrite this target.
    run_for(&engine, &id, 0.2).await;
    robot
        .set_joint_targets(vec![(joint.name.clone(), hi + 1.0)])
        .wait_async()
        .await
        .unwrap();
    let mut q = f64::NAN;
    for _ in 0..20 {
        q = run_for(&engine, &id, 0.5).await.q[index];
        assert!(q <= hi + 1e-9, "{} went to {q}, beyond {hi}", joint.name);
        if (q - hi).abs() < 1e-6 {
            break;
        }
    }
    assert!(
        (q - hi).abs() < 1e-6,
        "{} stopped at {q}, not at {hi}",
        joint.name
    );
    engine
        .execute(Action::StopSession { session: id })
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unknown_robot_of_the_backend_fails_the_start() {
    struct Refusing;
    impl Backend for Refusing {
        fn open(
            &self,
            spec: &SessionSpec,
        ) -> Result<Arc<dyn mantis_robot::Robot>, mantis_backends::BackendError> {
            Err(mantis_backends::BackendError::UnknownRobot {
                name: spec.robot.clone(),
                valid: Vec::new(),
            })
        }
    }
    let engine = Engine::new(EngineConfig {
        backend: Arc::new(Refusing),
        ..EngineConfig::default()
    });
    let spec = SessionSpec::new(SessionKind::Teleop, "pr2", "kitchen");
    let err = engine
        .execute(Action::StartSession(spec))
        .await
        .unwrap_err();
    assert_eq!(err.code(), "unknown_robot", "{err}");
}
