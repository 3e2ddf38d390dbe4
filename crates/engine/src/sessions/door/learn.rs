//! The door session's learning: the articulation model re-fitted from the end-effector
//! trajectory as it grows (thesis sec. 4.3), with the priors of earlier openings (Algorithm
//! 2, eq. 4.46) when the store has some, and the learned model compared with the scene's
//! true joint.
//!
//! Tracks are fitted shifted to start at the origin (as the priors are clustered), so a
//! door opened before from elsewhere, or a drawer like this one, can explain this one; the
//! reports are shifted back into the world.

use mantis_articulation::{
    ArticulationError, Cluster, FitConfig, FitReport, FittedModel, ModelKind, ModelParams,
    NoiseModel, Observation, align_to_start, cluster_trajectories, experiments, fit_and_report,
    fit_with_priors,
};
use mantis_backends::api::{JointKind, ObjectInfo};
use nalgebra::Vector3;

/// Observations a fit sees at most (evenly thinned from the trajectory): enough for the
/// shape, and a fit per period stays cheap.
const MAX_FIT_SAMPLES: usize = 40;
/// No model before the hand has moved this far and this many samples exist.
pub(crate) const MIN_FIT_TRAVEL_M: f64 = 0.03;
pub(crate) const MIN_FIT_SAMPLES: usize = 6;

/// The fit settings of a tool. Tracks are positions of the hand: a hook senses only where
/// it is; a gripper would sense the handle's orientation too, but it turns only once the
/// model says the handle turns. σ = 0.01 m for a hook as for a gripper: the noise the
/// simulated hand's track really has (2 mm from the forward model and encoders, the bar's
/// play in the cradle; odometry error shifts a track rather than spreading it, and the base
/// moves as commanded while pulling). The thesis's 0.05 m for Cody covered its base's
/// localization while driving; at 0.02 m a flap's first 40° still read as a slide (a 3 cm
/// sagitta), and pulled straight it stopped at the force limit on an empty store.
pub(crate) fn fit_config(_tool: &str, seed: u64) -> FitConfig {
    FitConfig {
        sigma_pos_m: 0.01,
        sigma_orient_rad: 5f64.to_radians(),
        // The hand moved with the handle, so the part is not rigid; a rigid model would
        // also give the controller no direction to pull in.
        models: vec![ModelKind::Prismatic, ModelKind::Revolute, ModelKind::Gp],
        seed,
        gp_max_points: 30,
        threads: 1,
        ..FitConfig::default()
    }
}

/// One fit of the trajectory so far.
#[derive(Clone, Debug)]
pub(crate) struct Learned {
    /// The model that drives the arm, in the aligned frame (the track's first position at
    /// the origin): the prior's when one explains the track better, else the track's own.
    pub model: FittedModel,
    /// The track's own fit, in the world (`fit` JSON of CONTRACT.md).
    pub report: FitReport,
    /// The prior cluster merged with, if any.
    pub prior: Option<usize>,
    /// Where the aligned frame's origin is in the world.
    pub origin_m: Vector3<f64>,
    /// How far the driving model says this track has opened (radians for a hinge, metres
    /// for a slide), over this track's own observations: a prior's configuration range spans
    /// earlier openings and would call a door open that has barely moved. 0 for a GP, whose
    /// latent units are no opening.
    pub opening: f64,
}

impl Learned {
    /// An observation of the world in the model's (aligned) frame.
    pub fn aligned(&self, z: &Observation) -> Observation {
        Observation {
            position_m: z.position_m - self.origin_m,
            rotation: z.rotation,
        }
    }

    pub fn selected(&self) -> &'static str {
        self.model.kind().name()
    }
}

/// Fits the trajectory (world frame), with the priors when there are some.
pub(crate) fn learn(
    track: &[Observation],
    priors: &[Cluster],
    cfg: &FitConfig,
) -> Result<Learned, ArticulationError> {
    let thinned = experiments::thin_track(track, MAX_FIT_SAMPLES);
    let origin_m = thinned
        .first()
        .map_or_else(Vector3::zeros, |o| o.position_m);
    let aligned = align_to_start(&thinned);
    // One fit gives both the track's own model and the report shown of it.
    let (own, report) = fit_and_report(&aligned, cfg)?;
    let (model, prior) = match prior_model(&aligned, &own, priors, cfg)? {
        Some((model, k)) => (model, Some(k)),
        None => (own, None),
    };
    let opening = track_opening(&model, &aligned);
    Ok(Learned {
        model,
        report: report.translated(&origin_m),
        prior,
        origin_m,
        opening,
    })
}

