//! The calibration pane: while the session babbles, the body schema learned so far (is it
//! valid, the tool's prediction error now, the faults injected and what was flagged last,
//! the kinematic graph edge by edge with the joints that drive each), the session's
//! last log lines (faults flagged, models replaced); once done, the headline and the
//! report's tables (trials, the schema with its residuals, the faults and their recovery),
//! a wrong structure in red.

use mantis_engine::{Models, ObjectModel, SessionReport, SessionView};
use ratatui::style::Stylize;
use ratatui::text::Line;

use super::table::{self, cut};

/// Log lines of the session shown under the live graph.
const LOG_LINES: usize = 4;

pub fn lines(view: &SessionView, models: Option<&Models>, width: usize) -> Vec<Line<'static>> {
    let mut out = Vec::new();
    if let Some(SessionReport::Calibration(report)) = &view.info.result {
        return table::report(&report.headline(), &report.tables(), width, |k, i| {
            k > 0 || report.trials.get(i).is_some_and(|t| t.structure.correct)
        });
    }
    let doing = view.info.message.clone().unwrap_or_default();
    out.push(Line::from(
        cut(
            &format!(
                "calibration {} {:.0} %: {doing}",
                view.info.status,
                view.info.progress * 100.0
            ),
            width,
        )
        .bold(),
    ));
    let schema = models.and_then(|m| {
        m.objects.iter().find_map(|o| match o {
            ObjectModel::BodySchema(b) => Some(b),
            _ => None,
        })
    });
    match schema {
        Some(s) => {
            let head = format!(
                "body schema after {} samples: {}",
                s.samples,
                if s.valid {
                    "valid"
                } else {
                    "NOT valid: repairing"
                }
            );
            out.push(Line::from(if s.valid {
                cut(&head, width).green()
            } else {
                cut(&head, width).red()
            }));
            if let Some(e) = s.prediction_error_m {
                out.push(Line::from(cut(
                    &format!("tool prediction error now {:.1} mm", e * 1e3),
                    width,
                )));
            }
            if !s.faults.is_empty() {
                out.push(Line::from(
                    cut(&format!("faults: {}", s.faults.join(", ")), width).yellow(),
                ));
            }
            if let Some(f) = s.flagged.last() {
                out.push(Line::from(cut(&format!("flagged: {f}"), width).red()));
            }
            if s.edges.is_empty() {
                out.push(Line::from(cut("no spanning tree yet", width).dark_gray()));
            }
            for e in &s.edges {
                let actions = if e.actions.is_empty() {
                    "rigid".to_owned()
                } else {
                    e.actions.join(" ")
                };
                let residual = e
                    .residual_m
                    .map(|r| format!(" {:.1} mm", r * 1e3))
                    .unwrap_or_default();
                out.push(Line::from(cut(
                    &format!(
                        "  {} -> {}  [{actions}] {}{residual}",
                        e.parent, e.child, e.model
                    ),
                    width,
                )));
            }
        }
        None => out.push(Line::from(
            cut("the body schema follows while the session babbles", width).dark_gray(),
        )),
    }
    for l in view.log.iter().rev().take(LOG_LINES).rev() {
        out.push(Line::from(cut(l, width).dark_gray()));
    }
    out
}
