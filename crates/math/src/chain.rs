//! Serial kinematic chains: forward kinematics of every link, the tool pose and the geometric
//! Jacobian, plus joint-limit helpers.
//!
//! Frames: `base` is the robot's `base_link`; `root` is where the chain is mounted
//! (`base_from_root`); each joint `i` sits at `parent_from_joint` in the frame of the link
//! before it (the root for the first joint) and moves the child link `child_link` about / along
//! its axis (expressed in the joint frame, which is also the child link frame at `q = 0`); the
//! tool frame is `last_from_tool` in the last link's frame.

use nalgebra::{Isometry3, Matrix6xX, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How a joint moves its child link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation about the axis, radians.
    Revolute,
    /// Translation along the axis, metres.
    Prismatic,
}

/// One actuated joint of a chain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainJoint {
    pub name: String,
    pub kind: JointKind,
    /// Pose of the joint frame in the previous link's frame at `q = 0`.
    pub parent_from_joint: Isometry3<f64>,
    /// Axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// `[lower, upper]` in radians or metres; `None` for a continuous joint.
    pub limits: Option<[f64; 2]>,
    /// Name of the link this joint moves.
    pub child_link: String,
}

impl ChainJoint {
    /// `joint_from_child` at joint position `q`.
    pub fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
        }
    }

    /// `parent_from_child` at joint position `q`.
    pub fn parent_from_child(&self, q: f64) -> Isometry3<f64> {
        self.parent_from_joint * self.motion(q)
    }
}

#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum ChainError {
    #[error("chain `{chain}` has {expected} joints but {got} joint values were given")]
    DimensionMismatch {
        chain: String,
        expected: usize,
        got: usize,
    },
    #[error("joint value {index} (`{joint}`) is not finite: {value}")]
    NonFinite {
        index: usize,
        joint: String,
        value: f64,
    },
}

/// A serial chain from a mount on the robot base to a tool frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KinematicChain {
    /// A label for messages, e.g. `pr2_r_arm`.
    pub name: String,
    /// Mount of the chain in the robot's `base_link` frame.
    pub base_from_root: Isometry3<f64>,
    pub joints: Vec<ChainJoint>,
    /// Tool frame in the frame of the last link.
    pub last_from_tool: Isometry3<f64>,
}

