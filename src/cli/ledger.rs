//! The commands of the ledger: `freeze`, `record`, `seal`, `unseal`, `ledger list|verify|head`
//! and `show`.

use std::path::Path;

use clap::Subcommand;

use super::{Printer, project_root, with_project, with_project_pending};
use crate::base::exit_code;
use crate::ledger::chain::Ledger;
use crate::ledger::decide::{Context, Done, Refusal};

#[derive(Subcommand, Debug)]
pub enum LedgerAction {
    /// Print every entry.
    List,
    /// Recompute every `prev` and `digest`; name the first bad entry.
    Verify,
    /// Print the head hash (publish it elsewhere to anchor the chain).
    Head,
    /// Judge the ledger and the execution records against rules R1–R7; list the failed and
    /// killed executions the records disclose.
    Rules,
}

/// Which ledger command.
#[derive(Debug, Clone, Copy)]
pub enum Write {
    Freeze { yes: bool },
    Record,
    Seal,
    Unseal,
}

/// `freeze`, `record`, `seal`, `unseal`: one entry, under the project lock.
pub fn write(printer: &Printer, root: Option<&Path>, what: Write, id: &str) -> i32 {
    let body = |project: &crate::project::loader::Project,
                c: &crate::project::campaign::Campaign| {
        let _lock = match crate::run::executor::RunLock::acquire(&project.root, false, &mut |m| {
            eprintln!("{m}")
        }) {
            Ok(l) => l,
            Err(p) => {
                printer.error(&p.0);
                return exit_code::PROBLEMS;
            }
        };
        let ledger = match Ledger::load(&project.root) {
            Ok(l) => l,
            Err(e) => {
                printer.error(&e.to_string());
                return exit_code::PROBLEMS;
            }
        };
        let git = crate::ledger::git::SystemGit::new(&project.root);
        let mut say = |m: &str| eprintln!("{m}");
        let mut cx = Context {
            root: &project.root,
            campaign: c,
            ledger,
            clock: &crate::base::clock::SystemClock,
            git: &git,
            say: &mut say,
        };
        let result = match what {
            Write::Freeze { yes } => cx.freeze(id, yes),
            Write::Record => cx.record(id),
            Write::Seal => cx.seal(id),
            Write::Unseal => cx.unseal(id),
        };
        match result {
            Ok(Done::Appended(_) | Done::AlreadyDone) => exit_code::OK,
            Ok(Done::Declined) => exit_code::PROBLEMS,
            Err(Refusal::Problem(m)) => {
                printer.error(&m);
                exit_code::PROBLEMS
            }
            Err(Refusal::Usage(m)) => {
                printer.error(&m);
                exit_code::USAGE
            }
        }
    };
    match what {
        // An amendment being frozen carries new forms: they count while it is checked.
        Write::Freeze { .. } => with_project_pending(printer, root, id, body),
        _ => with_project(printer, root, true, body),
    }
}

/// `dossier ledger list|verify|head [--json]`: reads only the ledger (no manifests needed).
pub fn ledger(printer: &Printer, root: Option<&Path>, action: &LedgerAction, json: bool) -> i32 {
    if let LedgerAction::Rules = action {
        return rules(printer, root, json);
    }
    let root = project_root(root);
    let ledger = match Ledger::load(&root) {
        Ok(l) => l,
        Err(e) => {
            printer.error(&e.to_string());
            return exit_code::PROBLEMS;
        }
    };
    match action {
        LedgerAction::List => {
            if json {
                // Each entry with its `hash` (the sha256 of its line: what `--anchor` takes).
                let entries: Vec<serde_json::Value> = ledger
                    .entries
                    .iter()
                    .map(|e| {
                        let mut v = serde_json::to_value(e).unwrap_or_default();
                        if let Some(m) = v.as_object_mut() {
                            m.insert("hash".to_owned(), serde_json::json!(e.hash()));
                        }
                        v
                    })
                    .collect();
                let mut text = serde_json::to_string_pretty(&entries).unwrap_or_default();
                text.push('\n');
                printer.out(&text);
            } else {
                let mut text = String::new();
                for e in &ledger.entries {
                    text.push_str(&format!(
                        "{:>4}  {}  {:<10}  {}  digest {}  hash {}\n",
                        e.seq,
                        e.at,
                        e.kind.as_str(),
                        e.id,
                        &e.digest[..e.digest.len().min(16)],
                        e.hash()
                    ));
                }
                printer.out(&text);
            }
            match &ledger.unreadable {
                Some(e) => {
                    printer.error(&e.to_string());
                    exit_code::PROBLEMS
                }
                None => exit_code::OK,
            }
        }
        LedgerAction::Verify => {
            let result = ledger.verify();
            if json {
                let v = match &result {
                    Ok(()) => serde_json::json!({
                        "ok": true, "entries": ledger.entries.len(), "head": ledger.head(),
                    }),
                    Err(crate::ledger::chain::LedgerError::Bad { entry, why }) => {
                        serde_json::json!({
                            "ok": false, "entries": ledger.entries.len(), "bad_entry": entry, "why": why,
                        })
                    }
                    Err(e) => serde_json::json!({"ok": false, "why": e.to_string()}),
                };
                printer.out(&format!(
                    "{}\n",
                    serde_json::to_string_pretty(&v).unwrap_or_default()
                ));
            }
            match result {
                Ok(()) => {
                    if !json {
                        eprintln!(
                            "ledger ok: {} entr{}, head {}",
                            ledger.entries.len(),
                            if ledger.entries.len() == 1 {
                                "y"
                            } else {
                                "ies"
                            },
                            ledger.head()
                        );
                    }
                    exit_code::OK
                }
                Err(e) => {
                    printer.error(&e.to_string());
                    exit_code::PROBLEMS
                }
            }
        }
        LedgerAction::Rules => exit_code::USAGE,
        LedgerAction::Head => {
            if json {
                let v = serde_json::json!({"head": ledger.head(), "entries": ledger.entries.len()});
                printer.out(&format!(
                    "{}\n",
                    serde_json::to_string_pretty(&v).unwrap_or_default()
                ));
            } else {
                printer.out(&format!("{}\n", ledger.head()));
            }
            exit_code::OK
        }
    }
}

