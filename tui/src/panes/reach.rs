//! The reach pane: the headline (handles touched), each trial's table of objects with the
//! missed ones in red, and the handles found so far once fetched (`m`).

use mantis_engine::{Models, SessionReport, SessionView};
use ratatui::style::{Color, Style, Stylize};
use ratatui::text::Line;

use super::table::{self, cut};

pub fn lines(view: &SessionView, models: Option<&Models>, width: usize) -> Vec<Line<'static>> {
    let mut out = Vec::new();
    if let Some(SessionReport::Reach(report)) = &view.info.result {
        out.push(Line::from(cut(&report.headline(), width).bold()));
        let sweeps = report.sweeps();
        for (t, (tbl, (_, objects))) in report.tables().iter().zip(&sweeps).enumerate() {
            if sweeps.len() > 1 {
                out.push(Line::from(cut(&format!("trial {}", t + 1), width)));
            }
            out.extend(table::lines(tbl, width, |i| {
                if objects.get(i).is_some_and(|o| o.reached) {
                    Style::new()
                } else {
                    Style::new().fg(Color::Red)
                }
            }));
        }
    } else {
        let doing = view.info.message.clone().unwrap_or_default();
        out.push(Line::from(
            cut(&format!("reach {}: {doing}", view.info.status), width).bold(),
        ));
    }
    match models {
        Some(models) => {
            let tables = models.tables();
            if tables.is_empty() {
                out.push(Line::from(cut("no handle found yet", width).dark_gray()));
            }
            for t in &tables {
                out.push(Line::from(cut(&t.title, width).bold()));
                out.extend(table::lines(t, width, |_| Style::new()));
            }
        }
        None => out.push(Line::from(
            cut("m fetches the handles found so far", width).dark_gray(),
        )),
    }
    out
}
