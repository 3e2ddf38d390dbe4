//! `mantis bench load [CLIENTS [REQUESTS]]`: the HTTP API's latency while a session runs.
//! One process serves the API on a loopback port exactly as `mantis serve` does (same
//! router, same guard, a real socket) with a PR2 teleop session running. First one client
//! sends 300 requests to each of the endpoints a teleop client uses most (reads, jog,
//! gripper): p50, p95 and max per endpoint. Then CLIENTS threads with their own keep-alive
//! connections each send REQUESTS GETs over the read endpoints. Reported: the
//! per-endpoint table, the load's latency percentiles and status counts, and the
//! session's real-time factor (simulated / wall seconds) before and during the load.
//! Exit 1 when a target is missed (a single-client request not answered 2xx, any 5xx
//! under load, p99 ≥ 20 ms, real-time factor down by 20 % or more).

use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use mantis_engine::{
    Action, Engine, EngineConfig, Outcome, Records, SessionKind, SessionSpec, SessionStatus,
};

const P99_TARGET_MS: f64 = 20.0;
const RTF_DROP_TARGET: f64 = 0.20;
/// Wall time over which the quiet real-time factor is measured.
const QUIET_S: f64 = 3.0;
/// Requests per endpoint of the single-client table.
const SINGLE_CLIENT_REQUESTS: usize = 300;

pub fn run(rest: &[String]) -> ExitCode {
    let parse = |i: usize, default: usize| match rest.get(i).map(|s| s.parse::<usize>()) {
        None => Ok(default),
        Some(Ok(n)) if n > 0 => Ok(n),
        Some(_) => Err(super::bad_input(
            "bench load: CLIENTS and REQUESTS must be positive integers",
        )),
    };
    let (clients, requests) = match (parse(0, 50), parse(1, 2000)) {
        (Ok(c), Ok(r)) => (c, r),
        (Err(code), _) | (_, Err(code)) => return code,
    };
    let data_dir = std::env::temp_dir().join(format!("mantis-bench-load-{}", std::process::id()));
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => return super::failure(format!("bench load: async runtime: {e}")),
    };
    let result = rt.block_on(load(clients, requests, &data_dir));
    let _ = std::fs::remove_dir_all(&data_dir);
    match result {
        Ok(report) => {
            println!("{report}");
            if report.passed() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => super::failure(format!("bench load: {e}")),
    }
}

/// The single-client latencies of one endpoint.
struct EndpointLatency {
    /// `METHOD path`, with `{id}` for the session.
    name: String,
    /// Sorted, of the requests answered 2xx.
    latencies_ms: Vec<f64>,
    /// Requests answered otherwise, or not at all.
    failed: usize,
}

/// The `p` quantile (0..1) of `sorted`, NaN when empty.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n => sorted[((p * (n - 1) as f64).round() as usize).min(n - 1)],
    }
}

struct LoadReport {
    endpoints: Vec<EndpointLatency>,
    clients: usize,
    requests: usize,
    wall_s: f64,
    latencies_ms: Vec<f64>,
    ok: usize,
    client_errors: usize,
    server_errors: usize,
    transport_errors: usize,
    rtf_quiet: f64,
    rtf_loaded: f64,
}

impl LoadReport {
    fn pct(&self, p: f64) -> f64 {
        percentile(&self.latencies_ms, p)
    }
    fn rtf_drop(&self) -> f64 {
        1.0 - self.rtf_loaded / self.rtf_quiet
    }
    fn passed(&self) -> bool {
        self.endpoints.iter().all(|e| e.failed == 0)
            && self.server_errors == 0
            && self.transport_errors == 0
            && self.pct(0.99) < P99_TARGET_MS
            && self.rtf_drop() < RTF_DROP_TARGET
    }
}

