//! The renderer: LaTeX tables from audit results, through a LaTeX-aware minijinja
//! environment. Pure: the caller reads the result files, the template and the configuration
//! and writes the outputs; [`render`] takes values and returns values.
//!
//! Templates see the globals `audits` (id → result), `predictions`, `runs`, `splits`, `ledger`
//! (the decision entries, [`crate::render::decisions`]; the `entry` filter of [`ledger`] makes
//! cells of their fields) and `context`. Everything inserted with `{{ }}` is escaped for LaTeX
//! unless it is marked raw (`| raw`, `| label` on a row with `tex`, or the output of a macro or
//! `{% set %}` block).
//!
//! Values looked up in `audits` are [`cell::Cell`]s: they remember the audit, the fields read,
//! its status and its result's hash through attribute access and the filters of
//! [`filters`], and only the formatter turns them into text. There, in this order:
//!
//! - a cell of an audit whose status is weaker than `require` and not listed in `allow` is
//!   **refused**: it renders [`REFUSED`] (never its number) and its audit is listed in
//!   [`Rendered::refused`]; the caller must fail the table (rule R4) rather than publish it;
//! - a value that does not exist (the audit has no result, a field is absent, or any
//!   undefined variable) renders [`PLACEHOLDER`], red `??`, and is counted in
//!   [`Rendered::placeholders`];
//! - a value that exists but is null (an undefined closure, a p-value with a zero SD)
//!   renders [`NULL_TEXT`], `---`, with the audit's `reason` in the sidecar; it is not a
//!   placeholder;
//! - any other value renders as formatted, followed by the marker of its status when that
//!   status is not confirmatory ([`marker`]; placeholders and refusals carry none). A value's
//!   status is that of the field it shows ([`cell::status_at`]: the most specific part of the
//!   result with a `field_status`, else the result's); the refusal judges the result's. The
//!   marker is printed once per cell group ([`sidecar::finish`]).
//!
//! A cell turned into a string behind the formatter (`~`, `join`, `string`) would lose its
//! status, so it fails the rendering. Template errors (syntax, unknown filters, a filter given
//! the wrong kind of value) fail it too, naming the template and line.
//!
//! The whitespace options `trim_blocks` and `lstrip_blocks` are on: a line holding only a
//! block tag leaves no line behind.

pub mod cell;
pub mod filters;
pub mod format;
pub mod ledger;
pub mod pick;
pub mod plot;
pub mod sidecar;

use std::collections::BTreeMap;
use std::fmt;
use std::sync::{Arc, Mutex, MutexGuard};

use minijinja::value::Value;
use minijinja::{AutoEscape, Environment, Error, UndefinedBehavior};

use crate::project::manifest::Status;
use cell::{Audits, Cell, Look, Origin, path_string};
use sidecar::Emitted;
pub use sidecar::{Plot, Shown, Sidecar, SidecarCell};

/// What a value that does not exist renders as.
pub const PLACEHOLDER: &str = "\\textcolor{red}{\\textbf{??}}";
/// What a refused cell renders as.
pub const REFUSED: &str = "\\textcolor{red}{\\textbf{refused}}";
/// What a null value renders as.
pub const NULL_TEXT: &str = "---";

/// One audit's result, as read by the caller.
#[derive(Clone, Debug)]
pub struct AuditInput {
    pub result: serde_json::Value,
    /// Its effective status.
    pub status: Status,
    /// The sha256 of the result file.
    pub hash: String,
}

/// Everything one table rendering needs.
#[derive(Clone, Debug)]
pub struct TableInput<'a> {
    /// For error messages and the sidecar.
    pub template_name: &'a str,
    /// The `.tex.j2` text.
    pub template_source: &'a str,
    /// Audit id → result; an audit without a result is simply absent.
    pub audits: &'a BTreeMap<String, AuditInput>,
    /// The prediction list (`crate::audit::predictions::Prediction`s, serialized).
    pub predictions: serde_json::Value,
    /// Run id → `{status, ...}`.
    pub runs: serde_json::Value,
    /// Split name → `{size, hash}`.
    pub splits: serde_json::Value,
    /// The decision entries of the ledger (`crate::render::decisions::DecisionRow`s,
    /// serialized); the `entry` filter makes cells of their fields.
    pub ledger: serde_json::Value,
    /// The table's `context:`.
    pub context: serde_json::Value,
    /// `dossier.yaml`'s `markers:`; a status it does not name gets [`default_marker`].
    pub markers: &'a BTreeMap<Status, String>,
    /// The weakest status a cell may have (default exploratory).
    pub require: Status,
    /// Weaker statuses accepted anyway.
    pub allow: &'a [Status],
}

