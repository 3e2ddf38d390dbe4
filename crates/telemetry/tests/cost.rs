//! Cost of logging one transform event (`cargo test -p mantis-telemetry --features rerun
//! --release --test cost -- --ignored --nocapture`). Prints; asserts nothing about speed.

use std::time::Instant;

use mantis_telemetry::{MemoryTelemetry, NoopTelemetry, Telemetry, TelemetryEvent};

mod common;

fn per_event_us(sink: &dyn Telemetry, n: usize) -> f64 {
    let names: Vec<String> = (0..10).map(|k| format!("world/pr2/link_{k}")).collect();
    let start = Instant::now();
    for i in 0..n {
        sink.log(TelemetryEvent::Transform {
            entity: names[i % 10].clone(),
            sim_time_s: i as f64 * 0.002,
            translation_m: [i as f64 * 1e-3, 0.0, 1.0],
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        });
    }
    sink.flush().unwrap();
    start.elapsed().as_secs_f64() * 1e6 / n as f64
}

#[test]
#[ignore = "measurement; run with --ignored --nocapture"]
fn logging_cost_per_transform_event() {
    let n = 200_000;
    println!("noop:   {:.3} µs/event", per_event_us(&NoopTelemetry, n));
    println!(
        "memory: {:.3} µs/event",
        per_event_us(&MemoryTelemetry::new(), n)
    );
    #[cfg(feature = "rerun")]
    {
        let dir = common::scratch_dir("cost");
        let spec = mantis_telemetry::SinkSpec::Save(dir.join("cost.rrd"));
        let sink = mantis_telemetry::open_sink(&spec, "mantis-cost").unwrap();
        println!(
            "rerun save (incl. flush): {:.3} µs/event",
            per_event_us(&*sink, n)
        );
        drop(sink);
        let size = std::fs::metadata(dir.join("cost.rrd"))
            .map(|m| m.len())
            .unwrap_or(0);
        println!("rrd size: {:.1} MB for {n} events", size as f64 / 1e6);
        std::fs::remove_dir_all(dir).ok();
    }
}
