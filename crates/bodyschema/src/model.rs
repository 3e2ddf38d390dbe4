//! A body schema: local models (one per tree edge) and the forward model obtained by chaining
//! them from the root (eq. 3.17).

use std::fmt;
use std::sync::Arc;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::error::SchemaError;
use crate::gp::GpModel;
use crate::pose::is_finite_iso;

/// `parent_from_child` of an engineered local model, from the values of its actions (in the
/// order of [`LocalModel::actions`]).
pub type EngineeredFn = Arc<dyn Fn(&[f64]) -> Isometry3<f64> + Send + Sync>;

/// How a local model maps its actions to `parent_from_child`.
#[derive(Clone)]
pub enum Regressor {
    /// Learned from samples (see [`GpModel`]).
    Gp(GpModel),
    /// Given, e.g. the nominal kinematics of an engineered robot model.
    Engineered(EngineeredFn),
}

impl fmt::Debug for Regressor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Gp(gp) => f.debug_tuple("Gp").field(gp).finish(),
            Self::Engineered(_) => f.write_str("Engineered(..)"),
        }
    }
}

impl Regressor {
    pub fn kind(&self) -> RegressorKind {
        match self {
            Self::Gp(_) => RegressorKind::Gp,
            Self::Engineered(_) => RegressorKind::Engineered,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegressorKind {
    Gp,
    Engineered,
}

/// How well a local model explains the samples it was judged on (held-out predictions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelQuality {
    /// Samples in which both parts were seen.
    pub n_samples: usize,
    /// Of those, the samples within the validity bound (the rest are treated as outliers).
    pub n_inliers: usize,
    /// Mean per-sample log-likelihood (eq. 3.9, 3.10) under Gaussian noise mixed with a
    /// uniform outlier density.
    pub mean_log_lik: f64,
    /// q(M) = mean log-likelihood − k·C (eq. 3.11, per sample); C is the drop of the
    /// log-likelihood from a perfect fit to the validity threshold, so a valid model of
    /// lower complexity always scores higher.
    pub quality: f64,
    /// Root-mean-square held-out errors over the inliers.
    pub rms_pos_m: f64,
    pub rms_orient_rad: f64,
    /// Mean squared held-out residual of the inliers in units of the expected noise, per
    /// axis (1 = exactly the noise; the validity bound is `valid_sigma²`).
    pub mean_sq_sigma: f64,
    /// eq. 3.8 with the 3σ rule and the outlier allowance.
    pub valid: bool,
}

/// One edge of the body schema: the kinematics from `parent` to `child` as a function of the
/// action signals `actions` (Q_ij).
#[derive(Clone, Debug)]
pub struct LocalModel {
    parent: usize,
    child: usize,
    actions: Vec<usize>,
    regressor: Regressor,
    quality: Option<ModelQuality>,
}

/// What a report shows of a local model (everything but the regressor itself).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EdgeReport {
    pub parent: usize,
    pub child: usize,
    pub actions: Vec<usize>,
    pub regressor: RegressorKind,
    pub quality: Option<ModelQuality>,
}

impl LocalModel {
    /// A learned model.
    pub fn learned(
        parent: usize,
        child: usize,
        actions: Vec<usize>,
        gp: GpModel,
        quality: ModelQuality,
    ) -> Self {
        Self {
            parent,
            child,
            actions,
            regressor: Regressor::Gp(gp),
            quality: Some(quality),
        }
    }

    /// An engineered model: `parent_from_child` given by `f` from the values of `actions` (in
    /// that order).
    pub fn engineered(
        parent: usize,
        child: usize,
        actions: Vec<usize>,
        f: impl Fn(&[f64]) -> Isometry3<f64> + Send + Sync + 'static,
    ) -> Self {
        Self {
            parent,
            child,
            actions,
            regressor: Regressor::Engineered(Arc::new(f)),
            quality: None,
        }
    }

    pub fn parent(&self) -> usize {
        self.parent
    }

    pub fn child(&self) -> usize {
        self.child
    }

    /// Indices of the action signals the model depends on (Q_ij).
    pub fn actions(&self) -> &[usize] {
        &self.actions
    }

    /// |Q_ij|.
    pub fn complexity(&self) -> usize {
        self.actions.len()
    }

