//! Kinematic structure of multi-part objects (sec. 4.1.3, 4.2): link models for every pair of
//! parts, the minimum spanning tree over −log posterior ≈ BIC (eq. 4.36-4.40) as the start of a
//! neighbourhood search over graphs with loops, scored by the whole-object
//! likelihood n^−nD·Π p(y | G, q̂) of a pose-graph fit (eq. 4.47-4.54, [`crate::closed`]), and
//! the DOFs of the object (eq. 4.55-4.56).

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::Serialize;

use crate::FitError;
use crate::closed::{
    ObjectFrames, evaluate_graph, evaluate_graph_from, fit_pairs, neighbourhood_search,
};
use crate::config::{FitConfig, ModelKind};
use crate::fit::{FittedModel, candidate_bic_lower_bound, fit_and_select, selection_score};
use crate::likelihood::{em_outlier_ratio, mixture_ll};
use crate::model::{MAX_DOFS, ModelParams};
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
            let pi = match mt.parts.iter().position(|p| *p == part) {
                Some(i) => i,
                None => {
                    mt.parts.push(part);
                    for f in &mut mt.frames {
                        f.push(None);
                    }
                    mt.parts.len() - 1
                }
            };
            let key = t.to_bits();
            let fi = match frame_of.iter().rev().find(|(k, _)| *k == key) {
                Some(&(_, i)) => i,
                None => {
                    mt.times_s.push(t);
                    mt.frames.push(vec![None; mt.parts.len()]);
                    frame_of.push((key, mt.frames.len() - 1));
                    mt.frames.len() - 1
                }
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

pub fn relative_observation(a: &Observation, b: &Observation) -> Observation {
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

/// Kruskal's minimum spanning tree over `(i, j, cost)` edges of a graph with `p` vertices.
/// Returns the chosen edges (as indices into `edges`); fewer than p−1 when disconnected.
pub fn minimum_spanning_tree(p: usize, edges: &[(usize, usize, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..edges.len()).collect();
    order.sort_by(|&a, &b| edges[a].2.total_cmp(&edges[b].2));
    let mut parent: Vec<usize> = (0..p).collect();
    fn find(parent: &mut [usize], x: usize) -> usize {
        let mut r = x;
        while parent[r] != r {
            r = parent[r];
        }
        let mut c = x;
        while parent[c] != r {
            let n = parent[c];
            parent[c] = r;
            c = n;
        }
        r
    }
    let mut chosen = Vec::new();
    for e in order {
        let (a, b, _) = edges[e];
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra] = rb;
            chosen.push(e);
        }
    }
    chosen
}

/// Kruskal's algorithm over edges whose costs may be known only as lower bounds at first:
/// `key(e)` is `(cost, exact)`, and `exact_cost(e)` gives the exact cost of an edge that was not.
/// The edge with the smallest key (ties by index) is taken next; a bounded one is made exact and
/// put back, so an exact edge is only taken when every other cost is at least as large in
/// (cost, index) order, and the tree is that of [`minimum_spanning_tree`] over the exact costs.
/// Only edges that reach the front of the queue are made exact.
pub(crate) fn lazy_kruskal(
    parts: usize,
    endpoints: &[(usize, usize)],
    key: impl Fn(usize) -> (f64, bool),
    mut exact_cost: impl FnMut(usize) -> f64,
) -> Vec<usize> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    /// (key, edge index, exact) ordered by key then index; `f64` keys by `total_cmp`.
    #[derive(PartialEq)]
    struct Key(f64, usize, bool);
    impl Eq for Key {}
    impl PartialOrd for Key {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Key {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            self.0.total_cmp(&o.0).then(self.1.cmp(&o.1))
        }
    }
    let mut heap: BinaryHeap<Reverse<Key>> = (0..endpoints.len())
        .map(|e| {
            let (cost, exact) = key(e);
            Reverse(Key(cost, e, exact))
        })
        .collect();
    let mut parent: Vec<usize> = (0..parts).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let mut tree = Vec::new();
    while let Some(Reverse(Key(_, e, exact))) = heap.pop() {
        let (i, j) = endpoints[e];
        let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
        if ri == rj {
            // Its cost cannot matter: the endpoints are already joined by cheaper edges.
            continue;
        }
        if !exact {
            heap.push(Reverse(Key(exact_cost(e), e, true)));
            continue;
        }
        parent[ri] = rj;
        tree.push(e);
        if tree.len() + 1 == parts {
            break;
        }
    }
    tree
}

