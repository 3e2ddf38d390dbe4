//! Learned priors (Algorithm 2, eq. 4.46) on fixed-seed door and drawer trajectories.

use mantis_articulation::experiments::{
    PRIOR_NOISE_POS_M, PRIOR_SIGMA_POS_M, PRIOR_TRACK_LEN, noisy_positions, opening_positions,
    prior_prediction_experiment, projection_error,
};
use mantis_articulation::{FitConfig, ModelKind, Observation, fit_and_select};
use mantis_articulation::{align_to_start, cluster_trajectories, fit_with_priors};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand::rngs::StdRng;

fn cfg() -> FitConfig {
    FitConfig {
        sigma_pos_m: PRIOR_SIGMA_POS_M,
        models: vec![ModelKind::Rigid, ModelKind::Prismatic, ModelKind::Revolute],
        ..FitConfig::default()
    }
}

fn track(radius: Option<f64>, sign: f64, hinge: [f64; 3], rng: &mut StdRng) -> Vec<Observation> {
    let clean = opening_positions(radius, sign, Vector3::from(hinge), PRIOR_TRACK_LEN);
    align_to_start(&noisy_positions(&clean, PRIOR_NOISE_POS_M, rng))
}

/// Left door ×3, right door, drawer ×2, interleaved.
fn training(rng: &mut StdRng) -> Vec<Vec<Observation>> {
    vec![
        track(Some(0.40), 1.0, [0.2, 0.1, 0.8], rng),
        track(None, 1.0, [-0.5, 0.3, 0.6], rng),
        track(Some(0.402), 1.0, [0.7, -0.4, 0.9], rng),
        track(Some(0.40), -1.0, [0.0, 0.9, 1.0], rng),
        track(None, 1.0, [0.4, 0.4, 0.5], rng),
        track(Some(0.398), 1.0, [-0.3, -0.8, 0.7], rng),
    ]
}

#[test]
fn algorithm_2_groups_runs_of_the_same_mechanism() {
    let mut rng = StdRng::seed_from_u64(3);
    let clusters = cluster_trajectories(&training(&mut rng), &cfg()).unwrap();
    let mut got: Vec<(ModelKind, Vec<usize>)> = clusters
        .iter()
        .map(|c| {
            let mut m = c.members.clone();
            m.sort_unstable();
            (c.model.kind(), m)
        })
        .collect();
    got.sort_by_key(|g| g.1[0]);
    assert_eq!(
        got,
        vec![
            (ModelKind::Revolute, vec![0, 2, 5]),
            (ModelKind::Prismatic, vec![1, 4]),
            (ModelKind::Revolute, vec![3]),
        ]
    );
}

#[test]
fn priors_complete_a_partially_observed_door() {
    let mut rng = StdRng::seed_from_u64(4);
    let cfg = cfg();
    let clusters = cluster_trajectories(&training(&mut rng), &cfg).unwrap();
    let left = clusters
        .iter()
        .position(|c| c.members.contains(&0))
        .unwrap();
    let n = PRIOR_TRACK_LEN;
    let clean = opening_positions(Some(0.40), 1.0, Vector3::new(1.0, 1.0, 0.7), n);
    let obs = noisy_positions(&clean, PRIOR_NOISE_POS_M, &mut rng);
    let seen = (0.3 * n as f64).round() as usize;
    let origin = obs[0].position_m;
    let truth: Vec<Vector3<f64>> = clean.iter().map(|p| p - origin).collect();
    let partial = &align_to_start(&obs)[..seen];
    let alone = fit_and_select(partial, &cfg).unwrap().0;
    let with = fit_with_priors(partial, &clusters, &cfg).unwrap();
    assert_eq!(with.merged_with, Some(left));
    assert_eq!(with.model.kind(), ModelKind::Revolute);
    let e_alone = projection_error(&alone.model, &alone.noise, &truth[seen..]);
    let e_prior = projection_error(&with.model.model, &with.model.noise, &truth[seen..]);
    assert!(e_prior < 2.0 * PRIOR_SIGMA_POS_M, "with priors {e_prior}");
    assert!(
        e_prior * 2.0 < e_alone,
        "with priors {e_prior}, alone {e_alone}"
    );
}

