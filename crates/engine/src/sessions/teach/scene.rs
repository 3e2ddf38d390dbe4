//! The workshop arranged for one trial: the task's layout (tables and mug, or the board
//! and its markers) put into the simulation, what the task does not use parked out of the
//! way, the obstacle placed across the demonstrated path; and, back from the simulation,
//! the objects' positions as the task names them and the obstacles as the planners see
//! them (the obstacle bodies' boxes, from the scene's own geometry).

use mantis_backends::api::{GeomInfo, GeomShape, Pose, RobotDescription, RobotState};
use mantis_robot::Robot;
use mantis_teach::task::MARKERS;
use mantis_teach::{Layout, Obstacle, TaskKind};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use super::options::ObstacleKind;
use crate::session::SessionEnd;

/// Every robot's mobile base is this body (what the base joints move).
const BASE_BODY: &str = "base_link";
/// The scene teaching sessions run in.
pub(crate) const SCENE: &str = "workshop";
/// Table tops are this high; a table's layout position is its top's centre.
pub(crate) const TABLE_TOP_M: f64 = mantis_teach::task::TABLE_TOP_Z_M;
/// The board's panel is 1 cm thick: its body stands 1 cm behind the markers' plane.
const BOARD_HALF_THICKNESS_M: f64 = 0.01;
/// The mug is 10 cm tall; its layout position is its centre.
pub(crate) const MUG_HALF_HEIGHT_M: f64 = 0.5 * mantis_teach::task::MUG_HEIGHT_M;
/// Where unused bodies wait, far from the robot (on the floor, so nothing falls).
const PARK: [[f64; 3]; 4] = [
    [-3.0, 3.0, 0.0],
    [-3.0, -3.0, 0.0],
    [3.0, 3.0, 0.0],
    [-3.0, 0.0, MUG_HALF_HEIGHT_M],
];
/// Marker discs face −x, towards the robot.
const FACING_ROBOT: [f64; 4] = [
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
];

fn pose(p: [f64; 3], xyzw: [f64; 4]) -> Pose {
    Pose {
        position_m: p,
        orientation_xyzw: xyzw,
    }
}

const UPRIGHT: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

fn get(layout: &Layout, name: &str) -> Result<[f64; 3], SessionEnd> {
    layout.get(name).ok_or_else(|| {
        SessionEnd::Failed(crate::error::EngineError::InvalidArgument {
            field: "teach.layout".into(),
            reason: format!("the layout has no {name}"),
        })
    })
}

/// Where the obstacle goes: across the path between the two places the hand must reach.
pub(crate) fn obstacle_pose(task: TaskKind, layout: &Layout, kind: ObstacleKind) -> Option<Pose> {
    let mid = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|i| 0.5 * (a[i] + b[i]));
    match (task, kind) {
        (_, ObstacleKind::None) => None,
        (TaskKind::PickPlace, _) => {
            let (a, b) = (layout.get("table_a")?, layout.get("table_b")?);
            let m = mid(a, b);
            // At carrying height; the U's pocket opens towards table_a, where the hand
            // comes from.
            let yaw = if a[1] >= b[1] {
                0.0
            } else {
                std::f64::consts::PI
            };
            let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw).coords;
            // The box's top is 2 cm below the carrying height, so the mug must be lifted
            // over it; the U stands across the whole carrying path.
            let z = match kind {
                ObstacleKind::Box => TABLE_TOP_M + 0.12,
                _ => TABLE_TOP_M + 0.2,
            };
            // The U stands 5 cm further out, so that its near wall leaves the way from
            // the robot's start to the mug free: it traps the carrying, not the reaching.
            let x = match kind {
                ObstacleKind::UShape => m[0] + 0.05,
                _ => m[0],
            };
            Some(pose([x, m[1], z], [q.x, q.y, q.z, q.w]))
        }
        (TaskKind::Wipe, _) => {
            let c: Vec<[f64; 3]> = MARKERS.iter().filter_map(|m| layout.get(m)).collect();
            if c.len() != 4 {
                return None;
            }
            let centre = [0, 1, 2].map(|i| c.iter().map(|p| p[i]).sum::<f64>() / 4.0);
            Some(pose([centre[0] - 0.06, centre[1], centre[2]], UPRIGHT))
        }
    }
}

