//! Time-stamped samples of a multi-dimensional signal recorded while a teacher demonstrates a
//! task: end-effector position relative to each object, joint angles, or any concatenation.

use std::ops::Range;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{Result, TeachError};

/// Two time stamps closer than this are the same instant when comparing time bases; far below
/// any sampling period a tracker produces, far above rounding of `start + k * dt`.
pub const TIME_TOLERANCE_S: f64 = 1e-9;

/// One demonstration: `values` has one row per sample and one column per signal dimension.
///
/// Invariants (checked by every constructor, also when deserialising): at least
/// [`Demonstration::MIN_SAMPLES`] samples, at least one dimension, strictly increasing finite
/// time stamps, finite values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "DemonstrationData", into = "DemonstrationData")]
pub struct Demonstration {
    time_s: Vec<f64>,
    values: DMatrix<f64>,
}

/// The unchecked wire form of a [`Demonstration`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemonstrationData {
    pub time_s: Vec<f64>,
    /// One inner vector per sample.
    pub samples: Vec<Vec<f64>>,
}

impl TryFrom<DemonstrationData> for Demonstration {
    type Error = TeachError;
    fn try_from(data: DemonstrationData) -> Result<Self> {
        Demonstration::from_rows(data.time_s, &data.samples)
    }
}

impl From<Demonstration> for DemonstrationData {
    fn from(demo: Demonstration) -> Self {
        let samples = (0..demo.len())
            .map(|i| demo.values.row(i).iter().copied().collect())
            .collect();
        DemonstrationData {
            time_s: demo.time_s,
            samples,
        }
    }
}

impl Demonstration {
    /// A single sample carries no motion; two are the least that define a trajectory.
    pub const MIN_SAMPLES: usize = 2;

    /// `values`: one row per sample (`time_s.len()` rows), one column per dimension.
    pub fn new(time_s: Vec<f64>, values: DMatrix<f64>) -> Result<Self> {
        if values.nrows() != time_s.len() {
            return Err(TeachError::DimensionMismatch {
                what: "rows of values vs time stamps",
                expected: time_s.len(),
                got: values.nrows(),
            });
        }
        if time_s.len() < Self::MIN_SAMPLES {
            return Err(TeachError::TooFewSamples {
                what: "demonstration",
                samples: time_s.len(),
                min: Self::MIN_SAMPLES,
            });
        }
        if values.ncols() == 0 {
            return Err(TeachError::DimensionMismatch {
                what: "signal dimensions (must be >= 1)",
                expected: 1,
                got: 0,
            });
        }
        validate_time(&time_s)?;
        for i in 0..values.nrows() {
            for d in 0..values.ncols() {
                let value = values[(i, d)];
                if !value.is_finite() {
                    return Err(TeachError::NonFiniteValue {
                        what: "demonstration",
                        index: i,
                        dim: d,
                        value,
                    });
                }
            }
        }
        Ok(Self { time_s, values })
    }

    /// One inner vector per sample; all must have the same length.
    pub fn from_rows(time_s: Vec<f64>, rows: &[Vec<f64>]) -> Result<Self> {
        let dim = rows.first().map_or(0, Vec::len);
        for row in rows {
            if row.len() != dim {
                return Err(TeachError::DimensionMismatch {
                    what: "sample length",
                    expected: dim,
                    got: row.len(),
                });
            }
        }
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        Self::new(time_s, DMatrix::from_row_slice(rows.len(), dim, &flat))
    }

    /// Samples taken every `dt_s` seconds from `start_s` on.
    pub fn uniform(start_s: f64, dt_s: f64, values: DMatrix<f64>) -> Result<Self> {
        crate::error::positive("dt_s", dt_s)?;
        let time_s = (0..values.nrows())
            .map(|k| start_s + k as f64 * dt_s)
            .collect();
        Self::new(time_s, values)
    }

    pub fn time_s(&self) -> &[f64] {
        &self.time_s
    }

    /// One row per sample, one column per dimension.
    pub fn values(&self) -> &DMatrix<f64> {
        &self.values
    }

    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Never true (construction requires samples); present for API symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    pub fn dim(&self) -> usize {
        self.values.ncols()
    }

    pub fn duration_s(&self) -> f64 {
        self.time_s[self.len() - 1] - self.time_s[0]
    }

    pub fn sample(&self, index: usize) -> DVector<f64> {
        self.values.row(index).transpose()
    }