    pub fn regressor(&self) -> &Regressor {
        &self.regressor
    }

    /// How it scored when it was learned or last tested; `None` for an engineered model
    /// never tested.
    pub fn quality(&self) -> Option<&ModelQuality> {
        self.quality.as_ref()
    }

    /// Mean held-out log-likelihood per sample, if known.
    pub fn log_lik(&self) -> Option<f64> {
        self.quality.as_ref().map(|q| q.mean_log_lik)
    }

    pub fn report(&self) -> EdgeReport {
        EdgeReport {
            parent: self.parent,
            child: self.child,
            actions: self.actions.clone(),
            regressor: self.regressor.kind(),
            quality: self.quality.clone(),
        }
    }

    /// `parent_from_child` for a full action vector (its length checked by the caller);
    /// `None` if the regressor's prediction is not finite.
    pub fn predict(&self, action: &[f64]) -> Option<Isometry3<f64>> {
        let mut q_sub = [0.0; 16];
        let k = self.actions.len().min(16);
        for (slot, &a) in q_sub.iter_mut().zip(&self.actions) {
            *slot = *action.get(a)?;
        }
        let iso = match &self.regressor {
            Regressor::Gp(gp) => gp.predict(&q_sub[..k])?,
            Regressor::Engineered(f) => f(&q_sub[..k]),
        };
        is_finite_iso(&iso).then_some(iso)
    }

    /// Structural proximity d_DBN (sec. 3.3): shared nodes of the two models in the Bayesian
    /// network (parts and actions) over all nodes either uses.
    pub fn proximity(&self, other: &Self) -> f64 {
        let nodes = |m: &Self| {
            let mut v: Vec<(u8, usize)> = vec![(0, m.parent), (0, m.child)];
            v.extend(m.actions.iter().map(|&a| (1, a)));
            v.sort_unstable();
            v.dedup();
            v
        };
        let (a, b) = (nodes(self), nodes(other));
        let shared = a.iter().filter(|x| b.contains(x)).count();
        let union = a.len() + b.len() - shared;
        shared as f64 / union as f64
    }
}

/// A kinematic model of the whole robot: a tree of local models over the observed parts,
/// rooted at the reference part.
#[derive(Clone, Debug)]
pub struct BodySchema {
    n_parts: usize,
    n_actions: usize,
    root: usize,
    /// Ordered so that every edge comes after the edge into its parent.
    edges: Vec<LocalModel>,
    /// For every part, the edge whose child it is (`None` for the root and parts not in the
    /// tree).
    edge_into: Vec<Option<usize>>,
    /// Parts not in the tree (never observed, or left out of an engineered schema).
    excluded: Vec<usize>,
    /// Local models trained and tested to find this structure (0 for an engineered one).
    models_evaluated: usize,
}

/// What a report shows of a body schema.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SchemaReport {
    pub n_parts: usize,
    pub n_actions: usize,
    pub root: usize,
    pub edges: Vec<EdgeReport>,
    pub excluded_parts: Vec<usize>,
    pub models_evaluated: usize,
}

impl BodySchema {
    /// A schema from given local models, e.g. the nominal kinematics of an engineered robot.
    /// The edges must form a tree rooted at `root` (each part the child of at most one edge,
    /// every edge's parent reachable from the root); parts that are not in it are excluded.
    pub fn from_engineered(
        n_parts: usize,
        n_actions: usize,
        root: usize,
        edges: Vec<LocalModel>,
    ) -> Result<Self, SchemaError> {
        Self::from_edges(n_parts, n_actions, root, edges, 0)
    }

