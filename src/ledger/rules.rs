//! Effective statuses and the rules R1–R7.
//!
//! Statuses are computed, never typed: a stage selected by a frozen invalidation is
//! `invalidated`; else a confirmatory run selected by a frozen amendment of its
//! preregistration is `amended`; else it has its declared status (audits and tables have none
//! of their own). Then every stage takes the weakest status of its own and its inputs', in the
//! order confirmatory > amended > exploratory > invalidated. An input file that no stage
//! produces, no artifact declares and no frozen preregistration froze is undeclared: allowed,
//! but exploratory (a table's template is not an input: it draws, it does not report).
//!
//! The rules are checked where they can be: R1 and R3 by [`preflight`] before `dossier run`
//! starts anything; R2 and R6's static half by [`check_frozen`] and [`check_blind`] at
//! validation; R3, R5 and R6 again by `freeze`, `record` and `unseal` ([`crate::ledger::decide`]).
//! [`audit`] judges a whole history — the ledger with the execution records — as the release
//! verifier does, and reports every finding; [`file_drawer`] is R7's file drawer over the
//! records and the lock: failed and killed executions are disclosed, and only an execution
//! hidden or missing from the record is an error.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::Serialize;

use crate::base::diagnostic::Diagnostic;
use crate::ledger::chain::{Kind, Ledger};
use crate::project::campaign::{Campaign, FileState, StageKind};
use crate::project::manifest::{DeclaredStatus, Status};
use crate::store::record::{Line, Outcome};

/// The effective status of every stage (by index) and artifact (by id).
#[derive(Debug, Clone, Default)]
pub struct Statuses {
    pub stages: Vec<Status>,
    pub artifacts: BTreeMap<String, Status>,
    /// Why each stage (by index) has its status, in a sentence: what set it (its declaration,
    /// a frozen amendment or invalidation) or the input it inherits it from.
    pub reasons: Vec<String>,
}

pub fn status_str(s: Status) -> &'static str {
    match s {
        Status::Confirmatory => "confirmatory",
        Status::Amended => "amended",
        Status::Exploratory => "exploratory",
        Status::Invalidated => "invalidated",
    }
}

/// The stages selected by frozen invalidations, and the runs selected by frozen amendments of
/// their own preregistration (as their entries froze the selections).
/// Each selected stage maps to the first decision (in declaration order) that selects it.
fn frozen_selections<'c>(
    c: &'c Campaign,
    ledger: &Ledger,
) -> (BTreeMap<usize, &'c str>, BTreeMap<usize, &'c str>) {
    let mut invalidated = BTreeMap::new();
    for (id, d) in &c.decisions.invalidations {
        if ledger.frozen(id).is_some() {
            for i in crate::ledger::frozen::selected(c, ledger, id, d) {
                invalidated.entry(i).or_insert(id.as_str());
            }
        }
    }
    let mut amended = BTreeMap::new();
    for (id, d) in &c.decisions.amendments {
        if ledger.frozen(id).is_some() {
            for i in crate::ledger::frozen::selected(c, ledger, id, d) {
                if c.stages[i].prereg.is_some() && c.stages[i].prereg == d.prereg {
                    amended.entry(i).or_insert(id.as_str());
                }
            }
        }
    }
    (invalidated, amended)
}

/// Whether artifact `id` declares itself confirmatory.
fn artifacts_declared_confirmatory(c: &Campaign, id: &str) -> bool {
    c.decisions.artifacts.get(id).and_then(|d| d.status) == Some(DeclaredStatus::Confirmatory)
}

/// Effective statuses of every stage and artifact.
pub fn effective(c: &Campaign, ledger: &Ledger) -> Statuses {
    let (invalidated, amended) = frozen_selections(c, ledger);
    let producers = c.producers();
    let artifacts: BTreeMap<String, Status> = c
        .decisions
        .artifacts
        .iter()
        .map(|(id, d)| {
            let declared = d.status.map_or(Status::Exploratory, Status::from);
            // A confirmatory measurement counts as such once the ledger records it (R5).
            let recorded = ledger.find(Kind::Record, id).is_some();
            let st = if declared == Status::Confirmatory && !recorded {
                Status::Exploratory
            } else {
                declared
            };
            (id.clone(), st)
        })
        .collect();
    let artifact_paths: BTreeMap<String, (Status, &str)> = c
        .decisions
        .artifacts
        .iter()
        .filter_map(|(id, d)| {
            d.files.first().map(|p| {
                (
                    crate::project::validator::normalize(p),
                    (artifacts[id], id.as_str()),
                )
            })
        })
        .collect();
    // Files frozen with a preregistration are confirmatory inputs; a new version that an
    // amendment committed is amended. So is an audit whose declaration an amendment changed.
    // Each maps to the amendment that changed it (for the reason given).
    let governed = crate::ledger::frozen::governed(c, ledger, None);
    let mut frozen_files: BTreeMap<String, (Status, String)> = BTreeMap::new();
    let mut amended_audits: BTreeMap<&str, String> = BTreeMap::new();
    let mut amended_splits: BTreeMap<&str, String> = BTreeMap::new();
    let by_whom = |by: &crate::ledger::frozen::By, prereg: &str| match &by.amendment {
        Some(a) => format!("amendment `{a}`"),
        None => format!("the freeze of `{prereg}`"),
    };
    for (pid, g) in &governed {
        for (name, (_, by)) in &g.splits {
            if by.changed {
                amended_splits.insert(name, by_whom(by, pid));
            }
        }
        for (path, (_, by)) in &g.files {
            let st = if by.changed {
                (Status::Amended, by_whom(by, pid))
            } else {
                (Status::Confirmatory, format!("preregistration `{pid}`"))
            };
            frozen_files.insert(crate::project::validator::normalize(path), st);
        }
        for (name, (_, by)) in &g.audits {
            if by.changed {
                amended_audits.insert(name, by_whom(by, pid));
            }
        }
    }
    let inputs = c.inputs_of();
    let mut st = vec![Status::Confirmatory; c.stages.len()];
    let mut reasons = vec![String::new(); c.stages.len()];
    for &i in &c.order {
        let s = &c.stages[i];
        let (own, mut why) = if let Some(inv) = invalidated.get(&i) {
            (
                Status::Invalidated,
                format!("invalidation `{inv}` selects it"),
            )
        } else if s.kind() == StageKind::Run {
            match s.status {
                Some(DeclaredStatus::Confirmatory) if amended.contains_key(&i) => (
                    Status::Amended,
                    format!("amendment `{}` selects it", amended[&i]),
                ),
                Some(d) => (
                    d.into(),
                    match &s.prereg {
                        Some(p) => format!("declared {} under `{p}`", status_str(d.into())),
                        None => format!("declared {}", status_str(d.into())),
                    },
                ),
                None => (Status::Exploratory, "declares no status".to_owned()),
            }
        } else if let Some(by) = (s.kind() == StageKind::Audit)
            .then(|| amended_audits.get(s.decl.as_str()))
            .flatten()
        {
            (Status::Amended, format!("{by} changed its declaration"))
        } else {
            (
                Status::Confirmatory,
                "every input it reads is confirmatory".to_owned(),
            )
        };
        let mut eff = own;
        // The first input that lowers the status most is the reason.
        let mut lower = |to: Status, because: &dyn Fn() -> String| {
            if to > eff {
                eff = to;
                why = because();
            }
        };
        for n in &s.splits {
            if let Some(by) = amended_splits.get(n.as_str()) {
                lower(Status::Amended, &|| {
                    format!("reads split `{n}`, which {by} changed")
                });
            }
        }
        for &j in &inputs[i] {
            let from = &c.stages[j].id;
            lower(st[j], &|| format!("reads what `{from}` produced"));
        }
        for dep in &s.deps {
            // A table's own template is how it is drawn, not what it reports.
            if s.template() == Some(dep.as_str()) {
                continue;
            }
            let dep = crate::project::validator::normalize(dep);
            if producers.of(&dep).is_some() {
                continue;
            }
            if let Some((to, by)) = frozen_files.get(&dep) {
                lower(*to, &|| match to {
                    Status::Amended => format!("reads `{dep}`, a new version {by} committed"),
                    _ => format!("reads `{dep}`, frozen with {by}"),
                });
                continue;
            }
            match artifact_paths.get(&dep) {
                Some((to, id)) => lower(*to, &|| {
                    if *to == Status::Exploratory && artifacts_declared_confirmatory(c, id) {
                        format!("reads artifact `{id}`, which the ledger does not record")
                    } else {
                        format!("reads artifact `{id}` ({})", status_str(*to))
                    }
                }),
                None => lower(Status::Exploratory, &|| format!("reads undeclared `{dep}`")),
            }
        }
        st[i] = eff;
        reasons[i] = format!("{}: {why}", status_str(eff));
    }
    Statuses {
        stages: st,
        artifacts,
        reasons,
    }
}

