//! `mantis bench calibration [--runs N] [--format text|json]`: the reproduction of the
//! thesis's chapter-3 experiments on its synthetic robots (the 2-DOF arm seen with 0.044 m
//! noise and noise-free, the 7-DOF arm of 10 parts with a hidden part, Table 3.1's recoveries
//! from a blocked joint and a tool change, Table 3.2's control of a bent arm), each number
//! beside the thesis's, and the classical least-squares calibration of the nominal
//! parameters from the same samples beside the learned body schema. The experiments run on
//! the machine's cores, one per thread; every run is seeded. The same learner on the
//! simulated Zora is `mantis run calibration --trials N`.

use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::Instant;

use mantis_bodyschema::experiments::{
    BaselineResult, BaselineSpec, ControlResult, ControlSpec, FaultKind, LearningCurve,
    LearningSpec, RecoveryResult, RecoverySpec, Stat, calibration_baseline, deformed_control,
    learning_curve, recovery,
};
use serde::Serialize;

/// Every result of the reproduction, as `--format json` prints it.
#[derive(Serialize)]
struct Reproduction {
    runs: usize,
    two_dof_noisy: LearningCurve,
    two_dof_noise_free: LearningCurve,
    seven_dof_occluded: LearningCurve,
    blocked_joint: RecoveryResult,
    tool_change: RecoveryResult,
    deformed: ControlResult,
    baseline_noisy: BaselineResult,
    baseline_seven_dof: BaselineResult,
    wall_s: f64,
}

fn parse(rest: &[String]) -> Result<(usize, bool), String> {
    let mut runs = 20;
    let mut json = false;
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--runs" => {
                runs = it
                    .next()
                    .and_then(|v| v.parse::<usize>().ok())
                    .filter(|n| (1..=1000).contains(n))
                    .ok_or("bench calibration: --runs takes a number in 1..=1000")?;
            }
            "--format" => match it.next().map(String::as_str) {
                Some("json") => json = true,
                Some("text") => json = false,
                _ => return Err("bench calibration: --format takes text or json".into()),
            },
            other => {
                return Err(format!(
                    "bench calibration: unknown argument '{other}' (valid: --runs N, --format text|json)"
                ));
            }
        }
    }
    Ok((runs, json))
}

pub fn run(rest: &[String]) -> ExitCode {
    let (runs, json) = match parse(rest) {
        Ok(p) => p,
        Err(e) => return super::bad_input(e),
    };
    let started = Instant::now();
    let with_runs = |mut s: LearningSpec| {
        s.runs = runs;
        s
    };
    let rec = |kind| {
        let mut s = RecoverySpec::thesis(kind);
        s.runs = runs;
        s
    };
    let base = |mut s: BaselineSpec| {
        s.runs = runs;
        s
    };
    // Independent experiments, one thread each (the learning itself is single-threaded).
    let r = std::thread::scope(|sc| {
        let a = sc.spawn(|| learning_curve(&with_runs(LearningSpec::two_dof_noisy())));
        let b = sc.spawn(|| learning_curve(&with_runs(LearningSpec::two_dof_noise_free())));
        let c = sc.spawn(|| learning_curve(&with_runs(LearningSpec::seven_dof_occluded())));
        let d = sc.spawn(|| recovery(&rec(FaultKind::BlockedJoint)));
        let e = sc.spawn(|| recovery(&rec(FaultKind::ToolChange)));
        let f = sc.spawn(|| {
            let mut s = ControlSpec::thesis();
            s.runs = runs;
            deformed_control(&s)
        });
        let g = sc.spawn(|| calibration_baseline(&base(BaselineSpec::two_dof_noisy())));
        let h = sc.spawn(|| calibration_baseline(&base(BaselineSpec::seven_dof_occluded())));
        Some(Reproduction {
            runs,
            two_dof_noisy: a.join().ok()?,
            two_dof_noise_free: b.join().ok()?,
            seven_dof_occluded: c.join().ok()?,
            blocked_joint: d.join().ok()?,
            tool_change: e.join().ok()?,
            deformed: f.join().ok()?,
            baseline_noisy: g.join().ok()?,
            baseline_seven_dof: h.join().ok()?,
            wall_s: 0.0,
        })
    });
    let Some(mut r) = r else {
        return super::failure("bench calibration: an experiment failed (a bug: please report it)");
    };
    r.wall_s = started.elapsed().as_secs_f64();
    if json {
        match serde_json::to_string(&r) {
            Ok(s) => println!("{s}"),
            Err(e) => return super::failure(format!("cannot serialise the results: {e}")),
        }
    } else {
        print!("{}", table(&r));
    }
    ExitCode::SUCCESS
}

fn pm(s: &Stat, scale: f64, digits: usize) -> String {
    if s.values.is_empty() || !s.mean.is_finite() {
        return "-".into();
    }
    format!("{:.d$} ± {:.d$}", s.mean * scale, s.std * scale, d = digits)
}

fn sci(s: &Stat) -> String {
    if s.values.is_empty() || !s.mean.is_finite() {
        return "-".into();
    }
    format!("{:.1e}", s.mean)
}

fn at(c: &LearningCurve, n: usize) -> Option<&mantis_bodyschema::experiments::CurvePoint> {
    c.points.iter().find(|p| p.n_train == n)
}

