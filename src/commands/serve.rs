//! `mantis serve`: the HTTP API (loopback by default) over one engine.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use clap::Args;
use mantis_engine::{Action, Engine, EngineConfig};
use mantis_server::ServerConfig;

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on; port 0 picks a free port (the chosen address is printed).
    #[arg(long, default_value = "127.0.0.1:7878", value_name = "ADDR")]
    pub bind: String,
    /// Most sessions running at once.
    #[arg(long, default_value_t = 8)]
    pub max_sessions: usize,
    /// File holding the bearer token every request must carry (`Authorization: Bearer
    /// TOKEN`); required to bind anything but a loopback address.
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Largest request body, MiB (413 beyond).
    #[arg(long, default_value_t = 16.0, value_name = "MIB")]
    pub max_body_mib: f64,
    /// Longest a request may take, seconds (503 `timeout` beyond).
    #[arg(long, default_value_t = 30.0, value_name = "S")]
    pub request_timeout_s: f64,
    /// Requests handled at once; more wait for a slot.
    #[arg(long, default_value_t = 256, value_name = "N")]
    pub max_in_flight: usize,
}

/// The guard settings from the command line; bad values are bad usage (exit 2).
pub(crate) fn server_config(
    token_file: Option<&Path>,
    max_body_mib: f64,
    request_timeout_s: f64,
    max_in_flight: usize,
) -> Result<ServerConfig, ExitCode> {
    if !(max_body_mib.is_finite() && max_body_mib > 0.0 && max_body_mib <= 4096.0) {
        return Err(super::bad_input(format!(
            "--max-body-mib: {max_body_mib} is not in (0, 4096]"
        )));
    }
    if !(request_timeout_s.is_finite() && request_timeout_s > 0.0 && request_timeout_s <= 3600.0) {
        return Err(super::bad_input(format!(
            "--request-timeout-s: {request_timeout_s} is not in (0, 3600]"
        )));
    }
    let token = match token_file {
        None => None,
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| {
                super::bad_input(format!(
                    "--token-file {}: cannot read it: {e}",
                    path.display()
                ))
            })?;
            let token = text.trim().to_owned();
            mantis_server::check_token(&token).map_err(|reason| {
                super::bad_input(format!(
                    "--token-file {}: the token {reason}",
                    path.display()
                ))
            })?;
            Some(token)
        }
    };
    let cfg = ServerConfig {
        max_body_bytes: (max_body_mib * 1024.0 * 1024.0) as usize,
        request_timeout: Duration::from_secs_f64(request_timeout_s),
        max_in_flight,
        token,
    };
    cfg.validate()
        .map_err(|e| super::bad_input(format!("serve: {e}")))?;
    Ok(cfg)
}

/// Refuses to expose the robot beyond this machine without a token.
pub(crate) async fn check_exposure(addr: &str, cfg: &ServerConfig) -> Result<(), ExitCode> {
    if cfg.token.is_some() {
        return Ok(());
    }
    let Ok(addrs) = tokio::net::lookup_host(addr).await else {
        return Err(super::bad_input(format!(
            "--bind: '{addr}' is not an address (e.g. 127.0.0.1:7878)"
        )));
    };
    if let Some(open) = addrs.into_iter().find(|a| !a.ip().is_loopback()) {
        return Err(super::bad_input(format!(
            "--bind {addr}: {} is reachable from other machines; serving it needs --token-file FILE \
             (a file holding a token of at least 16 characters), or bind 127.0.0.1",
            open.ip()
        )));
    }
    Ok(())
}

pub fn run(global: &GlobalArgs, args: ServeArgs) -> ExitCode {
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => return super::failure(format!("serve: cannot start the async runtime: {e}")),
    };
    rt.block_on(async move {
        let cfg = match server_config(
            args.token_file.as_deref(),
            args.max_body_mib,
            args.request_timeout_s,
            args.max_in_flight,
        ) {
            Ok(cfg) => cfg,
            Err(code) => return code,
        };
        if let Err(code) = check_exposure(&args.bind, &cfg).await {
            return code;
        }
        let engine = match new_engine(global, args.max_sessions).await {
            Ok(engine) => engine,
            Err(code) => return code,
        };
        let listener = match bind(&args.bind).await {
            Ok(l) => l,
            Err(code) => return code,
        };
        let addr = listener
            .local_addr()
            .map_or_else(|_| args.bind.clone(), |a| a.to_string());
        // Scripts and tests read this line to learn the port.
        println!("mantis: serving the HTTP API on http://{addr}/api/v1 (Ctrl-C stops)");
        let _ = std::io::stdout().flush();
        let served = mantis_server::serve(
            listener,
            mantis_server::app_with(engine.clone(), &cfg, mantis_server::stderr_log()),
            shutdown_signal(),
        )
        .await;
        stop_all(&engine).await;
        match served {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => super::failure(format!("serve: {e}")),
        }
    })
}

/// An engine whose telemetry goes where `--rerun` says.
pub(crate) async fn new_engine(
    global: &GlobalArgs,
    max_sessions: usize,
) -> Result<Arc<Engine>, ExitCode> {
    let records = global.records()?;
    let engine = Engine::new(EngineConfig {
        max_sessions,
        records: Some(records),
        ..EngineConfig::default()
    });
    let action = Action::SetStream {
        target: global.rerun.clone(),
    };
    match engine.execute(action).await {
        Ok(_) => Ok(engine),
        Err(e) if e.is_bad_input() => Err(super::bad_input(format!("--rerun: {e}"))),
        Err(e) => Err(super::failure(format!("--rerun {}: {e}", global.rerun))),
    }
}

/// Binds `addr`: an unparsable address is bad usage (2), a busy port a failure (1).
pub(crate) async fn bind(addr: &str) -> Result<tokio::net::TcpListener, ExitCode> {
    if tokio::net::lookup_host(addr).await.is_err() {
        return Err(super::bad_input(format!(
            "--bind: '{addr}' is not an address (e.g. 127.0.0.1:7878)"
        )));
    }
    tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|e| super::failure(format!("cannot listen on {addr}: {e}")))
}

/// Stops every session that still runs, so each simulation shuts down cleanly.
pub(crate) async fn stop_all(engine: &Engine) {
    let ids: Vec<String> = engine
        .snapshot()
        .sessions
        .iter()
        .filter(|s| !s.info.status.is_final())
        .map(|s| s.info.id.clone())
        .collect();
    for session in ids {
        let _ = engine.execute(Action::StopSession { session }).await;
    }
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {}
        () = term => {}
    }
}
