//! Speed benchmark of articulation fitting against its baseline, the NumPy/SciPy implementation
//! of the same fits in `benches/articulation/fit_baseline.py` (rigid, prismatic, revolute and a
//! 1-D PCA GP by `scipy.optimize.least_squares`, every structure pair fitted eagerly on one
//! thread).
//!
//! `cargo run --release -p mantis-articulation --example perf [-- --runs N] [--no-python]
//! [--only NAME] [--estimate-only] [--per-model]` (`--estimate-only`: just the whole structure
//! estimate, for profiling)
//!
//! Generates fixed-seed tracks (30 and 200 observations of rigid, prismatic and revolute
//! links, full poses and positions only; a roll-up door of 1000 observations for the GP; a
//! 10-part yardstick with 100 frames for the structure), times the mantis fits (medians), writes
//! the same tracks to a temporary directory and runs the baseline on them with `$MANTIS_PYTHON`
//! (default: the checkout's `.venv/bin/python`), which prints its own medians as JSON. Prints
//! one table: task | target | mantis | numpy/scipy | ratio. The `mantis fit` path is timed on
//! `articulation/cabinet_one/001.log` of the recorded data set (`mantis-testdata`); without it
//! the example says where it looked and exits with 2. `benches/fit.rs` measures the same fits
//! with criterion.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

use mantis_articulation::experiments::{median, yardstick_track};
use mantis_articulation::synth::{SampleSpec, Truth, sample};
use mantis_articulation::{
    FitConfig, ModelKind, MultiTrack, Observation, estimate_structure, fit_and_select, fit_model,
    fit_report, lazy_spanning_tree, minimum_spanning_tree,
};
use rand::SeedableRng;
use rand::rngs::StdRng;

/// CPU time of this thread in ns (Linux `schedstat`): unlike wall time it does not grow when
/// other processes share the cores.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

thread_local! {
    static CPU_MS: std::cell::Cell<f64> = const { std::cell::Cell::new(f64::NAN) };
}

/// Median wall time in ms; the mean CPU time of the same runs is left in `CPU_MS` (the
/// kernel updates a running thread's CPU time only at scheduler ticks, so it is taken over the
/// whole batch).
fn time_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm-up (allocator, caches)
    let mut t = Vec::with_capacity(runs);
    std::thread::yield_now();
    let c0 = thread_cpu_ns();
    for _ in 0..runs {
        let s = Instant::now();
        f();
        t.push(s.elapsed().as_secs_f64() * 1e3);
    }
    std::thread::yield_now();
    let cpu = match (c0, thread_cpu_ns()) {
        (Some(a), Some(b)) if runs > 0 => (b - a) as f64 * 1e-6 / runs as f64,
        _ => f64::NAN,
    };
    CPU_MS.with(|m| m.set(cpu));
    median(t)
}

/// The structure's pair fits: every pair's relative track fitted and selected, then the
/// minimum spanning tree over BIC (the part of `estimate_structure` before its DOF and
/// closed-chain search). Returns the selected kinds and the tree's edge indices.
fn pair_tree(mt: &MultiTrack, cfg: &FitConfig) -> (Vec<ModelKind>, Vec<usize>) {
    let p = mt.parts.len();
    let (mut costs, mut kinds) = (Vec::new(), Vec::new());
    for i in 0..p {
        for j in i + 1..p {
            let (z, _) = mt.relative(i, j);
            if let Ok((best, _)) = fit_and_select(&z, cfg) {
                costs.push((i, j, best.bic));
                kinds.push(best.kind());
            }
        }
    }
    let tree = minimum_spanning_tree(p, &costs);
    (kinds, tree)
}

/// One benchmark track and how the baseline should treat it.
struct Task {
    name: String,
    target_ms: Option<f64>,
    /// "fit_all", "gp" or "structure".
    kind: &'static str,
    cfg: FitConfig,
    obs: Vec<Observation>,
    multi: Option<MultiTrack>,
    mantis_ms: f64,
    mantis_cpu_ms: f64,
}

fn obs_json(o: &Observation, out: &mut String) {
    let p = o.position_m;
    match o.rotation {
        Some(r) => {
            let q = r.quaternion();
            let _ = write!(
                out,
                "[{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e}]",
                p.x, p.y, p.z, q.i, q.j, q.k, q.w
            );
        }
        None => {
            let _ = write!(out, "[{:.17e},{:.17e},{:.17e}]", p.x, p.y, p.z);
        }
    }
}

