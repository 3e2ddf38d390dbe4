//! What calibration tools rarely say: which parts were never seen, which local models the data
//! do not constrain (too few samples, or an action that hardly varied), and how far each edge's
//! residuals are from the noise the learner assumes.

use nalgebra::SymmetricEigen;
use serde::{Deserialize, Serialize};

use crate::config::LearnConfig;
use crate::gp::design;
use crate::learn::{observation_counts, pair_data};
use crate::model::BodySchema;
use crate::pose::pose_errors;
use crate::sample::{Sample, check_samples};

/// How often a part was seen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartDiagnostics {
    pub part: usize,
    pub n_observed: usize,
    /// Share of the samples in which it was seen.
    pub visibility: f64,
}

/// How an action signal was explored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionCoverage {
    pub action: usize,
    pub min_rad: f64,
    pub max_rad: f64,
    pub std_rad: f64,
}

/// Why a model's data do not pin it down.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum UnderConstrained {
    /// Fewer samples with both parts seen than the model's complexity needs.
    TooFewSamples {
        edge: usize,
        parent: usize,
        child: usize,
        n_samples: usize,
        needed: usize,
    },
    /// The actions hardly varied where both parts were seen: the smallest eigenvalue of the
    /// regressor's normalised Gram matrix is tiny (`action` is the least varied one).
    DegenerateSpread {
        edge: usize,
        parent: usize,
        child: usize,
        action: usize,
        std_rad: f64,
        min_eigenvalue: f64,
    },
}

/// One edge's held-in residuals on the given samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EdgeResiduals {
    pub edge: usize,
    pub parent: usize,
    pub child: usize,
    pub actions: Vec<usize>,
    pub n_samples: usize,
    pub rms_pos_m: f64,
    pub rms_orient_rad: f64,
    /// The same in units of the relative pose's expected noise per axis (≈ 1 when the model
    /// fits as well as the noise allows).
    pub rms_pos_sigma: f64,
    pub rms_orient_sigma: f64,
    /// Samples beyond `valid_sigma` (3σ) per axis on average: outliers, or a model that
    /// no longer fits.
    pub n_beyond_bound: usize,
}

/// Everything [`diagnose`] found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Diagnostics {
    pub n_samples: usize,
    /// The samples could not be read (wrong lengths, non-finite values): why.
    pub input_error: Option<String>,
    pub parts: Vec<PartDiagnostics>,
    pub unobserved_parts: Vec<usize>,
    /// Parts seen in fewer samples than even a rigid model needs.
    pub rarely_observed_parts: Vec<usize>,
    pub actions: Vec<ActionCoverage>,
    /// Edges of the schema (if one was given) with their residuals on the samples.
    pub edges: Vec<EdgeResiduals>,
    pub under_constrained: Vec<UnderConstrained>,
    /// Parts the schema leaves out although the samples observe them.
    pub observed_but_not_in_schema: Vec<usize>,
}

/// Diagnoses samples, and a schema against them if one is given. Never fails: unreadable
/// samples are reported in `input_error`.
pub fn diagnose(schema: Option<&BodySchema>, samples: &[Sample], cfg: &LearnConfig) -> Diagnostics {
    let mut d = Diagnostics {
        n_samples: samples.len(),
        ..Diagnostics::default()
    };
    let shape = match check_samples(samples).and_then(|s| cfg.validate().map(|()| s)) {
        Ok(s) => s,
        Err(e) => {
            d.input_error = Some(e.to_string());
            return d;
        }
    };
    let counts = observation_counts(samples, shape.n_parts);
    for (part, &n) in counts.iter().enumerate() {
        d.parts.push(PartDiagnostics {
            part,
            n_observed: n,
            visibility: n as f64 / samples.len() as f64,
        });
        if n == 0 {
            d.unobserved_parts.push(part);
        } else if n < cfg.min_samples_for(0) {
            d.rarely_observed_parts.push(part);
        }
    }
    for a in 0..shape.n_actions {
        let v: Vec<f64> = samples.iter().map(|s| s.action[a]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        d.actions.push(ActionCoverage {
            action: a,
            min_rad: v.iter().copied().fold(f64::INFINITY, f64::min),
            max_rad: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            std_rad: var.sqrt(),
        });
    }
    let Some(schema) = schema else { return d };
    if schema.n_parts() != shape.n_parts || schema.n_actions() != shape.n_actions {
        d.input_error = Some(format!(
            "the schema has {} parts and {} actions, the samples {} and {}",
            schema.n_parts(),
            schema.n_actions(),
            shape.n_parts,
            shape.n_actions
        ));
        return d;
    }
    d.observed_but_not_in_schema = (0..shape.n_parts)
        .filter(|&p| counts[p] > 0 && !schema.contains(p))
        .collect();
    for (e, m) in schema.edges().iter().enumerate() {
        let data = pair_data(samples, m.parent(), m.child(), cfg);
        let n = data.rows.len();
        let needed = cfg.min_samples_for(m.complexity());
        if n < needed {
            d.under_constrained.push(UnderConstrained::TooFewSamples {
                edge: e,
                parent: m.parent(),
                child: m.child(),
                n_samples: n,
                needed,
            });
        }
        if n > 0 && m.complexity() > 0 {
            let actions: Vec<&[f64]> = data.rows.iter().map(|&r| &samples[r].action[..]).collect();
            let phi = design(&actions, m.actions());
            let gram = phi.transpose() * &phi / n as f64;
            let min_eig = SymmetricEigen::new(gram)
                .eigenvalues
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            if min_eig < 1e-4 {
                let (action, std_rad) = m
                    .actions()
                    .iter()
                    .map(|&a| {
                        let v: Vec<f64> = data.rows.iter().map(|&r| samples[r].action[a]).collect();
                        let mean = v.iter().sum::<f64>() / v.len() as f64;
                        let var =
                            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
                        (a, var.sqrt())
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, 0.0));
                d.under_constrained
                    .push(UnderConstrained::DegenerateSpread {
                        edge: e,
                        parent: m.parent(),
                        child: m.child(),
                        action,
                        std_rad,
                        min_eigenvalue: min_eig,
                    });
            }
        }
        let (mut sp, mut so, mut beyond) = (0.0, 0.0, 0);
        for (&r, z) in data.rows.iter().zip(&data.z) {
            let (ep, eo) = m
                .predict(&samples[r].action)
                .map_or((f64::INFINITY, f64::INFINITY), |p| pose_errors(&p, z));
            sp += ep * ep;
            so += eo * eo;
            let s = ((ep / data.sigma_pos_m).powi(2) + (eo / data.sigma_orient_rad).powi(2)) / 6.0;
            if s > cfg.valid_sigma.powi(2) {
                beyond += 1;
            }
        }
        let nn = n.max(1) as f64;
        let (rp, ro) = ((sp / nn).sqrt(), (so / nn).sqrt());
        d.edges.push(EdgeResiduals {
            edge: e,
            parent: m.parent(),
            child: m.child(),
            actions: m.actions().to_vec(),
            n_samples: n,
            rms_pos_m: rp,
            rms_orient_rad: ro,
            // Per axis: a 3-D error has three axes' worth of variance.
            rms_pos_sigma: rp / (3f64.sqrt() * data.sigma_pos_m),
            rms_orient_sigma: ro / (3f64.sqrt() * data.sigma_orient_rad),
            n_beyond_bound: beyond,
        });
    }
    d
}
