//! `mantis bench teach [--trials N] [--jobs J] [--format text|json]`: the reproduction of the
//! thesis's chapter-8 experiments in MuJoCo, each configuration one `mantis run teach` of N
//! seeded trials (its own child process, J at a time, on a scratch store): pick-and-place
//! after 1, 2, 4 and 8 demonstrations with the objects placed anew within the demonstrated
//! range (Fig. 8.6), the tables swapped, a box across the carrying path, the U-shaped
//! obstacle with the incremental and the global planner, the TP-GMM baseline on the same
//! demonstrations, and wiping a board of the demonstrated size and of other sizes. The
//! table says for each the success rate, the median final error, the closest approach to
//! the obstacle and the failures by cause; every line is reproduced by the `mantis run
//! teach` command it names.

use std::process::{Command, ExitCode, Stdio};
use std::time::Instant;

use mantis_engine::TeachReport;
use serde::Serialize;

/// One configuration of the benchmark: what the thesis measured, and our arguments.
struct Config {
    name: &'static str,
    thesis: &'static str,
    args: &'static [&'static str],
}

const CONFIGS: &[Config] = &[
    Config {
        name: "pick_place, 1 demo",
        thesis: "not reliable (Fig. 8.6)",
        args: &["--task", "pick_place", "--demos", "1"],
    },
    Config {
        name: "pick_place, 2 demos",
        thesis: "picks, misses the place",
        args: &["--task", "pick_place", "--demos", "2"],
    },
    Config {
        name: "pick_place, 4 demos",
        thesis: "reliable",
        args: &["--task", "pick_place", "--demos", "4"],
    },
    Config {
        name: "pick_place, 8 demos",
        thesis: "reliable",
        args: &["--task", "pick_place", "--demos", "8"],
    },
    Config {
        name: "tables swapped",
        thesis: "generalises (Fig. 8.5)",
        args: &["--task", "pick_place", "--swap-tables"],
    },
    Config {
        name: "box obstacle",
        thesis: "avoided (Fig. 8.7)",
        args: &["--task", "pick_place", "--obstacle", "box"],
    },
    Config {
        name: "U-shape, incremental",
        thesis: "stuck (Fig. 8.10)",
        args: &["--task", "pick_place", "--obstacle", "u_shape"],
    },
    Config {
        name: "U-shape, global",
        thesis: "solved (Fig. 8.10)",
        args: &[
            "--task",
            "pick_place",
            "--obstacle",
            "u_shape",
            "--planner",
            "global",
        ],
    },
    Config {
        name: "TP-GMM baseline",
        thesis: "-",
        args: &["--task", "pick_place", "--planner", "tpgmm"],
    },
    Config {
        name: "wipe",
        thesis: "cleans (Fig. 8.8)",
        args: &["--task", "wipe"],
    },
    Config {
        name: "wipe, board ×0.7",
        thesis: "cleans",
        args: &["--task", "wipe", "--board-scale", "0.7"],
    },
    Config {
        name: "wipe, board ×1.3",
        thesis: "parts may stay dirty",
        args: &["--task", "wipe", "--board-scale", "1.3"],
    },
];

#[derive(Serialize)]
struct Row {
    name: &'static str,
    command: String,
    thesis: &'static str,
    trials: usize,
    successes: usize,
    success_rate: f64,
    median_final_error_m: f64,
    min_obstacle_distance_m: Option<f64>,
    mean_coverage: Option<f64>,
    failures: Vec<(String, usize)>,
    wall_s: f64,
}

#[derive(Serialize)]
struct Bench {
    trials: u32,
    rows: Vec<Row>,
    wall_s: f64,
}

fn parse(rest: &[String]) -> Result<(u32, usize, bool), String> {
    let (mut trials, mut jobs, mut json) = (20u32, 2usize, false);
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--trials" => {
                trials = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|n| (1..=1000).contains(n))
                    .ok_or("bench teach: --trials takes a number in 1..=1000")?;
            }
            "--jobs" => {
                jobs = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|n| (1..=64).contains(n))
                    .ok_or("bench teach: --jobs takes a number in 1..=64")?;
            }
            "--format" => match it.next().map(String::as_str) {
                Some("json") => json = true,
                Some("text") => json = false,
                _ => return Err("bench teach: --format takes text or json".into()),
            },
            other => {
                return Err(format!(
                    "bench teach: unknown argument '{other}' (valid: --trials N, --jobs J, --format text|json)"
                ));
            }
        }
    }
    Ok((trials, jobs, json))
}

fn command_line(c: &Config, trials: u32) -> String {
    format!(
        "mantis run teach {} --trials {trials} --seed 1 --format json",
        c.args.join(" ")
    )
}

