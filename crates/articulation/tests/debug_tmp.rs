use mantis_articulation::*;
use mantis_articulation::synth::*;
use rand::SeedableRng;
#[test]
fn dbg() {
    let t = Truth::standard("revolute").unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let spec = SampleSpec { n: 60, ..SampleSpec::default() };
    let obs = sample(&t, &spec, &mut rng);
    let cfg = FitConfig { sigma_pos_m: spec.sigma_pos_m, sigma_orient_rad: spec.sigma_orient_rad, ..FitConfig::default() };
    let noise = NoiseModel::new(spec.sigma_pos_m, spec.sigma_orient_rad, true);
    let h = fit_model(ModelKind::Helical, &obs, &cfg).unwrap();
    let LinkModel::Helical(s) = &h.model else { panic!() };
    let r = evaluate(LinkModel::Revolute(parametric::Screw { pitch_m_per_rad: 0.0, ..s.clone() }), &obs, &noise, &cfg);
    let Truth::Revolute(ts) = &t else { panic!() };
    let tr = evaluate(LinkModel::Revolute(ts.clone()), &obs, &noise, &cfg);
    eprintln!("helical ll {:.2} pitch {}, as revolute {:.2}, truth {:.2}", h.score.log_likelihood, s.pitch_m_per_rad, r.score.log_likelihood, tr.score.log_likelihood);
    for (i, z) in obs.iter().enumerate().take(8) {
        let a = h.model.residual(z, &noise); let b = r.model.residual(z, &noise); let c = tr.model.residual(z, &noise);
        eprintln!("{i}: hel q {:.4} e {:.4}/{:.4} rev q {:.4} e {:.4}/{:.4} truth q {:.4} e {:.4}/{:.4}", a.q[0], a.e_pos_m, a.e_rot_rad, b.q[0], b.e_pos_m, b.e_rot_rad, c.q[0], c.e_pos_m, c.e_rot_rad);
    }
}
