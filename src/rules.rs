//! Effective statuses (SPEC §4.2) and the rules R1–R7 (SPEC §4.3).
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
//! validation; R3, R5 and R6 again by `freeze`, `record` and `unseal` ([`crate::decide`]).
//! [`audit`] judges a whole history — the ledger with the execution records — as the release
//! verifier does, and reports every finding.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::Serialize;

use crate::campaign::{Campaign, FileState, StageKind};
use crate::diagnostic::Diagnostic;
use crate::ledger::{Kind, Ledger};
use crate::manifest::{DeclaredStatus, Status};
use crate::record::{Line, Outcome};

/// The effective status of every stage (by index) and artifact (by id).
#[derive(Debug, Clone, Default)]
pub struct Statuses {
    pub stages: Vec<Status>,
    pub artifacts: BTreeMap<String, Status>,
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
/// their own preregistration.
fn frozen_selections(c: &Campaign, ledger: &Ledger) -> (BTreeSet<usize>, BTreeSet<usize>) {
    let invalidated = c
        .decisions
        .invalidations
        .iter()
        .filter(|(id, _)| ledger.frozen(id).is_some())
        .flat_map(|(_, d)| d.selects.iter().copied())
        .collect();
    let amended = c
        .decisions
        .amendments
        .iter()
        .filter(|(id, _)| ledger.frozen(id).is_some())
        .flat_map(|(_, d)| {
            d.selects
                .iter()
                .copied()
                .filter(|&i| c.stages[i].prereg.is_some() && c.stages[i].prereg == d.prereg)
        })
        .collect();
    (invalidated, amended)
}

/// Effective statuses of every stage and artifact.
pub fn effective(c: &Campaign, ledger: &Ledger) -> Statuses {
    let (invalidated, amended) = frozen_selections(c, ledger);
    let produced: BTreeSet<String> = c
        .stages
        .iter()
        .flat_map(|s| s.outs.values().map(|p| crate::validator::normalize(p)))
        .collect();
    let artifacts: BTreeMap<String, Status> = c
        .decisions
        .artifacts
        .iter()
        .map(|(id, d)| {
            let declared = d.status.map_or(Status::Exploratory, Status::from);
            (id.clone(), declared)
        })
        .collect();
    let artifact_paths: BTreeMap<String, Status> = c
        .decisions
        .artifacts
        .iter()
        .filter_map(|(id, d)| {
            d.files
                .first()
                .map(|p| (crate::validator::normalize(p), artifacts[id]))
        })
        .collect();
    let frozen_files: BTreeSet<String> = c
        .decisions
        .preregs
        .iter()
        .filter(|(id, _)| ledger.frozen(id).is_some())
        .flat_map(|(_, d)| d.files.iter().map(|f| crate::validator::normalize(f)))
        .collect();
    let inputs = c.inputs_of();
    let mut st = vec![Status::Confirmatory; c.stages.len()];
    for &i in &c.order {
        let s = &c.stages[i];
        let own = if invalidated.contains(&i) {
            Status::Invalidated
        } else if s.kind == StageKind::Run {
            match s.status {
                Some(DeclaredStatus::Confirmatory) if amended.contains(&i) => Status::Amended,
                Some(d) => d.into(),
                None => Status::Exploratory,
            }
        } else {
            Status::Confirmatory
        };
        let mut eff = own;
        for &j in &inputs[i] {
            eff = eff.max(st[j]);
        }
        for dep in &s.deps {
            // A table's own template is how it is drawn, not what it reports.
            if s.kind == StageKind::Table && s.detail.as_deref() == Some(dep.as_str()) {
                continue;
            }
            let dep = crate::validator::normalize(dep);
            if produced.contains(&dep) || frozen_files.contains(&dep) {
                continue;
            }
            eff = eff.max(
                artifact_paths
                    .get(&dep)
                    .copied()
                    .unwrap_or(Status::Exploratory),
            );
        }
        st[i] = eff;
    }
    Statuses {
        stages: st,
        artifacts,
    }
}

/// R1 and R3 before `dossier run` starts anything: the problems with running `targets`.
pub fn preflight(c: &Campaign, ledger: &Ledger, targets: &[usize]) -> Vec<String> {
    let mut problems = Vec::new();
    for &i in targets {
        let s = &c.stages[i];
        if s.kind != StageKind::Run || s.status != Some(DeclaredStatus::Confirmatory) {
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

/// The sha256 of a committed file now (`None`: missing or unreadable).
pub fn file_sha256(root: &Path, rel: &str) -> Option<String> {
    std::fs::read(root.join(rel))
        .ok()
        .map(|b| crate::canonical::sha256_hex(&b))
}

/// R2 at validation: a frozen declaration and its files are never edited. Records the ledger
/// and the frozen files as consulted, so a cached plan is re-checked when either changes.
pub fn check_frozen(root: &Path, c: &mut Campaign, ledger: &Ledger) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let ledger_state = match std::fs::read(root.join(crate::ledger::LEDGER_FILE)) {
        Ok(b) => FileState::Content(blake3::hash(&b).to_hex().to_string()),
        Err(_) => FileState::Missing,
    };
    c.consulted
        .insert(crate::ledger::LEDGER_FILE.to_owned(), ledger_state);
    if let Err(e) = ledger.verify() {
        diags.push(
            Diagnostic::new(e.to_string())
                .with_hint("the ledger is append-only: restore it from version control"),
        );
        return diags;
    }
    let sections = [
        ("preregistration", &c.decisions.preregs),
        ("amendment", &c.decisions.amendments),
        ("invalidation", &c.decisions.invalidations),
    ];
    let mut consulted = Vec::new();
    for (what, decls) in sections {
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
            for (path, sha) in entry.files() {
                let now = file_sha256(root, &path);
                let state = match std::fs::read(root.join(&path)) {
                    Ok(b) => FileState::Content(blake3::hash(&b).to_hex().to_string()),
                    Err(_) => FileState::Missing,
                };
                consulted.push((path.clone(), state));
                if now.as_deref() != Some(sha.as_str()) {
                    let how = if now.is_none() {
                        "is missing"
                    } else {
                        "changed since"
                    };
                    diags.push(
                        Diagnostic::at(
                            format!(
                                "{what} `{id}` was frozen at {} (ledger entry {}); `{path}` {how} (R2)",
                                entry.at, entry.seq
                            ),
                            d.file,
                            d.loc,
                        )
                        .with_note(format!("frozen sha256 {sha}"))
                        .with_hint("a frozen document is never edited: restore it (e.g. `git checkout`), and declare the change as an amendment"),
                    );
                }
            }
        }
    }
    c.consulted.extend(consulted);
    diags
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
        let sealed = crate::validator::normalize(sealed);
        let mut seen = BTreeSet::from([i]);
        let mut stack = vec![i];
        while let Some(j) = stack.pop() {
            let reads = c.stages[j].deps.iter().any(|d| {
                let d = crate::validator::normalize(d);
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
    pub key: String,
    pub start: String,
    pub end: Option<String>,
    pub outcome: Option<Outcome>,
}

/// The executions of `stage` in `records/`, in order (a `started` without `ended` was killed or
/// is running).
pub fn executions(root: &Path, stage: &str) -> Vec<Execution> {
    executions_of(crate::record::read(root, stage).unwrap_or_default())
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
                    key: s.key,
                    start: s.start,
                    end: None,
                    outcome: None,
                });
            }
            Line::Ended(e) => match open.remove(&e.execution) {
                Some(k) => {
                    out[k].end = Some(e.end);
                    out[k].outcome = Some(e.outcome);
                }
                None => out.push(Execution {
                    key: e.key,
                    start: e.start,
                    end: Some(e.end),
                    outcome: Some(e.outcome),
                }),
            },
        }
    }
    out
}

