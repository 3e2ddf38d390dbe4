//! Learning a body schema from scratch (sec. 3.4.1): structure and accuracy against the
//! thesis's numbers, occlusion, outliers, and bad input.

use mantis_bodyschema::experiments::{LearningSpec, learning_curve};
use mantis_bodyschema::rand::SeedableRng;
use mantis_bodyschema::rand::rngs::StdRng;
use mantis_bodyschema::synthetic::{CameraNoise, SyntheticRobot};
use mantis_bodyschema::{LearnConfig, LearnError, Sample, learn};
use nalgebra::Isometry3;

#[test]
fn noise_free_two_dof_is_accurate_after_20_and_100_samples() {
    // Thesis: below 0.002 m and 1° after 20 samples, below 0.001 m and 0.2° after 100.
    let spec = LearningSpec {
        sizes: vec![20, 100],
        runs: 5,
        ..LearningSpec::two_dof_noise_free()
    };
    let curve = learning_curve(&spec);
    let (at20, at100) = (&curve.points[0], &curve.points[1]);
    assert_eq!(at20.structure_correct, 1.0);
    assert_eq!(at100.structure_correct, 1.0);
    assert!(at20.pos_error_m.mean < 0.002, "{:?}", at20.pos_error_m);
    assert!(
        at20.orient_error_deg.mean < 1.0,
        "{:?}",
        at20.orient_error_deg
    );
    assert!(at100.pos_error_m.mean < 0.001, "{:?}", at100.pos_error_m);
    assert!(
        at100.orient_error_deg.mean < 0.2,
        "{:?}",
        at100.orient_error_deg
    );
    // Control with the learned model lands on the targets.
    assert!(
        at100.control_error_m.mean < 0.001,
        "{:?}",
        at100.control_error_m
    );
}

#[test]
fn the_thesis_kernel_meets_the_same_noise_free_bounds() {
    let spec = LearningSpec {
        sizes: vec![20, 100],
        runs: 3,
        ..LearningSpec::two_dof_noise_free()
    }
    .with_kernel(mantis_bodyschema::Kernel::squared_exponential());
    let curve = learning_curve(&spec);
    let (at20, at100) = (&curve.points[0], &curve.points[1]);
    assert_eq!(at20.structure_correct, 1.0);
    assert!(
        at20.pos_error_m.mean < 0.002 && at20.orient_error_deg.mean < 1.0,
        "{at20:?}"
    );
    assert!(
        at100.pos_error_m.mean < 0.001 && at100.orient_error_deg.mean < 0.2,
        "{at100:?}"
    );
}

#[test]
fn noisy_two_dof_finds_its_structure_after_10_and_beats_the_camera_after_15() {
    let spec = LearningSpec {
        sizes: vec![10, 15, 20],
        runs: 10,
        ..LearningSpec::two_dof_noisy()
    };
    let curve = learning_curve(&spec);
    let (at10, at15, at20) = (&curve.points[0], &curve.points[1], &curve.points[2]);
    assert!(at10.structure_correct >= 0.9, "{}", at10.structure_correct);
    assert_eq!(at20.structure_correct, 1.0);
    // Thesis Fig. 3.10: after about 15 samples the prediction is better than the
    // observation.
    assert!(
        at15.pos_error_m.mean < at15.observation_error_m.mean,
        "{} vs {}",
        at15.pos_error_m.mean,
        at15.observation_error_m.mean
    );
    assert!(at20.pos_error_m.mean < 0.8 * at20.observation_error_m.mean);
}

#[test]
fn ten_parts_with_x4_occluded_are_bridged_by_a_two_action_model() {
    let spec = LearningSpec {
        sizes: vec![10, 100],
        runs: 3,
        ..LearningSpec::seven_dof_occluded()
    };
    let curve = learning_curve(&spec);
    assert_eq!(curve.points[0].structure_correct, 1.0);
    assert_eq!(curve.points[1].structure_correct, 1.0);
    assert!(
        curve.points[1].pos_error_m.mean < 0.001,
        "{:?}",
        curve.points[1].pos_error_m
    );

    let robot = SyntheticRobot::seven_dof();
    let camera = CameraNoise {
        occluded: vec![3],
        ..CameraNoise::noise_free()
    };
    let mut rng = StdRng::seed_from_u64(5);
    let samples = robot.babble(10, &camera, &mut rng);
    let schema = learn(&samples, &spec.learn).unwrap();
    assert_eq!(schema.excluded_parts(), &[3]);
    assert_eq!(schema.edges().len(), 8);
    let bridge = schema
        .edges()
        .iter()
        .find(|e| {
            let mut pair = [e.parent(), e.child()];
            pair.sort_unstable();
            pair == [2, 4]
        })
        .expect("an edge between x3 and x5");
    assert_eq!(bridge.actions(), &[1, 2]);
    // Prediction of the occluded part is refused, not invented.
    assert!(schema.predict(&samples[0].action, 3).is_err());
}

