//! Reading the measured artifacts audits are computed from.
//!
//! - Losses or scores, per episode or per frame, as JSON — `{"scores": {"<episode>": x}}` or
//!   `{"frames": [{"episode", "frame", "region", "loss"}]}` — or as CSV with a header row —
//!   `episode,score` or `episode,frame,region,loss` (`region` may be left out). The key or the
//!   header tells the two apart.
//! - Action banks as NumPy `.npy`: float32 or float64, C order, any shape.
//! - Lists of numbers (the `dossier stats` arguments): comma- or whitespace-separated, or a JSON
//!   array; and lists of coordinate vectors (conformal replicas) as a JSON array of arrays.
//! - Lists of labels (`agreement`): the same separators, a JSON array of strings and
//!   integers, a CSV column, or an integer `.npy` array.
//!
//! Every error names the file, the position (`line:col` for JSON and number lists, the row and
//! line for CSV, the header or the byte offset for `.npy`) and what was expected. Duplicate
//! episodes (or episode–frame pairs) and non-finite numbers are errors, never silently
//! resolved. Parsing is pure (bytes in, values out); [`read`] is the one function that touches
//! the filesystem.

pub use crate::stats::{Array, Frame};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use ndarray_npy::ReadableElement;
use ndarray_npy::npy::header::{Header, Layout};
use serde::Deserialize;
use serde::de::{self, MapAccess, Visitor};

/// Where in a file a problem is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Position {
    /// The whole file.
    File,
    LineCol {
        line: usize,
        col: usize,
    },
    /// A 1-based data row of a CSV file and the line it starts on.
    Row {
        row: u64,
        line: u64,
    },
    /// A CSV header row.
    CsvHeader,
    /// An element of a JSON array (e.g. `frames[3]`).
    Item(String),
    /// The header of a `.npy` file.
    NpyHeader,
    /// A byte offset into a file.
    Offset(u64),
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Position::File => Ok(()),
            Position::LineCol { line, col } => write!(f, ":{line}:{col}"),
            Position::Row { row, line } => write!(f, ": row {row} (line {line})"),
            Position::CsvHeader => write!(f, ": header (line 1)"),
            Position::Item(item) => write!(f, ": {item}"),
            Position::NpyHeader => write!(f, ": header"),
            Position::Offset(offset) => write!(f, ": at byte offset {offset}"),
        }
    }
}

/// A malformed or unreadable artifact.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{file}`{position}: {message}")]
pub struct ArtifactError {
    /// The file (or the command-line option the text came from).
    pub file: String,
    pub position: Position,
    pub message: String,
}

impl ArtifactError {
    /// The error `message` about `file` at `position`.
    pub(crate) fn new(file: &str, position: Position, message: impl Into<String>) -> ArtifactError {
        ArtifactError {
            file: file.to_string(),
            position,
            message: message.into(),
        }
    }

    /// A serde_json error, with its line and column moved into the position.
    fn json(file: &str, e: &serde_json::Error) -> ArtifactError {
        let (line, col) = (e.line(), e.column());
        let text = e.to_string();
        let suffix = format!(" at line {line} column {col}");
        let message = text.strip_suffix(&suffix).unwrap_or(&text).to_string();
        if line == 0 {
            ArtifactError::new(file, Position::File, message)
        } else {
            ArtifactError::new(file, Position::LineCol { line, col }, message)
        }
    }
}

/// Reads a whole file.
pub fn read(path: &Path) -> Result<Vec<u8>, ArtifactError> {
    std::fs::read(path).map_err(|e| {
        ArtifactError::new(
            &path.display().to_string(),
            Position::File,
            format!("cannot read the file: {e}"),
        )
    })
}

/// Per-episode scores, or per-frame losses.
#[derive(Debug, Clone, PartialEq)]
pub enum Losses {
    Episodes(BTreeMap<u64, f64>),
    Frames(Vec<Frame>),
}

