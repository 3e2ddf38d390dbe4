//! Kinematic graphs with closed chains (sec. 4.2, eq. 4.47-4.56): the whole-object likelihood
//! of a graph of link models, the randomized neighbourhood search over graphs that starts from
//! the spanning tree, and the exhaustive enumeration it is checked against.
//!
//! Per frame the part poses are found by a pose-graph least-squares problem (Levenberg–Marquardt):
//! the root pose and the object configuration are the unknowns, the part poses follow along a
//! spanning tree of the graph, every observed part pose is a factor (eq. 4.47-4.49), and every
//! edge that closes a loop is a factor between the two part poses it links. The configuration
//! is the stacked link configuration of eq. 4.55, restricted for graphs with loops to the
//! D-dimensional PCA subspace of eq. 4.56. Trees have D = Σ d_ij (their links move
//! independently, as the thesis states); for loops D minimises the BIC. The whole-object
//! log-likelihood is Σ log p(y | x̂) − n·D·log n (eq. 4.50-4.54) with the same
//! Gaussian/uniform-outlier mixture as the links, and the BIC counts the link parameters plus
//! D·D_links for the projection.
//!
//! Because the configuration is fitted jointly with the poses, a redundant edge that agrees
//! with the rest (two drawers that slide in parallel) leaves the likelihood unchanged and only
//! costs parameters, while an edge that closes a real loop pays for itself by removing DOFs.

use std::collections::HashMap;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, SymmetricEigen, UnitQuaternion, Vector3};
use nalgebra034 as na34;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::FitError;
use crate::config::FitConfig;
use crate::fit::{FittedModel, fit_and_select};
use crate::likelihood::{NoiseModel, em_outlier_ratio, score};
use crate::pose::{Observation, Pose, rotation_angle_between};
use crate::structure::{MultiTrack, relative_observation};

/// Graphs are sets of pair indices; 128 pairs allow 16 parts.
pub type GraphMask = u128;

/// Largest number of parts a graph mask can hold.
pub const MAX_PARTS: usize = 16;

/// The selected model of one pair of parts, for z_ij = y_i ⊖ y_j with i < j.
#[derive(Clone, Debug)]
pub struct PairModel {
    pub i: usize,
    pub j: usize,
    pub model: FittedModel,
}

/// The link model of every pair of parts that is observed together.
#[derive(Clone, Debug)]
pub struct PairModels {
    pub parts: usize,
    pub pairs: Vec<PairModel>,
}

impl PairModels {
    /// `(i, j, BIC)` of every pair, for the spanning tree.
    pub fn costs(&self) -> Vec<(usize, usize, f64)> {
        self.pairs.iter().map(|e| (e.i, e.j, e.model.bic)).collect()
    }

    pub fn mask_of(&self, pair_indices: &[usize]) -> GraphMask {
        pair_indices.iter().fold(0, |m, &e| m | (1 << e))
    }

    pub fn edges_of(&self, mask: GraphMask) -> Vec<usize> {
        (0..self.pairs.len())
            .filter(|&e| mask >> e & 1 == 1)
            .collect()
    }

    /// Whether the edges of `mask` connect all parts.
    pub fn connects(&self, mask: GraphMask) -> bool {
        let mut parent: Vec<usize> = (0..self.parts).collect();
        fn find(parent: &mut [usize], mut x: usize) -> usize {
            while parent[x] != x {
                parent[x] = parent[parent[x]];
                x = parent[x];
            }
            x
        }
        let mut groups = self.parts;
        for e in self.edges_of(mask) {
            let (a, b) = (
                find(&mut parent, self.pairs[e].i),
                find(&mut parent, self.pairs[e].j),
            );
            if a != b {
                parent[a] = b;
                groups -= 1;
            }
        }
        groups <= 1
    }

    /// Every graph over the fitted pairs that connects all parts (exhaustive; small objects).
    pub fn connected_graphs(&self) -> Result<Vec<GraphMask>, FitError> {
        let m = self.pairs.len();
        if m > 20 {
            return Err(FitError::BadStructure(format!(
                "enumerating all graphs of {m} pairs is not tractable (at most 20)"
            )));
        }
        Ok((1..(1u128 << m)).filter(|&g| self.connects(g)).collect())
    }
}

