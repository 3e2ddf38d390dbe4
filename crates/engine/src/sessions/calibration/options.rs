//! What an operator may tell a calibration session (API `"calibration": {…}` of a session
//! spec, `mantis run calibration --samples … --fault …`): how many samples to babble, how
//! the camera errs, which markers it never sees, which faults happen when, and whether the
//! robot starts from its engineered model or from nothing.
//!
//! Faults are written `KIND:ARGS@SAMPLE`, the same on the command line and in JSON:
//! `blocked_joint:4@100` (joint 4 from the base jams at sample 100 where it stands),
//! `blocked_joint:arm_4:0.3@100` (jammed at 0.3 rad), `unblock_joint:4@200`,
//! `tool_change:0.1@100` (a tool 0.1 m longer), `tool_restore@200`,
//! `bent_link:3:45@100` (the link after joint 3 bent by 45°), `unbend_link:3@200`.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::EngineError;

fn default_samples() -> u32 {
    100
}
fn default_noise_pos_m() -> f64 {
    0.044
}
fn default_noise_orient_deg() -> f64 {
    5.0
}
fn default_test_samples() -> u32 {
    15
}

/// Where the body schema starts.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum StartModel {
    /// Nothing known: the structure and every local model are learned.
    #[default]
    Scratch,
    /// The robot's engineered kinematics (its nominal chain and marker placements).
    Nominal,
}

impl FromStr for StartModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "scratch" => Ok(StartModel::Scratch),
            "nominal" => Ok(StartModel::Nominal),
            _ => Err(format!("unknown start '{s}' (valid: scratch, nominal)")),
        }
    }
}

/// Calibration-session settings; every field has a default.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CalibrationOptions {
    /// The arm to calibrate; the robot's first arm when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    /// Motor-babbling samples (1 ..= 5000).
    #[serde(default = "default_samples")]
    pub samples: u32,
    /// The camera's position noise per axis, metres (thesis: 0.044 m).
    #[serde(default = "default_noise_pos_m")]
    pub noise_pos_m: f64,
    /// The camera's orientation noise per axis, degrees.
    #[serde(default = "default_noise_orient_deg")]
    pub noise_orient_deg: f64,
    /// Share of observations that are outliers (a uniformly random pose), [0, 0.5].
    #[serde(default)]
    pub outliers: f64,
    /// Markers the camera never sees: numbers from the base (1 = the trunk's) or names.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub occlude: Vec<String>,
    /// Faults and their undoing, each at a sample.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<ScheduledFault>,
    #[serde(default)]
    pub start: StartModel,
    /// Fresh random actions, executed after learning, that measure the prediction error.
    #[serde(default = "default_test_samples")]
    pub test_samples: u32,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            arm: None,
            samples: default_samples(),
            noise_pos_m: default_noise_pos_m(),
            noise_orient_deg: default_noise_orient_deg(),
            outliers: 0.0,
            occlude: Vec::new(),
            faults: Vec::new(),
            start: StartModel::Scratch,
            test_samples: default_test_samples(),
        }
    }
}

/// Most samples a session babbles.
pub const MAX_SAMPLES: u32 = 5000;

impl CalibrationOptions {
    /// Every field checked, the first bad one named. Joint and marker names are checked
    /// against the robot when the session starts.
    pub fn validate(&self) -> Result<(), EngineError> {
        let bad = |field: &str, reason: String| {
            Err(EngineError::InvalidArgument {
                field: format!("calibration.{field}"),
                reason,
            })
        };
        if !(1..=MAX_SAMPLES).contains(&self.samples) {
            return bad(
                "samples",
                format!("{} (must be in 1..={MAX_SAMPLES})", self.samples),
            );
        }
        if !(1..=1000).contains(&self.test_samples) {
            return bad(
                "test_samples",
                format!("{} (must be in 1..=1000)", self.test_samples),
            );
        }
        for (field, v, max) in [
            ("noise_pos_m", self.noise_pos_m, 0.5),
            ("noise_orient_deg", self.noise_orient_deg, 90.0),
            ("outliers", self.outliers, 0.5),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return bad(field, format!("{v} (must be in [0, {max}])"));
            }
        }
        for f in &self.faults {
            if f.at_sample >= self.samples {
                return bad(
                    "faults",
                    format!(
                        "{f}: sample {} is past the last one ({})",
                        f.at_sample,
                        self.samples - 1
                    ),
                );
            }
        }
        Ok(())
    }
}

/// A joint or marker as the operator names it: its number from the base (1, 2, …) or its name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PartRef {
    Number(usize),
    Name(String),
}

