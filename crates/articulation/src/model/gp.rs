//! The nonparametric link model (eq. 4.23-4.25): a latent configuration from PCA or LLE (the
//! inverse kinematics) and Gaussian-process regression with a squared-exponential kernel from
//! the configuration back to the pose (the forward kinematics). Its fit is in `crate::gp`.

use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion, Vector3, Vector4};

use crate::kinds::{Config, LatentMethod, MAX_DOFS};
use crate::pose::{Observation, Pose};

pub(crate) const MAX_FEAT: usize = 6;
/// An observation's features: its position and, with orientation, its scaled rotation vector.
pub(crate) type Feat = [f64; MAX_FEAT];

/// A fitted Gaussian-process link (built by `crate::gp`).
#[derive(Clone, Debug)]
pub struct GpModel {
    pub(crate) method: LatentMethod,
    pub(crate) d: usize,
    pub(crate) with_rotation: bool,
    pub(crate) feat_dims: usize,
    /// Orientation features are log-map vectors scaled by σ_pos/σ_orient so that one unit of
    /// noise weighs the same in position and orientation.
    pub(crate) rot_scale: f64,
    pub(crate) ref_rot: UnitQuaternion<f64>,
    pub(crate) feat_mean: Feat,
    /// PCA: d principal directions.
    pub(crate) basis: Vec<Feat>,
    /// LLE: stored features and their latent coordinates.
    pub(crate) train_feat: Vec<Feat>,
    pub(crate) train_q: Vec<Config>,
    pub(crate) lle_k: usize,
    pub(crate) length_scales: [f64; MAX_DOFS],
    pub(crate) sf2_pos: f64,
    pub(crate) sf2_rot: f64,
    pub(crate) mean_pos: Vector3<f64>,
    pub(crate) mean_quat: Vector4<f64>,
    pub(crate) alpha_pos: DMatrix<f64>,
    pub(crate) alpha_rot: DMatrix<f64>,
    /// Number of observations the model was fitted on, and for each the index of its stored
    /// point (if stored) with the leave-one-out prediction there.
    pub(crate) n_fit: usize,
    pub(crate) loo: Vec<Option<Pose>>,
}

impl GpModel {
    pub fn latent_dims(&self) -> usize {
        self.d
    }

    pub fn latent_method(&self) -> LatentMethod {
        self.method
    }

    pub fn stored_points(&self) -> usize {
        self.train_q.len()
    }

    pub fn length_scales(&self) -> &[f64] {
        &self.length_scales[..self.d]
    }

    pub fn signal_std(&self) -> f64 {
        self.sf2_pos.sqrt()
    }

    fn features(&self, z: &Observation) -> Feat {
        features(z, self.with_rotation, &self.ref_rot, self.rot_scale)
    }

    fn kernel(&self, a: &[f64], b: &[f64]) -> f64 {
        let mut s = 0.0;
        for j in 0..self.d {
            let t = (a[j] - b[j]) / self.length_scales[j];
            s += t * t;
        }
        (-0.5 * s).exp()
    }

    /// The leave-one-out prediction for observation `i` of the `n` the model was fitted on:
    /// scoring stored points by it keeps the GP from being rewarded for memorising noise.
    pub(crate) fn loo_prediction(&self, i: usize, n: usize) -> Option<Pose> {
        if n != self.n_fit {
            return None;
        }
        self.loo.get(i).copied().flatten()
    }

    /// Inverse kinematics: the latent configuration of an observation.
    pub(crate) fn inverse(&self, z: &Observation) -> Config {
        let f = self.features(z);
        let mut q = [0.0; MAX_DOFS];
        match self.method {
            LatentMethod::Pca => {
                for (j, b) in self.basis.iter().enumerate() {
                    q[j] = (0..self.feat_dims)
                        .map(|i| b[i] * (f[i] - self.feat_mean[i]))
                        .sum();
                }
            }
            LatentMethod::Lle => {
                let w = reconstruction_weights(&f, &self.train_feat, self.feat_dims, self.lle_k);
                for (i, wi) in w {
                    for (qj, tj) in q.iter_mut().zip(&self.train_q[i]).take(self.d) {
                        *qj += wi * tj;
                    }
                }
            }
        }
        q
    }

