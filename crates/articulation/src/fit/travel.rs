//! Screws that are not screws: a bound on a screw's travel along its axis from the observations
//! alone, which settles most hinges before the screw is fitted, and the checks a fitted screw
//! must pass (its travel above the noise, its turns' angles observed); and hinges that are
//! not hinges (an arc within the noise of its chord).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::error::Inapplicable;
use crate::evaluate::FittedModel;
use crate::likelihood::NoiseModel;
use crate::model::LinkModel;
use crate::parametric::sorted_eigen;
use crate::pose::Observation;

/// Travel along the axis over the observed range, in σ_pos, below which a screw is a hinge.
pub(crate) const MIN_SCREW_TRAVEL_SIGMAS: f64 = 3.0;

/// Why a fitted screw is not one, if it is not:
/// - its travel along the axis over the observed range is within the noise: a hinge fitted to
///   noise, which only the revolute model may claim (at 2σ, BIC's one-parameter margin still
///   let a hinge of a 20-50 frame four-bar pass for a screw in ~3 % of links);
/// - it spans several turns yet shows every observation at about the same angle of the turn:
///   a translation that the choice of turn per observation has folded onto a thread. Turns are
///   only believed when the turn's angles are seen too.
pub(super) fn implausible_screw(fitted: &FittedModel, noise: &NoiseModel) -> Option<Inapplicable> {
    let (LinkModel::Helical(s), Some(r)) = (&fitted.model, fitted.config_range.first()) else {
        return None;
    };
    let travel_m = s.pitch_m_per_rad.abs() * (r[1] - r[0]).abs();
    if travel_m < MIN_SCREW_TRAVEL_SIGMAS * noise.sigma_pos_m {
        return Some(Inapplicable::TravelBelowNoise {
            travel_m,
            sigmas: MIN_SCREW_TRAVEL_SIGMAS,
        });
    }
    let turn = std::f64::consts::TAU;
    if r[1] - r[0] <= turn {
        return None;
    }
    let mut angles: Vec<f64> = fitted
        .configurations
        .iter()
        .zip(&fitted.outlier_prob)
        .filter(|(_, p)| **p < 0.5)
        .map(|(q, _)| q[0].rem_euclid(turn))
        .collect();
    angles.sort_by(f64::total_cmp);
    let wrap_gap = angles
        .first()
        .zip(angles.last())
        .map_or(turn, |(a, b)| a + turn - b);
    let gap = angles
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(wrap_gap, f64::max);
    (gap > std::f64::consts::PI).then(|| Inapplicable::FoldedThread {
        turns: (r[1] - r[0]) / turn,
        gap_deg: gap.to_degrees(),
    })
}

/// Why a fitted hinge is a straight line, if it is: over its observed range the arc departs
/// from its chord by less than σ_pos (the sagitta r·(1 − cos(Δq/2))), and with full poses it
/// turns by less than σ_orient either side of the middle. Every prediction of such a hinge is
/// then within one observation's noise of a prismatic link's, so its three extra parameters
/// describe nothing the track shows; what they do fit is whatever the line leaves over. A
/// hinge of 5-50 m radius bent through the end of a drawer's track (a hook that slipped, a
/// stray point beyond the travel) and called the rest of it the same, and BIC's three-parameter
/// margin is less than what that bend bought. A door opened far enough to be told from a
/// drawer departs from the chord by more than the noise (a 0.4 m door at σ = 2 cm after
/// 37°); a turning knob turns.
pub(super) fn straight_hinge(fitted: &FittedModel, noise: &NoiseModel) -> Option<Inapplicable> {
    let (LinkModel::Revolute(s), Some(r)) = (&fitted.model, fitted.config_range.first()) else {
        return None;
    };
    let turn = (r[1] - r[0]).clamp(0.0, std::f64::consts::PI);
    let sagitta_m = s.radius_m() * (1.0 - (0.5 * turn).cos());
    let turns_visibly = noise.with_rotation && 0.5 * turn >= noise.sigma_orient_rad;
    (sagitta_m < noise.sigma_pos_m && !turns_visibly).then(|| Inapplicable::StraightArc {
        sagitta_m,
        turn_deg: turn.to_degrees(),
    })
}

