//! A seeded, human-like teacher: synthetic demonstrations of the tasks of [`crate::task`], so
//! that learning, reproduction and the metrics can be exercised (and compared run to run)
//! without a motion-capture session. What the thesis's tracker delivers (sec. 8.1.1) is
//! what a [`Recording`] holds: the hand's position, the gripper (hand closure), the joint
//! angles of an anthropomorphic arm model, and the objects' positions, sampled at a fixed
//! rate with tracking noise.
//!
//! The teacher's arm has 7 joints (shoulder: flexion, abduction, rotation; elbow: flexion;
//! wrist: pronation, flexion, deviation; [`JOINT_NAMES`]), segment lengths
//! [`UPPER_ARM_M`], [`FOREARM_M`], [`HAND_M`], and its shoulder at
//! [`TeacherConfig::shoulder_m`], standing where the robot stands. At zero angles the arm
//! hangs straight down; flexion swings it forward (+x), abduction sideways (+y), the
//! rotations turn about the segment's own axis. The hand follows minimum-jerk segments
//! between via points (per demonstration a speed factor, per segment a little timing jitter
//! and a lateral wobble that vanishes at the via points); the joint angles come from damped
//! least-squares IK started from the previous frame's solution, with a null-space pull
//! toward a comfortable posture, so they are continuous. Out-of-reach targets (the far
//! corners of random pick-and-place layouts are ~0.7 m from the shoulder, the arm reaches
//! 0.65 m) leave the arm stretched toward them — a person would lean — while `hand_m`
//! records the hand's planned path: the tracked signal is the hand, the joints are the
//! model's estimate.
//!
//! # Column convention
//!
//! A recording is stored (CSV, data sets) and imported as a table with one row per frame and
//! the time stamps alongside. Columns, by name, in this order when written:
//!
//! * `hand.x`, `hand.y`, `hand.z` — hand position, metres, world frame (required);
//! * `gripper` — hand closure, 0 open … 1 closed (optional on import: 0);
//! * `q.<joint>` — one per joint angle, radians (optional; any names, in column order);
//! * `<object>.x`, `<object>.y`, `<object>.z` — per object, its position in metres
//!   (objects in order of first appearance; all three axes required).
//!
//! Any other column is an error, so that a typo does not silently drop a signal.

use nalgebra::{DMatrix, Matrix3, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Result, TeachError, non_negative, positive};
use crate::reproduce::dls_pseudo_inverse;
use crate::task::{Layout, MARKERS, TaskKind, uniform};

pub const UPPER_ARM_M: f64 = 0.30;
pub const FOREARM_M: f64 = 0.27;
pub const HAND_M: f64 = 0.08;

/// The teacher arm's joints, in chain order.
pub const JOINT_NAMES: [&str; 7] = [
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
    "wrist_pronation",
    "wrist_flexion",
    "wrist_deviation",
];

/// Human joint ranges (rad), per [`JOINT_NAMES`].
const JOINT_LIMITS_RAD: [(f64, f64); 7] = [
    (-0.8, 3.0),
    (-0.8, 2.5),
    (-1.5, 1.5),
    (0.0, 2.6),
    (-1.5, 1.5),
    (-1.2, 1.2),
    (-0.5, 0.6),
];

/// A relaxed posture: upper arm a little forward, elbow bent, wrist straight.
const COMFORTABLE_RAD: [f64; 7] = [0.6, 0.2, 0.0, 1.3, 0.0, 0.0, 0.0];

/// How the teacher moves and how it is tracked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TeacherConfig {
    /// Shoulder position, metres, world frame.
    pub shoulder_m: [f64; 3],
    /// Tracking rate, frames per second.
    pub rate_hz: f64,
    /// Standard deviation of the Gaussian noise on every tracked position, per axis.
    pub position_noise_m: f64,
    /// Per demonstration, the speed factor is drawn uniformly from this interval (1 = the
    /// nominal timing; 2 = twice as fast).
    pub speed_range: (f64, f64),
    /// Per segment, its duration varies by a factor 1 ± this (uniform).
    pub segment_jitter: f64,
    /// Amplitude bound of the lateral wobble of each movement, metres.
    pub wobble_m: f64,
    /// The hand stays still at the start and at the end for a duration drawn from this
    /// interval, seconds.
    pub idle_s: (f64, f64),
    /// Where the hand rests before and after the task, metres.
    pub rest_hand_m: [f64; 3],
    /// The rest position varies by ± this per axis (uniform) — at the start and, again, at
    /// the end.
    pub rest_jitter_m: f64,
    /// The mug is put down within ± this of table_b's centre, per horizontal axis.
    pub placement_jitter_m: f64,
    /// Damping λ of the IK's least-squares step, metres.
    pub ik_damping_m: f64,
    /// IK iterations per frame (warm-started from the previous frame).
    pub ik_iterations: usize,
    /// Gain of the null-space pull toward the comfortable posture, per iteration.
    pub posture_gain: f64,
}

impl Default for TeacherConfig {
    fn default() -> Self {
        Self {
            shoulder_m: [0.15, 0.0, 1.15],
            rate_hz: 10.0,
            position_noise_m: 0.005,
            speed_range: (0.8, 1.25),
            segment_jitter: 0.1,
            wobble_m: 0.01,
            idle_s: (0.3, 1.0),
            rest_hand_m: [0.35, -0.05, 0.85],
            rest_jitter_m: 0.10,
            placement_jitter_m: 0.01,
            ik_damping_m: 0.05,
            ik_iterations: 20,
            posture_gain: 0.1,
        }
    }
}

