//! The teleop session: the simulation advances in real time in short chunks while jog,
//! gripper and base commands act on it; state goes to the snapshot and to telemetry.

use std::time::{Duration, Instant};

use mantis_backends::api::{Frame, Pose, RobotState};
use mantis_backends::{BackendError, SimHandle};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::engine::ee_pose;
use crate::sensors::SensorLogger;
use crate::session::{Jog, SessionCtx, SessionEnd, lock};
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

/// Errors after which the simulation cannot go on.
pub(crate) fn is_fatal(e: &BackendError) -> bool {
    matches!(
        e,
        BackendError::Diverged { .. }
            | BackendError::Stopped
            | BackendError::Python { .. }
            | BackendError::PythonEnvironment { .. }
    )
}

/// The base frame in the world: the `base_link` pose, else the planar base pose.
pub(crate) fn world_from_base(state: &RobotState) -> Isometry3<f64> {
    state
        .world_from_links
        .iter()
        .find(|(l, _)| l == "base_link")
        .map(|(_, p)| p.to_isometry())
        .unwrap_or_else(|| crate::plan::world_from_base(&state.base))
}

/// One integration step of a jog: the commanded tool pose (base frame) moved by the jog's
/// twist for `dt_s`. Angular velocity turns the tool about its own origin.
pub(crate) fn integrate_jog(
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

pub(crate) async fn run(
    ctx: &SessionCtx,
    sim: &SimHandle,
) -> Result<serde_json::Value, SessionEnd> {
    let d = sim.description().clone();
    ready_pose(ctx, sim, &d).await?;
    let mut state = ctx.publish_state(sim.state().wait_async().await?, true);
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
        {
            let _gate = ctx.motion_gate.lock().await;
            if !ctx.estopped() {
                apply_commands(ctx, sim, &state, dt_s).await?;
            }
        }
        // A late tick is split so telemetry still sees every period of simulated time.
        let pieces = (dt_s / TELEMETRY_PERIOD_S).ceil().max(1.0);
        for _ in 0..pieces as usize {
            let next = sim.step(dt_s / pieces).wait_async().await?;
            let broadcast = last_broadcast.elapsed() >= BROADCAST_PERIOD;
            if broadcast {
                last_broadcast = Instant::now();
            }
            state = ctx.publish_state(next, broadcast);
            logger.maybe_log(&ctx.telemetry, &d, &state, false, dt_s / pieces);
        }
        sensors.tick(ctx, sim, &d, state.sim_time_s).await?;
    }
}

/// Where each arm waits for the operator: the tool half a metre ahead of and a little
/// below its shoulder, pointing forward, elbow bent. Models start at q = 0, which for the
/// PR2 is the singular, fully stretched arm from which no forward jog is possible. The
/// session has just started at the origin, clear of the scene, so the arm is teleported.
async fn ready_pose(
    ctx: &SessionCtx,
    sim: &SimHandle,
    d: &mantis_backends::api::RobotDescription,
) -> Result<(), SessionEnd> {
    let Some(chains) = mantis_math::robots::arms(&d.robot) else {
        return Ok(());
    };
    let mut q_ready = Vec::new();
    for (arm, chain) in chains {
        let Some(shoulder) = chain
            .joints
            .iter()
            .position(|j| j.kind == mantis_math::JointKind::Revolute)
        else {
            continue;
        };
        let mid = chain.mid_range();
        let frames = chain.fk_all(&mid);
        let base_from_tool = Isometry3::from_parts(
            Translation3::from(
                frames[shoulder].translation.vector + Vector3::new(0.45, 0.0, -0.15),
            ),
            UnitQuaternion::identity(),
        );
        let target = mantis_math::IkTarget::Pose(base_from_tool);
        let config = mantis_math::IkConfig {
            pos_tolerance_m: 1e-3,
            orient_tolerance_rad: 1e-2,
            seed: ctx.spec.seed,
            ..mantis_math::IkConfig::default()
        };
        match mantis_math::solve_ik(&chain, &target, &mid, &config) {
            Ok(sol) => q_ready.extend(chain.joints.iter().map(|j| j.name.clone()).zip(sol.q)),
            Err(e) => ctx.log_line(format!("{arm}: no ready pose ({e}); left where it is")),
        }
    }
    if !q_ready.is_empty() {
        sim.set_joint_positions(q_ready.clone())
            .wait_async()
            .await?;
        sim.set_joint_targets(q_ready).wait_async().await?;
    }
    Ok(())
}

/// Sends what the active jogs and base drive ask for during the next `dt_s`.
async fn apply_commands(
    ctx: &SessionCtx,
    sim: &SimHandle,
    state: &RobotState,
    dt_s: f64,
) -> Result<(), SessionEnd> {
    let now = state.sim_time_s;
    let world_from_base = world_from_base(state);
    let mut ee_targets: Vec<(String, Isometry3<f64>, Option<Isometry3<f64>>)> = Vec::new();
    let mut base_velocity = None;
    {
        let mut cmds = lock(&ctx.teleop);
        let cmds = &mut *cmds;
        let mut finished = Vec::new();
        for (arm, jog) in cmds.jogs.iter_mut() {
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
            let current = match previous {
                Some(p) => p,
                None => match ee_pose(state, arm) {
                    Some(p) => world_from_base.inverse() * p.to_isometry(),
                    None => {
                        finished.push(arm.clone());
                        continue;
                    }
                },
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
        sim.set_base_velocity(vx, vy, wz).wait_async().await?;
    }
    for (arm, world_from_target, previous) in ee_targets {
        match sim
            .set_ee_target(&arm, Pose::from_isometry(&world_from_target))
            .wait_async()
            .await
        {
            Ok(report) if report.pos_error_m > JOG_MAX_IK_ERROR_M => {
                // Out of reach: hold the last reachable target instead of running away.
                if let Some(p) = previous {
                    lock(&ctx.teleop).base_from_target.insert(arm, p);
                }
            }
            Ok(_) => {}
            Err(e) if is_fatal(&e) => return Err(e.into()),
            Err(e) => {
                ctx.log_line(format!("jog {arm}: {e}"));
                lock(&ctx.teleop).jogs.remove(&arm);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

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
