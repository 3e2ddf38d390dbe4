//! Closed kinematic chains, graph search and the experiments (fixed seeds, small objects).

use mantis_articulation::ModelKind;
use mantis_articulation::StructureReport;
use mantis_articulation::experiments::{
    cabinet, four_bar, open_yardstick, structure_config, yardstick,
};
use mantis_articulation::{
    ObjectFrames, enumerate_graphs, evaluate_graph, fit_pairs, neighbourhood_search,
};
use mantis_articulation::{estimate_structure, minimum_spanning_tree};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn sorted_links(s: &mantis_articulation::Structure) -> Vec<(usize, usize, ModelKind)> {
    let mut l: Vec<_> = s
        .edges
        .iter()
        .map(|e| (e.parent.min(e.child), e.parent.max(e.child), e.model.kind()))
        .collect();
    l.sort();
    l
}

/// DOFs, loop and links of a structure, for a failure message.
fn described(s: &mantis_articulation::Structure) -> String {
    format!("{} dofs, loop {}, {:?}", s.dofs, s.is_loop, sorted_links(s))
}

/// The synthetic objects of the sweeps with the DOFs and loop they must get.
const OBJECTS: [(&str, usize, bool); 3] = [
    ("four_bar", 1, true),
    ("yardstick", 3, false),
    ("cabinet", 2, false),
];

/// Object `name` of `n` frames drawn from `seed`, its σ_pos, and the generator, to perturb it.
fn object(name: &str, n: usize, seed: u64) -> (mantis_articulation::MultiTrack, f64, StdRng) {
    let mut rng = StdRng::seed_from_u64(seed);
    let (mt, sigma) = match name {
        "four_bar" => four_bar(n, &mut rng),
        "yardstick" => open_yardstick(n, &mut rng),
        _ => cabinet(n, &mut rng),
    };
    (mt, sigma, rng)
}

/// The structure of `mt` with every candidate at the given noise, unless it has `dofs` DOFs and
/// is a loop exactly when `is_loop`: then a line saying what it got.
fn misfit(
    mt: &mantis_articulation::MultiTrack,
    sigma_pos_m: f64,
    sigma_orient_deg: f64,
    dofs: usize,
    is_loop: bool,
) -> Option<String> {
    let cfg = mantis_articulation::FitConfig {
        sigma_pos_m,
        sigma_orient_rad: sigma_orient_deg.to_radians(),
        ..Default::default()
    };
    let s = estimate_structure(mt, &cfg).unwrap();
    (s.dofs != dofs || s.is_loop != is_loop).then(|| format!("{} dofs, loop {}", s.dofs, s.is_loop))
}

#[test]
fn closed_four_bar_is_a_loop_of_four_revolute_links_with_one_dof() {
    let mut rng = StdRng::seed_from_u64(7);
    let (mt, sigma) = four_bar(40, &mut rng);
    let s = estimate_structure(&mt, &structure_config(sigma)).unwrap();
    assert_eq!(
        sorted_links(&s),
        vec![
            (0, 1, ModelKind::Revolute),
            (0, 3, ModelKind::Revolute),
            (1, 2, ModelKind::Revolute),
            (2, 3, ModelKind::Revolute),
        ]
    );
    assert!(s.is_loop);
    assert_eq!(s.link_dofs, 4);
    assert_eq!(s.dofs, 1);
    assert!(s.bic < s.tree_bic, "{} vs tree {}", s.bic, s.tree_bic);
    let json = serde_json::to_value(StructureReport::from(&s)).unwrap();
    assert_eq!(json["loop"], true);
    assert_eq!(json["dofs"], 1);
}

#[test]
fn open_three_joint_yardstick_is_a_tree_with_three_dofs() {
    let mut rng = StdRng::seed_from_u64(8);
    let (mt, sigma) = open_yardstick(45, &mut rng);
    let s = estimate_structure(&mt, &structure_config(sigma)).unwrap();
    assert_eq!(
        sorted_links(&s),
        vec![
            (0, 1, ModelKind::Revolute),
            (1, 2, ModelKind::Revolute),
            (2, 3, ModelKind::Revolute),
        ]
    );
    assert!(!s.is_loop);
    assert_eq!(s.dofs, 3);
    assert!(s.evaluated_graphs > 1);
}

