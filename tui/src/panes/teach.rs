//! The teaching pane: while the session learns and reproduces, the learned task (its
//! horizon, the phase, which constraint the teacher enforced most at this moment of the
//! task, every constraint's tight spells) and the trials so far; once done, the headline
//! and the report's table (one row per trial, failures in red, the constraints' phases as
//! notes).

use mantis_engine::{Models, ObjectModel, SessionReport, SessionView};
use ratatui::style::Stylize;
use ratatui::text::Line;

use super::table::{self, cut};

const LOG_LINES: usize = 4;

pub fn lines(view: &SessionView, models: Option<&Models>, width: usize) -> Vec<Line<'static>> {
    let mut out = Vec::new();
    if let Some(SessionReport::Teach(report)) = &view.info.result {
        return table::report(&report.headline(), &report.tables(), width, |_, i| {
            report.trials.get(i).is_some_and(|t| t.success)
        });
    }
    let doing = view.info.message.clone().unwrap_or_default();
    out.push(Line::from(
        cut(
            &format!(
                "teach {} {:.0} %: {doing}",
                view.info.status,
                view.info.progress * 100.0
            ),
            width,
        )
        .bold(),
    ));
    let task = models.and_then(|m| {
        m.objects.iter().find_map(|o| match o {
            ObjectModel::Task(t) => Some(t),
            _ => None,
        })
    });
    if let Some(t) = task {
        out.push(Line::from(cut(
            &format!(
                "{} from {} demos, {} at {:.1} of {:.1} s; {}/{} trials ok",
                t.task, t.demos, t.phase, t.time_s, t.horizon_s, t.successes, t.trials_done
            ),
            width,
        )));
        let mut rel = t.relevance.clone();
        rel.sort_by(|a, b| b.1.total_cmp(&a.1));
        let now: Vec<String> = rel
            .iter()
            .map(|(n, r)| format!("{n} {:.0}%", r * 100.0))
            .collect();
        out.push(Line::from(
            cut(&format!("enforced now: {}", now.join(", ")), width).green(),
        ));
        for c in &t.constraints {
            let spans: Vec<String> = c
                .tight_s
                .iter()
                .map(|[a, b]| format!("{a:.1}-{b:.1}"))
                .collect();
            out.push(Line::from(cut(
                &format!("  {} tight at {} s", c.constraint, spans.join(", ")),
                width,
            )));
        }
    } else {
        out.push(Line::from("learning from the demonstrations…".dark_gray()));
    }
    for l in view.log.iter().rev().take(LOG_LINES).rev() {
        out.push(Line::from(cut(l, width).dark_gray()));
    }
    out
}