impl Losses {
    /// One number per episode: the scores as given, or each episode's mean frame loss (an
    /// episode's loss is the mean of its frames' losses).
    pub fn per_episode(&self) -> BTreeMap<u64, f64> {
        match self {
            Losses::Episodes(scores) => scores.clone(),
            Losses::Frames(frames) => {
                let mut sums: BTreeMap<u64, (f64, usize)> = BTreeMap::new();
                for f in frames {
                    let e = sums.entry(f.episode).or_insert((0.0, 0));
                    e.0 += f.loss;
                    e.1 += 1;
                }
                sums.into_iter()
                    .map(|(ep, (sum, n))| (ep, sum / n as f64))
                    .collect()
            }
        }
    }
}

/// The file format, from the extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Json,
    Csv,
}

impl Format {
    pub fn of(path: &Path) -> Option<Format> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "json" => Some(Format::Json),
            "csv" => Some(Format::Csv),
            _ => None,
        }
    }
}

/// Reads per-episode or per-frame losses; the format comes from the extension.
pub fn read_losses(path: &Path) -> Result<Losses, ArtifactError> {
    let name = path.display().to_string();
    let format = Format::of(path).ok_or_else(|| {
        ArtifactError::new(
            &name,
            Position::File,
            "expected a `.json` or `.csv` file of scores or losses",
        )
    })?;
    parse_losses(&name, format, &read(path)?)
}

pub fn parse_losses(file: &str, format: Format, bytes: &[u8]) -> Result<Losses, ArtifactError> {
    match format {
        Format::Json => parse_losses_json(file, bytes),
        Format::Csv => parse_losses_csv(file, bytes),
    }
}

/// `{"<episode>": number}` with integer keys and no duplicates.
struct EpisodeScores(BTreeMap<u64, f64>);

impl<'de> Deserialize<'de> for EpisodeScores {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = EpisodeScores;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an object mapping episode ids to numbers")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<EpisodeScores, A::Error> {
                let mut out = BTreeMap::new();
                while let Some(key) = map.next_key::<String>()? {
                    let id: u64 = key.parse().map_err(|_| {
                        de::Error::custom(format!(
                            "expected an episode id (a non-negative integer) as key, found `{key}`"
                        ))
                    })?;
                    let value: f64 = map.next_value()?;
                    if out.insert(id, value).is_some() {
                        return Err(de::Error::custom(format!("episode {id} appears twice")));
                    }
                }
                Ok(EpisodeScores(out))
            }
        }
        d.deserialize_map(V)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LossFile {
    #[serde(default)]
    scores: Option<EpisodeScores>,
    #[serde(default)]
    frames: Option<Vec<Frame>>,
}

fn parse_losses_json(file: &str, bytes: &[u8]) -> Result<Losses, ArtifactError> {
    let parsed: LossFile =
        serde_json::from_slice(bytes).map_err(|e| ArtifactError::json(file, &e))?;
    match (parsed.scores, parsed.frames) {
        (Some(scores), None) => Ok(Losses::Episodes(scores.0)),
        (None, Some(frames)) => {
            let mut seen = BTreeMap::new();
            for (i, f) in frames.iter().enumerate() {
                if let Some(j) = seen.insert((f.episode, f.frame), i) {
                    return Err(ArtifactError::new(
                        file,
                        Position::Item(format!("frames[{i}]")),
                        format!(
                            "episode {}, frame {} appears twice (also frames[{j}])",
                            f.episode, f.frame
                        ),
                    ));
                }
            }
            Ok(Losses::Frames(frames))
        }
        (Some(_), Some(_)) => Err(ArtifactError::new(
            file,
            Position::File,
            "expected either a `scores` key or a `frames` key, not both",
        )),
        (None, None) => Err(ArtifactError::new(
            file,
            Position::File,
            "expected an object with a `scores` key (per-episode) or a `frames` key (per-frame)",
        )),
    }
}

/// Where in a CSV file a `csv` error is: a data row, the header, or the whole file.
fn csv_position(e: &csv::Error) -> Position {
    match e.position() {
        Some(p) if p.record() > 0 => Position::Row {
            row: p.record(),
            line: p.line(),
        },
        Some(_) => Position::CsvHeader,
        None => Position::File,
    }
}

