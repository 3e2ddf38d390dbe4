//! A robot without physics: the arms' chains of `mantis_math::robots`, joints that move
//! toward their targets at their speed limits on a simulated clock, parallel grippers as two
//! finger joints, and a base that integrates its velocity. No scene, no contacts, no
//! sensors but the grippers, and no hard stops: joints go where they are sent, and keeping
//! them inside their limits is [`crate::JointLimits`]'s job, as for any backend. It answers
//! every capability at once, so the engine's sessions can be tested in plain Rust, quickly
//! and deterministically.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use mantis_math::{JointKind, KinematicChain};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::capabilities::{
    CartesianArm, Faults, Gripper, JointArm, MobileBase, Sensors, Simulation, StateReader,
};
use crate::definitions::{self, ROBOTS};
use crate::vocabulary::{
    BaseKind, BasePose, ControllerReport, EndEffectorInfo, Fault, GripperState, IkReport, Image,
    ImageKind, JointController, JointInfo, MarkerNoise, MarkerObservation, Pose, RobotDescription,
    RobotState, SensorInfo, SensorKind, SimFailure, TactileArray, Wrench,
};
use crate::{Pending, RobotError};

/// The kinematic robot's step, seconds: the simulator's own default.
pub const KINEMATIC_TIMESTEP_S: f64 = 0.002;
/// How fast a revolute joint whose table gives no speed limit moves, rad/s.
const DEFAULT_REVOLUTE_SPEED_RAD_S: f64 = 1.0;
/// How fast a prismatic joint whose table gives no speed limit moves (fingers), m/s.
const DEFAULT_PRISMATIC_SPEED_M_S: f64 = 0.1;
/// The name of the empty world the kinematic robot stands in.
pub const EMPTY_SCENE: &str = "empty";

/// A robot of Mantis (`pr2`, `cody`, `zora`) as kinematics only. Cheap to clone; clones share
/// one robot. Commands are executed when they are sent, so every [`Pending`] it returns is
/// already answered.
#[derive(Clone)]
pub struct KinematicRobot {
    model: Arc<Mutex<Model>>,
    description: Arc<RobotDescription>,
}

impl std::fmt::Debug for KinematicRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KinematicRobot")
            .field("robot", &self.description.robot)
            .finish_non_exhaustive()
    }
}

struct Arm {
    name: String,
    /// The robot's own chain, which inverse kinematics uses; faults do not change it.
    chain: KinematicChain,
    /// The body as it is, faults included, which the state reports.
    body: KinematicChain,
    /// For each chain joint: its index in the description's joints.
    slots: Vec<usize>,
    /// Finger joints (indices into the description's joints); empty without a gripper.
    fingers: Vec<usize>,
    max_opening_m: f64,
}

struct Model {
    timestep_s: f64,
    sim_time_s: f64,
    /// Time asked for but not yet stepped (less than one step).
    carry_s: f64,
    base_height_m: f64,
    base_kind: BaseKind,
    /// Indices of `base_x`, `base_y`, `base_yaw` in the joints.
    base_slots: [usize; 3],
    /// Base-frame velocity command: vx, vy, wz.
    base_cmd: [f64; 3],
    names: Vec<String>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// Position-servo targets; NaN for joints without a servo (the base's).
    targets: Vec<f64>,
    speed: Vec<f64>,
    blocked: Vec<bool>,
    q_initial: Vec<f64>,
    arms: Vec<Arm>,
    diverged: Option<RobotError>,
    raise_on_step: bool,
    /// After an injected `SimFailure::ThreadDeath`: every command answers `Stopped`.
    dead: bool,
}

impl KinematicRobot {
    /// `robot` standing at the origin of an empty world, every joint at zero (inside its
    /// limits), servos holding.
    pub fn new(robot: &str) -> Result<KinematicRobot, RobotError> {
        KinematicRobot::with_timestep(robot, KINEMATIC_TIMESTEP_S)
    }

