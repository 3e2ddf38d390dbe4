//! The body schema as a model: forward kinematics and Jacobian against `mantis_math`, control,
//! engineered schemas, diagnostics, the least-squares baseline, reports.

use mantis_bodyschema::experiments::{BaselineSpec, calibration_baseline};
use mantis_bodyschema::rand::SeedableRng;
use mantis_bodyschema::rand::rngs::StdRng;
use mantis_bodyschema::synthetic::{CameraNoise, SyntheticRobot};
use mantis_bodyschema::{
    BodySchema, LearnConfig, LocalModel, ReachConfig, SchemaError, UnderConstrained, diagnose,
    learn, reach,
};
use mantis_math::{ChainJoint, JointKind, KinematicChain};
use nalgebra::{Isometry3, Vector3};

/// A 3-joint chain of `mantis_math`, with markers off the link frames.
fn chain() -> (KinematicChain, Vec<Isometry3<f64>>) {
    let joint = |name: &str, xyz: [f64; 3], axis: Vector3<f64>| ChainJoint {
        name: name.into(),
        kind: JointKind::Revolute,
        parent_from_joint: Isometry3::translation(xyz[0], xyz[1], xyz[2]),
        axis: nalgebra::Unit::new_normalize(axis),
        limits: Some([-2.0, 2.0]),
        child_link: format!("{name}_link"),
    };
    let chain = KinematicChain {
        name: "three".into(),
        base_from_root: Isometry3::identity(),
        joints: vec![
            joint("a", [0.0, 0.0, 0.1], Vector3::z()),
            joint("b", [0.0, 0.0, 0.3], Vector3::y()),
            joint("c", [0.3, 0.0, 0.0], Vector3::y()),
        ],
        last_from_tool: Isometry3::identity(),
    };
    let markers = vec![
        Isometry3::identity(),
        Isometry3::translation(0.02, 0.0, 0.0),
        Isometry3::translation(0.1, 0.02, 0.0),
        Isometry3::translation(0.2, 0.0, 0.0),
    ];
    (chain, markers)
}

fn noise_free_cfg() -> LearnConfig {
    LearnConfig {
        sigma_pos_m: 0.005,
        sigma_orient_rad: 0.5f64.to_radians(),
        ..LearnConfig::default()
    }
}

#[test]
fn learned_forward_model_and_jacobian_match_the_chain() {
    let (chain, markers) = chain();
    let robot = SyntheticRobot::from_chain(&chain, &markers);
    let mut rng = StdRng::seed_from_u64(3);
    let samples = robot.babble(40, &CameraNoise::noise_free(), &mut rng);
    let schema = learn(&samples, &noise_free_cfg()).unwrap();
    assert!(robot.structure_matches(&schema, &[]));
    assert_eq!(schema.root(), 0);
    let q = [0.4, -0.7, 1.1];
    // The last part's marker sits 0.2 m along the last link: compare its position with the
    // chain's forward kinematics and the translational rows of its geometric Jacobian taken
    // at that point.
    let mut tool_chain = chain.clone();
    tool_chain.last_from_tool = markers[3];
    let fk = tool_chain.fk(&q).unwrap();
    let predicted = schema.predict(&q, 3).unwrap();
    assert!((fk.translation.vector - predicted.translation.vector).norm() < 1e-6);
    assert!(fk.rotation.angle_to(&predicted.rotation) < 1e-6);
    let expected = tool_chain.jacobian(&q);
    let jac = schema.position_jacobian(&q, 3).unwrap();
    for c in 0..3 {
        for r in 0..3 {
            assert!(
                (expected[(r, c)] - jac[(r, c)]).abs() < 1e-5,
                "{expected} vs {jac}"
            );
        }
    }
    // Every part at once agrees with one at a time.
    let all = schema.predict_all(&q).unwrap();
    assert!((all[3].unwrap().translation.vector - predicted.translation.vector).norm() < 1e-12);
}

