//! The real tracks of the original articulation stack (`articulation/` of the recorded data
//! set, found through `mantis-testdata`).

use std::path::{Path, PathBuf};

use mantis_articulation::{FitConfig, ModelKind, ModelParams, Observation, fit_and_select};

fn load(path: &Path) -> Vec<Observation> {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (recs, _) = mantis_tracks::read_link_track(std::io::BufReader::new(f), usize::MAX).unwrap();
    recs.iter()
        .map(|r| Observation::from_slice(&r.values()).unwrap())
        .collect()
}

fn logs(dir: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(mantis_testdata::data(format!("articulation/{dir}")))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "log"))
            .collect();
    v.sort();
    v
}

/// Fits every run of `dir`; returns the revolute radii and the number of runs that selected
/// `expect`.
fn check(dir: &str, expect: ModelKind, cfg: &FitConfig) -> (Vec<f64>, usize, usize) {
    let mut radii = Vec::new();
    let mut hits = 0;
    let mut runs = 0;
    for p in logs(dir) {
        let obs = load(&p);
        let (best, cands) = fit_and_select(&obs, cfg).unwrap();
        runs += 1;
        let summary: Vec<String> = cands
            .iter()
            .filter_map(|c| c.fitted())
            .map(|f| {
                format!(
                    "{}:{:.0}/g{:.2}/e{:.4}",
                    f.kind().name(),
                    f.bic,
                    f.score.gamma,
                    f.pos_error_m
                )
            })
            .collect();
        eprintln!(
            "{} n={} -> {} {}",
            p.display(),
            obs.len(),
            best.kind().name(),
            summary.join(" ")
        );
        hits += usize::from(best.kind() == expect);
        if let ModelParams::Revolute { radius, .. } = best.model.params() {
            radii.push(radius);
        }
    }
    (radii, hits, runs)
}

#[test]
fn cabinet_one_is_revolute_with_consistent_radius() {
    let (r, hits, runs) = check("cabinet_one", ModelKind::Revolute, &FitConfig::default());
    assert_eq!(hits, runs);
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let sd = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
    eprintln!("radii {r:?} mean {mean:.3} sd {sd:.3}");
    assert!((0.3..0.5).contains(&mean), "{mean}");
    // Hook positions differ between runs by a few centimetres.
    assert!(sd < 0.03, "radius sd {sd}");
}

#[test]
fn microwave_is_revolute() {
    let (_, hits, runs) = check("microwave", ModelKind::Revolute, &FitConfig::default());
    assert_eq!(hits, runs);
}

#[test]
fn drawer_one_is_prismatic() {
    // At the thesis's noise for Cody's end-effector tracks (0.05 m) every run is prismatic;
    // at 0.01 m run 004, which bends by 3 cm, is better explained by a 0.8 m hinge.
    let cody = FitConfig {
        sigma_pos_m: 0.05,
        ..FitConfig::default()
    };
    let (_, hits, runs) = check("drawer_one", ModelKind::Prismatic, &cody);
    assert_eq!(hits, runs);
    let (_, hits, runs) = check("drawer_one", ModelKind::Prismatic, &FitConfig::default());
    assert!(hits + 1 >= runs, "{hits}/{runs}");
    let (_, hits, runs) = check("cabinet_one", ModelKind::Revolute, &cody);
    assert_eq!(hits, runs);
}

/// The kind and (for a hinge) the radius a track selects, for the consistency checks.
fn selection(path: &Path, cfg: &FitConfig) -> (ModelKind, Option<f64>) {
    let (best, _) = fit_and_select(&load(path), cfg).unwrap();
    let radius = match best.model.params() {
        ModelParams::Revolute { radius, .. } => Some(radius),
        _ => None,
    };
    (best.kind(), radius)
}

/// The 23 marker-tracked kitchen sequences come as the recorded positions shifted to the
/// origin (`.zero`) and thinned 4× and 8× (`.downsampled`, `.half`). Thinning a track must not
/// change what it is: each sequence selects the same model in all three, and a door's radius
/// moves by less than 3.5 %. Mostly doors, a few drawers, as the provenance says.
#[test]
fn kitchen_sequences_select_the_same_model_when_thinned() {
    let cfg = FitConfig::default();
    let (mut doors, mut drawers) = (0, 0);
    for log in logs("kitchen") {
        let zero = log.with_extension("log.zero");
        let (kind, radius) = selection(&zero, &cfg);
        for suffix in ["log.zero.downsampled", "log.zero.downsampled.half"] {
            let thin = log.with_extension(suffix);
            let (k, r) = selection(&thin, &cfg);
            assert_eq!(
                k,
                kind,
                "{}: {k:?} vs {kind:?} at full rate",
                thin.display()
            );
            if let (Some(r), Some(r0)) = (r, radius) {
                assert!(
                    (r - r0).abs() < 0.035 * r0,
                    "{}: radius {r:.3} vs {r0:.3} at full rate",
                    thin.display()
                );
            }
        }
        match kind {
            ModelKind::Revolute => doors += 1,
            ModelKind::Prismatic => drawers += 1,
            other => panic!("{}: {other:?}", zero.display()),
        }
    }
    assert_eq!(doors + drawers, 23);
    assert!(
        doors > 2 * drawers && drawers > 0,
        "{doors} doors, {drawers} drawers"
    );
}

/// The synthetic cosine track is the original stack's example for the nonparametric model:
/// no parametric link explains it at the default noise.
#[test]
fn cosine_tracks_select_the_gp() {
    for log in logs("cosine-synth") {
        let (kind, _) = selection(&log, &FitConfig::default());
        assert_eq!(kind, ModelKind::Gp, "{}", log.display());
    }
}