impl<'a> TableInput<'a> {
    /// A table reading only `audits`, with an empty context and the default `require`.
    pub fn new(
        template_name: &'a str,
        template_source: &'a str,
        audits: &'a BTreeMap<String, AuditInput>,
        markers: &'a BTreeMap<Status, String>,
    ) -> TableInput<'a> {
        TableInput {
            template_name,
            template_source,
            audits,
            predictions: serde_json::Value::Array(Vec::new()),
            runs: serde_json::Value::Object(Default::default()),
            splits: serde_json::Value::Object(Default::default()),
            ledger: serde_json::Value::Array(Vec::new()),
            context: serde_json::Value::Null,
            markers,
            require: Status::Exploratory,
            allow: &[],
        }
    }
}

/// A rendered table.
#[derive(Clone, Debug)]
pub struct Rendered {
    pub tex: String,
    pub sidecar: Sidecar,
    /// Cells that show [`PLACEHOLDER`].
    pub placeholders: usize,
    /// Audits whose cells were refused, in order of first appearance.
    pub refused: Vec<String>,
}

/// A template that cannot be rendered.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RenderError {
    pub template: String,
    pub line: Option<usize>,
    pub what: String,
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "template `{}`, line {l}: {}", self.template, self.what),
            None => write!(f, "template `{}`: {}", self.template, self.what),
        }
    }
}

impl std::error::Error for RenderError {}

/// The marker of a status when `dossier.yaml` gives none: `$^\dagger$` exploratory,
/// `$^\ddagger$` amended, `$^{\S}$` invalidated; confirmatory cells carry no marker.
pub fn default_marker(status: Status) -> Option<&'static str> {
    match status {
        Status::Confirmatory => None,
        Status::Amended => Some("$^\\ddagger$"),
        Status::Exploratory => Some("$^\\dagger$"),
        Status::Invalidated => Some("$^{\\S}$"),
    }
}

/// The marker appended to a cell of `status`.
pub fn marker(markers: &BTreeMap<Status, String>, status: Status) -> Option<String> {
    if status == Status::Confirmatory {
        return None;
    }
    markers
        .get(&status)
        .cloned()
        .or_else(|| default_marker(status).map(str::to_owned))
}

/// How the formatter treats cells.
#[derive(Clone)]
struct Policy {
    markers: BTreeMap<Status, String>,
    require: Status,
    allow: Vec<Status>,
}

