//! PR2's right arm (torso fixed) as a [`Kinematics`] for the planner tests and benches.

use mantis_math::KinematicChain;
use mantis_math::robots::{Side, pr2_arm};
use mantis_teach::Kinematics;
use nalgebra::{DMatrix, Isometry3, Translation3};

/// Torso lift the tests fix, m.
pub const TORSO_M: f64 = 0.1;

/// The seven arm joints of `pr2_arm(Side::Right)` with the torso joint folded into the base.
pub struct Pr2RightArm {
    pub chain: KinematicChain,
}

impl Pr2RightArm {
    pub fn new() -> Self {
        let full = pr2_arm(Side::Right);
        let torso = &full.joints[0];
        let base_from_root =
            full.base_from_root * torso.parent_from_joint * Translation3::new(0.0, 0.0, TORSO_M);
        let chain = KinematicChain {
            name: "pr2_r_arm_fixed_torso".into(),
            base_from_root,
            joints: full.joints[1..].to_vec(),
            last_from_tool: full.last_from_tool,
        };
        Self { chain }
    }
}

impl Kinematics for Pr2RightArm {
    fn dof(&self) -> usize {
        7
    }
    fn tool_pose(&self, q: &[f64]) -> Isometry3<f64> {
        self.chain.fk(q).unwrap_or_else(|_| Isometry3::identity())
    }
    fn tool_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        let j = self.chain.jacobian(q);
        DMatrix::from_fn(6, 7, |r, c| j[(r, c)])
    }
    fn limits_rad(&self) -> Vec<(f64, f64)> {
        self.chain
            .limits()
            .into_iter()
            .map(|l| l.map_or((f64::NEG_INFINITY, f64::INFINITY), |[lo, hi]| (lo, hi)))
            .collect()
    }
    /// Elbow, middle of the forearm, wrist, middle of the gripper, tool.
    fn body_points(&self, q: &[f64]) -> Vec<[f64; 3]> {
        let links = self.chain.fk_all(q);
        let elbow = links[3].translation.vector;
        let wrist = links[5].translation.vector;
        let tool = (links[6] * self.chain.last_from_tool).translation.vector;
        [
            elbow,
            (elbow + wrist) / 2.0,
            wrist,
            (wrist + tool) / 2.0,
            tool,
        ]
        .map(|p| [p.x, p.y, p.z])
        .to_vec()
    }
}
