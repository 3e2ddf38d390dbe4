//! The full learning pipeline on real demonstrations: four 2-D demonstrations with two task
//! frames each (`demonstrations/tpgmm` of the recorded data set, see its PROVENANCE entry). Frame 1
//! is where every demonstration starts, frame 2 (placed differently each time) where it
//! ends, so the frame-relative constraints must be tight at those ends.

use std::path::PathBuf;

use mantis_teach::{
    ConstraintConfig, ConstraintKind, ConstraintSpec, Demonstration, DtwConfig, KalmanConfig,
    LearnConfig, LearnedTask, ReferenceChoice, kalman_smooth, learn_task,
};
use nalgebra::DMatrix;

fn data_dir() -> PathBuf {
    mantis_testdata::data("demonstrations/tpgmm")
}

/// Comma-separated rows of numbers.
fn read_rows(name: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(data_dir().join(name)).unwrap();
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|v| v.trim().parse::<f64>().unwrap())
                .collect()
        })
        .collect()
}

/// End-effector track (t, x, y) and the two frames' origins (static over each recording).
fn load(sample: usize) -> (Demonstration, [f64; 2], [f64; 2]) {
    let rows = read_rows(&format!("sample{sample}_Data.txt"));
    let n = rows[0].len();
    let values = DMatrix::from_fn(n, 2, |i, d| rows[d + 1][i]);
    let ee = Demonstration::new(rows[0].clone(), values).unwrap();
    let origin = |frame: usize| {
        let b = read_rows(&format!("sample{sample}_frame{frame}_b.txt"));
        assert!(b[1].iter().all(|&v| v == b[1][0]), "frame {frame} moves");
        [b[1][0], b[2][0]]
    };
    (ee, origin(1), origin(2))
}

/// Mean over time steps of the mean distance of the demonstrations' end effector (columns
/// 0..2) to their centroid.
fn mean_spread(demos: &[Demonstration]) -> f64 {
    let n = demos[0].len();
    let g = demos.len() as f64;
    let mut total = 0.0;
    for i in 0..n {
        let centroid = demos
            .iter()
            .map(|d| d.sample(i).rows(0, 2).into_owned())
            .sum::<nalgebra::DVector<f64>>()
            / g;
        total += demos
            .iter()
            .map(|d| (d.sample(i).rows(0, 2) - &centroid).norm())
            .sum::<f64>()
            / g;
    }
    total / n as f64
}

/// RMS over samples of the norm of the second difference (m per sample²).
fn roughness(d: &Demonstration) -> f64 {
    let v = d.values();
    let n = d.len();
    let sum: f64 = (1..n - 1)
        .map(|i| (v.row(i + 1) - 2.0 * v.row(i) + v.row(i - 1)).norm_squared())
        .sum();
    (sum / (n - 2) as f64).sqrt()
}

fn window_mean(v: &[f64], range: std::ops::Range<usize>) -> f64 {
    let len = range.len() as f64;
    v[range].iter().sum::<f64>() / len
}

