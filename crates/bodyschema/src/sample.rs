//! What the robot records while babbling: the action it requested and what the camera saw.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::pose::is_finite_iso;

/// One motor-babbling sample: the action requested and what the camera saw of each part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// One entry per action signal (rad).
    pub action: Vec<f64>,
    /// One entry per body part: `camera_from_part`, `None` = not seen.
    pub observed: Vec<Option<Isometry3<f64>>>,
}

impl Sample {
    /// `parent_from_child` as observed, `z_ij = y_i⁻¹ y_j`, if both parts were seen.
    pub fn relative(&self, parent: usize, child: usize) -> Option<Isometry3<f64>> {
        match (self.observed.get(parent)?, self.observed.get(child)?) {
            (Some(a), Some(b)) => Some(a.inv_mul(b)),
            _ => None,
        }
    }
}

/// Sizes shared by every sample of a data set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shape {
    pub n_actions: usize,
    pub n_parts: usize,
}

/// Checks one sample against the shape of the data set it joins.
pub(crate) fn check_sample(index: usize, s: &Sample, shape: Shape) -> Result<(), LearnError> {
    if s.action.len() != shape.n_actions {
        return Err(LearnError::ActionLength {
            sample: index,
            expected: shape.n_actions,
            got: s.action.len(),
        });
    }
    if s.observed.len() != shape.n_parts {
        return Err(LearnError::PartCount {
            sample: index,
            expected: shape.n_parts,
            got: s.observed.len(),
        });
    }
    if let Some((a, &v)) = s.action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(LearnError::NonFiniteAction {
            sample: index,
            action: a,
            value: v,
        });
    }
    if let Some(part) = s
        .observed
        .iter()
        .position(|o| o.as_ref().is_some_and(|iso| !is_finite_iso(iso)))
    {
        return Err(LearnError::NonFinitePose {
            sample: index,
            part,
        });
    }
    Ok(())
}

/// Checks every sample; the first one fixes the shape.
pub(crate) fn check_samples(samples: &[Sample]) -> Result<Shape, LearnError> {
    let first = samples.first().ok_or(LearnError::NoSamples)?;
    let shape = Shape {
        n_actions: first.action.len(),
        n_parts: first.observed.len(),
    };
    for (i, s) in samples.iter().enumerate() {
        check_sample(i, s, shape)?;
    }
    Ok(shape)
}