const CSV_EXPECTED: &str = "`episode,score` or `episode,frame,region,loss`";

fn parse_losses_csv(file: &str, bytes: &[u8]) -> Result<Losses, ArtifactError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let csv_error = |e: csv::Error| {
        let position = csv_position(&e);
        let message = match e.kind() {
            csv::ErrorKind::UnequalLengths {
                expected_len, len, ..
            } => format!("expected {expected_len} fields, found {len}"),
            csv::ErrorKind::Utf8 { .. } => "expected UTF-8 text".to_string(),
            _ => e.to_string(),
        };
        ArtifactError::new(file, position, message)
    };
    let headers = reader.headers().map_err(csv_error)?.clone();
    let names: Vec<&str> = headers.iter().collect();
    let column = |name: &str| names.iter().position(|&h| h == name);
    let per_episode = {
        let mut sorted = names.clone();
        sorted.sort_unstable();
        match sorted.as_slice() {
            ["episode", "score"] => true,
            ["episode", "frame", "loss"] | ["episode", "frame", "loss", "region"] => false,
            _ => {
                return Err(ArtifactError::new(
                    file,
                    Position::CsvHeader,
                    format!(
                        "expected the columns {CSV_EXPECTED}, found `{}`",
                        names.join(",")
                    ),
                ));
            }
        }
    };
    // The header was matched above, so every required column exists.
    let (episode, frame, region, value) = (
        column("episode").unwrap_or(0),
        column("frame"),
        column("region"),
        column(if per_episode { "score" } else { "loss" }).unwrap_or(0),
    );
    let mut scores = BTreeMap::new();
    let mut first_row = BTreeMap::new();
    let mut first_frame_row = BTreeMap::new();
    let mut frames = Vec::new();
    for record in reader.records() {
        let record = record.map_err(csv_error)?;
        let (row, line) = record.position().map_or((0, 0), |p| (p.record(), p.line()));
        let at = Position::Row { row, line };
        let field = |i: usize| record.get(i).unwrap_or("");
        let integer = |i: usize, what: &str| {
            field(i).parse::<u64>().map_err(|_| {
                ArtifactError::new(
                    file,
                    at.clone(),
                    format!(
                        "column `{what}`: expected a non-negative integer, found `{}`",
                        field(i)
                    ),
                )
            })
        };
        let ep = integer(episode, "episode")?;
        let text = field(value);
        let x = text
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                ArtifactError::new(
                    file,
                    at.clone(),
                    format!(
                        "column `{}`: expected a finite number, found `{text}`",
                        names[value]
                    ),
                )
            })?;
        if per_episode {
            if let Some(first) = first_row.insert(ep, row) {
                return Err(ArtifactError::new(
                    file,
                    at,
                    format!("episode {ep} appears twice (also row {first})"),
                ));
            }
            scores.insert(ep, x);
        } else {
            let fr = integer(frame.unwrap_or(0), "frame")?;
            if let Some(first) = first_frame_row.insert((ep, fr), row) {
                return Err(ArtifactError::new(
                    file,
                    at,
                    format!("episode {ep}, frame {fr} appears twice (also row {first})"),
                ));
            }
            frames.push(Frame {
                episode: ep,
                frame: fr,
                region: region.map(|r| field(r).to_string()),
                loss: x,
            });
        }
    }
    Ok(if per_episode {
        Losses::Episodes(scores)
    } else {
        Losses::Frames(frames)
    })
}

pub fn read_npy(path: &Path) -> Result<Array, ArtifactError> {
    parse_npy(&path.display().to_string(), &read(path)?)
}

