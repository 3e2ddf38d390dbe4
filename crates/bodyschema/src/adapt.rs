//! Life-long adaptation (sec. 3.3): every local model of the current schema is tested on a
//! sliding window of recent samples; an edge whose errors leave the 3σ ellipse is flagged and
//! replaced, first by recalling a model from the history of models that were once in the tree
//! (assumption 3: what was useful before is likely useful again), and, once no valid tree has
//! existed for `patience_steps` steps, by training new models on the samples recorded since
//! the edge was flagged, tried in order of structural proximity d_DBN to the flagged model.
//! Starting from no schema, it learns one from scratch (Algorithm 1) on the training window.
//!
//! Replacements keep the flagged edge's parent and child; only the models on its edges (and
//! the actions they read) change. While no edge is flagged the schema keeps learning: on a
//! schedule, Algorithm 1 is re-run on the samples the schema rests on (those since it was last
//! changed) and the learned edges are refitted on them; the better of the two by total
//! quality is installed, so the structure converges within tens of samples and the models
//! keep improving with every sample (sec. 3.4.1). Engineered edges are never refined away:
//! with any engineered edge in the tree only the learned edges are refitted.
//!
//! A part the camera stops seeing (a jammed joint can leave a link's marker behind another
//! link for good: not once in the test window) would leave both of its edges without test
//! samples, and a fault beyond it would go unnoticed while the prediction of everything
//! after it is wrong. Such an edge is judged through the hidden part instead: the part's pose is inferred from its parent's
//! observation and the model of the edge into it (assumption: one fault at a time), so the
//! edge's test is the test of the two-edge path around the hidden part. A flagged path is
//! repaired on either of its edges (the hidden pose inferred from the other side for the
//! edge into it), the candidates of both in one order of structural proximity.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::config::AdaptConfig;
use crate::error::LearnError;
use crate::learn::{fit_local, learn, pair_data, subsets};
use crate::model::{BodySchema, EdgeReport, LocalModel, Regressor};
use crate::pose::pose_errors;
use crate::sample::{Sample, Shape, check_sample};

/// Which bound a flagged edge's errors broke.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlagReason {
    /// Mean position error above 3σ_pos.
    Position,
    /// Mean orientation error above 3σ_orient.
    Orientation,
    /// Neither alone, but together outside the 3σ ellipse.
    Combined,
}

/// An edge whose model no longer explains the test window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlaggedEdge {
    pub edge: usize,
    pub parent: usize,
    pub child: usize,
    pub actions: Vec<usize>,
    /// Mean errors over the test samples kept after trimming the worst (outlier allowance).
    pub mean_pos_error_m: f64,
    pub mean_orient_error_rad: f64,
    /// Test samples in which both parts were seen.
    pub n_test: usize,
    pub reason: FlagReason,
    /// Set when `parent` was hidden in the test window: the part whose observation, carried
    /// through the model of the edge into `parent`, stood in for it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent_inferred_from: Option<usize>,
}

/// A model that took a flagged edge's place.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Replacement {
    pub edge: usize,
    pub parent: usize,
    pub child: usize,
    pub actions: Vec<usize>,
    /// Recalled from the history rather than newly trained.
    pub from_history: bool,
    /// New models trained for this edge since it was flagged, this one included (0 for a
    /// recall).
    pub models_sampled: usize,
}

/// What one new sample changed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptStep {
    /// Samples pushed so far, this one included.
    pub step: usize,
    /// Whether a schema exists and none of its edges is flagged after the replacements.
    pub valid: bool,
    /// Edges flagged on this step (before replacement).
    pub flagged: Vec<FlaggedEdge>,
    pub replacements: Vec<Replacement>,
    /// Consecutive steps, this one included, without a valid tree.
    pub invalid_steps: usize,
    /// A schema was learned from scratch on this step.
    pub learned_from_scratch: bool,
    /// The valid schema was refined on this step (refitted or re-learned on more samples).
    #[serde(default)]
    pub refined: bool,
}

/// Where a model in the history came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// Part of the initial schema.
    Initial,
    /// Learned from scratch (Algorithm 1).
    Learned,
    /// Trained as a replacement.
    Replacement,
}

/// A model that was part of the schema at some time.
#[derive(Clone, Debug)]
pub struct HistoryEntry {
    pub model: LocalModel,
    pub origin: Origin,
    /// The step at which it entered the schema.
    pub added_at_step: usize,
}

