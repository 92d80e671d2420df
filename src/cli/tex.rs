//! `dossier check-tex FILE...`: the numbers of a paper's LaTeX typed by hand that equal a value
//! the audits computed ([`crate::render::typed`]), in the files named, the project files they
//! `\input` or `\include` (never into a table dossier rendered), and the literal text of every
//! template the project's tables use.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use super::Printer;
use super::open::with_project;
use crate::base::exit_code;
use crate::project::campaign::Campaign;
use crate::render::typed::{self, Values};

/// The arguments of `dossier check-tex`.
#[derive(clap::Args, Debug)]
pub struct CheckTexArgs {
    /// The paper's LaTeX files (relative to where dossier was started).
    #[arg(required = true, value_name = "FILE")]
    files: Vec<PathBuf>,
}

/// What was checked, for the summary line.
#[derive(Default)]
struct Tally {
    findings: usize,
    /// `\dv{key}`s no `values` table defines, digits touching one, and redefinitions of it.
    undefined: usize,
    files: usize,
    templates: usize,
    rendered: usize,
}

/// `dossier check-tex`: one line per finding and a summary on stdout; exit 1 on any finding.
pub(super) fn check_tex(printer: &Printer, root: Option<&Path>, args: CheckTexArgs) -> i32 {
    let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
    let files: Vec<PathBuf> = args.files.iter().map(|f| cwd.join(f)).collect();
    for (given, path) in args.files.iter().zip(&files) {
        if !path.is_file() {
            printer.error(&format!("cannot read `{}`: no such file", given.display()));
            return exit_code::PROBLEMS;
        }
    }
    with_project(printer, root, true, |project, c| {
        let root = project.root.as_path();
        let ledger = match crate::ledger::chain::Ledger::load(root) {
            Ok(l) => l,
            Err(e) => {
                printer.error(&e.to_string());
                return exit_code::PROBLEMS;
            }
        };
        let statuses = crate::ledger::rules::effective(c, &ledger);
        let results = typed::audit_results(c, &statuses, |rel| std::fs::read(root.join(rel)).ok());
        if results.is_empty() {
            printer.out(
                "no audit has a result yet (`dossier run` computes them): nothing to compare with\n",
            );
            return exit_code::OK;
        }
        let values = Values::new(&results);
        let keys = value_keys(c);
        let mut tally = Tally::default();
        let mut out = String::new();
        let mut seen = BTreeSet::new();
        for (given, path) in args.files.iter().zip(&files) {
            let main_dir = path.parent().unwrap_or(root).to_path_buf();
            let mut queue = vec![(path.clone(), shown(root, path, given))];
            while let Some((path, name)) = queue.pop() {
                if !seen.insert(path.canonicalize().unwrap_or_else(|_| path.clone())) {
                    continue;
                }
                // A file dossier rendered (with a real sidecar) is not followed: its numbers
                // are cells.
                if rendered(&path).is_some() {
                    tally.rendered += 1;
                    continue;
                }
                let text = match std::fs::read(&path) {
                    Ok(b) => String::from_utf8_lossy(&b).into_owned(),
                    Err(e) => {
                        printer.error(&format!("cannot read `{name}`: {e}"));
                        return exit_code::PROBLEMS;
                    }
                };

                tally.files += 1;
                report(&name, &text, false, &values, &keys, &mut out, &mut tally);
                // Depth first, in text order.
                let mut next = Vec::new();
                for (line, input) in typed::inputs(&text) {
                    let dirs = [main_dir.as_path(), path.parent().unwrap_or(root), root];
                    match resolve(&dirs, &input) {
                        Some(p) => {
                            let n = shown(root, &p, &p);
                            next.push((p, n));
                        }
                        None => eprintln!(
                            "note: {name}:{line}: `{input}` is not a file here, so it was not checked"
                        ),
                    }
                }
                queue.extend(next.into_iter().rev());
            }
        }
        for (template, text) in templates(root, c) {
            match text {
                Ok(text) => {
                    tally.templates += 1;
                    report(&template, &text, true, &values, &keys, &mut out, &mut tally);
                }
                Err(e) => eprintln!("note: cannot read template `{template}`: {e}"),
            }
        }
        out.push_str(&summary(&tally, &values));
        printer.out(&out);
        if tally.findings + tally.undefined > 0 {
            exit_code::PROBLEMS
        } else {
            exit_code::OK
        }
    })
}

