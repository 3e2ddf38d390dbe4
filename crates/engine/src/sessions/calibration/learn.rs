//! The learner behind a calibration session: `mantis-bodyschema`'s adaptive body schema,
//! set up from the camera's noise, started from the robot's engineered model or from
//! nothing, with what the session and its report read from it (edges, predictions,
//! control, diagnostics) in the session's terms.

use mantis_bodyschema::{
    AdaptConfig, AdaptStep, Adaptive, BodySchema, LearnConfig, LocalModel, RegressorKind, Sample,
};
use nalgebra::Isometry3;

use super::body::Body;
use super::options::{CalibrationOptions, StartModel};
use super::report::CalibrationDiagnostics;
use crate::error::EngineError;

/// The learner's noise floors: a noise-free camera still sees a simulated arm that sags a
/// little under its servos, and a zero σ would make every model invalid.
const MIN_SIGMA_POS_M: f64 = 0.003;
const MIN_SIGMA_ORIENT_DEG: f64 = 1.0;
/// When an edge is flagged: its mean position error on the test window beyond
/// `FLAG_POS_SIGMAS` σ (the thesis flags at 0.150 m for σ = 0.044 m) plus what the parent
/// marker's orientation noise swings a child `LEVER_M` away by (3σ), or its mean rotation
/// error beyond `FLAG_ORIENT_SIGMAS` σ (a relative rotation carries the noise of two
/// markers, and the mean of its angle is about 2.3 σ), at least `MIN_FLAG_ORIENT_DEG`.
const FLAG_POS_SIGMAS: f64 = 0.150 / 0.044;
const LEVER_M: f64 = 0.3;
const FLAG_ORIENT_SIGMAS: f64 = 6.0 * std::f64::consts::SQRT_2;
const MIN_FLAG_ORIENT_DEG: f64 = 3.0;

/// What one sample changed, as the session reports it.
#[derive(Default)]
pub(super) struct Pushed {
    pub valid: bool,
    /// Local models newly trained on this sample.
    pub models_sampled: u32,
    /// An earlier model came back from the history.
    pub recalled: bool,
    /// Why edges were flagged, in words.
    pub flagged: Vec<String>,
}

/// One edge of the current schema in the session's terms (part and action indices).
pub(super) struct EdgeView {
    pub parent: usize,
    pub child: usize,
    pub actions: Vec<usize>,
    pub quality: Option<f64>,
    pub engineered: bool,
    /// Not flagged on the latest sample.
    pub valid: bool,
    pub residual_m: Option<f64>,
    pub residual_deg: Option<f64>,
}

pub(super) struct Learner {
    adaptive: Adaptive,
    cfg: AdaptConfig,
    parts: Vec<String>,
    joints: Vec<String>,
    /// Every sample so far, for the diagnostics.
    samples: Vec<Sample>,
    last: Option<AdaptStep>,
}

fn config(opts: &CalibrationOptions) -> AdaptConfig {
    let sigma_pos_m = opts.noise_pos_m.max(MIN_SIGMA_POS_M);
    let sigma_orient_rad = opts.noise_orient_deg.max(MIN_SIGMA_ORIENT_DEG).to_radians();
    let learn = LearnConfig {
        sigma_pos_m,
        sigma_orient_rad,
        // Outliers on either part of a pair: twice the rate, and room to spare.
        max_outlier_fraction: (2.5 * opts.outliers).clamp(0.1, 0.6),
        ..LearnConfig::default()
    };
    AdaptConfig {
        learn,
        flag_pos_m: FLAG_POS_SIGMAS * sigma_pos_m + 3.0 * LEVER_M * sigma_orient_rad,
        flag_orient_rad: (FLAG_ORIENT_SIGMAS * sigma_orient_rad)
            .max(MIN_FLAG_ORIENT_DEG.to_radians()),
        ..AdaptConfig::default()
    }
}

/// The robot's engineered body schema: consecutive parts related by the nominal chain
/// through the joints between them.
fn engineered(body: &Body) -> Result<BodySchema, EngineError> {
    let n_actions = body.joints.len();
    let edges: Vec<LocalModel> = (1..body.parts.len())
        .map(|child| {
            let parent = child - 1;
            let actions = body.joints_between(parent, child);
            let chain = body.chain().clone();
            let parts = body.parts.clone();
            let between = actions.clone();
            LocalModel::engineered(parent, child, actions, move |q_sub: &[f64]| {
                // Joints outside the pair do not move one part relative to the other.
                let mut q = vec![0.0; chain.len()];
                for (&a, &v) in between.iter().zip(q_sub) {
                    q[a] = v;
                }
                let at = |k: usize| {
                    let p = &parts[k];
                    let base_from_link = if p.depth == 0 {
                        Isometry3::identity()
                    } else {
                        chain.fk_all(&q)[p.depth - 1]
                    };
                    base_from_link * p.link_from_marker
                };
                at(parent).inverse() * at(child)
            })
        })
        .collect();
    BodySchema::from_engineered(body.parts.len(), n_actions, 0, edges).map_err(|e| {
        EngineError::InvalidArgument {
            field: "calibration.start".into(),
            reason: format!("the engineered model is not a body schema: {e}"),
        }
    })
}