/// The span of the configurations `model` gives the observations, followed along the
/// track so that a hinge's angles do not jump at ±π.
fn track_opening(model: &FittedModel, aligned: &[Observation]) -> f64 {
    let revolute = match model.kind() {
        ModelKind::Revolute | ModelKind::Helical => true,
        ModelKind::Prismatic => false,
        ModelKind::Rigid | ModelKind::Gp => return 0.0,
    };
    let (mut q, mut lo, mut hi) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut prev: Option<f64> = None;
    for z in aligned {
        let now = model.model.inverse(z, &model.noise)[0];
        if let Some(p) = prev {
            let mut dq = now - p;
            if revolute {
                dq = (dq + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
            }
            q += dq;
            lo = lo.min(q);
            hi = hi.max(q);
        }
        prev = Some(now);
    }
    hi - lo
}

/// The model of the prior cluster the track merges with (eq. 4.46), when it explains the
/// track seen so far nearly as well as the track's own model does: early in a pulling the
/// first centimetres of a door and of a drawer look alike, and a merged model that has
/// already parted from the track would steer the hand off the handle.
fn prior_model(
    aligned: &[Observation],
    own: &FittedModel,
    priors: &[Cluster],
    cfg: &FitConfig,
) -> Result<Option<(FittedModel, usize)>, ArticulationError> {
    if priors.is_empty() {
        return Ok(None);
    }
    let pf = fit_with_priors(aligned, priors, cfg)?;
    let Some(k) = pf.merged_with else {
        return Ok(None);
    };
    let positions: Vec<Vector3<f64>> = aligned.iter().map(|o| o.position_m).collect();
    let noise = NoiseModel::new(cfg.sigma_pos_m, cfg.sigma_orient_rad, false);
    let err_own = experiments::projection_error(&own.model, &noise, &positions);
    let err_prior = experiments::projection_error(&pf.model.model, &noise, &positions);
    Ok((err_prior <= err_own + PRIOR_SLACK_M).then_some((pf.model, k)))
}

/// How much worse than its own model a prior's may explain the track and still drive.
const PRIOR_SLACK_M: f64 = 0.003;

/// The priors (Algorithm 2) from earlier trajectories, each aligned to start at the origin.
pub(crate) fn priors_from(
    tracks: &[Vec<Observation>],
    cfg: &FitConfig,
) -> Result<Vec<Cluster>, ArticulationError> {
    let aligned: Vec<Vec<Observation>> = tracks
        .iter()
        .filter(|t| t.len() >= MIN_FIT_SAMPLES)
        .map(|t| align_to_start(&experiments::thin_track(t, MAX_FIT_SAMPLES)))
        .collect();
    cluster_trajectories(&aligned, cfg)
}

/// How the learned model compares with the scene's joint.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Truth {
    /// |learned radius − true radius|, for a revolute joint learned as revolute.
    pub radius_error_m: Option<f64>,
    /// Angle between the learned and the true axis (either sign), when the model is of the
    /// joint's kind.
    pub axis_error_deg: Option<f64>,
    /// Mean distance of the true hand trajectory to the learned model (its prediction
    /// error on the trajectory).
    pub model_error_m: f64,
}

fn axis_angle_deg(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (a, b) = (Vector3::from(*a), Vector3::from(*b));
    let c = (a.dot(&b) / (a.norm() * b.norm()).max(1e-12))
        .abs()
        .min(1.0);
    c.acos().to_degrees()
}

