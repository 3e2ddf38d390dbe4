//! The reproducing arm as the teaching planners see it (`mantis_teach::Kinematics`): the
//! arm's own chain in the world frame, with the joints the task does not use (PR2's torso
//! lift) held where they stand, so the planners work in the arm's seven joints; for the
//! global planner also the arm's volume, spheres over the collision geoms of its links and
//! over the hand.

use mantis_backends::api::{GeomInfo, GeomShape};
use mantis_math::{JointKind, KinematicChain};
use mantis_teach::Kinematics;
use nalgebra::{DMatrix, Isometry3, Point3, Vector3};

/// Continuous joints get this range, so a planner never winds one up without bound.
const CONTINUOUS_RAD: f64 = 2.0 * std::f64::consts::PI;

#[derive(Clone)]
pub(crate) struct ArmKinematics {
    chain: KinematicChain,
    world_from_base: Isometry3<f64>,
    /// The full chain configuration; the free joints are overwritten per query.
    held_q: Vec<f64>,
    /// Chain indices of the joints the planners move.
    pub free: Vec<usize>,
    /// The hand point the task is about, in the tool frame (a grasp sits between the
    /// finger pads, behind the tool frame at the fingertips).
    tool_from_hand: Isometry3<f64>,
    /// Spheres covering the moving links: (chain index of the link, centre in its frame,
    /// radius). Empty: the body points stand for the arm.
    spheres: Vec<(usize, Vector3<f64>, f64)>,
}

/// Spheres of equal radius along a segment of half-length `half_length_m` (centred on 0,
/// offsets along it) that cover a cylinder or capsule of `radius_m` around it: spaced at
/// most one radius apart, each grown to reach the surface midway between two.
pub(crate) fn cover_segment(half_length_m: f64, radius_m: f64) -> Vec<(f64, f64)> {
    let length = 2.0 * half_length_m.max(0.0);
    if radius_m <= 0.0 || length <= 0.0 {
        return vec![(0.0, radius_m.max(0.0))];
    }
    let n = (length / radius_m).ceil().max(1.0) as usize;
    let spacing = length / n as f64;
    let r = radius_m.hypot(0.5 * spacing);
    (0..=n)
        .map(|i| (-half_length_m + i as f64 * spacing, r))
        .collect()
}

/// Spheres covering one collision geom, in its body's frame: (centre, radius). Planes and
/// meshes are not covered.
fn geom_spheres(g: &GeomInfo) -> Vec<(Vector3<f64>, f64)> {
    let pose = g.body_from_geom.to_isometry();
    let along = |axis: Vector3<f64>, half: f64, radius: f64| {
        cover_segment(half, radius)
            .into_iter()
            .map(|(s, r)| ((pose * Point3::from(axis * s)).coords, r))
            .collect::<Vec<_>>()
    };
    let [a, b, c] = g.size_m;
    match g.shape {
        GeomShape::Sphere => vec![(pose.translation.vector, a)],
        GeomShape::Capsule | GeomShape::Cylinder => along(Vector3::z(), b, a),
        GeomShape::Box => {
            // Along the longest axis, each sphere covering the cross-section's corners.
            let half = [a, b, c];
            let long = (0..3)
                .max_by(|&i, &j| half[i].total_cmp(&half[j]))
                .unwrap_or(0);
            let cross = (0..3)
                .filter(|&i| i != long)
                .map(|i| half[i] * half[i])
                .sum::<f64>()
                .sqrt();
            along(Vector3::ith(long, 1.0), half[long], cross)
        }
        GeomShape::Plane | GeomShape::Mesh => Vec::new(),
    }
}

