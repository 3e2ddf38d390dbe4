//! Life-long adaptation (sec. 3.3, 3.4.2-3.4.4): recovery after a blocked joint and a tool
//! change (Table 3.1), control of a deformed arm (Table 3.2).

use mantis_bodyschema::experiments::{
    ControlSpec, FaultKind, RecoverySpec, deformed_control, recovery,
};
use mantis_bodyschema::rand::SeedableRng;
use mantis_bodyschema::rand::rngs::StdRng;
use mantis_bodyschema::synthetic::{CameraNoise, Fault, SyntheticRobot};
use mantis_bodyschema::{
    AdaptConfig, Adaptive, FlaggedEdge, LearnConfig, LearnError, Origin, Regressor, Replacement,
};

fn few_runs(kind: FaultKind) -> RecoverySpec {
    RecoverySpec {
        runs: 4,
        ..RecoverySpec::thesis(kind)
    }
}

#[test]
fn a_blocked_joint_is_repaired_after_the_patience_and_recalled_at_once() {
    // Thesis: 16.5 ± 1.2 steps the first time (15 of them the patience), 0.45 ± 0.86 on
    // recurrence, 0.65 ± 1.15 on repair.
    let r = recovery(&few_runs(FaultKind::BlockedJoint));
    assert_eq!(r.unrecovered_runs, 0);
    let patience = AdaptConfig::default().patience_steps as f64;
    assert!(
        r.first_occurrence.mean >= patience - 2.0 && r.first_occurrence.mean <= patience + 5.0,
        "{:?}",
        r.first_occurrence
    );
    assert!(r.restore.mean <= 2.0, "{:?}", r.restore);
    assert!(r.second_occurrence.mean <= 2.0, "{:?}", r.second_occurrence);
    // Recall is faster than learning.
    assert!(r.second_occurrence.mean < r.first_occurrence.mean / 4.0);
    // Intact blocks are predicted by the engineered model again.
    assert!(r.gripper_error_m_by_block[2].mean < 1e-6);
    assert!(
        r.gripper_error_m_by_block[1].mean < 0.06,
        "{:?}",
        r.gripper_error_m_by_block
    );
}

#[test]
fn a_tool_change_is_repaired_and_recalled() {
    let r = recovery(&few_runs(FaultKind::ToolChange));
    assert_eq!(r.unrecovered_runs, 0);
    assert!(r.first_occurrence.mean <= 25.0, "{:?}", r.first_occurrence);
    assert!(
        r.second_occurrence.mean < r.first_occurrence.mean / 2.0,
        "{:?}",
        r.second_occurrence
    );
    assert!(r.models_sampled_first.mean >= 1.0);
}

#[test]
fn adaptive_control_of_a_bent_arm_beats_the_static_model() {
    // Thesis Table 3.2: 0.007 (intact, static), 0.189 (deformed, static), 0.015 m (deformed,
    // adaptive).
    let spec = ControlSpec {
        runs: 3,
        ..ControlSpec::thesis()
    };
    let r = deformed_control(&spec);
    assert!(r.intact_static.mean < 0.007, "{:?}", r.intact_static);
    assert!(r.deformed_static.mean > 0.15, "{:?}", r.deformed_static);
    assert!(r.deformed_adaptive.mean < 0.04, "{:?}", r.deformed_adaptive);
    assert_eq!(r.adaptive_valid_runs, 3);
}