fn row(c: &Config, trials: u32, report: &TeachReport, wall_s: f64) -> Row {
    let mut errors: Vec<f64> = report
        .trials
        .iter()
        .map(|t| t.final_error_m)
        .filter(|e| e.is_finite())
        .collect();
    errors.sort_by(f64::total_cmp);
    let mut failures: Vec<(String, usize)> = Vec::new();
    for t in report.trials.iter().filter(|t| !t.success) {
        let why = t.failure.clone().unwrap_or_else(|| "unknown".into());
        match failures.iter_mut().find(|(w, _)| *w == why) {
            Some((_, n)) => *n += 1,
            None => failures.push((why, 1)),
        }
    }
    let coverage: Vec<f64> = report.trials.iter().filter_map(|t| t.coverage).collect();
    let successes = report.trials.iter().filter(|t| t.success).count();
    Row {
        name: c.name,
        command: command_line(c, trials),
        thesis: c.thesis,
        trials: report.trials.len(),
        successes,
        success_rate: report.success_rate,
        median_final_error_m: errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN),
        min_obstacle_distance_m: report
            .trials
            .iter()
            .filter_map(|t| t.min_obstacle_distance_m)
            .reduce(f64::min),
        mean_coverage: (!coverage.is_empty())
            .then(|| coverage.iter().sum::<f64>() / coverage.len() as f64),
        failures,
        wall_s,
    }
}

pub fn run(rest: &[String]) -> ExitCode {
    let (trials, jobs, json) = match parse(rest) {
        Ok(p) => p,
        Err(e) => return super::bad_input(e),
    };
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return super::failure(format!("cannot find this program: {e}")),
    };
    // A scratch store: the benchmark's demonstrations and trials are not the user's records.
    let scratch = std::env::temp_dir().join(format!("mantis-bench-teach-{}", std::process::id()));
    let result = run_all(&exe, &scratch, trials, jobs, json);
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

fn run_all(
    exe: &std::path::Path,
    scratch: &std::path::Path,
    trials: u32,
    jobs: usize,
    json: bool,
) -> ExitCode {
    let started = Instant::now();
    let mut rows = Vec::new();
    for batch in CONFIGS.chunks(jobs) {
        let mut children = Vec::new();
        for (k, c) in batch.iter().enumerate() {
            let child = Command::new(exe)
                .arg("--data-dir")
                .arg(scratch.join(format!("{}-{k}", rows.len())))
                .args(["run", "teach"])
                .args(c.args)
                .args(["--trials", &trials.to_string(), "--seed", "1"])
                .args(["--format", "json"])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn();
            match child {
                Ok(ch) => children.push((c, ch, Instant::now())),
                Err(e) => return super::failure(format!("cannot start {}: {e}", c.name)),
            }
        }
        for (c, child, t0) in children {
            let out = match child.wait_with_output() {
                Ok(o) => o,
                Err(e) => return super::failure(format!("{}: {e}", c.name)),
            };
            if !out.status.success() {
                return super::failure(format!(
                    "{} ({}) exited with {}: {}",
                    c.name,
                    command_line(c, trials),
                    out.status,
                    String::from_utf8_lossy(&out.stderr).trim()
                ));
            }
            let report: TeachReport = match serde_json::from_slice::<serde_json::Value>(&out.stdout)
                .map_err(|e| e.to_string())
                .and_then(|v| serde_json::from_value(v).map_err(|e| e.to_string()))
            {
                Ok(r) => r,
                Err(e) => return super::failure(format!("{}: unreadable report: {e}", c.name)),
            };
            let r = row(c, trials, &report, t0.elapsed().as_secs_f64());
            if !json {
                eprintln!(
                    "{:<22} {:>3}/{:<3} ({:.0} s)",
                    r.name, r.successes, r.trials, r.wall_s
                );
            }
            rows.push(r);
        }
    }
    let bench = Bench {
        trials,
        rows,
        wall_s: started.elapsed().as_secs_f64(),
    };
    if json {
        match serde_json::to_string(&bench) {
            Ok(s) => println!("{s}"),
            Err(e) => return super::failure(e),
        }
    } else {
        print!("{}", table(&bench));
    }
    ExitCode::SUCCESS
}

fn table(b: &Bench) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "teaching by demonstration in MuJoCo (PR2), {} seeded trials per line, {:.0} s",
        b.trials, b.wall_s
    );
    let _ = writeln!(
        s,
        "| configuration | success | median final error | closest to obstacle | coverage | failures | thesis |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for r in &b.rows {
        let failures: Vec<String> = r.failures.iter().map(|(w, n)| format!("{n} {w}")).collect();
        let _ = writeln!(
            s,
            "| {} | {}/{} ({:.0} %) | {:.0} mm | {} | {} | {} | {} |",
            r.name,
            r.successes,
            r.trials,
            r.success_rate * 100.0,
            r.median_final_error_m * 1e3,
            r.min_obstacle_distance_m
                .map_or_else(|| "-".into(), |d| format!("{:.0} mm", d * 1e3)),
            r.mean_coverage
                .map_or_else(|| "-".into(), |c| format!("{:.0} %", c * 100.0)),
            if failures.is_empty() {
                "-".into()
            } else {
                failures.join(", ")
            },
            r.thesis
        );
    }
    s
}
