//! Minimum spanning trees over the pair BICs (eq. 4.36-4.40): Kruskal's algorithm, its lazy
//! form that fits a pair's GP only when the tree needs its exact BIC, and an exhaustive search
//! to check them against.

use crate::config::FitConfig;
use crate::error::{ArticulationError, StructureError};
use crate::evaluate::{FittedModel, candidate_bic_lower_bound};
use crate::fit::{fit_and_select, selection_score};
use crate::kinds::ModelKind;
use crate::multitrack::{MultiTrack, relative_config};
use crate::par;

/// The root of `x`'s set in the union-find forest `parent`, halving the path on the way.
pub(crate) fn find_root(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Kruskal's minimum spanning tree over `(i, j, cost)` edges of a graph with `p` vertices.
/// Returns the chosen edges (as indices into `edges`); fewer than p−1 when disconnected.
pub fn minimum_spanning_tree(p: usize, edges: &[(usize, usize, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..edges.len()).collect();
    order.sort_by(|&a, &b| edges[a].2.total_cmp(&edges[b].2));
    let mut parent: Vec<usize> = (0..p).collect();
    let mut chosen = Vec::new();
    for e in order {
        let (a, b, _) = edges[e];
        let (ra, rb) = (find_root(&mut parent, a), find_root(&mut parent, b));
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
    let mut tree = Vec::new();
    while let Some(Reverse(Key(_, e, exact))) = heap.pop() {
        let (i, j) = endpoints[e];
        let (ri, rj) = (find_root(&mut parent, i), find_root(&mut parent, j));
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
    /// [`crate::fit_pairs`].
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
/// (`candidate_bic_lower_bound`). The edge with the smallest key (ties by index)
/// is taken next; a bounded one is then fitted with every candidate and put back with its exact
/// BIC. An exact edge is only taken when every other key, and hence every other exact cost, is
/// at least as large in (cost, index) order, so the edges are processed in the order of
/// [`minimum_spanning_tree`] and the tree is the same. When the GP's bound is above the best
/// parametric BIC, `fit_and_select` prunes it, and the parametric selection is already exact.
pub fn lazy_spanning_tree(
    track: &MultiTrack,
    cfg: &FitConfig,
) -> Result<LazySpanningTree, ArticulationError> {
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
    let threads = par::threads(cfg.threads);
    let param_fits = par::map(observed.len(), threads, |k| {
        if parametric.models.is_empty() {
            return Ok(None);
        }
        let options = FitConfig {
            models: parametric.models.clone(),
            ..pair_cfgs[k].clone()
        };
        match fit_and_select(&observed[k].2, &options) {
            Ok((m, _)) => Ok(Some(m)),
            Err(ArticulationError::NoApplicableModel { .. }) => Ok(None),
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
                return Err(fit_and_select(z, &pair_cfgs[e])
                    .err()
                    .unwrap_or_else(|| StructureError::PairWithoutModel { i: *i, j: *j }.into()));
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