impl TeacherConfig {
    pub fn validate(&self) -> Result<()> {
        for (i, v) in self.shoulder_m.iter().chain(&self.rest_hand_m).enumerate() {
            if !v.is_finite() {
                return Err(TeachError::InvalidConfig {
                    field: if i < 3 { "shoulder_m" } else { "rest_hand_m" },
                    value: *v,
                    reason: "must be finite",
                });
            }
        }
        positive("rate_hz", self.rate_hz)?;
        non_negative("position_noise_m", self.position_noise_m)?;
        positive("speed_range.0", self.speed_range.0)?;
        positive("speed_range.1", self.speed_range.1)?;
        ordered("speed_range", self.speed_range)?;
        non_negative("segment_jitter", self.segment_jitter)?;
        if self.segment_jitter >= 1.0 {
            return Err(TeachError::InvalidConfig {
                field: "segment_jitter",
                value: self.segment_jitter,
                reason: "must be < 1",
            });
        }
        non_negative("wobble_m", self.wobble_m)?;
        non_negative("idle_s.0", self.idle_s.0)?;
        non_negative("idle_s.1", self.idle_s.1)?;
        ordered("idle_s", self.idle_s)?;
        non_negative("rest_jitter_m", self.rest_jitter_m)?;
        non_negative("placement_jitter_m", self.placement_jitter_m)?;
        positive("ik_damping_m", self.ik_damping_m)?;
        if self.ik_iterations == 0 {
            return Err(TeachError::InvalidConfig {
                field: "ik_iterations",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        non_negative("posture_gain", self.posture_gain)
    }
}

fn ordered(field: &'static str, (lo, hi): (f64, f64)) -> Result<()> {
    if lo <= hi {
        Ok(())
    } else {
        Err(TeachError::InvalidConfig {
            field,
            value: lo,
            reason: "lower bound exceeds upper bound",
        })
    }
}

/// One demonstration as tracked: every signal has one entry per frame (`time_s`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    pub time_s: Vec<f64>,
    /// Hand position, metres, world frame.
    pub hand_m: Vec<[f64; 3]>,
    /// 0 open .. 1 closed.
    pub gripper: Vec<f64>,
    /// Names of the joint angles in `q_rad` (empty if none were tracked).
    pub joints: Vec<String>,
    /// Per frame, one angle per joint, radians (empty if no joints).
    pub q_rad: Vec<Vec<f64>>,
    /// Per object, its position per frame, metres.
    pub objects: Vec<(String, Vec<[f64; 3]>)>,
}

impl Recording {
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    pub fn duration_s(&self) -> f64 {
        match (self.time_s.first(), self.time_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    pub fn object(&self, name: &str) -> Option<&[[f64; 3]]> {
        self.objects
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t.as_slice())
    }

    pub fn object_names(&self) -> Vec<&str> {
        self.objects.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// Checks lengths, time stamps (≥ 2, strictly increasing, finite) and values (finite).
    pub fn validate(&self) -> Result<()> {
        let n = self.len();
        if n < 2 {
            return Err(TeachError::TooFewSamples {
                what: "recording",
                samples: n,
                min: 2,
            });
        }
        for (index, &t_s) in self.time_s.iter().enumerate() {
            if !t_s.is_finite() {
                return Err(TeachError::NonFiniteTime { index, t_s });
            }
            if index > 0 && t_s <= self.time_s[index - 1] {
                return Err(TeachError::NonMonotoneTime {
                    index,
                    prev_s: self.time_s[index - 1],
                    t_s,
                });
            }
        }
        let len = |what: &'static str, got: usize| {
            if got == n {
                Ok(())
            } else {
                Err(TeachError::DimensionMismatch {
                    what,
                    expected: n,
                    got,
                })
            }
        };
        len("hand_m frames", self.hand_m.len())?;
        len("gripper frames", self.gripper.len())?;
        if !self.joints.is_empty() || !self.q_rad.is_empty() {
            len("q_rad frames", self.q_rad.len())?;
        }
        for (_, track) in &self.objects {
            len("object frames", track.len())?;
        }
        let width = 4 + self.joints.len() + 3 * self.objects.len();
        for (k, row) in self.rows().iter().enumerate() {
            if row.len() != width {
                return Err(TeachError::DimensionMismatch {
                    what: "q_rad entries vs joints",
                    expected: self.joints.len(),
                    got: self.q_rad[k].len(),
                });
            }
            if let Some((d, &value)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(TeachError::NonFiniteValue {
                    what: "recording",
                    index: k,
                    dim: d,
                    value,
                });
            }
        }
        Ok(())
    }

    /// Column names per the module's convention.
    pub fn columns(&self) -> Vec<String> {
        let mut c: Vec<String> = ["hand.x", "hand.y", "hand.z", "gripper"]
            .map(String::from)
            .into();
        c.extend(self.joints.iter().map(|j| format!("q.{j}")));
        for (name, _) in &self.objects {
            c.extend(["x", "y", "z"].map(|a| format!("{name}.{a}")));
        }
        c
    }

    /// One row per frame, matching [`Recording::columns`].
    pub fn rows(&self) -> Vec<Vec<f64>> {
        (0..self.len())
            .map(|k| {
                let mut row = Vec::with_capacity(4 + self.joints.len() + 3 * self.objects.len());
                row.extend(self.hand_m.get(k).copied().unwrap_or([f64::NAN; 3]));
                row.push(self.gripper.get(k).copied().unwrap_or(f64::NAN));
                if !self.joints.is_empty() {
                    row.extend(self.q_rad.get(k).into_iter().flatten().copied());
                }
                for (_, track) in &self.objects {
                    row.extend(track.get(k).copied().unwrap_or([f64::NAN; 3]));
                }
                row
            })
            .collect()
    }

    /// Imports a table per the module's column convention (any column order).
    pub fn from_columns(columns: &[String], time_s: &[f64], rows: &[Vec<f64>]) -> Result<Self> {
        if rows.len() != time_s.len() {
            return Err(TeachError::DimensionMismatch {
                what: "rows vs time stamps",
                expected: time_s.len(),
                got: rows.len(),
            });
        }
        for (k, row) in rows.iter().enumerate() {
            if row.len() != columns.len() {
                return Err(TeachError::RecordingMismatch {
                    index: k,
                    what: "row length vs columns",
                    expected: columns.len().to_string(),
                    got: row.len().to_string(),
                });
            }
        }
        for (i, c) in columns.iter().enumerate() {
            if columns[..i].contains(c) {
                return Err(TeachError::BadColumn {
                    column: c.clone(),
                    reason: "appears twice",
                });
            }
        }
        let index = |name: &str| columns.iter().position(|c| c == name);
        let require = |name: &str| {
            index(name).ok_or_else(|| TeachError::MissingColumn {
                column: name.to_string(),
            })
        };
        let point = |prefix: &str| -> Result<[usize; 3]> {
            Ok([
                require(&format!("{prefix}.x"))?,
                require(&format!("{prefix}.y"))?,
                require(&format!("{prefix}.z"))?,
            ])
        };
        let hand = point("hand")?;
        let gripper = index("gripper");
        let mut joints = Vec::new();
        let mut joint_cols = Vec::new();
        let mut object_names: Vec<String> = Vec::new();
        for (i, c) in columns.iter().enumerate() {
            if let Some(j) = c.strip_prefix("q.") {
                if j.is_empty() {
                    return Err(TeachError::BadColumn {
                        column: c.clone(),
                        reason: "joint name missing after 'q.'",
                    });
                }
                joints.push(j.to_string());
                joint_cols.push(i);
            } else if c == "gripper" {
            } else if let Some(obj) = [".x", ".y", ".z"].iter().find_map(|a| c.strip_suffix(a)) {
                if obj != "hand" && !obj.is_empty() && !object_names.iter().any(|o| o == obj) {
                    object_names.push(obj.to_string());
                }
                if obj.is_empty() {
                    return Err(TeachError::BadColumn {
                        column: c.clone(),
                        reason: "object name missing before the axis",
                    });
                }
            } else {
                return Err(TeachError::BadColumn {
                    column: c.clone(),
                    reason: "not hand.<x|y|z>, gripper, q.<joint> or <object>.<x|y|z>",
                });
            }
        }
        let objects_cols = object_names
            .iter()
            .map(|o| point(o))
            .collect::<Result<Vec<_>>>()?;
        let at = |row: &Vec<f64>, c: [usize; 3]| [row[c[0]], row[c[1]], row[c[2]]];
        let rec = Recording {
            time_s: time_s.to_vec(),
            hand_m: rows.iter().map(|r| at(r, hand)).collect(),
            gripper: rows.iter().map(|r| gripper.map_or(0.0, |g| r[g])).collect(),
            q_rad: if joints.is_empty() {
                Vec::new()
            } else {
                rows.iter()
                    .map(|r| joint_cols.iter().map(|&c| r[c]).collect())
                    .collect()
            },
            joints,
            objects: object_names
                .into_iter()
                .zip(objects_cols)
                .map(|(name, c)| (name, rows.iter().map(|r| at(r, c)).collect()))
                .collect(),
        };
        rec.validate()?;
        Ok(rec)
    }

    /// Frames `range` only.
    fn slice(&self, range: std::ops::Range<usize>) -> Recording {
        Recording {
            time_s: self.time_s[range.clone()].to_vec(),
            hand_m: self.hand_m[range.clone()].to_vec(),
            gripper: self.gripper[range.clone()].to_vec(),
            joints: self.joints.clone(),
            q_rad: if self.q_rad.is_empty() {
                Vec::new()
            } else {
                self.q_rad[range.clone()].to_vec()
            },
            objects: self
                .objects
                .iter()
                .map(|(n, t)| (n.clone(), t[range.clone()].to_vec()))
                .collect(),
        }
    }
}

/// Half-width of the window over which [`trim_idle`] estimates the hand's speed, seconds:
/// wide enough to average the tracking noise down, short against the task's movements.
pub const TRIM_WINDOW_S: f64 = 0.2;

/// Drops the leading and trailing frames in which the hand is still (speed below
/// `speed_threshold_m_s`, estimated as displacement over ±[`TRIM_WINDOW_S`]), keeping one
/// still frame on each side. A recording in which the hand never moves (or an invalid one)
/// is returned unchanged.
pub fn trim_idle(recording: &Recording, speed_threshold_m_s: f64) -> Recording {
    let n = recording.len();
    if n < 3 || recording.validate().is_err() {
        return recording.clone();
    }
    let dt = recording.duration_s() / (n - 1) as f64;
    let w = ((TRIM_WINDOW_S / dt).round() as usize).max(1);
    let p = &recording.hand_m;
    let moving: Vec<bool> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(w), (k + w).min(n - 1));
            let d = ((p[b][0] - p[a][0]).powi(2)
                + (p[b][1] - p[a][1]).powi(2)
                + (p[b][2] - p[a][2]).powi(2))
            .sqrt();
            // NaN thresholds compare false: nothing counts as still.
            d / (recording.time_s[b] - recording.time_s[a]) >= speed_threshold_m_s
                || speed_threshold_m_s.is_nan()
        })
        .collect();
    let (Some(first), Some(last)) = (
        moving.iter().position(|&m| m),
        moving.iter().rposition(|&m| m),
    ) else {
        return recording.clone();
    };
    let start = first.saturating_sub(1);
    let end = (last + 1).min(n - 1);
    if end <= start {
        return recording.clone();
    }
    recording.slice(start..end + 1)
}

