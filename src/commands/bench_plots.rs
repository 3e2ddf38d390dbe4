//! SVG figures for `mantis bench articulation`: each experiment hands over its series and this
//! draws them (plotters, SVG backend only, so no font or image library is needed).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use plotters::prelude::*;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// Lines through the points, with a marker at each.
    Lines,
    /// Markers only (reference values, such as the thesis's).
    Points,
    /// A staircase: each value holds until the next x (a selection as samples arrive).
    Steps,
}

#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Self {
        Self {
            name: name.into(),
            points,
            style,
        }
    }
}

/// One figure: axes (linear or log10), optional category names for a y axis of indices (the
/// selected model), and its series.
#[derive(Clone, Debug)]
pub struct Figure {
    /// File name in the output directory, `fig_4_xx_name.svg`.
    pub file: &'static str,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    pub y_categories: Option<Vec<&'static str>>,
    pub series: Vec<Series>,
}

impl Figure {
    pub fn new(file: &'static str, title: impl Into<String>, x: &str, y: &str) -> Self {
        Self {
            file,
            title: title.into(),
            x_label: x.to_string(),
            y_label: y.to_string(),
            x_log: false,
            y_log: false,
            y_categories: None,
            series: Vec::new(),
        }
    }

    pub fn log_x(mut self) -> Self {
        self.x_log = true;
        self
    }

    pub fn log_y(mut self) -> Self {
        self.y_log = true;
        self
    }

    pub fn categories(mut self, names: Vec<&'static str>) -> Self {
        self.y_categories = Some(names);
        self
    }

    pub fn with(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// One line per name, from the matching entry of `series`.
    pub fn with_lines<N: Into<String>>(
        self,
        names: impl IntoIterator<Item = N>,
        series: &[Vec<(f64, f64)>],
    ) -> Self {
        names
            .into_iter()
            .zip(series)
            .fold(self, |fig, (name, points)| {
                fig.with(Series::new(name, points.clone(), Style::Lines))
            })
    }
}

fn label(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e4).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The staircase through `points` (sorted by x).
fn steps(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(2 * points.len());
    for (k, &(x, y)) in points.iter().enumerate() {
        if k > 0 {
            out.push((x, points[k - 1].1));
        }
        out.push((x, y));
    }
    out
}

/// Draw `fig` into `dir/fig.file`. Points that are not finite (or not positive on a log axis)
/// are left out; a figure with none left is an error naming it.
pub fn write_svg(fig: &Figure, dir: &Path) -> anyhow::Result<PathBuf> {
    let path = dir.join(fig.file);
    let keep = |&(x, y): &(f64, f64)| {
        x.is_finite() && y.is_finite() && (!fig.x_log || x > 0.0) && (!fig.y_log || y > 0.0)
    };
    let to_axes = |(x, y): (f64, f64)| {
        (
            if fig.x_log { x.log10() } else { x },
            if fig.y_log { y.log10() } else { y },
        )
    };
    let series: Vec<Vec<(f64, f64)>> = fig
        .series
        .iter()
        .map(|s| s.points.iter().copied().filter(keep).map(to_axes).collect())
        .collect();
    let all: Vec<(f64, f64)> = series.iter().flatten().copied().collect();
    if all.is_empty() {
        bail!("figure {}: no finite points to draw", fig.file);
    }
    let span = |v: Vec<f64>| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let pad = if hi - lo > 1e-12 {
            0.05 * (hi - lo)
        } else {
            0.5
        };
        (lo - pad, hi + pad)
    };
    let (x0, x1) = span(all.iter().map(|p| p.0).collect());
    let (y0, y1) = match &fig.y_categories {
        Some(c) => (-0.5, c.len() as f64 - 0.5),
        None => span(all.iter().map(|p| p.1).collect()),
    };
    let out = path.clone();
    let root = SVGBackend::new(&out, (820, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&fig.title, ("sans-serif", 17))
        .margin(14)
        .x_label_area_size(46)
        .y_label_area_size(78)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let x_fmt = |v: &f64| label(if fig.x_log { 10f64.powf(*v) } else { *v });
    let y_fmt = |v: &f64| match &fig.y_categories {
        Some(names) => {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].to_string()
            } else {
                String::new()
            }
        }
        None => label(if fig.y_log { 10f64.powf(*v) } else { *v }),
    };
    let y_labels = fig.y_categories.as_ref().map_or(8, Vec::len);
    chart
        .configure_mesh()
        .x_desc(fig.x_label.as_str())
        .y_desc(fig.y_label.as_str())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .y_labels(y_labels)
        .draw()?;
    for (i, (s, points)) in fig.series.iter().zip(series).enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let line = color.stroke_width(2);
        match s.style {
            Style::Lines | Style::Steps => {
                let path = if s.style == Style::Steps {
                    steps(&points)
                } else {
                    points.clone()
                };
                chart
                    .draw_series(LineSeries::new(path, line))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], line));
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
            }
            Style::Points => {
                chart
                    .draw_series(points.iter().map(|&p| Cross::new(p, 6, line)))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| Cross::new((x + 11, y), 6, line));
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_hold_each_value_until_the_next_x() {
        assert_eq!(
            steps(&[(1.0, 0.0), (3.0, 2.0), (4.0, 1.0)]),
            vec![(1.0, 0.0), (3.0, 0.0), (3.0, 2.0), (4.0, 2.0), (4.0, 1.0)]
        );
    }

    #[test]
    fn a_figure_is_an_svg_with_its_title_labels_and_series() {
        let dir = tempfile::tempdir().unwrap();
        let fig = Figure::new("fig_test.svg", "Noise sweep", "σ [m]", "error [m]")
            .log_x()
            .log_y()
            .with(Series::new(
                "revolute",
                vec![(0.001, 2e-4), (0.01, 2e-3), (0.1, 0.02), (0.5, f64::NAN)],
                Style::Lines,
            ))
            .with(Series::new("thesis", vec![(0.01, 1e-3)], Style::Points));
        let path = write_svg(&fig, dir.path()).unwrap();
        let svg = std::fs::read_to_string(path).unwrap();
        assert!(svg.starts_with("<svg"));
        for text in ["Noise sweep", "σ [m]", "error [m]", "revolute", "thesis"] {
            assert!(svg.contains(text), "{text} missing");
        }
        assert!(svg.contains("<polyline"));
        let empty = Figure::new("fig_empty.svg", "t", "x", "y")
            .log_y()
            .with(Series::new("s", vec![(1.0, 0.0)], Style::Lines));
        let err = write_svg(&empty, dir.path()).unwrap_err().to_string();
        assert!(err.contains("fig_empty.svg"), "{err}");
    }
}
