//! Kinematic graphs with closed chains (sec. 4.2, eq. 4.47-4.56): the whole-object likelihood
//! of a graph of link models, the neighbourhood search over graphs that starts from
//! the spanning tree, and the exhaustive enumeration it is checked against.
//!
//! Per frame the part poses are found by a pose-graph least-squares problem (Levenberg–Marquardt):
//! the root pose and the object configuration are the unknowns, the part poses follow along the
//! graph's minimum spanning tree over pair BICs (its best links), every observed part pose is a
//! factor (eq. 4.47-4.49), and every other edge closes a loop as a factor between the two part
//! poses it links. The configuration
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

use nalgebra::{DMatrix, DVector, Matrix3, SymmetricEigen, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::FitError;
use crate::config::FitConfig;
use crate::fit::{FittedModel, fit_and_select};
use crate::likelihood::{NoiseModel, em_outlier_ratio, mixture_ll_upper_bound, score};
use crate::pose::{Observation, Pose, rotation_angle_between};
use crate::structure::{MultiTrack, relative_observation};

/// Graphs are sets of pair indices; 128 pairs allow 16 parts.
pub type GraphMask = u128;

/// Largest number of parts a graph mask can hold.
pub const MAX_PARTS: usize = 16;

/// The selected model of one pair of parts, for z_ij = y_i ⊖ y_j with i < j. When the GP is
/// known to be selected before its hyper-parameter search (its estimate without the search
/// already beats every parametric candidate), the search runs only once the model is asked for:
/// most pairs of a large object are never in a graph the structure search scores.
#[derive(Clone, Debug)]
pub struct PairModel {
    pub i: usize,
    pub j: usize,
    model: std::sync::OnceLock<FittedModel>,
    pending: Option<Box<PendingGp>>,
}

/// A GP selected for a pair, not yet fitted: what its fit needs and what is known before it.
#[derive(Clone, Debug)]
struct PendingGp {
    z: Vec<Observation>,
    cfg: FitConfig,
    /// The first of the GP's variants (in the fit's order, the one without the hyper-parameter
    /// search first) that beat every parametric candidate: one of the variants the fit
    /// compares, so the selected GP's BIC is at most this one's.
    sketch: FittedModel,
    /// The GP's perfect-fit BIC bound ([`crate::fit::candidate_bic_lower_bound`]) and its fewest
    /// parameters (one latent dimension).
    min_bic: f64,
    min_params: usize,
}

impl PairModel {
    /// A pair whose model is already selected.
    pub fn fitted(i: usize, j: usize, model: FittedModel) -> Self {
        Self {
            i,
            j,
            model: model.into(),
            pending: None,
        }
    }

    /// The selected model (the GP's hyper-parameter search runs here the first time, when it
    /// was left pending).
    pub fn model(&self) -> &FittedModel {
        self.model.get_or_init(|| {
            let p = self
                .pending
                .as_ref()
                .expect("a pair without a model has a pending GP");
            let noise = crate::fit::noise_for(&p.z, &p.cfg);
            // The fit `fit_and_select` runs; with its variants it cannot fail.
            crate::gp::fit_gp_evaluated(&p.z, &noise, &p.cfg).unwrap_or_else(|_| p.sketch.clone())
        })
    }

    /// The BIC the search orders candidate edges by: the selected model's, or for a pending GP
    /// that of the variant that showed it wins (an upper bound), so the order does not depend
    /// on which pairs were fitted so far.
    pub fn order_bic(&self) -> f64 {
        match &self.pending {
            Some(p) => p.sketch.bic,
            None => self.model().bic,
        }
    }

    /// A lower bound on the selected model's BIC that needs no fit.
    pub fn bic_lower_bound(&self) -> f64 {
        match &self.pending {
            Some(p) => p.min_bic,
            None => self.model().bic,
        }
    }

    /// Lower bounds on the selected model's parameter count and DOFs that need no fit.
    pub fn min_params(&self) -> usize {
        match &self.pending {
            Some(p) => p.min_params,
            None => self.model().params_count,
        }
    }

    pub fn min_dofs(&self) -> usize {
        match &self.pending {
            Some(_) => 1,
            None => self.model().dofs(),
        }
    }

    /// Whether the selected model is a GP (known without fitting it).
    pub fn is_gp(&self) -> bool {
        self.pending.is_some() || self.model().kind() == crate::config::ModelKind::Gp
    }

    /// Whether the selected model is known without a fit still to run.
    pub fn is_fitted(&self) -> bool {
        self.model.get().is_some()
    }
}

/// The link model of every pair of parts that is observed together.
#[derive(Clone, Debug)]
pub struct PairModels {
    pub parts: usize,
    pub pairs: Vec<PairModel>,
}

impl PairModels {
    /// `(i, j, BIC)` of every pair, for the spanning tree (every pending GP is fitted).
    pub fn costs(&self) -> Vec<(usize, usize, f64)> {
        self.pairs
            .iter()
            .map(|e| (e.i, e.j, e.model().bic))
            .collect()
    }

    /// The selected model of pair `e`.
    pub fn model(&self, e: usize) -> &FittedModel {
        self.pairs[e].model()
    }

    /// [`crate::structure::minimum_spanning_tree`] over the pair BICs, fitting a pending GP only
    /// when Kruskal's algorithm reaches its lower bound (the same tree, see
    /// [`crate::structure::lazy_spanning_tree`]).
    pub fn spanning_tree(&self) -> Vec<usize> {
        let endpoints: Vec<(usize, usize)> = self.pairs.iter().map(|pm| (pm.i, pm.j)).collect();
        crate::structure::lazy_kruskal(
            self.parts,
            &endpoints,
            |e| {
                let pm = &self.pairs[e];
                if pm.pending.is_none() || pm.is_fitted() {
                    (pm.model().bic, true)
                } else {
                    (pm.bic_lower_bound(), false)
                }
            },
            |e| self.model(e).bic,
        )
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
    let observed = track.observed_pairs();
    // In pair order, so the first error is the one a sequential loop would meet.
    let fitted = crate::par::map(observed.len(), crate::par::threads(cfg.threads), |k| {
        let z = &observed[k].2;
        select_pair(z, &crate::structure::relative_config(z, cfg))
    });
    let pairs = observed
        .iter()
        .zip(fitted)
        .map(|(&(i, j, _), selected)| {
            Ok(match selected? {
                Ok(model) => PairModel::fitted(i, j, model),
                Err(pending) => PairModel {
                    i,
                    j,
                    model: std::sync::OnceLock::new(),
                    pending: Some(pending),
                },
            })
        })
        .collect::<Result<_, FitError>>()?;
    Ok(PairModels { parts: p, pairs })
}

/// [`fit_and_select`] of one pair, except that a GP which its estimate without the
/// hyper-parameter search already shows to be selected is left pending (`Err`).
fn select_pair(
    z: &[Observation],
    cfg: &FitConfig,
) -> Result<Result<FittedModel, Box<PendingGp>>, FitError> {
    use crate::config::ModelKind;
    use crate::fit::{candidate_bic_lower_bound, noise_for, select, selection_score};
    let eager = || fit_and_select(z, cfg).map(|(m, _)| Ok(m));
    let parametric: Vec<ModelKind> = cfg
        .models
        .iter()
        .copied()
        .filter(|&k| k != ModelKind::Gp)
        .collect();
    if !cfg.models.contains(&ModelKind::Gp) || parametric.is_empty() || !cfg.prune_hopeless {
        return eager();
    }
    // The parametric candidates are fitted exactly as `fit_all` fits them before the GP.
    let param_cfg = FitConfig {
        models: parametric,
        ..cfg.clone()
    };
    let candidates = match crate::fit::fit_all(z, &param_cfg) {
        Ok(c) => c,
        Err(_) => return eager(),
    };
    let param = select(&candidates).cloned();
    let param_score = param.as_ref().map_or(f64::INFINITY, selection_score);
    let noise = noise_for(z, cfg);
    let min_bic = candidate_bic_lower_bound(ModelKind::Gp, z, cfg);
    if min_bic > param_score {
        // `fit_all` prunes the GP; its estimate cannot be selected either.
        return Ok(Ok(param.expect("a finite score has a model")));
    }
    // The GP's variants in the fit's order (the one without the search first), until one beats
    // the parametric candidates: the GP is then selected, and the rest can wait.
    let sketch = crate::gp::fit_gp_sketch(z, &noise, cfg).ok();
    match crate::gp::fit_gp_until(z, &noise, cfg, sketch, param_score) {
        Ok((gp, true)) if gp.bic < param_score => Ok(Ok(gp)),
        Ok((gp, false)) => {
            let min_params = crate::fit::least_complexity(ModelKind::Gp, z.len(), &noise, cfg).1;
            Ok(Err(Box::new(PendingGp {
                z: z.to_vec(),
                cfg: cfg.clone(),
                sketch: gp,
                min_bic,
                min_params,
            })))
        }
        Ok(_) if param.is_some() => Ok(Ok(param.expect("checked"))),
        _ => eager(),
    }
}

/// The frames in which every part is observed: the data of the whole-object likelihood.
#[derive(Clone, Debug)]
pub struct ObjectFrames {
    /// `frames[t][part]`.
    pub frames: Vec<Vec<Observation>>,
    /// Noise of one part observation; orientation is used when every part has it.
    pub noise: NoiseModel,
    pub outlier_prior_weight: f64,
    /// Worker threads for scoring graphs ([`FitConfig::threads`] resolved).
    pub threads: usize,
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
            threads: crate::par::threads(cfg.threads),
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
    /// or could not win (the scan stops once a perfect-fit bound rules out larger D, and a D's
    /// frames stop once its bound is above the best D so far).
    pub dof_bics: Vec<f64>,
    /// Mean position error of the part poses x̂ against the observations at the selected D.
    pub pos_error_m: f64,
    /// Every frame's solution at the full configuration, when it was solved on all frames.
    pub full_solution: Option<std::sync::Arc<FullSolution>>,
}

/// The pose-graph solution of every frame at the full configuration D = D_links: the start
/// for a graph that differs by an edge, whose optimum is usually a small step away (the new
/// edge's own configuration starts from its observation).
#[derive(Debug)]
pub struct FullSolution {
    /// `(pair, offset, dofs)` of each link in the stacked configuration.
    links: Vec<(usize, usize, usize)>,
    /// Per frame: the root parameters and the stacked link configuration.
    frames: Vec<(Vec<f64>, Vec<f64>)>,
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
#[derive(Clone, Copy)]
struct Link<'a> {
    /// Index into [`PairModels::pairs`].
    pair: usize,
    i: usize,
    j: usize,
    model: &'a FittedModel,
    offset: usize,
    dofs: usize,
}

/// The graph's edges as links, each with the offset of its configuration in the stacked
/// vector of all link configurations.
fn links_of(pairs: &PairModels, mask: GraphMask) -> Vec<Link<'_>> {
    let mut offset = 0;
    pairs
        .edges_of(mask)
        .into_iter()
        .map(|e| {
            let pm = &pairs.pairs[e];
            let link = Link {
                pair: e,
                i: pm.i,
                j: pm.j,
                model: pm.model(),
                offset,
                dofs: pm.model().dofs(),
            };
            offset += link.dofs;
            link
        })
        .collect()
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
    /// Per link: its traversal step, `None` for a closing edge.
    step_of: Vec<Option<usize>>,
    /// Per part: bit mask of the parts below it in the spanning tree (itself included).
    subtree: Vec<u32>,
}

impl GraphCtx<'_> {
    fn root_dims(&self) -> usize {
        if self.noise.with_rotation { 6 } else { 3 }
    }

    /// Residual rows per compared pose: position, and rotation when orientation is observed.
    fn block(&self) -> usize {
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

    fn root_pose(&self, x: &[f64], root0: &Pose) -> Pose {
        let t = Vector3::new(x[0], x[1], x[2]);
        let rot = if self.root_dims() == 6 {
            UnitQuaternion::from_scaled_axis(Vector3::new(x[3], x[4], x[5])) * root0.rotation
        } else {
            UnitQuaternion::identity()
        };
        Pose::new(root0.translation_m + t, rot)
    }

    fn link_poses(&self, q: &[f64], out: &mut [Pose]) {
        for (slot, l) in self.links.iter().enumerate() {
            out[slot] = self.link_pose(l, q);
        }
    }

    /// Part poses from the root pose and the links' relative poses, along the spanning tree.
    fn chain_poses(&self, root: Pose, link_poses: &[Pose], poses: &mut [Pose]) {
        poses[0] = root;
        for s in &self.steps {
            poses[s.to] = self.chain(&poses[s.from], &link_poses[s.slot], s.forward);
        }
    }

    fn poses(&self, x: &[f64], root0: &Pose, q: &mut [f64], poses: &mut [Pose]) {
        self.configuration(&x[self.root_dims()..], q);
        let mut lp = vec![Pose::identity(); self.links.len()];
        self.link_poses(q, &mut lp);
        self.chain_poses(self.root_pose(x, root0), &lp, poses);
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

    /// Number of residuals: one block per observed part and per closing edge.
    fn residual_len(&self) -> usize {
        (self.parts + self.closures.len()) * self.block()
    }

    /// (a − b) in σ units: position difference, then log(b_R⁻¹·a_R) with rotation.
    fn block_residual(&self, a: &Pose, b: &Pose, out: &mut [f64]) {
        let d = (a.translation_m - b.translation_m) / self.noise.sigma_pos_m;
        out[..3].copy_from_slice(d.as_slice());
        if self.noise.with_rotation {
            let w =
                log_rotation(&(b.rotation.inverse() * a.rotation)) / self.noise.sigma_orient_rad;
            out[3..6].copy_from_slice(w.as_slice());
        }
    }

    /// Residuals in σ units: observed part poses against the chained poses, then every closing
    /// edge's relative pose against its link model.
    fn residuals_from(
        &self,
        poses: &[Pose],
        link_poses: &[Pose],
        obs: &[Observation],
        out: &mut [f64],
    ) {
        let block = self.block();
        let put = |k: usize, a: &Pose, b: &Pose, out: &mut [f64]| {
            self.block_residual(a, b, &mut out[k * block..(k + 1) * block]);
        };
        for (k, y) in obs.iter().enumerate() {
            let yp = Pose::new(
                y.position_m,
                y.rotation.unwrap_or_else(UnitQuaternion::identity),
            );
            put(k, &poses[k], &yp, out);
        }
        for (c, &slot) in self.closures.iter().enumerate() {
            let l = &self.links[slot];
            let rel = self.relative(&poses[l.i], &poses[l.j]);
            put(obs.len() + c, &rel, &link_poses[slot], out);
        }
    }
}

/// The rotation vector of `r` (angle in [0, π]), as `UnitQuaternion::scaled_axis` but with one
/// `atan2` instead of an `acos` and a normalisation.
fn log_rotation(r: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = r.quaternion();
    let (w, v) = if q.w >= 0.0 {
        (q.w, q.imag())
    } else {
        (-q.w, -q.imag())
    };
    let s = v.norm();
    if s < 1e-12 {
        // 2·atan2(s, w)/s → 2/w as the angle vanishes.
        return v * (2.0 / w.max(1e-300));
    }
    v * (2.0 * s.atan2(w) / s)
}

/// J_r⁻¹(θ): log(exp(θ)·exp(δ)) ≈ θ + J_r⁻¹(θ)·δ.
fn right_jacobian_inv(theta: &Vector3<f64>) -> Matrix3<f64> {
    let a = theta.norm();
    let w = theta.cross_matrix();
    // 1/a² − (1 + cos a)/(2a·sin a), written with tan(a/2) so that it stays finite at π.
    let c = if a < 1e-4 {
        1.0 / 12.0 + a * a / 720.0
    } else {
        1.0 / (a * a) - 1.0 / (2.0 * a * (0.5 * a).tan())
    };
    Matrix3::identity() + 0.5 * w + c * w * w
}

/// The linearisation of one frame's residuals at its current part poses.
struct FrameLinear<'a> {
    ctx: &'a GraphCtx<'a>,
    obs_len: usize,
    poses: &'a [Pose],
    /// J_r⁻¹(e_k)·R_kᵀ/σ_r per part: the rotation rows' response to a world-frame turn.
    rot_maps: &'a [Matrix3<f64>],
    link_poses: &'a [Pose],
    base_r: &'a [f64],
}

impl FrameLinear<'_> {
    fn block(&self) -> usize {
        self.ctx.block()
    }

    /// ∂r/∂h when the parts in `set` move by the world-frame motion `delta` (for a parameter
    /// step h): p ↦ Δ_R·p + Δ_t, R ↦ Δ_R·R.
    fn moved_parts_column(&self, set: u32, delta: &Pose, h: f64, out: &mut [f64]) {
        let ctx = self.ctx;
        let block = self.block();
        let rot = ctx.noise.with_rotation;
        let sp = ctx.noise.sigma_pos_m;
        out.fill(0.0);
        let phi = if rot {
            log_rotation(&delta.rotation) / h
        } else {
            Vector3::zeros()
        };
        let rho = delta.translation_m / h;
        for k in 0..self.obs_len {
            if set >> k & 1 == 0 {
                continue;
            }
            let dp = (rho + phi.cross(&self.poses[k].translation_m)) / sp;
            out[k * block..k * block + 3].copy_from_slice(dp.as_slice());
            if rot {
                let dr = self.rot_maps[k] * phi;
                out[k * block + 3..k * block + 6].copy_from_slice(dr.as_slice());
            }
        }
        // A closing edge sees the motion only when it moves one of its two parts.
        for (c, &slot) in ctx.closures.iter().enumerate() {
            let l = &ctx.links[slot];
            let (mi, mj) = (set >> l.i & 1 == 1, set >> l.j & 1 == 1);
            if mi == mj {
                continue;
            }
            let moved = |k: usize, m: bool| {
                if m {
                    delta.compose(&self.poses[k])
                } else {
                    self.poses[k]
                }
            };
            let rel = ctx.relative(&moved(l.i, mi), &moved(l.j, mj));
            self.closure_difference(c, &rel, &self.link_poses[slot], h, out);
        }
    }

    /// ∂r/∂h when the link of closing edge `slot` takes the pose `link_pose`.
    fn closure_link_column(&self, slot: usize, link_pose: &Pose, h: f64, out: &mut [f64]) {
        out.fill(0.0);
        let ctx = self.ctx;
        let c = ctx
            .closures
            .iter()
            .position(|&s| s == slot)
            .expect("a link off the spanning tree closes a loop");
        let l = &ctx.links[slot];
        let rel = ctx.relative(&self.poses[l.i], &self.poses[l.j]);
        self.closure_difference(c, &rel, link_pose, h, out);
    }

    fn closure_difference(&self, c: usize, rel: &Pose, link_pose: &Pose, h: f64, out: &mut [f64]) {
        let block = self.block();
        let at = (self.obs_len + c) * block;
        let mut r = [0.0; 6];
        self.ctx.block_residual(rel, link_pose, &mut r[..block]);
        for (o, (v, b)) in out[at..at + block]
            .iter_mut()
            .zip(r.iter().zip(&self.base_r[at..at + block]))
        {
            *o = (v - b) / h;
        }
    }
}

