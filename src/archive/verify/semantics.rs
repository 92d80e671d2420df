//! Stage 3, the semantic checks of an archive the streaming read accepted: the ledger (chain,
//! `--expect-head`, `--anchor`), frozen documents and declarations, seals, recorded artifacts,
//! built-in templates, the archived project re-validated from memory, rules R1–R7 over the
//! archived records, the lock against the archived files and records, every locked stage's
//! key recomputed ([`key_checks`]), split lists, sidecars, tables re-rendered, placeholders
//! and the checklist; and, with `--recompute`, stage 4 ([`super::recompute()`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;

use sha2::{Digest as _, Sha256};

use super::super::bagit::{self, Sums};
use super::super::checklist;
use super::super::layout;
use super::read::fetch_needed;
use super::{Archived, Finding, ItemReport, Options, Reopen, Report, recompute};
use crate::base::tree::Tree;
use crate::ledger::chain::{Kind as LedgerKind, Ledger};
use crate::project::campaign::{Campaign, StageKind};
use crate::render::latex::PLACEHOLDER;
use crate::store::lockfile::Lock;

/// Lock outputs against the files: every output present with the recorded sha256 and size.
/// `sums`: project-relative path → sums.
pub(crate) fn lock_mismatches(lock: &Lock, sums: &BTreeMap<String, Sums>) -> Vec<Finding> {
    let mut out = Vec::new();
    for (stage, entry) in &lock.stages {
        for (name, o) in &entry.outs {
            let path = crate::project::validator::normalize(&o.path);
            let subject = format!("data/{path}");
            let got = if o.dir {
                dir_digest(sums, &path)
            } else {
                sums.get(&path).map(|s| (s.sha256.clone(), s.size))
            };
            let Some((sha, size)) = got else {
                out.push(Finding::new(
                    "missing-artifact",
                    &subject,
                    format!("output `{name}` of `{stage}` is recorded in the lock but `{path}` is not archived"),
                ));
                continue;
            };
            let differs = o.sha256.as_deref().is_some_and(|want| want != sha) || o.size != size;
            if differs {
                out.push(Finding::new(
                    "lock-mismatch",
                    &subject,
                    format!(
                        "`{path}` is not the output `{name}` of `{stage}` that the lock records"
                    ),
                ));
            }
        }
    }
    out
}

/// sha256 of a directory's `[path, sha256]` listing, and its size, from the files under it.
fn dir_digest(sums: &BTreeMap<String, Sums>, dir: &str) -> Option<(String, u64)> {
    let prefix = format!("{dir}/");
    let pairs: Vec<(String, String)> = sums
        .range(prefix.clone()..)
        .take_while(|(p, _)| p.starts_with(&prefix))
        .map(|(p, s)| (p[prefix.len()..].to_owned(), s.sha256.clone()))
        .collect();
    if pairs.is_empty() {
        return None;
    }
    let size = sums
        .range(prefix.clone()..)
        .take_while(|(p, _)| p.starts_with(&prefix))
        .map(|(_, s)| s.size)
        .sum();
    let listing = crate::store::hashing::listing(&pairs);
    Some((hex::encode(Sha256::digest(&listing)), size))
}

/// Every frozen document's digest against the files. A path that an amendment committed again
/// (a new version under its `files:`) is checked against the last version committed of it for
/// that preregistration.
pub(crate) fn frozen_mismatches(ledger: &Ledger, sums: &BTreeMap<String, Sums>) -> Vec<Finding> {
    let mut out = Vec::new();
    // (preregistration or decision, path) → the last entry committing it and its sha256.
    let mut last: BTreeMap<(String, String), (&crate::ledger::chain::Entry, String)> =
        BTreeMap::new();
    for e in &ledger.entries {
        let family = match e.kind {
            LedgerKind::Freeze | LedgerKind::Invalidate => e.id.clone(),
            LedgerKind::Amend => e
                .body
                .get("declaration")
                .and_then(|d| d.get("amends"))
                .and_then(|a| a.as_str())
                .unwrap_or(&e.id)
                .to_owned(),
            _ => continue,
        };
        for (path, sha) in e.files() {
            last.insert((family.clone(), path), (e, sha));
        }
    }
    for ((_, path), (e, sha)) in last {
        let subject = format!("data/{path}");
        match sums.get(&crate::project::validator::normalize(&path)) {
            None => out.push(Finding::new(
                "frozen-missing",
                &subject,
                format!(
                    "frozen by `{}` (ledger entry {}) but not archived",
                    e.id, e.seq
                ),
            )),
            Some(s) if s.sha256 != sha => out.push(Finding::new(
                "frozen-edited",
                &subject,
                format!(
                    "`{path}` differs from what `{}` froze (ledger entry {}, sha256 {sha})",
                    e.id, e.seq
                ),
            )),
            Some(_) => {}
        }
    }
    out
}

/// The archived records and lock against the ledger's checkpoints
/// ([`crate::ledger::checkpoint`]): a covered prefix that changed, a records file or bytes no
/// checkpoint covers, a lock other than the last checkpoint's. `pack` checkpoints what it
/// archives, so in a release everything is covered.
fn checkpoint_checks(ledger: &Ledger, a: &Archived, report: &mut Report) -> Vec<Finding> {
    use crate::ledger::checkpoint::{Committed, Sum, is_records_file};
    let committed = Committed::of(ledger);
    let Some((last, lock)) = &committed.last else {
        if a.files.keys().any(|p| p.starts_with("data/records/")) {
            report.warnings.push(
                "no checkpoint in the ledger binds the execution records: an execution deleted from them, or added, with the bag's manifests recomputed, would not be found".to_owned(),
            );
        }
        return Vec::new();
    };
    let read = |rel: &str| {
        a.payload(rel)
            .and_then(|f| f.bytes.as_ref().map(|b| b.to_vec()))
    };
    let mut out: Vec<Finding> = committed
        .differences(&read)
        .into_iter()
        .map(|d| {
            Finding::new(
                "checkpoint-records",
                format!("data/{}", d.path),
                format!(
                    "differs from what checkpoint ledger entry {} committed to: {}",
                    d.seq, d.why
                ),
            )
        })
        .collect();
    let archived: Vec<&str> = a
        .files
        .keys()
        .filter_map(|p| p.strip_prefix("data/"))
        .filter(|p| is_records_file(p))
        .collect();
    for rel in &archived {
        let size = a.payload(rel).map_or(0, |f| f.sums.size);
        let why = match committed.last_covering(rel) {
            None => Some("no checkpoint covers it".to_owned()),
            Some((seq, sum)) if size > sum.size => Some(format!(
                "its last {} bytes are covered by no checkpoint (ledger entry {seq} covered its first {})",
                size - sum.size,
                sum.size
            )),
            Some(_) => None,
        };
        if let Some(why) = why {
            out.push(Finding::new(
                "checkpoint-records",
                format!("data/{rel}"),
                format!(
                    "{why}; `pack` checkpoints the records it archives, so they were changed after"
                ),
            ));
        }
    }
    report.checked.checkpointed_records = archived.len();
    let now = read(crate::store::lockfile::LOCK_FILE).map(|b| Sum::of(&b));
    if now != *lock {
        out.push(Finding::new(
            "checkpoint-lock",
            format!("data/{}", crate::store::lockfile::LOCK_FILE),
            format!(
                "differs from the lock the last checkpoint (ledger entry {last}) committed to (sha256 {}); `pack` checkpoints the lock it archives",
                lock.as_ref().map_or("none", |l| l.sha256.as_str())
            ),
        ));
    }
    out
}