/// R1 and R3 before `dossier run` starts anything: the problems with running `targets`.
pub fn preflight(c: &Campaign, ledger: &Ledger, targets: &[usize]) -> Vec<String> {
    let mut problems = Vec::new();
    for &i in targets {
        let s = &c.stages[i];
        for (p, hash) in &s.freeze_seeds {
            match (hash, ledger.find(Kind::Freeze, p)) {
                (None, _) | (_, None) => problems.push(format!(
                    "run `{}` uses `freeze_seed(\"{p}\")`, but preregistration `{p}` is not frozen: its seed does not exist yet\n  = hint: freeze it first with `dossier freeze {p}`",
                    s.id
                )),
                (Some(h), Some(e)) if *h != e.hash() => problems.push(format!(
                    "run `{}` uses `freeze_seed(\"{p}\")` of a freeze entry that is not ledger entry {} (the campaign was read from another ledger)",
                    s.id, e.seq
                )),
                _ => {}
            }
        }
        if s.kind() != StageKind::Run || s.status != Some(DeclaredStatus::Confirmatory) {
            continue;
        }
        if let Some(p) = &s.prereg
            && ledger.frozen(p).is_none()
        {
            problems.push(format!(
                "run `{}` is confirmatory but its preregistration `{p}` is not frozen (R1)\n  = hint: freeze it first with `dossier freeze {p}`, or declare the run `status: exploratory`",
                s.id
            ));
        }
        for (aid, a) in &c.decisions.amendments {
            if a.selects.contains(&i) && ledger.frozen(aid).is_none() {
                problems.push(format!(
                    "run `{}` is affected by amendment `{aid}`, which is not frozen (R3)\n  = hint: an amendment must be frozen before the first execution of any run it affects: `dossier freeze {aid}`",
                    s.id
                ));
            }
        }
    }
    problems
}

/// Whether a confirmatory run is provably computed after its preregistration's freeze: its
/// command used `freeze_seed` of that preregistration, the seed comes from the ledger's freeze
/// entry, and its last successful execution ran that very command.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct AfterFreeze {
    pub stage: String,
    pub prereg: String,
    pub provable: bool,
    /// Whether its command uses `freeze_seed` of its preregistration at all.
    pub uses_seed: bool,
    /// Why, in words.
    pub why: String,
}

/// [`AfterFreeze`] for every confirmatory run of the campaign; `records` gives a stage's
/// execution records.
pub fn after_freeze(
    c: &Campaign,
    ledger: &Ledger,
    records: &dyn Fn(&str) -> Option<Vec<Line>>,
) -> Vec<AfterFreeze> {
    let mut out = Vec::new();
    for s in &c.stages {
        if s.kind() != StageKind::Run || s.status != Some(DeclaredStatus::Confirmatory) {
            continue;
        }
        let Some(p) = &s.prereg else { continue };
        let freeze = ledger.find(Kind::Freeze, p);
        let last_success = records(&s.id).and_then(|lines| {
            lines.into_iter().rev().find_map(|l| match l {
                Line::Ended(e) if e.outcome == Outcome::Succeeded => Some(e),
                _ => None,
            })
        });
        let cmd = match &s.work {
            crate::project::campaign::Work::Run { cmd } => cmd.as_str(),
            _ => "",
        };
        let (provable, why) = match (freeze, s.freeze_seeds.get(p)) {
            (None, _) => (false, format!("`{p}` is not frozen")),
            (Some(_), None) => (
                false,
                format!("its command does not use `freeze_seed(\"{p}\")`"),
            ),
            (Some(e), Some(h)) if h.as_deref() != Some(e.hash().as_str()) => (
                false,
                format!(
                    "its `freeze_seed(\"{p}\")` is not from freeze entry {}",
                    e.seq
                ),
            ),
            (Some(e), Some(_)) => match &last_success {
                None => (false, "it has no successful execution".to_owned()),
                Some(ended) if ended.command != cmd => (
                    false,
                    format!(
                        "its last successful execution ran another command than the one with the seed of freeze entry {}",
                        e.seq
                    ),
                ),
                Some(ended) => (
                    true,
                    format!(
                        "its command, as executed at {}, carries `freeze_seed(\"{p}\")`, derived from freeze entry {} (hash {}…): it could not be computed before that entry, the preregistration in it, was fixed",
                        ended.start,
                        e.seq,
                        &e.hash()[..16]
                    ),
                ),
            },
        };
        out.push(AfterFreeze {
            stage: s.id.clone(),
            prereg: p.clone(),
            provable,
            uses_seed: s.freeze_seeds.contains_key(p),
            why,
        });
    }
    out
}

/// The sha256 of a committed file now (`None`: missing or unreadable).
pub fn file_sha256(root: &Path, rel: &str) -> Option<String> {
    std::fs::read(root.join(rel))
        .ok()
        .map(|b| crate::base::canonical::sha256_hex(&b))
}

