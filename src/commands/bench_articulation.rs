//! `mantis bench articulation [--quick] [--runs N]`: reproduction of the thesis's chapter-4
//! experiments on synthetic ground truths (prediction errors as in Table 4.2, noise and
//! outlier sweeps, convergence, roll-up door selection sequence, σ sweep, learned priors on
//! partly observed doors, loop search on a closed four-bar) and timings (medians) of fitting
//! and structure estimation. The NumPy/SciPy baseline ratio is measured by
//! `cargo run --release -p mantis-articulation --example perf`.

use std::process::ExitCode;
use std::time::Instant;

use mantis_articulation::rand::SeedableRng;
use mantis_articulation::rand::rngs::StdRng;
use mantis_articulation::structure::estimate_structure;
use mantis_articulation::synth::{SampleSpec, Truth, prediction_error, sample};
use mantis_articulation::{FitConfig, ModelKind, Observation, fit_and_select, fit_model};

use mantis_articulation::experiments::{median, outlier_cell};

fn time_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut t = Vec::with_capacity(runs);
    for _ in 0..runs {
        let s = Instant::now();
        f();
        t.push(s.elapsed().as_secs_f64() * 1e3);
    }
    median(t)
}

fn timings(runs: usize) {
    println!("## Timings (medians of {runs} runs, this build's profile)");
    let mut rng = StdRng::seed_from_u64(1);
    let t = Truth::standard("revolute").unwrap();
    for n in [30usize, 200] {
        let obs = sample(
            &t,
            &SampleSpec {
                n,
                ..SampleSpec::default()
            },
            &mut rng,
        );
        let cfg = SampleSpec::default().fit_config();
        let ms = time_ms(runs, || {
            let _ = fit_and_select(&obs, &cfg);
        });
        println!("fit+select all candidates, {n} obs (full poses): {ms:.2} ms");
        for kind in ModelKind::ALL {
            let ms = time_ms(runs.min(5), || {
                let _ = fit_model(kind, &obs, &cfg);
            });
            println!("  {} alone: {ms:.2} ms", kind.name());
        }
        let pos: Vec<Observation> = obs
            .iter()
            .map(|o| Observation::position(o.position_m))
            .collect();
        let ms = time_ms(runs, || {
            let _ = fit_and_select(&pos, &cfg);
        });
        println!("fit+select all candidates, {n} obs (positions only): {ms:.2} ms");
    }
    let g = Truth::standard("rollup").unwrap();
    let obs = sample(
        &g,
        &SampleSpec {
            n: 1000,
            sigma_pos_m: 0.01,
            ..SampleSpec::default()
        },
        &mut rng,
    );
    let cfg = FitConfig {
        sigma_pos_m: 0.01,
        ..FitConfig::default()
    };
    let ms = time_ms(runs.min(5), || {
        let _ = fit_model(ModelKind::Gp, &obs, &cfg);
    });
    println!("gp on 1000 obs: {ms:.1} ms");
    let mt = mantis_articulation::synth::yardstick_track(10, 100, &mut rng);
    let cfg = FitConfig {
        sigma_pos_m: 0.002,
        sigma_orient_rad: 1f64.to_radians(),
        ..FitConfig::default()
    };
    let ms = time_ms(runs.min(3), || {
        let _ = estimate_structure(&mt, &cfg);
    });
    println!("structure, 10 parts x 100 obs: {ms:.0} ms");
    println!();
}

fn table_4_2(runs: usize) {
    println!(
        "## Prediction errors (Table 4.2 analog): 200 samples, 20 for training, rest for testing, {runs} folds"
    );
    println!("object | sigma | rigid | prismatic | revolute | gp | selected");
    let cases = [
        ("microwave (revolute)", "revolute", 0.002, 2.0),
        ("drawer (prismatic)", "prismatic", 0.002, 2.0),
        ("garage door (roll-up)", "rollup", 0.05, 5.0),
    ];
    for (label, truth, sp, so) in cases {
        let t = Truth::standard(truth).unwrap();
        let spec = SampleSpec {
            n: 200,
            sigma_pos_m: sp,
            sigma_orient_rad: f64::to_radians(so),
            ..SampleSpec::default()
        };
        // Every column is its model's own optimum, so no candidate may be cut short.
        let cfg = FitConfig {
            prune_hopeless: false,
            ..spec.fit_config()
        };
        let mut errs = vec![(Vec::new(), Vec::new()); 4];
        let mut selected = Vec::new();
        for fold in 0..runs {
            let mut rng = StdRng::seed_from_u64(100 + fold as u64);
            let all = sample(&t, &spec, &mut rng);
            let (train, test) = (&all[..20], &all[20..]);
            let Ok((best, cands)) = fit_and_select(train, &cfg) else {
                continue;
            };
            selected.push(best.kind().name());
            for (i, kind) in [
                ModelKind::Rigid,
                ModelKind::Prismatic,
                ModelKind::Revolute,
                ModelKind::Gp,
            ]
            .iter()
            .enumerate()
            {
                if let Some(f) = cands
                    .iter()
                    .find(|c| c.kind() == *kind)
                    .and_then(|c| c.fitted())
                {
                    let (mut ep, mut er) = (0.0, 0.0);
                    for z in test {
                        let r = f.model.residual(z, &f.noise);
                        ep += r.e_pos_m;
                        er += r.e_rot_rad;
                    }
                    errs[i].0.push(ep / test.len() as f64);
                    errs[i].1.push(er.to_degrees() / test.len() as f64);
                }
            }
        }
        let cell = |i: usize| {
            format!(
                "{:.4} m / {:.2}°",
                median(errs[i].0.clone()),
                median(errs[i].1.clone())
            )
        };
        selected.sort();
        selected.dedup();
        println!(
            "{label} | {sp} m, {so}° | {} | {} | {} | {} | {}",
            cell(0),
            cell(1),
            cell(2),
            cell(3),
            selected.join(",")
        );
    }
    println!(
        "(thesis, real objects: microwave revolute 0.0003 m / 0.15°, drawer prismatic 0.0016 m / 1.36°, garage door GP 0.0450 m / 0.93°; errors here include the test samples' own noise)"
    );
    println!();
}

