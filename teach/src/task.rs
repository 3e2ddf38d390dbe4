//! The two tasks taught in the chapter-8 experiments, where their objects stand, how layouts
//! vary between demonstrations, and how a reproduction is scored. Demonstrations, the
//! simulated scene and the metrics must agree on one world frame, so it is fixed here:
//! robot base (and teacher) at the origin facing +x, z up, floor at z = 0.
//!
//! * `pick_place`: two tables 0.70 m high, 0.40 × 0.40 m, `table_a` at (0.55, 0.30),
//!   `table_b` at (0.55, −0.30); object positions are the tables' top centres (z = 0.70).
//!   The `mug` (cylinder, radius 0.035 m, height 0.10 m) stands on `table_a`; its position is
//!   its centre (z = 0.75). Success: the mug ends on table_b's centre
//!   ([`placement_error_m`]).
//! * `wipe`: a vertical board in the plane x = 0.65 facing the robot; four markers on its
//!   surface at the corners of the area to clean, `marker_1` top-left as seen by the robot
//!   (+y, high), `marker_2` top-right, `marker_3` bottom-right, `marker_4` bottom-left.
//!   Success: the area is swept while the tool touches the board ([`wipe_coverage`]).

use std::fmt;
use std::str::FromStr;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::{Result, TeachError, non_negative, positive};

/// Table height: top surface z, metres.
pub const TABLE_TOP_Z_M: f64 = 0.70;
/// Table top side lengths (x and y), metres.
pub const TABLE_SIZE_M: f64 = 0.40;
pub const MUG_RADIUS_M: f64 = 0.03;
pub const MUG_HEIGHT_M: f64 = 0.10;
/// The board's surface plane, x in metres.
pub const BOARD_X_M: f64 = 0.65;
/// Side of the coverage grid cells of [`wipe_coverage`], metres.
pub const COVERAGE_CELL_M: f64 = 0.01;

/// [`wipe_coverage`] refuses (fraction NaN) rectangles of more cells than this (a 10 m ×
/// 10 m board), e.g. from a marker placed far off by mistake.
pub const MAX_COVERAGE_CELLS: f64 = 1e6;

/// The marker names of the wipe task, in corner order (top-left, top-right, bottom-right,
/// bottom-left as seen by the robot).
pub const MARKERS: [&str; 4] = ["marker_1", "marker_2", "marker_3", "marker_4"];

/// A task taught by demonstration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    PickPlace,
    Wipe,
}

impl TaskKind {
    pub const ALL: [TaskKind; 2] = [TaskKind::PickPlace, TaskKind::Wipe];

    pub fn name(self) -> &'static str {
        match self {
            TaskKind::PickPlace => "pick_place",
            TaskKind::Wipe => "wipe",
        }
    }

    /// The objects every layout (and recording) of the task has, in layout order.
    pub fn objects(self) -> &'static [&'static str] {
        match self {
            TaskKind::PickPlace => &["table_a", "table_b", "mug"],
            TaskKind::Wipe => &MARKERS,
        }
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TaskKind {
    type Err = TeachError;
    fn from_str(s: &str) -> Result<Self> {
        TaskKind::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| TeachError::UnknownTask {
                name: s.to_string(),
                valid: TaskKind::ALL.map(TaskKind::name).join(", "),
            })
    }
}

/// Named object positions in the world frame, metres (see the module doc for what each
/// position means).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    pub objects: Vec<(String, [f64; 3])>,
}

impl Layout {
    pub fn get(&self, name: &str) -> Option<[f64; 3]> {
        self.objects
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, p)| *p)
    }

    /// [`Layout::get`] with an error naming the missing object.
    pub fn require(&self, name: &str) -> Result<[f64; 3]> {
        self.get(name)
            .ok_or_else(|| TeachError::MissingLayoutObject {
                object: name.to_string(),
                available: self.names().join(", "),
            })
    }

    pub fn names(&self) -> Vec<&str> {
        self.objects.iter().map(|(n, _)| n.as_str()).collect()
    }

    fn set(&mut self, name: &str, position: [f64; 3]) {
        if let Some((_, p)) = self.objects.iter_mut().find(|(n, _)| n == name) {
            *p = position;
        }
    }
}

