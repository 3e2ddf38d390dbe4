//! What a calibration session reports (CONTRACT.md): the learned structure and whether it
//! is the robot's, how many samples it took, how well the learned body schema predicts and
//! controls the arm compared with the camera's own noise, each fault's recovery, the
//! diagnostics, and the error curve over the samples. With several trials the top-level
//! numbers are the first trial's and `summary` gives means and deviations over all.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::table::{Column, ReportTable};

/// One edge of the learned kinematic tree: which parts it relates through which joints.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SchemaEdge {
    pub parent: String,
    pub child: String,
    /// The joints (action signals) the local model depends on.
    pub actions: Vec<String>,
    /// The local model's quality q(M) (eq. 3.11).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quality: Option<f64>,
    /// How the model was made: `learned` or `engineered`.
    pub model: String,
    /// RMS position and orientation residuals of the model on the recent samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_deg: Option<f64>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct Structure {
    pub edges: Vec<SchemaEdge>,
    /// Every edge relates its parts through exactly the joints between them.
    pub correct: bool,
}

/// The body schema as learned so far (`GetModels` of a calibration session).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct BodySchemaModel {
    pub robot: String,
    pub arm: String,
    /// Samples learned from.
    pub samples: u32,
    /// Whether every edge passes its validity test on the recent samples.
    pub valid: bool,
    pub edges: Vec<SchemaEdge>,
    /// The end part's latest prediction error (before that sample was learned).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction_error_m: Option<f64>,
    /// The faults injected so far and what the learner flagged last.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub flagged: Vec<String>,
}

impl BodySchemaModel {
    pub fn table(models: &[&BodySchemaModel]) -> ReportTable {
        let mut t = ReportTable::new(
            "body schemas".to_owned(),
            vec![
                Column::text("robot"),
                Column::text("arm"),
                Column::number("samples", "n"),
                Column::text("valid"),
                Column::text("edges"),
            ],
        );
        for m in models {
            t.push_row(vec![
                m.robot.clone(),
                m.arm.clone(),
                m.samples.to_string(),
                if m.valid { "yes" } else { "no" }.into(),
                m.edges
                    .iter()
                    .map(|e| format!("{}->{}[{}]", e.parent, e.child, e.actions.join(",")))
                    .collect::<Vec<_>>()
                    .join(" "),
            ]);
        }
        t
    }
}

/// One fault (or its undoing) and how the body schema came back.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Recovery {
    /// As scheduled: `blocked_joint:4@100`.
    pub fault: String,
    pub at_sample: u32,
    /// Samples from the change until the body schema, having been found invalid or had a
    /// model replaced or recalled since, was valid again (0: answered on the sample of the
    /// change); `None`: not in this run (never noticed, or never repaired).
    pub samples_to_recover: Option<u32>,
    /// Local models tried before it was.
    pub models_sampled: u32,
    /// Whether an earlier model came back from the history.
    pub recalled: bool,
    /// Why the mismatch was flagged (which edge, its error against 3σ).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub flagged: Vec<String>,
}

/// What today's calibration tools leave people guessing.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct CalibrationDiagnostics {
    /// Parts the camera never saw (occluded or out of view): not in the tree.
    pub never_observed: Vec<String>,
    /// How often each part was seen, as a share of the samples.
    pub visibility: Vec<(String, f64)>,
    /// Models with too few samples or too narrow a spread of their actions to be trusted.
    pub under_constrained: Vec<String>,
    /// Notes in words (why no spanning tree, which edge failed its test).
    pub notes: Vec<String>,
}

/// The error after each sample, for plots.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct CurvePoint {
    pub sample: u32,
    /// The end part's predicted pose against the truth, before this sample was learned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction_error_m: Option<f64>,
    pub valid: bool,
    pub structure_correct: bool,
}

/// One run of babbling, learning and testing.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct CalibrationTrial {
    pub seed: u64,
    pub structure: Structure,
    pub samples: u32,
    /// The first sample count from which the structure stayed correct until the first
    /// fault (or the end); `None`: never.
    pub samples_to_structure: Option<u32>,
    /// The camera's mean position error on this run's observations (outliers left out).
    pub observation_noise_m: f64,
    /// Mean error of the learned model's end-part prediction on fresh actions.
    pub prediction_error_m: Option<f64>,
    pub prediction_error_deg: Option<f64>,
    /// Mean distance of the end part from targets reached with the learned model.
    pub control_error_m: Option<f64>,
    /// The nominal model's prediction error on the same test actions, for comparison.
    pub nominal_prediction_error_m: Option<f64>,
    pub recoveries: Vec<Recovery>,
    pub diagnostics: CalibrationDiagnostics,
    pub curve: Vec<CurvePoint>,
    /// Wall time spent learning, seconds.
    pub learning_s: f64,
    /// The control loop on the simulation thread: its period (1 ms, or the physics step
    /// when that is coarser), periods run per wall second (physics included), and the
    /// controller's own cost per period (µs).
    #[serde(default)]
    pub control_period_s: f64,
    #[serde(default)]
    pub control_rate_hz: Option<f64>,
    #[serde(default)]
    pub controller_us: Option<f64>,
}

