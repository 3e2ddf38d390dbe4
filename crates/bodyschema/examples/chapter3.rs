//! Runs every experiment of chapter 3 with the thesis's protocol sizes and prints one line per
//! result (means ± standard deviations over the runs).
//!
//! `cargo run --release -p mantis-bodyschema --example chapter3`

use mantis_bodyschema::Kernel;
use mantis_bodyschema::experiments::{
    BaselineSpec, ControlSpec, FaultKind, LearningSpec, RecoverySpec, Stat, calibration_baseline,
    deformed_control, learning_curve, recovery,
};

fn pm(s: &Stat) -> String {
    if s.values.is_empty() {
        return "-".into();
    }
    format!("{:.3e} ± {:.1e}", s.mean, s.std)
}

fn curve(name: &str, spec: &LearningSpec) {
    let c = learning_curve(spec);
    println!("{name} ({} runs)", spec.runs);
    for p in &c.points {
        println!(
            "  n={:3}  structure {:.2}  pos {} m  orient {} deg  control {} m  camera {:.3} m",
            p.n_train,
            p.structure_correct,
            pm(&p.pos_error_m),
            pm(&p.orient_error_deg),
            pm(&p.control_error_m),
            p.observation_error_m.mean
        );
    }
}

fn main() {
    curve(
        "2-DOF, sigma 0.044 m / 5 deg",
        &LearningSpec::two_dof_noisy(),
    );
    curve("2-DOF, noise-free", &LearningSpec::two_dof_noise_free());
    curve(
        "2-DOF, sigma 0.044 m / 5 deg, squared-exponential kernel",
        &LearningSpec::two_dof_noisy().with_kernel(Kernel::squared_exponential()),
    );
    curve(
        "2-DOF, noise-free, squared-exponential kernel",
        &LearningSpec::two_dof_noise_free().with_kernel(Kernel::squared_exponential()),
    );
    curve(
        "10 parts, x4 occluded, noise-free",
        &LearningSpec::seven_dof_occluded(),
    );
    for f in [0.1, 0.2] {
        curve(
            &format!("10 parts, {:.0} % outliers", 100.0 * f),
            &LearningSpec::seven_dof_outliers(f),
        );
    }
    for kind in [FaultKind::BlockedJoint, FaultKind::ToolChange] {
        let r = recovery(&RecoverySpec::thesis(kind));
        println!(
            "Table 3.1 {kind:?} (visibility {:.3}): first {:.2} ± {:.2}, restore {:.2} ± {:.2}, second {:.2} ± {:.2}; new models {:.2}; unrecovered runs {}; gripper error by block {:?} m",
            r.visibility,
            r.first_occurrence.mean,
            r.first_occurrence.std,
            r.restore.mean,
            r.restore.std,
            r.second_occurrence.mean,
            r.second_occurrence.std,
            r.models_sampled_first.mean,
            r.unrecovered_runs,
            r.gripper_error_m_by_block
                .iter()
                .map(|s| (s.mean * 1e3).round() / 1e3)
                .collect::<Vec<_>>()
        );
    }
    let r = deformed_control(&ControlSpec::thesis());
    println!(
        "Table 3.2: intact/static {} m, deformed/static {} m, deformed/adaptive {} m ({} of 20 adaptive schemas valid)",
        pm(&r.intact_static),
        pm(&r.deformed_static),
        pm(&r.deformed_adaptive),
        r.adaptive_valid_runs
    );
    for (name, spec) in [
        ("2-DOF, sigma 0.044 m", BaselineSpec::two_dof_noisy()),
        ("2-DOF, noise-free", BaselineSpec::two_dof_noise_free()),
        (
            "10 parts, x4 occluded, noise-free",
            BaselineSpec::seven_dof_occluded(),
        ),
    ] {
        let r = calibration_baseline(&spec);
        println!(
            "Baseline {name}: nominal {} m / {} deg, least squares {} m / {} deg, learned {} m / {} deg",
            pm(&r.nominal_pos_error_m),
            pm(&r.nominal_orient_error_deg),
            pm(&r.calibrated_pos_error_m),
            pm(&r.calibrated_orient_error_deg),
            pm(&r.learned_pos_error_m),
            pm(&r.learned_orient_error_deg)
        );
    }
}
