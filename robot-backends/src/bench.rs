//! The stepping benchmark that `mantis bench sim` prints: the SimHandle against a plain
//! Python `mj_step` loop on the same model and thread, and a 1 kHz control loop through the
//! handle and on the simulation thread. (What single commands cost is the criterion bench
//! `benches/round_trips.rs`.)

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::{BackendError, JointController, SimConfig, SimHandle};

/// Medians over `repeats` runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepBench {
    pub robot: String,
    pub scene: String,
    pub timestep_s: f64,
    pub steps: usize,
    pub repeats: usize,
    /// (a) physics steps per second through `SimHandle::step` (chunked).
    pub handle_steps_per_s: f64,
    /// (b) physics steps per second of `for _ in range(n): mujoco.mj_step(m, d)`.
    pub python_steps_per_s: f64,
    /// (a) / (b); the target is >= 0.9.
    pub handle_over_python: f64,
    /// (c) control-loop iterations per wall-clock second (read the state, set joint targets,
    /// step 1 ms; the state read is the one `step` returns, so one round trip per iteration).
    pub control_loop_hz: f64,
    /// (c) simulated seconds per wall-clock second in that loop.
    pub control_loop_real_time_factor: f64,
    /// (d) the same 1 kHz loop as a [`JointController`] on the simulation thread, physics
    /// at a 1 ms timestep (a real 1 kHz loop: one physics step per control period):
    /// simulated seconds per wall-clock second; the target is >= 10.
    pub controller_1khz_real_time_factor: f64,
    /// (d) physics alone at 1 ms (the same model, `SimHandle::step`), for the ratio.
    pub physics_1ms_real_time_factor: f64,
}

/// The benchmark's controller: every arm joint follows a slow sine about its start, so
/// the servos work and the targets change every period.
struct Wiggle {
    q0: Vec<f64>,
    arm: Vec<bool>,
    periods: usize,
}

impl JointController for Wiggle {
    fn update(&mut self, _t_s: f64, q: &[f64], _qd: &[f64], targets: &mut [f64]) {
        if self.q0.is_empty() {
            self.q0 = q.to_vec();
        }
        let wiggle = 0.05 * (self.periods as f64 * 0.01).sin();
        for (k, t) in targets.iter_mut().enumerate() {
            if self.arm[k] && t.is_finite() {
                *t = self.q0[k] + wiggle;
            }
        }
        self.periods += 1;
    }
}

