//! The reproduction planners on PR2's right arm (torso fixed at 0.1 m): a reaching task
//! learned from synthetic demonstrations — the tool moves sideways from S to a goal whose
//! position varied between demonstrations, pointing down as for a top grasp — reproduced
//! in free space, around a box, and against a U-shaped obstacle that traps the incremental
//! method (thesis sec. 8.1.2, "Local Optimization with Obstacles" / "Global Optimization").

#[path = "common/pr2.rs"]
mod pr2;
#[path = "common/scenario.rs"]
mod scenario;

use mantis_teach::{
    GlobalConfig, GlobalPlan, Incremental, Kinematics, Obstacle, PlannerConfig, TeachError,
    plan_global,
};
use nalgebra::Vector3;
use pr2::Pr2RightArm;
use scenario::{DT_S, G, HORIZON_STEPS, S, box_obstacle, objects, start, task_model, u_obstacle};

fn tool(arm: &Pr2RightArm, q: &[f64]) -> Vector3<f64> {
    arm.tool_pose(q).translation.vector
}

fn goal_error_m(arm: &Pr2RightArm, q: &[f64]) -> f64 {
    (tool(arm, q) - Vector3::from(G)).norm()
}

fn min_distance_m(arm: &Pr2RightArm, q: &[f64], obstacles: &[Obstacle]) -> f64 {
    arm.body_points(q)
        .iter()
        .flat_map(|p| obstacles.iter().map(|o| o.distance_m(*p)))
        .fold(f64::INFINITY, f64::min)
}

/// The incremental reproduction over the horizon; returns every configuration.
fn run_incremental(
    arm: &Pr2RightArm,
    config: &PlannerConfig,
    obstacles: &[Obstacle],
) -> Vec<Vec<f64>> {
    let model = task_model();
    let mut planner = Incremental::new(&model, config.clone()).unwrap();
    let mut path = vec![start(arm)];
    for k in 1..=HORIZON_STEPS {
        let q = path.last().unwrap();
        let next = planner
            .step(k as f64 * DT_S, q, arm, &objects(), obstacles)
            .unwrap();
        let largest = next
            .iter()
            .zip(q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(largest <= config.max_joint_step_rad + 1e-12);
        path.push(next);
    }
    path
}

#[test]
fn a_incremental_reaches_the_goal_in_free_space() {
    let arm = Pr2RightArm::new();
    let path = run_incremental(&arm, &PlannerConfig::default(), &[]);
    let err = goal_error_m(&arm, path.last().unwrap());
    eprintln!("free space: final error {err:.5} m");
    assert!(err < 0.01, "final error {err} m");
    // It follows the demonstrated timing: halfway (5 s) it is between S and G, not there.
    let half = (tool(&arm, &path[50]) - Vector3::from(G)).norm();
    assert!(half > 0.1 && half < 0.4, "{half}");
}

#[test]
fn b_incremental_goes_around_a_box_and_keeps_clearance() {
    let arm = Pr2RightArm::new();
    let config = PlannerConfig::default();
    let obstacles = box_obstacle();
    // The box does block the straight path of the tool.
    assert!((0..=20).any(|i| {
        let s = i as f64 / 20.0;
        let p: [f64; 3] = std::array::from_fn(|d| S[d] + (G[d] - S[d]) * s);
        obstacles[0].distance_m(p) == 0.0
    }));
    let path = run_incremental(&arm, &config, &obstacles);
    let err = goal_error_m(&arm, path.last().unwrap());
    let clearance = path
        .iter()
        .map(|q| min_distance_m(&arm, q, &obstacles))
        .fold(f64::INFINITY, f64::min);
    eprintln!("box: final error {err:.5} m, smallest body-obstacle distance {clearance:.4} m");
    assert!(err < 0.01, "final error {err} m");
    assert!(clearance >= config.clearance_m, "came within {clearance} m");
    // Without attractors the same run would go straight through the box.
    let blind = run_incremental(&arm, &config, &[]);
    let blind_min = blind
        .iter()
        .map(|q| min_distance_m(&arm, q, &obstacles))
        .fold(f64::INFINITY, f64::min);
    assert!(blind_min == 0.0, "{blind_min}");
}

/// Every node at least `clearance_m` from the obstacles and no edge touching them (checked
/// at 10 interpolants).
fn assert_collision_free(arm: &Pr2RightArm, plan: &GlobalPlan, obstacles: &[Obstacle], c: f64) {
    for (k, q) in plan.q_rad.iter().enumerate() {
        let d = min_distance_m(arm, q, obstacles);
        assert!(d >= c - 1e-9, "node {k} at {d} m");
    }
    for (k, w) in plan.q_rad.windows(2).enumerate() {
        for i in 1..10 {
            let s = i as f64 / 10.0;
            let q: Vec<f64> = w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| a + (b - a) * s)
                .collect();
            let d = min_distance_m(arm, &q, obstacles);
            assert!(d > 0.0, "edge {k} enters an obstacle");
        }
    }
}

