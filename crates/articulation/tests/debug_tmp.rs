use mantis_articulation::*;
use mantis_articulation::synth::*;
use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
fn yardstick(q: &[f64; 3], seg_m: f64) -> Vec<Pose> {
    let half = Pose::new(Vector3::new(0.5 * seg_m, 0.0, 0.0), UnitQuaternion::identity());
    let mut poses = vec![half];
    let mut joint = Pose::identity();
    for &qi in q {
        joint = joint.compose(&Pose::new(Vector3::new(seg_m, 0.0, 0.0), UnitQuaternion::identity()))
            .compose(&Pose::new(Vector3::zeros(), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), qi)));
        poses.push(joint.compose(&half));
    }
    poses
}
#[test]
fn dbg() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(91);
    let mut obs = Vec::new();
    for k in 0..90 {
        let s = |a: usize| ((k as f64 - 30.0 * a as f64) / 30.0).clamp(0.0, 1.0) * 1.2;
        let f = yardstick(&[s(0), s(1), s(2)], 0.2);
        let a = perturb(&f[2], 0.002, 0.1f64.to_radians(), &mut rng);
        let b = perturb(&f[3], 0.002, 0.1f64.to_radians(), &mut rng);
        obs.push(Observation::pose(&a.between(&b)));
    }
    let cfg = FitConfig { sigma_pos_m: 0.002, sigma_orient_rad: 1f64.to_radians(), ..FitConfig::default() };
    let (_, c) = fit_and_select(&obs, &cfg).unwrap();
    for c in c.iter().filter_map(|c| c.fitted()) { eprintln!("{}: ll {:.2} bic {:.1} g {:.3} e {:.4} {:?}", c.kind().name(), c.score.log_likelihood, c.bic, c.score.gamma, c.pos_error_m, c.model.params()); }
}