/// Stopping rules of the per-frame Levenberg–Marquardt: the cost is a sum of squares in σ units
/// (χ² ≈ 60 per frame), so a relative change of 1e-5 is far below one nat of likelihood.
const FRAME_FTOL: f64 = 1e-5;
const FRAME_XTOL: f64 = 1e-5;
const FRAME_GTOL: f64 = 1e-8;
const FRAME_MAX_ITERATIONS: usize = 30;

/// The state of one evaluation of the frame residuals, kept so that the Jacobian can reuse the
/// link poses (the expensive part: GP and screw forwards).
#[derive(Clone)]
struct FrameEval {
    q: Vec<f64>,
    link_poses: Vec<Pose>,
    root: Pose,
    r: Vec<f64>,
    cost: f64,
}

/// Levenberg–Marquardt on one frame's pose graph, with a Jacobian that is analytic in its
/// structure and numerical only inside the link models: the root columns move no link, so they
/// reuse the link poses; a configuration column perturbs only the links it touches (one
/// forward per link DOF, not one per link and column).
struct FrameSolver<'a> {
    ctx: &'a GraphCtx<'a>,
    obs: &'a [Observation],
    root0: Pose,
    m: usize,
    n: usize,
    /// Column-major m × n.
    jac: Vec<f64>,
    poses: Vec<Pose>,
    scratch_q: Vec<f64>,
    /// Column-major m × link_dofs, the derivative by the stacked link configuration.
    jac_q: Vec<f64>,
    rot_maps: Vec<Matrix3<f64>>,
    /// Parts (bit k) whose observation is left out: the outliers of a first solve.
    dropped: u32,
    /// Scratch: the columns of J that touch one residual block.
    touching: Vec<usize>,
}

