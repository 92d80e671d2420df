//! The tabler: renders table stages in-process with [`crate::render::latex`], from the
//! results of the audits they read, and writes the `.tex` and its `.tex.json` sidecar.
//!
//! A [`Job`] is built on the scheduler's thread once the table's inputs are done: the
//! template's text (a built-in name, or a project path), every audit result it may read with
//! its sha256 and effective status, the predictions, the runs' statuses, the splits, the
//! decision entries of the ledger and the table's `context`, `require` and `allow`. A refused
//! cell (R4) renders `refused` and fails the table (the refused render is written, the lock
//! keeps none of it); a placeholder is reported, and fails it under `dossier run --strict`.
//! Every failure is a [`TableError`].

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{Value, json};

use crate::base::tree::Tree;
use crate::project::campaign::{Campaign, Stage, StageKind};
use crate::project::manifest::Status;
use crate::render::latex::{AuditInput, RenderError, TableInput};

/// Why a table could not be rendered or written, or why it fails. The message of each variant
/// is what the failed stage reports (and what the release verifier quotes).
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A project template that could not be read.
    #[error("cannot read template `{template}`: {source}")]
    ReadTemplate {
        template: String,
        source: std::io::Error,
    },
    /// A project template that is not UTF-8 text.
    #[error("template `{template}` is not UTF-8 text")]
    TemplateNotUtf8 { template: String },
    /// The template does not render.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The sidecar could not be turned into JSON.
    #[error(transparent)]
    Serialize(serde_json::Error),
    /// An output could not be written.
    #[error("cannot write `{path}`: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    /// Cells (or predictions) refused under R4: the message starts with `table ` or `figure `,
    /// names each refused audit and its status, and [`is_refusal`] tells it.
    #[error("{0}")]
    Refused(String),
    /// Placeholders under `dossier run --strict`: the message says what each one lacks.
    #[error("{0}")]
    Strict(String),
}

/// The revision of the renderer's output (the `.tex` and its sidecar), part of every table key:
/// bump it whenever the renderer writes something else for the same inputs (2: a cell takes
/// the status of the field it shows, a cell group carries one marker, and a placeholder names
/// the field its result lacks).
pub const REVISION: u32 = 2;

/// Whether a table or figure stage's failure `message` is an R4 refusal.
pub fn is_refusal(message: &str) -> bool {
    (message.starts_with("table ") || message.starts_with("figure "))
        && message.contains("so those cells show `refused` (R4)")
}

/// One table to render.
pub struct Job {
    pub id: String,
    /// `table` or `figure`, for what it reports.
    pub noun: &'static str,
    pub template: String,
    pub source: Result<String, TableError>,
    pub audits: BTreeMap<String, AuditInput>,
    pub predictions: Value,
    pub runs: Value,
    pub splits: Value,
    /// The decision entries of the ledger ([`crate::render::decisions::rows`]).
    pub ledger: Value,
    pub context: Value,
    pub markers: BTreeMap<Status, String>,
    pub require: Status,
    pub allow: Vec<Status>,
    pub tex: String,
    pub sidecar: String,
    pub strict: bool,
}

/// The text of `template`: a built-in name, or a project path.
pub fn template_source<T: Tree + ?Sized>(root: &T, template: &str) -> Result<String, TableError> {
    if let Some(s) = crate::project::builtins::builtin(template) {
        return Ok(s.to_owned());
    }
    let bytes = root
        .read(template)
        .map_err(|source| TableError::ReadTemplate {
            template: template.to_owned(),
            source,
        })?;
    String::from_utf8(bytes).map_err(|_| TableError::TemplateNotUtf8 {
        template: template.to_owned(),
    })
}

/// `table X has N placeholders (…): what is missing` for an up-to-date table whose sidecar
/// counts any (`strict`: said as `--strict`'s refusal).
pub fn placeholder_note(root: &Path, stage: &Stage, strict: bool) -> Option<String> {
    let sidecar = stage.outs.get("sidecar")?;
    let v: Value = serde_json::from_slice(&std::fs::read(root.join(sidecar)).ok()?).ok()?;
    let n = v.get("placeholders")?.as_u64()?;
    let noun = stage.kind().as_str();
    (n > 0).then(|| with_details(head(noun, &stage.id, n as usize, strict), &v))
}