/// A minimum spanning tree over pair BICs found with as few GP fits as possible.
#[derive(Clone, Debug)]
pub struct LazySpanningTree {
    /// `(i, j)` of every pair seen together in at least 2 frames, in the order of
    /// [`crate::closed::fit_pairs`].
    pub pairs: Vec<(usize, usize)>,
    /// The chosen pairs (indices into `pairs`), in the order Kruskal takes them: the same as
    /// [`minimum_spanning_tree`] over the fully evaluated pair BICs.
    pub tree: Vec<usize>,
    /// The selected model of each pair whose exact BIC was needed (`None`: only bounded).
    pub models: Vec<Option<FittedModel>>,
}

/// Kruskal's algorithm with lazily evaluated edge costs. Every pair is first fitted with the
/// parametric candidates only; while the GP (the expensive candidate) could still win, the pair
/// enters with the lower bound min(best parametric BIC, GP bound)
/// ([`crate::fit::candidate_bic_lower_bound`]). The edge with the smallest key (ties by index)
/// is taken next; a bounded one is then fitted with every candidate and put back with its exact
/// BIC. An exact edge is only taken when every other key, and hence every other exact cost, is
/// at least as large in (cost, index) order, so the edges are processed in the order of
/// [`minimum_spanning_tree`] and the tree is the same. When the GP's bound is above the best
/// parametric BIC, `fit_and_select` prunes it, and the parametric selection is already exact.
pub fn lazy_spanning_tree(
    track: &MultiTrack,
    cfg: &FitConfig,
) -> Result<LazySpanningTree, FitError> {
    cfg.validate()?;
    let p = track.parts.len();
    let with_gp = cfg.models.contains(&ModelKind::Gp);
    let parametric = FitConfig {
        models: cfg
            .models
            .iter()
            .copied()
            .filter(|&k| k != ModelKind::Gp)
            .collect(),
        ..cfg.clone()
    };
    let observed = track.observed_pairs();
    // Every candidate's options for each pair, and the parametric ones.
    let pair_cfgs: Vec<FitConfig> = observed
        .iter()
        .map(|(_, _, z)| relative_config(z, cfg))
        .collect();
    let threads = crate::par::threads(cfg.threads);
    let param_fits = crate::par::map(observed.len(), threads, |k| {
        if parametric.models.is_empty() {
            return Ok(None);
        }
        let options = FitConfig {
            models: parametric.models.clone(),
            ..pair_cfgs[k].clone()
        };
        match fit_and_select(&observed[k].2, &options) {
            Ok((m, _)) => Ok(Some(m)),
            Err(FitError::NoApplicableModel { .. }) => Ok(None),
            Err(err) => Err(err),
        }
    });
    let mut pairs = Vec::new();
    let mut models = Vec::new();
    let mut keys = Vec::new();
    for ((i, j, z), param) in observed.iter().zip(param_fits) {
        let param = param?;
        let e = pairs.len();
        pairs.push((*i, *j));
        let param_bic = param.as_ref().map_or(f64::INFINITY, |m| m.bic);
        let gp_bound = if with_gp {
            candidate_bic_lower_bound(ModelKind::Gp, z, &pair_cfgs[e])
        } else {
            f64::INFINITY
        };
        // As in `fit_all`: the GP is pruned against the best parametric selection score.
        let param_score = param.as_ref().map_or(f64::INFINITY, selection_score);
        if !with_gp || (cfg.prune_hopeless && gp_bound > param_score) {
            let Some(m) = param else {
                // No candidate applies: fit_and_select would fail on this pair too.
                return Err(fit_and_select(z, &pair_cfgs[e]).err().unwrap_or_else(|| {
                    FitError::BadStructure("pair without an applicable model".into())
                }));
            };
            keys.push((m.bic, true));
            models.push(Some(m));
        } else {
            keys.push((param_bic.min(gp_bound), false));
            models.push(None);
        }
    }
    let mut failed = None;
    let tree = lazy_kruskal(
        p,
        &pairs,
        |e| keys[e],
        |e| match fit_and_select(&observed[e].2, &pair_cfgs[e]) {
            Ok((m, _)) => {
                let bic = m.bic;
                models[e] = Some(m);
                bic
            }
            Err(err) => {
                failed.get_or_insert(err);
                f64::INFINITY
            }
        },
    );
    if let Some(err) = failed {
        return Err(err);
    }
    Ok(LazySpanningTree {
        pairs,
        tree,
        models,
    })
}