/// Recorded external artifacts against the files.
pub(crate) fn artifact_mismatches(ledger: &Ledger, sums: &BTreeMap<String, Sums>) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut latest: BTreeMap<&str, &crate::ledger::chain::Entry> = BTreeMap::new();
    for e in ledger
        .entries
        .iter()
        .filter(|e| e.kind == LedgerKind::Record)
    {
        latest.insert(&e.id, e);
    }
    for (id, e) in latest {
        let Some(path) = e.body.get("path").and_then(|p| p.as_str()) else {
            continue;
        };
        let path = crate::project::validator::normalize(path);
        let subject = format!("data/{path}");
        let got = sums
            .get(&path)
            .map(|s| s.sha256.clone())
            .or_else(|| dir_digest(sums, &path).map(|(s, _)| s));
        match got {
            None => out.push(Finding::new(
                "missing-artifact",
                &subject,
                format!("artifact `{id}` is recorded in the ledger (entry {}) but not archived", e.seq),
            )),
            Some(sha) if sha != e.content_digest() => out.push(Finding::new(
                "artifact-mismatch",
                &subject,
                format!("`{path}` is not the content artifact `{id}` was recorded with (ledger entry {})", e.seq),
            )),
            Some(_) => {}
        }
    }
    out
}

/// The archived project's files, for the loader and validator to read from memory.
fn memory_files(a: &Archived) -> crate::project::loader::Files {
    let map: BTreeMap<String, Option<Arc<Vec<u8>>>> = a
        .files
        .iter()
        .filter_map(|(p, f)| {
            p.strip_prefix("data/")
                .map(|r| (r.to_owned(), f.bytes.clone()))
        })
        .collect();
    crate::project::loader::Files::Memory(Arc::new(map))
}

/// Loads and validates the archived project from memory.
pub fn campaign(a: &Archived) -> Result<Campaign, Vec<Finding>> {
    load(a).campaign
}

/// The archived project and, when it validates, its campaign (the HTML report reads both).
pub fn loaded(a: &Archived) -> (Option<crate::project::loader::Project>, Option<Campaign>) {
    let p = load(a);
    (p.project, p.campaign.ok())
}

/// The archived project, loaded from memory once for every check that reads it.
struct ArchivedProject {
    /// `dossier.yaml` and the manifests, when they load.
    project: Option<crate::project::loader::Project>,
    /// What positions in the archived manifests point into.
    sources: crate::base::source::SourceMap,
    /// The validated campaign, or why it does not validate.
    campaign: Result<Campaign, Vec<Finding>>,
}

impl ArchivedProject {
    /// The `markers:` of the archived `dossier.yaml` (the defaults when it has none).
    fn markers(&self) -> BTreeMap<crate::project::manifest::Status, String> {
        self.project
            .as_ref()
            .map(|p| p.config.markers.clone())
            .unwrap_or_default()
    }
}

/// `data/FILE:LINE:COL` of where diagnostic `d` points in the archived manifests.
fn located(
    d: &crate::base::diagnostic::Diagnostic,
    sources: &crate::base::source::SourceMap,
) -> Option<String> {
    d.render(sources)
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("--> "))
        .map(|s| format!("data/{s}"))
}

fn load(a: &Archived) -> ArchivedProject {
    let root = Path::new(&a.top).join("data");
    let mut loaded = crate::project::loader::load_memory(&root, memory_files(a));
    let mut diags = std::mem::take(&mut loaded.diagnostics);
    let campaign = match &loaded.project {
        Some(p) if diags.is_empty() => {
            let (c, more) = crate::project::validator::validate(p, &mut loaded.sources);
            diags.extend(more);
            c
        }
        _ => None,
    };
    let campaign = match campaign {
        Some(c) if diags.is_empty() => Ok(c),
        _ => Err(diags
            .iter()
            .map(|d| {
                let subject = located(d, &loaded.sources)
                    .unwrap_or_else(|| format!("data/{}", crate::project::loader::ROOT_FILE));
                Finding::new(
                    "invalid-project",
                    &subject,
                    d.render(&loaded.sources).trim_end(),
                )
            })
            .collect()),
    };
    ArchivedProject {
        project: loaded.project,
        sources: loaded.sources,
        campaign,
    }
}