    pub(crate) fn from_edges(
        n_parts: usize,
        n_actions: usize,
        root: usize,
        edges: Vec<LocalModel>,
        models_evaluated: usize,
    ) -> Result<Self, SchemaError> {
        if root >= n_parts {
            return Err(SchemaError::PartNotInSchema {
                part: root,
                parts: (0..n_parts).collect(),
            });
        }
        let mut into: Vec<Option<usize>> = vec![None; n_parts];
        for (e, m) in edges.iter().enumerate() {
            if m.parent >= n_parts || m.child >= n_parts {
                return Err(SchemaError::NotATree {
                    root,
                    edge: e,
                    reason: "a part index is out of range",
                });
            }
            if let Some(&a) = m.actions.iter().find(|&&a| a >= n_actions) {
                return Err(SchemaError::ActionOutOfRange {
                    edge: e,
                    parent: m.parent,
                    child: m.child,
                    action: a,
                    n_actions,
                });
            }
            if m.actions.len() > 16 {
                return Err(SchemaError::NotATree {
                    root,
                    edge: e,
                    reason: "a local model reads at most 16 actions",
                });
            }
            if m.child == root || into[m.child].is_some() || m.parent == m.child {
                return Err(SchemaError::NotATree {
                    root,
                    edge: e,
                    reason: "a part is the child of two edges, or of itself, or is the root",
                });
            }
            into[m.child] = Some(e);
        }
        // Order the edges root first; an edge whose parent is never reached is in a cycle or
        // hangs off a part outside the tree.
        let mut in_tree = vec![false; n_parts];
        in_tree[root] = true;
        let mut order = Vec::with_capacity(edges.len());
        let mut frontier = vec![root];
        while let Some(p) = frontier.pop() {
            for (e, m) in edges.iter().enumerate() {
                if m.parent == p {
                    in_tree[m.child] = true;
                    order.push(e);
                    frontier.push(m.child);
                }
            }
        }
        if order.len() != edges.len() {
            let edge = (0..edges.len()).find(|e| !order.contains(e)).unwrap_or(0);
            return Err(SchemaError::NotATree {
                root,
                edge,
                reason: "its parent is not connected to the root",
            });
        }
        let mut slots: Vec<Option<LocalModel>> = edges.into_iter().map(Some).collect();
        let edges: Vec<LocalModel> = order.iter().map(|&e| slots[e].take().unwrap()).collect();
        let mut edge_into = vec![None; n_parts];
        for (e, m) in edges.iter().enumerate() {
            edge_into[m.child] = Some(e);
        }
        let excluded = (0..n_parts).filter(|&p| !in_tree[p]).collect();
        Ok(Self {
            n_parts,
            n_actions,
            root,
            edges,
            edge_into,
            excluded,
            models_evaluated,
        })
    }

    /// The local models, parents before children.
    pub fn edges(&self) -> &[LocalModel] {
        &self.edges
    }

    pub fn root(&self) -> usize {
        self.root
    }

    pub fn n_parts(&self) -> usize {
        self.n_parts
    }

    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// Parts the schema has no model of.
    pub fn excluded_parts(&self) -> &[usize] {
        &self.excluded
    }

    /// Parts in the tree, the root included.
    pub fn parts(&self) -> Vec<usize> {
        (0..self.n_parts)
            .filter(|&p| p == self.root || self.edge_into[p].is_some())
            .collect()
    }

    pub fn contains(&self, part: usize) -> bool {
        part == self.root || self.edge_into.get(part).is_some_and(Option::is_some)
    }

    pub fn models_evaluated(&self) -> usize {
        self.models_evaluated
    }

    /// The edge whose child `part` is.
    pub fn edge_into(&self, part: usize) -> Option<usize> {
        self.edge_into.get(part).copied().flatten()
    }

    pub fn report(&self) -> SchemaReport {
        SchemaReport {
            n_parts: self.n_parts,
            n_actions: self.n_actions,
            root: self.root,
            edges: self.edges.iter().map(LocalModel::report).collect(),
            excluded_parts: self.excluded.clone(),
            models_evaluated: self.models_evaluated,
        }
    }

    /// Replaces the model of edge `edge` by one with the same parent and child.
    pub(crate) fn replace_edge(&mut self, edge: usize, model: LocalModel) {
        debug_assert_eq!(self.edges[edge].child, model.child);
        self.edges[edge] = model;
    }