/// Observations a screw's axial travel is estimated on before fitting (evenly thinned).
const TRAVEL_CHECK_POINTS: usize = 64;

/// Standard errors above the estimated pitch that bound it. Three let one screw of 3240 test
/// tracks (3σ of travel over 1.5 rad at 0.25 m, σ 5 mm) be ruled out that the fit selects by
/// 87 BIC: the axis and the line are estimated from the same noisy observations.
const TRAVEL_BOUND_SE: f64 = 4.0;

/// An upper bound ([`TRAVEL_BOUND_SE`] standard errors) on the travel along the axis that a screw through
/// `obs` shows over the observed turn, from the observations alone: for a screw about u,
/// z_R·R_ref⁻¹ is a rotation about u by q − q_ref and u·z_p = c + h·q, so the rotations give the
/// axis and each configuration, and a robust line through (q, u·z_p) gives the pitch h. Its
/// error counts the noise of the line and the axis's own error, which tilts the circle of the
/// positions into u·z_p (over a short arc the positions alone cannot tell that tilt from
/// pitch; the orientations can). The angles are unwrapped along the track, so the turn may span
/// several revolutions. `None` when the observations do not settle it: no orientations, a turn
/// within the orientation noise, neighbours more than a quarter turn apart, or fewer than half
/// of the observations agreeing on one axis and line.
pub(crate) fn screw_travel_bound_m(obs: &[Observation], noise: &NoiseModel) -> Option<f64> {
    if !noise.with_rotation || obs.len() < 8 {
        return None;
    }
    let n = obs.len();
    let m = n.min(TRAVEL_CHECK_POINTS);
    let sub: Vec<&Observation> = (0..m).map(|i| &obs[i * (n - 1) / (m - 1)]).collect();
    let rots: Vec<UnitQuaternion<f64>> = sub.iter().map(|o| o.rotation).collect::<Option<_>>()?;
    // Two observations' relative rotation carries the noise of both.
    let pair_sigma_rad = std::f64::consts::SQRT_2 * noise.sigma_orient_rad;
    let tol_rad = 4.0 * pair_sigma_rad;
    let need = (m / 2).max(8);
    // Rotation vectors relative to a reference observation and the axis most of them share
    // (each long enough vector proposes its direction; the one most agree with wins). The
    // reference is the one of five that most agree with, so that an outlier is not taken for it.
    let relative_to = |r: usize| {
        let inv = rots[r].inverse();
        let w: Vec<Vector3<f64>> = rots.iter().map(|q| (q * inv).scaled_axis()).collect();
        // Whether rotation vector v lies along axis u, within the noise.
        let along = |u: &Vector3<f64>, v: &Vector3<f64>| (v - u * u.dot(v)).norm() <= tol_rad;
        let agree = |u: &Vector3<f64>| -> Vec<bool> { w.iter().map(|v| along(u, v)).collect() };
        let count = |k: &[bool]| k.iter().filter(|k| **k).count();
        // Proposals are only counted (m² tests, no allocation); the winner's set is built once.
        let proposal = w
            .iter()
            .filter(|v| v.norm() > tol_rad)
            .map(nalgebra::Matrix::normalize)
            .max_by_key(|u| w.iter().filter(|v| along(u, v)).count())?;
        let keep = agree(&proposal);
        let cov = w
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .fold(Matrix3::zeros(), |c, (v, _)| c + v * v.transpose());
        let u = sorted_eigen(&cov).1[0];
        let keep = agree(&u);
        Some((count(&keep), w, u, keep))
    };
    let (_, w, u, keep) = [0, m / 4, m / 2, 3 * m / 4, m - 1]
        .into_iter()
        .filter_map(relative_to)
        .max_by_key(|c| c.0)?;
    // (q, travel along u, in-plane position) of the observations on the axis, q unwrapped along
    // the track (its observations are in time order): a rotation vector only gives the angle
    // within ±half a turn. A step of more than a quarter turn between neighbours leaves the
    // turn unknown (too sparse a track, or an outlier along the axis): no bound then.
    // Within ±0.9 of half a turn of the reference the angles are taken as they are, in any
    // order.
    let mut pts: Vec<(f64, f64, Vector3<f64>)> = w
        .iter()
        .zip(&sub)
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|((v, o), _)| {
            let t = u.dot(&o.position_m);
            (u.dot(v), t, o.position_m - u * t)
        })
        .collect();
    let turn = std::f64::consts::TAU;
    if pts.iter().any(|p| p.0.abs() > 0.45 * turn) {
        for k in 1..pts.len() {
            let prev = pts[k - 1].0;
            let q = &mut pts[k].0;
            *q += turn * ((prev - *q) / turn).round();
            if (*q - prev).abs() > 0.25 * turn {
                return None;
            }
        }
    }
    if pts.len() < need {
        return None;
    }
    let (q_min, q_max) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let span_rad = q_max - q_min;
    if span_rad < 4.0 * pair_sigma_rad {
        return None;
    }
    let median = |v: &mut Vec<f64>| {
        let mid = v.len() / 2;
        *v.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    // Theil–Sen slope and chord radius over pairs a quarter of the span apart (robust to ~29 %
    // outliers).
    let mut slopes = Vec::with_capacity(pts.len() * pts.len() / 2);
    let mut radii = Vec::with_capacity(pts.len() * pts.len() / 2);
    for (a, pa) in pts.iter().enumerate() {
        for pb in &pts[a + 1..] {
            let dq = pb.0 - pa.0;
            if dq.abs() >= 0.25 * span_rad {
                slopes.push((pb.1 - pa.1) / dq);
                // A chord across about a whole turn says little about the radius.
                let half_chord = (0.5 * dq).sin().abs();
                if dq.abs() <= std::f64::consts::PI || half_chord >= 0.25 {
                    radii.push((pb.2 - pa.2).norm() / (2.0 * half_chord));
                }
            }
        }
    }
    if slopes.is_empty() {
        return None;
    }
    if radii.is_empty() {
        return None;
    }
    let pitch = median(&mut slopes);
    let radius_m = median(&mut radii);
    let res: Vec<f64> = pts.iter().map(|(q, t, _)| t - pitch * q).collect();
    let centre = median(&mut res.clone());
    let scale_m = 1.4826 * median(&mut res.iter().map(|r| (r - centre).abs()).collect());
    let inliers: Vec<f64> = pts
        .iter()
        .zip(&res)
        .filter(|(_, r)| (*r - centre).abs() <= 4.0 * scale_m + 1e-12)
        .map(|(p, _)| p.0)
        .collect();
    if inliers.len() < need {
        return None;
    }
    let k = inliers.len() as f64;
    let mean_q = inliers.iter().sum::<f64>() / k;
    let sd_q = (inliers.iter().map(|q| (q - mean_q).powi(2)).sum::<f64>() / k).sqrt();
    if sd_q <= 0.0 {
        return None;
    }
    // The line's noise (Theil–Sen is ~90 % as efficient as least squares on Gaussian noise)
    // and the axis's: each of its two tilts, σ_r·√2 / (sd_q·√k), moves u·z_p by up to the
    // radius per radian.
    let se_line = 1.1 * scale_m / (sd_q * k.sqrt());
    let se_tilt = radius_m * pair_sigma_rad / (sd_q * k.sqrt()) * std::f64::consts::SQRT_2;
    let se_pitch = se_line.hypot(se_tilt);
    Some((pitch.abs() + TRAVEL_BOUND_SE * se_pitch) * span_rad)
}