/// Stage 3 (and 4): the semantic checks.
pub(super) fn semantics(
    a: &mut Archived,
    opts: &Options,
    reopen: Option<Reopen<'_>>,
    report: &mut Report,
) {
    let sums = a.payload_sums();
    let mut out = Vec::new();
    let ledger = match a.text(crate::ledger::chain::LEDGER_FILE) {
        Ok(Some(t)) => Ledger::parse(&t),
        Ok(None) => {
            report.warnings.push(format!(
                "the archive has no `{}`: nothing was frozen, recorded or sealed",
                crate::ledger::chain::LEDGER_FILE
            ));
            Ledger::default()
        }
        Err(f) => {
            out.push(f);
            Ledger::default()
        }
    };
    let ledger_subject = format!("data/{}", crate::ledger::chain::LEDGER_FILE);
    if let Err(e) = ledger.verify() {
        out.push(Finding::new("ledger-chain", &ledger_subject, e.to_string()));
    }
    let head = ledger.head();
    if let Some(want) = &opts.expect_head
        && !want.eq_ignore_ascii_case(&head)
    {
        out.push(Finding::new(
            "head-mismatch",
            &ledger_subject,
            format!("the ledger head is {head}, not the expected {want}"),
        ));
    }
    let hashes: BTreeSet<String> = ledger.entries.iter().map(|e| e.hash()).collect();
    for anchor in &opts.anchors {
        if !hashes.contains(&anchor.to_ascii_lowercase()) {
            out.push(Finding::new(
                "anchor-missing",
                &ledger_subject,
                format!(
                    "no entry of the ledger hashes to the published anchor {anchor}: the history up to it was rewritten, or it belongs to another ledger"
                ),
            ));
        }
    }
    // What the author told pack to let through, said in the release.
    if let Some(flags) = a.bag_info_field(bagit::ALLOWED) {
        report.warnings.push(format!(
            "the release was packed with `{flags}`: its author let through what `dossier pack` refuses (stale stages, findings or placeholders)"
        ));
    }
    // The head bag-info states is the ledger's (a bag re-made around another ledger is not).
    if let Some(stated) = a.bag_info_field("Dossier-Ledger-Head")
        && stated.trim() != head
    {
        out.push(Finding::new(
            "bag-info-mismatch",
            bagit::BAG_INFO,
            format!("states ledger head {stated}, but the archived ledger's head is {head}"),
        ));
    }
    // The bag is named for the release it holds: bag-info's External-Identifier, the top
    // directory and the archived project's `NAME-VERSION` are one name.
    if let Some(id) = a.bag_info_field("External-Identifier")
        && id.trim() != a.top
    {
        out.push(Finding::new(
            "bag-info-mismatch",
            bagit::BAG_INFO,
            format!(
                "states External-Identifier {}, but the bag's directory is `{}/`",
                id.trim(),
                a.top
            ),
        ));
    }
    let archived = load(a);
    if let Some(project) = &archived.project {
        let base = layout::base_name(project);
        if base != a.top {
            out.push(Finding::new(
                "bag-info-mismatch",
                format!("data/{}", crate::project::loader::ROOT_FILE),
                format!(
                    "the archived project is `{base}`, but the bag's directory is `{}/`",
                    a.top
                ),
            ));
        }
    }
    report.checked.expect_head = opts.expect_head.is_some();
    report.checked.anchors = opts.anchors.len();
    report.ledger_head = Some(head.clone());
    out.extend(frozen_mismatches(&ledger, &sums));
    out.extend(artifact_mismatches(&ledger, &sums));
    out.extend(checkpoint_checks(&ledger, a, report));
    report.attestations = crate::ledger::attest::check(
        &ledger,
        &crate::ledger::attest::Trusted {
            allowed_signers: opts.allowed_signers.as_ref(),
            tsa_ca: opts.tsa_ca.as_deref(),
            now: opts.now,
        },
    );
    {
        let mut fixed = report.attestations.fixed_until();
        let mut raise = |seq: u64| fixed = Some(fixed.map_or(seq, |f| f.max(seq)));
        if let Some(want) = &opts.expect_head
            && want.eq_ignore_ascii_case(&head)
        {
            raise(ledger.entries.len() as u64);
        }
        for anchor in &opts.anchors {
            if let Some(e) = ledger
                .entries
                .iter()
                .find(|e| e.hash().eq_ignore_ascii_case(anchor))
            {
                raise(e.seq);
            }
        }
        report.fixed_until = fixed;
        report.ledger_entries = Some(ledger.entries.len() as u64);
    }
    for (entry, why) in report.attestations.problems() {
        out.push(Finding::new(
            "attestation",
            &ledger_subject,
            format!("entry {entry}: {why}"),
        ));
    }
    let mut lock = None;
    match a.text(crate::store::lockfile::LOCK_FILE) {
        Ok(Some(t)) => match serde_json::from_str::<Lock>(&t) {
            Ok(l) => {
                out.extend(lock_mismatches(&l, &sums));
                lock = Some(l);
            }
            Err(e) => out.push(Finding::new(
                "bad-lock",
                format!("data/{}", crate::store::lockfile::LOCK_FILE),
                format!("not a lock file: {e}"),
            )),
        },
        Ok(None) => {}
        Err(f) => out.push(f),
    }
    let markers = archived.markers();
    let campaign = match archived.campaign {
        Ok(c) => Some(c),
        Err(f) => {
            out.extend(f);
            None
        }
    };
    let config = archived.project.as_ref().map(|p| &p.config);
    if let Some(c) = &campaign {
        let statuses = crate::ledger::rules::effective(c, &ledger);
        out.extend(decision_checks(c, &ledger, a, &archived.sources));
        out.extend(rule_checks(c, &ledger, a));
        if lock.is_none() && a.files.keys().any(|p| p.starts_with("data/records/")) {
            out.push(Finding::new(
                "missing-file",
                format!("data/{}", crate::store::lockfile::LOCK_FILE),
                "the release has records of executions but no lock: nothing ties its outputs to them",
            ));
        }
        out.extend(result_input_checks(c, a));
        report.after_freeze = crate::ledger::rules::after_freeze(c, &ledger, &|id| {
            a.payload(&record_rel(id)).map(|_| stage_records(a, id))
        });
        {
            let empty = Lock::default();
            let keys = key_checks(
                c,
                lock.as_ref().unwrap_or(&empty),
                &ledger,
                a,
                &Judged {
                    statuses: &statuses,
                    markers: &markers,
                    env: config.map(|c| c.env.as_slice()).unwrap_or_default(),
                },
            );
            report.checked.stage_keys = keys.checked;
            out.extend(keys.findings);
            // A declared stage the lock records no success of has no outputs in the release:
            // what it would show is missing, whatever else verifies.
            let locked = lock.as_ref().unwrap_or(&empty);
            for s in c
                .stages
                .iter()
                .filter(|s| !locked.stages.contains_key(&s.id))
            {
                out.push(Finding::new(
                    "stale-stage",
                    format!("data/{}", crate::store::lockfile::LOCK_FILE),
                    format!(
                        "`{}` is declared, but the lock records no success of it: the release holds none of its outputs",
                        s.id
                    ),
                ));
            }
            report.warnings.extend(keys.warnings);
        }
        let drawer = drawer_checks(c, lock.as_ref(), a);
        out.extend(drawer.errors);
        report.disclosed = drawer.disclosed;
        out.extend(disclosure_count(a, report.disclosed.len()));
        out.extend(table_checks(c, a));
        out.extend(super::typed::checks(c, a, &statuses, &mut report.checked));
        out.extend(split_checks(c, a));
        report.checked.split_lists = c.splits.len();
        let rendered = |kind| {
            c.stages
                .iter()
                .filter(|s| s.kind() == kind)
                .filter(|s| s.outs.get("tex").is_some_and(|t| a.payload(t).is_some()))
                .count()
        };
        report.checked.tables = rendered(StageKind::Table);
        report.checked.figures = rendered(StageKind::Figure);
        if opts.recompute {
            report.checked.audits = c
                .stages
                .iter()
                .filter(|s| s.kind() == StageKind::Audit)
                .count();
            out.extend(fetch_needed(c, a, opts, reopen));
            out.extend(recompute(c, a, &ledger, &statuses, &markers));
        } else {
            out.extend(rerender_checks(c, a, &ledger, &statuses, &markers));
        }
    } else if opts.recompute {
        out.push(Finding::new(
            "recompute-unavailable",
            format!("data/{}", crate::project::loader::ROOT_FILE),
            "the archived project does not validate, so nothing can be recomputed",
        ));
    }
    // Placeholders in any archived table, whether or not the project validates.
    for (path, f) in &a.files {
        if path.starts_with("data/")
            && path.ends_with(".tex")
            && let Some(b) = &f.bytes
        {
            let n = String::from_utf8_lossy(b).matches(PLACEHOLDER).count();
            if n > 0 {
                out.push(Finding::new(
                    "placeholder",
                    path,
                    format!("{n} placeholder{} where a value is missing", plural(n)),
                ));
            }
        }
    }
    match a.text(checklist::CHECKLIST) {
        Ok(Some(t)) => match checklist::parse(&t) {
            Ok(list) => {
                // What `every:` expects is computed only when some item asks (it judges statuses).
                let counts = list.items.iter().any(|i| !i.every.is_empty());
                let present = present(a, &ledger, campaign.as_ref(), lock.as_ref(), counts);
                let verdicts = checklist::evaluate(&list, &present);
                for v in &verdicts {
                    if !v.satisfied() {
                        out.push(Finding::new(
                            "checklist-unsatisfied",
                            format!("data/{}#{}", checklist::CHECKLIST, v.id),
                            format!("item `{}` is not satisfied: {}", v.id, v.why()),
                        ));
                    }
                }
                report.checklist = Some(
                    verdicts
                        .into_iter()
                        .map(|v| ItemReport {
                            satisfied: v.satisfied(),
                            out_of_bounds: v.out_of_bounds(),
                            id: v.id,
                            text: v.text,
                            missing: v.missing,
                            evidence: v.evidence,
                            every: v.every,
                            count: v.count,
                            min: v.min,
                            max: v.max,
                        })
                        .collect(),
                );
            }
            Err(e) => out.push(Finding::new(
                "bad-checklist",
                format!("data/{}", checklist::CHECKLIST),
                e,
            )),
        },
        Ok(None) => report.warnings.push(format!(
            "the archive has no `{}`: it declares no reproducibility statement to check",
            checklist::CHECKLIST
        )),
        Err(f) => out.push(f),
    }
    report.findings.extend(out);
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// R2 over the archive (frozen declarations unchanged), R6's static half, and sealed files.
fn decision_checks(
    c: &Campaign,
    ledger: &Ledger,
    a: &Archived,
    sources: &crate::base::source::SourceMap,
) -> Vec<Finding> {
    let mut out = Vec::new();
    let d = &c.decisions;
    for (what, section) in d.frozen_sections() {
        for (id, decision) in section {
            if let Some(e) = ledger.frozen(id)
                && e.body.get("declaration") != Some(&decision.declaration)
            {
                out.push(Finding::new(
                    "frozen-edited",
                    format!("{what} `{id}`"),
                    format!(
                        "the archived declaration of {what} `{id}` differs from what ledger entry {} froze (R2)",
                        e.seq
                    ),
                ));
            }
        }
    }
    let governed = crate::ledger::frozen::governed(c, ledger, None);
    // Named where the archived manifests declare it, as `validate` names it.
    for diag in crate::ledger::rules::check_committed(c, ledger, &governed, &|_| false) {
        let subject = located(&diag, sources).unwrap_or_else(|| "declaration".to_owned());
        out.push(Finding::new("frozen-edited", &subject, diag.message));
    }
    for diag in crate::ledger::rules::check_blind(c) {
        out.push(Finding::new("rule-R6", "blind run", diag.message));
    }
    out.extend(seal_checks(ledger, a));
    out.extend(template_checks(a));
    for (id, s) in &d.seals {
        if ledger.find(LedgerKind::Unseal, id).is_some() {
            continue;
        }
        if let Some(path) = s.files.first() {
            let path = crate::project::validator::normalize(path);
            let prefix = format!("data/{path}/");
            let leaked =
                a.payload(&path).is_some() || a.files.keys().any(|p| p.starts_with(&prefix));
            if leaked {
                out.push(Finding::new(
                    "sealed-file",
                    format!("data/{path}"),
                    format!("still sealed by `{id}` but archived"),
                ));
            }
        }
    }
    out
}

/// Every archived built-in template against this dossier's own copy of it: a table is only as
/// trustworthy as the template that drew it, and re-rendering with a forged copy would "match".
fn template_checks(a: &Archived) -> Vec<Finding> {
    let prefix = format!("data/{}", crate::project::builtins::archived_path(""));
    let prefix = prefix.trim_end_matches(".tex.j2");
    let mut out = Vec::new();
    for (path, f) in &a.files {
        let Some(name) = path
            .strip_prefix(prefix)
            .and_then(|n| n.strip_suffix(".tex.j2"))
        else {
            continue;
        };
        let version = env!("CARGO_PKG_VERSION");
        match (crate::project::builtins::builtin(name), f.bytes.as_deref()) {
            (None, _) => out.push(Finding::new(
                "template-mismatch",
                path,
                format!("dossier {version} has no built-in template `{name}`: verify with the dossier version that packed the release"),
            )),
            (Some(own), Some(bytes)) if own.as_bytes() == bytes => {}
            (Some(_), _) => out.push(Finding::new(
                "template-mismatch",
                path,
                format!("differs from built-in template `{name}` of dossier {version}: the tables it drew cannot be trusted (or the release was packed by another dossier version)"),
            )),
        }
    }
    out
}

/// Every unsealed file against its seal: `sha256("dossier-seal-v1\0" ‖ nonce ‖ bytes)` with the
/// published nonce must be the commitment the seal entry holds (a directory commits to its
/// canonical `[path, sha256]` listing). A replaced or missing file is a finding, and so is one
/// too large to hold for checking.
fn seal_checks(ledger: &Ledger, a: &Archived) -> Vec<Finding> {
    let mut out = Vec::new();
    for unseal in ledger
        .entries
        .iter()
        .filter(|e| e.kind == LedgerKind::Unseal)
    {
        let id = &unseal.id;
        let Some(seal) = ledger
            .entries
            .iter()
            .find(|e| e.kind == LedgerKind::Seal && &e.id == id)
        else {
            continue; // the chain's own check names an unseal without a seal
        };
        let path = seal.body.get("path").and_then(|p| p.as_str()).unwrap_or("");
        let path = crate::project::validator::normalize(path);
        let subject = format!("data/{path}");
        let nonce = unseal
            .body
            .get("nonce")
            .and_then(|n| n.as_str())
            .and_then(crate::ledger::decide::decode_hex);
        let Some(nonce) = nonce else {
            out.push(Finding::new(
                "seal-mismatch",
                &subject,
                format!(
                    "the nonce `{id}` published (ledger entry {}) is not 32 bytes of hex",
                    unseal.seq
                ),
            ));
            continue;
        };
        let bytes: Option<Vec<u8>> = match a.payload(&path) {
            Some(f) => {
                match &f.bytes {
                    Some(b) => Some(b.to_vec()),
                    None => {
                        out.push(Finding::new(
                        "seal-unchecked",
                        &subject,
                        format!("unsealed by `{id}` but too large to hold for checking its commitment"),
                    ));
                        continue;
                    }
                }
            }
            None => {
                let prefix = format!("data/{path}/");
                let pairs: Vec<(String, String)> = a
                    .files
                    .iter()
                    .filter_map(|(p, f)| {
                        p.strip_prefix(&prefix)
                            .map(|rel| (rel.to_owned(), f.sums.sha256.clone()))
                    })
                    .collect();
                (!pairs.is_empty()).then(|| crate::store::hashing::listing(&pairs))
            }
        };
        match bytes {
            None => out.push(Finding::new(
                "seal-missing",
                &subject,
                format!(
                    "unsealed by `{id}` (ledger entry {}) but not archived: nobody can check the commitment",
                    unseal.seq
                ),
            )),
            Some(b) if crate::ledger::chain::seal_commitment(&nonce, &b) != seal.content_digest() => out.push(Finding::new(
                "seal-mismatch",
                &subject,
                format!(
                    "does not match the commitment of seal `{id}` (ledger entry {}) under the published nonce: it is not the file that was sealed",
                    seal.seq
                ),
            )),
            Some(_) => {}
        }
    }
    out
}

/// Rules R1, R3, R5, R6 and R7 over the archived ledger and records.
fn rule_checks(c: &Campaign, ledger: &Ledger, a: &Archived) -> Vec<Finding> {
    let records = |stage: &str| -> Vec<crate::store::record::Line> {
        let rel = record_rel(stage);
        match a.text(&rel) {
            Ok(Some(t)) => crate::store::record::parse(&t),
            _ => Vec::new(),
        }
    };
    let mut out: Vec<Finding> = crate::ledger::rules::audit_records(c, ledger, &records)
        .into_iter()
        // The chain is judged once, above.
        .filter(|f| f.code != "ledger")
        .map(rule_finding)
        .collect();
    out.extend(record_checks(c, a));
    out
}

/// A finding of the rules (`R1`…) as the verifier reports it (`rule-R1`…).
fn rule_finding(f: Finding) -> Finding {
    Finding {
        code: format!("rule-{}", f.code),
        ..f
    }
}

/// Every archived records file reads ([`crate::ledger::rules::record_findings`]).
fn record_checks(c: &Campaign, a: &Archived) -> Vec<Finding> {
    let files = a
        .files
        .keys()
        .filter_map(|p| p.strip_prefix("data/"))
        .filter(|p| p.starts_with("records/") && p.ends_with(".jsonl"))
        .map(|rel| {
            let text = match a.text(rel) {
                Ok(t) => Ok(t.unwrap_or_default()),
                Err(f) => Err(f.message),
            };
            (rel.to_owned(), text)
        });
    crate::ledger::rules::record_findings(c, files)
        .into_iter()
        .map(|(subject, why)| Finding::new("bad-record", format!("data/{subject}"), why))
        .collect()
}

/// R7's file drawer over the archived records and lock: the disclosed executions, and the
/// errors (in an archive no execution is in progress, so every `started` needs its `ended`).
fn drawer_checks(c: &Campaign, lock: Option<&Lock>, a: &Archived) -> Disclosed {
    let records = |stage: &str| -> Option<Vec<crate::store::record::Line>> {
        let rel = record_rel(stage);
        a.payload(&rel)?;
        Some(match a.text(&rel) {
            Ok(Some(t)) => crate::store::record::parse(&t),
            _ => Vec::new(),
        })
    };
    let drawer = crate::ledger::rules::file_drawer(c, lock, &records, &|_, _| false);
    Disclosed {
        errors: drawer.errors.into_iter().map(rule_finding).collect(),
        disclosed: drawer.disclosed,
    }
}

struct Disclosed {
    errors: Vec<Finding>,
    disclosed: Vec<crate::ledger::rules::Disclosure>,
}

/// The count of disclosed executions `bag-info.txt` states (`Dossier-Disclosed-Executions`,
/// written by `dossier pack`) must be what the archived records disclose.
fn disclosure_count(a: &Archived, n: usize) -> Option<Finding> {
    let stated = a.bag_info_field(bagit::DISCLOSED)?;
    (stated.trim() != n.to_string()).then(|| {
        Finding::new(
            "bag-info-mismatch",
            bagit::BAG_INFO,
            format!(
                "states {} disclosed execution(s), but the archived records disclose {n}",
                stated.trim()
            ),
        )
    })
}

/// Every table's sidecar resolves to an archived audit result (with the hash it names).
///
/// The sidecar format belongs to the renderer; this reads it leniently: every JSON object in
/// it with a string `audit` field is a reference, and a sibling `hash` (the renderer's sidecar
/// version 1; also `result_sha256`) must be the sha256 of the archived result file.
fn table_checks(c: &Campaign, a: &Archived) -> Vec<Finding> {
    let mut out = Vec::new();
    // A rendered table (its sidecar) that no declared table renders cannot be re-rendered,
    // so it is not released as if it were checked.
    let declared: BTreeSet<&str> = c
        .stages
        .iter()
        .filter(|s| s.kind().is_rendered())
        .filter_map(|s| s.outs.get("sidecar").map(String::as_str))
        .collect();
    for (path, f) in &a.files {
        let Some(rel) = path.strip_prefix("data/") else {
            continue;
        };
        if !rel.ends_with(".tex.json") || declared.contains(rel) {
            continue;
        }
        let is_sidecar = f
            .bytes
            .as_ref()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(b).ok())
            .is_some_and(|v| v.get("cells").is_some() && v.get("template").is_some());
        if is_sidecar {
            out.push(Finding::new(
                "undeclared-table",
                path,
                format!(
                    "a rendered table's sidecar, but no declared table renders `{}`: it cannot be re-rendered, so it is not checked",
                    rel.trim_end_matches(".json")
                ),
            ));
        }
    }
    for s in c.stages.iter().filter(|s| s.kind().is_rendered()) {
        let (Some(tex), Some(sidecar)) = (s.outs.get("tex"), s.outs.get("sidecar")) else {
            continue;
        };
        if a.payload(tex).is_none() {
            continue;
        }
        let text = match a.text(sidecar) {
            Ok(Some(t)) => t,
            Ok(None) => {
                out.push(Finding::new(
                    "missing-sidecar",
                    format!("data/{sidecar}"),
                    format!("table `{}` is archived without its sidecar", s.id),
                ));
                continue;
            }
            Err(f) => {
                out.push(f);
                continue;
            }
        };
        let json: serde_json::Value = match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => {
                out.push(Finding::new(
                    "bad-sidecar",
                    format!("data/{sidecar}"),
                    format!("not JSON: {e}"),
                ));
                continue;
            }
        };
        let mut refs = Vec::new();
        audit_refs(&json, &mut refs);
        let mut seen = BTreeSet::new();
        for (audit, hash) in refs {
            if !seen.insert((audit.clone(), hash.clone())) {
                continue;
            }
            let result = crate::project::campaign::audit_result_path(&audit);
            match a.payload(&result) {
                None => out.push(Finding::new(
                    "unresolved-sidecar",
                    format!("data/{sidecar}"),
                    format!(
                        "a cell comes from audit `{audit}`, whose result `{result}` is not archived"
                    ),
                )),
                Some(f) => {
                    if let Some(h) = hash
                        && !h.eq_ignore_ascii_case(&f.sums.sha256)
                    {
                        out.push(Finding::new(
                            "sidecar-mismatch",
                            format!("data/{result}"),
                            format!(
                                "the result of audit `{audit}` is not the one table `{}` was rendered from (its sidecar names sha256 {h})",
                                s.id
                            ),
                        ));
                    }
                }
            }
        }
    }
    out
}

