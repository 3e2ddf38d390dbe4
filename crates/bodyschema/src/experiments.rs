//! The experiments of sec. 3.4 on synthetic robots, as functions returning typed results
//! (means, standard deviations and per-run values), seeded so every result is reproducible.
//!
//! 1. [`learning_curve`]: accuracy of prediction and control against the number of samples
//!    (Fig. 3.10; the noise-free 2-DOF numbers of sec. 3.4.1; the 10-part arm with x4
//!    occluded, Fig. 3.11; outliers).
//! 2. [`recovery`]: Table 3.1, steps until the schema is valid again after a blocked joint or
//!    a tool change, on first occurrence, on repair and on recurrence.
//! 3. [`deformed_control`]: Table 3.2, control error along 30 waypoints with a bent link,
//!    static against adaptive schema.
//! 4. [`calibration_baseline`]: nonlinear least-squares calibration of a perturbed nominal
//!    model against the learned schema, on the same samples.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::adapt::Adaptive;
use crate::baseline::{CalibrationConfig, calibrate};
use crate::config::{AdaptConfig, LearnConfig, ReachConfig};
use crate::learn::learn;
use crate::model::BodySchema;
use crate::reach::reach;
use crate::synthetic::{CameraNoise, Fault, SyntheticRobot};

/// Mean, standard deviation and the values they summarise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    pub mean: f64,
    pub std: f64,
    pub values: Vec<f64>,
}

impl Stat {
    pub fn of(values: Vec<f64>) -> Self {
        let n = values.len().max(1) as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Self {
            mean: if values.is_empty() { f64::NAN } else { mean },
            std: var.sqrt(),
            values,
        }
    }
}

fn run_rng(seed: u64, run: usize, salt: u64) -> StdRng {
    StdRng::seed_from_u64(
        seed ^ (run as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ salt.wrapping_mul(0xD1B5_4A32_D192_ED03),
    )
}

/// Settings of a learning curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearningSpec {
    pub robot: SyntheticRobot,
    pub camera: CameraNoise,
    pub learn: LearnConfig,
    /// Training-set sizes.
    pub sizes: Vec<usize>,
    pub runs: usize,
    /// Independent test samples per run (thesis: 15).
    pub n_test: usize,
    /// The part controlled to targets in the control test (`None`: no control test).
    pub control_part: Option<usize>,
    pub seed: u64,
}

impl LearningSpec {
    /// Fig. 3.10: the 2-DOF arm seen with σ = 0.044 m (and 5° in orientation).
    pub fn two_dof_noisy() -> Self {
        let camera = CameraNoise::gaussian(0.044, 5f64.to_radians());
        Self {
            robot: SyntheticRobot::two_dof(),
            learn: LearnConfig {
                sigma_pos_m: camera.sigma_pos_m,
                sigma_orient_rad: camera.sigma_orient_rad,
                ..LearnConfig::default()
            },
            camera,
            sizes: vec![5, 10, 15, 20, 30, 50, 100],
            runs: 20,
            n_test: 15,
            control_part: Some(4),
            seed: 31,
        }
    }

    /// Sec. 3.4.1: the 2-DOF arm without observation noise (the learner assumes 5 mm / 0.5°).
    pub fn two_dof_noise_free() -> Self {
        Self {
            camera: CameraNoise::noise_free(),
            learn: noise_free_learner(),
            sizes: vec![5, 10, 20, 50, 100],
            ..Self::two_dof_noisy()
        }
    }

    /// Fig. 3.11: the 10-part, 7-DOF arm, x4 (part 3) never seen, noise-free.
    pub fn seven_dof_occluded() -> Self {
        Self {
            robot: SyntheticRobot::seven_dof(),
            camera: CameraNoise {
                occluded: vec![3],
                ..CameraNoise::noise_free()
            },
            learn: noise_free_learner(),
            sizes: vec![8, 10, 15, 20, 50, 100],
            runs: 10,
            n_test: 15,
            control_part: Some(7),
            seed: 37,
        }
    }