    /// Like [`KinematicRobot::new`] with another step, seconds (in (0, 0.01]).
    pub fn with_timestep(robot: &str, timestep_s: f64) -> Result<KinematicRobot, RobotError> {
        if !(timestep_s.is_finite() && timestep_s > 0.0 && timestep_s <= 0.01) {
            return Err(RobotError::invalid(
                "timestep",
                format!("{timestep_s} s (must be in (0, 0.01])"),
            ));
        }
        let (Some(definition), Some(chains)) = (
            definitions::definition(robot),
            mantis_math::robots::arms(robot),
        ) else {
            return Err(RobotError::UnknownRobot {
                name: robot.to_string(),
                valid: ROBOTS.iter().map(ToString::to_string).collect(),
            });
        };
        let mut joints: Vec<JointInfo> = ["base_x", "base_y", "base_yaw"]
            .iter()
            .map(|name| JointInfo {
                name: (*name).to_string(),
                kind: if *name == "base_yaw" {
                    JointKind::Revolute
                } else {
                    JointKind::Prismatic
                },
                group: "base".into(),
                limits: None,
                max_velocity: None,
                max_effort: None,
            })
            .collect();
        let mut links = vec!["base_link".to_string()];
        let mut arms = Vec::new();
        let mut end_effectors = Vec::new();
        let mut sensors = Vec::new();
        for (arm_name, chain) in chains {
            let arm_def = definition.arm(arm_name);
            let mut slots = Vec::new();
            for j in &chain.joints {
                let slot = if let Some(slot) = joints.iter().position(|k| k.name == j.name) {
                    slot
                } else {
                    joints.push(JointInfo {
                        name: j.name.clone(),
                        kind: j.kind,
                        // PR2's torso lift is in both arms' chains but belongs to neither.
                        group: if j.name == "torso_lift_joint" {
                            definitions::joint_group(&j.name)
                        } else {
                            arm_name.to_string()
                        },
                        limits: j.limits,
                        max_velocity: definitions::max_joint_velocity(robot, &j.name),
                        max_effort: None,
                    });
                    links.push(j.child_link.clone());
                    joints.len() - 1
                };
                slots.push(slot);
            }
            let max_opening_m = arm_def.and_then(|a| a.gripper_max_opening_m);
            let mut fingers = Vec::new();
            if let Some(max_m) = max_opening_m {
                let group = definitions::gripper_group(arm_name);
                for name in definitions::finger_joints(&group) {
                    joints.push(JointInfo {
                        name,
                        kind: JointKind::Prismatic,
                        group: group.clone(),
                        limits: Some([0.0, max_m / 2.0]),
                        max_velocity: None,
                        max_effort: None,
                    });
                    fingers.push(joints.len() - 1);
                }
                sensors.push(SensorInfo {
                    name: arm_name.to_string(),
                    kind: SensorKind::Gripper,
                    shape: vec![3],
                    units: "m, m/s, N (opening, opening rate, grip force)".into(),
                });
            }
            end_effectors.push(EndEffectorInfo {
                arm: arm_name.to_string(),
                tool: arm_def.map_or("stub", |a| a.tool).to_string(),
                chain_joints: chain
                    .joint_names()
                    .iter()
                    .map(ToString::to_string)
                    .collect(),
                ready_q: arm_def.map(|a| a.ready_q.to_vec()).unwrap_or_default(),
            });
            arms.push(Arm {
                name: arm_name.to_string(),
                body: chain.clone(),
                chain,
                slots,
                fingers,
                max_opening_m: max_opening_m.unwrap_or(0.0),
            });
        }
        let description = RobotDescription {
            robot: robot.to_string(),
            scene: EMPTY_SCENE.to_string(),
            base: definition.base,
            joints,
            links,
            end_effectors,
            sensors,
            objects: Vec::new(),
            geoms: Vec::new(),
            markers: Vec::new(),
            timestep_s,
        };
        let n = description.joints.len();
        let q_initial: Vec<f64> = description
            .joints
            .iter()
            .map(|j| j.limits.map_or(0.0, |[lo, hi]| 0.0_f64.clamp(lo, hi)))
            .collect();
        let targets = description
            .joints
            .iter()
            .zip(&q_initial)
            .map(|(j, q)| if j.group == "base" { f64::NAN } else { *q })
            .collect();
        let speed = description
            .joints
            .iter()
            .map(|j| {
                j.max_velocity.unwrap_or(match j.kind {
                    JointKind::Revolute => DEFAULT_REVOLUTE_SPEED_RAD_S,
                    JointKind::Prismatic => DEFAULT_PRISMATIC_SPEED_M_S,
                })
            })
            .collect();
        let model = Model {
            timestep_s,
            sim_time_s: 0.0,
            carry_s: 0.0,
            base_height_m: if robot == "pr2" {
                mantis_math::robots::PR2_BASE_LINK_HEIGHT_M
            } else {
                0.0
            },
            base_kind: definition.base,
            base_slots: [0, 1, 2],
            base_cmd: [0.0; 3],
            names: description.joints.iter().map(|j| j.name.clone()).collect(),
            q: q_initial.clone(),
            qd: vec![0.0; n],
            targets,
            speed,
            blocked: vec![false; n],
            q_initial,
            arms,
            diverged: None,
            raise_on_step: false,
            dead: false,
        };
        Ok(KinematicRobot {
            model: Arc::new(Mutex::new(model)),
            description: Arc::new(description),
        })
    }

