//! Fixed-seed synthetic mechanisms with known ground truth, and invariants.

use mantis_articulation::synth::{SampleSpec, Truth, perturb, prediction_error, sample};
use mantis_articulation::{
    FitConfig, LinkModel, ModelKind, Observation, Pose, fit_and_select, fit_model,
};
use mantis_articulation::{
    MultiTrack, brute_force_spanning_tree, estimate_structure, minimum_spanning_tree,
};
use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

fn cfg_for(spec: &SampleSpec) -> FitConfig {
    FitConfig {
        sigma_pos_m: spec.sigma_pos_m,
        sigma_orient_rad: spec.sigma_orient_rad,
        ..FitConfig::default()
    }
}

fn selects(truth: &str, expect: ModelKind, position_only: bool, seed: u64) {
    let t = Truth::standard(truth).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let spec = SampleSpec {
        n: 60,
        position_only,
        ..SampleSpec::default()
    };
    let obs = sample(&t, &spec, &mut rng);
    let cfg = cfg_for(&spec);
    let (best, _) = fit_and_select(&obs, &cfg).unwrap();
    assert_eq!(best.kind(), expect, "{truth} position_only={position_only}");
    let (ep, er) = prediction_error(&best.model, &t, &best.noise, 200, &mut rng);
    assert!(
        ep < 2.0 * spec.sigma_pos_m,
        "{truth}: prediction error {ep}"
    );
    if !position_only && expect != ModelKind::Gp {
        assert!(
            er < 2.0 * spec.sigma_orient_rad,
            "{truth}: orientation error {er}"
        );
    }
}

#[test]
fn ground_truths_are_selected_from_full_poses() {
    selects("rigid", ModelKind::Rigid, false, 1);
    selects("prismatic", ModelKind::Prismatic, false, 2);
    selects("revolute", ModelKind::Revolute, false, 3);
    selects("gp", ModelKind::Gp, false, 4);
    selects("helical", ModelKind::Helical, false, 5);
}

#[test]
fn ground_truths_are_selected_from_positions_only() {
    selects("rigid", ModelKind::Rigid, true, 11);
    selects("prismatic", ModelKind::Prismatic, true, 12);
    selects("revolute", ModelKind::Revolute, true, 13);
    selects("gp", ModelKind::Gp, true, 14);
}

#[test]
fn revolute_parameters_are_recovered() {
    let t = Truth::standard("revolute").unwrap();
    let mut rng = StdRng::seed_from_u64(21);
    let spec = SampleSpec {
        n: 80,
        ..SampleSpec::default()
    };
    let obs = sample(&t, &spec, &mut rng);
    let f = fit_model(ModelKind::Revolute, &obs, &cfg_for(&spec)).unwrap();
    let (LinkModel::Revolute(est), Truth::Revolute(truth)) = (&f.model, &t) else {
        panic!()
    };
    assert!(
        (est.radius_m() - truth.radius_m()).abs() < 0.01,
        "{}",
        est.radius_m()
    );
    assert!(est.axis.dot(&truth.axis).abs() > 0.999);
    let r = f.config_range[0];
    assert!(
        ((r[1] - r[0]) - std::f64::consts::FRAC_PI_2).abs() < 0.1,
        "{r:?}"
    );
}

