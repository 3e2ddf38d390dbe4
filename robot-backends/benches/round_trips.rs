//! What one command to the simulation thread costs, PR2 in the kitchen: a state snapshot, an
//! empty step (the round trip alone), a command without a state, one physics step, and the
//! period of a control loop driven through the handle (targets, then a 1 ms step). The
//! stepping rate against a plain Python `mj_step` loop is `mantis bench sim`.
//!
//! `cargo bench -p mantis-backends --bench round_trips`

use criterion::{Criterion, criterion_group, criterion_main};
use mantis_backends::{SimConfig, SimHandle};

fn round_trips(c: &mut Criterion) {
    let sim = SimHandle::spawn(SimConfig::default()).expect("PR2 + kitchen loads");
    let arm_joints: Vec<String> = sim
        .description()
        .joints
        .iter()
        .filter(|j| j.group.ends_with("arm"))
        .map(|j| j.name.clone())
        .collect();
    let mut group = c.benchmark_group("sim_round_trip");
    group.bench_function("state", |b| b.iter(|| sim.state().wait().unwrap()));
    group.bench_function("step_0", |b| b.iter(|| sim.step(0.0).wait().unwrap()));
    group.bench_function("set_gripper", |b| {
        b.iter(|| sim.set_gripper("r_arm", 0.01).wait().unwrap());
    });
    group.bench_function("step_1ms", |b| {
        b.iter(|| sim.step(0.001).wait().unwrap());
    });
    group.bench_function("targets_then_step_1ms", |b| {
        b.iter(|| {
            // Commands run in order: the targets apply before the step without a wait.
            let targets = arm_joints.iter().map(|n| (n.clone(), 0.0)).collect();
            drop(sim.set_joint_targets(targets));
            sim.step(0.001).wait().unwrap()
        });
    });
    group.finish();
}

criterion_group!(benches, round_trips);
criterion_main!(benches);