    fn model(&self) -> MutexGuard<'_, Model> {
        // Every command leaves the model consistent before anything can panic, so a panic
        // elsewhere (a controller's) does not make it unusable.
        self.model.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Runs `f` on the model unless the robot has been killed by a fault.
    fn run<T>(&self, f: impl FnOnce(&mut Model) -> Result<T, RobotError>) -> Pending<T> {
        let mut model = self.model();
        if model.dead {
            return Pending::ready(Err(RobotError::Stopped));
        }
        Pending::ready(f(&mut model))
    }
}

fn not_finite(what: impl Into<String>, value: impl std::fmt::Debug) -> RobotError {
    RobotError::invalid(what, format!("{value:?} is not finite"))
}

impl Model {
    fn servoed(&self, slot: usize) -> bool {
        !self.base_slots.contains(&slot)
    }

    fn slot(&self, name: &str) -> Result<usize, RobotError> {
        self.names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| RobotError::UnknownJoint {
                name: name.to_string(),
                valid: self.names.clone(),
            })
    }

    fn servo_slot(&self, name: &str) -> Result<usize, RobotError> {
        match self.names.iter().position(|n| n == name) {
            Some(slot) if self.servoed(slot) => Ok(slot),
            _ => Err(RobotError::UnknownJoint {
                name: name.to_string(),
                valid: (0..self.names.len())
                    .filter(|s| self.servoed(*s))
                    .map(|s| self.names[s].clone())
                    .collect(),
            }),
        }
    }

    fn arm(&self, arm: &str) -> Result<usize, RobotError> {
        self.arms
            .iter()
            .position(|a| a.name == arm)
            .ok_or_else(|| RobotError::UnknownSensor {
                name: arm.to_string(),
                valid: self.arms.iter().map(|a| a.name.clone()).collect(),
            })
    }

    fn gripper_arm(&self, arm: &str) -> Result<usize, RobotError> {
        match self.arms.iter().position(|a| a.name == arm) {
            Some(i) if !self.arms[i].fingers.is_empty() => Ok(i),
            _ => Err(RobotError::UnknownSensor {
                name: arm.to_string(),
                valid: self
                    .arms
                    .iter()
                    .filter(|a| !a.fingers.is_empty())
                    .map(|a| a.name.clone())
                    .collect(),
            }),
        }
    }

    fn base_pose(&self) -> BasePose {
        let [x, y, yaw] = self.base_slots;
        BasePose {
            x_m: self.q[x],
            y_m: self.q[y],
            yaw_rad: self.q[yaw],
        }
    }

    fn world_from_base(&self) -> Isometry3<f64> {
        let b = self.base_pose();
        Isometry3::from_parts(
            Translation3::new(b.x_m, b.y_m, self.base_height_m),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), b.yaw_rad),
        )
    }

    fn arm_q(&self, arm: &Arm) -> Vec<f64> {
        arm.slots.iter().map(|&s| self.q[s]).collect()
    }

    fn state(&self) -> RobotState {
        let world_from_base = self.world_from_base();
        let mut links = vec![(
            "base_link".to_string(),
            Pose::from_isometry(&world_from_base),
        )];
        let mut world_from_ee = Vec::new();
        for arm in &self.arms {
            let q = self.arm_q(arm);
            for (joint, base_from_link) in arm.body.joints.iter().zip(arm.body.fk_all(&q)) {
                if !links.iter().any(|(l, _)| *l == joint.child_link) {
                    links.push((
                        joint.child_link.clone(),
                        Pose::from_isometry(&(world_from_base * base_from_link)),
                    ));
                }
            }
            // Not finite only after a NaN fault; the state still answers, as a simulator's does.
            let base_from_tool = arm.body.fk(&q).unwrap_or_else(|_| Isometry3::identity());
            world_from_ee.push((
                arm.name.clone(),
                Pose::from_isometry(&(world_from_base * base_from_tool)),
            ));
        }
        RobotState {
            sim_time_s: self.sim_time_s,
            q: self.q.clone(),
            qd: self.qd.clone(),
            effort: vec![0.0; self.q.len()],
            base: self.base_pose(),
            world_from_bodies: links.clone(),
            world_from_links: links,
            world_from_ee,
            objects: Vec::new(),
        }
    }

    /// Refuses to go on after a divergence or an injected exception.
    fn check_running(&mut self) -> Result<(), RobotError> {
        if let Some(e) = &self.diverged {
            return Err(e.clone());
        }
        if std::mem::take(&mut self.raise_on_step) {
            return Err(RobotError::Python {
                message: "RuntimeError: injected fault: simulation_failure python_exception".into(),
                traceback: String::new(),
            });
        }
        Ok(())
    }

    fn check_divergence(&mut self) -> Result<(), RobotError> {
        let detail = if !self.q.iter().all(|v| v.is_finite()) {
            "joint positions are not finite"
        } else if !self.qd.iter().all(|v| v.is_finite()) {
            "joint velocities are not finite"
        } else {
            return Ok(());
        };
        let e = RobotError::Diverged {
            sim_time_s: self.sim_time_s,
            detail: detail.into(),
        };
        self.diverged = Some(e.clone());
        Err(e)
    }

    /// One step: every servoed joint moves toward its target at its speed limit, the base
    /// integrates its base-frame velocity.
    fn integrate(&mut self) {
        let dt = self.timestep_s;
        for s in 0..self.q.len() {
            let target = self.targets[s];
            if self.blocked[s] || !target.is_finite() {
                self.qd[s] = 0.0;
                continue;
            }
            let reach = self.speed[s] * dt;
            let dq = (target - self.q[s]).clamp(-reach, reach);
            self.q[s] += dq;
            self.qd[s] = dq / dt;
        }
        let [x, y, yaw] = self.base_slots;
        let [vx, vy, wz] = self.base_cmd;
        let (sin, cos) = self.q[yaw].sin_cos();
        let world = [cos * vx - sin * vy, sin * vx + cos * vy, wz];
        for (slot, v) in [x, y, yaw].into_iter().zip(world) {
            if !self.blocked[slot] {
                self.q[slot] += v * dt;
                self.qd[slot] = v;
            }
        }
        self.sim_time_s += dt;
    }

    fn step(&mut self, duration_s: f64) -> Result<RobotState, RobotError> {
        self.check_running()?;
        let total = self.carry_s + duration_s;
        let steps = (total / self.timestep_s + 1e-9).floor() as usize;
        self.carry_s = (total - steps as f64 * self.timestep_s).max(0.0);
        for _ in 0..steps {
            self.integrate();
        }
        self.check_divergence()?;
        Ok(self.state())
    }

    fn run_controller(
        &mut self,
        duration_s: f64,
        period_s: f64,
        controller: &mut dyn JointController,
    ) -> Result<ControllerReport, RobotError> {
        self.check_running()?;
        // A period shorter than a step would silently run slower than asked.
        if period_s < self.timestep_s * (1.0 - 1e-9) {
            return Err(RobotError::invalid(
                "controller period",
                format!(
                    "{period_s} s is shorter than the step {} s (use a smaller timestep)",
                    self.timestep_s
                ),
            ));
        }
        let steps_per_period = ((period_s / self.timestep_s).round() as usize).max(1);
        let periods =
            ((duration_s / (steps_per_period as f64 * self.timestep_s)) + 1e-9).floor() as usize;
        let mut targets = self.targets.clone();
        for _ in 0..periods {
            controller.update(self.sim_time_s, &self.q, &self.qd, &mut targets);
            for (s, t) in targets.iter().enumerate() {
                if self.servoed(s) && t.is_finite() {
                    self.targets[s] = *t;
                }
            }
            targets.clone_from(&self.targets);
            for _ in 0..steps_per_period {
                self.integrate();
            }
            self.check_divergence()?;
        }
        Ok(ControllerReport {
            periods,
            steps_per_period,
            state: self.state(),
        })
    }

    fn set_joint_targets(&mut self, targets: &[(String, f64)]) -> Result<(), RobotError> {
        let mut slots = Vec::with_capacity(targets.len());
        for (name, v) in targets {
            let slot = self.servo_slot(name)?;
            if !v.is_finite() {
                return Err(not_finite(format!("target of {name}"), v));
            }
            slots.push((slot, *v));
        }
        for (s, v) in slots {
            self.targets[s] = v;
        }
        Ok(())
    }

    fn hold_position(&mut self) {
        for s in 0..self.q.len() {
            if self.servoed(s) {
                self.targets[s] = self.q[s];
            }
        }
    }

    fn set_joint_positions(&mut self, q: &[(String, f64)]) -> Result<(), RobotError> {
        let mut slots = Vec::with_capacity(q.len());
        for (name, v) in q {
            let slot = self.slot(name)?;
            if !v.is_finite() {
                return Err(not_finite(format!("position of {name}"), v));
            }
            slots.push((slot, *v));
        }
        for (s, v) in slots {
            self.q[s] = v;
            self.qd[s] = 0.0;
            if self.servoed(s) {
                self.targets[s] = v;
            }
        }
        Ok(())
    }

    fn set_ee_target(&mut self, arm: &str, world_from_ee: &Pose) -> Result<IkReport, RobotError> {
        let a = self.arm(arm)?;
        let q_now = self.arm_q(&self.arms[a]);
        let report = crate::ik::solve_ee_target(
            &self.arms[a].chain,
            &self.world_from_base(),
            world_from_ee,
            &q_now,
        )?;
        for (&s, (_, q)) in self.arms[a].slots.iter().zip(&report.q_target) {
            self.targets[s] = *q;
        }
        Ok(report)
    }

    fn set_gripper(&mut self, arm: &str, opening_m: f64) -> Result<(), RobotError> {
        let a = self.gripper_arm(arm)?;
        if !opening_m.is_finite() {
            return Err(not_finite("gripper opening", opening_m));
        }
        let arm = &self.arms[a];
        let share = opening_m.clamp(0.0, arm.max_opening_m) / arm.fingers.len() as f64;
        for &f in &arm.fingers {
            self.targets[f] = share;
        }
        Ok(())
    }

    fn gripper_state(&self, arm: &str) -> Result<GripperState, RobotError> {
        let arm = &self.arms[self.gripper_arm(arm)?];
        Ok(GripperState {
            opening_m: arm.fingers.iter().map(|&f| self.q[f]).sum(),
            velocity_m_s: arm.fingers.iter().map(|&f| self.qd[f]).sum(),
            force_n: 0.0,
        })
    }

    fn set_base_velocity(&mut self, v: [f64; 3]) -> Result<(), RobotError> {
        if v.iter().any(|x| !x.is_finite()) {
            return Err(not_finite("base velocity", v));
        }
        self.base_cmd = v;
        if self.base_kind == BaseKind::DifferentialDrive {
            // A differential drive cannot move sideways.
            self.base_cmd[1] = 0.0;
        }
        Ok(())
    }

    fn set_base_pose(&mut self, p: BasePose) -> Result<(), RobotError> {
        if ![p.x_m, p.y_m, p.yaw_rad].iter().all(|v| v.is_finite()) {
            return Err(not_finite("base pose", p));
        }
        for (s, v) in self.base_slots.into_iter().zip([p.x_m, p.y_m, p.yaw_rad]) {
            self.q[s] = v;
            self.qd[s] = 0.0;
        }
        Ok(())
    }

    fn inject_fault(&mut self, fault: &Fault) -> Result<(), RobotError> {
        match fault {
            Fault::BlockJoint { joint } => {
                let s = self.slot(joint)?;
                self.blocked[s] = true;
                self.qd[s] = 0.0;
            }
            Fault::BendLink { joint, angle_rad } => {
                self.slot(joint)?;
                if !angle_rad.is_finite() {
                    return Err(not_finite("bend angle", angle_rad));
                }
                let mut bent = false;
                for arm in &mut self.arms {
                    bent |= bend(&mut arm.body, joint, *angle_rad);
                }
                if !bent {
                    return Err(RobotError::invalid(
                        "bend fault",
                        format!("`{joint}` is not a joint of an arm"),
                    ));
                }
            }
            Fault::SwapTool { arm, length_m } => {
                let a = self.arm(arm)?;
                if !length_m.is_finite() {
                    return Err(not_finite("tool length", length_m));
                }
                // The tool frame's x axis is the approach direction for every robot.
                let tool = &mut self.arms[a].body.last_from_tool;
                let x = tool.rotation * Vector3::x();
                tool.translation.vector += *length_m * x;
            }
            Fault::SimulationFailure { failure } => match failure {
                SimFailure::PythonException => self.raise_on_step = true,
                SimFailure::NanState => self.q.fill(f64::NAN),
                SimFailure::ThreadDeath => self.dead = true,
            },
        }
        Ok(())
    }

    fn clear_faults(&mut self) {
        for arm in &mut self.arms {
            arm.body = arm.chain.clone();
        }
        self.blocked.fill(false);
        self.raise_on_step = false;
    }

    fn reset(&mut self) -> RobotState {
        self.clear_faults();
        self.q.clone_from(&self.q_initial);
        self.qd.fill(0.0);
        for s in 0..self.q.len() {
            if self.servoed(s) {
                self.targets[s] = self.q_initial[s];
            }
        }
        self.base_cmd = [0.0; 3];
        self.sim_time_s = 0.0;
        self.carry_s = 0.0;
        self.diverged = None;
        self.state()
    }
}

