//! `mantis bench articulation [--quick] [--runs N] [--plots DIR | --no-plots]`: reproduction
//! of the thesis's chapter-4 experiments on synthetic ground truths (prediction errors as in
//! Table 4.2, noise and outlier sweeps, convergence, runtime against n, roll-up door selection
//! sequence, σ sweep, learned priors on partly observed doors, loop search on a closed
//! four-bar) and timings (medians) of fitting and structure estimation. Every table is printed
//! beside the thesis's numbers, and each figure is written as SVG to DIR (default
//! `bench-articulation`). The NumPy/SciPy baseline ratio is measured by
//! `cargo run --release -p mantis-articulation --example perf`.

use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::Instant;

use mantis_articulation::rand::SeedableRng;
use mantis_articulation::rand::rngs::StdRng;
use mantis_articulation::synth::{SampleSpec, Truth, prediction_error, sample};
use mantis_articulation::{
    FitConfig, ModelKind, Observation, estimate_structure, fit_and_select, fit_model,
};

use mantis_articulation::experiments::{median, outlier_cell};

use super::bench_plots::{Figure, Series, Style, write_svg};

/// Candidate names in the order of the selection figures' y axis.
const MODEL_AXIS: [&str; 5] = ["rigid", "prismatic", "revolute", "helical", "gp"];

fn model_index(name: &str) -> f64 {
    MODEL_AXIS
        .iter()
        .position(|m| *m == name)
        .map_or(f64::NAN, |i| i as f64)
}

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
    let mt = mantis_articulation::experiments::yardstick_track(10, 100, &mut rng);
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
        // A model that was never applicable to a fold (a hinge on a straight track) has no
        // prediction to score.
        let cell = |i: usize| {
            if errs[i].0.is_empty() {
                return "not applicable".to_owned();
            }
            format!(
                "{:.4} m / {:.2}°",
                median(errs[i].0.clone()),
                median(errs[i].1.clone())
            )
        };
        selected.sort_unstable();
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

fn outlier_sweep(runs: usize) -> Vec<Figure> {
    println!(
        "## Outlier sweep: estimated γ and prediction error vs noise-free truth (n=100, σ=0.01 m, {runs} runs, medians)"
    );
    println!("gamma | rigid γ̂ / err | prismatic γ̂ / err | revolute γ̂ / err");
    let models = [
        ("rigid", ModelKind::Rigid),
        ("prismatic", ModelKind::Prismatic),
        ("revolute", ModelKind::Revolute),
    ];
    let mut estimated = vec![Vec::new(); models.len()];
    let mut errors = vec![Vec::new(); models.len()];
    for gamma in [0.0, 0.2, 0.5, 0.65, 0.8, 0.95] {
        let mut row = format!("{gamma:.2}");
        for (m, (name, kind)) in models.iter().enumerate() {
            let (g, e) = outlier_cell(name, *kind, gamma, runs).expect("standard truth");
            write!(row, " | {g:.2} / {e:.4} m").expect("writing to a String");
            estimated[m].push((gamma, g));
            errors[m].push((gamma, e));
        }
        println!("{row}");
    }
    println!(
        "(thesis: error at γ=0.5 within 2× the outlier-free error; rigid robust to 0.95, prismatic 0.8, revolute 0.65)"
    );
    println!();
    let names = models.iter().map(|(name, _)| *name);
    vec![
        Figure::new(
            "fig_4_21_outlier_ratio.svg",
            "Estimated against true outlier ratio (Fig. 4.21; n=100, σ=0.01 m)",
            "true outlier ratio γ",
            "estimated γ̂",
        )
        .with(Series::new(
            "γ̂ = γ",
            vec![(0.0, 0.0), (1.0, 1.0)],
            Style::Lines,
        ))
        .with_lines(names.clone(), &estimated),
        Figure::new(
            "fig_4_22_outlier_error.svg",
            "Prediction error against outlier ratio (Fig. 4.22; thesis: ≤ 2× the outlier-free error at γ=0.5)",
            "true outlier ratio γ",
            "position error [m]",
        )
        .log_y()
        .with_lines(names, &errors),
    ]
}