#[test]
fn a_new_kind_of_mechanism_is_not_forced_into_a_prior() {
    let mut rng = StdRng::seed_from_u64(5);
    let cfg = cfg();
    let clusters = cluster_trajectories(&training(&mut rng), &cfg).unwrap();
    // A wide door (radius 1 m), fully observed: none of the priors explains it.
    let wide = track(Some(1.0), 1.0, [0.0, 0.0, 0.8], &mut rng);
    let with = fit_with_priors(&wide, &clusters, &cfg).unwrap();
    assert_eq!(with.merged_with, None);
    let alone = fit_and_select(&wide, &cfg).unwrap().0;
    assert_eq!(with.model.kind(), alone.kind());
    assert!((with.model.bic - alone.bic).abs() < 1e-9);
}

#[test]
fn prior_experiment_cuts_the_prediction_error() {
    let rows = prior_prediction_experiment(11, 2);
    assert_eq!(rows.len(), 5);
    for r in &rows {
        assert_eq!(r.runs, 2);
        assert!(r.error_prior_m.is_finite() && r.error_no_prior_m.is_finite());
    }
    // Where the least is seen, priors help the most.
    assert!(rows[0].improvement > 2.0, "{:?}", rows[0]);
    let mean: f64 = rows.iter().map(|r| r.improvement).sum::<f64>() / rows.len() as f64;
    assert!(mean > 1.5, "{rows:?}");
}

/// Cody's cabinet door and drawer runs (`articulation/` of the recorded data), thinned to 30
/// points.
fn cody_tracks() -> Vec<Vec<Observation>> {
    let mut per_object = Vec::new();
    for obj in ["cabinet_one", "drawer_one"] {
        let mut paths: Vec<_> =
            std::fs::read_dir(mantis_testdata::data(format!("articulation/{obj}")))
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|e| e == "log"))
                .collect();
        paths.sort();
        per_object.push(
            paths
                .iter()
                .map(|p| {
                    let f = std::fs::File::open(p).unwrap();
                    let (recs, _) =
                        mantis_tracks::read_link_track(std::io::BufReader::new(f), usize::MAX)
                            .unwrap();
                    let obs: Vec<Observation> = recs
                        .iter()
                        .map(|r| Observation::from_slice(&r.values()).unwrap())
                        .collect();
                    mantis_articulation::experiments::thin_track(&obs, 30)
                })
                .collect::<Vec<_>>(),
        );
    }
    // Door, drawer, door, drawer, …
    (0..per_object[0].len())
        .flat_map(|i| [per_object[0][i].clone(), per_object[1][i].clone()])
        .collect()
}

#[test]
fn priors_from_cody_runs_predict_a_held_out_run() {
    let cfg = FitConfig {
        sigma_pos_m: 0.05,
        ..cfg()
    };
    let rows = mantis_articulation::experiments::prior_prediction_leave_one_out(
        &cody_tracks(),
        Some(2),
        &cfg,
        1,
    )
    .unwrap();
    assert_eq!(rows[0].runs, 2);
    assert_eq!(rows[0].merged_runs, 2);
    assert!(rows[0].improvement > 2.0, "{:?}", rows[0]);
    assert!(rows[0].error_prior_m < 0.05, "{:?}", rows[0]);
}

#[test]
fn tracks_too_short_to_predict_are_skipped_not_a_panic() {
    let mut tracks = cody_tracks();
    tracks.truncate(3);
    // One sample, and three: neither leaves anything to predict after learning from three.
    tracks.insert(0, tracks[1][..1].to_vec());
    tracks.insert(1, tracks[2][..3].to_vec());
    let rows =
        mantis_articulation::experiments::prior_prediction_leave_one_out(&tracks, None, &cfg(), 1)
            .unwrap();
    assert!(rows.iter().all(|r| r.runs == 3), "{rows:?}");
}
