//! Speed of learning a skill: 8 pick-and-place demonstrations of about 30 s at 10 Hz.

use criterion::{Criterion, criterion_group, criterion_main};
use mantis_teach::{
    LayoutRanges, SkillConfig, TaskKind, TeacherConfig, demonstrate, learn_skill, random_layout,
};

fn learn(c: &mut Criterion) {
    // Slowed to about a third of the nominal speed: ~30 s per demonstration.
    let teacher = TeacherConfig {
        speed_range: (0.28, 0.32),
        ..TeacherConfig::default()
    };
    let recordings: Vec<_> = (0..8)
        .map(|i| {
            let layout = random_layout(TaskKind::PickPlace, &LayoutRanges::default(), i);
            demonstrate(TaskKind::PickPlace, &layout, &teacher, 50 + i).unwrap()
        })
        .collect();
    let frames: usize = recordings.iter().map(mantis_teach::Recording::len).sum();
    eprintln!("8 recordings, {frames} frames in all");
    let config = SkillConfig::default();
    c.bench_function("learn_skill pick_place 8 x 30 s at 10 Hz", |b| {
        b.iter(|| learn_skill(TaskKind::PickPlace, &recordings, &config).unwrap());
    });
}

criterion_group!(benches, learn);
criterion_main!(benches);