/// Parses a `.npy` file: float32 or float64 (either byte order), C order, finite values.
pub fn parse_npy(file: &str, bytes: &[u8]) -> Result<Array, ArtifactError> {
    let header_error = |m: String| ArtifactError::new(file, Position::NpyHeader, m);
    // The declared header length is checked against the file before the header is parsed, so
    // that a corrupt length cannot make the parser allocate gigabytes.
    let declared = match bytes.get(6) {
        Some(1) => bytes
            .get(8..10)
            .map(|b| 10 + usize::from(u16::from_le_bytes([b[0], b[1]]))),
        Some(2 | 3) => bytes
            .get(8..12)
            .map(|b| 12 + u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize),
        _ => None,
    };
    if !bytes.starts_with(b"\x93NUMPY") {
        return Err(header_error(
            "expected a NumPy `.npy` file (magic `\\x93NUMPY`)".into(),
        ));
    }
    match declared {
        Some(end) if end <= bytes.len() => {}
        Some(end) => {
            return Err(header_error(format!(
                "the header claims {end} bytes but the file has {}",
                bytes.len()
            )));
        }
        None => {
            return Err(header_error(
                "expected format version 1, 2 or 3 and a header length".into(),
            ));
        }
    }
    let mut reader = bytes;
    let header = Header::from_reader(&mut reader).map_err(|e| header_error(e.to_string()))?;
    let offset = (bytes.len() - reader.len()) as u64;
    if header.layout == Layout::Fortran {
        return Err(header_error(
            "expected C order (`fortran_order: False`), found Fortran order".into(),
        ));
    }
    let descr = header.type_descriptor.to_string();
    let item = match descr.as_str() {
        "'<f8'" | "'>f8'" => 8,
        "'<f4'" | "'>f4'" => 4,
        other => {
            return Err(header_error(format!(
                "expected dtype float32 or float64 (`<f4`, `<f8`), found {other}"
            )));
        }
    };
    let len = header
        .shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .filter(|n| n.checked_mul(item).is_some())
        .ok_or_else(|| header_error(format!("shape {:?} is too large", header.shape)))?;
    let want = len * item;
    if reader.len() != want {
        return Err(ArtifactError::new(
            file,
            Position::Offset(offset),
            format!(
                "expected {want} bytes of data for shape {:?} of {descr}, found {}",
                header.shape,
                reader.len()
            ),
        ));
    }
    let data: Vec<f64> = if item == 8 {
        f64::read_to_end_exact_vec(reader, &header.type_descriptor, len)
    } else {
        f32::read_to_end_exact_vec(reader, &header.type_descriptor, len)
            .map(|v| v.into_iter().map(f64::from).collect())
    }
    .map_err(|e| ArtifactError::new(file, Position::Offset(offset), e.to_string()))?;
    if let Some(i) = data.iter().position(|x| !x.is_finite()) {
        return Err(ArtifactError::new(
            file,
            Position::Offset(offset + (i * item) as u64),
            format!(
                "expected finite numbers, found {} (element {i} in C order)",
                data[i]
            ),
        ));
    }
    Ok(Array {
        shape: header.shape,
        data,
    })
}

/// Parses a list of numbers: a JSON array, or numbers separated by commas and/or whitespace.
/// `file` names the source in errors (a path, or the option the list was given to).
pub fn parse_numbers(file: &str, text: &str) -> Result<Vec<f64>, ArtifactError> {
    if text.trim_start().starts_with('[') {
        let xs: Vec<f64> = serde_json::from_str(text).map_err(|e| ArtifactError::json(file, &e))?;
        return Ok(xs);
    }
    // Entries are separated by a comma, by whitespace, or both; a comma needs a number
    // before it (a trailing comma is fine, an empty entry between two commas is not).
    let mut out = Vec::new();
    let mut after_number = false;
    for (l, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(start) = rest.find(|c: char| !c.is_whitespace()) {
            let col = line[..line.len() - rest.len() + start].chars().count() + 1;
            let at = Position::LineCol { line: l + 1, col };
            rest = &rest[start..];
            if let Some(after) = rest.strip_prefix(',') {
                if !after_number {
                    return Err(ArtifactError::new(
                        file,
                        at,
                        "expected a number before this comma, found none",
                    ));
                }
                after_number = false;
                rest = after;
                continue;
            }
            let end = rest
                .find(|c: char| c == ',' || c.is_whitespace())
                .unwrap_or(rest.len());
            let token = &rest[..end];
            match token.parse::<f64>() {
                Ok(x) if x.is_finite() => out.push(x),
                _ => {
                    return Err(ArtifactError::new(
                        file,
                        at,
                        format!("expected a finite number, found `{token}`"),
                    ));
                }
            }
            after_number = true;
            rest = &rest[end..];
        }
    }
    Ok(out)
}

