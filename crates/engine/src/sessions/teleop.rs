//! The teleop session: the live robot. The simulation advances in real time in short
//! chunks while jog, gripper and base commands act on it; state goes to the snapshot and
//! to telemetry. It runs until stopped and models nothing. Jogs and base drives wait in
//! the plug-in's own queue, which the emergency stop empties.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use mantis_backends::api::{Frame, Pose, RobotDescription, RobotState};
use mantis_robot::{Gripper, Robot};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::action::{Action, ActionKind, Outcome};
use crate::error::EngineError;
use crate::motion::{check_arm, check_duration, check_finite, ee_pose, is_fatal, world_from_base};
use crate::plugin::{BoxFuture, SessionPlugin};
use crate::report::SessionReport;
use crate::sensors::SensorLogger;
use crate::session::{SessionCtx, SessionEnd, lock};
use crate::viz::StateLogger;

/// Real-time chunk: short enough for responsive jogs, long enough to keep the channel quiet.
const TICK: Duration = Duration::from_millis(15);
/// A late tick never makes the simulation jump by more than this.
const MAX_CHUNK_S: f64 = 0.05;
/// Snapshot/broadcast period of the state (>= 20 Hz).
const BROADCAST_PERIOD: Duration = Duration::from_millis(45);
/// Telemetry period in simulated time (>= 30 Hz).
const TELEMETRY_PERIOD_S: f64 = 1.0 / 40.0;
/// Beyond this IK residual the jog target stops advancing (workspace boundary).
const JOG_MAX_IK_ERROR_M: f64 = 0.03;

/// One integration step of a jog: the commanded tool pose (base frame) moved by the jog's
/// twist for `dt_s`. Angular velocity turns the tool about its own origin.
fn integrate_jog(
    base_from_tool: &Isometry3<f64>,
    world_from_base: &Isometry3<f64>,
    frame: Frame,
    linear_m_s: [f64; 3],
    angular_rad_s: [f64; 3],
    dt_s: f64,
) -> Isometry3<f64> {
    let v = Vector3::from(linear_m_s);
    let w = Vector3::from(angular_rad_s);
    let (v_base, w_base) = match frame {
        Frame::World => (
            world_from_base.rotation.inverse() * v,
            world_from_base.rotation.inverse() * w,
        ),
        Frame::Base => (v, w),
        Frame::Tool => (base_from_tool.rotation * v, base_from_tool.rotation * w),
    };
    let rotation = UnitQuaternion::from_scaled_axis(w_base * dt_s) * base_from_tool.rotation;
    let translation = base_from_tool.translation.vector + v_base * dt_s;
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

/// A Cartesian jog of one arm, active until `until_sim_s`.
#[derive(Clone, Debug)]
struct Jog {
    frame: Frame,
    linear_m_s: [f64; 3],
    angular_rad_s: [f64; 3],
    /// Set by the teleop loop on its first tick (sim time of the state it saw).
    until_sim_s: Option<f64>,
    duration_s: f64,
}

#[derive(Clone, Debug)]
struct BaseDrive {
    v: [f64; 3],
    duration_s: f64,
    until_sim_s: Option<f64>,
}

/// Commands waiting for (or being executed by) the teleop loop.
#[derive(Default, Debug)]
struct Commands {
    jogs: BTreeMap<String, Jog>,
    base: Option<BaseDrive>,
    /// Per arm, the commanded tool pose in the base frame: jogs integrate it rather than
    /// the measured pose, so servo sag does not accumulate and the base carries the target.
    base_from_target: BTreeMap<String, Isometry3<f64>>,
}

/// The teleop plug-in of one session.
#[derive(Default)]
pub(crate) struct Teleop {
    commands: Mutex<Commands>,
}

impl SessionPlugin for Teleop {
    fn ends_by_itself(&self) -> bool {
        false
    }

    fn accepts(&self) -> &'static [ActionKind] {
        &[
            ActionKind::JogEndEffector,
            ActionKind::SetGripper,
            ActionKind::DriveBase,
        ]
    }

    fn run<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        robot: &'a dyn Robot,
    ) -> BoxFuture<'a, Result<SessionReport, SessionEnd>> {
        Box::pin(self.run_live(ctx, robot, true, None))
    }

    fn command<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        action: Action,
    ) -> BoxFuture<'a, Result<Outcome, EngineError>> {
        Box::pin(self.execute(ctx, action))
    }

    fn on_emergency_stop(&self) {
        let mut cmds = lock(&self.commands);
        cmds.jogs.clear();
        cmds.base = None;
        cmds.base_from_target.clear();
    }
}