/// Rotates what follows `joint` on `chain` by `angle_rad` about an axis perpendicular to
/// the link after it, pivoting at the joint (the simulator's `BendLink`). False if the
/// chain does not hold the joint.
fn bend(chain: &mut KinematicChain, joint: &str, angle_rad: f64) -> bool {
    let Some(i) = chain.joint_index(joint) else {
        return false;
    };
    let axis_j = chain.joints[i].axis.into_inner();
    let next = match chain.joints.get_mut(i + 1) {
        Some(next) => &mut next.parent_from_joint,
        None => &mut chain.last_from_tool,
    };
    let link = next.translation.vector;
    let mut axis = link.cross(&axis_j);
    if link.norm() < 1e-6 || axis.norm() < 1e-6 * link.norm().max(1.0) {
        // Coincident joints: bend about an axis perpendicular to the joint axis.
        let e = if axis_j.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        axis = axis_j.cross(&e);
    }
    let r = UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), angle_rad);
    *next = Isometry3::from_parts(Translation3::from(r * link), r * next.rotation);
    true
}

impl StateReader for KinematicRobot {
    fn description(&self) -> &RobotDescription {
        &self.description
    }
    fn state(&self) -> Pending<RobotState> {
        self.run(|m| Ok(m.state()))
    }
}

