//! Parsers for the plain-text joint tables of the recorded data set (`robots/`) (PR2 torso + arms, Cody's
//! Meka KDL chain, the Schunk LWA). They take the file contents, not a path: this crate does
//! no IO. Tests use them to prove that [`crate::robots`] matches the tables.

use serde::{Deserialize, Serialize};

#[derive(thiserror::Error, Debug, Clone, PartialEq)]
#[error("line {line}: {reason}: `{text}`")]
pub struct ParseError {
    /// 1-based line number.
    pub line: usize,
    pub reason: String,
    pub text: String,
}

fn err(line: usize, text: &str, reason: impl Into<String>) -> ParseError {
    ParseError {
        line,
        reason: reason.into(),
        text: text.to_string(),
    }
}

fn parse_f64(s: &str, line: usize, text: &str) -> Result<f64, ParseError> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| err(line, text, format!("`{s}` is not a number")))
}

fn parse_vec3(parts: &[&str], line: usize, text: &str) -> Result<[f64; 3], ParseError> {
    if parts.len() != 3 {
        return Err(err(
            line,
            text,
            format!("expected 3 numbers, got {}", parts.len()),
        ));
    }
    Ok([
        parse_f64(parts[0], line, text)?,
        parse_f64(parts[1], line, text)?,
        parse_f64(parts[2], line, text)?,
    ])
}

/// URDF joint type as written in the PR2 table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pr2JointType {
    Prismatic,
    Revolute,
    Continuous,
    Fixed,
}

/// One row of `pr2_arm_joint_table.txt`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pr2JointRow {
    pub name: String,
    pub joint_type: Pr2JointType,
    pub parent: String,
    pub child: String,
    pub xyz_m: [f64; 3],
    pub rpy_rad: [f64; 3],
    /// `None` for fixed joints.
    pub axis: Option<[f64; 3]>,
    /// `None` for continuous and fixed joints.
    pub limits: Option<[f64; 2]>,
    pub effort: Option<f64>,
    pub velocity: Option<f64>,
}

/// Parses the PR2 table: `name type parent->child xyz=x y z rpy=r p y axis=x y z lim=[lo,hi]
/// eff=E vel=V`, one joint per line.
pub fn parse_pr2_table(text: &str) -> Result<Vec<Pr2JointRow>, ParseError> {
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut head = line.split_whitespace();
        let (Some(name), Some(kind), Some(link_pair)) = (head.next(), head.next(), head.next())
        else {
            return Err(err(line_no, raw, "expected `name type parent->child ...`"));
        };
        let joint_type = match kind {
            "prismatic" => Pr2JointType::Prismatic,
            "revolute" => Pr2JointType::Revolute,
            "continuous" => Pr2JointType::Continuous,
            "fixed" => Pr2JointType::Fixed,
            other => return Err(err(line_no, raw, format!("unknown joint type `{other}`"))),
        };
        let (parent, child) = link_pair
            .split_once("->")
            .ok_or_else(|| err(line_no, raw, "expected `parent->child`"))?;
        // Values follow `key=`; a value runs until the next `key=`.
        let field = |key: &str| -> Result<String, ParseError> {
            let start = line
                .find(&format!(" {key}="))
                .ok_or_else(|| err(line_no, raw, format!("missing `{key}=`")))?
                + key.len()
                + 2;
            let rest = &line[start..];
            let end = ["xyz=", "rpy=", "axis=", "lim=", "eff=", "vel="]
                .iter()
                .filter_map(|k| rest.find(&format!(" {k}")))
                .min()
                .unwrap_or(rest.len());
            Ok(rest[..end].trim().to_string())
        };
        let xyz = field("xyz")?;
        let rpy = field("rpy")?;
        let axis = field("axis")?;
        let lim = field("lim")?;
        let eff = field("eff")?;
        let vel = field("vel")?;
        let xyz_m = parse_vec3(&xyz.split_whitespace().collect::<Vec<_>>(), line_no, raw)?;
        let rpy_rad = parse_vec3(&rpy.split_whitespace().collect::<Vec<_>>(), line_no, raw)?;
        let axis = if axis == "-" {
            None
        } else {
            Some(parse_vec3(
                &axis.split_whitespace().collect::<Vec<_>>(),
                line_no,
                raw,
            )?)
        };
        let lim_inner = lim
            .strip_prefix('[')
            .and_then(|s| s.strip_suffix(']'))
            .ok_or_else(|| err(line_no, raw, "expected `lim=[lo,hi]`"))?;
        let (lo, hi) = lim_inner
            .split_once(',')
            .ok_or_else(|| err(line_no, raw, "expected `lim=[lo,hi]`"))?;
        let limits = match (lo.trim(), hi.trim()) {
            ("None", "None") | ("", "") => None,
            (lo, hi) => Some([parse_f64(lo, line_no, raw)?, parse_f64(hi, line_no, raw)?]),
        };
        let opt = |s: &str| {
            if s.is_empty() {
                Ok(None)
            } else {
                parse_f64(s, line_no, raw).map(Some)
            }
        };
        rows.push(Pr2JointRow {
            name: name.to_string(),
            joint_type,
            parent: parent.to_string(),
            child: child.to_string(),
            xyz_m,
            rpy_rad,
            axis,
            limits,
            effort: opt(&eff)?,
            velocity: opt(&vel)?,
        });
    }
    Ok(rows)
}