fn outlier_sweep(runs: usize) {
    println!(
        "## Outlier sweep: estimated γ and prediction error vs noise-free truth (n=100, σ=0.01 m, {runs} runs, medians)"
    );
    println!("gamma | rigid γ̂ / err | prismatic γ̂ / err | revolute γ̂ / err");
    for gamma in [0.0, 0.2, 0.5, 0.65, 0.8, 0.95] {
        let mut row = format!("{gamma:.2}");
        for (name, kind) in [
            ("rigid", ModelKind::Rigid),
            ("prismatic", ModelKind::Prismatic),
            ("revolute", ModelKind::Revolute),
        ] {
            let (g, e) = outlier_cell(name, kind, gamma, runs).expect("standard truth");
            row += &format!(" | {g:.2} / {e:.4} m");
        }
        println!("{row}");
    }
    println!(
        "(thesis: error at γ=0.5 within 2× the outlier-free error; rigid robust to 0.95, prismatic 0.8, revolute 0.65)"
    );
    println!();
}

fn noise_and_convergence(runs: usize) {
    println!(
        "## Noise sweep (n=100) and convergence (σ=0.05 m): position prediction error, medians of {runs} runs"
    );
    println!("sigma_pos | rigid | prismatic | revolute | gp");
    let names = ["rigid", "prismatic", "revolute", "rollup"];
    let kinds = [
        ModelKind::Rigid,
        ModelKind::Prismatic,
        ModelKind::Revolute,
        ModelKind::Gp,
    ];
    let run = |spec: SampleSpec| -> String {
        let mut row = String::new();
        for (name, kind) in names.iter().zip(kinds) {
            let t = Truth::standard(name).unwrap();
            let mut e = Vec::new();
            for r in 0..runs {
                let mut rng = StdRng::seed_from_u64(300 + r as u64);
                let obs = sample(&t, &spec, &mut rng);
                if let Ok(f) = fit_model(kind, &obs, &spec.fit_config()) {
                    e.push(prediction_error(&f.model, &t, &f.noise, 100, &mut rng).0);
                }
            }
            row += &format!(" | {:.4}", median(e));
        }
        row
    };
    for s in [0.001, 0.01, 0.05, 0.1, 0.5] {
        println!(
            "{s}{}",
            run(SampleSpec {
                n: 100,
                sigma_pos_m: s,
                ..SampleSpec::default()
            })
        );
    }
    println!();
    println!("n (σ=0.05 m) | rigid | prismatic | revolute | gp");
    for n in [3usize, 5, 10, 20, 50] {
        println!(
            "{n}{}",
            run(SampleSpec {
                n,
                sigma_pos_m: 0.05,
                ..SampleSpec::default()
            })
        );
    }
    println!("(thesis: all converge within 10-20 samples)");
    println!();
}

