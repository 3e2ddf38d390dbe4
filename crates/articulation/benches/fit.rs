//! Criterion benchmarks of the articulation fits: fit and select every candidate on 30 and 200
//! observations of the standard rigid, prismatic and revolute links (full poses, σ 5 mm / 1°),
//! and the whole structure estimate of the 10-part yardstick × 100 frames that
//! `examples/perf.rs` times against its NumPy/SciPy baseline.
//!
//! `cargo bench -p mantis-articulation --bench fit`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use mantis_articulation::experiments::yardstick_track;
use mantis_articulation::rand::SeedableRng;
use mantis_articulation::rand::rngs::StdRng;
use mantis_articulation::synth::{SampleSpec, Truth, sample};
use mantis_articulation::{FitConfig, estimate_structure, fit_and_select};

/// The tracks and seeds of `examples/perf.rs`, so both measure the same fits.
fn fit_and_select_tracks(c: &mut Criterion) {
    let spec0 = SampleSpec::default();
    let cfg = FitConfig {
        sigma_pos_m: spec0.sigma_pos_m,
        sigma_orient_rad: spec0.sigma_orient_rad,
        ..FitConfig::default()
    };
    let mut group = c.benchmark_group("fit_and_select");
    for n in [30usize, 200] {
        for (ti, truth) in ["rigid", "prismatic", "revolute"].iter().enumerate() {
            let mut rng = StdRng::seed_from_u64(1000 + 10 * n as u64 + ti as u64);
            let t = Truth::standard(truth).expect("a standard truth");
            let obs = sample(&t, &SampleSpec { n, ..spec0 }, &mut rng);
            group.bench_with_input(BenchmarkId::new(*truth, n), &obs, |b, obs| {
                b.iter(|| fit_and_select(black_box(obs), &cfg));
            });
        }
    }
    group.finish();
}

fn structure_of_the_yardstick(c: &mut Criterion) {
    let mut rng = StdRng::seed_from_u64(8);
    let track = yardstick_track(10, 100, &mut rng);
    let cfg = FitConfig {
        sigma_pos_m: 0.002,
        sigma_orient_rad: 1f64.to_radians(),
        ..FitConfig::default()
    };
    let mut group = c.benchmark_group("estimate_structure");
    group.sample_size(10);
    group.bench_function("yardstick 10 parts x 100", |b| {
        b.iter(|| estimate_structure(black_box(&track), &cfg));
    });
    group.finish();
}

criterion_group!(benches, fit_and_select_tracks, structure_of_the_yardstick);
criterion_main!(benches);
