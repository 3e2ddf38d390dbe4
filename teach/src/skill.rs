//! Learning a skill from recordings, the thesis's pipeline end to end (sec. 8.1.1): trim the
//! idle frames, Kalman-smooth the hand's and every object's track, build per recording the
//! object constraints r_i = x_i − x_E (one per object, named like it), the gripper signal and
//! — if every recording has the same joints — the joint constraint, warp all recordings onto
//! a common time base with DDTW, and fit the time-indexed Gaussians. The variances say when
//! the teacher enforced which constraint; [`Skill::relevance`] and [`Skill::tight_phases`]
//! turn them into something a console can print ("mug held tightly from 3.1 s to 6.2 s").
//!
//! One recording says nothing about which constraint matters: with the default
//! across-demonstration estimator it is learned as if shown twice identically (zero spread),
//! and the variance floors ([`SkillConfig::variance_floor_m2`],
//! [`SkillConfig::joint_variance_floor_rad2`], added to every learned variance) make every
//! constraint equally, maximally tight — the reproduction then simply replays it.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::constraints::{
    ConstraintKind, ConstraintModel, ConstraintSpec, SpreadEstimator, TaskModel, fit_constraint,
    fit_task_model,
};
use crate::demonstration::Demonstration;
use crate::dtw::align_demonstrations;
use crate::error::{Result, TeachError, non_negative, positive};
use crate::generate::{Recording, trim_idle};
use crate::kalman::{KalmanConfig, kalman_smooth};
use crate::learn::LearnConfig;
use crate::task::TaskKind;

/// The name of the joint constraint of a [`Skill`].
pub const JOINTS_CONSTRAINT: &str = "joints";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkillConfig {
    /// Smoothing of the hand's and the objects' tracks.
    pub kalman: KalmanConfig,
    /// Alignment and constraint fitting. The signal that is aligned has, per sample, the
    /// object constraints (3 per object), the gripper, the joints, and the hand's position
    /// (3). If `learn.dtw.dim_weights` is `None`, the skill weighs these DDTW channels with
    /// [`SkillConfig::object_dtw_weight`], [`SkillConfig::gripper_dtw_weight`],
    /// [`SkillConfig::joint_dtw_weight`] and [`SkillConfig::hand_dtw_weight`]; otherwise the
    /// given weights must follow that layout.
    pub learn: LearnConfig,
    /// Trim still frames at both ends first ([`trim_idle`] with this speed threshold).
    pub trim_speed_m_s: Option<f64>,
    /// Added to every variance of the object constraints, m² (≈ the tracker's noise).
    pub variance_floor_m2: f64,
    /// Added to every variance of the joint constraint, rad².
    pub joint_variance_floor_rad2: f64,
    /// An object constraint is "tight" where σ = √(mean variance) is below this.
    pub tight_sigma_m: f64,
    /// The joint constraint is "tight" where σ is below this.
    pub tight_sigma_rad: f64,
    /// The default weights align on the hand's motion and the gripper: the slope of an
    /// object constraint of a standing object *is* the hand's (negated), so weighting them
    /// would count the hand once per object; the joints follow from the hand's path. Zero
    /// weights cost nothing in the alignment.
    pub hand_dtw_weight: f64,
    pub object_dtw_weight: f64,
    pub gripper_dtw_weight: f64,
    pub joint_dtw_weight: f64,
}

impl Default for SkillConfig {
    fn default() -> Self {
        Self {
            // The teacher's tracker noise (generate::TeacherConfig default).
            kalman: KalmanConfig {
                measurement_sigma_m: 0.005,
                ..KalmanConfig::default()
            },
            learn: LearnConfig::default(),
            trim_speed_m_s: Some(0.08),
            variance_floor_m2: 0.005 * 0.005,
            joint_variance_floor_rad2: 0.02 * 0.02,
            tight_sigma_m: 0.02,
            tight_sigma_rad: 0.1,
            hand_dtw_weight: 1.0,
            object_dtw_weight: 0.0,
            gripper_dtw_weight: 1.0,
            joint_dtw_weight: 0.1,
        }
    }
}