    pub(crate) fn check_action(&self, action: &[f64]) -> Result<(), SchemaError> {
        if action.len() != self.n_actions {
            return Err(SchemaError::ActionLength {
                expected: self.n_actions,
                got: action.len(),
            });
        }
        if let Some((a, &v)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SchemaError::NonFiniteAction {
                action: a,
                value: v,
            });
        }
        Ok(())
    }

    fn check_part(&self, part: usize) -> Result<(), SchemaError> {
        if self.contains(part) {
            Ok(())
        } else {
            Err(SchemaError::PartNotInSchema {
                part,
                parts: self.parts(),
            })
        }
    }

    fn edge_pose(&self, e: usize, action: &[f64]) -> Result<Isometry3<f64>, SchemaError> {
        let m = &self.edges[e];
        m.predict(action).ok_or(SchemaError::NonFinitePrediction {
            edge: e,
            parent: m.parent,
            child: m.child,
        })
    }

    /// `root_from_part` at `action` (eq. 3.17): the local models' predictions chained along
    /// the tree from the root.
    pub fn predict(&self, action: &[f64], part: usize) -> Result<Isometry3<f64>, SchemaError> {
        self.check_action(action)?;
        self.check_part(part)?;
        self.predict_unchecked(action, part)
    }

    fn predict_unchecked(
        &self,
        action: &[f64],
        part: usize,
    ) -> Result<Isometry3<f64>, SchemaError> {
        let mut child_pose = Isometry3::identity();
        let mut p = part;
        // Walk up to the root, composing parent_from_child on the left.
        while let Some(e) = self.edge_into[p] {
            child_pose = self.edge_pose(e, action)? * child_pose;
            p = self.edges[e].parent;
        }
        Ok(child_pose)
    }

    /// `root_from_part` of every part (`None` for excluded parts), one pass over the tree.
    pub fn predict_all(&self, action: &[f64]) -> Result<Vec<Option<Isometry3<f64>>>, SchemaError> {
        self.check_action(action)?;
        let mut poses: Vec<Option<Isometry3<f64>>> = vec![None; self.n_parts];
        poses[self.root] = Some(Isometry3::identity());
        for (e, m) in self.edges.iter().enumerate() {
            let parent = poses[m.parent].expect("edges are ordered parents first");
            poses[m.child] = Some(parent * self.edge_pose(e, action)?);
        }
        Ok(poses)
    }

    /// Jacobian of the position of `part` in the root frame with respect to every action
    /// (eq. 3.19), by central differences of step `step_rad`.
    pub fn position_jacobian_with_step(
        &self,
        action: &[f64],
        part: usize,
        step_rad: f64,
    ) -> Result<nalgebra::Matrix3xX<f64>, SchemaError> {
        self.check_action(action)?;
        self.check_part(part)?;
        let mut jac = nalgebra::Matrix3xX::zeros(self.n_actions);
        let mut q = action.to_vec();
        for a in 0..self.n_actions {
            // Only actions on the path to the part move it.
            if !self.path_uses(part, a) {
                continue;
            }
            q[a] = action[a] + step_rad;
            let plus = self.predict_unchecked(&q, part)?.translation.vector;
            q[a] = action[a] - step_rad;
            let minus = self.predict_unchecked(&q, part)?.translation.vector;
            q[a] = action[a];
            jac.set_column(a, &((plus - minus) / (2.0 * step_rad)));
        }
        Ok(jac)
    }

    /// [`Self::position_jacobian_with_step`] with a step of 1e-5 rad.
    pub fn position_jacobian(
        &self,
        action: &[f64],
        part: usize,
    ) -> Result<nalgebra::Matrix3xX<f64>, SchemaError> {
        self.position_jacobian_with_step(action, part, 1e-5)
    }

    /// Whether any edge between the root and `part` reads action `a`.
    fn path_uses(&self, part: usize, a: usize) -> bool {
        let mut p = part;
        while let Some(e) = self.edge_into[p] {
            if self.edges[e].actions.contains(&a) {
                return true;
            }
            p = self.edges[e].parent;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proximity_is_the_share_of_shared_nodes() {
        let m = |p, c, a: Vec<usize>| LocalModel::engineered(p, c, a, |_| Isometry3::identity());
        let base = m(6, 7, vec![5]);
        assert_eq!(base.proximity(&m(6, 7, vec![5])), 1.0);
        // {6, 7, q5} against {6, 7, q4, q5}: 3 of 4 nodes.
        assert_eq!(base.proximity(&m(6, 7, vec![4, 5])), 0.75);
        // {6, 7, q5} against {6, 7}: 2 of 3.
        assert!((base.proximity(&m(6, 7, vec![])) - 2.0 / 3.0).abs() < 1e-12);
        // A part index and an action index with the same number are different nodes.
        assert_eq!(m(0, 1, vec![]).proximity(&m(2, 3, vec![0, 1])), 0.0);
    }
}
