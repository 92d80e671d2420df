//! The auditor: computes audit stages in-process from their resolved fields, and
//! writes each result as JSON at `campaign::audit_result_path`.
//!
//! A [`Job`] is built on the scheduler's thread with everything it needs (fields, split ids,
//! effective status), so the computation itself runs on a worker like any command. Every result
//! carries `kind`, `status`, `inputs` (path → sha256 of every file read), `params` (the
//! resolved fields: seeds, resample counts, levels) and `splits` (name → blake3 of the ids),
//! beside the kind's own fields, which are
//! those of `crate::stats` (and so of `dossier stats`).
//!
//! Reading inputs. A file of numbers (`wilson`, `mcnemar`, `welch`, `stouffer`, `summary`,
//! `spearman`) is
//! a `.npy` array, a JSON number or array (or, with `field`, the value of that key of a JSON
//! object), a CSV with a header (the `field` column, else the last one), or numbers separated by
//! commas and whitespace. Scores and losses (`auc`, `permutation`, `mia`, `lira`) are the JSON
//! or CSV score files; banks are `.npy`; region labels a JSON array or one label
//! per line; `agreement` labels are read like numbers, as text (see `parse_labels` in
//! `audit::inputs`). `precision` reads its scores and positives as files of numbers;
//! `crossing` its matrices as a 2-D `.npy` or a JSON array of arrays. An audit id field reads
//! that audit's result.
//!
//! Every failure is an [`AuditError`], whose message names the file, field, split or
//! expression at fault.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{Value, json};

use crate::audit::inputs::{self, ArtifactError, Losses, Position};
use crate::base::tree::Tree;
use crate::project::campaign::{Campaign, Stage, StageKind};
use crate::project::kinds::AuditKind;
use crate::project::manifest::Status;
use crate::stats;
use crate::stats::StatsError;
use crate::stats::rank::Bootstrap;

/// Why an audit could not be computed, or its result not written. The message of each variant
/// is what the failed stage reports (and what the release verifier quotes).
#[derive(Debug, thiserror::Error)]
pub enum AuditError {
    /// An input file could not be read.
    #[error("cannot read `{path}`: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    /// An input file is not UTF-8 text.
    #[error("`{path}` is not UTF-8 text")]
    NotUtf8 { path: String },
    /// The result of audit `id`, read as an input, is not JSON.
    #[error(
        "`{path}` (the result of `{id}`) is not JSON: line {}, column {}: {source}",
        .source.line(),
        .source.column()
    )]
    NotJsonResult {
        path: String,
        id: String,
        source: serde_json::Error,
    },
    /// A malformed input file: its name, where in it, and what was expected.
    #[error(transparent)]
    Artifact(#[from] ArtifactError),
    /// A JSON input without the `field` it was to be read from.
    #[error(
        "`{path}` has no field `{field}` (expected an object with a number or an array of numbers under `{field}`)"
    )]
    NoField { path: String, field: String },
    /// A CSV input without the column it was to be read from.
    #[error("`{path}` has no column `{column}` (columns: {})", .columns.join(", "))]
    NoColumn {
        path: String,
        column: String,
        columns: Vec<String>,
    },
    /// A CSV input whose header names no column.
    #[error("`{path}` has an empty header")]
    EmptyHeader { path: String },
    /// A field the kind needs is missing from the stage.
    #[error("field `{name}` is missing")]
    MissingField { name: String },
    /// A field (or what it names) is not what the kind needs.
    #[error("`{name}` {why}")]
    Field { name: String, why: String },
    /// A split field names a split the campaign does not define.
    #[error("split `{name}` is not known")]
    UnknownSplit { name: String },
    /// A `wilson` outcome (1-based `index`) that is neither 0 nor 1.
    #[error("outcome {index} is {value}, expected 0 or 1")]
    Outcome { index: usize, value: f64 },
    /// An expression over audit results that does not parse.
    #[error("`{expr}` does not parse: {source}")]
    ExprParse {
        expr: String,
        source: minijinja::Error,
    },
    /// An expression over audit results that does not evaluate.
    #[error("`{expr}` does not evaluate: {source}")]
    ExprEval {
        expr: String,
        source: minijinja::Error,
    },
    /// A `conformal` coordinate of result `id` that is not a number.
    #[error("coordinate `{coordinate}` of `{id}` is {value}, not a number")]
    Coordinate {
        coordinate: String,
        id: String,
        value: Value,
    },
    /// The statistic refused its input.
    #[error(transparent)]
    Stats(#[from] StatsError),
    /// A kind's value is not a JSON object.
    #[error("an audit result must be an object")]
    NotObject,
    /// A value could not be turned into JSON.
    #[error(transparent)]
    Serialize(serde_json::Error),
    /// The result file could not be written.
    #[error("cannot write `{path}`: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
}

/// A malformed input `path` (the message says what was expected).
fn malformed(path: &str, why: impl Into<String>) -> AuditError {
    ArtifactError::new(path, Position::File, why).into()
}

/// A malformed input `path` at the line and column of a serde_json error.
fn malformed_at(path: &str, e: &serde_json::Error, why: String) -> AuditError {
    let at = Position::LineCol {
        line: e.line(),
        col: e.column(),
    };
    ArtifactError::new(path, at, why).into()
}

/// One audit to compute.
#[derive(Debug, Clone)]
pub struct Job {
    pub id: String,
    pub kind: AuditKind,
    pub fields: BTreeMap<String, Value>,
    /// The ids of every split the audit names.
    pub splits: BTreeMap<String, Vec<u64>>,
    /// Their hashes (the result names the exact splits it used).
    pub split_hashes: BTreeMap<String, String>,
    pub status: Status,
    pub result: String,
    /// Whether the audit reads only other audits' results (no file, no run's output), so that
    /// its status is exactly the weakest of theirs and a part's status can be told from the
    /// results that part read.
    pub reads_only_audits: bool,
}

/// Reads input files, remembering the sha256 of each.
struct Inputs<'a, T: Tree + ?Sized> {
    root: &'a T,
    read: BTreeMap<String, String>,
}

