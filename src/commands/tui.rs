//! `mantis tui`: the operator console, serving the HTTP API from the same engine so
//! sessions started over HTTP show up in the console and the other way round.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Args;
use mantis_tui::{RunOptions, ServeStatus};
use tokio::sync::mpsc;

use super::GlobalArgs;
use super::serve::{check_exposure, new_engine, server_config, stop_all};

#[derive(Args, Debug)]
pub struct TuiArgs {
    #[arg(long, default_value = "pr2")]
    pub robot: String,
    #[arg(long, default_value = "kitchen")]
    pub scene: String,
    /// Also serve the HTTP API on this address (a busy port is logged, not fatal).
    #[arg(long, default_value = "127.0.0.1:7878", value_name = "ADDR")]
    pub serve: String,
    /// Do not serve the HTTP API.
    #[arg(long)]
    pub no_serve: bool,
    /// Bearer token file for the served API (required for a non-loopback --serve).
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Screen redraws per second.
    #[arg(long, default_value_t = 25.0)]
    pub redraw_hz: f64,
}

pub fn run(global: &GlobalArgs, args: TuiArgs) -> ExitCode {
    if !mantis_backends::robots().contains(&args.robot.as_str()) {
        return super::bad_input(format!(
            "--robot: unknown robot '{}' (valid: {})",
            args.robot,
            mantis_backends::robots().join(", ")
        ));
    }
    // Embedded and generated (`procedural-<seed>`) scenes alike; the error lists both.
    if let Err(e) = mantis_backends::scene_objects(&args.scene) {
        return super::bad_input(format!("--scene: {e}"));
    }
    if !(std::io::stdin().is_terminal() && std::io::stdout().is_terminal()) {
        return super::bad_input(
            "tui needs an interactive terminal on stdin and stdout (for headless use: mantis serve)",
        );
    }
    if !(args.redraw_hz.is_finite() && (1.0..=240.0).contains(&args.redraw_hz)) {
        return super::bad_input(format!("--redraw-hz: {} is not in 1..=240", args.redraw_hz));
    }
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => return super::failure(format!("tui: cannot start the async runtime: {e}")),
    };
    rt.block_on(async move {
        let cfg = match server_config(args.token_file.as_deref(), 16.0, 30.0, 256) {
            Ok(cfg) => cfg,
            Err(code) => return code,
        };
        if !args.no_serve
            && let Err(code) = check_exposure(&args.serve, &cfg).await
        {
            return code;
        }
        let engine = match new_engine(global, 8).await {
            Ok(engine) => engine,
            Err(code) => return code,
        };
        let mut opts = RunOptions::new(&args.robot, &args.scene);
        opts.redraw_hz = args.redraw_hz;
        let (shutdown_tx, shutdown_rx) = tokio::sync::oneshot::channel::<()>();
        let server = if args.no_serve {
            None
        } else {
            match tokio::net::TcpListener::bind(&args.serve).await {
                Ok(listener) => {
                    let addr = listener
                        .local_addr()
                        .map_or_else(|_| args.serve.clone(), |a| a.to_string());
                    let (log_tx, log_rx) = mpsc::unbounded_channel();
                    let log: mantis_server::LogFn = Arc::new(move |line| {
                        let _ = log_tx.send(format!("http: {line}"));
                    });
                    let router = mantis_server::app_with(engine.clone(), &cfg, log);
                    opts.serve = ServeStatus::Listening(addr);
                    opts.extra_log = Some(log_rx);
                    Some(tokio::spawn(mantis_server::serve(
                        listener,
                        router,
                        async {
                            let _ = shutdown_rx.await;
                        },
                    )))
                }
                Err(e) => {
                    opts.serve =
                        ServeStatus::Failed(format!("cannot listen on {}: {e}", args.serve));
                    None
                }
            }
        };
        let result = mantis_tui::run_terminal(engine.clone(), opts).await;
        let _ = shutdown_tx.send(());
        if let Some(server) = server {
            let _ = server.await;
        }
        stop_all(&engine).await;
        match result {
            Ok(_) => ExitCode::SUCCESS,
            Err(e) => super::failure(format!("tui: {e}")),
        }
    })
}
