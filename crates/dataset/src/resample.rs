//! One rate for every episode: LeRobot indexes frames by `timestamp = frame_index / fps`,
//! so a demonstration recorded at an uneven or different rate is resampled by linear
//! interpolation (every column, the gripper too). Pure functions.

use mantis_store::DemoSeries;

/// The median time between two samples over all the series (`None` if none has two).
pub fn median_interval_s<'a>(series: impl IntoIterator<Item = &'a DemoSeries>) -> Option<f64> {
    let mut dts: Vec<f64> = series
        .into_iter()
        .flat_map(|s| s.t_s.windows(2).map(|w| w[1] - w[0]))
        .collect();
    if dts.is_empty() {
        return None;
    }
    dts.sort_by(f64::total_cmp);
    let n = dts.len();
    Some(if n % 2 == 1 {
        dts[n / 2]
    } else {
        0.5 * (dts[n / 2 - 1] + dts[n / 2])
    })
}

/// The dataset rate when none is given: the median sampling rate, rounded to whole hertz
/// (LeRobot's `fps` is an integer), at least 1 Hz.
pub fn default_fps<'a>(series: impl IntoIterator<Item = &'a DemoSeries>) -> Option<f64> {
    median_interval_s(series).map(|dt| (1.0 / dt).round().max(1.0))
}

/// The series at `fps` from its first sample: times `k / fps` (from 0) up to its duration,
/// each row interpolated linearly between the two samples around it.
pub fn resample(series: &DemoSeries, fps: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
    let t = &series.t_s;
    let Some(&t0) = t.first() else {
        return (vec![], vec![]);
    };
    let duration = t[t.len() - 1] - t0;
    // A small tolerance so that a 2 s demo at 10 Hz has 21 frames despite rounding.
    let frames = (duration * fps + 1e-6).floor() as usize + 1;
    let mut j = 0;
    let mut times = Vec::with_capacity(frames);
    let mut rows = Vec::with_capacity(frames);
    for k in 0..frames {
        let tk = k as f64 / fps;
        let at = (t0 + tk).min(t[t.len() - 1]);
        while j + 1 < t.len() - 1 && t[j + 1] <= at {
            j += 1;
        }
        let row = if j + 1 >= t.len() {
            series.rows[j].clone()
        } else {
            let w = ((at - t[j]) / (t[j + 1] - t[j])).clamp(0.0, 1.0);
            series.rows[j]
                .iter()
                .zip(&series.rows[j + 1])
                .map(|(a, b)| a + w * (b - a))
                .collect()
        };
        times.push(tk);
        rows.push(row);
    }
    (times, rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(t_s: Vec<f64>) -> DemoSeries {
        DemoSeries {
            columns: vec!["x".into(), "gripper".into()],
            rows: t_s
                .iter()
                .map(|t| vec![2.0 * t, if *t < 0.5 { 0.0 } else { 1.0 }])
                .collect(),
            t_s,
        }
    }

    #[test]
    fn linear_data_resamples_exactly_and_the_ends_are_kept() {
        let s = series(vec![1.0, 1.3, 1.35, 2.0]);
        let (t, rows) = resample(&s, 10.0);
        assert_eq!(t.len(), 11);
        for (tk, r) in t.iter().zip(&rows) {
            assert!((r[0] - 2.0 * (1.0 + tk)).abs() < 1e-12, "{tk} {r:?}");
        }
        assert_eq!(rows[0][0], 2.0);
        assert!((rows[10][0] - 4.0).abs() < 1e-12);
        let one = series(vec![0.0]);
        assert_eq!(resample(&one, 30.0).0, [0.0]);
    }

    #[test]
    fn the_gripper_is_interpolated_too() {
        let s = series(vec![0.0, 0.4, 0.6, 1.0]);
        let (_, rows) = resample(&s, 10.0);
        assert_eq!(rows[4][1], 0.0);
        assert!((rows[5][1] - 0.5).abs() < 1e-12);
        assert_eq!(rows[6][1], 1.0);
    }

    #[test]
    fn the_default_rate_is_the_rounded_median() {
        let a = series((0..10).map(|i| i as f64 / 29.7).collect());
        let b = series(vec![0.0, 1.0]);
        assert_eq!(default_fps([&a, &b]), Some(30.0));
        assert_eq!(default_fps([&series(vec![0.0])]), None);
        assert_eq!(default_fps([&series(vec![0.0, 5.0])]), Some(1.0));
    }
}