#[test]
fn pose_to_configuration_round_trips() {
    let mut rng = StdRng::seed_from_u64(31);
    for name in ["prismatic", "revolute", "helical", "gp"] {
        let t = Truth::standard(name).unwrap();
        let spec = SampleSpec {
            n: 60,
            sigma_pos_m: 0.002,
            ..SampleSpec::default()
        };
        let obs = sample(&t, &spec, &mut rng);
        let kind = ModelKind::parse(name).unwrap();
        let f = fit_model(kind, &obs, &cfg_for(&spec)).unwrap();
        let [lo, hi] = f.config_range[0];
        for i in 0..10 {
            let mut q = [0.0; 4];
            q[0] = lo + (hi - lo) * i as f64 / 9.0;
            let p = f.model.forward(&q);
            let q2 = f.model.inverse(&Observation::pose(&p), &f.noise);
            let p2 = f.model.forward(&q2);
            // The GP's inverse (a PCA/LLE projection) only approximately inverts its forward map.
            let tol = if name == "gp" { 1e-2 } else { 1e-3 };
            let e = (p.translation_m - p2.translation_m).norm();
            assert!(e < tol, "{name}: q {} -> {}: {e}", q[0], q2[0]);
        }
        // Jacobian agrees with a finite step of the forward kinematics.
        let q = [0.5 * (lo + hi), 0.0, 0.0, 0.0];
        let j = f.model.jacobian(&q);
        let mut q2 = q;
        q2[0] += 1e-4;
        let dp = (f.model.forward(&q2).translation_m - f.model.forward(&q).translation_m) / 1e-4;
        assert!(
            (dp - Vector3::new(j[0][0], j[0][1], j[0][2])).norm() < 1e-2 * dp.norm().max(1e-3),
            "{name}"
        );
    }
}

#[test]
fn bic_ordering_follows_complexity_on_rigid_data() {
    let t = Truth::standard("rigid").unwrap();
    let mut rng = StdRng::seed_from_u64(41);
    let spec = SampleSpec {
        n: 50,
        ..SampleSpec::default()
    };
    let obs = sample(&t, &spec, &mut rng);
    let (_, cands) = fit_and_select(&obs, &cfg_for(&spec)).unwrap();
    let bic = |k: ModelKind| {
        cands
            .iter()
            .find(|c| c.kind() == k)
            .unwrap()
            .fitted()
            .map_or(f64::INFINITY, |f| f.bic)
    };
    assert!(bic(ModelKind::Rigid) < bic(ModelKind::Prismatic));
    // A hinge fitted to a part that does not move is a straight line within the noise, and not
    // applicable; when it is fitted, its BIC is above the line's.
    assert!(bic(ModelKind::Prismatic) < bic(ModelKind::Revolute));
    assert!(bic(ModelKind::Prismatic).is_finite());
}

#[test]
fn parametric_models_are_robust_to_half_outliers() {
    for (name, kind) in [
        ("prismatic", ModelKind::Prismatic),
        ("revolute", ModelKind::Revolute),
    ] {
        let t = Truth::standard(name).unwrap();
        let mut errs = Vec::new();
        for gamma in [0.0, 0.5] {
            let mut rng = StdRng::seed_from_u64(51);
            let spec = SampleSpec {
                n: 100,
                outlier_ratio: gamma,
                sigma_pos_m: 0.01,
                ..SampleSpec::default()
            };
            let obs = sample(&t, &spec, &mut rng);
            let f = fit_model(kind, &obs, &cfg_for(&spec)).unwrap();
            assert!(
                (f.score.gamma - gamma).abs() < 0.12,
                "{name}: gamma {} vs {gamma}",
                f.score.gamma
            );
            errs.push(prediction_error(&f.model, &t, &f.noise, 200, &mut rng).0);
        }
        assert!(errs[1] <= 2.0 * errs[0].max(0.002), "{name}: {errs:?}");
    }
}

#[test]
fn too_few_samples_is_not_applicable_not_a_crash() {
    let obs = vec![
        Observation::position(Vector3::new(0.0, 0.0, 0.0)),
        Observation::position(Vector3::new(0.1, 0.0, 0.0)),
    ];
    let (best, cands) = fit_and_select(&obs, &FitConfig::default()).unwrap();
    assert!(matches!(
        best.kind(),
        ModelKind::Rigid | ModelKind::Prismatic
    ));
    assert!(
        cands
            .iter()
            .any(|c| c.kind() == ModelKind::Revolute && c.fitted().is_none())
    );
    let one = [Observation::position(Vector3::zeros())];
    assert_eq!(
        fit_and_select(&one, &FitConfig::default())
            .unwrap()
            .0
            .kind(),
        ModelKind::Rigid
    );
}