/// Fit and select a link model for every pair of parts seen together in at least 2 frames.
pub fn fit_pairs(track: &MultiTrack, cfg: &FitConfig) -> Result<PairModels, FitError> {
    let p = track.parts.len();
    if p > MAX_PARTS {
        return Err(FitError::BadStructure(format!(
            "at most {MAX_PARTS} parts, got {p}"
        )));
    }
    let mut pairs = Vec::new();
    for i in 0..p {
        for j in i + 1..p {
            let (z, _) = track.relative(i, j);
            if z.len() < 2 {
                continue;
            }
            let (model, _) = fit_and_select(&z, cfg)?;
            pairs.push(PairModel { i, j, model });
        }
    }
    Ok(PairModels { parts: p, pairs })
}

/// The frames in which every part is observed: the data of the whole-object likelihood.
#[derive(Clone, Debug)]
pub struct ObjectFrames {
    /// `frames[t][part]`.
    pub frames: Vec<Vec<Observation>>,
    /// Noise of one part observation; orientation is used when every part has it.
    pub noise: NoiseModel,
    pub outlier_prior_weight: f64,
}

impl ObjectFrames {
    pub fn new(track: &MultiTrack, cfg: &FitConfig) -> Self {
        let frames: Vec<Vec<Observation>> = track
            .frames
            .iter()
            .filter_map(|f| f.iter().copied().collect::<Option<Vec<_>>>())
            .collect();
        let with_rotation =
            !frames.is_empty() && frames.iter().flatten().all(Observation::has_rotation);
        Self {
            frames,
            noise: NoiseModel::new(cfg.sigma_pos_m, cfg.sigma_orient_rad, with_rotation),
            outlier_prior_weight: cfg.outlier_prior_weight,
        }
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// At most `max_frames` frames, evenly spaced over the sequence.
    pub fn thinned(&self, max_frames: usize) -> ObjectFrames {
        let n = self.frames.len();
        if n <= max_frames || max_frames == 0 {
            return self.clone();
        }
        let frames = (0..max_frames)
            .map(|k| self.frames[k * (n - 1) / (max_frames - 1).max(1)].clone())
            .collect();
        ObjectFrames {
            frames,
            ..self.clone()
        }
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

/// The score of one kinematic graph.
#[derive(Clone, Debug)]
pub struct GraphScore {
    pub mask: GraphMask,
    /// Whole-object BIC: −2·(Σ log p(y | x̂) − n·D·log n) + (Σ k_ij + k_PCA)·log n.
    pub bic: f64,
    /// Σ log p(y | x̂) − n·D·log n at the selected D (eq. 4.54, with the outlier prior).
    pub log_likelihood: f64,
    pub params: usize,
    /// Object DOFs D.
    pub dofs: usize,
    /// Σ d_ij over the edges.
    pub link_dofs: usize,
    pub is_loop: bool,
    /// BIC for each D = 0..=link_dofs; +∞ where D is not admissible (trees have D = link_dofs)
    /// or was not evaluated (the scan from D_links down stops after two worse counts).
    pub dof_bics: Vec<f64>,
    /// Mean position error of the part poses x̂ against the observations at the selected D.
    pub pos_error_m: f64,
}

/// One traversal step of the spanning tree: the pose of `to` follows from `from` by a pair's
/// model (forward when `from` is that pair's i).
#[derive(Clone, Copy, Debug)]
struct Step {
    from: usize,
    to: usize,
    slot: usize,
    forward: bool,
}

/// An edge of the graph with its slice of the stacked configuration.
struct Link<'a> {
    i: usize,
    j: usize,
    model: &'a FittedModel,
    offset: usize,
    dofs: usize,
}

struct GraphCtx<'a> {
    links: Vec<Link<'a>>,
    steps: Vec<Step>,
    /// Indices into `links` of the edges that close loops.
    closures: Vec<usize>,
    parts: usize,
    link_dofs: usize,
    noise: NoiseModel,
    /// q = mean + basis·s.
    mean: Vec<f64>,
    basis: DMatrix<f64>,
}

impl GraphCtx<'_> {
    fn root_dims(&self) -> usize {
        if self.noise.with_rotation { 6 } else { 3 }
    }

