//! The session kinds the engine runs. Each kind is a plug-in (`sessions/`); this enum is
//! its name in requests, in the store and on the command line.

use serde::{Deserialize, Deserializer, Serialize};
use strum::VariantArray;

/// A kind of session. JSON and the command line use the snake_case name (`"reach"`).
#[derive(
    Serialize,
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    strum::VariantArray,
    strum::IntoStaticStr,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum SessionKind {
    /// The live robot: the simulation advances in real time while jog, gripper and base
    /// commands act on it; it runs until stopped.
    Teleop,
    /// The smoke session: the base is placed in front of each handle of the scene and the
    /// robot's own arm model touches it.
    Reach,
    /// Doors and drawers opened by equilibrium point control along the articulation model
    /// learned while pulling (thesis sec. 4.3), with priors from earlier openings.
    Door,
    /// The robot learns its own body (thesis ch. 3): motor babbling watched by a camera,
    /// local models and their structure, faults noticed and repaired.
    Calibration,
    /// A task learned from demonstrations (thesis ch. 8) and reproduced in new situations
    /// and around obstacles: pick-and-place between two tables, wiping a board.
    Teach,
    /// Demonstrations recorded by teleoperation in the workshop, episode by episode
    /// (start, end early, re-record, discard), each stored for teach sessions to learn from.
    Record,
    /// One stored demonstration gone through again in the workshop, as it was recorded
    /// (its joint angles on the robot that recorded it, else its hand path), scored as a
    /// reproduction is.
    Replay,
}

impl SessionKind {
    /// Every kind, in the order they are offered to users.
    pub const ALL: &'static [SessionKind] = <SessionKind as VariantArray>::VARIANTS;

    /// The snake_case name (the serde one).
    pub fn as_str(self) -> &'static str {
        self.into()
    }

    /// The scene a session of this kind runs in unless told otherwise.
    pub fn default_scene(self) -> &'static str {
        match self {
            SessionKind::Teach | SessionKind::Record | SessionKind::Replay => "workshop",
            _ => "kitchen",
        }
    }

    /// Every kind's name, in order.
    pub fn names() -> Vec<String> {
        SessionKind::ALL
            .iter()
            .map(|k| k.as_str().to_owned())
            .collect()
    }
}

impl std::fmt::Display for SessionKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A name that is no session kind, with the valid ones (becomes
/// [`EngineError::UnknownKind`](crate::EngineError::UnknownKind)).
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
#[error("unknown session kind '{name}' (valid: {})", valid.join(", "))]
pub struct UnknownKind {
    pub name: String,
    pub valid: Vec<String>,
}

impl std::str::FromStr for SessionKind {
    type Err = UnknownKind;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SessionKind::ALL
            .iter()
            .copied()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| UnknownKind {
                name: s.to_owned(),
                valid: SessionKind::names(),
            })
    }
}

/// Through [`FromStr`](std::str::FromStr), so a request with an unknown kind is answered
/// with the engine's own message naming the valid kinds.
impl<'de> Deserialize<'de> for SessionKind {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAMES: [&str; 7] = [
        "teleop",
        "reach",
        "door",
        "calibration",
        "teach",
        "record",
        "replay",
    ];

    #[test]
    fn names_round_trip_through_json_and_text() {
        for k in SessionKind::ALL {
            let json = serde_json::to_value(k).unwrap();
            assert_eq!(json, serde_json::Value::String(k.to_string()));
            assert_eq!(serde_json::from_value::<SessionKind>(json).unwrap(), *k);
            assert_eq!(k.as_str().parse::<SessionKind>().unwrap(), *k);
        }
        assert_eq!(SessionKind::names(), NAMES);
    }

    #[test]
    fn an_unknown_kind_names_the_valid_ones() {
        let err = "fly".parse::<SessionKind>().unwrap_err();
        assert_eq!(err.valid, NAMES);
        assert_eq!(
            err.to_string(),
            "unknown session kind 'fly' (valid: teleop, reach, door, calibration, teach, record, replay)"
        );
        let err = serde_json::from_str::<SessionKind>(r#""fly""#).unwrap_err();
        assert!(
            err.to_string()
                .contains("valid: teleop, reach, door, calibration"),
            "{err}"
        );
    }
}