/// Exhaustive search over all (p−1)-edge subsets that span the graph (for tests, small p).
pub fn brute_force_spanning_tree(
    p: usize,
    edges: &[(usize, usize, f64)],
) -> Option<(Vec<usize>, f64)> {
    let m = edges.len();
    let k = p.saturating_sub(1);
    let mut best: Option<(Vec<usize>, f64)> = None;
    let mut subset: Vec<usize> = (0..k).collect();
    if k > m {
        return None;
    }
    loop {
        let mut parent: Vec<usize> = (0..p).collect();
        let mut ok = true;
        for &e in &subset {
            let (mut a, mut b) = (edges[e].0, edges[e].1);
            while parent[a] != a {
                a = parent[a];
            }
            while parent[b] != b {
                b = parent[b];
            }
            if a == b {
                ok = false;
                break;
            }
            parent[a] = b;
        }
        if ok {
            let cost: f64 = subset.iter().map(|&e| edges[e].2).sum();
            if best.as_ref().is_none_or(|b| cost < b.1) {
                best = Some((subset.clone(), cost));
            }
        }
        // Next combination.
        let mut i = k;
        loop {
            if i == 0 {
                return best;
            }
            i -= 1;
            if subset[i] < m - k + i {
                subset[i] += 1;
                for j in i + 1..k {
                    subset[j] = subset[j - 1] + 1;
                }
                break;
            }
        }
    }
}

#[derive(Clone, Debug)]
pub struct StructureEdge {
    pub parent: usize,
    pub child: usize,
    pub model: FittedModel,
}

#[derive(Clone, Debug)]
pub struct Structure {
    pub parts: Vec<String>,
    /// The spanning-tree edges, oriented away from the first part, then the edges that close
    /// loops (oriented as fitted, lower part index first).
    pub edges: Vec<StructureEdge>,
    /// DOFs of the object: Σ d_ij for a tree, by PCA over the link configurations for loops.
    pub dofs: usize,
    /// Sum of the DOFs of the links.
    pub link_dofs: usize,
    pub is_loop: bool,
    /// Whole-object BIC for each object DOF count D = 0..=link_dofs (eq. 4.54 + k_PCA); +∞ for
    /// the counts not considered (a tree only has D = link_dofs; see
    /// [`crate::closed::GraphScore::dof_bics`]).
    pub dof_bics: Vec<f64>,
    /// Whole-object BIC of the selected graph (NaN when no frame shows every part and the
    /// spanning tree was taken without it).
    pub bic: f64,
    /// Whole-object BIC of the spanning tree the search started from.
    pub tree_bic: f64,
    /// Number of graphs whose whole-object likelihood was evaluated.
    pub evaluated_graphs: usize,
}