#[test]
fn tpgmm_demonstrations_align_and_yield_frame_constraints() {
    let kalman = KalmanConfig::default();
    let demos: Vec<Demonstration> = (1..=4)
        .map(|s| {
            let (ee, f1, f2) = load(s);
            let smoothed = kalman_smooth(&ee, &kalman).unwrap().positions().unwrap();
            // The tracks carry single-sample glitches of up to 0.2 m: smoothing must calm
            // them (roughness = RMS second difference) while staying close on average.
            let (rough_raw, rough_smooth) = (roughness(&ee), roughness(&smoothed));
            let moved = (smoothed.values() - ee.values()).norm() / (ee.len() as f64).sqrt();
            eprintln!("sample {s}: roughness {rough_raw:.4} -> {rough_smooth:.4} m, RMS change {moved:.4} m");
            assert!(rough_smooth < 0.2 * rough_raw, "sample {s}");
            assert!(moved < 0.05, "sample {s}: smoothing moved by {moved} m RMS");
            let r1 = Demonstration::object_relative_static(&f1, &smoothed).unwrap();
            let r2 = Demonstration::object_relative_static(&f2, &smoothed).unwrap();
            Demonstration::hstack(&[&smoothed, &r1, &r2]).unwrap()
        })
        .collect();
    assert!(demos.iter().all(|d| d.len() == 200 && d.dim() == 6));

    let dtw = DtwConfig {
        dim_weights: Some(vec![1.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
        ..DtwConfig::default()
    };
    let specs = [
        ConstraintSpec {
            name: "frame1".into(),
            kind: ConstraintKind::ObjectRelative,
            columns: 2..4,
        },
        ConstraintSpec {
            name: "frame2".into(),
            kind: ConstraintKind::ObjectRelative,
            columns: 4..6,
        },
    ];
    let config = LearnConfig {
        reference: ReferenceChoice::Medoid,
        dtw,
        constraints: ConstraintConfig::default(),
    };
    let LearnedTask { alignment, model } = learn_task(&demos, &specs, &config).unwrap();
    let unaligned = mean_spread(&demos);
    let aligned = mean_spread(&alignment.aligned);
    eprintln!(
        "reference {} spread unaligned {unaligned:.4} m aligned {aligned:.4} m; path costs {:?}",
        alignment.reference_index,
        alignment.paths.iter().map(|p| p.cost).collect::<Vec<_>>()
    );
    assert!(
        aligned < unaligned,
        "aligned {aligned} vs unaligned {unaligned}"
    );
    // For comparison only: DDTW plus a value term (not the thesis's method).
    let hybrid = DtwConfig {
        value_weight: 100.0,
        ..config.dtw.clone()
    };
    let hybrid =
        mantis_teach::align_demonstrations(&demos, ReferenceChoice::Medoid, &hybrid).unwrap();
    eprintln!(
        "spread with value term (weight 100): {:.4} m",
        mean_spread(&hybrid.aligned)
    );

    // Paths span both recordings; the recovered warps are monotone.
    for (path, w) in alignment.paths.iter().zip(&alignment.warped_time_s) {
        assert_eq!(path.pairs[0], (0, 0));
        assert_eq!(*path.pairs.last().unwrap(), (199, 199));
        assert!(w.windows(2).all(|p| p[1] >= p[0]));
    }

    let v1 = model.constraint("frame1").unwrap().mean_variance();
    let v2 = model.constraint("frame2").unwrap().mean_variance();
    let (start, middle, end) = (0..20, 90..110, 180..200);
    let report = |v: &[f64]| {
        (
            window_mean(v, start.clone()),
            window_mean(v, middle.clone()),
            window_mean(v, end.clone()),
        )
    };
    eprintln!("frame1 variance start/middle/end {:?}", report(&v1));
    eprintln!("frame2 variance start/middle/end {:?}", report(&v2));
    // Frame 1 matters at the start, frame 2 at the end; each is loose at the other end.
    assert!(window_mean(&v1, start.clone()) < 0.1 * window_mean(&v1, end.clone()));
    assert!(window_mean(&v2, end.clone()) < 0.1 * window_mean(&v2, start.clone()));
    assert!(window_mean(&v1, start.clone()) < window_mean(&v2, start));
    assert!(window_mean(&v2, end.clone()) < window_mean(&v1, end));
}

/// The TP-GMM baseline on the same recordings, leave one out: fitted on three
/// demonstrations, reproduced with the fourth's frames; the end point (where the teacher
/// reached frame 2) is compared with the held-out demonstration's. A frame-blind baseline
/// (the mean end point of the three training demonstrations) shows what the frames buy.
#[test]
fn tpgmm_leave_one_out_reaches_the_held_out_frame2_end() {
    use mantis_teach::{Frame, TpGmmConfig, TpGmmDemo, fit_tpgmm};
    let lift = |p: [f64; 2]| [p[0], p[1], 0.0];
    let kalman = KalmanConfig::default();
    for smooth in [false, true] {
        let demos: Vec<(TpGmmDemo, [f64; 3])> = (1..=4)
            .map(|s| {
                let (ee, f1, f2) = load(s);
                let track = if smooth {
                    kalman_smooth(&ee, &kalman).unwrap().positions().unwrap()
                } else {
                    ee
                };
                let hand: Vec<[f64; 3]> = (0..track.len())
                    .map(|i| {
                        let v = track.sample(i);
                        [v[0], v[1], 0.0]
                    })
                    .collect();
                let end = *hand.last().unwrap();
                let frames = vec![Frame { origin_m: lift(f1) }, Frame { origin_m: lift(f2) }];
                ((track.time_s().to_vec(), hand, frames), end)
            })
            .collect();
        let mut errors = Vec::new();
        let mut blind_errors = Vec::new();
        for held in 0..demos.len() {
            let train: Vec<TpGmmDemo> = demos
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != held)
                .map(|(_, (d, _))| d.clone())
                .collect();
            let model = fit_tpgmm(&train, &TpGmmConfig::default()).unwrap();
            let ((time_s, _, frames), end) = &demos[held];
            let repro = model.reproduce(frames, time_s).unwrap();
            let last = repro.last().unwrap();
            let err = ((last[0] - end[0]).powi(2) + (last[1] - end[1]).powi(2)).sqrt();
            let blind: Vec<f64> = (0..2)
                .map(|d| {
                    demos
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| *i != held)
                        .map(|(_, (_, e))| e[d])
                        .sum::<f64>()
                        / 3.0
                })
                .collect();
            let blind_err = ((blind[0] - end[0]).powi(2) + (blind[1] - end[1]).powi(2)).sqrt();
            eprintln!(
                "TP-GMM LOO (smoothed: {smooth}) held-out {}: end error {err:.4} m (frame-blind {blind_err:.4} m), {} EM iterations, start error {:.4} m",
                held + 1,
                model.iterations,
                ((repro[0][0] - demos[held].0.1[0][0]).powi(2)
                    + (repro[0][1] - demos[held].0.1[0][1]).powi(2))
                .sqrt()
            );
            errors.push(err);
            blind_errors.push(blind_err);
        }
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let blind_mean = blind_errors.iter().sum::<f64>() / blind_errors.len() as f64;
        eprintln!(
            "TP-GMM LOO (smoothed: {smooth}): mean end error {mean:.4} m, frame-blind {blind_mean:.4} m"
        );
        // Measured (smoothed): 12.9, 1.2, 0.9, 1.4 cm; frame-blind 53 cm on average. Held-out
        // 1 puts frame 2 beyond the other three (an extrapolation), and its rotation, which
        // translation-only frames ignore, differs most; the raw tracks' glitches cost a few
        // centimetres more.
        if smooth {
            assert!(
                mean < 0.1 * blind_mean,
                "{mean} vs frame-blind {blind_mean}"
            );
            assert!(errors.iter().all(|&e| e < 0.15), "{errors:?}");
            assert!(
                errors.iter().filter(|&&e| e < 0.02).count() >= 3,
                "{errors:?}"
            );
        }
    }
}