    /// The 10-part arm with a share of the observations replaced by uniformly random poses
    /// (σ = 1 cm / 1° otherwise, every part visible).
    pub fn seven_dof_outliers(outlier_fraction: f64) -> Self {
        let camera = CameraNoise {
            outlier_fraction,
            ..CameraNoise::gaussian(0.01, 1f64.to_radians())
        };
        Self {
            robot: SyntheticRobot::seven_dof(),
            learn: LearnConfig {
                sigma_pos_m: camera.sigma_pos_m,
                sigma_orient_rad: camera.sigma_orient_rad,
                // A pair is wrong when either of its two observations is (about 2p), plus
                // room for the binomial spread over a few tens of samples.
                max_outlier_fraction: (3.0 * outlier_fraction).min(0.6),
                ..LearnConfig::default()
            },
            camera,
            sizes: vec![20, 50, 100],
            runs: 10,
            n_test: 15,
            control_part: None,
            seed: 41,
        }
    }
}

impl LearningSpec {
    /// The same protocol with another kernel (e.g. the thesis's squared exponential).
    #[must_use]
    pub fn with_kernel(mut self, kernel: crate::gp::Kernel) -> Self {
        self.learn.kernel = kernel;
        self
    }
}

/// What a learner is told about noise-free data: a small noise, so the 3σ rule still
/// separates right from wrong models; the regressor's own noise level goes far below it.
fn noise_free_learner() -> LearnConfig {
    LearnConfig {
        sigma_pos_m: 0.005,
        sigma_orient_rad: 0.5f64.to_radians(),
        ..LearnConfig::default()
    }
}

/// One training-set size of a learning curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub n_train: usize,
    /// Share of the runs that found a schema.
    pub learned: f64,
    /// Share of the runs whose structure was right (every edge on exactly the actions between
    /// its parts).
    pub structure_correct: f64,
    /// Mean over the test samples and the schema's parts of the error of `root_from_part`.
    pub pos_error_m: Stat,
    pub orient_error_deg: Stat,
    /// True distance of the controlled part from its target after control with the schema.
    pub control_error_m: Stat,
    /// Mean distance of the observed positions from the true ones (the camera's error).
    pub observation_error_m: Stat,
    pub models_evaluated: Stat,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearningCurve {
    pub robot: String,
    pub points: Vec<CurvePoint>,
}

