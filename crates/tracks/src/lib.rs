//! Track file formats of CONTRACT.md, read line by line from any `BufRead` with bounded
//! memory: one-link tracks (the original articulation stack's whitespace-separated logs with
//! 3, 7 or 9 columns, or CSV with a header naming `x,y,z[,qx,qy,qz,qw]` and optional `t`) and
//! multi-part tracks (CSV `t,part,x,y,z[,qx,qy,qz,qw]`). Every error names the line and, when
//! one is to blame, the field; quaternions are normalised when their norm is within
//! [`QUATERNION_NORM_TOLERANCE`] of 1 and rejected otherwise.

use std::io::{BufRead, Read};

/// How far a quaternion's norm may be from 1 and still be normalised rather than rejected.
pub const QUATERNION_NORM_TOLERANCE: f64 = 0.01;

/// Longest accepted line; longer ones are an error rather than an unbounded allocation.
pub const MAX_LINE_BYTES: usize = 64 * 1024;

#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    #[error("line {line}: read failed: {source}")]
    Io {
        line: usize,
        #[source]
        source: std::io::Error,
    },
    #[error("line {line}, field {field}: {message}")]
    Field {
        line: usize,
        field: String,
        message: String,
    },
    #[error("line {line}: {message}")]
    Line { line: usize, message: String },
    #[error("line {line}: no observations in the file")]
    Empty { line: usize },
}

impl TrackError {
    /// The 1-based line the error is about.
    pub fn line(&self) -> usize {
        match self {
            TrackError::Io { line, .. }
            | TrackError::Field { line, .. }
            | TrackError::Line { line, .. }
            | TrackError::Empty { line } => *line,
        }
    }
}

/// One observation of a link: the moving part in the frame of the fixed part.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkRecord {
    pub line: usize,
    pub t_s: Option<f64>,
    pub position_m: [f64; 3],
    /// Unit quaternion `[qx, qy, qz, qw]`, `None` for position-only tracks.
    pub orientation_xyzw: Option<[f64; 4]>,
}

impl LinkRecord {
    /// `[x, y, z]` or `[x, y, z, qx, qy, qz, qw]`.
    pub fn values(&self) -> Vec<f64> {
        let mut v = self.position_m.to_vec();
        if let Some(q) = self.orientation_xyzw {
            v.extend_from_slice(&q);
        }
        v
    }
}

/// One row of a multi-part track.
#[derive(Clone, Debug, PartialEq)]
pub struct PartRecord {
    pub line: usize,
    pub t_s: f64,
    pub part: String,
    pub position_m: [f64; 3],
    pub orientation_xyzw: Option<[f64; 4]>,
}

/// Reads lines with a length bound, counting them, skipping blanks and `#` comments.
struct Lines<R> {
    reader: R,
    line_no: usize,
    buf: Vec<u8>,
}

impl<R: BufRead> Lines<R> {
    fn new(reader: R) -> Self {
        Self {
            reader,
            line_no: 0,
            buf: Vec::with_capacity(256),
        }
    }

    /// The next meaningful line (trimmed), or `None` at the end.
    fn next_line(&mut self) -> Result<Option<(usize, String)>, TrackError> {
        loop {
            self.buf.clear();
            self.line_no += 1;
            let line = self.line_no;
            let n = (&mut self.reader)
                .take(MAX_LINE_BYTES as u64 + 1)
                .read_until(b'\n', &mut self.buf)
                .map_err(|source| TrackError::Io { line, source })?;
            if n == 0 {
                self.line_no -= 1;
                return Ok(None);
            }
            // The bound is on the text; the `\n` that ends a line of exactly the bound is fine.
            let ended = self.buf.last() == Some(&b'\n');
            if self.buf.len() - usize::from(ended) > MAX_LINE_BYTES {
                // Discard the rest of the line, in bounded chunks, so that a reader that goes on
                // after the error numbers the following lines right.
                let mut ended = ended;
                while !ended {
                    self.buf.clear();
                    let n = (&mut self.reader)
                        .take(MAX_LINE_BYTES as u64)
                        .read_until(b'\n', &mut self.buf)
                        .map_err(|source| TrackError::Io { line, source })?;
                    ended = n == 0 || self.buf.last() == Some(&b'\n');
                }
                return Err(TrackError::Line {
                    line,
                    message: format!("longer than {MAX_LINE_BYTES} bytes"),
                });
            }
            let text = std::str::from_utf8(&self.buf).map_err(|_| TrackError::Line {
                line,
                message: "not valid UTF-8 text".into(),
            })?;
            // Spreadsheet exports often start with a UTF-8 byte order mark, which `trim` keeps.
            let text = if line == 1 {
                text.strip_prefix('\u{feff}').unwrap_or(text)
            } else {
                text
            };
            let text = text.trim();
            if text.is_empty() || text.starts_with('#') {
                continue;
            }
            return Ok(Some((line, text.to_string())));
        }
    }
}

