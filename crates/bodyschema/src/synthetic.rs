//! Synthetic robots for the experiments: trees of `mantis_math::ChainJoint`s between body
//! parts (each part is a marker frame), seen by a camera with Gaussian noise, dropouts,
//! occlusions and outliers, and the faults of sec. 3.4 (blocked joint, tool change, bent link).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use mantis_math::{ChainJoint, JointKind, KinematicChain};

use crate::error::SchemaError;
use crate::model::{BodySchema, LocalModel};
use crate::sample::Sample;

/// One connection of the robot's tree: `parent_from_child = parent_from_joint · motion(q) ·
/// joint_from_child`, with `q` the action `action` (or 0 for a rigid connection).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotJoint {
    pub parent: usize,
    pub child: usize,
    pub action: Option<usize>,
    pub joint: ChainJoint,
    /// The child's marker in the joint frame.
    pub joint_from_child: Isometry3<f64>,
}

/// A robot made of body parts (markers) connected by joints in a tree rooted at part 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyntheticRobot {
    pub name: String,
    pub n_parts: usize,
    pub n_actions: usize,
    /// Ordered parents first.
    pub joints: Vec<RobotJoint>,
    /// Where the camera sees the root part.
    pub camera_from_root: Isometry3<f64>,
    /// Range babbling draws each action from (rad).
    pub action_limits: Vec<[f64; 2]>,
    /// Actions the robot ignores (a blocked joint stays at the given angle).
    pub blocked: Vec<Option<f64>>,
}

/// How the camera sees the parts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraNoise {
    /// Per-axis standard deviations.
    pub sigma_pos_m: f64,
    pub sigma_orient_rad: f64,
    /// Probability that a part's marker is seen in a sample.
    pub visibility: f64,
    /// Parts never seen.
    pub occluded: Vec<usize>,
    /// Probability that a seen part's pose is replaced by a uniformly random one.
    pub outlier_fraction: f64,
}

impl CameraNoise {
    pub fn noise_free() -> Self {
        Self {
            sigma_pos_m: 0.0,
            sigma_orient_rad: 0.0,
            visibility: 1.0,
            occluded: Vec::new(),
            outlier_fraction: 0.0,
        }
    }

    pub fn gaussian(sigma_pos_m: f64, sigma_orient_rad: f64) -> Self {
        Self {
            sigma_pos_m,
            sigma_orient_rad,
            ..Self::noise_free()
        }
    }
}

/// A change of the robot's body (sec. 3.4.2-3.4.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Fault {
    /// The joint driven by `action` no longer moves and stays at `at_rad`.
    BlockedJoint { action: usize, at_rad: f64 },
    /// The marker of `part` moves to `part_from_new` (a different tool in the gripper); the
    /// parts attached to it keep their places.
    ToolChange {
        part: usize,
        part_from_new: Isometry3<f64>,
    },
    /// The link ending in `part`'s joint is bent by `angle_rad` in its middle, about an axis
    /// perpendicular to the link.
    BentLink { part: usize, angle_rad: f64 },
}

fn revolute(name: &str, parent_from_joint: Isometry3<f64>, axis: Vector3<f64>) -> ChainJoint {
    ChainJoint {
        name: name.into(),
        kind: JointKind::Revolute,
        parent_from_joint,
        axis: nalgebra::Unit::new_normalize(axis),
        limits: None,
        child_link: format!("{name}_link"),
    }
}

fn rigid(name: &str, parent_from_joint: Isometry3<f64>) -> ChainJoint {
    revolute(name, parent_from_joint, Vector3::z())
}

