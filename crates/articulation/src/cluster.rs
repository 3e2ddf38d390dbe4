//! Learned priors (sec. 4.2): Algorithm 2, sequential clustering of trajectories into shared
//! models by BIC over the whole set (eq. 4.41-4.45), and prior-assisted fitting of a partially
//! observed trajectory (eq. 4.46). As in the original stack, the set's score uses the data
//! likelihood without the per-track configuration prior, with Σk·log N over all observations.

use serde::Serialize;

use crate::config::FitConfig;
use crate::error::ArticulationError;
use crate::evaluate::FittedModel;
use crate::fit::fit_and_select;
use crate::model::ModelParams;
use crate::pose::Observation;

/// Trajectories that share one model.
#[derive(Clone, Debug)]
pub struct Cluster {
    /// Indices of the member trajectories, in the order they were seen.
    pub members: Vec<usize>,
    pub data: Vec<Observation>,
    pub model: FittedModel,
}

fn set_bic(clusters: &[(f64, usize)], n_total: usize) -> f64 {
    let ll: f64 = clusters.iter().map(|c| c.0).sum();
    let k: usize = clusters.iter().map(|c| c.1).sum();
    -2.0 * ll + k as f64 * (n_total.max(1) as f64).ln()
}

fn summary(m: &FittedModel) -> (f64, usize) {
    (m.score.data_ll, m.params_count)
}

/// One step of Algorithm 2: a new cluster for `new`, or `new` merged into an existing one,
/// whichever gives the lower BIC of the whole set. Returns the index of the cluster `new`
/// went to.
fn add_trajectory(
    clusters: &mut Vec<Cluster>,
    index: usize,
    new: &[Observation],
    cfg: &FitConfig,
) -> Result<usize, ArticulationError> {
    let n_total: usize = clusters.iter().map(|c| c.data.len()).sum::<usize>() + new.len();
    let base: Vec<(f64, usize)> = clusters.iter().map(|c| summary(&c.model)).collect();
    let (alone, _) = fit_and_select(new, cfg)?;
    let mut with_new = base.clone();
    with_new.push(summary(&alone));
    let mut best_bic = set_bic(&with_new, n_total);
    let mut best: Option<(usize, Vec<Observation>, FittedModel)> = None;
    for (j, c) in clusters.iter().enumerate() {
        let mut joint = c.data.clone();
        joint.extend_from_slice(new);
        let Ok((m, _)) = fit_and_select(&joint, cfg) else {
            continue;
        };
        let mut s = base.clone();
        s[j] = summary(&m);
        let b = set_bic(&s, n_total);
        if b < best_bic {
            best_bic = b;
            best = Some((j, joint, m));
        }
    }
    Ok(if let Some((j, data, model)) = best {
        let c = &mut clusters[j];
        c.members.push(index);
        c.data = data;
        c.model = model;
        j
    } else {
        clusters.push(Cluster {
            members: vec![index],
            data: new.to_vec(),
            model: alone,
        });
        clusters.len() - 1
    })
}

/// The track shifted so that it starts at the origin (the original stack's `.zero` logs):
/// runs of one object recorded from different robot positions then overlap.
pub fn align_to_start(track: &[Observation]) -> Vec<Observation> {
    let Some(first) = track.first() else {
        return Vec::new();
    };
    let origin = first.position_m;
    track
        .iter()
        .map(|o| Observation {
            position_m: o.position_m - origin,
            rotation: o.rotation,
        })
        .collect()
}

/// Algorithm 2 over trajectories in the order given.
pub fn cluster_trajectories(
    tracks: &[Vec<Observation>],
    cfg: &FitConfig,
) -> Result<Vec<Cluster>, ArticulationError> {
    cfg.validate()?;
    let mut clusters = Vec::new();
    for (i, t) in tracks.iter().enumerate() {
        add_trajectory(&mut clusters, i, t, cfg)?;
    }
    Ok(clusters)
}

/// The model for a partially observed trajectory given prior clusters (eq. 4.46): either its
/// own model or one refitted on the union with the prior cluster that explains it best.
#[derive(Clone, Debug)]
pub struct PriorFit {
    /// The prior cluster the observations were merged with, if any.
    pub merged_with: Option<usize>,
    pub model: FittedModel,
}

pub fn fit_with_priors(
    partial: &[Observation],
    priors: &[Cluster],
    cfg: &FitConfig,
) -> Result<PriorFit, ArticulationError> {
    let mut clusters = priors.to_vec();
    let before = clusters.len();
    let j = add_trajectory(&mut clusters, usize::MAX, partial, cfg)?;
    Ok(PriorFit {
        merged_with: (j < before).then_some(j),
        model: clusters[j].model.clone(),
    })
}

#[derive(Clone, Debug, Serialize)]
pub struct ClusterReportEntry {
    pub model: &'static str,
    pub params: ModelParams,
    pub members: Vec<String>,
    pub bic: f64,
    pub observations: usize,
}

/// The `cluster` JSON of CONTRACT.md.
#[derive(Clone, Debug, Serialize)]
pub struct ClusterReport {
    pub clusters: Vec<ClusterReportEntry>,
}

impl ClusterReport {
    pub fn new(clusters: &[Cluster], names: &[String]) -> Self {
        Self {
            clusters: clusters
                .iter()
                .map(|c| ClusterReportEntry {
                    model: c.model.kind().name(),
                    params: c.model.model.params(),
                    members: c
                        .members
                        .iter()
                        .map(|&i| names.get(i).cloned().unwrap_or_default())
                        .collect(),
                    bic: c.model.bic,
                    observations: c.data.len(),
                })
                .collect(),
        }
    }
}
