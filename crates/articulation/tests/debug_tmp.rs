use mantis_articulation::*;
use mantis_articulation::synth::*;
use rand::SeedableRng;
#[test]
fn dbg() {
    let t = Truth::standard("planar").unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(61);
    let spec = SampleSpec { n: 80, sigma_pos_m: 0.005, ..SampleSpec::default() };
    let obs = sample(&t, &spec, &mut rng);
    let noise = NoiseModel::new(0.005, 1f64.to_radians(), true);
    for m in [LatentMethod::Pca, LatentMethod::Lle] { for d in [1usize, 2] {
        let cfg = FitConfig { sigma_pos_m: 0.005, sigma_orient_rad: 1f64.to_radians(), gp_latent_methods: vec![m], gp_max_latent_dims: d, ..FitConfig::default() };
        let g = gp::fit_gp(&obs, &noise, &cfg).unwrap();
        let f = evaluate(LinkModel::Gp(Box::new(g)), &obs, &noise, &cfg);
        eprintln!("{m:?} d<={d}: dofs {} bic {:.0} g {:.2} e {:.4} {:?}", f.dofs(), f.bic, f.score.gamma, f.pos_error_m, f.model.params());
    }}
    let t = Truth::standard("revolute").unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let spec = SampleSpec { n: 60, ..SampleSpec::default() };
    let obs = sample(&t, &spec, &mut rng);
    for it in [10u64, 30, 100] {
        let cfg = FitConfig { sigma_pos_m: spec.sigma_pos_m, sigma_orient_rad: spec.sigma_orient_rad, refine_iterations: it, ..FitConfig::default() };
        let (_, c) = fit_and_select(&obs, &cfg).unwrap();
        for c in c.iter().filter_map(|c| c.fitted()) { eprintln!("it {it} {}: ll {:.2} bic {:.1}", c.kind().name(), c.score.log_likelihood, c.bic); }
    }
}