fn parse_number(token: &str, line: usize, field: &str) -> Result<f64, TrackError> {
    let v: f64 = token.trim().parse().map_err(|_| TrackError::Field {
        line,
        field: field.to_string(),
        message: format!("'{}' is not a number", token.trim()),
    })?;
    if !v.is_finite() {
        return Err(TrackError::Field {
            line,
            field: field.to_string(),
            message: format!("'{}' is not finite", token.trim()),
        });
    }
    Ok(v)
}

fn check_quaternion(q: [f64; 4], line: usize) -> Result<[f64; 4], TrackError> {
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(TrackError::Field {
            line,
            field: "qx,qy,qz,qw".into(),
            message: format!(
                "quaternion norm {norm:.6} is not within {QUATERNION_NORM_TOLERANCE} of 1"
            ),
        });
    }
    Ok([q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm])
}

const TEXT_FIELDS: [&str; 9] = ["x", "y", "z", "qx", "qy", "qz", "qw", "width", "height"];

#[derive(Clone, Debug)]
enum LinkFormat {
    /// Whitespace-separated numbers, this many columns.
    Text(usize),
    /// CSV: the column index of each field and the number of columns.
    Csv {
        t: Option<usize>,
        xyz: [usize; 3],
        quat: Option<[usize; 4]>,
        columns: usize,
    },
}

fn split_fields(text: &str) -> Vec<&str> {
    if text.contains(',') {
        text.split(',').map(str::trim).collect()
    } else {
        text.split_whitespace().collect()
    }
}

fn looks_numeric(token: &str) -> bool {
    token.trim().parse::<f64>().is_ok()
}

fn parse_link_header(fields: &[&str], line: usize) -> Result<LinkFormat, TrackError> {
    let names: Vec<String> = fields
        .iter()
        .map(|f| f.trim().to_ascii_lowercase())
        .collect();
    let find = |name: &str| -> Result<Option<usize>, TrackError> {
        let hits: Vec<usize> = names
            .iter()
            .enumerate()
            .filter(|(_, n)| *n == name)
            .map(|(i, _)| i)
            .collect();
        match hits.len() {
            0 => Ok(None),
            1 => Ok(Some(hits[0])),
            _ => Err(TrackError::Field {
                line,
                field: name.into(),
                message: "column named twice".into(),
            }),
        }
    };
    let mut xyz = [0usize; 3];
    for (i, name) in ["x", "y", "z"].iter().enumerate() {
        xyz[i] = find(name)?.ok_or_else(|| TrackError::Field {
            line,
            field: (*name).into(),
            message: format!(
                "header '{}' has no column '{name}' (need x,y,z)",
                fields.join(",")
            ),
        })?;
    }
    let q: Vec<Option<usize>> = ["qx", "qy", "qz", "qw"]
        .iter()
        .map(|n| find(n))
        .collect::<Result<_, _>>()?;
    let quat = match q.iter().filter(|c| c.is_some()).count() {
        0 => None,
        4 => Some([
            q[0].unwrap_or(0),
            q[1].unwrap_or(0),
            q[2].unwrap_or(0),
            q[3].unwrap_or(0),
        ]),
        _ => {
            return Err(TrackError::Field {
                line,
                field: "qx,qy,qz,qw".into(),
                message: "give all four quaternion columns or none".into(),
            });
        }
    };
    // The columns must come in the order the format names them: a swapped header is far more
    // likely a mistake than a deliberate permutation.
    let mut order: Vec<(usize, &str)> = vec![(xyz[0], "x"), (xyz[1], "y"), (xyz[2], "z")];
    if let Some(qc) = quat {
        order.extend([(qc[0], "qx"), (qc[1], "qy"), (qc[2], "qz"), (qc[3], "qw")]);
    }
    for w in order.windows(2) {
        if w[0].0 > w[1].0 {
            return Err(TrackError::Field {
                line,
                field: w[1].1.into(),
                message: format!(
                    "header in the wrong order: '{}' comes before '{}' (expected [t,]x,y,z[,qx,qy,qz,qw])",
                    w[1].1, w[0].1
                ),
            });
        }
    }
    Ok(LinkFormat::Csv {
        t: find("t")?,
        xyz,
        quat,
        columns: fields.len(),
    })
}