impl ArmKinematics {
    /// `held_q`: the chain's configuration now; prismatic joints (a torso lift) stay there.
    /// `hand_depth_m`: how far behind the tool frame (along its −x) the task's hand point is.
    pub fn new(
        chain: KinematicChain,
        world_from_base: Isometry3<f64>,
        held_q: Vec<f64>,
        hand_depth_m: f64,
    ) -> Self {
        let free = chain
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| j.kind == JointKind::Revolute)
            .map(|(i, _)| i)
            .collect();
        ArmKinematics {
            chain,
            world_from_base,
            held_q,
            free,
            tool_from_hand: Isometry3::translation(-hand_depth_m, 0.0, 0.0),
            spheres: Vec::new(),
        }
    }

    /// The arm's volume for the global planner's collision checks: spheres over every
    /// collision geom the robot's description attaches to a link a free joint moves, and
    /// over the hand, from the last link's origin to the fingertips, `hand_radius_m` thick
    /// (the open fingers reach out further than the palm is wide).
    pub fn with_volume(mut self, geoms: &[GeomInfo], hand_radius_m: f64) -> Self {
        let mut spheres = Vec::new();
        for &i in &self.free {
            let link = &self.chain.joints[i].child_link;
            for g in geoms.iter().filter(|g| g.body == *link) {
                spheres.extend(geom_spheres(g).into_iter().map(|(c, r)| (i, c, r)));
            }
        }
        if let Some(&last) = self.free.last()
            && last + 1 == self.chain.len()
        {
            let tip = self.chain.last_from_tool.translation.vector;
            let half = 0.5 * tip.norm();
            let dir = tip.try_normalize(1e-9).unwrap_or_else(Vector3::x);
            spheres.extend(
                cover_segment(half, hand_radius_m)
                    .into_iter()
                    .map(|(s, r)| (last, dir * (half + s), r)),
            );
        }
        self.spheres = spheres;
        self
    }

    /// The chain's configuration for the free joints' `q_rad`.
    pub fn full(&self, q_rad: &[f64]) -> Vec<f64> {
        let mut q = self.held_q.clone();
        for (&i, &v) in self.free.iter().zip(q_rad) {
            q[i] = v;
        }
        q
    }

    /// The free joints of a full chain configuration.
    pub fn free_of(&self, full: &[f64]) -> Vec<f64> {
        self.free.iter().map(|&i| full[i]).collect()
    }
}

impl Kinematics for ArmKinematics {
    fn dof(&self) -> usize {
        self.free.len()
    }

    fn tool_pose(&self, q_rad: &[f64]) -> Isometry3<f64> {
        // Within limits or not, a configuration has a pose: planners probe beyond limits.
        let links = self.chain.fk_all(&self.full(q_rad));
        let last = links.last().copied().unwrap_or(self.chain.base_from_root);
        self.world_from_base * last * self.chain.last_from_tool * self.tool_from_hand
    }

    fn tool_jacobian(&self, q_rad: &[f64]) -> DMatrix<f64> {
        let full = self.full(q_rad);
        let j = self.chain.jacobian(&full);
        let r = self.world_from_base.rotation.to_rotation_matrix();
        // The chain's Jacobian is the tool frame's; the hand point moves with it plus
        // ω × (hand − tool).
        let base_from_tool = self
            .chain
            .fk_all(&full)
            .last()
            .copied()
            .unwrap_or(self.chain.base_from_root)
            * self.chain.last_from_tool;
        let lever = base_from_tool.rotation * self.tool_from_hand.translation.vector;
        let mut out = DMatrix::zeros(6, self.free.len());
        for (c, &i) in self.free.iter().enumerate() {
            let w = j.fixed_view::<3, 1>(3, i).into_owned();
            let lin = r * (j.fixed_view::<3, 1>(0, i) + w.cross(&lever));
            let ang = r * w;
            out.fixed_view_mut::<3, 1>(0, c).copy_from(&lin);
            out.fixed_view_mut::<3, 1>(3, c).copy_from(&ang);
        }
        out
    }

    fn limits_rad(&self) -> Vec<(f64, f64)> {
        let limits = self.chain.limits();
        self.free
            .iter()
            .map(|&i| {
                let now = self.held_q[i];
                limits[i].map_or((now - CONTINUOUS_RAD, now + CONTINUOUS_RAD), |[lo, hi]| {
                    (lo, hi)
                })
            })
            .collect()
    }

    /// The tool and the origins of the wrist and elbow links: what must clear an obstacle.
    fn body_points(&self, q_rad: &[f64]) -> Vec<[f64; 3]> {
        let all = self.chain.fk_all(&self.full(q_rad));
        let n = all.len();
        let mut out: Vec<[f64; 3]> = all
            .iter()
            .skip(n.saturating_sub(4))
            .map(|p| {
                let w = self.world_from_base * p;
                let t = w.translation.vector;
                [t.x, t.y, t.z]
            })
            .collect();
        let tool = self.tool_pose(q_rad).translation.vector;
        out.push([tool.x, tool.y, tool.z]);
        out
    }

