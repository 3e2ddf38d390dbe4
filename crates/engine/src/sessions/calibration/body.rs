//! The robot's body as a calibration session sees it: the arm's joints are the action
//! signals, the markers on the trunk, the arm's links and the tool are the body parts
//! (numbered from the base), and the camera that watches them. What the engineers built
//! (the nominal chain and marker placements) gives the true structure to score a learned
//! one against, the engineered start model, and the check that a babbled action keeps the
//! arm clear of itself, the trunk and the floor.

use mantis_backends::api::RobotDescription;
use mantis_math::KinematicChain;
use nalgebra::{Isometry3, Point3, Vector3};

use super::super::reach::arm::{ArmModel, arm_models};
use crate::error::EngineError;

/// One body part: a marker and where it sits.
#[derive(Clone, Debug)]
pub(crate) struct Part {
    /// The marker's name (`base_link`, `arm_3_link`, `tool`).
    pub name: String,
    /// How many of the arm's joints move it (0: the trunk).
    pub depth: usize,
    pub link_from_marker: Isometry3<f64>,
}

pub(crate) struct Body {
    pub arm: ArmModel,
    /// The action signals: the arm's joints from the base.
    pub joints: Vec<String>,
    pub limits_rad: Vec<[f64; 2]>,
    /// Ordered from the base; part 0 is the trunk, the root of the body schema.
    pub parts: Vec<Part>,
    pub camera: String,
}

/// Joints and markers closer than this (m) count as touching in the collision check.
const CLEARANCE_M: f64 = 0.1;
/// The trunk (Zora's B21R) as a vertical cylinder about the base origin the arm must not enter.
const TRUNK_RADIUS_M: f64 = 0.33;
const TRUNK_TOP_M: f64 = 0.75;
const FLOOR_CLEARANCE_M: f64 = 0.1;