/// The nominal layout of a task (module doc).
pub fn nominal_layout(task: TaskKind) -> Layout {
    match task {
        TaskKind::PickPlace => pick_place_layout([0.55, 0.30], [0.55, -0.30], [0.0, 0.0]),
        TaskKind::Wipe => board_layout([0.0, 0.975], [0.30, 0.25]),
    }
}

fn pick_place_layout(table_a: [f64; 2], table_b: [f64; 2], mug_offset: [f64; 2]) -> Layout {
    Layout {
        objects: vec![
            ("table_a".into(), [table_a[0], table_a[1], TABLE_TOP_Z_M]),
            ("table_b".into(), [table_b[0], table_b[1], TABLE_TOP_Z_M]),
            (
                "mug".into(),
                [
                    table_a[0] + mug_offset[0],
                    table_a[1] + mug_offset[1],
                    TABLE_TOP_Z_M + 0.5 * MUG_HEIGHT_M,
                ],
            ),
        ],
    }
}

/// Markers of an area with centre (y, z) and size (width along y, height along z).
fn board_layout(centre_yz: [f64; 2], size_yz: [f64; 2]) -> Layout {
    let (hw, hh) = (0.5 * size_yz[0], 0.5 * size_yz[1]);
    let [cy, cz] = centre_yz;
    let corners = [
        [cy + hw, cz + hh],
        [cy - hw, cz + hh],
        [cy - hw, cz - hh],
        [cy + hw, cz - hh],
    ];
    Layout {
        objects: MARKERS
            .iter()
            .zip(corners)
            .map(|(name, [y, z])| (name.to_string(), [BOARD_X_M, y, z]))
            .collect(),
    }
}

/// How far layouts vary around the nominal one between demonstrations (uniformly, ± half
/// widths in metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LayoutRanges {
    /// pick_place: each table's centre varies ± this in x and in y.
    pub table_xy_m: f64,
    /// pick_place: the mug's placement on table_a varies ± this in x and y about the table
    /// centre.
    pub mug_xy_m: f64,
    /// wipe: the area's centre varies ± this in y and in z.
    pub board_centre_m: f64,
    /// wipe: the area's width and height are scaled (independently) by a factor drawn from
    /// this interval.
    pub board_scale: (f64, f64),
}

/// The tables move more than the mug does on its table: a constraint to an object that does
/// not matter at some moment (table_b while grasping) is only seen to be loose when that
/// object moved independently across the demonstrations. With ±5 cm the tables' swap at
/// reproduction (a 60 cm change) still pulled the grasp 5-15 cm off the mug.
impl Default for LayoutRanges {
    fn default() -> Self {
        Self {
            table_xy_m: 0.08,
            mug_xy_m: 0.05,
            board_centre_m: 0.04,
            board_scale: (0.9, 1.1),
        }
    }
}

impl LayoutRanges {
    pub fn validate(&self) -> Result<()> {
        non_negative("table_xy_m", self.table_xy_m)?;
        non_negative("mug_xy_m", self.mug_xy_m)?;
        non_negative("board_centre_m", self.board_centre_m)?;
        positive("board_scale.0", self.board_scale.0)?;
        positive("board_scale.1", self.board_scale.1)?;
        if self.mug_xy_m + MUG_RADIUS_M > 0.5 * TABLE_SIZE_M {
            return Err(TeachError::InvalidConfig {
                field: "mug_xy_m",
                value: self.mug_xy_m,
                reason: "the mug would stand over the table's edge",
            });
        }
        if self.board_scale.0 > self.board_scale.1 {
            return Err(TeachError::InvalidConfig {
                field: "board_scale.0",
                value: self.board_scale.0,
                reason: "must not exceed board_scale.1",
            });
        }
        Ok(())
    }
}