#[test]
fn c_u_shape_traps_the_incremental_method_but_not_the_global_one() {
    let arm = Pr2RightArm::new();
    let config = PlannerConfig::default();
    let obstacles = u_obstacle();
    let path = run_incremental(&arm, &config, &obstacles);
    let trapped = goal_error_m(&arm, path.last().unwrap());
    let end = tool(&arm, path.last().unwrap());
    eprintln!("U: incremental ends at {end:?}, {trapped:.3} m from the goal");
    assert!(trapped > 0.10, "incremental got within {trapped} m");
    // Trapped in the pocket, in front of the back wall (y < its front face at −0.13).
    assert!(end.y < -0.13 && end.y > -0.33, "{end:?}");

    let model = task_model();
    let q0 = start(&arm);
    for seed in 0..3 {
        let global = GlobalConfig {
            seed,
            ..GlobalConfig::default()
        };
        let t0 = std::time::Instant::now();
        let plan = plan_global(
            &model,
            &arm,
            &q0,
            &objects(),
            &obstacles,
            &[],
            &config,
            &global,
        )
        .unwrap();
        let elapsed = t0.elapsed();
        let err = goal_error_m(&arm, plan.q_rad.last().unwrap());
        let top = plan
            .q_rad
            .iter()
            .map(|q| tool(&arm, q).z)
            .fold(f64::MIN, f64::max);
        eprintln!(
            "U: global seed {seed}: final error {err:.5} m, cost {:.1}, {} nodes, {} expanded, highest tool {top:.3} m, {elapsed:?}",
            plan.cost, plan.nodes, plan.expanded
        );
        assert_eq!(plan.q_rad.len(), HORIZON_STEPS + 1);
        assert_eq!(plan.q_rad[0], q0);
        assert!(err < 0.02, "seed {seed}: final error {err} m");
        assert_collision_free(&arm, &plan, &obstacles, config.clearance_m);
        // It went over the walls (top at 0.95 m).
        assert!(top > 0.95 + config.clearance_m - 1e-9, "{top}");
        for w in plan.q_rad.windows(2) {
            let d = w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(d <= config.max_joint_step_rad + 1e-9);
        }
    }
}

fn angle_to_rad(arm: &Pr2RightArm, q: &[f64], target: &nalgebra::UnitQuaternion<f64>) -> f64 {
    arm.tool_pose(q).rotation.angle_to(target)
}

#[test]
fn d_orientation_hold_keeps_the_grasp_orientation() {
    let arm = Pr2RightArm::new();
    let hold = arm.tool_pose(&start(&arm)).rotation;
    let free = run_incremental(&arm, &PlannerConfig::default(), &box_obstacle());
    let free_worst = free
        .iter()
        .map(|q| angle_to_rad(&arm, q, &hold))
        .fold(0.0, f64::max);
    let config = PlannerConfig {
        hold_orientation: Some(hold),
        ..PlannerConfig::default()
    };
    let held = run_incremental(&arm, &config, &box_obstacle());
    let worst = held
        .iter()
        .map(|q| angle_to_rad(&arm, q, &hold))
        .fold(0.0, f64::max);
    let err = goal_error_m(&arm, held.last().unwrap());
    eprintln!(
        "orientation: worst deviation {:.2}° held, {:.2}° without the hold; final error {err:.4} m",
        worst.to_degrees(),
        free_worst.to_degrees()
    );
    assert!(worst < 5f64.to_radians(), "{}°", worst.to_degrees());
    assert!(free_worst > worst, "the hold made no difference");
    assert!(err < 0.01, "{err}");
}

