//! Derivative dynamic time warping (Keogh & Pazzani 2001) to bring several demonstrations of
//! one task onto a common time base (sec. 8.1.1, "Aligning multiple demonstrations").
//!
//! DDTW compares the local *slopes* of two signals instead of their values, so that two
//! demonstrations that trace the same shape at a different place or speed are matched
//! feature to feature (peak to peak) rather than by their nearest values. The slope estimate
//! is Keogh & Pazzani's, `((q_i − q_{i−1}) + (q_{i+1} − q_{i−1})/2) / 2`, divided by the
//! sampling period so that demonstrations recorded at different rates compare in the same
//! units (for a uniform period it is exactly K&P's estimate over `dt`).
//!
//! The thesis does not say which demonstration it warps the others onto; we use the medoid
//! (the one with the smallest summed DDTW cost to all others) unless the caller picks one.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::demonstration::Demonstration;
use crate::error::{Result, TeachError, non_negative};

/// Local distance and search window of the warping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DtwConfig {
    /// Sakoe-Chiba band: cells farther than this many samples (of the longer sequence) from
    /// the straight diagonal are excluded. `None` searches the whole matrix. The cells the
    /// diagonal itself passes through are always allowed, so a path always exists.
    pub band_radius_steps: Option<usize>,
    /// Weight of each signal dimension in the local distance (e.g. to mix metres and
    /// radians, or to align on the end-effector channels only). `None` = all 1.
    pub dim_weights: Option<Vec<f64>>,
    /// Weight of the squared *value* difference added to the squared slope difference.
    /// 0 = pure DDTW as in the thesis; a small value disambiguates long flat segments.
    pub value_weight: f64,
}

impl Default for DtwConfig {
    fn default() -> Self {
        Self {
            band_radius_steps: None,
            dim_weights: None,
            value_weight: 0.0,
        }
    }
}

impl DtwConfig {
    pub fn validate(&self) -> Result<()> {
        non_negative("value_weight", self.value_weight)?;
        if let Some(w) = &self.dim_weights {
            for &v in w {
                non_negative("dim_weights[..]", v)?;
            }
            if w.iter().all(|&v| v == 0.0) {
                return Err(TeachError::InvalidConfig {
                    field: "dim_weights",
                    value: 0.0,
                    reason: "at least one weight must be > 0",
                });
            }
        }
        Ok(())
    }

    fn weights(&self, dim: usize) -> Result<Vec<f64>> {
        match &self.dim_weights {
            None => Ok(vec![1.0; dim]),
            Some(w) if w.len() == dim => Ok(w.clone()),
            Some(w) => Err(TeachError::DimensionMismatch {
                what: "dim_weights vs signal dimensions",
                expected: dim,
                got: w.len(),
            }),
        }
    }
}

/// A warping path: matched `(reference index, query index)` pairs from `(0, 0)` to
/// `(n − 1, m − 1)`, each step advancing one or both indices by one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WarpPath {
    pub pairs: Vec<(usize, usize)>,
    /// Sum of the local costs along the path (the minimum over all allowed paths).
    pub cost: f64,
}

/// Slope estimates of every dimension (one row per sample), per unit time. Needs 3 samples.
pub fn ddtw_derivatives(demo: &Demonstration) -> Result<DMatrix<f64>> {
    let n = demo.len();
    if n < 3 {
        return Err(TeachError::TooFewSamples {
            what: "demonstration for DDTW",
            samples: n,
            min: 3,
        });
    }
    let t = demo.time_s();
    let x = demo.values();
    let mut out = DMatrix::zeros(n, demo.dim());
    for i in 1..n - 1 {
        let back = t[i] - t[i - 1];
        let span = t[i + 1] - t[i - 1];
        for d in 0..demo.dim() {
            out[(i, d)] = f64::midpoint(
                (x[(i, d)] - x[(i - 1, d)]) / back,
                (x[(i + 1, d)] - x[(i - 1, d)]) / span,
            );
        }
    }
    // K&P: the end points take their neighbour's estimate.
    let first = out.row(1).into_owned();
    let last = out.row(n - 2).into_owned();
    out.set_row(0, &first);
    out.set_row(n - 1, &last);
    Ok(out)
}