/// Largest number of graphs the neighbourhood search evaluates.
pub const MAX_SEARCH_EVALUATIONS: usize = 200;
/// Largest number of frames on which the search compares graphs (evenly thinned; the chosen
/// graph is then scored on all).
pub const SEARCH_MAX_FRAMES: usize = 40;
/// Fewest frames the search thins to for objects of many parts.
pub const SEARCH_MIN_FRAMES: usize = 30;
/// Part observations (frames × parts) the search aims for: BIC differences between graphs
/// grow with the part observations, so an object of many parts tells its loops from fewer
/// frames. A 10-part object is searched on 30 frames (a quarter of the cost of 40; on the
/// benchmark yardstick the search then finds a better graph), objects of up to 7 parts on 40.
/// All 30 frames for every object lost one more of the 16 outlier runs of the four-bar.
pub const SEARCH_PART_OBSERVATIONS: usize = 300;

/// The frames the search compares graphs on, for an object of `parts` parts.
pub fn search_frames(parts: usize) -> usize {
    (SEARCH_PART_OBSERVATIONS / parts.max(1)).clamp(SEARCH_MIN_FRAMES, SEARCH_MAX_FRAMES)
}

/// A track whose parts mix full poses and positions is reduced to positions, so that every
/// relative observation and the whole-object likelihood use the same frames.
fn consistent(track: &MultiTrack) -> std::borrow::Cow<'_, MultiTrack> {
    let all = track.frames.iter().flatten().flatten();
    let with = all.clone().filter(|o| o.has_rotation()).count();
    if with == 0 || with == all.count() {
        return std::borrow::Cow::Borrowed(track);
    }
    let mut t = track.clone();
    for o in t.frames.iter_mut().flatten().flatten() {
        o.rotation = None;
    }
    std::borrow::Cow::Owned(t)
}

