//! Learning: one local model on one pair of parts and one action subset (robust, judged on
//! held-out predictions), and the structure search of Algorithm 1.

use nalgebra::Isometry3;

use crate::config::LearnConfig;
use crate::error::LearnError;
use crate::gp::{FitSpec, Kernel, basis_len, design, fit, fit_squared_exponential};
use crate::model::{BodySchema, LocalModel, ModelQuality};
use crate::pose::{Entries, entries, from_entries, pose_errors};
use crate::sample::{Sample, check_samples};

/// Uniform density of an outlier: positions in a 2 m cube, orientations uniform over SO(3)
/// (volume 8π²).
fn log_outlier_density() -> f64 {
    -(8.0f64).ln() - (8.0 * std::f64::consts::PI.powi(2)).ln()
}

/// The observed relative poses of one ordered pair of parts.
pub(crate) struct PairData {
    pub parent: usize,
    pub child: usize,
    /// Indices of the samples in which both parts were seen.
    pub rows: Vec<usize>,
    pub z: Vec<Isometry3<f64>>,
    pub entries: Vec<Entries>,
    /// Expected per-axis noise of z's position (m) and orientation (rad): two observations'
    /// noise, plus the parent's orientation noise swinging the lever arm to the child.
    pub sigma_pos_m: f64,
    pub sigma_orient_rad: f64,
}

pub(crate) fn pair_data(
    samples: &[Sample],
    parent: usize,
    child: usize,
    cfg: &LearnConfig,
) -> PairData {
    let mut rows = Vec::new();
    let mut z = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        if let Some(rel) = s.relative(parent, child) {
            rows.push(i);
            z.push(rel);
        }
    }
    let mean_sq_lever = if z.is_empty() {
        0.0
    } else {
        z.iter()
            .map(|t| t.translation.vector.norm_squared())
            .sum::<f64>()
            / z.len() as f64
    };
    let sigma_pos_m = (2.0 * cfg.sigma_pos_m.powi(2)
        + 2.0 / 3.0 * cfg.sigma_orient_rad.powi(2) * mean_sq_lever)
        .sqrt();
    PairData {
        parent,
        child,
        entries: z.iter().map(entries).collect(),
        rows,
        z,
        sigma_pos_m,
        sigma_orient_rad: std::f64::consts::SQRT_2 * cfg.sigma_orient_rad,
    }
}

/// A trained and tested local model.
pub(crate) struct Candidate {
    pub model: LocalModel,
}

/// Per-sample squared residual in units of the noise, averaged over the 6 axes.
fn score(data: &PairData, predicted: &Entries, observed: &Isometry3<f64>) -> (f64, f64, f64) {
    match from_entries(predicted) {
        Some(pred) => {
            let (ep, eo) = pose_errors(&pred, observed);
            let s = ((ep / data.sigma_pos_m).powi(2) + (eo / data.sigma_orient_rad).powi(2)) / 6.0;
            (s, ep, eo)
        }
        None => (f64::INFINITY, f64::INFINITY, f64::INFINITY),
    }
}