#[test]
fn table_sliding_on_the_floor_has_two_dofs() {
    let t = Truth::standard("planar").unwrap();
    let mut rng = StdRng::seed_from_u64(61);
    let spec = SampleSpec {
        n: 80,
        sigma_pos_m: 0.005,
        ..SampleSpec::default()
    };
    let obs = sample(&t, &spec, &mut rng);
    let (best, _) = fit_and_select(&obs, &cfg_for(&spec)).unwrap();
    assert_eq!(best.kind(), ModelKind::Gp);
    assert_eq!(best.dofs(), 2);
}

#[test]
fn roll_up_door_sequence_goes_prismatic_then_gp() {
    let t = Truth::standard("rollup").unwrap();
    let mut rng = StdRng::seed_from_u64(71);
    let spec = SampleSpec {
        n: 50,
        sigma_pos_m: 0.01,
        ordered: true,
        ..SampleSpec::default()
    };
    let obs = sample(&t, &spec, &mut rng);
    let cfg = cfg_for(&spec);
    let pick = |n: usize| fit_and_select(&obs[..n], &cfg).unwrap().0.kind();
    assert_eq!(pick(12), ModelKind::Prismatic);
    assert_eq!(pick(50), ModelKind::Gp);
}

fn spanning_tree_costs(seed: u64, p: usize) -> Vec<(usize, usize, f64)> {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut e = Vec::new();
    for i in 0..p {
        for j in i + 1..p {
            if rng.random::<f64>() < 0.8 {
                e.push((i, j, rng.random_range(-100.0..100.0)));
            }
        }
    }
    e
}

#[test]
fn spanning_tree_matches_brute_force() {
    for seed in 0..30 {
        let p = 3 + (seed as usize % 4);
        let e = spanning_tree_costs(seed, p);
        let mst = minimum_spanning_tree(p, &e);
        let Some((_, best)) = brute_force_spanning_tree(p, &e) else {
            assert!(mst.len() + 1 < p);
            continue;
        };
        let cost: f64 = mst.iter().map(|&i| e[i].2).sum();
        assert_eq!(mst.len(), p - 1);
        assert!((cost - best).abs() < 1e-9, "seed {seed}: {cost} vs {best}");
    }
}

/// Observations of several parts from world poses; part 0 is observed with a small wobble.
fn multi(frames: &[Vec<Pose>], names: &[&str], sigma: f64, rng: &mut StdRng) -> MultiTrack {
    let mut rows = Vec::new();
    for (t, f) in frames.iter().enumerate() {
        for (i, p) in f.iter().enumerate() {
            // Orientation noise small enough that its lever arm over the object stays below σ.
            let n = perturb(p, sigma, 0.1f64.to_radians(), rng);
            rows.push((t as f64 * 0.1, names[i].to_string(), Observation::pose(&n)));
        }
    }
    MultiTrack::from_rows(rows)
}