impl PartRef {
    fn parse(s: &str) -> Result<PartRef, String> {
        if s.is_empty() {
            return Err("an empty joint or marker name".into());
        }
        match s.parse::<usize>() {
            Ok(0) => Err("numbers count from 1 (the first from the base)".into()),
            Ok(n) => Ok(PartRef::Number(n)),
            Err(_) => Ok(PartRef::Name(s.to_owned())),
        }
    }

    /// The index into `names` it refers to.
    pub fn resolve(&self, names: &[String], what: &str) -> Result<usize, EngineError> {
        let found = match self {
            PartRef::Number(n) => (*n <= names.len()).then(|| n - 1),
            PartRef::Name(s) => names.iter().position(|n| n == s),
        };
        found.ok_or_else(|| EngineError::InvalidArgument {
            field: format!("calibration.{what}"),
            reason: format!(
                "no {what} '{self}' (valid: 1..={} or {})",
                names.len(),
                names.join(", ")
            ),
        })
    }
}

impl fmt::Display for PartRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PartRef::Number(n) => write!(f, "{n}"),
            PartRef::Name(s) => f.write_str(s),
        }
    }
}

/// What happens to the robot's body.
#[derive(Clone, Debug, PartialEq)]
pub enum FaultChange {
    /// The joint jams: where it stands, or at `at_rad`.
    BlockJoint {
        joint: PartRef,
        at_rad: Option<f64>,
    },
    UnblockJoint {
        joint: PartRef,
    },
    /// A tool `length_m` longer (negative: shorter) than the one the robot had.
    ToolChange {
        length_m: f64,
    },
    ToolRestore,
    /// The link after the joint bent by `angle_deg`.
    BendLink {
        joint: PartRef,
        angle_deg: f64,
    },
    UnbendLink {
        joint: PartRef,
    },
}

impl FaultChange {
    /// The fault's name as the report's `recoveries[].fault` gives it.
    pub fn kind(&self) -> &'static str {
        match self {
            FaultChange::BlockJoint { .. } => "blocked_joint",
            FaultChange::UnblockJoint { .. } => "unblock_joint",
            FaultChange::ToolChange { .. } => "tool_change",
            FaultChange::ToolRestore => "tool_restore",
            FaultChange::BendLink { .. } => "bent_link",
            FaultChange::UnbendLink { .. } => "unbend_link",
        }
    }
}

/// A fault (or its undoing) at a sample: `KIND:ARGS@SAMPLE`.
#[derive(Clone, Debug, PartialEq)]
pub struct ScheduledFault {
    pub change: FaultChange,
    pub at_sample: u32,
}

const FAULT_FORMS: &str = "blocked_joint:J[:RAD], unblock_joint:J, tool_change:METRES, \
tool_restore, bent_link:J:DEG, unbend_link:J, each followed by @SAMPLE";

impl FromStr for ScheduledFault {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (what, at) = s
            .rsplit_once('@')
            .ok_or_else(|| format!("fault '{s}' has no @SAMPLE (forms: {FAULT_FORMS})"))?;
        let at_sample: u32 = at
            .parse()
            .map_err(|_| format!("fault '{s}': '{at}' is not a sample number"))?;
        let mut parts = what.split(':');
        let kind = parts.next().unwrap_or_default();
        let args: Vec<&str> = parts.collect();
        let number = |v: &str, unit: &str| -> Result<f64, String> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("fault '{s}': '{v}' is not a number of {unit}"))
        };
        let wrong = || format!("fault '{s}': wrong arguments for {kind} (forms: {FAULT_FORMS})");
        let change = match (kind, args.as_slice()) {
            ("blocked_joint", [j]) => FaultChange::BlockJoint {
                joint: PartRef::parse(j)?,
                at_rad: None,
            },
            ("blocked_joint", [j, q]) => FaultChange::BlockJoint {
                joint: PartRef::parse(j)?,
                at_rad: Some(number(q, "radians")?),
            },
            ("unblock_joint", [j]) => FaultChange::UnblockJoint {
                joint: PartRef::parse(j)?,
            },
            ("tool_change", [l]) => {
                let length_m = number(l, "metres")?;
                if length_m.abs() > 0.5 {
                    return Err(format!(
                        "fault '{s}': a tool change of {length_m} m (at most 0.5 m either way)"
                    ));
                }
                FaultChange::ToolChange { length_m }
            }
            ("tool_restore", []) => FaultChange::ToolRestore,
            ("bent_link", [j, a]) => {
                let angle_deg = number(a, "degrees")?;
                if angle_deg.abs() > 180.0 {
                    return Err(format!(
                        "fault '{s}': a bend of {angle_deg}° (at most 180° either way)"
                    ));
                }
                FaultChange::BendLink {
                    joint: PartRef::parse(j)?,
                    angle_deg,
                }
            }
            ("unbend_link", [j]) => FaultChange::UnbendLink {
                joint: PartRef::parse(j)?,
            },
            (
                "blocked_joint" | "unblock_joint" | "tool_change" | "tool_restore" | "bent_link"
                | "unbend_link",
                _,
            ) => return Err(wrong()),
            _ => {
                return Err(format!(
                    "fault '{s}': unknown kind '{kind}' (forms: {FAULT_FORMS})"
                ));
            }
        };
        Ok(ScheduledFault { change, at_sample })
    }
}