/// What a kind built on the live robot sees of it: every state the loop publishes.
pub(crate) type StateHook<'a> = &'a (dyn Fn(&RobotState) + Sync);

impl Teleop {
    /// Forgets the commanded tool poses (after the arm was teleported elsewhere, a jog
    /// starts from where the tool now is).
    pub(crate) fn forget_targets(&self) {
        let mut cmds = lock(&self.commands);
        cmds.jogs.clear();
        cmds.base_from_target.clear();
    }

    pub(crate) async fn execute(
        &self,
        ctx: &SessionCtx,
        action: Action,
    ) -> Result<Outcome, EngineError> {
        match action {
            Action::JogEndEffector {
                arm,
                frame,
                linear_m_s,
                angular_rad_s,
                duration_s,
                ..
            } => {
                check_arm(ctx.description().as_deref(), &arm)?;
                check_finite("linear_m_s", &linear_m_s)?;
                check_finite("angular_rad_s", &angular_rad_s)?;
                check_duration(duration_s)?;
                lock(&self.commands).jogs.insert(
                    arm,
                    Jog {
                        frame,
                        linear_m_s,
                        angular_rad_s,
                        until_sim_s: None,
                        duration_s,
                    },
                );
                Ok(Outcome::Ack)
            }
            Action::SetGripper {
                session,
                arm,
                opening_m,
            } => {
                check_arm(ctx.description().as_deref(), &arm)?;
                check_finite("opening_m", &[opening_m])?;
                let robot = ctx.robot()?;
                let _gate = ctx.motion_gate.lock().await;
                if ctx.estopped() {
                    return Err(EngineError::EmergencyStopped { session });
                }
                robot.set_gripper(&arm, opening_m).wait_async().await?;
                Ok(Outcome::Ack)
            }
            Action::DriveBase {
                vx_m_s,
                vy_m_s,
                wz_rad_s,
                duration_s,
                ..
            } => {
                check_finite("velocity", &[vx_m_s, vy_m_s, wz_rad_s])?;
                check_duration(duration_s)?;
                lock(&self.commands).base = Some(BaseDrive {
                    v: [vx_m_s, vy_m_s, wz_rad_s],
                    duration_s,
                    until_sim_s: None,
                });
                Ok(Outcome::Ack)
            }
            other => Err(EngineError::InvalidArgument {
                field: "action".into(),
                reason: format!("{} is not a teleop command", other.kind()),
            }),
        }
    }