    fn configuration(&self, s: &[f64], q: &mut [f64]) {
        for (r, qr) in q.iter_mut().enumerate() {
            *qr = self.mean[r] + (0..s.len()).map(|c| self.basis[(r, c)] * s[c]).sum::<f64>();
        }
    }

    fn link_pose(&self, l: &Link, q: &[f64]) -> Pose {
        l.model.model.forward(&q[l.offset..l.offset + l.dofs])
    }

    /// Position-only objects compose in the world frame, as their relative observations do.
    fn chain(&self, a: &Pose, rel: &Pose, forward: bool) -> Pose {
        match (self.noise.with_rotation, forward) {
            (true, true) => a.compose(rel),
            (true, false) => a.compose(&rel.inverse()),
            (false, true) => Pose::new(a.translation_m + rel.translation_m, a.rotation),
            (false, false) => Pose::new(a.translation_m - rel.translation_m, a.rotation),
        }
    }

    fn poses(&self, x: &[f64], root0: &Pose, q: &mut [f64], poses: &mut [Pose]) {
        let rd = self.root_dims();
        self.configuration(&x[rd..], q);
        let t = Vector3::new(x[0], x[1], x[2]);
        let rot = if rd == 6 {
            UnitQuaternion::from_scaled_axis(Vector3::new(x[3], x[4], x[5])) * root0.rotation
        } else {
            UnitQuaternion::identity()
        };
        poses[0] = Pose::new(root0.translation_m + t, rot);
        for s in &self.steps {
            let rel = self.link_pose(&self.links[s.slot], q);
            poses[s.to] = self.chain(&poses[s.from], &rel, s.forward);
        }
    }

    fn relative(&self, a: &Pose, b: &Pose) -> Pose {
        if self.noise.with_rotation {
            a.between(b)
        } else {
            Pose::new(
                b.translation_m - a.translation_m,
                UnitQuaternion::identity(),
            )
        }
    }

    fn residuals(&self, x: &[f64], root0: &Pose, obs: &[Observation], out: &mut Vec<f64>) {
        let mut q = vec![0.0; self.link_dofs];
        let mut poses = vec![Pose::identity(); self.parts];
        self.poses(x, root0, &mut q, &mut poses);
        out.clear();
        let (sp, so) = (self.noise.sigma_pos_m, self.noise.sigma_orient_rad);
        let rot = self.noise.with_rotation;
        let mut push = |a: &Pose, b: &Pose| {
            let d = (a.translation_m - b.translation_m) / sp;
            out.extend_from_slice(d.as_slice());
            if rot {
                let w = (b.rotation.inverse() * a.rotation).scaled_axis() / so;
                out.extend_from_slice(w.as_slice());
            }
        };
        for (k, y) in obs.iter().enumerate() {
            let yp = Pose::new(
                y.position_m,
                y.rotation.unwrap_or_else(UnitQuaternion::identity),
            );
            push(&poses[k], &yp);
        }
        for &c in &self.closures {
            let l = &self.links[c];
            let rel = self.relative(&poses[l.i], &poses[l.j]);
            push(&rel, &self.link_pose(l, &q));
        }
    }
}

struct FrameProblem<'a> {
    ctx: &'a GraphCtx<'a>,
    obs: &'a [Observation],
    root0: Pose,
    x: na34::DVector<f64>,
}

