//! Prints the closed-chain and prior experiments (thesis Fig. 4.15, 4.16-4.18) with wall times:
//! `cargo run --release -p mantis-articulation --example repro_closed [runs]`. The priors on
//! recorded tracks read `articulation/` of the recorded data set (`mantis-testdata`); without
//! it the example says where it looked and exits with 2.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use mantis_articulation::experiments::{
    cabinet, four_bar, loop_search_experiment, open_yardstick, prior_prediction_experiment,
    prior_prediction_leave_one_out, structure_config, thin_track,
};
use mantis_articulation::rand::SeedableRng;
use mantis_articulation::rand::rngs::StdRng;
use mantis_articulation::{
    FitConfig, ModelKind, MultiTrack, ObjectFrames, Observation, enumerate_graphs,
    estimate_structure, fit_pairs, minimum_spanning_tree, neighbourhood_search,
};

/// Cody's recorded objects the prior experiment clusters.
const CODY_OBJECTS: [&str; 3] = ["cabinet_one", "cabinet_two", "drawer_one"];

fn show(name: &str, mt: &MultiTrack, sigma: f64) {
    let t = Instant::now();
    let s = estimate_structure(mt, &structure_config(sigma)).expect("structure");
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let links: Vec<String> = s
        .edges
        .iter()
        .map(|e| format!("{}-{}:{}", e.parent, e.child, e.model.kind().name()))
        .collect();
    let bics: Vec<String> = s
        .dof_bics
        .iter()
        .map(|b| {
            if b.is_finite() {
                format!("{b:.0}")
            } else {
                "-".into()
            }
        })
        .collect();
    println!(
        "| {name} | {} | {} | {} / {} | {:.0} | {:.0} | [{}] | {} | {ms:.0} |",
        links.join(" "),
        s.is_loop,
        s.dofs,
        s.link_dofs,
        s.tree_bic,
        s.bic,
        bics.join(", "),
        s.evaluated_graphs
    );
}

