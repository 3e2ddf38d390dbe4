//! Batches of door trials: `--shard K/N` runs the K-th of N contiguous slices of the trial
//! seeds (for an existing batch scheduler: a Slurm array, a Kubernetes indexed Job),
//! `--jobs N` runs N slices as child processes on this machine's cores, and `--merge
//! FILE…` joins slices' JSON summaries into one. Trials are independent by seed, so this is
//! all the distribution there is.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use mantis_engine::{DoorReport, DoorTrial, SessionReport};

/// `K/N`, 1 ≤ K ≤ N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: u32,
    pub n: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("--shard '{s}': expected K/N with 1 <= K <= N (e.g. 3/8)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (u32, u32) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if k == 0 || n == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    /// The seeds of this slice of `trials` trials from `seed`: `(first seed, count)`;
    /// slices differ in size by at most one and cover every trial once.
    pub fn slice(self, seed: u64, trials: u32) -> (u64, u32) {
        let (k, n, t) = (u64::from(self.k), u64::from(self.n), u64::from(trials));
        let start = (k - 1) * t / n;
        let end = k * t / n;
        (seed.wrapping_add(start), (end - start) as u32)
    }
}

/// Joins door summaries: trials in seed order (then object), the success rate of them all,
/// the earlier trajectories summed. The slices' prior benefit is not additive and is left
/// out. Robot and scene must agree.
pub fn merge(reports: Vec<(String, DoorReport)>) -> Result<DoorReport, String> {
    let Some((first_name, first)) = reports.first() else {
        return Err("--merge: no summaries given".into());
    };
    let (robot, scene) = (first.robot.clone(), first.scene.clone());
    let mut trials: Vec<DoorTrial> = Vec::new();
    let mut prior_tracks = 0;
    for (name, r) in &reports {
        if r.robot != robot || r.scene != scene {
            return Err(format!(
                "--merge: {name} is {} in {}, but {first_name} is {robot} in {scene}",
                r.robot, r.scene
            ));
        }
        trials.extend(r.trials.iter().cloned());
        prior_tracks += r.prior_tracks;
    }
    trials.sort_by(|a, b| a.seed.cmp(&b.seed).then_with(|| a.object.cmp(&b.object)));
    Ok(DoorReport::new(
        &robot,
        &scene,
        trials,
        prior_tracks,
        vec![],
    ))
}

/// A door summary from `text` (the JSON of `mantis run door --format json`).
pub fn parse_door(name: &str, text: &str) -> Result<DoorReport, String> {
    match serde_json::from_str::<SessionReport>(text.trim()) {
        Ok(SessionReport::Door(r)) => Ok(r),
        Ok(other) => Err(format!(
            "{name}: a {} summary, not a door one",
            other.kind()
        )),
        Err(e) => Err(format!("{name}: not a door summary: {e}")),
    }
}

pub fn read_door(path: &Path) -> Result<DoorReport, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse_door(&path.display().to_string(), &text)
}

/// Runs `jobs` slices of the command as child processes of this binary (`args` are the
/// `run` command's own, without `--jobs`, `--shard` and `--format`) and merges their JSON.
pub fn run_jobs(
    jobs: u32,
    seed: u64,
    trials: u32,
    args: &[String],
    data_dir: Option<&PathBuf>,
) -> Result<DoorReport, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
    let jobs = jobs.min(trials.max(1));
    let mut children = Vec::new();
    for k in 1..=jobs {
        let (first, count) = Shard { k, n: jobs }.slice(seed, trials);
        let mut cmd = Command::new(&exe);
        if let Some(d) = data_dir {
            cmd.arg("--data-dir").arg(d);
        }
        cmd.arg("run")
            .args(args)
            .args(["--seed", &first.to_string(), "--trials", &count.to_string()])
            .args(["--format", "json"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let child = cmd
            .spawn()
            .map_err(|e| format!("cannot start job {k}: {e}"))?;
        children.push((k, child));
    }
    let mut reports = Vec::new();
    let mut failures = Vec::new();
    for (k, child) in children {
        match child.wait_with_output() {
            Ok(out) if out.status.success() => {
                let text = String::from_utf8_lossy(&out.stdout);
                match parse_door(&format!("job {k}"), &text) {
                    Ok(r) => reports.push((format!("job {k}"), r)),
                    Err(e) => failures.push(e),
                }
            }
            Ok(out) => failures.push(format!(
                "job {k} exited with {}: {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )),
            Err(e) => failures.push(format!("job {k}: {e}")),
        }
    }
    if !failures.is_empty() {
        return Err(failures.join("; "));
    }
    merge(reports)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_cover_every_trial_once_and_bad_shards_are_named() {
        for trials in [1, 7, 8, 40] {
            for n in 1..=9 {
                let mut seeds = Vec::new();
                for k in 1..=n {
                    let (first, count) = Shard { k, n }.slice(100, trials);
                    seeds.extend((0..u64::from(count)).map(|i| first + i));
                }
                let all: Vec<u64> = (100..100 + u64::from(trials)).collect();
                assert_eq!(seeds, all, "{trials} trials in {n} slices");
            }
        }
        assert_eq!("3/8".parse::<Shard>(), Ok(Shard { k: 3, n: 8 }));
        for bad in ["0/4", "5/4", "x/4", "4", "1/0", ""] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("K/N"), "{bad}: {e}");
        }
    }

    fn trial(object: &str, seed: u64, success: bool) -> DoorTrial {
        DoorTrial {
            object: object.into(),
            seed,
            success,
            opened: 0.4,
            opened_unit: "m".into(),
            opened_fraction: 1.0,
            model: Some("prismatic".into()),
            axis_error_deg: Some(1.0),
            model_error_m: Some(0.002),
            duration_s: 20.0,
            arm: Some("r_arm".into()),
            samples: 40,
            periods: 40,
            peak_force_n: 30.0,
            refit_ms_median: 2.0,
            refit_ms_max: 5.0,
            control_hz: 150.0,
            real_time_factor: 10.0,
            ..DoorTrial::default()
        }
    }

    #[test]
    fn merged_summaries_are_one_summary_in_seed_order() {
        let a = DoorReport::new("cody", "kitchen", vec![trial("drawer", 2, true)], 1, vec![]);
        let b = DoorReport::new(
            "cody",
            "kitchen",
            vec![trial("drawer", 0, false), trial("drawer", 1, true)],
            2,
            vec![],
        );
        let m = merge(vec![("a".into(), a.clone()), ("b".into(), b)]).unwrap();
        let seeds: Vec<u64> = m.trials.iter().map(|t| t.seed).collect();
        assert_eq!(seeds, [0, 1, 2]);
        assert!((m.success_rate - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(m.prior_tracks, 3);
        let json = serde_json::to_string(&SessionReport::Door(m)).unwrap();
        assert_eq!(parse_door("x", &json).unwrap().trials.len(), 3);
        let pr2 = DoorReport::new("pr2", "kitchen", vec![], 0, vec![]);
        let e = merge(vec![("a".into(), a), ("p".into(), pr2)]).unwrap_err();
        assert!(e.contains("p is pr2 in kitchen"), "{e}");
        assert!(parse_door("r.json", r#"{"kind": "reach"}"#).is_err());
    }
}
