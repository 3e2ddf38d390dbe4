//! A report table as pane lines: the engine's own alignment, cut to the pane's width, the
//! heading in bold and a last line saying how many columns did not fit (`mantis run
//! --format text` prints them all).

use mantis_engine::ReportTable;
use ratatui::style::{Style, Stylize};
use ratatui::text::Line;

/// The heading and rows of `table` in `width` characters; `row_style` picks each row's
/// style by its index.
pub fn lines(
    table: &ReportTable,
    width: usize,
    row_style: impl Fn(usize) -> Style,
) -> Vec<Line<'static>> {
    let laid = table.lines(Some(width));
    let mut out = vec![Line::from(laid.heading.clone().bold())];
    for (i, row) in laid.rows.into_iter().enumerate() {
        out.push(Line::styled(row, row_style(i)));
    }
    if laid.hidden_columns > 0 {
        let more = format!("+{} columns off-screen", laid.hidden_columns);
        out.push(Line::from(cut(&more, width).dark_gray()));
    }
    out
}

/// A finished session's report: its headline in bold, then each table (the first one's
/// title is the headline's, the others' in bold); a row is red unless `good(table, row)`.
pub fn report(
    headline: &str,
    tables: &[ReportTable],
    width: usize,
    good: impl Fn(usize, usize) -> bool,
) -> Vec<Line<'static>> {
    let mut out = vec![Line::from(cut(headline, width).bold())];
    for (k, tbl) in tables.iter().enumerate() {
        if k > 0 {
            out.push(Line::from(cut(&tbl.title, width).bold()));
        }
        out.extend(lines(tbl, width, |i| {
            if good(k, i) {
                Style::new()
            } else {
                Style::new().fg(ratatui::style::Color::Red)
            }
        }));
    }
    out
}

/// `text` in at most `width` characters, a cut marked `…`.
pub fn cut(text: &str, width: usize) -> String {
    if text.chars().count() <= width {
        return text.to_owned();
    }
    let kept: String = text.chars().take(width.saturating_sub(1)).collect();
    format!("{}…", kept.trim_end())
}