    /// The live loop until stopped. `ready`: put the arms in their ready pose first (a
    /// kind that arranges its own start passes `false`); `hook` sees every state.
    pub(crate) async fn run_live(
        &self,
        ctx: &SessionCtx,
        robot: &dyn Robot,
        ready: bool,
        hook: Option<StateHook<'_>>,
    ) -> Result<SessionReport, SessionEnd> {
        let d = robot.description().clone();
        if ready {
            ready_pose(ctx, robot, &d).await?;
        }
        let mut state = ctx.publish_state(robot.state().wait_async().await?, true);
        let mut logger = StateLogger::new(TELEMETRY_PERIOD_S, &ctx.id);
        logger.maybe_log(&ctx.telemetry, &d, &state, true, 0.0);
        let mut sensors = SensorLogger::new(&ctx.id);
        let mut interval = tokio::time::interval(TICK);
        interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut last_wall = Instant::now();
        let mut last_broadcast = Instant::now();
        loop {
            interval.tick().await;
            if ctx.stop_requested() {
                return Err(SessionEnd::Stopped);
            }
            let now = Instant::now();
            let dt_s = (now - last_wall).as_secs_f64().min(MAX_CHUNK_S);
            last_wall = now;
            if ctx.paused() || dt_s < 1e-4 {
                continue;
            }
            // The gate is held until the step's state is published: a kind that teleports
            // the robot between ticks (a recording's episode start) publishes the state it
            // left, and no older state may overwrite it, nor be the one a jog starts from.
            let gate = ctx.motion_gate.lock().await;
            if let Some(latest) = ctx.latest_state() {
                state = latest;
            }
            if !ctx.estopped() {
                self.apply_commands(ctx, robot, &state, dt_s).await?;
            }
            // A late tick is split so telemetry still sees every period of simulated time.
            let pieces = (dt_s / TELEMETRY_PERIOD_S).ceil().max(1.0);
            for _ in 0..pieces as usize {
                let next = robot.step(dt_s / pieces).wait_async().await?;
                let broadcast = last_broadcast.elapsed() >= BROADCAST_PERIOD;
                if broadcast {
                    last_broadcast = Instant::now();
                }
                state = ctx.publish_state(next, broadcast);
                if let Some(hook) = hook {
                    hook(&state);
                }
                logger.maybe_log(&ctx.telemetry, &d, &state, false, dt_s / pieces);
            }
            drop(gate);
            sensors.tick(ctx, robot, &d, state.sim_time_s).await?;
        }
    }

    /// Sends what the active jogs and base drive ask for during the next `dt_s`.
    async fn apply_commands(
        &self,
        ctx: &SessionCtx,
        robot: &dyn Robot,
        state: &RobotState,
        dt_s: f64,
    ) -> Result<(), SessionEnd> {
        let now = state.sim_time_s;
        let world_from_base = world_from_base(state);
        let mut ee_targets: Vec<(String, Isometry3<f64>, Option<Isometry3<f64>>)> = Vec::new();
        let mut base_velocity = None;
        {
            let mut cmds = lock(&self.commands);
            let cmds = &mut *cmds;
            let mut finished = Vec::new();
            for (arm, jog) in &mut cmds.jogs {
                let Jog {
                    frame,
                    linear_m_s,
                    angular_rad_s,
                    until_sim_s,
                    duration_s,
                } = jog;
                let until = *until_sim_s.get_or_insert(now + *duration_s);
                let step_s = dt_s.min(until - now);
                if step_s <= 0.0 {
                    finished.push(arm.clone());
                    continue;
                }
                let previous = cmds.base_from_target.get(arm).copied();
                let current = if let Some(p) = previous {
                    p
                } else if let Some(p) = ee_pose(state, arm) {
                    world_from_base.inverse() * p.to_isometry()
                } else {
                    finished.push(arm.clone());
                    continue;
                };
                let next = integrate_jog(
                    &current,
                    &world_from_base,
                    *frame,
                    *linear_m_s,
                    *angular_rad_s,
                    step_s,
                );
                cmds.base_from_target.insert(arm.clone(), next);
                ee_targets.push((arm.clone(), world_from_base * next, Some(current)));
                if now + step_s >= until {
                    finished.push(arm.clone());
                }
            }
            for arm in finished {
                cmds.jogs.remove(&arm);
            }
            if let Some(drive) = cmds.base.as_mut() {
                match drive.until_sim_s {
                    None => {
                        drive.until_sim_s = Some(now + drive.duration_s);
                        base_velocity = Some(drive.v);
                    }
                    Some(until) if now >= until => {
                        cmds.base = None;
                        base_velocity = Some([0.0; 3]);
                    }
                    Some(_) => {}
                }
            }
        }
        if let Some([vx, vy, wz]) = base_velocity {
            robot.set_base_velocity(vx, vy, wz).wait_async().await?;
        }
        for (arm, world_from_target, previous) in ee_targets {
            match robot
                .set_ee_target(&arm, Pose::from_isometry(&world_from_target))
                .wait_async()
                .await
            {
                Ok(report) if report.pos_error_m > JOG_MAX_IK_ERROR_M => {
                    // Out of reach: hold the last reachable target instead of running away.
                    if let Some(p) = previous {
                        lock(&self.commands).base_from_target.insert(arm, p);
                    }
                }
                Ok(_) => {}
                Err(e) if is_fatal(&e) => return Err(e.into()),
                Err(e) => {
                    ctx.log_line(format!("jog {arm}: {e}"));
                    lock(&self.commands).jogs.remove(&arm);
                }
            }
        }
        Ok(())
    }
}