impl SkillConfig {
    pub fn validate(&self) -> Result<()> {
        self.kalman.validate()?;
        self.learn.validate()?;
        if let Some(v) = self.trim_speed_m_s {
            non_negative("trim_speed_m_s", v)?;
        }
        positive("variance_floor_m2", self.variance_floor_m2)?;
        positive("joint_variance_floor_rad2", self.joint_variance_floor_rad2)?;
        positive("tight_sigma_m", self.tight_sigma_m)?;
        positive("tight_sigma_rad", self.tight_sigma_rad)?;
        non_negative("hand_dtw_weight", self.hand_dtw_weight)?;
        non_negative("object_dtw_weight", self.object_dtw_weight)?;
        non_negative("gripper_dtw_weight", self.gripper_dtw_weight)?;
        non_negative("joint_dtw_weight", self.joint_dtw_weight)
    }
}

/// A learned skill: the constraint model on the common time base (from 0 to `duration_s`,
/// steps of about `dt_s`), the gripper's course, and what the constraints are called.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skill {
    pub task: TaskKind,
    /// One [`ConstraintKind::ObjectRelative`] constraint per object, named like the object,
    /// r = object − hand (metres), in this order, then the [`JOINTS_CONSTRAINT`] if any.
    pub objects: Vec<String>,
    pub model: TaskModel,
    /// 1-D: the gripper signal (0 open .. 1 closed) on the common time base. Its kind is
    /// [`ConstraintKind::Joint`] (an actuator coordinate, not an object).
    pub gripper: ConstraintModel,
    pub duration_s: f64,
    pub dt_s: f64,
    /// The joints of the joint constraint (empty if there is none).
    pub joints: Vec<String>,
    /// The thresholds of [`Skill::relevance`] and [`Skill::tight_phases`].
    pub tight_sigma_m: f64,
    pub tight_sigma_rad: f64,
}

/// Piecewise-linear interpolation of `values` over `time_s` (clamped at the ends).
fn interpolate(time_s: &[f64], values: &[f64], t_s: f64) -> f64 {
    let n = time_s.len();
    if n == 0 {
        return f64::NAN;
    }
    if t_s.is_nan() {
        return f64::NAN;
    }
    if t_s <= time_s[0] {
        return values[0];
    }
    if t_s >= time_s[n - 1] {
        return values[n - 1];
    }
    let hi = time_s.partition_point(|&t| t <= t_s);
    let lo = hi - 1;
    let a = (t_s - time_s[lo]) / (time_s[hi] - time_s[lo]);
    values[lo] * (1.0 - a) + values[hi] * a
}

impl Skill {
    /// The mean gripper signal at `t_s` is at least 0.5.
    pub fn gripper_closed_at(&self, t_s: f64) -> bool {
        let g: Vec<f64> = self.gripper.mean.column(0).iter().copied().collect();
        interpolate(&self.gripper.time_s, &g, t_s) >= 0.5
    }

    /// σ = √(mean over dimensions of the variance) of constraint `name` at `t_s` (metres
    /// for objects, radians for the joints), floors included.
    pub fn sigma_at(&self, name: &str, t_s: f64) -> Option<f64> {
        let c = self.model.constraint(name)?;
        Some(interpolate(&c.time_s, &c.mean_variance(), t_s).sqrt())
    }

    /// Per constraint (model order), how tight it is at `t_s`, in (0, 1]:
    /// `s² / (s² + mean variance)` with s the tight threshold of its kind
    /// ([`Skill::tight_sigma_m`] / [`Skill::tight_sigma_rad`]) — 1 for a perfectly repeated
    /// constraint, ½ at the threshold, → 0 for one the teacher did not care about. The
    /// normalisation makes metres and radians comparable.
    pub fn relevance(&self, t_s: f64) -> Vec<(String, f64)> {
        self.model
            .constraints
            .iter()
            .map(|c| {
                let s = match c.kind {
                    ConstraintKind::ObjectRelative => self.tight_sigma_m,
                    ConstraintKind::Joint => self.tight_sigma_rad,
                };
                let v = interpolate(&c.time_s, &c.mean_variance(), t_s);
                (c.name.clone(), s * s / (s * s + v))
            })
            .collect()
    }