impl fmt::Display for ScheduledFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.change {
            FaultChange::BlockJoint { joint, at_rad } => {
                write!(f, "blocked_joint:{joint}")?;
                if let Some(q) = at_rad {
                    write!(f, ":{q}")?;
                }
            }
            FaultChange::UnblockJoint { joint } => write!(f, "unblock_joint:{joint}")?,
            FaultChange::ToolChange { length_m } => write!(f, "tool_change:{length_m}")?,
            FaultChange::ToolRestore => write!(f, "tool_restore")?,
            FaultChange::BendLink { joint, angle_deg } => {
                write!(f, "bent_link:{joint}:{angle_deg}")?;
            }
            FaultChange::UnbendLink { joint } => write!(f, "unbend_link:{joint}")?,
        }
        write!(f, "@{}", self.at_sample)
    }
}

impl Serialize for ScheduledFault {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for ScheduledFault {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_round_trip_through_text_and_json() {
        for text in [
            "blocked_joint:4@100",
            "blocked_joint:arm_4:0.3@100",
            "unblock_joint:4@200",
            "tool_change:0.1@100",
            "tool_change:-0.05@3",
            "tool_restore@200",
            "bent_link:3:45@100",
            "unbend_link:arm_3@250",
        ] {
            let f: ScheduledFault = text.parse().unwrap();
            assert_eq!(f.to_string(), text);
            let json = serde_json::to_value(&f).unwrap();
            assert_eq!(json, serde_json::json!(text));
            assert_eq!(serde_json::from_value::<ScheduledFault>(json).unwrap(), f);
        }
        let f: ScheduledFault = "blocked_joint:4@100".parse().unwrap();
        assert_eq!(
            f.change,
            FaultChange::BlockJoint {
                joint: PartRef::Number(4),
                at_rad: None
            }
        );
    }

    #[test]
    fn bad_faults_say_what_is_wrong() {
        for (text, says) in [
            ("blocked_joint:4", "no @SAMPLE"),
            ("blocked_joint:4@soon", "not a sample number"),
            ("melt:4@3", "unknown kind 'melt'"),
            ("blocked_joint@3", "wrong arguments for blocked_joint"),
            ("bent_link:3@3", "wrong arguments for bent_link"),
            ("bent_link:3:x@3", "'x' is not a number of degrees"),
            ("bent_link:3:400@3", "at most 180"),
            ("tool_change:2@3", "at most 0.5 m"),
            ("blocked_joint:0@3", "count from 1"),
        ] {
            let e = text.parse::<ScheduledFault>().unwrap_err();
            assert!(e.contains(says), "{text}: {e}");
        }
    }

    #[test]
    fn defaults_fill_in_and_bad_fields_are_named() {
        let o: CalibrationOptions = serde_json::from_str("{}").unwrap();
        assert_eq!(o, CalibrationOptions::default());
        assert!(o.validate().is_ok());
        let o: CalibrationOptions =
            serde_json::from_str(r#"{"samples": 50, "faults": ["tool_change:0.1@60"]}"#).unwrap();
        let e = o.validate().unwrap_err().to_string();
        assert!(
            e.contains("calibration.faults") && e.contains("past the last"),
            "{e}"
        );
        let o: CalibrationOptions = serde_json::from_str(r#"{"outliers": 0.9}"#).unwrap();
        assert!(o.validate().unwrap_err().to_string().contains("outliers"));
        let e = serde_json::from_str::<CalibrationOptions>(r#"{"faults": ["x@1"]}"#).unwrap_err();
        assert!(e.to_string().contains("unknown kind 'x'"), "{e}");
        let e = serde_json::from_str::<CalibrationOptions>(r#"{"sample": 5}"#).unwrap_err();
        assert!(e.to_string().contains("sample"), "{e}");
    }

    #[test]
    fn parts_resolve_by_number_or_name() {
        let names: Vec<String> = ["arm_1", "arm_2"].map(String::from).to_vec();
        assert_eq!(PartRef::Number(2).resolve(&names, "joint").unwrap(), 1);
        assert_eq!(
            PartRef::Name("arm_1".into())
                .resolve(&names, "joint")
                .unwrap(),
            0
        );
        let e = PartRef::Number(3)
            .resolve(&names, "joint")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no joint '3'") && e.contains("arm_1, arm_2"),
            "{e}"
        );
    }
}
