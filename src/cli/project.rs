//! The commands that read the campaign: `validate`, `splits`, `graph` (the DAG as text or
//! Graphviz dot), `show` (a stage with its effective status, or a prediction) and `schema`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use clap::{Subcommand, ValueEnum};
use serde::Serialize;

use super::Printer;
use super::open::{with_campaign, with_project};
use crate::audit::predictions::Prediction;
use crate::base::diagnostic::{Diagnostic, did_you_mean};
use crate::base::exit_code;
use crate::base::source::SourceMap;
use crate::ledger::chain::Ledger;
use crate::ledger::rules::status_str;
use crate::project::campaign::{Campaign, Resources, StageKind};
use crate::project::loader::Project;
use crate::project::manifest::DeclaredStatus;

/// `dossier validate`: always validates in full (and refreshes the plan cache).
pub(super) fn validate(printer: &Printer, root: Option<&Path>) -> i32 {
    with_project(printer, root, false, |_, c| {
        printer.out(&Counts::of(c).line());
        exit_code::OK
    })
}

/// What `dossier validate` counts in a valid campaign.
struct Counts {
    stages: usize,
    runs: usize,
    audits: usize,
    tables: usize,
    figures: usize,
    splits: usize,
    preregistrations: usize,
}

impl Counts {
    fn of(c: &Campaign) -> Counts {
        let count = |kind| c.stages.iter().filter(|s| s.kind() == kind).count();
        let runs = count(StageKind::Run);
        let audits = count(StageKind::Audit);
        Counts {
            stages: c.stages.len(),
            runs,
            audits,
            tables: count(StageKind::Table),
            figures: count(StageKind::Figure),
            splits: c.splits.len(),
            preregistrations: c.counts.get("preregistrations").copied().unwrap_or(0),
        }
    }

    /// `ok: …`, the line `validate` prints.
    fn line(&self) -> String {
        let figures = match self.figures {
            0 => String::new(),
            n => format!(", {n} figures"),
        };
        format!(
            "ok: {} stages ({} runs, {} audits, {} tables{figures}), {} splits, {} preregistrations\n",
            self.stages, self.runs, self.audits, self.tables, self.splits, self.preregistrations,
        )
    }
}

/// The arguments of `dossier splits`.
#[derive(clap::Args, Debug)]
pub struct SplitsArgs {
    #[command(subcommand)]
    action: Option<SplitsAction>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// What `dossier splits` does besides listing them.
#[derive(Subcommand, Debug)]
pub enum SplitsAction {
    /// Print the ids of one split, one per line.
    Show { name: String },
}

/// A split as `dossier splits --json` lists it.
#[derive(Serialize)]
struct SplitSummary<'a> {
    hash: &'a str,
    size: usize,
}

/// `dossier splits [show NAME] [--json]`.
pub(super) fn splits(printer: &Printer, root: Option<&Path>, args: SplitsArgs) -> i32 {
    with_campaign(printer, root, |c| match args.action {
        None => {
            if args.json {
                let list: BTreeMap<&str, SplitSummary<'_>> = c
                    .splits
                    .iter()
                    .map(|(name, s)| {
                        let summary = SplitSummary {
                            hash: &s.hash,
                            size: s.ids.len(),
                        };
                        (name.as_str(), summary)
                    })
                    .collect();
                printer.json_sorted(&list);
            } else {
                let width = c.splits.keys().map(String::len).max().unwrap_or(4).max(4);
                let mut text = format!("{:width$}  {:>6}  blake3\n", "name", "size");
                for (name, s) in &c.splits {
                    let _ = writeln!(text, "{name:width$}  {:>6}  {}", s.ids.len(), s.hash);
                }
                printer.out(&text);
            }
            exit_code::OK
        }
        Some(SplitsAction::Show { name }) => match c.splits.get(&name) {
            Some(s) => {
                if args.json {
                    let ids = serde_json::to_string(&s.ids).unwrap_or_default();
                    printer.out(&format!("{ids}\n"));
                } else {
                    printer.out(&s.listing());
                }
                exit_code::OK
            }
            None => {
                let hint = did_you_mean(&name, c.splits.keys().map(String::as_str));
                let d = Diagnostic::new(format!("unknown split `{name}`")).with_hint_opt(hint);
                printer.diagnostics(&SourceMap::default(), &[d]);
                exit_code::PROBLEMS
            }
        },
    })
}

/// The arguments of `dossier graph`.
#[derive(clap::Args, Debug)]
pub struct GraphArgs {
    #[arg(long, value_enum, default_value_t = GraphFormat::Text)]
    format: GraphFormat,
}