/// Fit every pair, take the minimum spanning tree over BIC, then search the graphs around it
/// (edges added or removed) by the whole-object BIC of a pose-graph fit (see [`crate::closed`]),
/// and report the best graph, its loops and its DOFs.
pub fn estimate_structure(track: &MultiTrack, cfg: &FitConfig) -> Result<Structure, FitError> {
    cfg.validate()?;
    let p = track.parts.len();
    if p < 2 {
        return Err(FitError::BadStructure(format!(
            "need at least 2 parts, got {p}"
        )));
    }
    let track = consistent(track);
    let pairs = fit_pairs(&track, cfg)?;
    // The same tree as over every pair's BIC, without fitting the GPs left pending.
    let tree = pairs.spanning_tree();
    if tree.len() + 1 < p {
        return Err(FitError::BadStructure(
            "the parts are not all observed together: no spanning tree".into(),
        ));
    }
    let tree_mask = pairs.mask_of(&tree);
    let frames = ObjectFrames::new(&track, cfg);
    // The search compares graphs on at most `search_frames` frames (the cost of a graph is
    // linear in them); the selected graph and the tree are then scored on all frames.
    let searched = if frames.len() >= 3 {
        let thin = frames.thinned(search_frames(p));
        neighbourhood_search(&thin, &pairs, tree_mask, cfg.seed, MAX_SEARCH_EVALUATIONS).and_then(
            |r| {
                // The search scored graphs only as far as needed to rank them (D values and
                // frames that cannot win are cut short); the selected graph is scored in full.
                let best = evaluate_graph_from(&frames, &pairs, r.best.mask, r.best.dofs)?;
                let start = if thin.len() == frames.len() {
                    r.start
                } else if r.best.mask == tree_mask {
                    // The search kept the tree: its full score is the one just computed.
                    best.clone()
                } else {
                    evaluate_graph(&frames, &pairs, tree_mask)?
                };
                Some((best, start, r.evaluations))
            },
        )
    } else {
        None
    };
    let (mask, dofs, link_dofs, is_loop, dof_bics, bic, tree_bic, evaluated_graphs) =
        match &searched {
            Some((best, start, evaluations)) => (
                best.mask,
                best.dofs,
                best.link_dofs,
                best.is_loop,
                best.dof_bics.clone(),
                best.bic,
                start.bic,
                *evaluations,
            ),
            None => {
                let d: usize = tree.iter().map(|&e| pairs.pairs[e].model().dofs()).sum();
                (tree_mask, d, d, false, vec![], f64::NAN, f64::NAN, 0)
            }
        };
    let chosen = pairs.edges_of(mask);
    // Orient the spanning-tree edges away from part 0 (breadth first); refit reversed ones in
    // the parent's frame. Edges that close loops follow as fitted.
    let mut edges = Vec::new();
    let mut used = vec![false; chosen.len()];
    let mut seen = vec![false; p];
    seen[0] = true;
    let mut queue = std::collections::VecDeque::from([0usize]);
    while let Some(u) = queue.pop_front() {
        for (slot, &e) in chosen.iter().enumerate() {
            let pm = &pairs.pairs[e];
            let (parent, child) = if pm.i == u && !seen[pm.j] {
                (pm.i, pm.j)
            } else if pm.j == u && !seen[pm.i] {
                (pm.j, pm.i)
            } else {
                continue;
            };
            used[slot] = true;
            seen[child] = true;
            queue.push_back(child);
            let model = if parent == pm.i {
                pm.model().clone()
            } else {
                let (z, _) = track.relative(parent, child);
                fit_and_select(&z, &relative_config(&z, cfg))?.0
            };
            edges.push(StructureEdge {
                parent,
                child,
                model,
            });
        }
    }
    for (slot, &e) in chosen.iter().enumerate() {
        if !used[slot] {
            let pm = &pairs.pairs[e];
            edges.push(StructureEdge {
                parent: pm.i,
                child: pm.j,
                model: pm.model().clone(),
            });
        }
    }
    Ok(Structure {
        parts: track.parts.clone(),
        edges,
        dofs,
        link_dofs,
        is_loop,
        dof_bics,
        bic,
        tree_bic,
        evaluated_graphs,
    })
}