/// The first training size from which every later one found the right structure in at
/// least 95 % of the runs.
fn structure_from(c: &LearningCurve) -> String {
    let last_wrong = c.points.iter().rposition(|p| p.structure_correct < 0.95);
    match last_wrong {
        None => c
            .points
            .first()
            .map_or("-".into(), |p| p.n_train.to_string()),
        Some(i) => c
            .points
            .get(i + 1)
            .map_or_else(|| "never".into(), |p| p.n_train.to_string()),
    }
}

fn table(r: &Reproduction) -> String {
    let mut rows: Vec<[String; 3]> = Vec::new();
    let mut row = |what: &str, thesis: &str, ours: String| {
        rows.push([what.to_owned(), thesis.to_owned(), ours]);
    };
    let noisy = &r.two_dof_noisy;
    row(
        "2-DOF, σ 0.044 m: structure right from (samples)",
        "≈ 10",
        structure_from(noisy),
    );
    for n in [10, 15, 20, 100] {
        if let Some(p) = at(noisy, n) {
            row(
                &format!("2-DOF, σ 0.044 m: prediction error after {n} (m; camera's own)"),
                if n >= 15 {
                    "< 0.044 (below the camera)"
                } else {
                    "≈ 0.05"
                },
                format!(
                    "{} ({:.3})",
                    pm(&p.pos_error_m, 1.0, 3),
                    p.observation_error_m.mean
                ),
            );
        }
    }
    if let Some(p) = at(noisy, 20) {
        row(
            "2-DOF, σ 0.044 m: control error after 20 (m)",
            "≈ 0.050",
            pm(&p.control_error_m, 1.0, 3),
        );
    }
    for (n, thesis) in [(20, "< 0.002 m, < 1°"), (100, "< 0.001 m, < 0.2°")] {
        if let Some(p) = at(&r.two_dof_noise_free, n) {
            row(
                &format!("2-DOF, noise-free: error after {n}"),
                thesis,
                format!("{} m, {}°", sci(&p.pos_error_m), sci(&p.orient_error_deg)),
            );
        }
    }
    let occ = &r.seven_dof_occluded;
    if let Some(p) = at(occ, 10) {
        row(
            "7-DOF, 10 parts, x4 hidden: structure right after 10",
            "yes",
            format!("{:.0} % of runs", 100.0 * p.structure_correct),
        );
    }
    if let Some(p) = occ.points.iter().rev().find(|p| p.n_train <= 100) {
        row(
            &format!("7-DOF, 10 parts, x4 hidden: error after {}", p.n_train),
            "< 0.001 m",
            format!("{} m", sci(&p.pos_error_m)),
        );
    }
    for (res, name, first, again, restore) in [
        (
            &r.blocked_joint,
            "blocked joint",
            "16.50 ± 1.20",
            "0.45 ± 0.86",
            "0.65 ± 1.15",
        ),
        (
            &r.tool_change,
            "tool change",
            "20.20 ± 1.96",
            "11.10 ± 0.83",
            "12.10 ± 1.64",
        ),
    ] {
        row(
            &format!("Table 3.1 {name}: samples to recover, first time"),
            first,
            pm(&res.first_occurrence, 1.0, 2),
        );
        row(
            &format!("Table 3.1 {name}: when it recurs"),
            again,
            pm(&res.second_occurrence, 1.0, 2),
        );
        row(
            &format!("Table 3.1 {name}: restore when it goes away"),
            restore,
            pm(&res.restore, 1.0, 2),
        );
    }
    let d = &r.deformed;
    row(
        "Table 3.2: control error, intact, static model (m)",
        "0.007 ± 0.011",
        pm(&d.intact_static, 1.0, 3),
    );
    row(
        "Table 3.2: link bent 45°, static model (m)",
        "0.189 ± 0.028",
        pm(&d.deformed_static, 1.0, 3),
    );
    row(
        "Table 3.2: link bent 45°, adaptive (m)",
        "0.015 ± 0.002",
        pm(&d.deformed_adaptive, 1.0, 3),
    );
    for (b, name) in [
        (&r.baseline_noisy, "2-DOF, σ 0.044 m"),
        (&r.baseline_seven_dof, "7-DOF, x4 hidden, noise-free"),
    ] {
        row(
            &format!("{name}: nominal / least squares / learned (m)"),
            "(not in the thesis)",
            format!(
                "{} / {} / {}",
                pm(&b.nominal_pos_error_m, 1.0, 3),
                pm(&b.calibrated_pos_error_m, 1.0, 4),
                pm(&b.learned_pos_error_m, 1.0, 4)
            ),
        );
    }
    let w0 = rows.iter().map(|r| r[0].chars().count()).max().unwrap_or(0);
    let w1 = rows.iter().map(|r| r[1].chars().count()).max().unwrap_or(0);
    let mut out = format!(
        "## Body schema (thesis ch. 3), {} runs each, {:.0} s\n",
        r.runs, r.wall_s
    );
    let _ = writeln!(out, "{:w0$}  {:w1$}  mantis", "experiment", "thesis");
    for [a, b, c] in rows {
        let _ = writeln!(out, "{a:w0$}  {b:w1$}  {c}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arguments_are_checked() {
        assert_eq!(parse(&[]).unwrap(), (20, false));
        assert_eq!(
            parse(&[
                "--runs".into(),
                "3".into(),
                "--format".into(),
                "json".into()
            ])
            .unwrap(),
            (3, true)
        );
        assert!(parse(&["--runs".into(), "0".into()]).is_err());
        assert!(parse(&["--fast".into()]).unwrap_err().contains("--fast"));
    }
}
