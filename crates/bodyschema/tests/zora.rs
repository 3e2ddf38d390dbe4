//! The adaptive body schema on samples recorded from the simulated Zora's calibration
//! session (7-DOF arm, parts base_link, arm_1_link … arm_7_link, tool; markers seen in
//! 54-99 % of the samples): a noise-free camera, σ = 1 cm, and the thesis's 4.4 cm / 5°.

use std::time::{Duration, Instant};

use mantis_bodyschema::{AdaptConfig, Adaptive, BodySchema, LearnConfig, Sample, learn};

const TOOL: usize = 8;

fn load(name: &str) -> Vec<Sample> {
    let path = format!("{}/tests/data/{name}.jsonl", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{path}: {e}")))
        .collect()
}

/// The calibration session's settings for a camera of this noise.
fn config(noise_pos_m: f64, noise_orient_deg: f64) -> AdaptConfig {
    let sigma_pos_m = noise_pos_m.max(0.003);
    let sigma_orient_rad = noise_orient_deg.max(1.0).to_radians();
    AdaptConfig {
        learn: LearnConfig {
            sigma_pos_m,
            sigma_orient_rad,
            root: Some(0),
            max_outlier_fraction: 0.1,
            ..LearnConfig::default()
        },
        flag_pos_m: 0.150 / 0.044 * sigma_pos_m + 0.9 * sigma_orient_rad,
        flag_orient_rad: (6.0 * std::f64::consts::SQRT_2 * sigma_orient_rad).max(3f64.to_radians()),
        ..AdaptConfig::default()
    }
}

/// The chain base → arm_1 … arm_7 → tool, joint i between parts i and i + 1.
fn correct(s: &BodySchema, hidden: Option<usize>) -> bool {
    let mut want: Vec<(usize, usize, Vec<usize>)> = Vec::new();
    let mut p = 0;
    for c in 1..=TOOL {
        if Some(c) == hidden {
            continue;
        }
        want.push((p, c, (p..c.min(7)).collect()));
        p = c;
    }
    let mut got: Vec<(usize, usize, Vec<usize>)> = s
        .edges()
        .iter()
        .map(|m| {
            let (a, b) = (m.parent().min(m.child()), m.parent().max(m.child()));
            (a, b, m.actions().to_vec())
        })
        .collect();
    got.sort();
    got == want
}

/// Mean tool position error against the noise-free camera on samples 100..150.
fn tool_error(s: &BodySchema, truth: &[Sample]) -> f64 {
    let errs: Vec<f64> = truth[100..]
        .iter()
        .filter_map(|t| {
            let z = t.relative(0, TOOL)?;
            let p = s.predict(&t.action, TOOL).ok()?;
            Some((p.translation.vector - z.translation.vector).norm())
        })
        .collect();
    errs.iter().sum::<f64>() / errs.len().max(1) as f64
}

struct Run {
    /// First step from which the structure is correct at every later step.
    correct_from: Option<usize>,
    /// Tool error after 40, 100 and 150 samples.
    error_m: [f64; 3],
    median_push: Duration,
    mean_push: Duration,
    max_push: Duration,
}

fn run(samples: &[Sample], truth: &[Sample], cfg: AdaptConfig, hidden: Option<usize>) -> Run {
    let mut a = Adaptive::new(9, 7, None, cfg).unwrap();
    let mut correct_from = None;
    let mut error_m = [f64::NAN; 3];
    let mut times = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        let t = Instant::now();
        a.push(s.clone()).unwrap();
        times.push(t.elapsed());
        let n = i + 1;
        let ok = a.schema().is_some_and(|s| correct(s, hidden));
        match (ok, correct_from) {
            (true, None) => correct_from = Some(n),
            (false, Some(_)) => correct_from = None,
            _ => {}
        }
        if let Some(k) = [40, 100, 150].iter().position(|&m| m == n) {
            error_m[k] = a.schema().map_or(f64::INFINITY, |s| tool_error(s, truth));
        }
    }
    let mean_push = times.iter().sum::<Duration>() / times.len() as u32;
    times.sort();
    Run {
        mean_push,
        correct_from,
        error_m,
        median_push: times[times.len() / 2],
        max_push: times[times.len() - 1],
    }
}

