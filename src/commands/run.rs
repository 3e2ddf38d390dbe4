//! `mantis run KIND`: a headless session through the actions engine, then its summary.

use std::process::ExitCode;
use std::str::FromStr;

use clap::Args;
use mantis_engine::{
    Action, Engine, EngineConfig, EngineError, Outcome, SessionSpec, SessionStatus,
};
use mantis_telemetry::SinkSpec;

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Session kind: reach (more kinds arrive with later steps).
    pub kind: String,
    #[arg(long, default_value = "pr2")]
    pub robot: String,
    #[arg(long, default_value = "kitchen")]
    pub scene: String,
    #[arg(long)]
    pub object: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub trials: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    pub format: String,
    /// Sensors to stream to `--rerun` under `sensors/<session>/…`: names or `name:kind`,
    /// comma-separated (e.g. `head_camera,r_gripper_l_finger_tactile`).
    #[arg(long, value_delimiter = ',')]
    pub sensors: Vec<String>,
    /// Sensor readings per simulated second.
    #[arg(long, default_value_t = 5.0)]
    pub sensor_rate_hz: f64,
}

/// Session kinds that end by themselves (a headless run waits for them): all but teleop.
fn headless_kinds() -> Vec<&'static str> {
    mantis_engine::SESSION_KINDS
        .iter()
        .copied()
        .filter(|k| *k != "teleop")
        .collect()
}

pub fn run(global: &GlobalArgs, args: RunArgs) -> ExitCode {
    let kinds = headless_kinds();
    if !kinds.contains(&args.kind.as_str()) {
        return super::bad_input(format!(
            "unknown session kind '{}' for `mantis run` (valid: {})",
            args.kind,
            kinds.join(", ")
        ));
    }
    let sink_spec = match SinkSpec::from_str(&global.rerun) {
        Ok(s) => s,
        Err(e) => return super::bad_input(e),
    };
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => return super::failure(format!("cannot start the async runtime: {e}")),
    };
    let telemetry = match mantis_telemetry::open_sink(&sink_spec, mantis_engine::TELEMETRY_APP_ID) {
        Ok(t) => t,
        Err(e) => return super::failure(e),
    };
    let spec = SessionSpec {
        kind: args.kind.clone(),
        robot: args.robot.clone(),
        scene: args.scene.clone(),
        object: args.object.clone(),
        seed: args.seed,
        trials: args.trials,
    };
    let records = match global.records() {
        Ok(r) => r,
        Err(code) => return code,
    };
    let outcome = runtime.block_on(async {
        let engine = Engine::new(EngineConfig {
            telemetry: telemetry.clone(),
            max_sessions: 1,
            records: Some(records),
        });
        engine.set_stream_label(sink_spec.to_string());
        let Outcome::Session(info) = engine.execute(Action::StartSession(spec)).await? else {
            return Err(EngineError::InvalidArgument {
                field: "start_session".into(),
                reason: "the engine did not answer with a session".into(),
            });
        };
        if !args.sensors.is_empty() {
            let streamed = engine
                .execute(Action::StreamSensors {
                    session: info.id.clone(),
                    sensors: args.sensors.clone(),
                    rate_hz: args.sensor_rate_hz,
                })
                .await;
            if let Err(e) = streamed {
                // Bad sensor names are bad input: do not leave the session running.
                let _ = engine
                    .execute(Action::StopSession {
                        session: info.id.clone(),
                    })
                    .await;
                return Err(e);
            }
        }
        engine.wait_finished(&info.id).await
    });
    let flushed = telemetry.flush();
    let info = match outcome {
        Ok(info) => info,
        Err(e) if e.is_bad_input() => return super::bad_input(e),
        Err(e) => return super::failure(one_line(&e)),
    };
    if let Err(e) = flushed {
        eprintln!("mantis: telemetry: {e}");
    }
    if info.status == SessionStatus::Failed {
        return super::failure(info.message.unwrap_or_else(|| "session failed".into()));
    }
    let Some(result) = info.result else {
        return super::failure(format!("session ended {} without a result", info.status));
    };
    if args.format == "json" {
        println!("{result}");
    } else {
        print_reach_table(&result);
    }
    ExitCode::SUCCESS
}

fn one_line(e: &EngineError) -> String {
    e.to_string().lines().collect::<Vec<_>>().join(" ")
}

fn print_reach_table(result: &serde_json::Value) {
    let robot = result["robot"].as_str().unwrap_or("?");
    let scene = result["scene"].as_str().unwrap_or("?");
    println!("reach: {robot} in {scene}");
    println!(
        "{:<22} {:<8} {:>12}  {:<6} note",
        "object", "reached", "distance_m", "arm"
    );
    let empty = Vec::new();
    let objects = result["objects"].as_array().unwrap_or(&empty);
    for o in objects {
        println!(
            "{:<22} {:<8} {:>12.4}  {:<6} {}",
            o["object"].as_str().unwrap_or("?"),
            if o["reached"] == true { "yes" } else { "no" },
            o["distance_m"].as_f64().unwrap_or(f64::NAN),
            o["arm"].as_str().unwrap_or("-"),
            o["note"].as_str().unwrap_or("")
        );
    }
    let reached = objects.iter().filter(|o| o["reached"] == true).count();
    println!(
        "{reached}/{} reached (tolerance {} m)",
        objects.len(),
        mantis_engine::REACHED_TOLERANCE_M
    );
}