impl<'a> FrameSolver<'a> {
    fn new(ctx: &'a GraphCtx<'a>, obs: &'a [Observation], root0: Pose, n: usize) -> Self {
        let m = ctx.residual_len();
        Self {
            ctx,
            obs,
            root0,
            m,
            n,
            jac: vec![0.0; m * n],
            poses: vec![Pose::identity(); ctx.parts],
            scratch_q: vec![0.0; ctx.link_dofs],
            jac_q: vec![0.0; m * ctx.link_dofs],
            rot_maps: vec![Matrix3::zeros(); ctx.parts],
            dropped: 0,
            touching: Vec::with_capacity(n),
        }
    }

    /// The solver with the observations of the parts in `dropped` (bit k: part k) left out.
    fn without(mut self, dropped: u32) -> Self {
        self.dropped = dropped;
        self
    }

    fn block(&self) -> usize {
        self.ctx.block()
    }

    fn eval(&mut self, x: &[f64], out: &mut FrameEval) {
        let ctx = self.ctx;
        ctx.configuration(&x[ctx.root_dims()..], &mut out.q);
        ctx.link_poses(&out.q, &mut out.link_poses);
        out.root = ctx.root_pose(x, &self.root0);
        ctx.chain_poses(out.root, &out.link_poses, &mut self.poses);
        ctx.residuals_from(&self.poses, &out.link_poses, self.obs, &mut out.r);
        if self.dropped != 0 {
            let block = self.block();
            for k in (0..self.obs.len()).filter(|k| self.dropped >> k & 1 == 1) {
                out.r[k * block..(k + 1) * block].fill(0.0);
            }
        }
        let c = 0.5 * out.r.iter().map(|v| v * v).sum::<f64>();
        out.cost = if c.is_finite() { c } else { f64::INFINITY };
    }

    fn new_eval(&self) -> FrameEval {
        FrameEval {
            q: vec![0.0; self.ctx.link_dofs],
            link_poses: vec![Pose::identity(); self.ctx.links.len()],
            root: Pose::identity(),
            r: vec![0.0; self.m],
            cost: f64::INFINITY,
        }
    }