impl<T: Tree + ?Sized> Inputs<'_, T> {
    fn bytes(&mut self, rel: &str) -> Result<Vec<u8>, AuditError> {
        let bytes = self.root.read(rel).map_err(|source| AuditError::Read {
            path: rel.to_owned(),
            source,
        })?;
        self.read
            .insert(rel.to_owned(), crate::base::canonical::sha256_hex(&bytes));
        Ok(bytes)
    }

    fn text(&mut self, rel: &str) -> Result<String, AuditError> {
        let bytes = self.bytes(rel)?;
        String::from_utf8(bytes).map_err(|_| AuditError::NotUtf8 {
            path: rel.to_owned(),
        })
    }

    /// The result of audit `id`.
    fn audit(&mut self, id: &str) -> Result<Value, AuditError> {
        let path = crate::project::campaign::audit_result_path(id);
        let text = self.text(&path)?;
        serde_json::from_str(&text).map_err(|source| AuditError::NotJsonResult {
            path,
            id: id.to_owned(),
            source,
        })
    }

    /// Numbers from one file (see the module doc).
    fn numbers(&mut self, rel: &str, field: Option<&str>) -> Result<Vec<f64>, AuditError> {
        if rel.ends_with(".npy") {
            let bytes = self.bytes(rel)?;
            return Ok(inputs::parse_npy(rel, &bytes)?.data);
        }
        let text = self.text(rel)?;
        if rel.ends_with(".json") {
            let v: Value = serde_json::from_str(&text)
                .map_err(|e| malformed_at(rel, &e, format!("not JSON: {e}")))?;
            let v = match field {
                Some(f) => v.get(f).cloned().ok_or_else(|| AuditError::NoField {
                    path: rel.to_owned(),
                    field: f.to_owned(),
                })?,
                None => v,
            };
            return json_numbers(rel, &v);
        }
        if rel.ends_with(".csv") {
            return csv_column(rel, &text, field);
        }
        Ok(inputs::parse_numbers(rel, &text)?)
    }

    fn numbers_all(
        &mut self,
        rels: &[String],
        field: Option<&str>,
    ) -> Result<Vec<f64>, AuditError> {
        let mut out = Vec::new();
        for r in rels {
            out.extend(self.numbers(r, field)?);
        }
        Ok(out)
    }

    /// Labels from one file (`agreement`): an integer `.npy` array, a JSON array of strings
    /// and integers (with `field`, the array under that key of a JSON object), the `field`
    /// column (else the last) of a CSV with a header, or labels separated by commas and
    /// whitespace.
    fn label_list(&mut self, rel: &str, field: Option<&str>) -> Result<Vec<String>, AuditError> {
        let bytes = self.bytes(rel)?;
        if rel.ends_with(".npy") {
            return Ok(inputs::parse_label_npy(rel, &bytes)?);
        }
        if rel.ends_with(".csv") {
            return Ok(inputs::parse_label_column(rel, &bytes, field)?);
        }
        let text = String::from_utf8(bytes).map_err(|_| AuditError::NotUtf8 {
            path: rel.to_owned(),
        })?;
        match field {
            Some(f) if rel.ends_with(".json") => {
                let v: Value = serde_json::from_str(&text)
                    .map_err(|e| malformed_at(rel, &e, format!("not JSON: {e}")))?;
                let items = v.get(f).ok_or_else(|| AuditError::NoField {
                    path: rel.to_owned(),
                    field: f.to_owned(),
                })?;
                let items = items.as_array().ok_or_else(|| {
                    malformed(
                        rel,
                        format!("`{f}` is {items}, expected an array of labels"),
                    )
                })?;
                items
                    .iter()
                    .enumerate()
                    .map(|(i, x)| match x {
                        Value::String(s) => Ok(s.clone()),
                        Value::Number(n) if n.is_i64() || n.is_u64() => Ok(n.to_string()),
                        _ => Err(malformed(
                            rel,
                            format!("`{f}` item {i} is {x}, expected a string or integer label"),
                        )),
                    })
                    .collect()
            }
            _ => Ok(inputs::parse_labels(rel, &text)?),
        }
    }

    fn losses(&mut self, rel: &str) -> Result<Losses, AuditError> {
        let bytes = self.bytes(rel)?;
        let format = inputs::Format::of(Path::new(rel)).ok_or_else(|| {
            malformed(rel, "expected a `.json` or `.csv` file of scores or losses")
        })?;
        Ok(inputs::parse_losses(rel, format, &bytes)?)
    }

    fn bank(&mut self, rel: &str) -> Result<stats::bank::Bank, AuditError> {
        let bytes = self.bytes(rel)?;
        let array = inputs::parse_npy(rel, &bytes)?;
        Ok(stats::bank::Bank::from_array(rel, array)?)
    }

    fn regions(&mut self, rel: &str) -> Result<Vec<String>, AuditError> {
        let text = self.text(rel)?;
        if rel.ends_with(".json") {
            return serde_json::from_str::<Vec<String>>(&text).map_err(|e| {
                malformed_at(
                    rel,
                    &e,
                    format!("expected a JSON array of region labels: {e}"),
                )
            });
        }
        Ok(text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(str::to_owned)
            .collect())
    }
}

fn json_numbers(rel: &str, v: &Value) -> Result<Vec<f64>, AuditError> {
    match v {
        Value::Number(n) => Ok(vec![n.as_f64().unwrap_or(f64::NAN)]),
        Value::Bool(b) => Ok(vec![f64::from(u8::from(*b))]),
        Value::Array(items) => items
            .iter()
            .enumerate()
            .map(|(i, x)| match x {
                Value::Number(n) => n
                    .as_f64()
                    .ok_or_else(|| malformed(rel, format!("item {i} is not a number"))),
                Value::Bool(b) => Ok(f64::from(u8::from(*b))),
                _ => Err(malformed(
                    rel,
                    format!("item {i} is {x}, expected a number"),
                )),
            })
            .collect(),
        Value::Object(m) if m.contains_key("scores") => match &m["scores"] {
            Value::Object(scores) => scores
                .iter()
                .map(|(k, x)| {
                    x.as_f64()
                        .ok_or_else(|| malformed(rel, format!("score of `{k}` is not a number")))
                })
                .collect(),
            _ => Err(malformed(rel, "`scores` is not an object")),
        },
        _ => Err(malformed(
            rel,
            "expected a number or an array of numbers (or give `field`)",
        )),
    }
}

/// The `field` column (else the last) of a CSV with a header.
fn csv_column(rel: &str, text: &str, field: Option<&str>) -> Result<Vec<f64>, AuditError> {
    let mut reader = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| malformed(rel, format!("cannot read the header: {e}")))?
        .clone();
    let col = match field {
        Some(f) => headers
            .iter()
            .position(|h| h == f)
            .ok_or_else(|| no_column(rel, f, &headers))?,
        None => headers
            .len()
            .checked_sub(1)
            .ok_or_else(|| AuditError::EmptyHeader {
                path: rel.to_owned(),
            })?,
    };
    let mut out = Vec::new();
    for (row, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| malformed(rel, format!("row {}: {e}", row + 1)))?;
        let cell = rec.get(col).unwrap_or("");
        let x: f64 = cell.trim().parse().map_err(|_| {
            malformed(
                rel,
                format!(
                    "row {} (line {}), column `{}`: expected a number, found `{cell}`",
                    row + 1,
                    row + 2,
                    &headers[col]
                ),
            )
        })?;
        out.push(x);
    }
    Ok(out)
}

/// `column` is not among the `headers` of CSV file `path`.
fn no_column(path: &str, column: &str, headers: &csv::StringRecord) -> AuditError {
    AuditError::NoColumn {
        path: path.to_owned(),
        column: column.to_owned(),
        columns: headers.iter().map(str::to_owned).collect(),
    }
}