fn rollup_sequence() {
    println!(
        "## Roll-up door: selected model as ordered samples arrive (σ=0.01 m; thesis Fig. 4.25: prismatic → revolute → GP)"
    );
    let t = Truth::standard("rollup").unwrap();
    let mut rng = StdRng::seed_from_u64(400);
    let spec = SampleSpec {
        n: 50,
        sigma_pos_m: 0.01,
        ordered: true,
        ..SampleSpec::default()
    };
    let obs = sample(&t, &spec, &mut rng);
    let cfg = spec.fit_config();
    let mut seq: Vec<(usize, &str)> = Vec::new();
    for n in 1..=obs.len() {
        if let Ok((b, _)) = fit_and_select(&obs[..n], &cfg)
            && seq.last().is_none_or(|l| l.1 != b.kind().name())
        {
            seq.push((n, b.kind().name()));
        }
    }
    println!(
        "{}",
        seq.iter()
            .map(|(n, m)| format!("n={n}: {m}"))
            .collect::<Vec<_>>()
            .join(" → ")
    );
    println!();
    println!(
        "## Assumed σ sweep at n=50 on the roll-up door (thesis Fig. 4.26: GP for σ ≤ 0.02, revolute up to 0.2, rigid above)"
    );
    let obs50 = sample(
        &t,
        &SampleSpec {
            n: 50,
            sigma_pos_m: 0.01,
            ..SampleSpec::default()
        },
        &mut rng,
    );
    let mut line = Vec::new();
    for s in [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0] {
        let cfg = FitConfig {
            sigma_pos_m: s,
            ..FitConfig::default()
        };
        if let Ok((b, _)) = fit_and_select(&obs50, &cfg) {
            line.push(format!("σ={s}: {}", b.kind().name()));
        }
    }
    println!("{}", line.join(", "));
    println!();
}

/// Fig. 4.15: priors learned from full trajectories cut the prediction error of a partly
/// observed new door.
fn prior_table(runs: usize) {
    use mantis_articulation::experiments::prior_prediction_experiment;
    println!("## Priors, partly observed door (Fig. 4.15; thesis: error cut by 3x and more)");
    println!("| observed | no prior (m) | with priors (m) | improvement | merged runs |");
    println!("|---|---|---|---|---|");
    for r in prior_prediction_experiment(11, runs.max(3)) {
        println!(
            "| {:.0} % | {:.3} ± {:.3} | {:.3} ± {:.3} | {:.1}x | {}/{} |",
            r.observed_fraction * 100.0,
            r.error_no_prior_m,
            r.sd_no_prior_m,
            r.error_prior_m,
            r.sd_prior_m,
            r.improvement,
            r.merged_runs,
            r.runs
        );
    }
    println!();
}

/// Fig. 4.18: loop search from the spanning tree against enumerating every graph.
fn loop_table(runs: usize) {
    use mantis_articulation::experiments::loop_search_experiment;
    let t0 = Instant::now();
    let rows = loop_search_experiment(5, runs.max(4));
    let wall_s = t0.elapsed().as_secs_f64();
    let n = rows.len().max(1) as f64;
    let pct = |f: &dyn Fn(&mantis_articulation::experiments::LoopSearchRow) -> bool| {
        100.0 * rows.iter().filter(|r| f(r)).count() as f64 / n
    };
    let evals = |f: &dyn Fn(&mantis_articulation::experiments::LoopSearchRow) -> usize| {
        rows.iter().map(f).sum::<usize>() as f64 / n
    };
    println!(
        "## Loop search, closed four-bar (Fig. 4.18), {} runs, {wall_s:.1} s",
        rows.len()
    );
    println!("| | mantis | thesis |");
    println!("|---|---|---|");
    let mean_gap = |f: &dyn Fn(&mantis_articulation::experiments::LoopSearchRow) -> f64| {
        100.0 * rows.iter().map(f).sum::<f64>() / n
    };
    println!(
        "| spanning tree: BIC worse than the optimum by (mean) | {:.1} % | 35.2 % |",
        mean_gap(&|r| r.tree_gap)
    );
    println!(
        "| neighbourhood search: worse than the optimum by (mean) | {:.1} % | 4.3 % |",
        mean_gap(&|r| r.search_gap)
    );
    println!(
        "| search finds the optimum | {:.0} % of runs | 57.5 % |",
        pct(&|r| r.search_optimal)
    );
    println!(
        "| graphs evaluated, search / full enumeration | {:.1} / {:.1} | |",
        evals(&|r| r.search_evaluations),
        evals(&|r| r.full_evaluations)
    );
    println!(
        "| selected graph is a loop with 1 DOF | {:.0} % | |",
        pct(&|r| r.search_is_loop && r.search_dofs == 1)
    );
    println!();
}

pub fn run(rest: &[String]) -> ExitCode {
    let quick = rest.iter().any(|a| a == "--quick");
    let runs = rest
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| rest.get(i + 1))
        .and_then(|s| s.parse::<usize>().ok())
        .unwrap_or(if quick { 3 } else { 10 });
    if let Some(bad) = rest
        .iter()
        .find(|a| a.starts_with("--") && *a != "--quick" && *a != "--runs")
    {
        return super::bad_input(format!(
            "bench articulation: unknown option {bad} (known: --quick, --runs N)"
        ));
    }
    println!("# mantis bench articulation (runs={runs})\n");
    timings(if quick { 5 } else { 21 });
    table_4_2(runs);
    outlier_sweep(runs);
    noise_and_convergence(runs);
    rollup_sequence();
    prior_table(runs);
    loop_table(runs);
    ExitCode::SUCCESS
}