fn audit_refs(v: &serde_json::Value, out: &mut Vec<(String, Option<String>)>) {
    match v {
        serde_json::Value::Object(m) => {
            if let Some(serde_json::Value::String(audit)) = m.get("audit") {
                let hash = ["hash", "result_sha256"]
                    .iter()
                    .find_map(|k| m.get(*k).and_then(|h| h.as_str()))
                    .map(str::to_owned);
                out.push((audit.clone(), hash));
            }
            for x in m.values() {
                audit_refs(x, out);
            }
        }
        serde_json::Value::Array(xs) => {
            for x in xs {
                audit_refs(x, out);
            }
        }
        _ => {}
    }
}

/// What the archive holds, for the checklist: its files, how many of each kind, and (with
/// `every`) what each `every:` family expects and finds missing ([`expected`]).
fn present(
    a: &Archived,
    ledger: &Ledger,
    c: Option<&Campaign>,
    lock: Option<&Lock>,
    every: bool,
) -> checklist::Present {
    let files: Vec<String> = a
        .files
        .keys()
        .filter_map(|p| p.strip_prefix("data/").map(str::to_owned))
        .collect();
    let count = |k: LedgerKind| ledger.entries.iter().filter(|e| e.kind == k).count();
    let records = files
        .iter()
        .filter(|f| f.starts_with("records/") && f.ends_with(".jsonl"))
        .count();
    let audits = files
        .iter()
        .filter(|f| f.starts_with("results/audits/") && f.ends_with(".json"))
        .count();
    let (splits, tables) = match c {
        Some(c) => (
            c.splits.len(),
            c.stages
                .iter()
                .filter(|s| s.kind().is_rendered())
                .filter(|s| s.outs.get("tex").is_some_and(|t| a.payload(t).is_some()))
                .count(),
        ),
        None => (
            files
                .iter()
                .filter(|f| f.starts_with(".dossier/splits/"))
                .count(),
            files.iter().filter(|f| f.ends_with(".tex")).count(),
        ),
    };
    let kinds = [
        ("splits", splits),
        ("preregistrations", count(LedgerKind::Freeze)),
        ("amendments", count(LedgerKind::Amend)),
        ("invalidated-runs", count(LedgerKind::Invalidate)),
        ("seals", count(LedgerKind::Seal)),
        ("records", records),
        ("tables", tables),
        ("audits", audits),
    ]
    .into_iter()
    .collect();
    checklist::Present {
        files,
        kinds,
        every: if every {
            expected(a, ledger, c, lock)
        } else {
            BTreeMap::new()
        },
    }
}