fn report(name: &str, r: &Run) {
    eprintln!(
        "{name}: structure correct from sample {:?}; tool error {:.5} / {:.5} / {:.5} m after \
         40 / 100 / 150 samples; push median {:?}, mean {:?}, max {:?}",
        r.correct_from,
        r.error_m[0],
        r.error_m[1],
        r.error_m[2],
        r.median_push,
        r.mean_push,
        r.max_push
    );
}

#[test]
fn noise_free_camera() {
    let data = load("zora-free");
    let r = run(&data, &data, config(0.0, 0.0), None);
    report("zora-free", &r);
    assert!(r.correct_from.is_some_and(|n| n <= 20));
    assert!(r.error_m[1] < 1e-3);
    assert!(r.median_push < Duration::from_millis(100));
}

#[test]
fn one_centimetre_camera() {
    let data = load("zora-pos01");
    let truth = load("zora-free");
    let r = run(&data, &truth, config(0.01, 0.0), None);
    report("zora-pos01", &r);
    assert!(r.correct_from.is_some_and(|n| n <= 30));
    // Below the camera's own error per part (≈ 0.016 m mean norm).
    assert!(r.error_m[1] < 0.016);
    assert!(r.median_push < Duration::from_millis(100));
}

#[test]
fn thesis_camera() {
    let data = load("zora-thesis");
    let truth = load("zora-free");
    let r = run(&data, &truth, config(0.044, 5.0), None);
    report("zora-thesis", &r);
    assert!(r.correct_from.is_some());
    assert!(r.median_push < Duration::from_millis(100));
}

fn hide(samples: &[Sample], part: usize) -> Vec<Sample> {
    samples
        .iter()
        .map(|s| {
            let mut s = s.clone();
            s.observed[part] = None;
            s
        })
        .collect()
}

#[test]
fn a_hidden_part_is_bridged() {
    let data = hide(&load("zora-free"), 3);
    let cfg = config(0.0, 0.0);
    let bridged = |s: &BodySchema| {
        s.edges().iter().any(|m| {
            m.parent().min(m.child()) == 2
                && m.parent().max(m.child()) == 4
                && m.actions() == [2, 3]
        })
    };
    let s = learn(&data[..30], &cfg.learn).unwrap();
    assert!(bridged(&s) && correct(&s, Some(3)));
    let r = run(&data, &data, cfg, Some(3));
    report("zora-free, part 3 hidden", &r);
    assert!(r.correct_from.is_some_and(|n| n <= 30));
}

#[test]
#[ignore = "diagnostic printout"]
fn trace_structure() {
    let name = std::env::var("ZORA").unwrap_or("zora-pos01".into());
    let (p, o) = match name.as_str() {
        "zora-free" => (0.0, 0.0),
        "zora-pos01" => (0.01, 0.0),
        _ => (0.044, 5.0),
    };
    let data = load(&name);
    let mut a = Adaptive::new(9, 7, None, config(p, o)).unwrap();
    for s in &data {
        let st = a.push(s.clone()).unwrap();
        let sch = a.schema();
        let edges: Vec<String> = sch
            .map(|s| {
                s.edges()
                    .iter()
                    .map(|m| {
                        format!(
                            "{}-{}{:?}{:.2}",
                            m.parent(),
                            m.child(),
                            m.actions(),
                            m.quality().map_or(0.0, |q| q.quality)
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        eprintln!(
            "{} valid={} refined={} flagged={} ok={} {}",
            st.step,
            st.valid,
            st.refined,
            st.flagged.len(),
            sch.is_some_and(|s| correct(s, None)),
            edges.join(" ")
        );
    }
}