/// Mean and standard deviation over trials.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Stat {
    pub mean: f64,
    pub std: f64,
    pub n: usize,
}

impl Stat {
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Stat> {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        Some(Stat {
            mean,
            std: var.sqrt(),
            n,
        })
    }
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct CalibrationSummary {
    pub trials: usize,
    pub structure_correct: usize,
    pub samples_to_structure: Option<Stat>,
    pub prediction_error_m: Option<Stat>,
    pub prediction_error_deg: Option<Stat>,
    pub control_error_m: Option<Stat>,
    /// Per scheduled fault, in order: samples to recover over the trials that recovered.
    pub samples_to_recover: Vec<(String, Option<Stat>)>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct CalibrationReport {
    pub robot: String,
    pub arm: String,
    /// The body parts (markers) from the base, and the action signals (joints).
    pub parts: Vec<String>,
    pub joints: Vec<String>,
    /// `scratch` or `nominal`.
    pub start: String,
    pub structure: Structure,
    pub samples: u32,
    pub samples_to_structure: Option<u32>,
    pub observation_noise_m: f64,
    pub prediction_error_m: Option<f64>,
    pub prediction_error_deg: Option<f64>,
    pub control_error_m: Option<f64>,
    pub recoveries: Vec<Recovery>,
    pub diagnostics: CalibrationDiagnostics,
    pub trials: Vec<CalibrationTrial>,
    pub summary: CalibrationSummary,
}

fn mm(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{:.1}", v * 1e3))
}

fn stat_mm(s: Option<Stat>) -> String {
    s.map_or_else(
        || "-".into(),
        |s| format!("{:.1} ± {:.1}", s.mean * 1e3, s.std * 1e3),
    )
}

impl CalibrationReport {
    pub fn new(
        robot: &str,
        arm: &str,
        parts: Vec<String>,
        joints: Vec<String>,
        start: &str,
        trials: Vec<CalibrationTrial>,
    ) -> CalibrationReport {
        let first = trials.first().cloned().unwrap_or_default();
        let summary = summarise(&trials);
        CalibrationReport {
            robot: robot.to_owned(),
            arm: arm.to_owned(),
            parts,
            joints,
            start: start.to_owned(),
            structure: first.structure,
            samples: first.samples,
            samples_to_structure: first.samples_to_structure,
            observation_noise_m: first.observation_noise_m,
            prediction_error_m: first.prediction_error_m,
            prediction_error_deg: first.prediction_error_deg,
            control_error_m: first.control_error_m,
            recoveries: first.recoveries,
            diagnostics: first.diagnostics,
            trials,
            summary,
        }
    }

    pub fn headline(&self) -> String {
        let s = &self.summary;
        format!(
            "{}/{} structures right for {} {}, prediction error {} mm (camera {:.1} mm)",
            s.structure_correct,
            s.trials,
            self.robot,
            self.arm,
            stat_mm(s.prediction_error_m),
            self.observation_noise_m * 1e3
        )
    }

    pub fn tables(&self) -> Vec<ReportTable> {
        let mut out = Vec::new();
        let mut runs = ReportTable::new(
            format!(
                "calibration: {} {} from {} ({} parts, {} joints)",
                self.robot,
                self.arm,
                self.start,
                self.parts.len(),
                self.joints.len()
            ),
            vec![
                Column::text("seed"),
                Column::text("structure"),
                Column::number("samples_to_structure", "n"),
                Column::number("prediction", "mm"),
                Column::number("prediction", "deg"),
                Column::number("control", "mm"),
                Column::number("camera", "mm"),
                Column::number("nominal", "mm"),
            ],
        );
        for t in &self.trials {
            runs.push_row(vec![
                t.seed.to_string(),
                if t.structure.correct {
                    "right"
                } else {
                    "wrong"
                }
                .into(),
                t.samples_to_structure
                    .map_or_else(|| "-".into(), |n| n.to_string()),
                mm(t.prediction_error_m),
                t.prediction_error_deg
                    .map_or_else(|| "-".into(), |v| format!("{v:.2}")),
                mm(t.control_error_m),
                format!("{:.1}", t.observation_noise_m * 1e3),
                mm(t.nominal_prediction_error_m),
            ]);
        }
        let s = &self.summary;
        if s.trials > 1 {
            runs.notes.push(format!(
                "over {} trials: structure right {}/{}, prediction {} mm, control {} mm",
                s.trials,
                s.structure_correct,
                s.trials,
                stat_mm(s.prediction_error_m),
                stat_mm(s.control_error_m)
            ));
        }
        out.push(runs);

        let mut edges = ReportTable::new(
            "body schema (first trial)".to_owned(),
            vec![
                Column::text("parent"),
                Column::text("child"),
                Column::text("actions"),
                Column::text("model"),
                Column::number("residual", "mm"),
                Column::number("residual", "deg"),
                Column::number("quality", "nats"),
            ],
        );
        for e in &self.structure.edges {
            edges.push_row(vec![
                e.parent.clone(),
                e.child.clone(),
                if e.actions.is_empty() {
                    "(rigid)".into()
                } else {
                    e.actions.join(" ")
                },
                e.model.clone(),
                mm(e.residual_m),
                e.residual_deg
                    .map_or_else(|| "-".into(), |v| format!("{v:.2}")),
                e.quality.map_or_else(|| "-".into(), |v| format!("{v:.1}")),
            ]);
        }
        let d = &self.diagnostics;
        if !d.never_observed.is_empty() {
            edges.notes.push(format!(
                "never observed: {} (bridged by models over more joints)",
                d.never_observed.join(", ")
            ));
        }
        for u in &d.under_constrained {
            edges.notes.push(format!("under-constrained: {u}"));
        }
        for n in &d.notes {
            edges.notes.push(n.clone());
        }
        out.push(edges);

        if !self.recoveries.is_empty() {
            let mut rec = ReportTable::new(
                "faults (first trial)".to_owned(),
                vec![
                    Column::text("fault"),
                    Column::number("at", "sample"),
                    Column::number("recovered_after", "samples"),
                    Column::number("models_sampled", "n"),
                    Column::text("recalled"),
                    Column::text("flagged"),
                ],
            );
            for r in &self.recoveries {
                rec.push_row(vec![
                    r.fault.clone(),
                    r.at_sample.to_string(),
                    r.samples_to_recover
                        .map_or_else(|| "never".into(), |n| n.to_string()),
                    r.models_sampled.to_string(),
                    if r.recalled { "yes" } else { "no" }.into(),
                    r.flagged.join("; "),
                ]);
            }
            for (fault, st) in &s.samples_to_recover {
                if s.trials > 1 {
                    let mut line = format!("{fault}: ");
                    match st {
                        Some(st) => {
                            let _ = write!(
                                line,
                                "{:.2} ± {:.2} samples over {} trials",
                                st.mean, st.std, st.n
                            );
                        }
                        None => line.push_str("never recovered"),
                    }
                    rec.notes.push(line);
                }
            }
            out.push(rec);
        }
        out
    }
}

fn summarise(trials: &[CalibrationTrial]) -> CalibrationSummary {
    let faults: Vec<String> = trials
        .first()
        .map(|t| t.recoveries.iter().map(|r| r.fault.clone()).collect())
        .unwrap_or_default();
    CalibrationSummary {
        trials: trials.len(),
        structure_correct: trials.iter().filter(|t| t.structure.correct).count(),
        samples_to_structure: Stat::of(
            trials
                .iter()
                .filter_map(|t| t.samples_to_structure.map(f64::from)),
        ),
        prediction_error_m: Stat::of(trials.iter().filter_map(|t| t.prediction_error_m)),
        prediction_error_deg: Stat::of(trials.iter().filter_map(|t| t.prediction_error_deg)),
        control_error_m: Stat::of(trials.iter().filter_map(|t| t.control_error_m)),
        samples_to_recover: faults
            .iter()
            .enumerate()
            .map(|(k, f)| {
                (
                    f.clone(),
                    Stat::of(trials.iter().filter_map(|t| {
                        t.recoveries
                            .get(k)
                            .and_then(|r| r.samples_to_recover.map(f64::from))
                    })),
                )
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_and_first_trial_fields() {
        let st = Stat::of([1.0, 3.0]).unwrap();
        assert_eq!((st.mean, st.std, st.n), (2.0, 1.0, 2));
        assert!(Stat::of([f64::NAN]).is_none());
        let t = |seed, correct, n| CalibrationTrial {
            seed,
            structure: Structure {
                edges: vec![],
                correct,
            },
            samples_to_structure: Some(n),
            prediction_error_m: Some(0.01 * f64::from(n)),
            ..CalibrationTrial::default()
        };
        let r = CalibrationReport::new(
            "zora",
            "arm",
            vec!["base_link".into()],
            vec!["arm_1".into()],
            "scratch",
            vec![t(0, true, 10), t(1, false, 20)],
        );
        assert_eq!(r.samples_to_structure, Some(10));
        assert_eq!(r.summary.structure_correct, 1);
        assert_eq!(r.summary.samples_to_structure.unwrap().mean, 15.0);
        let json = serde_json::to_value(&r).unwrap();
        for key in [
            "robot",
            "structure",
            "samples",
            "samples_to_structure",
            "observation_noise_m",
            "prediction_error_m",
            "prediction_error_deg",
            "control_error_m",
            "recoveries",
        ] {
            assert!(json.get(key).is_some(), "{key} missing");
        }
        assert!(r.headline().contains("1/2 structures right"));
        assert_eq!(r.tables().len(), 2);
    }
}
