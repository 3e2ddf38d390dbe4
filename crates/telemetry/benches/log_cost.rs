//! Cost of one `log` call per sink for a link transform, the most frequent event
//! (`cargo bench -p mantis-telemetry --features rerun --bench log_cost`). The Rerun sink is
//! measured saving to a file: the caller's cost is the validation and the enqueue, the SDK
//! works on its own thread.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use mantis_telemetry::{MemoryTelemetry, NoopTelemetry, Telemetry, TelemetryEvent};

fn transform(i: usize, names: &[String]) -> TelemetryEvent {
    TelemetryEvent::Transform {
        entity: names[i % names.len()].clone(),
        sim_time_s: i as f64 * 0.002,
        translation_m: [i as f64 * 1e-3, 0.0, 1.0],
        rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
    }
}

fn bench_sink(c: &mut Criterion, label: &str, sink: &dyn Telemetry) {
    let names: Vec<String> = (0..10).map(|k| format!("world/pr2/link_{k}")).collect();
    let mut i = 0usize;
    c.bench_function(&format!("log transform / {label}"), |b| {
        b.iter_batched(
            || {
                i += 1;
                transform(i, &names)
            },
            |e| sink.log(black_box(e)),
            BatchSize::SmallInput,
        );
    });
}

fn sinks(c: &mut Criterion) {
    bench_sink(c, "noop", &NoopTelemetry);
    // The memory sink keeps every event; it is emptied between batches so the bench
    // measures the log call, not the growth of one huge vector.
    let memory = MemoryTelemetry::new();
    let names: Vec<String> = (0..10).map(|k| format!("world/pr2/link_{k}")).collect();
    c.bench_function("log transform / memory", |b| {
        b.iter_batched(
            || {
                memory.take();
                (0..1000).map(|i| transform(i, &names)).collect::<Vec<_>>()
            },
            |events| {
                for e in events {
                    memory.log(black_box(e));
                }
            },
            BatchSize::LargeInput,
        );
    });
    #[cfg(feature = "rerun")]
    {
        let dir = std::env::temp_dir().join(format!("mantis-log-cost-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let spec = mantis_telemetry::SinkSpec::Save(dir.join("cost.rrd"));
        let sink = mantis_telemetry::open_sink(&spec, "mantis-bench").unwrap();
        bench_sink(c, "rerun save", &*sink);
        sink.flush().unwrap();
        println!(
            "rerun save: {} events dropped (queue full)",
            sink.dropped_events()
        );
        drop(sink);
        std::fs::remove_dir_all(dir).ok();
    }
}

criterion_group!(benches, sinks);
criterion_main!(benches);