impl JointArm for KinematicRobot {
    fn set_joint_targets(&self, targets: Vec<(String, f64)>) -> Pending<()> {
        self.run(|m| m.set_joint_targets(&targets))
    }
    fn hold_position(&self) -> Pending<()> {
        self.run(|m| {
            m.hold_position();
            Ok(())
        })
    }
    /// Checked like the simulation's, with no effect: joints here move at their speed
    /// limits exactly, with nothing to give way to.
    fn set_stiffness(&self, arm: &str, scale: f64) -> Pending<()> {
        self.run(|m| {
            m.arm(arm)?;
            if scale.is_finite() && scale > 0.0 && scale <= 1.0 {
                Ok(())
            } else {
                Err(RobotError::invalid(
                    "stiffness scale",
                    format!("{scale} (must be in (0, 1]: 1 is the arm as built)"),
                ))
            }
        })
    }
    fn run_controller(
        &self,
        duration_s: f64,
        period_s: f64,
        mut controller: Box<dyn JointController>,
    ) -> Pending<ControllerReport> {
        if !duration_s.is_finite() || duration_s < 0.0 {
            return Pending::ready(Err(RobotError::invalid(
                "controller duration",
                format!("{duration_s} s (must be finite and >= 0)"),
            )));
        }
        if !period_s.is_finite() || period_s <= 0.0 {
            return Pending::ready(Err(RobotError::invalid(
                "controller period",
                format!("{period_s} s (must be finite and > 0)"),
            )));
        }
        self.run(|m| m.run_controller(duration_s, period_s, controller.as_mut()))
    }
}

