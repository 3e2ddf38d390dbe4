//! Synthetic single links with known ground truth (the thesis's Fig. 4.19 and sec. 4.4),
//! sampled with Gaussian noise and uniform outliers from a caller-seeded generator. Used by the
//! tests and by `mantis bench articulation`; the synthetic multi-part objects are in
//! [`crate::experiments`].

use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand::rngs::StdRng;

use crate::config::FitConfig;
use crate::likelihood::NoiseModel;
use crate::model::{LinkModel, Prismatic, Rigid, Screw};
use crate::pose::{Observation, Pose, axis_angle};
pub use crate::pose::{perturb, random_rotation};

/// A ground-truth link: configuration → pose, over a configuration interval.
#[derive(Clone, Debug)]
pub enum Truth {
    Rigid(Rigid),
    Prismatic(Prismatic),
    Revolute(Screw),
    Helical(Screw),
    /// The roll-up (garage) door: up a vertical line, round a quarter circle, along a
    /// horizontal line; q is the arc length in metres.
    RollUpDoor {
        line_m: f64,
        radius_m: f64,
    },
    /// A table pushed on the floor: q = (x, y) in metres, never turned or lifted.
    PlanarSlide,
}

impl Truth {
    pub fn dofs(&self) -> usize {
        match self {
            Truth::Rigid(_) => 0,
            Truth::PlanarSlide => 2,
            _ => 1,
        }
    }

    pub fn pose(&self, q: &[f64]) -> Pose {
        let q0 = q.first().copied().unwrap_or(0.0);
        match self {
            Truth::Rigid(r) => r.pose,
            Truth::Prismatic(p) => p.forward(q0),
            Truth::Revolute(s) | Truth::Helical(s) => s.forward(q0),
            Truth::RollUpDoor { line_m, radius_m } => {
                let arc = std::f64::consts::FRAC_PI_2 * radius_m;
                let base = Vector3::new(1.0, 0.0, 0.0);
                if q0 <= *line_m {
                    Pose::new(
                        base + Vector3::new(0.0, 0.0, q0),
                        UnitQuaternion::identity(),
                    )
                } else if q0 <= line_m + arc {
                    let th = (q0 - line_m) / radius_m;
                    let c = Vector3::new(0.0, *radius_m, *line_m);
                    let p = base + c + Vector3::new(0.0, -radius_m * th.cos(), radius_m * th.sin());
                    Pose::new(p, axis_angle(&Vector3::x(), -th))
                } else {
                    let s = q0 - line_m - arc;
                    let p = base + Vector3::new(0.0, radius_m + s, line_m + radius_m);
                    Pose::new(p, axis_angle(&Vector3::x(), -std::f64::consts::FRAC_PI_2))
                }
            }
            Truth::PlanarSlide => Pose::new(
                Vector3::new(q0, q.get(1).copied().unwrap_or(0.0), 0.0),
                UnitQuaternion::identity(),
            ),
        }
    }

    /// The configuration interval the ground truth is sampled over.
    pub fn range(&self) -> Vec<[f64; 2]> {
        match self {
            Truth::Rigid(_) => vec![],
            Truth::Prismatic(_) => vec![[0.0, 0.5]],
            Truth::Revolute(_) => vec![[0.0, std::f64::consts::FRAC_PI_2]],
            Truth::Helical(_) => vec![[0.0, 3.0 * std::f64::consts::PI]],
            Truth::RollUpDoor { line_m, radius_m } => {
                vec![[0.0, 2.0 * line_m + std::f64::consts::FRAC_PI_2 * radius_m]]
            }
            Truth::PlanarSlide => vec![[0.0, 1.0], [0.0, 0.8]],
        }
    }

    /// The four ground truths of Fig. 4.19 (the last is the roll-up door), plus a screw.
    pub fn standard(name: &str) -> Option<Truth> {
        let rot = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
        Some(match name {
            "rigid" => Truth::Rigid(Rigid {
                pose: Pose::new(Vector3::new(0.3, -0.2, 0.8), rot),
            }),
            "prismatic" => Truth::Prismatic(Prismatic {
                origin: Pose::new(Vector3::new(0.4, 0.1, 0.7), rot),
                axis: Vector3::new(1.0, 0.2, 0.05).normalize(),
            }),
            "revolute" => Truth::Revolute(Screw {
                axis_point: Vector3::new(0.5, 0.5, 0.0),
                axis: Vector3::new(0.0, 0.05, 1.0).normalize(),
                reference: Pose::new(Vector3::new(1.0, 0.5, 0.9), rot),
                pitch_m_per_rad: 0.0,
            }),
            "helical" => Truth::Helical(Screw {
                axis_point: Vector3::new(0.2, 0.1, 0.0),
                axis: Vector3::new(0.0, 0.0, 1.0),
                reference: Pose::new(Vector3::new(0.25, 0.1, 0.3), rot),
                pitch_m_per_rad: 0.02,
            }),
            "gp" | "rollup" => Truth::RollUpDoor {
                line_m: 1.0,
                radius_m: 0.5,
            },
            "planar" => Truth::PlanarSlide,
            _ => return None,
        })
    }
}

