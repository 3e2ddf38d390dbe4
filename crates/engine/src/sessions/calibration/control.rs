//! End-effector control with the learned body schema (eq. 3.19) as a joint controller that
//! runs next to the servos on the simulation thread, every millisecond (or every physics step
//! when the simulation steps more coarsely, 2 ms for Zora): far from the target it follows
//! the action an offline plan on the same model found (damped least squares with restarts),
//! near it each period is one damped-least-squares step of the commanded action along the
//! learned model's Jacobian toward the target, within the joint limits. The actions are servo targets, as the
//! learned model maps commands (not measured angles) to poses; the loop never looks at the
//! camera, so its error is the model's.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use mantis_bodyschema::BodySchema;
use mantis_robot::JointController;
use nalgebra::{Matrix3, Vector3};

/// Control period: 1 kHz, unless the physics steps more coarsely.
pub(super) const PERIOD_S: f64 = 0.001;
/// Damping of the least-squares step (m): keeps steps bounded near singular poses.
const DAMPING_M: f64 = 0.02;
/// Largest change of one action per period (rad): 1.5 rad/s at 1 kHz, a speed the servos follow.
const MAX_STEP_RAD: f64 = 0.0015;
/// Share of the remaining error corrected per period.
const GAIN: f64 = 0.02;

/// What the loop has done so far, shared with the session (the controller itself lives on
/// the simulation thread while it runs).
#[derive(Clone, Debug, Default)]
pub(super) struct Progress {
    pub action: Vec<f64>,
    /// The distance the model predicts between the part and the target.
    pub predicted_error_m: f64,
    /// Wall time spent in the controller, and periods run.
    pub busy_s: f64,
    pub periods: usize,
}

/// Steers `part` of `schema` to `target_root_m` by writing the arm's servo targets.
pub(super) struct SchemaReach {
    schema: BodySchema,
    part: usize,
    target_root_m: Vector3<f64>,
    /// Where the arm's joints sit in the description's joint list.
    joint_index: Vec<usize>,
    limits_rad: Vec<[f64; 2]>,
    action: Vec<f64>,
    /// Where the offline planner (with restarts) put the action: followed in joint space
    /// until the part is near the target, so the loop does not stall in a local minimum of
    /// the distance that a greedy descent from the start would meet.
    goal: Option<Vec<f64>>,
    progress: Arc<Mutex<Progress>>,
}

/// Closer than this (m) the loop steers by the learned Jacobian rather than toward the plan.
const NEAR_M: f64 = 0.05;

impl SchemaReach {
    pub fn new(
        schema: BodySchema,
        part: usize,
        target_root_m: Vector3<f64>,
        joint_index: Vec<usize>,
        limits_rad: Vec<[f64; 2]>,
        start: Vec<f64>,
        goal: Option<Vec<f64>>,
    ) -> (SchemaReach, Arc<Mutex<Progress>>) {
        let progress = Arc::new(Mutex::new(Progress {
            action: start.clone(),
            predicted_error_m: f64::NAN,
            ..Progress::default()
        }));
        (
            SchemaReach {
                schema,
                part,
                target_root_m,
                joint_index,
                limits_rad,
                action: start,
                goal,
                progress: progress.clone(),
            },
            progress,
        )
    }

    /// One damped-least-squares step; the predicted distance before it.
    fn step(&mut self) -> Option<f64> {
        let p = self.schema.predict(&self.action, self.part).ok()?;
        let e = self.target_root_m - p.translation.vector;
        if let Some(goal) = self.goal.as_ref().filter(|_| e.norm() > NEAR_M) {
            for ((a, g), [lo, hi]) in self.action.iter_mut().zip(goal).zip(&self.limits_rad) {
                *a = (*a + (g - *a).clamp(-MAX_STEP_RAD, MAX_STEP_RAD)).clamp(*lo, *hi);
            }
            return Some(e.norm());
        }
        let j = self
            .schema
            .position_jacobian(&self.action, self.part)
            .ok()?;
        let jjt = &j * j.transpose() + Matrix3::identity() * (DAMPING_M * DAMPING_M);
        let y = jjt.lu().solve(&(e * GAIN))?;
        let da = j.transpose() * y;
        for ((a, d), [lo, hi]) in self.action.iter_mut().zip(da.iter()).zip(&self.limits_rad) {
            *a = (*a + d.clamp(-MAX_STEP_RAD, MAX_STEP_RAD)).clamp(*lo, *hi);
        }
        Some(e.norm())
    }
}

impl JointController for SchemaReach {
    fn update(&mut self, _sim_time_s: f64, _q: &[f64], _qd: &[f64], targets: &mut [f64]) {
        let started = Instant::now();
        let error = self.step();
        for (&i, &a) in self.joint_index.iter().zip(&self.action) {
            if let Some(t) = targets.get_mut(i) {
                *t = a;
            }
        }
        let busy = started.elapsed().as_secs_f64();
        let mut p = crate::session::lock(&self.progress);
        p.action.clone_from(&self.action);
        if let Some(e) = error {
            p.predicted_error_m = e;
        }
        p.busy_s += busy;
        p.periods += 1;
    }
}
