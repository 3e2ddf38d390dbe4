//! What an operator may tell a teaching session (API `"teach": {…}` of a session spec,
//! `mantis run teach --task … --demos … --obstacle … --planner …`): the task, how many
//! demonstrations it learns from and where they come from, the situation it reproduces the
//! task in (tables swapped, a board of another size, an obstacle the teacher never saw),
//! and how it reproduces (incremental, global, or the TP-GMM baseline).

use std::fmt;
use std::str::FromStr;

use mantis_teach::TaskKind;
use serde::{Deserialize, Serialize};

use crate::error::EngineError;

fn default_demos() -> u32 {
    4
}
fn default_board_scale() -> f64 {
    1.0
}

/// Where the demonstrations come from.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum DemoSource {
    /// The seeded human-like demonstrator (an anthropomorphic arm doing the task on random
    /// placements); the demonstrations are stored like recorded ones.
    #[default]
    Generated,
    /// The store's latest demonstrations of the task (recorded by teleoperation or
    /// imported).
    Stored,
}

/// How the learned task is turned into motion.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Planner {
    /// Eq. 8.17-8.26: one product of Gaussians per time step, obstacles as attractors.
    #[default]
    Incremental,
    /// Eq. 8.27-8.28: a roadmap over the whole horizon searched for the least Mahalanobis
    /// cost, obstacles as collisions.
    Global,
    /// The baseline a user would otherwise pick: a task-parameterized GMM with GMR, its
    /// hand path followed by inverse kinematics.
    Tpgmm,
}

/// An obstacle the teacher never saw, placed across the demonstrated path.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleKind {
    #[default]
    None,
    /// A block 8 × 8 × 16 cm.
    Box,
    /// Three walls whose pocket opens towards where the hand comes from: a trap for the
    /// incremental method.
    UShape,
}

macro_rules! names {
    ($t:ty, $($v:ident = $n:literal),+) => {
        impl $t {
            pub const NAMES: &'static [&'static str] = &[$($n),+];
            pub fn as_str(self) -> &'static str {
                match self { $(<$t>::$v => $n),+ }
            }
        }
        impl FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($n => Ok(<$t>::$v),)+
                    _ => Err(format!("unknown {} '{s}' (valid: {})", stringify!($t).to_lowercase(), Self::NAMES.join(", "))),
                }
            }
        }
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}
names!(DemoSource, Generated = "generated", Stored = "stored");
names!(
    Planner,
    Incremental = "incremental",
    Global = "global",
    Tpgmm = "tpgmm"
);
names!(ObstacleKind, None = "none", Box = "box", UShape = "u_shape");

/// Teaching-session settings; every field has a default.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TeachOptions {
    #[serde(default = "default_task")]
    pub task: TaskKind,
    /// Demonstrations learned from (1 ..= 64).
    #[serde(default = "default_demos")]
    pub demos: u32,
    #[serde(default)]
    pub source: DemoSource,
    #[serde(default)]
    pub planner: Planner,
    #[serde(default)]
    pub obstacle: ObstacleKind,
    /// Pick-and-place: the two tables exchange places at reproduction.
    #[serde(default)]
    pub swap_tables: bool,
    /// Wiping: the area inside the markers scaled by this factor at reproduction (0.5 ..= 2).
    #[serde(default = "default_board_scale")]
    pub board_scale: f64,
    /// Also follow the teacher's joint angles (only sensible when teacher and robot share
    /// their kinematics; the generated teacher has a human arm, so off by default).
    #[serde(default)]
    pub joint_constraints: bool,
    /// The arm that reproduces the task; the robot's first gripper arm when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
}

fn default_task() -> TaskKind {
    TaskKind::PickPlace
}

impl Default for TeachOptions {
    fn default() -> Self {
        TeachOptions {
            task: default_task(),
            demos: default_demos(),
            source: DemoSource::default(),
            planner: Planner::default(),
            obstacle: ObstacleKind::default(),
            swap_tables: false,
            board_scale: default_board_scale(),
            joint_constraints: false,
            arm: None,
        }
    }
}

/// Most demonstrations a session learns from.
pub const MAX_DEMOS: u32 = 64;

impl TeachOptions {
    /// Every field checked, the first bad one named.
    pub fn validate(&self) -> Result<(), EngineError> {
        let bad = |field: &str, reason: String| {
            Err(EngineError::InvalidArgument {
                field: format!("teach.{field}"),
                reason,
            })
        };
        if !(1..=MAX_DEMOS).contains(&self.demos) {
            return bad(
                "demos",
                format!("{} (must be in 1..={MAX_DEMOS})", self.demos),
            );
        }
        if !(self.board_scale.is_finite() && (0.5..=2.0).contains(&self.board_scale)) {
            return bad(
                "board_scale",
                format!("{} (must be in 0.5..=2)", self.board_scale),
            );
        }
        if self.swap_tables && self.task != TaskKind::PickPlace {
            return bad(
                "swap_tables",
                format!("only pick_place has tables, not {}", self.task),
            );
        }
        if self.board_scale != 1.0 && self.task != TaskKind::Wipe {
            return bad(
                "board_scale",
                format!("only wipe has a board, not {}", self.task),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_and_bad_values_are_named() {
        let d = TeachOptions::default();
        let back: TeachOptions = serde_json::from_str(&serde_json::to_string(&d).unwrap()).unwrap();
        assert_eq!(back, d);
        let o: TeachOptions =
            serde_json::from_str(r#"{"task": "wipe", "planner": "global", "obstacle": "u_shape"}"#)
                .unwrap();
        assert_eq!(
            (o.task, o.planner, o.obstacle),
            (TaskKind::Wipe, Planner::Global, ObstacleKind::UShape)
        );
        assert!(serde_json::from_str::<TeachOptions>(r#"{"demo": 3}"#).is_err());
        let e = TeachOptions {
            demos: 0,
            ..d.clone()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("teach.demos"), "{e}");
        let e = TeachOptions {
            board_scale: 1.5,
            ..d.clone()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("teach.board_scale") && e.contains("pick_place"),
            "{e}"
        );
        assert!("u_shape".parse::<ObstacleKind>().is_ok());
        assert!(
            "ushape"
                .parse::<ObstacleKind>()
                .unwrap_err()
                .contains("u_shape")
        );
    }
}
