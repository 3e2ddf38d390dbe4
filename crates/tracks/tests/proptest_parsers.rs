//! Property tests of the track parsers with a fixed seed: hostile input never panics and every
//! error names a line that exists; valid files of every accepted layout (text logs with 3, 7
//! or 9 columns, CSV with `t` and unknown columns anywhere, multi-part CSV) round trip exactly;
//! corrupting one line makes the parser blame exactly that line (and field).

use std::collections::BTreeMap;
use std::io::{BufReader, Read};

use mantis_tracks::{
    LinkReader, LinkRecord, PartsReader, QUATERNION_NORM_TOLERANCE, TrackError, read_link_track,
    read_parts_track,
};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{FileFailurePersistence, RngSeed};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        rng_seed: RngSeed::Fixed(0x7261_636b),
        // A failing case is saved beside this file and replayed first on every later run;
        // the saved cases are committed with the fix.
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    }
}

fn norm(q: &[f64; 4]) -> f64 {
    q.iter().map(|c| c * c).sum::<f64>().sqrt()
}

#[allow(
    clippy::naive_bytecount,
    reason = "test inputs are a few kB; a byte-counting dependency is not worth it"
)]
fn newlines_in(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count()
}

/// Lines of the input as the parser counts them (a last line without `\n` counts).
fn lines_in(bytes: &[u8]) -> usize {
    let newlines = newlines_in(bytes);
    let tail = bytes.last().is_some_and(|&b| b != b'\n');
    (newlines + usize::from(tail)).max(1)
}

fn check_error(e: &TrackError, bytes: &[u8]) -> Result<(), TestCaseError> {
    let shown = e.to_string();
    let line = e.line();
    prop_assert!(
        (1..=lines_in(bytes)).contains(&line),
        "{shown}: the input has {} lines",
        lines_in(bytes)
    );
    let named = shown.starts_with(&format!("line {line}: "))
        || shown.starts_with(&format!("line {line}, field "));
    prop_assert!(named, "{shown}");
    if let TrackError::Field { field, .. } = e {
        prop_assert!(!field.trim().is_empty(), "empty field name in '{shown}'");
    }
    Ok(())
}