/// A minimum-jerk movement (or a pause, `from == to`) of the hand and the gripper.
#[derive(Debug, Clone)]
struct Segment {
    start_s: f64,
    duration_s: f64,
    from: [f64; 3],
    to: [f64; 3],
    /// Added as `bulge · sin(π·m)`, m the minimum-jerk phase: an arc or a wobble that
    /// vanishes (with its velocity) at both ends.
    bulge: [f64; 3],
    grip: (f64, f64),
    /// The mug moves with the hand.
    held: bool,
}

fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

struct PathBuilder<'a> {
    segments: Vec<Segment>,
    rng: &'a mut StdRng,
    speed: f64,
    jitter: f64,
    wobble_m: f64,
    t_s: f64,
    at: [f64; 3],
    grip: f64,
    held: bool,
}

impl PathBuilder<'_> {
    fn push(&mut self, to: [f64; 3], duration_s: f64, bulge: [f64; 3], grip: f64) {
        self.segments.push(Segment {
            start_s: self.t_s,
            duration_s,
            from: self.at,
            to,
            bulge,
            grip: (self.grip, grip),
            held: self.held,
        });
        self.t_s += duration_s;
        self.at = to;
        self.grip = grip;
    }

    fn scaled(&mut self, nominal_s: f64) -> f64 {
        let j = uniform(self.rng, -self.jitter, self.jitter);
        nominal_s * (1.0 + j) / self.speed
    }

    /// A movement with a wobble perpendicular to it (in the board plane, x fixed, if
    /// `in_plane`), plus `arc`.
    fn move_to(&mut self, to: [f64; 3], nominal_s: f64, arc: [f64; 3], in_plane: bool) {
        let d = Vector3::from(to) - Vector3::from(self.at);
        let mut dir = Vector3::new(
            uniform(self.rng, -1.0, 1.0),
            uniform(self.rng, -1.0, 1.0),
            uniform(self.rng, -1.0, 1.0),
        );
        if in_plane {
            dir.x = 0.0;
        }
        if d.norm() > 1e-9 {
            let u = d / d.norm();
            dir -= u * u.dot(&dir);
        }
        if in_plane {
            dir.x = 0.0;
        }
        let amp = uniform(self.rng, -self.wobble_m, self.wobble_m);
        let wobble = if dir.norm() > 1e-9 {
            dir * (amp / dir.norm())
        } else {
            Vector3::zeros()
        };
        let bulge = [0, 1, 2].map(|i| wobble[i] + arc[i]);
        let duration = self.scaled(nominal_s);
        let grip = self.grip;
        self.push(to, duration, bulge, grip);
    }

    fn pause(&mut self, nominal_s: f64) {
        let duration = self.scaled(nominal_s);
        let (at, grip) = (self.at, self.grip);
        self.push(at, duration, [0.0; 3], grip);
    }

    /// Gripper to `grip` over `duration_s` (not scaled: the hand's closure time).
    fn grip_to(&mut self, grip: f64, duration_s: f64) {
        let at = self.at;
        self.push(at, duration_s, [0.0; 3], grip);
    }

    fn idle(&mut self, duration_s: f64) {
        let (at, grip) = (self.at, self.grip);
        self.push(at, duration_s, [0.0; 3], grip);
    }
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Evaluates the path at `t_s`: hand, gripper, held flag, and the segment index.
fn evaluate(segments: &[Segment], t_s: f64) -> ([f64; 3], f64, usize) {
    let i = segments.iter().rposition(|s| s.start_s <= t_s).unwrap_or(0);
    let s = &segments[i];
    let m = min_jerk((t_s - s.start_s) / s.duration_s.max(1e-12));
    let sin = (std::f64::consts::PI * m).sin();
    let hand = [0, 1, 2].map(|k| s.from[k] + (s.to[k] - s.from[k]) * m + s.bulge[k] * sin);
    (hand, s.grip.0 + (s.grip.1 - s.grip.0) * m, i)
}

fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Forward kinematics of the teacher's arm: the hand's tip, world frame, metres.
pub fn teacher_hand_m(shoulder_m: [f64; 3], q_rad: &[f64; 7]) -> [f64; 3] {
    let down = Vector3::new(0.0, 0.0, -1.0);
    let r_upper = rot_y(-q_rad[0]) * rot_x(q_rad[1]) * rot_z(q_rad[2]);
    let r_fore = r_upper * rot_y(-q_rad[3]) * rot_z(q_rad[4]);
    let r_hand = r_fore * rot_y(-q_rad[5]) * rot_x(q_rad[6]);
    let p = Vector3::from(shoulder_m)
        + r_upper * down * UPPER_ARM_M
        + r_fore * down * FOREARM_M
        + r_hand * down * HAND_M;
    [p.x, p.y, p.z]
}

/// Damped least-squares IK of the teacher's arm from `q_rad` toward `target_m`, with a
/// null-space pull toward the comfortable posture; joint limits are enforced.
fn teacher_ik(config: &TeacherConfig, q_rad: &mut [f64; 7], target_m: [f64; 3]) -> Result<()> {
    const STEP_M: f64 = 0.05;
    const FD_RAD: f64 = 1e-6;
    for _ in 0..config.ik_iterations {
        let p = teacher_hand_m(config.shoulder_m, q_rad);
        let mut e = Vector3::from(target_m) - Vector3::from(p);
        if e.norm() > STEP_M {
            e *= STEP_M / e.norm();
        }
        let mut jac = DMatrix::<f64>::zeros(3, 7);
        for j in 0..7 {
            let mut qp = *q_rad;
            let mut qm = *q_rad;
            qp[j] += FD_RAD;
            qm[j] -= FD_RAD;
            let (a, b) = (
                teacher_hand_m(config.shoulder_m, &qp),
                teacher_hand_m(config.shoulder_m, &qm),
            );
            for i in 0..3 {
                jac[(i, j)] = (a[i] - b[i]) / (2.0 * FD_RAD);
            }
        }
        let pinv = dls_pseudo_inverse(&jac, config.ik_damping_m)?;
        let e = nalgebra::DVector::from_column_slice(e.as_slice());
        let posture = nalgebra::DVector::from_iterator(
            7,
            (0..7).map(|j| config.posture_gain * (COMFORTABLE_RAD[j] - q_rad[j])),
        );
        let null = DMatrix::<f64>::identity(7, 7) - &pinv * &jac;
        let dq = &pinv * e + null * posture;
        for j in 0..7 {
            let (lo, hi) = JOINT_LIMITS_RAD[j];
            q_rad[j] = (q_rad[j] + dq[j]).clamp(lo, hi);
        }
    }
    Ok(())
}