/// Parses a JSON array of coordinate vectors (conformal replicas).
pub fn parse_vectors(file: &str, text: &str) -> Result<Vec<Vec<f64>>, ArtifactError> {
    serde_json::from_str(text).map_err(|e| ArtifactError::json(file, &e))
}

/// One label of a JSON list: a string, or an integer read as its decimal text.
struct Label(String);

impl<'de> Deserialize<'de> for Label {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct LabelVisitor;
        impl Visitor<'_> for LabelVisitor {
            type Value = Label;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a label (a string or an integer)")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Label, E> {
                Ok(Label(v.to_owned()))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Label, E> {
                Ok(Label(v.to_string()))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Label, E> {
                Ok(Label(v.to_string()))
            }
        }
        d.deserialize_any(LabelVisitor)
    }
}

/// Parses a list of labels (the `agreement` inputs): a JSON array of strings and integers
/// (an integer is the label of its decimal text), or labels separated by commas and/or
/// whitespace, as [`parse_numbers`] separates numbers. Labels are compared as text, so `1`
/// and `"1"` are one label and `01` another.
pub fn parse_labels(file: &str, text: &str) -> Result<Vec<String>, ArtifactError> {
    if text.trim_start().starts_with('[') {
        let xs: Vec<Label> =
            serde_json::from_str(text).map_err(|e| ArtifactError::json(file, &e))?;
        return Ok(xs.into_iter().map(|l| l.0).collect());
    }
    let mut out = Vec::new();
    let mut after_label = false;
    for (l, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(start) = rest.find(|c: char| !c.is_whitespace()) {
            let col = line[..line.len() - rest.len() + start].chars().count() + 1;
            rest = &rest[start..];
            if let Some(after) = rest.strip_prefix(',') {
                if !after_label {
                    return Err(ArtifactError::new(
                        file,
                        Position::LineCol { line: l + 1, col },
                        "expected a label before this comma, found none",
                    ));
                }
                after_label = false;
                rest = after;
                continue;
            }
            let end = rest
                .find(|c: char| c == ',' || c.is_whitespace())
                .unwrap_or(rest.len());
            out.push(rest[..end].to_owned());
            after_label = true;
            rest = &rest[end..];
        }
    }
    Ok(out)
}

/// The labels of a CSV column (`column`, else the last), one per data row; an empty cell is
/// an error naming its row and line.
pub fn parse_label_column(
    file: &str,
    bytes: &[u8],
    column: Option<&str>,
) -> Result<Vec<String>, ArtifactError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let csv_error = |e: csv::Error| {
        let position = csv_position(&e);
        ArtifactError::new(file, position, e.to_string())
    };
    let headers = reader.headers().map_err(csv_error)?.clone();
    let col = match column {
        Some(name) => headers.iter().position(|h| h == name).ok_or_else(|| {
            ArtifactError::new(
                file,
                Position::CsvHeader,
                format!(
                    "expected a column `{name}`, found `{}`",
                    headers.iter().collect::<Vec<_>>().join(",")
                ),
            )
        })?,
        None => headers.len().checked_sub(1).ok_or_else(|| {
            ArtifactError::new(file, Position::CsvHeader, "expected a header, found none")
        })?,
    };
    let mut out = Vec::new();
    for rec in reader.records() {
        let rec = rec.map_err(csv_error)?;
        let at = || Position::Row {
            row: rec.position().map_or(0, |p| p.record()),
            line: rec.position().map_or(0, |p| p.line()),
        };
        match rec.get(col) {
            Some(cell) if !cell.is_empty() => out.push(cell.to_owned()),
            _ => {
                return Err(ArtifactError::new(
                    file,
                    at(),
                    format!("expected a label in column `{}`, found none", &headers[col]),
                ));
            }
        }
    }
    Ok(out)
}