fn missing(name: &str) -> AuditError {
    AuditError::MissingField {
        name: name.to_owned(),
    }
}

fn str_field<'a>(fields: &'a BTreeMap<String, Value>, name: &str) -> Result<&'a str, AuditError> {
    fields
        .get(name)
        .and_then(Value::as_str)
        .ok_or_else(|| missing(name))
}

fn list_field(fields: &BTreeMap<String, Value>, name: &str) -> Result<Vec<String>, AuditError> {
    match fields.get(name) {
        Some(Value::String(s)) => Ok(vec![s.clone()]),
        Some(Value::Array(items)) => Ok(items
            .iter()
            .filter_map(|v| v.as_str().map(str::to_owned))
            .collect()),
        _ => Err(missing(name)),
    }
}

fn u64_field(fields: &BTreeMap<String, Value>, name: &str) -> Option<u64> {
    fields.get(name).and_then(Value::as_u64)
}

fn f64_field(fields: &BTreeMap<String, Value>, name: &str) -> Option<f64> {
    fields.get(name).and_then(Value::as_f64)
}

fn bootstrap(fields: &BTreeMap<String, Value>) -> Option<Bootstrap> {
    let b = fields.get("bootstrap")?;
    Some(Bootstrap {
        resamples: b.get("resamples")?.as_u64()? as usize,
        seed: b.get("seed")?.as_u64()?,
        level: b.get("level").and_then(Value::as_f64).unwrap_or(0.95),
    })
}

fn horizon(fields: &BTreeMap<String, Value>) -> Result<(usize, usize), AuditError> {
    let h = fields
        .get("horizon")
        .and_then(Value::as_array)
        .ok_or_else(|| missing("horizon"))?;
    match (
        h.first().and_then(Value::as_u64),
        h.get(1).and_then(Value::as_u64),
    ) {
        (Some(a), Some(b)) => Ok((a as usize, b as usize)),
        _ => Err(AuditError::Field {
            name: "horizon".to_owned(),
            why: "must be `[start, end]`".to_owned(),
        }),
    }
}

/// Whether every input of `stage` is another audit's result.
fn reads_only_audits(c: &Campaign, stage: &Stage) -> bool {
    let mut results = std::collections::BTreeSet::new();
    for &j in &stage.after {
        match c.stages.get(j) {
            Some(s) if s.kind() == StageKind::Audit => {
                results.insert(crate::project::campaign::audit_result_path(&s.id));
            }
            _ => return false,
        }
    }
    stage
        .deps
        .iter()
        .all(|d| results.contains(&crate::project::validator::normalize(d)))
}

/// The `status` an audit result states (a result without one counts as exploratory).
fn result_status(result: &Value) -> Status {
    result
        .get("status")
        .and_then(|s| serde_json::from_value(s.clone()).ok())
        .unwrap_or(Status::Exploratory)
}

/// One reference token of a JSON pointer (RFC 6901): `~` as `~0`, `/` as `~1`.
pub fn pointer_token(key: &str) -> String {
    key.replace('~', "~0").replace('/', "~1")
}

fn to_value<T: serde::Serialize>(r: Result<T, StatsError>) -> Result<Value, AuditError> {
    serde_json::to_value(r?).map_err(AuditError::Serialize)
}

/// The environment expressions over audit results are evaluated in (`derive`, `conformal`
/// coordinates, prediction rules): strict undefined, and `abs`, `log`, `sqrt`.
pub fn expression_env() -> minijinja::Environment<'static> {
    let mut env = minijinja::Environment::new();
    env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
    env.add_function("abs", |x: f64| x.abs());
    env.add_function("log", |x: f64| x.ln());
    env.add_function("sqrt", |x: f64| x.sqrt());
    env
}

/// Evaluates a minijinja expression with `audits` (and `this`, `id` when given).
fn eval(
    expr: &str,
    audits: &BTreeMap<String, Value>,
    this: Option<(&str, &Value)>,
) -> Result<Value, AuditError> {
    let env = expression_env();
    let e = env
        .compile_expression(expr)
        .map_err(|source| AuditError::ExprParse {
            expr: expr.to_owned(),
            source,
        })?;
    let audits = minijinja::Value::from(minijinja::value::Serde(audits));
    let v = match this {
        Some((id, this)) => e.eval(minijinja::context! { audits => audits, id => id, this => minijinja::Value::from(minijinja::value::Serde(this)) }),
        None => e.eval(minijinja::context! { audits => audits }),
    }
    .map_err(|source| AuditError::ExprEval {
        expr: expr.to_owned(),
        source,
    })?;
    serde_json::to_value(&v).map_err(AuditError::Serialize)
}

/// The text of an audit result file: `result` as pretty JSON with a final newline. What
/// [`Job::run`] writes, and what the release verifier puts in place of an archived result when
/// it recomputes one.
pub fn result_text(result: &Value) -> Result<String, AuditError> {
    let mut text = serde_json::to_string_pretty(result).map_err(AuditError::Serialize)?;
    text.push('\n');
    Ok(text)
}

impl Job {
    pub fn new(c: &Campaign, stage: &Stage, status: Status) -> Job {
        Job {
            id: stage.id.clone(),
            kind: stage.audit_kind().expect("an audit stage"),
            fields: stage.fields.clone(),
            splits: stage
                .splits
                .iter()
                .filter_map(|s| c.splits.get(s).map(|v| (s.clone(), v.ids.clone())))
                .collect(),
            split_hashes: stage
                .splits
                .iter()
                .filter_map(|s| c.splits.get(s).map(|v| (s.clone(), v.hash.clone())))
                .collect(),
            status,
            result: crate::project::campaign::audit_result_path(&stage.id),
            reads_only_audits: reads_only_audits(c, stage),
        }
    }

