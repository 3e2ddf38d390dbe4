//! A plan: one way of standing and touching that an arm's own model can reach, from the
//! pulled-back pose the base moves with, through the pre-grasp and any waypoints, to the
//! touch.

use mantis_backends::api::BasePose;
use mantis_math::IkTarget;
use nalgebra::Isometry3;

use super::report::Approach;

/// The pre-grasp pose stands this far back from the handle along the approach.
pub(crate) const PRE_GRASP_BACK_OFF_M: f64 = 0.12;
/// While the base moves, the tool waits this far ahead of the base centre (metres).
const RETRACT_AHEAD_M: f64 = 0.35;
/// Retract back-offs from the handle to try, metres (NaN: the one that puts the tool
/// `RETRACT_AHEAD_M` ahead of the base centre).
const RETRACT_BACK_OFFS_M: [f64; 4] = [f64::NAN, 0.30, 0.25, 0.20];

pub(crate) struct Plan {
    pub arm: String,
    pub base: BasePose,
    pub world_from_base: Isometry3<f64>,
    pub approach: Approach,
    /// Tool pulled back towards the base (same orientation): safe while the base is moved.
    pub q_retract: Vec<f64>,
    pub q_pre: Vec<f64>,
    /// Waypoints between pre-grasp and touch (a hook's way over its lip), in order.
    pub q_via: Vec<Vec<f64>>,
    /// The waypoints' targets in the base frame (as `q_via`), kept for corrections.
    pub via_targets: Vec<IkTarget>,
    pub q_touch: Vec<f64>,
    /// The chain's touch target in the base frame, kept for corrections.
    pub target: IkTarget,
    pub ik_pos_error_m: f64,
}

/// The back-offs from the handle to try for the retracted pose, farthest first, when the
/// base stands `ahead_m` behind the handle; only those beyond `min_m`.
pub(crate) fn retract_back_offs(ahead_m: f64, min_m: f64) -> impl Iterator<Item = f64> {
    RETRACT_BACK_OFFS_M
        .into_iter()
        .map(move |back| {
            if back.is_nan() {
                ahead_m - RETRACT_AHEAD_M
            } else {
                back
            }
        })
        .filter(move |&back| back > min_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn retract_back_offs_start_from_the_base_and_stay_beyond_the_minimum() {
        let offs: Vec<f64> = retract_back_offs(0.65, PRE_GRASP_BACK_OFF_M).collect();
        assert_eq!(offs.len(), 4);
        assert!((offs[0] - 0.30).abs() < 1e-12);
        let offs: Vec<f64> = retract_back_offs(0.35, 0.0).collect();
        assert_eq!(offs, [0.30, 0.25, 0.20]);
    }
}
