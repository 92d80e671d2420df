//! The tabler: renders table stages in-process (SPEC §7) with [`crate::latex`], from the
//! results of the audits they read, and writes the `.tex` and its `.tex.json` sidecar.
//!
//! A [`Job`] is built on the scheduler's thread once the table's inputs are done: the
//! template's text (a built-in name, or a project path), every audit result it may read with
//! its sha256 and effective status, the predictions, the runs' statuses, the splits and the
//! table's `context`, `require` and `allow`. A refused cell (R4) renders `refused` and fails the
//! table (the refused render is written, the lock keeps none of it); a placeholder is reported,
//! and fails it under `dossier run --strict`.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{Value, json};

use crate::campaign::{Campaign, Stage, StageKind};
use crate::latex::{AuditInput, TableInput};
use crate::manifest::Status;

/// The revision of the renderer's output (the `.tex` and its sidecar), part of every table key:
/// bump it whenever the renderer writes something else for the same inputs.
pub const REVISION: u32 = 1;

/// One table to render.
pub struct Job {
    pub id: String,
    pub template: String,
    pub source: Result<String, String>,
    pub audits: BTreeMap<String, AuditInput>,
    pub predictions: Value,
    pub runs: Value,
    pub splits: Value,
    pub context: Value,
    pub markers: BTreeMap<Status, String>,
    pub require: Status,
    pub allow: Vec<Status>,
    pub tex: String,
    pub sidecar: String,
    pub strict: bool,
}

/// The text of `template`: a built-in name, or a project path.
pub fn template_source(root: &Path, template: &str) -> Result<String, String> {
    if let Some(s) = crate::latex::builtin(template) {
        return Ok(s.to_owned());
    }
    std::fs::read_to_string(root.join(template))
        .map_err(|e| format!("cannot read template `{template}`: {e}"))
}

/// `table X has N placeholders` for an up-to-date table whose sidecar counts any.
pub fn placeholder_note(root: &Path, stage: &Stage) -> Option<String> {
    let sidecar = stage.outs.get("sidecar")?;
    let v: Value = serde_json::from_slice(&std::fs::read(root.join(sidecar)).ok()?).ok()?;
    let n = v.get("placeholders")?.as_u64()?;
    (n > 0).then(|| placeholders(&stage.id, n as usize))
}

/// `table `ID` has N placeholder(s) (…)`: what is reported of a table's placeholders.
fn placeholders(id: &str, n: usize) -> String {
    format!(
        "table `{id}` has {n} placeholder{} (`??`: a value that does not exist)",
        if n == 1 { "" } else { "s" }
    )
}

impl Job {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        root: &Path,
        c: &Campaign,
        stage: &Stage,
        statuses: &crate::rules::Statuses,
        ledger: &crate::ledger::Ledger,
        markers: &BTreeMap<Status, String>,
        strict: bool,
    ) -> Job {
        let template = stage.detail.clone().unwrap_or_default();
        // Every audit the table reads, by expanded id and (when it has one expansion) by its
        // declaration's name; an audit without a result is absent (a placeholder).
        let mut per_decl: BTreeMap<&str, usize> = BTreeMap::new();
        for s in &c.stages {
            if s.kind == StageKind::Audit {
                *per_decl.entry(s.decl.as_str()).or_default() += 1;
            }
        }
        let mut audits = BTreeMap::new();
        for &j in &stage.after {
            let a = &c.stages[j];
            if a.kind != StageKind::Audit {
                continue;
            }
            let path = crate::campaign::audit_result_path(&a.id);
            let Ok(bytes) = std::fs::read(root.join(&path)) else {
                continue;
            };
            let Ok(result) = serde_json::from_slice::<Value>(&bytes) else {
                continue;
            };
            let input = || AuditInput {
                result: result.clone(),
                status: statuses.stages[j],
                hash: crate::canonical::sha256_hex(&bytes),
            };
            if a.decl != a.id && per_decl.get(a.decl.as_str()) == Some(&1) {
                audits.insert(a.decl.clone(), input());
            }
            audits.insert(a.id.clone(), input());
        }
        let runs: serde_json::Map<String, Value> = c
            .stages
            .iter()
            .enumerate()
            .filter(|(_, s)| s.kind == StageKind::Run)
            .map(|(i, s)| {
                (
                    s.id.clone(),
                    json!({ "status": crate::rules::status_str(statuses.stages[i]) }),
                )
            })
            .collect();
        let splits: serde_json::Map<String, Value> = c
            .splits
            .iter()
            .map(|(k, v)| (k.clone(), json!({ "size": v.ids.len(), "hash": v.hash })))
            .collect();
        let predictions = serde_json::to_value(crate::predictions::evaluate_all(root, c, ledger))
            .unwrap_or(Value::Null);
        let field = |name: &str| stage.fields.get(name).cloned();
        Job {
            id: stage.id.clone(),
            source: template_source(root, &template),
            template,
            audits,
            predictions,
            runs: Value::Object(runs),
            splits: Value::Object(splits),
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
    fn write(&self, root: &Path, rendered: &crate::latex::Rendered) -> Result<(), String> {
        crate::atomic::write(&root.join(&self.tex), rendered.tex.as_bytes())
            .map_err(|e| format!("cannot write `{}`: {e}", self.tex))?;
        let mut sidecar =
            serde_json::to_string_pretty(&rendered.sidecar).map_err(|e| e.to_string())?;
        sidecar.push('\n');
        crate::atomic::write(&root.join(&self.sidecar), sidecar.as_bytes())
            .map_err(|e| format!("cannot write `{}`: {e}", self.sidecar))
    }

    /// What a table with refused cells (R4) fails with: each refused audit and its status.
    fn refusal(&self, refused: &[String]) -> String {
        let what: Vec<String> = refused
            .iter()
            .map(|a| match self.audits.get(a) {
                Some(x) => format!("`{a}` ({})", crate::rules::status_str(x.status)),
                None => format!("`{a}`"),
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
        format!(
            "table `{}` refuses {}: weaker than its `require` ({}) and not in its `allow`, \
             so those cells show `refused` (R4){hint}",
            self.id,
            what.join(", "),
            crate::rules::status_str(self.require),
        )
    }

    /// Renders and writes the table; `Ok` carries the warnings to report (placeholders).
    pub fn run(mut self, root: &Path) -> Result<Vec<String>, String> {
        let source = std::mem::replace(&mut self.source, Ok(String::new()))?;
        let mut input = TableInput::new(&self.template, &source, &self.audits, &self.markers);
        input.predictions = std::mem::take(&mut self.predictions);
        input.runs = std::mem::take(&mut self.runs);
        input.splits = std::mem::take(&mut self.splits);
        input.context = std::mem::take(&mut self.context);
        input.require = self.require;
        input.allow = &self.allow;
        let rendered = crate::latex::render(&input).map_err(|e| e.to_string())?;
        let n = rendered.placeholders;
        if !rendered.refused.is_empty() {
            // R4: the refused render is what is left on disk (never the old table with the
            // refused number unmarked), and the stage fails, so the lock does not take it.
            self.write(root, &rendered)?;
            return Err(self.refusal(&rendered.refused));
        }
        if n > 0 && self.strict {
            return Err(format!(
                "{}, and `--strict` refuses any",
                placeholders(&self.id, n)
            ));
        }
        self.write(root, &rendered)?;
        Ok(if n > 0 {
            vec![placeholders(&self.id, n)]
        } else {
            Vec::new()
        })
    }
}