/// Whether cell (i, j) of an n × m cost matrix lies in the Sakoe-Chiba band.
fn in_band(i: usize, j: usize, n: usize, m: usize, radius: Option<usize>) -> bool {
    let Some(r) = radius else { return true };
    let (n1, m1) = ((n - 1) as i128, (m - 1) as i128);
    if n1 == 0 || m1 == 0 {
        return true;
    }
    // |i − j·(n−1)/(m−1)| scaled by (m−1), i.e. distance from the diagonal in samples of
    // the first sequence; symmetric in the two sequences after the min/max below.
    let off = (i as i128 * m1 - j as i128 * n1).abs();
    off <= r as i128 * n1.min(m1) || off < n1.max(m1)
}

/// One column `j` of the accumulated DTW cost with the symmetric step pattern
/// {(1,0), (0,1), (1,1)}, from the column's local costs: each cell needs only the previous
/// column and the cell above it. Cells outside the band stay as they are (infinite). Errors
/// on a negative or non-finite local cost.
fn fill_column(
    j: usize,
    m: usize,
    band_radius_steps: Option<usize>,
    prev: Option<&[f64]>,
    local: &[f64],
    cur: &mut [f64],
) -> Result<()> {
    let n = cur.len();
    for i in 0..n {
        if band_radius_steps.is_some() && !in_band(i, j, n, m, band_radius_steps) {
            continue;
        }
        let c = local[i];
        if !(c.is_finite() && c >= 0.0) {
            return Err(TeachError::NonFiniteValue {
                what: "local cost (must be finite and >= 0)",
                index: i,
                dim: j,
                value: c,
            });
        }
        // Accumulated costs are never NaN (local costs are checked, sums of finite or
        // infinite non-negative values), so a plain comparison is the minimum.
        let min = |a: f64, b: f64| if a < b { a } else { b };
        let mut b = if i == 0 && j == 0 { 0.0 } else { f64::INFINITY };
        if let Some(prev) = prev {
            if i > 0 {
                b = min(b, prev[i - 1]);
            }
            b = min(b, prev[i]);
        }
        if i > 0 {
            b = min(b, cur[i - 1]);
        }
        cur[i] = b + c;
    }
    Ok(())
}

/// The whole accumulated cost matrix, column-major, for backtracking. `local(j, out)`
/// writes the local costs of column `j`.
fn accumulate_full(
    n: usize,
    m: usize,
    band_radius_steps: Option<usize>,
    mut local: impl FnMut(usize, &mut [f64]),
) -> Result<Vec<f64>> {
    let mut acc = vec![f64::INFINITY; n * m];
    let mut column = vec![0.0; n];
    for j in 0..m {
        local(j, &mut column);
        let (before, rest) = acc.split_at_mut(j * n);
        let prev = (j > 0).then(|| &before[(j - 1) * n..]);
        fill_column(j, m, band_radius_steps, prev, &column, &mut rest[..n])?;
    }
    Ok(acc)
}

/// Only the minimum path cost, in O(n) memory (the same sums as [`accumulate_full`]).
fn accumulate_cost(
    n: usize,
    m: usize,
    band_radius_steps: Option<usize>,
    mut local: impl FnMut(usize, &mut [f64]),
) -> Result<f64> {
    let mut prev = vec![f64::INFINITY; n];
    let mut cur = vec![f64::INFINITY; n];
    let mut column = vec![0.0; n];
    for j in 0..m {
        local(j, &mut column);
        cur.fill(f64::INFINITY);
        fill_column(
            j,
            m,
            band_radius_steps,
            (j > 0).then_some(prev.as_slice()),
            &column,
            &mut cur,
        )?;
        std::mem::swap(&mut prev, &mut cur);
    }
    Ok(prev[n - 1])
}