fn noise_and_convergence(runs: usize) -> Vec<Figure> {
    println!(
        "## Noise sweep (n=100) and convergence (σ=0.05 m): position prediction error, medians of {runs} runs"
    );
    println!("sigma_pos | rigid | prismatic | revolute | gp");
    let names = ["rigid", "prismatic", "revolute", "rollup"];
    let labels = ["rigid", "prismatic", "revolute", "gp (roll-up door)"];
    let kinds = [
        ModelKind::Rigid,
        ModelKind::Prismatic,
        ModelKind::Revolute,
        ModelKind::Gp,
    ];
    let run = |spec: SampleSpec| -> Vec<f64> {
        let mut row = Vec::new();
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
            row.push(median(e));
        }
        row
    };
    let cells = |row: &[f64]| {
        row.iter().fold(String::new(), |mut s, e| {
            write!(s, " | {e:.4}").expect("writing to a String");
            s
        })
    };
    let mut noise = vec![Vec::new(); names.len()];
    for s in [0.001, 0.01, 0.05, 0.1, 0.5] {
        let row = run(SampleSpec {
            n: 100,
            sigma_pos_m: s,
            ..SampleSpec::default()
        });
        println!("{s}{}", cells(&row));
        for (m, e) in row.iter().enumerate() {
            noise[m].push((s, *e));
        }
    }
    println!();
    println!("n (σ=0.05 m) | rigid | prismatic | revolute | gp");
    let mut convergence = vec![Vec::new(); names.len()];
    for n in [3usize, 5, 10, 20, 50] {
        let row = run(SampleSpec {
            n,
            sigma_pos_m: 0.05,
            ..SampleSpec::default()
        });
        println!("{n}{}", cells(&row));
        for (m, e) in row.iter().enumerate() {
            convergence[m].push((n as f64, *e));
        }
    }
    println!("(thesis: all converge within 10-20 samples)");
    println!();
    vec![
        Figure::new(
            "fig_4_20_noise.svg",
            "Prediction error against observation noise (Fig. 4.20; n=100)",
            "σ_pos [m]",
            "position error [m]",
        )
        .log_x()
        .log_y()
        .with_lines(labels, &noise),
        Figure::new(
            "fig_4_23_convergence.svg",
            "Prediction error against training samples (Fig. 4.23; σ=0.05 m; thesis: converged within 10-20)",
            "observations n",
            "position error [m]",
        )
        .log_x()
        .log_y()
        .with_lines(labels, &convergence),
    ]
}