/// Trains a model of `data.parent → data.child` on the actions `subset` and tests it on
/// held-out predictions. Samples that stay beyond the validity bound are dropped and the
/// model refitted (at most `robust_iterations` times), so outliers do not bend it; when more
/// than the allowed share is off after the first fit, the best share is kept instead (a
/// trimmed start). `None` if there are too few samples for the subset.
pub(crate) fn fit_local(
    samples: &[Sample],
    data: &PairData,
    subset: &[usize],
    cfg: &LearnConfig,
) -> Option<Candidate> {
    let n = data.rows.len();
    let k = subset.len();
    // Parameters the fit must leave room for: the basis, or for the kernel form a few.
    let p = match cfg.kernel {
        Kernel::Periodic => basis_len(k),
        Kernel::SquaredExponential { .. } => k + 1,
    };
    if n < cfg.min_samples_for(k).max(2) {
        return None;
    }
    let actions: Vec<&[f64]> = data.rows.iter().map(|&r| &samples[r].action[..]).collect();
    let phi = match cfg.kernel {
        Kernel::Periodic => Some(design(&actions, subset)),
        Kernel::SquaredExponential { .. } => None,
    };
    let inputs: Vec<Vec<f64>> = match cfg.kernel {
        Kernel::Periodic => Vec::new(),
        Kernel::SquaredExponential { .. } => actions
            .iter()
            .map(|a| subset.iter().map(|&i| a[i]).collect())
            .collect(),
    };
    let spec = FitSpec {
        // A small rotation δ moves each of the 9 matrix entries by about δ·√(2/3).
        rot: data.sigma_orient_rad * (2.0f64 / 3.0).sqrt(),
        pos_m: data.sigma_pos_m,
        factors: &cfg.noise_factors,
    };
    let bound = cfg.valid_sigma.powi(2);
    let keep = ((1.0 - cfg.max_outlier_fraction) * n as f64).ceil() as usize;
    let mut mask = vec![true; n];
    let mut iteration = 0;
    let (fitted, scores) = loop {
        let fitted = match (&phi, &cfg.kernel) {
            (Some(phi), _) => fit(phi, &data.entries, &mask, &spec)?,
            (None, Kernel::SquaredExponential { length_scales_rad }) => {
                fit_squared_exponential(&inputs, &data.entries, &mask, &spec, length_scales_rad)?
            }
            (None, Kernel::Periodic) => return None,
        };
        let scores: Vec<(f64, f64, f64)> = fitted
            .held_out
            .iter()
            .zip(&data.z)
            .map(|(e, z)| score(data, e, z))
            .collect();
        if iteration >= cfg.robust_iterations {
            break (fitted, scores);
        }
        let mut next: Vec<bool> = scores.iter().map(|s| s.0 <= bound).collect();
        let inliers = next.iter().filter(|&&b| b).count();
        if iteration == 0 && inliers < keep {
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&a, &b| scores[a].0.total_cmp(&scores[b].0));
            next = vec![false; n];
            for &i in &order[..keep] {
                next[i] = true;
            }
        }
        let count = next.iter().filter(|&&b| b).count();
        if next == mask || count < (p + 1).max(cfg.min_samples_for(k)) {
            break (fitted, scores);
        }
        mask = next;
        iteration += 1;
    };

    let inliers: Vec<bool> = scores.iter().map(|s| s.0 <= bound).collect();
    let n_in = inliers.iter().filter(|&&b| b).count();
    let gamma = (0.5 * cfg.max_outlier_fraction).max(1e-3);
    let log_norm = -1.5 * (2.0 * std::f64::consts::PI * data.sigma_pos_m.powi(2)).ln()
        - 1.5 * (2.0 * std::f64::consts::PI * data.sigma_orient_rad.powi(2)).ln();
    let log_out = log_outlier_density() + gamma.ln();
    let mut sum_ll = 0.0;
    let (mut sum_s, mut sum_p2, mut sum_o2) = (0.0, 0.0, 0.0);
    for (s, &inl) in scores.iter().zip(&inliers) {
        let ll_gauss = (1.0 - gamma).ln() + log_norm - 3.0 * s.0;
        // log(a + b) without overflow.
        let (hi, lo) = if ll_gauss > log_out {
            (ll_gauss, log_out)
        } else {
            (log_out, ll_gauss)
        };
        sum_ll += hi + (lo - hi).exp().ln_1p();
        if inl {
            sum_s += s.0;
            sum_p2 += s.1 * s.1;
            sum_o2 += s.2 * s.2;
        }
    }
    let denom = n_in.max(1) as f64;
    let mean_log_lik = sum_ll / n as f64;
    // The drop of the per-sample log-likelihood from a perfect fit to the 3σ threshold.
    let complexity_cost = 3.0 * bound;
    let valid = n_in >= keep && n_in > 0;
    let quality = ModelQuality {
        n_samples: n,
        n_inliers: n_in,
        mean_log_lik,
        quality: mean_log_lik - k as f64 * complexity_cost,
        rms_pos_m: (sum_p2 / denom).sqrt(),
        rms_orient_rad: (sum_o2 / denom).sqrt(),
        mean_sq_sigma: sum_s / denom,
        valid,
    };
    Some(Candidate {
        model: LocalModel::learned(
            data.parent,
            data.child,
            subset.to_vec(),
            fitted.model,
            quality,
        ),
    })
}

/// All subsets of `0..n` of size `k`, in lexicographic order.
pub(crate) fn subsets(n: usize, k: usize) -> Vec<Vec<usize>> {
    fn extend(start: usize, n: usize, k: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for i in start..n {
            cur.push(i);
            extend(i + 1, n, k, cur, out);
            cur.pop();
        }
    }
    let mut out = Vec::new();
    extend(0, n, k, &mut Vec::with_capacity(k), &mut out);
    out
}

/// Union-find over part indices.
#[derive(Clone)]
pub(crate) struct Components(Vec<usize>);