/// How `dossier graph` prints the DAG.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum GraphFormat {
    Text,
    Dot,
}

/// `dossier graph [--format text|dot]`.
pub(super) fn graph(printer: &Printer, root: Option<&Path>, args: GraphArgs) -> i32 {
    with_campaign(printer, root, |c| {
        printer.out(&match args.format {
            GraphFormat::Text => graph_text(c),
            GraphFormat::Dot => graph_dot(c),
        });
        exit_code::OK
    })
}

/// One line per stage in dependency order: `id (kind) <- inputs`.
fn graph_text(c: &Campaign) -> String {
    let inputs = c.inputs_of();
    let mut out = String::new();
    for &i in &c.order {
        let s = &c.stages[i];
        let _ = write!(out, "{} ({})", s.id, s.kind().as_str());
        if !inputs[i].is_empty() {
            let names: Vec<&str> = inputs[i].iter().map(|&j| c.stages[j].id.as_str()).collect();
            let _ = write!(out, " <- {}", names.join(", "));
        }
        out.push('\n');
    }
    out
}

/// A Graphviz digraph; runs are boxes, audits ellipses, tables notes, figures components.
fn graph_dot(c: &Campaign) -> String {
    let mut out = String::from("digraph dossier {\n  rankdir=LR;\n");
    for &i in &c.order {
        let s = &c.stages[i];
        let shape = match s.kind() {
            StageKind::Run => "box",
            StageKind::Audit => "ellipse",
            StageKind::Table => "note",
            StageKind::Figure => "component",
        };
        let _ = writeln!(out, "  {} [shape={shape}];", dot_quote(&s.id));
    }
    for &(a, b) in &c.edges {
        let _ = writeln!(
            out,
            "  {} -> {};",
            dot_quote(&c.stages[a].id),
            dot_quote(&c.stages[b].id)
        );
    }
    out.push_str("}\n");
    out
}