impl HistoryEntry {
    pub fn report(&self) -> HistoryReport {
        HistoryReport {
            edge: self.model.report(),
            origin: self.origin,
            added_at_step: self.added_at_step,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryReport {
    pub edge: EdgeReport,
    pub origin: Origin,
    pub added_at_step: usize,
}

/// History id of an edge whose model is not remembered yet.
const UNASSIGNED: usize = usize::MAX;

/// Per edge of the current schema: since when it is flagged and how many models were tried.
#[derive(Clone, Debug, Default)]
struct EdgeState {
    /// History index of the model on this edge.
    history_id: usize,
    /// Step at which the edge was first flagged in its current invalid spell.
    flagged_since: Option<usize>,
    models_sampled: usize,
    /// First step whose sample this edge's model is judged on: a model placed for a change
    /// is not blamed for the samples from before it (0: the whole test window).
    judged_from: usize,
}

/// A body schema kept valid over a life of samples.
#[derive(Clone, Debug)]
pub struct Adaptive {
    cfg: AdaptConfig,
    shape: Shape,
    schema: Option<BodySchema>,
    edge_state: Vec<EdgeState>,
    recent: VecDeque<Sample>,
    history: Vec<HistoryEntry>,
    invalid_steps: usize,
    step: usize,
    /// Samples pushed before the first one the current schema rests on.
    rests_since: usize,
    /// Step of the last refinement.
    refined_at: usize,
    /// Samples the schema's learned edges were last learned or refined on together.
    learned_on: usize,
}

/// Errors of a model on a set of samples, trimmed and compared with the flag bounds.
struct Judgement {
    mean_pos_m: f64,
    mean_orient_rad: f64,
    /// Mean of `(e_p / flag_pos)² + (e_o / flag_orient)²`: above 1 = flagged.
    score: f64,
    n: usize,
}

/// How edge `e`'s parent would be inferred if hidden: through the edge into it.
fn fill_parent(schema: &BodySchema, e: usize) -> Option<Fill> {
    let hidden = schema.edges()[e].parent();
    let into = schema.edge_into(hidden)?;
    Some(Fill {
        hidden,
        via: schema.edges()[into].clone(),
    })
}

/// A hidden part's pose, inferred where the camera did not see it from a neighbour that was
/// seen and the model of the edge between them.
#[derive(Clone, Debug)]
struct Fill {
    hidden: usize,
    /// An edge into or out of `hidden`.
    via: LocalModel,
}

impl Fill {
    fn apply(&self, samples: &[Sample]) -> Vec<Sample> {
        samples
            .iter()
            .map(|s| {
                let mut s = s.clone();
                if s.observed.get(self.hidden).is_some_and(Option::is_none) {
                    let inferred = if self.via.child() == self.hidden {
                        let parent = s.observed.get(self.via.parent()).copied().flatten();
                        parent.zip(self.via.predict(&s.action)).map(|(p, e)| p * e)
                    } else {
                        let child = s.observed.get(self.via.child()).copied().flatten();
                        child
                            .zip(self.via.predict(&s.action))
                            .map(|(c, e)| c * e.inverse())
                    };
                    s.observed[self.hidden] = inferred;
                }
                s
            })
            .collect()
    }
}

impl Adaptive {
    /// An adaptive schema for a robot with `n_parts` parts and `n_actions` action signals,
    /// starting from `initial` (e.g. an engineered schema) or from nothing.
    pub fn new(
        n_parts: usize,
        n_actions: usize,
        initial: Option<BodySchema>,
        cfg: AdaptConfig,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        if let Some(s) = &initial
            && (s.n_parts() != n_parts || s.n_actions() != n_actions)
        {
            return Err(LearnError::SchemaShape {
                n_parts,
                n_actions,
                schema_parts: s.n_parts(),
                schema_actions: s.n_actions(),
            });
        }
        let mut me = Self {
            cfg,
            shape: Shape { n_actions, n_parts },
            schema: None,
            edge_state: Vec::new(),
            recent: VecDeque::new(),
            history: Vec::new(),
            invalid_steps: 0,
            step: 0,
            rests_since: 0,
            refined_at: 0,
            learned_on: 0,
        };
        if let Some(s) = initial {
            me.install(s, Origin::Initial);
        }
        Ok(me)
    }

    fn install(&mut self, schema: BodySchema, origin: Origin) {
        self.edge_state = schema
            .edges()
            .iter()
            .map(|m| EdgeState {
                history_id: self.remember(m.clone(), origin),
                ..EdgeState::default()
            })
            .collect();
        self.schema = Some(schema);
    }

    fn remember(&mut self, model: LocalModel, origin: Origin) -> usize {
        if self.history.len() >= self.cfg.history_limit {
            // Forget the oldest model that is not on an edge now.
            let in_use: Vec<usize> = self.edge_state.iter().map(|e| e.history_id).collect();
            if let Some(i) = (0..self.history.len()).find(|i| !in_use.contains(i)) {
                self.history.remove(i);
                for e in &mut self.edge_state {
                    if e.history_id > i && e.history_id != UNASSIGNED {
                        e.history_id -= 1;
                    }
                }
            }
        }
        self.history.push(HistoryEntry {
            model,
            origin,
            added_at_step: self.step,
        });
        self.history.len() - 1
    }

    pub fn schema(&self) -> Option<&BodySchema> {
        self.schema.as_ref()
    }

    /// Every model that was part of the schema, oldest first (at most `history_limit`).
    pub fn history(&self) -> &[HistoryEntry] {
        &self.history
    }

    /// Samples pushed so far.
    pub fn steps(&self) -> usize {
        self.step
    }

    fn window(&self, len: usize) -> Vec<Sample> {
        let skip = self.recent.len().saturating_sub(len);
        self.recent.iter().skip(skip).cloned().collect()
    }

    /// The most recent `len` samples, with `fill`'s hidden part inferred where it was not seen.
    fn view(&self, len: usize, fill: Option<&Fill>) -> Vec<Sample> {
        let window = self.window(len);
        match fill {
            Some(f) => f.apply(&window),
            None => window,
        }
    }

    /// The part of the test window edge `e`'s model is judged on.
    fn own_window<'a>(&self, e: usize, test: &'a [Sample]) -> &'a [Sample] {
        let since = self.edge_state[e].judged_from;
        if since > 0 {
            let len = (self.step + 1).saturating_sub(since).min(test.len());
            &test[test.len() - len..]
        } else {
            test
        }
    }

    fn judge(&self, model: &LocalModel, samples: &[Sample]) -> Option<Judgement> {
        let mut errs: Vec<(f64, f64, f64)> = samples
            .iter()
            .filter_map(|s| {
                let z = s.relative(model.parent(), model.child())?;
                let pred = model.predict(&s.action);
                let (ep, eo) = pred.map_or((f64::INFINITY, f64::INFINITY), |p| pose_errors(&p, &z));
                let d =
                    (ep / self.cfg.flag_pos_m).powi(2) + (eo / self.cfg.flag_orient_rad).powi(2);
                Some((d, ep, eo))
            })
            .collect();
        let n = errs.len();
        if n < self.cfg.min_test_samples {
            return None;
        }
        // The worst samples up to the outlier allowance do not count.
        errs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let kept = n - (self.cfg.learn.max_outlier_fraction * n as f64).floor() as usize;
        let kept = kept.max(1);
        let m = kept as f64;
        Some(Judgement {
            score: errs[..kept].iter().map(|e| e.0.min(1e6)).sum::<f64>() / m,
            mean_pos_m: errs[..kept].iter().map(|e| e.1).sum::<f64>() / m,
            mean_orient_rad: errs[..kept].iter().map(|e| e.2).sum::<f64>() / m,
            n,
        })
    }

    /// Adds one sample: tests the schema's edges on the test window, replaces flagged ones
    /// (recall first; new models after `patience_steps` invalid steps), or learns a schema
    /// from scratch if there is none.
    pub fn push(&mut self, sample: Sample) -> Result<AdaptStep, LearnError> {
        check_sample(self.step, &sample, self.shape)?;
        self.step += 1;
        self.recent.push_back(sample);
        let keep = self
            .cfg
            .train_window
            .max(self.cfg.test_window)
            .max(self.cfg.refine_window);
        while self.recent.len() > keep {
            self.recent.pop_front();
        }
        let mut result = AdaptStep {
            step: self.step,
            valid: false,
            flagged: Vec::new(),
            replacements: Vec::new(),
            invalid_steps: 0,
            learned_from_scratch: false,
            refined: false,
        };

        if self.schema.is_none() {
            let train = self.window(self.cfg.train_window);
            if train.len() >= self.cfg.learn.min_samples_for(1)
                && let Ok(s) = learn(&train, &self.cfg.learn)
            {
                self.install(s, Origin::Learned);
                self.rests_since = self.step - train.len();
                self.refined_at = self.step;
                self.learned_on = train.len();
                result.learned_from_scratch = true;
            }
        }
        let Some(schema) = self.schema.as_ref() else {
            self.invalid_steps += 1;
            result.invalid_steps = self.invalid_steps;
            return Ok(result);
        };

        let test = self.window(self.cfg.test_window);
        let mut flagged = Vec::new();
        // Per edge judged through its hidden parent: how that parent's pose was inferred, and
        // the test window with it.
        let mut fills: Vec<Option<(Fill, Vec<Sample>)>> = vec![None; schema.edges().len()];
        for (e, m) in schema.edges().iter().enumerate() {
            let mut judged = self.judge(m, self.own_window(e, &test));
            let mut inferred_from = None;
            // Only a part gone from the whole window: one seen now and then is judged directly
            // a few samples later, and a young model would stand in for it badly.
            if judged.is_none()
                && let Some(fill) = fill_parent(schema, e)
                && self
                    .own_window(e, &test)
                    .iter()
                    .all(|s| s.observed.get(fill.hidden).is_some_and(Option::is_none))
            {
                let filled = fill.apply(&test);
                judged = self.judge(m, self.own_window(e, &filled));
                if judged.is_some() {
                    inferred_from = Some(fill.via.parent());
                    fills[e] = Some((fill, filled));
                }
            }
            if let Some(j) = judged {
                let bound = if self.edge_state[e].flagged_since.is_some() {
                    self.cfg.release_score
                } else {
                    1.0
                };
                if j.score > bound {
                    let reason = if j.mean_pos_m > self.cfg.flag_pos_m {
                        FlagReason::Position
                    } else if j.mean_orient_rad > self.cfg.flag_orient_rad {
                        FlagReason::Orientation
                    } else {
                        FlagReason::Combined
                    };
                    flagged.push(FlaggedEdge {
                        edge: e,
                        parent: m.parent(),
                        child: m.child(),
                        actions: m.actions().to_vec(),
                        mean_pos_error_m: j.mean_pos_m,
                        mean_orient_error_rad: j.mean_orient_rad,
                        n_test: j.n,
                        reason,
                        parent_inferred_from: inferred_from,
                    });
                }
            }
        }
        for f in &flagged {
            if self.edge_state[f.edge].flagged_since.is_none() {
                self.edge_state[f.edge].flagged_since = Some(self.step);
            }
        }
        // An edge not flagged yet whose model fails on the most recent samples while a model
        // in the history explains them is switched at once: the test window still holds the
        // samples from before a change (a joint freed again), so the flag itself would come
        // only once most of the window shows the change.
        for (e, fill) in fills.iter().enumerate() {
            if flagged.iter().any(|f: &FlaggedEdge| f.edge == e) {
                continue;
            }
            let window = fill.as_ref().map_or(&test[..], |(_, filled)| &filled[..]);
            if let Some(r) = self.early_recall(e, window) {
                result.replacements.push(r);
            }
        }
        let patience_over = self.invalid_steps + 1 >= self.cfg.patience_steps;
        let mut still_invalid = 0;
        for f in &flagged {
            let fill = fills[f.edge].take().map(|(fill, _)| fill);
            match self.replace(f, fill.as_ref(), patience_over) {
                Some(r) => result.replacements.push(r),
                None => still_invalid += 1,
            }
        }
        // Edges not flagged now are settled.
        for (e, st) in self.edge_state.iter_mut().enumerate() {
            if !flagged.iter().any(|f| f.edge == e) {
                st.flagged_since = None;
                st.models_sampled = 0;
            }
        }
        result.flagged = flagged;
        result.valid = still_invalid == 0;
        self.invalid_steps = if result.valid {
            0
        } else {
            self.invalid_steps + 1
        };
        result.invalid_steps = self.invalid_steps;
        if result.valid
            && result.flagged.is_empty()
            && result.replacements.is_empty()
            && !result.learned_from_scratch
        {
            result.refined = self.refine();
        }
        Ok(result)
    }

    /// Refines the valid schema on the samples it rests on (see the module docs); true if a
    /// refined schema was installed.
    fn refine(&mut self) -> bool {
        let n = self.step - self.rests_since;
        // After a replacement the schema rests on few samples; its other edges were learned
        // on more, so refinement waits until a training window has been recorded.
        if self.cfg.refine_window == 0 || n < 2 || n < self.learned_on.min(self.cfg.train_window) {
            return false;
        }
        if n > self.cfg.refine_dense_until && self.step - self.refined_at < self.cfg.refine_interval
        {
            return false;
        }
        self.refined_at = self.step;
        let Some(current) = self.schema.as_ref() else {
            return false;
        };
        let data = self.window(n.min(self.cfg.refine_window));
        let engineered = |m: &LocalModel| matches!(m.regressor(), Regressor::Engineered(_));
        let any_engineered = current.edges().iter().any(engineered);
        if current.edges().iter().all(engineered) {
            return false;
        }
        // The learned edges refitted on the same actions.
        let mut refits = Vec::with_capacity(current.edges().len());
        let mut refits_valid = true;
        for m in current.edges() {
            let pd = pair_data(&data, m.parent(), m.child(), &self.cfg.learn);
            // A model is only refitted on at least the samples it was trained on.
            if engineered(m) || m.quality().is_some_and(|q| q.n_samples > pd.rows.len()) {
                refits.push(m.clone());
                continue;
            }
            match fit_local(&data, &pd, m.actions(), &self.cfg.learn) {
                Some(c) if c.model.quality().is_some_and(|q| q.valid) => refits.push(c.model),
                _ => {
                    refits_valid = false;
                    refits.push(m.clone());
                }
            }
        }
        let total = |edges: &[LocalModel]| -> f64 {
            edges
                .iter()
                .map(|m| m.quality().map_or(0.0, |q| q.quality))
                .sum()
        };
        // Algorithm 1 again, on no fewer samples than the schema was learned on; a result
        // that leaves out a part of the schema (not seen in these samples) is not taken.
        let relearned = if any_engineered || data.len() < self.learned_on {
            None
        } else {
            let cfg = crate::config::LearnConfig {
                root: Some(current.root()),
                ..self.cfg.learn.clone()
            };
            learn(&data, &cfg)
                .ok()
                .filter(|s| current.parts().iter().all(|p| s.contains(*p)))
        };
        let chosen = match relearned {
            Some(s)
                if !refits_valid
                    || s.parts() != current.parts()
                    || total(s.edges()) > total(&refits) =>
            {
                s
            }
            _ if refits_valid => {
                let mut s = current.clone();
                for (e, m) in refits.into_iter().enumerate() {
                    s.replace_edge(e, m);
                }
                s
            }
            _ => return false,
        };
        self.learned_on = self.learned_on.max(data.len());
        self.install_refined(chosen);
        true
    }

    /// Installs a refined schema: an edge with the parent, child and actions of a current one
    /// updates that model's history entry, any other is remembered as newly learned.
    fn install_refined(&mut self, schema: BodySchema) {
        let Some(old) = self.schema.take() else {
            return;
        };
        let mut states = Vec::with_capacity(schema.edges().len());
        for m in schema.edges() {
            let same = old.edges().iter().position(|o| {
                o.parent() == m.parent() && o.child() == m.child() && o.actions() == m.actions()
            });
            let history_id = match same {
                Some(e) => {
                    let id = self.edge_state[e].history_id;
                    self.history[id].model = m.clone();
                    id
                }
                None => UNASSIGNED,
            };
            states.push(EdgeState {
                history_id,
                ..EdgeState::default()
            });
        }
        // Kept models are protected from being forgotten while the new ones are remembered.
        self.edge_state = states;
        for (e, m) in schema.edges().iter().enumerate() {
            if self.edge_state[e].history_id == UNASSIGNED {
                let id = self.remember(m.clone(), Origin::Learned);
                self.edge_state[e].history_id = id;
            }
        }
        self.schema = Some(schema);
    }

    /// The model of the history for `parent → child` (not the one now on edge `e`) that fits
    /// `samples` best, if its score is within `bound`.
    fn best_in_history(
        &self,
        e: usize,
        parent: usize,
        child: usize,
        samples: &[Sample],
        bound: f64,
    ) -> Option<usize> {
        let current_id = self.edge_state[e].history_id;
        let mut best: Option<(f64, usize)> = None;
        for (id, h) in self.history.iter().enumerate() {
            if id == current_id || h.model.parent() != parent || h.model.child() != child {
                continue;
            }
            if let Some(j) = self.judge(&h.model, samples)
                && j.score <= bound
                && best.is_none_or(|(s, _)| j.score < s)
            {
                best = Some((j.score, id));
            }
        }
        best.map(|(_, id)| id)
    }

    /// Recalls a model for edge `e` from the history if the current one fails on the last
    /// `min_test_samples` samples that saw both parts and the recalled one fits them well
    /// (within `release_score`).
    fn early_recall(&mut self, e: usize, test: &[Sample]) -> Option<Replacement> {
        let m = self.schema.as_ref()?.edges()[e].clone();
        let (parent, child) = (m.parent(), m.child());
        let mut recent: Vec<Sample> = test
            .iter()
            .rev()
            .filter(|s| s.relative(parent, child).is_some())
            .take(self.cfg.min_test_samples)
            .cloned()
            .collect();
        recent.reverse();
        if self.judge(&m, &recent)?.score <= 1.0 {
            return None;
        }
        let id = self.best_in_history(e, parent, child, &recent, self.cfg.release_score)?;
        let model = self.history[id].model.clone();
        let actions = model.actions().to_vec();
        // The schema rests on the samples that showed the change.
        self.edge_state[e].flagged_since =
            Some((self.step + 1).saturating_sub(self.cfg.min_test_samples));
        self.set_edge(e, model, id);
        Some(Replacement {
            edge: e,
            parent,
            child,
            actions,
            from_history: true,
            models_sampled: 0,
        })
    }

    /// Tries to replace a flagged edge; `Some` if a valid model took its place. An edge judged
    /// through its hidden parent (`fill`) stands for the path around that part: the edge into
    /// the hidden part is a replacement site too, its child then inferred from the other side.
    fn replace(
        &mut self,
        f: &FlaggedEdge,
        fill: Option<&Fill>,
        patience_over: bool,
    ) -> Option<Replacement> {
        let mut sites = vec![(f.clone(), fill.cloned())];
        if let (Some(fill), Some(schema)) = (fill, self.schema.as_ref())
            && let Some(into) = schema.edge_into(fill.hidden)
        {
            let m = &schema.edges()[into];
            sites.push((
                FlaggedEdge {
                    edge: into,
                    parent: m.parent(),
                    child: m.child(),
                    actions: m.actions().to_vec(),
                    parent_inferred_from: None,
                    ..f.clone()
                },
                Some(Fill {
                    hidden: fill.hidden,
                    via: schema.edges()[f.edge].clone(),
                }),
            ));
        }
        // Every site is judged and trained on the samples since the flag.
        let since = self.edge_state[f.edge].flagged_since;
        for (site, _) in &sites[1..] {
            self.edge_state[site.edge].flagged_since = since;
        }
        let replaced = sites
            .iter()
            .find_map(|(site, fill)| self.recall(site, fill.as_ref()))
            .or_else(|| patience_over.then(|| self.train(f.edge, &sites)).flatten());
        for (site, _) in &sites[1..] {
            if replaced.as_ref().is_none_or(|r| r.edge != site.edge) {
                self.edge_state[site.edge].flagged_since = None;
            }
        }
        replaced
    }

    /// Recalls a model of the history for a flagged edge, judged on the samples since the edge
    /// was flagged in which both its parts were seen (at least `min_test_samples` of them,
    /// within the test window), since the older part of the test window shows the body
    /// before the change.
    fn recall(&mut self, f: &FlaggedEdge, fill: Option<&Fill>) -> Option<Replacement> {
        let since = self.edge_state[f.edge].flagged_since.unwrap_or(self.step);
        let since_len = self.step + 1 - since;
        let seen = |s: &Sample| s.relative(f.parent, f.child).is_some();
        let test = self.view(self.cfg.test_window, fill);
        let seen_since = test
            .iter()
            .rev()
            .take(since_len)
            .filter(|s| seen(s))
            .count();
        let use_len = seen_since.max(self.cfg.min_test_samples);
        let mut recent: Vec<Sample> = test
            .iter()
            .rev()
            .filter(|s| seen(s))
            .take(use_len)
            .cloned()
            .collect();
        recent.reverse();
        let id = self.best_in_history(f.edge, f.parent, f.child, &recent, 1.0)?;
        let model = self.history[id].model.clone();
        let actions = model.actions().to_vec();
        self.set_edge(f.edge, model, id);
        Some(Replacement {
            edge: f.edge,
            parent: f.parent,
            child: f.child,
            actions,
            from_history: true,
            models_sampled: 0,
        })
    }

    /// New models for the flagged `sites` (one edge, or the two around a hidden part), trained
    /// on what was recorded since the flag and tried in order of structural proximity d_DBN
    /// to the model they replace, the simpler first among equals; the first valid one is
    /// installed. The count of models tried is kept on edge `counted`.
    fn train(
        &mut self,
        counted: usize,
        sites: &[(FlaggedEdge, Option<Fill>)],
    ) -> Option<Replacement> {
        struct Site {
            train: Vec<Sample>,
            data: crate::learn::PairData,
            test: Vec<Sample>,
        }
        let schema = self.schema.as_ref()?;
        let mut prepared = Vec::with_capacity(sites.len());
        let mut candidates: Vec<(f64, usize, Vec<usize>)> = Vec::new();
        for (i, (f, fill)) in sites.iter().enumerate() {
            let since = self.edge_state[f.edge].flagged_since.unwrap_or(self.step);
            let train_len = (self.step + 1 - since).min(self.cfg.train_window);
            let train = self.view(train_len, fill.as_ref());
            let data = pair_data(&train, f.parent, f.child, &self.cfg.learn);
            let test = self.view(self.cfg.test_window, fill.as_ref());
            prepared.push(Site { train, data, test });
            let flagged_model = &schema.edges()[f.edge];
            candidates.extend(
                (0..=self.cfg.learn.max_complexity)
                    .flat_map(|k| subsets(self.shape.n_actions, k))
                    .map(|subset| {
                        let probe =
                            LocalModel::engineered(f.parent, f.child, subset.clone(), |_| {
                                nalgebra::Isometry3::identity()
                            });
                        (probe.proximity(flagged_model), i, subset)
                    }),
            );
        }
        // Closest first; among equals, the simpler model, then the flagged edge's own site.
        candidates.sort_by(|a, b| {
            b.0.total_cmp(&a.0)
                .then(a.2.len().cmp(&b.2.len()))
                .then(a.1.cmp(&b.1))
        });
        let mut tried = 0;
        for (_, i, subset) in candidates {
            if tried >= self.cfg.max_models_per_step {
                break;
            }
            let (f, site) = (&sites[i].0, &prepared[i]);
            let Some(c) = fit_local(&site.train, &site.data, &subset, &self.cfg.learn) else {
                continue;
            };
            tried += 1;
            self.edge_state[counted].models_sampled += 1;
            let ok = self
                .judge(&c.model, &site.test)
                .is_some_and(|j| j.score <= 1.0)
                && c.model.quality().is_some_and(|q| q.valid);
            if ok {
                let id = self.remember(c.model.clone(), Origin::Replacement);
                let sampled = self.edge_state[counted].models_sampled;
                self.set_edge(f.edge, c.model, id);
                return Some(Replacement {
                    edge: f.edge,
                    parent: f.parent,
                    child: f.child,
                    actions: subset,
                    from_history: false,
                    models_sampled: sampled,
                });
            }
        }
        None
    }

    fn set_edge(&mut self, edge: usize, model: LocalModel, history_id: usize) {
        if let Some(s) = self.schema.as_mut() {
            s.replace_edge(edge, model);
        }
        // The schema now rests on what was recorded since the edge was flagged.
        let since = self.edge_state[edge].flagged_since.unwrap_or(self.step);
        self.rests_since = self.rests_since.max(since.saturating_sub(1));
        self.refined_at = self.step;
        let st = &mut self.edge_state[edge];
        st.judged_from = since.max(1);
        st.history_id = history_id;
        st.flagged_since = None;
        st.models_sampled = 0;
    }
}