    /// Forward kinematics: GP mean at q; the quaternion is re-normalised (the thesis
    /// ortho-normalises the 12 predicted matrix entries; normalising 4 is the same idea).
    pub(crate) fn forward(&self, q: &[f64]) -> Pose {
        let m = self.train_q.len();
        let mut pos = self.mean_pos;
        let mut quat = self.mean_quat;
        for i in 0..m {
            let k = self.kernel(q, &self.train_q[i]);
            if k < 1e-12 {
                continue;
            }
            for c in 0..3 {
                pos[c] += self.sf2_pos * k * self.alpha_pos[(i, c)];
            }
            if self.with_rotation {
                for c in 0..4 {
                    quat[c] += self.sf2_rot * k * self.alpha_rot[(i, c)];
                }
            }
        }
        let rot = if self.with_rotation && quat.norm() > 1e-9 {
            UnitQuaternion::from_quaternion(Quaternion::from(quat))
        } else {
            UnitQuaternion::identity()
        };
        Pose::new(pos, rot)
    }
}

pub(crate) fn features(
    z: &Observation,
    with_rotation: bool,
    ref_rot: &UnitQuaternion<f64>,
    rot_scale: f64,
) -> Feat {
    let mut f = [0.0; MAX_FEAT];
    f[..3].copy_from_slice(z.position_m.as_slice());
    if with_rotation && let Some(r) = z.rotation {
        let v = (ref_rot.inverse() * r).scaled_axis() * rot_scale;
        f[3..6].copy_from_slice(v.as_slice());
    }
    f
}

pub(crate) fn dist2(a: &Feat, b: &Feat, dims: usize) -> f64 {
    (0..dims).map(|i| (a[i] - b[i]).powi(2)).sum()
}

/// LLE reconstruction weights of `f` from its k nearest neighbours among `train`.
fn reconstruction_weights(f: &Feat, train: &[Feat], dims: usize, k: usize) -> Vec<(usize, f64)> {
    let mut nn: Vec<(f64, usize)> = train
        .iter()
        .enumerate()
        .map(|(i, t)| (dist2(f, t, dims), i))
        .collect();
    let k = k.min(nn.len());
    nn.select_nth_unstable_by(k.saturating_sub(1), |a, b| a.0.total_cmp(&b.0));
    nn.truncate(k);
    let idx: Vec<usize> = nn.iter().map(|x| x.1).collect();
    weights_for(f, train, &idx, dims)
}

pub(crate) fn weights_for(
    f: &Feat,
    train: &[Feat],
    idx: &[usize],
    dims: usize,
) -> Vec<(usize, f64)> {
    let k = idx.len();
    let mut c = DMatrix::zeros(k, k);
    for a in 0..k {
        for b in 0..k {
            c[(a, b)] = (0..dims)
                .map(|i| (train[idx[a]][i] - f[i]) * (train[idx[b]][i] - f[i]))
                .sum();
        }
    }
    let tr = c.trace();
    let reg = if tr > 0.0 { 1e-3 * tr } else { 1e-9 };
    for a in 0..k {
        c[(a, a)] += reg;
    }
    let ones = DVector::from_element(k, 1.0);
    let w = c
        .cholesky()
        .map_or_else(|| ones.clone(), |ch| ch.solve(&ones));
    let s = w.sum();
    idx.iter()
        .zip(w.iter())
        .map(|(&i, &wi)| {
            (
                i,
                if s.abs() > 1e-300 {
                    wi / s
                } else {
                    1.0 / k as f64
                },
            )
        })
        .collect()
}