/// Uniform in [lo, hi); never panics (hi < lo or NaN bounds give values outside or NaN —
/// validate the ranges first).
pub(crate) fn uniform(rng: &mut StdRng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// A layout drawn around the nominal one; the same seed gives the same layout. Call
/// [`LayoutRanges::validate`] for ranges from user input.
pub fn random_layout(task: TaskKind, ranges: &LayoutRanges, seed: u64) -> Layout {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut u = |half: f64| uniform(&mut rng, -half, half);
    match task {
        TaskKind::PickPlace => {
            let t = ranges.table_xy_m;
            let m = ranges.mug_xy_m;
            let a = [0.55 + u(t), 0.30 + u(t)];
            let b = [0.55 + u(t), -0.30 + u(t)];
            let mug = [u(m), u(m)];
            pick_place_layout(a, b, mug)
        }
        TaskKind::Wipe => {
            let c = ranges.board_centre_m;
            let centre = [u(c), 0.975 + u(c)];
            let (lo, hi) = ranges.board_scale;
            let sw = uniform(&mut rng, lo, hi);
            let sh = uniform(&mut rng, lo, hi);
            board_layout(centre, [0.30 * sw, 0.25 * sh])
        }
    }
}

/// table_a and table_b exchange places; the mug moves with table_a, keeping its offset on
/// it. A layout without both tables is returned unchanged.
pub fn swap_tables(layout: &Layout) -> Layout {
    let (Some(a), Some(b)) = (layout.get("table_a"), layout.get("table_b")) else {
        return layout.clone();
    };
    let mut out = layout.clone();
    out.set("table_a", b);
    out.set("table_b", a);
    if let Some(mug) = layout.get("mug") {
        out.set("mug", [0, 1, 2].map(|i| mug[i] + b[i] - a[i]));
    }
    out
}

/// The markers scaled by `factor` about the centre of their area, in y and z (they stay on
/// the board plane). Other objects are kept.
pub fn scale_board(layout: &Layout, factor: f64) -> Result<Layout> {
    positive("factor", factor)?;
    let markers = MARKERS
        .iter()
        .map(|m| layout.require(m))
        .collect::<Result<Vec<_>>>()?;
    let (cy, cz) = (
        markers.iter().map(|p| p[1]).sum::<f64>() / 4.0,
        markers.iter().map(|p| p[2]).sum::<f64>() / 4.0,
    );
    let mut out = layout.clone();
    for (name, p) in MARKERS.iter().zip(markers) {
        out.set(
            name,
            [p[0], cy + factor * (p[1] - cy), cz + factor * (p[2] - cz)],
        );
    }
    Ok(out)
}

/// Horizontal distance (x-y) of the mug's final position from table_b's top centre, metres.
/// NaN when the layout has no table_b.
pub fn placement_error_m(task_layout: &Layout, mug_final: [f64; 3]) -> f64 {
    match task_layout.get("table_b") {
        Some(b) => (mug_final[0] - b[0]).hypot(mug_final[1] - b[1]),
        None => f64::NAN,
    }
}

/// Result of [`wipe_coverage`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    /// Fraction (0..1) of the 1 cm cells of the markers' rectangle whose centre the tool's
    /// footprint swept while in contact.
    pub fraction: f64,
    /// Farthest distance (in the board plane) of the tool outside the rectangle while in
    /// contact, metres; 0 if it stayed inside (or never touched).
    pub outside_max_m: f64,
    /// Fraction of the path's samples in contact with the board.
    pub contact_fraction: f64,
}