impl CartesianArm for KinematicRobot {
    fn set_ee_target(&self, arm: &str, world_from_ee: Pose) -> Pending<IkReport> {
        self.run(|m| m.set_ee_target(arm, &world_from_ee))
    }
}

impl Gripper for KinematicRobot {
    fn set_gripper(&self, arm: &str, opening_m: f64) -> Pending<()> {
        self.run(|m| m.set_gripper(arm, opening_m))
    }
    fn gripper_state(&self, arm: &str) -> Pending<GripperState> {
        self.run(|m| m.gripper_state(arm))
    }
}

impl MobileBase for KinematicRobot {
    fn set_base_velocity(&self, vx_m_s: f64, vy_m_s: f64, wz_rad_s: f64) -> Pending<()> {
        self.run(|m| m.set_base_velocity([vx_m_s, vy_m_s, wz_rad_s]))
    }
}

fn no_sensor<T>(name: &str) -> Pending<T> {
    Pending::ready(Err(RobotError::UnknownSensor {
        name: name.to_string(),
        valid: Vec::new(),
    }))
}

/// Only the grippers sense (through [`Gripper::gripper_state`]): cameras, force-torque
/// sensors and accelerometers are unknown names, and there are no tactile arrays.
impl Sensors for KinematicRobot {
    fn render(&self, camera: &str, _kind: ImageKind) -> Pending<Image> {
        no_sensor(camera)
    }
    fn markers(&self, camera: &str, _noise: MarkerNoise) -> Pending<Vec<MarkerObservation>> {
        no_sensor(camera)
    }
    fn wrench(&self, sensor: &str) -> Pending<Wrench> {
        no_sensor(sensor)
    }
    fn tactile(&self) -> Pending<Vec<TactileArray>> {
        self.run(|_| Ok(Vec::new()))
    }
    fn accelerometer(&self, sensor: &str) -> Pending<[f64; 3]> {
        no_sensor(sensor)
    }
}