fn head(noun: &str, id: &str, n: usize, strict: bool) -> String {
    if strict {
        format!("{}, and `--strict` refuses any", placeholders(noun, id, n))
    } else {
        placeholders(noun, id, n)
    }
}

/// `head: what each placeholder lacks (lines)`, from a sidecar: the audit and the field, the
/// audit that has no result, or a value the template does not define.
fn with_details(head: String, sidecar: &Value) -> String {
    let mut what: Vec<(String, Vec<u64>)> = Vec::new();
    let cells = sidecar.get("cells").and_then(Value::as_array);
    for c in cells.into_iter().flatten() {
        if c.get("shown").and_then(Value::as_str) != Some("placeholder") {
            continue;
        }
        let audit = c.get("audit").and_then(Value::as_str);
        let missing = c.get("missing").and_then(Value::as_str);
        let has_result = c.get("hash").is_some_and(|h| !h.is_null());
        let text = match (audit, missing) {
            (Some(a), Some(f)) => format!("audit `{a}` has no field `{f}`"),
            (Some(a), None) if !has_result => format!("audit `{a}` has no result"),
            (Some(a), None) => format!("a value of audit `{a}`"),
            (None, _) => "a value the template does not define".to_owned(),
        };
        let line = c.get("line").and_then(Value::as_u64).unwrap_or(0);
        match what.iter_mut().find(|(t, _)| *t == text) {
            Some((_, lines)) => lines.push(line),
            None => what.push((text, vec![line])),
        }
    }
    if what.is_empty() {
        return head;
    }
    let parts: Vec<String> = what
        .into_iter()
        .map(|(t, lines)| {
            let l: Vec<String> = lines.iter().map(ToString::to_string).collect();
            let word = if lines.len() == 1 { "line" } else { "lines" };
            format!("{t} ({word} {})", l.join(", "))
        })
        .collect();
    format!("{head}: {}", parts.join("; "))
}

/// Gives each prediction of the `predictions` global the marker of its status (`marker`, empty
/// for confirmatory) and marks those weaker than `require` and not in `allow` as `refused`
/// (R4, as for a cell); returns how each refused one is named in the table's failure.
fn shown_predictions(
    predictions: &mut Value,
    markers: &BTreeMap<Status, String>,
    require: Status,
    allow: &[Status],
) -> Vec<String> {
    let mut refused = Vec::new();
    let Value::Array(items) = predictions else {
        return refused;
    };
    for p in items.iter_mut() {
        let status: Status = p
            .get("status")
            .and_then(|s| serde_json::from_value(s.clone()).ok())
            .unwrap_or(Status::Confirmatory);
        let Value::Object(m) = p else { continue };
        let no = status > require && !allow.contains(&status);
        if no {
            let id = m.get("id").and_then(|i| i.as_str()).unwrap_or("");
            refused.push(format!(
                "prediction `{id}` ({})",
                crate::ledger::rules::status_str(status)
            ));
        }
        m.insert("refused".to_owned(), json!(no));
        m.insert(
            "marker".to_owned(),
            json!(crate::render::latex::marker(markers, status).unwrap_or_default()),
        );
    }
    refused
}

/// `table `ID` has N placeholder(s) (…)`: what is reported of a table's (or figure's)
/// placeholders.
fn placeholders(noun: &str, id: &str, n: usize) -> String {
    format!(
        "{noun} `{id}` has {n} placeholder{} (`??`: a value that does not exist)",
        if n == 1 { "" } else { "s" }
    )
}

/// The `predictions` global: every prediction with its outcome now.
pub fn predictions_value<T: Tree + ?Sized>(
    root: &T,
    c: &Campaign,
    ledger: &crate::ledger::chain::Ledger,
) -> Value {
    serde_json::to_value(crate::audit::predictions::evaluate_all(root, c, ledger))
        .unwrap_or(Value::Null)
}

/// The `runs` global: run id → `{status}`.
pub fn runs_value(c: &Campaign, statuses: &crate::ledger::rules::Statuses) -> Value {
    let runs: serde_json::Map<String, Value> = c
        .stages
        .iter()
        .enumerate()
        .filter(|(_, s)| s.kind() == StageKind::Run)
        .map(|(i, s)| {
            (
                s.id.clone(),
                json!({ "status": crate::ledger::rules::status_str(statuses.stages[i]) }),
            )
        })
        .collect();
    Value::Object(runs)
}