/// Compares `learned` with the object's joint; `truth_m` are the hand's true positions
/// along the trajectory (world).
pub(crate) fn compare(learned: &Learned, obj: &ObjectInfo, truth_m: &[Vector3<f64>]) -> Truth {
    let aligned: Vec<Vector3<f64>> = truth_m.iter().map(|p| p - learned.origin_m).collect();
    let noise = NoiseModel::new(learned.model.noise.sigma_pos_m, 1.0, false);
    let model_error_m = experiments::projection_error(&learned.model.model, &noise, &aligned);
    // Radii and directions do not depend on where the aligned frame sits.
    let params = learned.model.model.params();
    let (radius_error_m, axis_error_deg) = match &params {
        ModelParams::Revolute {
            axis_dir, radius, ..
        }
        | ModelParams::Helical {
            axis_dir, radius, ..
        } if obj.kind == JointKind::Revolute => {
            let radius_error_m = truth_m
                .first()
                .map(|p| (radius - true_radius(obj, p)).abs());
            (
                radius_error_m,
                Some(axis_angle_deg(axis_dir, &obj.axis_world)),
            )
        }
        ModelParams::Prismatic { axis_dir, .. } if obj.kind == JointKind::Prismatic => {
            (None, Some(axis_angle_deg(axis_dir, &obj.axis_world)))
        }
        // A model of the wrong kind has no radius or axis to compare.
        _ => (None, None),
    };
    Truth {
        radius_error_m,
        axis_error_deg,
        model_error_m,
    }
}

/// Distance of `p` from the object's hinge line.
fn true_radius(obj: &ObjectInfo, p: &Vector3<f64>) -> f64 {
    let axis = Vector3::from(obj.axis_world)
        .try_normalize(1e-12)
        .unwrap_or_else(Vector3::z);
    let r = p - Vector3::from(obj.anchor_world_m);
    (r - axis * axis.dot(&r)).norm()
}

#[cfg(test)]
mod tests {
    use mantis_backends::api::Pose;

    use super::*;

    fn door() -> ObjectInfo {
        ObjectInfo {
            name: "door".into(),
            kind: JointKind::Revolute,
            limits: [0.0, 2.0],
            world_from_handle: Pose::IDENTITY,
            axis_world: [0.0, 0.0, 1.0],
            anchor_world_m: [2.0, 1.0, 0.0],
        }
    }

    fn door_track(to_rad: f64, n: usize) -> Vec<Observation> {
        (0..n)
            .map(|k| {
                let a = k as f64 * to_rad / (n - 1) as f64;
                Observation::position(Vector3::new(2.0 - 0.4 * a.sin(), 1.0 - 0.4 * a.cos(), 0.9))
            })
            .collect()
    }

    #[test]
    fn the_opening_is_this_tracks_even_when_a_prior_drives() {
        let cfg = FitConfig {
            sigma_pos_m: 0.005,
            ..fit_config("hook", 3)
        };
        // Earlier openings of the same door, all the way to 90°.
        let earlier = vec![door_track(1.57, 40), door_track(1.5, 40)];
        let priors = priors_from(&earlier, &cfg).unwrap();
        let learned = learn(&door_track(0.35, 15), &priors, &cfg).unwrap();
        assert!(learned.prior.is_some(), "the prior explains this door");
        // The merged model's range spans the earlier openings; this one has opened 20°.
        let merged_range = learned.model.config_range[0][1] - learned.model.config_range[0][0];
        assert!(merged_range > 1.2, "{merged_range}");
        assert!((learned.opening - 0.35).abs() < 0.05, "{}", learned.opening);
    }

    #[test]
    fn a_learned_door_is_compared_in_the_world_not_in_the_aligned_frame() {
        // A 0.4 m door about (2, 1) opening 60°, seen by a hook (positions only).
        let truth: Vec<Vector3<f64>> = (0..30)
            .map(|k| {
                let a = f64::from(k) * 1.05 / 29.0;
                Vector3::new(2.0 - 0.4 * a.sin(), 1.0 - 0.4 * a.cos(), 0.9)
            })
            .collect();
        let track: Vec<Observation> = truth.iter().map(|p| Observation::position(*p)).collect();
        let cfg = FitConfig {
            sigma_pos_m: 0.005,
            ..fit_config("hook", 1)
        };
        let learned = learn(&track, &[], &cfg).unwrap();
        assert_eq!(learned.selected(), "revolute");
        let t = compare(&learned, &door(), &truth);
        assert!(t.radius_error_m.unwrap() < 0.005, "{t:?}");
        assert!(t.axis_error_deg.unwrap() < 2.0, "{t:?}");
        assert!(t.model_error_m < 0.005, "{t:?}");
        // The report is in the world: the axis passes through the hinge.
        let ModelParams::Revolute { axis_point, .. } = learned.report.params else {
            panic!("{:?}", learned.report.params);
        };
        assert!((axis_point[0] - 2.0).abs() < 0.01 && (axis_point[1] - 1.0).abs() < 0.01);
    }
}