impl KinematicChain {
    /// Number of joints.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    pub fn link_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.child_link.as_str()).collect()
    }

    /// Checks the length and finiteness of a joint vector.
    pub fn check_q(&self, q: &[f64]) -> Result<(), ChainError> {
        if q.len() != self.joints.len() {
            return Err(ChainError::DimensionMismatch {
                chain: self.name.clone(),
                expected: self.joints.len(),
                got: q.len(),
            });
        }
        if let Some((index, value)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ChainError::NonFinite {
                index,
                joint: self.joints[index].name.clone(),
                value: *value,
            });
        }
        Ok(())
    }

    /// `base_from_tool` at `q`.
    pub fn fk(&self, q: &[f64]) -> Result<Isometry3<f64>, ChainError> {
        self.check_q(q)?;
        let mut base_from_link = self.base_from_root;
        for (joint, &qi) in self.joints.iter().zip(q) {
            base_from_link *= joint.parent_from_child(qi);
        }
        Ok(base_from_link * self.last_from_tool)
    }

    /// `base_from_link` of every joint's child link, in chain order.
    ///
    /// # Panics
    /// If `q.len() != self.len()`: that is a bug in the caller (use [`Self::check_q`] or
    /// [`Self::fk`] on untrusted input).
    pub fn fk_all(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        self.assert_len(q);
        let mut base_from_link = self.base_from_root;
        self.joints
            .iter()
            .zip(q)
            .map(|(joint, &qi)| {
                base_from_link *= joint.parent_from_child(qi);
                base_from_link
            })
            .collect()
    }

    /// Geometric Jacobian of the tool frame in the base frame: column `i` is the tool's
    /// twist per unit of joint `i`; rows 0-2 linear velocity (m/s), rows 3-5 angular (rad/s).
    ///
    /// # Panics
    /// If `q.len() != self.len()` (a bug in the caller).
    pub fn jacobian(&self, q: &[f64]) -> Matrix6xX<f64> {
        self.assert_len(q);
        let n = self.joints.len();
        let mut axes = Vec::with_capacity(n);
        let mut origins = Vec::with_capacity(n);
        let mut base_from_link = self.base_from_root;
        for (joint, &qi) in self.joints.iter().zip(q) {
            let base_from_joint = base_from_link * joint.parent_from_joint;
            axes.push(base_from_joint.rotation * joint.axis.into_inner());
            origins.push(base_from_joint.translation.vector);
            base_from_link = base_from_joint * joint.motion(qi);
        }
        let tool = (base_from_link * self.last_from_tool).translation.vector;
        let mut jac = Matrix6xX::zeros(n);
        for (i, joint) in self.joints.iter().enumerate() {
            let a = axes[i];
            match joint.kind {
                JointKind::Revolute => {
                    let lin = a.cross(&(tool - origins[i]));
                    jac.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
                    jac.fixed_view_mut::<3, 1>(3, i).copy_from(&a);
                }
                JointKind::Prismatic => {
                    jac.fixed_view_mut::<3, 1>(0, i).copy_from(&a);
                }
            }
        }
        jac
    }

    fn assert_len(&self, q: &[f64]) {
        assert_eq!(
            q.len(),
            self.joints.len(),
            "chain `{}` has {} joints, got {} values",
            self.name,
            self.joints.len(),
            q.len()
        );
    }

    /// Limits of every joint (`None` = continuous).
    pub fn limits(&self) -> Vec<Option<[f64; 2]>> {
        self.joints.iter().map(|j| j.limits).collect()
    }

    /// The middle of each joint's range; 0 for continuous joints.
    pub fn mid_range(&self) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| j.limits.map_or(0.0, |[lo, hi]| 0.5 * (lo + hi)))
            .collect()
    }

    /// Clamps every limited joint into its range, in place.
    pub fn clamp_to_limits(&self, q: &mut [f64]) {
        for (qi, joint) in q.iter_mut().zip(&self.joints) {
            if let Some([lo, hi]) = joint.limits {
                *qi = qi.clamp(lo, hi);
            }
        }
    }

    /// Whether every limited joint is within its range widened by `tolerance`.
    pub fn within_limits(&self, q: &[f64], tolerance: f64) -> bool {
        q.len() == self.joints.len()
            && q.iter().zip(&self.joints).all(|(qi, j)| match j.limits {
                Some([lo, hi]) => *qi >= lo - tolerance && *qi <= hi + tolerance,
                None => qi.is_finite(),
            })
    }

    /// A uniformly random configuration within the limits; continuous joints in `[-π, π)`.
    pub fn random_config<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| match j.limits {
                Some([lo, hi]) if hi > lo => rng.random_range(lo..hi),
                Some([lo, _]) => lo,
                None => rng.random_range(-PI..PI),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3::iso_from_xyz_rpy;

    fn planar_two_link() -> KinematicChain {
        let z = Vector3::z_axis();
        KinematicChain {
            name: "planar".into(),
            base_from_root: Isometry3::identity(),
            joints: vec![
                ChainJoint {
                    name: "j1".into(),
                    kind: JointKind::Revolute,
                    parent_from_joint: Isometry3::identity(),
                    axis: z,
                    limits: None,
                    child_link: "l1".into(),
                },
                ChainJoint {
                    name: "j2".into(),
                    kind: JointKind::Revolute,
                    parent_from_joint: iso_from_xyz_rpy([1.0, 0.0, 0.0], [0.0; 3]),
                    axis: z,
                    limits: Some([-1.0, 1.0]),
                    child_link: "l2".into(),
                },
            ],
            last_from_tool: iso_from_xyz_rpy([0.5, 0.0, 0.0], [0.0; 3]),
        }
    }

    #[test]
    fn planar_fk_matches_closed_form() {
        let chain = planar_two_link();
        let (a, b) = (0.4, -0.9);
        let tool = chain.fk(&[a, b]).unwrap();
        let x = a.cos() + 0.5 * (a + b).cos();
        let y = a.sin() + 0.5 * (a + b).sin();
        assert!((tool.translation.vector - Vector3::new(x, y, 0.0)).norm() < 1e-12);
        let all = chain.fk_all(&[a, b]);
        assert!((all[1].translation.vector - Vector3::new(a.cos(), a.sin(), 0.0)).norm() < 1e-12);
    }

    #[test]
    fn errors_on_bad_input() {
        let chain = planar_two_link();
        assert!(matches!(
            chain.fk(&[0.0]),
            Err(ChainError::DimensionMismatch {
                expected: 2,
                got: 1,
                ..
            })
        ));
        assert!(matches!(
            chain.fk(&[0.0, f64::NAN]),
            Err(ChainError::NonFinite { index: 1, .. })
        ));
    }

    #[test]
    fn limit_helpers() {
        let chain = planar_two_link();
        let mut q = vec![5.0, 3.0];
        chain.clamp_to_limits(&mut q);
        assert_eq!(q, vec![5.0, 1.0]);
        assert!(chain.within_limits(&q, 0.0));
        assert!(!chain.within_limits(&[0.0, 1.1], 0.05));
        assert_eq!(chain.mid_range(), vec![0.0, 0.0]);
    }
}
