//! What a door session reports (per trial and object: opened or not, how far, the model it
//! learned and how close that is to the true joint, why it failed) and what it models live
//! (the current articulation model of the object being opened), with the tables people read
//! them in.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::table::{Column, ReportTable};

/// A revolute object counts as opened beyond this angle, a prismatic one beyond this
/// distance (the thesis's criteria, sec. 4.4.2).
pub const SUCCESS_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;
pub const SUCCESS_M: f64 = 0.3;

/// Why a trial did not open its object.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DoorFailure {
    /// No base placement let the arm's own model reach the perceived handle.
    Unreachable,
    /// The hook never caught the handle: pulling moved nothing.
    HookMissed,
    /// The gripper closed on nothing.
    GraspMissed,
    /// The hand came off the handle while pulling.
    Slipped,
    /// The mechanism stopped moving before it was open far enough.
    Stalled,
    /// The wrist force passed the limit before it was open far enough.
    ForceLimit,
    /// The tool was on the handle, but the pulling moved nothing: the mechanism is locked or
    /// not articulated at all.
    Immovable,
    /// The period budget ran out.
    Timeout,
}

impl DoorFailure {
    pub fn as_str(self) -> &'static str {
        match self {
            DoorFailure::Unreachable => "unreachable",
            DoorFailure::HookMissed => "hook_missed",
            DoorFailure::GraspMissed => "grasp_missed",
            DoorFailure::Slipped => "slipped",
            DoorFailure::Stalled => "stalled",
            DoorFailure::ForceLimit => "force_limit",
            DoorFailure::Immovable => "immovable",
            DoorFailure::Timeout => "timeout",
        }
    }
}

/// How a trial's pulling ended (success or not is decided by the opening).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DoorEnd {
    /// The learned model says the object is open as far as asked.
    Opened,
    Stalled,
    ForceLimit,
    Slipped,
    Timeout,
}

/// One object of one trial (CONTRACT.md `run door` JSON). The default is a trial that has
/// not been scored yet: nothing opened, no model, no failure.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct DoorTrial {
    pub object: String,
    pub seed: u64,
    pub success: bool,
    /// How far the object really opened (its joint), `opened_unit`.
    pub opened: f64,
    pub opened_unit: String,
    /// `opened` over the joint's range.
    pub opened_fraction: f64,
    /// The learned model's name (`rigid`, `prismatic`, `revolute`, `gp`), if any was learned.
    pub model: Option<String>,
    pub radius_error_m: Option<f64>,
    pub axis_error_deg: Option<f64>,
    /// Mean distance of the hand's true trajectory to the learned model.
    pub model_error_m: Option<f64>,
    /// Simulated time from the start of the approach to the end of the pulling.
    pub duration_s: f64,
    pub failure: Option<DoorFailure>,
    /// The arm that operated it.
    pub arm: Option<String>,
    /// End-effector samples of the trajectory the model was learned from.
    pub samples: usize,
    /// Equilibrium point updates while pulling.
    pub periods: usize,
    /// The learned model came from a prior (an earlier opening) merged with this track.
    pub used_prior: bool,
    /// Peak force on the hand while pulling, newtons (the wrist sensor's, or the arm's
    /// deflection times its stiffness where there is none).
    pub peak_force_n: f64,
    /// How the pulling ended.
    pub end: Option<DoorEnd>,
    /// Today's simulation benchmarks' criteria: opened to at least 90 % of the joint's
    /// range (RoboCasa's doors), and a hinge turned beyond 0.3 rad (robosuite's Door; `null`
    /// for a slide).
    /// Ways onto the handle tried: a hook the robot sees off the bar after the touch backs
    /// out and tries the next (at most three).
    #[serde(default)]
    pub attempts: usize,
    #[serde(default)]
    pub success_range_90: bool,
    #[serde(default)]
    pub success_hinge_0_3_rad: Option<bool>,
    /// Wall-clock cost of the model's re-fits while pulling: median and worst, milliseconds.
    #[serde(default)]
    pub refit_ms_median: f64,
    #[serde(default)]
    pub refit_ms_max: f64,
    /// Equilibrium point updates per wall-clock second while pulling (refits included).
    #[serde(default)]
    pub control_hz: f64,
    /// Simulated over wall-clock time of the whole trial.
    #[serde(default)]
    pub real_time_factor: f64,
    /// The generated mechanism of a procedural scene (`procedural-<seed>`): its kind and
    /// every drawn parameter, so a failure can be told from the mechanism it met.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mechanism: Option<serde_json::Value>,
}

/// Fig. 4.15 measured on this session's own trajectories (leave-one-out): the error of the
/// model learned from the first part of a trajectory on the rest of it, with and without
/// the priors learned from the other trajectories.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PriorBenefit {
    pub observed_fraction: f64,
    pub runs: usize,
    pub error_no_prior_m: f64,
    pub error_prior_m: f64,
    pub improvement: f64,
}