#[test]
fn cabinet_with_two_drawers_stays_a_tree_with_two_dofs() {
    let mut rng = StdRng::seed_from_u64(9);
    let (mt, sigma) = cabinet(40, &mut rng);
    let s = estimate_structure(&mt, &structure_config(sigma)).unwrap();
    // The drawers slide in parallel, so drawer→drawer is a consistent prismatic link as well:
    // closing that loop must not pay for its parameters.
    assert!(!s.is_loop, "{:?}", sorted_links(&s));
    assert_eq!(s.edges.len(), 2);
    assert!(
        s.edges
            .iter()
            .all(|e| e.model.kind() == ModelKind::Prismatic)
    );
    assert_eq!(s.dofs, 2);
}

#[test]
fn search_finds_the_brute_force_optimum_of_the_four_bar() {
    let mut rng = StdRng::seed_from_u64(17);
    let (mt, sigma) = four_bar(30, &mut rng);
    let cfg = structure_config(sigma);
    let pairs = fit_pairs(&mt, &cfg).unwrap();
    assert_eq!(pairs.pairs.len(), 6);
    let frames = ObjectFrames::new(&mt, &cfg);
    let tree = pairs.mask_of(&minimum_spanning_tree(4, &pairs.costs()));
    let full = enumerate_graphs(&frames, &pairs, tree).unwrap().unwrap();
    // 38 connected labelled graphs on 4 vertices.
    assert_eq!(full.evaluations, 38);
    for seed in 0..3 {
        let s = neighbourhood_search(&frames, &pairs, tree, seed, 1000).unwrap();
        assert_eq!(s.best.mask, full.best.mask, "seed {seed}");
        assert!(s.best.bic <= s.start.bic);
        assert!(s.evaluations < full.evaluations);
    }
    assert!(full.best.is_loop);
    assert_eq!(full.best.dofs, 1);
}

#[test]
fn graph_enumeration_counts_and_tree_scores() {
    let mut rng = StdRng::seed_from_u64(5);
    let (mt, sigma) = cabinet(24, &mut rng);
    let cfg = structure_config(sigma);
    let pairs = fit_pairs(&mt, &cfg).unwrap();
    let graphs = pairs.connected_graphs().unwrap();
    // On 3 vertices: 3 spanning trees and the triangle.
    assert_eq!(graphs.len(), 4);
    let frames = ObjectFrames::new(&mt, &cfg);
    let trees: Vec<_> = graphs
        .iter()
        .filter_map(|&g| evaluate_graph(&frames, &pairs, g))
        .filter(|s| !s.is_loop)
        .collect();
    assert_eq!(trees.len(), 3);
    for t in &trees {
        assert_eq!(t.dofs, t.link_dofs);
        assert_eq!(t.dof_bics.iter().filter(|b| b.is_finite()).count(), 1);
    }
    // A disconnected graph has no score.
    assert!(evaluate_graph(&frames, &pairs, 1).is_none());
}

#[test]
fn position_only_four_bar_is_still_a_loop_with_one_dof() {
    let mut rng = StdRng::seed_from_u64(27);
    let (mut mt, sigma) = four_bar(40, &mut rng);
    for o in mt.frames.iter_mut().flatten().flatten() {
        o.rotation = None;
    }
    let s = estimate_structure(&mt, &structure_config(sigma)).unwrap();
    assert!(s.is_loop, "{:?}", sorted_links(&s));
    assert_eq!(s.dofs, 1);
    assert!(
        s.edges
            .iter()
            .all(|e| e.model.kind() == ModelKind::Revolute)
    );
}

/// Objects for the spanning-tree tests (a yardstick of `segments` parts with distant pairs that
/// only a GP explains, the cabinet, the four-bar and what `extra` adds), and the options they
/// are fitted with.
fn tree_objects(
    seed: u64,
    segments: usize,
    extra: bool,
) -> (
    Vec<mantis_articulation::MultiTrack>,
    mantis_articulation::FitConfig,
) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut objects = vec![
        mantis_articulation::experiments::yardstick_track(segments, 10 * segments - 10, &mut rng),
        cabinet(30, &mut rng).0,
        four_bar(30, &mut rng).0,
    ];
    if extra {
        objects.push(open_yardstick(40, &mut rng).0);
    }
    let cfg = mantis_articulation::FitConfig {
        sigma_pos_m: 0.003,
        sigma_orient_rad: 1f64.to_radians(),
        ..Default::default()
    };
    (objects, cfg)
}