impl LeastSquaresProblem<f64, na34::Dyn, na34::Dyn> for FrameProblem<'_> {
    type ResidualStorage = na34::storage::Owned<f64, na34::Dyn>;
    type JacobianStorage = na34::storage::Owned<f64, na34::Dyn, na34::Dyn>;
    type ParameterStorage = na34::storage::Owned<f64, na34::Dyn>;

    fn set_params(&mut self, x: &na34::DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> na34::DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<na34::DVector<f64>> {
        let mut r = Vec::new();
        self.ctx
            .residuals(self.x.as_slice(), &self.root0, self.obs, &mut r);
        r.iter()
            .all(|v| v.is_finite())
            .then(|| na34::DVector::from_vec(r))
    }

    fn jacobian(&self) -> Option<na34::DMatrix<f64>> {
        // Forward differences: the link models are black boxes (GP, screw projections).
        let n = self.x.len();
        let mut x = self.x.as_slice().to_vec();
        let mut r0 = Vec::new();
        self.ctx.residuals(&x, &self.root0, self.obs, &mut r0);
        let m = r0.len();
        let mut jac = na34::DMatrix::zeros(m, n);
        let mut r1 = Vec::with_capacity(m);
        for c in 0..n {
            let h = 1e-6 * x[c].abs().max(1.0);
            let keep = x[c];
            x[c] += h;
            self.ctx.residuals(&x, &self.root0, self.obs, &mut r1);
            x[c] = keep;
            for r in 0..m {
                jac[(r, c)] = (r1[r] - r0[r]) / h;
            }
        }
        jac.iter().all(|v| v.is_finite()).then_some(jac)
    }
}

/// Breadth-first spanning tree of the graph from part 0: traversal steps and closing edges.
fn spanning_steps(parts: usize, links: &[Link]) -> (Vec<Step>, Vec<usize>) {
    let mut seen = vec![false; parts];
    let mut used = vec![false; links.len()];
    let mut steps = Vec::new();
    seen[0] = true;
    let mut queue = std::collections::VecDeque::from([0usize]);
    while let Some(u) = queue.pop_front() {
        for (slot, l) in links.iter().enumerate() {
            if used[slot] {
                continue;
            }
            let (to, forward) = if l.i == u && !seen[l.j] {
                (l.j, true)
            } else if l.j == u && !seen[l.i] {
                (l.i, false)
            } else {
                continue;
            };
            used[slot] = true;
            seen[to] = true;
            queue.push_back(to);
            steps.push(Step {
                from: u,
                to,
                slot,
                forward,
            });
        }
    }
    let closures = (0..links.len()).filter(|&s| !used[s]).collect();
    (steps, closures)
}

