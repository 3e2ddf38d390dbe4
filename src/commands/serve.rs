//! `mantis serve`: the HTTP API (loopback by default) over one engine.

use std::io::Write;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Args;
use mantis_engine::{Action, Engine, EngineConfig};

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on; port 0 picks a free port (the chosen address is printed).
    #[arg(long, default_value = "127.0.0.1:7878", value_name = "ADDR")]
    pub bind: String,
    /// Most sessions running at once.
    #[arg(long, default_value_t = 8)]
    pub max_sessions: usize,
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
            mantis_server::app(engine.clone()),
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
    let engine = Engine::new(EngineConfig {
        max_sessions,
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