/// Fig. 4.24: the time to fit and select every candidate against the number of observations.
fn runtime_vs_n(quick: bool) -> Vec<Figure> {
    println!(
        "## Runtime against n: fit and select every candidate, revolute truth, full poses (Fig. 4.24; thesis: < 0.25 s for 30 samples)"
    );
    println!("| n | fit+select all (ms) | revolute alone (ms) | gp alone (ms) |");
    println!("|---|---|---|---|");
    let t = Truth::standard("revolute").unwrap();
    let cfg = SampleSpec::default().fit_config();
    let ns: &[usize] = if quick {
        &[10, 30, 100, 300]
    } else {
        &[10, 20, 30, 50, 100, 200, 500, 1000]
    };
    let mut all = Vec::new();
    let mut revolute = Vec::new();
    let mut gp = Vec::new();
    for &n in ns {
        let mut rng = StdRng::seed_from_u64(500 + n as u64);
        let obs = sample(
            &t,
            &SampleSpec {
                n,
                ..SampleSpec::default()
            },
            &mut rng,
        );
        let runs = if n <= 100 { 7 } else { 3 };
        let ms = time_ms(runs, || {
            let _ = fit_and_select(&obs, &cfg);
        });
        let rev = time_ms(runs, || {
            let _ = fit_model(ModelKind::Revolute, &obs, &cfg);
        });
        let g = time_ms(runs, || {
            let _ = fit_model(ModelKind::Gp, &obs, &cfg);
        });
        println!("| {n} | {ms:.2} | {rev:.2} | {g:.2} |");
        all.push((n as f64, ms));
        revolute.push((n as f64, rev));
        gp.push((n as f64, g));
    }
    println!();
    vec![
        Figure::new(
            "fig_4_24_runtime.svg",
            "Time to fit and select against n (Fig. 4.24; revolute truth, this build's profile)",
            "observations n",
            "time [ms]",
        )
        .log_x()
        .log_y()
        .with(Series::new("all candidates", all, Style::Lines))
        .with(Series::new("revolute alone", revolute, Style::Lines))
        .with(Series::new("gp alone", gp, Style::Lines))
        .with(Series::new(
            "thesis bound, all models at n=30",
            vec![(30.0, 250.0)],
            Style::Points,
        )),
    ]
}