impl std::fmt::Display for LoadReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total = self.latencies_ms.len();
        let verdict = |ok: bool| if ok { "met" } else { "NOT met" };
        writeln!(
            f,
            "HTTP latency: one client, {SINGLE_CLIENT_REQUESTS} requests per endpoint, PR2 teleop session running"
        )?;
        writeln!(
            f,
            "  {:<36} {:>8} {:>8} {:>8} {:>7}",
            "endpoint", "p50 ms", "p95 ms", "max ms", "failed"
        )?;
        for e in &self.endpoints {
            writeln!(
                f,
                "  {:<36} {:>8.2} {:>8.2} {:>8.2} {:>7}",
                e.name,
                percentile(&e.latencies_ms, 0.5),
                percentile(&e.latencies_ms, 0.95),
                e.latencies_ms.last().copied().unwrap_or(f64::NAN),
                e.failed
            )?;
        }
        writeln!(
            f,
            "HTTP load: {} clients x {} GETs = {total} requests in {:.1} s ({:.0} req/s), PR2 teleop session running",
            self.clients,
            self.requests,
            self.wall_s,
            total as f64 / self.wall_s
        )?;
        writeln!(
            f,
            "  status: {} 2xx, {} 4xx, {} 5xx, {} transport errors   (target: 0 5xx: {})",
            self.ok,
            self.client_errors,
            self.server_errors,
            self.transport_errors,
            verdict(self.server_errors == 0 && self.transport_errors == 0)
        )?;
        writeln!(
            f,
            "  latency ms: p50 {:.2}  p95 {:.2}  p99 {:.2}  max {:.2}   (target p99 < {P99_TARGET_MS} ms: {})",
            self.pct(0.5),
            self.pct(0.95),
            self.pct(0.99),
            self.latencies_ms.last().copied().unwrap_or(f64::NAN),
            verdict(self.pct(0.99) < P99_TARGET_MS)
        )?;
        write!(
            f,
            "  session real-time factor: {:.3} quiet, {:.3} under load, drop {:.1} %   (target < {:.0} %: {})",
            self.rtf_quiet,
            self.rtf_loaded,
            100.0 * self.rtf_drop(),
            100.0 * RTF_DROP_TARGET,
            verdict(self.rtf_drop() < RTF_DROP_TARGET)
        )
    }
}

async fn sim_time(engine: &Engine, id: &str) -> Result<f64, String> {
    match engine
        .execute(Action::GetSession { session: id.into() })
        .await
    {
        Ok(Outcome::Session(info)) => Ok(info.sim_time_s),
        Ok(other) => Err(format!("unexpected outcome {other:?}")),
        Err(e) => Err(e.to_string()),
    }
}

async fn load(
    clients: usize,
    requests: usize,
    data_dir: &std::path::Path,
) -> Result<LoadReport, String> {
    let records = Records::open(data_dir).map_err(|e| e.to_string())?;
    let engine = Engine::new(EngineConfig {
        records: Some(records),
        ..EngineConfig::default()
    });
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .map_err(|e| format!("bind: {e}"))?;
    let addr = listener.local_addr().map_err(|e| e.to_string())?;
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let router = mantis_server::app_with(
        engine.clone(),
        &mantis_server::ServerConfig::default(),
        mantis_server::stderr_log(),
    );
    let server = tokio::spawn(mantis_server::serve(listener, router, async {
        let _ = stop_rx.await;
    }));

    let info = match engine
        .execute(Action::StartSession(SessionSpec::new(
            SessionKind::Teleop,
            "pr2",
            "kitchen",
        )))
        .await
    {
        Ok(Outcome::Session(info)) => info,
        Ok(other) => return Err(format!("unexpected outcome {other:?}")),
        Err(e) => return Err(e.to_string()),
    };
    let id = info.id.clone();
    // The teleop session first settles its arms; measure once it has run a second.
    tokio::time::sleep(Duration::from_secs(1)).await;

    let (t0, w0) = (sim_time(&engine, &id).await?, Instant::now());
    tokio::time::sleep(Duration::from_secs_f64(QUIET_S)).await;
    let rtf_quiet = (sim_time(&engine, &id).await? - t0) / w0.elapsed().as_secs_f64();

    let base = format!("http://{addr}");
    let endpoints = {
        let (base, id) = (base.clone(), id.clone());
        tokio::task::spawn_blocking(move || single_client(&base, &id))
            .await
            .map_err(|e| e.to_string())?
    };
    let paths = Arc::new(vec![
        "/api/v1/health".to_owned(),
        "/api/v1/sessions".to_owned(),
        format!("/api/v1/sessions/{id}"),
        format!("/api/v1/sessions/{id}/state"),
        format!("/api/v1/sessions/{id}/sensors"),
        "/api/v1/robots".to_owned(),
        "/api/v1/scenes/kitchen/objects".to_owned(),
    ]);
    let (t1, w1) = (sim_time(&engine, &id).await?, Instant::now());
    let workers: Vec<_> = (0..clients)
        .map(|c| {
            let (base, paths) = (base.clone(), paths.clone());
            std::thread::spawn(move || client(&base, &paths, c, requests))
        })
        .collect();
    let results = tokio::task::spawn_blocking(move || {
        workers
            .into_iter()
            .map(|w| w.join().unwrap_or_default())
            .collect::<Vec<_>>()
    })
    .await
    .map_err(|e| e.to_string())?;
    let wall_s = w1.elapsed().as_secs_f64();
    let rtf_loaded = (sim_time(&engine, &id).await? - t1) / wall_s;

    let _ = engine
        .execute(Action::StopSession {
            session: id.clone(),
        })
        .await;
    let status = engine.wait_finished(&id).await.map(|i| i.status);
    let _ = stop_tx.send(());
    let _ = server.await;
    if status.as_ref().ok() != Some(&SessionStatus::Stopped) {
        return Err(format!("the session ended {status:?}, not stopped"));
    }

    let mut report = LoadReport {
        endpoints,
        clients,
        requests,
        wall_s,
        latencies_ms: Vec::with_capacity(clients * requests),
        ok: 0,
        client_errors: 0,
        server_errors: 0,
        transport_errors: 0,
        rtf_quiet,
        rtf_loaded,
    };
    for r in results {
        report.latencies_ms.extend(r.latencies_ms);
        report.ok += r.ok;
        report.client_errors += r.client_errors;
        report.server_errors += r.server_errors;
        report.transport_errors += r.transport_errors;
    }
    report.latencies_ms.sort_by(f64::total_cmp);
    Ok(report)
}