/// Whole-object score of one graph; `None` when its edges do not connect all parts or no frame
/// shows every part.
pub fn evaluate_graph(
    frames: &ObjectFrames,
    pairs: &PairModels,
    mask: GraphMask,
) -> Option<GraphScore> {
    if frames.is_empty() || !pairs.connects(mask) {
        return None;
    }
    let mut links = Vec::new();
    let mut offset = 0;
    for e in pairs.edges_of(mask) {
        let pm = &pairs.pairs[e];
        let d = pm.model.dofs();
        links.push(Link {
            i: pm.i,
            j: pm.j,
            model: &pm.model,
            offset,
            dofs: d,
        });
        offset += d;
    }
    let link_dofs = offset;
    let (steps, closures) = spanning_steps(pairs.parts, &links);
    let is_loop = !closures.is_empty();
    let n = frames.len();
    let nf = n as f64;
    let ln_n = if n > 1 { nf.ln() } else { 0.0 };

    // Stacked link configurations of the observations (eq. 4.55).
    let mut q_obs = DMatrix::<f64>::zeros(n, link_dofs);
    for (r, f) in frames.frames.iter().enumerate() {
        for l in &links {
            let z = relative_observation(&f[l.i], &f[l.j]);
            let q = l.model.model.inverse(&z, &l.model.noise);
            for c in 0..l.dofs {
                q_obs[(r, l.offset + c)] = q[c];
            }
        }
    }
    let mean = DVector::from_fn(
        link_dofs,
        |c, _| {
            if n > 0 { q_obs.column(c).mean() } else { 0.0 }
        },
    );
    let centered = DMatrix::from_fn(n, link_dofs, |r, c| q_obs[(r, c)] - mean[c]);
    let eigvec = if is_loop && link_dofs > 0 {
        let cov = centered.transpose() * &centered / nf;
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..link_dofs).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        DMatrix::from_fn(link_dofs, link_dofs, |r, c| eig.eigenvectors[(r, order[c])])
    } else {
        DMatrix::identity(link_dofs, link_dofs)
    };

    let params_links: usize = links.iter().map(|l| l.model.params_count).sum();
    // Fewer DOFs first pay n·log n each and then lose the fit abruptly, so the BIC over D is
    // scanned downwards from D_links and the scan stops after two counts that do not improve.
    let candidates: Vec<usize> = if is_loop {
        (0..=link_dofs).rev().collect()
    } else {
        vec![link_dofs]
    };
    let mut worse_in_a_row = 0;
    let mut warm: Vec<Option<(Vec<f64>, Vec<f64>)>> = vec![None; n];
    let mut dof_bics = vec![f64::INFINITY; link_dofs + 1];
    let mut best: Option<(usize, f64, f64, usize, f64)> = None;
    // The cost is a sum of squares in σ units, so a relative change of 1e-6 is far below one
    // nat of likelihood; the default tolerances (~1e-14) would only spin on finite-difference
    // noise.
    let lm = LevenbergMarquardt::new()
        .with_ftol(1e-6)
        .with_xtol(1e-6)
        .with_gtol(1e-8)
        .with_patience(10);
    for d_obj in candidates {
        let full = d_obj == link_dofs;
        let (mean_d, basis) = if full {
            (
                vec![0.0; link_dofs],
                DMatrix::identity(link_dofs, link_dofs),
            )
        } else {
            (
                mean.iter().copied().collect(),
                eigvec.columns(0, d_obj).into_owned(),
            )
        };
        let ctx = GraphCtx {
            links: links
                .iter()
                .map(|l| Link {
                    i: l.i,
                    j: l.j,
                    model: l.model,
                    offset: l.offset,
                    dofs: l.dofs,
                })
                .collect(),
            steps: steps.clone(),
            closures: closures.clone(),
            parts: pairs.parts,
            link_dofs,
            noise: frames.noise,
            mean: mean_d,
            basis,
        };
        let rd = ctx.root_dims();
        let mut ratios = Vec::with_capacity(n * pairs.parts);
        let mut err_sum = 0.0;
        for (r, f) in frames.frames.iter().enumerate() {
            let root0 = Pose::new(
                f[0].position_m,
                f[0].rotation.unwrap_or_else(UnitQuaternion::identity),
            );
            // Start from the solution at the previous (larger) D, projected, when there is one.
            let mut x0 = vec![0.0; rd + d_obj];
            if let Some((root, q)) = &warm[r] {
                x0[..rd].copy_from_slice(root);
                for c in 0..d_obj {
                    x0[rd + c] = (0..link_dofs)
                        .map(|k| ctx.basis[(k, c)] * (q[k] - ctx.mean[k]))
                        .sum();
                }
            } else {
                for c in 0..d_obj {
                    x0[rd + c] = if full {
                        q_obs[(r, c)]
                    } else {
                        (0..link_dofs)
                            .map(|k| ctx.basis[(k, c)] * centered[(r, k)])
                            .sum()
                    };
                }
            }
            let problem = FrameProblem {
                ctx: &ctx,
                obs: f,
                root0,
                x: na34::DVector::from_vec(x0.clone()),
            };
            let (solved, _report) = lm.minimize(problem);
            let x = solved.x.as_slice();
            let x = if x.iter().all(|v| v.is_finite()) {
                x.to_vec()
            } else {
                x0
            };
            let mut q = vec![0.0; link_dofs];
            let mut poses = vec![Pose::identity(); pairs.parts];
            ctx.poses(&x, &root0, &mut q, &mut poses);
            warm[r] = Some((x[..rd].to_vec(), q.clone()));
            for (k, y) in f.iter().enumerate() {
                let ep = (poses[k].translation_m - y.position_m).norm();
                let er = match (y.rotation, frames.noise.with_rotation) {
                    (Some(ry), true) => rotation_angle_between(&ry, &poses[k].rotation),
                    _ => 0.0,
                };
                err_sum += ep;
                ratios.push(frames.noise.log_ratio(ep, er));
            }
        }
        let gamma = em_outlier_ratio(&ratios, 0.5, 50);
        let data_ll = score(
            &ratios,
            &frames.noise,
            0,
            frames.outlier_prior_weight,
            gamma,
        )
        .data_ll;
        let ll = data_ll - nf * d_obj as f64 * ln_n;
        let k_pca = if full { 0 } else { d_obj * link_dofs };
        let params = params_links + k_pca;
        let bic = -2.0 * ll + params as f64 * ln_n;
        dof_bics[d_obj] = bic;
        let err = err_sum / ratios.len().max(1) as f64;
        if best.is_none_or(|b| bic < b.1) {
            best = Some((d_obj, bic, ll, params, err));
            worse_in_a_row = 0;
        } else {
            worse_in_a_row += 1;
            if worse_in_a_row >= 2 {
                break;
            }
        }
    }
    let (dofs, bic, log_likelihood, params, pos_error_m) = best?;
    Some(GraphScore {
        mask,
        bic,
        log_likelihood,
        params,
        dofs,
        link_dofs,
        is_loop,
        dof_bics,
        pos_error_m,
    })
}

