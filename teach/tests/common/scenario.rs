//! The planner scenario shared by the PR2 tests and the bench: a reaching task learned from
//! synthetic demonstrations, the start configuration, and the obstacles.

use mantis_math::{IkConfig, IkTarget, solve_ik};
use mantis_teach::{
    ConstraintConfig, ConstraintKind, ConstraintSpec, Demonstration, Obstacle, TaskModel,
    fit_task_model, u_shape,
};
use nalgebra::{Unit, Vector3};

use crate::pr2::Pr2RightArm;

/// Start of the tool (base frame), m: in front of the robot, right of its centre.
pub const S: [f64; 3] = [0.6, -0.45, 0.85];
/// Where the goal object is during reproduction (the mean of the demonstrations' goals).
pub const G: [f64; 3] = [0.6, 0.0, 0.85];
pub const HORIZON_STEPS: usize = 100;
pub const DT_S: f64 = 0.1;

/// Five demonstrations on a 10 s time base: the tool goes from S to its goal (goals spread
/// by up to 5 cm around G) along a straight line with a smoothstep profile, arriving at 8 s
/// and holding. The learned "goal" constraint (goal − tool) is therefore loose at the start
/// (the spread of the goals) and tight at the end.
pub fn task_model() -> TaskModel {
    let offsets = [
        [0.0, 0.0, 0.0],
        [0.04, 0.03, 0.0],
        [-0.03, 0.04, 0.02],
        [0.02, -0.04, -0.02],
        [-0.04, -0.02, 0.01],
    ];
    let t: Vec<f64> = (0..=HORIZON_STEPS).map(|k| k as f64 * DT_S).collect();
    let demos: Vec<Demonstration> = offsets
        .iter()
        .map(|o| {
            let goal: Vec<f64> = (0..3).map(|i| G[i] + o[i]).collect();
            let rows: Vec<Vec<f64>> = t
                .iter()
                .map(|&t| {
                    let u = (t / 8.0).clamp(0.0, 1.0);
                    let phase = u * u * (3.0 - 2.0 * u);
                    (0..3)
                        .map(|i| goal[i] - (S[i] + (goal[i] - S[i]) * phase))
                        .collect()
                })
                .collect();
            Demonstration::from_rows(t.clone(), &rows).unwrap()
        })
        .collect();
    let spec = ConstraintSpec {
        name: "goal".into(),
        kind: ConstraintKind::ObjectRelative,
        columns: 0..3,
    };
    let model = fit_task_model(&demos, &[spec], &ConstraintConfig::default()).unwrap();
    let v = model.constraint("goal").unwrap().mean_variance();
    assert!(v[0] > 1e-4 && v[HORIZON_STEPS] < 1e-6, "{v:?}");
    model
}

/// Tool at S pointing down (tool x along −z).
pub fn start(arm: &Pr2RightArm) -> Vec<f64> {
    let target = IkTarget::PositionAxis {
        position: Vector3::from(S),
        tool_axis: Unit::new_normalize(Vector3::x()),
        direction: Unit::new_normalize(-Vector3::z()),
    };
    let seed = [-0.3, 0.5, -1.0, -1.5, 0.0, -0.8, 0.0];
    solve_ik(&arm.chain, &target, &seed, &IkConfig::default())
        .unwrap()
        .q
}

pub fn objects() -> Vec<(String, [f64; 3])> {
    vec![("goal".to_string(), G)]
}

/// A box across the straight path, its centre 2 cm beyond the path (a "small" obstacle in
/// the thesis's sense).
pub fn box_obstacle() -> Vec<Obstacle> {
    vec![Obstacle::cuboid("box", [0.62, -0.22, 0.85], [0.03, 0.03, 0.03]).unwrap()]
}

/// Three walls 23 cm high around the tool's height; the 36 cm wide (inside) pocket opens
/// towards S (−y) and its back wall stands across the straight path, 11 cm before the goal.
/// The pocket is wider than twice `influence_m`, so on its centre line the side walls do not
/// push: the tool enters, the back wall's attractors balance the goal's pull, and leaving
/// over the walls would first need a move away from the goal — a local minimum.
pub fn u_obstacle() -> Vec<Obstacle> {
    u_shape(
        "u",
        [0.6, -0.22, 0.835],
        [0.0, -1.0, 0.0],
        0.4,
        0.22,
        0.23,
        0.02,
    )
    .unwrap()
}