/// The labels of a `.npy` array: each element must be an integer, and is the label of its
/// decimal text.
pub fn parse_label_npy(file: &str, bytes: &[u8]) -> Result<Vec<String>, ArtifactError> {
    let array = parse_npy(file, bytes)?;
    array
        .data
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            if x.fract() == 0.0 && x.abs() < 9.007_199_254_740_992e15 {
                Ok(format!("{}", x as i64))
            } else {
                Err(ArtifactError::new(
                    file,
                    Position::File,
                    format!("expected integer labels, found {x} (element {i} in C order)"),
                ))
            }
        })
        .collect()
}

/// Parses a matrix [observations × steps] as a JSON array of arrays of numbers (the rows may
/// differ in length here: the statistic says which row is ragged).
pub fn parse_matrix(file: &str, text: &str) -> Result<Vec<Vec<f64>>, ArtifactError> {
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| ArtifactError::json(file, &e))?;
    let bad = |m: String| ArtifactError::new(file, Position::File, m);
    let serde_json::Value::Array(rows) = v else {
        return Err(bad(format!(
            "expected a JSON array of arrays (one per observation), found {}",
            json_kind(&v)
        )));
    };
    rows.iter()
        .enumerate()
        .map(|(r, row)| {
            let serde_json::Value::Array(items) = row else {
                return Err(bad(format!(
                    "row {r} is {}, expected an array of numbers (rows count from 0)",
                    json_kind(row)
                )));
            };
            items
                .iter()
                .enumerate()
                .map(|(c, x)| {
                    x.as_f64().ok_or_else(|| {
                        bad(format!(
                            "row {r}, column {c} is {x}, expected a number (counting from 0)"
                        ))
                    })
                })
                .collect()
        })
        .collect()
}

fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_scores_and_frames() {
        let l = parse_losses(
            "s.json",
            Format::Json,
            br#"{"scores": {"3": 0.5, "10": 1}}"#,
        );
        assert_eq!(
            l.unwrap(),
            Losses::Episodes(BTreeMap::from([(3, 0.5), (10, 1.0)]))
        );
        let f = parse_losses(
            "f.json",
            Format::Json,
            br#"{"frames": [{"episode": 1, "frame": 0, "region": "PRE", "loss": 0.25}]}"#,
        )
        .unwrap();
        assert_eq!(
            f,
            Losses::Frames(vec![Frame {
                episode: 1,
                frame: 0,
                region: Some("PRE".into()),
                loss: 0.25
            }])
        );
    }

    #[test]
    fn json_errors_name_file_line_column_and_expectation() {
        let err = |text: &str| {
            parse_losses("s.json", Format::Json, text.as_bytes())
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            err("{\"scores\": {\n  \"3\": \"x\"}}"),
            "`s.json`:2:10: invalid type: string \"x\", expected f64"
        );
        assert_eq!(
            err("{\"scores\": {\"a\": 1}}"),
            "`s.json`:1:15: expected an episode id (a non-negative integer) as key, found `a`"
        );
        assert_eq!(
            err("{\"scores\": {\"1\": 1, \"1\": 2}}"),
            "`s.json`:1:27: episode 1 appears twice"
        );
        assert_eq!(
            err("{\"score\": {}}"),
            "`s.json`:1:8: unknown field `score`, expected `scores` or `frames`"
        );
        assert_eq!(
            err("{}"),
            "`s.json`: expected an object with a `scores` key (per-episode) or a `frames` key (per-frame)"
        );
        assert_eq!(
            err(
                r#"{"frames": [{"episode": 1, "frame": 0, "loss": 1}, {"episode": 1, "frame": 0, "loss": 2}]}"#
            ),
            "`s.json`: frames[1]: episode 1, frame 0 appears twice (also frames[0])"
        );
        assert!(err("{\"scores\": {\"1\": 1}").starts_with("`s.json`:1:"));
    }

    #[test]
    fn per_frame_losses_average_to_episodes() {
        let f = parse_losses(
            "f.csv",
            Format::Csv,
            b"episode,frame,loss\n2,0,1\n1,0,0.5\n2,1,2\n1,1,0.25\n1,2,0.75\n",
        )
        .unwrap();
        assert_eq!(f.per_episode(), BTreeMap::from([(1, 0.5), (2, 1.5)]));
    }

    #[test]
    fn csv_scores_and_frames() {
        let l = parse_losses("s.csv", Format::Csv, b"episode,score\n3,0.5\n 10 , 1\n").unwrap();
        assert_eq!(l, Losses::Episodes(BTreeMap::from([(3, 0.5), (10, 1.0)])));
        let f = parse_losses(
            "f.csv",
            Format::Csv,
            b"episode,frame,region,loss\n1,0,PRE,0.25\n1,1,BRANCH,0.5\n",
        )
        .unwrap();
        let Losses::Frames(frames) = f else {
            panic!("per-frame input read as per-episode")
        };
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[1].region.as_deref(), Some("BRANCH"));
    }

    #[test]
    fn csv_errors_name_file_row_and_expectation() {
        let err = |text: &str| {
            parse_losses("s.csv", Format::Csv, text.as_bytes())
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            err("episode,score\n1,0.5\n2,abc\n"),
            "`s.csv`: row 2 (line 3): column `score`: expected a finite number, found `abc`"
        );
        assert_eq!(
            err("episode,score\n1,0.5\n1,0.7\n"),
            "`s.csv`: row 2 (line 3): episode 1 appears twice (also row 1)"
        );
        assert_eq!(
            err("ep,score\n1,0.5\n"),
            "`s.csv`: header (line 1): expected the columns `episode,score` or `episode,frame,region,loss`, found `ep,score`"
        );
        assert_eq!(
            err("episode,score\n1,0.5,9\n"),
            "`s.csv`: row 1 (line 2): expected 2 fields, found 3"
        );
        assert_eq!(
            err("episode,score\n-1,0.5\n"),
            "`s.csv`: row 1 (line 2): column `episode`: expected a non-negative integer, found `-1`"
        );
        assert_eq!(
            err("episode,score\n1,NaN\n"),
            "`s.csv`: row 1 (line 2): column `score`: expected a finite number, found `NaN`"
        );
        assert_eq!(
            err("episode,frame,loss\n1,0,1\n1,0,2\n"),
            "`s.csv`: row 2 (line 3): episode 1, frame 0 appears twice (also row 1)"
        );
    }

    /// A `.npy` file as numpy writes it (format 1.0, header padded to a multiple of 64).
    fn npy(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let dict = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        let mut header = dict.into_bytes();
        while !(10 + header.len() + 1).is_multiple_of(64) {
            header.push(b' ');
        }
        header.push(b'\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn npy_float64_and_float32() {
        let data: Vec<u8> = [1.0f64, 2.5, -3.0, 4.0, 5.0, 6.0]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let a = parse_npy("b.npy", &npy("<f8", false, "(2, 3)", &data)).unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data, vec![1.0, 2.5, -3.0, 4.0, 5.0, 6.0]);
        let data: Vec<u8> = [0.5f32, 0.25]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let a = parse_npy("b.npy", &npy("<f4", false, "(2,)", &data)).unwrap();
        assert_eq!(a.data, vec![0.5, 0.25]);
    }

    #[test]
    fn npy_errors_name_header_or_offset() {
        let eight = 1.0f64.to_le_bytes();
        let err = |bytes: Vec<u8>| parse_npy("b.npy", &bytes).unwrap_err().to_string();
        assert_eq!(
            err(npy("<i8", false, "(1,)", &eight)),
            "`b.npy`: header: expected dtype float32 or float64 (`<f4`, `<f8`), found '<i8'"
        );
        assert_eq!(
            err(npy("<f8", true, "(1,)", &eight)),
            "`b.npy`: header: expected C order (`fortran_order: False`), found Fortran order"
        );
        assert_eq!(
            err(npy("<f8", false, "(2,)", &eight)),
            "`b.npy`: at byte offset 128: expected 16 bytes of data for shape [2] of '<f8', found 8"
        );
        assert_eq!(
            err(npy(
                "<f8",
                false,
                "(2,)",
                &[eight, f64::NAN.to_le_bytes()].concat()
            )),
            "`b.npy`: at byte offset 136: expected finite numbers, found NaN (element 1 in C order)"
        );
        assert!(err(b"not numpy".to_vec()).starts_with("`b.npy`: header: expected a NumPy"));
        let mut huge = npy("<f8", false, "(1,)", &eight);
        huge[8] = 0xff;
        huge[9] = 0xff;
        assert!(err(huge).contains("the header claims"));
        assert!(err(npy("<f8", false, "(4294967296, 4294967296)", &eight)).contains("too large"));
    }

    #[test]
    fn label_lists() {
        assert_eq!(
            parse_labels("-", "a, 1,b\n c\t2,\n").unwrap(),
            vec!["a", "1", "b", "c", "2"]
        );
        assert_eq!(
            parse_labels("-", r#"[1, "slip", "a b", -3]"#).unwrap(),
            vec!["1", "slip", "a b", "-3"]
        );
        assert_eq!(parse_labels("-", "").unwrap(), Vec::<String>::new());
        assert_eq!(
            parse_labels("--a", "x,,y").unwrap_err().to_string(),
            "`--a`:1:3: expected a label before this comma, found none"
        );
        let e = parse_labels("l.json", "[1,\n 2.5]")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("`l.json`:2:4: ") && e.contains("expected a label"),
            "{e}"
        );
        assert_eq!(
            parse_label_column("l.csv", b"id,mode\n1,slip\n2,grasp\n", None).unwrap(),
            vec!["slip", "grasp"]
        );
        assert_eq!(
            parse_label_column("l.csv", b"id,mode\n1,slip\n2,\n", Some("mode"))
                .unwrap_err()
                .to_string(),
            "`l.csv`: row 2 (line 3): expected a label in column `mode`, found none"
        );
        assert_eq!(
            parse_label_column("l.csv", b"id,mode\n1,slip\n", Some("key"))
                .unwrap_err()
                .to_string(),
            "`l.csv`: header (line 1): expected a column `key`, found `id,mode`"
        );
    }

    #[test]
    fn npy_labels_are_integers() {
        let data: Vec<u8> = [1.0f64, 2.0, -3.0]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        assert_eq!(
            parse_label_npy("l.npy", &npy("<f8", false, "(3,)", &data)).unwrap(),
            vec!["1", "2", "-3"]
        );
        let data: Vec<u8> = [1.0f64, 1.5].iter().flat_map(|x| x.to_le_bytes()).collect();
        assert_eq!(
            parse_label_npy("l.npy", &npy("<f8", false, "(2,)", &data))
                .unwrap_err()
                .to_string(),
            "`l.npy`: expected integer labels, found 1.5 (element 1 in C order)"
        );
    }

    #[test]
    fn number_lists() {
        assert_eq!(
            parse_numbers("-", "1, 2.5,3\n4 5\t6,\n").unwrap(),
            vec![1.0, 2.5, 3.0, 4.0, 5.0, 6.0]
        );
        assert_eq!(parse_numbers("-", " [1, 2e-3]").unwrap(), vec![1.0, 0.002]);
        assert_eq!(parse_numbers("-", "").unwrap(), Vec::<f64>::new());
        assert_eq!(
            parse_numbers("--a", "1,2,x3").unwrap_err().to_string(),
            "`--a`:1:5: expected a finite number, found `x3`"
        );
        assert_eq!(
            parse_numbers("m.txt", "1\n2 nan").unwrap_err().to_string(),
            "`m.txt`:2:3: expected a finite number, found `nan`"
        );
        assert_eq!(
            parse_numbers("--a", "1,,2").unwrap_err().to_string(),
            "`--a`:1:3: expected a number before this comma, found none"
        );
        assert!(
            parse_numbers("--a", "[1, \"a\"]")
                .unwrap_err()
                .to_string()
                .starts_with("`--a`:1:")
        );
    }
}