/// How well a tool path cleaned the area marked by `markers` (the objects whose names start
/// with `marker`; all objects if none does). The board plane is at the markers' mean x; the
/// rectangle is their bounding box in y and z, divided into [`COVERAGE_CELL_M`] cells. A
/// sample is in contact when within `contact_tolerance_m` of the plane; between two
/// consecutive samples in contact the footprint (a disc of `sponge_radius_m` in the plane)
/// sweeps the segment joining them. No markers or no path: all zeros; non-finite marker
/// positions or a rectangle of more than [`MAX_COVERAGE_CELLS`] cells: fraction NaN.
pub fn wipe_coverage(
    markers: &Layout,
    tool_path_m: &[[f64; 3]],
    sponge_radius_m: f64,
    contact_tolerance_m: f64,
) -> Coverage {
    let zero = Coverage {
        fraction: 0.0,
        outside_max_m: 0.0,
        contact_fraction: 0.0,
    };
    let mut points: Vec<[f64; 3]> = markers
        .objects
        .iter()
        .filter(|(n, _)| n.starts_with("marker"))
        .map(|(_, p)| *p)
        .collect();
    if points.is_empty() {
        points = markers.objects.iter().map(|(_, p)| *p).collect();
    }
    if points.is_empty() || tool_path_m.is_empty() {
        return zero;
    }
    let plane_x = points.iter().map(|p| p[0]).sum::<f64>() / points.len() as f64;
    let (y0, y1) = min_max(points.iter().map(|p| p[1]));
    let (z0, z1) = min_max(points.iter().map(|p| p[2]));
    let (cells_y, cells_z) = ((y1 - y0) / COVERAGE_CELL_M, (z1 - z0) / COVERAGE_CELL_M);
    if !(plane_x.is_finite() && cells_y.is_finite() && cells_z.is_finite())
        || cells_y * cells_z > MAX_COVERAGE_CELLS
    {
        return Coverage {
            fraction: f64::NAN,
            ..zero
        };
    }
    let ny = (cells_y.round() as usize).max(1);
    let nz = (cells_z.round() as usize).max(1);
    let (cell_y, cell_z) = ((y1 - y0) / ny as f64, (z1 - z0) / nz as f64);
    let r = sponge_radius_m.max(0.0);
    let contact: Vec<bool> = tool_path_m
        .iter()
        .map(|p| (p[0] - plane_x).abs() <= contact_tolerance_m)
        .collect();
    let mut swept = vec![false; ny * nz];
    let mut outside_max_m: f64 = 0.0;
    for (k, p) in tool_path_m.iter().enumerate() {
        if !contact[k] {
            continue;
        }
        let dy = (y0 - p[1]).max(p[1] - y1).max(0.0);
        let dz = (z0 - p[2]).max(p[2] - z1).max(0.0);
        outside_max_m = outside_max_m.max(dy.hypot(dz));
        // The segment to the next sample in contact, or the point itself.
        let q = if k + 1 < tool_path_m.len() && contact[k + 1] {
            tool_path_m[k + 1]
        } else {
            *p
        };
        let a = [p[1], p[2]];
        let b = [q[1], q[2]];
        let lo_y = a[0].min(b[0]) - r;
        let hi_y = a[0].max(b[0]) + r;
        let lo_z = a[1].min(b[1]) - r;
        let hi_z = a[1].max(b[1]) + r;
        let i0 = (((lo_y - y0) / cell_y - 0.5).ceil().max(0.0)) as usize;
        let j0 = (((lo_z - z0) / cell_z - 0.5).ceil().max(0.0)) as usize;
        let mut i = i0;
        while i < ny {
            let cy = y0 + (i as f64 + 0.5) * cell_y;
            if cy > hi_y {
                break;
            }
            let mut j = j0;
            while j < nz {
                let cz = z0 + (j as f64 + 0.5) * cell_z;
                if cz > hi_z {
                    break;
                }
                if segment_distance([cy, cz], a, b) <= r {
                    swept[i * nz + j] = true;
                }
                j += 1;
            }
            i += 1;
        }
    }
    Coverage {
        fraction: swept.iter().filter(|&&s| s).count() as f64 / swept.len() as f64,
        outside_max_m,
        contact_fraction: contact.iter().filter(|&&c| c).count() as f64 / contact.len() as f64,
    }
}

