//! Quality check to run beside `perf`: the outlier sweep and noise sweep of
//! `mantis bench articulation` (estimated γ and prediction error against the noise-free truth),
//! so a faster fit can be checked not to fit worse.
//!
//! `cargo run --release -p mantis-articulation --example quality [-- --runs N]`

use std::fmt::Write as _;

use mantis_articulation::synth::{SampleSpec, Truth, prediction_error, sample};
use mantis_articulation::{ModelKind, fit_model};
use rand::SeedableRng;
use rand::rngs::StdRng;

use mantis_articulation::experiments::{median, outlier_cell};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let runs: usize = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let kinds = [
        ("rigid", ModelKind::Rigid),
        ("prismatic", ModelKind::Prismatic),
        ("revolute", ModelKind::Revolute),
        ("helical", ModelKind::Helical),
    ];
    println!("## Outlier sweep (n=100, σ=0.01 m, {runs} runs, medians): γ̂ / error");
    println!("gamma | rigid | prismatic | revolute | helical");
    for gamma in [0.0, 0.2, 0.5, 0.65, 0.8, 0.95] {
        let mut row = format!("{gamma:.2}");
        for (name, kind) in kinds {
            let (g, e) = outlier_cell(name, kind, gamma, runs).expect("standard truth");
            let _ = write!(row, " | {g:.2} / {e:.4}");
        }
        println!("{row}");
    }
    println!();
    println!(
        "## Noise sweep (n=100, {runs} runs, medians): position error, full poses | positions"
    );
    println!("sigma | rigid | prismatic | revolute | helical");
    for sigma in [0.001, 0.01, 0.05, 0.1, 0.5] {
        let mut row = format!("{sigma}");
        for (name, kind) in kinds {
            let t = Truth::standard(name).expect("truth");
            let mut cell = Vec::new();
            for position_only in [false, true] {
                let mut e = Vec::new();
                for r in 0..runs {
                    let mut rng = StdRng::seed_from_u64(300 + r as u64);
                    let spec = SampleSpec {
                        n: 100,
                        sigma_pos_m: sigma,
                        position_only,
                        ..SampleSpec::default()
                    };
                    let obs = sample(&t, &spec, &mut rng);
                    let mut cfg = spec.fit_config();
                    cfg.helical_position_only = true;
                    if let Ok(f) = fit_model(kind, &obs, &cfg) {
                        e.push(prediction_error(&f.model, &t, &f.noise, 100, &mut rng).0);
                    }
                }
                cell.push(format!("{:.4}", median(e)));
            }
            let _ = write!(row, " | {}", cell.join(" / "));
        }
        println!("{row}");
    }
}