    /// The same samples with time stamps shifted so that the first one is 0 s.
    #[must_use]
    pub fn shifted_to_zero(&self) -> Self {
        let t0 = self.time_s[0];
        Self {
            time_s: self.time_s.iter().map(|t| t - t0).collect(),
            values: self.values.clone(),
        }
    }

    /// The dimensions `columns` only (e.g. one constraint out of a concatenated recording).
    pub fn columns(&self, columns: Range<usize>) -> Result<Self> {
        check_columns(&columns, self.dim())?;
        Ok(Self {
            time_s: self.time_s.clone(),
            values: self
                .values
                .columns(columns.start, columns.end - columns.start)
                .into_owned(),
        })
    }

    /// Concatenates the dimensions of recordings that share one time base.
    pub fn hstack(parts: &[&Demonstration]) -> Result<Self> {
        let first = parts.first().ok_or(TeachError::TooFew {
            what: "demonstrations to stack",
            count: 0,
            min: 1,
        })?;
        for part in &parts[1..] {
            same_time_base(first.time_s(), part.time_s())?;
        }
        let dim: usize = parts.iter().map(|p| p.dim()).sum();
        let mut values = DMatrix::zeros(first.len(), dim);
        let mut col = 0;
        for part in parts {
            values.columns_mut(col, part.dim()).copy_from(&part.values);
            col += part.dim();
        }
        Ok(Self {
            time_s: first.time_s.clone(),
            values,
        })
    }

    /// The object constraint signal r_i = x_i − x_E of eq. 8.6: position of a (possibly
    /// moving) object relative to the end effector, both sampled on the same time base.
    pub fn object_relative(object: &Demonstration, end_effector: &Demonstration) -> Result<Self> {
        same_time_base(object.time_s(), end_effector.time_s())?;
        if object.dim() != end_effector.dim() {
            return Err(TeachError::DimensionMismatch {
                what: "object vs end-effector position dimensions",
                expected: end_effector.dim(),
                got: object.dim(),
            });
        }
        Ok(Self {
            time_s: object.time_s.clone(),
            values: &object.values - &end_effector.values,
        })
    }

    /// [`Demonstration::object_relative`] for an object that stays at `object_position`.
    pub fn object_relative_static(
        object_position: &[f64],
        end_effector: &Demonstration,
    ) -> Result<Self> {
        if object_position.len() != end_effector.dim() {
            return Err(TeachError::DimensionMismatch {
                what: "object vs end-effector position dimensions",
                expected: end_effector.dim(),
                got: object_position.len(),
            });
        }
        if let Some((d, &value)) = object_position
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
        {
            return Err(TeachError::NonFiniteValue {
                what: "object position",
                index: 0,
                dim: d,
                value,
            });
        }
        let mut values = -end_effector.values.clone();
        for mut row in values.row_iter_mut() {
            for (d, x) in row.iter_mut().enumerate() {
                *x += object_position[d];
            }
        }
        Ok(Self {
            time_s: end_effector.time_s.clone(),
            values,
        })
    }

    /// Piecewise-linear value at `t_s`, held constant outside the recorded interval.
    pub fn interpolate(&self, t_s: f64) -> DVector<f64> {
        let n = self.len();
        if t_s <= self.time_s[0] {
            return self.sample(0);
        }
        if t_s >= self.time_s[n - 1] {
            return self.sample(n - 1);
        }
        // First index whose time is > t_s; exists and is >= 1 by the checks above.
        let hi = self.time_s.partition_point(|&t| t <= t_s);
        let lo = hi - 1;
        let a = (t_s - self.time_s[lo]) / (self.time_s[hi] - self.time_s[lo]);
        (self.values.row(lo) * (1.0 - a) + self.values.row(hi) * a).transpose()
    }

    /// The signal linearly interpolated at `time_s` (which must itself be a valid time base).
    pub fn resample(&self, time_s: &[f64]) -> Result<Self> {
        let mut values = DMatrix::zeros(time_s.len(), self.dim());
        for (i, &t) in time_s.iter().enumerate() {
            values.set_row(i, &self.interpolate(t).transpose());
        }
        Self::new(time_s.to_vec(), values)
    }
}