#[test]
fn from_nothing_it_learns_a_schema_and_flags_what_changes() {
    let robot = SyntheticRobot::two_dof();
    let camera = CameraNoise::gaussian(0.005, 0.5f64.to_radians());
    let cfg = AdaptConfig {
        learn: LearnConfig {
            sigma_pos_m: 0.005,
            sigma_orient_rad: 0.5f64.to_radians(),
            ..LearnConfig::default()
        },
        ..AdaptConfig::default()
    };
    let mut adaptive = Adaptive::new(5, 2, None, cfg).unwrap();
    let mut rng = StdRng::seed_from_u64(4);
    let mut learned_at = None;
    for t in 0..30 {
        let a = robot.random_action(&mut rng);
        let step = adaptive.push(robot.observe(&a, &camera, &mut rng)).unwrap();
        if step.learned_from_scratch {
            learned_at = Some(t);
        }
    }
    assert!(learned_at.is_some_and(|t| t < 15), "{learned_at:?}");
    assert!(robot.structure_matches(adaptive.schema().unwrap(), &[]));
    // Block the elbow: the edge on q2 is flagged, and only that one.
    let blocked = robot.with_fault(&Fault::BlockedJoint {
        action: 1,
        at_rad: 1.2,
    });
    let mut flagged = Vec::new();
    let mut replaced = false;
    for _ in 0..40 {
        let a = robot.random_action(&mut rng);
        let step = adaptive
            .push(blocked.observe(&a, &camera, &mut rng))
            .unwrap();
        flagged.extend(step.flagged.iter().map(|f| f.actions.clone()));
        replaced |= !step.replacements.is_empty();
    }
    assert!(!flagged.is_empty());
    assert!(flagged.iter().all(|a| a == &vec![1]), "{flagged:?}");
    assert!(replaced);
    assert!(adaptive.history().len() > 4);
}

#[test]
fn a_sample_of_the_wrong_shape_is_refused() {
    let mut adaptive = Adaptive::new(5, 2, None, AdaptConfig::default()).unwrap();
    let robot = SyntheticRobot::two_dof();
    let mut rng = StdRng::seed_from_u64(1);
    let mut s = robot.observe(&[0.0, 0.0], &CameraNoise::noise_free(), &mut rng);
    s.action.push(0.0);
    assert!(matches!(
        adaptive.push(s),
        Err(LearnError::ActionLength {
            expected: 2,
            got: 3,
            ..
        })
    ));
    assert!(
        Adaptive::new(
            5,
            2,
            None,
            AdaptConfig {
                test_window: 0,
                ..AdaptConfig::default()
            }
        )
        .is_err()
    );
}

#[test]
fn an_engineered_start_stays_engineered_while_nothing_changes() {
    for (robot, seed) in [
        (SyntheticRobot::two_dof(), 11),
        (SyntheticRobot::seven_dof(), 12),
    ] {
        let camera = CameraNoise::gaussian(0.01, 1f64.to_radians());
        let cfg = AdaptConfig {
            learn: LearnConfig {
                sigma_pos_m: 0.01,
                sigma_orient_rad: 1f64.to_radians(),
                ..LearnConfig::default()
            },
            flag_pos_m: 0.05,
            flag_orient_rad: 8f64.to_radians(),
            ..AdaptConfig::default()
        };
        let engineered = robot.engineered_schema().unwrap();
        let mut adaptive = Adaptive::new(
            robot.n_parts,
            robot.n_actions,
            Some(engineered.clone()),
            cfg,
        )
        .unwrap();
        let mut rng = StdRng::seed_from_u64(seed);
        for _ in 0..100 {
            let a = robot.random_action(&mut rng);
            let step = adaptive.push(robot.observe(&a, &camera, &mut rng)).unwrap();
            assert!(
                step.valid && step.replacements.is_empty() && !step.refined,
                "{} parts: {step:?}",
                robot.n_parts
            );
        }
        let schema = adaptive.schema().unwrap();
        assert!(
            schema
                .edges()
                .iter()
                .all(|m| matches!(m.regressor(), Regressor::Engineered(_)))
        );
        assert!(
            adaptive
                .history()
                .iter()
                .all(|h| h.origin == Origin::Initial)
        );
        assert_eq!(adaptive.history().len(), engineered.edges().len());
    }
}

#[test]
fn a_learned_schema_keeps_improving_while_valid() {
    let robot = SyntheticRobot::seven_dof();
    let camera = CameraNoise::gaussian(0.01, 1f64.to_radians());
    let cfg = AdaptConfig {
        learn: LearnConfig {
            sigma_pos_m: 0.01,
            sigma_orient_rad: 1f64.to_radians(),
            root: Some(0),
            ..LearnConfig::default()
        },
        flag_pos_m: 0.05,
        flag_orient_rad: 8f64.to_radians(),
        ..AdaptConfig::default()
    };
    let mut adaptive = Adaptive::new(robot.n_parts, robot.n_actions, None, cfg).unwrap();
    let mut rng = StdRng::seed_from_u64(21);
    let test: Vec<Vec<f64>> = (0..20).map(|_| robot.random_action(&mut rng)).collect();
    let error = |a: &Adaptive| {
        let s = a.schema().unwrap();
        test.iter()
            .map(|q| {
                let truth = robot.root_from_parts(q);
                (truth[7].translation.vector - s.predict(q, 7).unwrap().translation.vector).norm()
            })
            .sum::<f64>()
            / test.len() as f64
    };
    let mut early = None;
    let mut refined = 0;
    for t in 1..=100 {
        let a = robot.random_action(&mut rng);
        let step = adaptive.push(robot.observe(&a, &camera, &mut rng)).unwrap();
        refined += usize::from(step.refined);
        if t == 20 {
            early = Some(error(&adaptive));
        }
    }
    let late = error(&adaptive);
    assert!(refined > 20, "{refined}");
    assert!(robot.structure_matches(adaptive.schema().unwrap(), &[]));
    assert!(late < 0.6 * early.unwrap(), "{early:?} → {late}");
}