/// A pair whose GP `fit_pairs` leaves pending (its estimate without the hyper-parameter search
/// already beats every parametric candidate) gets, once asked for, the model and BIC that
/// `fit_and_select` selects; the spanning tree over the pending GPs' bounds is the one over
/// every pair's BIC. (A GP's parameters are its stored points' latent coordinates, so the
/// bound of a pending GP is low enough that the yardstick's tree asks for some of them.)
#[test]
fn pending_gp_pairs_select_what_the_full_fit_selects() {
    use mantis_articulation::fit_and_select;
    use mantis_articulation::relative_config;
    let (objects, cfg) = tree_objects(43, 6, true);
    for (k, mt) in objects.iter().enumerate() {
        let pairs = fit_pairs(mt, &cfg).unwrap();
        let pending = pairs.pairs.iter().filter(|p| !p.is_fitted()).count();
        let tree = pairs.spanning_tree();
        let fitted_for_tree = pairs.pairs.iter().filter(|p| !p.is_fitted()).count();
        if k == 0 {
            assert!(pending > 0, "the yardstick's distant pairs are GPs");
            assert!(fitted_for_tree <= pending);
        }
        for (e, pm) in pairs.pairs.iter().enumerate() {
            let (z, _) = mt.relative(pm.i, pm.j);
            let (want, _) = fit_and_select(&z, &relative_config(&z, &cfg)).unwrap();
            assert_eq!(pm.model().kind(), want.kind(), "object {k}, pair {e}");
            assert_eq!(pm.model().bic, want.bic, "object {k}, pair {e}");
        }
        assert_eq!(
            tree,
            minimum_spanning_tree(mt.parts.len(), &pairs.costs()),
            "object {k}"
        );
    }
}

/// The lazily evaluated spanning tree (GP fitted only while it could still enter the tree) is
/// the tree of the fully evaluated pair BICs, with the GP among the candidates.
#[test]
fn lazy_spanning_tree_equals_the_full_one() {
    use mantis_articulation::lazy_spanning_tree;
    let (objects, cfg) = tree_objects(41, 5, false);
    for (k, mt) in objects.iter().enumerate() {
        let pairs = fit_pairs(mt, &cfg).unwrap();
        let full = minimum_spanning_tree(mt.parts.len(), &pairs.costs());
        let lazy = lazy_spanning_tree(mt, &cfg).unwrap();
        assert_eq!(lazy.tree, full, "object {k}");
        assert_eq!(
            lazy.pairs,
            pairs.pairs.iter().map(|p| (p.i, p.j)).collect::<Vec<_>>()
        );
        // Every exactly fitted pair has the full fit's model and BIC.
        for (e, m) in lazy.models.iter().enumerate() {
            if let Some(m) = m {
                assert_eq!(m.bic, pairs.model(e).bic, "object {k}, pair {e}");
            }
        }
        for &e in &lazy.tree {
            assert!(lazy.models[e].is_some());
        }
        // On the yardstick the pairs two joints apart never need their GP for the tree.
        if k == 0 {
            assert!(lazy.models.iter().any(Option::is_none));
        }
    }
}

/// The pair fits and the graph scores run on several threads; the structure, its scores and
/// the number of graphs the search evaluated are the same, to the bit, for any thread count.
#[test]
fn structure_is_the_same_for_any_number_of_threads() {
    let mut rng = StdRng::seed_from_u64(8);
    let mt = mantis_articulation::experiments::yardstick_track(6, 40, &mut rng);
    let run = |threads: usize| {
        let cfg = mantis_articulation::FitConfig {
            sigma_pos_m: 0.002,
            sigma_orient_rad: 1f64.to_radians(),
            threads,
            ..Default::default()
        };
        let s = estimate_structure(&mt, &cfg).unwrap();
        let bits: Vec<u64> = s.dof_bics.iter().map(|b| b.to_bits()).collect();
        let edges: Vec<_> = s
            .edges
            .iter()
            .map(|e| (e.parent, e.child, e.model.kind(), e.model.bic.to_bits()))
            .collect();
        (
            edges,
            s.dofs,
            s.is_loop,
            s.bic.to_bits(),
            bits,
            s.evaluated_graphs,
        )
    };
    let one = run(1);
    for threads in [2, 3, 8] {
        assert_eq!(run(threads), one, "{threads} threads");
    }
}

