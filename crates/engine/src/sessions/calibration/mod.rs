//! The calibration session (thesis chapter 3): the robot learns its own body from what an
//! external camera sees of the markers on its links. It babbles (random collision-free
//! joint targets within the limits), observes the markers with the camera's noise,
//! outliers and occlusions, and feeds every action-observation pair to the body-schema
//! learner (`mantis-bodyschema`): local models between pairs of parts, the structure by
//! Algorithm 1, and life-long adaptation that notices faults injected on schedule (a
//! blocked joint, a bent link, a new tool) and repairs or recalls local models. After
//! babbling, fresh actions measure how well the learned schema predicts the end part and
//! how closely it brings it to targets.
//!
//! By concept: [`options`] (what an operator may set, the fault schedule), [`body`] (parts,
//! joints and the nominal kinematics), [`learn`] (the learner behind the session), [`viz`],
//! [`report`].

mod body;
mod control;
mod learn;
pub(crate) mod options;
pub(crate) mod report;
mod viz;

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Instant;

use mantis_backends::api::{Fault, MarkerNoise, MarkerObservation, RobotDescription, RobotState};
use mantis_bodyschema::Sample;
use mantis_robot::Robot;
use nalgebra::Isometry3;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use self::body::Body;
use self::learn::{Learner, Pushed};
use self::options::{CalibrationOptions, FaultChange, ScheduledFault, StartModel};
use self::report::{
    CalibrationDiagnostics, CalibrationReport, CalibrationTrial, CurvePoint, Recovery, SchemaEdge,
    Structure,
};
use super::reach::approach::{CHUNK_S, Runner};
use super::reach::arm::chain_q;
use crate::error::EngineError;
use crate::motion::world_from_base;
use crate::plugin::{BoxFuture, SessionPlugin};
use crate::report::{ObjectModel, SessionReport};
use crate::session::{SessionCtx, SessionEnd, lock};

/// The store's model kind of a learned body schema.
pub(crate) const MODEL_KIND: &str = "body_schema";
/// Tries to draw a collision-free action before giving up on one sample.
const BABBLE_TRIES: usize = 500;
/// Targets the learned schema steers the end part to after babbling.
const CONTROL_TARGETS: usize = 5;
/// How long the 1 kHz loop steers toward each target (robot time, s).
const CONTROL_S: f64 = 3.0;
/// Seeds the babbling apart from the other random streams of a trial.
const BABBLE_SEED: u64 = 0xB0D1_5C4E_3A00_0001;

/// The calibration plug-in of one session: the body schema as learned so far.
#[derive(Default)]
pub(crate) struct Calibration {
    live: Mutex<Option<report::BodySchemaModel>>,
}

impl SessionPlugin for Calibration {
    fn ends_by_itself(&self) -> bool {
        true
    }

    fn check(&self, ctx: &SessionCtx, d: &RobotDescription) -> Result<(), EngineError> {
        let opts = ctx.spec.calibration.as_deref().cloned().unwrap_or_default();
        setup(d, &opts).map(|_| ())
    }

    fn run<'a>(
        &'a self,
        ctx: &'a SessionCtx,
        robot: &'a dyn Robot,
    ) -> BoxFuture<'a, Result<SessionReport, SessionEnd>> {
        Box::pin(async move {
            self.trials(ctx, robot)
                .await
                .map(|r| SessionReport::Calibration(Box::new(r)))
        })
    }

    fn models(&self) -> Vec<ObjectModel> {
        lock(&self.live)
            .iter()
            .cloned()
            .map(ObjectModel::BodySchema)
            .collect()
    }
}

/// The options resolved against the robot: its body, the fault schedule, the hidden markers.
struct Setup {
    body: Body,
    planned: Vec<Planned>,
    occluded: Vec<usize>,
}