#[test]
fn reach_controls_a_part_to_a_target_within_limits() {
    let (chain, markers) = chain();
    let robot = SyntheticRobot::from_chain(&chain, &markers);
    let schema = robot.engineered_schema().unwrap();
    let limits = vec![[-2.0, 2.0]; 3];
    let goal = [0.9, 0.3, -0.8];
    let target = robot.root_from_parts(&goal)[3].translation.vector;
    let r = reach(
        &schema,
        3,
        target,
        &[0.0; 3],
        &limits,
        &ReachConfig::default(),
    )
    .unwrap();
    assert!(r.converged, "{r:?}");
    let reached = robot.root_from_parts(&r.action)[3].translation.vector;
    assert!((reached - target).norm() < 1e-3);
    assert!(r.action.iter().all(|a| (-2.0..=2.0).contains(a)));
    // Out of reach: the best effort, not converged.
    let far = reach(
        &schema,
        3,
        Vector3::new(5.0, 0.0, 0.0),
        &[0.0; 3],
        &limits,
        &ReachConfig::default(),
    )
    .unwrap();
    assert!(!far.converged && far.predicted_error_m > 4.0);
    // Bad input.
    assert!(matches!(
        reach(
            &schema,
            3,
            target,
            &[0.0; 2],
            &limits,
            &ReachConfig::default()
        ),
        Err(SchemaError::ActionLength {
            expected: 3,
            got: 2
        })
    ));
    assert!(matches!(
        reach(
            &schema,
            3,
            target,
            &[0.0; 3],
            &limits[..2],
            &ReachConfig::default()
        ),
        Err(SchemaError::LimitsLength { .. })
    ));
    assert!(matches!(
        reach(
            &schema,
            3,
            Vector3::new(f64::NAN, 0.0, 0.0),
            &[0.0; 3],
            &limits,
            &ReachConfig::default()
        ),
        Err(SchemaError::NonFiniteTarget { .. })
    ));
    assert!(matches!(
        reach(
            &schema,
            3,
            target,
            &[0.0; 3],
            &[[1.0, -1.0]; 3],
            &ReachConfig::default()
        ),
        Err(SchemaError::BadLimits { action: 0, .. })
    ));
}

#[test]
fn engineered_schemas_must_be_trees() {
    let rigid =
        |p, c| LocalModel::engineered(p, c, vec![], |_| Isometry3::translation(0.1, 0.0, 0.0));
    let ok = BodySchema::from_engineered(3, 0, 0, vec![rigid(1, 2), rigid(0, 1)]).unwrap();
    // Ordered parents first whatever the input order.
    assert_eq!(ok.edges()[0].child(), 1);
    let p = ok.predict(&[], 2).unwrap();
    assert!((p.translation.vector.x - 0.2).abs() < 1e-12);
    assert!(matches!(
        BodySchema::from_engineered(3, 0, 0, vec![rigid(0, 1), rigid(2, 1)]),
        Err(SchemaError::NotATree { .. })
    ));
    assert!(matches!(
        BodySchema::from_engineered(3, 0, 0, vec![rigid(1, 2), rigid(2, 1)]),
        Err(SchemaError::NotATree { .. })
    ));
    assert!(matches!(
        BodySchema::from_engineered(
            3,
            1,
            0,
            vec![LocalModel::engineered(0, 1, vec![4], |_| {
                Isometry3::identity()
            })]
        ),
        Err(SchemaError::ActionOutOfRange { action: 4, .. })
    ));
    // A part left out is excluded, and asking for it is an error naming the parts there are.
    let partial = BodySchema::from_engineered(3, 0, 0, vec![rigid(0, 1)]).unwrap();
    assert_eq!(partial.excluded_parts(), &[2]);
    assert!(matches!(
        partial.predict(&[], 2),
        Err(SchemaError::PartNotInSchema { part: 2, .. })
    ));
    // A regressor that returns NaN is caught.
    let bad = BodySchema::from_engineered(
        2,
        1,
        0,
        vec![LocalModel::engineered(0, 1, vec![0], |_| {
            Isometry3::translation(f64::NAN, 0.0, 0.0)
        })],
    )
    .unwrap();
    assert!(matches!(
        bad.predict(&[0.0], 1),
        Err(SchemaError::NonFinitePrediction { edge: 0, .. })
    ));
    assert!(matches!(
        bad.predict(&[f64::INFINITY], 1),
        Err(SchemaError::NonFiniteAction { .. })
    ));
}

