//! Kinematic structure of multi-part objects (sec. 4.1.3, 4.2): link models for every pair of
//! parts, the minimum spanning tree over −log posterior ≈ BIC (eq. 4.36-4.40) as the start of a
//! neighbourhood search over graphs with loops, scored by the whole-object
//! likelihood n^−nD·Π p(y | G, q̂) of a pose-graph fit (eq. 4.47-4.54, `closed`), and
//! the DOFs of the object (eq. 4.55-4.56).

use serde::Serialize;

use crate::closed::{
    ObjectFrames, evaluate_graph, evaluate_graph_from, fit_pairs, independent_configurations_tree,
    neighbourhood_search,
};
use crate::config::FitConfig;
use crate::error::{ArticulationError, StructureError};
use crate::evaluate::FittedModel;
use crate::fit::fit_and_select;
use crate::model::ModelParams;
use crate::multitrack::{MultiTrack, relative_config};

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
    /// [`crate::GraphScore::dof_bics`]).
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
const MAX_SEARCH_EVALUATIONS: usize = 200;
/// Largest number of frames on which the search compares graphs (evenly thinned; the chosen
/// graph is then scored on all).
const SEARCH_MAX_FRAMES: usize = 40;
/// Fewest frames the search thins to for objects of many parts.
const SEARCH_MIN_FRAMES: usize = 30;
/// Part observations (frames × parts) the search aims for: BIC differences between graphs
/// grow with the part observations, so an object of many parts tells its loops from fewer
/// frames. A 10-part object is searched on 30 frames (a quarter of the cost of 40; on the
/// benchmark yardstick the search then finds a better graph), objects of up to 7 parts on 40.
/// All 30 frames for every object lost one more of the 16 outlier runs of the four-bar.
const SEARCH_PART_OBSERVATIONS: usize = 300;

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
/// (edges added or removed) by the whole-object BIC of a pose-graph fit ([`evaluate_graph`]),
/// and report the best graph, its loops and its DOFs.
pub fn estimate_structure(
    track: &MultiTrack,
    cfg: &FitConfig,
) -> Result<Structure, ArticulationError> {
    cfg.validate()?;
    let p = track.parts.len();
    if p < 2 {
        return Err(StructureError::TooFewParts { parts: p }.into());
    }
    let track = consistent(track);
    let pairs = fit_pairs(&track, cfg)?;
    // The same tree as over every pair's BIC, without fitting the GPs left pending.
    let tree = pairs.spanning_tree();
    if tree.len() + 1 < p {
        return Err(StructureError::NotConnected.into());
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
                // Trees that predict the parts equally well: the one whose links'
                // configurations are independent.
                let best = independent_configurations_tree(&frames, &pairs, &best).unwrap_or(best);
                Some((best, start, r.evaluations))
            },
        )
    } else {
        None
    };
    let (mask, dofs, link_dofs, is_loop, dof_bics, bic, tree_bic, evaluated_graphs) =
        if let Some((best, start, evaluations)) = &searched {
            (
                best.mask,
                best.dofs,
                best.link_dofs,
                best.is_loop,
                best.dof_bics.clone(),
                best.bic,
                start.bic,
                *evaluations,
            )
        } else {
            let d: usize = tree.iter().map(|&e| pairs.pairs[e].model().dofs()).sum();
            (tree_mask, d, d, false, vec![], f64::NAN, f64::NAN, 0)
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
