//! Speed of the reproduction planners on PR2's right arm (torso fixed): one incremental step
//! (target ≤ 1 ms) and a global plan over the 10 s horizon at 0.1 s (target ≤ 1 s), both
//! with the U-shaped obstacle of the planner tests.

#[path = "../tests/common/pr2.rs"]
mod pr2;
#[path = "../tests/common/scenario.rs"]
#[allow(dead_code)]
mod scenario;

use criterion::{Criterion, criterion_group, criterion_main};
use mantis_teach::{GlobalConfig, Incremental, PlannerConfig, plan_global};
use pr2::Pr2RightArm;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let arm = Pr2RightArm::new();
    let model = scenario::task_model();
    let q0 = scenario::start(&arm);
    let objects = scenario::objects();
    let config = PlannerConfig::default();
    let obstacles = scenario::u_obstacle();

    // A configuration inside the pocket, where the attractors are active.
    let mut planner = Incremental::new(&model, config.clone()).unwrap();
    let mut q = q0.clone();
    for k in 1..=50 {
        q = planner
            .step(k as f64 * 0.1, &q, &arm, &objects, &obstacles)
            .unwrap();
    }
    c.bench_function("incremental_step_pr2_free", |b| {
        b.iter(|| {
            planner
                .step(5.0, black_box(&q), &arm, &objects, &[])
                .unwrap()
        });
    });
    c.bench_function("incremental_step_pr2_u_shape", |b| {
        b.iter(|| {
            planner
                .step(5.0, black_box(&q), &arm, &objects, &obstacles)
                .unwrap()
        });
    });
    let mut group = c.benchmark_group("global");
    group.sample_size(10);
    group.bench_function("plan_global_pr2_u_shape_10s", |b| {
        b.iter(|| {
            plan_global(
                &model,
                &arm,
                black_box(&q0),
                &objects,
                &obstacles,
                &[],
                &config,
                &GlobalConfig::default(),
            )
            .unwrap()
        });
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