fn setup(d: &RobotDescription, opts: &CalibrationOptions) -> Result<Setup, EngineError> {
    let body = Body::from_description(d, opts.arm.as_deref())?;
    let planned = plan(&body, &opts.faults)?;
    let part_names = body.part_names();
    let occluded: Vec<usize> = opts
        .occlude
        .iter()
        .map(|o| {
            let r = o.parse::<usize>().ok().filter(|n| *n >= 1).map_or_else(
                || options::PartRef::Name(o.clone()),
                options::PartRef::Number,
            );
            r.resolve(&part_names, "marker")
        })
        .collect::<Result<_, _>>()?;
    if occluded.contains(&0) {
        return Err(EngineError::InvalidArgument {
            field: "calibration.occlude".into(),
            reason: format!(
                "marker 1 ({}) is the trunk's, the root the others are seen from",
                part_names[0]
            ),
        });
    }
    Ok(Setup {
        body,
        planned,
        occluded,
    })
}

/// A fault schedule resolved against the robot: joint names, in sample order.
struct Planned {
    change: FaultChange,
    joint: Option<String>,
    label: String,
    at_sample: u32,
}

fn plan(body: &Body, faults: &[ScheduledFault]) -> Result<Vec<Planned>, EngineError> {
    let mut out = Vec::new();
    for f in faults {
        let joint = match &f.change {
            FaultChange::BlockJoint { joint, .. }
            | FaultChange::UnblockJoint { joint }
            | FaultChange::BendLink { joint, .. }
            | FaultChange::UnbendLink { joint } => {
                Some(body.joints[joint.resolve(&body.joints, "joint")?].clone())
            }
            FaultChange::ToolChange { .. } | FaultChange::ToolRestore => None,
        };
        out.push(Planned {
            change: f.change.clone(),
            joint,
            label: f.to_string(),
            at_sample: f.at_sample,
        });
    }
    out.sort_by_key(|p| p.at_sample);
    Ok(out)
}

/// The faults in force, re-applied as a whole after every change (the simulation can only
/// clear all of them at once).
#[derive(Default)]
struct Faults {
    /// Blocked joints and where they stand.
    blocked: BTreeMap<String, f64>,
    /// Where each joint was blocked the first time: a recurrence jams it there again.
    first_block_rad: BTreeMap<String, f64>,
    tool_m: Option<f64>,
    bent_rad: BTreeMap<String, f64>,
}

impl Faults {
    fn change(
        &mut self,
        p: &Planned,
        state: &RobotState,
        d: &mantis_backends::api::RobotDescription,
    ) {
        let joint = p.joint.clone().unwrap_or_default();
        match &p.change {
            FaultChange::BlockJoint { at_rad, .. } => {
                let now = d
                    .joints
                    .iter()
                    .position(|j| j.name == joint)
                    .map_or(0.0, |i| state.q[i]);
                let q = at_rad
                    .or_else(|| self.first_block_rad.get(&joint).copied())
                    .unwrap_or(now);
                self.first_block_rad.entry(joint.clone()).or_insert(q);
                self.blocked.insert(joint, q);
            }
            FaultChange::UnblockJoint { .. } => {
                self.blocked.remove(&joint);
            }
            FaultChange::ToolChange { length_m } => self.tool_m = Some(*length_m),
            FaultChange::ToolRestore => self.tool_m = None,
            FaultChange::BendLink { angle_deg, .. } => {
                self.bent_rad.insert(joint, angle_deg.to_radians());
            }
            FaultChange::UnbendLink { .. } => {
                self.bent_rad.remove(&joint);
            }
        }
    }

    async fn apply(
        &self,
        ctx: &SessionCtx,
        robot: &dyn Robot,
        arm: &str,
    ) -> Result<(), SessionEnd> {
        let _gate = ctx.motion_gate.lock().await;
        robot.clear_faults().wait_async().await?;
        if !self.blocked.is_empty() {
            // Jam each joint where it is meant to stand.
            let at: Vec<(String, f64)> =
                self.blocked.iter().map(|(j, q)| (j.clone(), *q)).collect();
            robot.set_joint_positions(at).wait_async().await?;
        }
        for joint in self.blocked.keys() {
            robot
                .inject_fault(Fault::BlockJoint {
                    joint: joint.clone(),
                })
                .wait_async()
                .await?;
        }
        for (joint, angle_rad) in &self.bent_rad {
            robot
                .inject_fault(Fault::BendLink {
                    joint: joint.clone(),
                    angle_rad: *angle_rad,
                })
                .wait_async()
                .await?;
        }
        if let Some(length_m) = self.tool_m {
            robot
                .inject_fault(Fault::SwapTool {
                    arm: arm.to_owned(),
                    length_m,
                })
                .wait_async()
                .await?;
        }
        Ok(())
    }
}