fn obstacle_body(kind: ObstacleKind) -> Option<&'static str> {
    match kind {
        ObstacleKind::None => None,
        ObstacleKind::Box => Some("obstacle_box"),
        ObstacleKind::UShape => Some("obstacle_u"),
    }
}

/// Where the trial's layout puts each of the workshop's bodies (what the task does not use,
/// parked).
fn places(task: TaskKind, layout: &Layout) -> Result<Vec<(&'static str, Pose)>, SessionEnd> {
    let mut places: Vec<(&'static str, Pose)> = Vec::new();
    match task {
        TaskKind::PickPlace => {
            for t in ["table_a", "table_b"] {
                let p = get(layout, t)?;
                places.push((t, pose([p[0], p[1], 0.0], UPRIGHT)));
            }
            places.push(("mug", pose(get(layout, "mug")?, UPRIGHT)));
            places.push(("board", pose(PARK[2], UPRIGHT)));
            for (k, m) in MARKERS.iter().enumerate() {
                places.push((
                    m,
                    pose(
                        [PARK[2][0], PARK[2][1] + 0.1 * k as f64, -0.5],
                        FACING_ROBOT,
                    ),
                ));
            }
        }
        TaskKind::Wipe => {
            places.push(("table_a", pose(PARK[0], UPRIGHT)));
            places.push(("table_b", pose(PARK[1], UPRIGHT)));
            places.push(("mug", pose(PARK[3], UPRIGHT)));
            let c: Vec<[f64; 3]> = MARKERS
                .iter()
                .map(|m| get(layout, m))
                .collect::<Result<_, _>>()?;
            let x = c.iter().map(|p| p[0]).sum::<f64>() / 4.0;
            let y = c.iter().map(|p| p[1]).sum::<f64>() / 4.0;
            let z = c.iter().map(|p| p[2]).sum::<f64>() / 4.0;
            // The panel is centred 0.975 m high on its stand.
            places.push((
                "board",
                pose([x + BOARD_HALF_THICKNESS_M, y, z - 0.975], UPRIGHT),
            ));
            for (m, p) in MARKERS.iter().zip(&c) {
                places.push((m, pose(*p, FACING_ROBOT)));
            }
        }
    }
    Ok(places)
}

/// Puts the trial's layout into the simulation (call with the motion gate held).
pub(crate) async fn arrange(
    robot: &dyn Robot,
    task: TaskKind,
    layout: &Layout,
    obstacle: ObstacleKind,
) -> Result<(), SessionEnd> {
    for (body, p) in places(task, layout)? {
        robot.set_body_pose(body, p).wait_async().await?;
    }
    place_obstacle(robot, task, layout, obstacle, None).await
}

/// The gap the base keeps to the furniture in front of it.
const BASE_CLEARANCE_M: f64 = 0.01;

/// A geom's axis-aligned bounds in the world: (min, max).
fn world_bounds(world_from_body: &Isometry3<f64>, g: &GeomInfo) -> Option<([f64; 3], [f64; 3])> {
    let [a, b, _] = g.size_m;
    let half_in_geom = match g.shape {
        GeomShape::Plane => return None,
        GeomShape::Box | GeomShape::Mesh => Vector3::from(g.size_m),
        GeomShape::Sphere => Vector3::new(a, a, a),
        GeomShape::Cylinder => Vector3::new(a, a, b),
        GeomShape::Capsule => Vector3::new(a, a, a + b),
    };
    let w = world_from_body * g.body_from_geom.to_isometry();
    let r = w.rotation.to_rotation_matrix();
    let half = r.matrix().abs() * half_in_geom;
    let c = w.translation.vector;
    Some((
        [0, 1, 2].map(|i| c[i] - half[i]),
        [0, 1, 2].map(|i| c[i] + half[i]),
    ))
}

/// How far back of where it stands now the base must stand so that its body clears the
/// furniture the layout puts ahead of it (a base placed into a table's legs is pushed back
/// by the contact, and the arm with it, after the arm's targets were chosen).
pub(crate) fn base_clearance_back_m(
    d: &RobotDescription,
    state: &RobotState,
    task: TaskKind,
    layout: &Layout,
) -> Result<f64, SessionEnd> {
    let Some(world_from_base) = body_pose(state, BASE_BODY) else {
        return Ok(0.0);
    };
    let base: Vec<_> = d
        .geoms
        .iter()
        .filter(|g| g.body == BASE_BODY)
        .filter_map(|g| world_bounds(&world_from_base, g))
        .collect();
    let Some(base_min) = base
        .iter()
        .map(|b| b.0)
        .reduce(|a, b| [0, 1, 2].map(|i| a[i].min(b[i])))
    else {
        return Ok(0.0);
    };
    let base_max = base
        .iter()
        .map(|b| b.1)
        .reduce(|a, b| [0, 1, 2].map(|i| a[i].max(b[i])))
        .unwrap_or(base_min);
    let mut back_m: f64 = 0.0;
    for (body, p) in places(task, layout)? {
        let world_from_body = p.to_isometry();
        for g in d.geoms.iter().filter(|g| g.body == body) {
            let Some((lo, hi)) = world_bounds(&world_from_body, g) else {
                continue;
            };
            let beside_or_above = hi[1] <= base_min[1]
                || lo[1] >= base_max[1]
                || hi[2] <= base_min[2]
                || lo[2] >= base_max[2];
            if beside_or_above || lo[0] < base_min[0] {
                continue;
            }
            back_m = back_m.max(base_max[0] + BASE_CLEARANCE_M - lo[0]);
        }
    }
    Ok(back_m)
}

/// Puts `obstacle` across the layout's path (or at `at_m`, its centre) and parks the other
/// one under the floor (call with the motion gate held).
pub(crate) async fn place_obstacle(
    robot: &dyn Robot,
    task: TaskKind,
    layout: &Layout,
    obstacle: ObstacleKind,
    at_m: Option<[f64; 3]>,
) -> Result<(), SessionEnd> {
    for (kind, body, depth) in [
        (ObstacleKind::Box, "obstacle_box", -2.0),
        (ObstacleKind::UShape, "obstacle_u", -3.0),
    ] {
        let at = if kind == obstacle {
            match at_m {
                Some(p) => {
                    obstacle_pose(task, layout, obstacle).map(|d| pose(p, d.orientation_xyzw))
                }
                None => obstacle_pose(task, layout, obstacle),
            }
        } else {
            None
        };
        robot
            .set_body_pose(body, at.unwrap_or(pose([0.0, 0.0, depth], UPRIGHT)))
            .wait_async()
            .await?;
    }
    Ok(())
}

fn body_pose(state: &RobotState, name: &str) -> Option<Isometry3<f64>> {
    state
        .world_from_bodies
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, p)| p.to_isometry())
}