fn time(s: &str) -> Option<std::time::SystemTime> {
    humantime::parse_rfc3339(s).ok()
}

/// One finding of [`audit`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Finding {
    pub rule: &'static str,
    pub subject: String,
    pub message: String,
}

/// Judges a whole history — ledger and execution records — against R1, R3, R5, R6 and R7, as
/// the release verifier does. Each rule judges the first execution of each (stage, key).
pub fn audit(root: &Path, c: &Campaign, ledger: &Ledger) -> Vec<Finding> {
    audit_records(c, ledger, &|stage| {
        crate::record::read(root, stage).unwrap_or_default()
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
    let mut find = |rule: &'static str, subject: &str, message: String| {
        findings.push(Finding {
            rule,
            subject: subject.to_owned(),
            message,
        })
    };
    if let Err(e) = ledger.verify() {
        find("ledger", crate::ledger::LEDGER_FILE, e.to_string());
    }
    let frozen_at = |id: &str| ledger.frozen(id).and_then(|e| e.at_time());
    let mut executed: BTreeMap<&str, usize> = BTreeMap::new();
    for s in &c.stages {
        if s.kind != StageKind::Run {
            continue;
        }
        let runs = executions_of(records(&s.id));
        let mut firsts: BTreeMap<&str, &Execution> = BTreeMap::new();
        for x in &runs {
            firsts.entry(x.key.as_str()).or_insert(x);
        }
        if runs.iter().any(|x| x.outcome == Some(Outcome::Succeeded)) {
            *executed.entry(&s.decl).or_default() += 1;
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
            for (aid, a) in &c.decisions.amendments {
                if !a.selects.contains(&i) {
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
        // R7: the file drawer — executions without a result.
        for x in &runs {
            let what = match x.outcome {
                Some(Outcome::Succeeded) => continue,
                Some(Outcome::Failed) => "failed",
                Some(Outcome::MissingOutput) => "left a declared output missing",
                Some(Outcome::Killed) => "was killed",
                None => "was killed or never ended",
            };
            find(
                "R7",
                &s.id,
                format!(
                    "execution of `{}` started at {} {what}: it stays in the record",
                    s.id, x.start
                ),
            );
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
    // R7: declared sample sizes against runs executed.
    for (pid, p) in &c.decisions.preregs {
        let Some(serde_json::Value::Object(plan)) = p.declaration.get("plan") else {
            continue;
        };
        for (decl, want) in plan {
            let Some(want) = declared_count(want) else {
                continue;
            };
            if !c.stages.iter().any(|s| &s.decl == decl) {
                continue;
            }
            let got = executed.get(decl.as_str()).copied().unwrap_or(0);
            if got != want {
                find(
                    "R7",
                    decl,
                    format!("`{pid}` plans {want} executions of `{decl}`; {got} succeeded"),
                );
            }
        }
    }
    findings
}

/// A planned sample size: a number, or a one-key mapping such as `{seeds: 19}`.
fn declared_count(v: &serde_json::Value) -> Option<usize> {
    match v {
        serde_json::Value::Number(n) => n.as_u64().map(|n| n as usize),
        serde_json::Value::Object(m) if m.len() == 1 => m
            .values()
            .next()
            .and_then(|n| n.as_u64())
            .map(|n| n as usize),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    //! Every rule judged over a history written with a fake clock and a fake git.
    use super::*;
    use crate::clock::{FakeClock, rfc3339};
    use crate::decide::{Context, Refusal};
    use crate::git::{FakeGit, NoGit};
    use crate::record::{Byproducts, Ended, Started};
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
        let mut loaded = crate::loader::load(root);
        assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
        let (c, diags) =
            crate::validator::validate(loaded.project.as_ref().unwrap(), &mut loaded.sources);
        assert!(diags.is_empty(), "{diags:?}");
        (dir, c.unwrap())
    }

    fn t(secs: u64) -> String {
        rfc3339(SystemTime::UNIX_EPOCH + Duration::from_secs(secs))
    }

    /// An execution of `stage` from `start` to `end` (seconds after T0); `None`: killed.
    fn executed(root: &Path, stage: &str, key: &str, start: u64, end: Option<u64>) {
        let execution = format!("{stage}-{start}");
        crate::record::append(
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
        crate::record::append(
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
                outcome: Outcome::Succeeded,
                exit_code: Some(0),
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
        git: &'a dyn crate::git::Git,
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
            .map(|f| (f.rule, f.subject.as_str()))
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
        assert_eq!(rules_of(&findings), vec![("R1", "train@seed=1")]);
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
        let digest =
            crate::ledger::decision_digest(Kind::Amend, "fix", &d.declaration, &BTreeMap::new());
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
        assert!(
            rules_of(&findings).contains(&("R7", "train@seed=2")),
            "killed: {findings:?}"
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
        assert_eq!(rules_of(&findings), vec![("R7", "train")]);
        assert_eq!(
            findings[0].message,
            "`plan` plans 2 executions of `train`; 1 succeeded"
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