/// One client, one endpoint after the other: the latency of each request alone.
fn single_client(base: &str, id: &str) -> Vec<EndpointLatency> {
    let agent = agent();
    let jog =
        serde_json::json!({"arm": "r_arm", "linear_m_s": [0.0, 0.0, 0.01], "duration_s": 0.1});
    let gripper = serde_json::json!({"arm": "r_arm", "opening_m": 0.05});
    let endpoints: [(&str, &str, Option<&serde_json::Value>); 6] = [
        ("GET", "/api/v1/health", None),
        ("GET", "/api/v1/sessions/{id}", None),
        ("GET", "/api/v1/sessions/{id}/state", None),
        ("GET", "/api/v1/sessions/{id}/sensors", None),
        ("POST", "/api/v1/sessions/{id}/jog", Some(&jog)),
        ("POST", "/api/v1/sessions/{id}/gripper", Some(&gripper)),
    ];
    endpoints
        .iter()
        .map(|(method, path, body)| {
            let url = format!("{base}{}", path.replace("{id}", id));
            let mut e = EndpointLatency {
                name: format!("{method:<4} {path}"),
                latencies_ms: Vec::with_capacity(SINGLE_CLIENT_REQUESTS),
                failed: 0,
            };
            for _ in 0..SINGLE_CLIENT_REQUESTS {
                let start = Instant::now();
                let answer = match body {
                    Some(b) => agent.post(&url).send_json(b),
                    None => agent.get(&url).call(),
                };
                match answer {
                    Ok(mut resp) if resp.status().is_success() => {
                        let _ = resp.body_mut().read_to_vec();
                        e.latencies_ms.push(start.elapsed().as_secs_f64() * 1e3);
                    }
                    _ => e.failed += 1,
                }
            }
            e.latencies_ms.sort_by(f64::total_cmp);
            e
        })
        .collect()
}

/// A client with its own keep-alive connection that returns every status as data.
fn agent() -> ureq::Agent {
    let config = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(10)))
        .build();
    ureq::Agent::new_with_config(config)
}

#[derive(Default)]
struct ClientResult {
    latencies_ms: Vec<f64>,
    ok: usize,
    client_errors: usize,
    server_errors: usize,
    transport_errors: usize,
}

/// One client: its own connection (kept alive), requests back to back.
fn client(base: &str, paths: &[String], index: usize, requests: usize) -> ClientResult {
    let agent = agent();
    let mut r = ClientResult {
        latencies_ms: Vec::with_capacity(requests),
        ..ClientResult::default()
    };
    for k in 0..requests {
        let path = &paths[(index + k) % paths.len()];
        let start = Instant::now();
        match agent.get(format!("{base}{path}")).call() {
            Ok(mut resp) => {
                // The whole body is part of the answer's latency.
                let _ = resp.body_mut().read_to_vec();
                r.latencies_ms.push(start.elapsed().as_secs_f64() * 1e3);
                match resp.status().as_u16() {
                    200..=299 => r.ok += 1,
                    500..=599 => r.server_errors += 1,
                    _ => r.client_errors += 1,
                }
            }
            Err(_) => r.transport_errors += 1,
        }
    }
    r
}