/// Plans the hand's via points and timing of one demonstration.
fn plan(
    task: TaskKind,
    layout: &Layout,
    config: &TeacherConfig,
    rng: &mut StdRng,
) -> Result<Vec<Segment>> {
    let speed = uniform(rng, config.speed_range.0, config.speed_range.1);
    let rest = |rng: &mut StdRng| {
        let j = config.rest_jitter_m;
        [0, 1, 2].map(|i| config.rest_hand_m[i] + uniform(rng, -j, j))
    };
    let rest_start = rest(rng);
    let rest_end = rest(rng);
    let idle_start = uniform(rng, config.idle_s.0, config.idle_s.1);
    let idle_end = uniform(rng, config.idle_s.0, config.idle_s.1);
    // Objects first, so that a layout error leaves the random stream unused.
    let targets = match task {
        TaskKind::PickPlace => {
            layout.require("table_a")?;
            vec![layout.require("mug")?, layout.require("table_b")?]
        }
        TaskKind::Wipe => MARKERS
            .iter()
            .map(|m| layout.require(m))
            .collect::<Result<Vec<_>>>()?,
    };
    let mut b = PathBuilder {
        segments: Vec::new(),
        rng,
        speed,
        jitter: config.segment_jitter,
        wobble_m: config.wobble_m,
        t_s: 0.0,
        at: rest_start,
        grip: 0.0,
        held: false,
    };
    b.idle(idle_start);
    match task {
        TaskKind::PickPlace => {
            let (mug, table_b) = (targets[0], targets[1]);
            let above = uniform(b.rng, 0.10, 0.14);
            b.move_to(add(mug, [0.0, 0.0, above]), 1.3, [0.0; 3], false);
            b.move_to(mug, 0.9, [0.0; 3], false);
            b.grip_to(1.0, 0.3);
            b.held = true;
            b.pause(0.2);
            let lift = add(mug, [0.0, 0.0, 0.15]);
            b.move_to(lift, 0.7, [0.0; 3], false);
            let pj = config.placement_jitter_m;
            let place = [
                table_b[0] + uniform(b.rng, -pj, pj),
                table_b[1] + uniform(b.rng, -pj, pj),
                table_b[2] + 0.5 * crate::task::MUG_HEIGHT_M,
            ];
            let above_place = add(place, [0.0, 0.0, uniform(b.rng, 0.10, 0.15)]);
            let arc = uniform(b.rng, 0.04, 0.10);
            b.move_to(above_place, 1.8, [0.0, 0.0, arc], false);
            b.move_to(place, 0.9, [0.0; 3], false);
            b.held = false;
            b.grip_to(0.0, 0.3);
            b.pause(0.2);
            b.move_to(add(place, [0.0, 0.0, 0.12]), 0.7, [0.0; 3], false);
            b.move_to(rest_end, 1.3, [0.0; 3], false);
        }
        TaskKind::Wipe => {
            let x = targets.iter().map(|p| p[0]).sum::<f64>() / 4.0;
            let y_left = targets.iter().map(|p| p[1]).fold(f64::MIN, f64::max) - 0.02;
            let y_right = targets.iter().map(|p| p[1]).fold(f64::MAX, f64::min) + 0.02;
            let z_top = targets.iter().map(|p| p[2]).fold(f64::MIN, f64::max) - 0.02;
            let z_bottom = targets.iter().map(|p| p[2]).fold(f64::MAX, f64::min) + 0.02;
            let y_mid = 0.5 * (y_left + y_right);
            let standoff = 0.08;
            b.move_to([x - standoff, y_left, z_top], 1.5, [0.0; 3], false);
            b.move_to([x, y_left, z_top], 0.6, [0.0; 3], false);
            b.move_to([x, y_left, z_bottom], 1.6, [0.0; 3], true);
            b.move_to([x, y_mid, z_bottom], 0.8, [0.0; 3], true);
            b.move_to([x, y_mid, z_top], 1.6, [0.0; 3], true);
            b.move_to([x, y_right, z_top], 0.8, [0.0; 3], true);
            b.move_to([x, y_right, z_bottom], 1.6, [0.0; 3], true);
            b.move_to([x - standoff, y_right, z_bottom], 0.6, [0.0; 3], false);
            b.move_to(rest_end, 1.5, [0.0; 3], false);
        }
    }
    b.idle(idle_end);
    Ok(b.segments)
}