fn xyz(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

fn xyz_rpy(t: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// A camera two metres in front of the robot, looking at it.
fn default_camera() -> Isometry3<f64> {
    xyz_rpy([0.3, -0.2, 2.0], [std::f64::consts::PI, 0.2, 0.4])
}

impl SyntheticRobot {
    /// A serial chain with one marker per link: part 0 is the chain's root frame, part `i`
    /// the child link of joint `i − 1`, with its marker at `link_from_marker[i]` (part 0's at
    /// `link_from_marker[0]` in the root frame). Joint `i` is driven by action `i`.
    pub fn from_chain(chain: &KinematicChain, link_from_marker: &[Isometry3<f64>]) -> Self {
        let n = chain.len();
        let marker = |i: usize| {
            link_from_marker
                .get(i)
                .copied()
                .unwrap_or_else(Isometry3::identity)
        };
        let joints = chain
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let mut joint = j.clone();
                joint.parent_from_joint = marker(i).inverse() * j.parent_from_joint;
                RobotJoint {
                    parent: i,
                    child: i + 1,
                    action: Some(i),
                    joint,
                    joint_from_child: marker(i + 1),
                }
            })
            .collect();
        let limits = chain
            .joints
            .iter()
            .map(|j| {
                j.limits
                    .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI])
            })
            .collect();
        Self {
            name: chain.name.clone(),
            n_parts: n + 1,
            n_actions: n,
            joints,
            camera_from_root: default_camera() * chain.base_from_root * marker(0),
            action_limits: limits,
            blocked: vec![None; n],
        }
    }

    /// The 2-DOF arm of Fig. 3.3: trunk x1, shoulder x2 (rigid), upper arm x3 (q1), lower arm
    /// x4 (q2), gripper x5 (rigid); about 0.8 m long.
    pub fn two_dof() -> Self {
        let joints = vec![
            RobotJoint {
                parent: 0,
                child: 1,
                action: None,
                joint: rigid("trunk_shoulder", xyz(0.0, 0.05, 0.25)),
                joint_from_child: Isometry3::identity(),
            },
            RobotJoint {
                parent: 1,
                child: 2,
                action: Some(0),
                joint: revolute("shoulder", xyz(0.0, 0.0, 0.05), Vector3::z()),
                joint_from_child: xyz_rpy([0.15, 0.02, 0.0], [0.3, 0.0, 0.0]),
            },
            RobotJoint {
                parent: 2,
                child: 3,
                action: Some(1),
                joint: revolute("elbow", xyz(0.15, -0.02, 0.0), Vector3::y()),
                joint_from_child: xyz_rpy([0.2, 0.0, 0.03], [0.0, 0.0, 0.2]),
            },
            RobotJoint {
                parent: 3,
                child: 4,
                action: None,
                joint: rigid("wrist", xyz(0.15, 0.0, 0.0)),
                joint_from_child: xyz_rpy([0.0, 0.03, 0.0], [0.0, 0.4, 0.0]),
            },
        ];
        Self {
            name: "two_dof".into(),
            n_parts: 5,
            n_actions: 2,
            joints,
            camera_from_root: default_camera(),
            action_limits: vec![[-2.5, 2.5], [-2.0, 2.0]],
            blocked: vec![None; 2],
        }
    }

    /// The simulated 7-DOF arm of sec. 3.4.1 with 10 parts: x1-x2 rigid, the chain x2 … x8
    /// on q1 … q6, two fingers x9, x10 on the gripper action q7; 1.3 m from x1 to x8.
    pub fn seven_dof() -> Self {
        let z = Vector3::z();
        let y = Vector3::y();
        let links: [(f64, Vector3<f64>); 6] = [
            (0.10, z),
            (0.30, y),
            (0.30, y),
            (0.20, z),
            (0.20, y),
            (0.10, z),
        ];
        let mut joints = vec![RobotJoint {
            parent: 0,
            child: 1,
            action: None,
            joint: rigid("base_torso", xyz(0.0, 0.0, 0.10)),
            joint_from_child: Isometry3::identity(),
        }];
        for (i, (len, axis)) in links.iter().enumerate() {
            joints.push(RobotJoint {
                parent: i + 1,
                child: i + 2,
                action: Some(i),
                joint: revolute(&format!("q{}", i + 1), xyz(0.0, 0.0, *len), *axis),
                // Markers sit off the joint axis, so every joint moves some marker position.
                joint_from_child: xyz_rpy([0.03, 0.02, 0.0], [0.1 * i as f64, 0.0, 0.2]),
            });
        }
        for (finger, side) in [(8usize, 1.0f64), (9, -1.0)] {
            joints.push(RobotJoint {
                parent: 7,
                child: finger,
                action: Some(6),
                joint: revolute(
                    if side > 0.0 {
                        "finger_left"
                    } else {
                        "finger_right"
                    },
                    xyz(0.0, 0.04 * side, 0.05),
                    Vector3::x() * side,
                ),
                joint_from_child: xyz(0.0, 0.0, 0.06),
            });
        }
        let mut action_limits = vec![[-2.0, 2.0]; 6];
        action_limits.push([0.0, 1.0]);
        Self {
            name: "seven_dof".into(),
            n_parts: 10,
            n_actions: 7,
            joints,
            camera_from_root: default_camera(),
            action_limits,
            blocked: vec![None; 7],
        }
    }

    /// A 4-DOF arm (sec. 3.4.4): base x1, x2 … x5 on q1 (yaw) and q2 … q4 (pitch); links
    /// 0.3, 0.3, 0.3, 0.2 m.
    pub fn four_dof() -> Self {
        let specs: [(f64, Vector3<f64>); 4] = [
            (0.10, Vector3::z()),
            (0.30, Vector3::y()),
            (0.30, Vector3::y()),
            (0.30, Vector3::y()),
        ];
        let mut joints = Vec::new();
        for (i, (len, axis)) in specs.iter().enumerate() {
            joints.push(RobotJoint {
                parent: i,
                child: i + 1,
                action: Some(i),
                joint: revolute(&format!("q{}", i + 1), xyz(0.0, 0.0, *len), *axis),
                joint_from_child: if i == 3 {
                    xyz(0.0, 0.0, 0.2)
                } else {
                    Isometry3::identity()
                },
            });
        }
        Self {
            name: "four_dof".into(),
            n_parts: 5,
            n_actions: 4,
            joints,
            camera_from_root: default_camera(),
            action_limits: vec![[-1.5, 1.5], [-1.2, 1.2], [-1.5, 1.5], [-1.5, 1.5]],
            blocked: vec![None; 4],
        }
    }

    /// The same robot after a fault.
    #[must_use]
    pub fn with_fault(&self, fault: &Fault) -> Self {
        let mut robot = self.clone();
        match *fault {
            Fault::BlockedJoint { action, at_rad } => {
                if let Some(b) = robot.blocked.get_mut(action) {
                    *b = Some(at_rad);
                }
            }
            Fault::ToolChange {
                part,
                part_from_new,
            } => {
                for j in &mut robot.joints {
                    if j.child == part {
                        j.joint_from_child *= part_from_new;
                    }
                    if j.parent == part {
                        j.joint.parent_from_joint =
                            part_from_new.inverse() * j.joint.parent_from_joint;
                    }
                }
            }
            Fault::BentLink { part, angle_rad } => {
                for j in &mut robot.joints {
                    if j.child == part {
                        let t = j.joint.parent_from_joint.translation.vector;
                        let axis = t
                            .cross(&Vector3::x())
                            .try_normalize(1e-9)
                            .unwrap_or_else(Vector3::y);
                        let half = Isometry3::from_parts(
                            Translation3::from(0.5 * t),
                            UnitQuaternion::identity(),
                        );
                        let bend = Isometry3::from_parts(
                            Translation3::identity(),
                            UnitQuaternion::from_axis_angle(
                                &nalgebra::Unit::new_normalize(axis),
                                angle_rad,
                            ),
                        );
                        let rest = Isometry3::from_parts(
                            Translation3::from(0.5 * t),
                            j.joint.parent_from_joint.rotation,
                        );
                        j.joint.parent_from_joint = half * bend * rest;
                    }
                }
            }
        }
        robot
    }

    /// The joint angle the robot actually takes for an action vector.
    fn effective(&self, action: &[f64], a: usize) -> f64 {
        // Missing entries (a short action vector) count as 0 rather than panicking.
        self.blocked
            .get(a)
            .copied()
            .flatten()
            .unwrap_or_else(|| action.get(a).copied().unwrap_or(0.0))
    }

    /// True `parent_from_child` of connection `j`.
    pub fn joint_pose(&self, j: &RobotJoint, action: &[f64]) -> Isometry3<f64> {
        let q = j.action.map_or(0.0, |a| self.effective(action, a));
        j.joint.parent_from_child(q) * j.joint_from_child
    }

    /// True `root_from_part` of every part (missing action entries count as 0).
    pub fn root_from_parts(&self, action: &[f64]) -> Vec<Isometry3<f64>> {
        let mut poses = vec![Isometry3::identity(); self.n_parts];
        for j in &self.joints {
            poses[j.child] = poses[j.parent] * self.joint_pose(j, action);
        }
        poses
    }

    /// A uniformly random action within the babbling ranges.
    pub fn random_action(&self, rng: &mut StdRng) -> Vec<f64> {
        self.action_limits
            .iter()
            .map(|&[lo, hi]| {
                if hi > lo {
                    rng.random_range(lo..hi)
                } else {
                    lo
                }
            })
            .collect()
    }

    /// What the camera reports of the robot at `action`.
    pub fn observe(&self, action: &[f64], camera: &CameraNoise, rng: &mut StdRng) -> Sample {
        let pos = Normal::new(0.0, camera.sigma_pos_m.max(0.0)).unwrap();
        let rot = Normal::new(0.0, camera.sigma_orient_rad.max(0.0)).unwrap();
        let observed = self
            .root_from_parts(action)
            .iter()
            .enumerate()
            .map(|(p, root_from_part)| {
                if camera.occluded.contains(&p) || rng.random::<f64>() >= camera.visibility {
                    return None;
                }
                if camera.outlier_fraction > 0.0 && rng.random::<f64>() < camera.outlier_fraction {
                    return Some(random_pose(rng, &self.camera_from_root));
                }
                let truth = self.camera_from_root * root_from_part;
                let dp = Vector3::new(pos.sample(rng), pos.sample(rng), pos.sample(rng));
                let dw = Vector3::new(rot.sample(rng), rot.sample(rng), rot.sample(rng));
                Some(Isometry3::from_parts(
                    Translation3::from(truth.translation.vector + dp),
                    UnitQuaternion::from_scaled_axis(dw) * truth.rotation,
                ))
            })
            .collect();
        Sample {
            action: action.to_vec(),
            observed,
        }
    }

    /// `n` babbling samples: random actions, observed.
    pub fn babble(&self, n: usize, camera: &CameraNoise, rng: &mut StdRng) -> Vec<Sample> {
        (0..n)
            .map(|_| {
                let a = self.random_action(rng);
                self.observe(&a, camera, rng)
            })
            .collect()
    }

    /// The actions on the path between two parts in the tree, sorted: what a correct local
    /// model between them depends on.
    pub fn actions_between(&self, a: usize, b: usize) -> Vec<usize> {
        let path_to_root = |mut p: usize| {
            let mut v = vec![p];
            while let Some(j) = self.joints.iter().find(|j| j.child == p) {
                p = j.parent;
                v.push(p);
            }
            v
        };
        let (pa, pb) = (path_to_root(a), path_to_root(b));
        let mut actions: Vec<usize> = Vec::new();
        for path in [&pa, &pb] {
            for &p in path {
                if pa.contains(&p) && pb.contains(&p) {
                    break;
                }
                if let Some(j) = self.joints.iter().find(|j| j.child == p)
                    && let Some(act) = j.action
                    && self.blocked[act].is_none()
                {
                    actions.push(act);
                }
            }
        }
        actions.sort_unstable();
        actions.dedup();
        actions
    }

    /// Whether `schema` has the right structure: every observed part in the tree, and every
    /// edge depending on exactly the actions between its two parts.
    pub fn structure_matches(&self, schema: &BodySchema, unobserved: &[usize]) -> bool {
        let expected: Vec<usize> = (0..self.n_parts)
            .filter(|p| !unobserved.contains(p))
            .collect();
        let mut actual = schema.parts();
        actual.sort_unstable();
        actual == expected
            && schema.edges().iter().all(|e| {
                let mut acts = e.actions().to_vec();
                acts.sort_unstable();
                acts == self.actions_between(e.parent(), e.child())
            })
    }

    /// The exact kinematics as an engineered body schema rooted at part 0 (one local model per
    /// connection); an error if the joints do not form such a tree.
    pub fn engineered_schema(&self) -> Result<BodySchema, SchemaError> {
        let edges = self
            .joints
            .iter()
            .map(|j| {
                let joint = j.joint.clone();
                let after = j.joint_from_child;
                let actions = j.action.map(|a| vec![a]).unwrap_or_default();
                LocalModel::engineered(j.parent, j.child, actions, move |q: &[f64]| {
                    joint.parent_from_child(q.first().copied().unwrap_or(0.0)) * after
                })
            })
            .collect();
        BodySchema::from_engineered(self.n_parts, self.n_actions, 0, edges)
    }
}

/// A pose uniformly random in orientation and in a 2 m cube around `centre`.
pub fn random_pose(rng: &mut StdRng, centre: &Isometry3<f64>) -> Isometry3<f64> {
    let normal = Normal::new(0.0, 1.0).unwrap();
    let q = nalgebra::Quaternion::new(
        normal.sample(rng),
        normal.sample(rng),
        normal.sample(rng),
        normal.sample(rng),
    );
    let rotation = UnitQuaternion::from_quaternion(q);
    let t = centre.translation.vector
        + Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
    Isometry3::from_parts(Translation3::from(t), rotation)
}
