//! Results as people read them: a titled table whose columns carry their units, with the
//! digits chosen by the session kind. `mantis run --format text` prints it and the console
//! draws the same lines, so both show the same rows.

use std::fmt::{self, Write as _};

use serde::Serialize;

/// Where a column's cells sit: text on the left, numbers on the right.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Align {
    Left,
    Right,
}

/// One column: its name, the unit of its numbers, its alignment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Column {
    pub name: String,
    pub unit: Option<String>,
    pub align: Align,
}

impl Column {
    /// A column of words (names, yes/no, notes), left-aligned.
    pub fn text(name: &str) -> Column {
        Column {
            name: name.to_owned(),
            unit: None,
            align: Align::Left,
        }
    }

    /// A column of numbers in `unit`, right-aligned.
    pub fn number(name: &str, unit: &str) -> Column {
        Column {
            name: name.to_owned(),
            unit: Some(unit.to_owned()),
            align: Align::Right,
        }
    }

    /// The heading: the name with its unit, as the JSON keys spell it (`distance_mm`).
    pub fn heading(&self) -> String {
        match &self.unit {
            Some(unit) => format!("{}_{unit}", self.name),
            None => self.name.clone(),
        }
    }
}

/// A table of a session's report: a title, columns, rows of formatted cells, and notes
/// under it (totals, tolerances).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReportTable {
    pub title: String,
    pub columns: Vec<Column>,
    pub rows: Vec<Vec<String>>,
    pub notes: Vec<String>,
}

/// A table laid out for a given width: the heading and row lines of the columns that fit.
#[derive(Clone, Debug, PartialEq)]
pub struct TableLines {
    pub heading: String,
    pub rows: Vec<String>,
    /// Trailing columns left out for lack of width.
    pub hidden_columns: usize,
}

/// Between two columns.
const GAP: &str = "  ";
/// A last column narrower than this is left out rather than cut.
const MIN_CUT_WIDTH: usize = 8;

fn width_of(s: &str) -> usize {
    s.chars().count()
}

/// `s` cut to `width` characters, the cut marked with an ellipsis.
fn cut(s: &str, width: usize) -> String {
    if width_of(s) <= width {
        return s.to_owned();
    }
    let kept: String = s.chars().take(width.saturating_sub(1)).collect();
    format!("{}…", kept.trim_end())
}

impl ReportTable {
    pub fn new(title: impl Into<String>, columns: Vec<Column>) -> ReportTable {
        ReportTable {
            title: title.into(),
            columns,
            rows: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// Adds a row; a row shorter than the columns is padded with empty cells.
    pub fn push_row(&mut self, mut cells: Vec<String>) {
        debug_assert!(cells.len() <= self.columns.len(), "more cells than columns");
        cells.resize(self.columns.len(), String::new());
        self.rows.push(cells);
    }

    /// Each column's width: its heading or its widest cell.
    pub fn widths(&self) -> Vec<usize> {
        self.columns
            .iter()
            .enumerate()
            .map(|(i, c)| {
                self.rows
                    .iter()
                    .filter_map(|r| r.get(i))
                    .map(|s| width_of(s))
                    .fold(width_of(&c.heading()), usize::max)
            })
            .collect()
    }

    /// The heading and rows aligned in columns. With `max_width`, only the leading columns
    /// that fit are kept (the last kept one may be cut, marked `…`).
    pub fn lines(&self, max_width: Option<usize>) -> TableLines {
        let mut widths = self.widths();
        let mut kept = widths.len();
        if let Some(max) = max_width {
            let mut used = 0;
            for (i, w) in widths.iter_mut().enumerate() {
                let gap = if i == 0 { 0 } else { GAP.len() };
                let room = max.saturating_sub(used + gap);
                if *w <= room {
                    used += gap + *w;
                    continue;
                }
                if room >= MIN_CUT_WIDTH || i == 0 {
                    *w = room;
                    kept = i + 1;
                } else {
                    kept = i;
                }
                break;
            }
        }
        let line = |cells: Vec<String>| {
            let mut out = String::new();
            for (i, (cell, w)) in cells.iter().zip(&widths).take(kept).enumerate() {
                if i > 0 {
                    out.push_str(GAP);
                }
                let cell = cut(cell, *w);
                let _ = match self.columns[i].align {
                    Align::Left => write!(out, "{cell:<w$}"),
                    Align::Right => write!(out, "{cell:>w$}"),
                };
            }
            out.trim_end().to_owned()
        };
        TableLines {
            heading: line(self.columns.iter().map(Column::heading).collect()),
            rows: self.rows.iter().map(|r| line(r.clone())).collect(),
            hidden_columns: self.columns.len() - kept,
        }
    }
}

/// The title, the heading, the rows and the notes, one per line.
impl fmt::Display for ReportTable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let lines = self.lines(None);
        writeln!(f, "{}", self.title)?;
        writeln!(f, "{}", lines.heading)?;
        for row in &lines.rows {
            writeln!(f, "{row}")?;
        }
        for note in &self.notes {
            writeln!(f, "{note}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> ReportTable {
        let mut t = ReportTable::new(
            "reach: pr2 in kitchen",
            vec![
                Column::text("object"),
                Column::number("distance", "mm"),
                Column::text("note"),
            ],
        );
        t.push_row(vec!["drawer".into(), "4.2".into()]);
        t.push_row(vec![
            "fridge_door".into(),
            "31.0".into(),
            "the tool stopped short".into(),
        ]);
        t.notes.push("1/2 reached".into());
        t
    }

    #[test]
    fn columns_are_aligned_with_units_in_the_heading() {
        let text = table().to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines,
            [
                "reach: pr2 in kitchen",
                "object       distance_mm  note",
                "drawer               4.2",
                "fridge_door         31.0  the tool stopped short",
                "1/2 reached",
            ]
        );
    }

    #[test]
    fn a_narrow_width_keeps_the_leading_columns() {
        let t = table();
        let cut = t.lines(Some(36));
        assert_eq!(cut.hidden_columns, 0);
        assert_eq!(cut.rows[1], "fridge_door         31.0  the tool…");
        assert!(cut.rows.iter().all(|r| r.chars().count() <= 36));
        let narrow = t.lines(Some(28));
        assert_eq!(narrow.hidden_columns, 1);
        assert_eq!(narrow.heading, "object       distance_mm");
        let tiny = t.lines(Some(5));
        assert_eq!((tiny.hidden_columns, tiny.rows[1].as_str()), (2, "frid…"));
    }
}