/// One demonstration of `task` in `layout` by the simulated teacher; the same seed gives the
/// same recording. Objects are tracked in layout order.
pub fn demonstrate(
    task: TaskKind,
    layout: &Layout,
    config: &TeacherConfig,
    seed: u64,
) -> Result<Recording> {
    config.validate()?;
    let mut rng = StdRng::seed_from_u64(seed);
    // Tracking noise from its own stream, so that the motion does not depend on it.
    let mut noise_rng = StdRng::seed_from_u64(seed ^ 0x6e6f_6973_655f_7365);
    let segments = plan(task, layout, config, &mut rng)?;
    let total_s = segments.last().map_or(0.0, |s| s.start_s + s.duration_s);
    let dt = 1.0 / config.rate_hz;
    let n = (total_s / dt).floor() as usize + 1;
    // Where the mug rests while not held: its layout position, then where it was put down.
    let mut mug_rest: Vec<Option<[f64; 3]>> = Vec::with_capacity(segments.len());
    let mut last = layout.get("mug");
    for s in &segments {
        if s.held {
            last = Some(s.to);
        }
        mug_rest.push(last);
    }
    let mut q = COMFORTABLE_RAD;
    let first_target = evaluate(&segments, 0.0).0;
    let warm_up = TeacherConfig {
        ik_iterations: 200,
        ..config.clone()
    };
    teacher_ik(&warm_up, &mut q, first_target)?;
    let sigma = config.position_noise_m;
    let mut noisy = |p: [f64; 3]| {
        p.map(|v| {
            let z: f64 = StandardNormal.sample(&mut noise_rng);
            v + sigma * z
        })
    };
    let mut rec = Recording {
        time_s: Vec::with_capacity(n),
        hand_m: Vec::with_capacity(n),
        gripper: Vec::with_capacity(n),
        joints: JOINT_NAMES.map(String::from).into(),
        q_rad: Vec::with_capacity(n),
        objects: layout
            .objects
            .iter()
            .map(|(name, _)| (name.clone(), Vec::with_capacity(n)))
            .collect(),
    };
    for k in 0..n {
        let t = k as f64 * dt;
        let (hand, grip, i) = evaluate(&segments, t);
        teacher_ik(config, &mut q, hand)?;
        rec.time_s.push(t);
        rec.hand_m.push(noisy(hand));
        rec.gripper.push(grip.clamp(0.0, 1.0));
        rec.q_rad.push(q.to_vec());
        for ((name, track), (_, nominal)) in rec.objects.iter_mut().zip(&layout.objects) {
            let truth = if name == "mug" {
                if segments[i].held {
                    hand
                } else {
                    mug_rest[i].unwrap_or(*nominal)
                }
            } else {
                *nominal
            };
            track.push(noisy(truth));
        }
    }
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::{LayoutRanges, nominal_layout, random_layout};

    fn noiseless() -> TeacherConfig {
        TeacherConfig {
            position_noise_m: 0.0,
            ..TeacherConfig::default()
        }
    }

    fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    }

    #[test]
    fn forward_kinematics_of_the_hanging_and_raised_arm() {
        let s = [0.15, 0.0, 1.15];
        let down = teacher_hand_m(s, &[0.0; 7]);
        assert!(dist(down, [0.15, 0.0, 1.15 - 0.65]) < 1e-12);
        let forward = teacher_hand_m(
            s,
            &[std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        assert!(dist(forward, [0.80, 0.0, 1.15]) < 1e-12);
        let side = teacher_hand_m(
            s,
            &[0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        assert!(dist(side, [0.15, 0.65, 1.15]) < 1e-12);
    }

    #[test]
    fn pick_place_demonstration_follows_the_script() {
        let layout = nominal_layout(TaskKind::PickPlace);
        let rec = demonstrate(TaskKind::PickPlace, &layout, &noiseless(), 3).unwrap();
        rec.validate().unwrap();
        assert_eq!(
            rec,
            demonstrate(TaskKind::PickPlace, &layout, &noiseless(), 3).unwrap()
        );
        let mug0 = layout.get("mug").unwrap();
        let table_b = layout.get("table_b").unwrap();
        // Grasp: the hand reaches the mug centre with the gripper open, then closes.
        let closing = rec.gripper.iter().position(|&g| g > 0.0).unwrap();
        assert!(dist(rec.hand_m[closing], mug0) < 1e-6);
        let closed = rec.gripper.iter().position(|&g| g >= 1.0).unwrap();
        let opened = closed + rec.gripper[closed..].iter().position(|&g| g < 1.0).unwrap();
        let t_closed = rec.time_s[closed];
        assert!((2.0..7.0).contains(&t_closed), "{t_closed}");
        // While held the mug follows the hand; at the end it stands near table_b's centre.
        let mug = rec.object("mug").unwrap();
        let mid = usize::midpoint(closed, opened);
        assert!(dist(mug[mid], rec.hand_m[mid]) < 1e-12);
        assert!(mug[mid][2] > 0.85, "lifted {:?}", mug[mid]);
        let end = *mug.last().unwrap();
        assert!((end[0] - table_b[0]).hypot(end[1] - table_b[1]) <= 0.0142);
        assert!((end[2] - 0.75).abs() < 1e-9);
        // About 8-10 s of motion plus 0.6-2 s idle (speed 0.8-1.25).
        assert!(
            (6.5..14.0).contains(&rec.duration_s()),
            "{}",
            rec.duration_s()
        );
        assert_eq!(rec.joints.len(), 7);
    }

    #[test]
    fn joints_are_continuous_and_reach_reachable_targets() {
        let layout = nominal_layout(TaskKind::Wipe);
        let config = noiseless();
        for seed in 0..3 {
            let rec = demonstrate(TaskKind::Wipe, &layout, &config, seed).unwrap();
            let mut worst = 0.0_f64;
            for k in 0..rec.len() {
                let q: [f64; 7] = rec.q_rad[k].clone().try_into().unwrap();
                worst = worst.max(dist(teacher_hand_m(config.shoulder_m, &q), rec.hand_m[k]));
                if k > 0 {
                    let jump = (0..7)
                        .map(|j| (rec.q_rad[k][j] - rec.q_rad[k - 1][j]).abs())
                        .fold(0.0, f64::max);
                    assert!(jump < 0.35, "joint jump {jump} rad at frame {k}");
                }
            }
            assert!(worst < 0.01, "IK residual {worst} m");
        }
    }

    #[test]
    fn wipe_strokes_stay_on_the_board_inside_the_markers() {
        let layout = random_layout(TaskKind::Wipe, &LayoutRanges::default(), 5);
        let rec = demonstrate(TaskKind::Wipe, &layout, &noiseless(), 5).unwrap();
        let m1 = layout.get("marker_1").unwrap();
        let m3 = layout.get("marker_3").unwrap();
        let on: Vec<_> = rec
            .hand_m
            .iter()
            .filter(|p| (p[0] - m1[0]).abs() < 1e-9)
            .collect();
        let t_on = on.len() as f64 / rec_rate(&rec);
        assert!((4.5..10.0).contains(&t_on), "{t_on} s on the board");
        for p in on {
            assert!(p[1] <= m1[1] - 0.005 && p[1] >= m3[1] + 0.005, "{p:?}");
            assert!(p[2] <= m1[2] - 0.005 && p[2] >= m3[2] + 0.005, "{p:?}");
        }
        assert!(
            (8.0..16.0).contains(&rec.duration_s()),
            "{}",
            rec.duration_s()
        );
    }

    fn rec_rate(rec: &Recording) -> f64 {
        (rec.len() - 1) as f64 / rec.duration_s()
    }

    #[test]
    fn columns_round_trip_and_import_errors() {
        let layout = nominal_layout(TaskKind::PickPlace);
        let rec = demonstrate(TaskKind::PickPlace, &layout, &TeacherConfig::default(), 1).unwrap();
        let cols = rec.columns();
        assert_eq!(
            &cols[..5],
            &[
                "hand.x",
                "hand.y",
                "hand.z",
                "gripper",
                "q.shoulder_flexion"
            ]
        );
        assert_eq!(cols.last().unwrap(), "mug.z");
        let back = Recording::from_columns(&cols, &rec.time_s, &rec.rows()).unwrap();
        assert_eq!(back, rec);
        // Without gripper and joints, in another column order.
        let keep: Vec<usize> = (0..cols.len())
            .filter(|&i| cols[i] != "gripper" && !cols[i].starts_with("q."))
            .rev()
            .collect();
        let sub_cols: Vec<String> = keep.iter().map(|&i| cols[i].clone()).collect();
        let sub_rows: Vec<Vec<f64>> = rec
            .rows()
            .iter()
            .map(|r| keep.iter().map(|&i| r[i]).collect())
            .collect();
        let sub = Recording::from_columns(&sub_cols, &rec.time_s, &sub_rows).unwrap();
        assert!(sub.gripper.iter().all(|&g| g == 0.0));
        assert!(sub.joints.is_empty() && sub.q_rad.is_empty());
        assert_eq!(sub.hand_m, rec.hand_m);
        assert_eq!(sub.object_names(), vec!["mug", "table_b", "table_a"]);
        // Missing axes are named.
        let no_y: Vec<String> = sub_cols
            .iter()
            .filter(|c| *c != "table_b.y")
            .cloned()
            .collect();
        let rows: Vec<Vec<f64>> = sub_rows
            .iter()
            .map(|r| {
                r.iter()
                    .zip(&sub_cols)
                    .filter(|(_, c)| *c != "table_b.y")
                    .map(|(v, _)| *v)
                    .collect()
            })
            .collect();
        let err = Recording::from_columns(&no_y, &rec.time_s, &rows).unwrap_err();
        assert_eq!(
            err,
            TeachError::MissingColumn {
                column: "table_b.y".into()
            }
        );
        assert!(err.to_string().contains("table_b.y"));
        let err = Recording::from_columns(&["hand.x".into()], &[0.0, 1.0], &[vec![0.0], vec![1.0]])
            .unwrap_err();
        assert_eq!(
            err,
            TeachError::MissingColumn {
                column: "hand.y".into()
            }
        );
        let odd: Vec<String> = ["hand.x", "hand.y", "hand.z", "speed"]
            .map(String::from)
            .into();
        assert!(matches!(
            Recording::from_columns(&odd, &[0.0, 1.0], &[vec![0.0; 4], vec![0.0; 4]]),
            Err(TeachError::BadColumn { .. })
        ));
        let ok: Vec<String> = ["hand.x", "hand.y", "hand.z"].map(String::from).into();
        assert!(matches!(
            Recording::from_columns(&ok, &[1.0, 0.0], &[vec![0.0; 3], vec![0.0; 3]]),
            Err(TeachError::NonMonotoneTime { .. })
        ));
        assert!(Recording::from_columns(&ok, &[0.0, 1.0], &[vec![0.0; 3], vec![0.0; 2]]).is_err());
    }

    /// Leading and trailing frames whose hand position equals the first / last one.
    fn idle_frames(rec: &Recording) -> (usize, usize) {
        let n = rec.len();
        let lead = rec
            .hand_m
            .iter()
            .take_while(|p| **p == rec.hand_m[0])
            .count();
        let trail = rec
            .hand_m
            .iter()
            .rev()
            .take_while(|p| **p == rec.hand_m[n - 1])
            .count();
        (lead, trail)
    }

    #[test]
    fn trimming_removes_idle_frames_only() {
        for task in TaskKind::ALL {
            let layout = nominal_layout(task);
            for seed in 0..4 {
                let clean = demonstrate(task, &layout, &noiseless(), seed).unwrap();
                let (lead, trail) = idle_frames(&clean);
                assert!(lead >= 3 && trail >= 3, "{lead} {trail}");
                let rec = demonstrate(task, &layout, &TeacherConfig::default(), seed).unwrap();
                let trimmed = trim_idle(&rec, 0.08);
                let removed_lead = rec
                    .time_s
                    .iter()
                    .position(|&t| t == trimmed.time_s[0])
                    .unwrap();
                let removed_trail = rec.len() - removed_lead - trimmed.len();
                // All idle frames but the one kept, and at most the slow first 0.3 s of the
                // movement (a minimum-jerk start is slow).
                assert!(
                    (lead - 1..=lead + 2).contains(&removed_lead),
                    "{task} {seed}: idle {lead}, removed {removed_lead}"
                );
                assert!(
                    (trail - 1..=trail + 2).contains(&removed_trail),
                    "{task} {seed}: idle {trail}, removed {removed_trail}"
                );
            }
        }
        // A hand moving steadily at 0.2 m/s loses nothing.
        let time_s: Vec<f64> = (0..50).map(|k| 0.1 * k as f64).collect();
        let moving = Recording {
            hand_m: time_s.iter().map(|t| [0.3 + 0.2 * t, 0.0, 1.0]).collect(),
            gripper: vec![0.0; 50],
            joints: Vec::new(),
            q_rad: Vec::new(),
            objects: Vec::new(),
            time_s,
        };
        assert_eq!(trim_idle(&moving, 0.08), moving);
        let still = Recording {
            hand_m: vec![[0.3, 0.0, 1.0]; 50],
            ..moving.clone()
        };
        assert_eq!(trim_idle(&still, 0.08), still);
    }

    #[test]
    fn config_and_layout_errors() {
        let bad = TeacherConfig {
            rate_hz: 0.0,
            ..TeacherConfig::default()
        };
        assert!(demonstrate(TaskKind::Wipe, &nominal_layout(TaskKind::Wipe), &bad, 0).is_err());
        let err = demonstrate(
            TaskKind::Wipe,
            &nominal_layout(TaskKind::PickPlace),
            &TeacherConfig::default(),
            0,
        )
        .unwrap_err();
        assert!(err.to_string().contains("marker_1"), "{err}");
    }
}
