//! `mantis fit`, `mantis structure`, `mantis cluster`: articulation models on recorded tracks
//! (thesis ch. 4). Bad input (unreadable file, malformed line, too few samples) exits 2 with
//! one line naming the file, line and field; anything else exits 1.

use std::fmt::Write as _;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use mantis_articulation::{
    ArticulationError, CandidateReport, ClusterReport, FitConfig, FitReport, ModelKind,
    ModelParams, MultiTrack, Observation, StructureReport, align_to_start, cluster_trajectories,
    estimate_structure, fit_report,
};

use super::GlobalArgs;

/// Longest track kept in memory: longer files are streamed and thinned evenly to between
/// this many and twice as many observations.
const MAX_FIT_OBSERVATIONS: usize = 4096;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OutputFormat {
    Text,
    Json,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Align {
    Start,
    None,
}

#[derive(Args, Debug, Clone)]
pub struct NoiseArgs {
    /// Standard deviation of the position noise, metres.
    #[arg(long, value_name = "M", default_value_t = 0.01)]
    pub sigma_pos: f64,
    /// Standard deviation of the orientation noise, degrees.
    #[arg(long, value_name = "DEG", default_value_t = 10.0)]
    pub sigma_orient: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = OutputFormat::Text)]
    pub format: OutputFormat,
}

#[derive(Args, Debug)]
pub struct FitArgs {
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Candidate models, comma separated (rigid,prismatic,revolute,helical,gp); default all.
    #[arg(long, value_name = "LIST")]
    pub models: Option<String>,
    /// Also store the track and the fitted model, with these settings, under --data-dir
    /// (`mantis store models`); the JSON gains `"stored": {"track", "model"}`.
    #[arg(long)]
    pub save: bool,
    /// Track file: text log (3/7/9 columns) or CSV with header x,y,z[,qx,qy,qz,qw] and optional t.
    pub file: PathBuf,
}

/// [`NoiseArgs`] for several parts given as full poses. The orientation noise carries over the
/// distance between two parts into their relative position (σ_r·d), so the one-link default of
/// 10° (for hook tracks, whose orientation is not used) would call a 0.8 m-long object's
/// relative positions 14 cm noisy; 3° is the thesis's checkerboard level.
#[derive(Args, Debug, Clone)]
pub struct StructureNoiseArgs {
    /// Standard deviation of each part's position noise, metres.
    #[arg(long, value_name = "M", default_value_t = 0.01)]
    pub sigma_pos: f64,
    /// Standard deviation of each part's orientation noise, degrees.
    #[arg(long, value_name = "DEG", default_value_t = 3.0)]
    pub sigma_orient: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = OutputFormat::Text)]
    pub format: OutputFormat,
}

impl From<&StructureNoiseArgs> for NoiseArgs {
    fn from(n: &StructureNoiseArgs) -> Self {
        Self {
            sigma_pos: n.sigma_pos,
            sigma_orient: n.sigma_orient,
            format: n.format,
        }
    }
}

#[derive(Args, Debug)]
pub struct StructureArgs {
    #[command(flatten)]
    pub noise: StructureNoiseArgs,
    /// Candidate models for each link, comma separated; default all.
    #[arg(long, value_name = "LIST")]
    pub models: Option<String>,
    /// Threads for the pair fits and the graph search (0: every core); the result is the same
    /// for any number.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// CSV with header t,part,x,y,z[,qx,qy,qz,qw].
    pub file: PathBuf,
}