impl std::fmt::Display for StepBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} + {}: {} steps of {} ms, medians of {} runs",
            self.robot,
            self.scene,
            self.steps,
            self.timestep_s * 1e3,
            self.repeats
        )?;
        writeln!(
            f,
            "  SimHandle::step      {:>10.0} steps/s",
            self.handle_steps_per_s
        )?;
        writeln!(
            f,
            "  Python mj_step loop  {:>10.0} steps/s",
            self.python_steps_per_s
        )?;
        writeln!(
            f,
            "  ratio                {:>10.2}   (target >= 0.9)",
            self.handle_over_python
        )?;
        writeln!(
            f,
            "  1 kHz loop over the channel (state + targets + step per period, 2 ms physics)\n                       {:>10.0} Hz = {:.1}x real time",
            self.control_loop_hz, self.control_loop_real_time_factor
        )?;
        write!(
            f,
            "  1 kHz JointController on the sim thread, 1 ms physics\n                       {:>10.1}x real time (target >= 10x); physics alone at 1 ms {:.1}x, ratio {:.2}",
            self.controller_1khz_real_time_factor,
            self.physics_1ms_real_time_factor,
            self.controller_1khz_real_time_factor / self.physics_1ms_real_time_factor
        )
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Measures `robot` in `scene` for `steps` physics steps per repeat (5 repeats; the control
/// loop runs `min(steps, 2000)` iterations, 3 repeats).
pub fn stepping(robot: &str, scene: &str, steps: usize) -> Result<StepBench, BackendError> {
    if steps == 0 {
        return Err(BackendError::invalid("benchmark steps", "must be >= 1"));
    }
    let sim = SimHandle::spawn(SimConfig {
        robot: robot.into(),
        scene: scene.into(),
        seed: 0,
        timestep_s: None,
    })?;
    let dt = sim.description().timestep_s;
    let repeats = 5;
    // Warm up caches and the allocator before timing anything.
    sim.step(50.0 * dt).wait()?;
    let _ = sim.python_step_rate(50).wait()?;

    let mut handle = Vec::new();
    let mut python = Vec::new();
    for _ in 0..repeats {
        sim.reset(0).wait()?;
        let t0 = Instant::now();
        sim.step(steps as f64 * dt).wait()?;
        handle.push(steps as f64 / t0.elapsed().as_secs_f64());
        python.push(sim.python_step_rate(steps).wait()?);
    }

    let arm_joints: Vec<String> = sim
        .description()
        .joints
        .iter()
        .filter(|j| j.group.ends_with("arm"))
        .map(|j| j.name.clone())
        .collect();
    let iterations = steps.min(2000);
    let mut loop_hz = Vec::new();
    let mut rtf = Vec::new();
    for _ in 0..3 {
        let start = sim.reset(0).wait()?;
        let q0: Vec<(String, f64)> = sim
            .description()
            .joints
            .iter()
            .zip(&start.q)
            .filter(|(j, _)| arm_joints.contains(&j.name))
            .map(|(j, q)| (j.name.clone(), *q))
            .collect();
        let t0 = Instant::now();
        let mut state = sim.state().wait()?;
        for i in 0..iterations {
            // A controller would use `state` here; the wiggle keeps the servos working.
            let wiggle = 0.05 * (i as f64 * 0.01).sin();
            let targets = q0.iter().map(|(n, q)| (n.clone(), q + wiggle)).collect();
            // Commands run in order: the targets apply before the step without a wait.
            let _ = sim.set_joint_targets(targets);
            state = sim.step(0.001).wait()?;
        }
        let sim_t = state.sim_time_s;
        let wall = t0.elapsed().as_secs_f64();
        loop_hz.push(iterations as f64 / wall);
        rtf.push((sim_t - start.sim_time_s) / wall);
    }
    drop(sim);

    // (d) A real 1 kHz loop: physics at 1 ms, the controller on the simulation thread.
    let sim = SimHandle::spawn(SimConfig {
        robot: robot.into(),
        scene: scene.into(),
        seed: 0,
        timestep_s: Some(0.001),
    })?;
    let arm: Vec<bool> = sim
        .description()
        .joints
        .iter()
        .map(|j| j.group.ends_with("arm"))
        .collect();
    let duration_s = (steps as f64 * 0.001).min(10.0);
    sim.step(0.05).wait()?;
    let (mut ctl_rtf, mut phys_rtf) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        sim.reset(0).wait()?;
        let t0 = Instant::now();
        let report = sim
            .run_controller(
                duration_s,
                0.001,
                Box::new(Wiggle {
                    q0: Vec::new(),
                    arm: arm.clone(),
                    periods: 0,
                }),
            )
            .wait()?;
        let wall = t0.elapsed().as_secs_f64();
        debug_assert_eq!(report.steps_per_period, 1);
        ctl_rtf.push(report.periods as f64 * 0.001 / wall);
        sim.reset(0).wait()?;
        let t0 = Instant::now();
        sim.step(duration_s).wait()?;
        phys_rtf.push(duration_s / t0.elapsed().as_secs_f64());
    }
    let handle_steps_per_s = median(handle);
    let python_steps_per_s = median(python);
    Ok(StepBench {
        robot: robot.into(),
        scene: scene.into(),
        timestep_s: dt,
        steps,
        repeats,
        handle_steps_per_s,
        python_steps_per_s,
        handle_over_python: handle_steps_per_s / python_steps_per_s,
        control_loop_hz: median(loop_hz),
        control_loop_real_time_factor: median(rtf),
        controller_1khz_real_time_factor: median(ctl_rtf),
        physics_1ms_real_time_factor: median(phys_rtf),
    })
}
