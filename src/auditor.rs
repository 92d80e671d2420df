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
//! Reading inputs. A file of numbers (`wilson`, `mcnemar`, `welch`, `stouffer`, `summary`) is
//! a `.npy` array, a JSON number or array (or, with `field`, the value of that key of a JSON
//! object), a CSV with a header (the `field` column, else the last one), or numbers separated by
//! commas and whitespace. Scores and losses (`auc`, `permutation`, `mia`, `lira`) are the JSON
//! or CSV score files; banks are `.npy`; region labels a JSON array or one label
//! per line. An audit id field reads that audit's result.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{Value, json};

use crate::campaign::{Campaign, Stage, StageKind};
use crate::manifest::Status;
use crate::stats;
use crate::stats::artifact::{self, Losses};
use crate::stats::rank::Bootstrap;
use crate::tree::Tree;

/// The revision of `kind`'s computation, part of every audit key: bump it whenever what a
/// kind computes or writes changes, so results computed by the old code are recomputed (the
/// version string alone does not change between builds).
pub fn revision(kind: &str) -> u32 {
    match kind {
        // 2: `unlabelled` counts empty labels instead of counting them as a label.
        "tally" => 2,
        // 2: `field_status`, the status of the parts computed from fewer inputs.
        "conformal" => 2,
        _ => 1,
    }
}

/// Whether this build computes audits of `kind`.
pub fn supports(kind: &str) -> bool {
    KINDS.contains(&kind)
}

/// The kinds computed (every kind).
const KINDS: &[&str] = &[
    "wilson",
    "mcnemar",
    "welch",
    "stouffer",
    "auc",
    "mia",
    "lira",
    "permutation",
    "divergence",
    "floor",
    "closure",
    "conformal",
    "summary",
    "derive",
    "tally",
];

/// One audit to compute.
#[derive(Debug, Clone)]
pub struct Job {
    pub id: String,
    pub kind: String,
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
    fn bytes(&mut self, rel: &str) -> Result<Vec<u8>, String> {
        let bytes = self
            .root
            .read(rel)
            .map_err(|e| format!("cannot read `{rel}`: {e}"))?;
        self.read
            .insert(rel.to_owned(), crate::canonical::sha256_hex(&bytes));
        Ok(bytes)
    }

    fn text(&mut self, rel: &str) -> Result<String, String> {
        let bytes = self.bytes(rel)?;
        String::from_utf8(bytes).map_err(|_| format!("`{rel}` is not UTF-8 text"))
    }

    /// The result of audit `id`.
    fn audit(&mut self, id: &str) -> Result<Value, String> {
        let path = crate::campaign::audit_result_path(id);
        let text = self.text(&path)?;
        serde_json::from_str(&text).map_err(|e| {
            format!(
                "`{path}` (the result of `{id}`) is not JSON: line {}, column {}: {e}",
                e.line(),
                e.column()
            )
        })
    }

    /// Numbers from one file (see the module doc).
    fn numbers(&mut self, rel: &str, field: Option<&str>) -> Result<Vec<f64>, String> {
        if rel.ends_with(".npy") {
            let bytes = self.bytes(rel)?;
            return artifact::parse_npy(rel, &bytes)
                .map(|a| a.data)
                .map_err(|e| e.to_string());
        }
        let text = self.text(rel)?;
        if rel.ends_with(".json") {
            let v: Value = serde_json::from_str(&text)
                .map_err(|e| format!("`{rel}`:{}:{}: not JSON: {e}", e.line(), e.column()))?;
            let v = match field {
                Some(f) => v.get(f).cloned().ok_or_else(|| {
                    format!("`{rel}` has no field `{f}` (expected an object with a number or an array of numbers under `{f}`)")
                })?,
                None => v,
            };
            return json_numbers(rel, &v);
        }
        if rel.ends_with(".csv") {
            return csv_column(rel, &text, field);
        }
        artifact::parse_numbers(rel, &text).map_err(|e| e.to_string())
    }

    fn numbers_all(&mut self, rels: &[String], field: Option<&str>) -> Result<Vec<f64>, String> {
        let mut out = Vec::new();
        for r in rels {
            out.extend(self.numbers(r, field)?);
        }
        Ok(out)
    }