/// Streaming reader of a one-link track.
pub struct LinkReader<R> {
    lines: Lines<R>,
    format: Option<LinkFormat>,
    first_data_line: usize,
}

impl<R: BufRead> LinkReader<R> {
    pub fn new(reader: R) -> Self {
        Self {
            lines: Lines::new(reader),
            format: None,
            first_data_line: 0,
        }
    }

    /// Lines read so far.
    pub fn line(&self) -> usize {
        self.lines.line_no
    }

    fn next_record(&mut self) -> Result<Option<LinkRecord>, TrackError> {
        loop {
            let Some((line, text)) = self.lines.next_line()? else {
                return Ok(None);
            };
            let fields = split_fields(&text);
            let format = if let Some(f) = &self.format {
                f.clone()
            } else {
                if !looks_numeric(fields[0]) {
                    let f = parse_link_header(&fields, line)?;
                    self.format = Some(f);
                    continue;
                }
                if ![3, 7, 9].contains(&fields.len()) {
                    return Err(TrackError::Line {
                        line,
                        message: format!(
                            "{} columns; expected 3 (x y z), 7 (x y z qx qy qz qw) or 9 (plus width height)",
                            fields.len()
                        ),
                    });
                }
                let f = LinkFormat::Text(fields.len());
                self.format = Some(f.clone());
                self.first_data_line = line;
                f
            };
            return match format {
                LinkFormat::Text(cols) => {
                    if fields.len() != cols {
                        return Err(TrackError::Line {
                            line,
                            message: format!(
                                "{} columns, but line {} has {cols} (ragged file)",
                                fields.len(),
                                self.first_data_line
                            ),
                        });
                    }
                    let mut v = [0.0; 9];
                    for (i, tok) in fields.iter().enumerate() {
                        v[i] = parse_number(tok, line, TEXT_FIELDS[i])?;
                    }
                    let orientation_xyzw = if cols >= 7 {
                        Some(check_quaternion([v[3], v[4], v[5], v[6]], line)?)
                    } else {
                        None
                    };
                    Ok(Some(LinkRecord {
                        line,
                        t_s: None,
                        position_m: [v[0], v[1], v[2]],
                        orientation_xyzw,
                    }))
                }
                LinkFormat::Csv {
                    t,
                    xyz,
                    quat,
                    columns,
                } => {
                    if fields.len() != columns {
                        if !looks_numeric(fields[0]) {
                            return Err(TrackError::Line {
                                line,
                                message: "a second header line (or text where numbers belong)"
                                    .into(),
                            });
                        }
                        return Err(TrackError::Line {
                            line,
                            message: format!(
                                "{} columns, but the header has {columns} (ragged file)",
                                fields.len()
                            ),
                        });
                    }
                    let get = |i: usize, name: &str| parse_number(fields[i], line, name);
                    let position_m = [get(xyz[0], "x")?, get(xyz[1], "y")?, get(xyz[2], "z")?];
                    let orientation_xyzw = match quat {
                        Some(qc) => Some(check_quaternion(
                            [
                                get(qc[0], "qx")?,
                                get(qc[1], "qy")?,
                                get(qc[2], "qz")?,
                                get(qc[3], "qw")?,
                            ],
                            line,
                        )?),
                        None => None,
                    };
                    let t_s = t.map(|i| get(i, "t")).transpose()?;
                    Ok(Some(LinkRecord {
                        line,
                        t_s,
                        position_m,
                        orientation_xyzw,
                    }))
                }
            };
        }
    }
}

impl<R: BufRead> Iterator for LinkReader<R> {
    type Item = Result<LinkRecord, TrackError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_record().transpose()
    }
}