    /// The spheres of [`ArmKinematics::with_volume`] (the body points without them).
    fn collision_spheres(&self, q_rad: &[f64]) -> Vec<([f64; 3], f64)> {
        if self.spheres.is_empty() {
            return self
                .body_points(q_rad)
                .into_iter()
                .map(|p| (p, 0.0))
                .collect();
        }
        let links = self.chain.fk_all(&self.full(q_rad));
        self.spheres
            .iter()
            .map(|&(i, c, r)| {
                let w = self.world_from_base * links[i] * Point3::from(c);
                ([w.x, w.y, w.z], r)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mantis_math::Side;

    /// The world-frame Jacobian's linear rows are the tool's finite differences.
    #[test]
    fn jacobian_matches_finite_differences_in_the_world_frame() {
        let chain = mantis_math::robots::pr2_arm(Side::Right);
        let mut held = chain.mid_range();
        held[0] = 0.1;
        let world_from_base = Isometry3::new(
            nalgebra::Vector3::new(0.3, -0.2, 0.05),
            nalgebra::Vector3::z() * 0.4,
        );
        let kin = ArmKinematics::new(chain, world_from_base, held.clone(), 0.03);
        assert_eq!(kin.dof(), 7);
        let q = kin.free_of(&held);
        let j = kin.tool_jacobian(&q);
        let h = 1e-6;
        for c in 0..7 {
            let mut qp = q.clone();
            qp[c] += h;
            let d =
                (kin.tool_pose(&qp).translation.vector - kin.tool_pose(&q).translation.vector) / h;
            for r in 0..3 {
                assert!((d[r] - j[(r, c)]).abs() < 1e-4, "column {c} row {r}");
            }
        }
    }

    /// Brute force: every point of a cylinder's surface lies inside one of its spheres.
    #[test]
    fn spheres_cover_a_cylinder_end_to_end() {
        for (half, radius) in [(0.2, 0.05), (0.01, 0.05), (0.3, 0.3)] {
            let spheres = cover_segment(half, radius);
            assert!(spheres.len() >= 2, "{spheres:?}");
            for i in 0..=40 {
                let s = -half + 2.0 * half * f64::from(i) / 40.0;
                for a in 0..12 {
                    let angle = f64::from(a) * std::f64::consts::TAU / 12.0;
                    let p = Vector3::new(radius * angle.cos(), radius * angle.sin(), s);
                    assert!(
                        spheres
                            .iter()
                            .any(|(c, r)| (p - Vector3::new(0.0, 0.0, *c)).norm() <= r + 1e-12),
                        "{half} {radius}: {p:?} uncovered"
                    );
                }
            }
        }
        assert_eq!(cover_segment(0.0, 0.04), vec![(0.0, 0.04)]);
    }

    /// The volume puts spheres on the links the free joints move and along the hand; the
    /// held torso's link gets none.
    #[test]
    fn the_volume_covers_the_moving_links_and_the_hand() {
        let chain = mantis_math::robots::pr2_arm(Side::Right);
        let held = chain.mid_range();
        let geoms: Vec<GeomInfo> = chain
            .joints
            .iter()
            .map(|j| {
                serde_json::from_value(serde_json::json!({
                    "name": format!("{}_geom", j.child_link), "body": j.child_link,
                    "shape": "capsule", "size_m": [0.04, 0.05, 0.0],
                    "body_from_geom": {"position_m": [0.0, 0.0, 0.0],
                        "orientation_xyzw": [0.0, 0.0, 0.0, 1.0]},
                    "rgba": [1.0, 1.0, 1.0, 1.0]
                }))
                .unwrap()
            })
            .collect();
        let kin = ArmKinematics::new(chain.clone(), Isometry3::identity(), held.clone(), 0.03);
        let q = kin.free_of(&held);
        assert_eq!(kin.collision_spheres(&q).len(), kin.body_points(&q).len());
        let kin = kin.with_volume(&geoms, 0.055);
        let spheres = kin.collision_spheres(&q);
        let per_link = cover_segment(0.05, 0.04).len();
        let hand = cover_segment(0.5 * chain.last_from_tool.translation.vector.norm(), 0.055).len();
        assert_eq!(spheres.len(), 7 * per_link + hand);
        // The last sphere reaches the tool point.
        let tool = kin.tool_pose(&q).translation.vector;
        let (c, r) = spheres.last().unwrap();
        assert!((Vector3::from(*c) - tool).norm() <= *r + 1e-9);
    }
}