/// `dossier ledger rules`: every finding of [`crate::ledger::rules::audit`] and of R7's
/// [`crate::ledger::rules::file_drawer`], then the disclosed (failed and killed) executions; exit 1
/// when a finding is a violation (a disclosure is not, nor is R7's planned sample size alone).
fn rules(printer: &Printer, root: Option<&Path>, json: bool) -> i32 {
    with_project(printer, root, true, |project, c| {
        let ledger = match Ledger::load(&project.root) {
            Ok(l) => l,
            Err(e) => {
                printer.error(&e.to_string());
                return exit_code::PROBLEMS;
            }
        };
        let lock = match crate::store::lockfile::Lock::load(&project.root) {
            Ok(l) => l,
            Err(e) => {
                printer.error(&e.to_string());
                return exit_code::PROBLEMS;
            }
        };
        // Every finding is a problem (a planned sample not met included); a disclosure is not.
        let mut findings = crate::ledger::rules::audit(&project.root, c, &ledger);
        // The newest execution of a stage may still be running: under a `dossier run` that
        // holds the project lock, or as a Slurm job the next `run --executor slurm` adopts.
        let running = crate::run::executor::RunLock::held(&project.root);
        let open: std::collections::BTreeSet<String> =
            crate::run::slurm::journal::read(&project.root)
                .unwrap_or_default()
                .into_iter()
                .map(|o| o.launch.execution)
                .collect();
        let in_progress = |_: &str, execution: &str| running || open.contains(execution);
        let records = |stage: &str| {
            crate::store::record::path(&project.root, stage)
                .exists()
                .then(|| crate::store::record::read(&project.root, stage).unwrap_or_default())
        };
        let drawer = crate::ledger::rules::file_drawer(c, Some(&lock), &records, &in_progress);
        // Every records file reads, and belongs to a declared stage.
        let dir = project.root.join("records");
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".jsonl"))
            .collect();
        names.sort();
        let files = names.into_iter().map(|n| {
            let text = match std::fs::read(dir.join(&n)) {
                Ok(b) => String::from_utf8(b).map_err(|_| "not UTF-8 text".to_owned()),
                Err(e) => Err(e.to_string()),
            };
            (format!("records/{n}"), text)
        });
        for (subject, message) in crate::ledger::rules::record_findings(c, files) {
            let message = format!("`{subject}`: {message}");
            findings.push(crate::ledger::rules::Finding::new(
                "record", subject, message,
            ));
        }
        findings.extend(drawer.errors);
        if json {
            let findings: Vec<serde_json::Value> = findings.iter().map(|f| f.as_rule()).collect();
            let v = serde_json::json!({"findings": findings, "disclosed": drawer.disclosed});
            printer.out(&format!(
                "{}\n",
                serde_json::to_string_pretty(&v).unwrap_or_default()
            ));
        } else {
            let mut text = String::new();
            for f in &findings {
                text.push_str(&format!("{}  {}\n", f.code, f.message));
            }
            if !drawer.disclosed.is_empty() {
                text.push_str(
                    "disclosed (R7: failed and killed executions, kept in the record):\n",
                );
                for d in &drawer.disclosed {
                    text.push_str(&format!("  {}\n", d.line()));
                }
            }
            printer.out(&text);
            let n = findings.len();
            let d = drawer.disclosed.len();
            eprintln!(
                "{n} finding{}, {d} disclosed execution{}",
                if n == 1 { "" } else { "s" },
                if d == 1 { "" } else { "s" }
            );
        }
        if !findings.is_empty() {
            exit_code::PROBLEMS
        } else {
            exit_code::OK
        }
    })
}