/// Keeps an evenly thinned, order-preserving subset of at most `2·cap` records of a stream of
/// unknown length: when full, every other record is dropped and the stride doubles.
pub struct Thinning<T> {
    cap: usize,
    stride: usize,
    seen: usize,
    kept: Vec<T>,
}

impl<T> Thinning<T> {
    pub fn new(cap: usize) -> Self {
        Self {
            cap: cap.max(1),
            stride: 1,
            seen: 0,
            kept: Vec::new(),
        }
    }

    pub fn push(&mut self, item: T) {
        if self.seen.is_multiple_of(self.stride) {
            self.kept.push(item);
            if self.kept.len() >= self.cap.saturating_mul(2) {
                let mut i = 0;
                self.kept.retain(|_| {
                    i += 1;
                    (i - 1) % 2 == 0
                });
                self.stride *= 2;
            }
        }
        self.seen += 1;
    }

    /// Records offered so far.
    pub fn seen(&self) -> usize {
        self.seen
    }

    pub fn into_vec(self) -> Vec<T> {
        self.kept
    }
}

/// A whole one-link track read into memory, thinned to at most `2·max_records` evenly spaced
/// records (pass `usize::MAX` to keep everything). Returns the records and how many were read.
pub fn read_link_track<R: BufRead>(
    reader: R,
    max_records: usize,
) -> Result<(Vec<LinkRecord>, usize), TrackError> {
    let mut r = LinkReader::new(reader);
    let mut thin = Thinning::new(max_records);
    let mut with_orientation: Option<bool> = None;
    for rec in r.by_ref() {
        let rec = rec?;
        thin.push(rec);
    }
    let total = thin.seen();
    let records = thin.into_vec();
    if records.is_empty() {
        return Err(TrackError::Empty {
            line: r.line().max(1),
        });
    }
    for rec in &records {
        let has = rec.orientation_xyzw.is_some();
        if *with_orientation.get_or_insert(has) != has {
            return Err(TrackError::Line {
                line: rec.line,
                message: "mixes rows with and without orientation".into(),
            });
        }
    }
    Ok((records, total))
}

/// Streaming reader of a multi-part track (`t,part,x,y,z[,qx,qy,qz,qw]`).
pub struct PartsReader<R> {
    lines: Lines<R>,
    with_orientation: Option<bool>,
}

impl<R: BufRead> PartsReader<R> {
    pub fn new(reader: R) -> Self {
        Self {
            lines: Lines::new(reader),
            with_orientation: None,
        }
    }

    pub fn line(&self) -> usize {
        self.lines.line_no
    }

    fn next_record(&mut self) -> Result<Option<PartRecord>, TrackError> {
        let Some((line, text)) = self.lines.next_line()? else {
            return Ok(None);
        };
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        let Some(with_orientation) = self.with_orientation else {
            let names: Vec<String> = fields.iter().map(|f| f.to_ascii_lowercase()).collect();
            let w = match names.join(",").as_str() {
                "t,part,x,y,z" => false,
                "t,part,x,y,z,qx,qy,qz,qw" => true,
                other => {
                    let expected = ["t", "part", "x", "y", "z", "qx", "qy", "qz", "qw"];
                    let field = names
                        .iter()
                        .zip(expected)
                        .find(|(a, b)| a.as_str() != *b)
                        .map_or_else(
                            || other.to_string(),
                            |(a, b)| {
                                if a.is_empty() {
                                    b.to_string()
                                } else {
                                    a.clone()
                                }
                            },
                        );
                    return Err(TrackError::Field {
                        line,
                        field,
                        message: format!("header must be t,part,x,y,z[,qx,qy,qz,qw], got '{text}'"),
                    });
                }
            };
            self.with_orientation = Some(w);
            return self.next_record();
        };
        let cols = if with_orientation { 9 } else { 5 };
        if fields.len() != cols {
            return Err(TrackError::Line {
                line,
                message: format!(
                    "{} columns, but the header has {cols} (ragged file)",
                    fields.len()
                ),
            });
        }
        let t_s = parse_number(fields[0], line, "t")?;
        let part = fields[1].to_string();
        if part.is_empty() {
            return Err(TrackError::Field {
                line,
                field: "part".into(),
                message: "empty part name".into(),
            });
        }
        let position_m = [
            parse_number(fields[2], line, "x")?,
            parse_number(fields[3], line, "y")?,
            parse_number(fields[4], line, "z")?,
        ];
        let orientation_xyzw = if with_orientation {
            Some(check_quaternion(
                [
                    parse_number(fields[5], line, "qx")?,
                    parse_number(fields[6], line, "qy")?,
                    parse_number(fields[7], line, "qz")?,
                    parse_number(fields[8], line, "qw")?,
                ],
                line,
            )?)
        } else {
            None
        };
        Ok(Some(PartRecord {
            line,
            t_s,
            part,
            position_m,
            orientation_xyzw,
        }))
    }
}

