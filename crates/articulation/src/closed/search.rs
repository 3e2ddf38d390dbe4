//! The search over kinematic graphs (sec. 4.2): the neighbourhood search from the spanning
//! tree, which skips graphs a bound shows cannot improve, and the exhaustive enumeration it is
//! checked against.

use std::collections::HashMap;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::error::ArticulationError;
use crate::par;
use crate::spanning_tree::minimum_spanning_tree;

use super::pairs::{GraphMask, PairModels};
use super::pose_graph::ObjectFrames;
use super::score::{GraphScore, evaluate_graph, graph_bic_lower_bound, graph_params, score_graph};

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
    minimum_spanning_tree(pairs.parts, &costs)
        .into_iter()
        .map(|k| edges[k])
        .try_fold(0, |tree, e| {
            (!pairs.pairs[e].has_pending_gp()).then_some(tree | 1 << e)
        })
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
/// (`graph_bic_lower_bound`), or the likelihood of its traversal tree when that tree was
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
        // likeliest improvement, and taking the first improvement in random order lets a poor
        // diagonal of the four-bar close its loop before the fourth hinge is tried.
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
            let scores = par::map(batch.len(), threads, |k| {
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
) -> Result<Option<SearchResult>, ArticulationError> {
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

/// The tree that explains the frames as well as `best`, a tree, with the links whose
/// configurations are the most independent of each other: among `best` and the trees one
/// link swap away (a parametric link for one of the same kind on the path it closes, so the
/// DOFs stay), the one of lowest whole-object BIC once the links' own configuration priors
/// take the place of n^−nD.
///
/// The whole-object likelihood charges every tree of D DOFs the same configuration prior
/// n^−nD, so it cannot tell apart trees that predict every part equally well: a cabinet's
/// two parallel drawers are the tree body → each drawer and also the chain body → top →
/// bottom, the bottom drawer's slide relative to the top one being a prismatic link as well,
/// and which one the pose-graph fit scores better is down to the noise. The links'
/// configurations tell them apart: the chain's drawer → drawer link moves whenever either
/// drawer does, over both strokes, its configuration the difference of the two drawers',
/// where each of the tree's links moves with one drawer only and sits still otherwise. Each
/// pair's configuration prior over its own configurations ([`crate::evaluate`]) charges the
/// chain for that; the two trees' priors, for the same D, only change their comparison with
/// each other. `None` when `best` has loops or no swap does better.
pub(crate) fn independent_configurations_tree(
    frames: &ObjectFrames,
    pairs: &PairModels,
    best: &GraphScore,
) -> Option<GraphScore> {
    if best.is_loop {
        return None;
    }
    let configuration_cost = |mask: GraphMask| {
        pairs
            .edges_of(mask)
            .iter()
            .map(|&e| {
                let s = &pairs.model(e).score;
                s.data_ll - s.log_likelihood
            })
            .sum::<f64>()
    };
    let adjusted = |s: &GraphScore| s.bic + 2.0 * configuration_cost(s.mask);
    let kind = |e: usize| (!pairs.pairs[e].is_gp()).then(|| pairs.model(e).kind());
    let present = |e: usize| best.mask >> e & 1 == 1;
    let mut swaps = Vec::new();
    for e in (0..pairs.pairs.len()).filter(|&e| !present(e) && kind(e).is_some()) {
        let path = tree_path(pairs, best.mask, pairs.pairs[e].i, pairs.pairs[e].j);
        swaps.extend(
            path.into_iter()
                .filter(|&t| kind(t) == kind(e))
                .map(|t| best.mask ^ 1 << e ^ 1 << t),
        );
    }
    let mut chosen: Option<GraphScore> = None;
    let mut chosen_score = adjusted(best);
    for g in swaps {
        let Some(s) = evaluate_graph(frames, pairs, g) else {
            continue;
        };
        if s.is_loop || s.dofs != best.dofs {
            continue;
        }
        let a = adjusted(&s);
        if a < chosen_score {
            chosen_score = a;
            chosen = Some(s);
        }
    }
    chosen
}