    /// Jacobian at `base` (evaluated at `x`); false if not finite. Every column is the effect of
    /// a world-frame rigid motion Δ of a set of parts (the root: all parts; a tree link: the
    /// subtree below it), so the part rows are analytic, −∂ of log(Y⁻¹R) by the right Jacobian's
    /// inverse; only the link models (GP, screws) and the few loop-closing rows are
    /// differenced. Each link DOF costs one forward of its own link.
    fn jacobian(&mut self, x: &[f64], base: &FrameEval) -> bool {
        let ctx = self.ctx;
        let (m, rd) = (self.m, ctx.root_dims());
        let d_obj = self.n - rd;
        ctx.chain_poses(base.root, &base.link_poses, &mut self.poses);
        if ctx.noise.with_rotation {
            let so = ctx.noise.sigma_orient_rad;
            for k in 0..self.obs.len() {
                let th = Vector3::new(base.r[k * 6 + 3], base.r[k * 6 + 4], base.r[k * 6 + 5]) * so;
                let rt = self.poses[k]
                    .rotation
                    .to_rotation_matrix()
                    .into_inner()
                    .transpose();
                self.rot_maps[k] = right_jacobian_inv(&th) * rt / so;
            }
        }
        let frame = FrameLinear {
            ctx,
            obs_len: self.obs.len(),
            poses: &self.poses,
            rot_maps: &self.rot_maps,
            link_poses: &base.link_poses,
            base_r: &base.r,
        };
        // The root translation shifts every part position by the same vector and moves no
        // relative pose: its columns are exactly 1/σ_pos on the part position rows.
        let block = frame.block();
        for c in 0..3 {
            let col = &mut self.jac[c * m..(c + 1) * m];
            col.fill(0.0);
            for k in 0..self.obs.len() {
                col[k * block + c] = 1.0 / ctx.noise.sigma_pos_m;
            }
        }
        let all = u32::MAX;
        let mut xp = x.to_vec();
        for c in 3..rd {
            let h = 1e-6 * x[c].abs().max(1.0);
            xp[c] = x[c] + h;
            let root = ctx.root_pose(&xp, &self.root0);
            xp[c] = x[c];
            let dr = root.rotation * base.root.rotation.inverse();
            let delta = Pose::new(root.translation_m - dr * base.root.translation_m, dr);
            frame.moved_parts_column(all, &delta, h, &mut self.jac[c * m..(c + 1) * m]);
        }
        if d_obj > 0 {
            self.scratch_q.copy_from_slice(&base.q);
            for (slot, l) in ctx.links.iter().enumerate() {
                for k in l.offset..l.offset + l.dofs {
                    let h = 1e-6 * base.q[k].abs().max(1.0);
                    self.scratch_q[k] = base.q[k] + h;
                    let lp = ctx.link_pose(l, &self.scratch_q);
                    self.scratch_q[k] = base.q[k];
                    let col = &mut self.jac_q[k * m..(k + 1) * m];
                    match ctx.step_of[slot] {
                        Some(si) => {
                            let s = ctx.steps[si];
                            let to = ctx.chain(&self.poses[s.from], &lp, s.forward);
                            let delta = to.compose(&self.poses[s.to].inverse());
                            frame.moved_parts_column(ctx.subtree[s.to], &delta, h, col);
                        }
                        None => frame.closure_link_column(slot, &lp, h, col),
                    }
                }
            }
            // ∂r/∂s = ∂r/∂q · basis.
            for c in 0..d_obj {
                let col = &mut self.jac[(rd + c) * m..(rd + c + 1) * m];
                col.fill(0.0);
                for k in 0..ctx.link_dofs {
                    let b = ctx.basis[(k, c)];
                    if b != 0.0 {
                        let jq = &self.jac_q[k * m..(k + 1) * m];
                        for (v, &j) in col.iter_mut().zip(jq) {
                            *v += b * j;
                        }
                    }
                }
            }
        }
        if self.dropped != 0 {
            let block = self.block();
            for col in self.jac.chunks_exact_mut(m) {
                for k in (0..self.obs.len()).filter(|k| self.dropped >> k & 1 == 1) {
                    col[k * block..(k + 1) * block].fill(0.0);
                }
            }
        }
        self.jac.iter().all(|v| v.is_finite())
    }

    /// JᵀJ and Jᵀr, residual block by residual block over the columns that touch it: a
    /// part's rows see the root and the links on its path to the root (and a closing edge's
    /// those of its loop), so most of J is zero and a dense product did three times the work.
    fn normal_equations(&mut self, r: &[f64]) -> (DMatrix<f64>, DVector<f64>) {
        let (m, n, block) = (self.m, self.n, self.block());
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut g = DVector::<f64>::zeros(n);
        let cols = &mut self.touching;
        for rows in (0..m).step_by(block).map(|s| s..s + block) {
            cols.clear();
            cols.extend((0..n).filter(|&c| {
                self.jac[c * m + rows.start..c * m + rows.end]
                    .iter()
                    .any(|v| *v != 0.0)
            }));
            let rb = &r[rows.clone()];
            for (i, &ca) in cols.iter().enumerate() {
                let ja = &self.jac[ca * m + rows.start..ca * m + rows.end];
                g[ca] += dot(ja, rb);
                for &cb in &cols[..=i] {
                    let jb = &self.jac[cb * m + rows.start..cb * m + rows.end];
                    a[(ca, cb)] += dot(ja, jb);
                }
            }
        }
        for c in 0..n {
            for c2 in 0..c {
                a[(c2, c)] = a[(c, c2)];
            }
        }
        (a, g)
    }