    /// Per object, the time intervals `(from_s, to_s)` (steps of the common time base) in
    /// which its constraint is tight: σ < [`Skill::tight_sigma_m`].
    pub fn tight_phases(&self) -> Vec<(String, Vec<(f64, f64)>)> {
        self.objects
            .iter()
            .filter_map(|name| self.model.constraint(name))
            .map(|c| {
                let tight: Vec<bool> = c
                    .mean_variance()
                    .iter()
                    .map(|v| v.sqrt() < self.tight_sigma_m)
                    .collect();
                let mut phases = Vec::new();
                let mut start = None;
                for (k, &t) in tight.iter().enumerate() {
                    match (t, start) {
                        (true, None) => start = Some(k),
                        (false, Some(s)) => {
                            phases.push((c.time_s[s], c.time_s[k - 1]));
                            start = None;
                        }
                        _ => {}
                    }
                }
                if let Some(s) = start {
                    phases.push((c.time_s[s], c.time_s[tight.len() - 1]));
                }
                (c.name.clone(), phases)
            })
            .collect()
    }
}

/// The smoothed positions of a track, as a demonstration on `time_s`.
fn smoothed(time_s: &[f64], track: &[[f64; 3]], config: &KalmanConfig) -> Result<Demonstration> {
    let flat: Vec<f64> = track.iter().flatten().copied().collect();
    let demo = Demonstration::new(
        time_s.to_vec(),
        DMatrix::from_row_slice(track.len(), 3, &flat),
    )?;
    kalman_smooth(&demo, config)?.positions()
}