/// The task's objects where the simulation has them now, named as the task model names
/// them (a table by its top's centre).
pub(crate) fn objects(state: &RobotState, names: &[String]) -> Vec<(String, [f64; 3])> {
    names
        .iter()
        .filter_map(|n| {
            let p = body_pose(state, n)?.translation.vector;
            let z = if n.starts_with("table") {
                TABLE_TOP_M
            } else {
                p.z
            };
            Some((n.clone(), [p.x, p.y, z]))
        })
        .collect()
}

/// The obstacle's boxes in the world frame (each box geom of its body, axis-aligned: the
/// obstacles only ever turn about z by multiples of 90°).
pub(crate) fn obstacles(
    d: &RobotDescription,
    state: &RobotState,
    kind: ObstacleKind,
) -> Vec<Obstacle> {
    let Some(body) = obstacle_body(kind) else {
        return Vec::new();
    };
    let Some(world_from_body) = body_pose(state, body) else {
        return Vec::new();
    };
    d.geoms
        .iter()
        .filter(|g| g.body == body && g.shape == GeomShape::Box)
        .filter_map(|g| {
            let w = world_from_body * g.body_from_geom.to_isometry();
            let c = w.translation.vector;
            let half = w.rotation * Vector3::from(g.size_m);
            Obstacle::cuboid(
                &g.name,
                [c.x, c.y, c.z],
                [half.x.abs(), half.y.abs(), half.z.abs()],
            )
            .ok()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn geom(
        name: &str,
        body: &str,
        shape: &str,
        size: [f64; 3],
        at: [f64; 3],
    ) -> serde_json::Value {
        json!({"name": name, "body": body, "shape": shape, "size_m": size,
            "body_from_geom": {"position_m": at, "orientation_xyzw": [0.0, 0.0, 0.0, 1.0]},
            "rgba": [1.0, 1.0, 1.0, 1.0]})
    }

    /// A PR2-sized base (a box 0.67 m square, 0.26 m tall) and the workshop's two tables.
    fn workshop() -> (RobotDescription, RobotState) {
        let mut geoms = vec![geom(
            "base",
            BASE_BODY,
            "box",
            [0.335, 0.335, 0.13],
            [0.0, 0.0, 0.089],
        )];
        for t in ["table_a", "table_b"] {
            geoms.push(geom(
                &format!("{t}_top"),
                t,
                "box",
                [0.2, 0.2, 0.015],
                [0.0, 0.0, 0.685],
            ));
            for (k, (x, y)) in [(0.17, 0.17), (-0.17, 0.17), (0.17, -0.17), (-0.17, -0.17)]
                .into_iter()
                .enumerate()
            {
                geoms.push(geom(
                    &format!("{t}_leg{k}"),
                    t,
                    "box",
                    [0.02, 0.02, 0.335],
                    [x, y, 0.335],
                ));
            }
        }
        let d = serde_json::from_value(json!({
            "robot": "pr2", "scene": SCENE, "base": "holonomic", "joints": [], "links": [],
            "end_effectors": [], "sensors": [], "objects": [], "geoms": geoms, "timestep_s": 0.002
        }))
        .unwrap();
        let s = serde_json::from_value(json!({
            "sim_time_s": 0.0, "q": [], "qd": [], "effort": [],
            "base": {"x_m": 0.0, "y_m": 0.19, "yaw_rad": 0.0},
            "world_from_links": [],
            "world_from_bodies": [[BASE_BODY, {"position_m": [0.0, 0.19, 0.051],
                "orientation_xyzw": [0.0, 0.0, 0.0, 1.0]}]],
            "world_from_ee": [], "objects": []
        }))
        .unwrap();
        (d, s)
    }

    fn layout(table_a_x_m: f64, table_b_x_m: f64) -> Layout {
        Layout {
            objects: vec![
                ("table_a".into(), [table_a_x_m, 0.28, TABLE_TOP_M]),
                ("table_b".into(), [table_b_x_m, -0.29, TABLE_TOP_M]),
                ("mug".into(), [table_a_x_m, 0.28, 0.75]),
            ],
        }
    }

    #[test]
    fn the_base_stands_back_just_clear_of_the_nearest_table_legs() {
        let (d, s) = workshop();
        // table_a's near legs stand 0.19 m before its centre: their faces at 0.299 m, 3.6 cm
        // inside the base's front (0.335 m); the gap adds 1 cm.
        let back =
            base_clearance_back_m(&d, &s, TaskKind::PickPlace, &layout(0.489, 0.60)).unwrap();
        assert!(
            (back - (0.335 + BASE_CLEARANCE_M - 0.299)).abs() < 1e-9,
            "{back}"
        );
        // Tables far enough stay where they are; a table beside the base's width does not count.
        let far = base_clearance_back_m(&d, &s, TaskKind::PickPlace, &layout(0.60, 0.65)).unwrap();
        assert!(far.abs() < 1e-12, "{far}");
        let mut beside = layout(0.60, 0.40);
        beside.objects[1].1[1] = -0.9;
        let b = base_clearance_back_m(&d, &s, TaskKind::PickPlace, &beside).unwrap();
        assert!(b.abs() < 1e-12, "{b}");
    }
}