/// The door session's result (`"kind": "door"`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DoorReport {
    pub robot: String,
    pub scene: String,
    pub trials: Vec<DoorTrial>,
    pub success_rate: f64,
    /// Trajectories of earlier door sessions that the priors were learned from.
    pub prior_tracks: usize,
    /// With three or more trajectories: prediction with and without priors.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub prior_benefit: Vec<PriorBenefit>,
}

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.filter(|x| x.is_finite())
        .map_or_else(|| "-".into(), |x| format!("{:.*}", digits, x * scale))
}

impl DoorTrial {
    /// The opening as read: degrees for a revolute joint, centimetres for a prismatic one.
    fn opening_text(&self) -> String {
        if self.opened_unit == "rad" {
            format!("{:.0}°", self.opened.to_degrees())
        } else {
            format!("{:.1} cm", self.opened * 100.0)
        }
    }
}

impl DoorReport {
    pub fn new(
        robot: &str,
        scene: &str,
        trials: Vec<DoorTrial>,
        prior_tracks: usize,
        prior_benefit: Vec<PriorBenefit>,
    ) -> DoorReport {
        let ok = trials.iter().filter(|t| t.success).count();
        DoorReport {
            robot: robot.to_owned(),
            scene: scene.to_owned(),
            success_rate: if trials.is_empty() {
                0.0
            } else {
                ok as f64 / trials.len() as f64
            },
            trials,
            prior_tracks,
            prior_benefit,
        }
    }

    pub fn headline(&self) -> String {
        let ok = self.trials.iter().filter(|t| t.success).count();
        format!(
            "{ok}/{} opened ({:.0} %) by {} in {}",
            self.trials.len(),
            self.success_rate * 100.0,
            self.robot,
            self.scene
        )
    }

    /// One row per trial: object, seed, opened, model, radius and axis errors, model error,
    /// failure; then the priors' benefit when measured.
    pub fn tables(&self) -> Vec<ReportTable> {
        let mut t = ReportTable::new(
            format!("door: {} in {}", self.robot, self.scene),
            vec![
                Column::text("object"),
                Column::text("opened"),
                Column::text("ok"),
                Column::text("model"),
                Column::number("radius_err", "mm"),
                Column::number("axis_err", "deg"),
                Column::number("model_err", "mm"),
                Column::number("force", "N"),
                Column::number("seed", "#"),
                Column::text("failure"),
            ],
        );
        for r in &self.trials {
            t.push_row(vec![
                r.object.clone(),
                r.opening_text(),
                if r.success { "yes" } else { "no" }.into(),
                match (&r.model, r.used_prior) {
                    (Some(m), true) => format!("{m}*"),
                    (Some(m), false) => m.clone(),
                    (None, _) => "-".into(),
                },
                opt(r.radius_error_m, 1e3, 1),
                opt(r.axis_error_deg, 1.0, 1),
                opt(r.model_error_m, 1e3, 1),
                format!("{:.0}", r.peak_force_n),
                r.seed.to_string(),
                r.failure.map_or("", DoorFailure::as_str).to_owned(),
            ]);
        }
        let ok = self.trials.iter().filter(|t| t.success).count();
        t.notes.push(format!(
            "{ok}/{} opened (success: > {:.0}° or > {:.0} cm)",
            self.trials.len(),
            SUCCESS_RAD.to_degrees(),
            SUCCESS_M * 100.0
        ));
        if !self.trials.is_empty() {
            let n = self.trials.len();
            let range_90 = self.trials.iter().filter(|t| t.success_range_90).count();
            let hinges: Vec<bool> = self
                .trials
                .iter()
                .filter_map(|t| t.success_hinge_0_3_rad)
                .collect();
            t.notes.push(format!(
                "{range_90}/{n} opened to >= 90 % of their range; {}/{} hinges beyond 0.3 rad",
                hinges.iter().filter(|h| **h).count(),
                hinges.len()
            ));
            let median = |mut v: Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v.get(v.len() / 2).copied().unwrap_or(0.0)
            };
            let worst = self
                .trials
                .iter()
                .map(|t| t.refit_ms_max)
                .fold(0.0, f64::max);
            t.notes.push(format!(
                "refit {:.1} ms median (worst {worst:.1} ms), control {:.0} Hz, {:.1}x real time (medians over trials)",
                median(self.trials.iter().map(|t| t.refit_ms_median).collect()),
                median(self.trials.iter().map(|t| t.control_hz).collect()),
                median(self.trials.iter().map(|t| t.real_time_factor).collect()),
            ));
        }
        if self.trials.iter().any(|t| t.used_prior) {
            t.notes
                .push("* the model merged with a prior learned from earlier openings".into());
        }
        let mut tables = vec![t];
        if !self.prior_benefit.is_empty() {
            let mut p = ReportTable::new(
                "prediction of the rest of a trajectory, with and without priors",
                vec![
                    Column::number("observed", "%"),
                    Column::number("runs", "#"),
                    Column::number("no_prior", "mm"),
                    Column::number("prior", "mm"),
                    Column::number("ratio", "x"),
                ],
            );
            for b in &self.prior_benefit {
                p.push_row(vec![
                    format!("{:.0}", b.observed_fraction * 100.0),
                    b.runs.to_string(),
                    format!("{:.1}", b.error_no_prior_m * 1e3),
                    format!("{:.1}", b.error_prior_m * 1e3),
                    format!("{:.1}", b.improvement),
                ]);
            }
            let _ = write!(
                p.title,
                " ({} trajectories, leave-one-out)",
                self.trials.iter().filter(|t| t.samples > 0).count()
            );
            tables.push(p);
        }
        tables
    }
}