    fn split(&self, field: &str) -> Result<&[u64], AuditError> {
        let name = str_field(&self.fields, field)?;
        self.splits
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| AuditError::UnknownSplit {
                name: name.to_owned(),
            })
    }

    /// Computes the audit and writes its result.
    pub fn run(&self, root: &Path) -> Result<(), AuditError> {
        let value = self.compute(root)?;
        let text = result_text(&value)?;
        crate::base::atomic::write(&root.join(&self.result), text.as_bytes()).map_err(|source| {
            AuditError::Write {
                path: self.result.clone(),
                source,
            }
        })
    }

    /// The result: the kind's fields, then `kind`, `status`, `inputs`, `params`, and
    /// `field_status` where a part of the result has a status of its own.
    ///
    /// `status` is the weakest status of everything the audit read. A part computed from
    /// fewer inputs (a `conformal` candidate: the replicas and that candidate; `K`, `alpha`
    /// and `replica_scores`: the replicas) has the weakest status of those alone, and
    /// `field_status` maps the JSON pointer of every part whose status differs from
    /// `status` to it (absent when none does). A value inside a part has the part's status.
    pub fn compute<T: Tree + ?Sized>(&self, root: &T) -> Result<Value, AuditError> {
        let mut inputs = Inputs {
            root,
            read: BTreeMap::new(),
        };
        let mut parts = BTreeMap::new();
        let (mut value, extra_status) = self.kind_value(&mut inputs, &mut parts)?;
        let status = extra_status.map_or(self.status, |s| s.max(self.status));
        // What every part shares besides the results it read: nothing, when the audit reads
        // only audits (an audit has no status of its own); else, to be safe, all of it.
        let common = if self.reads_only_audits {
            Status::Confirmatory
        } else {
            status
        };
        let field_status: BTreeMap<String, &str> = parts
            .into_iter()
            .map(|(pointer, st): (String, Status)| (pointer, st.max(common)))
            .filter(|(_, st)| *st != status)
            .map(|(pointer, st)| (pointer, crate::ledger::rules::status_str(st)))
            .collect();
        let Value::Object(map) = &mut value else {
            return Err(AuditError::NotObject);
        };
        map.insert("kind".to_owned(), json!(self.kind));
        map.insert(
            "status".to_owned(),
            json!(crate::ledger::rules::status_str(status)),
        );
        if !field_status.is_empty() {
            map.insert("field_status".to_owned(), json!(field_status));
        }
        map.insert("inputs".to_owned(), json!(inputs.read));
        map.insert("params".to_owned(), json!(self.fields));
        if !self.split_hashes.is_empty() {
            map.insert("splits".to_owned(), json!(self.split_hashes));
        }
        Ok(value)
    }

    /// The kind's own result fields, and (for `derive`) the weakest status it read; `parts`
    /// gets the status of each part computed from only some of the results read (JSON
    /// pointer → the weakest status of those results).
    fn kind_value<T: Tree + ?Sized>(
        &self,
        inp: &mut Inputs<'_, T>,
        parts: &mut BTreeMap<String, Status>,
    ) -> Result<(Value, Option<Status>), AuditError> {
        let f = &self.fields;
        let field = f.get("field").and_then(Value::as_str);
        let v = match self.kind {
            AuditKind::Wilson => {
                let outcomes = inp.numbers(str_field(f, "outcomes")?, field)?;
                let k = outcomes.iter().filter(|&&x| x == 1.0).count() as u64;
                if let Some(bad) = outcomes.iter().position(|&x| x != 0.0 && x != 1.0) {
                    return Err(AuditError::Outcome {
                        index: bad + 1,
                        value: outcomes[bad],
                    });
                }
                to_value(stats::proportion::wilson(
                    k,
                    outcomes.len() as u64,
                    f64_field(f, "level").unwrap_or(0.95),
                ))?
            }
            AuditKind::Mcnemar => {
                let cond = inp.numbers(str_field(f, "condition")?, field)?;
                let reference = inp.numbers(str_field(f, "reference")?, field)?;
                to_value(stats::proportion::mcnemar(&cond, &reference))?
            }
            AuditKind::Agreement => {
                let a = inp.label_list(str_field(f, "a")?, field)?;
                let b = inp.label_list(str_field(f, "b")?, field)?;
                let level = f64_field(f, "level").unwrap_or(0.95);
                to_value(stats::agreement::agreement(&a, &b, level))?
            }
            AuditKind::Welch => {
                let a = inp.numbers_all(&list_field(f, "a")?, field)?;
                let b = inp.numbers_all(&list_field(f, "b")?, field)?;
                to_value(stats::location::welch(&a, &b))?
            }
            AuditKind::Stouffer => {
                let p = inp.numbers_all(&list_field(f, "p")?, field)?;
                to_value(stats::combine::stouffer(&p))?
            }
            AuditKind::Summary => {
                let values = inp.numbers_all(&list_field(f, "values")?, field)?;
                to_value(stats::location::summary(&values))?
            }
            AuditKind::Quantiles => {
                let values = inp.numbers_all(&list_field(f, "values")?, field)?;
                to_value(stats::location::quantiles(&values, &[]))?
            }
            AuditKind::Spearman => {
                let x = inp.numbers(str_field(f, "x")?, field)?;
                let y = inp.numbers(str_field(f, "y")?, field)?;
                let permutations = u64_field(f, "permutations").map(|n| n as usize);
                let seed = u64_field(f, "seed");
                if seed.is_some() && permutations.is_none() {
                    return Err(AuditError::Field {
                        name: "seed".to_owned(),
                        why: "is given without `permutations` (a seed only draws permutations)"
                            .to_owned(),
                    });
                }
                to_value(stats::correlation::spearman(&x, &y, permutations, seed))?
            }
            AuditKind::Auc | AuditKind::Permutation => {
                let scores = inp.losses(str_field(f, "scores")?)?.per_episode();
                let src = str_field(f, "scores")?;
                let members = stats::membership::align(
                    &scores,
                    self.split("members")?,
                    str_field(f, "members")?,
                    src,
                )?;
                let nonmembers = stats::membership::align(
                    &scores,
                    self.split("nonmembers")?,
                    str_field(f, "nonmembers")?,
                    src,
                )?;
                let lower = f
                    .get("lower_is_member")
                    .and_then(Value::as_bool)
                    .unwrap_or(false);
                if self.kind == AuditKind::Auc {
                    to_value(stats::rank::auc(&members, &nonmembers, lower, bootstrap(f)))?
                } else {
                    let n = u64_field(f, "permutations").ok_or_else(|| missing("permutations"))?
                        as usize;
                    let seed = u64_field(f, "seed").ok_or_else(|| missing("seed"))?;
                    to_value(stats::rank::permutation(
                        &members,
                        &nonmembers,
                        lower,
                        n,
                        seed,
                    ))?
                }
            }
            AuditKind::Mia => self.mia(inp)?,
            AuditKind::Lira => {
                let model_src = str_field(f, "model")?;
                let members = self.split("members")?;
                let members_name = str_field(f, "members")?;
                let model = inp.losses(model_src)?.per_episode();
                let model = stats::membership::align(&model, members, members_name, model_src)?;
                let mut refs = Vec::new();
                for r in list_field(f, "references")? {
                    let l = inp.losses(&r)?.per_episode();
                    refs.push(stats::membership::align(&l, members, members_name, &r)?);
                }
                to_value(stats::membership::lira(&model, &refs))?
            }
            AuditKind::Divergence => {
                let bank = inp.bank(str_field(f, "bank")?)?;
                let refs = list_field(f, "references")?
                    .iter()
                    .map(|r| inp.bank(r))
                    .collect::<Result<Vec<_>, _>>()?;
                let regions = inp.regions(str_field(f, "regions")?)?;
                to_value(stats::bank::divergence(
                    &bank,
                    &refs,
                    &regions,
                    horizon(f)?,
                    bootstrap(f),
                ))?
            }
            AuditKind::Floor => {
                let banks = list_field(f, "banks")?
                    .iter()
                    .map(|r| inp.bank(r))
                    .collect::<Result<Vec<_>, _>>()?;
                let regions = inp.regions(str_field(f, "regions")?)?;
                to_value(stats::bank::floor(&banks, &regions, horizon(f)?))?
            }
            AuditKind::Closure => {
                let read = |inp: &mut Inputs<'_, T>, name: &str| -> Result<Value, AuditError> {
                    inp.audit(str_field(f, name)?)
                };
                let not = |name: &'static str, what: &'static str| {
                    move |e: serde_json::Error| AuditError::Field {
                        name: name.to_owned(),
                        why: format!("is not a {what} result: {e}"),
                    }
                };
                let model: stats::bank::Divergence = serde_json::from_value(read(inp, "model")?)
                    .map_err(not("model", "divergence"))?;
                let base: stats::bank::Divergence = serde_json::from_value(read(inp, "base")?)
                    .map_err(not("base", "divergence"))?;
                let floor: stats::bank::Floor =
                    serde_json::from_value(read(inp, "floor")?).map_err(not("floor", "floor"))?;
                to_value(stats::bank::closure(&model, &base, &floor, bootstrap(f)))?
            }
            AuditKind::Conformal => self.conformal(inp, parts)?,
            AuditKind::Precision => self.precision(inp)?,
            AuditKind::Crossing => self.crossing(inp)?,
            AuditKind::Derive => {
                let expr = str_field(f, "expr")?;
                let mut audits = BTreeMap::new();
                let mut weakest: Option<Status> = None;
                for name in crate::project::validator::audit_refs(expr) {
                    let v = inp.audit(name)?;
                    let st: Option<Status> = v
                        .get("status")
                        .and_then(|s| serde_json::from_value(s.clone()).ok());
                    weakest = weakest.max(st);
                    audits.insert(name.to_owned(), v);
                }
                let value = eval(expr, &audits, None)?;
                return Ok((json!({ "value": value }), weakest));
            }
            AuditKind::Tally => {
                let src = str_field(f, "source")?;
                let by = str_field(f, "by")?;
                let rows = self.labels(inp, src, by)?;
                // An empty cell (or a JSON null) is a row without a label, such as a trial
                // that succeeded in a file of failure modes: it is not counted as a label.
                let labels: Vec<&String> = rows.iter().flatten().collect();
                let unlabelled = rows.len() - labels.len();
                let mut counts: BTreeMap<String, u64> = BTreeMap::new();
                for l in &labels {
                    *counts.entry((*l).clone()).or_default() += 1;
                }
                // The most frequent label; ties go to the first in sorted order.
                let dominant = counts
                    .iter()
                    .fold(None::<(&String, u64)>, |best, (k, &n)| match best {
                        Some((_, m)) if m >= n => best,
                        _ => Some((k, n)),
                    })
                    .map(|(k, _)| k.clone());
                json!({
                    "counts": counts,
                    "dominant": dominant,
                    "n": labels.len(),
                    "unlabelled": unlabelled,
                })
            }
        };
        Ok((v, None))
    }

    /// The `by` label of every row, `None` for a row whose label is empty (or null).
    fn labels<T: Tree + ?Sized>(
        &self,
        inp: &mut Inputs<'_, T>,
        src: &str,
        by: &str,
    ) -> Result<Vec<Option<String>>, AuditError> {
        let text = inp.text(src)?;
        if src.ends_with(".json") {
            let rows: Vec<serde_json::Map<String, Value>> =
                serde_json::from_str(&text).map_err(|e| {
                    malformed_at(src, &e, format!("expected a JSON array of objects: {e}"))
                })?;
            return rows
                .iter()
                .enumerate()
                .map(|(i, r)| match r.get(by) {
                    Some(Value::String(s)) => Ok((!s.trim().is_empty()).then(|| s.clone())),
                    Some(Value::Null) => Ok(None),
                    Some(v) => Ok(Some(v.to_string())),
                    None => Err(malformed(src, format!("row {} has no `{by}`", i + 1))),
                })
                .collect();
        }
        let mut reader = csv::ReaderBuilder::new().from_reader(text.as_bytes());
        let headers = reader
            .headers()
            .map_err(|e| malformed(src, format!("cannot read the header: {e}")))?
            .clone();
        let col = headers
            .iter()
            .position(|h| h == by)
            .ok_or_else(|| no_column(src, by, &headers))?;
        reader
            .records()
            .enumerate()
            .map(|(i, r)| {
                r.map(|r| {
                    let cell = r.get(col).unwrap_or("");
                    (!cell.trim().is_empty()).then(|| cell.to_owned())
                })
                .map_err(|e| malformed(src, format!("row {}: {e}", i + 1)))
            })
            .collect()
    }

    fn mia<T: Tree + ?Sized>(&self, inp: &mut Inputs<'_, T>) -> Result<Value, AuditError> {
        let f = &self.fields;
        let members = self.split("members")?.to_vec();
        let nonmembers = self.split("nonmembers")?.to_vec();
        let model = inp.losses(str_field(f, "model")?)?;
        let nulls = list_field(f, "null_models")?
            .iter()
            .map(|r| inp.losses(r))
            .collect::<Result<Vec<_>, _>>()?;
        let frames = u64_field(f, "frames").map(|n| n as usize);
        let draws = u64_field(f, "draws").unwrap_or(1);
        let frame_seed = u64_field(f, "frame_seed").unwrap_or(0);
        let per_draw = |l: &Losses| -> Result<Vec<BTreeMap<u64, f64>>, AuditError> {
            match (l, frames) {
                (Losses::Frames(all), Some(n)) => (0..draws)
                    .map(|d| {
                        stats::membership::draw_frames(all, n, d, frame_seed)
                            .map_err(AuditError::from)
                    })
                    .collect(),
                (Losses::Episodes(_), Some(_)) => Err(AuditError::Field {
                    name: "frames".to_owned(),
                    why: "is given but the losses are per episode".to_owned(),
                }),
                (l, None) => Ok(vec![l.per_episode()]),
            }
        };
        let model_draws = per_draw(&model)?;
        let null_draws = nulls.iter().map(per_draw).collect::<Result<Vec<_>, _>>()?;
        let region_frames = match (&model, nulls.iter().all(|n| matches!(n, Losses::Frames(_)))) {
            (Losses::Frames(m), true) if m.iter().any(|x| x.region.is_some()) => {
                let ns: Vec<Vec<stats::Frame>> = nulls
                    .iter()
                    .filter_map(|n| match n {
                        Losses::Frames(x) => Some(x.clone()),
                        Losses::Episodes(_) => None,
                    })
                    .collect();
                Some((m.clone(), ns))
            }
            _ => None,
        };
        let rf = region_frames
            .as_ref()
            .map(|(m, n)| (m.as_slice(), n.as_slice()));
        to_value(stats::membership::mia(
            &model_draws,
            &null_draws,
            &members,
            &nonmembers,
            bootstrap(f),
            rf,
        ))
    }

    /// The joint conformal test. The calibration (`K`, `alpha`, `replica_scores`) reads the
    /// replicas; a candidate's `score`, `p` and `reject` read the replicas and that candidate.
    fn conformal<T: Tree + ?Sized>(
        &self,
        inp: &mut Inputs<'_, T>,
        parts: &mut BTreeMap<String, Status>,
    ) -> Result<Value, AuditError> {
        let f = &self.fields;
        let coords = list_field(f, "coordinates")?;
        let replicas = list_field(f, "replicas")?;
        let candidates = list_field(f, "candidates")?;
        let alpha = f64_field(f, "alpha").unwrap_or(0.05);
        let mut audits = BTreeMap::new();
        for id in replicas.iter().chain(&candidates) {
            let v = inp.audit(id)?;
            audits.insert(id.clone(), v);
        }
        let status_of = |id: &str| result_status(&audits[id]);
        let calibration = replicas
            .iter()
            .map(|r| status_of(r))
            .max()
            .unwrap_or(Status::Confirmatory);
        for field in ["K", "alpha", "replica_scores"] {
            parts.insert(format!("/{field}"), calibration);
        }
        for c in &candidates {
            parts.insert(
                format!("/candidates/{}", pointer_token(c)),
                calibration.max(status_of(c)),
            );
        }
        let vector = |id: &str| -> Result<Vec<f64>, AuditError> {
            coords
                .iter()
                .map(|c| {
                    let v = eval(c, &audits, Some((id, &audits[id])))?;
                    v.as_f64().ok_or_else(|| AuditError::Coordinate {
                        coordinate: c.clone(),
                        id: id.to_owned(),
                        value: v,
                    })
                })
                .collect()
        };
        let reps = replicas
            .iter()
            .map(|r| vector(r))
            .collect::<Result<Vec<_>, _>>()?;
        let cal = stats::conformal::Calibration::new(&reps)?;
        let mut out = serde_json::Map::new();
        let mut replica_scores = Value::Null;
        for c in &candidates {
            let r = cal.test(&vector(c)?, alpha)?;
            let v = serde_json::to_value(&r).map_err(AuditError::Serialize)?;
            replica_scores = v.get("replica_scores").cloned().unwrap_or(Value::Null);
            let mut one = v.as_object().cloned().unwrap_or_default();
            one.remove("replica_scores");
            out.insert(c.clone(), Value::Object(one));
        }
        Ok(json!({
            "K": replicas.len(),
            "replica_scores": replica_scores,
            "candidates": out,
            "alpha": alpha,
        }))
    }
}