/// Whether `rel` is archived: as a file, or as a directory with a file under it.
fn archived_path(a: &Archived, rel: &str) -> bool {
    let rel = crate::project::validator::normalize(rel);
    if a.payload(&rel).is_some() {
        return true;
    }
    let prefix = format!("data/{rel}/");
    a.files
        .range(prefix.clone()..)
        .next()
        .is_some_and(|(p, _)| p.starts_with(&prefix))
}

/// What each `every:` family of the checklist expects of the release, and what of it is not
/// archived (`docs/release.md` says the same in words):
///
/// - `splits`: every split some stage uses (its templates or fields) has its list
///   (`.dossier/splits/NAME.txt`); missing `split NAME`.
/// - `confirmatory-runs`: every run stage whose effective status is confirmatory is in the
///   lock, every output the lock records for it is archived, and its records file holds a
///   successful execution of the lock's key; missing `run ID (not in the lock)`,
///   `run ID (output NAME)`, `run ID (records)`.
/// - `artifacts`: every artifact the ledger records has its file; missing `artifact ID`.
/// - `tables`: every table and figure stage has its `.tex` and `.tex.json`; missing
///   `table ID (PATH)` or `figure ID (PATH)`.
/// - `frozen`: every file a freeze, amend or invalidate entry commits is archived; missing
///   `frozen PATH`.
/// - `preregistrations`: every declared preregistration is frozen and its texts archived;
///   missing `prereg ID (not frozen)`, `prereg ID (PATH)`.
///
/// Families that need the campaign expect nothing countable when the archived project does not
/// validate: they report one missing thing saying so (the project's own findings say why).
fn expected(
    a: &Archived,
    ledger: &Ledger,
    c: Option<&Campaign>,
    lock: Option<&Lock>,
) -> BTreeMap<&'static str, checklist::Expected> {
    use checklist::Expected;
    let mut out = BTreeMap::new();
    let unvalidated = || Expected {
        count: 0,
        missing: vec!["(nothing countable: the archived project does not validate)".to_owned()],
    };
    // Ledger families: the files frozen and the artifacts recorded.
    let frozen: BTreeSet<String> = ledger
        .entries
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                LedgerKind::Freeze | LedgerKind::Amend | LedgerKind::Invalidate
            )
        })
        .flat_map(|e| e.files().into_keys())
        .map(|p| crate::project::validator::normalize(&p))
        .collect();
    out.insert(
        "frozen",
        Expected {
            count: frozen.len(),
            missing: frozen
                .iter()
                .filter(|p| !archived_path(a, p))
                .map(|p| format!("frozen {p}"))
                .collect(),
        },
    );
    let mut recorded: BTreeMap<&str, Option<&str>> = BTreeMap::new();
    for e in ledger
        .entries
        .iter()
        .filter(|e| e.kind == LedgerKind::Record)
    {
        recorded.insert(&e.id, e.body.get("path").and_then(|p| p.as_str()));
    }
    out.insert(
        "artifacts",
        Expected {
            count: recorded.len(),
            missing: recorded
                .iter()
                .filter(|(_, p)| !p.is_some_and(|p| archived_path(a, p)))
                .map(|(id, _)| format!("artifact {id}"))
                .collect(),
        },
    );
    let Some(c) = c else {
        for family in ["splits", "confirmatory-runs", "tables", "preregistrations"] {
            out.insert(family, unvalidated());
        }
        return out;
    };
    let used: BTreeSet<&str> = c
        .stages
        .iter()
        .flat_map(|s| s.splits.iter().map(String::as_str))
        .collect();
    out.insert(
        "splits",
        Expected {
            count: used.len(),
            missing: used
                .iter()
                .filter(|n| {
                    a.payload(&crate::project::template::split_path(n))
                        .is_none()
                })
                .map(|n| format!("split {n}"))
                .collect(),
        },
    );
    let statuses = crate::ledger::rules::effective(c, ledger);
    let empty = Lock::default();
    let lock = lock.unwrap_or(&empty);
    let mut runs = Expected::default();
    for (i, s) in c.stages.iter().enumerate() {
        if s.kind() != StageKind::Run
            || statuses.stages.get(i) != Some(&crate::project::manifest::Status::Confirmatory)
        {
            continue;
        }
        runs.count += 1;
        let Some(entry) = lock.stages.get(&s.id) else {
            runs.missing.push(format!("run {} (not in the lock)", s.id));
            continue;
        };
        for (name, o) in &entry.outs {
            if !archived_path(a, &o.path) {
                runs.missing.push(format!("run {} (output {name})", s.id));
            }
        }
        if !successes(a, &s.id).any(|e| e.key == entry.key) {
            runs.missing.push(format!("run {} (records)", s.id));
        }
    }
    out.insert("confirmatory-runs", runs);
    let mut tables = Expected::default();
    for s in c.stages.iter().filter(|s| s.kind().is_rendered()) {
        tables.count += 1;
        let what = if s.kind() == StageKind::Figure {
            "figure"
        } else {
            "table"
        };
        for key in ["tex", "sidecar"] {
            match s.outs.get(key) {
                Some(p) if archived_path(a, p) => {}
                Some(p) => tables.missing.push(format!("{what} {} ({p})", s.id)),
                None => tables.missing.push(format!("{what} {} ({key})", s.id)),
            }
        }
    }
    out.insert("tables", tables);
    let mut preregs = Expected::default();
    for (id, d) in &c.decisions.preregs {
        preregs.count += 1;
        if ledger.find(LedgerKind::Freeze, id).is_none() {
            preregs.missing.push(format!("prereg {id} (not frozen)"));
        }
        for f in &d.files {
            if !archived_path(a, f) {
                preregs.missing.push(format!("prereg {id} ({f})"));
            }
        }
    }
    out.insert("preregistrations", preregs);
    out
}