    fn losses(&mut self, rel: &str) -> Result<Losses, String> {
        let bytes = self.bytes(rel)?;
        let format = artifact::Format::of(Path::new(rel)).ok_or_else(|| {
            format!("`{rel}`: expected a `.json` or `.csv` file of scores or losses")
        })?;
        artifact::parse_losses(rel, format, &bytes).map_err(|e| e.to_string())
    }

    fn bank(&mut self, rel: &str) -> Result<stats::bank::Bank, String> {
        let bytes = self.bytes(rel)?;
        let array = artifact::parse_npy(rel, &bytes).map_err(|e| e.to_string())?;
        stats::bank::Bank::from_array(rel, array).map_err(|e| e.to_string())
    }

    fn regions(&mut self, rel: &str) -> Result<Vec<String>, String> {
        let text = self.text(rel)?;
        if rel.ends_with(".json") {
            return serde_json::from_str::<Vec<String>>(&text).map_err(|e| {
                format!(
                    "`{rel}`:{}:{}: expected a JSON array of region labels: {e}",
                    e.line(),
                    e.column()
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

fn json_numbers(rel: &str, v: &Value) -> Result<Vec<f64>, String> {
    match v {
        Value::Number(n) => Ok(vec![n.as_f64().unwrap_or(f64::NAN)]),
        Value::Bool(b) => Ok(vec![f64::from(u8::from(*b))]),
        Value::Array(items) => items
            .iter()
            .enumerate()
            .map(|(i, x)| match x {
                Value::Number(n) => n
                    .as_f64()
                    .ok_or_else(|| format!("`{rel}`: item {i} is not a number")),
                Value::Bool(b) => Ok(f64::from(u8::from(*b))),
                _ => Err(format!("`{rel}`: item {i} is {x}, expected a number")),
            })
            .collect(),
        Value::Object(m) if m.contains_key("scores") => match &m["scores"] {
            Value::Object(scores) => scores
                .iter()
                .map(|(k, x)| {
                    x.as_f64()
                        .ok_or_else(|| format!("`{rel}`: score of `{k}` is not a number"))
                })
                .collect(),
            _ => Err(format!("`{rel}`: `scores` is not an object")),
        },
        _ => Err(format!(
            "`{rel}`: expected a number or an array of numbers (or give `field`)"
        )),
    }
}

/// The `field` column (else the last) of a CSV with a header.
fn csv_column(rel: &str, text: &str, field: Option<&str>) -> Result<Vec<f64>, String> {
    let mut reader = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| format!("`{rel}`: cannot read the header: {e}"))?
        .clone();
    let col = match field {
        Some(f) => headers.iter().position(|h| h == f).ok_or_else(|| {
            format!(
                "`{rel}` has no column `{f}` (columns: {})",
                headers.iter().collect::<Vec<_>>().join(", ")
            )
        })?,
        None => headers
            .len()
            .checked_sub(1)
            .ok_or_else(|| format!("`{rel}` has an empty header"))?,
    };
    let mut out = Vec::new();
    for (row, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| format!("`{rel}`: row {}: {e}", row + 1))?;
        let cell = rec.get(col).unwrap_or("");
        let x: f64 = cell.trim().parse().map_err(|_| {
            format!(
                "`{rel}`: row {} (line {}), column `{}`: expected a number, found `{cell}`",
                row + 1,
                row + 2,
                &headers[col]
            )
        })?;
        out.push(x);
    }
    Ok(out)
}

fn str_field<'a>(fields: &'a BTreeMap<String, Value>, name: &str) -> Result<&'a str, String> {
    fields
        .get(name)
        .and_then(Value::as_str)
        .ok_or_else(|| format!("field `{name}` is missing"))
}

fn list_field(fields: &BTreeMap<String, Value>, name: &str) -> Result<Vec<String>, String> {
    match fields.get(name) {
        Some(Value::String(s)) => Ok(vec![s.clone()]),
        Some(Value::Array(items)) => Ok(items
            .iter()
            .filter_map(|v| v.as_str().map(str::to_owned))
            .collect()),
        _ => Err(format!("field `{name}` is missing")),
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

fn horizon(fields: &BTreeMap<String, Value>) -> Result<(usize, usize), String> {
    let h = fields
        .get("horizon")
        .and_then(Value::as_array)
        .ok_or("field `horizon` is missing")?;
    match (
        h.first().and_then(Value::as_u64),
        h.get(1).and_then(Value::as_u64),
    ) {
        (Some(a), Some(b)) => Ok((a as usize, b as usize)),
        _ => Err("`horizon` must be `[start, end]`".to_owned()),
    }
}

/// Whether every input of `stage` is another audit's result.
fn reads_only_audits(c: &Campaign, stage: &Stage) -> bool {
    let mut results = std::collections::BTreeSet::new();
    for &j in &stage.after {
        match c.stages.get(j) {
            Some(s) if s.kind == StageKind::Audit => {
                results.insert(crate::campaign::audit_result_path(&s.id));
            }
            _ => return false,
        }
    }
    stage
        .deps
        .iter()
        .all(|d| results.contains(&crate::validator::normalize(d)))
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

fn to_value<T: serde::Serialize>(r: Result<T, stats::StatsError>) -> Result<Value, String> {
    let v = r.map_err(|e| e.to_string())?;
    serde_json::to_value(v).map_err(|e| e.to_string())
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
) -> Result<Value, String> {
    let env = expression_env();
    let e = env
        .compile_expression(expr)
        .map_err(|e| format!("`{expr}` does not parse: {e}"))?;
    let audits = minijinja::Value::from(minijinja::value::Serde(audits));
    let v = match this {
        Some((id, this)) => e.eval(minijinja::context! { audits => audits, id => id, this => minijinja::Value::from(minijinja::value::Serde(this)) }),
        None => e.eval(minijinja::context! { audits => audits }),
    }
    .map_err(|e| format!("`{expr}` does not evaluate: {e}"))?;
    serde_json::to_value(&v).map_err(|e| e.to_string())
}

impl Job {
    pub fn new(c: &Campaign, stage: &Stage, status: Status) -> Job {
        Job {
            id: stage.id.clone(),
            kind: stage.detail.clone().unwrap_or_default(),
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
            result: crate::campaign::audit_result_path(&stage.id),
            reads_only_audits: reads_only_audits(c, stage),
        }
    }

    fn split(&self, field: &str) -> Result<&[u64], String> {
        let name = str_field(&self.fields, field)?;
        self.splits
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| format!("split `{name}` is not known"))
    }

    /// Computes the audit and writes its result.
    pub fn run(&self, root: &Path) -> Result<(), String> {
        let value = self.compute(root)?;
        let mut text = serde_json::to_string_pretty(&value).map_err(|e| e.to_string())?;
        text.push('\n');
        crate::atomic::write(&root.join(&self.result), text.as_bytes())
            .map_err(|e| format!("cannot write `{}`: {e}", self.result))
    }

    /// The result: the kind's fields, then `kind`, `status`, `inputs`, `params`, and
    /// `field_status` where a part of the result has a status of its own.
    ///
    /// `status` is the weakest status of everything the audit read. A part computed from
    /// fewer inputs (a `conformal` candidate: the replicas and that candidate; `K`, `alpha`
    /// and `replica_scores`: the replicas) has the weakest status of those alone, and
    /// `field_status` maps the JSON pointer of every part whose status differs from
    /// `status` to it (absent when none does). A value inside a part has the part's status.
    pub fn compute<T: Tree + ?Sized>(&self, root: &T) -> Result<Value, String> {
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
            .map(|(pointer, st)| (pointer, crate::rules::status_str(st)))
            .collect();
        let Value::Object(map) = &mut value else {
            return Err("an audit result must be an object".to_owned());
        };
        map.insert("kind".to_owned(), json!(self.kind));
        map.insert("status".to_owned(), json!(crate::rules::status_str(status)));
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
    ) -> Result<(Value, Option<Status>), String> {
        let f = &self.fields;
        let field = f.get("field").and_then(Value::as_str);
        let v = match self.kind.as_str() {
            "wilson" => {
                let outcomes = inp.numbers(str_field(f, "outcomes")?, field)?;
                let k = outcomes.iter().filter(|&&x| x == 1.0).count() as u64;
                if let Some(bad) = outcomes.iter().position(|&x| x != 0.0 && x != 1.0) {
                    return Err(format!(
                        "outcome {} is {}, expected 0 or 1",
                        bad + 1,
                        outcomes[bad]
                    ));
                }
                to_value(stats::proportion::wilson(
                    k,
                    outcomes.len() as u64,
                    f64_field(f, "level").unwrap_or(0.95),
                ))?
            }
            "mcnemar" => {
                let cond = inp.numbers(str_field(f, "condition")?, field)?;
                let reference = inp.numbers(str_field(f, "reference")?, field)?;
                to_value(stats::proportion::mcnemar(&cond, &reference))?
            }
            "welch" => {
                let a = inp.numbers_all(&list_field(f, "a")?, field)?;
                let b = inp.numbers_all(&list_field(f, "b")?, field)?;
                to_value(stats::location::welch(&a, &b))?
            }
            "stouffer" => {
                let p = inp.numbers_all(&list_field(f, "p")?, field)?;
                to_value(stats::combine::stouffer(&p))?
            }
            "summary" => {
                let values = inp.numbers_all(&list_field(f, "values")?, field)?;
                to_value(stats::location::summary(&values))?
            }
            "auc" | "permutation" => {
                let scores = inp.losses(str_field(f, "scores")?)?.per_episode();
                let src = str_field(f, "scores")?;
                let members = stats::membership::align(
                    &scores,
                    self.split("members")?,
                    str_field(f, "members")?,
                    src,
                )
                .map_err(|e| e.to_string())?;
                let nonmembers = stats::membership::align(
                    &scores,
                    self.split("nonmembers")?,
                    str_field(f, "nonmembers")?,
                    src,
                )
                .map_err(|e| e.to_string())?;
                let lower = f
                    .get("lower_is_member")
                    .and_then(Value::as_bool)
                    .unwrap_or(false);
                if self.kind == "auc" {
                    to_value(stats::rank::auc(&members, &nonmembers, lower, bootstrap(f)))?
                } else {
                    let n = u64_field(f, "permutations").ok_or("field `permutations` is missing")?
                        as usize;
                    let seed = u64_field(f, "seed").ok_or("field `seed` is missing")?;
                    to_value(stats::rank::permutation(
                        &members,
                        &nonmembers,
                        lower,
                        n,
                        seed,
                    ))?
                }
            }
            "mia" => self.mia(inp)?,
            "lira" => {
                let model_src = str_field(f, "model")?;
                let members = self.split("members")?;
                let members_name = str_field(f, "members")?;
                let model = inp.losses(model_src)?.per_episode();
                let model = stats::membership::align(&model, members, members_name, model_src)
                    .map_err(|e| e.to_string())?;
                let mut refs = Vec::new();
                for r in list_field(f, "references")? {
                    let l = inp.losses(&r)?.per_episode();
                    refs.push(
                        stats::membership::align(&l, members, members_name, &r)
                            .map_err(|e| e.to_string())?,
                    );
                }
                to_value(stats::membership::lira(&model, &refs))?
            }
            "divergence" => {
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
            "floor" => {
                let banks = list_field(f, "banks")?
                    .iter()
                    .map(|r| inp.bank(r))
                    .collect::<Result<Vec<_>, _>>()?;
                let regions = inp.regions(str_field(f, "regions")?)?;
                to_value(stats::bank::floor(&banks, &regions, horizon(f)?))?
            }
            "closure" => {
                let read = |inp: &mut Inputs<'_, T>, name: &str| -> Result<Value, String> {
                    inp.audit(str_field(f, name)?)
                };
                let model: stats::bank::Divergence = serde_json::from_value(read(inp, "model")?)
                    .map_err(|e| format!("`model` is not a divergence result: {e}"))?;
                let base: stats::bank::Divergence = serde_json::from_value(read(inp, "base")?)
                    .map_err(|e| format!("`base` is not a divergence result: {e}"))?;
                let floor: stats::bank::Floor = serde_json::from_value(read(inp, "floor")?)
                    .map_err(|e| format!("`floor` is not a floor result: {e}"))?;
                to_value(stats::bank::closure(&model, &base, &floor, bootstrap(f)))?
            }
            "conformal" => self.conformal(inp, parts)?,
            "derive" => {
                let expr = str_field(f, "expr")?;
                let mut audits = BTreeMap::new();
                let mut weakest: Option<Status> = None;
                for name in crate::validator::audit_refs(expr) {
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
            "tally" => {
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
            other => {
                return Err(format!(
                    "audit kind `{other}` is not computed by this build of dossier"
                ));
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
    ) -> Result<Vec<Option<String>>, String> {
        let text = inp.text(src)?;
        if src.ends_with(".json") {
            let rows: Vec<serde_json::Map<String, Value>> =
                serde_json::from_str(&text).map_err(|e| {
                    format!(
                        "`{src}`:{}:{}: expected a JSON array of objects: {e}",
                        e.line(),
                        e.column()
                    )
                })?;
            return rows
                .iter()
                .enumerate()
                .map(|(i, r)| match r.get(by) {
                    Some(Value::String(s)) => Ok((!s.trim().is_empty()).then(|| s.clone())),
                    Some(Value::Null) => Ok(None),
                    Some(v) => Ok(Some(v.to_string())),
                    None => Err(format!("`{src}`: row {} has no `{by}`", i + 1)),
                })
                .collect();
        }
        let mut reader = csv::ReaderBuilder::new().from_reader(text.as_bytes());
        let headers = reader
            .headers()
            .map_err(|e| format!("`{src}`: cannot read the header: {e}"))?
            .clone();
        let col = headers.iter().position(|h| h == by).ok_or_else(|| {
            format!(
                "`{src}` has no column `{by}` (columns: {})",
                headers.iter().collect::<Vec<_>>().join(", ")
            )
        })?;
        reader
            .records()
            .enumerate()
            .map(|(i, r)| {
                r.map(|r| {
                    let cell = r.get(col).unwrap_or("");
                    (!cell.trim().is_empty()).then(|| cell.to_owned())
                })
                .map_err(|e| format!("`{src}`: row {}: {e}", i + 1))
            })
            .collect()
    }

    fn mia<T: Tree + ?Sized>(&self, inp: &mut Inputs<'_, T>) -> Result<Value, String> {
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
        let per_draw = |l: &Losses| -> Result<Vec<BTreeMap<u64, f64>>, String> {
            match (l, frames) {
                (Losses::Frames(all), Some(n)) => (0..draws)
                    .map(|d| {
                        stats::membership::draw_frames(all, n, d, frame_seed)
                            .map_err(|e| e.to_string())
                    })
                    .collect(),
                (Losses::Episodes(_), Some(_)) => {
                    Err("`frames` is given but the losses are per episode".to_owned())
                }
                (l, None) => Ok(vec![l.per_episode()]),
            }
        };
        let model_draws = per_draw(&model)?;
        let null_draws = nulls.iter().map(per_draw).collect::<Result<Vec<_>, _>>()?;
        let region_frames = match (&model, nulls.iter().all(|n| matches!(n, Losses::Frames(_)))) {
            (Losses::Frames(m), true) if m.iter().any(|x| x.region.is_some()) => {
                let ns: Vec<Vec<stats::artifact::Frame>> = nulls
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
    ) -> Result<Value, String> {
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
        let vector = |id: &str| -> Result<Vec<f64>, String> {
            coords
                .iter()
                .map(|c| {
                    let v = eval(c, &audits, Some((id, &audits[id])))?;
                    v.as_f64()
                        .ok_or_else(|| format!("coordinate `{c}` of `{id}` is {v}, not a number"))
                })
                .collect()
        };
        let reps = replicas
            .iter()
            .map(|r| vector(r))
            .collect::<Result<Vec<_>, _>>()?;
        let cal = stats::conformal::Calibration::new(&reps).map_err(|e| e.to_string())?;
        let mut out = serde_json::Map::new();
        let mut replica_scores = Value::Null;
        for c in &candidates {
            let r = cal.test(&vector(c)?, alpha).map_err(|e| e.to_string())?;
            let v = serde_json::to_value(&r).map_err(|e| e.to_string())?;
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