/// The `splits` global: split name → `{size, hash}`.
pub fn splits_value(c: &Campaign) -> Value {
    let splits: serde_json::Map<String, Value> = c
        .splits
        .iter()
        .map(|(k, v)| (k.clone(), json!({ "size": v.ids.len(), "hash": v.hash })))
        .collect();
    Value::Object(splits)
}

/// What a table shows besides its audit results, as part of its key (its parameters in the
/// lock): the globals its template reads (`predictions` with their outcomes, `runs` with their
/// statuses, `splits`, the decision rows of `ledger`) and the `markers` of `dossier.yaml`.
pub fn shown_params<T: Tree + ?Sized>(
    root: &T,
    c: &Campaign,
    stage: &Stage,
    statuses: &crate::ledger::rules::Statuses,
    ledger: &crate::ledger::chain::Ledger,
    markers: &BTreeMap<Status, String>,
) -> Value {
    let base = stage.params.clone().unwrap_or(Value::Null);
    let Value::Object(mut m) = base else {
        return base;
    };
    if stage.globals.contains("predictions") {
        m.insert("predictions".to_owned(), predictions_value(root, c, ledger));
    }
    if stage.globals.contains("runs") {
        m.insert("runs".to_owned(), runs_value(c, statuses));
    }
    if stage.globals.contains("splits") {
        m.insert("splits".to_owned(), splits_value(c));
    }
    if stage.globals.contains("ledger") {
        // Exactly the rows it can show: decision entries only, so the checkpoint, signature
        // or time-stamp appended after a run leaves the table up to date.
        m.insert(
            "ledger".to_owned(),
            crate::render::decisions::rows_value(c, ledger),
        );
    }
    if !markers.is_empty() {
        m.insert("markers".to_owned(), json!(markers));
    }
    Value::Object(m)
}

impl Job {
    #[allow(clippy::too_many_arguments)]
    pub fn new<T: Tree + ?Sized>(
        root: &T,
        c: &Campaign,
        stage: &Stage,
        statuses: &crate::ledger::rules::Statuses,
        ledger: &crate::ledger::chain::Ledger,
        markers: &BTreeMap<Status, String>,
        strict: bool,
    ) -> Job {
        let template = stage.template().unwrap_or_default().to_owned();
        // Every audit the table reads, by expanded id and (when it has one expansion) by its
        // declaration's name; an audit without a result is absent (a placeholder).
        let mut per_decl: BTreeMap<&str, usize> = BTreeMap::new();
        for s in &c.stages {
            if s.kind() == StageKind::Audit {
                *per_decl.entry(s.decl.as_str()).or_default() += 1;
            }
        }
        let mut audits = BTreeMap::new();
        for &j in &stage.after {
            let a = &c.stages[j];
            if a.kind() != StageKind::Audit {
                continue;
            }
            let path = crate::project::campaign::audit_result_path(&a.id);
            let Ok(bytes) = root.read(&path) else {
                continue;
            };
            let Ok(result) = serde_json::from_slice::<Value>(&bytes) else {
                continue;
            };
            let input = || AuditInput {
                result: result.clone(),
                status: statuses.stages[j],
                hash: crate::base::canonical::sha256_hex(&bytes),
            };
            if a.decl != a.id && per_decl.get(a.decl.as_str()) == Some(&1) {
                audits.insert(a.decl.clone(), input());
            }
            audits.insert(a.id.clone(), input());
        }
        // Only a template that reads `predictions` sees them (and may refuse one, R4): a table
        // that shows none must not fail on a prediction's status, nor its key move with it.
        let predictions = if stage.globals.contains("predictions") {
            predictions_value(root, c, ledger)
        } else {
            Value::Array(Vec::new())
        };
        let field = |name: &str| stage.fields.get(name).cloned();
        Job {
            noun: stage.kind().as_str(),
            id: stage.id.clone(),
            source: template_source(root, &template),
            template,
            audits,
            predictions,
            runs: runs_value(c, statuses),
            splits: splits_value(c),
            // Resolved only for a template that reads it (each row's selectors against every
            // stage); another sees an empty list.
            ledger: if stage.globals.contains("ledger") {
                crate::render::decisions::rows_value(c, ledger)
            } else {
                Value::Array(Vec::new())
            },
            context: field("context").unwrap_or(Value::Null),
            markers: markers.clone(),
            require: field("require")
                .and_then(|v| serde_json::from_value(v).ok())
                .unwrap_or(Status::Exploratory),
            allow: field("allow")
                .and_then(|v| serde_json::from_value(v).ok())
                .unwrap_or_default(),
            tex: stage.outs.get("tex").cloned().unwrap_or_default(),
            sidecar: stage.outs.get("sidecar").cloned().unwrap_or_default(),
            strict,
        }
    }