/// Every generated split list must be the split recomputed from the archived manifests and
/// sources (`split-mismatch`): cheap, so every verify does it.
fn split_checks(campaign: &Campaign, a: &Archived) -> Vec<Finding> {
    let mut out = Vec::new();
    for (name, split) in &campaign.splits {
        let path = crate::project::template::split_path(name);
        match a.payload(&path) {
            None => out.push(Finding::new(
                "missing-file",
                format!("data/{path}"),
                format!("the list of split `{name}` is not archived"),
            )),
            Some(f) => {
                let want = split.listing();
                let want_sha = hex::encode(Sha256::digest(want.as_bytes()));
                if f.sums.sha256 != want_sha {
                    out.push(Finding::new(
                        "split-mismatch",
                        format!("data/{path}"),
                        format!("the archived list of split `{name}` is not the split recomputed from the archived manifests"),
                    ));
                }
            }
        }
    }
    out
}

/// Plain verify: every archived table re-rendered in memory from the archived results (with
/// this build's own copy of a built-in template) must equal the archived `.tex` and sidecar
/// byte for byte (`table-mismatch`; `figure-mismatch` for a figure).
fn rerender_checks(
    c: &Campaign,
    a: &Archived,
    ledger: &Ledger,
    statuses: &crate::ledger::rules::Statuses,
    markers: &BTreeMap<crate::project::manifest::Status, String>,
) -> Vec<Finding> {
    let mut out = Vec::new();
    for stage in c.stages.iter().filter(|s| s.kind().is_rendered()) {
        if stage
            .outs
            .get("tex")
            .is_some_and(|t| a.payload(t).is_some())
        {
            out.extend(rerender(
                a,
                c,
                stage,
                statuses,
                ledger,
                markers,
                a,
                "the archived results",
            ));
        }
    }
    out
}

/// Re-renders table `stage` from `tree` and compares it with the archived files.
#[allow(clippy::too_many_arguments)]
pub(super) fn rerender<T: Tree + ?Sized>(
    tree: &T,
    c: &Campaign,
    stage: &crate::project::campaign::Stage,
    statuses: &crate::ledger::rules::Statuses,
    ledger: &Ledger,
    markers: &BTreeMap<crate::project::manifest::Status, String>,
    a: &Archived,
    from: &str,
) -> Vec<Finding> {
    let mut job = crate::render::table::Job::new(tree, c, stage, statuses, ledger, markers, false);
    // A built-in template is re-rendered with this build's own copy; the archived copy only
    // stands in for one this build does not have (and that is a `template-mismatch` finding
    // already).
    let archived_builtin = stage
        .template()
        .filter(|name| crate::project::builtins::builtin(name).is_none())
        .map(crate::project::builtins::archived_path)
        .and_then(|p| a.text(&p).ok().flatten());
    if let Some(text) = archived_builtin {
        job.source = Ok(text);
    }
    let (tex, sidecar) = (job.tex.clone(), job.sidecar.clone());
    let rendered = match job.render() {
        Ok(r) => r,
        Err(why) => {
            return vec![Finding::new(
                "recompute-failed",
                format!("data/{tex}"),
                format!(
                    "{} `{}` could not be re-rendered: {why}",
                    stage.kind().as_str(),
                    stage.id
                ),
            )];
        }
    };
    let mut out = Vec::new();
    for (rel, now) in [(tex, rendered.tex), (sidecar, rendered.sidecar)] {
        let archived = a.payload(&rel).and_then(|f| f.bytes.as_ref());
        if archived.is_none_or(|b| b.as_slice() != now.as_bytes()) {
            let at = archived
                .map(|b| first_line_difference(&String::from_utf8_lossy(b), &now))
                .unwrap_or_default();
            let code = match stage.kind() {
                StageKind::Figure => "figure-mismatch",
                _ => "table-mismatch",
            };
            out.push(Finding::new(
                code,
                format!("data/{rel}"),
                format!(
                    "{} `{}` re-rendered from {from} differs from the archived file{at}",
                    stage.kind().as_str(),
                    stage.id
                ),
            ));
        }
    }
    out
}

