//! The door pane: while the session runs, the live model of the object being opened (phase,
//! the model driving the arm, the opening it says, samples, force, every candidate's BIC),
//! refreshed by the console every half second; once done, the headline and the trials'
//! table with the failed ones in red, and the priors' benefit when measured.

use mantis_engine::{Models, SessionReport, SessionView};
use ratatui::style::{Color, Style, Stylize};
use ratatui::text::Line;

use super::table::{self, cut};

pub fn lines(view: &SessionView, models: Option<&Models>, width: usize) -> Vec<Line<'static>> {
    let mut out = Vec::new();
    if let Some(SessionReport::Door(report)) = &view.info.result {
        out.push(Line::from(cut(&report.headline(), width).bold()));
        for (k, tbl) in report.tables().iter().enumerate() {
            if k > 0 {
                out.push(Line::from(cut(&tbl.title, width).bold()));
            }
            out.extend(table::lines(tbl, width, |i| {
                if k > 0 || report.trials.get(i).is_some_and(|t| t.success) {
                    Style::new()
                } else {
                    Style::new().fg(Color::Red)
                }
            }));
        }
    } else {
        let doing = view.info.message.clone().unwrap_or_default();
        out.push(Line::from(
            cut(
                &format!(
                    "door {} {:.0} %: {doing}",
                    view.info.status,
                    view.info.progress * 100.0
                ),
                width,
            )
            .bold(),
        ));
    }
    match models {
        Some(models) => {
            let tables = models.tables();
            if tables.is_empty() {
                out.push(Line::from(cut("no model learned yet", width).dark_gray()));
            }
            for t in &tables {
                out.push(Line::from(cut(&t.title, width).bold()));
                out.extend(table::lines(t, width, |_| Style::new()));
            }
            let prior = models
                .objects
                .iter()
                .any(|m| matches!(m, mantis_engine::ObjectModel::Articulation(a) if a.used_prior));
            if prior {
                out.push(Line::from(
                    cut("* driven by a prior from earlier openings", width).dark_gray(),
                ));
            }
        }
        None => out.push(Line::from(
            cut("the learned models follow while the session runs", width).dark_gray(),
        )),
    }
    out
}