fn rollup_sequence() -> Vec<Figure> {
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
    let mut selected = Vec::new();
    for n in 1..=obs.len() {
        if let Ok((b, _)) = fit_and_select(&obs[..n], &cfg) {
            selected.push((n as f64, model_index(b.kind().name())));
            if seq.last().is_none_or(|l| l.1 != b.kind().name()) {
                seq.push((n, b.kind().name()));
            }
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
    let mut by_sigma = Vec::new();
    for s in [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0] {
        let cfg = FitConfig {
            sigma_pos_m: s,
            ..FitConfig::default()
        };
        if let Ok((b, _)) = fit_and_select(&obs50, &cfg) {
            line.push(format!("σ={s}: {}", b.kind().name()));
            by_sigma.push((s, model_index(b.kind().name())));
        }
    }
    println!("{}", line.join(", "));
    println!();
    let thesis_sigma = [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0]
        .iter()
        .map(|&s| {
            let m = if s <= 0.02 {
                "gp"
            } else if s <= 0.2 {
                "revolute"
            } else {
                "rigid"
            };
            (s, model_index(m))
        })
        .collect();
    vec![
        Figure::new(
            "fig_4_25_rollup_sequence.svg",
            "Selected model as ordered samples of the roll-up door arrive (Fig. 4.25; σ=0.01 m)",
            "observations n",
            "selected model",
        )
        .categories(MODEL_AXIS.to_vec())
        .with(Series::new("mantis", selected, Style::Steps)),
        Figure::new(
            "fig_4_26_sigma_sweep.svg",
            "Selected model against the assumed σ, roll-up door, n=50 (Fig. 4.26)",
            "assumed σ_pos [m]",
            "selected model",
        )
        .log_x()
        .categories(MODEL_AXIS.to_vec())
        .with(Series::new("mantis", by_sigma, Style::Lines))
        .with(Series::new("thesis", thesis_sigma, Style::Points)),
    ]
}

/// Fig. 4.15: priors learned from full trajectories cut the prediction error of a partly
/// observed new door.
fn prior_table(runs: usize) -> Vec<Figure> {
    use mantis_articulation::experiments::prior_prediction_experiment;
    println!("## Priors, partly observed door (Fig. 4.15; thesis: error cut by 3x and more)");
    println!("| observed | no prior (m) | with priors (m) | improvement | merged runs |");
    println!("|---|---|---|---|---|");
    let (mut without, mut with) = (Vec::new(), Vec::new());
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
        without.push((100.0 * r.observed_fraction, r.error_no_prior_m));
        with.push((100.0 * r.observed_fraction, r.error_prior_m));
    }
    println!();
    let thesis: Vec<(f64, f64)> = without.iter().map(|&(x, e)| (x, e / 3.0)).collect();
    vec![
        Figure::new(
            "fig_4_15_priors.svg",
            "Error on the unobserved rest of a partly seen door (Fig. 4.15)",
            "observed part of the opening [%]",
            "mean distance to the model [m]",
        )
        .log_y()
        .with(Series::new("without priors", without, Style::Lines))
        .with(Series::new("with learned priors", with, Style::Lines))
        .with(Series::new(
            "thesis: ×3 below without priors",
            thesis,
            Style::Points,
        )),
    ]
}

/// Fig. 4.18: loop search from the spanning tree against enumerating every graph.
fn loop_table(runs: usize) -> Vec<Figure> {
    use mantis_articulation::experiments::{
        LOOP_SAMPLE_COUNTS, LoopSearchRow, four_bar, loop_search_experiment, structure_config,
    };
    use mantis_articulation::{
        ObjectFrames, enumerate_graphs, fit_pairs, minimum_spanning_tree, neighbourhood_search,
    };
    let t0 = Instant::now();
    let rows = loop_search_experiment(5, runs.max(4));
    let wall_s = t0.elapsed().as_secs_f64();
    let n = rows.len().max(1) as f64;
    let pct = |f: &dyn Fn(&LoopSearchRow) -> bool| {
        100.0 * rows.iter().filter(|r| f(r)).count() as f64 / n
    };
    let evals = |f: &dyn Fn(&LoopSearchRow) -> usize| rows.iter().map(f).sum::<usize>() as f64 / n;
    println!(
        "## Loop search, closed four-bar (Fig. 4.18), {} runs, {wall_s:.1} s",
        rows.len()
    );
    println!("| | mantis | thesis |");
    println!("|---|---|---|");
    let mean_gap = |f: &dyn Fn(&LoopSearchRow) -> f64| 100.0 * rows.iter().map(f).sum::<f64>() / n;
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
    // Time against n: the search from the spanning tree and the enumeration of every graph,
    // on the same pair models (medians of 3).
    println!("| frames n | search (ms) | full enumeration (ms) | time saved | thesis |");
    println!("|---|---|---|---|---|");
    let (mut search_ms, mut full_ms) = (Vec::new(), Vec::new());
    for frames_n in [10usize, 20, 40, 80] {
        let mut rng = StdRng::seed_from_u64(100 + frames_n as u64);
        let (mt, sigma) = four_bar(frames_n, &mut rng);
        let cfg = structure_config(sigma);
        let Ok(pairs) = fit_pairs(&mt, &cfg) else {
            continue;
        };
        let frames = ObjectFrames::new(&mt, &cfg);
        let tree = pairs.mask_of(&minimum_spanning_tree(mt.parts.len(), &pairs.costs()));
        let s = time_ms(3, || {
            let _ = neighbourhood_search(&frames, &pairs, tree, 3, usize::MAX);
        });
        let f = time_ms(3, || {
            let _ = enumerate_graphs(&frames, &pairs, tree);
        });
        println!(
            "| {frames_n} | {s:.1} | {f:.1} | {:.1} % | 82.6 % |",
            100.0 * (1.0 - s / f)
        );
        search_ms.push((frames_n as f64, s));
        full_ms.push((frames_n as f64, f));
    }
    println!();
    let by_n = |f: &dyn Fn(&LoopSearchRow) -> f64| -> Vec<(f64, f64)> {
        LOOP_SAMPLE_COUNTS
            .iter()
            .filter_map(|&k| {
                let v: Vec<f64> = rows.iter().filter(|r| r.n == k).map(f).collect();
                (!v.is_empty()).then(|| (k as f64, 100.0 * v.iter().sum::<f64>() / v.len() as f64))
            })
            .collect()
    };
    let thesis_at = |gap: f64| -> Vec<(f64, f64)> {
        LOOP_SAMPLE_COUNTS
            .iter()
            .map(|&k| (k as f64, gap))
            .collect()
    };
    vec![
        Figure::new(
            "fig_4_18_loop_quality.svg",
            "BIC above the optimum: spanning tree and neighbourhood search (Fig. 4.18, four-bar)",
            "frames n",
            "BIC worse than the optimum [%]",
        )
        .with(Series::new(
            "spanning tree",
            by_n(&|r| r.tree_gap),
            Style::Lines,
        ))
        .with(Series::new("search", by_n(&|r| r.search_gap), Style::Lines))
        .with(Series::new(
            "thesis, spanning tree (35.2 %)",
            thesis_at(35.2),
            Style::Points,
        ))
        .with(Series::new(
            "thesis, search (4.3 %)",
            thesis_at(4.3),
            Style::Points,
        )),
        Figure::new(
            "fig_4_18_loop_time.svg",
            "Time of the loop search against enumerating every graph (Fig. 4.18, four-bar)",
            "frames n",
            "time [ms]",
        )
        .log_y()
        .with(Series::new("neighbourhood search", search_ms, Style::Lines))
        .with(Series::new("full enumeration", full_ms, Style::Lines)),
    ]
}

pub fn run(rest: &[String]) -> ExitCode {
    let quick = rest.iter().any(|a| a == "--quick");
    let value_of = |flag: &str| rest.iter().position(|a| a == flag).map(|i| rest.get(i + 1));
    let runs = match value_of("--runs") {
        None => {
            if quick {
                3
            } else {
                10
            }
        }
        Some(Some(v)) if v.parse::<usize>().is_ok_and(|r| r > 0) => v.parse::<usize>().unwrap_or(1),
        Some(v) => {
            return super::bad_input(format!(
                "bench articulation: --runs needs a positive count, got {}",
                v.map_or("nothing", String::as_str)
            ));
        }
    };
    let plots = match (value_of("--plots"), rest.iter().any(|a| a == "--no-plots")) {
        (Some(_), true) => {
            return super::bad_input(
                "bench articulation: --plots and --no-plots exclude each other",
            );
        }
        (None, true) => None,
        (None, false) => Some(std::path::PathBuf::from("bench-articulation")),
        (Some(Some(dir)), false) if !dir.starts_with("--") => Some(std::path::PathBuf::from(dir)),
        (Some(_), false) => {
            return super::bad_input("bench articulation: --plots needs a directory");
        }
    };
    let known = ["--quick", "--runs", "--plots", "--no-plots"];
    if let Some(bad) = rest
        .iter()
        .find(|a| a.starts_with("--") && !known.contains(&a.as_str()))
    {
        return super::bad_input(format!(
            "bench articulation: unknown option {bad} (known: --quick, --runs N, --plots DIR, --no-plots)"
        ));
    }
    if let Some(dir) = &plots
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        return super::bad_input(format!(
            "bench articulation: cannot create the plot directory {}: {e}",
            dir.display()
        ));
    }
    println!("# mantis bench articulation (runs={runs})\n");
    timings(if quick { 5 } else { 21 });
    table_4_2(runs);
    let mut figures = outlier_sweep(runs);
    figures.extend(noise_and_convergence(runs));
    figures.extend(runtime_vs_n(quick));
    figures.extend(rollup_sequence());
    figures.extend(prior_table(runs));
    figures.extend(loop_table(runs));
    if let Some(dir) = plots {
        let mut written = Vec::new();
        for fig in &figures {
            match write_svg(fig, &dir) {
                Ok(path) => written.push(path),
                Err(e) => {
                    eprintln!("mantis: bench articulation: {e:#}");
                    return ExitCode::FAILURE;
                }
            }
        }
        println!(
            "## Figures ({} SVG files in {})",
            written.len(),
            dir.display()
        );
        for p in written {
            println!("- {}", p.display());
        }
    }
    ExitCode::SUCCESS
}