/// The minimum-cost path through an accumulated cost matrix from [`accumulate_full`].
fn backtrack(acc: &[f64], n: usize, m: usize) -> WarpPath {
    let at = |i: usize, j: usize| acc[i + j * n];
    let cost = at(n - 1, m - 1);
    debug_assert!(cost.is_finite(), "the band always contains a path");
    let mut pairs = vec![(n - 1, m - 1)];
    let (mut i, mut j) = (n - 1, m - 1);
    while i > 0 || j > 0 {
        // Diagonal first on ties: fewer, more even steps.
        let mut best = (f64::INFINITY, i, j);
        if i > 0 && j > 0 {
            best = (at(i - 1, j - 1), i - 1, j - 1);
        }
        if i > 0 && at(i - 1, j) < best.0 {
            best = (at(i - 1, j), i - 1, j);
        }
        if j > 0 && at(i, j - 1) < best.0 {
            best = (at(i, j - 1), i, j - 1);
        }
        (i, j) = (best.1, best.2);
        pairs.push((i, j));
    }
    pairs.reverse();
    WarpPath { pairs, cost }
}

/// Minimum-cost monotone path through a local cost matrix (rows: reference, columns: query)
/// with the symmetric step pattern {(1,0), (0,1), (1,1)}. Every cell inside the band must be
/// finite and ≥ 0; cells outside it are not read.
pub fn dtw_path(local_cost: &DMatrix<f64>, band_radius_steps: Option<usize>) -> Result<WarpPath> {
    let (n, m) = local_cost.shape();
    if n == 0 || m == 0 {
        return Err(TeachError::TooFewSamples {
            what: "cost matrix",
            samples: n.min(m),
            min: 1,
        });
    }
    let lc = local_cost.as_slice();
    let acc = accumulate_full(n, m, band_radius_steps, |j, out| {
        out.copy_from_slice(&lc[j * n..(j + 1) * n]);
    })?;
    Ok(backtrack(&acc, n, m))
}

/// A demonstration's DDTW inputs: per dimension with non-zero weight, its slopes (and its
/// values, if they are weighted) over the samples, so that a column of local costs is a
/// few passes over contiguous memory.
struct Prepared {
    len: usize,
    slopes: Vec<Vec<f64>>,
    values: Vec<Vec<f64>>,
}

/// The weighted dimensions and their weights.
fn weighted_dims(config: &DtwConfig, dim: usize) -> Result<(Vec<usize>, Vec<f64>)> {
    let w = config.weights(dim)?;
    let dims: Vec<usize> = (0..dim).filter(|&d| w[d] != 0.0).collect();
    let wk = dims.iter().map(|&d| w[d]).collect();
    Ok((dims, wk))
}

fn prepare(demo: &Demonstration, dims: &[usize], config: &DtwConfig) -> Result<Prepared> {
    let by_dim = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        dims.iter()
            .map(|&d| m.column(d).iter().copied().collect())
            .collect()
    };
    Ok(Prepared {
        len: demo.len(),
        slopes: by_dim(&ddtw_derivatives(demo)?),
        values: if config.value_weight > 0.0 {
            by_dim(demo.values())
        } else {
            Vec::new()
        },
    })
}

/// Writes the DDTW local costs of query sample `j` against every reference sample `i`:
/// Σ_d w_d · ((slope difference)² + value_weight · (value difference)²), over the weighted
/// dimensions, summed in dimension order.
fn local_costs<'a>(
    reference: &'a Prepared,
    query: &'a Prepared,
    weights: &'a [f64],
    value_weight: f64,
) -> impl FnMut(usize, &mut [f64]) + 'a {
    move |j, out| {
        out.fill(0.0);
        for (d, &w) in weights.iter().enumerate() {
            let q = query.slopes[d][j];
            if value_weight > 0.0 {
                let xq = query.values[d][j];
                for ((o, &r), &xr) in out
                    .iter_mut()
                    .zip(&reference.slopes[d])
                    .zip(&reference.values[d])
                {
                    *o += w * ((r - q).powi(2) + value_weight * (xr - xq).powi(2));
                }
            } else {
                for (o, &r) in out.iter_mut().zip(&reference.slopes[d]) {
                    *o += w * (r - q).powi(2);
                }
            }
        }
    }
}

fn check_dims(reference: &Demonstration, query: &Demonstration) -> Result<()> {
    if reference.dim() == query.dim() {
        Ok(())
    } else {
        Err(TeachError::DimensionMismatch {
            what: "query vs reference dimensions",
            expected: reference.dim(),
            got: query.dim(),
        })
    }
}

