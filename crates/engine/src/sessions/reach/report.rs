//! What a reach session reports (per trial and object: touched or not, how far the tool
//! stayed from the handle, how it got there) and what it models (the handles it found),
//! with the tables people read them in.

use std::fmt::Write as _;

use mantis_backends::api::{BasePose, Pose};
use serde::{Deserialize, Deserializer, Serialize};

use crate::table::{Column, ReportTable};

/// Touching means the tool frame is this close to the handle site.
pub const REACHED_TOLERANCE_M: f64 = 0.02;

/// How the tool is asked to meet the handle.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Approach {
    /// Full pose: approach axis into the handle, fingers closing across the bar.
    Pose,
    /// Approach axis only; roll about it is free.
    Axis,
    /// A J hook: the bar across the hook's plane, entering the cradle over the lip.
    Hook,
}

impl Approach {
    pub fn as_str(self) -> &'static str {
        match self {
            Approach::Pose => "pose",
            Approach::Axis => "axis",
            Approach::Hook => "hook",
        }
    }
}

/// JSON has no infinity: serde_json writes it as `null`, which reads back as infinity.
fn null_as_infinity<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// One object of one trial.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ReachObject {
    pub object: String,
    /// The tool frame came within [`REACHED_TOLERANCE_M`] of the handle site.
    pub reached: bool,
    /// Tool frame to handle site after the best attempt (infinite, `null` in JSON, when the
    /// robot reports no tool frame).
    #[serde(deserialize_with = "null_as_infinity")]
    pub distance_m: f64,
    /// The arm of the best attempt; absent when no placement let any arm try.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach: Option<Approach>,
    /// Where the base stood.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<BasePose>,
    /// The arm model's own residual for the last touch target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ik_pos_error_m: Option<f64>,
    /// Unit horizontal direction the handle faces (world x, y).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outward: Option<[f64; 2]>,
    /// Why an object was not reached.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// One sweep over the objects, with its seed.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ReachTrial {
    pub seed: u64,
    pub objects: Vec<ReachObject>,
    pub reached_count: usize,
}

/// The reach session's result. JSON (under the session report's `"kind": "reach"`):
/// `objects` and the counts are the first trial's; `trials` lists every trial (seeds S,
/// S+1, …) when the session ran more than one.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ReachReport {
    pub robot: String,
    pub scene: String,
    pub objects: Vec<ReachObject>,
    pub reached_count: usize,
    pub total: usize,
    pub tolerance_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trials: Option<Vec<ReachTrial>>,
}

fn reached_count(objects: &[ReachObject]) -> usize {
    objects.iter().filter(|o| o.reached).count()
}

/// The heading of a horizontal direction in whole degrees counter-clockwise from world
/// +x, in (-180, 180] (so -179.9 and 180 both read 180).
fn heading_deg(v: [f64; 2]) -> String {
    let deg = v[1].atan2(v[0]).to_degrees().round();
    format!("{:.0}", if deg <= -180.0 { deg + 360.0 } else { deg })
}

fn millimetres(m: f64) -> String {
    if m.is_finite() {
        format!("{:.1}", m * 1e3)
    } else {
        "-".to_owned()
    }
}

fn yes_no(b: bool) -> String {
    if b { "yes" } else { "no" }.to_owned()
}

impl ReachReport {
    /// The report of trials run with seeds S, S+1, …: the first trial on top, and every
    /// trial listed when there is more than one.
    pub fn from_trials(robot: &str, scene: &str, trials: Vec<ReachTrial>) -> ReachReport {
        let objects = trials
            .first()
            .map(|t| t.objects.clone())
            .unwrap_or_default();
        ReachReport {
            robot: robot.to_owned(),
            scene: scene.to_owned(),
            reached_count: reached_count(&objects),
            total: objects.len(),
            objects,
            tolerance_m: REACHED_TOLERANCE_M,
            trials: (trials.len() > 1).then_some(trials),
        }
    }

    /// Every trial's sweep: the listed trials, else the one on top.
    pub fn sweeps(&self) -> Vec<(Option<u64>, &[ReachObject])> {
        match &self.trials {
            Some(trials) => trials
                .iter()
                .map(|t| (Some(t.seed), t.objects.as_slice()))
                .collect(),
            None => vec![(None, self.objects.as_slice())],
        }
    }

    /// One line, the count first (a narrow pane cuts the end): how many handles were
    /// touched, by which robot where.
    pub fn headline(&self) -> String {
        let sweeps = self.sweeps();
        let reached: usize = sweeps.iter().map(|(_, o)| reached_count(o)).sum();
        let total: usize = sweeps.iter().map(|(_, o)| o.len()).sum();
        let trials = if sweeps.len() > 1 {
            format!(" over {} trials", sweeps.len())
        } else {
            String::new()
        };
        format!(
            "{reached}/{total} handles reached{trials} by {} in {}",
            self.robot, self.scene
        )
    }

