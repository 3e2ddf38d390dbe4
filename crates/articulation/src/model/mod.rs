//! What a link model is: the candidate models behind one type, with forward kinematics,
//! projection (inverse kinematics), Jacobian and the residual of an observation against the
//! model, one file per kind. How they are estimated from observations is above this layer
//! (`parametric`, `gp`, `lm`).

mod gp;
mod prismatic;
mod rigid;
mod screw;

use serde::Serialize;

pub use gp::GpModel;
pub(crate) use gp::{Feat, MAX_FEAT, dist2, features, weights_for};
pub use prismatic::Prismatic;
pub use rigid::Rigid;
pub use screw::Screw;

use crate::kinds::{Config, LatentMethod, MAX_DOFS, ModelKind};
use crate::likelihood::NoiseModel;
use crate::pose::{Observation, Pose, PoseJson, quat_xyzw, rotation_angle_between, vec3};

/// One fitted link model of any kind.
#[derive(Clone, Debug)]
pub enum LinkModel {
    Rigid(Rigid),
    Prismatic(Prismatic),
    Revolute(Screw),
    Helical(Screw),
    Gp(Box<GpModel>),
}

/// How well one observation is explained: its projected configuration and residuals.
#[derive(Clone, Copy, Debug)]
pub struct Residual {
    pub q: Config,
    pub e_pos_m: f64,
    /// 0 when orientation is not observed.
    pub e_rot_rad: f64,
}

impl LinkModel {
    pub fn kind(&self) -> ModelKind {
        match self {
            LinkModel::Rigid(_) => ModelKind::Rigid,
            LinkModel::Prismatic(_) => ModelKind::Prismatic,
            LinkModel::Revolute(_) => ModelKind::Revolute,
            LinkModel::Helical(_) => ModelKind::Helical,
            LinkModel::Gp(_) => ModelKind::Gp,
        }
    }

    pub fn dofs(&self) -> usize {
        match self {
            LinkModel::Rigid(_) => 0,
            LinkModel::Gp(g) => g.latent_dims(),
            _ => 1,
        }
    }

    /// Forward kinematics f(q) → pose of the moving part.
    pub fn forward(&self, q: &[f64]) -> Pose {
        let q0 = q.first().copied().unwrap_or(0.0);
        match self {
            LinkModel::Rigid(m) => m.forward(),
            LinkModel::Prismatic(m) => m.forward(q0),
            LinkModel::Revolute(m) | LinkModel::Helical(m) => m.forward(q0),
            LinkModel::Gp(m) => m.forward(q),
        }
    }

    /// Inverse kinematics f⁻¹(z) → q (eq. 4.29), the projection of an observation onto the model.
    pub fn inverse(&self, z: &Observation, noise: &NoiseModel) -> Config {
        let mut q = [0.0; MAX_DOFS];
        match self {
            LinkModel::Rigid(_) => {}
            LinkModel::Prismatic(m) => q[0] = m.inverse(z),
            LinkModel::Revolute(m) | LinkModel::Helical(m) => q[0] = m.inverse(z, noise),
            LinkModel::Gp(m) => q = m.inverse(z),
        }
        q
    }

    /// ∂f/∂q: one column per DOF, `[vx, vy, vz, ωx, ωy, ωz]` (linear velocity of the part's
    /// origin and angular velocity in the parent frame), by central differences.
    pub fn jacobian(&self, q: &[f64]) -> Vec<[f64; 6]> {
        let d = self.dofs();
        let h = 1e-6;
        (0..d)
            .map(|j| {
                let mut qp = [0.0; MAX_DOFS];
                let mut qm = [0.0; MAX_DOFS];
                qp[..d].copy_from_slice(&q[..d]);
                qm[..d].copy_from_slice(&q[..d]);
                qp[j] += h;
                qm[j] -= h;
                let (a, b) = (self.forward(&qp), self.forward(&qm));
                let v = (a.translation_m - b.translation_m) / (2.0 * h);
                let w = (a.rotation * b.rotation.inverse()).scaled_axis() / (2.0 * h);
                [v.x, v.y, v.z, w.x, w.y, w.z]
            })
            .collect()
    }

    /// Residual of observation `i` of the `n` the model was fitted on: like [`Self::residual`],
    /// but a GP scores its own stored points by leave-one-out prediction.
    pub(crate) fn training_residual(
        &self,
        i: usize,
        n: usize,
        z: &Observation,
        noise: &NoiseModel,
    ) -> Residual {
        if let LinkModel::Gp(g) = self
            && let Some(p) = g.loo_prediction(i, n)
        {
            let q = g.inverse(z);
            let e_pos_m = (z.position_m - p.translation_m).norm();
            let e_rot_rad = match (z.rotation, noise.with_rotation) {
                (Some(r), true) => rotation_angle_between(&r, &p.rotation),
                _ => 0.0,
            };
            return Residual {
                q,
                e_pos_m,
                e_rot_rad,
            };
        }
        self.residual(z, noise)
    }