/// Outcome of a search over kinematic graphs.
#[derive(Clone, Debug)]
pub struct SearchResult {
    pub best: GraphScore,
    /// The graph the search started from (the spanning tree).
    pub start: GraphScore,
    /// Number of distinct graphs whose whole-object likelihood was evaluated.
    pub evaluations: usize,
}

/// Randomized neighbourhood search (sec. 4.2): from `start`, evaluate the graphs that differ by
/// one edge (added, or removed while the graph stays connected) in a random order, move to the
/// first that scores better, and stop when none does or after `max_evaluations` graphs. Never
/// worse than `start`.
pub fn neighbourhood_search(
    frames: &ObjectFrames,
    pairs: &PairModels,
    start: GraphMask,
    seed: u64,
    max_evaluations: usize,
) -> Option<SearchResult> {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut cache: HashMap<GraphMask, Option<GraphScore>> = HashMap::new();
    let start_score = evaluate_graph(frames, pairs, start)?;
    cache.insert(start, Some(start_score.clone()));
    let mut current = start_score.clone();
    let m = pairs.pairs.len();
    'outer: loop {
        let mut order: Vec<usize> = (0..m).collect();
        for k in (1..order.len()).rev() {
            let r = rng.random_range(0..=k);
            order.swap(k, r);
        }
        for e in order {
            let g = current.mask ^ (1 << e);
            if cache.contains_key(&g) || !pairs.connects(g) {
                continue;
            }
            if cache.len() >= max_evaluations {
                break 'outer;
            }
            let s = evaluate_graph(frames, pairs, g);
            cache.insert(g, s.clone());
            if let Some(s) = s
                && s.bic < current.bic
            {
                current = s;
                continue 'outer;
            }
        }
        break;
    }
    Some(SearchResult {
        best: current,
        start: start_score,
        evaluations: cache.len(),
    })
}

/// Exhaustive search over every connected graph (the global optimum, for small objects).
pub fn enumerate_graphs(
    frames: &ObjectFrames,
    pairs: &PairModels,
    start: GraphMask,
) -> Result<Option<SearchResult>, FitError> {
    let graphs = pairs.connected_graphs()?;
    let Some(start_score) = evaluate_graph(frames, pairs, start) else {
        return Ok(None);
    };
    let mut best = start_score.clone();
    let mut evaluations = 0;
    for g in graphs {
        evaluations += 1;
        if let Some(s) = evaluate_graph(frames, pairs, g)
            && s.bic < best.bic
        {
            best = s;
        }
    }
    Ok(Some(SearchResult {
        best,
        start: start_score,
        evaluations,
    }))
}
