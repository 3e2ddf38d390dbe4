//! The chapter's experiments at the thesis's protocol sizes (20 runs), asserting its numbers
//! where this implementation reaches them. Slow in a debug build, so ignored by default; run
//! with `cargo test --release -p mantis-bodyschema --test full_protocols -- --ignored`.

use mantis_bodyschema::experiments::{
    BaselineSpec, ControlSpec, FaultKind, LearningSpec, RecoverySpec, calibration_baseline,
    deformed_control, learning_curve, recovery,
};

fn point(
    c: &mantis_bodyschema::experiments::LearningCurve,
    n: usize,
) -> &mantis_bodyschema::experiments::CurvePoint {
    c.points.iter().find(|p| p.n_train == n).unwrap()
}

#[test]
#[ignore = "20 runs of every training size: seconds in release, minutes in debug"]
fn fig_3_10_and_the_noise_free_2_dof_numbers() {
    let noisy = learning_curve(&LearningSpec::two_dof_noisy());
    assert!(point(&noisy, 10).structure_correct >= 0.9);
    assert_eq!(point(&noisy, 20).structure_correct, 1.0);
    let at15 = point(&noisy, 15);
    assert!(at15.pos_error_m.mean < at15.observation_error_m.mean);
    let free = learning_curve(&LearningSpec::two_dof_noise_free());
    assert!(
        point(&free, 20).pos_error_m.mean < 0.002 && point(&free, 20).orient_error_deg.mean < 1.0
    );
    assert!(
        point(&free, 100).pos_error_m.mean < 0.001 && point(&free, 100).orient_error_deg.mean < 0.2
    );
}

#[test]
#[ignore = "10 runs on the 10-part arm: seconds in release"]
fn fig_3_11_ten_parts_with_x4_occluded() {
    let c = learning_curve(&LearningSpec::seven_dof_occluded());
    assert_eq!(point(&c, 10).structure_correct, 1.0);
    assert!(point(&c, 100).pos_error_m.mean < 0.001);
    for f in [0.1, 0.2] {
        let c = learning_curve(&LearningSpec::seven_dof_outliers(f));
        assert_eq!(point(&c, 100).structure_correct, 1.0, "{f}");
    }
}

#[test]
#[ignore = "20 runs of 400 steps each"]
fn table_3_1_recovery() {
    let blocked = recovery(&RecoverySpec::thesis(FaultKind::BlockedJoint));
    assert_eq!(blocked.unrecovered_runs, 0);
    // Thesis 16.50 ± 1.20 / 0.45 ± 0.86 / 0.65 ± 1.15.
    assert!(blocked.first_occurrence.mean < 17.0);
    assert!(blocked.second_occurrence.mean < 1.0 && blocked.restore.mean < 1.0);
    let tool = recovery(&RecoverySpec::thesis(FaultKind::ToolChange));
    assert_eq!(tool.unrecovered_runs, 0);
    // Thesis 20.20 ± 1.96 / 11.10 ± 0.83 / 12.10 ± 1.64.
    assert!(tool.first_occurrence.mean < 21.0);
    assert!(tool.second_occurrence.mean < 11.1 && tool.restore.mean < 12.1);
}

#[test]
#[ignore = "20 runs of babbling and 3 × 30 waypoints"]
fn table_3_2_control_of_a_deformed_arm() {
    let r = deformed_control(&ControlSpec::thesis());
    // Thesis 0.007 ± 0.011 / 0.189 ± 0.028 / 0.015 ± 0.002 m.
    assert!(r.intact_static.mean < 0.007);
    assert!(r.deformed_static.mean > 0.189);
    assert!(r.deformed_adaptive.mean < 0.03);
    assert_eq!(r.adaptive_valid_runs, 20);
}

#[test]
#[ignore = "10 calibrations of 108 parameters on the 10-part arm"]
fn least_squares_baseline_on_the_experiment_data() {
    for spec in [
        BaselineSpec::two_dof_noise_free(),
        BaselineSpec::seven_dof_occluded(),
    ] {
        let r = calibration_baseline(&spec);
        assert!(r.calibrated_pos_error_m.mean < 1e-6 && r.learned_pos_error_m.mean < 1e-6);
    }
    let r = calibration_baseline(&BaselineSpec::two_dof_noisy());
    assert!(r.learned_pos_error_m.mean < 1.5 * r.calibrated_pos_error_m.mean);
}