#[test]
fn reports_serialise_without_the_regressors() {
    let robot = SyntheticRobot::two_dof();
    let mut rng = StdRng::seed_from_u64(8);
    let samples = robot.babble(20, &CameraNoise::noise_free(), &mut rng);
    let schema = learn(&samples, &noise_free_cfg()).unwrap();
    let json = serde_json::to_value(schema.report()).unwrap();
    assert_eq!(json["edges"].as_array().unwrap().len(), 4);
    assert_eq!(json["edges"][0]["regressor"], "gp");
    assert!(json["edges"][1]["quality"]["valid"].as_bool().unwrap());
    let engineered = serde_json::to_value(robot.engineered_schema().unwrap().report()).unwrap();
    assert_eq!(engineered["edges"][1]["regressor"], "engineered");
    assert!(engineered["edges"][1]["quality"].is_null());
}

#[test]
fn diagnostics_name_unseen_parts_unexplored_actions_and_misfits() {
    let robot = SyntheticRobot::two_dof();
    let camera = CameraNoise {
        occluded: vec![4],
        ..CameraNoise::noise_free()
    };
    let mut rng = StdRng::seed_from_u64(6);
    let mut samples = robot.babble(30, &camera, &mut rng);
    let cfg = noise_free_cfg();
    let schema = learn(&samples, &cfg).unwrap();
    let d = diagnose(Some(&schema), &samples, &cfg);
    assert_eq!(d.unobserved_parts, vec![4]);
    assert!(d.under_constrained.is_empty(), "{:?}", d.under_constrained);
    assert!(
        d.edges
            .iter()
            .all(|e| e.rms_pos_sigma < 0.1 && e.n_beyond_bound == 0),
        "{:?}",
        d.edges
    );
    // The shoulder barely moved: its model is flagged as degenerate.
    for s in &mut samples {
        s.action[0] = 0.3 + 1e-4 * s.action[0];
    }
    let d = diagnose(Some(&schema), &samples, &cfg);
    assert!(
        d.under_constrained
            .iter()
            .any(|u| matches!(u, UnderConstrained::DegenerateSpread { action: 0, .. })),
        "{:?}",
        d.under_constrained
    );
    // The old schema does not explain the new data of the shoulder.
    assert!(
        d.edges
            .iter()
            .any(|e| e.actions == vec![0] && e.n_beyond_bound > 0)
    );
    // Unreadable input is reported, not panicked on.
    samples[3].action.pop();
    let d = diagnose(Some(&schema), &samples, &cfg);
    assert!(d.input_error.unwrap().contains("sample 3"));
    let d = diagnose(None, &samples[..2], &cfg);
    assert!(d.input_error.is_none() && d.edges.is_empty());
}

#[test]
fn least_squares_calibration_needs_the_structure_but_fits_as_well() {
    let spec = BaselineSpec {
        runs: 2,
        ..BaselineSpec::two_dof_noise_free()
    };
    let r = calibration_baseline(&spec);
    assert!(
        r.nominal_pos_error_m.mean > 0.02,
        "{:?}",
        r.nominal_pos_error_m
    );
    assert!(
        r.calibrated_pos_error_m.mean < 1e-4,
        "{:?}",
        r.calibrated_pos_error_m
    );
    assert!(
        r.learned_pos_error_m.mean < 1e-4,
        "{:?}",
        r.learned_pos_error_m
    );
    let noisy = calibration_baseline(&BaselineSpec {
        runs: 2,
        ..BaselineSpec::two_dof_noisy()
    });
    // With noise both are far better than the nominal model and within a factor of two of
    // each other (the calibration has fewer free parameters).
    assert!(noisy.calibrated_pos_error_m.mean < 0.5 * noisy.nominal_pos_error_m.mean);
    assert!(noisy.learned_pos_error_m.mean < 2.0 * noisy.calibrated_pos_error_m.mean);
}