fn main() -> ExitCode {
    let runs: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(8);
    let dirs: Vec<PathBuf> = match CODY_OBJECTS
        .iter()
        .map(|obj| mantis_testdata::try_data(format!("articulation/{obj}")))
        .collect()
    {
        Ok(d) => d,
        Err(e) => {
            eprintln!("repro_closed: {e}");
            return ExitCode::from(2);
        }
    };

    println!("## Structures (Fig. 4.16-4.17)");
    println!(
        "| object | edges | loop | DOF / link DOF | tree BIC | BIC | BIC by D | graphs | ms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut rng = StdRng::seed_from_u64(7);
    let (mt, s) = four_bar(40, &mut rng);
    show("four-bar, 40 frames", &mt, s);
    let (mt, s) = open_yardstick(45, &mut rng);
    show("open yardstick, 45 frames", &mt, s);
    let (mt, s) = cabinet(40, &mut rng);
    show("cabinet + 2 drawers, 40 frames", &mt, s);

    println!("\n## Loop search vs full enumeration (Fig. 4.18), {runs} runs");
    let t = Instant::now();
    let rows = loop_search_experiment(1, runs);
    let total = t.elapsed().as_secs_f64();
    println!(
        "| run | n | tree BIC | search BIC | optimum | tree gap | search gap | optimal | graphs search / full | loop, DOF |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {:.0} | {:.0} | {:.0} | {:.1} % | {:.1} % | {} | {} / {} | {}, {} |",
            r.run,
            r.n,
            r.tree_bic,
            r.search_bic,
            r.optimum_bic,
            100.0 * r.tree_gap,
            100.0 * r.search_gap,
            r.search_optimal,
            r.search_evaluations,
            r.full_evaluations,
            r.search_is_loop,
            r.search_dofs
        );
    }
    let k = rows.len().max(1) as f64;
    println!(
        "mean tree gap {:.1} %, search gap {:.1} %, optimal {}/{}, graphs {:.1} vs {:.1}; experiment {total:.1} s",
        100.0 * rows.iter().map(|r| r.tree_gap).sum::<f64>() / k,
        100.0 * rows.iter().map(|r| r.search_gap).sum::<f64>() / k,
        rows.iter().filter(|r| r.search_optimal).count(),
        rows.len(),
        rows.iter()
            .map(|r| r.search_evaluations as f64)
            .sum::<f64>()
            / k,
        rows.iter().map(|r| r.full_evaluations as f64).sum::<f64>() / k,
    );
    println!("\n| n | pair fits ms | search ms | full enumeration ms | time saved |");
    println!("|---|---|---|---|---|");
    for n in [10, 20, 40, 80] {
        let mut rng = StdRng::seed_from_u64(100 + n as u64);
        let (mt, sigma) = four_bar(n, &mut rng);
        let cfg = structure_config(sigma);
        let t = Instant::now();
        let pairs = fit_pairs(&mt, &cfg).expect("pairs");
        let fit_ms = t.elapsed().as_secs_f64() * 1e3;
        let frames = ObjectFrames::new(&mt, &cfg);
        let tree = pairs.mask_of(&minimum_spanning_tree(4, &pairs.costs()));
        let t = Instant::now();
        let _ = neighbourhood_search(&frames, &pairs, tree, 3, usize::MAX);
        let search_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let _ = enumerate_graphs(&frames, &pairs, tree);
        let full_ms = t.elapsed().as_secs_f64() * 1e3;
        println!(
            "| {n} | {fit_ms:.0} | {search_ms:.0} | {full_ms:.0} | {:.1} % |",
            100.0 * (1.0 - search_ms / full_ms)
        );
    }

    println!("\n## Priors (Fig. 4.15), {runs} runs: error on the unobserved rest of a new door");
    let t = Instant::now();
    let rows = prior_prediction_experiment(2, runs);
    let total = t.elapsed().as_secs_f64();
    println!("| observed | runs | without priors [m] | with priors [m] | merged | improvement |");
    println!("|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {:.0} % | {} | {:.4} ± {:.4} | {:.4} ± {:.4} | {} | {:.1}× |",
            100.0 * r.observed_fraction,
            r.runs,
            r.error_no_prior_m,
            r.sd_no_prior_m,
            r.error_prior_m,
            r.sd_prior_m,
            r.merged_runs,
            r.improvement
        );
    }
    println!("experiment {total:.1} s");

    // The same on Cody's recorded tracks (cabinet_one, cabinet_two, drawer_one: 30 runs of 3
    // objects), leave-one-out, σ_pos 0.05 m as in the thesis (env PRIOR_SIGMA overrides), tracks
    // thinned to 30 points.
    let mut tracks = Vec::new();
    for dir in &dirs {
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .expect("a data folder that exists is readable")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "log"))
            .collect();
        paths.sort();
        for p in paths {
            let f = std::fs::File::open(&p).expect("open");
            let (recs, _) = mantis_tracks::read_link_track(std::io::BufReader::new(f), usize::MAX)
                .expect("track");
            let obs: Vec<Observation> = recs
                .iter()
                .map(|r| Observation::from_slice(&r.values()).expect("observation"))
                .collect();
            tracks.push(thin_track(&obs, 30));
        }
    }
    // Interleave the objects so that a prefix of held-out tracks covers all three.
    let k = tracks.len() / 3;
    let order: Vec<usize> = (0..k).flat_map(|i| [i, k + i, 2 * k + i]).collect();
    let tracks: Vec<_> = order.iter().map(|&i| tracks[i].clone()).collect();
    let sigma: f64 = std::env::var("PRIOR_SIGMA")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.05);
    let cfg = FitConfig {
        sigma_pos_m: sigma,
        models: vec![ModelKind::Rigid, ModelKind::Prismatic, ModelKind::Revolute],
        ..FitConfig::default()
    };
    let names = CODY_OBJECTS;
    let aligned: Vec<_> = tracks
        .iter()
        .map(|t| mantis_articulation::align_to_start(t))
        .collect();
    let t = Instant::now();
    let clusters = mantis_articulation::cluster_trajectories(&aligned, &cfg).expect("clusters");
    println!(
        "\nAlgorithm 2 on all {} tracks ({:.1} s): {} clusters",
        aligned.len(),
        t.elapsed().as_secs_f64(),
        clusters.len()
    );
    for c in &clusters {
        let mut count = [0usize; 3];
        for &m in &c.members {
            count[m % 3] += 1;
        }
        let who: Vec<String> = (0..3)
            .filter(|&o| count[o] > 0)
            .map(|o| format!("{}×{}", count[o], names[o]))
            .collect();
        println!("- {}: {}", c.model.kind().name(), who.join(", "));
    }
    let held = runs.min(tracks.len());
    let t = Instant::now();
    let rows = prior_prediction_leave_one_out(&tracks, Some(held), &cfg, 3).expect("experiment");
    let total = t.elapsed().as_secs_f64();
    println!(
        "\n## Priors on Cody's tracks ({} tracks, {held} held out in turn)",
        tracks.len()
    );
    println!("| observed | runs | without priors [m] | with priors [m] | merged | improvement |");
    println!("|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {:.0} % | {} | {:.4} ± {:.4} | {:.4} ± {:.4} | {} | {:.1}× |",
            100.0 * r.observed_fraction,
            r.runs,
            r.error_no_prior_m,
            r.sd_no_prior_m,
            r.error_prior_m,
            r.sd_prior_m,
            r.merged_runs,
            r.improvement
        );
    }
    println!("experiment {total:.1} s");
    ExitCode::SUCCESS
}
