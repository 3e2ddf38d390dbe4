//! The sink-independent surface: `--rerun` parsing, the memory and no-op sinks, and the
//! entity-root rule.

use std::path::PathBuf;
use std::sync::Arc;

use mantis_telemetry::{
    MemoryTelemetry, NoopTelemetry, RejectPolicy, Shape, SinkSpec, Telemetry, TelemetryError,
    TelemetryEvent, open_sink, validate_entity,
};

mod common;

#[test]
fn sink_spec_parses_every_form_and_round_trips() {
    let cases = [
        ("off", SinkSpec::Off),
        ("spawn", SinkSpec::Spawn),
        ("connect", SinkSpec::Connect(None)),
        (
            "connect=rerun+http://10.0.0.2:9000/proxy",
            SinkSpec::Connect(Some("rerun+http://10.0.0.2:9000/proxy".into())),
        ),
        ("save=run.rrd", SinkSpec::Save(PathBuf::from("run.rrd"))),
        (
            "save=/tmp/a b/run=1.rrd",
            SinkSpec::Save(PathBuf::from("/tmp/a b/run=1.rrd")),
        ),
    ];
    for (text, spec) in cases {
        let parsed: SinkSpec = text.parse().unwrap();
        assert_eq!(parsed, spec, "{text}");
        assert_eq!(parsed.to_string(), text);
        assert_eq!(parsed.to_string().parse::<SinkSpec>().unwrap(), parsed);
    }
    assert_eq!(SinkSpec::default(), SinkSpec::Off);
}

#[test]
fn bad_sink_specs_name_the_valid_forms() {
    for bad in [
        "",
        "Off",
        "save",
        "save=",
        "connect=",
        "connect=localhost:9876",
        "file=x.rrd",
        "spawn=1",
    ] {
        let err = bad.parse::<SinkSpec>().unwrap_err();
        assert!(
            matches!(err, TelemetryError::InvalidSinkSpec { .. }),
            "{bad}: {err:?}"
        );
        let msg = err.to_string();
        assert!(
            msg.contains("off | spawn | connect | connect=URL | save=FILE.rrd"),
            "{msg}"
        );
        assert!(
            msg.contains(&format!("{bad:?}")),
            "message quotes the input: {msg}"
        );
    }
}

#[test]
fn memory_sink_records_events_in_order() {
    let sink = MemoryTelemetry::new();
    let events = common::sample_events();
    for e in &events {
        sink.log(e.clone());
    }
    assert_eq!(sink.events(), events);
    assert_eq!(sink.len(), events.len());
    assert_eq!(sink.rejected_events(), 0);
    assert!(sink.flush().is_ok());
    assert_eq!(sink.take(), events);
    assert!(sink.is_empty());
}

#[test]
fn memory_sink_is_shared_across_threads() {
    let sink = Arc::new(MemoryTelemetry::new());
    let as_trait: Arc<dyn Telemetry> = sink.clone();
    let handles: Vec<_> = (0..4)
        .map(|k| {
            let t = as_trait.clone();
            std::thread::spawn(move || {
                for i in 0..100 {
                    t.log(TelemetryEvent::Scalar {
                        entity: format!("metrics/t{k}"),
                        sim_time_s: i as f64,
                        value: 0.0,
                    });
                }
            })
        })
        .collect();
    for h in handles {
        h.join().unwrap();
    }
    let events = sink.events();
    assert_eq!(events.len(), 400);
    // Each producer's events keep their order.
    for k in 0..4 {
        let times: Vec<f64> = events
            .iter()
            .filter(|e| e.entity() == format!("metrics/t{k}"))
            .map(|e| e.sim_time_s().unwrap())
            .collect();
        assert_eq!(times, (0..100).map(|i| i as f64).collect::<Vec<_>>());
    }
}

#[test]
fn entity_roots_are_the_contract_ones() {
    for ok in [
        "world",
        "world/pr2/base_link",
        "/sensors/head_camera/rgb",
        "models/door/axis",
        "metrics/ik/error_m",
    ] {
        assert!(validate_entity(ok).is_ok(), "{ok}");
    }
    for bad in [
        "",
        "/",
        "robot/base",
        "worlds/x",
        "World/x",
        "world//x",
        "world/x/",
        "metrics_x",
        "x/world",
    ] {
        let err = validate_entity(bad).unwrap_err();
        assert!(
            err.to_string()
                .contains("world/, sensors/, models/, metrics/"),
            "{err}"
        );
    }
}