/// Puts each arm in its ready configuration, a joint configuration of the robot's own
/// definition (inside the limits, tool ahead of the base, away from singularities), so it is
/// reachable by construction. Models start at q = 0, which for the PR2 is the singular, fully
/// stretched arm from which no forward jog is possible. The session has just started at the
/// origin, clear of the scene, so the arm is teleported.
async fn ready_pose(
    ctx: &SessionCtx,
    robot: &dyn Robot,
    d: &RobotDescription,
) -> Result<(), SessionEnd> {
    let q_ready = ready_targets(d);
    if q_ready.is_empty() {
        return Ok(());
    }
    let _gate = ctx.motion_gate.lock().await;
    if ctx.estopped() {
        // Stopped before the first tick: the robot stays where it started.
        ctx.log_line("ready pose skipped: emergency stop engaged");
        return Ok(());
    }
    robot
        .set_joint_positions(q_ready.clone())
        .wait_async()
        .await?;
    robot.set_joint_targets(q_ready).wait_async().await?;
    Ok(())
}

/// Every arm's ready position by joint name; arms whose description has none are left out.
fn ready_targets(d: &RobotDescription) -> Vec<(String, f64)> {
    d.end_effectors
        .iter()
        .filter(|ee| ee.ready_q.len() == ee.chain_joints.len())
        .flat_map(|ee| {
            ee.chain_joints
                .iter()
                .cloned()
                .zip(ee.ready_q.iter().copied())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn every_arm_waits_in_its_ready_pose_within_its_limits() {
        use mantis_robot::StateReader as _;
        for robot in ["pr2", "cody", "zora"] {
            let d = mantis_robot::KinematicRobot::new(robot)
                .unwrap()
                .description()
                .clone();
            let targets = ready_targets(&d);
            for (arm, chain) in mantis_math::robots::arms(robot).unwrap() {
                let q: Vec<f64> = chain
                    .joints
                    .iter()
                    .map(|j| {
                        targets
                            .iter()
                            .find(|(name, _)| *name == j.name)
                            .unwrap_or_else(|| panic!("{robot} {arm}: no ready {}", j.name))
                            .1
                    })
                    .collect();
                let mut clamped = q.clone();
                chain.clamp_to_limits(&mut clamped);
                assert_eq!(clamped, q, "{robot} {arm} within its limits");
                // The tool waits ahead of the base, where a forward jog has room.
                let tool = chain.fk(&q).unwrap().translation.vector;
                assert!(tool.x > 0.3, "{robot} {arm}: tool at {tool:?}");
            }
        }
    }

    #[test]
    fn jog_frames_map_velocities_into_the_base_frame() {
        // Base turned +90 degrees about z: world +x is base -y.
        let w_b = Isometry3::rotation(Vector3::new(0.0, 0.0, FRAC_PI_2));
        // Tool turned -90 degrees about y in the base frame: tool +x is base +z.
        let b_t = Isometry3::from_parts(
            Translation3::new(0.5, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -FRAC_PI_2),
        );
        let d = |frame, v| {
            integrate_jog(&b_t, &w_b, frame, v, [0.0; 3], 0.5)
                .translation
                .vector
                - b_t.translation.vector
        };
        assert!((d(Frame::World, [0.2, 0.0, 0.0]) - Vector3::new(0.0, -0.1, 0.0)).norm() < 1e-12);
        assert!((d(Frame::Base, [0.2, 0.0, 0.0]) - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-12);
        assert!((d(Frame::Tool, [0.2, 0.0, 0.0]) - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-12);
        // Turning about the base z axis keeps the tool in place and rotates it.
        let r = integrate_jog(&b_t, &w_b, Frame::Base, [0.0; 3], [0.0, 0.0, 1.0], 0.3);
        assert_eq!(r.translation, b_t.translation);
        assert!((r.rotation.angle_to(&b_t.rotation) - 0.3).abs() < 1e-12);
    }
}