fn dot_quote(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// `dossier schema`.
pub(super) fn schema(printer: &Printer) -> i32 {
    printer.out(&crate::project::schema::schema_json());
    exit_code::OK
}

/// The arguments of `dossier show`.
#[derive(clap::Args, Debug)]
pub struct ShowArgs {
    #[arg(required = true, num_args = 1..=2)]
    what: Vec<String>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// What `dossier show` was asked to show.
enum Shown<'a> {
    Stage(&'a str),
    Prediction(&'a str),
}

impl ShowArgs {
    /// `None`: neither `ID` nor `prediction ID`.
    fn request(&self) -> Option<Shown<'_>> {
        match self.what.as_slice() {
            [kind, id] if kind == "prediction" => Some(Shown::Prediction(id)),
            [id] => Some(Shown::Stage(id)),
            _ => None,
        }
    }
}

/// `dossier show ID` (a stage, with its effective status) or `dossier show prediction ID`.
pub(super) fn show(printer: &Printer, root: Option<&Path>, args: ShowArgs) -> i32 {
    with_project(printer, root, true, |project, c| {
        let ledger = match Ledger::load(&project.root) {
            Ok(l) => l,
            Err(e) => {
                printer.error(&e.to_string());
                return exit_code::PROBLEMS;
            }
        };
        match args.request() {
            Some(Shown::Prediction(id)) => {
                show_prediction(printer, project, c, &ledger, id, args.json)
            }
            Some(Shown::Stage(id)) => show_stage(printer, project, c, &ledger, id, args.json),
            None => {
                printer.error("usage: `dossier show ID` or `dossier show prediction ID`");
                exit_code::USAGE
            }
        }
    })
}

/// `dossier show prediction ID`: `ID` alone or as `PREREG.ID`.
fn show_prediction(
    printer: &Printer,
    project: &Project,
    c: &Campaign,
    ledger: &Ledger,
    id: &str,
    json: bool,
) -> i32 {
    let all = crate::audit::predictions::evaluate_all(&project.root, c, ledger);
    let hits: Vec<&Prediction> = all
        .iter()
        .filter(|p| p.id == id || format!("{}.{}", p.prereg, p.id) == id)
        .collect();
    match hits.as_slice() {
        [p] => {
            if json {
                printer.json(p);
            } else {
                printer.out(&prediction_text(p));
            }
            exit_code::OK
        }
        [] => {
            let hint = did_you_mean(id, all.iter().map(|p| p.id.as_str()));
            let mut msg = format!("no prediction `{id}` is declared");
            if let Some(h) = hint {
                let _ = write!(msg, "\n  = hint: {h}");
            }
            printer.error(&msg);
            exit_code::PROBLEMS
        }
        _ => {
            printer.error(&format!(
                "prediction `{id}` is declared by several preregistrations\n  = hint: name it as `PREREG.{id}`"
            ));
            exit_code::PROBLEMS
        }
    }
}

/// A prediction for a human: its outcome, text, rule, why, amendment and status.
fn prediction_text(p: &Prediction) -> String {
    let outcome = serde_json::to_value(p.outcome)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default();
    let mut text = format!(
        "prediction `{}` of `{}`: {outcome}\n  text: {}\n",
        p.id, p.prereg, p.text
    );
    if let Some(r) = &p.rule {
        let _ = writeln!(text, "  rule: {r}");
    }
    if let Some(r) = &p.reason {
        let _ = writeln!(text, "  reason: {r}");
    }
    if let Some(a) = &p.amended_by {
        let _ = writeln!(text, "  amended by: {a}");
    }
    let _ = writeln!(
        text,
        "  status: {} (the weakest of the results its rule reads)",
        status_str(p.status)
    );
    text
}

/// A stage as `dossier show ID` shows it (`--json` prints it with sorted keys).
#[derive(Serialize)]
struct StageView<'a> {
    id: &'a str,
    kind: &'static str,
    declared_status: Option<&'a DeclaredStatus>,
    /// The effective status.
    status: &'static str,
    prereg: Option<&'a String>,
    /// When its preregistration was frozen.
    prereg_frozen: Option<&'a String>,
    cmd: String,
    deps: &'a [String],
    outs: &'a BTreeMap<String, String>,
    resources: Option<&'a Resources>,
    /// An audit's result, if it has one that reads.
    result: Option<serde_json::Value>,
    /// A confirmatory run's: whether it is provably computed after its freeze.
    #[serde(skip_serializing_if = "Option::is_none")]
    after_freeze: Option<crate::ledger::rules::AfterFreeze>,
}

/// `dossier show ID`: a stage (an unknown id is an error with a hint).
fn show_stage(
    printer: &Printer,
    project: &Project,
    c: &Campaign,
    ledger: &Ledger,
    id: &str,
    json: bool,
) -> i32 {
    let statuses = crate::ledger::rules::effective(c, ledger);
    let Some(i) = c.stages.iter().position(|s| s.id == id) else {
        let hint = did_you_mean(id, c.stages.iter().map(|s| s.id.as_str()));
        let mut msg = format!("no stage `{id}`");
        if let Some(h) = hint {
            let _ = write!(msg, "\n  = hint: {h}");
        }
        printer.error(&msg);
        return exit_code::PROBLEMS;
    };
    let s = &c.stages[i];
    let result = (s.kind() == StageKind::Audit)
        .then(|| {
            std::fs::read(
                project
                    .root
                    .join(crate::audit::predictions::audit_result_path(&s.id)),
            )
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        })
        .flatten();
    let view = StageView {
        id: &s.id,
        kind: s.kind().as_str(),
        declared_status: s.status.as_ref(),
        status: status_str(statuses.stages[i]),
        prereg: s.prereg.as_ref(),
        prereg_frozen: s
            .prereg
            .as_ref()
            .and_then(|p| ledger.frozen(p))
            .map(|e| &e.at),
        cmd: crate::run::keys::command(s),
        deps: &s.deps,
        outs: &s.outs,
        resources: s.resources.as_ref(),
        result,
        after_freeze: crate::ledger::rules::after_freeze(c, ledger, &|sid| {
            (sid == s.id)
                .then(|| crate::store::record::read(&project.root, sid).unwrap_or_default())
        })
        .into_iter()
        .find(|a| a.stage == s.id),
    };
    if json {
        printer.json_sorted(&view);
    } else {
        printer.out(&view.text());
    }
    exit_code::OK
}

impl StageView<'_> {
    /// For a human: kind, id and status; its preregistration; its command; its resources.
    fn text(&self) -> String {
        let mut text = format!("{} `{}`: {}\n", self.kind, self.id, self.status);
        if let Some(p) = self.prereg {
            let frozen = self
                .prereg_frozen
                .map_or("not frozen".to_owned(), |at| format!("frozen at {at}"));
            let _ = writeln!(text, "  prereg: {p} ({frozen})");
        }
        if let Some(a) = &self.after_freeze {
            let verdict = if a.provable { "yes" } else { "no" };
            let _ = writeln!(text, "  provably after its freeze: {verdict}: {}", a.why);
        }
        let _ = writeln!(text, "  cmd: {}", self.cmd);
        if self.resources.is_some() {
            let args = crate::project::resources::sbatch_args(self.resources, None);
            let _ = writeln!(text, "  resources (sbatch): {}", args.join(" "));
        }
        text
    }
}