fn check_link_records(records: &[LinkRecord], bytes: &[u8]) -> Result<(), TestCaseError> {
    let mut last = 0;
    for r in records {
        prop_assert!(r.line > last && r.line <= lines_in(bytes), "{r:?}");
        last = r.line;
        prop_assert!(r.values().iter().all(|v| v.is_finite()), "{r:?}");
        prop_assert!(r.t_s.is_none_or(f64::is_finite), "{r:?}");
        if let Some(q) = r.orientation_xyzw {
            prop_assert!((norm(&q) - 1.0).abs() < 1e-12, "{r:?}");
        }
        prop_assert_eq!(
            r.orientation_xyzw.is_some(),
            records[0].orientation_xyzw.is_some()
        );
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// 1. Hostile input.

const TOKENS: &[&str] = &[
    "x",
    "y",
    "z",
    "t",
    "part",
    "qx",
    "qy",
    "qz",
    "qw",
    "X",
    "width",
    "0",
    "1",
    "-1",
    "0.5",
    "1e-320",
    "1.7976931348623157e308",
    "1e400",
    "-1e400",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "infinity",
    "+1",
    "-0",
    ".5",
    "5.",
    "1e",
    "0x1F",
    "1_0",
    "abc",
    "∞",
    "\u{feff}",
    "\0",
    "\u{85}",
    "\u{2028}",
    " ",
    "  ",
    "\t",
    ",",
    ",,",
    "\n",
    "\r\n",
    "\r",
    "#",
    "# c\n",
    "t,part,x,y,z\n",
    "t,part,x,y,z,qx,qy,qz,qw\n",
    "x,y,z\n",
    "t,x,y,z,qx,qy,qz,qw\n",
    "0 0 0 0 0 0 1",
    "0,0,0,0,0,0,1",
    "1 2 3\n",
    "\u{feff}x,y,z\n",
    "0,body,1,2,3\n",
    "0,,1,2,3\n",
];

fn hostile_bytes() -> impl Strategy<Value = Vec<u8>> {
    let soup = || prop::collection::vec(prop::sample::select(TOKENS), 0..80);
    prop_oneof![
        prop::collection::vec(any::<u8>(), 0..512),
        soup().prop_map(|t| t.concat().into_bytes()),
        (
            soup(),
            prop::collection::vec((any::<Index>(), any::<u8>()), 1..4)
        )
            .prop_map(|(t, bad)| {
                let mut b = t.concat().into_bytes();
                for (at, byte) in bad {
                    // A byte >= 0x80 spliced anywhere is very likely invalid UTF-8.
                    b.insert(at.index(b.len() + 1), byte | 0x80);
                }
                b
            }),
        any::<String>().prop_map(String::into_bytes),
    ]
}

/// Streams every item, continuing past errors: items must move forward through the file.
fn stream_all<T>(
    items: impl Iterator<Item = Result<T, TrackError>>,
    line_of: impl Fn(&T) -> usize,
    bytes: &[u8],
) -> Result<(), TestCaseError> {
    let mut last = 0;
    for item in items.take(100_000) {
        let line = match &item {
            Ok(r) => line_of(r),
            Err(e) => {
                check_error(e, bytes)?;
                e.line()
            }
        };
        prop_assert!(line > last, "line {line} after line {last}");
        last = line;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Valid files and their rendering.

const EXTRA_NAMES: &[&str] = &["width", "height", "id", "frame", "note"];
const BLANKS: &[&str] = &["", "   ", "\t", " \t "];
const PADS: &[&str] = &["", " ", "\t"];
const SEPS: &[&str] = &[" ", "\t", "  ", " \t"];
const TEXT_FIELDS: [&str; 9] = ["x", "y", "z", "qx", "qy", "qz", "qw", "width", "height"];

#[derive(Clone, Debug, PartialEq)]
enum Col {
    T,
    Part,
    Pos(usize),
    Quat(usize),
    Extra(usize),
}

impl Col {
    fn name(&self) -> &'static str {
        match self {
            Col::T => "t",
            Col::Part => "part",
            Col::Pos(i) => ["x", "y", "z"][*i],
            Col::Quat(i) => ["qx", "qy", "qz", "qw"][*i],
            Col::Extra(i) => EXTRA_NAMES[*i],
        }
    }
}

#[derive(Clone, Debug)]
enum Format {
    /// Whitespace-separated, no header, this many columns.
    Text(usize),
    /// CSV with a header naming these columns.
    Csv(Vec<Col>),
}

impl Format {
    fn with_quat(&self) -> bool {
        match self {
            Format::Text(n) => *n >= 7,
            Format::Csv(cols) => cols.contains(&Col::Quat(0)),
        }
    }

    fn columns(&self) -> Vec<Col> {
        match self {
            Format::Text(n) => (0..*n)
                .map(|i| match i {
                    0..3 => Col::Pos(i),
                    3..7 => Col::Quat(i - 3),
                    _ => Col::Extra(i - 7),
                })
                .collect(),
            Format::Csv(cols) => cols.clone(),
        }
    }
}

#[derive(Clone, Debug)]
enum Filler {
    Blank(&'static str),
    Comment(String),
}

fn filler() -> impl Strategy<Value = Filler> {
    prop_oneof![
        prop::sample::select(BLANKS).prop_map(Filler::Blank),
        ("[ \t]{0,2}", "[^\n\r]{0,16}")
            .prop_map(|(lead, text)| Filler::Comment(format!("{lead}#{text}"))),
    ]
}

fn fillers() -> impl Strategy<Value = Vec<Filler>> {
    prop_oneof![3 => Just(Vec::new()), 1 => prop::collection::vec(filler(), 1..3)]
}

/// Layout of one line: what precedes it and how its fields are spaced.
#[derive(Clone, Debug)]
struct LineStyle {
    before: Vec<Filler>,
    sep: usize,
    pads: Vec<usize>,
}

fn line_style() -> impl Strategy<Value = LineStyle> {
    (
        fillers(),
        0..SEPS.len(),
        prop::collection::vec(0..PADS.len(), 12),
    )
        .prop_map(|(before, sep, pads)| LineStyle { before, sep, pads })
}

#[derive(Clone, Debug)]
struct FileStyle {
    bom: bool,
    crlf: bool,
    final_newline: bool,
    upper: Vec<bool>,
    header: LineStyle,
    tail: Vec<Filler>,
}

fn file_style() -> impl Strategy<Value = FileStyle> {
    (
        prop::bool::weighted(0.2),
        any::<bool>(),
        prop::bool::weighted(0.8),
        prop::collection::vec(prop::bool::weighted(0.2), 12),
        line_style(),
        fillers(),
    )
        .prop_map(
            |(bom, crlf, final_newline, upper, header, tail)| FileStyle {
                bom,
                crlf,
                final_newline,
                upper,
                header,
                tail,
            },
        )
}

/// The bytes of a file and the 1-based line of each data row.
fn render(
    header: Option<&[String]>,
    rows: &[(Vec<String>, &LineStyle)],
    csv: bool,
    style: &FileStyle,
) -> (Vec<u8>, Vec<usize>) {
    let mut lines: Vec<String> = Vec::new();
    let put_fillers = |lines: &mut Vec<String>, fs: &[Filler]| {
        for f in fs {
            lines.push(match f {
                Filler::Blank(b) => (*b).to_string(),
                Filler::Comment(c) => c.clone(),
            });
        }
    };
    let fields_line = |tokens: &[String], ls: &LineStyle| -> String {
        let pad = |i: usize| PADS[ls.pads[i % ls.pads.len()]];
        if csv {
            tokens
                .iter()
                .enumerate()
                .map(|(i, t)| format!("{}{t}{}", pad(2 * i), pad(2 * i + 1)))
                .collect::<Vec<_>>()
                .join(",")
        } else {
            format!("{}{}{}", pad(0), tokens.join(SEPS[ls.sep]), pad(1))
        }
    };
    if let Some(h) = header {
        put_fillers(&mut lines, &style.header.before);
        lines.push(fields_line(h, &style.header));
    }
    let mut row_lines = Vec::new();
    for (tokens, ls) in rows {
        put_fillers(&mut lines, &ls.before);
        lines.push(fields_line(tokens, ls));
        row_lines.push(lines.len());
    }
    put_fillers(&mut lines, &style.tail);
    let eol = if style.crlf { "\r\n" } else { "\n" };
    let mut text = lines.join(eol);
    if style.final_newline {
        text.push_str(eol);
    }
    if style.bom {
        text.insert(0, '\u{feff}');
    }
    (text.into_bytes(), row_lines)
}

fn header_tokens(cols: &[Col], style: &FileStyle) -> Vec<String> {
    cols.iter()
        .enumerate()
        .map(|(i, c)| {
            if style.upper[i % style.upper.len()] {
                c.name().to_ascii_uppercase()
            } else {
                c.name().to_string()
            }
        })
        .collect()
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0..10.0f64,
        2 => any::<f64>().prop_filter("finite", |v| v.is_finite()),
        1 => prop::sample::select(vec![
            0.0, -0.0, f64::MIN_POSITIVE, 5e-324, -5e-324, f64::MAX, f64::MIN, 1e-300, 1e300,
        ]),
    ]
}

fn unit_quaternion() -> impl Strategy<Value = [f64; 4]> {
    prop::array::uniform4(-1.0..1.0f64)
        .prop_filter("not near zero", |q| norm(q) > 1e-3)
        .prop_map(|q| q.map(|c| c / norm(&q)))
}

#[derive(Clone, Debug)]
struct Row {
    t_s: f64,
    position_m: [f64; 3],
    q: [f64; 4],
    extra: [f64; 2],
    word: String,
    style: LineStyle,
}

fn row() -> impl Strategy<Value = Row> {
    (
        finite(),
        prop::array::uniform3(finite()),
        unit_quaternion(),
        prop::array::uniform2(finite()),
        "[a-z0-9.]{0,6}",
        line_style(),
    )
        .prop_map(|(t_s, position_m, q, extra, word, style)| Row {
            t_s,
            position_m,
            q,
            extra,
            word,
            style,
        })
}

impl Row {
    fn token(&self, col: &Col, csv: bool) -> String {
        match col {
            Col::T => format!("{:?}", self.t_s),
            Col::Part => unreachable!("one-link rows have no part"),
            Col::Pos(i) => format!("{:?}", self.position_m[*i]),
            Col::Quat(i) => format!("{:?}", self.q[*i]),
            // Unknown CSV columns are never parsed, so any word fits; text logs parse them.
            Col::Extra(i) if csv && self.word.len() % 2 == 1 => format!("{}{i}", self.word),
            Col::Extra(i) => format!("{:?}", self.extra[*i % 2]),
        }
    }
}

fn csv_columns() -> impl Strategy<Value = Vec<Col>> {
    (
        any::<bool>(),
        prop::option::of(any::<Index>()),
        prop::collection::vec((any::<Index>(), 0..EXTRA_NAMES.len()), 0..3),
    )
        .prop_map(|(quat, t_at, extras)| {
            let mut cols: Vec<Col> = (0..3).map(Col::Pos).collect();
            if quat {
                cols.extend((0..4).map(Col::Quat));
            }
            // Only x,y,z,qx..qw must keep their order; `t` and unknown columns go anywhere.
            if let Some(at) = t_at {
                cols.insert(at.index(cols.len() + 1), Col::T);
            }
            for (at, name) in extras {
                cols.insert(at.index(cols.len() + 1), Col::Extra(name));
            }
            cols
        })
}

fn format() -> impl Strategy<Value = Format> {
    prop_oneof![
        prop::sample::select(vec![3usize, 7, 9]).prop_map(Format::Text),
        csv_columns().prop_map(Format::Csv),
    ]
}

#[derive(Clone, Debug)]
struct LinkTrack {
    format: Format,
    rows: Vec<Row>,
    style: FileStyle,
}

fn link_track() -> impl Strategy<Value = LinkTrack> {
    (format(), prop::collection::vec(row(), 1..24), file_style()).prop_map(
        |(format, rows, style)| LinkTrack {
            format,
            rows,
            style,
        },
    )
}

impl LinkTrack {
    fn csv(&self) -> bool {
        matches!(self.format, Format::Csv(_))
    }

    fn tokens(&self) -> Vec<Vec<String>> {
        let cols = self.format.columns();
        self.rows
            .iter()
            .map(|r| cols.iter().map(|c| r.token(c, self.csv())).collect())
            .collect()
    }

    fn render_tokens(&self, tokens: &[Vec<String>]) -> (Vec<u8>, Vec<usize>) {
        let header = match &self.format {
            Format::Csv(cols) => Some(header_tokens(cols, &self.style)),
            Format::Text(_) => None,
        };
        let rows: Vec<_> = tokens
            .iter()
            .cloned()
            .zip(self.rows.iter().map(|r| &r.style))
            .collect();
        render(header.as_deref(), &rows, self.csv(), &self.style)
    }
}

fn close_quaternion(got: [f64; 4], want: [f64; 4]) -> bool {
    got.iter().zip(want).all(|(g, w)| (g - w).abs() <= 1e-12)
}

fn check_round_trip(
    track: &LinkTrack,
    records: &[LinkRecord],
    row_lines: &[usize],
) -> Result<(), TestCaseError> {
    prop_assert_eq!(records.len(), track.rows.len());
    let with_t = matches!(&track.format, Format::Csv(c) if c.contains(&Col::T));
    for ((rec, row), &line) in records.iter().zip(&track.rows).zip(row_lines) {
        prop_assert_eq!(rec.line, line);
        prop_assert_eq!(
            rec.position_m.map(f64::to_bits),
            row.position_m.map(f64::to_bits),
            "{:?} vs {:?}",
            rec,
            row
        );
        prop_assert_eq!(
            rec.t_s.map(f64::to_bits),
            with_t.then_some(row.t_s.to_bits())
        );
        match rec.orientation_xyzw {
            Some(q) => {
                prop_assert!(track.format.with_quat());
                prop_assert!(close_quaternion(q, row.q), "{:?} vs {:?}", q, row.q);
            }
            None => prop_assert!(!track.format.with_quat()),
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// 3. One corrupted line.

/// Bad in both text and CSV: no whitespace, no comma, no leading `#`.
const BAD_TOKENS: &[&str] = &[
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "+infinity",
    "1e400",
    "-1e309",
    "abc",
    "0x10",
    "1.2.3",
    "--1",
    "1e",
    "∞",
    "1_000",
    "\0",
    "½",
    "1e5x",
];
/// Bad only in CSV, where fields are split on commas alone.
const BAD_CSV_TOKENS: &[&str] = &["", " ", "1 2", "\t"];

#[derive(Clone, Debug)]
enum Corruption {
    Replace {
        field: Index,
        token: &'static str,
    },
    Drop {
        field: Index,
    },
    Add {
        at: Index,
        token: &'static str,
    },
    /// Multiply the quaternion by a factor that the parser must reject.
    ScaleRejected(f64),
    /// Multiply the quaternion by a factor within the tolerance: normalised, not rejected.
    ScaleAccepted(f64),
}

const TOL: f64 = QUATERNION_NORM_TOLERANCE;

fn corruption() -> impl Strategy<Value = Corruption> {
    let all_bad: Vec<&'static str> = BAD_TOKENS.iter().chain(BAD_CSV_TOKENS).copied().collect();
    prop_oneof![
        3 => (any::<Index>(), prop::sample::select(all_bad))
            .prop_map(|(field, token)| Corruption::Replace { field, token }),
        1 => any::<Index>().prop_map(|field| Corruption::Drop { field }),
        1 => (any::<Index>(), prop::sample::select(vec!["0", "1.5", "-2e-3", "abc"]))
            .prop_map(|(at, token)| Corruption::Add { at, token }),
        1 => prop_oneof![
            Just(0.0),
            0.0..1.0 - 2.0 * TOL,
            1.0 + 2.0 * TOL..1e6,
            // Just outside the tolerance, where an off-by-a-factor check would slip.
            1.0 - 3.0 * TOL..1.0 - 1.5 * TOL,
            1.0 + 1.5 * TOL..1.0 + 3.0 * TOL,
        ]
            .prop_map(Corruption::ScaleRejected),
        1 => (1.0 - TOL / 2.0..1.0 + TOL / 2.0).prop_map(Corruption::ScaleAccepted),
    ]
}

/// What the parser must say about the corrupted line.
#[derive(Debug)]
enum Expect {
    /// An error on that line, naming this field if `Some`.
    Error(Option<String>),
    /// A quaternion-norm rejection on that line.
    Norm,
    /// No error: the file parses and the row keeps its unit quaternion.
    Normalised,
}

/// Applies `c` to `tokens` (one row of columns `cols`); `None` when it does not apply.
fn corrupt(
    tokens: &mut Vec<String>,
    cols: &[Col],
    csv: bool,
    c: &Corruption,
    q: [f64; 4],
) -> Option<Expect> {
    match c {
        Corruption::Replace { field, token } => {
            if !csv && BAD_CSV_TOKENS.contains(token) {
                return None;
            }
            // Unknown CSV columns are not parsed; every other column is.
            let parsed: Vec<usize> = (0..cols.len())
                .filter(|&i| !(csv && matches!(cols[i], Col::Extra(_))))
                .collect();
            let i = parsed[field.index(parsed.len())];
            let expect = match cols[i] {
                // Any non-empty text is a valid part name.
                Col::Part if !token.trim().is_empty() => return None,
                Col::Part => "part".to_string(),
                _ if csv => cols[i].name().to_string(),
                _ => TEXT_FIELDS[i].to_string(),
            };
            tokens[i] = (*token).to_string();
            Some(Expect::Error(Some(expect)))
        }
        Corruption::Drop { field } => {
            tokens.remove(field.index(tokens.len()));
            Some(Expect::Error(None))
        }
        Corruption::Add { at, token } => {
            tokens.insert(at.index(tokens.len() + 1), (*token).to_string());
            Some(Expect::Error(None))
        }
        Corruption::ScaleRejected(s) | Corruption::ScaleAccepted(s) => {
            for (k, qk) in q.iter().enumerate() {
                let at = cols.iter().position(|c| *c == Col::Quat(k))?;
                tokens[at] = format!("{:?}", qk * s);
            }
            Some(if matches!(c, Corruption::ScaleRejected(_)) {
                Expect::Norm
            } else {
                Expect::Normalised
            })
        }
    }
}

fn check_corrupted<T>(
    result: Result<T, TrackError>,
    expect: &Expect,
    line: usize,
    bytes: &[u8],
) -> Result<Option<T>, TestCaseError> {
    match (result, expect) {
        (Ok(v), Expect::Normalised) => Ok(Some(v)),
        (Ok(_), _) => Err(TestCaseError::fail(format!(
            "accepted a corrupted line {line} ({expect:?}): {:?}",
            String::from_utf8_lossy(bytes)
        ))),
        (Err(e), Expect::Normalised) => Err(TestCaseError::fail(format!(
            "rejected a quaternion within tolerance: {e}"
        ))),
        (Err(e), _) => {
            check_error(&e, bytes)?;
            let shown = e.to_string();
            prop_assert_eq!(e.line(), line, "{}", shown);
            match expect {
                Expect::Error(Some(field)) => {
                    prop_assert!(
                        shown.starts_with(&format!("line {line}, field {field}:")),
                        "{shown}"
                    );
                }
                Expect::Norm => {
                    prop_assert!(
                        shown.starts_with(&format!("line {line}, field qx,qy,qz,qw:"))
                            && shown.contains("quaternion norm"),
                        "{shown}"
                    );
                }
                _ => {}
            }
            Ok(None)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Multi-part tracks.

const MAX_PARTS: usize = 5;
const MAX_TIMES: usize = 12;

#[derive(Clone, Debug)]
struct PartsTrack {
    names: Vec<String>,
    with_quat: bool,
    times_s: Vec<f64>,
    present: Vec<bool>,
    cells: Vec<Row>,
    order: Vec<u32>,
    style: FileStyle,
}

fn parts_track() -> impl Strategy<Value = PartsTrack> {
    (
        prop::collection::btree_set("\\w([\\w .-]{0,6}\\w)?", 1..=MAX_PARTS),
        any::<bool>(),
        -1e3..1e3f64,
        prop::collection::vec(1e-3..10.0f64, 1..=MAX_TIMES),
        prop::collection::vec(prop::bool::weighted(0.7), MAX_PARTS * MAX_TIMES),
        prop::collection::vec(row(), MAX_PARTS * MAX_TIMES),
        prop::collection::vec(any::<u32>(), MAX_PARTS * MAX_TIMES),
        file_style(),
    )
        .prop_map(
            |(names, with_quat, start_s, steps_s, present, cells, order, style)| {
                let times_s = steps_s
                    .iter()
                    .scan(start_s, |t, dt| {
                        *t += dt;
                        Some(*t)
                    })
                    .collect();
                PartsTrack {
                    names: names.into_iter().collect(),
                    with_quat,
                    times_s,
                    present,
                    cells,
                    order,
                    style,
                }
            },
        )
}

type Observation = BTreeMap<String, ([u64; 3], Option<[f64; 4]>)>;

impl PartsTrack {
    fn columns(&self) -> Vec<Col> {
        let mut cols = vec![Col::T, Col::Part, Col::Pos(0), Col::Pos(1), Col::Pos(2)];
        if self.with_quat {
            cols.extend((0..4).map(Col::Quat));
        }
        cols
    }

    /// Present (time index, part index) cells in file order: shuffled across all times.
    fn cells_in_order(&self) -> Vec<(usize, usize)> {
        let mut cells: Vec<(u32, usize, usize)> = (0..self.times_s.len())
            .flat_map(|ti| (0..self.names.len()).map(move |pi| (ti, pi)))
            .filter(|&(ti, pi)| self.present[ti * MAX_PARTS + pi])
            .map(|(ti, pi)| (self.order[ti * MAX_PARTS + pi], ti, pi))
            .collect();
        cells.sort_unstable();
        cells.into_iter().map(|(_, ti, pi)| (ti, pi)).collect()
    }

    fn tokens(&self) -> Vec<Vec<String>> {
        self.cells_in_order()
            .iter()
            .map(|&(ti, pi)| {
                let cell = &self.cells[ti * MAX_PARTS + pi];
                self.columns()
                    .iter()
                    .map(|c| match c {
                        Col::T => format!("{:?}", self.times_s[ti]),
                        Col::Part => self.names[pi].clone(),
                        _ => cell.token(c, true),
                    })
                    .collect()
            })
            .collect()
    }

    fn render_tokens(&self, tokens: &[Vec<String>]) -> (Vec<u8>, Vec<usize>) {
        let header = header_tokens(&self.columns(), &self.style);
        let styles = self
            .cells_in_order()
            .into_iter()
            .map(|(ti, pi)| &self.cells[ti * MAX_PARTS + pi].style);
        let rows: Vec<_> = tokens.iter().cloned().zip(styles).collect();
        render(Some(&header), &rows, true, &self.style)
    }

    fn expected(&self) -> BTreeMap<u64, Observation> {
        let mut out: BTreeMap<u64, Observation> = BTreeMap::new();
        for (ti, pi) in self.cells_in_order() {
            let cell = &self.cells[ti * MAX_PARTS + pi];
            out.entry(self.times_s[ti].to_bits()).or_default().insert(
                self.names[pi].clone(),
                (
                    cell.position_m.map(f64::to_bits),
                    self.with_quat.then_some(cell.q),
                ),
            );
        }
        out
    }
}

/// A reader that hands out its bytes in small chunks and then fails.
struct FailAfter {
    data: Vec<u8>,
    at: usize,
}

impl Read for FailAfter {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.at >= self.data.len() {
            return Err(std::io::Error::other("device gone"));
        }
        let n = buf.len().min(7).min(self.data.len() - self.at);
        buf[..n].copy_from_slice(&self.data[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn hostile_input_never_panics_and_errors_name_a_line(
        bytes in hostile_bytes(),
        cap in 1usize..5,
    ) {
        match read_link_track(&bytes[..], usize::MAX) {
            Ok((records, total)) => {
                check_link_records(&records, &bytes)?;
                prop_assert_eq!(total, records.len());
            }
            Err(e) => check_error(&e, &bytes)?,
        }
        match read_link_track(&bytes[..], cap) {
            Ok((records, total)) => {
                check_link_records(&records, &bytes)?;
                prop_assert!(records.len() <= 2 * cap && records.len() <= total);
            }
            Err(e) => check_error(&e, &bytes)?,
        }
        match read_parts_track(&bytes[..]) {
            Ok(records) => {
                for r in &records {
                    prop_assert!(r.position_m.iter().all(|v| v.is_finite()) && r.t_s.is_finite());
                    prop_assert!(!r.part.is_empty() && r.line <= lines_in(&bytes));
                    if let Some(q) = r.orientation_xyzw {
                        prop_assert!((norm(&q) - 1.0).abs() < 1e-12);
                    }
                }
            }
            Err(e) => check_error(&e, &bytes)?,
        }
        stream_all(LinkReader::new(&bytes[..]), |r| r.line, &bytes)?;
        stream_all(PartsReader::new(&bytes[..]), |r| r.line, &bytes)?;
    }

    #[test]
    fn link_tracks_round_trip(track in link_track(), cap in 1usize..8) {
        let (bytes, row_lines) = track.render_tokens(&track.tokens());
        let (records, total) = read_link_track(&bytes[..], usize::MAX)
            .map_err(|e| TestCaseError::fail(format!("{e} in {:?}", String::from_utf8_lossy(&bytes))))?;
        prop_assert_eq!(total, track.rows.len());
        check_round_trip(&track, &records, &row_lines)?;
        let streamed: Vec<LinkRecord> = LinkReader::new(&bytes[..])
            .collect::<Result<_, _>>()
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(&streamed, &records);
        // Thinning keeps an ordered subset of the same records.
        let (thinned, total) = read_link_track(&bytes[..], cap)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(total, records.len());
        prop_assert!(!thinned.is_empty() && thinned.len() <= 2 * cap);
        let mut rest = records.iter();
        for t in &thinned {
            prop_assert!(rest.any(|r| r == t), "{:?} not in order", t);
        }
    }

    #[test]
    fn one_corrupted_line_is_the_one_blamed(
        track in link_track(),
        row in any::<Index>(),
        c in corruption(),
    ) {
        let mut tokens = track.tokens();
        let k = row.index(tokens.len());
        let cols = track.format.columns();
        let Some(expect) = corrupt(&mut tokens[k], &cols, track.csv(), &c, track.rows[k].q) else {
            return Ok(());
        };
        let (bytes, row_lines) = track.render_tokens(&tokens);
        let result = read_link_track(&bytes[..], usize::MAX).map(|r| r.0);
        if let Some(records) = check_corrupted(result, &expect, row_lines[k], &bytes)? {
            check_round_trip(&track, &records, &row_lines)?;
        }
    }

    #[test]
    fn one_corrupted_parts_line_is_the_one_blamed(
        track in parts_track(),
        row in any::<Index>(),
        c in corruption(),
    ) {
        let mut tokens = track.tokens();
        prop_assume!(!tokens.is_empty());
        let k = row.index(tokens.len());
        let Some(expect) = corrupt(&mut tokens[k], &track.columns(), true, &c, {
            let (ti, pi) = track.cells_in_order()[k];
            track.cells[ti * MAX_PARTS + pi].q
        }) else {
            return Ok(());
        };
        let (bytes, row_lines) = track.render_tokens(&tokens);
        if let Some(records) = check_corrupted(read_parts_track(&bytes[..]), &expect, row_lines[k], &bytes)? {
            let mut got: BTreeMap<u64, Observation> = BTreeMap::new();
            for r in records {
                got.entry(r.t_s.to_bits()).or_default().insert(r.part, (r.position_m.map(f64::to_bits), r.orientation_xyzw));
            }
            let want = track.expected();
            prop_assert_eq!(got.len(), want.len());
            for (t, obs) in &want {
                for (part, (p, q)) in obs {
                    let (gp, gq) = &got[t][part];
                    prop_assert_eq!(gp, p);
                    prop_assert!(close_quaternion(gq.unwrap(), q.unwrap()));
                }
            }
        }
    }

    #[test]
    fn parts_tracks_round_trip_grouped_by_time(track in parts_track()) {
        let tokens = track.tokens();
        let (bytes, row_lines) = track.render_tokens(&tokens);
        let result = read_parts_track(&bytes[..]);
        if tokens.is_empty() {
            let e = result.err().ok_or_else(|| TestCaseError::fail("a file without rows was accepted"))?;
            prop_assert!(matches!(e, TrackError::Empty { .. }), "{}", e);
            check_error(&e, &bytes)?;
            return Ok(());
        }
        let records = result.map_err(|e| TestCaseError::fail(format!("{e} in {:?}", String::from_utf8_lossy(&bytes))))?;
        prop_assert_eq!(records.len(), tokens.len());
        let mut got: BTreeMap<u64, Observation> = BTreeMap::new();
        for (r, &line) in records.iter().zip(&row_lines) {
            prop_assert_eq!(r.line, line);
            let previous = got
                .entry(r.t_s.to_bits())
                .or_default()
                .insert(r.part.clone(), (r.position_m.map(f64::to_bits), r.orientation_xyzw));
            prop_assert!(previous.is_none(), "part {} twice at t={}", r.part, r.t_s);
        }
        let want = track.expected();
        prop_assert_eq!(got.keys().collect::<Vec<_>>(), want.keys().collect::<Vec<_>>());
        for (t, obs) in &want {
            let got_obs = &got[t];
            prop_assert_eq!(got_obs.keys().collect::<Vec<_>>(), obs.keys().collect::<Vec<_>>());
            for (part, (p, q)) in obs {
                let (gp, gq) = &got_obs[part];
                prop_assert_eq!(gp, p);
                match (gq, q) {
                    (Some(g), Some(w)) => prop_assert!(close_quaternion(*g, *w), "{:?} vs {:?}", g, w),
                    (None, None) => {}
                    _ => prop_assert!(false, "orientation presence differs at t={}", f64::from_bits(*t)),
                }
            }
        }
    }

    #[test]
    fn read_failures_name_the_line_being_read(track in link_track(), cut in any::<Index>()) {
        let (bytes, _) = track.render_tokens(&track.tokens());
        let at = cut.index(bytes.len() + 1);
        let reader = BufReader::with_capacity(16, FailAfter { data: bytes[..at].to_vec(), at: 0 });
        let e = read_link_track(reader, usize::MAX)
            .err()
            .ok_or_else(|| TestCaseError::fail("a failing reader gave a track"))?;
        let line = newlines_in(&bytes[..at]) + 1;
        prop_assert!(matches!(e, TrackError::Io { .. }), "{}", e);
        prop_assert_eq!(e.line(), line, "{}", e);
    }
}

/// `1 2 3` padded with spaces to `len` bytes.
fn padded_line(len: usize) -> String {
    format!("1 2 3{}", " ".repeat(len - 5))
}

#[test]
fn line_length_bound_is_exact() {
    let max = mantis_tracks::MAX_LINE_BYTES;
    for (len, ok) in [
        (max - 1, true),
        (max, true),
        (max + 1, false),
        (3 * max + 5, false),
    ] {
        for end in ["\n", ""] {
            let text = format!("1 2 3\n{}{end}", padded_line(len));
            match read_link_track(text.as_bytes(), usize::MAX) {
                Ok((records, _)) => assert!(ok && records.len() == 2, "{len} bytes{end:?}"),
                Err(e) => {
                    assert!(!ok, "{len} bytes{end:?}: {e}");
                    assert_eq!(e.line(), 2, "{e}");
                    assert!(e.to_string().contains("longer than"), "{e}");
                }
            }
        }
    }
}

#[test]
fn streaming_past_an_overlong_line_keeps_line_numbers() {
    let max = mantis_tracks::MAX_LINE_BYTES;
    for eol in ["\n", "\r\n"] {
        let text = format!("1 2 3{eol}{}{eol}4 5 6{eol}", padded_line(3 * max + 5));
        let items: Vec<_> = LinkReader::new(text.as_bytes()).collect();
        assert_eq!(items.len(), 3, "{items:?}");
        assert_eq!(items[0].as_ref().unwrap().line, 1);
        assert_eq!(items[1].as_ref().unwrap_err().line(), 2);
        let last = items[2].as_ref().unwrap();
        assert_eq!((last.line, last.position_m), (3, [4.0, 5.0, 6.0]));
    }
}