/// The simulator's faults, on the kinematics: a blocked joint stops moving, a bent link and
/// a swapped tool change the body the state reports but not the chain inverse kinematics
/// uses, and a simulation failure breaks the robot as it breaks a simulator (an exception at
/// the next step, a NaN state, every later command answering `Stopped`).
impl Faults for KinematicRobot {
    fn inject_fault(&self, fault: Fault) -> Pending<()> {
        self.run(|m| m.inject_fault(&fault))
    }
    fn clear_faults(&self) -> Pending<()> {
        self.run(|m| {
            m.clear_faults();
            Ok(())
        })
    }
}

impl Simulation for KinematicRobot {
    fn step(&self, duration_s: f64) -> Pending<RobotState> {
        if !duration_s.is_finite() || duration_s < 0.0 {
            return Pending::ready(Err(RobotError::invalid(
                "step duration",
                format!("{duration_s} s (must be finite and >= 0)"),
            )));
        }
        self.run(|m| m.step(duration_s))
    }
    /// The kinematic robot draws no random numbers, so the seed changes nothing.
    fn reset(&self, _seed: u64) -> Pending<RobotState> {
        self.run(|m| Ok(m.reset()))
    }
    fn set_joint_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        self.run(|m| m.set_joint_positions(&q))
    }
    fn set_base_pose(&self, pose: BasePose) -> Pending<()> {
        self.run(|m| m.set_base_pose(pose))
    }
    /// There is no scene: every object name is unknown.
    fn set_object_positions(&self, q: Vec<(String, f64)>) -> Pending<()> {
        self.run(|_| match q.first() {
            Some((name, _)) => Err(RobotError::UnknownObject {
                name: name.clone(),
                valid: Vec::new(),
            }),
            None => Ok(()),
        })
    }
    /// There is no scene: every body name is unknown.
    fn set_body_pose(&self, body: &str, _world_from_body: Pose) -> Pending<()> {
        let name = body.to_owned();
        self.run(move |_| {
            Err(RobotError::UnknownObject {
                name,
                valid: Vec::new(),
            })
        })
    }
}