#[test]
fn twenty_percent_outliers_do_not_break_the_structure() {
    let spec = LearningSpec {
        sizes: vec![100],
        runs: 3,
        ..LearningSpec::seven_dof_outliers(0.2)
    };
    let curve = learning_curve(&spec);
    assert_eq!(curve.points[0].structure_correct, 1.0);
    assert!(
        curve.points[0].pos_error_m.mean < 0.02,
        "{:?}",
        curve.points[0].pos_error_m
    );
}

#[test]
fn without_robust_fitting_outliers_do_break_it() {
    // The same data, least squares on everything and no outlier allowance: the test above is
    // not passing by accident.
    let spec = LearningSpec::seven_dof_outliers(0.2);
    let learn_cfg = LearnConfig {
        // The structure needs no model on two actions; stopping there keeps the failing
        // search short.
        max_complexity: 1,
        robust_iterations: 0,
        max_outlier_fraction: 0.0,
        ..spec.learn.clone()
    };
    let spec = LearningSpec {
        sizes: vec![100],
        runs: 3,
        learn: learn_cfg,
        ..spec
    };
    assert!(learning_curve(&spec).points[0].structure_correct < 1.0);
}

#[test]
fn the_root_is_the_most_observed_part_unless_given() {
    let robot = SyntheticRobot::two_dof();
    let mut rng = StdRng::seed_from_u64(2);
    let mut samples = robot.babble(30, &CameraNoise::noise_free(), &mut rng);
    for s in samples.iter_mut().step_by(3) {
        s.observed[0] = None;
        s.observed[1] = None;
    }
    let cfg = LearnConfig {
        sigma_pos_m: 0.005,
        sigma_orient_rad: 0.5f64.to_radians(),
        ..LearnConfig::default()
    };
    let schema = learn(&samples, &cfg).unwrap();
    assert_eq!(schema.root(), 2);
    let given = learn(
        &samples,
        &LearnConfig {
            root: Some(0),
            ..cfg.clone()
        },
    )
    .unwrap();
    assert_eq!(given.root(), 0);
    // Both predict the same relative pose between the trunk and the gripper.
    let a = &samples[1].action;
    let rel = |s: &mantis_bodyschema::BodySchema| {
        s.predict(a, 0).unwrap().inv_mul(&s.predict(a, 4).unwrap())
    };
    assert!((rel(&schema).translation.vector - rel(&given).translation.vector).norm() < 1e-6);
}

#[test]
fn bad_input_is_a_typed_error() {
    let cfg = LearnConfig::default();
    assert_eq!(learn(&[], &cfg).unwrap_err(), LearnError::NoSamples);
    let ok = Sample {
        action: vec![0.0, 0.1],
        observed: vec![
            Some(Isometry3::identity()),
            Some(Isometry3::translation(0.1, 0.0, 0.0)),
        ],
    };
    let short = Sample {
        action: vec![0.0],
        ..ok.clone()
    };
    assert!(matches!(
        learn(&[ok.clone(), short], &cfg),
        Err(LearnError::ActionLength {
            sample: 1,
            expected: 2,
            got: 1
        })
    ));
    let nan = Sample {
        action: vec![0.0, f64::NAN],
        ..ok.clone()
    };
    assert!(matches!(
        learn(&[ok.clone(), nan], &cfg),
        Err(LearnError::NonFiniteAction {
            sample: 1,
            action: 1,
            ..
        })
    ));
    let mut bad_pose = ok.clone();
    bad_pose.observed[1] = Some(Isometry3::translation(f64::NAN, 0.0, 0.0));
    assert!(matches!(
        learn(&[bad_pose], &cfg),
        Err(LearnError::NonFinitePose { sample: 0, part: 1 })
    ));
    let mut blind = ok.clone();
    blind.observed = vec![Some(Isometry3::identity()), None];
    assert!(matches!(
        learn(&[blind], &cfg),
        Err(LearnError::TooFewObservedParts { .. })
    ));
    assert!(matches!(
        learn(
            std::slice::from_ref(&ok),
            &LearnConfig {
                root: Some(5),
                ..cfg.clone()
            }
        ),
        Err(LearnError::RootOutOfRange { root: 5, .. })
    ));
    assert!(matches!(
        learn(
            &[ok],
            &LearnConfig {
                sigma_pos_m: -1.0,
                ..cfg
            }
        ),
        Err(LearnError::InvalidConfig {
            field: "sigma_pos_m",
            ..
        })
    ));
}

#[test]
fn too_few_samples_for_any_tree_say_which_components_remain() {
    let robot = SyntheticRobot::seven_dof();
    let camera = CameraNoise {
        occluded: vec![3],
        ..CameraNoise::noise_free()
    };
    let mut rng = StdRng::seed_from_u64(9);
    let samples = robot.babble(5, &camera, &mut rng);
    let cfg = LearnConfig {
        sigma_pos_m: 0.005,
        sigma_orient_rad: 0.5f64.to_radians(),
        ..LearnConfig::default()
    };
    match learn(&samples, &cfg) {
        Err(LearnError::NoSpanningTree { components, .. }) => {
            assert!(components.len() >= 2);
            assert!(components.iter().all(|c| !c.contains(&3)));
        }
        other => panic!("expected no spanning tree, got {other:?}"),
    }
}