/// Learns a skill of `task` from its recordings (module doc). The first recording fixes the
/// objects (it must have every object of the task; others may be added) and the order; the
/// others must have the same objects.
pub fn learn_skill(
    task: TaskKind,
    recordings: &[Recording],
    config: &SkillConfig,
) -> Result<Skill> {
    config.validate()?;
    let first = recordings.first().ok_or(TeachError::TooFew {
        what: "recordings",
        count: 0,
        min: 1,
    })?;
    let objects: Vec<String> = first.objects.iter().map(|(n, _)| n.clone()).collect();
    let listed = |names: &[String]| names.join(", ");
    for needed in task.objects() {
        if !objects.iter().any(|o| o == needed) {
            return Err(TeachError::RecordingMismatch {
                index: 0,
                what: "objects (not a recording of this task?)",
                expected: format!("{} for {task}", task.objects().join(", ")),
                got: listed(&objects),
            });
        }
    }
    for (index, rec) in recordings.iter().enumerate() {
        rec.validate().map_err(|e| TeachError::RecordingMismatch {
            index,
            what: "a valid recording",
            expected: "valid".into(),
            got: e.to_string(),
        })?;
        let mut mine: Vec<String> = rec.objects.iter().map(|(n, _)| n.clone()).collect();
        let mut theirs = objects.clone();
        mine.sort();
        theirs.sort();
        if mine != theirs {
            return Err(TeachError::RecordingMismatch {
                index,
                what: "objects",
                expected: listed(&objects),
                got: listed(
                    &rec.objects
                        .iter()
                        .map(|(n, _)| n.clone())
                        .collect::<Vec<_>>(),
                ),
            });
        }
    }
    let joints: Vec<String> =
        if !first.joints.is_empty() && recordings.iter().all(|r| r.joints == first.joints) {
            first.joints.clone()
        } else {
            Vec::new()
        };
    let p = objects.len();
    let d = joints.len();
    let gripper_col = 3 * p;
    let hand_col = 3 * p + 1 + d;
    let dim = hand_col + 3;

    let mut demos = Vec::with_capacity(recordings.len());
    for rec in recordings {
        let rec = match config.trim_speed_m_s {
            Some(v) => trim_idle(rec, v),
            None => rec.clone(),
        };
        let hand = smoothed(&rec.time_s, &rec.hand_m, &config.kalman)?;
        let mut values = DMatrix::<f64>::zeros(rec.len(), dim);
        for (i, name) in objects.iter().enumerate() {
            // Present: checked above.
            let track = rec.object(name).unwrap_or_default();
            let obj = smoothed(&rec.time_s, track, &config.kalman)?;
            let rel = Demonstration::object_relative(&obj, &hand)?;
            values.columns_mut(3 * i, 3).copy_from(rel.values());
        }
        values.columns_mut(hand_col, 3).copy_from(hand.values());
        for k in 0..rec.len() {
            values[(k, gripper_col)] = rec.gripper[k];
            for j in 0..d {
                values[(k, gripper_col + 1 + j)] = rec.q_rad[k][j];
            }
        }
        demos.push(Demonstration::new(rec.time_s.clone(), values)?);
    }

    let mut dtw = config.learn.dtw.clone();
    if dtw.dim_weights.is_none() {
        let mut w = vec![config.object_dtw_weight; 3 * p];
        w.push(config.gripper_dtw_weight);
        w.extend(std::iter::repeat_n(config.joint_dtw_weight, d));
        w.extend([config.hand_dtw_weight; 3]);
        dtw.dim_weights = Some(w);
    }
    let alignment = align_demonstrations(&demos, config.learn.reference, &dtw)?;
    let mut aligned = alignment.aligned;
    if aligned.len() == 1
        && config.learn.constraints.estimator == SpreadEstimator::AcrossDemonstrations
    {
        aligned.push(aligned[0].clone());
    }
    let mut specs: Vec<ConstraintSpec> = objects
        .iter()
        .enumerate()
        .map(|(i, name)| ConstraintSpec {
            name: name.clone(),
            kind: ConstraintKind::ObjectRelative,
            columns: 3 * i..3 * i + 3,
        })
        .collect();
    if d > 0 {
        specs.push(ConstraintSpec {
            name: JOINTS_CONSTRAINT.into(),
            kind: ConstraintKind::Joint,
            columns: gripper_col + 1..hand_col,
        });
    }
    let mut model = fit_task_model(&aligned, &specs, &config.learn.constraints)?;
    model.demonstrations = recordings.len();
    for c in &mut model.constraints {
        let floor = match c.kind {
            ConstraintKind::ObjectRelative => config.variance_floor_m2,
            ConstraintKind::Joint => config.joint_variance_floor_rad2,
        };
        c.variance.add_scalar_mut(floor);
    }
    let gripper = fit_constraint(
        &aligned,
        &ConstraintSpec {
            name: "gripper".into(),
            kind: ConstraintKind::Joint,
            columns: gripper_col..gripper_col + 1,
        },
        &config.learn.constraints,
    )?;
    let time_s = &model.time_s;
    let duration_s = time_s.last().copied().unwrap_or(0.0);
    let dt_s = duration_s / (time_s.len().max(2) - 1) as f64;
    Ok(Skill {
        task,
        objects,
        model,
        gripper,
        duration_s,
        dt_s,
        joints,
        tight_sigma_m: config.tight_sigma_m,
        tight_sigma_rad: config.tight_sigma_rad,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{TeacherConfig, demonstrate};
    use crate::task::{LayoutRanges, random_layout};

    fn recordings(task: TaskKind, count: u64) -> Vec<Recording> {
        (0..count)
            .map(|i| {
                let layout = random_layout(task, &LayoutRanges::default(), 10 + i);
                demonstrate(task, &layout, &TeacherConfig::default(), 100 + i).unwrap()
            })
            .collect()
    }

    fn times(skill: &Skill) -> &[f64] {
        &skill.model.time_s
    }

    /// First and last step with the gripper closed.
    fn closed_span(skill: &Skill) -> (f64, f64) {
        let closed: Vec<f64> = times(skill)
            .iter()
            .copied()
            .filter(|&t| skill.gripper_closed_at(t))
            .collect();
        (closed[0], *closed.last().unwrap())
    }

    #[test]
    fn pick_place_constraints_tighten_where_the_teacher_enforced_them() {
        let skill = learn_skill(
            TaskKind::PickPlace,
            &recordings(TaskKind::PickPlace, 4),
            &SkillConfig::default(),
        )
        .unwrap();
        assert_eq!(skill.objects, ["table_a", "table_b", "mug"]);
        assert_eq!(skill.joints.len(), 7);
        assert_eq!(skill.model.constraints.len(), 4);
        assert_eq!(skill.model.demonstrations, 4);
        let (grasp, release) = closed_span(&skill);
        let d = skill.duration_s;
        assert!(grasp > 0.2 * d && release < 0.9 * d && release > grasp + 2.0);
        assert!(!skill.gripper_closed_at(0.0) && !skill.gripper_closed_at(d));
        assert!(skill.gripper_closed_at(0.5 * (grasp + release)));
        let mug_grasp = skill.sigma_at("mug", grasp).unwrap();
        let mug_start = skill.sigma_at("mug", 0.0).unwrap();
        let b_release = skill.sigma_at("table_b", release).unwrap();
        let b_start = skill.sigma_at("table_b", 0.0).unwrap();
        eprintln!(
            "mug σ grasp {mug_grasp}, start {mug_start}; table_b σ release {b_release}, start {b_start}"
        );
        assert!(mug_grasp < 0.02, "{mug_grasp}");
        assert!(mug_start > 0.05, "{mug_start}");
        assert!(b_release < 0.02, "{b_release}");
        // While carried the mug stays in the hand.
        assert!(skill.sigma_at("mug", 0.5 * (grasp + release)).unwrap() < 0.02);
        let phases = skill.tight_phases();
        let mug = &phases.iter().find(|(n, _)| n == "mug").unwrap().1;
        assert!(
            mug.iter()
                .any(|&(a, b)| a <= grasp + 0.1 && b >= release - 0.1),
            "{mug:?}"
        );
        let rel = skill.relevance(grasp);
        let mug_rel = rel.iter().find(|(n, _)| n == "mug").unwrap().1;
        assert!(mug_rel > 0.5 && skill.relevance(0.0)[2].1 < 0.2, "{rel:?}");
    }

    #[test]
    fn one_demonstration_learns_with_the_floor() {
        let recs = recordings(TaskKind::PickPlace, 1);
        let config = SkillConfig::default();
        let skill = learn_skill(TaskKind::PickPlace, &recs, &config).unwrap();
        assert_eq!(skill.model.demonstrations, 1);
        for c in &skill.model.constraints {
            let floor = if c.kind == ConstraintKind::Joint {
                config.joint_variance_floor_rad2
            } else {
                config.variance_floor_m2
            };
            assert!(c.variance.iter().all(|&v| (v - floor).abs() < 1e-15));
        }
        let (grasp, release) = closed_span(&skill);
        assert!(release > grasp + 2.0);
        // The learned mean replays the one demonstration: the hand at the mug at grasp.
        let mug = skill.model.constraint("mug").unwrap();
        let k = times(&skill).partition_point(|&t| t < grasp);
        let r = mug.mean.row(k);
        assert!(r.norm() < 0.02, "{r}");
    }

    #[test]
    fn wipe_markers_are_tight_during_the_strokes() {
        let skill = learn_skill(
            TaskKind::Wipe,
            &recordings(TaskKind::Wipe, 4),
            &SkillConfig::default(),
        )
        .unwrap();
        assert!(skill.gripper.mean.iter().all(|&g| g == 0.0));
        // On the board: the hand is in the markers' plane (relative x ≈ 0).
        let m1 = skill.model.constraint("marker_1").unwrap();
        let on: Vec<f64> = (0..m1.time_s.len())
            .filter(|&k| m1.mean[(k, 0)].abs() < 0.01)
            .map(|k| m1.time_s[k])
            .collect();
        assert!(
            on.len() as f64 * skill.dt_s > 4.0,
            "{} s on the board",
            on.len() as f64 * skill.dt_s
        );
        for &t in &on {
            let tightest = crate::task::MARKERS
                .iter()
                .map(|m| skill.sigma_at(m, t).unwrap())
                .fold(f64::INFINITY, f64::min);
            assert!(tightest < 0.02, "σ {tightest} at {t} s");
        }
        // Before the teacher reaches the board (rest positions vary by ±10 cm, the board by
        // ±4 cm) the markers are loose.
        for m in crate::task::MARKERS {
            let s = skill.sigma_at(m, 0.0).unwrap();
            assert!(s > 0.03, "{m}: σ {s} at the start");
        }
    }

    /// The teacher's own demonstrations score as the metrics expect: the mug ends on
    /// table_b, the strokes cover the area with a sponge as wide as the stroke spacing.
    #[test]
    fn demonstrations_score_well_and_skills_serialize() {
        let recs = recordings(TaskKind::PickPlace, 2);
        for (i, rec) in recs.iter().enumerate() {
            let layout =
                random_layout(TaskKind::PickPlace, &LayoutRanges::default(), 10 + i as u64);
            let mug = *rec.object("mug").unwrap().last().unwrap();
            // Placement jitter ±1 cm per axis plus 5 mm tracking noise.
            let e = crate::task::placement_error_m(&layout, mug);
            assert!(e < 0.03, "{e}");
        }
        let layout = random_layout(TaskKind::Wipe, &LayoutRanges::default(), 10);
        let rec = &recordings(TaskKind::Wipe, 1)[0];
        let truth = demonstrate(
            TaskKind::Wipe,
            &layout,
            &TeacherConfig {
                position_noise_m: 0.0,
                ..TeacherConfig::default()
            },
            100,
        )
        .unwrap();
        for (r, want) in [(0.04, 0.6), (0.08, 0.95)] {
            let c = crate::task::wipe_coverage(&layout, &truth.hand_m, r, 0.01);
            eprintln!("sponge {r} m: {c:?}");
            assert!(c.fraction > want && c.outside_max_m == 0.0, "{c:?}");
            assert!(c.contact_fraction > 0.3, "{c:?}");
        }
        let skill = learn_skill(TaskKind::PickPlace, &recs, &SkillConfig::default()).unwrap();
        let json = serde_json::to_string(&skill).unwrap();
        assert_eq!(serde_json::from_str::<Skill>(&json).unwrap(), skill);
        let json = serde_json::to_string(rec).unwrap();
        assert_eq!(&serde_json::from_str::<Recording>(&json).unwrap(), rec);
    }

    #[test]
    fn errors_are_clear() {
        let config = SkillConfig::default();
        let err = learn_skill(TaskKind::Wipe, &[], &config).unwrap_err();
        assert!(err.to_string().contains("recordings"), "{err}");
        let mut recs = recordings(TaskKind::PickPlace, 2);
        let err = learn_skill(TaskKind::Wipe, &recs, &config).unwrap_err();
        assert!(err.to_string().contains("marker_1"), "{err}");
        recs.push(recordings(TaskKind::Wipe, 1).remove(0));
        let err = learn_skill(TaskKind::PickPlace, &recs, &config).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("recording 2") && text.contains("marker_1"),
            "{text}"
        );
        // Joints differ: learned without the joint constraint.
        let mut recs = recordings(TaskKind::PickPlace, 2);
        recs[1].joints.clear();
        recs[1].q_rad.clear();
        let skill = learn_skill(TaskKind::PickPlace, &recs, &config).unwrap();
        assert!(skill.joints.is_empty() && skill.model.constraint("joints").is_none());
    }
}
