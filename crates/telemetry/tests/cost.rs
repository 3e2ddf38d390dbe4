//! Cost of logging transform events (`cargo test -p mantis-telemetry --features rerun
//! --test cost -- --ignored --nocapture`). Prints; asserts nothing about speed.

use std::time::Instant;

use mantis_telemetry::{MemoryTelemetry, NoopTelemetry, Telemetry, TelemetryEvent};

mod common;

/// Microseconds per `log` call and per event including the final flush.
fn cost_us(sink: &dyn Telemetry, n: usize) -> (f64, f64) {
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
    let logged = start.elapsed();
    sink.flush().unwrap();
    let total = start.elapsed();
    let per = |d: std::time::Duration| d.as_secs_f64() * 1e6 / n as f64;
    (per(logged), per(total))
}

#[test]
#[ignore = "measurement; run with --ignored --nocapture"]
fn logging_cost_per_transform_event() {
    let n = 200_000;
    println!("noop:   {:.3} µs/log call", cost_us(&NoopTelemetry, n).0);
    println!(
        "memory: {:.3} µs/log call",
        cost_us(&MemoryTelemetry::new(), n).0
    );
    #[cfg(feature = "rerun")]
    {
        let dir = common::scratch_dir("cost");
        let spec = mantis_telemetry::SinkSpec::Save(dir.join("cost.rrd"));
        let sink = mantis_telemetry::open_sink(&spec, "mantis-cost").unwrap();
        // A burst that fits the queue: the caller's cost, then the worker's throughput.
        let (call, total) = cost_us(&*sink, 8_000);
        println!(
            "rerun save, 8000 events: {call:.3} µs/log call, {total:.3} µs/event through the SDK to the file"
        );
        let (call, _) = cost_us(&*sink, n);
        println!(
            "rerun save, {n}-event burst: {call:.3} µs/log call, {} dropped (queue full)",
            sink.dropped_events()
        );
        drop(sink);
        let size = std::fs::metadata(dir.join("cost.rrd"))
            .map(|m| m.len())
            .unwrap_or(0);
        println!("rrd size: {:.1} MB", size as f64 / 1e6);
        std::fs::remove_dir_all(dir).ok();
    }
}