/// `precision` and `crossing`.
impl Job {
    /// Precision at k: `scores` and `positives` are files of numbers (the positives 0-based
    /// indices into the scores).
    fn precision<T: Tree + ?Sized>(&self, inp: &mut Inputs<'_, T>) -> Result<Value, AuditError> {
        let f = &self.fields;
        let scores = inp.numbers(str_field(f, "scores")?, None)?;
        let positives = inp.numbers(str_field(f, "positives")?, None)?;
        let positives = stats::precision::indices("positives", &positives)?;
        let k = u64_field(f, "k").ok_or_else(|| missing("k"))?;
        let k = usize::try_from(k).unwrap_or(usize::MAX);
        let lower = f
            .get("lower_is_positive")
            .and_then(Value::as_bool)
            .unwrap_or(false);
        to_value(stats::precision::precision(&scores, &positives, k, lower))
    }

    /// The crossing of mean(a − b) − threshold, with a paired bootstrap when `bootstrap` (and
    /// `seed`) are given.
    fn crossing<T: Tree + ?Sized>(&self, inp: &mut Inputs<'_, T>) -> Result<Value, AuditError> {
        let f = &self.fields;
        let a = inp.matrix(str_field(f, "a")?)?;
        let b = inp.matrix(str_field(f, "b")?)?;
        let steps: Option<Vec<f64>> = f
            .get("steps")
            .and_then(Value::as_array)
            .map(|xs| xs.iter().filter_map(Value::as_f64).collect());
        let threshold = f64_field(f, "threshold").unwrap_or(0.0);
        let field = |name: &str, why: &str| AuditError::Field {
            name: name.to_owned(),
            why: why.to_owned(),
        };
        let boot = match (u64_field(f, "bootstrap"), u64_field(f, "seed")) {
            (Some(resamples), Some(seed)) => Some(Bootstrap {
                resamples: usize::try_from(resamples).unwrap_or(usize::MAX),
                seed,
                level: f64_field(f, "level").unwrap_or(0.95),
            }),
            (Some(_), None) => return Err(field("bootstrap", "needs `seed`")),
            (None, Some(_)) => return Err(field("seed", "is given without `bootstrap`")),
            (None, None) if f.contains_key("level") => {
                return Err(field("level", "is given without `bootstrap`"));
            }
            (None, None) => None,
        };
        to_value(stats::crossing::crossing(
            &a,
            &b,
            steps.as_deref(),
            threshold,
            boot,
        ))
    }
}