#[derive(Args, Debug)]
pub struct ClusterArgs {
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Candidate models, comma separated; default all.
    #[arg(long, value_name = "LIST")]
    pub models: Option<String>,
    /// How tracks are aligned before clustering: `start` shifts each to start at the origin
    /// (runs recorded from different robot positions then overlap), `none` keeps them as recorded.
    #[arg(long, value_enum, default_value_t = Align::Start)]
    pub align: Align,
    /// Also store the clusters under --data-dir as the learned prior NAME (`mantis store
    /// priors`); the JSON gains `"stored": {"prior": ID}`.
    #[arg(long, value_name = "NAME")]
    pub save: Option<String>,
    /// One-link track files, clustered in the order given.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

fn config(noise: &NoiseArgs, models: Option<&str>) -> Result<FitConfig, String> {
    let mut cfg = FitConfig {
        sigma_pos_m: noise.sigma_pos,
        sigma_orient_rad: noise.sigma_orient.to_radians(),
        ..FitConfig::default()
    };
    if let Some(list) = models {
        cfg.models = FitConfig::parse_models(list).map_err(|e| format!("--models: {e}"))?;
        // Asked for by name: offer the screw model on position-only tracks too.
        cfg.helical_position_only = cfg.models.contains(&ModelKind::Helical);
    }
    if !(noise.sigma_pos.is_finite() && noise.sigma_pos > 0.0) {
        return Err(format!(
            "--sigma-pos must be a positive number of metres, got {}",
            noise.sigma_pos
        ));
    }
    if !(noise.sigma_orient.is_finite() && noise.sigma_orient > 0.0) {
        return Err(format!(
            "--sigma-orient must be a positive number of degrees, got {}",
            noise.sigma_orient
        ));
    }
    cfg.validate().map_err(|e| e.to_string())?;
    Ok(cfg)
}

fn open(path: &Path) -> Result<BufReader<File>, String> {
    File::open(path)
        .map(BufReader::new)
        .map_err(|e| format!("{}: cannot open: {e}", path.display()))
}

/// Read a one-link track; errors are `FILE: line N, field F: reason`.
pub fn read_link_file(path: &Path) -> Result<(Vec<Observation>, usize), String> {
    let (records, total) = mantis_tracks::read_link_track(open(path)?, MAX_FIT_OBSERVATIONS)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let obs = records
        .iter()
        .map(|r| {
            Observation::from_slice(&r.values())
                .map_err(|e| format!("{}: line {}: {e}", path.display(), r.line))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((obs, total))
}

fn fmt3(v: &[f64; 3]) -> String {
    format!("[{:.4}, {:.4}, {:.4}]", v[0], v[1], v[2])
}

fn describe_params(p: &ModelParams) -> String {
    match p {
        ModelParams::Rigid {
            position,
            orientation,
        } => format!(
            "position {} m, orientation [{:.4}, {:.4}, {:.4}, {:.4}] (qx qy qz qw)",
            fmt3(position),
            orientation[0],
            orientation[1],
            orientation[2],
            orientation[3]
        ),
        ModelParams::Prismatic {
            origin, axis_dir, ..
        } => {
            format!("origin {} m, axis {}", fmt3(origin), fmt3(axis_dir))
        }
        ModelParams::Revolute {
            axis_point,
            axis_dir,
            radius,
            ..
        } => format!(
            "axis through {} m along {}, radius {:.4} m",
            fmt3(axis_point),
            fmt3(axis_dir),
            radius
        ),
        ModelParams::Helical {
            axis_point,
            axis_dir,
            radius,
            pitch_m_per_rad,
            ..
        } => format!(
            "axis through {} m along {}, radius {:.4} m, pitch {:.4} m/rad ({:.4} m per turn)",
            fmt3(axis_point),
            fmt3(axis_dir),
            radius,
            pitch_m_per_rad,
            pitch_m_per_rad * std::f64::consts::TAU
        ),
        ModelParams::Gp {
            latent_dims,
            latent_method,
            stored_points,
            length_scales,
            signal_std,
        } => format!(
            "{latent_dims}-D latent configuration by {latent_method:?}, {stored_points} stored points, \
             length scales {length_scales:.3?}, signal std {signal_std:.3} m"
        ),
    }
}

fn range_text(model: &str, r: &[f64; 2]) -> String {
    match model {
        "revolute" | "helical" => format!(
            "{:.3} .. {:.3} rad ({:.1} .. {:.1} deg)",
            r[0],
            r[1],
            r[0].to_degrees(),
            r[1].to_degrees()
        ),
        "prismatic" => format!("{:.4} .. {:.4} m", r[0], r[1]),
        "rigid" => "none (0 DOF)".into(),
        _ => format!("{:.3} .. {:.3} (latent)", r[0], r[1]),
    }
}

fn candidate_line(c: &CandidateReport) -> String {
    if !c.applicable {
        return format!(
            "  {:<10} not applicable: {}",
            c.model,
            c.reason.as_deref().unwrap_or("")
        );
    }
    let orient = c
        .orient_error_deg
        .map_or_else(|| "-".into(), |d| format!("{d:.2} deg"));
    // A pruned candidate's numbers are a quick estimate: even a perfect fit would lose.
    let pruned = if c.pruned {
        "  (not refined: cannot win)"
    } else {
        ""
    };
    format!(
        "  {:<10} BIC {:>12.1}  logL {:>12.1}  k {:>5}  outliers {:>5.1} %  pos err {:.4} m  orient err {}{pruned}",
        c.model,
        c.bic.unwrap_or(f64::NAN),
        c.log_likelihood.unwrap_or(f64::NAN),
        c.params_count.unwrap_or(0),
        100.0 * c.outlier_ratio.unwrap_or(0.0),
        c.pos_error_m.unwrap_or(f64::NAN),
        orient
    )
}

fn fit_text(path: &Path, r: &FitReport, total: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} observations{} ({}), sigma_pos {} m, sigma_orient {} deg",
        path.display(),
        r.observations,
        if total > r.observations {
            format!(" (thinned from {total})")
        } else {
            String::new()
        },
        if r.with_orientation {
            "full poses"
        } else {
            "positions only"
        },
        r.sigma_pos_m,
        r.sigma_orient_deg
    );
    let _ = writeln!(s, "selected: {} ({} DOF)", r.selected, r.dofs);
    let _ = writeln!(s, "  {}", describe_params(&r.params));
    let _ = writeln!(
        s,
        "  configuration range: {}",
        range_text(r.selected, &r.config_range)
    );
    let _ = writeln!(s, "candidates (lowest BIC wins):");
    for c in &r.candidates {
        let _ = writeln!(s, "{}", candidate_line(c));
    }
    s
}

fn print_json(v: &impl serde::Serialize) -> ExitCode {
    match serde_json::to_string_pretty(v) {
        Ok(s) => {
            println!("{s}");
            ExitCode::SUCCESS
        }
        Err(e) => super::failure(format!("cannot serialise the result: {e}")),
    }
}

/// Too few samples or an unusable track is bad input (2); anything else is a failure (1).
fn report_fit_error(path: &Path, e: &ArticulationError) -> ExitCode {
    match e {
        ArticulationError::NoObservations
        | ArticulationError::NoApplicableModel { .. }
        | ArticulationError::BadObservation(_)
        | ArticulationError::BadStructure(_)
        | ArticulationError::NotApplicable { .. }
        | ArticulationError::BadConfig { .. } => {
            super::bad_input(format!("{}: {e}", path.display()))
        }
    }
}

pub fn fit(global: &GlobalArgs, args: FitArgs) -> ExitCode {
    let cfg = match config(&args.noise, args.models.as_deref()) {
        Ok(c) => c,
        Err(e) => return super::bad_input(e),
    };
    let (obs, total) = match read_link_file(&args.file) {
        Ok(x) => x,
        Err(e) => return super::bad_input(e),
    };
    let report = match fit_report(&obs, &cfg) {
        Ok(report) => report,
        Err(e) => return report_fit_error(&args.file, &e),
    };
    let stored = if args.save {
        let settings = serde_json::json!({
            "sigma_pos_m": args.noise.sigma_pos,
            "sigma_orient_deg": args.noise.sigma_orient,
            "models": args.models,
            "seed": cfg.seed,
            "file": args.file.display().to_string(),
        });
        let value = match serde_json::to_value(&report) {
            Ok(v) => v,
            Err(e) => return super::failure(format!("cannot serialise the result: {e}")),
        };
        match super::store::save_fit(global, &args.file, settings, value) {
            Ok(ids) => Some(ids),
            Err(code) => return code,
        }
    } else {
        None
    };
    match args.noise.format {
        OutputFormat::Json => {
            let mut v = match serde_json::to_value(&report) {
                Ok(v) => v,
                Err(e) => return super::failure(format!("cannot serialise the result: {e}")),
            };
            if let Some((track, model)) = stored {
                v["stored"] = serde_json::json!({"track": track, "model": model});
            }
            print_json(&v)
        }
        OutputFormat::Text => {
            print!("{}", fit_text(&args.file, &report, total));
            if let Some((track, model)) = stored {
                println!("stored as track {track}, model {model} (mantis store models)");
            }
            ExitCode::SUCCESS
        }
    }
}

pub fn structure(_global: &GlobalArgs, args: StructureArgs) -> ExitCode {
    let cfg = match config(&NoiseArgs::from(&args.noise), args.models.as_deref()) {
        Ok(c) => FitConfig {
            threads: args.threads,
            ..c
        },
        Err(e) => return super::bad_input(e),
    };
    let reader = match open(&args.file) {
        Ok(r) => r,
        Err(e) => return super::bad_input(e),
    };
    let records = match mantis_tracks::read_parts_track(reader) {
        Ok(r) => r,
        Err(e) => return super::bad_input(format!("{}: {e}", args.file.display())),
    };
    let mut rows = Vec::with_capacity(records.len());
    for r in records {
        let mut v = r.position_m.to_vec();
        if let Some(q) = r.orientation_xyzw {
            v.extend_from_slice(&q);
        }
        match Observation::from_slice(&v) {
            Ok(o) => rows.push((r.t_s, r.part, o)),
            Err(e) => {
                return super::bad_input(format!("{}: line {}: {e}", args.file.display(), r.line));
            }
        }
    }
    let track = MultiTrack::from_rows(rows);
    let s = match estimate_structure(&track, &cfg) {
        Ok(s) => s,
        Err(e) => return report_fit_error(&args.file, &e),
    };
    let report = StructureReport::from(&s);
    match args.noise.format {
        OutputFormat::Json => print_json(&report),
        OutputFormat::Text => {
            println!(
                "{}: {} parts, {} frames; {} DOF (links {}), {}",
                args.file.display(),
                s.parts.len(),
                track.frames.len(),
                report.dofs,
                report.link_dofs,
                if report.is_loop {
                    "closed chain"
                } else {
                    "kinematic tree"
                }
            );
            for e in &report.edges {
                println!(
                    "  {} -> {}: {} (BIC {:.1}, pos err {:.4} m)",
                    e.parent, e.child, e.model, e.bic, e.pos_error_m
                );
                println!("    {}", describe_params(&e.params));
                println!(
                    "    configuration range: {}",
                    range_text(e.model, &e.config_range)
                );
            }
            ExitCode::SUCCESS
        }
    }
}

pub fn cluster(global: &GlobalArgs, args: ClusterArgs) -> ExitCode {
    let cfg = match config(&args.noise, args.models.as_deref()) {
        Ok(c) => c,
        Err(e) => return super::bad_input(e),
    };
    let mut tracks = Vec::with_capacity(args.files.len());
    let mut names = Vec::with_capacity(args.files.len());
    for f in &args.files {
        match read_link_file(f) {
            Ok((obs, _)) => tracks.push(match args.align {
                Align::Start => align_to_start(&obs),
                Align::None => obs,
            }),
            Err(e) => return super::bad_input(e),
        }
        names.push(f.display().to_string());
    }
    let clusters = match cluster_trajectories(&tracks, &cfg) {
        Ok(c) => c,
        Err(e) => return super::bad_input(format!("clustering: {e}")),
    };
    let report = ClusterReport::new(&clusters, &names);
    let stored = match &args.save {
        None => None,
        Some(name) => {
            let settings = serde_json::json!({
                "sigma_pos_m": args.noise.sigma_pos,
                "sigma_orient_deg": args.noise.sigma_orient,
                "models": args.models,
                "align": format!("{:?}", args.align).to_lowercase(),
                "files": names,
            });
            match super::store::save_prior(global, name, settings, &report) {
                Ok(id) => Some(id),
                Err(code) => return code,
            }
        }
    };
    match args.noise.format {
        OutputFormat::Json => {
            let mut v = match serde_json::to_value(&report) {
                Ok(v) => v,
                Err(e) => return super::failure(format!("cannot serialise the result: {e}")),
            };
            if let Some(id) = stored {
                v["stored"] = serde_json::json!({ "prior": id });
            }
            print_json(&v)
        }
        OutputFormat::Text => {
            if let Some(id) = stored {
                println!("stored as prior {id} (mantis store priors)");
            }
            println!(
                "{} trajectories in {} clusters",
                tracks.len(),
                report.clusters.len()
            );
            for (i, c) in report.clusters.iter().enumerate() {
                println!(
                    "  cluster {i}: {} ({} observations, BIC {:.1})",
                    c.model, c.observations, c.bic
                );
                println!("    {}", describe_params(&c.params));
                for m in &c.members {
                    println!("    - {m}");
                }
            }
            ExitCode::SUCCESS
        }
    }
}