/// Appends `NAME:LINE:COL: MESSAGE` for every finding of `text`.
fn report(
    name: &str,
    text: &str,
    template: bool,
    values: &Values,
    keys: &Keys,
    out: &mut String,
    tally: &mut Tally,
) {
    if !template {
        let defined: BTreeSet<&str> = keys.all.iter().map(String::as_str).collect();
        for (line, col) in typed::dv_redefinitions(text) {
            out.push_str(&format!(
                "{name}:{line}:{col}: redefines \\dv or what it prints: only the values file dossier renders may define it\n"
            ));
            tally.undefined += 1;
        }
        for typed::DvUse {
            line,
            col,
            key,
            touches_digit,
        } in typed::dv_uses(text)
        {
            if touches_digit {
                out.push_str(&format!(
                    "{name}:{line}:{col}: a digit touches \\dv{{{key}}}: the number printed would not be the value\n"
                ));
                tally.undefined += 1;
            }
            if defined.contains(key.as_str()) {
                continue;
            }
            let hint = crate::base::diagnostic::did_you_mean(&key, defined.iter().copied())
                .map(|h| format!(" ({h})"))
                .unwrap_or_default();
            out.push_str(&format!(
                "{name}:{line}:{col}: \\dv{{{key}}} is not a key of any `values` table: it prints a red ??{hint}\n"
            ));
            tally.undefined += 1;
        }
    }
    for f in typed::check(text, template, values) {
        let key = keys
            .by_value
            .get(&(f.audit.clone(), f.field.clone()))
            .map(String::as_str);
        out.push_str(&format!(
            "{name}:{}:{}: {}\n",
            f.line,
            f.col,
            f.message_with(key)
        ));
        tally.findings += 1;
    }
}

/// The summary line.
fn summary(t: &Tally, values: &Values) -> String {
    let n = |k: usize, one: &str, many: &str| format!("{k} {}", if k == 1 { one } else { many });
    let found = match t.findings {
        0 => "no number typed by hand equals a computed value".to_owned(),
        1 => "1 number typed by hand equals a computed value".to_owned(),
        k => format!("{k} numbers typed by hand equal computed values"),
    };
    let rendered = if t.rendered > 0 {
        format!(
            ", {} skipped",
            n(t.rendered, "rendered file", "rendered files")
        )
    } else {
        String::new()
    };
    let found = match t.undefined {
        0 => found,
        k => format!(
            "{found}; {}",
            n(k, "problem with \\dv", "problems with \\dv")
        ),
    };
    format!(
        "{found} ({} and {} checked against {} of {}{rendered})\n",
        n(t.files, "file", "files"),
        n(t.templates, "template", "templates"),
        n(values.len(), "value", "values"),
        n(values.audits(), "audit result", "audit results"),
    )
}

/// How a file is named in the output: relative to the project root when inside it, else as
/// `given`.
fn shown(root: &Path, path: &Path, given: &Path) -> String {
    let canonical = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    match canonical(path).strip_prefix(canonical(root)) {
        Ok(rel) => rel.display().to_string(),
        Err(_) => given.display().to_string(),
    }
}

/// The sidecar beside `path` when it is a file dossier rendered (a `.tex` with a `.tex.json` that
/// is a sidecar).
fn rendered(path: &Path) -> Option<serde_json::Value> {
    let mut sidecar = path.as_os_str().to_owned();
    sidecar.push(".json");
    if path.extension().is_none_or(|e| e != "tex") {
        return None;
    }
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&sidecar).ok()?).ok()?;
    (v.get("cells").is_some() && v.get("template").is_some()).then_some(v)
}

/// The file `\input{name}` reads: `name` or `name.tex`, in the first of `dirs` that has it.
fn resolve(dirs: &[&Path], name: &str) -> Option<PathBuf> {
    if name.is_empty() {
        return None;
    }
    for dir in dirs {
        let plain = dir.join(name);
        let tex = dir.join(format!("{name}.tex"));
        for p in [plain, tex] {
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// Every template the project's tables use, once, in declaration order: how it is named
/// (its path, or `template `NAME`` for a built-in) and its text.
fn templates(root: &Path, c: &Campaign) -> Vec<(String, Result<String, String>)> {
    let mut seen = BTreeSet::new();
    let mut out = Vec::new();
    for name in c.stages.iter().filter_map(|s| s.template()) {
        if !seen.insert(name) {
            continue;
        }
        match crate::project::builtins::builtin(name) {
            Some(text) => out.push((format!("template `{name}`"), Ok(text.to_owned()))),
            None => {
                let text = std::fs::read(root.join(name))
                    .map(|b| String::from_utf8_lossy(&b).into_owned())
                    .map_err(|e| e.to_string());
                out.push((name.to_owned(), text));
            }
        }
    }
    out
}

/// The `\\dv` keys the project's `values` tables define.
#[derive(Default)]
struct Keys {
    /// (audit, field) → the first key that prints it.
    by_value: BTreeMap<(String, String), String>,
    all: BTreeSet<String>,
}

fn value_keys(c: &Campaign) -> Keys {
    let mut keys = Keys::default();
    for s in c.stages.iter().filter(|s| s.template() == Some("values")) {
        let Some(ctx) = s.fields.get("context") else {
            continue;
        };
        for e in crate::project::builtins::value_entries(ctx)
            .into_iter()
            .flatten()
        {
            let get = |k: &str| e.get(k).and_then(|v| v.as_str()).map(str::to_owned);
            if let Some(key) = get("key") {
                keys.all.insert(key.clone());
                if let (Some(audit), Some(field)) = (get("audit"), get("field")) {
                    keys.by_value.entry((audit, field)).or_insert(key);
                }
            }
        }
    }
    keys
}
