//! Trimming the idle start and end of a demonstration. A teacher starts the recording and
//! then reaches for the hand-held marker, and stops it a while after letting go: those
//! still frames carry no information about the task but stretch every time alignment
//! (DTW) and time-indexed model, so they are cut before learning. Pure functions on a
//! [`DemoSeries`]; the CLI stores the result with `update_demonstration_data`.

use crate::demo_io::DemoSeries;

/// The speed (m/s, or units per second of the data) below which a frame counts as idle.
pub const DEFAULT_IDLE_SPEED: f64 = 0.01;

/// The speed of each segment `i → i+1`: the hand's (`hand.x/.y/.z`, Euclidean) when the
/// series has the teaching columns, else the fastest single column's.
pub fn segment_speeds(series: &DemoSeries) -> Vec<f64> {
    let col = |name: &str| series.columns.iter().position(|c| c == name);
    let hand = match (col("hand.x"), col("hand.y"), col("hand.z")) {
        (Some(x), Some(y), Some(z)) => Some([x, y, z]),
        _ => None,
    };
    series
        .rows
        .windows(2)
        .zip(series.t_s.windows(2))
        .map(|(r, t)| {
            let dt = t[1] - t[0];
            if let Some(h) = hand {
                h.iter()
                    .map(|&k| (r[1][k] - r[0][k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / dt
            } else {
                r[0].iter()
                    .zip(&r[1])
                    .map(|(a, b)| (b - a).abs() / dt)
                    .fold(0.0, f64::max)
            }
        })
        .collect()
}

/// The frames kept by [`trim_idle`] (first and last, inclusive), or `None` when nothing
/// moves at `speed_threshold` or faster.
pub fn moving_span(series: &DemoSeries, speed_threshold: f64) -> Option<(usize, usize)> {
    let speeds = segment_speeds(series);
    let first = speeds.iter().position(|v| *v >= speed_threshold)?;
    let last = speeds.iter().rposition(|v| *v >= speed_threshold)?;
    // Segment `first` starts at frame `first`: the one still frame kept before the motion;
    // segment `last` ends at frame `last + 1`, the one kept after it.
    Some((first, last + 1))
}

/// Drops the leading and trailing frames where the hand (or, without hand columns, every
/// column) moves slower than `speed_threshold`, keeping one still frame on each side.
/// Returns the trimmed series and how many frames were dropped at the front and the back.
/// A series in which nothing moves that fast is returned whole (`0, 0`): deciding that a
/// demonstration is empty is the user's call, not a trim's. Times are kept as they were.
pub fn trim_idle(series: &DemoSeries, speed_threshold: f64) -> (DemoSeries, usize, usize) {
    let n = series.t_s.len();
    let Some((first, last)) = moving_span(series, speed_threshold) else {
        return (series.clone(), 0, 0);
    };
    let trimmed = DemoSeries {
        columns: series.columns.clone(),
        t_s: series.t_s[first..=last].to_vec(),
        rows: series.rows[first..=last].to_vec(),
    };
    (trimmed, first, n - 1 - last)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(columns: &[&str], xs: &[f64]) -> DemoSeries {
        DemoSeries {
            columns: columns.iter().map(|c| (*c).to_owned()).collect(),
            t_s: (0..xs.len()).map(|i| i as f64 * 0.1).collect(),
            rows: xs
                .iter()
                .map(|x| {
                    let mut row = vec![*x; columns.len()];
                    // Objects and the gripper do not count when the hand is there.
                    if let Some(k) = columns.iter().position(|c| *c == "mug.x") {
                        row[k] = 100.0 * x;
                    }
                    row
                })
                .collect(),
        }
    }

    #[test]
    fn idle_frames_go_but_one_still_frame_stays_on_each_side() {
        // Still for 3 frames, moving 0.01 m per 0.1 s (0.1 m/s) for 4 segments, still for 2.
        let xs = [0.0, 0.0, 0.0, 0.01, 0.02, 0.03, 0.04, 0.04, 0.04];
        let s = series(&["hand.x", "hand.y", "hand.z", "gripper"], &xs);
        let (t, front, back) = trim_idle(&s, DEFAULT_IDLE_SPEED);
        assert_eq!((front, back), (2, 2));
        assert_eq!(t.t_s.len(), 5);
        assert_eq!(t.rows[0][0], 0.0);
        assert_eq!(t.rows.last().unwrap()[0], 0.04);
        assert_eq!(t.t_s[0], s.t_s[2]);
        assert!(t.validate(std::path::Path::new("t")).is_ok());
    }

    #[test]
    fn without_hand_columns_every_column_counts_and_still_series_stay_whole() {
        let s = series(&["x1", "x2"], &[1.0, 1.0, 1.0, 1.5, 2.0, 2.0]);
        assert_eq!(moving_span(&s, 0.01), Some((2, 4)));
        let (_, front, back) = trim_idle(&s, 0.01);
        assert_eq!((front, back), (2, 1));
        let still = series(&["x1"], &[1.0, 1.0, 1.0]);
        let (t, front, back) = trim_idle(&still, 0.01);
        assert_eq!((t, front, back), (still, 0, 0));
        let one = series(&["x1"], &[1.0]);
        assert_eq!(trim_idle(&one, 0.01).1, 0);
    }

    #[test]
    fn a_moving_object_does_not_keep_a_still_hand() {
        // The hand is still but the mug column moves fast: the hand decides.
        let xs = [0.0, 0.0, 0.0005, 0.02, 0.04, 0.0405, 0.041];
        let s = series(&["hand.x", "hand.y", "hand.z", "mug.x"], &xs);
        let (_, front, back) = trim_idle(&s, 0.05);
        assert_eq!((front, back), (2, 2));
    }
}