/// A random action within the limits that keeps the nominal arm clear of itself, the trunk
/// and the floor (the thesis rejects actions that would collide).
fn babble(body: &Body, rng: &mut StdRng) -> Vec<f64> {
    let draw = |rng: &mut StdRng| -> Vec<f64> {
        body.limits_rad
            .iter()
            .map(|[lo, hi]| rng.random_range(*lo..*hi))
            .collect()
    };
    let mut q = draw(rng);
    for _ in 0..BABBLE_TRIES {
        if body.collision_free(&q) {
            return q;
        }
        q = draw(rng);
    }
    // Nothing clear found: the ready pose is (the robot's definition says so).
    body.arm
        .chain
        .mid_range()
        .into_iter()
        .zip(&body.limits_rad)
        .map(|(q, [lo, hi])| q.clamp(*lo, *hi))
        .collect()
}

/// Per part, `camera_from_marker` of what `obs` reports for it.
fn by_part(body: &Body, obs: &[MarkerObservation]) -> Vec<Option<(Isometry3<f64>, bool)>> {
    body.parts
        .iter()
        .map(|p| {
            obs.iter()
                .find(|o| o.link == p.name)
                .map(|o| (o.camera_from_marker.to_isometry(), o.outlier))
        })
        .collect()
}

/// Position (m) and rotation (deg) distance of two poses.
fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    (
        (a.translation.vector - b.translation.vector).norm(),
        d.rotation.angle().to_degrees(),
    )
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

impl Calibration {
    async fn trials(
        &self,
        ctx: &SessionCtx,
        robot: &dyn Robot,
    ) -> Result<CalibrationReport, SessionEnd> {
        let d = robot.description().clone();
        let opts: CalibrationOptions = ctx.spec.calibration.as_deref().cloned().unwrap_or_default();
        let Setup {
            body,
            planned,
            occluded,
        } = setup(&d, &opts)?;
        let part_names = body.part_names();
        viz::show_layout(ctx.telemetry.get().as_ref(), &ctx.id);
        let mut runner = Runner::new(ctx, robot, d.clone());
        let mut trials = Vec::new();
        let seeds: Vec<u64> = ctx.spec.trial_seeds().collect();
        for (t, &seed) in seeds.iter().enumerate() {
            let trial = self
                .trial(
                    &mut runner,
                    &body,
                    &opts,
                    &planned,
                    &occluded,
                    seed,
                    t,
                    seeds.len(),
                )
                .await?;
            ctx.log_line(format!(
                "trial {} (seed {seed}): structure {}, prediction {:.1} mm, control {:.1} mm",
                t + 1,
                if trial.structure.correct {
                    "right"
                } else {
                    "wrong"
                },
                trial.prediction_error_m.unwrap_or(f64::NAN) * 1e3,
                trial.control_error_m.unwrap_or(f64::NAN) * 1e3,
            ));
            trials.push(trial);
        }
        let report = CalibrationReport::new(
            &d.robot,
            &body.arm.arm,
            part_names,
            body.joints.clone(),
            match opts.start {
                StartModel::Scratch => "scratch",
                StartModel::Nominal => "nominal",
            },
            trials,
        );
        store_schema(ctx, &report).await;
        Ok(report)
    }