impl<T: Tree + ?Sized> Inputs<'_, T> {
    /// A matrix [observations × steps]: a 2-D `.npy` array, or a JSON array of arrays.
    fn matrix(&mut self, rel: &str) -> Result<Vec<Vec<f64>>, AuditError> {
        if rel.ends_with(".npy") {
            let bytes = self.bytes(rel)?;
            let array = inputs::parse_npy(rel, &bytes)?;
            return match array.shape[..] {
                [_, cols] if cols > 0 => Ok(array.data.chunks(cols).map(<[f64]>::to_vec).collect()),
                [rows, 0] => Ok(vec![Vec::new(); rows]),
                _ => Err(malformed(
                    rel,
                    format!(
                        "expected a 2-D array [observations, steps], found shape {:?}",
                        array.shape
                    ),
                )),
            };
        }
        if rel.ends_with(".json") {
            let text = self.text(rel)?;
            return Ok(inputs::parse_matrix(rel, &text)?);
        }
        Err(malformed(
            rel,
            "expected a 2-D `.npy` array or a `.json` array of arrays (observations × steps)",
        ))
    }
}

#[cfg(test)]
mod declared {
    //! Every kind computed on small data: the result's fields are exactly the ones the table of
    //! kinds declares (nothing undeclared is written, and every declared shape occurs), so the
    //! table cannot drift from what the auditor and `stats` write.

    use std::collections::BTreeMap;
    use std::path::Path;

    use serde_json::{Value, json};

    use super::Job;
    use crate::project::kinds::{AuditKind, COMMON_RESULT, KINDS, check_result_path};
    use crate::project::manifest::Status;

    fn npy(shape: &[usize], data: &[f64]) -> Vec<u8> {
        let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
        let mut header = format!(
            "{{'descr': '<f8', 'fortran_order': False, 'shape': ({},), }}",
            dims.join(", ")
        );
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend((header.len() as u16).to_le_bytes());
        out.extend(header.as_bytes());
        for x in data {
            out.extend(x.to_le_bytes());
        }
        out
    }

