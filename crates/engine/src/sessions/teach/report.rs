//! What a teaching session reports (CONTRACT.md `teach`): the task, how many
//! demonstrations it learned from, one line per reproduction trial (success, how far the
//! result is from the goal, how close the arm came to the obstacle, how long it took) and
//! the success rate; besides, which constraints the teacher enforced when, and the time
//! learning and planning took.

use serde::{Deserialize, Serialize};

use crate::table::{Column, ReportTable};

/// One reproduction in one situation.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct TeachTrial {
    pub seed: u64,
    pub success: bool,
    /// Pick-and-place: the mug's horizontal distance from table_b's centre at the end.
    /// Wiping: how far the sponge strayed outside the markers while on the board.
    pub final_error_m: f64,
    /// The arm's (tool, wrist, elbow, held mug) closest approach to the obstacle; `null`
    /// without one.
    pub min_obstacle_distance_m: Option<f64>,
    /// Robot time of the reproduction.
    pub duration_s: f64,
    /// Wiping: share of the area inside the markers the sponge went over.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage: Option<f64>,
    /// Why it failed: `missed` (the mug was never carried), `dropped` (it did not end on
    /// a table), `misplaced`, `tipped`,
    /// `collision`, `stuck` (the hand stopped short of the goal), `uncovered`, `strayed`,
    /// `no_plan`, `unreachable`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// Where the objects stood (name → position, m).
    #[serde(default)]
    pub layout: Vec<(String, [f64; 3])>,
    /// Wall time the planner took for the whole reproduction (s).
    #[serde(default)]
    pub planning_s: f64,
}

/// When one constraint was tight (the teacher enforced it).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ConstraintPhases {
    pub constraint: String,
    /// Intervals of the task's time base, s.
    pub tight_s: Vec<[f64; 2]>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TeachReport {
    pub robot: String,
    pub arm: String,
    pub task: String,
    pub demos: u32,
    /// `generated` or `stored`.
    pub source: String,
    pub planner: String,
    pub obstacle: String,
    pub swap_tables: bool,
    pub board_scale: f64,
    pub trials: Vec<TeachTrial>,
    pub success_rate: f64,
    pub constraints: Vec<ConstraintPhases>,
    /// Wall time of learning the task from the demonstrations (s).
    pub learning_s: f64,
    /// The learned task's horizon (s).
    pub horizon_s: f64,
    /// Wiping: the share of the marked area the teacher's own strokes covered (the trials'
    /// coverage is judged against it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teacher_coverage: Option<f64>,
    /// The store's ids of the demonstrations learned from.
    #[serde(default)]
    pub demonstration_ids: Vec<i64>,
}

impl TeachReport {
    pub fn headline(&self) -> String {
        let ok = self.trials.iter().filter(|t| t.success).count();
        format!(
            "teach {} from {} demos ({}): {ok}/{} reproduced",
            self.task,
            self.demos,
            self.planner,
            self.trials.len()
        )
    }

    pub fn tables(&self) -> Vec<ReportTable> {
        let mut t = ReportTable::new(
            format!(
                "teach: {} on {} {} from {} {} demonstrations, {} planner, obstacle {}",
                self.task,
                self.robot,
                self.arm,
                self.demos,
                self.source,
                self.planner,
                self.obstacle
            ),
            vec![
                Column::text("seed"),
                Column::text("success"),
                Column::number("final error", "mm"),
                Column::number("obstacle", "mm"),
                Column::number("coverage", "%"),
                Column::number("duration", "s"),
                Column::text("failure"),
            ],
        );
        for r in &self.trials {
            t.push_row(vec![
                r.seed.to_string(),
                if r.success { "yes" } else { "no" }.into(),
                format!("{:.1}", r.final_error_m * 1e3),
                r.min_obstacle_distance_m
                    .map_or_else(|| "-".into(), |d| format!("{:.1}", d * 1e3)),
                r.coverage
                    .map_or_else(|| "-".into(), |c| format!("{:.0}", c * 100.0)),
                format!("{:.1}", r.duration_s),
                r.failure.clone().unwrap_or_else(|| "-".into()),
            ]);
        }
        t.notes.push(format!(
            "success rate {:.0}% ({} trials); learning {:.0} ms; horizon {:.1} s",
            self.success_rate * 100.0,
            self.trials.len(),
            self.learning_s * 1e3,
            self.horizon_s
        ));
        for c in &self.constraints {
            let spans: Vec<String> = c
                .tight_s
                .iter()
                .map(|[a, b]| format!("{a:.1}-{b:.1} s"))
                .collect();
            t.notes.push(format!(
                "{} tight at {}",
                c.constraint,
                if spans.is_empty() {
                    "no time".into()
                } else {
                    spans.join(", ")
                }
            ));
        }
        vec![t]
    }
}

/// The learned task as `GetModels` answers it while the session runs.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TaskModelView {
    pub task: String,
    pub demos: u32,
    pub horizon_s: f64,
    /// `learning`, `reproducing` (with the time into the task), `done`.
    pub phase: String,
    #[serde(default)]
    pub time_s: f64,
    /// Per constraint: how tight it is now (1 = the tightest of the task).
    pub relevance: Vec<(String, f64)>,
    pub constraints: Vec<ConstraintPhases>,
    pub trials_done: u32,
    pub successes: u32,
}

impl TaskModelView {
    pub fn table(models: &[&TaskModelView]) -> ReportTable {
        let mut t = ReportTable::new(
            "learned tasks".to_owned(),
            vec![
                Column::text("task"),
                Column::number("demos", "n"),
                Column::text("phase"),
                Column::number("time", "s"),
                Column::text("tightest now"),
                Column::text("trials"),
            ],
        );
        for m in models {
            let tightest = m
                .relevance
                .iter()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or_else(|| "-".into(), |(n, _)| n.clone());
            t.push_row(vec![
                m.task.clone(),
                m.demos.to_string(),
                m.phase.clone(),
                format!("{:.1}/{:.1}", m.time_s, m.horizon_s),
                tightest,
                format!("{}/{} ok", m.successes, m.trials_done),
            ]);
        }
        t
    }
}