/// PCA over the stacked link configurations of a tree's edges, scored link by link without a
/// pose graph (the simpler estimate kept for callers; [`estimate_structure`] uses
/// [`crate::closed::evaluate_graph`]). The object DOF count D minimises
/// −2·[Σ log p(z | f(q̂)) − n·D·log n] + D·D_links·log n over the frames where all links are seen.
pub fn estimate_dofs(track: &MultiTrack, edges: &[StructureEdge]) -> (usize, usize, Vec<f64>) {
    let link_dofs: usize = edges.iter().map(|e| e.model.dofs()).sum();
    if link_dofs == 0 {
        return (0, 0, vec![]);
    }
    // Frames where every edge is observed.
    let frames: Vec<usize> = (0..track.frames.len())
        .filter(|&f| {
            edges
                .iter()
                .all(|e| track.frames[f][e.parent].is_some() && track.frames[f][e.child].is_some())
        })
        .collect();
    let n = frames.len();
    if n < 3 {
        return (link_dofs, link_dofs, vec![]);
    }
    let z_of = |f: usize, e: &StructureEdge| {
        relative_observation(
            track.frames[f][e.parent].as_ref().expect("filtered"),
            track.frames[f][e.child].as_ref().expect("filtered"),
        )
    };
    let mut q = DMatrix::<f64>::zeros(n, link_dofs);
    for (r, &f) in frames.iter().enumerate() {
        let mut c = 0;
        for e in edges {
            let d = e.model.dofs();
            let qe = e.model.model.inverse(&z_of(f, e), &e.model.noise);
            for j in 0..d {
                q[(r, c + j)] = qe[j];
            }
            c += d;
        }
    }
    let mean = DVector::from_fn(link_dofs, |j, _| q.column(j).mean());
    let centered = DMatrix::from_fn(n, link_dofs, |r, c| q[(r, c)] - mean[c]);
    let cov = centered.transpose() * &centered / n as f64;
    let eig: SymmetricEigen<f64, nalgebra::Dyn> = SymmetricEigen::new(cov);
    let mut order: Vec<usize> = (0..link_dofs).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let nf = n as f64;
    let mut bics = Vec::with_capacity(link_dofs + 1);
    for d_obj in 0..=link_dofs {
        let basis = DMatrix::from_fn(link_dofs, d_obj, |r, c| eig.eigenvectors[(r, order[c])]);
        let mut ll = 0.0;
        let mut col = 0;
        for e in edges {
            let d = e.model.dofs();
            let mut a = Vec::with_capacity(n);
            for (r, &f) in frames.iter().enumerate() {
                let row = centered.row(r).transpose();
                let qhat = &mean + &basis * (basis.transpose() * row);
                let mut qe = [0.0; MAX_DOFS];
                for j in 0..d {
                    qe[j] = qhat[col + j];
                }
                let z = z_of(f, e);
                let pose = e.model.model.forward(&qe);
                let ep = (z.position_m - pose.translation_m).norm();
                let er = match (z.rotation, e.model.noise.with_rotation) {
                    (Some(rz), true) => crate::pose::rotation_angle_between(&rz, &pose.rotation),
                    _ => 0.0,
                };
                a.push(e.model.noise.log_ratio(ep, er));
            }
            let gamma = em_outlier_ratio(&a, e.model.score.gamma.max(0.01), 20);
            ll += mixture_ll(&a, e.model.noise.outlier_ll(), gamma);
            col += d;
        }
        let score = ll - nf * d_obj as f64 * nf.ln();
        let k_pca = if d_obj == link_dofs {
            0
        } else {
            d_obj * link_dofs
        };
        bics.push(-2.0 * score + k_pca as f64 * nf.ln());
    }
    let best = bics
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|x| x.0)
        .unwrap_or(link_dofs);
    (best, link_dofs, bics)
}

#[derive(Clone, Debug, Serialize)]
pub struct EdgeReport {
    pub parent: String,
    pub child: String,
    pub model: &'static str,
    pub bic: f64,
    pub params: ModelParams,
    pub config_range: [f64; 2],
    pub pos_error_m: f64,
    pub outlier_ratio: f64,
}

/// The `structure` JSON of CONTRACT.md.
#[derive(Clone, Debug, Serialize)]
pub struct StructureReport {
    pub edges: Vec<EdgeReport>,
    pub dofs: usize,
    #[serde(rename = "loop")]
    pub is_loop: bool,
    pub link_dofs: usize,
    pub parts: Vec<String>,
    /// Whole-object BIC of the selected graph (null when it could not be evaluated).
    pub bic: Option<f64>,
    /// Graphs evaluated by the search.
    pub evaluated_graphs: usize,
}

impl From<&Structure> for StructureReport {
    fn from(s: &Structure) -> Self {
        Self {
            edges: s
                .edges
                .iter()
                .map(|e| EdgeReport {
                    parent: s.parts[e.parent].clone(),
                    child: s.parts[e.child].clone(),
                    model: e.model.kind().name(),
                    bic: e.model.bic,
                    params: e.model.model.params(),
                    config_range: e
                        .model
                        .config_range
                        .first()
                        .copied()
                        .filter(|r| r[0] <= r[1])
                        .unwrap_or([0.0, 0.0]),
                    pos_error_m: e.model.pos_error_m,
                    outlier_ratio: e.model.score.gamma,
                })
                .collect(),
            dofs: s.dofs,
            is_loop: s.is_loop,
            link_dofs: s.link_dofs,
            parts: s.parts.clone(),
            bic: s.bic.is_finite().then_some(s.bic),
            evaluated_graphs: s.evaluated_graphs,
        }
    }
}
