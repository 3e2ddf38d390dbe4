//! Synthetic multi-part objects with known structure (the thesis's four-bar and yardstick,
//! a cabinet with two drawers, the benchmarks' 10-part chain), observed with Gaussian noise from
//! a caller-seeded generator, and the fitting options that suit them. Re-exported by
//! [`crate::experiments`].

use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand::rngs::StdRng;

use crate::config::FitConfig;
use crate::kinds::ModelKind;
use crate::multitrack::MultiTrack;
use crate::pose::{Observation, Pose, perturb};

/// Structure fitting options for the synthetic objects: the parametric candidates only (the
/// objects are made of them) and the given position noise; 1° orientation noise.
pub fn structure_config(sigma_pos_m: f64) -> FitConfig {
    FitConfig {
        sigma_pos_m,
        sigma_orient_rad: 1f64.to_radians(),
        models: vec![ModelKind::Rigid, ModelKind::Prismatic, ModelKind::Revolute],
        ..FitConfig::default()
    }
}

/// Observations of several parts from world poses (orientation noise 0.1°, small enough that
/// its lever arm over the object stays below σ).
fn multi(frames: &[Vec<Pose>], names: &[&str], sigma_pos_m: f64, rng: &mut StdRng) -> MultiTrack {
    let mut rows = Vec::new();
    for (t, f) in frames.iter().enumerate() {
        for (i, p) in f.iter().enumerate() {
            let n = perturb(p, sigma_pos_m, 0.1f64.to_radians(), rng);
            rows.push((t as f64 * 0.1, names[i].to_string(), Observation::pose(&n)));
        }
    }
    MultiTrack::from_rows(rows)
}

fn world() -> Pose {
    Pose::new(
        Vector3::new(0.8, -0.3, 0.9),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5),
    )
}

fn at(x: f64, y: f64, yaw: f64) -> Pose {
    Pose::new(
        Vector3::new(x, y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

/// A closed four-bar (parallelogram) linkage, like the thesis's yardstick with its fifth
/// segment taped to the first: ground (0), crank (1), coupler (2), rocker (3), four revolute
/// joints, one DOF; the crank swings over 0.4-1.4 rad. Returns the track and its σ_pos.
pub fn four_bar(n: usize, rng: &mut StdRng) -> (MultiTrack, f64) {
    let sigma = 0.002;
    let (crank_m, ground_m) = (0.3, 0.4);
    let w = world();
    let frames: Vec<Vec<Pose>> = (0..n)
        .map(|k| {
            let th = 0.9
                + 0.5 * (k as f64 / n.max(1) as f64 * 9.0).sin()
                + rng.random_range(-0.05..0.05);
            let ground = w.compose(&at(0.5 * ground_m, -0.05, 0.0));
            let crank = w
                .compose(&at(0.0, 0.0, th))
                .compose(&at(0.5 * crank_m, 0.0, 0.0));
            let coupler = w
                .compose(&at(crank_m * th.cos(), crank_m * th.sin(), 0.0))
                .compose(&at(0.5 * ground_m, 0.02, 0.0));
            let rocker = w
                .compose(&at(ground_m, 0.0, th))
                .compose(&at(0.5 * crank_m, 0.0, 0.0));
            vec![ground, crank, coupler, rocker]
        })
        .collect();
    (
        multi(
            &frames,
            &["ground", "crank", "coupler", "rocker"],
            sigma,
            rng,
        ),
        sigma,
    )
}

/// The first four segments of a yardstick (open chain of three revolute joints, three DOFs),
/// opened segment by segment; markers in the middle of each 0.2 m segment.
pub fn open_yardstick(n: usize, rng: &mut StdRng) -> (MultiTrack, f64) {
    yardstick(3, n, rng)
}

/// A yardstick of `joints` hinges (`joints` + 1 segments, "s0" …), unfolded one joint after
/// the other to 1.2 rad over `n` frames.
pub fn yardstick(joints: usize, n: usize, rng: &mut StdRng) -> (MultiTrack, f64) {
    let sigma = 0.002;
    let seg_m = 0.2;
    let w = world();
    let window = (n / joints.max(1)).max(1) as f64;
    let frames: Vec<Vec<Pose>> = (0..n)
        .map(|k| {
            let s = |a: usize| ((k as f64 - window * a as f64) / window).clamp(0.0, 1.0) * 1.2;
            let mut joint = w;
            let mut poses = vec![joint.compose(&at(0.5 * seg_m, 0.0, 0.0))];
            for a in 0..joints {
                joint = joint.compose(&at(seg_m, 0.0, s(a)));
                poses.push(joint.compose(&at(0.5 * seg_m, 0.0, 0.0)));
            }
            poses
        })
        .collect();
    let names: Vec<String> = (0..=joints).map(|i| format!("s{i}")).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    (multi(&frames, &names, sigma, rng), sigma)
}

/// A cabinet (0) with two drawers (1, 2) sliding in parallel, opened one after the other.
pub fn cabinet(n: usize, rng: &mut StdRng) -> (MultiTrack, f64) {
    let sigma = 0.003;
    let w = world();
    let half = (n / 2).max(2);
    let frames: Vec<Vec<Pose>> = (0..n)
        .map(|k| {
            let phase = |k: usize| 0.4 * (k as f64 / (half - 1) as f64 * 3.1).sin();
            let (a, b) = if k < half {
                (0.0, phase(k))
            } else {
                (phase(k - half), 0.0)
            };
            let slide = |d: f64, z: f64| {
                w.compose(&Pose::new(
                    Vector3::new(d, 0.0, z),
                    UnitQuaternion::identity(),
                ))
            };
            vec![w, slide(a, 0.8), slide(b, 0.4)]
        })
        .collect();
    (
        multi(&frames, &["body", "drawer_top", "drawer_low"], sigma, rng),
        sigma,
    )
}

/// An open chain of `parts` 0.2 m segments with revolute joints about z, every joint
/// moving along its own sine, observed as full poses with 2 mm / 2 mrad noise (the
/// benchmarks' 10-part structure).
pub fn yardstick_track(parts: usize, n: usize, rng: &mut StdRng) -> MultiTrack {
    let half = Pose::new(Vector3::new(0.1, 0.0, 0.0), UnitQuaternion::identity());
    let mut rows = Vec::new();
    for k in 0..n {
        let mut joint = Pose::identity();
        rows.push((
            k as f64,
            "p0".to_string(),
            Observation::pose(&perturb(&half, 0.002, 0.002, rng)),
        ));
        for i in 1..parts {
            let q = (k as f64 / n as f64 * 3.0 + i as f64).sin() * 0.8;
            joint = joint
                .compose(&Pose::new(
                    Vector3::new(0.2, 0.0, 0.0),
                    UnitQuaternion::identity(),
                ))
                .compose(&Pose::new(
                    Vector3::zeros(),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q),
                ));
            let p = perturb(&joint.compose(&half), 0.002, 0.002, rng);
            rows.push((k as f64, format!("p{i}"), Observation::pose(&p)));
        }
    }
    MultiTrack::from_rows(rows)
}