/// Noise and outliers of a synthetic observation sequence.
#[derive(Clone, Copy, Debug)]
pub struct SampleSpec {
    pub n: usize,
    pub sigma_pos_m: f64,
    pub sigma_orient_rad: f64,
    pub outlier_ratio: f64,
    /// Observe only positions.
    pub position_only: bool,
    /// Sample q in increasing order (a mechanism being opened) rather than uniformly at random.
    pub ordered: bool,
}

impl Default for SampleSpec {
    fn default() -> Self {
        Self {
            n: 100,
            sigma_pos_m: 0.005,
            sigma_orient_rad: 1f64.to_radians(),
            outlier_ratio: 0.0,
            position_only: false,
            ordered: false,
        }
    }
}

impl SampleSpec {
    /// The fit settings that assume the noise the samples were drawn with (floored, so a
    /// noise-free spec still gets a usable likelihood).
    pub fn fit_config(&self) -> FitConfig {
        FitConfig {
            sigma_pos_m: self.sigma_pos_m.max(1e-4),
            sigma_orient_rad: self.sigma_orient_rad.max(1e-3),
            ..FitConfig::default()
        }
    }
}

/// Configurations spread over the truth's range.
fn configurations(truth: &Truth, n: usize, ordered: bool, rng: &mut StdRng) -> Vec<Vec<f64>> {
    let range = truth.range();
    (0..n)
        .map(|i| {
            range
                .iter()
                .enumerate()
                .map(|(j, r)| {
                    let u = if ordered && j == 0 {
                        if n > 1 {
                            i as f64 / (n - 1) as f64
                        } else {
                            0.0
                        }
                    } else {
                        rng.random::<f64>()
                    };
                    r[0] + u * (r[1] - r[0])
                })
                .collect()
        })
        .collect()
}

/// Sample observations of `truth` with noise and uniform outliers (positions uniform in the
/// trajectory's bounding box grown by 0.5 m, orientations uniform on SO(3)).
pub fn sample(truth: &Truth, spec: &SampleSpec, rng: &mut StdRng) -> Vec<Observation> {
    let qs = configurations(truth, spec.n, spec.ordered, rng);
    let clean: Vec<Pose> = qs.iter().map(|q| truth.pose(q)).collect();
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in &clean {
        lo = lo.inf(&p.translation_m);
        hi = hi.sup(&p.translation_m);
    }
    lo -= Vector3::repeat(0.5);
    hi += Vector3::repeat(0.5);
    clean
        .iter()
        .map(|p| {
            let pose = if rng.random::<f64>() < spec.outlier_ratio {
                let t = Vector3::new(
                    rng.random_range(lo.x..hi.x),
                    rng.random_range(lo.y..hi.y),
                    rng.random_range(lo.z..hi.z),
                );
                Pose::new(t, random_rotation(rng))
            } else {
                perturb(p, spec.sigma_pos_m, spec.sigma_orient_rad, rng)
            };
            if spec.position_only {
                Observation::position(pose.translation_m)
            } else {
                Observation::pose(&pose)
            }
        })
        .collect()
}

/// Mean position and orientation error of `model` against noise-free test poses of `truth`:
/// each clean pose is projected onto the model (the thesis's prediction error).
pub fn prediction_error(
    model: &LinkModel,
    truth: &Truth,
    noise: &NoiseModel,
    n_test: usize,
    rng: &mut StdRng,
) -> (f64, f64) {
    let qs = configurations(truth, n_test, false, rng);
    let (mut ep, mut er) = (0.0, 0.0);
    for q in &qs {
        let p = truth.pose(q);
        let z = if noise.with_rotation {
            Observation::pose(&p)
        } else {
            Observation::position(p.translation_m)
        };
        let r = model.residual(&z, noise);
        ep += r.e_pos_m;
        er += r.e_rot_rad;
    }
    let n = qs.len().max(1) as f64;
    (ep / n, er / n)
}
