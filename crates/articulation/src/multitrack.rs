//! Tracks of several parts, frame by frame, and the relative observations of a pair of parts
//! with the fitting options that suit them.

use crate::config::FitConfig;
use crate::pose::{Observation, Pose};

/// Observations of all parts, frame by frame (rows with the same time form one frame).
#[derive(Clone, Debug, Default)]
pub struct MultiTrack {
    pub parts: Vec<String>,
    pub times_s: Vec<f64>,
    /// `frames[t][part]`; a part may be missing in a frame.
    pub frames: Vec<Vec<Option<Observation>>>,
}

impl MultiTrack {
    /// Group `(t, part, observation)` rows; parts are numbered in order of appearance.
    pub fn from_rows(rows: impl IntoIterator<Item = (f64, String, Observation)>) -> Self {
        let mut mt = MultiTrack::default();
        let mut frame_of: Vec<(u64, usize)> = Vec::new();
        for (t, part, obs) in rows {
            let pi = if let Some(i) = mt.parts.iter().position(|p| *p == part) {
                i
            } else {
                mt.parts.push(part);
                for f in &mut mt.frames {
                    f.push(None);
                }
                mt.parts.len() - 1
            };
            let key = t.to_bits();
            let fi = if let Some(&(_, i)) = frame_of.iter().rev().find(|(k, _)| *k == key) {
                i
            } else {
                mt.times_s.push(t);
                mt.frames.push(vec![None; mt.parts.len()]);
                frame_of.push((key, mt.frames.len() - 1));
                mt.frames.len() - 1
            };
            mt.frames[fi][pi] = Some(obs);
        }
        mt
    }

    /// `(i, j, z_ij)` for every pair i < j seen together in at least 2 frames (the pairs a
    /// link model can be fitted to), in the order i, then j.
    pub fn observed_pairs(&self) -> Vec<(usize, usize, Vec<Observation>)> {
        let p = self.parts.len();
        (0..p)
            .flat_map(|i| (i + 1..p).map(move |j| (i, j)))
            .filter_map(|(i, j)| {
                let (z, _) = self.relative(i, j);
                (z.len() >= 2).then_some((i, j, z))
            })
            .collect()
    }

    /// Relative observations z_ij = y_i ⊖ y_j at the frames where both parts are seen, and
    /// those frames' indices. Without orientation of part i, the relative position is taken in
    /// the world frame.
    pub fn relative(&self, i: usize, j: usize) -> (Vec<Observation>, Vec<usize>) {
        let mut out = Vec::new();
        let mut idx = Vec::new();
        for (fi, f) in self.frames.iter().enumerate() {
            if let (Some(a), Some(b)) = (&f[i], &f[j]) {
                out.push(relative_observation(a, b));
                idx.push(fi);
            }
        }
        (out, idx)
    }
}

/// The observation of part b relative to part a (b in the frame of a).
pub(crate) fn relative_observation(a: &Observation, b: &Observation) -> Observation {
    match (a.rotation, b.rotation) {
        (Some(ra), Some(rb)) => {
            Observation::pose(&Pose::new(a.position_m, ra).between(&Pose::new(b.position_m, rb)))
        }
        (Some(ra), None) => Observation::position(ra.inverse() * (b.position_m - a.position_m)),
        _ => Observation::position(b.position_m - a.position_m),
    }
}

/// The fitting options for the relative observations `z` of a pair of parts. σ describes a
/// relative observation, as in the thesis, except for what grows with the distance d between
/// the parts: when orientations are observed, the parent's turn moves the child's relative
/// position by σ_r·d, which is added to σ_pos. At 2° and 0.8 m between a cabinet and its
/// drawer that is 2.8 cm where σ_pos is 5 mm: fitted at σ_pos alone, the drawer's line left most
/// observations as outliers and a GP took the pair.
pub fn relative_config(z: &[Observation], cfg: &FitConfig) -> FitConfig {
    let with_rotation = !z.is_empty() && z.iter().all(Observation::has_rotation);
    if !with_rotation {
        return cfg.clone();
    }
    // The median, so that outliers do not widen the noise of the rest.
    let mut d2: Vec<f64> = z.iter().map(|o| o.position_m.norm_squared()).collect();
    let mid = d2.len() / 2;
    let spread_m2 = *d2.select_nth_unstable_by(mid, f64::total_cmp).1;
    FitConfig {
        sigma_pos_m: (cfg.sigma_pos_m.powi(2) + cfg.sigma_orient_rad.powi(2) * spread_m2).sqrt(),
        ..cfg.clone()
    }
}