#[test]
fn e_global_plans_are_deterministic_per_seed() {
    let arm = Pr2RightArm::new();
    let model = task_model();
    let q0 = start(&arm);
    let config = PlannerConfig::default();
    let plan = |seed| {
        plan_global(
            &model,
            &arm,
            &q0,
            &objects(),
            &box_obstacle(),
            &[],
            &config,
            &GlobalConfig {
                seed,
                nodes_per_step: 20,
                ..GlobalConfig::default()
            },
        )
        .unwrap()
    };
    let a = plan(7);
    assert_eq!(a, plan(7));
    assert_ne!(a.q_rad, plan(8).q_rad);
}

#[test]
fn input_errors_are_reported() {
    let arm = Pr2RightArm::new();
    let model = task_model();
    let q0 = start(&arm);
    let config = PlannerConfig::default();
    let global = GlobalConfig::default();
    assert_eq!(
        plan_global(&model, &arm, &q0, &[], &[], &[], &config, &global),
        Err(TeachError::MissingObject {
            constraint: "goal".into()
        })
    );
    // The goal is held for the whole task: its constraint is dropped, the arm stays put.
    let held = [(0.0, 10.0, "goal".to_string())];
    let still = plan_global(&model, &arm, &q0, &[], &[], &held, &config, &global).unwrap();
    assert!(
        still
            .q_rad
            .iter()
            .all(|q| { q.iter().zip(&q0).all(|(a, b)| (a - b).abs() < 1e-9) })
    );
    let around_start = Obstacle::cuboid("crate", S, [0.02; 3]).unwrap();
    assert_eq!(
        plan_global(
            &model,
            &arm,
            &q0,
            &objects(),
            &[around_start],
            &[],
            &config,
            &global
        ),
        Err(TeachError::StartInCollision {
            obstacle: "crate".into()
        })
    );
    assert!(matches!(
        plan_global(
            &model,
            &arm,
            &q0[..6],
            &objects(),
            &[],
            &[],
            &config,
            &global
        ),
        Err(TeachError::DimensionMismatch { .. })
    ));
}

/// How often the global planner solves the U-shape task over 20 seeds, per roadmap size
/// (`cargo test --release -p mantis-teach --test plan_pr2 -- --ignored --nocapture`).
#[test]
#[ignore = "a measurement: prints success rates and times"]
fn global_success_rate_over_seeds() {
    let arm = Pr2RightArm::new();
    let model = task_model();
    let q0 = start(&arm);
    let obstacles = u_obstacle();
    for nodes_per_step in [20, 40, 80] {
        let (mut solved, mut cut, mut cost) = (0, 0, 0.0);
        let t0 = std::time::Instant::now();
        for seed in 0..20 {
            let global = GlobalConfig {
                seed,
                nodes_per_step,
                ..GlobalConfig::default()
            };
            let config = PlannerConfig::default();
            match plan_global(
                &model,
                &arm,
                &q0,
                &objects(),
                &obstacles,
                &[],
                &config,
                &global,
            ) {
                Ok(plan) => {
                    cost += plan.cost;
                    if goal_error_m(&arm, plan.q_rad.last().unwrap()) < 0.02 {
                        solved += 1;
                    }
                }
                Err(TeachError::RoadmapCut { .. }) => cut += 1,
                Err(e) => panic!("{e}"),
            }
        }
        eprintln!(
            "{nodes_per_step} nodes/step: {solved}/20 within 2 cm, {cut} cut, mean cost {:.0}, mean time {:?}",
            cost / f64::from(20 - cut),
            t0.elapsed() / 20
        );
    }
}