#[test]
fn the_engineered_model_is_back_within_a_few_samples_of_a_freed_joint() {
    let robot = SyntheticRobot::seven_dof();
    let camera = CameraNoise::gaussian(0.01, 1f64.to_radians());
    let cfg = AdaptConfig {
        learn: LearnConfig {
            sigma_pos_m: 0.01,
            sigma_orient_rad: 1f64.to_radians(),
            max_outlier_fraction: 0.1,
            ..LearnConfig::default()
        },
        flag_pos_m: 0.12,
        flag_orient_rad: 20f64.to_radians(),
        ..AdaptConfig::default()
    };
    let engineered = robot.engineered_schema().unwrap();
    let mut adaptive =
        Adaptive::new(robot.n_parts, robot.n_actions, Some(engineered), cfg).unwrap();
    let blocked = robot.with_fault(&Fault::BlockedJoint {
        action: 3,
        at_rad: 0.3,
    });
    let mut rng = StdRng::seed_from_u64(31);
    let is_engineered = |a: &Adaptive| {
        a.schema()
            .unwrap()
            .edges()
            .iter()
            .all(|m| matches!(m.regressor(), Regressor::Engineered(_)))
    };
    for _ in 0..60 {
        let a = robot.random_action(&mut rng);
        adaptive
            .push(blocked.observe(&a, &camera, &mut rng))
            .unwrap();
    }
    assert!(!is_engineered(&adaptive));
    let mut back = None;
    for t in 1..=30 {
        let a = robot.random_action(&mut rng);
        adaptive.push(robot.observe(&a, &camera, &mut rng)).unwrap();
        if is_engineered(&adaptive) {
            back = Some(t);
            break;
        }
    }
    eprintln!("engineered model back after {back:?} samples");
    assert!(back.is_some_and(|t| t <= 6), "{back:?}");
}

/// Mean error of the leaf's predicted position on fresh actions of `robot`.
fn leaf_error(adaptive: &Adaptive, robot: &SyntheticRobot, rng: &mut StdRng) -> f64 {
    let leaf = robot.n_parts - 1;
    let schema = adaptive.schema().unwrap();
    (0..20)
        .map(|_| {
            let q = robot.random_action(rng);
            let truth = robot.root_from_parts(&q)[leaf].translation.vector;
            (truth - schema.predict(&q, leaf).unwrap().translation.vector).norm()
        })
        .sum::<f64>()
        / 20.0
}

/// Pushes `n` samples of `robot` seen by `camera`; the flagged edges and replacements.
fn live(
    adaptive: &mut Adaptive,
    robot: &SyntheticRobot,
    camera: &CameraNoise,
    n: usize,
    rng: &mut StdRng,
) -> (Vec<FlaggedEdge>, Vec<Replacement>, bool) {
    let (mut flagged, mut replaced, mut valid) = (Vec::new(), Vec::new(), false);
    for _ in 0..n {
        let a = robot.random_action(rng);
        let step = adaptive.push(robot.observe(&a, camera, rng)).unwrap();
        flagged.extend(step.flagged);
        replaced.extend(step.replacements);
        valid = step.valid;
    }
    (flagged, replaced, valid)
}