    fn job(id: &str, kind: &str, fields: Value) -> Job {
        let fields: BTreeMap<String, Value> = serde_json::from_value(fields).unwrap();
        let splits: BTreeMap<String, Vec<u64>> = BTreeMap::from([
            ("m".to_owned(), vec![1, 2, 3]),
            ("n".to_owned(), vec![4, 5, 6]),
        ]);
        let named: Vec<&str> = ["members", "nonmembers"]
            .iter()
            .filter_map(|f| fields.get(*f).and_then(Value::as_str))
            .collect();
        Job {
            id: id.to_owned(),
            kind: AuditKind::parse(kind).unwrap(),
            splits: splits
                .iter()
                .filter(|(k, _)| named.contains(&k.as_str()))
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect(),
            split_hashes: named
                .iter()
                .map(|n| (n.to_string(), "h".to_owned()))
                .collect(),
            fields,
            status: Status::Exploratory,
            result: crate::project::campaign::audit_result_path(id),
            reads_only_audits: false,
        }
    }

    /// Every path to a leaf (a scalar, a list, an empty mapping).
    fn leaves(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            Value::Object(m) if !m.is_empty() => {
                for (k, x) in m {
                    prefix.push(k.clone());
                    leaves(x, prefix, out);
                    prefix.pop();
                }
            }
            _ => out.push(prefix.clone()),
        }
    }

    fn matches(pattern: &[&str], path: &[String]) -> bool {
        match (pattern.first(), path.first()) {
            (Some(&"**"), _) => true,
            (Some(p), Some(x)) => (*p == "*" || p == x) && matches(&pattern[1..], &path[1..]),
            (None, None) => true,
            _ => false,
        }
    }

    fn files(root: &Path) {
        let w = |rel: &str, bytes: &[u8]| std::fs::write(root.join(rel), bytes).unwrap();
        w("o.txt", b"1\n0\n1\n1\n");
        w("r.txt", b"1\n1\n0\n1\n");
        w("a.txt", b"1\n2\n4\n");
        w("b.txt", b"2\n3\n7\n");
        w("p.txt", b"0.01\n0.2\n");
        let scores = |off: f64| {
            let m: BTreeMap<String, f64> = (1..=6)
                .map(|e| (e.to_string(), e as f64 * 0.1 + off))
                .collect();
            serde_json::to_vec(&json!({ "scores": m })).unwrap()
        };
        w("s.json", &scores(0.0));
        w("s1.json", &scores(0.05));
        w("s2.json", &scores(-0.03));
        w("s3.json", &scores(0.11));
        let frames = |off: f64| {
            let mut t = "episode,frame,region,loss\n".to_owned();
            for e in 1..=6 {
                for (f, r) in [(0, "PRE"), (1, "BRANCH")] {
                    t.push_str(&format!(
                        "{e},{f},{r},{}\n",
                        e as f64 * 0.1 + f as f64 + off
                    ));
                }
            }
            t
        };
        w("f.csv", frames(0.0).as_bytes());
        w("f1.csv", frames(0.2).as_bytes());
        w("f2.csv", frames(0.3).as_bytes());
        // Banks [obs 4, samples 2, horizon 2, dim 1].
        let bank = |scale: f64| {
            let data: Vec<f64> = (0..16).map(|i| (i as f64 * 0.37).sin() * scale).collect();
            npy(&[4, 2, 2, 1], &data)
        };
        w("m.npy", &bank(3.0));
        w("base.npy", &bank(9.0));
        w("r1.npy", &bank(1.0));
        w("r2.npy", &bank(1.1));
        w("r3.npy", &bank(0.9));
        w(
            "regions.json",
            b"[\"PRE\", \"BRANCH\", \"PRE\", \"BRANCH\"]",
        );
        w("t.csv", b"trial,mode\n0,slip\n1,\n2,grasp\n3,grasp\n");
        w("sc.txt", b"0.9 0.8 0.8 0.8 0.1\n");
        w("pos.txt", b"1 4\n");
        w("ca.json", b"[[0, 1, 3], [0, 2, 5]]");
        w("cb.npy", &npy(&[2, 3], &[2.0, 2.0, 2.0, 4.0, 3.0, 2.0]));
    }

    #[test]
    fn every_kind_writes_exactly_its_declared_result_fields() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::create_dir_all(root.join("results/audits")).unwrap();
        files(root);
        let boot = json!({"resamples": 20, "seed": 3});
        let div = |bank: &str| {
            json!({"bank": bank, "references": ["r1.npy", "r2.npy"], "regions": "regions.json",
                   "horizon": [0, 2], "bootstrap": boot})
        };
        // In dependency order: closure, conformal and derive read earlier results.
        let jobs = [
            job("wilson", "wilson", json!({"outcomes": "o.txt"})),
            job(
                "mcnemar",
                "mcnemar",
                json!({"condition": "o.txt", "reference": "r.txt"}),
            ),
            job(
                "agreement",
                "agreement",
                json!({"a": "o.txt", "b": "r.txt"}),
            ),
            job("spearman", "spearman", json!({"x": "a.txt", "y": "b.txt"})),
            job("welch", "welch", json!({"a": ["a.txt"], "b": ["b.txt"]})),
            job("stouffer", "stouffer", json!({"p": ["p.txt"]})),
            job("summary", "summary", json!({"values": ["a.txt"]})),
            job("s2", "summary", json!({"values": ["b.txt"]})),
            job("s3", "summary", json!({"values": ["a.txt", "b.txt"]})),
            job("s4", "summary", json!({"values": ["p.txt"]})),
            job("quantiles", "quantiles", json!({"values": ["a.txt"]})),
            job(
                "auc",
                "auc",
                json!({"scores": "s.json", "members": "m", "nonmembers": "n",
                                     "lower_is_member": true, "bootstrap": boot}),
            ),
            job(
                "permutation",
                "permutation",
                json!({"scores": "s.json", "members": "m",
                 "nonmembers": "n", "permutations": 9, "seed": 1}),
            ),
            job(
                "mia",
                "mia",
                json!({"model": "f.csv", "null_models": ["f1.csv", "f2.csv"],
                 "members": "m", "nonmembers": "n", "bootstrap": boot}),
            ),
            job(
                "lira",
                "lira",
                json!({"model": "s.json", "references": ["s1.json", "s2.json", "s3.json"],
                 "members": "m"}),
            ),
            job("divergence", "divergence", div("m.npy")),
            job("div-base", "divergence", div("base.npy")),
            job(
                "floor",
                "floor",
                json!({"banks": ["r1.npy", "r2.npy", "r3.npy"],
                 "regions": "regions.json", "horizon": [0, 2]}),
            ),
            job(
                "closure",
                "closure",
                json!({"model": "divergence", "base": "div-base",
                 "floor": "floor", "bootstrap": boot}),
            ),
            job(
                "conformal",
                "conformal",
                json!({"replicas": ["summary", "s2", "s3"],
                 "candidates": ["s4"], "coordinates": ["this.mean", "this.sd"]}),
            ),
            job(
                "derive",
                "derive",
                json!({"expr": "audits[\"summary\"].mean + 1"}),
            ),
            job("tally", "tally", json!({"source": "t.csv", "by": "mode"})),
            job(
                "precision",
                "precision",
                json!({"scores": "sc.txt", "positives": "pos.txt", "k": 2}),
            ),
            job(
                "crossing",
                "crossing",
                json!({"a": "ca.json", "b": "cb.npy", "steps": [100, 200, 300],
                       "bootstrap": 20, "seed": 3}),
            ),
        ];
        let mut seen = std::collections::BTreeSet::new();
        for j in &jobs {
            j.run(root).unwrap_or_else(|e| panic!("{}: {e}", j.id));
            let text = std::fs::read_to_string(root.join(&j.result)).unwrap();
            let v: Value = serde_json::from_str(&text).unwrap();
            let spec = j.kind.spec();
            let mut paths = Vec::new();
            leaves(&v, &mut Vec::new(), &mut paths);
            // Nothing undeclared is written...
            for p in &paths {
                let segs: Vec<Option<&str>> = p.iter().map(|s| Some(s.as_str())).collect();
                assert!(
                    check_result_path(spec, &segs).is_ok(),
                    "{}: `{}` is not declared in {:?}",
                    j.id,
                    p.join("."),
                    spec.result
                );
            }
            // ...and every declared field is written.
            for pattern in spec.result.iter().chain(&COMMON_RESULT[..4]) {
                let parts: Vec<&str> = pattern.split('.').collect();
                assert!(
                    paths.iter().any(|p| matches(&parts, p)),
                    "{}: declared `{pattern}` is not in {text}",
                    j.id
                );
            }
            seen.insert(j.kind);
        }
        let all: std::collections::BTreeSet<AuditKind> = KINDS.iter().map(|k| k.kind).collect();
        assert_eq!(seen, all, "every kind is run");
    }
}