/// R2 at validation: a frozen declaration and its files are never edited, and neither are the
/// declarations a preregistration's freeze committed — the confirmatory runs that name it (none
/// may be added) and the audits its rules read — unless a frozen amendment committed the new
/// form. `pending` is an amendment being frozen now: what it commits counts as committed.
/// Records the ledger and the frozen files as consulted, so a cached plan is re-checked when
/// either changes.
pub fn check_frozen(
    root: &Path,
    c: &mut Campaign,
    ledger: &Ledger,
    pending: Option<&str>,
) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let ledger_state = match std::fs::read(root.join(crate::ledger::chain::LEDGER_FILE)) {
        Ok(b) => FileState::Content(blake3::hash(&b).to_hex().to_string()),
        Err(_) => FileState::Missing,
    };
    c.consulted
        .insert(crate::ledger::chain::LEDGER_FILE.to_owned(), ledger_state);
    if let Err(e) = ledger.verify() {
        diags.push(
            Diagnostic::new(e.to_string())
                .with_hint("the ledger is append-only: restore it from version control"),
        );
        return diags;
    }
    let pending = pending.and_then(|id| pending_amendment(root, c, ledger, id));
    for (what, decls) in c.decisions.frozen_sections() {
        for (id, d) in decls {
            let Some(entry) = ledger.frozen(id) else {
                continue;
            };
            let frozen_decl = entry.body.get("declaration");
            if frozen_decl != Some(&d.declaration) {
                let changed = changed_fields(frozen_decl, &d.declaration);
                diags.push(
                    Diagnostic::at(
                        format!(
                            "{what} `{id}` was frozen at {} (ledger entry {}); its declaration changed since{changed} (R2)",
                            entry.at, entry.seq
                        ),
                        d.file,
                        d.loc,
                    )
                    .with_hint("a frozen document is never edited: restore it, and declare the change as an amendment"),
                );
            }
        }
    }
    let governed = crate::ledger::frozen::governed(c, ledger, pending.as_ref());
    let mut consulted = Vec::new();
    // Frozen files: each path against the last form committed of it (an amendment's new
    // version replaces the preregistration's).
    // (preregistration, path): a path two preregistrations froze is checked for each.
    let mut checked: BTreeSet<(String, String)> = BTreeSet::new();
    let mut check_file = |diags: &mut Vec<Diagnostic>,
                          family: &str,
                          path: &str,
                          sha: &str,
                          said: String,
                          d: &crate::project::campaign::Decision,
                          carrier: Option<&str>| {
        if !checked.insert((family.to_owned(), path.to_owned())) {
            return;
        }
        let now = file_sha256(root, path);
        let state = match std::fs::read(root.join(path)) {
            Ok(b) => FileState::Content(blake3::hash(&b).to_hex().to_string()),
            Err(_) => FileState::Missing,
        };
        consulted.push((path.to_owned(), state));
        if now.as_deref() != Some(sha) {
            let how = if now.is_none() {
                "is missing"
            } else {
                "changed since"
            };
            diags.push(
                Diagnostic::at(format!("{said}; `{path}` {how} (R2)"), d.file, d.loc)
                    .with_note(format!("frozen sha256 {sha}"))
                    .with_hint(carrier_hint(carrier, "a frozen document is never edited: restore it (e.g. `git checkout`), or list the new version under `files:` of an amendment and freeze that")),
            );
        }
    };
    for (pid, g) in &governed {
        let d = &c.decisions.preregs[pid];
        for (path, (sha, by)) in &g.files {
            let carrier = unfrozen_carrier(c, ledger, pid, |a| a.files.contains(path));
            check_file(&mut diags, pid, path, sha, by.describe(pid), d, carrier);
        }
    }
    for (what, decls) in c.decisions.frozen_sections() {
        for (id, d) in decls {
            let Some(entry) = ledger.frozen(id) else {
                continue;
            };
            for (path, sha) in entry.files() {
                let said = format!(
                    "{what} `{id}` was frozen at {} (ledger entry {})",
                    entry.at, entry.seq
                );
                let family = d
                    .prereg
                    .as_deref()
                    .filter(|_| what == "amendment")
                    .unwrap_or(id);
                check_file(&mut diags, family, &path, &sha, said, d, None);
            }
        }
    }
    // A recorded measurement is never replaced: the file must still be what was recorded.
    for (id, a) in &c.decisions.artifacts {
        let (Some(e), Some(path)) = (ledger.find(Kind::Record, id), a.files.first()) else {
            continue;
        };
        if std::fs::symlink_metadata(root.join(path)).is_ok_and(|m| m.is_dir()) {
            continue; // a directory's digest is its listing's; `record` and `verify` check it
        }
        let now = file_sha256(root, path);
        let state = match std::fs::read(root.join(path)) {
            Ok(b) => FileState::Content(blake3::hash(&b).to_hex().to_string()),
            Err(_) => FileState::Missing,
        };
        consulted.push((path.clone(), state));
        if now.as_deref() != Some(e.content_digest()) {
            let how = if now.is_none() {
                "is missing"
            } else {
                "changed since"
            };
            diags.push(
                Diagnostic::at(
                    format!(
                        "artifact `{id}` was recorded at {} (ledger entry {}); `{path}` {how} (R2)",
                        e.at, e.seq
                    ),
                    a.file,
                    a.loc,
                )
                .with_note(format!("recorded sha256 {}", e.content_digest()))
                .with_hint("a recorded measurement is never replaced: restore it, or declare a new artifact (and invalidate what used the old one)"),
            );
        }
    }
    c.consulted.extend(consulted);
    let started = |id: &str| !executions(root, id).is_empty();
    diags.extend(check_committed(c, ledger, &governed, &started));
    diags
}

/// R2 over the declarations freezes committed: a confirmatory run that names a frozen
/// preregistration must have the form the ledger holds (none may be added), and so must every
/// audit its rules read. Pure: the release verifier calls it on the archived campaign.
pub fn check_committed(
    c: &Campaign,
    ledger: &Ledger,
    governed: &BTreeMap<String, crate::ledger::frozen::Governed<'_>>,
    started: &dyn Fn(&str) -> bool,
) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    // Runs set aside by a frozen invalidation may change (they stay marked invalidated).
    let (invalidated, _) = frozen_selections(c, ledger);
    for (pid, g) in governed {
        if g.legacy {
            continue;
        }
        let prereg = &c.decisions.preregs[pid];
        // Every run committed keeps the form last committed of it, whatever it declares now
        // (its `prereg` and `status` are part of the form: moved or demoted is changed).
        for (decl, (form, by)) in &g.runs {
            let stages: Vec<usize> = c
                .stages
                .iter()
                .enumerate()
                .filter(|(_, s)| s.kind() == StageKind::Run && &s.decl == decl)
                .map(|(i, _)| i)
                .collect();
            let was = form
                .get("status")
                .and_then(|v| v.as_str())
                .unwrap_or("frozen");
            let Some(now) = c.decisions.runs.get(decl) else {
                diags.push(
                    Diagnostic::at(
                        format!(
                            "{was} run `{decl}` is no longer declared, but {} with it (R2)",
                            by.describe(pid)
                        ),
                        prereg.file,
                        prereg.loc,
                    )
                    .with_hint("a frozen run stays declared, with its records: restore it; to set it aside, declare an invalidation of it and freeze that"),
                );
                continue;
            };
            if now == form
                || (!stages.is_empty() && stages.iter().all(|i| invalidated.contains_key(i)))
            {
                continue;
            }
            let carrier = unfrozen_carrier(c, ledger, pid, |a| {
                stages.iter().all(|i| a.selects.contains(i))
            });
            let ran: Vec<&str> = stages
                .iter()
                .map(|&i| c.stages[i].id.as_str())
                .filter(|id| started(id))
                .collect();
            let hint = if ran.is_empty() {
                format!(
                    "a run is frozen with its preregistration: restore it, or declare an amendment of `{pid}` that affects every expansion of it and freeze that before it runs (its freeze commits the new declaration)"
                )
            } else {
                format!(
                    "it has run already ({}), and an amendment must come before a run's first execution (R3): restore it, or declare a new run and an invalidation of this one",
                    crate::base::diagnostic::name_list(ran.iter().copied(), 3)
                )
            };
            let (file, loc) = stages.first().map_or((prereg.file, prereg.loc), |&i| {
                (c.stages[i].file, c.stages[i].loc)
            });
            diags.push(
                Diagnostic::at(
                    format!(
                        "{was} run `{decl}` changed since {}{} (R2)",
                        by.describe(pid),
                        changed_fields(Some(form), now)
                    ),
                    file,
                    loc,
                )
                .with_hint(carrier_hint(carrier, &hint)),
            );
        }
        // A confirmatory run that names it, declared after the freeze.
        let mut reported: BTreeSet<&str> = BTreeSet::new();
        for (i, s) in c.stages.iter().enumerate() {
            if s.kind() != StageKind::Run
                || s.status != Some(DeclaredStatus::Confirmatory)
                || s.prereg.as_deref() != Some(pid.as_str())
                || g.runs.contains_key(&s.decl)
                || !reported.insert(s.decl.as_str())
            {
                continue;
            }
            let stages: Vec<usize> = c
                .stages
                .iter()
                .enumerate()
                .filter(|(_, t)| t.kind() == StageKind::Run && t.decl == s.decl)
                .map(|(j, _)| j)
                .collect();
            let carrier = unfrozen_carrier(c, ledger, pid, |a| {
                a.selects.contains(&i) && stages.iter().all(|j| a.selects.contains(j))
            });
            diags.push(
                Diagnostic::at(
                    format!(
                        "confirmatory run `{}` was declared after `{pid}` was frozen at {} (ledger entry {}) (R2)",
                        s.decl, g.freeze.at, g.freeze.seq
                    ),
                    s.file,
                    s.loc,
                )
                .with_hint(carrier_hint(
                    carrier,
                    &format!("a confirmatory run is frozen with its preregistration: declare an amendment of `{pid}` that affects it and freeze that before it runs, or declare the run `status: exploratory`"),
                )),
            );
        }
        for (name, (hash, by)) in &g.splits {
            let now = c.splits.get(name).map(|sp| sp.hash.as_str());
            if now != Some(hash.as_str()) {
                let d = &c.decisions.preregs[pid];
                let how = if now.is_none() {
                    "is no longer declared"
                } else {
                    "changed (its ids are not the ones frozen)"
                };
                let carrier = unfrozen_carrier(c, ledger, pid, |_| true);
                diags.push(
                    Diagnostic::at(
                        format!(
                            "split `{name}`, which what `{pid}` governs uses, {how} since {} (R2)",
                            by.describe(pid)
                        ),
                        d.file,
                        d.loc,
                    )
                    .with_note(format!("frozen split hash {hash}"))
                    .with_hint(carrier_hint(carrier, &format!("a split is frozen with the runs and audits that use it: restore it, or declare an amendment of `{pid}` and freeze that (its freeze commits the split as it is then)"))),
                );
            }
        }
        for (name, (form, by)) in &g.audits {
            let Some(stage) = c
                .stages
                .iter()
                .find(|s| s.kind() == StageKind::Audit && &s.decl == name)
            else {
                diags.push(
                    Diagnostic::at(
                        format!(
                            "audit `{name}`, which the rules of `{pid}` read, is no longer declared: {} (R2)",
                            by.describe(pid)
                        ),
                        c.decisions.preregs[pid].file,
                        c.decisions.preregs[pid].loc,
                    )
                    .with_hint("restore its declaration"),
                );
                continue;
            };
            let now = c.decisions.audits.get(name);
            if now != Some(form) {
                let carrier = unfrozen_carrier(c, ledger, pid, |_| true);
                diags.push(
                    Diagnostic::at(
                        format!(
                            "audit `{name}`, which the rules of `{pid}` read, changed since {}{} (R2)",
                            by.describe(pid),
                            now.map(|n| changed_fields(Some(form), n)).unwrap_or_default()
                        ),
                        stage.file,
                        stage.loc,
                    )
                    .with_hint(carrier_hint(carrier, &format!("an analysis its predictions read is frozen with the preregistration: restore it, or declare an amendment of `{pid}` and freeze that (its freeze commits the new declaration)"))),
                );
            }
        }
    }
    diags
}