/// The DDTW local cost matrix between two demonstrations of equal dimension.
pub fn ddtw_cost_matrix(
    reference: &Demonstration,
    query: &Demonstration,
    config: &DtwConfig,
) -> Result<DMatrix<f64>> {
    config.validate()?;
    check_dims(reference, query)?;
    let (dims, w) = weighted_dims(config, reference.dim())?;
    let (r, q) = (
        prepare(reference, &dims, config)?,
        prepare(query, &dims, config)?,
    );
    let mut fill = local_costs(&r, &q, &w, config.value_weight);
    let mut cost = DMatrix::zeros(r.len, q.len);
    for (j, column) in cost.as_mut_slice().chunks_exact_mut(r.len).enumerate() {
        fill(j, column);
    }
    Ok(cost)
}

/// DDTW warping path of `query` onto `reference` (the local costs are computed column by
/// column as the path is accumulated; the same result as [`dtw_path`] of
/// [`ddtw_cost_matrix`]).
pub fn ddtw(
    reference: &Demonstration,
    query: &Demonstration,
    config: &DtwConfig,
) -> Result<WarpPath> {
    config.validate()?;
    check_dims(reference, query)?;
    let (dims, w) = weighted_dims(config, reference.dim())?;
    let (r, q) = (
        prepare(reference, &dims, config)?,
        prepare(query, &dims, config)?,
    );
    let acc = accumulate_full(
        r.len,
        q.len,
        config.band_radius_steps,
        local_costs(&r, &q, &w, config.value_weight),
    )?;
    Ok(backtrack(&acc, r.len, q.len))
}

/// Which demonstration defines the common time base.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReferenceChoice {
    /// The demonstration with the smallest summed DDTW cost to all others.
    Medoid,
    Index(usize),
}

/// Demonstrations warped onto one common time base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Alignment {
    pub reference_index: usize,
    /// The reference's time stamps shifted to start at 0 s.
    pub time_s: Vec<f64>,
    /// Per demonstration (input order): its path onto the reference (the reference's own
    /// path is the diagonal with cost 0).
    pub paths: Vec<WarpPath>,
    /// Per demonstration, per common time step: the demonstration's own time (from its
    /// start) matched to that step (mean over the matched samples) — the recovered warp.
    pub warped_time_s: Vec<Vec<f64>>,
    /// Per demonstration: its signal on the common time base (at each step, the mean of the
    /// samples matched to it).
    pub aligned: Vec<Demonstration>,
}

/// Warps every demonstration onto the reference with DDTW.
pub fn align_demonstrations(
    demos: &[Demonstration],
    reference: ReferenceChoice,
    config: &DtwConfig,
) -> Result<Alignment> {
    config.validate()?;
    if demos.is_empty() {
        return Err(TeachError::TooFew {
            what: "demonstrations",
            count: 0,
            min: 1,
        });
    }
    let reference_index = match reference {
        ReferenceChoice::Index(index) if index < demos.len() => index,
        ReferenceChoice::Index(index) => {
            return Err(TeachError::IndexOutOfRange {
                what: "demonstrations",
                index,
                count: demos.len(),
            });
        }
        ReferenceChoice::Medoid => medoid(demos, config)?,
    };
    let reference = &demos[reference_index];
    let time_s: Vec<f64> = reference.shifted_to_zero().time_s().to_vec();
    let mut paths = Vec::with_capacity(demos.len());
    let mut warped_time_s = Vec::with_capacity(demos.len());
    let mut aligned = Vec::with_capacity(demos.len());
    for (index, demo) in demos.iter().enumerate() {
        let path = if index == reference_index {
            // The reference onto itself: the diagonal at cost 0, which is what DDTW finds
            // (all other paths cost ≥ 0 and backtracking prefers the diagonal on ties).
            WarpPath {
                pairs: (0..demo.len()).map(|i| (i, i)).collect(),
                cost: 0.0,
            }
        } else {
            ddtw(reference, demo, config)?
        };
        let n = reference.len();
        let mut sum = DMatrix::<f64>::zeros(n, demo.dim());
        let mut t_sum = vec![0.0; n];
        let mut count = vec![0usize; n];
        let t0 = demo.time_s()[0];
        for &(i, j) in &path.pairs {
            let mut row = sum.row_mut(i);
            row += demo.values().row(j);
            t_sum[i] += demo.time_s()[j] - t0;
            count[i] += 1;
        }
        for i in 0..n {
            let c = count[i] as f64;
            let mut row = sum.row_mut(i);
            row /= c;
            t_sum[i] /= c;
        }
        aligned.push(Demonstration::new(time_s.clone(), sum)?);
        warped_time_s.push(t_sum);
        paths.push(path);
    }
    Ok(Alignment {
        reference_index,
        time_s,
        paths,
        warped_time_s,
        aligned,
    })
}