    #[allow(clippy::too_many_arguments)]
    async fn trial(
        &self,
        runner: &mut Runner<'_>,
        body: &Body,
        opts: &CalibrationOptions,
        planned: &[Planned],
        occluded: &[usize],
        seed: u64,
        index: usize,
        count: usize,
    ) -> Result<CalibrationTrial, SessionEnd> {
        let (ctx, robot) = (runner.ctx, runner.robot);
        {
            let _gate = ctx.motion_gate.lock().await;
            robot.reset(seed).wait_async().await?;
            let ready: Vec<(String, f64)> = body
                .joints
                .iter()
                .cloned()
                .zip(ready_q(body, &runner.d))
                .collect();
            robot.set_joint_positions(ready).wait_async().await?;
        }
        let mut state = runner.step(CHUNK_S).await?;
        let noise = MarkerNoise {
            sigma_pos_m: opts.noise_pos_m,
            sigma_orient_rad: opts.noise_orient_deg.to_radians(),
            outlier_ratio: opts.outliers,
            occlusion: true,
        };
        let truth_noise = MarkerNoise {
            occlusion: false,
            ..MarkerNoise::default()
        };
        let mut rng = StdRng::seed_from_u64(seed ^ BABBLE_SEED);
        let mut learner = Learner::new(body, opts)?;
        let mut faults = Faults::default();
        let mut recoveries: Vec<Recovery> = Vec::new();
        // Per recovery being watched: has the schema answered the change yet?
        let mut watching: Vec<(usize, bool)> = Vec::new();
        let mut curve = Vec::new();
        let mut noise_m = Vec::new();
        let mut seen = vec![0u32; body.parts.len()];
        let mut learning_s = 0.0;
        let mut last_flagged: Vec<String> = Vec::new();
        let end = body.end_part();
        let samples = opts.samples;
        let tel = ctx.telemetry.get();
        for k in 0..samples {
            ctx.set_progress(
                (index as f64 + f64::from(k) / f64::from(samples)) / count as f64,
                Some(format!(
                    "sample {} of {samples} (trial {} of {count})",
                    k + 1,
                    index + 1
                )),
            );
            let due: Vec<&Planned> = planned.iter().filter(|p| p.at_sample == k).collect();
            if !due.is_empty() {
                for p in &due {
                    faults.change(p, &state, &runner.d);
                    ctx.log_line(format!("sample {k}: {}", p.label));
                    watching.push((recoveries.len(), false));
                    recoveries.push(Recovery {
                        fault: p.label.clone(),
                        at_sample: k,
                        samples_to_recover: None,
                        models_sampled: 0,
                        recalled: false,
                        flagged: Vec::new(),
                    });
                }
                faults.apply(ctx, robot, &body.arm.arm).await?;
            }
            let q = babble(body, &mut rng);
            state = runner.move_to(&body.arm, &q).await?;
            let observed = robot
                .markers(&body.camera, noise.clone())
                .wait_async()
                .await?;
            let truth = robot
                .markers(&body.camera, truth_noise.clone())
                .wait_async()
                .await?;
            let observed = by_part(body, &observed);
            let truth = by_part(body, &truth);
            let camera_from_root = truth[0].map(|(p, _)| p);
            let mut sample_obs = Vec::with_capacity(body.parts.len());
            for (i, o) in observed.iter().enumerate() {
                let o = o.filter(|_| !occluded.contains(&i));
                if let (Some((obs, outlier)), Some((tru, _))) = (o, truth[i])
                    && !outlier
                {
                    noise_m.push((obs.translation.vector - tru.translation.vector).norm());
                }
                if o.is_some() {
                    seen[i] += 1;
                }
                sample_obs.push(o.map(|(p, _)| p));
            }
            let root_from_end_true = match (camera_from_root, truth[end]) {
                (Some(r), Some((e, _))) => Some(r.inverse() * e),
                _ => None,
            };
            let predicted = learner.predict(&q, end);
            let prediction_error_m = match (predicted, root_from_end_true) {
                (Some(p), Some(t)) => Some(pose_error(&p, &t).0),
                _ => None,
            };
            let started = Instant::now();
            let sample = Sample {
                action: q.clone(),
                observed: sample_obs.clone(),
            };
            let (back, pushed) = tokio::task::spawn_blocking(move || {
                let r = learner.push(sample);
                (learner, r)
            })
            .await
            .map_err(|e| EngineError::task("body-schema learning", e))?;
            learner = back;
            learning_s += started.elapsed().as_secs_f64();
            let Pushed {
                valid,
                models_sampled,
                recalled,
                flagged,
            } = match pushed {
                Ok(p) => p,
                Err(e) => {
                    ctx.log_line(format!("sample {k}: {e}"));
                    Pushed::default()
                }
            };
            for line in &flagged {
                ctx.log_line(format!("sample {k}: {line}"));
            }
            for (r, changed) in &mut watching {
                let rec = &mut recoveries[*r];
                rec.models_sampled += models_sampled;
                rec.recalled |= recalled;
                rec.flagged.extend(flagged.iter().cloned());
                // The schema answered the change once it has been found invalid or had a
                // model replaced or recalled since; it has recovered when it is valid again.
                if !valid || recalled || models_sampled > 0 {
                    *changed = true;
                }
                if valid && rec.samples_to_recover.is_none() && *changed {
                    rec.samples_to_recover = Some(k - rec.at_sample);
                }
            }
            watching.retain(|(r, _)| recoveries[*r].samples_to_recover.is_none());
            let edges = learner.edges();
            let structure_correct = valid && structure_correct(body, &edges);
            curve.push(CurvePoint {
                sample: k + 1,
                prediction_error_m,
                valid,
                structure_correct,
            });
            show(
                tel.as_ref(),
                &ctx.id,
                body,
                &learner,
                &q,
                &state,
                &sample_obs,
                Metrics {
                    prediction_error_m,
                    valid,
                    models_sampled,
                },
            );
            if !flagged.is_empty() {
                last_flagged.clone_from(&flagged);
            }
            self.publish(
                body,
                &runner.d.robot,
                &edges,
                valid,
                k + 1,
                prediction_error_m,
                recoveries.iter().map(|r| r.fault.clone()).collect(),
                last_flagged.clone(),
            );
        }
        // Until the first fault the structure should settle and stay.
        let horizon = planned.first().map_or(samples, |p| p.at_sample);
        let samples_to_structure = curve
            .iter()
            .take(horizon as usize)
            .rposition(|c| !c.structure_correct)
            .map_or(Some(1), |last_wrong| {
                (last_wrong + 1 < horizon as usize).then(|| last_wrong as u32 + 2)
            });

        // Test: fresh actions, the learned and the nominal model against the truth.
        let mut pred_m = Vec::new();
        let mut pred_deg = Vec::new();
        let mut nominal_m = Vec::new();
        for _ in 0..opts.test_samples {
            let q = babble(body, &mut rng);
            state = runner.move_to(&body.arm, &q).await?;
            let Some(t) = true_root_from_end(robot, body).await? else {
                continue;
            };
            if let Some(p) = learner.predict(&q, end) {
                let (m, deg) = pose_error(&p, &t);
                pred_m.push(m);
                pred_deg.push(deg);
                viz::scalar(
                    tel.as_ref(),
                    &ctx.id,
                    "test_prediction_error_m",
                    state.sim_time_s,
                    m,
                );
            }
            show(
                tel.as_ref(),
                &ctx.id,
                body,
                &learner,
                &q,
                &state,
                &[],
                Metrics::between_samples(&learner),
            );
            nominal_m.push(pose_error(&body.nominal_relative(&q, 0, end), &t).0);
        }
        // Control: targets the end part reached at random actions, steered to from elsewhere.
        let mut control_m = Vec::new();
        let (mut control_wall_s, mut control_busy_s, mut control_periods) = (0.0, 0.0, 0usize);
        // 1 kHz, or every physics step when the simulation steps more coarsely.
        let control_period_s = control::PERIOD_S.max(runner.d.timestep_s);
        for _ in 0..CONTROL_TARGETS {
            let q_target = babble(body, &mut rng);
            runner.move_to(&body.arm, &q_target).await?;
            let Some(reached) = true_root_from_end(robot, body).await? else {
                continue;
            };
            let target = reached.translation.vector;
            let q_start = babble(body, &mut rng);
            let Some(schema) = learner.schema().cloned() else {
                continue;
            };
            runner.move_to(&body.arm, &q_start).await?;
            let plan = mantis_bodyschema::reach(
                &schema,
                end,
                target,
                &q_start,
                &body.limits_rad,
                &mantis_bodyschema::ReachConfig::default(),
            )
            .ok()
            .map(|r| r.action);
            let (controller, progress) = control::SchemaReach::new(
                schema,
                end,
                target,
                body.arm.joint_index.clone(),
                body.limits_rad.clone(),
                q_start,
                plan,
            );
            let wall = Instant::now();
            {
                ctx.checkpoint().await?;
                let _gate = ctx.motion_gate.lock().await;
                robot
                    .run_controller(CONTROL_S, control_period_s, Box::new(controller))
                    .wait_async()
                    .await?;
            }
            control_wall_s += wall.elapsed().as_secs_f64();
            let done = lock(&progress).clone();
            control_periods += done.periods;

            control_busy_s += done.busy_s;
            let q_cmd = done.action;
            state = runner.move_to(&body.arm, &q_cmd).await?;
            show(
                tel.as_ref(),
                &ctx.id,
                body,
                &learner,
                &q_cmd,
                &state,
                &[],
                Metrics::between_samples(&learner),
            );
            if let Some(now) = true_root_from_end(robot, body).await? {
                control_m.push((now.translation.vector - target).norm());
            }
        }
        if let Some(e) = mean(&control_m) {
            viz::scalar(
                tel.as_ref(),
                &ctx.id,
                "control_error_m",
                state.sim_time_s,
                e,
            );
        }
        {
            let _gate = ctx.motion_gate.lock().await;
            robot.clear_faults().wait_async().await?;
        }

        let edges = learner.edges();
        let structure = Structure {
            correct: structure_correct(body, &edges) && learner.valid(),
            edges: schema_edges(body, &edges),
        };
        let mut diagnostics: CalibrationDiagnostics = learner.diagnostics(&body.part_names());
        diagnostics.visibility = body
            .parts
            .iter()
            .zip(&seen)
            .map(|(p, n)| (p.name.clone(), f64::from(*n) / f64::from(samples)))
            .collect();
        diagnostics.never_observed = body
            .parts
            .iter()
            .zip(&seen)
            .filter(|(_, n)| **n == 0)
            .map(|(p, _)| p.name.clone())
            .collect();
        Ok(CalibrationTrial {
            seed,
            structure,
            samples,
            samples_to_structure,
            observation_noise_m: mean(&noise_m).unwrap_or(0.0),
            prediction_error_m: mean(&pred_m),
            prediction_error_deg: mean(&pred_deg),
            control_error_m: mean(&control_m),
            nominal_prediction_error_m: mean(&nominal_m),
            recoveries,
            diagnostics,
            curve,
            learning_s,
            control_period_s,
            control_rate_hz: (control_periods > 0).then(|| control_periods as f64 / control_wall_s),
            controller_us: (control_periods > 0)
                .then(|| control_busy_s / control_periods as f64 * 1e6),
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn publish(
        &self,
        body: &Body,
        robot: &str,
        edges: &[learn::EdgeView],
        valid: bool,
        samples: u32,
        prediction_error_m: Option<f64>,
        faults: Vec<String>,
        flagged: Vec<String>,
    ) {
        *lock(&self.live) = Some(report::BodySchemaModel {
            robot: robot.to_owned(),
            arm: body.arm.arm.clone(),
            samples,
            valid,
            edges: schema_edges(body, edges),
            prediction_error_m,
            faults,
            flagged,
        });
    }
}

/// What the time series show beside the 3-D view.
struct Metrics {
    prediction_error_m: Option<f64>,
    valid: bool,
    models_sampled: u32,
}

impl Metrics {
    /// Outside babbling: no new sample, no new model.
    fn between_samples(learner: &Learner) -> Metrics {
        Metrics {
            prediction_error_m: None,
            valid: learner.valid(),
            models_sampled: 0,
        }
    }
}

/// The end part's pose in the trunk marker's frame as a noise-free camera sees it now.
async fn true_root_from_end(
    robot: &dyn Robot,
    body: &Body,
) -> Result<Option<Isometry3<f64>>, SessionEnd> {
    let truth = MarkerNoise {
        occlusion: false,
        ..MarkerNoise::default()
    };
    let seen = by_part(
        body,
        &robot.markers(&body.camera, truth).wait_async().await?,
    );
    Ok(match (seen[0], seen[body.end_part()]) {
        (Some((root, _)), Some((end, _))) => Some(root.inverse() * end),
        _ => None,
    })
}

/// The viewer's frame at action `q`: everything in the world through the trunk's nominal
/// placement (the trunk does not move), the camera's `observed` parts (none outside
/// babbling) and the learned schema's prediction of every part.
#[allow(clippy::too_many_arguments)]
fn show(
    tel: &dyn mantis_telemetry::Telemetry,
    session: &str,
    body: &Body,
    learner: &Learner,
    q: &[f64],
    state: &RobotState,
    observed: &[Option<Isometry3<f64>>],
    m: Metrics,
) {
    let world_from_root =
        world_from_base(state) * body.base_from_part(&chain_q(&body.arm, state), 0);
    let world_from_observed = match observed.first().copied().flatten() {
        Some(cam_from_root) => observed
            .iter()
            .map(|o| o.map(|p| world_from_root * cam_from_root.inverse() * p))
            .collect(),
        None => vec![None; body.parts.len()],
    };
    let world_from_predicted = (0..body.parts.len())
        .map(|i| learner.predict(q, i).map(|p| world_from_root * p))
        .collect();
    viz::log_frame(
        tel,
        session,
        &viz::Frame {
            sim_time_s: state.sim_time_s,
            parts: &body.part_names(),
            world_from_observed,
            world_from_predicted,
            edges: learner
                .edges()
                .iter()
                .map(|e| (e.parent, e.child, e.valid))
                .collect(),
            prediction_error_m: m.prediction_error_m,
            valid: m.valid,
            models_sampled: m.models_sampled,
        },
    );
}

/// Whether the learned edges relate every pair of parts through the joints between them.
fn structure_correct(body: &Body, edges: &[learn::EdgeView]) -> bool {
    let edges: Vec<(usize, usize, Vec<usize>)> = edges
        .iter()
        .map(|e| (e.parent, e.child, e.actions.clone()))
        .collect();
    body.structure_correct(&edges)
}

fn schema_edges(body: &Body, edges: &[learn::EdgeView]) -> Vec<SchemaEdge> {
    edges
        .iter()
        .map(|e| SchemaEdge {
            parent: body.parts[e.parent].name.clone(),
            child: body.parts[e.child].name.clone(),
            actions: e.actions.iter().map(|&a| body.joints[a].clone()).collect(),
            quality: e.quality,
            model: if e.engineered {
                "engineered"
            } else {
                "learned"
            }
            .into(),
            residual_m: e.residual_m,
            residual_deg: e.residual_deg,
        })
        .collect()
}

/// The arm's ready configuration from the robot's definition (mid-range when it has none).
fn ready_q(body: &Body, d: &mantis_backends::api::RobotDescription) -> Vec<f64> {
    d.end_effectors
        .iter()
        .find(|e| e.arm == body.arm.arm && e.ready_q.len() == body.joints.len())
        .map_or_else(|| body.arm.chain.mid_range(), |e| e.ready_q.clone())
}

/// The learned body schema (its structure and the report) goes to the store; a failure is
/// logged and loses nothing else.
async fn store_schema(ctx: &SessionCtx, report: &CalibrationReport) {
    let Some(records) = &ctx.records else {
        return;
    };
    let session_id = ctx.record_id();
    let model = mantis_store::NewModel {
        kind: MODEL_KIND.into(),
        name: Some(format!("{}/{}", report.robot, report.arm)),
        session_id,
        track_ids: Vec::new(),
        settings: serde_json::json!({
            "robot": report.robot,
            "arm": report.arm,
            "start": report.start,
            "samples": report.samples,
        }),
        model: serde_json::json!({
            "structure": report.structure,
            "parts": report.parts,
            "joints": report.joints,
            "prediction_error_m": report.prediction_error_m,
        }),
    };
    if let Err(e) = records.with(move |store| store.save_model(&model)).await {
        ctx.log_line(format!("body schema not stored: {e}"));
    }
}