fn bad_events() -> Vec<TelemetryEvent> {
    vec![
        TelemetryEvent::Scalar {
            entity: "robot/x".into(),
            sim_time_s: 0.0,
            value: 1.0,
        },
        TelemetryEvent::primitive("scene/floor", Shape::Sphere { radius_m: 1.0 }, [1.0; 4]),
        TelemetryEvent::ImageRgb {
            entity: "sensors/cam".into(),
            sim_time_s: 0.0,
            width: 2,
            height: 2,
            data: vec![0; 11],
        },
        TelemetryEvent::Depth {
            entity: "sensors/cam/depth".into(),
            sim_time_s: 0.0,
            width: 2,
            height: 2,
            data_m: vec![0.0; 3],
        },
        TelemetryEvent::Tactile {
            entity: "sensors/pad".into(),
            sim_time_s: 0.0,
            rows: 2,
            cols: 3,
            values: vec![0.0; 5],
        },
        TelemetryEvent::Scalar {
            entity: "metrics/x".into(),
            sim_time_s: -1.0,
            value: 1.0,
        },
        TelemetryEvent::Scalar {
            entity: "metrics/x".into(),
            sim_time_s: f64::NAN,
            value: 1.0,
        },
    ]
}

#[test]
fn rule_breaking_events_are_dropped_and_counted_under_the_drop_policy() {
    let sink = MemoryTelemetry::with_policy(RejectPolicy::Drop);
    for e in bad_events() {
        assert!(e.validate().is_err(), "{e:?}");
        sink.log(e);
    }
    sink.log(TelemetryEvent::Scalar {
        entity: "metrics/x".into(),
        sim_time_s: 0.0,
        value: 1.0,
    });
    assert_eq!(sink.len(), 1);
    assert_eq!(sink.rejected_events(), bad_events().len() as u64);
}

#[test]
#[cfg_attr(debug_assertions, should_panic(expected = "telemetry caller bug"))]
fn a_foreign_root_is_a_caller_bug_caught_in_debug_builds() {
    let sink = MemoryTelemetry::new();
    sink.log(TelemetryEvent::Scalar {
        entity: "robot/x".into(),
        sim_time_s: 0.0,
        value: 1.0,
    });
    // Release builds get here: dropped and counted.
    assert_eq!((sink.len(), sink.rejected_events()), (0, 1));
}

#[test]
fn the_noop_sink_checks_roots_in_debug_builds_and_drops_in_release() {
    let outcome = std::panic::catch_unwind(|| {
        NoopTelemetry.log(TelemetryEvent::Scalar {
            entity: "robot/x".into(),
            sim_time_s: 0.0,
            value: 1.0,
        });
    });
    if cfg!(debug_assertions) {
        let payload = outcome.expect_err("a bad root must panic in debug builds");
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or_default();
        assert!(message.contains("telemetry caller bug"), "{message}");
    } else {
        assert!(outcome.is_ok(), "release builds drop a bad event");
    }
    // A good event passes in every build.
    NoopTelemetry.log(TelemetryEvent::Scalar {
        entity: "metrics/x".into(),
        sim_time_s: 0.0,
        value: 1.0,
    });
}

#[test]
fn off_opens_a_noop_sink() {
    let sink = open_sink(&SinkSpec::Off, "mantis-test").unwrap();
    for e in common::sample_events() {
        sink.log(e);
    }
    assert!(sink.flush().is_ok());
    assert_eq!(sink.rejected_events(), 0);
}

#[cfg(not(feature = "rerun"))]
#[test]
fn without_the_feature_rerun_sinks_say_how_to_get_them() {
    for spec in [
        SinkSpec::Spawn,
        SinkSpec::Connect(None),
        SinkSpec::Save("x.rrd".into()),
    ] {
        let err = open_sink(&spec, "mantis-test")
            .err()
            .expect("needs the feature");
        assert!(matches!(err, TelemetryError::RerunNotCompiled { .. }));
        assert!(err.to_string().contains("feature `rerun`"), "{err}");
    }
}