/// `hint` — or, when an unfrozen amendment already carries the change, how to freeze it.
fn carrier_hint(carrier: Option<&str>, hint: &str) -> String {
    match carrier {
        Some(a) => format!(
            "amendment `{a}` carries the change but is not frozen: `dossier freeze {a}` commits it"
        ),
        None => hint.to_owned(),
    }
}

/// An amendment of `prereg` that is declared but not frozen and that `carries` the change.
fn unfrozen_carrier<'c>(
    c: &'c Campaign,
    ledger: &Ledger,
    prereg: &str,
    carries: impl Fn(&crate::project::campaign::Decision) -> bool,
) -> Option<&'c str> {
    c.decisions
        .amendments
        .iter()
        .find(|(id, a)| {
            a.prereg.as_deref() == Some(prereg) && ledger.frozen(id).is_none() && carries(a)
        })
        .map(|(id, _)| id.as_str())
}

/// The amendment `id` as its freeze would commit it now (`None` when it is not an unfrozen
/// amendment).
fn pending_amendment(
    root: &Path,
    c: &Campaign,
    ledger: &Ledger,
    id: &str,
) -> Option<crate::ledger::frozen::Pending> {
    let d = c.decisions.amendments.get(id)?;
    if ledger.frozen(id).is_some() {
        return None;
    }
    let files = d
        .files
        .iter()
        .filter_map(|f| file_sha256(root, f).map(|sha| (f.clone(), sha)))
        .collect();
    Some(crate::ledger::frozen::Pending {
        id: id.to_owned(),
        prereg: d.prereg.clone()?,
        commits: crate::ledger::frozen::commits(c, Kind::Amend, id, d),
        files,
        plan: d.declaration.get("plan").cloned(),
    })
}

/// `: field `a`, `b`` naming the top-level fields that differ.
fn changed_fields(old: Option<&serde_json::Value>, new: &serde_json::Value) -> String {
    let (Some(serde_json::Value::Object(old)), serde_json::Value::Object(new)) = (old, new) else {
        return String::new();
    };
    let keys: BTreeSet<&String> = old.keys().chain(new.keys()).collect();
    let changed: Vec<String> = keys
        .into_iter()
        .filter(|k| old.get(*k) != new.get(*k))
        .map(|k| format!("`{k}`"))
        .collect();
    if changed.is_empty() {
        String::new()
    } else {
        format!(" (field {})", changed.join(", "))
    }
}

/// R6 at validation: no blind run depends, even transitively, on the file it is blind to.
pub fn check_blind(c: &Campaign) -> Vec<Diagnostic> {
    let inputs = c.inputs_of();
    let mut diags = Vec::new();
    for (i, s) in c.stages.iter().enumerate() {
        let Some(seal) = &s.blind_to else { continue };
        let Some(sealed) = c.decisions.seals.get(seal).and_then(|d| d.files.first()) else {
            continue;
        };
        let sealed = crate::project::validator::normalize(sealed);
        let mut seen = BTreeSet::from([i]);
        let mut stack = vec![i];
        while let Some(j) = stack.pop() {
            let reads = c.stages[j].deps.iter().any(|d| {
                let d = crate::project::validator::normalize(d);
                d == sealed || sealed.starts_with(&format!("{d}/"))
            });
            if reads {
                let through = if j == i {
                    String::new()
                } else {
                    format!(" through `{}`", c.stages[j].id)
                };
                diags.push(
                    Diagnostic::at(
                        format!(
                            "run `{}` is blind to `{seal}` but depends on its sealed file `{sealed}`{through} (R6)",
                            s.id
                        ),
                        s.file,
                        s.loc,
                    )
                    .with_hint("a blind run must not read what it is blind to; remove the dependency or the `blind_to`"),
                );
                break;
            }
            for &k in &inputs[j] {
                if seen.insert(k) {
                    stack.push(k);
                }
            }
        }
    }
    diags
}

/// One execution of a stage, as the records tell it.
#[derive(Debug, Clone)]
pub struct Execution {
    pub execution: String,
    pub key: String,
    pub start: String,
    pub end: Option<String>,
    pub outcome: Option<Outcome>,
    pub exit_code: Option<i32>,
    pub message: Option<String>,
    /// The outputs its `ended` line recorded (none without one).
    pub products: BTreeMap<String, crate::store::lockfile::LockedOut>,
}

/// The executions of `stage` in `records/`, in order (a `started` without `ended` was killed or
/// is running).
pub fn executions(root: &Path, stage: &str) -> Vec<Execution> {
    executions_of(crate::store::record::read(root, stage).unwrap_or_default())
}

/// The executions that the record `lines` of one stage tell, in order.
pub fn executions_of(lines: Vec<Line>) -> Vec<Execution> {
    let mut out: Vec<Execution> = Vec::new();
    let mut open: BTreeMap<String, usize> = BTreeMap::new();
    for line in lines {
        match line {
            Line::Started(s) => {
                open.insert(s.execution.clone(), out.len());
                out.push(Execution {
                    execution: s.execution,
                    key: s.key,
                    start: s.start,
                    end: None,
                    outcome: None,
                    exit_code: None,
                    message: None,
                    products: BTreeMap::new(),
                });
            }
            Line::Ended(e) => {
                let e = *e;
                let k = match open.remove(&e.execution) {
                    Some(k) => k,
                    None => {
                        out.push(Execution {
                            execution: e.execution,
                            key: e.key,
                            start: e.start,
                            end: None,
                            outcome: None,
                            exit_code: None,
                            message: None,
                            products: BTreeMap::new(),
                        });
                        out.len() - 1
                    }
                };
                let x = &mut out[k];
                x.end = Some(e.end);
                x.outcome = Some(e.outcome);
                x.exit_code = e.exit_code;
                x.message = e.byproducts.message;
                x.products = e.products;
            }
        }
    }
    out
}

fn time(s: &str) -> Option<std::time::SystemTime> {
    humantime::parse_rfc3339(s).ok()
}