impl Body {
    pub fn from_description(d: &RobotDescription, arm: Option<&str>) -> Result<Body, EngineError> {
        let camera = d
            .sensors
            .iter()
            .find(|s| s.kind == mantis_backends::api::SensorKind::Markers)
            .map(|s| s.name.clone())
            .ok_or_else(|| EngineError::InvalidArgument {
                field: "robot".into(),
                reason: format!(
                    "{} has no camera that sees markers on its body (calibration needs one: zora)",
                    d.robot
                ),
            })?;
        let arms = arm_models(d).map_err(|e| match e {
            crate::session::SessionEnd::Failed(e) => e,
            crate::session::SessionEnd::Stopped => EngineError::InvalidArgument {
                field: "robot".into(),
                reason: "stopped".into(),
            },
        })?;
        let names: Vec<String> = arms.iter().map(|a| a.arm.clone()).collect();
        let arm = match arm {
            None => arms.into_iter().next(),
            Some(want) => arms.into_iter().find(|a| a.arm == want),
        }
        .ok_or_else(|| EngineError::UnknownArm {
            name: arm.unwrap_or_default().to_owned(),
            valid: names,
        })?;
        let chain = &arm.chain;
        let link_depth = |link: &str| -> Option<usize> {
            if link == "base_link" {
                return Some(0);
            }
            chain
                .joints
                .iter()
                .position(|j| j.child_link == link)
                .map(|i| i + 1)
        };
        let mut parts: Vec<Part> = d
            .markers
            .iter()
            .filter_map(|m| {
                Some(Part {
                    name: m.name.clone(),
                    depth: link_depth(&m.link)?,
                    link_from_marker: m.link_from_marker.to_isometry(),
                })
            })
            .collect();
        // From the base; on one link its own marker before what it carries (the tool).
        parts.sort_by_key(|p| (p.depth, !p.name.ends_with("_link"), p.name.clone()));
        if parts.first().is_none_or(|p| p.depth != 0) {
            return Err(EngineError::InvalidArgument {
                field: "robot".into(),
                reason: format!(
                    "{} has no marker on its trunk for the camera to relate the arm to",
                    d.robot
                ),
            });
        }
        if parts.len() < 2 {
            return Err(EngineError::InvalidArgument {
                field: "arm".into(),
                reason: format!("the {} arm of {} carries no markers", arm.arm, d.robot),
            });
        }
        let joints = chain.joints.iter().map(|j| j.name.clone()).collect();
        let limits_rad = chain
            .limits()
            .into_iter()
            .map(|l| l.unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]))
            .collect();
        Ok(Body {
            arm,
            joints,
            limits_rad,
            parts,
            camera,
        })
    }

    pub fn chain(&self) -> &KinematicChain {
        &self.arm.chain
    }

    pub fn part_names(&self) -> Vec<String> {
        self.parts.iter().map(|p| p.name.clone()).collect()
    }

    /// The part the session controls and scores predictions on: the last from the base.
    pub fn end_part(&self) -> usize {
        self.parts.len() - 1
    }

    /// `base_from_marker` of part `k` at joint positions `q` by the nominal chain.
    pub fn base_from_part(&self, q: &[f64], k: usize) -> Isometry3<f64> {
        let part = &self.parts[k];
        let base_from_link = if part.depth == 0 {
            Isometry3::identity()
        } else {
            self.chain().fk_all(q)[part.depth - 1]
        };
        base_from_link * part.link_from_marker
    }

    /// The nominal relative transform `part_a_from_part_b` at `q`.
    pub fn nominal_relative(&self, q: &[f64], a: usize, b: usize) -> Isometry3<f64> {
        self.base_from_part(q, a).inverse() * self.base_from_part(q, b)
    }

    /// The joints (action indices) between two parts: those that move one and not the other.
    pub fn joints_between(&self, a: usize, b: usize) -> Vec<usize> {
        let (da, db) = (self.parts[a].depth, self.parts[b].depth);
        (da.min(db)..da.max(db)).collect()
    }

    /// Does every edge relate its parts through exactly the joints between them?
    pub fn structure_correct(&self, edges: &[(usize, usize, Vec<usize>)]) -> bool {
        !edges.is_empty()
            && edges.iter().all(|(a, b, actions)| {
                let mut got = actions.clone();
                got.sort_unstable();
                got == self.joints_between(*a, *b)
            })
    }

    /// Whether the nominal arm at `q` keeps clear of itself, the trunk and the floor.
    pub fn collision_free(&self, q: &[f64]) -> bool {
        let chain = self.chain();
        let mut points: Vec<Point3<f64>> =
            vec![Point3::from(chain.base_from_root.translation.vector)];
        points.extend(
            chain
                .fk_all(q)
                .iter()
                .map(|l| Point3::from(l.translation.vector)),
        );
        points.push(Point3::from(
            chain
                .fk(q)
                .map_or(Vector3::zeros(), |t| t.translation.vector),
        ));
        let first = points[0];
        let outside_trunk =
            |p: &Point3<f64>| p.z > TRUNK_TOP_M || (p.x * p.x + p.y * p.y).sqrt() > TRUNK_RADIUS_M;
        // The first links stand on the trunk; from the third on the arm must be clear of it.
        if points[3..]
            .iter()
            .any(|p| !outside_trunk(p) || p.z < FLOOR_CLEARANCE_M)
        {
            return false;
        }
        // Segments that are not neighbours must keep their distance.
        let segments: Vec<(Point3<f64>, Point3<f64>)> = points
            .windows(2)
            .filter(|w| (w[1] - w[0]).norm() > 1e-3)
            .map(|w| (w[0], w[1]))
            .collect();
        for i in 0..segments.len() {
            for j in i + 2..segments.len() {
                if segment_distance(segments[i], segments[j]) < CLEARANCE_M {
                    return false;
                }
            }
        }
        let _ = first;
        true
    }
}

/// Shortest distance between two segments (closest points, clamped).
fn segment_distance(a: (Point3<f64>, Point3<f64>), b: (Point3<f64>, Point3<f64>)) -> f64 {
    let (p1, q1, p2, q2) = (a.0, a.1, b.0, b.1);
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (aa, ee, f) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r));
    let c = d1.dot(&r);
    let bb = d1.dot(&d2);
    let denom = aa * ee - bb * bb;
    let mut s = if denom > 1e-12 {
        ((bb * f - c * ee) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (bb * s + f) / ee;
    if t < 0.0 {
        t = 0.0;
        s = (-c / aa).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((bb - c) / aa).clamp(0.0, 1.0);
    }
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_matches_brute_force() {
        let a = (Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0));
        let b = (Point3::new(0.5, 1.0, 0.3), Point3::new(0.5, -1.0, 0.3));
        assert!((segment_distance(a, b) - 0.3).abs() < 1e-12);
        let c = (Point3::new(2.0, 0.0, 0.0), Point3::new(3.0, 0.0, 0.0));
        assert!((segment_distance(a, c) - 1.0).abs() < 1e-12);
        // Brute force on a grid of both segments' points.
        let d = (Point3::new(0.2, 0.4, -0.5), Point3::new(0.9, -0.3, 0.7));
        let mut best = f64::INFINITY;
        for i in 0..=400 {
            for j in 0..=400 {
                let (s, t) = (f64::from(i) / 400.0, f64::from(j) / 400.0);
                let p = a.0 + (a.1 - a.0) * s;
                let q = d.0 + (d.1 - d.0) * t;
                best = best.min((p - q).norm());
            }
        }
        assert!((segment_distance(a, d) - best).abs() < 2e-3, "{best}");
    }
}