/// A cabinet's two parallel drawers, each opened and closed on its own, are two prismatic
/// links from the body, for several seeds and for drawers opened one after the other, in
/// overlapping strokes or in random order. The drawers slide in parallel, so the bottom
/// drawer's slide relative to the top one is a prismatic link too, and the chain body → top →
/// bottom predicts every part as well; the body → each drawer tree is the one whose links'
/// configurations are independent (see `closed::independent_configurations_tree`). Without that
/// tie-break 12 of these 15 came out as a chain (seed 81 one after the other by 0.3
/// whole-object BIC).
#[test]
fn cabinet_with_two_drawers_is_two_prismatic_links_from_the_body() {
    let body = Pose::new(
        Vector3::new(1.0, 0.5, 0.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4),
    );
    let top = Pose::new(Vector3::new(0.0, 0.0, 0.8), UnitQuaternion::identity());
    let low = Pose::new(Vector3::new(0.0, 0.0, 0.4), UnitQuaternion::identity());
    let slide = |d: f64, base: &Pose| {
        body.compose(&Pose::new(
            Vector3::new(d, 0.0, 0.0),
            UnitQuaternion::identity(),
        ))
        .compose(base)
    };
    let stroke = |u: f64| 0.4 * (u.clamp(0.0, 1.0) * 3.1).sin();
    let mut wrong = Vec::new();
    for motion in ["one after the other", "overlapping", "shuffled"] {
        for seed in 81..=85u64 {
            let mut rng = StdRng::seed_from_u64(seed);
            let mut openings: Vec<(f64, f64)> = (0..60)
                .map(|k| {
                    let u = k as f64 / 59.0;
                    match motion {
                        // The lower drawer, then the upper one.
                        "one after the other" => {
                            if k < 30 {
                                (0.0, stroke(k as f64 / 29.0))
                            } else {
                                (stroke((k - 30) as f64 / 29.0), 0.0)
                            }
                        }
                        // The upper drawer's stroke starts while the lower one closes.
                        "overlapping" => (stroke(1.6 * u - 0.6), stroke(1.6 * u)),
                        _ => (rng.random_range(0.0..0.4), rng.random_range(0.0..0.4)),
                    }
                })
                .collect();
            if motion == "shuffled" {
                // Each drawer is still in half the frames.
                for (k, o) in openings.iter_mut().enumerate() {
                    if k % 2 == 0 {
                        o.0 = 0.0;
                    } else if k % 3 == 0 {
                        o.1 = 0.0;
                    }
                }
            }
            let frames: Vec<Vec<Pose>> = openings
                .iter()
                .map(|&(a, b)| vec![body, slide(a, &top), slide(b, &low)])
                .collect();
            let mt = multi(
                &frames,
                &["body", "drawer_top", "drawer_low"],
                0.003,
                &mut rng,
            );
            let cfg = FitConfig {
                sigma_pos_m: 0.003,
                sigma_orient_rad: 1f64.to_radians(),
                ..FitConfig::default()
            };
            let s = estimate_structure(&mt, &cfg).unwrap();
            let links: Vec<_> = s
                .edges
                .iter()
                .map(|e| (e.parent, e.child, e.model.kind()))
                .collect();
            let mut sorted = links.clone();
            sorted.sort_by_key(|l| l.1);
            if sorted != [(0, 1, ModelKind::Prismatic), (0, 2, ModelKind::Prismatic)]
                || s.dofs != 2
                || s.is_loop
            {
                wrong.push(format!(
                    "{motion}, seed {seed}: {links:?}, {} DOFs, BIC {} (spanning tree {})",
                    s.dofs, s.bic, s.tree_bic
                ));
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

/// Markers sit in the middle of each segment; joint i is at the end of segment i.
fn yardstick(q: &[f64; 3], seg_m: f64) -> Vec<Pose> {
    let half = Pose::new(
        Vector3::new(0.5 * seg_m, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    let mut poses = vec![half];
    let mut joint = Pose::identity();
    for &qi in q {
        joint = joint
            .compose(&Pose::new(
                Vector3::new(seg_m, 0.0, 0.0),
                UnitQuaternion::identity(),
            ))
            .compose(&Pose::new(
                Vector3::zeros(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), qi),
            ));
        poses.push(joint.compose(&half));
    }
    poses
}

#[test]
fn open_yardstick_is_a_chain_of_three_revolute_links_with_three_dofs() {
    let mut rng = StdRng::seed_from_u64(91);
    let frames: Vec<Vec<Pose>> = (0..90)
        .map(|k| {
            // Open segment by segment.
            let s = |a: usize| ((k as f64 - 30.0 * a as f64) / 30.0).clamp(0.0, 1.0) * 1.2;
            yardstick(&[s(0), s(1), s(2)], 0.2)
        })
        .collect();
    let mt = multi(&frames, &["s0", "s1", "s2", "s3"], 0.002, &mut rng);
    let cfg = FitConfig {
        sigma_pos_m: 0.002,
        sigma_orient_rad: 1f64.to_radians(),
        ..FitConfig::default()
    };
    let s = estimate_structure(&mt, &cfg).unwrap();
    let mut links: Vec<(usize, usize, ModelKind)> = s
        .edges
        .iter()
        .map(|e| (e.parent.min(e.child), e.parent.max(e.child), e.model.kind()))
        .collect();
    links.sort();
    assert_eq!(
        links,
        vec![
            (0, 1, ModelKind::Revolute),
            (1, 2, ModelKind::Revolute),
            (2, 3, ModelKind::Revolute)
        ]
    );
    assert_eq!(s.dofs, 3);
}

/// Pruning candidates by their BIC lower bound never changes the selection: with and without
/// it the same model wins with the same BIC, every pruned candidate's BIC is above the
/// winner's, and its lower bound (a perfect fit) is below its own BIC.
#[test]
fn pruning_hopeless_candidates_keeps_the_selection() {
    use mantis_articulation::bic_lower_bound;
    let mut pruned_seen = 0;
    for (k, truth) in ["rigid", "prismatic", "revolute", "rollup"]
        .iter()
        .enumerate()
    {
        for (n, position_only) in [(30, false), (30, true), (120, false)] {
            let t = Truth::standard(truth).unwrap();
            let mut rng = StdRng::seed_from_u64(900 + k as u64 * 10 + n as u64);
            let spec = SampleSpec {
                n,
                position_only,
                ..SampleSpec::default()
            };
            let obs = sample(&t, &spec, &mut rng);
            let on = cfg_for(&spec);
            let off = FitConfig {
                prune_hopeless: false,
                ..on.clone()
            };
            let (a, cands) = fit_and_select(&obs, &on).unwrap();
            let (b, _) = fit_and_select(&obs, &off).unwrap();
            assert_eq!(a.kind(), b.kind(), "{truth} n={n} pos={position_only}");
            assert!((a.bic - b.bic).abs() < 1e-9 * b.bic.abs().max(1.0));
            assert!(!a.pruned);
            for f in cands.iter().filter_map(|c| c.fitted()).filter(|f| f.pruned) {
                pruned_seen += 1;
                assert!(
                    f.bic > a.bic,
                    "{truth}: pruned {:?} {} <= {}",
                    f.kind(),
                    f.bic,
                    a.bic
                );
                let lb = bic_lower_bound(&f.noise, f.n, f.params_count);
                assert!(
                    lb <= f.bic,
                    "{:?}: bound {lb} above its BIC {}",
                    f.kind(),
                    f.bic
                );
            }
        }
    }
    assert!(
        pruned_seen > 0,
        "no candidate was pruned: the test checks nothing"
    );
}

/// A hinge is not taken for a screw: 12 seeds at 1 mm / 0.2°, 1 mm / 1°, 5 mm / 1° and
/// 20 mm / 4° noise, 30-100 observations, random and ordered, full poses (the screw needs
/// orientations). Without the screw's prior (`SCREW_PRIOR_BIC`, 8) and its 3σ travel, about 1
/// in 12 of these hinges is selected as a screw.
#[test]
fn hinges_are_not_taken_for_screws() {
    let truth = Truth::standard("revolute").unwrap();
    let mut screws = Vec::new();
    for (sigma, sigma_orient_deg) in [(0.001, 0.2), (0.001, 1.0), (0.005, 1.0), (0.02, 4.0)] {
        for n in [30usize, 60, 100] {
            for ordered in [false, true] {
                for seed in 1..=12u64 {
                    let mut rng = StdRng::seed_from_u64(seed * 7 + n as u64);
                    let spec = SampleSpec {
                        n,
                        ordered,
                        sigma_pos_m: sigma,
                        sigma_orient_rad: f64::to_radians(sigma_orient_deg),
                        ..SampleSpec::default()
                    };
                    let obs = sample(&truth, &spec, &mut rng);
                    let (best, _) = fit_and_select(&obs, &cfg_for(&spec)).unwrap();
                    if best.kind() != ModelKind::Revolute {
                        screws.push((sigma, sigma_orient_deg, n, ordered, seed, best.kind()));
                    }
                }
            }
        }
    }
    assert!(screws.is_empty(), "{screws:?}");
}