fn min_max(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

/// Distance from `p` to the segment `a`–`b` in the plane.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let s = if len2 > 0.0 {
        ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (ap[0] - s * ab[0]).hypot(ap[1] - s * ab[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_name_lists_valid_ones() {
        for t in TaskKind::ALL {
            assert_eq!(t.to_string().parse::<TaskKind>().unwrap(), t);
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(json, format!("\"{}\"", t.name()));
        }
        let err = "pour".parse::<TaskKind>().unwrap_err().to_string();
        assert!(err.contains("pour") && err.contains("pick_place") && err.contains("wipe"));
    }

    #[test]
    fn nominal_layouts_match_the_scene() {
        let l = nominal_layout(TaskKind::PickPlace);
        assert_eq!(l.get("table_a"), Some([0.55, 0.30, 0.70]));
        assert_eq!(l.get("table_b"), Some([0.55, -0.30, 0.70]));
        assert_eq!(l.get("mug"), Some([0.55, 0.30, 0.75]));
        let w = nominal_layout(TaskKind::Wipe);
        let m1 = w.get("marker_1").unwrap();
        let m3 = w.get("marker_3").unwrap();
        assert!((m1[1] - 0.15).abs() < 1e-12 && (m1[2] - 1.10).abs() < 1e-12);
        assert!((m3[1] + 0.15).abs() < 1e-12 && (m3[2] - 0.85).abs() < 1e-12);
        assert!(w.objects.iter().all(|(_, p)| p[0] == BOARD_X_M));
        assert!(matches!(
            w.require("mug"),
            Err(TeachError::MissingLayoutObject { .. })
        ));
    }

    #[test]
    fn random_layouts_are_deterministic_and_within_ranges() {
        let r = LayoutRanges::default();
        r.validate().unwrap();
        for seed in 0..50 {
            let l = random_layout(TaskKind::PickPlace, &r, seed);
            assert_eq!(l, random_layout(TaskKind::PickPlace, &r, seed));
            let a = l.get("table_a").unwrap();
            let b = l.get("table_b").unwrap();
            let mug = l.get("mug").unwrap();
            let (t, m) = (r.table_xy_m, r.mug_xy_m);
            assert!((a[0] - 0.55).abs() <= t && (a[1] - 0.30).abs() <= t);
            assert!((b[0] - 0.55).abs() <= t && (b[1] + 0.30).abs() <= t);
            assert!((mug[0] - a[0]).abs() <= m && (mug[1] - a[1]).abs() <= m);
            assert_eq!(mug[2], 0.75);
            let w = random_layout(TaskKind::Wipe, &r, seed);
            let m1 = w.get("marker_1").unwrap();
            let m3 = w.get("marker_3").unwrap();
            let (width, height) = (m1[1] - m3[1], m1[2] - m3[2]);
            assert!((0.27..=0.33).contains(&width) && (0.225..=0.275).contains(&height));
            let (cy, cz) = (0.5 * (m1[1] + m3[1]), 0.5 * (m1[2] + m3[2]));
            assert!(cy.abs() <= 0.04 && (cz - 0.975).abs() <= 0.04);
        }
        assert_ne!(
            random_layout(TaskKind::PickPlace, &r, 1),
            random_layout(TaskKind::PickPlace, &r, 2)
        );
        let bad = LayoutRanges { mug_xy_m: 0.2, ..r };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn swapping_tables_moves_the_mug_with_table_a() {
        let l = random_layout(TaskKind::PickPlace, &LayoutRanges::default(), 7);
        let s = swap_tables(&l);
        assert_eq!(s.get("table_a"), l.get("table_b"));
        assert_eq!(s.get("table_b"), l.get("table_a"));
        let (m0, a0) = (l.get("mug").unwrap(), l.get("table_a").unwrap());
        let (m1, a1) = (s.get("mug").unwrap(), s.get("table_a").unwrap());
        for i in 0..3 {
            assert!(((m1[i] - a1[i]) - (m0[i] - a0[i])).abs() < 1e-12);
        }
        let w = nominal_layout(TaskKind::Wipe);
        assert_eq!(swap_tables(&w), w);
    }

    #[test]
    fn scaling_the_board_keeps_its_centre() {
        let w = nominal_layout(TaskKind::Wipe);
        let s = scale_board(&w, 1.2).unwrap();
        let m1 = s.get("marker_1").unwrap();
        let m3 = s.get("marker_3").unwrap();
        assert!((m1[1] - m3[1] - 0.36).abs() < 1e-12);
        assert!((m1[2] - m3[2] - 0.30).abs() < 1e-12);
        assert!((0.5 * (m1[2] + m3[2]) - 0.975).abs() < 1e-12);
        assert_eq!(m1[0], BOARD_X_M);
        assert!(scale_board(&w, 0.0).is_err());
        assert!(scale_board(&nominal_layout(TaskKind::PickPlace), 1.0).is_err());
    }

    #[test]
    fn placement_error_is_horizontal() {
        let l = nominal_layout(TaskKind::PickPlace);
        assert!((placement_error_m(&l, [0.58, -0.26, 0.9]) - 0.05).abs() < 1e-12);
        assert!(placement_error_m(&nominal_layout(TaskKind::Wipe), [0.0; 3]).is_nan());
    }

    /// Brute force: every cell centre against every in-contact sample and segment.
    fn brute_force(markers: &Layout, path: &[[f64; 3]], r: f64, tol: f64) -> f64 {
        let pts: Vec<[f64; 3]> = markers.objects.iter().map(|(_, p)| *p).collect();
        let x = pts.iter().map(|p| p[0]).sum::<f64>() / pts.len() as f64;
        let (y0, y1) = min_max(pts.iter().map(|p| p[1]));
        let (z0, z1) = min_max(pts.iter().map(|p| p[2]));
        let ny = ((y1 - y0) / 0.01).round() as usize;
        let nz = ((z1 - z0) / 0.01).round() as usize;
        let on = |p: &[f64; 3]| (p[0] - x).abs() <= tol;
        let mut hit = 0;
        for i in 0..ny {
            for j in 0..nz {
                let c = [
                    y0 + (i as f64 + 0.5) * (y1 - y0) / ny as f64,
                    z0 + (j as f64 + 0.5) * (z1 - z0) / nz as f64,
                ];
                let covered = (0..path.len()).any(|k| {
                    let p = path[k];
                    if !on(&p) {
                        return false;
                    }
                    let q = if k + 1 < path.len() && on(&path[k + 1]) {
                        path[k + 1]
                    } else {
                        p
                    };
                    segment_distance(c, [p[1], p[2]], [q[1], q[2]]) <= r
                });
                hit += usize::from(covered);
            }
        }
        hit as f64 / (ny * nz) as f64
    }

    fn small_board() -> Layout {
        // A 10 × 6 cm area: 60 cells.
        board_layout([0.0, 1.0], [0.10, 0.06])
    }

    #[test]
    fn coverage_of_hand_made_paths() {
        let b = small_board();
        // Far from the plane: nothing.
        let away = [[BOARD_X_M - 0.1, 0.0, 1.0]];
        let c = wipe_coverage(&b, &away, 0.05, 0.01);
        assert_eq!(
            (c.fraction, c.contact_fraction, c.outside_max_m),
            (0.0, 0.0, 0.0)
        );
        // One touch at the centre with a huge sponge: everything.
        let c = wipe_coverage(&b, &[[BOARD_X_M, 0.0, 1.0]], 0.2, 0.01);
        assert_eq!(c.fraction, 1.0);
        assert_eq!(c.contact_fraction, 1.0);
        // A horizontal stroke along the middle with a 1.6 cm sponge: rows within 1.6 cm of
        // z = 1.0 are the two rows either side (centres at ±0.5 and ±1.5 cm): 4 of 6 rows.
        let stroke: Vec<[f64; 3]> = (0..=10)
            .map(|k| [BOARD_X_M + 0.002, -0.05 + 0.01 * k as f64, 1.0])
            .collect();
        let c = wipe_coverage(&b, &stroke, 0.016, 0.005);
        assert!((c.fraction - 4.0 / 6.0).abs() < 1e-12, "{c:?}");
        assert!((c.fraction - brute_force(&b, &stroke, 0.016, 0.005)).abs() < 1e-12);
        // The same stroke sampled sparsely (segments still sweep), then leaving the board
        // 4 cm beyond the right edge while in contact, then lifting off.
        let mut path = vec![
            [BOARD_X_M, -0.05, 1.0],
            [BOARD_X_M, 0.05, 1.0],
            [BOARD_X_M, 0.09, 1.0],
            [BOARD_X_M - 0.2, 0.2, 1.0],
        ];
        let c = wipe_coverage(&b, &path, 0.016, 0.005);
        assert!((c.fraction - 4.0 / 6.0).abs() < 1e-12);
        assert!((c.outside_max_m - 0.04).abs() < 1e-12);
        assert!((c.contact_fraction - 0.75).abs() < 1e-12);
        // Random-ish zig-zags agree with brute force.
        for k in 0..40 {
            let f = k as f64;
            path.push([
                BOARD_X_M + 0.004 * (f * 1.3).sin(),
                0.07 * (f * 0.7).sin(),
                1.0 + 0.04 * (f * 0.45).cos(),
            ]);
        }
        for r in [0.0, 0.004, 0.011, 0.03] {
            let c = wipe_coverage(&b, &path, r, 0.003);
            assert!((c.fraction - brute_force(&b, &path, r, 0.003)).abs() < 1e-12);
        }
        assert_eq!(wipe_coverage(&b, &[], 0.1, 0.1).fraction, 0.0);
        let mut far = b.clone();
        far.objects[0].1[1] = 1e9;
        assert!(wipe_coverage(&far, &path, 0.01, 0.01).fraction.is_nan());
        far.objects[0].1[1] = f64::INFINITY;
        assert!(wipe_coverage(&far, &path, 0.01, 0.01).fraction.is_nan());
    }
}