/// The object being opened, as learned so far (`GET /api/v1/sessions/{id}/models`): the
/// current model in the `fit` JSON shape of CONTRACT.md, the opening, the force, the phase.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ArticulationModel {
    pub object: String,
    /// `approach`, `hooking`, `pulling`, `done`.
    pub phase: String,
    /// The `fit` JSON (world frame) of the trajectory so far; absent before the first fit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<serde_json::Value>,
    /// The model that drives the arm (the fit's own selection, or a prior's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub driving_model: Option<String>,
    pub used_prior: bool,
    /// The opening the learned model says so far (its configuration range), radians or metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opening_estimate: Option<f64>,
    pub samples: usize,
    pub force_n: f64,
}

impl ArticulationModel {
    pub fn table(models: &[&ArticulationModel]) -> ReportTable {
        let mut t = ReportTable::new(
            "articulation models",
            vec![
                Column::text("object"),
                Column::text("phase"),
                Column::text("model"),
                Column::number("opening", "q"),
                Column::number("samples", "#"),
                Column::number("force", "N"),
                Column::text("bic"),
            ],
        );
        for m in models {
            let bics = m
                .fit
                .as_ref()
                .and_then(|f| f["candidates"].as_array().cloned())
                .unwrap_or_default()
                .iter()
                .filter_map(|c| {
                    Some(format!(
                        "{} {:.0}",
                        c["model"].as_str()?,
                        c["bic"].as_f64()?
                    ))
                })
                .collect::<Vec<_>>()
                .join(", ");
            t.push_row(vec![
                m.object.clone(),
                m.phase.clone(),
                match (&m.driving_model, m.used_prior) {
                    (Some(d), true) => format!("{d}*"),
                    (Some(d), false) => d.clone(),
                    (None, _) => "-".into(),
                },
                opt(m.opening_estimate, 1.0, 2),
                m.samples.to_string(),
                format!("{:.1}", m.force_n),
                bics,
            ]);
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(object: &str, success: bool) -> DoorTrial {
        DoorTrial {
            object: object.into(),
            seed: 3,
            success,
            opened: if success { 1.3 } else { 0.05 },
            opened_unit: "rad".into(),
            opened_fraction: 0.65,
            model: Some("revolute".into()),
            radius_error_m: Some(0.012),
            axis_error_deg: Some(2.5),
            model_error_m: Some(0.004),
            duration_s: 21.0,
            failure: (!success).then_some(DoorFailure::HookMissed),
            arm: Some("r_arm".into()),
            samples: 80,
            periods: 60,
            peak_force_n: 14.0,
            end: Some(DoorEnd::Opened),
            success_hinge_0_3_rad: Some(true),
            refit_ms_median: 3.0,
            refit_ms_max: 9.0,
            control_hz: 180.0,
            real_time_factor: 12.0,
            ..DoorTrial::default()
        }
    }

    #[test]
    fn json_has_the_contract_keys_and_failures_by_name() {
        let r = DoorReport::new(
            "cody",
            "kitchen",
            vec![
                trial("cabinet_door_left", true),
                trial("fridge_door", false),
            ],
            0,
            vec![],
        );
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["success_rate"], 0.5);
        for key in [
            "object",
            "seed",
            "success",
            "opened",
            "opened_unit",
            "opened_fraction",
            "model",
            "radius_error_m",
            "axis_error_deg",
            "model_error_m",
            "duration_s",
            "failure",
        ] {
            assert!(v["trials"][0].get(key).is_some(), "{key} missing: {v}");
        }
        assert!(v["trials"][0]["failure"].is_null());
        assert_eq!(v["trials"][1]["failure"], "hook_missed");
        assert!(v.get("prior_benefit").is_none());
        assert_eq!(serde_json::from_value::<DoorReport>(v).unwrap(), r);
    }

    #[test]
    fn the_table_reads_in_degrees_and_millimetres() {
        let r = DoorReport::new(
            "cody",
            "kitchen",
            vec![trial("cabinet_door_left", true)],
            0,
            vec![],
        );
        let text = r.tables()[0].to_string();
        let row = text
            .lines()
            .find(|l| l.starts_with("cabinet_door_left"))
            .unwrap();
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(
            cells[..8],
            [
                "cabinet_door_left",
                "74°",
                "yes",
                "revolute",
                "12.0",
                "2.5",
                "4.0",
                "14"
            ]
        );
        assert_eq!(r.headline(), "1/1 opened (100 %) by cody in kitchen");
    }
}