    /// Writes the `.tex` and its sidecar.
    fn write(&self, root: &Path, out: &Output) -> Result<(), TableError> {
        for (path, text) in [(&self.tex, &out.tex), (&self.sidecar, &out.sidecar)] {
            crate::base::atomic::write(&root.join(path), text.as_bytes()).map_err(|source| {
                TableError::Write {
                    path: path.clone(),
                    source,
                }
            })?;
        }
        Ok(())
    }

    /// What a table with refused cells (R4) fails with: each refused audit (or prediction)
    /// and its status.
    /// [`is_refusal`] is how the scheduler tells a refusal (that table alone fails;
    /// everything else runs) from a failure.
    fn refusal(&self, refused: &[String]) -> TableError {
        let what: Vec<String> = refused
            .iter()
            .map(|a| match self.audits.get(a) {
                Some(x) => format!("`{a}` ({})", crate::ledger::rules::status_str(x.status)),
                None => a.clone(),
            })
            .collect();
        let hint = if refused
            .iter()
            .any(|a| self.audits.get(a).map(|x| x.status) == Some(Status::Invalidated))
        {
            "; an exhibit of invalidated results lists `allow: [invalidated]`"
        } else {
            ""
        };
        TableError::Refused(format!(
            "{} `{}` refuses {}: weaker than its `require` ({}) and not in its `allow`, \
             so those cells show `refused` (R4){hint}",
            self.noun,
            self.id,
            what.join(", "),
            crate::ledger::rules::status_str(self.require),
        ))
    }

    /// Renders the table, writing nothing (the verifier compares it with the archived files).
    pub fn render(&mut self) -> Result<Output, TableError> {
        let source = std::mem::replace(&mut self.source, Ok(String::new()))?;
        let mut input = TableInput::new(&self.template, &source, &self.audits, &self.markers);
        input.predictions = std::mem::take(&mut self.predictions);
        input.runs = std::mem::take(&mut self.runs);
        input.splits = std::mem::take(&mut self.splits);
        input.ledger = std::mem::take(&mut self.ledger);
        input.context = std::mem::take(&mut self.context);
        input.require = self.require;
        input.allow = &self.allow;
        let refused_predictions = shown_predictions(
            &mut input.predictions,
            &self.markers,
            self.require,
            &self.allow,
        );
        let mut rendered = crate::render::latex::render(&input)?;
        rendered.refused.extend(refused_predictions);
        let sidecar_value = serde_json::to_value(&rendered.sidecar).unwrap_or(Value::Null);
        let mut sidecar =
            serde_json::to_string_pretty(&rendered.sidecar).map_err(TableError::Serialize)?;
        sidecar.push('\n');
        Ok(Output {
            tex: rendered.tex,
            sidecar,
            sidecar_value,
            refused: rendered.refused,
            placeholders: rendered.placeholders,
        })
    }

    /// Renders and writes the table; `Ok` carries the warnings to report (placeholders).
    pub fn run(mut self, root: &Path) -> Result<Vec<String>, TableError> {
        let out = self.render()?;
        let n = out.placeholders;
        if !out.refused.is_empty() {
            // R4: the refused render is what is left on disk (never the old table with the
            // refused number unmarked), and the stage fails, so the lock does not take it.
            self.write(root, &out)?;
            return Err(self.refusal(&out.refused));
        }
        if n > 0 && self.strict {
            return Err(TableError::Strict(with_details(
                head(self.noun, &self.id, n, true),
                &out.sidecar_value,
            )));
        }
        self.write(root, &out)?;
        Ok(if n > 0 {
            vec![with_details(
                head(self.noun, &self.id, n, false),
                &out.sidecar_value,
            )]
        } else {
            Vec::new()
        })
    }
}

/// A rendered table: the `.tex`, its sidecar's text, and what the render refused.
pub struct Output {
    pub tex: String,
    pub sidecar: String,
    sidecar_value: Value,
    pub refused: Vec<String>,
    pub placeholders: usize,
}
