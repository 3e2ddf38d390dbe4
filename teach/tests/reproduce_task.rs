//! Learn a reaching task from demonstrations and reproduce it with a planar 2-link arm for an
//! object placed where it never was during teaching (the generalisation of thesis Fig. 8.5).

use mantis_teach::{
    ConstraintKind, ConstraintSpec, Demonstration, DtwConfig, InformationTerm, LearnConfig,
    ReproductionConfig, RobotState, TeachError, learn_task, obstacle_attractor, reproduction_step,
};
use nalgebra::{DMatrix, DVector};

const START: [f64; 2] = [1.5, 0.3];

fn fk(q: &DVector<f64>) -> DVector<f64> {
    DVector::from_vec(vec![
        q[0].cos() + (q[0] + q[1]).cos(),
        q[0].sin() + (q[0] + q[1]).sin(),
    ])
}

fn jacobian(q: &DVector<f64>) -> DMatrix<f64> {
    let (s1, c1) = q[0].sin_cos();
    let (s12, c12) = (q[0] + q[1]).sin_cos();
    DMatrix::from_row_slice(2, 2, &[-s1 - s12, -s12, c1 + c12, c12])
}

/// Elbow-down inverse kinematics of the unit 2-link arm.
fn ik(x: f64, y: f64) -> DVector<f64> {
    let q2 = ((x * x + y * y - 2.0) / 2.0).acos();
    let q1 = y.atan2(x) - q2.sin().atan2(1.0 + q2.cos());
    DVector::from_vec(vec![q1, q2])
}

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// One demonstration: from START to `object`, with its own speed profile (`speed` warps the
/// phase), holding still for the last part. Columns: r_start (2), r_object (2), x_E (2).
fn demonstration(object: [f64; 2], speed: f64) -> Demonstration {
    let n = 60;
    let dt = 0.1;
    let rows: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            let u = k as f64 / (n - 1) as f64;
            let phase = smoothstep((u.powf(speed)) / 0.8);
            let bump = 0.15 * (std::f64::consts::PI * phase).sin();
            let ee = [
                START[0] + (object[0] - START[0]) * phase + bump,
                START[1] + (object[1] - START[1]) * phase + bump,
            ];
            vec![
                START[0] - ee[0],
                START[1] - ee[1],
                object[0] - ee[0],
                object[1] - ee[1],
                ee[0],
                ee[1],
            ]
        })
        .collect();
    Demonstration::from_rows((0..n).map(|k| k as f64 * dt).collect(), &rows).unwrap()
}

#[test]
fn reproduction_generalises_to_a_new_object_position() {
    let demos = [
        demonstration([0.6, 1.2], 1.0),
        demonstration([0.9, 1.0], 0.8),
        demonstration([0.4, 1.4], 1.25),
        demonstration([0.7, 0.9], 0.9),
    ];
    let specs = [
        ConstraintSpec {
            name: "start".into(),
            kind: ConstraintKind::ObjectRelative,
            columns: 0..2,
        },
        ConstraintSpec {
            name: "object".into(),
            kind: ConstraintKind::ObjectRelative,
            columns: 2..4,
        },
    ];
    let config = LearnConfig {
        dtw: DtwConfig {
            dim_weights: Some(vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0]),
            ..DtwConfig::default()
        },
        ..LearnConfig::default()
    };
    let learned = learn_task(&demos, &specs, &config).unwrap();
    let model = &learned.model;

    let object = DVector::from_vec(vec![0.3, 1.0]);
    let objects = [
        ("start", DVector::from_vec(START.to_vec())),
        ("object", object.clone()),
    ];
    let mut q = ik(START[0], START[1]);
    assert!((fk(&q) - &objects[0].1).norm() < 1e-12);
    let repro = ReproductionConfig::default();
    let mut path = vec![fk(&q)];
    for &t in &model.time_s[1..] {
        let x = fk(&q);
        let j = jacobian(&q);
        let robot = RobotState {
            q_rad: &q,
            end_effector_position: &x,
            position_jacobian: &j,
        };
        q = reproduction_step(model, t, robot, &objects, &[], &repro)
            .unwrap()
            .mean;
        path.push(fk(&q));
    }
    let end = path.last().unwrap();
    let miss = (end - &object).norm();
    eprintln!("final end effector {end:?}, miss {miss:.4} m");
    assert!(miss < 0.02, "missed the new object by {miss} m");
    // It went there along the way, not in one jump at the end.
    let halfway = &path[path.len() / 2];
    assert!((halfway - &object).norm() < 0.8 * (&objects[0].1 - &object).norm());

    // A missing object is reported by name.
    let x = fk(&q);
    let j = jacobian(&q);
    let robot = RobotState {
        q_rad: &q,
        end_effector_position: &x,
        position_jacobian: &j,
    };
    assert_eq!(
        reproduction_step(model, 1.0, robot, &objects[..1], &[], &repro),
        Err(TeachError::MissingObject {
            constraint: "object".into()
        })
    );
    // An obstacle right next to the end effector adds a factor that pushes it away.
    let obstacle = &x + DVector::from_vec(vec![0.05, 0.0]);
    let push = obstacle_attractor(&obstacle, &x, 0.05, 1e-4).unwrap();
    let step_free = reproduction_step(model, 5.9, robot, &objects, &[], &repro).unwrap();
    let mapped = mantis_teach::task_to_joint_dls(&j, &push, repro.damping).unwrap();
    let step_obst = reproduction_step(
        model,
        5.9,
        robot,
        &objects,
        &[InformationTerm::from_gaussian(&mapped)],
        &repro,
    )
    .unwrap();
    let dx_free = fk(&step_free.mean)[0] - x[0];
    let dx_obst = fk(&step_obst.mean)[0] - x[0];
    assert!(
        dx_obst < dx_free - 0.005,
        "free {dx_free} obstacle {dx_obst}"
    );
}
