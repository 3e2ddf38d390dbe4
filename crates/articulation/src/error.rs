//! Why a fit, a structure or a clustering could not be made. Each variant carries what was
//! wrong as data (the field, the value and what would have been valid; the numbers a model
//! fell short by), so callers can react to it and the messages name it.

use std::fmt;

use crate::kinds::ModelKind;

/// The error of every fallible function of this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArticulationError {
    /// A [`crate::FitConfig`] value (or a model list) is out of its range.
    #[error("bad configuration: {field} = {value} (valid: {valid})")]
    BadConfig {
        field: &'static str,
        value: String,
        valid: &'static str,
    },
    #[error("bad observation: {0}")]
    BadObservation(#[from] ObservationError),
    #[error("no observations")]
    NoObservations,
    #[error("model {model} not applicable: {reason}")]
    NotApplicable {
        model: ModelKind,
        reason: Inapplicable,
    },
    #[error("no candidate model applies to {n} observations ({})", Reasons(.reasons))]
    NoApplicableModel {
        n: usize,
        /// Every candidate with why it does not apply, in the order they were tried.
        reasons: Vec<(ModelKind, Inapplicable)>,
    },
    #[error("bad structure input: {0}")]
    BadStructure(#[from] StructureError),
}

/// Why values do not make an observation.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ObservationError {
    #[error("expected 3 or 7 values, got {got}")]
    ValueCount { got: usize },
    #[error("{field} is not finite ({value})")]
    NotFinite { field: &'static str, value: f64 },
    #[error("quaternion norm {norm:.6} is not within {tolerance} of 1")]
    QuaternionNorm { norm: f64, tolerance: f64 },
}

/// Why a candidate model does not apply to a track (reported in the `fit` JSON's `reason`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Inapplicable {
    #[error(
        "needs orientations: from positions alone the systematic errors of end-effector \
         tracks pass for pitch (enable with helical_position_only)"
    )]
    NeedsOrientations,
    #[error("needs at least {need} observations, got {got}")]
    TooFewObservations { need: usize, got: usize },
    #[error("no non-degenerate minimal sample (the observations do not move)")]
    Degenerate,
    /// A screw ruled out before fitting: its travel along the axis is bounded from the
    /// observations alone.
    #[error(
        "travel along the rotation axis over the observed turn is at most {bound_m:.4} m, \
         below {sigmas} times the position noise: a hinge"
    )]
    TravelBoundBelowNoise { bound_m: f64, sigmas: f64 },
    /// A fitted screw whose travel over the observed range is within the noise.
    #[error(
        "travel along the axis {travel_m:.4} m is below {sigmas} times the position noise: \
         a hinge"
    )]
    TravelBelowNoise { travel_m: f64, sigmas: f64 },
    /// A fitted screw over several turns whose observations leave part of the turn unseen.
    #[error(
        "spans {turns:.1} turns but leaves {gap_deg:.0}° of the turn unobserved: a \
         translation folded onto a thread"
    )]
    FoldedThread { turns: f64, gap_deg: f64 },
    #[error("no latent embedding could be computed")]
    NoLatentEmbedding,
    /// A fitted hinge that a straight line explains as well: its arc over the observed
    /// range departs from its chord by less than the noise, and (full poses) it turns by
    /// less than the orientation noise.
    #[error(
        "the arc departs from its chord by {sagitta_m:.4} m and turns by {turn_deg:.2}°, both \
         within the noise: a straight line"
    )]
    StraightArc { sagitta_m: f64, turn_deg: f64 },
}

/// Why a multi-part track has no structure estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StructureError {
    #[error("need at least 2 parts, got {parts}")]
    TooFewParts { parts: usize },
    #[error("at most {max} parts, got {parts}")]
    TooManyParts { parts: usize, max: usize },
    #[error("the parts are not all observed together: no spanning tree")]
    NotConnected,
    #[error("enumerating all graphs of {pairs} pairs is not tractable (at most {max})")]
    TooManyPairs { pairs: usize, max: usize },
    #[error("pair {i}-{j} without an applicable model")]
    PairWithoutModel { i: usize, j: usize },
}

/// `kind: reason; kind: reason` of [`ArticulationError::NoApplicableModel`].
struct Reasons<'a>(&'a [(ModelKind, Inapplicable)]);

impl fmt::Display for Reasons<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, (kind, reason)) in self.0.iter().enumerate() {
            if k > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{kind}: {reason}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reasons read as the `fit` JSON has always shown them.
    #[test]
    fn messages_name_the_numbers() {
        let e = ArticulationError::NoApplicableModel {
            n: 2,
            reasons: vec![
                (
                    ModelKind::Revolute,
                    Inapplicable::TooFewObservations { need: 3, got: 2 },
                ),
                (ModelKind::Gp, Inapplicable::NoLatentEmbedding),
            ],
        };
        assert_eq!(
            e.to_string(),
            "no candidate model applies to 2 observations (revolute: needs at least 3 \
             observations, got 2; gp: no latent embedding could be computed)"
        );
        let e = Inapplicable::TravelBelowNoise {
            travel_m: 0.00123,
            sigmas: 3.0,
        };
        assert_eq!(
            e.to_string(),
            "travel along the axis 0.0012 m is below 3 times the position noise: a hinge"
        );
        let e = ArticulationError::from(ObservationError::QuaternionNorm {
            norm: 3.0,
            tolerance: 0.01,
        });
        assert_eq!(
            e.to_string(),
            "bad observation: quaternion norm 3.000000 is not within 0.01 of 1"
        );
    }
}