/// The 4-DOF arm from its engineered schema with a quiet camera and tight flag bounds; the
/// camera as it sees all parts, and as it sees all but part 2.
fn four_dof_with_part_2_hidden() -> (SyntheticRobot, Adaptive, CameraNoise, CameraNoise) {
    let robot = SyntheticRobot::four_dof();
    let sigma = (0.005, 0.5f64.to_radians());
    let seen = CameraNoise::gaussian(sigma.0, sigma.1);
    let hidden = CameraNoise {
        occluded: vec![2],
        ..seen.clone()
    };
    let cfg = AdaptConfig {
        learn: LearnConfig {
            sigma_pos_m: sigma.0,
            sigma_orient_rad: sigma.1,
            ..LearnConfig::default()
        },
        flag_pos_m: 0.03,
        flag_orient_rad: 5f64.to_radians(),
        ..AdaptConfig::default()
    };
    let engineered = robot.engineered_schema().unwrap();
    let adaptive = Adaptive::new(robot.n_parts, robot.n_actions, Some(engineered), cfg).unwrap();
    (robot, adaptive, seen, hidden)
}

#[test]
fn a_fault_behind_a_marker_that_went_out_of_sight_is_found_through_the_hidden_part() {
    // A jammed joint can hide a link's marker for good: both of its edges then lack test
    // samples, and without the path around it the fault would go unnoticed.
    let (robot, mut adaptive, seen, hidden) = four_dof_with_part_2_hidden();
    let mut rng = StdRng::seed_from_u64(31);
    let (flagged, _, valid) = live(&mut adaptive, &robot, &seen, 20, &mut rng);
    assert!(flagged.is_empty() && valid);

    // q3 (part 2 → 3) jams and part 2 disappears with it.
    let jammed = robot.with_fault(&Fault::BlockedJoint {
        action: 2,
        at_rad: 0.9,
    });
    let before = leaf_error(&adaptive, &jammed, &mut rng);
    let (flagged, replaced, valid) = live(&mut adaptive, &jammed, &hidden, 40, &mut rng);
    assert!(!flagged.is_empty(), "the fault went unnoticed");
    assert!(
        flagged
            .iter()
            .all(|f| (f.parent, f.child, f.parent_inferred_from) == (2, 3, Some(1))),
        "{flagged:?}"
    );
    assert!(
        replaced
            .iter()
            .any(|r| (r.parent, r.child) == (2, 3) && !r.from_history),
        "{replaced:?}"
    );
    assert!(valid);
    let after = leaf_error(&adaptive, &jammed, &mut rng);
    assert!(before > 0.1 && after < 0.02, "{before} → {after}");

    // Freed and seen again: the engineered model comes back; jammed and hidden again: the
    // model learned for it is recalled through the hidden part.
    let (_, replaced, valid) = live(&mut adaptive, &robot, &seen, 30, &mut rng);
    assert!(
        valid && replaced.iter().any(|r| r.from_history),
        "{replaced:?}"
    );
    assert!(leaf_error(&adaptive, &robot, &mut rng) < 1e-6);
    let (_, replaced, valid) = live(&mut adaptive, &jammed, &hidden, 15, &mut rng);
    assert!(
        valid
            && replaced
                .iter()
                .all(|r| (r.parent, r.child, r.from_history) == (2, 3, true)),
        "{replaced:?}"
    );
    assert!(leaf_error(&adaptive, &jammed, &mut rng) < 0.02);
}

#[test]
fn a_fault_on_the_edge_into_a_hidden_part_is_repaired_from_the_child_side() {
    let (robot, mut adaptive, _, hidden) = four_dof_with_part_2_hidden();
    let mut rng = StdRng::seed_from_u64(32);
    // q2 (part 1 → 2) jams; part 2 is not seen.
    let jammed = robot.with_fault(&Fault::BlockedJoint {
        action: 1,
        at_rad: -0.6,
    });
    let before = leaf_error(&adaptive, &jammed, &mut rng);
    let (flagged, replaced, valid) = live(&mut adaptive, &jammed, &hidden, 45, &mut rng);
    assert!(!flagged.is_empty() && !replaced.is_empty(), "{flagged:?}");
    // The jammed joint's own edge is refitted (a constant), not the edge beyond it.
    assert!(
        replaced.iter().all(|r| (r.parent, r.child) == (1, 2)),
        "{replaced:?}"
    );
    assert!(valid);
    let after = leaf_error(&adaptive, &jammed, &mut rng);
    assert!(before > 0.1 && after < 0.02, "{before} → {after}");
}