/// Index of the demonstration with the smallest summed DDTW cost to the others.
pub fn medoid(demos: &[Demonstration], config: &DtwConfig) -> Result<usize> {
    config.validate()?;
    let g = demos.len();
    let Some(first) = demos.first() else {
        return Ok(0);
    };
    for demo in demos {
        check_dims(first, demo)?;
    }
    let (dims, w) = weighted_dims(config, first.dim())?;
    let prepared = demos
        .iter()
        .map(|d| prepare(d, &dims, config))
        .collect::<Result<Vec<_>>>()?;
    let mut total = vec![0.0; g];
    for a in 0..g {
        for b in a + 1..g {
            // The symmetric step pattern and band make the cost symmetric. Only the cost
            // is needed: O(n) memory, the same sums as the path's.
            let (pa, pb) = (&prepared[a], &prepared[b]);
            let cost = accumulate_cost(
                pa.len,
                pb.len,
                config.band_radius_steps,
                local_costs(pa, pb, &w, config.value_weight),
            )?;
            total[a] += cost;
            total[b] += cost;
        }
    }
    Ok((0..g)
        .min_by(|&a, &b| total[a].total_cmp(&total[b]))
        .unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng, rngs::StdRng};

    /// Minimum path cost over every monotone path by exhaustive recursion.
    fn brute_force(c: &DMatrix<f64>, band: Option<usize>, i: usize, j: usize) -> f64 {
        let (n, m) = c.shape();
        if !in_band(i, j, n, m, band) {
            return f64::INFINITY;
        }
        if i == n - 1 && j == m - 1 {
            return c[(i, j)];
        }
        let mut best = f64::INFINITY;
        if i + 1 < n {
            best = best.min(brute_force(c, band, i + 1, j));
        }
        if j + 1 < m {
            best = best.min(brute_force(c, band, i, j + 1));
        }
        if i + 1 < n && j + 1 < m {
            best = best.min(brute_force(c, band, i + 1, j + 1));
        }
        c[(i, j)] + best
    }

    fn check_path(path: &WarpPath, c: &DMatrix<f64>, band: Option<usize>) {
        let (n, m) = c.shape();
        assert_eq!(path.pairs[0], (0, 0));
        assert_eq!(*path.pairs.last().unwrap(), (n - 1, m - 1));
        for w in path.pairs.windows(2) {
            let (di, dj) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
            assert!(matches!((di, dj), (1, 0 | 1) | (0, 1)));
        }
        assert!(path.pairs.iter().all(|&(i, j)| in_band(i, j, n, m, band)));
        let along: f64 = path.pairs.iter().map(|&(i, j)| c[(i, j)]).sum();
        assert!((along - path.cost).abs() < 1e-12);
    }

    #[test]
    fn dtw_matches_brute_force_on_tiny_matrices() {
        let mut rng = StdRng::seed_from_u64(3);
        for trial in 0..60 {
            let n = 1 + trial % 5;
            let m = 1 + (trial / 5) % 6;
            let c = DMatrix::from_fn(n, m, |_, _| rng.random::<f64>());
            for band in [None, Some(0), Some(1), Some(2)] {
                let path = dtw_path(&c, band).unwrap();
                check_path(&path, &c, band);
                let brute = brute_force(&c, band, 0, 0);
                assert!((path.cost - brute).abs() < 1e-12, "{n}x{m} band {band:?}");
                // Swapping the sequences transposes the problem, not its optimum.
                let swapped = dtw_path(&c.transpose(), band).unwrap();
                assert!((swapped.cost - path.cost).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn band_zero_on_square_matrix_is_the_diagonal() {
        let c = DMatrix::from_fn(6, 6, |i, j| if i == j { 5.0 } else { 0.0 });
        let path = dtw_path(&c, Some(0)).unwrap();
        assert_eq!(path.pairs, (0..6).map(|i| (i, i)).collect::<Vec<_>>());
        assert!(dtw_path(&c, None).unwrap().cost < path.cost);
    }

    fn shape(t: f64) -> [f64; 2] {
        let p = std::f64::consts::PI;
        [(p * t).sin() + 0.3 * t, 0.5 * (2.0 * p * t).sin()]
    }

    /// A monotone warp of [0, 2] onto itself; the query's speed is (1 ± amplitude·π) times
    /// the reference's.
    fn warp(s: f64, amplitude: f64) -> f64 {
        s + amplitude * (std::f64::consts::PI * s).sin()
    }

    /// Worst error of the recovered warp (s), RMS value error after alignment relative to
    /// before, and the sample period.
    fn recover_warp(amplitude: f64, config: &DtwConfig) -> (f64, f64, f64) {
        let n = 150;
        let dt = 2.0 / (n - 1) as f64;
        let times: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let sampled = |f: &dyn Fn(f64) -> f64| {
            let rows: Vec<Vec<f64>> = times.iter().map(|&t| shape(f(t)).to_vec()).collect();
            Demonstration::from_rows(times.clone(), &rows).unwrap()
        };
        let reference = sampled(&|t| t);
        // The query at its own time s shows the reference at time warp(s).
        let query = sampled(&|s| warp(s, amplitude));
        let alignment = align_demonstrations(
            &[reference.clone(), query.clone()],
            ReferenceChoice::Index(0),
            config,
        )
        .unwrap();
        assert_eq!(alignment.paths[0].cost, 0.0);
        assert_eq!(alignment.aligned[0], reference);
        let mut worst_time = 0.0f64;
        let (mut sq_aligned, mut sq_raw) = (0.0, 0.0);
        for (i, &t) in times.iter().enumerate() {
            // Invert the warp by bisection: the query time showing reference time t.
            let (mut lo, mut hi) = (0.0, 2.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if warp(mid, amplitude) < t {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            worst_time = worst_time.max((alignment.warped_time_s[1][i] - lo).abs());
            sq_aligned += (alignment.aligned[1].sample(i) - reference.sample(i)).norm_squared();
            sq_raw += (query.sample(i) - reference.sample(i)).norm_squared();
        }
        (worst_time, (sq_aligned / sq_raw).sqrt(), dt)
    }

    #[test]
    fn aligning_a_warped_copy_recovers_the_warp() {
        // Pure DDTW, speed within ±16 %. Where the slopes barely change (t ≈ 1) and at the
        // ends (copied slope estimates) DDTW cannot localise better than a few samples.
        let (time_err, value_err, dt) = recover_warp(0.05, &DtwConfig::default());
        eprintln!(
            "mild warp: pure DDTW error {time_err:.3} s = {:.1} samples, relative value error {value_err:.3}",
            time_err / dt
        );
        assert!(time_err < 4.0 * dt, "warp error {time_err} s (dt {dt})");
        assert!(value_err < 1.0, "relative value error {value_err}");
        // Speed within ±47 %: slopes then differ by up to half, which pure DDTW (squared slope
        // difference) resists; the value term restores the alignment.
        let (pure_err, _, _) = recover_warp(0.15, &DtwConfig::default());
        // Slopes here are ~3 /s and a 0.1 s lag moves values by ~0.3, so the value term needs
        // a weight of order (slope/value)² ≈ 100 s⁻² to matter.
        let hybrid = DtwConfig {
            value_weight: 100.0,
            ..DtwConfig::default()
        };
        let (time_err, value_err, dt) = recover_warp(0.15, &hybrid);
        eprintln!(
            "strong warp: pure DDTW error {pure_err:.3} s, with value term {time_err:.3} s, relative value error {value_err:.3}"
        );
        assert!(time_err < 3.0 * dt, "warp error {time_err} s (dt {dt})");
        assert!(value_err < 0.2, "relative value error {value_err}");
    }

    /// The fused DDTW (costs computed column by column) and the cost-only accumulation of
    /// the medoid agree exactly with the explicit cost matrix and its path, and the matrix
    /// with the formula w_d · (slope² + value_weight · value²) cell by cell.
    #[test]
    fn fused_ddtw_matches_the_explicit_matrix() {
        let mut rng = StdRng::seed_from_u64(11);
        let mut demo = |n: usize| {
            let times: Vec<f64> = (0..n).map(|k| 0.1 * k as f64).collect();
            let rows: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..3).map(|_| rng.random_range(-1.0..1.0)).collect())
                .collect();
            Demonstration::from_rows(times, &rows).unwrap()
        };
        let (a, b) = (demo(23), demo(31));
        for config in [
            DtwConfig::default(),
            DtwConfig {
                band_radius_steps: Some(4),
                dim_weights: Some(vec![0.5, 0.0, 2.0]),
                value_weight: 0.3,
            },
        ] {
            let c = ddtw_cost_matrix(&a, &b, &config).unwrap();
            let (da, db) = (ddtw_derivatives(&a).unwrap(), ddtw_derivatives(&b).unwrap());
            let w = config.weights(3).unwrap();
            for i in 0..a.len() {
                for j in 0..b.len() {
                    let expected: f64 = (0..3)
                        .map(|d| {
                            w[d] * ((da[(i, d)] - db[(j, d)]).powi(2)
                                + config.value_weight
                                    * (a.values()[(i, d)] - b.values()[(j, d)]).powi(2))
                        })
                        .sum();
                    assert!((c[(i, j)] - expected).abs() <= 1e-12 * expected.max(1.0));
                }
            }
            let path = dtw_path(&c, config.band_radius_steps).unwrap();
            assert_eq!(ddtw(&a, &b, &config).unwrap(), path);
            let (dims, wk) = weighted_dims(&config, 3).unwrap();
            let (pa, pb) = (
                prepare(&a, &dims, &config).unwrap(),
                prepare(&b, &dims, &config).unwrap(),
            );
            let cost = accumulate_cost(
                pa.len,
                pb.len,
                config.band_radius_steps,
                local_costs(&pa, &pb, &wk, config.value_weight),
            )
            .unwrap();
            assert_eq!(cost, path.cost);
        }
    }

    #[test]
    fn medoid_is_the_middle_demonstration() {
        let n = 60;
        let times: Vec<f64> = (0..n).map(|k| k as f64 / 30.0).collect();
        let make = |amp: f64| {
            Demonstration::from_rows(
                times.clone(),
                &times
                    .iter()
                    .map(|&t| vec![amp * (3.0 * t).sin()])
                    .collect::<Vec<_>>(),
            )
            .unwrap()
        };
        let demos = [make(1.0), make(3.0), make(2.0)];
        assert_eq!(medoid(&demos, &DtwConfig::default()).unwrap(), 2);
        let a =
            align_demonstrations(&demos, ReferenceChoice::Medoid, &DtwConfig::default()).unwrap();
        assert_eq!(a.reference_index, 2);
        assert!(
            align_demonstrations(&demos, ReferenceChoice::Index(3), &DtwConfig::default()).is_err()
        );
    }

    #[test]
    fn config_errors_are_reported() {
        let t = vec![0.0, 1.0, 2.0];
        let d =
            Demonstration::from_rows(t, &[vec![0.0, 1.0], vec![1.0, 1.0], vec![0.0, 1.0]]).unwrap();
        let cfg = DtwConfig {
            dim_weights: Some(vec![1.0]),
            ..DtwConfig::default()
        };
        assert!(matches!(
            ddtw(&d, &d, &cfg),
            Err(TeachError::DimensionMismatch { .. })
        ));
        let cfg = DtwConfig {
            dim_weights: Some(vec![0.0, 0.0]),
            ..DtwConfig::default()
        };
        assert!(cfg.validate().is_err());
        let short =
            Demonstration::from_rows(vec![0.0, 1.0], &[vec![0.0, 0.0], vec![1.0, 1.0]]).unwrap();
        assert!(matches!(
            ddtw(&d, &short, &DtwConfig::default()),
            Err(TeachError::TooFewSamples { .. })
        ));
    }
}