fn task_json(t: &Task) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "{{\"name\":\"{}\",\"kind\":\"{}\",\"sigma_pos_m\":{},\"sigma_orient_rad\":{},\
         \"mlesac_iterations\":{},\"mlesac_min_iterations\":{},\"gp_max_points\":{},",
        t.name,
        t.kind,
        t.cfg.sigma_pos_m,
        t.cfg.sigma_orient_rad,
        t.cfg.mlesac_iterations,
        t.cfg.mlesac_min_iterations,
        t.cfg.gp_max_points
    );
    if let Some(mt) = &t.multi {
        s += "\"frames\":[";
        for (fi, f) in mt.frames.iter().enumerate() {
            if fi > 0 {
                s.push(',');
            }
            s.push('[');
            for (pi, o) in f.iter().enumerate() {
                if pi > 0 {
                    s.push(',');
                }
                match o {
                    Some(o) => obs_json(o, &mut s),
                    None => s += "null",
                }
            }
            s.push(']');
        }
        s += "]}";
    } else {
        s += "\"obs\":[";
        for (i, o) in t.obs.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            obs_json(o, &mut s);
        }
        s += "]}";
    }
    s
}

/// Minimal reader of the baseline's flat `{"name": ms, ...}` output.
fn parse_flat_json(s: &str) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    let body = s.trim().trim_start_matches('{').trim_end_matches('}');
    for item in body.split(',') {
        let mut kv = item.splitn(2, ':');
        let (Some(k), Some(v)) = (kv.next(), kv.next()) else {
            continue;
        };
        let k = k.trim().trim_matches('"').to_string();
        if let Ok(v) = v.trim().parse::<f64>() {
            out.insert(k, v);
        }
    }
    out
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn main() -> ExitCode {
    let cabinet = match mantis_testdata::try_data("articulation/cabinet_one/001.log") {
        Ok(p) => p,
        Err(e) => {
            eprintln!("perf: {e}");
            return ExitCode::from(2);
        }
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let runs: usize = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(21);
    let no_python = args.iter().any(|a| a == "--no-python");
    // `--per-model`: per-candidate times on every fit_all track (default: revolute tracks).
    let per_model = args.iter().any(|a| a == "--per-model");

    let spec0 = SampleSpec::default();
    let cfg0 = FitConfig {
        sigma_pos_m: spec0.sigma_pos_m,
        sigma_orient_rad: spec0.sigma_orient_rad,
        ..FitConfig::default()
    };
    let mut tasks = Vec::new();
    for n in [30usize, 200] {
        for (ti, truth) in ["rigid", "prismatic", "revolute"].iter().enumerate() {
            for position_only in [false, true] {
                let mut rng = StdRng::seed_from_u64(1000 + 10 * n as u64 + ti as u64);
                let t = Truth::standard(truth).expect("standard truth");
                let spec = SampleSpec {
                    n,
                    position_only,
                    ..spec0
                };
                let obs = sample(&t, &spec, &mut rng);
                let target = match n {
                    30 => 1.0,
                    _ => 10.0,
                };
                tasks.push(Task {
                    name: format!(
                        "fit_all {truth} {n} {}",
                        if position_only { "pos" } else { "pose" }
                    ),
                    target_ms: Some(target),
                    kind: "fit_all",
                    cfg: cfg0.clone(),
                    obs,
                    multi: None,
                    mantis_ms: f64::NAN,
                    mantis_cpu_ms: f64::NAN,
                });
            }
        }
    }
    {
        let mut rng = StdRng::seed_from_u64(7);
        let t = Truth::standard("rollup").expect("rollup");
        let spec = SampleSpec {
            n: 1000,
            sigma_pos_m: 0.01,
            ..spec0
        };
        tasks.push(Task {
            name: "gp rollup 1000 pose".into(),
            target_ms: Some(200.0),
            kind: "gp",
            cfg: FitConfig {
                sigma_pos_m: 0.01,
                ..FitConfig::default()
            },
            obs: sample(&t, &spec, &mut rng),
            multi: None,
            mantis_ms: f64::NAN,
            mantis_cpu_ms: f64::NAN,
        });
    }
    {
        let mut rng = StdRng::seed_from_u64(8);
        tasks.push(Task {
            // The same algorithm as the baseline: every pair fitted eagerly on one thread. The
            // ≤ 100 ms target is the whole structure estimate's (timed below).
            name: "structure pairs+tree 10 parts 100".into(),
            target_ms: None,
            kind: "structure",
            cfg: FitConfig {
                sigma_pos_m: 0.002,
                sigma_orient_rad: 1f64.to_radians(),
                ..FitConfig::default()
            },
            obs: Vec::new(),
            multi: Some(yardstick_track(10, 100, &mut rng)),
            mantis_ms: f64::NAN,
            mantis_cpu_ms: f64::NAN,
        });
    }

    // `--only SUBSTRING`: time just the matching tasks (for profiling).
    if let Some(only) = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
    {
        tasks.retain(|t| t.name.contains(only.as_str()));
    }
    // `--estimate-only`: skip the per-task timings (for profiling the whole structure estimate).
    let estimate_only = args.iter().any(|a| a == "--estimate-only");
    for t in tasks.iter_mut().filter(|_| !estimate_only) {
        let r = match t.kind {
            "structure" => runs.div_ceil(4).max(3),
            "gp" => runs.div_ceil(2).max(3),
            _ if t.obs.len() <= 30 => 4 * runs,
            _ => runs,
        };
        let (cfg, obs) = (&t.cfg, &t.obs);
        t.mantis_ms = match t.kind {
            "fit_all" => time_ms(r, || {
                let _ = fit_and_select(obs, cfg);
            }),
            "gp" => time_ms(r, || {
                let _ = fit_model(ModelKind::Gp, obs, cfg);
            }),
            _ => {
                let mt = t.multi.as_ref().expect("structure track");
                time_ms(r, || {
                    let _ = pair_tree(mt, cfg);
                })
            }
        };
        t.mantis_cpu_ms = CPU_MS.with(std::cell::Cell::get);
        let sel = match t.kind {
            "fit_all" => fit_and_select(obs, cfg)
                .map_or_else(|e| e.to_string(), |b| b.0.kind().name().to_string()),
            "structure" => {
                let mt = t.multi.as_ref().expect("track");
                let (kinds, tree) = pair_tree(mt, cfg);
                let rev = tree
                    .iter()
                    .filter(|&&e| kinds[e] == ModelKind::Revolute)
                    .count();
                // The same tree with the GP fitted only where it could still matter.
                let lazy_ms = time_ms(r, || {
                    let _ = lazy_spanning_tree(mt, cfg);
                });
                let lazy_cpu = CPU_MS.with(std::cell::Cell::get);
                let lazy = lazy_spanning_tree(mt, cfg).expect("lazy tree");
                let exact = lazy.models.iter().filter(|m| m.is_some()).count();
                format!(
                    "tree: {rev}/{} revolute; lazy_spanning_tree {lazy_ms:.3} ms (cpu {lazy_cpu:.3} ms), \
                     same tree {}, {exact}/{} pairs fully fitted",
                    tree.len(),
                    lazy.tree == tree,
                    lazy.pairs.len()
                )
            }
            _ => String::new(),
        };
        eprintln!(
            "{:<28} {:>9.3} ms (cpu {:.3} ms)  {sel}",
            t.name, t.mantis_ms, t.mantis_cpu_ms
        );
    }

    // Per-candidate times on the revolute tracks, for diagnosis.
    for t in tasks
        .iter()
        .filter(|t| t.kind == "fit_all" && (per_model || t.name.contains("revolute")))
    {
        let mut line = format!("  per model ({}):", t.name);
        for kind in ModelKind::ALL {
            let ms = time_ms(runs.min(7), || {
                let _ = fit_model(kind, &t.obs, &t.cfg);
            });
            let _ = write!(line, " {} {ms:.2} ms", kind.name());
        }
        eprintln!("{line}");
    }

    // Per-candidate times on an adjacent and a non-adjacent pair of the structure task.
    for t in tasks.iter().filter(|t| per_model && t.kind == "structure") {
        let mt = t.multi.as_ref().expect("structure track");
        for (i, j) in [(0usize, 1usize), (0, 2), (0, 5)] {
            let (z, _) = mt.relative(i, j);
            let mut line = format!("  per model (pair {i}-{j}):");
            for kind in ModelKind::ALL {
                let ms = time_ms(runs.min(7), || {
                    let _ = fit_model(kind, &z, &t.cfg);
                });
                let _ = write!(line, " {} {ms:.2} ms", kind.name());
            }
            let all = time_ms(runs.min(7), || {
                let _ = fit_and_select(&z, &t.cfg);
            });
            let sel = fit_and_select(&z, &t.cfg).map_or("-", |b| b.0.kind().name());
            let _ = write!(line, " | fit_and_select {all:.2} ms -> {sel}");
            eprintln!("{line}");
        }
    }

    // The whole structure estimate (DOFs and the closed-chain search included; median of
    // runs/4, at most 5): it carries the ≤ 100 ms target.
    let structure_ms = tasks
        .iter()
        .find(|t| t.kind == "structure")
        .and_then(|t| t.multi.as_ref().map(|mt| (mt, &t.cfg)))
        .map(|(mt, cfg)| {
            let structure_runs = runs.div_ceil(4).clamp(1, 5);
            let ms = time_ms(structure_runs, || {
                let _ = estimate_structure(mt, cfg);
            });
            let cpu = CPU_MS.with(std::cell::Cell::get);
            let what = estimate_structure(mt, cfg).map_or_else(
                |e| e.to_string(),
                |s| {
                    format!(
                        "{} edges, {} dofs, loop {}, BIC {:.3} (tree {:.3}), {} graphs",
                        s.edges.len(),
                        s.dofs,
                        s.is_loop,
                        s.bic,
                        s.tree_bic,
                        s.evaluated_graphs
                    )
                },
            );
            eprintln!(
                "estimate_structure (median of {structure_runs}): {ms:.1} ms (cpu {cpu:.1} ms) ({what})"
            );
            ms
        });

    // The `mantis fit` path on a real 99-observation track: read, parse, fit, report.
    let cabinet_ms = std::fs::read_to_string(&cabinet).ok().map(|text| {
        let wall = time_ms(runs, || {
            let (recs, _) = mantis_tracks::read_link_track(text.as_bytes(), usize::MAX)
                .expect("cabinet track parses");
            let obs: Vec<Observation> = recs
                .iter()
                .filter_map(|r| Observation::from_slice(&r.values()).ok())
                .collect();
            let _ = fit_report(&obs, &FitConfig::default());
        });
        (wall, CPU_MS.with(std::cell::Cell::get))
    });

    let mut python: BTreeMap<String, f64> = BTreeMap::new();
    if !no_python {
        let dir = std::env::temp_dir().join(format!("mantis-perf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        for (i, t) in tasks.iter().enumerate() {
            std::fs::write(dir.join(format!("{i:02}.json")), task_json(t)).expect("write track");
        }
        let py = std::env::var("MANTIS_PYTHON").unwrap_or_else(|_| {
            concat!(env!("CARGO_MANIFEST_DIR"), "/../../.venv/bin/python").to_string()
        });
        let script = repo_root().join("benches/articulation/fit_baseline.py");
        let out = Command::new(&py)
            .arg(&script)
            .arg(&dir)
            .arg("--runs")
            .arg(runs.div_ceil(3).max(3).to_string())
            .output();
        match out {
            Ok(o) if o.status.success() => {
                python = parse_flat_json(&String::from_utf8_lossy(&o.stdout));
                eprint!("{}", String::from_utf8_lossy(&o.stderr));
            }
            Ok(o) => eprintln!(
                "baseline failed ({}): {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
            ),
            Err(e) => eprintln!("cannot run {py}: {e}"),
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    println!(
        "task | target | mantis median (mean cpu) | numpy/scipy median (cpu) | ratio (wall, cpu)"
    );
    println!("---|---|---|---|---");
    for t in &tasks {
        let py = python.get(&t.name).copied();
        let py_cpu = python.get(&format!("{} cpu", t.name)).copied();
        println!(
            "{} | {} | {:.3} ms ({:.3}) | {} | {}",
            t.name,
            t.target_ms.map_or(String::new(), |x| format!("≤ {x} ms")),
            t.mantis_ms,
            t.mantis_cpu_ms,
            py.map_or("n/a".into(), |p| format!(
                "{p:.1} ms ({:.1})",
                py_cpu.unwrap_or(f64::NAN)
            )),
            py.map_or("n/a".into(), |p| format!(
                "{:.0}×, {:.0}×",
                p / t.mantis_ms,
                py_cpu.unwrap_or(f64::NAN) / t.mantis_cpu_ms
            )),
        );
    }
    if let Some(ms) = structure_ms {
        println!(
            "estimate_structure 10 parts 100 (pair fits + DOFs + closed-chain search, all cores) | ≤ 100 ms | {ms:.1} ms | | "
        );
    }
    if let Some((ms, cpu)) = cabinet_ms {
        println!(
            "mantis fit path (parse + fit_report), cabinet_one/001 (99 positions) | ≤ 20 ms (whole process) | {ms:.3} ms ({cpu:.3}) | | "
        );
    }
    println!("(medians of {runs} runs; structure and gp fewer; baseline medians of its own runs)");
    ExitCode::SUCCESS
}
