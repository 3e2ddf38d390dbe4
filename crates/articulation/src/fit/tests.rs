//! The screw travel check against the full fit it stands in for.

use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::config::FitConfig;
use crate::evaluate::{evaluate, noise_for};
use crate::kinds::ModelKind;
use crate::likelihood::NoiseModel;
use crate::model::Screw;
use crate::pose::{Observation, Pose, orthonormal_basis, perturb, random_rotation};
use crate::synth::SampleSpec;

use super::candidates::{fit_helical, fit_revolute};
use super::select::{fit_and_select, selection_score};
use super::travel::{MIN_SCREW_TRAVEL_SIGMAS, implausible_screw, screw_travel_bound_m};

/// `n` observations of a screw at `radius_m` from its axis turned over `span_rad`, with
/// noise and a share of gross outliers (anywhere within half a metre, any orientation).
fn screw_track(
    pitch_m_per_rad: f64,
    span_rad: f64,
    radius_m: f64,
    spec: &SampleSpec,
    rng: &mut StdRng,
) -> Vec<Observation> {
    let axis = Vector3::new(0.1, -0.2, 1.0).normalize();
    let axis_point = Vector3::new(0.2, 0.1, 0.0);
    let (b1, _) = orthonormal_basis(&axis);
    let s = Screw {
        axis_point,
        axis,
        reference: Pose::new(
            axis_point + b1 * radius_m + axis * 0.3,
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
        ),
        pitch_m_per_rad,
    };
    // Beyond half a turn the track sweeps in time order, as a turned valve's does (the check
    // unwraps the angles along the track); within it the angles come in any order.
    let n = spec.n as f64;
    (0..spec.n)
        .map(|k| {
            let pose = if rng.random::<f64>() < spec.outlier_ratio {
                let t = axis_point
                    + Vector3::new(
                        rng.random_range(-0.5..0.5),
                        rng.random_range(-0.5..0.5),
                        rng.random_range(-0.2..0.8),
                    );
                Pose::new(t, random_rotation(rng))
            } else {
                let q = if span_rad > std::f64::consts::PI {
                    span_rad * (k as f64 + rng.random::<f64>()) / n
                } else {
                    rng.random_range(0.0..span_rad)
                };
                perturb(&s.forward(q), spec.sigma_pos_m, spec.sigma_orient_rad, rng)
            };
            Observation::pose(&pose)
        })
        .collect()
}

/// The selection score of the full screw fit (without the travel check), `None`
/// when its screw is implausible.
fn full_screw_fit(obs: &[Observation], cfg: &FitConfig) -> Option<f64> {
    let noise = noise_for(obs, cfg);
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let rev = fit_revolute(obs, &noise, cfg, &mut rng);
    let f = evaluate(
        fit_helical(obs, &noise, cfg, &mut rng, rev.as_ref())?,
        obs,
        &noise,
        cfg,
    );
    implausible_screw(&f, &noise)
        .is_none()
        .then(|| selection_score(&f))
}

fn rules_out(obs: &[Observation], noise: &NoiseModel) -> bool {
    screw_travel_bound_m(obs, noise)
        .is_some_and(|b| b < MIN_SCREW_TRAVEL_SIGMAS * noise.sigma_pos_m)
}

/// The travel check never rules out a screw that the full fit would have selected: screws
/// with 1-20 σ of travel over 0.5 rad to two turns, 5 cm to 1 m from the axis, at three noise
/// levels, 12-100 observations, with and without 20 % outliers. (Ruling out any other
/// track can only remove a wrong screw.)
#[test]
fn travel_check_rules_out_no_screw_the_fit_would_select() {
    let mut wrong = Vec::new();
    let (mut screws, mut ruled_out) = (0, 0);
    for (sigma, deg) in [(0.002, 0.5), (0.005, 1.0), (0.02, 4.0)] {
        for n in [12usize, 30, 100] {
            for outliers in [0.0, 0.2] {
                let spec = SampleSpec {
                    n,
                    sigma_pos_m: sigma,
                    sigma_orient_rad: f64::to_radians(deg),
                    outlier_ratio: outliers,
                    ..SampleSpec::default()
                };
                let cfg = spec.fit_config();
                let noise = noise_for(&[Observation::pose(&Pose::identity())], &cfg);
                for seed in 1..=3u64 {
                    let mut rng = StdRng::seed_from_u64(seed * 31 + n as u64);
                    for travel_sigmas in [1.0, 3.0, 5.0, 20.0] {
                        for span_rad in [0.5, 1.5, 3.0, 6.0, 12.0] {
                            for radius_m in [0.05, 0.25, 1.0] {
                                let pitch = travel_sigmas * sigma / span_rad;
                                let obs = screw_track(pitch, span_rad, radius_m, &spec, &mut rng);
                                screws += 1;
                                if !rules_out(&obs, &noise) {
                                    continue;
                                }
                                ruled_out += 1;
                                let Some(screw) = full_screw_fit(&obs, &cfg) else {
                                    continue;
                                };
                                let others = FitConfig {
                                    models: vec![
                                        ModelKind::Rigid,
                                        ModelKind::Prismatic,
                                        ModelKind::Revolute,
                                        ModelKind::Gp,
                                    ],
                                    ..cfg.clone()
                                };
                                let best = fit_and_select(&obs, &others)
                                    .map_or(f64::INFINITY, |b| selection_score(&b.0));
                                if screw < best {
                                    wrong.push(format!(
                                        "{travel_sigmas}σ over {span_rad} rad at {radius_m} m, σ \
                                         {sigma}, n {n}, γ {outliers}, seed {seed}: screw \
                                         {screw:.1} < {best:.1}"
                                    ));
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} ruled out wrongly:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
    // Not vacuous: some screws of 1σ are ruled out (36 of the 3240 tracks; the check is
    // conservative on single tracks, and settles structure pairs, below).
    assert!(ruled_out >= 20, "{ruled_out} of {screws} ruled out");
}
