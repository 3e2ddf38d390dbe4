//! The reproducing arm as the teaching planners see it (`mantis_teach::Kinematics`): the
//! arm's own chain in the world frame, with the joints the task does not use (PR2's torso
//! lift) held where they stand, so the planners work in the arm's seven joints.

use mantis_math::{JointKind, KinematicChain};
use mantis_teach::Kinematics;
use nalgebra::{DMatrix, Isometry3};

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
        }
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
}