/// KDL rotation axis of a Cody segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum KdlAxis {
    RotX,
    RotY,
    RotZ,
}

impl KdlAxis {
    pub fn unit(self) -> [f64; 3] {
        match self {
            KdlAxis::RotX => [1.0, 0.0, 0.0],
            KdlAxis::RotY => [0.0, 1.0, 0.0],
            KdlAxis::RotZ => [0.0, 0.0, 1.0],
        }
    }
}

/// One KDL segment of Cody's arm: a joint, then a fixed translation to the next joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CodySegmentRow {
    /// 1-based segment number of the table.
    pub segment: usize,
    pub kdl_axis: KdlAxis,
    pub right_translation_m: [f64; 3],
    pub left_translation_m: [f64; 3],
}

/// The whole Cody table: segments and the Meka-convention limits in degrees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CodyTable {
    pub segments: Vec<CodySegmentRow>,
    /// `L_ee`, the wrist stub length the last segment refers to, metres.
    pub l_ee_m: f64,
    pub right_min_deg: Vec<f64>,
    pub right_max_deg: Vec<f64>,
    pub left_min_deg: Vec<f64>,
    pub left_max_deg: Vec<f64>,
}

/// Parses `cody_arm_joint_table.txt`: `seg RotA (x, y, z) (x, y, z) [with L_ee = ... = v]`
/// rows and `# right max: ...` style limit comments.
pub fn parse_cody_table(text: &str) -> Result<CodyTable, ParseError> {
    // (segment, axis, right tuple, left tuple, line number, line) until L_ee is known.
    type RawSegment = (usize, KdlAxis, [String; 3], [String; 3], usize, String);
    let mut raw_segments: Vec<RawSegment> = Vec::new();
    let mut l_ee_m = None;
    let mut limits: [Option<Vec<f64>>; 4] = [None, None, None, None];
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if let Some(comment) = line.strip_prefix('#') {
            let comment = comment.trim();
            for (k, key) in ["right max:", "right min:", "left  max:", "left  min:"]
                .iter()
                .enumerate()
            {
                if let Some(vals) = comment.strip_prefix(key) {
                    let v: Result<Vec<f64>, _> = vals
                        .split_whitespace()
                        .map(|t| parse_f64(t.trim_end_matches('.'), line_no, raw))
                        .collect();
                    limits[k] = Some(v?);
                }
            }
            continue;
        }
        let (seg, rest) = line
            .split_once(char::is_whitespace)
            .ok_or_else(|| err(line_no, raw, "expected a segment row"))?;
        let segment: usize = seg
            .parse()
            .map_err(|_| err(line_no, raw, "segment number expected"))?;
        let rest = rest.trim();
        let (axis, rest) = rest
            .split_once(char::is_whitespace)
            .ok_or_else(|| err(line_no, raw, "axis expected"))?;
        let kdl_axis = match axis {
            "RotX" => KdlAxis::RotX,
            "RotY" => KdlAxis::RotY,
            "RotZ" => KdlAxis::RotZ,
            other => return Err(err(line_no, raw, format!("unknown axis `{other}`"))),
        };
        let mut tuples = Vec::new();
        let mut s = rest;
        while tuples.len() < 2 {
            let open = s
                .find('(')
                .ok_or_else(|| err(line_no, raw, "two (x, y, z) tuples expected"))?;
            let close = s[open..]
                .find(')')
                .ok_or_else(|| err(line_no, raw, "unclosed tuple"))?
                + open;
            let parts: Vec<String> = s[open + 1..close]
                .split(',')
                .map(|p| p.trim().to_string())
                .collect();
            if parts.len() != 3 {
                return Err(err(line_no, raw, "tuple of 3 expected"));
            }
            tuples.push([parts[0].clone(), parts[1].clone(), parts[2].clone()]);
            s = &s[close + 1..];
        }
        if let Some(pos) = s.find("L_ee") {
            let value = s[pos..]
                .rsplit('=')
                .next()
                .unwrap_or("")
                .split_whitespace()
                .next()
                .unwrap_or("");
            l_ee_m = Some(parse_f64(value, line_no, raw)?);
        }
        let [right, left]: [[String; 3]; 2] = tuples.try_into().expect("two tuples");
        raw_segments.push((segment, kdl_axis, right, left, line_no, raw.to_string()));
    }
    let l_ee = l_ee_m;
    let resolve = |tok: &str, line_no: usize, raw: &str| -> Result<f64, ParseError> {
        match tok {
            "L_ee" => l_ee.ok_or_else(|| err(line_no, raw, "L_ee used but never defined")),
            "-L_ee" => l_ee
                .map(|v| -v)
                .ok_or_else(|| err(line_no, raw, "L_ee used but never defined")),
            t => parse_f64(t, line_no, raw),
        }
    };
    let mut segments = Vec::new();
    for (segment, kdl_axis, right, left, line_no, raw) in raw_segments {
        let conv = |t: &[String; 3]| -> Result<[f64; 3], ParseError> {
            Ok([
                resolve(&t[0], line_no, &raw)?,
                resolve(&t[1], line_no, &raw)?,
                resolve(&t[2], line_no, &raw)?,
            ])
        };
        segments.push(CodySegmentRow {
            segment,
            kdl_axis,
            right_translation_m: conv(&right)?,
            left_translation_m: conv(&left)?,
        });
    }
    let missing = |name: &str| err(0, "", format!("limit line `{name}` missing"));
    let [rmax, rmin, lmax, lmin] = limits;
    Ok(CodyTable {
        segments,
        l_ee_m: l_ee.ok_or_else(|| err(0, "", "L_ee not defined"))?,
        right_max_deg: rmax.ok_or_else(|| missing("right max"))?,
        right_min_deg: rmin.ok_or_else(|| missing("right min"))?,
        left_max_deg: lmax.ok_or_else(|| missing("left max"))?,
        left_min_deg: lmin.ok_or_else(|| missing("left min"))?,
    })
}

/// One row of `schunk_lwa_joint_table.txt` (axis is +z for every joint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SchunkJointRow {
    pub name: String,
    pub xyz_m: [f64; 3],
    pub rpy_rad: [f64; 3],
    pub limits: [f64; 2],
    pub effort: f64,
    pub velocity: f64,
}

/// Parses the Schunk table: `name x y z r p y lower upper effort vel`.
pub fn parse_schunk_table(text: &str) -> Result<Vec<SchunkJointRow>, ParseError> {
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.len() != 11 {
            return Err(err(
                line_no,
                raw,
                format!("expected 11 columns, got {}", t.len()),
            ));
        }
        let n: Result<Vec<f64>, _> = t[1..].iter().map(|s| parse_f64(s, line_no, raw)).collect();
        let n = n?;
        rows.push(SchunkJointRow {
            name: t[0].to_string(),
            xyz_m: [n[0], n[1], n[2]],
            rpy_rad: [n[3], n[4], n[5]],
            limits: [n[6], n[7]],
            effort: n[8],
            velocity: n[9],
        });
    }
    Ok(rows)
}