impl Components {
    pub fn new(n: usize) -> Self {
        Self((0..n).collect())
    }

    pub fn find(&mut self, mut a: usize) -> usize {
        while self.0[a] != a {
            self.0[a] = self.0[self.0[a]];
            a = self.0[a];
        }
        a
    }

    /// Joins the sets of `a` and `b`; false if they already were one.
    pub fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.0[ra.max(rb)] = ra.min(rb);
        true
    }

    /// The sets containing `parts`, each sorted, ordered by their smallest part.
    pub fn groups(&mut self, parts: &[usize]) -> Vec<Vec<usize>> {
        let mut groups: Vec<Vec<usize>> = Vec::new();
        let mut roots: Vec<usize> = Vec::new();
        for &p in parts {
            let r = self.find(p);
            if let Some(g) = roots.iter().position(|&x| x == r) {
                groups[g].push(p);
            } else {
                roots.push(r);
                groups.push(vec![p]);
            }
        }
        groups
    }
}

/// How many samples saw each part.
pub(crate) fn observation_counts(samples: &[Sample], n_parts: usize) -> Vec<usize> {
    let mut counts = vec![0; n_parts];
    for s in samples {
        for (c, o) in counts.iter_mut().zip(&s.observed) {
            *c += usize::from(o.is_some());
        }
    }
    counts
}

/// Quality difference below which two models count as equally good (noise moves the quality
/// of equivalent models by a few tenths).
const QUALITY_TIE: f64 = 1.0;

/// Parts rigidly joined (by chosen models on no action) form a rigid group, and a joint
/// between two groups is modelled equally well from any member of either: with a tool rigid
/// on the last link, `link6 → tool` predicts as well as `link6 → link7`, and noise decides
/// which scores higher, so the tree would flip between equivalent shapes as samples come.
/// Among the valid models on the same actions between the same two groups whose quality
/// ties with the chosen one, this keeps the one between the nearest parts (smallest mean
/// translation), the parts on either side of the joint. The tree stays spanning: each group
/// lies on one side of the replaced edge.
fn anchor_at_nearest_parts(
    chosen: &mut [LocalModel],
    valid: &[LocalModel],
    pairs: &[PairData],
    n_parts: usize,
    q: impl Fn(&LocalModel) -> f64,
) {
    let mut rigid = Components::new(n_parts);
    for m in chosen.iter().filter(|m| m.complexity() == 0) {
        rigid.union(m.parent(), m.child());
    }
    let group: Vec<usize> = (0..n_parts).map(|p| rigid.find(p)).collect();
    let lever = |m: &LocalModel| {
        pairs
            .iter()
            .find(|d| d.parent == m.parent() && d.child == m.child())
            .filter(|d| !d.z.is_empty())
            .map_or(f64::INFINITY, |d| {
                d.z.iter().map(|z| z.translation.vector.norm()).sum::<f64>() / d.z.len() as f64
            })
    };
    for slot in chosen.iter_mut() {
        if slot.complexity() == 0 {
            continue;
        }
        let (ga, gb) = (group[slot.parent()], group[slot.child()]);
        let qm = q(slot);
        let best = valid
            .iter()
            .filter(|c| {
                let (ca, cb) = (group[c.parent()], group[c.child()]);
                c.actions() == slot.actions()
                    && q(c) >= qm - QUALITY_TIE
                    && ((ca, cb) == (ga, gb) || (ca, cb) == (gb, ga))
            })
            .min_by(|a, b| lever(a).total_cmp(&lever(b)));
        if let Some(b) = best {
            *slot = b.clone();
        }
    }
}