/// What is wrong with records files (`records/…jsonl` path relative to the project, and its
/// text or why it cannot be read): each line must be a record of the file's own stage with
/// readable times, and each file the record of a declared stage — a record kept of a stage
/// removed from the manifests would be judged and disclosed by nothing. `(subject, message)`,
/// the subject `records/X.jsonl` or `records/X.jsonl:LINE`.
pub fn record_findings(
    c: &Campaign,
    files: impl Iterator<Item = (String, Result<String, String>)>,
) -> Vec<(String, String)> {
    let by_file: BTreeMap<String, &str> = c
        .stages
        .iter()
        .map(|s| {
            let rel = crate::store::record::path(Path::new(""), &s.id)
                .to_string_lossy()
                .replace('\\', "/");
            (rel, s.id.as_str())
        })
        .collect();
    let mut out = Vec::new();
    for (path, text) in files {
        let Some(stage) = by_file.get(&path) else {
            out.push((
                path,
                "the record of a stage the manifests do not declare: its executions would be judged and disclosed by nothing".to_owned(),
            ));
            continue;
        };
        match text {
            Ok(text) => {
                for (line, why) in crate::store::record::problems(&text, stage) {
                    out.push((format!("{path}:{line}"), why));
                }
            }
            Err(why) => out.push((path, why)),
        }
    }
    out
}

/// One problem a check finds: what [`audit`] and [`file_drawer`] report (`dossier ledger
/// rules`), and what the release verifier reports (`dossier verify`, which also says this of
/// the archive's files, manifests and results).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Finding {
    /// What kind of problem, stable: the rule broken (`R1`–`R7`, `record`, `ledger`) for the
    /// rules; a code of the verifier's (`hash-mismatch`, `rule-R1`, …) for a release.
    pub code: String,
    /// What it concerns: a stage, an artifact or a declaration for the rules; the file or
    /// entry of the archive for the verifier. Empty when it concerns no one thing.
    pub subject: String,
    /// What is wrong.
    pub message: String,
}

impl Finding {
    /// A finding of `code` about `subject`.
    pub fn new(
        code: impl Into<String>,
        subject: impl Into<String>,
        message: impl Into<String>,
    ) -> Finding {
        Finding {
            code: code.into(),
            subject: subject.into(),
            message: message.into(),
        }
    }

    /// As `dossier ledger rules --json` lists a finding: its code named `rule`.
    pub fn as_rule(&self) -> serde_json::Value {
        serde_json::json!({"rule": self.code, "subject": self.subject, "message": self.message})
    }
}

/// Judges a whole history — ledger and execution records — against R1, R3, R5, R6 and R7's
/// planned sample sizes, as the release verifier does. Each rule judges the first execution of
/// each (stage, key). R7's file drawer (what is disclosed, what is missing) is [`file_drawer`].
pub fn audit(root: &Path, c: &Campaign, ledger: &Ledger) -> Vec<Finding> {
    audit_records(c, ledger, &|stage| {
        crate::store::record::read(root, stage).unwrap_or_default()
    })
}

/// [`audit`] over records from anywhere: `records(stage)` gives the record lines of a stage
/// (the release verifier reads them from the archive, in memory).
pub fn audit_records(
    c: &Campaign,
    ledger: &Ledger,
    records: &dyn Fn(&str) -> Vec<Line>,
) -> Vec<Finding> {
    let mut findings = Vec::new();
    let mut find = |rule: &str, subject: &str, message: String| {
        findings.push(Finding::new(rule, subject, message))
    };
    if let Err(e) = ledger.verify() {
        find("ledger", crate::ledger::chain::LEDGER_FILE, e.to_string());
    }
    let frozen_at = |id: &str| ledger.frozen(id).and_then(|e| e.at_time());
    let amendment_selects: Vec<(&String, BTreeSet<usize>)> = c
        .decisions
        .amendments
        .iter()
        .map(|(id, a)| {
            (
                id,
                crate::ledger::frozen::selected(c, ledger, id, a)
                    .into_iter()
                    .collect(),
            )
        })
        .collect();
    for s in &c.stages {
        if s.kind() != StageKind::Run {
            continue;
        }
        let runs = executions_of(records(&s.id));
        let mut firsts: BTreeMap<&str, &Execution> = BTreeMap::new();
        for x in &runs {
            firsts.entry(x.key.as_str()).or_insert(x);
        }
        for x in firsts.values() {
            let start = time(&x.start);
            // R1: a confirmatory run's first execution follows its prereg's freeze.
            if s.status == Some(DeclaredStatus::Confirmatory)
                && let Some(p) = &s.prereg
            {
                match frozen_at(p) {
                    None => find(
                        "R1",
                        &s.id,
                        format!(
                            "confirmatory run `{}` executed at {} but `{p}` is not frozen",
                            s.id, x.start
                        ),
                    ),
                    Some(f) if start.is_some_and(|t| t < f) => find(
                        "R1",
                        &s.id,
                        format!(
                            "confirmatory run `{}` executed at {}, before `{p}` was frozen",
                            s.id, x.start
                        ),
                    ),
                    _ => {}
                }
            }
        }
        // R3: an amendment is frozen before the first execution of any run it affects.
        let index = c.stages.iter().position(|t| t.id == s.id);
        if let (Some(i), Some(first)) = (index, runs.first()) {
            for (aid, selects) in &amendment_selects {
                if !selects.contains(&i) {
                    continue;
                }
                match frozen_at(aid) {
                    Some(f) if time(&first.start).is_some_and(|t| t < f) => find(
                        "R3",
                        &s.id,
                        format!(
                            "run `{}` first started at {}, before amendment `{aid}` that affects it was frozen",
                            s.id, first.start
                        ),
                    ),
                    None => find(
                        "R3",
                        &s.id,
                        format!(
                            "run `{}` executed under amendment `{aid}`, which is not frozen",
                            s.id
                        ),
                    ),
                    _ => {}
                }
            }
        }
        // R6: a reveal precedes no blind run's end.
        if let Some(seal) = &s.blind_to
            && let Some(reveal) = ledger.find(Kind::Unseal, seal).and_then(|e| e.at_time())
        {
            // The first result of each key counts; a later one with the same key reproduces it.
            let mut results: BTreeMap<&str, &Execution> = BTreeMap::new();
            for x in runs
                .iter()
                .filter(|x| x.outcome == Some(Outcome::Succeeded))
            {
                results.entry(x.key.as_str()).or_insert(x);
            }
            for x in results.values() {
                let late = x.end.as_deref().and_then(time).is_none_or(|e| e > reveal);
                if late {
                    find(
                        "R6",
                        &s.id,
                        format!(
                            "blind run `{}` (started {}) ended after `{seal}` was unsealed",
                            s.id, x.start
                        ),
                    );
                }
            }
        }
    }
    for (id, a) in &c.decisions.artifacts {
        let recorded = ledger.find(Kind::Record, id);
        // R5: an external confirmatory artifact is recorded after its prereg's freeze.
        if a.status == Some(DeclaredStatus::Confirmatory)
            && let Some(p) = &a.prereg
        {
            match (recorded.and_then(|e| e.at_time()), ledger.frozen(p)) {
                _ if recorded.is_none() => find(
                    "R5",
                    id,
                    format!(
                        "confirmatory artifact `{id}` has no `record` entry in the ledger: it counts as exploratory until `dossier record {id}`"
                    ),
                ),
                (Some(_), None) => find(
                    "R5",
                    id,
                    format!("confirmatory artifact `{id}` was recorded but `{p}` is not frozen"),
                ),
                (Some(r), Some(f))
                    if recorded.map(|e| e.seq) < Some(f.seq)
                        || f.at_time().is_some_and(|f| r < f) =>
                {
                    find(
                        "R5",
                        id,
                        format!(
                            "confirmatory artifact `{id}` was recorded (entry {}) before `{p}` was frozen (entry {})",
                            recorded.map_or(0, |e| e.seq),
                            f.seq
                        ),
                    )
                }
                _ => {}
            }
        }
        // R6 for artifacts: recorded before the reveal.
        if let Some(seal) = &a.blind_to
            && let Some(reveal) = ledger.find(Kind::Unseal, seal)
            && recorded.is_none_or(|r| r.seq > reveal.seq)
        {
            find(
                "R6",
                id,
                format!("blind artifact `{id}` was not recorded before `{seal}` was unsealed"),
            );
        }
    }
    findings.extend(plan_findings(c, ledger, records));
    findings
}