    /// One table per trial: object, distance (mm), reached, arm, approach, the direction
    /// the handle faces (degrees), and why an object was missed. The columns a narrow
    /// screen keeps come first.
    pub fn tables(&self) -> Vec<ReportTable> {
        let sweeps = self.sweeps();
        let count = sweeps.len();
        sweeps
            .iter()
            .enumerate()
            .map(|(k, (seed, objects))| {
                let mut title = format!("reach: {} in {}", self.robot, self.scene);
                if let Some(seed) = seed {
                    let _ = write!(title, ", trial {} of {count} (seed {seed})", k + 1);
                }
                let mut t = ReportTable::new(
                    title,
                    vec![
                        Column::text("object"),
                        Column::number("distance", "mm"),
                        Column::text("reached"),
                        Column::text("arm"),
                        Column::text("approach"),
                        Column::number("outward", "deg"),
                        Column::text("note"),
                    ],
                );
                for o in *objects {
                    t.push_row(vec![
                        o.object.clone(),
                        millimetres(o.distance_m),
                        yes_no(o.reached),
                        o.arm.clone().unwrap_or_else(|| "-".into()),
                        o.approach.map_or("-", Approach::as_str).to_owned(),
                        o.outward.map_or_else(|| "-".into(), heading_deg),
                        o.note.clone().unwrap_or_default(),
                    ]);
                }
                t.notes.push(format!(
                    "{}/{} reached (tolerance {:.0} mm)",
                    reached_count(objects),
                    objects.len(),
                    self.tolerance_m * 1e3
                ));
                t
            })
            .collect()
    }
}

/// A handle as the reach session found it: where its site is, which way it faces, whether
/// it is a bar, and how close the tool came once the session tried it.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct HandleModel {
    pub object: String,
    pub world_from_handle: Pose,
    /// Unit horizontal direction the handle faces (world x, y).
    pub outward: [f64; 2],
    /// The bar's long axis (world), when the handle is a bar rather than a knob or a lip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bar_axis: Option<[f64; 3]>,
    /// Whether the tool touched it; absent until the session has tried.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reached: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
}

impl HandleModel {
    /// One row per handle: its site (m), the direction it faces (degrees), bar or not,
    /// and the outcome.
    pub fn table(handles: &[&HandleModel]) -> ReportTable {
        let mut t = ReportTable::new(
            "handles found",
            vec![
                Column::text("object"),
                Column::number("x", "m"),
                Column::number("y", "m"),
                Column::number("z", "m"),
                Column::number("outward", "deg"),
                Column::text("bar"),
                Column::text("reached"),
                Column::number("distance", "mm"),
            ],
        );
        for h in handles {
            let [x, y, z] = h.world_from_handle.position_m;
            t.push_row(vec![
                h.object.clone(),
                format!("{x:.3}"),
                format!("{y:.3}"),
                format!("{z:.3}"),
                heading_deg(h.outward),
                yes_no(h.bar_axis.is_some()),
                h.reached.map_or_else(|| "-".into(), yes_no),
                h.distance_m.map_or_else(|| "-".into(), millimetres),
            ]);
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn object(name: &str, reached: bool, distance_m: f64) -> ReachObject {
        ReachObject {
            object: name.into(),
            reached,
            distance_m,
            arm: Some("r_arm".into()),
            approach: Some(Approach::Pose),
            base: Some(BasePose::default()),
            ik_pos_error_m: Some(1e-4),
            outward: Some([-0.999_998_963_139_966_8, -0.001_440_041_315_848_546]),
            note: None,
        }
    }

    #[test]
    fn json_keeps_the_contract_keys_and_adds_trials_only_for_several() {
        let one = ReachReport::from_trials(
            "pr2",
            "kitchen",
            vec![ReachTrial {
                seed: 0,
                objects: vec![object("drawer", true, 0.004)],
                reached_count: 1,
            }],
        );
        let v = serde_json::to_value(&one).unwrap();
        assert_eq!(v["objects"][0]["object"], "drawer");
        assert_eq!(v["objects"][0]["reached"], true);
        assert_eq!(v["objects"][0]["approach"], "pose");
        assert_eq!(v["objects"][0]["base"]["yaw_rad"], 0.0);
        assert_eq!(
            (v["reached_count"].as_u64(), v["total"].as_u64()),
            (Some(1), Some(1))
        );
        assert!(v.get("trials").is_none(), "{v}");
        assert_eq!(serde_json::from_value::<ReachReport>(v).unwrap(), one);

        let missed = ReachObject {
            distance_m: f64::INFINITY,
            arm: None,
            approach: None,
            base: None,
            ik_pos_error_m: None,
            outward: None,
            note: Some("no base placement lets any arm's own model reach the handle".into()),
            ..object("fridge_door", false, 0.0)
        };
        let trials = vec![
            ReachTrial {
                seed: 7,
                objects: vec![object("drawer", true, 0.004)],
                reached_count: 1,
            },
            ReachTrial {
                seed: 8,
                objects: vec![missed],
                reached_count: 0,
            },
        ];
        let two = ReachReport::from_trials("pr2", "kitchen", trials);
        let v = serde_json::to_value(&two).unwrap();
        assert_eq!(v["objects"], v["trials"][0]["objects"]);
        assert_eq!(v["trials"][1]["seed"], 8);
        assert!(v["trials"][1]["objects"][0]["distance_m"].is_null());
        assert!(v["trials"][1]["objects"][0].get("arm").is_none());
        let back: ReachReport = serde_json::from_value(v).unwrap();
        assert_eq!(back.trials.unwrap()[1].objects[0].distance_m, f64::INFINITY);
    }

    #[test]
    fn the_table_shows_millimetres_and_degrees_not_raw_numbers() {
        let r = ReachReport::from_trials(
            "pr2",
            "kitchen",
            vec![ReachTrial {
                seed: 0,
                objects: vec![object("drawer", true, 0.004_21)],
                reached_count: 1,
            }],
        );
        let text = r.tables()[0].to_string();
        assert!(text.starts_with("reach: pr2 in kitchen\n"), "{text}");
        let row = text.lines().find(|l| l.starts_with("drawer")).unwrap();
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cells, ["drawer", "4.2", "yes", "r_arm", "pose", "180"]);
        assert!(text.contains("1/1 reached (tolerance 20 mm)"), "{text}");
        assert_eq!(r.headline(), "1/1 handles reached by pr2 in kitchen");
    }
}