impl Policy {
    fn refuses(&self, status: Status) -> bool {
        status > self.require && !self.allow.contains(&status)
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// What the formatter writes for a cell, and what it records.
fn emit(cell: &Cell, policy: &Policy) -> Result<Emitted, Error> {
    let o = &cell.origin;
    let (fields, filter) = match &cell.shown {
        Some(s) => (s.reads.clone(), Some(s.filter)),
        None => (vec![path_string(&cell.path)], None),
    };
    // The status of the fields shown (a part of the result may be stronger than the whole).
    let status = match &cell.shown {
        Some(s) => s.status,
        None => cell::status_at(o, &cell.path),
    };
    let mut e = Emitted {
        audit: Some(o.audit.clone()),
        fields,
        filter,
        status,
        hash: o.hash.clone(),
        shown: Shown::Value,
        reason: None,
        text: String::new(),
        marker: None,
        plot: cell.shown.as_ref().and_then(|s| s.plot.clone()),
        entry: None,
    };
    if o.result.is_none() {
        e.shown = Shown::Placeholder;
        e.text = PLACEHOLDER.to_owned();
        return Ok(e);
    }
    if let Some(st) = o.status
        && policy.refuses(st)
    {
        e.shown = Shown::Refused;
        e.text = REFUSED.to_owned();
        return Ok(e);
    }
    let look = match &cell.shown {
        Some(s) => s.look.clone(),
        None => match cell.read_at(&cell.path) {
            cell::Read::Missing => Look::Missing,
            cell::Read::Null(r) => Look::Null(r),
            cell::Read::Value(v) => Look::Text(match v {
                serde_json::Value::String(s) => format::escape(s),
                serde_json::Value::Number(n) => format::plain_number(n),
                serde_json::Value::Bool(b) => b.to_string(),
                other => {
                    let what = if other.is_array() {
                        "a list"
                    } else {
                        "a mapping"
                    };
                    return Err(Error::new(
                        minijinja::ErrorKind::InvalidOperation,
                        format!(
                            "`{}` of `{}` is {what}: insert one of its fields, or format it \
                             with a filter",
                            path_string(&cell.path),
                            o.audit
                        ),
                    ));
                }
            }),
        },
    };
    match look {
        Look::Missing => {
            e.shown = Shown::Placeholder;
            e.text = PLACEHOLDER.to_owned();
            return Ok(e);
        }
        Look::Null(reason) => {
            e.shown = Shown::Null;
            e.reason = reason;
            // A coordinate pgfplots skips, rather than text it cannot read.
            e.text = if filter == Some("coord") {
                plot::NAN.to_owned()
            } else {
                NULL_TEXT.to_owned()
            };
        }
        Look::Text(t) => e.text = t,
    }
    // Appended by `sidecar::finish`, once per cell group; a coordinate carries none (its
    // series' legend entry does, through `mark`).
    if filter != Some("coord") {
        e.marker = status.and_then(|s| marker(&policy.markers, s));
    }
    Ok(e)
}

fn placeholder_for_undefined() -> Emitted {
    Emitted {
        audit: None,
        fields: Vec::new(),
        filter: None,
        status: None,
        hash: None,
        shown: Shown::Placeholder,
        reason: None,
        text: PLACEHOLDER.to_owned(),
        marker: None,
        plot: None,
        entry: None,
    }
}

/// Writes plain (non-cell) data.
fn plain(value: &Value) -> String {
    if value.is_safe() {
        return value.as_str().unwrap_or_default().to_owned();
    }
    if value.is_none() {
        return NULL_TEXT.to_owned();
    }
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => format::escape(&s),
        Ok(serde_json::Value::Number(n)) => format::plain_number(&n),
        _ => format::escape(&value.to_string()),
    }
}

/// The most steps one rendering may take (minijinja's fuel): a table of any real size takes
/// far fewer; a template looping for ever ends in an error naming it.
pub const FUEL: u64 = 50_000_000;

/// The most bytes one rendering may write.
pub const MAX_OUTPUT: usize = 16 << 20;

/// Collects a rendering's output, refusing past [`MAX_OUTPUT`].
struct Capped {
    buf: Vec<u8>,
    full: bool,
}

impl std::io::Write for Capped {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        if self.buf.len() + b.len() > MAX_OUTPUT {
            self.full = true;
            return Err(std::io::Error::other("the output cap was reached"));
        }
        self.buf.extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The environment of one rendering: filters, and the formatter that records cells.
fn environment(policy: Policy, log: Arc<Mutex<Vec<Emitted>>>) -> Environment<'static> {
    let mut env = Environment::new();
    env.set_fuel(Some(FUEL));
    // `debug()` would print every global (runs, splits, predictions) past the table's key,
    // which holds only what the template is seen to read: a table has no use for it.
    env.remove_global("debug");
    env.set_undefined_behavior(UndefinedBehavior::Chainable);
    // A custom auto-escape mode: every insertion goes through the formatter below, and
    // captured blocks and macro output come back as safe strings (they are LaTeX already).
    env.set_auto_escape_callback(|_| AutoEscape::Custom("latex".into()));
    let mut syntax = minijinja::syntax::SyntaxConfig::builder();
    syntax.trim_blocks(true).lstrip_blocks(true);
    if let Ok(s) = syntax.build() {
        env.set_syntax(s);
    }
    let test_policy = policy.clone();
    env.add_test("plottable", move |v: &Value| {
        plot::plottable(v, &|s| test_policy.refuses(s))
    });
    let hole_policy = policy.clone();
    env.add_filter("hole", move |v: Value| {
        plot::hole(v, |s| hole_policy.refuses(s))
    });
    env.add_function("fail", plot::fail);
    env.add_function("best", pick::best);
    env.add_function("span", pick::span);
    env.add_test("missing", plot::missing);
    env.set_formatter(move |out, _state, value| {
        let e = if let Some(cell) = value.downcast_object_ref::<Cell>() {
            emit(cell, &policy)?
        } else if let Some(cell) = value.downcast_object_ref::<ledger::EntryCell>() {
            cell.emitted()
        } else if value.is_undefined() {
            placeholder_for_undefined()
        } else {
            out.write_str(&plain(value))?;
            return Ok(());
        };
        let index = {
            let mut log = lock(&log);
            log.push(e);
            log.len() - 1
        };
        // Only the bracket: the text is put in by `sidecar::finish`, so no string operation on
        // captured output can alter a value the sidecar lists.
        out.write_str(&format::mark(index))?;
        Ok(())
    });
    env.add_filter("num", filters::num);
    env.add_filter("pct", filters::pct);
    env.add_filter("signed", filters::signed_filter);
    env.add_filter("ci", filters::ci);
    env.add_filter("pm", filters::pm);
    env.add_filter("p", filters::p);
    env.add_filter("frac", filters::frac);
    env.add_filter("yesno", filters::yesno);
    env.add_filter("at", filters::at);
    env.add_filter("label", filters::label);
    env.add_filter("raw", filters::raw);
    env.add_filter("coord", plot::coord);
    env.add_filter("mark", plot::mark);
    env.add_filter("fmt", plot::fmt);
    env
}

fn error(name: &str, err: &Error) -> RenderError {
    let what = match err.detail() {
        Some(d) => format!("{}: {d}", err.kind()),
        None => err.kind().to_string(),
    };
    RenderError {
        template: name.to_owned(),
        line: err.line(),
        what,
    }
}

/// Checks that a template parses (for validation, before any audit has run).
pub fn check(name: &str, source: &str) -> Result<(), RenderError> {
    let policy = Policy {
        markers: BTreeMap::new(),
        require: Status::Exploratory,
        allow: Vec::new(),
    };
    let env = environment(policy, Arc::new(Mutex::new(Vec::new())));
    env.template_from_named_str(name, source)
        .map(|_| ())
        .map_err(|e| error(name, &e))
}

/// The field a placeholder cell lacks: of the paths it reads, the shortest absent prefix of
/// the first that its audit's result does not have (`None`: no audit lookup, or no result).
fn missing_field(audits: &BTreeMap<String, AuditInput>, c: &SidecarCell) -> Option<String> {
    let result = &audits.get(c.audit.as_deref()?)?.result;
    for field in &c.fields {
        let path = parse_path(field);
        for end in 1..=path.len() {
            if cell::node(result, &path[..end]).is_none() {
                return Some(path_string(&path[..end]));
            }
        }
    }
    None
}

/// A path as [`path_string`] writes it (`regions.BRANCH.mean`, `replica_scores[3]`).
fn parse_path(s: &str) -> Vec<cell::Seg> {
    let mut out = Vec::new();
    for part in s.split('.') {
        let (key, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if !key.is_empty() {
            out.push(cell::Seg::Key(key.to_owned()));
        }
        while let Some(r) = rest.strip_prefix('[') {
            let Some(end) = r.find(']') else { break };
            match r[..end].parse() {
                Ok(i) => out.push(cell::Seg::Index(i)),
                Err(_) => out.push(cell::Seg::Key(r[..end].to_owned())),
            }
            rest = &r[end + 1..];
        }
    }
    out
}

/// Renders one table.
pub fn render(input: &TableInput) -> Result<Rendered, RenderError> {
    let name = input.template_name;
    let fail = |line: Option<usize>, what: String| RenderError {
        template: name.to_owned(),
        line,
        what,
    };
    if let Some((i, _)) = input
        .template_source
        .char_indices()
        .find(|&(_, c)| format::is_reserved(c))
    {
        let line = input.template_source[..i].matches('\n').count() + 1;
        return Err(fail(
            Some(line),
            "the template contains a character of U+E000 to U+E01F, which the renderer reserves"
                .to_owned(),
        ));
    }
    let log = Arc::new(Mutex::new(Vec::new()));
    let policy = Policy {
        markers: input.markers.clone(),
        require: input.require,
        allow: input.allow.to_vec(),
    };
    let mut env = environment(policy, Arc::clone(&log));
    let rows = Arc::new(ledger::by_seq(&input.ledger));
    env.add_filter(
        "entry",
        move |row: Value, field: &str, most: Option<usize>| ledger::entry(&rows, &row, field, most),
    );
    let template = env
        .template_from_named_str(name, input.template_source)
        .map_err(|e| error(name, &e))?;

    let strays = Arc::new(Mutex::new(0usize));
    let origins = input
        .audits
        .iter()
        .map(|(id, a)| {
            let origin = Origin {
                audit: id.clone(),
                result: Some(Arc::new(a.result.clone())),
                status: Some(a.status),
                field_status: cell::field_status(&a.result, a.status),
                hash: Some(a.hash.clone()),
                strays: Arc::clone(&strays),
            };
            (id.clone(), Arc::new(origin))
        })
        .collect();
    let audits = Audits {
        origins,
        strays: Arc::clone(&strays),
    };
    let ctx = minijinja::context! {
        audits => Value::from_object(audits),
        predictions => Value::from(minijinja::value::Serde(&input.predictions)),
        runs => Value::from(minijinja::value::Serde(&input.runs)),
        splits => Value::from(minijinja::value::Serde(&input.splits)),
        ledger => Value::from(minijinja::value::Serde(&input.ledger)),
        context => Value::from(minijinja::value::Serde(&input.context)),
    };
    let mut out = Capped {
        buf: Vec::new(),
        full: false,
    };
    let rendered = template.render_captured_to(ctx, &mut out).map(|_| ());
    if let Err(e) = rendered {
        return Err(match e.kind() {
            _ if out.full => fail(
                e.line(),
                format!(
                    "the template wrote more than {} MiB: a loop that never ends?",
                    MAX_OUTPUT >> 20
                ),
            ),
            minijinja::ErrorKind::OutOfFuel => fail(
                e.line(),
                format!("the template took more than {FUEL} steps: a loop that never ends?"),
            ),
            _ => error(name, &e),
        });
    }
    let raw = String::from_utf8(out.buf).map_err(|_| {
        fail(
            None,
            "the template wrote bytes that are not UTF-8".to_owned(),
        )
    })?;
    let n = *lock(&strays);
    if n > 0 {
        return Err(fail(
            None,
            format!(
                "{n} audit value(s) became plain strings (through `~`, `join`, `string` or \
                 `safe`) and would lose their status: insert each with `{{{{ }}}}`"
            ),
        ));
    }
    let emitted = lock(&log).clone();
    let (mut tex, mut cells) = sidecar::finish(&raw, &emitted).map_err(|w| fail(None, w))?;
    for c in cells.iter_mut().filter(|c| c.shown == Shown::Placeholder) {
        c.missing = missing_field(input.audits, c);
    }
    if !tex.ends_with('\n') {
        tex.push('\n');
    }
    let placeholders = cells
        .iter()
        .filter(|c| c.shown == Shown::Placeholder)
        .count();
    let mut refused: Vec<String> = Vec::new();
    for c in &cells {
        if c.shown == Shown::Refused
            && let Some(a) = &c.audit
            && !refused.contains(a)
        {
            refused.push(a.clone());
        }
    }
    Ok(Rendered {
        tex,
        sidecar: Sidecar {
            version: sidecar::VERSION,
            template: name.to_owned(),
            placeholders,
            refused: refused.clone(),
            cells,
        },
        placeholders,
        refused,
    })
}

#[cfg(test)]
mod tests;