/// R7's second half: each preregistration's plan in force (its frozen amendments' entries
/// replacing its own) against what succeeded. `{RUN: {KEYs: n}}` wants `n` distinct values of
/// the matrix key `KEY` to have succeeded for every combination of the run's other keys; a
/// plain number wants that many expansions. Entries that name no run are not counted here.
pub fn plan_findings(
    c: &Campaign,
    ledger: &Ledger,
    records: &dyn Fn(&str) -> Vec<Line>,
) -> Vec<Finding> {
    use crate::project::validator::{PlanCount, plan_count, plan_key};
    let governed = crate::ledger::frozen::governed(c, ledger, None);
    let mut findings = Vec::new();
    for (pid, p) in &c.decisions.preregs {
        // Entry name → (count, who set it).
        let plan: BTreeMap<String, (serde_json::Value, Option<String>)> = match governed.get(pid) {
            Some(g) => g
                .plan
                .iter()
                .map(|(k, (v, by))| (k.clone(), (v.clone(), by.amendment.clone())))
                .collect(),
            None => match p.declaration.get("plan") {
                Some(serde_json::Value::Object(m)) => m
                    .iter()
                    .map(|(k, v)| (k.clone(), (v.clone(), None)))
                    .collect(),
                _ => BTreeMap::new(),
            },
        };
        for (decl, (want, by)) in &plan {
            let Some(count) = plan_count(want) else {
                continue;
            };
            let stages: Vec<&crate::project::campaign::Stage> = c
                .stages
                .iter()
                .filter(|s| s.kind() == StageKind::Run && &s.decl == decl)
                .collect();
            if stages.is_empty() {
                continue;
            }
            let succeeded = |id: &str| {
                executions_of(records(id))
                    .iter()
                    .any(|x| x.outcome == Some(Outcome::Succeeded))
            };
            let whose = match by {
                Some(a) => format!("`{pid}` (as amendment `{a}` changed it)"),
                None => format!("`{pid}`"),
            };
            match count {
                PlanCount::Expansions(n) => {
                    let got = stages.iter().filter(|s| succeeded(&s.id)).count() as u64;
                    if got != n {
                        findings.push(Finding::new(
                            "R7",
                            decl.clone(),
                            format!("{whose} plans {n} executions of `{decl}`; {got} succeeded"),
                        ));
                    }
                }
                PlanCount::Values(counted, n) => {
                    let vars: BTreeSet<&str> = stages
                        .iter()
                        .flat_map(|s| s.vars.keys().map(String::as_str))
                        .collect();
                    let Some(key) = plan_key(counted, &vars) else {
                        continue;
                    };
                    // Other keys' values → the values of `key` that succeeded, and those that
                    // did not, in declaration order.
                    let mut groups: BTreeMap<String, (Vec<String>, Vec<String>)> = BTreeMap::new();
                    for s in &stages {
                        let rest: Vec<String> = s
                            .vars
                            .iter()
                            .filter(|(k, _)| k.as_str() != key)
                            .map(|(k, v)| format!("{k}={v}"))
                            .collect();
                        let (got, not) = groups.entry(rest.join(",")).or_default();
                        if let Some(v) = s.vars.get(key) {
                            let v = v.to_string();
                            let list = if succeeded(&s.id) {
                                &mut *got
                            } else {
                                &mut *not
                            };
                            if !list.contains(&v) {
                                list.push(v);
                            }
                        }
                    }
                    for (rest, (got, not)) in &groups {
                        if got.len() as u64 == n {
                            continue;
                        }
                        let of = if rest.is_empty() {
                            String::new()
                        } else {
                            format!(" for `{decl}@{rest}`")
                        };
                        let mut said = Vec::new();
                        if !got.is_empty() {
                            said.push(format!("{key} {}", got.join(", ")));
                        }
                        if !not.is_empty() {
                            said.push(format!("not {key} {}", not.join(", ")));
                        }
                        let which = if said.is_empty() {
                            String::new()
                        } else {
                            format!(" ({})", said.join("; "))
                        };
                        findings.push(Finding::new(
                            "R7",
                            decl.clone(),
                            format!(
                                "{whose} plans {n} {counted} of `{decl}`; {} succeeded{of}{which}",
                                got.len()
                            ),
                        ));
                    }
                }
            }
        }
    }
    findings
}

/// A failed or killed execution: it stays in the record and is disclosed (R7), which is not a
/// violation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Disclosure {
    pub stage: String,
    pub execution: String,
    pub key: String,
    /// `failed`, `missing-output` or `killed`.
    pub outcome: Outcome,
    pub exit_code: Option<i32>,
    pub start: String,
    pub end: String,
    /// What the recorder said of it (a missing output, a Slurm state), if anything.
    pub message: Option<String>,
}

impl Disclosure {
    /// One line: `STAGE  execution E failed (exit code 1), started S, ended E`.
    pub fn line(&self) -> String {
        let what = match (self.outcome, self.exit_code) {
            (Outcome::Failed, Some(c)) => format!("failed (exit code {c})"),
            (Outcome::Failed, None) => "failed".to_owned(),
            (Outcome::MissingOutput, _) => "left a declared output missing".to_owned(),
            (Outcome::Killed, _) => "was killed".to_owned(),
            (Outcome::Succeeded, _) => "succeeded".to_owned(),
        };
        let message = self
            .message
            .as_deref()
            .map(|m| format!(": {m}"))
            .unwrap_or_default();
        format!(
            "{}  execution {} {what}{message}, started {}, ended {}",
            self.stage, self.execution, self.start, self.end
        )
    }
}

/// What R7's file drawer finds: executions that are missing, hidden or altered (`errors`, rule
/// `R7`), and the failed and killed executions the records disclose (`disclosed`).
#[derive(Debug, Clone, Default)]
pub struct Drawer {
    pub errors: Vec<Finding>,
    pub disclosed: Vec<Disclosure>,
}

/// R7, the file drawer: every execution is recorded and disclosed. A failed or killed
/// execution is a [`Disclosure`]. An error is an execution whose `started` line has no `ended`
/// (unless `in_progress(stage, execution)`: the newest execution of a stage that a `dossier
/// run` still holds; in an archive nothing is), a stage of the lock with no successful
/// execution of its key and outputs on record, and a records file the lock relies on that is
/// missing. `records(stage)` gives a stage's record lines, `None` when its file does not exist.
pub fn file_drawer(
    c: &Campaign,
    lock: Option<&crate::store::lockfile::Lock>,
    records: &dyn Fn(&str) -> Option<Vec<Line>>,
    in_progress: &dyn Fn(&str, &str) -> bool,
) -> Drawer {
    let mut drawer = Drawer::default();
    let mut error =
        |subject: &str, message: String| drawer.errors.push(Finding::new("R7", subject, message));
    let mut disclosed = Vec::new();
    let mut judged: BTreeMap<&str, Vec<Execution>> = BTreeMap::new();
    for s in &c.stages {
        judged.insert(
            s.id.as_str(),
            executions_of(records(&s.id).unwrap_or_default()),
        );
    }
    for (stage, runs) in &judged {
        let newest = runs.len().saturating_sub(1);
        for (n, x) in runs.iter().enumerate() {
            match (x.outcome, &x.end) {
                (Some(Outcome::Succeeded), _) => {}
                (Some(outcome), Some(end)) => disclosed.push(Disclosure {
                    stage: (*stage).to_owned(),
                    execution: x.execution.clone(),
                    key: x.key.clone(),
                    outcome,
                    exit_code: x.exit_code,
                    start: x.start.clone(),
                    end: end.clone(),
                    message: x.message.clone(),
                }),
                _ if n == newest && in_progress(stage, &x.execution) => {}
                _ => error(
                    stage,
                    format!(
                        "execution {} of `{stage}` started at {} but its `ended` line is missing: the record hides how it ended",
                        x.execution, x.start
                    ),
                ),
            }
        }
    }
    if let Some(lock) = lock {
        for (stage, entry) in &lock.stages {
            let rel = crate::store::record::path(Path::new(""), stage)
                .to_string_lossy()
                .replace('\\', "/");
            let runs = match judged.get(stage.as_str()) {
                Some(runs) if !runs.is_empty() => runs.clone(),
                Some(_) | None => match records(stage) {
                    None => {
                        error(
                            stage,
                            format!(
                                "the lock records `{stage}`, but its record `{rel}` is missing"
                            ),
                        );
                        continue;
                    }
                    Some(lines) => executions_of(lines),
                },
            };
            let ok = |x: &&Execution| x.outcome == Some(Outcome::Succeeded) && x.key == entry.key;
            if !runs.iter().any(|x| ok(&x) && x.products == entry.outs) {
                let why = if runs.iter().any(|x| ok(&x)) {
                    "its outputs differ from every successful execution of that key on record"
                } else {
                    "no successful execution of that key is on record"
                };
                error(
                    stage,
                    format!(
                        "the lock records `{stage}` with key {}, but {why} in `{rel}`",
                        &entry.key[..entry.key.len().min(16)]
                    ),
                );
            }
        }
    }
    drawer.disclosed = disclosed;
    drawer
}