/// Learns a body schema from motor-babbling samples (Algorithm 1): local models are trained
/// layer by layer of complexity k = 0, 1, …; after each layer, if the valid models found so far
/// span every observed part, the minimum spanning tree on −q(M) is the structure. A layer only
/// trains models between parts that the layers before it left unconnected: a valid model of
/// lower complexity always scores higher, so no other model of the layer could enter the
/// tree. Parts never observed are left out; the root is the part seen most often unless the
/// configuration names one.
pub fn learn(samples: &[Sample], cfg: &LearnConfig) -> Result<BodySchema, LearnError> {
    cfg.validate()?;
    let shape = check_samples(samples)?;
    let counts = observation_counts(samples, shape.n_parts);
    let observed: Vec<usize> = (0..shape.n_parts).filter(|&p| counts[p] > 0).collect();
    if observed.len() < 2 {
        return Err(LearnError::TooFewObservedParts { observed });
    }
    let root = match cfg.root {
        Some(r) if r >= shape.n_parts => {
            return Err(LearnError::RootOutOfRange {
                root: r,
                n_parts: shape.n_parts,
            });
        }
        Some(r) if counts[r] == 0 => return Err(LearnError::RootUnobserved { root: r }),
        Some(r) => r,
        None => {
            // Most observed, lowest index on ties.
            let best = counts.iter().max().copied().unwrap_or(0);
            counts.iter().position(|&c| c == best).unwrap_or(0)
        }
    };

    let mut pairs: Vec<PairData> = Vec::new();
    for (a, &i) in observed.iter().enumerate() {
        for &j in &observed[a + 1..] {
            pairs.push(pair_data(samples, i, j, cfg));
        }
    }

    let mut valid: Vec<LocalModel> = Vec::new();
    let mut connected = Components::new(shape.n_parts);
    let mut models_evaluated = 0;
    let mut spanning = false;
    for k in 0..=cfg.max_complexity.min(shape.n_actions) {
        let mut before = connected.clone();
        let mut layer = Vec::new();
        for data in &pairs {
            if before.find(data.parent) == before.find(data.child) {
                continue;
            }
            for subset in subsets(shape.n_actions, k) {
                if let Some(c) = fit_local(samples, data, &subset, cfg) {
                    models_evaluated += 1;
                    if c.model.quality().is_some_and(|q| q.valid) {
                        layer.push(c.model);
                    }
                }
            }
        }
        for m in &layer {
            connected.union(m.parent(), m.child());
        }
        valid.extend(layer);
        let r = connected.find(root);
        if observed.iter().all(|&p| connected.find(p) == r) {
            spanning = true;
            break;
        }
    }
    if !spanning {
        return Err(LearnError::NoSpanningTree {
            max_complexity: cfg.max_complexity,
            components: connected.groups(&observed),
            models_evaluated,
        });
    }

    // Kruskal on −q(M); layers first, as the quality measure orders them.
    let q = |m: &LocalModel| m.quality().map_or(f64::NEG_INFINITY, |q| q.quality);
    valid.sort_by(|a, b| {
        a.complexity()
            .cmp(&b.complexity())
            .then(q(b).total_cmp(&q(a)))
    });
    let mut tree = Components::new(shape.n_parts);
    let mut chosen: Vec<LocalModel> = Vec::new();
    for m in &valid {
        if tree.union(m.parent(), m.child()) {
            chosen.push(m.clone());
        }
    }
    anchor_at_nearest_parts(&mut chosen, &valid, &pairs, shape.n_parts, q);

    // Direct the edges away from the root; a model learned the other way round is retrained
    // on the inverted relative poses (the same samples and actions).
    let mut edges = Vec::with_capacity(chosen.len());
    let mut reached = vec![false; shape.n_parts];
    reached[root] = true;
    let mut frontier = vec![root];
    while let Some(p) = frontier.pop() {
        for m in &chosen {
            let other = if m.parent() == p && !reached[m.child()] {
                m.child()
            } else if m.child() == p && !reached[m.parent()] {
                m.parent()
            } else {
                continue;
            };
            reached[other] = true;
            frontier.push(other);
            if m.parent() == p {
                edges.push(m.clone());
            } else {
                let data = pair_data(samples, p, other, cfg);
                // The same samples trained it the other way round, so this fit exists.
                match fit_local(samples, &data, m.actions(), cfg) {
                    Some(refit) => edges.push(refit.model),
                    None => {
                        return Err(LearnError::NoSpanningTree {
                            max_complexity: cfg.max_complexity,
                            components: vec![observed],
                            models_evaluated,
                        });
                    }
                }
            }
        }
    }
    BodySchema::from_edges(
        shape.n_parts,
        shape.n_actions,
        root,
        edges,
        models_evaluated,
    )
    .map_err(|_| LearnError::NoSpanningTree {
        max_complexity: cfg.max_complexity,
        components: vec![observed],
        models_evaluated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subsets_enumerate_combinations() {
        assert_eq!(subsets(3, 0), vec![Vec::<usize>::new()]);
        assert_eq!(subsets(3, 2), vec![vec![0, 1], vec![0, 2], vec![1, 2]]);
        assert_eq!(subsets(7, 2).len(), 21);
        assert_eq!(subsets(7, 3).len(), 35);
        assert!(subsets(2, 3).is_empty());
        assert_eq!(subsets(2, 2), vec![vec![0, 1]]);
    }
}