    pub fn residual(&self, z: &Observation, noise: &NoiseModel) -> Residual {
        if let LinkModel::Revolute(s) | LinkModel::Helical(s) = self {
            let (q0, e_pos_m, e_rot_rad) = s.residual(z, noise);
            let mut q = [0.0; MAX_DOFS];
            q[0] = q0;
            return Residual {
                q,
                e_pos_m,
                e_rot_rad,
            };
        }
        let q = self.inverse(z, noise);
        let p = self.forward(&q);
        let e_pos_m = (z.position_m - p.translation_m).norm();
        let e_rot_rad = match (z.rotation, noise.with_rotation) {
            (Some(r), true) => rotation_angle_between(&r, &p.rotation),
            _ => 0.0,
        };
        Residual {
            q,
            e_pos_m,
            e_rot_rad,
        }
    }

    /// Number of parameters k in the BIC (Table 4.1). Position-only tracks cannot identify the
    /// orientation parameters; the counts stay those of the thesis so scores are comparable
    /// across track kinds. The GP's are its length scales and signal level and the latent
    /// coordinates of its stored points: the outputs it interpolates are the observations
    /// themselves, which the likelihood already scores, not values it chooses.
    pub fn params_count(&self, _noise: &NoiseModel) -> usize {
        match self {
            LinkModel::Rigid(_) => 6,
            LinkModel::Prismatic(_) => 9,
            LinkModel::Revolute(_) => 12,
            LinkModel::Helical(_) => 13,
            LinkModel::Gp(g) => 1 + g.latent_dims() + g.latent_dims() * g.stored_points(),
        }
    }

    pub fn params(&self) -> ModelParams {
        match self {
            LinkModel::Rigid(m) => ModelParams::Rigid {
                position: vec3(&m.pose.translation_m),
                orientation: quat_xyzw(&m.pose.rotation),
            },
            LinkModel::Prismatic(m) => ModelParams::Prismatic {
                origin: vec3(&m.origin.translation_m),
                axis_dir: vec3(&m.axis),
                origin_orientation: quat_xyzw(&m.origin.rotation),
            },
            LinkModel::Revolute(m) => ModelParams::Revolute {
                axis_point: vec3(&m.axis_foot()),
                axis_dir: vec3(&m.axis),
                radius: m.radius_m(),
                reference: PoseJson::from(&m.reference),
            },
            LinkModel::Helical(m) => ModelParams::Helical {
                axis_point: vec3(&m.axis_foot()),
                axis_dir: vec3(&m.axis),
                radius: m.radius_m(),
                pitch_m_per_rad: m.pitch_m_per_rad,
                reference: PoseJson::from(&m.reference),
            },
            LinkModel::Gp(g) => ModelParams::Gp {
                latent_dims: g.latent_dims(),
                latent_method: g.latent_method(),
                stored_points: g.stored_points(),
                length_scales: g.length_scales().to_vec(),
                signal_std: g.signal_std(),
            },
        }
    }
}

/// Model parameters as serialised (CONTRACT.md `params`; extra keys are additions).
#[derive(Clone, Debug, Serialize, PartialEq)]
#[serde(untagged)]
pub enum ModelParams {
    Rigid {
        position: [f64; 3],
        orientation: [f64; 4],
    },
    Prismatic {
        origin: [f64; 3],
        axis_dir: [f64; 3],
        origin_orientation: [f64; 4],
    },
    Revolute {
        axis_point: [f64; 3],
        axis_dir: [f64; 3],
        radius: f64,
        reference: PoseJson,
    },
    Helical {
        axis_point: [f64; 3],
        axis_dir: [f64; 3],
        radius: f64,
        pitch_m_per_rad: f64,
        reference: PoseJson,
    },
    Gp {
        latent_dims: usize,
        latent_method: LatentMethod,
        stored_points: usize,
        length_scales: Vec<f64>,
        signal_std: f64,
    },
}

impl ModelParams {
    /// The same parameters with every position moved by `by` (a model fitted on a track
    /// shifted to start at the origin, told in the track's own frame). Directions,
    /// orientations and a GP's hyper-parameters do not change.
    #[must_use]
    pub fn translated(&self, by: &nalgebra::Vector3<f64>) -> ModelParams {
        let add = |p: &[f64; 3]| [p[0] + by.x, p[1] + by.y, p[2] + by.z];
        let moved = |r: &PoseJson| PoseJson {
            position: add(&r.position),
            orientation: r.orientation,
        };
        match self {
            ModelParams::Rigid {
                position,
                orientation,
            } => ModelParams::Rigid {
                position: add(position),
                orientation: *orientation,
            },
            ModelParams::Prismatic {
                origin,
                axis_dir,
                origin_orientation,
            } => ModelParams::Prismatic {
                origin: add(origin),
                axis_dir: *axis_dir,
                origin_orientation: *origin_orientation,
            },
            ModelParams::Revolute {
                axis_point,
                axis_dir,
                radius,
                reference,
            } => ModelParams::Revolute {
                axis_point: add(axis_point),
                axis_dir: *axis_dir,
                radius: *radius,
                reference: moved(reference),
            },
            ModelParams::Helical {
                axis_point,
                axis_dir,
                radius,
                pitch_m_per_rad,
                reference,
            } => ModelParams::Helical {
                axis_point: add(axis_point),
                axis_dir: *axis_dir,
                radius: *radius,
                pitch_m_per_rad: *pitch_m_per_rad,
                reference: moved(reference),
            },
            ModelParams::Gp { .. } => self.clone(),
        }
    }
}
