//! Criterion benchmarks of body schema learning: the 10-part, 7-DOF arm learned from 100
//! samples (all parts seen, σ 1 cm / 1°: layers k ≤ 1; and x4 occluded, noise-free: the k = 2
//! layer too), and one forward prediction of the gripper. Targets: learning ≤ 1 s, a
//! prediction ≤ 20 µs.
//!
//! `cargo bench -p mantis-bodyschema --bench bodyschema`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mantis_bodyschema::experiments::LearningSpec;
use mantis_bodyschema::rand::SeedableRng;
use mantis_bodyschema::rand::rngs::StdRng;
use mantis_bodyschema::synthetic::{CameraNoise, SyntheticRobot};
use mantis_bodyschema::{LearnConfig, learn};

fn learning(c: &mut Criterion) {
    let robot = SyntheticRobot::seven_dof();
    let mut group = c.benchmark_group("learn_10_parts_100_samples");
    group.sample_size(10);
    let camera = CameraNoise::gaussian(0.01, 1f64.to_radians());
    let cfg = LearnConfig {
        sigma_pos_m: 0.01,
        sigma_orient_rad: 1f64.to_radians(),
        ..LearnConfig::default()
    };
    let mut rng = StdRng::seed_from_u64(1);
    let samples = robot.babble(100, &camera, &mut rng);
    group.bench_function("all_seen", |b| {
        b.iter(|| learn(black_box(&samples), &cfg).unwrap());
    });
    let spec = LearningSpec::seven_dof_occluded();
    let occluded = robot.babble(100, &spec.camera, &mut rng);
    group.bench_function("x4_occluded", |b| {
        b.iter(|| learn(black_box(&occluded), &spec.learn).unwrap());
    });
    group.finish();

    let schema = learn(&samples, &cfg).unwrap();
    let action = robot.random_action(&mut rng);
    c.bench_function("predict_gripper", |b| {
        b.iter(|| schema.predict(black_box(&action), 7).unwrap());
    });
    c.bench_function("predict_all_parts", |b| {
        b.iter(|| schema.predict_all(black_box(&action)).unwrap());
    });
}

criterion_group!(benches, learning);
criterion_main!(benches);