/// Mean position (m) and orientation (°) error of `schema` against the truth on `actions`,
/// over the schema's parts, relative to its root.
pub fn prediction_error(
    robot: &SyntheticRobot,
    schema: &BodySchema,
    actions: &[Vec<f64>],
) -> (f64, f64) {
    let (mut ep, mut eo, mut n) = (0.0, 0.0, 0usize);
    let r = schema.root();
    for a in actions {
        let truth = robot.root_from_parts(a);
        let Ok(pred) = schema.predict_all(a) else {
            return (f64::INFINITY, f64::INFINITY);
        };
        for p in schema.parts() {
            if p == r {
                continue;
            }
            let t = truth[r].inv_mul(&truth[p]);
            let Some(pr) = pred[p] else { continue };
            ep += (t.translation.vector - pr.translation.vector).norm();
            eo += t.rotation.angle_to(&pr.rotation).to_degrees();
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    (ep / n, eo / n)
}

/// Controls `part` to the true position it has at each of `target_actions` (expressed in the
/// schema's root frame), from the middle of the action ranges; the mean true error (m).
fn control_error(
    robot: &SyntheticRobot,
    schema: &BodySchema,
    part: usize,
    target_actions: &[Vec<f64>],
) -> f64 {
    let mid: Vec<f64> = robot
        .action_limits
        .iter()
        .map(|[lo, hi]| 0.5 * (lo + hi))
        .collect();
    let cfg = ReachConfig::default();
    let r = schema.root();
    let mut sum = 0.0;
    for a in target_actions {
        let truth = robot.root_from_parts(a);
        let target = truth[r].inv_mul(&truth[part]).translation.vector;
        let q = reach(schema, part, target, &mid, &robot.action_limits, &cfg)
            .map_or(mid.clone(), |res| res.action);
        let reached = robot.root_from_parts(&q);
        sum += (reached[r].inv_mul(&reached[part]).translation.vector - target).norm();
    }
    sum / target_actions.len().max(1) as f64
}

fn observation_error(
    robot: &SyntheticRobot,
    camera: &CameraNoise,
    rng: &mut StdRng,
    n: usize,
) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for _ in 0..n {
        let a = robot.random_action(rng);
        let truth = robot.root_from_parts(&a);
        let s = robot.observe(&a, camera, rng);
        for (p, o) in s.observed.iter().enumerate() {
            if let Some(o) = o {
                let t = robot.camera_from_root * truth[p];
                sum += (o.translation.vector - t.translation.vector).norm();
                count += 1;
            }
        }
    }
    sum / count.max(1) as f64
}

/// Learns from `n` babbling samples for every size and run, and tests on independent samples.
pub fn learning_curve(spec: &LearningSpec) -> LearningCurve {
    let points = spec
        .sizes
        .iter()
        .map(|&n| {
            let (mut ok, mut right) = (0usize, 0usize);
            let (mut ep, mut eo, mut ec, mut eobs, mut evals) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for run in 0..spec.runs {
                let mut rng = run_rng(spec.seed, run, n as u64);
                let train = spec.robot.babble(n, &spec.camera, &mut rng);
                let test: Vec<Vec<f64>> = (0..spec.n_test)
                    .map(|_| spec.robot.random_action(&mut rng))
                    .collect();
                eobs.push(observation_error(
                    &spec.robot,
                    &spec.camera,
                    &mut rng,
                    spec.n_test,
                ));
                let Ok(schema) = learn(&train, &spec.learn) else {
                    continue;
                };
                ok += 1;
                if spec.robot.structure_matches(&schema, &spec.camera.occluded) {
                    right += 1;
                }
                let (p, o) = prediction_error(&spec.robot, &schema, &test);
                ep.push(p);
                eo.push(o);
                evals.push(schema.models_evaluated() as f64);
                if let Some(part) = spec.control_part.filter(|&p| schema.contains(p)) {
                    ec.push(control_error(&spec.robot, &schema, part, &test));
                }
            }
            let runs = spec.runs.max(1) as f64;
            CurvePoint {
                n_train: n,
                learned: ok as f64 / runs,
                structure_correct: right as f64 / runs,
                pos_error_m: Stat::of(ep),
                orient_error_deg: Stat::of(eo),
                control_error_m: Stat::of(ec),
                observation_error_m: Stat::of(eobs),
                models_evaluated: Stat::of(evals),
            }
        })
        .collect();
    LearningCurve {
        robot: spec.robot.name.clone(),
        points,
    }
}

/// The failures of Table 3.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// q4 (action 3) stuck at a random angle.
    BlockedJoint,
    /// A different tool in the gripper: the gripper marker (part 7) moves 0.15 m and turns
    /// 60°.
    ToolChange,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecoverySpec {
    pub kind: FaultKind,
    pub runs: usize,
    /// Samples per block; blocks are intact, faulty, intact, faulty.
    pub block_len: usize,
    pub camera: CameraNoise,
    pub adapt: AdaptConfig,
    pub seed: u64,
}

impl RecoverySpec {
    /// The thesis's protocol: 20 runs of 4 × 100 samples on the 10-part arm, starting from the
    /// exact engineered model; visibility 91.9 % (blocked joint) or 79.0 % (tool change);
    /// noise 2 cm / 2°.
    pub fn thesis(kind: FaultKind) -> Self {
        let camera = CameraNoise {
            visibility: match kind {
                FaultKind::BlockedJoint => 0.919,
                FaultKind::ToolChange => 0.790,
            },
            ..CameraNoise::gaussian(0.02, 2f64.to_radians())
        };
        let adapt = AdaptConfig {
            learn: LearnConfig {
                sigma_pos_m: camera.sigma_pos_m,
                sigma_orient_rad: camera.sigma_orient_rad,
                ..LearnConfig::default()
            },
            ..AdaptConfig::default()
        };
        Self {
            kind,
            runs: 20,
            block_len: 100,
            camera,
            adapt,
            seed: 53,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecoveryResult {
    pub kind: FaultKind,
    /// Steps from the first invalid step after the fault first appears (block 2) to the first
    /// valid step that stays valid for a test window.
    pub first_occurrence: Stat,
    /// … after the repair (block 3).
    pub restore: Stat,
    /// … after the fault appears again (block 4).
    pub second_occurrence: Stat,
    /// New models trained before the first fault was repaired in the model.
    pub models_sampled_first: Stat,
    /// Mean position error of the gripper (part 7) predicted by the schema, over the second
    /// half of each block.
    pub gripper_error_m_by_block: Vec<Stat>,
    /// Runs in which some block never regained a valid schema.
    pub unrecovered_runs: usize,
    pub visibility: f64,
}

fn fault_for(kind: FaultKind, rng: &mut StdRng, robot: &SyntheticRobot) -> Fault {
    match kind {
        FaultKind::BlockedJoint => {
            let [lo, hi] = robot.action_limits[3];
            Fault::BlockedJoint {
                action: 3,
                at_rad: rng.random_range(lo..hi),
            }
        }
        FaultKind::ToolChange => Fault::ToolChange {
            part: 7,
            part_from_new: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.15),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 60f64.to_radians()),
            ),
        },
    }
}

/// Table 3.1: blocks of intact and faulty samples fed to an [`Adaptive`] schema started from
/// the exact engineered model.
pub fn recovery(spec: &RecoverySpec) -> RecoveryResult {
    let robot = SyntheticRobot::seven_dof();
    let n_blocks = 4;
    let (mut first, mut restore, mut second, mut sampled) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut by_block: Vec<Vec<f64>> = vec![Vec::new(); n_blocks];
    let mut unrecovered = 0;
    for run in 0..spec.runs {
        let mut rng = run_rng(spec.seed, run, spec.kind as u64);
        let faulty = robot.with_fault(&fault_for(spec.kind, &mut rng, &robot));
        let Ok(mut adaptive) = Adaptive::new(
            robot.n_parts,
            robot.n_actions,
            robot.engineered_schema().ok(),
            spec.adapt.clone(),
        ) else {
            continue;
        };
        let mut spells = vec![0usize; n_blocks];
        let mut recovered = vec![true; n_blocks];
        let mut models = 0usize;
        let settle = spec.adapt.test_window;
        for b in 0..n_blocks {
            let body = if b % 2 == 0 { &robot } else { &faulty };
            let mut valid = Vec::with_capacity(spec.block_len);
            let mut errs = Vec::new();
            for i in 0..spec.block_len {
                let a = robot.random_action(&mut rng);
                let s = body.observe(&a, &spec.camera, &mut rng);
                let Ok(step) = adaptive.push(s) else { continue };
                if b == 1 {
                    models += step
                        .replacements
                        .iter()
                        .filter(|r| !r.from_history)
                        .map(|r| r.models_sampled)
                        .sum::<usize>();
                }
                valid.push(step.valid);
                if i >= spec.block_len / 2
                    && let Some(schema) = adaptive.schema()
                {
                    let truth = body.root_from_parts(&a);
                    if let Ok(p) = schema.predict(&a, 7) {
                        errs.push((truth[7].translation.vector - p.translation.vector).norm());
                    }
                }
            }
            // From the first invalid step to the first valid one that stays valid for a test
            // window (a flag that flickers on and off is not a recovery).
            if let Some(start) = valid.iter().position(|v| !v) {
                let end = (start..valid.len())
                    .find(|&t| valid[t..(t + settle).min(valid.len())].iter().all(|&v| v));
                if let Some(t) = end {
                    spells[b] = t - start;
                } else {
                    spells[b] = valid.len() - start;
                    recovered[b] = false;
                }
            }
            by_block[b].push(Stat::of(errs).mean);
        }
        if recovered.iter().any(|r| !r) {
            unrecovered += 1;
        }
        first.push(spells[1] as f64);
        restore.push(spells[2] as f64);
        second.push(spells[3] as f64);
        sampled.push(models as f64);
    }
    RecoveryResult {
        kind: spec.kind,
        first_occurrence: Stat::of(first),
        restore: Stat::of(restore),
        second_occurrence: Stat::of(second),
        models_sampled_first: Stat::of(sampled),
        gripper_error_m_by_block: by_block.into_iter().map(Stat::of).collect(),
        unrecovered_runs: unrecovered,
        visibility: spec.camera.visibility,
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlSpec {
    pub runs: usize,
    pub waypoints: usize,
    /// Babbling samples of the deformed robot the adaptive schema sees before control.
    pub babble: usize,
    /// Bend of the middle link (rad).
    pub bend_rad: f64,
    pub camera: CameraNoise,
    pub adapt: AdaptConfig,
    pub seed: u64,
}

impl ControlSpec {
    /// Table 3.2: the 4-DOF arm, 30 waypoints, middle link bent 45°, 20 runs, 100 babbling
    /// samples at 1 cm / 1°.
    pub fn thesis() -> Self {
        let camera = CameraNoise::gaussian(0.01, 1f64.to_radians());
        Self {
            runs: 20,
            waypoints: 30,
            babble: 100,
            bend_rad: 45f64.to_radians(),
            adapt: AdaptConfig {
                learn: LearnConfig {
                    sigma_pos_m: camera.sigma_pos_m,
                    sigma_orient_rad: camera.sigma_orient_rad,
                    ..LearnConfig::default()
                },
                ..AdaptConfig::default()
            },
            camera,
            seed: 61,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlResult {
    /// Mean true distance of the gripper from each waypoint, per run.
    pub intact_static: Stat,
    pub deformed_static: Stat,
    pub deformed_adaptive: Stat,
    /// Runs whose adaptive schema was valid when control began.
    pub adaptive_valid_runs: usize,
}

/// Follows `targets` (root-frame positions of part 4) with `schema`; each waypoint starts from
/// the last one's action. The true mean error on `body`, and the actions reached.
fn follow(
    body: &SyntheticRobot,
    schema: &BodySchema,
    targets: &[Vector3<f64>],
) -> (f64, Vec<Vec<f64>>) {
    let cfg = ReachConfig::default();
    let mut q: Vec<f64> = vec![0.0; body.n_actions];
    let mut sum = 0.0;
    let mut reached = Vec::new();
    for t in targets {
        if let Ok(r) = reach(schema, 4, *t, &q, &body.action_limits, &cfg) {
            q = r.action;
        }
        sum += (body.root_from_parts(&q)[4].translation.vector - t).norm();
        reached.push(q.clone());
    }
    (sum / targets.len().max(1) as f64, reached)
}

/// Table 3.2.
pub fn deformed_control(spec: &ControlSpec) -> ControlResult {
    let robot = SyntheticRobot::four_dof();
    let bent = robot.with_fault(&Fault::BentLink {
        part: 3,
        angle_rad: spec.bend_rad,
    });
    let nominal = robot
        .engineered_schema()
        .expect("the 4-DOF arm is a tree rooted at part 0");
    let (mut intact, mut deformed, mut adaptive_err) = (Vec::new(), Vec::new(), Vec::new());
    let mut valid_runs = 0;
    for run in 0..spec.runs {
        let mut rng = run_rng(spec.seed, run, 7);
        // Waypoints inside the inner 70 % of the ranges, so both bodies can reach them.
        let inner = |rng: &mut StdRng| -> Vec<f64> {
            robot
                .action_limits
                .iter()
                .map(|[lo, hi]| 0.7 * rng.random_range(*lo..*hi))
                .collect()
        };
        let waypoint_actions: Vec<Vec<f64>> =
            (0..spec.waypoints).map(|_| inner(&mut rng)).collect();
        let targets_intact: Vec<Vector3<f64>> = waypoint_actions
            .iter()
            .map(|a| robot.root_from_parts(a)[4].translation.vector)
            .collect();
        let targets_bent: Vec<Vector3<f64>> = waypoint_actions
            .iter()
            .map(|a| bent.root_from_parts(a)[4].translation.vector)
            .collect();
        intact.push(follow(&robot, &nominal, &targets_intact).0);
        deformed.push(follow(&bent, &nominal, &targets_bent).0);

        let Ok(mut adaptive) = Adaptive::new(
            robot.n_parts,
            robot.n_actions,
            Some(nominal.clone()),
            spec.adapt.clone(),
        ) else {
            continue;
        };
        let mut last_valid = false;
        for _ in 0..spec.babble {
            let a = bent.random_action(&mut rng);
            if let Ok(step) = adaptive.push(bent.observe(&a, &spec.camera, &mut rng)) {
                last_valid = step.valid;
            }
        }
        valid_runs += usize::from(last_valid);
        let schema = adaptive
            .schema()
            .cloned()
            .unwrap_or_else(|| nominal.clone());
        adaptive_err.push(follow(&bent, &schema, &targets_bent).0);
    }
    ControlResult {
        intact_static: Stat::of(intact),
        deformed_static: Stat::of(deformed),
        deformed_adaptive: Stat::of(adaptive_err),
        adaptive_valid_runs: valid_runs,
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaselineSpec {
    pub robot: SyntheticRobot,
    pub camera: CameraNoise,
    pub learn: LearnConfig,
    pub n_train: usize,
    pub n_test: usize,
    pub runs: usize,
    /// Standard deviation of the errors of the nominal model's offsets (each connection, before
    /// and after its joint).
    pub perturb_pos_m: f64,
    pub perturb_orient_rad: f64,
    pub seed: u64,
}

impl BaselineSpec {
    /// The data of experiment 1 (2-DOF, σ 0.044 m / 5°), nominal off by 2 cm / 3°.
    pub fn two_dof_noisy() -> Self {
        let s = LearningSpec::two_dof_noisy();
        Self {
            robot: s.robot,
            camera: s.camera,
            learn: s.learn,
            n_train: 100,
            n_test: 15,
            runs: 10,
            perturb_pos_m: 0.02,
            perturb_orient_rad: 3f64.to_radians(),
            seed: 71,
        }
    }

    /// Noise-free 2-DOF data.
    pub fn two_dof_noise_free() -> Self {
        let s = LearningSpec::two_dof_noise_free();
        Self {
            camera: s.camera,
            learn: s.learn,
            ..Self::two_dof_noisy()
        }
    }

    /// The data of experiment 2 (10 parts, x4 occluded, noise-free).
    pub fn seven_dof_occluded() -> Self {
        let s = LearningSpec::seven_dof_occluded();
        Self {
            robot: s.robot,
            camera: s.camera,
            learn: s.learn,
            runs: 5,
            ..Self::two_dof_noisy()
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaselineResult {
    pub robot: String,
    /// Mean position error (m) / orientation error (°) of part poses relative to part 0, over
    /// the parts the learned schema models.
    pub nominal_pos_error_m: Stat,
    pub calibrated_pos_error_m: Stat,
    pub learned_pos_error_m: Stat,
    pub nominal_orient_error_deg: Stat,
    pub calibrated_orient_error_deg: Stat,
    pub learned_orient_error_deg: Stat,
}

fn perturbed(
    robot: &SyntheticRobot,
    pos_m: f64,
    orient_rad: f64,
    rng: &mut StdRng,
) -> SyntheticRobot {
    let np = Normal::new(0.0, pos_m.max(0.0)).unwrap();
    let no = Normal::new(0.0, orient_rad.max(0.0)).unwrap();
    let draw = |rng: &mut StdRng| {
        Isometry3::from_parts(
            Translation3::new(np.sample(rng), np.sample(rng), np.sample(rng)),
            UnitQuaternion::from_scaled_axis(Vector3::new(
                no.sample(rng),
                no.sample(rng),
                no.sample(rng),
            )),
        )
    };
    let mut nominal = robot.clone();
    for j in &mut nominal.joints {
        j.joint.parent_from_joint *= draw(rng);
        j.joint_from_child = draw(rng) * j.joint_from_child;
    }
    nominal
}

/// Errors of `predict` (part poses relative to part 0) against the truth.
fn errors_against_truth(
    truth: &SyntheticRobot,
    parts: &[usize],
    actions: &[Vec<f64>],
    predict: impl Fn(&[f64]) -> Option<Vec<Option<Isometry3<f64>>>>,
) -> (f64, f64) {
    let (mut ep, mut eo, mut n) = (0.0, 0.0, 0usize);
    for a in actions {
        let t = truth.root_from_parts(a);
        let Some(pred) = predict(a) else {
            return (f64::INFINITY, f64::INFINITY);
        };
        let Some(p0) = pred[0] else {
            return (f64::INFINITY, f64::INFINITY);
        };
        for &p in parts.iter().filter(|&&p| p != 0) {
            let Some(pp) = pred[p] else { continue };
            let rel = p0.inv_mul(&pp);
            let tr = t[0].inv_mul(&t[p]);
            ep += (rel.translation.vector - tr.translation.vector).norm();
            eo += rel.rotation.angle_to(&tr.rotation).to_degrees();
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    (ep / n, eo / n)
}

/// The classical baseline: a nominal model off by random offsets, calibrated by nonlinear
/// least squares on the same samples the body schema learns from.
pub fn calibration_baseline(spec: &BaselineSpec) -> BaselineResult {
    let mut out: [Vec<f64>; 6] = Default::default();
    for run in 0..spec.runs {
        let mut rng = run_rng(spec.seed, run, 11);
        let nominal = perturbed(
            &spec.robot,
            spec.perturb_pos_m,
            spec.perturb_orient_rad,
            &mut rng,
        );
        let train = spec.robot.babble(spec.n_train, &spec.camera, &mut rng);
        let test: Vec<Vec<f64>> = (0..spec.n_test)
            .map(|_| spec.robot.random_action(&mut rng))
            .collect();
        let Ok(schema) = learn(&train, &spec.learn) else {
            continue;
        };
        let parts = schema.parts();
        if !schema.contains(0) {
            continue;
        }
        let cal_cfg = CalibrationConfig {
            sigma_pos_m: spec.learn.sigma_pos_m,
            sigma_orient_rad: spec.learn.sigma_orient_rad,
            ..CalibrationConfig::default()
        };
        let Ok(cal) = calibrate(&nominal, &train, &cal_cfg) else {
            continue;
        };
        let as_vec = |r: &SyntheticRobot, a: &[f64]| {
            Some(r.root_from_parts(a).into_iter().map(Some).collect())
        };
        let (np, no) = errors_against_truth(&spec.robot, &parts, &test, |a| as_vec(&nominal, a));
        let (cp, co) = errors_against_truth(&spec.robot, &parts, &test, |a| as_vec(&cal.robot, a));
        let (lp, lo) =
            errors_against_truth(&spec.robot, &parts, &test, |a| schema.predict_all(a).ok());
        for (v, x) in out.iter_mut().zip([np, cp, lp, no, co, lo]) {
            v.push(x);
        }
    }
    let [np, cp, lp, no, co, lo] = out;
    BaselineResult {
        robot: spec.robot.name.clone(),
        nominal_pos_error_m: Stat::of(np),
        calibrated_pos_error_m: Stat::of(cp),
        learned_pos_error_m: Stat::of(lp),
        nominal_orient_error_deg: Stat::of(no),
        calibrated_orient_error_deg: Stat::of(co),
        learned_orient_error_deg: Stat::of(lo),
    }
}