    /// Minimise ½‖r(x)‖² from `x0` (Levenberg–Marquardt with Marquardt's diagonal scaling and
    /// Nielsen's damping update). Returns the last accepted point.
    fn solve(&mut self, x0: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut x = x0.to_vec();
        let mut cur = self.new_eval();
        self.eval(&x, &mut cur);
        if !cur.cost.is_finite() {
            return x;
        }
        let mut trial = self.new_eval();
        let mut lambda = -1.0;
        let mut nu = 2.0;
        let mut xt = vec![0.0; n];
        let mut damped = vec![0.0; n * n];
        let mut delta = vec![0.0; n];
        for _ in 0..FRAME_MAX_ITERATIONS {
            if !self.jacobian(&x, &cur) {
                break;
            }
            let (a, g) = self.normal_equations(&cur.r);
            if g.amax() <= FRAME_GTOL {
                break;
            }
            let max_diag = (0..n).map(|c| a[(c, c)]).fold(0.0, f64::max);
            if lambda < 0.0 {
                lambda = 1e-3;
            }
            let mut accepted = false;
            let mut converged = false;
            for _ in 0..12 {
                damped.copy_from_slice(a.as_slice());
                for c in 0..n {
                    damped[c * n + c] += lambda * a[(c, c)].max(1e-9 * max_diag).max(1e-12);
                }
                for c in 0..n {
                    delta[c] = -g[c];
                }
                if !crate::dense::cholesky_in_place(&mut damped, n) {
                    lambda *= nu;
                    nu *= 2.0;
                    continue;
                }
                crate::dense::cholesky_solve(&damped, n, &mut delta);
                for c in 0..n {
                    xt[c] = x[c] + delta[c];
                }
                self.eval(&xt, &mut trial);
                // Predicted reduction of the linear model: −(δᵀg + ½δᵀAδ).
                let quad: f64 = (0..n)
                    .map(|i| delta[i] * (0..n).map(|j| a[(i, j)] * delta[j]).sum::<f64>())
                    .sum();
                let pred = -(dot(&delta, g.as_slice()) + 0.5 * quad);
                let actual = cur.cost - trial.cost;
                if trial.cost < cur.cost {
                    let rho = if pred > 0.0 { actual / pred } else { 1.0 };
                    lambda *= (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
                    nu = 2.0;
                    let step = dot(&delta, &delta).sqrt();
                    let xn = xt.iter().map(|v| v * v).sum::<f64>().sqrt();
                    converged = (actual <= FRAME_FTOL * cur.cost && pred <= FRAME_FTOL * cur.cost)
                        || step <= FRAME_XTOL * (xn + FRAME_XTOL);
                    x.copy_from_slice(&xt);
                    std::mem::swap(&mut cur, &mut trial);
                    accepted = true;
                    break;
                }
                lambda *= nu;
                nu *= 2.0;
                // A step that no longer changes x cannot reduce the cost.
                if dot(&delta, &delta).sqrt()
                    <= FRAME_XTOL
                        * 1e-3
                        * (x.iter().map(|v| v * v).sum::<f64>().sqrt() + FRAME_XTOL)
                {
                    break;
                }
            }
            if !accepted || converged {
                break;
            }
        }
        x
    }
}

/// Mean and principal axes (by falling variance) of the rows of `q` marked in `keep` (all rows
/// when too few are); the identity for a tree, whose links move independently.
fn principal_axes(q: &DMatrix<f64>, keep: &[bool], is_loop: bool) -> (DVector<f64>, DMatrix<f64>) {
    let (n, d) = q.shape();
    let kept = keep.iter().filter(|&&k| k).count();
    let use_row = |r: usize| keep[r] || kept == 0;
    let count = if kept == 0 { n } else { kept }.max(1) as f64;
    let mean = DVector::from_fn(d, |c, _| {
        (0..n)
            .filter(|&r| use_row(r))
            .map(|r| q[(r, c)])
            .sum::<f64>()
            / count
    });
    if !is_loop || d == 0 {
        return (mean, DMatrix::identity(d, d));
    }
    let rows = DMatrix::from_fn(
        n,
        d,
        |r, c| {
            if use_row(r) { q[(r, c)] - mean[c] } else { 0.0 }
        },
    );
    let eig = SymmetricEigen::new(rows.transpose() * &rows / count);
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    (
        mean,
        DMatrix::from_fn(d, d, |r, c| eig.eigenvectors[(r, order[c])]),
    )
}

/// A frame's log-likelihood under a nominal 10 % outlier ratio (up to a constant): how well a
/// pose-graph solution explains the frame, with each outlier's cost bounded.
fn frame_robust_ll(log_ratios: &[f64]) -> f64 {
    log_ratios
        .iter()
        .map(|&a| (0.1 + 0.9 * a.min(700.0).exp()).ln())
        .sum()
}

/// a·b of short vectors (a residual block, the step).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The slots of `links` that form the graph's minimum spanning tree over the pair BICs (ties by
/// pair index, the order of the links): Kruskal's, as for the tree the search starts from.
fn tree_slots(parts: usize, links: &[Link]) -> Vec<bool> {
    let costs: Vec<(usize, usize, f64)> = links.iter().map(|l| (l.i, l.j, l.model.bic)).collect();
    let mut tree = vec![false; links.len()];
    for slot in crate::structure::minimum_spanning_tree(parts, &costs) {
        tree[slot] = true;
    }
    tree
}

/// The tree a graph's part poses follow ([`tree_slots`]), found without fitting a pending GP:
/// Kruskal's algorithm over the exact BICs and, for pending GPs, their lower bounds. When no
/// pending GP enters the tree, their exact BICs (never below the bounds) would not let them in
/// either, and it is the traversal tree; otherwise that is not known (`None`).
fn known_traversal_tree(pairs: &PairModels, mask: GraphMask) -> Option<GraphMask> {
    let edges = pairs.edges_of(mask);
    let costs: Vec<(usize, usize, f64)> = edges
        .iter()
        .map(|&e| {
            let pm = &pairs.pairs[e];
            (pm.i, pm.j, pm.bic_lower_bound())
        })
        .collect();
    crate::structure::minimum_spanning_tree(pairs.parts, &costs)
        .into_iter()
        .map(|k| edges[k])
        .try_fold(0, |tree, e| {
            pairs.pairs[e].pending.is_none().then_some(tree | 1 << e)
        })
}

/// The graph's traversal from part 0, breadth first along its minimum spanning tree over the
/// pair BICs ([`tree_slots`]): traversal steps and closing edges. The part poses follow the best
/// links, and every graph that contains the search's starting tree follows that tree, so its
/// likelihood is bounded by the tree's ([`neighbourhood_search`]).
fn spanning_steps(parts: usize, links: &[Link]) -> (Vec<Step>, Vec<usize>) {
    let mut seen = vec![false; parts];
    // Edges off the tree are never traversal steps.
    let mut used: Vec<bool> = tree_slots(parts, links).iter().map(|t| !t).collect();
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
    let mut in_steps = vec![false; links.len()];
    for st in &steps {
        in_steps[st.slot] = true;
    }
    let closures = (0..links.len()).filter(|&s| !in_steps[s]).collect();
    (steps, closures)
}

/// [`spanning_steps`], plus each link's step (`None` for a closing edge) and each part's subtree
/// as a bit mask.
type Traversal = (Vec<Step>, Vec<usize>, Vec<Option<usize>>, Vec<u32>);

fn traversal(parts: usize, links: &[Link]) -> Traversal {
    let (steps, closures) = spanning_steps(parts, links);
    let mut step_of = vec![None; links.len()];
    for (si, st) in steps.iter().enumerate() {
        step_of[st.slot] = Some(si);
    }
    // Breadth-first order: a step's own subtree steps come after it.
    let mut subtree: Vec<u32> = (0..parts).map(|k| 1 << k).collect();
    for st in steps.iter().rev() {
        subtree[st.from] |= subtree[st.to];
    }
    (steps, closures, step_of, subtree)
}

/// Whole-object score of one graph; `None` when its edges do not connect all parts or no frame
/// shows every part.
pub fn evaluate_graph(
    frames: &ObjectFrames,
    pairs: &PairModels,
    mask: GraphMask,
) -> Option<GraphScore> {
    evaluate_graph_below(frames, pairs, mask, f64::INFINITY)
}

/// [`evaluate_graph`] for a caller that only needs scores below `threshold_bic`: the result is
/// exact when the graph's BIC is below it, and otherwise either some BIC ≥ `threshold_bic` or
/// `None`. Each D's frames stop as soon as the likelihood bound of
/// [`mixture_ll_upper_bound`] (the frames not yet solved fitted perfectly, γ at its best) puts
/// that D at or above the threshold, and the D scan stops once no further D can get below
/// it. The bounds on D rise with D, so every D up to the best one is still evaluated when that
/// one is below the threshold.
pub fn evaluate_graph_below(
    frames: &ObjectFrames,
    pairs: &PairModels,
    mask: GraphMask,
    threshold_bic: f64,
) -> Option<GraphScore> {
    score_graph(
        frames,
        pairs,
        mask,
        threshold_bic,
        frames.threads,
        None,
        None,
    )
}

/// [`evaluate_graph`] that scores `likely_dofs` right after the full configuration (e.g. the D
/// a search on fewer frames chose): the same score, but a good D found early bounds the others,
/// whose frames then stop within a few.
pub fn evaluate_graph_from(
    frames: &ObjectFrames,
    pairs: &PairModels,
    mask: GraphMask,
    likely_dofs: usize,
) -> Option<GraphScore> {
    score_graph(
        frames,
        pairs,
        mask,
        f64::INFINITY,
        frames.threads,
        None,
        Some(likely_dofs),
    )
}

/// [`evaluate_graph_below`] with the frames of each D solved on `threads` threads, and the
/// full configuration started from `start` (another graph's solution on the same frames).
fn score_graph(
    frames: &ObjectFrames,
    pairs: &PairModels,
    mask: GraphMask,
    threshold_bic: f64,
    threads: usize,
    start: Option<&FullSolution>,
    likely_dofs: Option<usize>,
) -> Option<GraphScore> {
    if frames.is_empty() || !pairs.connects(mask) {
        return None;
    }
    let start = start.filter(|s| s.frames.len() == frames.len());
    let links = links_of(pairs, mask);
    let link_dofs: usize = links.iter().map(|l| l.dofs).sum();
    let (steps, closures, step_of, subtree) = traversal(pairs.parts, &links);
    let is_loop = !closures.is_empty();
    let n = frames.len();
    let nf = n as f64;
    let ln_n = if n > 1 { nf.ln() } else { 0.0 };

    // Stacked link configurations of the observations (eq. 4.55). A frame where some link's
    // relative observation is an outlier of its model has a meaningless configuration there;
    // such frames are left out of the PCA (when enough others remain).
    let mut q_obs = DMatrix::<f64>::zeros(n, link_dofs);
    let mut inlier_frame = vec![true; n];
    for (r, f) in frames.frames.iter().enumerate() {
        for l in &links {
            let z = relative_observation(&f[l.i], &f[l.j]);
            let res = l.model.model.residual(&z, &l.model.noise);
            if l.model.noise.log_ratio(res.e_pos_m, res.e_rot_rad) < 0.0 {
                inlier_frame[r] = false;
            }
            for c in 0..l.dofs {
                q_obs[(r, l.offset + c)] = res.q[c];
            }
        }
    }
    let kept = inlier_frame.iter().filter(|&&k| k).count();
    if 2 * kept < n || kept <= link_dofs {
        inlier_frame.fill(true);
    }
    let (mut mean, mut eigvec) = principal_axes(&q_obs, &inlier_frame, is_loop);
    let mut centered = DMatrix::from_fn(n, link_dofs, |r, c| q_obs[(r, c)] - mean[c]);

    let params_links: usize = links.iter().map(|l| l.model.params_count).sum();
    let bic_at = |data_ll: f64, d: usize| {
        let k_pca = if d == link_dofs { 0 } else { d * link_dofs };
        -2.0 * (data_ll - nf * d as f64 * ln_n) + (params_links + k_pca) as f64 * ln_n
    };
    // The full configuration (D = D_links) comes first: its likelihood bounds that of every
    // smaller D, whose configurations are a subset (a PCA subspace). Then D rises from 0, and
    // the scan stops once that bound with D's own DOF and PCA costs, which grow with D, is no
    // better than the best BIC found: no larger D can win.
    // A likely D goes second; the rest still rise, so the scan's stop stays valid for them.
    let likely = likely_dofs.filter(|&d| is_loop && d < link_dofs);
    let candidates: Vec<usize> = if is_loop {
        std::iter::once(link_dofs)
            .chain(likely)
            .chain((0..link_dofs).filter(|&d| Some(d) != likely))
            .collect()
    } else {
        vec![link_dofs]
    };
    // The D ≥ 1 that the full configuration's likelihood bounds (D = 0 is scored apart).
    let bounded_dofs = if is_loop { 1 } else { link_dofs }..=link_dofs;
    let a_max = frames.noise.log_ratio(0.0, 0.0);
    let outlier_ll = frames.noise.outlier_ll();
    let parts = pairs.parts;
    let mut full_data_ll: Option<f64> = None;
    // Set when the full configuration's frames already showed that no D ≥ 1 gets below the
    // threshold: only D = 0 is left.
    let mut only_rigid = false;
    let mut full_solution = None;
    let mut warm: Vec<Option<(Vec<f64>, Vec<f64>)>> = vec![None; n];
    let mut dof_bics = vec![f64::INFINITY; link_dofs + 1];
    let mut best: Option<(usize, f64, f64, usize, f64)> = None;
    for d_obj in candidates {
        let full = d_obj == link_dofs;
        // (`continue`, not `break`: the likely D may come before smaller ones.)
        if !full && only_rigid && d_obj > 0 {
            continue;
        }
        if let (Some(ll_full), Some(b)) = (full_data_ll, best)
            && !full
            && bic_at(ll_full, d_obj) >= b.1.min(threshold_bic)
        {
            continue;
        }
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
            links: links.clone(),
            steps: steps.clone(),
            closures: closures.clone(),
            parts,
            link_dofs,
            noise: frames.noise,
            mean: mean_d,
            basis,
            step_of: step_of.clone(),
            subtree: subtree.clone(),
        };
        let rd = ctx.root_dims();
        // One frame's pose graph: its solution (root, stacked q), the log ratio of every part
        // observation and their summed position error.
        let solve_frame = |r: usize| {
            let f = &frames.frames[r];
            let root0 = Pose::new(
                f[0].position_m,
                f[0].rotation.unwrap_or_else(UnitQuaternion::identity),
            );
            // Start from the solution at the full D, projected, when there is one.
            let mut x0 = vec![0.0; rd + d_obj];
            if let Some((root, q)) = &warm[r] {
                x0[..rd].copy_from_slice(root);
                for c in 0..d_obj {
                    x0[rd + c] = (0..link_dofs)
                        .map(|k| ctx.basis[(k, c)] * (q[k] - ctx.mean[k]))
                        .sum();
                }
            } else if let (true, Some(st)) = (full, start) {
                let (root, q) = &st.frames[r];
                x0[..rd].copy_from_slice(root);
                for l in &links {
                    let from = st.links.iter().find(|s| s.0 == l.pair);
                    for c in 0..l.dofs {
                        x0[rd + l.offset + c] = match from {
                            Some(&(_, off, _)) => q[off + c],
                            None => q_obs[(r, l.offset + c)],
                        };
                    }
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
            // The part poses at `x`, the log ratio of every part observation and their summed
            // position error.
            let assess = |x: &[f64]| {
                let mut q = vec![0.0; link_dofs];
                let mut poses = vec![Pose::identity(); parts];
                ctx.poses(x, &root0, &mut q, &mut poses);
                let mut err = 0.0;
                let ratios: Vec<f64> = f
                    .iter()
                    .enumerate()
                    .map(|(k, y)| {
                        let ep = (poses[k].translation_m - y.position_m).norm();
                        let er = match (y.rotation, frames.noise.with_rotation) {
                            (Some(ry), true) => rotation_angle_between(&ry, &poses[k].rotation),
                            _ => 0.0,
                        };
                        err += ep;
                        frames.noise.log_ratio(ep, er)
                    })
                    .collect();
                (q, ratios, err)
            };
            // Least squares follows a gross outlier and spoils the frame's other parts: the
            // parts beyond the inlier radius are left out and the frame solved again, from
            // there, keeping the solution that explains the frame better (while most parts
            // stay in, so that the rest still pins the pose).
            let solve = |x0: &[f64], dropped: u32| {
                let x = FrameSolver::new(&ctx, f, root0, rd + d_obj)
                    .without(dropped)
                    .solve(x0);
                if x.iter().all(|v| v.is_finite()) {
                    x
                } else {
                    x0.to_vec()
                }
            };
            let x = solve(&x0, 0);
            let (q, ratios, err) = assess(&x);
            let mut best = (x, q, ratios, err);
            let dropped = best
                .2
                .iter()
                .enumerate()
                .filter(|(_, a)| **a < 0.0)
                .fold(0u32, |m, (k, _)| m | 1 << k);
            if dropped != 0 && 2 * dropped.count_ones() as usize <= parts {
                let x2 = solve(&best.0, dropped);
                let (q2, ratios2, err2) = assess(&x2);
                if frame_robust_ll(&ratios2) > frame_robust_ll(&best.2) {
                    best = (x2, q2, ratios2, err2);
                }
            }
            let (x, q, ratios, err) = best;
            ((x[..rd].to_vec(), q), ratios, err)
        };
        let mut ratios = Vec::with_capacity(n * parts);
        let mut exp_ratios = Vec::new();
        let mut err_sum = 0.0;
        let mut solutions = Vec::new();
        let mut solved_frames = 0;
        let mut ruled_out = false;
        // A D that cannot beat the caller's threshold or the best D so far cannot be the
        // result, so its frames stop as soon as the bound shows it (its BIC by D stays unknown).
        let cut_bic = best.map_or(threshold_bic, |b| b.1.min(threshold_bic));
        let bounded = cut_bic.is_finite();
        while solved_frames < n {
            // Below a threshold, frames are solved in growing batches with the bound checked
            // in between (a hopeless D shows itself within a frame or two).
            let end = if bounded {
                (solved_frames + (solved_frames / 4).max(2)).min(n)
            } else {
                n
            };
            let batch = crate::par::map(end - solved_frames, threads, |k| {
                solve_frame(solved_frames + k)
            });
            for (sol, rs, err) in batch {
                if full {
                    solutions.push(sol);
                }
                if bounded {
                    exp_ratios.extend(rs.iter().map(|a| a.min(700.0).exp()));
                }
                ratios.extend(rs);
                err_sum += err;
            }
            solved_frames = end;
            if bounded && solved_frames < n {
                let ll = mixture_ll_upper_bound(
                    &exp_ratios,
                    (n - solved_frames) * parts,
                    a_max,
                    outlier_ll,
                    frames.outlier_prior_weight,
                );
                let reach = if full {
                    bounded_dofs
                        .clone()
                        .map(|d| bic_at(ll, d))
                        .fold(f64::INFINITY, f64::min)
                } else {
                    bic_at(full_data_ll.map_or(ll, |f| ll.min(f)), d_obj)
                };
                if reach >= cut_bic {
                    ruled_out = true;
                    break;
                }
            }
        }
        // Frames are solved from the first, so solution k is frame k's.
        if full && !ruled_out {
            full_solution = Some(std::sync::Arc::new(FullSolution {
                links: links.iter().map(|l| (l.pair, l.offset, l.dofs)).collect(),
                frames: solutions.clone(),
            }));
        }
        for (r, sol) in solutions.into_iter().enumerate() {
            warm[r] = Some(sol);
        }
        if ruled_out {
            only_rigid |= full;
            continue;
        }
        // The subspaces come from the full configuration's joint solutions of the frames whose
        // parts are all explained (a relative observation with an outlier in it gives its link
        // a meaningless configuration), when there are enough of them.
        if full && is_loop && solved_frames == n {
            let clean: Vec<bool> = ratios
                .chunks(parts)
                .map(|c| c.iter().all(|&a| a >= 0.0))
                .collect();
            let kept = clean.iter().filter(|&&c| c).count();
            if 2 * kept >= n && kept > link_dofs {
                let q_joint = DMatrix::from_fn(n, link_dofs, |r, c| {
                    warm[r].as_ref().map_or(q_obs[(r, c)], |w| w.1[c])
                });
                (mean, eigvec) = principal_axes(&q_joint, &clean, is_loop);
                centered = DMatrix::from_fn(n, link_dofs, |r, c| q_joint[(r, c)] - mean[c]);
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
        let bic = bic_at(data_ll, d_obj);
        dof_bics[d_obj] = bic;
        let err = err_sum / ratios.len().max(1) as f64;
        if full {
            full_data_ll = Some(data_ll);
        }
        if best.is_none_or(|b| bic < b.1) {
            best = Some((d_obj, bic, ll, params, err));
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
        full_solution,
    })
}

/// The lowest whole-object BIC graph `mask` could reach: every part observation fitted
/// exactly (each contributes at most [`NoiseModel::peak_ll`]; the mixture and the γ prior can
/// only lower it) at the fewest admissible DOFs (0 for graphs with loops, Σ d_ij for trees)
/// and without the PCA parameters. A graph whose bound is not below a score already reached
/// cannot improve on it.
pub fn graph_bic_lower_bound(frames: &ObjectFrames, pairs: &PairModels, mask: GraphMask) -> f64 {
    let edges = pairs.edges_of(mask);
    let nf = frames.len() as f64;
    let ln_n = if frames.len() > 1 { nf.ln() } else { 0.0 };
    let params = graph_params(pairs, mask);
    let link_dofs: usize = edges.iter().map(|&e| pairs.pairs[e].min_dofs()).sum();
    // A connected graph on P parts with at least P edges has a cycle.
    let dofs = if edges.len() >= pairs.parts {
        0
    } else {
        link_dofs
    };
    let peak = nf * pairs.parts as f64 * frames.noise.peak_ll();
    -2.0 * (peak - nf * dofs as f64 * ln_n) + params as f64 * ln_n
}

/// The pairs on the path between parts `a` and `b` in the tree `mask`.
fn tree_path(pairs: &PairModels, mask: GraphMask, a: usize, b: usize) -> Vec<usize> {
    // Depth-first from a, remembering the pair each part was reached by.
    let mut via: Vec<Option<(usize, usize)>> = vec![None; pairs.parts];
    let mut seen = vec![false; pairs.parts];
    let mut stack = vec![a];
    seen[a] = true;
    let edges = pairs.edges_of(mask);
    while let Some(u) = stack.pop() {
        for &e in &edges {
            let pm = &pairs.pairs[e];
            let v = if pm.i == u {
                pm.j
            } else if pm.j == u {
                pm.i
            } else {
                continue;
            };
            if !seen[v] {
                seen[v] = true;
                via[v] = Some((u, e));
                stack.push(v);
            }
        }
    }
    let mut path = Vec::new();
    let mut v = b;
    while let Some((u, e)) = via[v] {
        path.push(e);
        v = u;
    }
    path
}

/// Σ k_ij over the edges of `mask` (a pending GP counts its fewest parameters).
fn graph_params(pairs: &PairModels, mask: GraphMask) -> usize {
    pairs
        .edges_of(mask)
        .iter()
        .map(|&e| pairs.pairs[e].min_params())
        .sum()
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

/// Neighbourhood search (sec. 4.2): from `start`, evaluate the graphs that differ by one edge
/// (added, best pair BIC first, or removed while the graph stays connected, worst first; the
/// seed's random order breaks ties) and, from a tree, by one parametric link swapped for another
/// of as many DOFs on the path it closes; move to the first that scores better, and stop when
/// none does or after `max_evaluations` graphs. Never worse than `start`. A neighbour is not
/// evaluated when a bound shows it cannot beat the current graph: its perfect-fit bound
/// ([`graph_bic_lower_bound`]), or the likelihood of its traversal tree when that tree was
/// scored, at D = 0.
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
    let nf = frames.len() as f64;
    let ln_n = if frames.len() > 1 { nf.ln() } else { 0.0 };
    // The data log-likelihood Σ log p(y | x̂) of each tree scored exactly. A graph with loops
    // poses its parts along its traversal tree, with every link configuration free at D = D_links
    // and the closing edges only pulling the poses away from the observations, so at any D
    // its data likelihood is at most its tree's; at D = 0 it pays no DOFs, which bounds its BIC
    // by −2·ll_tree + k·log n.
    let mut tree_ll: HashMap<GraphMask, f64> = HashMap::new();
    let note_tree = |s: &GraphScore, tree_ll: &mut HashMap<GraphMask, f64>| {
        if !s.is_loop {
            tree_ll.insert(s.mask, s.log_likelihood + nf * s.dofs as f64 * ln_n);
        }
    };
    note_tree(&start_score, &mut tree_ll);
    let mut current = start_score.clone();
    let m = pairs.pairs.len();
    let threads = frames.threads.max(1);
    'outer: loop {
        let mut order: Vec<usize> = (0..m).collect();
        for k in (1..order.len()).rev() {
            let r = rng.random_range(0..=k);
            order.swap(k, r);
        }
        // The edges to add come first, best link first, then the edges to remove, worst link
        // first (the random order only breaks ties): a loop closed by a well-fitting link is the
        // likeliest improvement, and taking the first improvement in random order let a poor
        // diagonal of the four-bar close its loop before the fourth hinge was tried.
        let bic = |e: usize| pairs.pairs[e].order_bic();
        let present = |e: usize| current.mask >> e & 1 == 1;
        order.sort_by(|&a, &b| {
            present(a).cmp(&present(b)).then(if present(a) {
                bic(b).total_cmp(&bic(a))
            } else {
                bic(a).total_cmp(&bic(b))
            })
        });
        let mut candidates: Vec<GraphMask> = order.iter().map(|&e| current.mask ^ 1 << e).collect();
        // From a tree, an edge can also take the place of one on the path it would close. A
        // gross outlier can give a wrong link the best pair BIC; every graph that keeps it then
        // poses its parts along it, and the loop is only reached by swapping it out first.
        // Only a parametric link swaps for one with as many DOFs: a GP or a link of more DOFs
        // takes any pair's outliers into its flexibility, and would replace the right links.
        if !current.is_loop {
            let parametric = |e: usize| !pairs.pairs[e].is_gp();
            let dofs = |e: usize| pairs.model(e).dofs();
            for &e in order.iter().filter(|&&e| !present(e) && parametric(e)) {
                let mut path = tree_path(pairs, current.mask, pairs.pairs[e].i, pairs.pairs[e].j);
                path.retain(|&t| parametric(t) && dofs(t) == dofs(e));
                path.sort_by(|&a, &b| bic(b).total_cmp(&bic(a)));
                candidates.extend(path.into_iter().map(|t| current.mask ^ 1 << e ^ 1 << t));
            }
        }
        let mut next = 0;
        loop {
            // The next candidates in this order, as many as there are threads: they are
            // scored at once, and taken in order as a sequential search would, so the
            // outcome does not depend on the number of threads.
            let mut batch = Vec::new();
            let mut capped = false;
            while batch.len() < threads && next < candidates.len() {
                let g = candidates[next];
                next += 1;
                if cache.contains_key(&g) || !pairs.connects(g) {
                    continue;
                }
                // The search only moves to better graphs: one that cannot beat the current
                // score even with a perfect fit is not evaluated (its edges' parameters
                // outweigh every DOF it could remove), nor one whose tree's likelihood, with
                // no DOF to pay for, is not enough.
                if graph_bic_lower_bound(frames, pairs, g) >= current.bic {
                    continue;
                }
                if let Some(tree) = known_traversal_tree(pairs, g)
                    && let Some(&ll) = tree_ll.get(&tree)
                    && g != tree
                    && -2.0 * ll + graph_params(pairs, g) as f64 * ln_n >= current.bic
                {
                    continue;
                }
                if cache.len() + batch.len() >= max_evaluations {
                    capped = true;
                    break;
                }
                batch.push(g);
            }
            if batch.is_empty() {
                if capped {
                    break 'outer;
                }
                break;
            }
            // Only a graph better than the current one matters, and its score is exact.
            let threshold = current.bic;
            let scores = crate::par::map(batch.len(), threads, |k| {
                score_graph(
                    frames,
                    pairs,
                    batch[k],
                    threshold,
                    1,
                    current.full_solution.as_deref(),
                    Some(current.dofs),
                )
            });
            for (g, s) in batch.into_iter().zip(scores) {
                // Candidates after the one the search moves on from were scored ahead of
                // time; a sequential search would not have scored them, so they are dropped.
                // A score below the threshold is exact, and so is its tree's likelihood.
                if let Some(s) = s.as_ref().filter(|s| s.bic < threshold) {
                    note_tree(s, &mut tree_ll);
                }
                cache.insert(g, s.clone());
                if let Some(s) = s
                    && s.bic < current.bic
                {
                    current = s;
                    continue 'outer;
                }
            }
            if capped {
                break 'outer;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::{four_bar, structure_config};

    /// The structured Jacobian against central differences of the whole residual vector, on
    /// the four-bar's loop graph (a closing revolute edge) with poses and with positions only,
    /// at the full configuration and in a PCA-like subspace.
    #[test]
    fn frame_jacobian_matches_central_differences() {
        for position_only in [false, true] {
            let mut rng = StdRng::seed_from_u64(5);
            let (mut mt, sigma) = four_bar(12, &mut rng);
            if position_only {
                for o in mt.frames.iter_mut().flatten().flatten() {
                    o.rotation = None;
                }
            }
            let cfg = structure_config(sigma);
            let pairs = fit_pairs(&mt, &cfg).unwrap();
            let frames = ObjectFrames::new(&mt, &cfg);
            // Edges 0-1, 1-2, 2-3 and 0-3: a loop, so one edge closes it.
            let mask = pairs
                .pairs
                .iter()
                .enumerate()
                .filter(|(_, p)| p.j == p.i + 1 || (p.i, p.j) == (0, 3))
                .fold(0, |m, (e, _)| m | 1 << e);
            let links = links_of(&pairs, mask);
            let offset: usize = links.iter().map(|l| l.dofs).sum();
            let (steps, closures, step_of, subtree) = traversal(pairs.parts, &links);
            assert_eq!(closures.len(), 1);
            for d_obj in [offset, 2] {
                let basis = DMatrix::from_fn(offset, d_obj, |r, c| {
                    if d_obj == offset {
                        f64::from(u8::from(r == c))
                    } else {
                        0.3 + 0.2 * (r + 2 * c) as f64
                    }
                });
                let ctx = GraphCtx {
                    links: links.clone(),
                    steps: steps.clone(),
                    closures: closures.clone(),
                    parts: pairs.parts,
                    link_dofs: offset,
                    noise: frames.noise,
                    mean: vec![0.1; offset],
                    basis,
                    step_of: step_of.clone(),
                    subtree: subtree.clone(),
                };
                let f = &frames.frames[5];
                let root0 = Pose::new(
                    f[0].position_m,
                    f[0].rotation.unwrap_or_else(UnitQuaternion::identity),
                );
                let rd = ctx.root_dims();
                let n = rd + d_obj;
                let x: Vec<f64> = (0..n)
                    .map(|k| 0.01 * (k as f64 - 2.0) + if k >= rd { 0.5 } else { 0.0 })
                    .collect();
                let mut solver = FrameSolver::new(&ctx, f, root0, n);
                let mut base = solver.new_eval();
                solver.eval(&x, &mut base);
                assert!(solver.jacobian(&x, &base));
                let m = solver.m;
                let (mut plus, mut minus) = (solver.new_eval(), solver.new_eval());
                for c in 0..n {
                    let h = 1e-6;
                    let mut xp = x.clone();
                    xp[c] += h;
                    solver.eval(&xp, &mut plus);
                    xp[c] -= 2.0 * h;
                    solver.eval(&xp, &mut minus);
                    let col = &solver.jac[c * m..(c + 1) * m];
                    let scale = col.iter().map(|v| v.abs()).fold(1.0, f64::max);
                    for (r, &analytic) in col.iter().enumerate() {
                        let fd = (plus.r[r] - minus.r[r]) / (2.0 * h);
                        assert!(
                            (analytic - fd).abs() < 1e-4 * scale,
                            "position_only {position_only}, D {d_obj}, column {c}, row {r}: \
                             {analytic} vs {fd}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn log_rotation_matches_scaled_axis() {
        let mut rng = StdRng::seed_from_u64(3);
        for k in 0..2000 {
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0f64),
            );
            // Angles from 1e-9 rad up to just below π, and both quaternion signs.
            let angle = match k % 4 {
                0 => 1e-9 * rng.random_range(0.0..1.0f64),
                1 => std::f64::consts::PI - 1e-7 * rng.random_range(0.0..1.0f64),
                _ => rng.random_range(0.0..std::f64::consts::PI),
            };
            let r = UnitQuaternion::from_scaled_axis(axis.normalize() * angle);
            let r = if k % 2 == 0 {
                r
            } else {
                UnitQuaternion::new_unchecked(-r.into_inner())
            };
            let (a, b) = (log_rotation(&r), r.scaled_axis());
            assert!((a - b).norm() < 1e-9, "{a:?} vs {b:?} at angle {angle}");
        }
    }
}
