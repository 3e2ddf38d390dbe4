//! The whole-object score of a kinematic graph (eq. 4.50-4.56): every frame's pose graph at
//! each object DOF count D, the mixture likelihood of all part observations, and the BIC with
//! the link parameters and the PCA projection; cut short where a bound shows a D cannot win.

use nalgebra::{DMatrix, DVector, SymmetricEigen, UnitQuaternion};

use crate::likelihood::{em_outlier_ratio, mixture_ll_upper_bound, score};
use crate::multitrack::relative_observation;
use crate::par;
use crate::pose::{Pose, rotation_angle_between};

use super::pairs::{GraphMask, PairModels};
use super::pose_graph::{FrameSolver, GraphCtx, ObjectFrames, links_of, traversal};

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
    pub(crate) full_solution: Option<std::sync::Arc<FullSolution>>,
}

/// The pose-graph solution of every frame at the full configuration D = D_links: the start
/// for a graph that differs by an edge, whose optimum is usually a small step away (the new
/// edge's own configuration starts from its observation).
#[derive(Debug)]
pub(crate) struct FullSolution {
    /// `(pair, offset, dofs)` of each link in the stacked configuration.
    links: Vec<(usize, usize, usize)>,
    /// Per frame: the root parameters and the stacked link configuration.
    frames: Vec<(Vec<f64>, Vec<f64>)>,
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
fn evaluate_graph_below(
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
pub(crate) fn evaluate_graph_from(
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
pub(super) fn score_graph(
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
            let batch = par::map(end - solved_frames, threads, |k| {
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
            0.0,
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
pub(super) fn graph_bic_lower_bound(
    frames: &ObjectFrames,
    pairs: &PairModels,
    mask: GraphMask,
) -> f64 {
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

/// Σ k_ij over the edges of `mask` (a pending GP counts its fewest parameters).
pub(super) fn graph_params(pairs: &PairModels, mask: GraphMask) -> usize {
    pairs
        .edges_of(mask)
        .iter()
        .map(|&e| pairs.pairs[e].min_params())
        .sum()
}