impl Learner {
    pub fn new(body: &Body, opts: &CalibrationOptions) -> Result<Learner, EngineError> {
        let mut cfg = config(opts);
        cfg.learn.root = Some(0);
        let initial = match opts.start {
            StartModel::Scratch => None,
            StartModel::Nominal => Some(engineered(body)?),
        };
        let adaptive = Adaptive::new(body.parts.len(), body.joints.len(), initial, cfg.clone())
            .map_err(|e| EngineError::InvalidArgument {
                field: "calibration".into(),
                reason: e.to_string(),
            })?;
        Ok(Learner {
            adaptive,
            cfg,
            parts: body.part_names(),
            joints: body.joints.clone(),
            samples: Vec::new(),
            last: None,
        })
    }

    pub fn push(&mut self, sample: Sample) -> Result<Pushed, String> {
        self.samples.push(sample.clone());
        let step = self.adaptive.push(sample).map_err(|e| e.to_string())?;
        let name = |k: usize| self.parts.get(k).cloned().unwrap_or_default();
        let flagged = step
            .flagged
            .iter()
            .map(|f| {
                let through = f.parent_inferred_from.map_or(String::new(), |from| {
                    format!(
                        " ({} unseen, its pose inferred from {} and the model between them)",
                        name(f.parent),
                        name(from)
                    )
                });
                format!(
                    "{} -> {} flagged ({:?}){through}: mean error {:.1} mm / {:.1}° on {} test samples, bounds {:.1} mm / {:.1}°",
                    name(f.parent),
                    name(f.child),
                    f.reason,
                    f.mean_pos_error_m * 1e3,
                    f.mean_orient_error_rad.to_degrees(),
                    f.n_test,
                    self.cfg.flag_pos_m * 1e3,
                    self.cfg.flag_orient_rad.to_degrees()
                )
            })
            .collect();
        let pushed = Pushed {
            valid: step.valid,
            models_sampled: step.replacements.iter().filter(|r| !r.from_history).count() as u32
                + u32::from(step.learned_from_scratch),
            recalled: step.replacements.iter().any(|r| r.from_history),
            flagged,
        };
        self.last = Some(step);
        Ok(pushed)
    }

    pub fn valid(&self) -> bool {
        self.last.as_ref().is_some_and(|s| s.valid)
    }

    /// `root_from_part` as the schema predicts it for `action`.
    pub fn predict(&self, action: &[f64], part: usize) -> Option<Isometry3<f64>> {
        self.adaptive.schema()?.predict(action, part).ok()
    }

    pub fn edges(&self) -> Vec<EdgeView> {
        let Some(schema) = self.adaptive.schema() else {
            return Vec::new();
        };
        let flagged: Vec<(usize, usize)> = match &self.last {
            Some(s) if !s.valid => s.flagged.iter().map(|f| (f.parent, f.child)).collect(),
            _ => Vec::new(),
        };
        schema
            .edges()
            .iter()
            .map(|m| {
                let q = m.quality();
                EdgeView {
                    parent: m.parent(),
                    child: m.child(),
                    actions: m.actions().to_vec(),
                    quality: q.map(|q| q.quality),
                    engineered: m.regressor().kind() == RegressorKind::Engineered,
                    valid: !flagged.contains(&(m.parent(), m.child())),
                    residual_m: q.map(|q| q.rms_pos_m),
                    residual_deg: q.map(|q| q.rms_orient_rad.to_degrees()),
                }
            })
            .collect()
    }

    /// The body schema as it stands (for the control loop).
    pub fn schema(&self) -> Option<&BodySchema> {
        self.adaptive.schema()
    }

    /// What the data leave unconstrained, in words.
    pub fn diagnostics(&self, parts: &[String]) -> CalibrationDiagnostics {
        let recent = self.cfg.train_window.min(self.samples.len());
        let window = &self.samples[self.samples.len() - recent..];
        let d = mantis_bodyschema::diagnose(self.adaptive.schema(), window, &self.cfg.learn);
        let name = |k: usize| parts.get(k).cloned().unwrap_or_else(|| k.to_string());
        let joint = |k: usize| self.joints.get(k).cloned().unwrap_or_else(|| k.to_string());
        let mut out = CalibrationDiagnostics::default();
        if let Some(e) = &d.input_error {
            out.notes
                .push(format!("the samples could not be read: {e}"));
        }
        for u in &d.under_constrained {
            out.under_constrained.push(match u {
                mantis_bodyschema::UnderConstrained::TooFewSamples {
                    parent,
                    child,
                    n_samples,
                    needed,
                    ..
                } => format!(
                    "{} -> {}: {n_samples} samples with both seen, {needed} needed",
                    name(*parent),
                    name(*child)
                ),
                mantis_bodyschema::UnderConstrained::DegenerateSpread {
                    parent,
                    child,
                    action,
                    std_rad,
                    ..
                } => format!(
                    "{} -> {}: {} hardly varied (σ {:.3} rad)",
                    name(*parent),
                    name(*child),
                    joint(*action),
                    std_rad
                ),
            });
        }
        for p in &d.observed_but_not_in_schema {
            out.notes
                .push(format!("{} is observed but not in the schema", name(*p)));
        }
        for e in &d.edges {
            if e.n_beyond_bound > 0 {
                out.notes.push(format!(
                    "{} -> {}: {} of the last {} samples beyond 3σ (rms {:.1} σ in position)",
                    name(e.parent),
                    name(e.child),
                    e.n_beyond_bound,
                    e.n_samples,
                    e.rms_pos_sigma
                ));
            }
        }
        if self.adaptive.schema().is_none() {
            out.notes.push(format!(
                "no spanning tree of the observed parts yet after {} samples",
                self.samples.len()
            ));
        }
        out
    }
}