/// `: first at line N, archived `…`, re-rendered `…`` (empty when the texts are equal).
fn first_line_difference(archived: &str, now: &str) -> String {
    let cut = |l: Option<&str>| match l {
        None => "(no line)".to_owned(),
        Some(l) if l.chars().count() > 80 => {
            format!("`{}…`", l.chars().take(80).collect::<String>())
        }
        Some(l) => format!("`{l}`"),
    };
    let (mut x, mut y) = (archived.lines(), now.lines());
    for n in 1.. {
        let (p, q) = (x.next(), y.next());
        if p.is_none() && q.is_none() {
            break;
        }
        if p != q {
            return format!(
                ": first at line {n}, archived {}, re-rendered {}",
                cut(p),
                cut(q)
            );
        }
    }
    String::new()
}

/// `dossier X audit KIND rN` less the version and the revision (what one build of dossier
/// may call another's command for the same audit or table).
fn builtin_command_shape(cmd: &str) -> Option<String> {
    let words: Vec<&str> = cmd.split(' ').collect();
    match words.as_slice() {
        ["dossier", _version, what @ .., rev] if rev.starts_with('r') && !what.is_empty() => {
            Some(what.join(" "))
        }
        _ => None,
    }
}

/// What the verifier makes of the lock's keys.
#[derive(Default)]
struct KeyVerdicts {
    findings: Vec<Finding>,
    warnings: Vec<String>,
    checked: usize,
}

/// What the semantic checks judge the archived campaign by: the effective statuses under the
/// archived ledger, and what the archived `dossier.yaml` declares.
struct Judged<'a> {
    statuses: &'a crate::ledger::rules::Statuses,
    markers: &'a BTreeMap<crate::project::manifest::Status, String>,
    /// The declared `env:` variables.
    env: &'a [crate::base::source::Sp<String>],
}

/// Every locked stage's key recomputed from the archive: its command, params and outputs from
/// the archived manifests, the blake3 of every dependency as archived, its splits recomputed,
/// the preregistration digest and effective status from the archived ledger, and the values
/// of the declared environment variables the lock records. A key that differs (`stale-stage`)
/// means the archived results were not produced from the archived inputs: the release is stale,
/// or something it holds was edited. The lock's key is the one its successful `ended` record
/// carries (checked with the file drawer).
fn key_checks(
    c: &Campaign,
    lock: &Lock,
    ledger: &Ledger,
    a: &Archived,
    j: &Judged<'_>,
) -> KeyVerdicts {
    let mut v = KeyVerdicts::default();
    let (statuses, markers) = (j.statuses, j.markers);
    let declared_env: BTreeSet<&str> = j.env.iter().map(|e| e.value.as_str()).collect();
    let index: BTreeMap<&str, usize> = c
        .stages
        .iter()
        .enumerate()
        .map(|(i, s)| (s.id.as_str(), i))
        .collect();
    // Still sealed: declared, sealed in the ledger, and not opened (a seal declared without a
    // ledger entry seals nothing).
    let sealed: Vec<String> = c
        .decisions
        .seals
        .iter()
        .filter(|(id, _)| ledger.find(LedgerKind::Seal, id).is_some())
        .filter(|(id, _)| ledger.find(LedgerKind::Unseal, id).is_none())
        .filter_map(|(_, d)| {
            d.files
                .first()
                .map(|f| crate::project::validator::normalize(f))
        })
        .collect();
    let mut versions = BTreeSet::new();
    // A dependency that a declared stage produces was produced by a success the lock records:
    // an output whose producer has no success on record is nobody's result.
    let producers: BTreeMap<String, &str> = c
        .stages
        .iter()
        .flat_map(|s| {
            s.outs
                .values()
                .map(move |o| (crate::project::validator::normalize(o), s.id.as_str()))
        })
        .collect();
    for id in lock.stages.keys() {
        let Some(stage) = index.get(id.as_str()).map(|&i| &c.stages[i]) else {
            continue;
        };
        for dep in &stage.deps {
            let dep = crate::project::validator::normalize(dep);
            if let Some(&producer) = producers.get(&dep)
                && !lock.stages.contains_key(producer)
            {
                v.findings.push(Finding::new(
                    "stale-stage",
                    format!("data/{}", crate::store::lockfile::LOCK_FILE),
                    format!(
                        "`{id}` read `{dep}`, an output of `{producer}`, which the lock does not record: no successful execution on record produced it"
                    ),
                ));
            }
        }
    }
    // (b) Every declared stage that succeeded on record is in the lock: a release cannot drop
    // a stage's lock entry (or the whole lock) to escape the checks below.
    for stage in &c.stages {
        if lock.stages.contains_key(&stage.id) {
            continue;
        }
        if let Some(e) = successes(a, &stage.id).next() {
            v.findings.push(Finding::new(
                "stale-stage",
                format!("data/{}", crate::store::lockfile::LOCK_FILE),
                format!(
                    "`{}` succeeded on record (execution {}) but the lock does not record it, so nothing ties its archived outputs to an execution",
                    stage.id, e.execution
                ),
            ));
        }
    }
    for (id, entry) in &lock.stages {
        let Some(&i) = index.get(id.as_str()) else {
            continue; // a stage the manifests no longer declare is not part of the release
        };
        let stage = &c.stages[i];
        let subject = format!("data/{}", crate::store::lockfile::LOCK_FILE);
        let mut deps = BTreeMap::new();
        let mut missing = None;
        for dep in &stage.deps {
            let rel = crate::project::validator::normalize(dep);
            match blake3_of(a, &rel) {
                Some(h) => {
                    deps.insert(dep.clone(), h);
                }
                None => {
                    missing = Some(rel);
                    break;
                }
            }
        }
        if let Some(rel) = missing {
            if sealed.iter().any(|s| s == &rel) {
                v.warnings.push(format!(
                    "the key of `{id}` is not checked: it reads `{rel}`, which is still sealed"
                ));
            } else {
                v.findings.push(Finding::new(
                    "missing-file",
                    format!("data/{rel}"),
                    format!("`{id}` reads `{rel}`, which is not archived, so its key cannot be recomputed"),
                ));
            }
            continue;
        }
        let splits: BTreeMap<String, String> = stage
            .splits
            .iter()
            .filter_map(|s| c.splits.get(s).map(|x| (s.clone(), x.hash.clone())))
            .collect();
        let params = match stage.kind() {
            StageKind::Table | StageKind::Figure => {
                crate::render::table::shown_params(a, c, stage, statuses, ledger, markers)
            }
            _ => stage.params.clone().unwrap_or(serde_json::Value::Null),
        };
        let env: BTreeMap<String, String> = entry
            .env
            .iter()
            .filter(|(k, _)| declared_env.contains(k.as_str()))
            .map(|(k, x)| (k.clone(), x.clone()))
            .collect();
        let mut cmd = crate::run::keys::command(stage);
        // Another build of dossier names its own version (and revision) in the commands of
        // audits and tables; the recorded one stands when only those differ.
        if stage.kind() != StageKind::Run
            && cmd != entry.cmd
            && builtin_command_shape(&cmd).is_some()
            && builtin_command_shape(&cmd) == builtin_command_shape(&entry.cmd)
        {
            if let Some(version) = entry.cmd.split(' ').nth(1) {
                versions.insert(version.to_owned());
            }
            cmd = entry.cmd.clone();
        }
        let prereg = crate::run::keys::prereg_digest(stage, ledger);
        let status = (stage.kind() != StageKind::Run)
            .then(|| crate::ledger::rules::status_str(statuses.stages[i]));
        let key = crate::run::keys::KeyInput {
            format: crate::store::lockfile::FORMAT_VERSION,
            cmd: &cmd,
            params: &params,
            deps: &deps,
            splits: &splits,
            env: &env,
            outs: &stage.outs,
            prereg_digest: prereg.as_deref(),
            status,
            freezes: crate::run::keys::freezes_of(stage),
        }
        .key();
        v.checked += 1;
        if key == entry.key {
            v.findings.extend(record_agreement(
                a,
                stage,
                entry,
                statuses.stages[i],
                prereg.as_deref(),
            ));
            continue;
        }
        let why = if cmd != entry.cmd {
            "its command differs".to_owned()
        } else if let Some(p) = first_changed(&deps, &entry.deps) {
            format!("dependency `{p}` differs")
        } else if let Some(s) = first_changed(&splits, &entry.splits) {
            format!("split `{s}` differs")
        } else if params != entry.params {
            "its parameters differ".to_owned()
        } else {
            recorded_difference(a, stage, &entry.key, statuses.stages[i], prereg.as_deref())
        };
        v.findings.push(Finding::new(
            "stale-stage",
            &subject,
            format!(
                "the lock records `{id}` with key {}, but its inputs as archived give key {} ({why}): its outputs were not produced from what the release holds",
                &entry.key[..entry.key.len().min(16)],
                &key[..16]
            ),
        ));
    }
    for version in versions {
        v.warnings.push(format!(
            "audits or tables were computed by dossier {version}; their keys are checked with the commands it recorded"
        ));
    }
    v
}