/// With every candidate in the competition (the screw and the GP too, as `mantis structure`
/// runs by default), the four-bar is a loop of four hinges with one DOF, the yardstick a chain
/// of three hinges and the cabinet two drawers, for 20-100 frames and 12 seeds each. Without
/// its checks the screw takes hinges and drawers by choosing each observation's turn from its
/// noise along the axis (a drawer as a fine thread turning 20 times), and a hinge whose fitted
/// pitch moves it by just over 2σ.
#[test]
fn synthetic_objects_are_right_with_every_candidate() {
    let objects: [(&str, usize, bool, ModelKind); 3] = [
        ("four_bar", 1, true, ModelKind::Revolute),
        ("yardstick", 3, false, ModelKind::Revolute),
        ("cabinet", 2, false, ModelKind::Prismatic),
    ];
    let mut wrong = Vec::new();
    for (name, dofs, is_loop, link) in objects {
        for n in [20usize, 30, 50, 100] {
            for seed in 1..=12u64 {
                let (mt, sigma, _) = object(name, n, seed);
                let cfg = mantis_articulation::FitConfig {
                    sigma_pos_m: sigma,
                    sigma_orient_rad: 1f64.to_radians(),
                    ..Default::default()
                };
                let s = estimate_structure(&mt, &cfg).unwrap();
                let kinds: Vec<_> = s.edges.iter().map(|e| e.model.kind()).collect();
                if s.dofs != dofs || s.is_loop != is_loop || kinds.iter().any(|&k| k != link) {
                    wrong.push(format!(
                        "{name} n={n} seed={seed}: {} dofs, loop {}, {kinds:?}",
                        s.dofs, s.is_loop
                    ));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

/// One part observation in ten replaced by a gross outlier (up to ±0.5 m on each axis): the
/// four-bar is still found as a loop with one DOF, and the yardstick and cabinet keep their
/// trees, over 40 and 100 frames and 8 seeds (one miss in the 48 runs is allowed: a tree can
/// score within a few BIC of the loop when a third of the frames hold an outlier). Each frame's
/// pose graph is solved again without the parts beyond the inlier radius (least squares had
/// let one outlier spoil every part of its frame), and the loop's PCA comes from the frames
/// whose parts are all explained; before, the four-bar came out as a tree in all 16 runs.
#[test]
fn structures_survive_gross_outliers() {
    use rand::RngExt;
    let mut wrong = Vec::new();
    for (name, dofs, is_loop) in OBJECTS {
        for n in [40usize, 100] {
            for seed in 1..=8u64 {
                let (mut mt, sigma, mut rng) = object(name, n, seed);
                for o in mt.frames.iter_mut().flatten().flatten() {
                    if rng.random_range(0.0..1.0) < 0.1 {
                        o.position_m +=
                            nalgebra::Vector3::from_fn(|_, _| rng.random_range(-0.5..0.5));
                    }
                }
                if let Some(got) = misfit(&mt, sigma, 1.0, dofs, is_loop) {
                    wrong.push(format!("{name} n={n} seed={seed}: {got}"));
                }
            }
        }
    }
    assert!(wrong.len() <= 1, "{wrong:#?}");
}

/// At checkerboard-like noise on every part (5 mm / 2° and 1 cm / 3° added to the objects'
/// own), fitted with that noise: the four-bar is a loop with one DOF, the yardstick a tree
/// with three and the cabinet a tree with two, for 20-100 frames and 8 seeds. A pair's relative
/// position also carries the parent's turn over the distance between the parts (σ_r·d, see
/// `structure::relative_config`); fitted at σ_pos alone, 0-14 of each object's 24 runs were
/// right at 5 mm / 2°. One miss in the 144 runs is allowed: at 1 cm / 3° over 40 frames, the
/// yardstick's joints, unfolded one at a time, let a two-hop pair pass for a hinge, and the loop
/// it closes scores 34 BIC better than the tree (the search, trying well-fitting links first,
/// finds it; the same score had ranked it first before).
#[test]
fn structures_are_right_at_checkerboard_noise() {
    use mantis_articulation::Pose;
    use mantis_articulation::synth::perturb;
    let mut wrong = Vec::new();
    for (extra_pos_m, extra_deg) in [(0.005, 2.0), (0.01, 3.0)] {
        for (name, dofs, is_loop) in OBJECTS {
            for n in [20usize, 40, 100] {
                for seed in 1..=8u64 {
                    let (mut mt, _, mut rng) = object(name, n, seed);
                    for o in mt.frames.iter_mut().flatten().flatten() {
                        let pose = Pose::new(o.position_m, o.rotation.unwrap());
                        let p = perturb(&pose, extra_pos_m, f64::to_radians(extra_deg), &mut rng);
                        (o.position_m, o.rotation) = (p.translation_m, Some(p.rotation));
                    }
                    if let Some(got) = misfit(&mt, extra_pos_m, extra_deg, dofs, is_loop) {
                        wrong.push(format!(
                            "{name} {extra_pos_m} m / {extra_deg}° n={n} seed={seed}: {got}"
                        ));
                    }
                }
            }
        }
    }
    assert!(wrong.len() <= 1, "{wrong:#?}");
}

/// A yardstick of ten segments unfolded joint by joint is a chain of nine hinges with nine
/// DOFs (no loop), for 60 and 100 frames: objects of many parts are searched on fewer frames
/// (`structure::search_frames`, 30 for ten parts), which must still keep their trees.
#[test]
fn ten_part_yardstick_is_a_chain_of_nine_hinges() {
    use mantis_articulation::search_frames;
    assert_eq!(search_frames(4), 40);
    assert_eq!(search_frames(10), 30);
    let mut wrong = Vec::new();
    for n in [60usize, 100] {
        for seed in 1..=3u64 {
            let mut rng = StdRng::seed_from_u64(seed);
            let (mt, sigma) = yardstick(9, n, &mut rng);
            let cfg = mantis_articulation::FitConfig {
                sigma_pos_m: sigma,
                sigma_orient_rad: 1f64.to_radians(),
                ..Default::default()
            };
            let s = estimate_structure(&mt, &cfg).unwrap();
            let chain = sorted_links(&s)
                == (0..9)
                    .map(|i| (i, i + 1, ModelKind::Revolute))
                    .collect::<Vec<_>>();
            if !chain || s.dofs != 9 || s.is_loop {
                wrong.push(format!("n={n} seed={seed}: {}", described(&s)));
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

/// A four-bar with a tail of six hinged segments hanging from its ground (ten parts, searched
/// on 30 frames): still the loop of four hinges with the tail's chain of six, for 60 and 100
/// frames. (Its DOFs come out 6, not 1 + 6: in this motion the seventh is within the noise; see
/// the report's "Not done".)
#[test]
fn four_bar_with_a_six_segment_tail_keeps_its_loop() {
    use mantis_articulation::MultiTrack;
    use mantis_articulation::synth::perturb;
    use mantis_articulation::{Observation, Pose};
    use nalgebra::{UnitQuaternion, Vector3};
    use rand::RngExt;
    let at = |x: f64, y: f64, yaw: f64| {
        Pose::new(
            Vector3::new(x, y, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        )
    };
    let mut wrong = Vec::new();
    for n in [60usize, 100] {
        for seed in 1..=3u64 {
            let mut rng = StdRng::seed_from_u64(seed);
            let w = Pose::new(
                Vector3::new(0.8, -0.3, 0.9),
                UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5),
            );
            let window = (n / 6) as f64;
            let mut rows = Vec::new();
            for k in 0..n {
                let th =
                    0.9 + 0.5 * (k as f64 / n as f64 * 9.0).sin() + rng.random_range(-0.05..0.05);
                let mut poses = vec![
                    w.compose(&at(0.2, -0.05, 0.0)),
                    w.compose(&at(0.0, 0.0, th)).compose(&at(0.15, 0.0, 0.0)),
                    w.compose(&at(0.3 * th.cos(), 0.3 * th.sin(), 0.0))
                        .compose(&at(0.2, 0.02, 0.0)),
                    w.compose(&at(0.4, 0.0, th)).compose(&at(0.15, 0.0, 0.0)),
                ];
                // The tail: from the ground's far end, away from the linkage.
                let mut joint = w.compose(&at(0.0, -0.1, std::f64::consts::PI));
                for a in 0..6 {
                    let q = ((k as f64 - window * a as f64) / window).clamp(0.0, 1.0) * 1.0;
                    joint = joint.compose(&at(0.2, 0.0, q));
                    poses.push(joint.compose(&at(0.1, 0.0, 0.0)));
                }
                for (i, p) in poses.iter().enumerate() {
                    let o = perturb(p, 0.002, 0.1f64.to_radians(), &mut rng);
                    rows.push((k as f64 * 0.1, format!("p{i}"), Observation::pose(&o)));
                }
            }
            let mt = MultiTrack::from_rows(rows);
            let cfg = mantis_articulation::FitConfig {
                sigma_pos_m: 0.002,
                sigma_orient_rad: 1f64.to_radians(),
                ..Default::default()
            };
            let s = estimate_structure(&mt, &cfg).unwrap();
            let hinge = ModelKind::Revolute;
            let mut want = vec![(0, 1, hinge), (0, 3, hinge), (0, 4, hinge), (1, 2, hinge)];
            want.push((2, 3, hinge));
            want.extend((4..9).map(|i| (i, i + 1, hinge)));
            if !s.is_loop || sorted_links(&s) != want {
                wrong.push(format!("n={n} seed={seed}: {}", described(&s)));
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}