/// `dossier show prediction ID` or `dossier show ID` (a stage, with its effective status).
pub fn show(printer: &Printer, root: Option<&Path>, args: &[String], json: bool) -> i32 {
    with_project(printer, root, true, |project, c| {
        let ledger = match Ledger::load(&project.root) {
            Ok(l) => l,
            Err(e) => {
                printer.error(&e.to_string());
                return exit_code::PROBLEMS;
            }
        };
        match args {
            [kind, id] if kind == "prediction" => {
                let all = crate::audit::predictions::evaluate_all(&project.root, c, &ledger);
                let hits: Vec<_> = all
                    .iter()
                    .filter(|p| p.id == *id || format!("{}.{}", p.prereg, p.id) == *id)
                    .collect();
                match hits.as_slice() {
                    [p] => {
                        if json {
                            printer.out(&format!(
                                "{}\n",
                                serde_json::to_string_pretty(p).unwrap_or_default()
                            ));
                        } else {
                            let outcome = serde_json::to_value(p.outcome)
                                .ok()
                                .and_then(|v| v.as_str().map(str::to_owned))
                                .unwrap_or_default();
                            let mut text = format!(
                                "prediction `{}` of `{}`: {outcome}\n  text: {}\n",
                                p.id, p.prereg, p.text
                            );
                            if let Some(r) = &p.rule {
                                text.push_str(&format!("  rule: {r}\n"));
                            }
                            if let Some(r) = &p.reason {
                                text.push_str(&format!("  reason: {r}\n"));
                            }
                            if let Some(a) = &p.amended_by {
                                text.push_str(&format!("  amended by: {a}\n"));
                            }
                            text.push_str(&format!(
                                "  status: {} (the weakest of the results its rule reads)\n",
                                crate::ledger::rules::status_str(p.status)
                            ));
                            printer.out(&text);
                        }
                        exit_code::OK
                    }
                    [] => {
                        let names: Vec<String> = all.iter().map(|p| p.id.clone()).collect();
                        let hint = crate::base::diagnostic::did_you_mean(
                            id,
                            names.iter().map(String::as_str),
                        );
                        let mut msg = format!("no prediction `{id}` is declared");
                        if let Some(h) = hint {
                            msg.push_str(&format!("\n  = hint: {h}"));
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
            [id] => {
                let statuses = crate::ledger::rules::effective(c, &ledger);
                let Some(i) = c.stages.iter().position(|s| s.id == *id) else {
                    let hint = crate::base::diagnostic::did_you_mean(
                        id,
                        c.stages.iter().map(|s| s.id.as_str()),
                    );
                    let mut msg = format!("no stage `{id}`");
                    if let Some(h) = hint {
                        msg.push_str(&format!("\n  = hint: {h}"));
                    }
                    printer.error(&msg);
                    return exit_code::PROBLEMS;
                };
                let s = &c.stages[i];
                let result = (s.kind() == crate::project::campaign::StageKind::Audit)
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
                let v = serde_json::json!({
                    "id": s.id,
                    "kind": s.kind().as_str(),
                    "declared_status": s.status,
                    "status": crate::ledger::rules::status_str(statuses.stages[i]),
                    "prereg": s.prereg,
                    "prereg_frozen": s.prereg.as_ref().and_then(|p| ledger.frozen(p)).map(|e| &e.at),
                    "cmd": crate::run::executor::command(s),
                    "deps": s.deps,
                    "outs": s.outs,
                    "resources": s.resources,
                    "result": result,
                });
                if json {
                    printer.out(&format!(
                        "{}\n",
                        serde_json::to_string_pretty(&v).unwrap_or_default()
                    ));
                } else {
                    let mut text = format!(
                        "{} `{}`: {}\n",
                        s.kind().as_str(),
                        s.id,
                        crate::ledger::rules::status_str(statuses.stages[i])
                    );
                    if let Some(p) = &s.prereg {
                        let frozen = ledger
                            .frozen(p)
                            .map_or("not frozen".to_owned(), |e| format!("frozen at {}", e.at));
                        text.push_str(&format!("  prereg: {p} ({frozen})\n"));
                    }
                    text.push_str(&format!("  cmd: {}\n", crate::run::executor::command(s)));
                    if s.resources.is_some() {
                        let args =
                            crate::project::resources::sbatch_args(s.resources.as_ref(), None);
                        text.push_str(&format!("  resources (sbatch): {}\n", args.join(" ")));
                    }
                    printer.out(&text);
                }
                exit_code::OK
            }
            _ => {
                printer.error("usage: `dossier show ID` or `dossier show prediction ID`");
                exit_code::USAGE
            }
        }
    })
}