#[cfg(test)]
mod messages {
    //! The text of the auditor's errors (what a failed stage reports), variant by variant.

    use std::collections::BTreeMap;

    use serde_json::{Value, json};

    use super::Job;
    use crate::base::tree::Tree;
    use crate::project::kinds::AuditKind;
    use crate::project::manifest::Status;

    /// Files in memory.
    struct Files(BTreeMap<&'static str, &'static str>);

    impl Tree for Files {
        fn read(&self, rel: &str) -> std::io::Result<Vec<u8>> {
            self.0
                .get(rel)
                .map(|t| t.as_bytes().to_vec())
                .ok_or_else(|| std::io::Error::other("absent"))
        }
    }

    fn error(kind: &str, fields: Value) -> String {
        let files = Files(BTreeMap::from([
            ("o.csv", "trial,ok\n1,1\n2,x\n"),
            ("o.json", "{\"ok\": [1, 2]}"),
            ("bad.json", "{\"ok\": "),
            ("l.json", "{\"ok\": [\"a\", 2.5]}"),
            ("l.txt", "1 2 3\n"),
            ("o2.csv", "trial,ok\n1,a\n2,\n"),
        ]));
        let job = Job {
            id: "a".to_owned(),
            kind: AuditKind::parse(kind).unwrap(),
            fields: serde_json::from_value(fields).unwrap(),
            splits: BTreeMap::new(),
            split_hashes: BTreeMap::new(),
            status: Status::Exploratory,
            result: crate::project::campaign::audit_result_path("a"),
            reads_only_audits: false,
        };
        job.compute(&files).unwrap_err().to_string()
    }

    /// `agreement` and `spearman`: labels under a JSON key, unpaired inputs, a lone seed.
    #[test]
    fn agreement_and_spearman_errors_say_what_was_wrong() {
        assert_eq!(
            error(
                "agreement",
                json!({"a": "o.json", "b": "o.json", "field": "n"})
            ),
            "`o.json` has no field `n` (expected an object with a number or an array of numbers under `n`)"
        );
        assert_eq!(
            error(
                "agreement",
                json!({"a": "l.json", "b": "o.json", "field": "ok"})
            ),
            "`l.json`: `ok` item 1 is 2.5, expected a string or integer label"
        );
        assert_eq!(
            error(
                "agreement",
                json!({"a": "l.txt", "b": "o.json", "field": "ok"})
            ),
            "`a` has 3 values but `b` has 2; they must be paired one to one"
        );
        assert_eq!(
            error("agreement", json!({"a": "o2.csv", "b": "o.json"})),
            "`o2.csv`: row 2 (line 3): expected a label in column `ok`, found none"
        );
        assert_eq!(
            error("spearman", json!({"x": "l.txt"})),
            "field `y` is missing"
        );
        assert_eq!(
            error("spearman", json!({"x": "l.txt", "y": "l.txt", "seed": 3})),
            "`seed` is given without `permutations` (a seed only draws permutations)"
        );
    }

    #[test]
    fn each_error_says_what_was_wrong_and_where() {
        assert_eq!(error("wilson", json!({})), "field `outcomes` is missing");
        assert_eq!(
            error("wilson", json!({"outcomes": "none.csv"})),
            "cannot read `none.csv`: absent"
        );
        assert_eq!(
            error("wilson", json!({"outcomes": "o.csv"})),
            "`o.csv`: row 2 (line 3), column `ok`: expected a number, found `x`"
        );
        assert_eq!(
            error("wilson", json!({"outcomes": "o.csv", "field": "n"})),
            "`o.csv` has no column `n` (columns: trial, ok)"
        );
        assert_eq!(
            error("wilson", json!({"outcomes": "o.json", "field": "n"})),
            "`o.json` has no field `n` (expected an object with a number or an array of numbers under `n`)"
        );
        assert_eq!(
            error("wilson", json!({"outcomes": "o.json", "field": "ok"})),
            "outcome 2 is 2, expected 0 or 1"
        );
        assert_eq!(
            error("wilson", json!({"outcomes": "bad.json"})),
            "`bad.json`:1:7: not JSON: EOF while parsing a value at line 1 column 7"
        );
        assert!(
            error("derive", json!({"expr": "1 +"})).starts_with("`1 +` does not parse: "),
            "{}",
            error("derive", json!({"expr": "1 +"}))
        );
    }

    #[test]
    fn precision_and_crossing_errors_name_the_field_or_file() {
        assert_eq!(
            error("crossing", json!({"a": "o.csv", "b": "o.csv"})),
            "`o.csv`: expected a 2-D `.npy` array or a `.json` array of arrays (observations × steps)"
        );
        assert_eq!(
            error("crossing", json!({"a": "bad.json", "b": "o.json"})),
            "`bad.json`:1:7: EOF while parsing a value"
        );
        assert_eq!(
            error("crossing", json!({"a": "o.json", "b": "o.json"})),
            "`o.json`: expected a JSON array of arrays (one per observation), found an object"
        );
        assert_eq!(
            error(
                "precision",
                json!({"scores": "o.json", "positives": "o.json"})
            ),
            "`o.json`: expected a number or an array of numbers (or give `field`)"
        );
    }
}
