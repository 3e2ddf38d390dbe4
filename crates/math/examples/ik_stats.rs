//! Convergence rate and time of the IK solver on random reachable targets of every arm:
//! `cargo run --release -p mantis-math --example ik_stats`.

use mantis_math::robots::{self, Side};
use mantis_math::{IkConfig, IkTarget, solve_ik};
use nalgebra::{Unit, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use std::time::Instant;

fn main() {
    let config = IkConfig::default();
    let chains = [
        robots::pr2_arm(Side::Right),
        robots::pr2_arm(Side::Left),
        robots::cody_arm(Side::Right),
        robots::cody_arm(Side::Left),
        robots::zora_arm(),
    ];
    for chain in &chains {
        for mode in ["pose", "position", "position+axis"] {
            let mut rng = StdRng::seed_from_u64(1);
            let trials = 500;
            let (mut ok, mut iters, mut first_try) = (0, 0usize, 0);
            let mut worst = 0.0f64;
            let start = Instant::now();
            for _ in 0..trials {
                let q_true = chain.random_config(&mut rng);
                let goal = chain.fk(&q_true).unwrap();
                let target = match mode {
                    "pose" => IkTarget::Pose(goal),
                    "position" => IkTarget::Position(goal.translation.vector),
                    _ => IkTarget::PositionAxis {
                        position: goal.translation.vector,
                        tool_axis: Vector3::x_axis(),
                        direction: Unit::new_normalize(goal.rotation * Vector3::x()),
                    },
                };
                match solve_ik(chain, &target, &chain.mid_range(), &config) {
                    Ok(s) => {
                        ok += 1;
                        iters += s.iterations;
                        if s.iterations <= config.max_iterations {
                            first_try += 1;
                        }
                    }
                    Err(mantis_math::IkError::NotConverged { best, .. }) => {
                        worst = worst.max(best.pos_error_m);
                    }
                    Err(e) => panic!("{e}"),
                }
            }
            let us = start.elapsed().as_secs_f64() * 1e6 / trials as f64;
            println!(
                "{:12} {:14} converged {ok}/{trials} (first attempt {first_try}), mean iters {:.1}, {us:.0} µs/solve, worst failure {worst:.4} m",
                chain.name,
                mode,
                iters as f64 / ok.max(1) as f64
            );
        }
    }
}