#[cfg(test)]
mod tests {
    //! Every rule judged over a history written with a fake clock and a fake git.
    use super::*;
    use crate::base::clock::{FakeClock, rfc3339};
    use crate::ledger::decide::{Context, Refusal};
    use crate::ledger::git::{FakeGit, NoGit};
    use crate::store::record::{Byproducts, Ended, Started};
    use std::time::{Duration, SystemTime};

    const T0: u64 = 1_800_000_000;

    const MANIFEST: &str = r#"preregistrations:
  plan:
    title: T
    text: plan.md
    plan: {train: {seeds: 2}}
amendments:
  fix:
    amends: plan
    date: "2027-01-01"
    reason: r
    affects: ["train@seed=2"]
artifacts:
  trials:
    path: trials.csv
    status: confirmatory
    prereg: plan
    blind_to: key
sealed:
  key:
    path: key.json
runs:
  train:
    matrix: {seed: [1, 2]}
    cmd: "true"
    status: confirmatory
    prereg: plan
  score:
    cmd: "true"
    status: exploratory
    blind_to: key
"#;

    fn project() -> (tempfile::TempDir, Campaign) {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::write(
            root.join("dossier.yaml"),
            "dossier: 1\nproject: t\nversion: \"1\"\ninclude: [m.yaml]\n",
        )
        .unwrap();
        std::fs::write(root.join("m.yaml"), MANIFEST).unwrap();
        std::fs::write(root.join("plan.md"), "plan\n").unwrap();
        std::fs::write(root.join("trials.csv"), "1\n").unwrap();
        std::fs::write(root.join("key.json"), "{}\n").unwrap();
        let mut loaded = crate::project::loader::load(root);
        assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
        let (c, diags) = crate::project::validator::validate(
            loaded.project.as_ref().unwrap(),
            &mut loaded.sources,
        );
        assert!(diags.is_empty(), "{diags:?}");
        (dir, c.unwrap())
    }

    fn t(secs: u64) -> String {
        rfc3339(SystemTime::UNIX_EPOCH + Duration::from_secs(secs))
    }

    /// An execution of `stage` from `start` to `end` (seconds after T0); `None`: killed.
    fn executed(root: &Path, stage: &str, key: &str, start: u64, end: Option<u64>) {
        executed_as(root, stage, key, start, end, Outcome::Succeeded);
    }

    /// The file drawer over the records of `root`.
    fn drawer_of(
        root: &Path,
        c: &Campaign,
        lock: Option<&crate::store::lockfile::Lock>,
        in_progress: &dyn Fn(&str, &str) -> bool,
    ) -> Drawer {
        let records = |stage: &str| {
            crate::store::record::path(root, stage)
                .exists()
                .then(|| crate::store::record::read(root, stage).unwrap_or_default())
        };
        file_drawer(c, lock, &records, in_progress)
    }

    /// [`executed`], ending with `outcome`.
    fn executed_as(
        root: &Path,
        stage: &str,
        key: &str,
        start: u64,
        end: Option<u64>,
        outcome: Outcome,
    ) {
        let execution = format!("{stage}-{start}");
        crate::store::record::append(
            root,
            stage,
            &Line::Started(Started {
                version: 1,
                execution: execution.clone(),
                stage: stage.to_owned(),
                key: key.to_owned(),
                command: "true".to_owned(),
                start: t(T0 + start),
                host: "h".to_owned(),
            }),
        )
        .unwrap();
        let Some(end) = end else { return };
        crate::store::record::append(
            root,
            stage,
            &Line::Ended(Box::new(Ended {
                version: 1,
                execution,
                stage: stage.to_owned(),
                key: key.to_owned(),
                command: "true".to_owned(),
                start: t(T0 + start),
                end: t(T0 + end),
                outcome,
                exit_code: Some(if outcome == Outcome::Succeeded { 0 } else { 1 }),
                host: "h".to_owned(),
                dossier_version: "0".to_owned(),
                git: None,
                status: None,
                prereg: None,
                prereg_digest: None,
                materials: BTreeMap::new(),
                products: BTreeMap::new(),
                byproducts: Byproducts {
                    log: String::new(),
                    message: None,
                },
                env: BTreeMap::new(),
                tools: BTreeMap::new(),
                slurm: None,
            })),
        )
        .unwrap();
    }