impl<R: BufRead> Iterator for PartsReader<R> {
    type Item = Result<PartRecord, TrackError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_record().transpose()
    }
}

/// A whole multi-part track.
pub fn read_parts_track<R: BufRead>(reader: R) -> Result<Vec<PartRecord>, TrackError> {
    let mut r = PartsReader::new(reader);
    let mut out = Vec::new();
    for rec in r.by_ref() {
        out.push(rec?);
    }
    if out.is_empty() {
        return Err(TrackError::Empty {
            line: r.line().max(1),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(text: &str) -> Result<Vec<LinkRecord>, TrackError> {
        read_link_track(text.as_bytes(), usize::MAX).map(|r| r.0)
    }

    #[test]
    fn text_logs_with_3_7_and_9_columns() {
        assert_eq!(link("# c\n1 2 3\n\n4 5 6\n").unwrap().len(), 2);
        let r = link("1 2 3 0 0 0 1\n").unwrap();
        assert_eq!(r[0].orientation_xyzw, Some([0.0, 0.0, 0.0, 1.0]));
        let r = link("1 2 3 0 0 0 1 0.5 0.6\n").unwrap();
        assert_eq!(r[0].position_m, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn csv_with_header_and_time() {
        let r = link("t,x,y,z,qx,qy,qz,qw\n0.5,1,2,3,0,0,0,1\n").unwrap();
        assert_eq!(r[0].t_s, Some(0.5));
        assert_eq!(r[0].line, 2);
        let r = link("x,y,z\n1,2,3\n").unwrap();
        assert_eq!(r[0].orientation_xyzw, None);
    }

    #[test]
    fn bad_input_names_line_and_field() {
        let e = link("1 2 3\n4 nan 6\n").unwrap_err();
        assert_eq!(e.line(), 2);
        assert!(e.to_string().contains("field y"), "{e}");
        let e = link("1 2 3\n4 5\n").unwrap_err();
        assert!(e.to_string().contains("ragged"), "{e}");
        let e = link("1 2 3 0 0 0 2\n").unwrap_err();
        assert!(e.to_string().contains("quaternion norm"), "{e}");
        let e = link("y,x,z\n1,2,3\n").unwrap_err();
        assert!(e.to_string().contains("wrong order"), "{e}");
        let e = link("").unwrap_err();
        assert!(matches!(e, TrackError::Empty { .. }));
        let e = link("x,y,z\n1,2,inf\n").unwrap_err();
        assert!(e.to_string().contains("line 2, field z"), "{e}");
    }

    #[test]
    fn near_unit_quaternions_are_normalised() {
        let r = link("0 0 0 0 0 0 1.005\n").unwrap();
        let q = r[0].orientation_xyzw.unwrap();
        assert!((q[3] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn thinning_is_bounded_and_even() {
        let mut t = Thinning::new(100);
        for i in 0..1_000_000usize {
            t.push(i);
        }
        let v = t.into_vec();
        assert!(v.len() <= 200 && v.len() >= 100, "{}", v.len());
        let d = v[1] - v[0];
        assert!(v.windows(2).all(|w| w[1] - w[0] == d));
    }

    #[test]
    fn parts_track() {
        let r =
            read_parts_track("t,part,x,y,z\n0,body,0,0,0\n0,drawer,1,0,0\n".as_bytes()).unwrap();
        assert_eq!(r.len(), 2);
        let e = read_parts_track("part,t,x,y,z\nbody,0,0,0,0\n".as_bytes()).unwrap_err();
        assert_eq!(e.line(), 1);
        assert!(e.to_string().contains("header must be"), "{e}");
    }
}