/// The successful executions in the archived record of stage `id`, in order.
fn successes(a: &Archived, id: &str) -> impl Iterator<Item = Box<crate::store::record::Ended>> {
    stage_records(a, id).into_iter().filter_map(|l| match l {
        crate::store::record::Line::Ended(e)
            if e.outcome == crate::store::record::Outcome::Succeeded =>
        {
            Some(e)
        }
        _ => None,
    })
}

/// The project-relative path of stage `id`'s records file, with `/`.
fn record_rel(id: &str) -> String {
    crate::store::record::path(Path::new(""), id)
        .to_string_lossy()
        .replace('\\', "/")
}

/// The lines of the archived record of stage `id` (none when absent or unreadable: those are
/// findings of their own).
pub fn stage_records(a: &Archived, id: &str) -> Vec<crate::store::record::Line> {
    let rel = record_rel(id);
    crate::store::record::parse(&a.text(&rel).ok().flatten().unwrap_or_default())
}

/// The successful execution on record with the lock's key and outputs says what the lock and
/// the key say: its command, environment, effective status and preregistration digest.
fn record_agreement(
    a: &Archived,
    stage: &crate::project::campaign::Stage,
    entry: &crate::store::lockfile::LockEntry,
    status: crate::project::manifest::Status,
    prereg: Option<&str>,
) -> Vec<Finding> {
    let rel = record_rel(&stage.id);
    // Every success of the lock's key: the key fixes the command, environment, status and
    // digest, so any of them that says otherwise is forged. (A locked stage without a success
    // on record is the file drawer's finding.)
    let mut out = Vec::new();
    for e in successes(a, &stage.id).filter(|e| e.key == entry.key) {
        out.extend(disagreement(&rel, stage, entry, &e, status, prereg));
    }
    out
}

/// What the successful execution `e` of the lock's key says otherwise than the lock and the key.
fn disagreement(
    rel: &str,
    stage: &crate::project::campaign::Stage,
    entry: &crate::store::lockfile::LockEntry,
    e: &crate::store::record::Ended,
    status: crate::project::manifest::Status,
    prereg: Option<&str>,
) -> Option<Finding> {
    let mut why = Vec::new();
    if e.command != entry.cmd {
        why.push("its command is not the lock's");
    }
    if e.env != entry.env {
        why.push("its environment is not the lock's");
    }
    // A run's key has no status: an invalidation after it ran changes its status, not its key;
    // anything else it was then (an amendment precedes what it affects), it still is.
    let said = e.status.is_some_and(|s| s != status);
    if said && stage.kind() != StageKind::Run {
        why.push("its effective status is not the one its key was computed with");
    } else if said && status != crate::project::manifest::Status::Invalidated {
        why.push("its effective status is not the run's under the archived ledger");
    }
    if e.prereg_digest.as_deref() != prereg {
        why.push("its preregistration digest is not the archived ledger's");
    }
    (!why.is_empty()).then(|| {
        Finding::new(
            "bad-record",
            format!("data/{rel}"),
            format!(
                "the successful execution {} of `{}`, of the key the lock relies on, disagrees: {}",
                e.execution,
                stage.id,
                why.join("; ")
            ),
        )
    })
}

/// Every archived audit result names the sha256 of each file it read (`inputs`): each must be
/// the archived file's, or the result was computed from something the release does not hold.
fn result_input_checks(c: &Campaign, a: &Archived) -> Vec<Finding> {
    let mut out = Vec::new();
    for s in c.stages.iter().filter(|s| s.kind() == StageKind::Audit) {
        let rel = crate::project::campaign::audit_result_path(&s.id);
        let Ok(Some(text)) = a.text(&rel) else {
            continue;
        };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        let Some(inputs) = v.get("inputs").and_then(|i| i.as_object()) else {
            continue;
        };
        for (path, sha) in inputs {
            let Some(sha) = sha.as_str() else { continue };
            let now = a.payload(&crate::project::validator::normalize(path));
            if now.is_none_or(|f| !f.sums.sha256.eq_ignore_ascii_case(sha)) {
                out.push(Finding::new(
                    "stale-stage",
                    format!("data/{rel}"),
                    format!(
                        "audit `{}` was computed from a `{path}` with sha256 {}…, not the one archived{}",
                        s.id,
                        &sha[..sha.len().min(16)],
                        if now.is_none() { " (it is not archived)" } else { "" }
                    ),
                ));
            }
        }
    }
    out
}

/// What differs from the successful execution on record with the lock's key, of what the lock
/// does not keep: the effective status, the preregistration digest, else the outputs or the
/// environment.
fn recorded_difference(
    a: &Archived,
    stage: &crate::project::campaign::Stage,
    key: &str,
    status: crate::project::manifest::Status,
    prereg: Option<&str>,
) -> String {
    if let Some(e) = successes(a, &stage.id).filter(|e| e.key == key).last() {
        if let Some(then) = e.status
            && then != status
        {
            return format!(
                "its effective status was {} when it ran and is {} under the archived ledger",
                crate::ledger::rules::status_str(then),
                crate::ledger::rules::status_str(status)
            );
        }
        if e.prereg_digest.as_deref() != prereg {
            return format!(
                "the digest of preregistration `{}` it ran under is not the archived ledger's",
                stage.prereg.as_deref().unwrap_or("")
            );
        }
    }
    "its declared outputs or environment differ".to_owned()
}

/// The first name whose hash differs between `now` and `was`, or that only one of them has.
fn first_changed<'m>(
    now: &'m BTreeMap<String, String>,
    was: &'m BTreeMap<String, String>,
) -> Option<&'m String> {
    now.iter()
        .find(|(k, h)| was.get(*k) != Some(*h))
        .map(|(k, _)| k)
        .or_else(|| was.keys().find(|k| !now.contains_key(*k)))
}

/// The blake3 of an archived file, or of a directory (over the files under it, as
/// [`crate::store::hashing::hash_path`] hashes one).
fn blake3_of(a: &Archived, rel: &str) -> Option<String> {
    if let Some(f) = a.payload(rel) {
        return Some(f.blake3.clone());
    }
    let prefix = format!("data/{rel}/");
    let pairs: Vec<(String, String)> = a
        .files
        .range(prefix.clone()..)
        .take_while(|(p, _)| p.starts_with(&prefix))
        .map(|(p, f)| (p[prefix.len()..].to_owned(), f.blake3.clone()))
        .collect();
    (!pairs.is_empty()).then(|| {
        blake3::hash(&crate::store::hashing::listing(&pairs))
            .to_hex()
            .to_string()
    })
}