    fn cx<'a>(
        root: &'a Path,
        c: &'a Campaign,
        clock: &'a FakeClock,
        git: &'a dyn crate::ledger::git::Git,
        say: &'a mut dyn FnMut(&str),
    ) -> Context<'a> {
        Context {
            root,
            campaign: c,
            ledger: Ledger::load(root).unwrap(),
            clock,
            git,
            say,
        }
    }

    fn rules_of(findings: &[Finding]) -> Vec<(&str, &str)> {
        findings
            .iter()
            .map(|f| (f.code.as_str(), f.subject.as_str()))
            .collect()
    }

    #[test]
    fn r1_a_first_execution_before_the_freeze_is_flagged_and_a_reproduction_is_not_first() {
        let (dir, c) = project();
        let root = dir.path();
        let clock = FakeClock::at(T0 + 100);
        let mut say = |_: &str| {};
        cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("plan", true)
            .unwrap();
        clock.set(T0 + 110);
        cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("fix", true)
            .unwrap();
        executed(root, "train@seed=1", "k1", 50, Some(60));
        executed(root, "train@seed=2", "k2", 200, Some(210));
        // The same key again later (a reproduction) changes nothing.
        executed(root, "train@seed=2", "k2", 300, Some(310));
        let ledger = Ledger::load(root).unwrap();
        let findings = audit(root, &c, &ledger);
        // (`trials` is declared confirmatory and never recorded: R5 says so.)
        assert_eq!(
            rules_of(&findings),
            vec![("R1", "train@seed=1"), ("R5", "trials")]
        );
        assert_eq!(
            findings[0].message,
            format!(
                "confirmatory run `train@seed=1` executed at {}, before `plan` was frozen",
                t(T0 + 50)
            )
        );
    }

    #[test]
    fn r3_an_amendment_after_the_first_start_is_refused_and_flagged() {
        let (dir, c) = project();
        let root = dir.path();
        let clock = FakeClock::at(T0);
        let mut say = |_: &str| {};
        cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("plan", true)
            .unwrap();
        executed(root, "train@seed=2", "k", 10, None);
        clock.set(T0 + 20);
        let err = cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("fix", true)
            .unwrap_err();
        assert_eq!(
            err,
            Refusal::Problem(format!(
                "amendment `fix` comes too late: `train@seed=2` first started at {} (R3)\n  = hint: an amendment must be frozen before the first execution of any run it affects; declare new runs, or an invalidation",
                t(T0 + 10)
            ))
        );
        // A history forged past the refusal is still caught.
        let mut ledger = Ledger::load(root).unwrap();
        let (_, d) = c.decisions.freezable("fix").unwrap();
        let digest = crate::ledger::chain::decision_digest(
            Kind::Amend,
            "fix",
            &d.declaration,
            &BTreeMap::new(),
            None,
        );
        ledger
            .append(
                root,
                &clock,
                &NoGit,
                Kind::Amend,
                "fix",
                digest,
                BTreeMap::from([
                    ("declaration".to_owned(), d.declaration.clone()),
                    ("files".to_owned(), serde_json::json!({})),
                ]),
            )
            .unwrap();
        let findings = audit(root, &c, &ledger);
        assert!(
            rules_of(&findings).contains(&("R3", "train@seed=2")),
            "{findings:?}"
        );
        let drawer = drawer_of(root, &c, None, &|_, _| false);
        assert!(
            rules_of(&drawer.errors).contains(&("R7", "train@seed=2")),
            "never ended: {:?}",
            drawer.errors
        );
    }

    #[test]
    fn r5_a_confirmatory_artifact_needs_its_prereg_frozen_first() {
        let (dir, c) = project();
        let root = dir.path();
        let clock = FakeClock::at(T0);
        let mut say = |_: &str| {};
        let err = cx(root, &c, &clock, &NoGit, &mut say)
            .record("trials")
            .unwrap_err();
        assert!(matches!(err, Refusal::Problem(m) if m.contains("(R5)")));
        cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("plan", true)
            .unwrap();
        cx(root, &c, &clock, &NoGit, &mut say)
            .record("trials")
            .unwrap();
        let ledger = Ledger::load(root).unwrap();
        assert!(
            !rules_of(&audit(root, &c, &ledger))
                .iter()
                .any(|(r, _)| *r == "R5")
        );
    }

    #[test]
    fn r6_unseal_waits_for_blind_work_and_a_late_end_is_flagged() {
        let (dir, c) = project();
        let root = dir.path();
        let clock = FakeClock::at(T0);
        let mut say = |_: &str| {};
        cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("plan", true)
            .unwrap();
        // A tracked file cannot be sealed: it is not secret.
        let tracked = FakeGit {
            head: None,
            tracked: vec!["key.json".to_owned()],
        };
        let err = cx(root, &c, &clock, &tracked, &mut say)
            .seal("key")
            .unwrap_err();
        assert!(
            matches!(&err, Refusal::Problem(m) if m.starts_with("`key.json` is tracked by git")),
            "{err:?}"
        );
        cx(root, &c, &clock, &NoGit, &mut say).seal("key").unwrap();
        executed(root, "score", "k", 10, None);
        cx(root, &c, &clock, &NoGit, &mut say)
            .record("trials")
            .unwrap();
        let err = cx(root, &c, &clock, &NoGit, &mut say)
            .unseal("key")
            .unwrap_err();
        assert_eq!(
            err,
            Refusal::Problem(
                "cannot unseal `key`: what is blind to it has not finished: run `score` (running, or killed) (R6)".to_owned()
            )
        );
        executed(root, "score", "k", 20, Some(30));
        clock.set(T0 + 40);
        cx(root, &c, &clock, &NoGit, &mut say)
            .unseal("key")
            .unwrap();
        let ledger = Ledger::load(root).unwrap();
        assert!(!rules_of(&audit(root, &c, &ledger)).contains(&("R6", "score")));
        // An execution ending after the reveal is not blind.
        executed(root, "score", "k2", 50, Some(60));
        let findings = audit(root, &c, &ledger);
        assert!(
            rules_of(&findings).contains(&("R6", "score")),
            "{findings:?}"
        );
    }

    #[test]
    fn r7_the_file_drawer_and_the_planned_sample_size() {
        let (dir, c) = project();
        let root = dir.path();
        let clock = FakeClock::at(T0);
        let mut say = |_: &str| {};
        cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("plan", true)
            .unwrap();
        executed(root, "train@seed=1", "k", 10, Some(20));
        let ledger = Ledger::load(root).unwrap();
        let findings = audit(root, &c, &ledger);
        assert_eq!(rules_of(&findings), vec![("R5", "trials"), ("R7", "train")]);
        assert_eq!(
            findings[1].message,
            "`plan` plans 2 seeds of `train`; 1 succeeded (seed 1; not seed 2)"
        );
    }

    #[test]
    fn r7_a_failed_execution_is_disclosed_and_a_missing_end_is_an_error() {
        let (dir, c) = project();
        let root = dir.path();
        executed_as(root, "train@seed=1", "k", 10, Some(20), Outcome::Failed);
        executed(root, "train@seed=1", "k", 30, Some(40));
        let drawer = drawer_of(root, &c, None, &|_, _| false);
        assert_eq!(drawer.errors, vec![]);
        assert_eq!(drawer.disclosed.len(), 1);
        let d = &drawer.disclosed[0];
        assert_eq!(
            (d.stage.as_str(), d.outcome, d.exit_code),
            ("train@seed=1", Outcome::Failed, Some(1))
        );
        assert_eq!(
            d.line(),
            format!(
                "train@seed=1  execution train@seed=1-10 failed (exit code 1), started {}, ended {}",
                t(T0 + 10),
                t(T0 + 20)
            )
        );
        // A `started` with no `ended` is an error, unless it is the newest execution of a run
        // still in progress.
        executed(root, "train@seed=2", "k2", 50, None);
        let running = drawer_of(root, &c, None, &|s, e| {
            s == "train@seed=2" && e == "train@seed=2-50"
        });
        assert_eq!(running.errors, vec![]);
        let after = drawer_of(root, &c, None, &|_, _| false);
        assert_eq!(rules_of(&after.errors), vec![("R7", "train@seed=2")]);
        executed(root, "train@seed=2", "k2", 60, Some(70));
        let older = drawer_of(root, &c, None, &|_, _| true);
        assert_eq!(rules_of(&older.errors), vec![("R7", "train@seed=2")]);
    }

    #[test]
    fn r7_a_locked_stage_needs_its_successful_execution_on_record() {
        let (dir, c) = project();
        let root = dir.path();
        executed(root, "train@seed=1", "k", 10, Some(20));
        let entry = |key: &str| crate::store::lockfile::LockEntry {
            key: key.to_owned(),
            cmd: "true".to_owned(),
            params: serde_json::Value::Null,
            deps: BTreeMap::new(),
            splits: BTreeMap::new(),
            env: BTreeMap::new(),
            outs: BTreeMap::new(),
        };
        let mut lock = crate::store::lockfile::Lock::default();
        lock.stages.insert("train@seed=1".to_owned(), entry("k"));
        assert_eq!(
            drawer_of(root, &c, Some(&lock), &|_, _| false).errors,
            vec![]
        );
        lock.stages
            .insert("train@seed=1".to_owned(), entry("other"));
        lock.stages.insert("score".to_owned(), entry("k"));
        let drawer = drawer_of(root, &c, Some(&lock), &|_, _| false);
        assert_eq!(
            drawer
                .errors
                .iter()
                .map(|f| f.message.as_str())
                .collect::<Vec<_>>(),
            vec![
                "the lock records `score`, but its record `records/score.jsonl` is missing",
                "the lock records `train@seed=1` with key other, but no successful execution of that key is on record in `records/train@seed=1.jsonl`",
            ]
        );
    }

    #[test]
    fn statuses_are_the_weakest_of_own_and_inputs() {
        let (dir, c) = project();
        let root = dir.path();
        let none = effective(&c, &Ledger::load(root).unwrap());
        let id = |s: &str| c.stages.iter().position(|x| x.id == s).unwrap();
        assert_eq!(none.stages[id("train@seed=2")], Status::Confirmatory);
        let clock = FakeClock::at(T0);
        let mut say = |_: &str| {};
        cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("plan", true)
            .unwrap();
        cx(root, &c, &clock, &NoGit, &mut say)
            .freeze("fix", true)
            .unwrap();
        let after = effective(&c, &Ledger::load(root).unwrap());
        assert_eq!(after.stages[id("train@seed=2")], Status::Amended);
        assert_eq!(after.stages[id("train@seed=1")], Status::Confirmatory);
        assert_eq!(after.stages[id("score")], Status::Exploratory);
    }
}