fn validate_time(time_s: &[f64]) -> Result<()> {
    for (index, &t_s) in time_s.iter().enumerate() {
        if !t_s.is_finite() {
            return Err(TeachError::NonFiniteTime { index, t_s });
        }
        if index > 0 && t_s <= time_s[index - 1] {
            return Err(TeachError::NonMonotoneTime {
                index,
                prev_s: time_s[index - 1],
                t_s,
            });
        }
    }
    Ok(())
}

pub(crate) fn check_columns(columns: &Range<usize>, dim: usize) -> Result<()> {
    if columns.start >= columns.end || columns.end > dim {
        return Err(TeachError::ColumnsOutOfRange {
            start: columns.start,
            end: columns.end,
            dim,
        });
    }
    Ok(())
}

/// Two time bases are the same when they have equal length and agree within
/// [`TIME_TOLERANCE_S`] at every sample.
pub(crate) fn same_time_base(a: &[f64], b: &[f64]) -> Result<()> {
    if a.len() != b.len() {
        return Err(TeachError::DimensionMismatch {
            what: "samples on a shared time base",
            expected: a.len(),
            got: b.len(),
        });
    }
    for (index, (&a_s, &b_s)) in a.iter().zip(b).enumerate() {
        if (a_s - b_s).abs() > TIME_TOLERANCE_S {
            return Err(TeachError::TimeMismatch { index, a_s, b_s });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo() -> Demonstration {
        Demonstration::from_rows(
            vec![0.0, 0.5, 1.0],
            &[vec![0.0, 1.0], vec![1.0, 1.0], vec![3.0, 0.0]],
        )
        .unwrap()
    }

    #[test]
    fn validation_rejects_bad_input() {
        let rows = [vec![0.0], vec![1.0]];
        assert!(matches!(
            Demonstration::from_rows(vec![0.0, 0.0], &rows),
            Err(TeachError::NonMonotoneTime { index: 1, .. })
        ));
        assert!(matches!(
            Demonstration::from_rows(vec![0.0, f64::NAN], &rows),
            Err(TeachError::NonFiniteTime { index: 1, .. })
        ));
        assert!(matches!(
            Demonstration::from_rows(vec![0.0, 1.0], &[vec![0.0], vec![f64::INFINITY]]),
            Err(TeachError::NonFiniteValue {
                index: 1,
                dim: 0,
                ..
            })
        ));
        assert!(matches!(
            Demonstration::from_rows(vec![0.0, 1.0], &[vec![0.0], vec![1.0, 2.0]]),
            Err(TeachError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            Demonstration::from_rows(vec![0.0], &[vec![0.0]]),
            Err(TeachError::TooFewSamples { .. })
        ));
        assert!(matches!(
            Demonstration::from_rows(vec![0.0, 1.0, 2.0], &rows),
            Err(TeachError::DimensionMismatch { .. })
        ));
    }

    #[test]
    fn interpolation_and_resampling() {
        let d = demo();
        assert_eq!(d.interpolate(0.25), DVector::from_vec(vec![0.5, 1.0]));
        assert_eq!(d.interpolate(0.75), DVector::from_vec(vec![2.0, 0.5]));
        assert_eq!(d.interpolate(-1.0), d.sample(0));
        assert_eq!(d.interpolate(9.0), d.sample(2));
        let r = d.resample(d.time_s()).unwrap();
        assert_eq!(r, d);
    }

    #[test]
    fn columns_stack_and_relative() {
        let d = demo();
        let a = d.columns(0..1).unwrap();
        let b = d.columns(1..2).unwrap();
        assert_eq!(Demonstration::hstack(&[&a, &b]).unwrap(), d);
        assert!(d.columns(1..3).is_err());
        let rel = Demonstration::object_relative_static(&[1.0, 1.0], &d).unwrap();
        let obj =
            Demonstration::new(d.time_s().to_vec(), DMatrix::from_element(3, 2, 1.0)).unwrap();
        assert_eq!(rel, Demonstration::object_relative(&obj, &d).unwrap());
        assert_eq!(rel.sample(2), DVector::from_vec(vec![-2.0, 1.0]));
    }

    #[test]
    fn serde_round_trip_validates() {
        let d = demo();
        let data: DemonstrationData = d.clone().into();
        assert_eq!(Demonstration::try_from(data).unwrap(), d);
        let bad = DemonstrationData {
            time_s: vec![1.0, 0.0],
            samples: vec![vec![0.0], vec![0.0]],
        };
        assert!(Demonstration::try_from(bad).is_err());
    }
}
