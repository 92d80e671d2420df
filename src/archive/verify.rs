//! The verifier: `dossier verify ARCHIVE`, the reviewer's command.
//!
//! Four stages over one streaming pass. (1) [`super::tar_read`] reads the tar (or gzipped tar)
//! once, rejecting anything unsafe, while every file is hashed (sha512 on one thread, sha256
//! and blake3 on another) and only small or control files (the ledger, lock, records,
//! manifests, checklist, tables, sidecars, audit results) are held in memory: nothing is
//! extracted, nothing is written. (2) BagIt completeness and validity. (3) Semantics: the
//! ledger chain and `--expect-head`/`--anchor`, frozen documents and seals, the archived
//! project re-validated from memory, rules R1–R7 over the archived records, the lock against
//! the archived artifacts and records, every locked stage's key recomputed ([`key_checks`]),
//! every table re-rendered in memory, recorded artifacts, placeholders, sidecars, and the
//! checklist item by item. (4) With `--recompute`, [`recompute`], in memory through
//! [`crate::base::tree::Tree`]; what an audit reads that the first pass did not hold is copied by a
//! second pass into a private [`Spool`] (removed on drop and on interrupt).
//!
//! Every problem is a [`Finding`] with a stable code and the file or entry it concerns; the
//! codes are listed in README.md ("Release").

use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
use std::path::Path;
use std::sync::Arc;

use serde::Serialize;
use sha2::{Digest as _, Sha256, Sha512};

use super::bagit::{self, Sums};
use super::checklist;
use super::pack::PLACEHOLDER;
use super::tar_read::{self, Entry, Kind, Limits, Reject};
use crate::base::tree::Tree;
use crate::ledger::chain::{Kind as LedgerKind, Ledger};
use crate::project::campaign::{Campaign, StageKind};
use crate::store::lockfile::Lock;

/// Tag files and control files up to this size are held in memory.
const HOLD_CONTROL: u64 = 256 << 20;
/// Other payload files up to this size are held too (split sources and texts validation reads).
const HOLD_SMALL: u64 = 1 << 20;
/// At most this much is held in all.
const HOLD_TOTAL: u64 = 2 << 30;
/// A records file larger than this is not held (and is a `bad-record` finding): executions
/// take a few hundred bytes a line, so this is millions of them.
pub const HOLD_RECORDS: u64 = 64 << 20;

/// One problem: a stable code, the file or entry it concerns, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Finding {
    pub code: String,
    pub subject: String,
    pub message: String,
}

fn finding(code: &str, subject: &str, message: impl Into<String>) -> Finding {
    Finding {
        code: code.to_owned(),
        subject: subject.to_owned(),
        message: message.into(),
    }
}

impl From<Reject> for Finding {
    fn from(r: Reject) -> Finding {
        Finding {
            code: r.code.to_owned(),
            subject: r.entry,
            message: r.message,
        }
    }
}

/// How to verify.
#[derive(Debug, Clone)]
pub struct Options {
    pub limits: Limits,
    pub expect_head: Option<String>,
    /// Heads published earlier (`--anchor`): the ledger must hold an entry whose line hashes to
    /// each, so everything up to it is fixed.
    pub anchors: Vec<String>,
    pub recompute: bool,
    /// `--recompute`: at most this many bytes are copied into the private temporary directory
    /// (the files an audit reads that are too large to hold in memory).
    pub max_spool: u64,
}

/// The default of [`Options::max_spool`]: 16 GiB.
pub const MAX_SPOOL: u64 = 16 << 30;

impl Default for Options {
    fn default() -> Options {
        Options {
            limits: Limits::default(),
            expect_head: None,
            anchors: Vec::new(),
            recompute: false,
            max_spool: MAX_SPOOL,
        }
    }
}

/// One archived file, by its path inside the bag.
#[derive(Debug, Clone)]
pub struct ArchivedFile {
    pub sums: Sums,
    /// Its blake3 (what stage keys are computed over).
    pub blake3: String,
    /// Its bytes, when held.
    pub bytes: Option<Arc<Vec<u8>>>,
}

/// The archive as the single pass saw it.
#[derive(Debug, Clone, Default)]
pub struct Archived {
    pub top: String,
    pub gzip: bool,
    /// Path inside the bag (`bagit.txt`, `data/…`) → file.
    pub files: BTreeMap<String, ArchivedFile>,
    /// `--recompute`: where the files the first pass did not hold and an audit reads were
    /// copied (by their path inside the bag).
    pub spool: Option<Arc<Spool>>,
    /// Why the files an audit reads and the first pass did not hold were not copied.
    pub unfetched: Option<String>,
}

impl Archived {
    /// The first value of `label` in the archived `bag-info.txt` (a label stated twice is a
    /// finding of its own).
    pub fn bag_info_field(&self, label: &str) -> Option<String> {
        let f = self.files.get(bagit::BAG_INFO)?;
        let text = std::str::from_utf8(f.bytes.as_deref()?).ok()?;
        bagit::parse_bag_info(text)
            .ok()?
            .into_iter()
            .find(|(k, _)| k == label)
            .map(|(_, v)| v)
    }

    /// A payload file by its path relative to the project root.
    pub fn payload(&self, rel: &str) -> Option<&ArchivedFile> {
        self.files.get(&format!("data/{rel}"))
    }

    /// The held text of a payload file: `Ok(None)` when absent.
    pub fn text(&self, rel: &str) -> Result<Option<String>, Finding> {
        let Some(f) = self.payload(rel) else {
            return Ok(None);
        };
        match &f.bytes {
            Some(b) => match std::str::from_utf8(b) {
                Ok(t) => Ok(Some(t.to_owned())),
                Err(_) => Err(finding(
                    "not-text",
                    &format!("data/{rel}"),
                    "not UTF-8 text",
                )),
            },
            None => Err(finding(
                "not-held",
                &format!("data/{rel}"),
                "too large to hold in memory for checking",
            )),
        }
    }

    /// Payload paths (relative to the project root) → sums.
    pub fn payload_sums(&self) -> BTreeMap<String, Sums> {
        self.files
            .iter()
            .filter_map(|(p, f)| {
                p.strip_prefix("data/")
                    .map(|r| (r.to_owned(), f.sums.clone()))
            })
            .collect()
    }
}

/// The held payload, as the auditor and the tabler read it (a file not held reads as an
/// error, so what depends on it is reported, never computed from nothing).
impl crate::base::tree::Tree for Archived {
    fn read(&self, rel: &str) -> std::io::Result<Vec<u8>> {
        match self.payload(rel) {
            Some(ArchivedFile { bytes: Some(b), .. }) => Ok(b.as_ref().clone()),
            Some(_) => match &self.spool {
                Some(spool) => std::fs::read(spool.path().join("data").join(rel)),
                None => Err(std::io::Error::other(
                    self.unfetched.clone().unwrap_or_else(|| {
                        "the archived file is too large to hold in memory".to_owned()
                    }),
                )),
            },
            None => Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "not in the archive",
            )),
        }
    }
}

/// The checklist verdict on one item, as reported.
#[derive(Debug, Clone, Serialize)]
pub struct ItemReport {
    pub id: String,
    pub text: String,
    pub satisfied: bool,
    pub missing: Vec<String>,
}

/// Everything `verify` says.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Report {
    pub ok: bool,
    pub top: String,
    pub gzip: bool,
    /// Every file of the bag (tag files too), and their bytes.
    pub files: usize,
    pub bytes: u64,
    /// The files under `data/` (what `pack` counts), and their bytes.
    pub payload_files: usize,
    pub payload_bytes: u64,
    pub ledger_head: Option<String>,
    pub findings: Vec<Finding>,
    /// The failed and killed executions the archived records disclose (R7): reported, not
    /// findings.
    pub disclosed: Vec<crate::ledger::rules::Disclosure>,
    /// `None` when the archive has no checklist.
    pub checklist: Option<Vec<ItemReport>>,
    pub warnings: Vec<String>,
    /// Whether the semantic stage ran (it does not after a rejection in stage 1).
    pub checked_semantics: bool,
    /// What was recomputed and compared (whether it matched is in `findings`).
    pub checked: Checked,
}

/// What a verify recomputed and compared.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Checked {
    /// Locked stages whose key was recomputed from the archive.
    pub stage_keys: usize,
    /// Tables re-rendered (from the archived results, or with `--recompute` the recomputed).
    pub tables: usize,
    pub split_lists: usize,
    /// Audits recomputed (`--recompute`).
    pub audits: usize,
    /// Whether the ledger was compared with `--expect-head`.
    pub expect_head: bool,
    /// How many `--anchor`s were looked for.
    pub anchors: usize,
}

/// Collects the stream: hashes every file, holds what is needed.
struct Collector {
    archived: Archived,
    /// `--recompute`: hold every payload file (within the size caps), the auditor reads them.
    hold_all: bool,
    held: u64,
    current: Option<Current>,
    top_seen: Option<String>,
}

struct Current {
    path: String,
    sha256: Sha256,
    sha512: Sha512,
    blake3: blake3::Hasher,
    size: u64,
    bytes: Option<Vec<u8>>,
}

/// Whether a file is one of the small control files the semantic checks read.
fn is_control(rel_in_bag: &str) -> bool {
    let Some(rel) = rel_in_bag.strip_prefix("data/") else {
        return true; // a tag file
    };
    rel == crate::ledger::chain::LEDGER_FILE
        || rel == crate::store::lockfile::LOCK_FILE
        || rel.starts_with("records/")
        || rel.starts_with("results/audits/")
        || rel.ends_with(".yaml")
        || rel.ends_with(".yml")
        || rel.ends_with(".tex")
        || rel.ends_with(".tex.json")
}

impl tar_read::Sink for Collector {
    fn entry(&mut self, e: &Entry) -> Result<(), Reject> {
        let top = e.path.split('/').next().unwrap_or("");
        self.top_seen.get_or_insert_with(|| top.to_owned());
        if e.kind == Kind::Dir {
            return Ok(());
        }
        let rel = e
            .path
            .split_once('/')
            .map(|(_, r)| r.to_owned())
            .unwrap_or_default();
        let limit = if rel.starts_with("data/records/") {
            HOLD_RECORDS
        } else if is_control(&rel) || self.hold_all {
            HOLD_CONTROL
        } else {
            HOLD_SMALL
        };
        let hold = (self.hold_all && limit != HOLD_RECORDS)
            || (e.size <= limit && self.held + e.size <= HOLD_TOTAL);
        if hold {
            self.held += e.size;
        }
        self.current = Some(Current {
            path: rel,
            sha256: Sha256::new(),
            sha512: Sha512::new(),
            blake3: blake3::Hasher::new(),
            size: 0,
            // Grown as bytes arrive: a header may lie about a size the data never reaches.
            bytes: hold.then(|| Vec::with_capacity(e.size.min(1 << 20) as usize)),
        });
        Ok(())
    }

    fn data(&mut self, chunk: &[u8]) {
        if let Some(c) = &mut self.current {
            let (sha256, sha512, b3) = (&mut c.sha256, &mut c.sha512, &mut c.blake3);
            if chunk.len() >= 1 << 16 {
                // sha512 is the slow one: sha256 (SHA-NI where there is) and blake3 share the
                // other thread.
                std::thread::scope(|s| {
                    s.spawn(|| {
                        sha256.update(chunk);
                        b3.update(chunk);
                    });
                    sha512.update(chunk);
                });
            } else {
                sha256.update(chunk);
                sha512.update(chunk);
                b3.update(chunk);
            }
            c.size += chunk.len() as u64;
            if let Some(b) = &mut c.bytes {
                b.extend_from_slice(chunk);
            }
        }
    }

    fn end(&mut self) -> Result<(), Reject> {
        if let Some(c) = self.current.take() {
            self.archived.files.insert(
                c.path,
                ArchivedFile {
                    sums: Sums {
                        sha256: hex::encode(c.sha256.finalize()),
                        sha512: hex::encode(c.sha512.finalize()),
                        size: c.size,
                    },
                    blake3: c.blake3.finalize().to_hex().to_string(),
                    bytes: c.bytes.map(Arc::new),
                },
            );
        }
        Ok(())
    }
}

/// Stage 1: reads the archive into memory (hashes and held files), or the rejection.
pub fn read(input: impl Read, limits: &Limits, hold_all: bool) -> Result<Archived, Finding> {
    let mut c = Collector {
        archived: Archived::default(),
        hold_all,
        held: 0,
        current: None,
        top_seen: None,
    };
    let summary = tar_read::read(input, limits, &mut c)?;
    c.archived.top = summary.top;
    c.archived.gzip = summary.gzip;
    Ok(c.archived)
}

/// Verifies the archive read from `input`, in one pass. With `--recompute` every payload file
/// is held in memory (the input cannot be read twice): for callers whose input is in memory.
pub fn verify(input: impl Read, opts: &Options) -> Report {
    run(input, opts, None)
}

/// Verifies the archive at `path`. With `--recompute`, the first pass holds what the plain
/// checks read, and a second pass over the file fetches only what the audits and tables read
/// besides (checked against the first pass's hashes), so memory is bounded by what an audit
/// needs, never by the archive. Nothing is ever written to disk.
pub fn verify_file(path: &Path, opts: &Options) -> std::io::Result<Report> {
    let file = std::fs::File::open(path)?;
    // A pipe or a FIFO cannot be read twice: one pass then holds every file (within the caps).
    let regular = file.metadata().is_ok_and(|m| m.is_file());
    let first = std::io::BufReader::new(file);
    if !regular {
        let mut report = run(first, opts, None);
        if opts.recompute {
            report.warnings.push(
                "the archive is not a regular file, so `--recompute` held every file in memory"
                    .to_owned(),
            );
        }
        return Ok(report);
    }
    let reopen = || -> std::io::Result<Box<dyn Read>> {
        Ok(Box::new(std::io::BufReader::new(std::fs::File::open(
            path,
        )?)))
    };
    Ok(run(first, opts, Some(&reopen)))
}

/// Opens the archive again for a second pass.
type Reopen<'a> = &'a dyn Fn() -> std::io::Result<Box<dyn Read>>;

fn run(input: impl Read, opts: &Options, reopen: Option<Reopen<'_>>) -> Report {
    let mut report = Report::default();
    let hold_all = opts.recompute && reopen.is_none();
    let mut archived = match read(input, &opts.limits, hold_all) {
        Ok(a) => a,
        Err(f) => {
            report.findings.push(f);
            return report;
        }
    };
    report.top = archived.top.clone();
    report.gzip = archived.gzip;
    report.files = archived.files.len();
    report.bytes = archived.files.values().map(|f| f.sums.size).sum();
    let payload = || {
        archived
            .files
            .iter()
            .filter(|(p, _)| p.starts_with("data/"))
    };
    report.payload_files = payload().count();
    report.payload_bytes = payload().map(|(_, f)| f.sums.size).sum();
    report.findings.extend(bag_checks(&archived));
    semantics(&mut archived, opts, reopen, &mut report);
    report.checked_semantics = true;
    report.ok = report.findings.is_empty();
    report
}

/// Stage 2: BagIt completeness and validity.
pub fn bag_checks(a: &Archived) -> Vec<Finding> {
    let mut out = Vec::new();
    let text = |name: &str, out: &mut Vec<Finding>| -> Option<String> {
        match a.files.get(name) {
            None => {
                out.push(finding(
                    "missing-file",
                    name,
                    "a required tag file is missing",
                ));
                None
            }
            Some(f) => match f.bytes.as_deref().map(|b| std::str::from_utf8(b)) {
                Some(Ok(t)) => Some(t.to_owned()),
                Some(Err(_)) => {
                    out.push(finding("bad-tag-file", name, "not UTF-8 text"));
                    None
                }
                None => {
                    out.push(finding("not-held", name, "too large to hold in memory"));
                    None
                }
            },
        }
    };
    if let Some(t) = text(bagit::BAGIT, &mut out)
        && t != bagit::BAGIT_TXT
    {
        out.push(finding(
            "bad-bagit",
            bagit::BAGIT,
            "is not exactly `BagIt-Version: 1.0` and `Tag-File-Character-Encoding: UTF-8`",
        ));
    }
    if a.files.contains_key(bagit::FETCH) {
        out.push(finding(
            "fetch-file",
            bagit::FETCH,
            "a bag with `fetch.txt` is not complete: every file must be in the archive",
        ));
    }
    let payload: BTreeSet<&str> = a
        .files
        .keys()
        .filter(|p| p.starts_with("data/"))
        .map(String::as_str)
        .collect();
    // Payload manifests: the two dossier writes are required; any other must be valid too.
    let mut manifests: Vec<(String, usize, bool)> = Vec::new();
    for name in a.files.keys().filter(|p| !p.contains('/')) {
        if let Some(alg) = name
            .strip_prefix("manifest-")
            .and_then(|r| r.strip_suffix(".txt"))
        {
            manifests.push((name.clone(), hex_len(alg), false));
        } else if let Some(alg) = name
            .strip_prefix("tagmanifest-")
            .and_then(|r| r.strip_suffix(".txt"))
        {
            manifests.push((name.clone(), hex_len(alg), true));
        }
    }
    for required in [
        bagit::MANIFEST_SHA256,
        bagit::MANIFEST_SHA512,
        bagit::TAGMANIFEST_SHA256,
    ] {
        if !a.files.contains_key(required) {
            out.push(finding(
                "missing-file",
                required,
                "a required manifest is missing",
            ));
        }
    }
    let mut tag_listed: BTreeSet<String> = BTreeSet::new();
    for (name, len, tag) in &manifests {
        let Some(t) = text(name, &mut out) else {
            continue;
        };
        if *len == 0 {
            out.push(finding(
                "bad-manifest",
                name,
                "an algorithm dossier does not check (only sha256 and sha512)",
            ));
            continue;
        }
        let entries = match bagit::parse_manifest(&t, *len) {
            Ok(m) => m,
            Err(errors) => {
                for e in errors {
                    out.push(finding(
                        "bad-manifest",
                        &format!("{name}:{}", e.line),
                        e.message,
                    ));
                }
                continue;
            }
        };
        let sha512 = name.contains("sha512");
        for (path, want) in &entries {
            let in_payload = path.starts_with("data/");
            if *tag == in_payload || !path.split('/').all(|c| !c.is_empty() && c != "..") {
                out.push(finding(
                    "bad-manifest",
                    name,
                    format!("lists `{path}`, which does not belong in it"),
                ));
                continue;
            }
            let Some(f) = a.files.get(path) else {
                out.push(finding(
                    "missing-file",
                    path,
                    format!("listed in `{name}` but not in the archive"),
                ));
                continue;
            };
            let got = if sha512 {
                &f.sums.sha512
            } else {
                &f.sums.sha256
            };
            if got != want {
                let code = if *tag {
                    "tag-hash-mismatch"
                } else {
                    "hash-mismatch"
                };
                out.push(finding(
                    code,
                    path,
                    format!("its checksum is not the one `{name}` lists"),
                ));
            }
            if *tag {
                tag_listed.insert(path.clone());
            }
        }
        if !tag {
            for p in &payload {
                if !entries.contains_key(*p) {
                    out.push(finding(
                        "unlisted-file",
                        p,
                        format!("a payload file `{name}` does not list"),
                    ));
                }
            }
        }
    }
    // Tag files besides the manifests must be listed in a tag manifest.
    for name in a.files.keys().filter(|p| !p.starts_with("data/")) {
        let is_manifest =
            manifests.iter().any(|(m, _, tag)| m == name && *tag) || name.starts_with("manifest-");
        if !is_manifest && !tag_listed.contains(name) {
            out.push(finding(
                "unlisted-file",
                name,
                "a tag file no tag manifest lists",
            ));
        }
    }
    if let Some(t) = text(bagit::BAG_INFO, &mut out) {
        match bagit::parse_bag_info(&t) {
            Ok(fields) => {
                // A field dossier reads (or BagIt's own Payload-Oxum) stated twice could say
                // two things: one reader would take the first, another the last.
                let mut seen = BTreeSet::new();
                for (k, _) in &fields {
                    let single = k.eq_ignore_ascii_case("Payload-Oxum")
                        || k.eq_ignore_ascii_case("Bagging-Date")
                        || k.to_ascii_lowercase().starts_with("dossier-");
                    if single && !seen.insert(k.to_ascii_lowercase()) {
                        out.push(finding(
                            "bad-bag-info",
                            bagit::BAG_INFO,
                            format!("`{k}` is stated more than once"),
                        ));
                    }
                }
                let oxum = fields
                    .iter()
                    .find(|(k, _)| k.eq_ignore_ascii_case("Payload-Oxum"))
                    .map(|(_, v)| v.clone());
                let octets: u64 = payload.iter().map(|p| a.files[*p].sums.size).sum();
                let want = bagit::payload_oxum(octets, payload.len() as u64);
                match oxum {
                    Some(v) if v == want => {}
                    Some(v) => out.push(finding(
                        "payload-oxum",
                        bagit::BAG_INFO,
                        format!("Payload-Oxum is `{v}` but the payload is `{want}`"),
                    )),
                    None => out.push(finding("payload-oxum", bagit::BAG_INFO, "no Payload-Oxum")),
                }
            }
            Err(errors) => {
                for e in errors {
                    out.push(finding(
                        "bad-bag-info",
                        &format!("{}:{}", bagit::BAG_INFO, e.line),
                        e.message,
                    ));
                }
            }
        }
    }
    out
}

fn hex_len(alg: &str) -> usize {
    match alg {
        "sha256" => 64,
        "sha512" => 128,
        _ => 0,
    }
}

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
                out.push(finding(
                    "missing-artifact",
                    &subject,
                    format!("output `{name}` of `{stage}` is recorded in the lock but `{path}` is not archived"),
                ));
                continue;
            };
            let differs = o.sha256.as_deref().is_some_and(|want| want != sha) || o.size != size;
            if differs {
                out.push(finding(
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
            None => out.push(finding(
                "frozen-missing",
                &subject,
                format!(
                    "frozen by `{}` (ledger entry {}) but not archived",
                    e.id, e.seq
                ),
            )),
            Some(s) if s.sha256 != sha => out.push(finding(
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
            None => out.push(finding(
                "missing-artifact",
                &subject,
                format!("artifact `{id}` is recorded in the ledger (entry {}) but not archived", e.seq),
            )),
            Some(sha) if sha != e.digest => out.push(finding(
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
                finding(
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
fn semantics(a: &mut Archived, opts: &Options, reopen: Option<Reopen<'_>>, report: &mut Report) {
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
        out.push(finding("ledger-chain", &ledger_subject, e.to_string()));
    }
    let head = ledger.head();
    if let Some(want) = &opts.expect_head
        && !want.eq_ignore_ascii_case(&head)
    {
        out.push(finding(
            "head-mismatch",
            &ledger_subject,
            format!("the ledger head is {head}, not the expected {want}"),
        ));
    }
    let hashes: BTreeSet<String> = ledger.entries.iter().map(|e| e.hash()).collect();
    for anchor in &opts.anchors {
        if !hashes.contains(&anchor.to_ascii_lowercase()) {
            out.push(finding(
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
        out.push(finding(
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
        out.push(finding(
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
        let base = super::pack::base_name(project);
        if base != a.top {
            out.push(finding(
                "bag-info-mismatch",
                &format!("data/{}", crate::project::loader::ROOT_FILE),
                format!(
                    "the archived project is `{base}`, but the bag's directory is `{}/`",
                    a.top
                ),
            ));
        }
    }
    report.checked.expect_head = opts.expect_head.is_some();
    report.checked.anchors = opts.anchors.len();
    report.ledger_head = Some(head);
    out.extend(frozen_mismatches(&ledger, &sums));
    out.extend(artifact_mismatches(&ledger, &sums));
    let mut lock = None;
    match a.text(crate::store::lockfile::LOCK_FILE) {
        Ok(Some(t)) => match serde_json::from_str::<Lock>(&t) {
            Ok(l) => {
                out.extend(lock_mismatches(&l, &sums));
                lock = Some(l);
            }
            Err(e) => out.push(finding(
                "bad-lock",
                &format!("data/{}", crate::store::lockfile::LOCK_FILE),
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
            out.push(finding(
                "missing-file",
                &format!("data/{}", crate::store::lockfile::LOCK_FILE),
                "the release has records of executions but no lock: nothing ties its outputs to them",
            ));
        }
        out.extend(result_input_checks(c, a));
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
            report.warnings.extend(keys.warnings);
        }
        let drawer = drawer_checks(c, lock.as_ref(), a);
        out.extend(drawer.errors);
        report.disclosed = drawer.disclosed;
        out.extend(disclosure_count(a, report.disclosed.len()));
        out.extend(table_checks(c, a));
        out.extend(split_checks(c, a));
        report.checked.split_lists = c.splits.len();
        report.checked.tables = c
            .stages
            .iter()
            .filter(|s| s.kind() == StageKind::Table)
            .filter(|s| s.outs.get("tex").is_some_and(|t| a.payload(t).is_some()))
            .count();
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
        out.push(finding(
            "recompute-unavailable",
            &format!("data/{}", crate::project::loader::ROOT_FILE),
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
                out.push(finding(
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
                let present = present(a, &ledger, campaign.as_ref());
                let verdicts = checklist::evaluate(&list, &present);
                for v in &verdicts {
                    if !v.missing.is_empty() {
                        out.push(finding(
                            "checklist-unsatisfied",
                            &format!("data/{}#{}", checklist::CHECKLIST, v.id),
                            format!(
                                "item `{}` is not satisfied: nothing archived for {}",
                                v.id,
                                v.missing
                                    .iter()
                                    .map(|m| format!("`{m}`"))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        ));
                    }
                }
                report.checklist = Some(
                    verdicts
                        .into_iter()
                        .map(|v| ItemReport {
                            satisfied: v.missing.is_empty(),
                            id: v.id,
                            text: v.text,
                            missing: v.missing,
                        })
                        .collect(),
                );
            }
            Err(e) => out.push(finding(
                "bad-checklist",
                &format!("data/{}", checklist::CHECKLIST),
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
    for (what, section) in [
        ("preregistration", &d.preregs),
        ("amendment", &d.amendments),
        ("invalidation", &d.invalidations),
    ] {
        for (id, decision) in section {
            if let Some(e) = ledger.frozen(id)
                && e.body.get("declaration") != Some(&decision.declaration)
            {
                out.push(finding(
                    "frozen-edited",
                    &format!("{what} `{id}`"),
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
        out.push(finding("frozen-edited", &subject, diag.message));
    }
    for diag in crate::ledger::rules::check_blind(c) {
        out.push(finding("rule-R6", "blind run", diag.message));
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
                out.push(finding(
                    "sealed-file",
                    &format!("data/{path}"),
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
            (None, _) => out.push(finding(
                "template-mismatch",
                path,
                format!("dossier {version} has no built-in template `{name}`: verify with the dossier version that packed the release"),
            )),
            (Some(own), Some(bytes)) if own.as_bytes() == bytes => {}
            (Some(_), _) => out.push(finding(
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
            out.push(finding(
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
                        out.push(finding(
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
            None => out.push(finding(
                "seal-missing",
                &subject,
                format!(
                    "unsealed by `{id}` (ledger entry {}) but not archived: nobody can check the commitment",
                    unseal.seq
                ),
            )),
            Some(b) if crate::ledger::chain::seal_commitment(&nonce, &b) != seal.digest => out.push(finding(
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
        .filter(|f| f.rule != "ledger")
        .map(|f| finding(&format!("rule-{}", f.rule), &f.subject, f.message))
        .collect();
    out.extend(record_checks(c, a));
    out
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
        .map(|(subject, why)| finding("bad-record", &format!("data/{subject}"), why))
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
        errors: drawer
            .errors
            .into_iter()
            .map(|f| finding(&format!("rule-{}", f.rule), &f.subject, f.message))
            .collect(),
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
        finding(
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
        .filter(|s| s.kind() == StageKind::Table)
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
            out.push(finding(
                "undeclared-table",
                path,
                format!(
                    "a rendered table's sidecar, but no declared table renders `{}`: it cannot be re-rendered, so it is not checked",
                    rel.trim_end_matches(".json")
                ),
            ));
        }
    }
    for s in c.stages.iter().filter(|s| s.kind() == StageKind::Table) {
        let (Some(tex), Some(sidecar)) = (s.outs.get("tex"), s.outs.get("sidecar")) else {
            continue;
        };
        if a.payload(tex).is_none() {
            continue;
        }
        let text = match a.text(sidecar) {
            Ok(Some(t)) => t,
            Ok(None) => {
                out.push(finding(
                    "missing-sidecar",
                    &format!("data/{sidecar}"),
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
                out.push(finding(
                    "bad-sidecar",
                    &format!("data/{sidecar}"),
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
                None => out.push(finding(
                    "unresolved-sidecar",
                    &format!("data/{sidecar}"),
                    format!(
                        "a cell comes from audit `{audit}`, whose result `{result}` is not archived"
                    ),
                )),
                Some(f) => {
                    if let Some(h) = hash
                        && !h.eq_ignore_ascii_case(&f.sums.sha256)
                    {
                        out.push(finding(
                            "sidecar-mismatch",
                            &format!("data/{result}"),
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

/// What the archive holds, for the checklist.
fn present(a: &Archived, ledger: &Ledger, c: Option<&Campaign>) -> checklist::Present {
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
                .filter(|s| s.kind() == StageKind::Table)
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
    checklist::Present { files, kinds }
}

/// The payload paths the audits and tables read that the first pass did not hold: every
/// file source of an audit, every project template of a table (a directory: every file under
/// it). The audit results they read are control files, always held.
fn unheld_inputs(c: &Campaign, a: &Archived) -> BTreeSet<String> {
    let mut want = BTreeSet::new();
    for s in &c.stages {
        if s.kind() == StageKind::Run {
            continue;
        }
        for dep in &s.deps {
            let dep = crate::project::validator::normalize(dep);
            let file = format!("data/{dep}");
            let dir = format!("data/{dep}/");
            let under = a
                .files
                .range(dir.clone()..)
                .take_while(|(p, _)| p.starts_with(&dir));
            for (p, f) in a.files.range(file.clone()..=file.clone()).chain(under) {
                if f.bytes.is_none() {
                    want.insert(p.clone());
                }
            }
        }
    }
    want
}

/// Copies the wanted files into the spool on a second pass, hashing each (sha256) to compare
/// with the first pass.
struct Fetcher<'a> {
    /// Path inside the bag → its size on the first pass (no more is written).
    want: BTreeMap<String, u64>,
    spool: &'a Path,
    got: BTreeMap<String, Sha256>,
    current: Option<(String, std::io::BufWriter<std::fs::File>)>,
    failed: Option<(String, std::io::Error)>,
}

impl tar_read::Sink for Fetcher<'_> {
    fn entry(&mut self, e: &Entry) -> Result<(), Reject> {
        let rel = e.path.split_once('/').map(|(_, r)| r).unwrap_or_default();
        if e.kind == Kind::Dir || !self.want.contains_key(rel) || self.failed.is_some() {
            return Ok(());
        }
        // `rel` passed the reader's path checks: relative, no `..`, no link.
        let path = self.spool.join(rel);
        let file = path
            .parent()
            .map_or(Ok(()), std::fs::create_dir_all)
            .and_then(|()| std::fs::File::create(&path));
        match file {
            Ok(f) => {
                self.got.insert(rel.to_owned(), Sha256::new());
                self.current = Some((rel.to_owned(), std::io::BufWriter::new(f)));
            }
            Err(e) => self.failed = Some((rel.to_owned(), e)),
        }
        Ok(())
    }

    fn data(&mut self, chunk: &[u8]) {
        use std::io::Write as _;
        let Some((rel, w)) = &mut self.current else {
            return;
        };
        // Never more than the first pass saw: an archive swapped between the passes cannot
        // fill the disk.
        let left = self.want.get_mut(rel.as_str()).map_or(0, |n| {
            let ok = *n >= chunk.len() as u64;
            *n = n.saturating_sub(chunk.len() as u64);
            u64::from(ok)
        });
        if left == 0 {
            self.failed = Some((
                rel.clone(),
                std::io::Error::other("it is larger than on the first pass over the archive"),
            ));
            self.current = None;
            return;
        }
        if let Some(sha) = self.got.get_mut(rel.as_str()) {
            sha.update(chunk);
        }
        if let Err(e) = w.write_all(chunk) {
            self.failed = Some((rel.clone(), e));
            self.current = None;
        }
    }

    fn end(&mut self) -> Result<(), Reject> {
        use std::io::Write as _;
        if let Some((rel, mut w)) = self.current.take()
            && let Err(e) = w.flush()
        {
            self.failed = Some((rel, e));
        }
        Ok(())
    }
}

/// The private directories `--recompute` copies files into, removed on Ctrl-C or SIGTERM.
static SPOOLS: std::sync::Mutex<Vec<std::path::PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Makes an interrupt remove every spool before the process exits (130), once per process.
fn clean_spools_on_interrupt() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            let spools = SPOOLS.lock().unwrap_or_else(|e| e.into_inner());
            for dir in spools.iter() {
                // A file the pass is writing may appear after a first sweep.
                for _ in 0..3 {
                    if std::fs::remove_dir_all(dir).is_ok() || !dir.exists() {
                        break;
                    }
                }
            }
            eprintln!(
                "interrupted: removed the private copy `{}`",
                spools
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join("`, `")
            );
            std::process::exit(130);
        });
    });
}

/// A private temporary directory that holds the files an audit reads and the first pass did
/// not hold; removed when dropped, and on interrupt.
#[derive(Debug)]
pub struct Spool {
    dir: tempfile::TempDir,
}

impl Spool {
    fn new() -> std::io::Result<Spool> {
        clean_spools_on_interrupt();
        let dir = tempfile::Builder::new()
            .prefix("dossier-recompute")
            .tempdir()?;
        SPOOLS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(dir.path().to_path_buf());
        Ok(Spool { dir })
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for Spool {
    fn drop(&mut self) {
        SPOOLS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|p| p != self.dir.path());
    }
}

/// `--recompute` on a file: copies what the audits and tables read and the first pass did not
/// hold into a private [`Spool`], in a second pass, at most `max_spool` bytes; the bytes must be
/// those the first pass hashed (`archive-changed`). Only one input file at a time is then in
/// memory.
fn fetch_needed(
    c: &Campaign,
    a: &mut Archived,
    opts: &Options,
    reopen: Option<Reopen<'_>>,
) -> Vec<Finding> {
    let want = unheld_inputs(c, a);
    let Some(reopen) = reopen.filter(|_| !want.is_empty()) else {
        return Vec::new();
    };
    let bytes: u64 = want
        .iter()
        .filter_map(|p| a.files.get(p))
        .map(|f| f.sums.size)
        .sum();
    if bytes > opts.max_spool {
        a.unfetched = Some(format!(
            "not copied: the audits read more than `--max-spool` ({} bytes)",
            opts.max_spool
        ));
        let first = want.iter().next().cloned().unwrap_or_default();
        return vec![finding(
            "recompute-unavailable",
            &first,
            format!(
                "the audits read {bytes} bytes of files too large to hold in memory ({} files, this one first), more than the {}-byte cap on the private temporary copy; raise `--max-spool` to recompute them",
                want.len(),
                opts.max_spool
            ),
        )];
    }
    let spool = match Spool::new() {
        Ok(s) => s,
        Err(e) => {
            return vec![finding(
                "recompute-unavailable",
                "",
                format!("cannot create a private temporary directory: {e}"),
            )];
        }
    };
    let mut fetcher = Fetcher {
        want: want
            .iter()
            .map(|p| (p.clone(), a.files.get(p).map_or(0, |f| f.sums.size)))
            .collect(),
        spool: spool.path(),
        got: BTreeMap::new(),
        current: None,
        failed: None,
    };
    let pass = reopen().map_err(|e| e.to_string()).and_then(|input| {
        tar_read::read(input, &opts.limits, &mut fetcher)
            .map(|_| ())
            .map_err(|r| r.message)
    });
    if let Err(why) = pass {
        return vec![finding(
            "archive-changed",
            "",
            format!("the archive no longer reads as it did on the first pass: {why}"),
        )];
    }
    if let Some((rel, e)) = fetcher.failed {
        return vec![finding(
            "recompute-unavailable",
            &rel,
            format!("cannot copy it into the private temporary directory: {e}"),
        )];
    }
    let mut out = Vec::new();
    for (path, sha) in fetcher.got {
        if a.files
            .get(&path)
            .is_some_and(|f| hex::encode(sha.finalize()) != f.sums.sha256)
        {
            out.push(finding(
                "archive-changed",
                &path,
                "its bytes changed between the two passes over the archive",
            ));
            let _ = std::fs::remove_file(spool.path().join(&path));
        }
    }
    a.spool = Some(Arc::new(spool));
    out
}

/// Every generated split list must be the split recomputed from the archived manifests and
/// sources (`split-mismatch`): cheap, so every verify does it.
fn split_checks(campaign: &Campaign, a: &Archived) -> Vec<Finding> {
    let mut out = Vec::new();
    for (name, split) in &campaign.splits {
        let path = crate::project::template::split_path(name);
        match a.payload(&path) {
            None => out.push(finding(
                "missing-file",
                &format!("data/{path}"),
                format!("the list of split `{name}` is not archived"),
            )),
            Some(f) => {
                let want = split.listing();
                let want_sha = hex::encode(Sha256::digest(want.as_bytes()));
                if f.sums.sha256 != want_sha {
                    out.push(finding(
                        "split-mismatch",
                        &format!("data/{path}"),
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
/// byte for byte (`table-mismatch`).
fn rerender_checks(
    c: &Campaign,
    a: &Archived,
    ledger: &Ledger,
    statuses: &crate::ledger::rules::Statuses,
    markers: &BTreeMap<crate::project::manifest::Status, String>,
) -> Vec<Finding> {
    let mut out = Vec::new();
    for stage in c.stages.iter().filter(|s| s.kind() == StageKind::Table) {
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
fn rerender<T: Tree + ?Sized>(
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
            return vec![finding(
                "recompute-failed",
                &format!("data/{tex}"),
                format!("table `{}` could not be re-rendered: {why}", stage.id),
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
            out.push(finding(
                "table-mismatch",
                &format!("data/{rel}"),
                format!(
                    "table `{}` re-rendered from {from} differs from the archived file{at}",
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

/// Stage 4, `--recompute`: every audit is recomputed from the archived artifacts and must equal its archived result field for field (numbers within
/// 1e-12 relative: another platform's libm may differ in the last bit; `recompute-mismatch`);
/// every table is re-rendered from the recomputed results and must equal the archived `.tex`
/// and sidecar byte for byte (`table-mismatch`). Everything is computed in memory: a
/// recomputed result stands in for the archived one for what reads it next.
pub fn recompute(
    campaign: &Campaign,
    a: &Archived,
    ledger: &Ledger,
    statuses: &crate::ledger::rules::Statuses,
    markers: &BTreeMap<crate::project::manifest::Status, String>,
) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut tree = crate::base::tree::Overlay::new(a);
    for &i in &campaign.order {
        let stage = &campaign.stages[i];
        match stage.kind() {
            StageKind::Run => {}
            StageKind::Audit => {
                let job = crate::audit::job::Job::new(campaign, stage, statuses.stages[i]);
                let subject = format!("data/{}", job.result);
                let archived: Option<serde_json::Value> = a
                    .payload(&job.result)
                    .and_then(|f| f.bytes.as_ref())
                    .and_then(|b| serde_json::from_slice(b).ok());
                match job.compute(&tree) {
                    Err(why) => out.push(finding(
                        "recompute-failed",
                        &subject,
                        format!("audit `{}` could not be recomputed: {why}", stage.id),
                    )),
                    Ok(value) => {
                        match &archived {
                            None => out.push(finding(
                                "missing-file",
                                &subject,
                                format!("the result of audit `{}` is not archived", stage.id),
                            )),
                            Some(old) => {
                                if let Some(at) = result_difference(old, &value) {
                                    out.push(finding(
                                        "recompute-mismatch",
                                        &subject,
                                        format!(
                                            "audit `{}` recomputed from the archived artifacts differs at {at}",
                                            stage.id
                                        ),
                                    ));
                                }
                            }
                        }
                        let mut text = serde_json::to_string_pretty(&value).unwrap_or_default();
                        text.push('\n');
                        tree.written.insert(job.result.clone(), text.into_bytes());
                    }
                }
            }
            StageKind::Table => out.extend(rerender(
                &tree,
                campaign,
                stage,
                statuses,
                ledger,
                markers,
                a,
                "recomputed results",
            )),
        }
    }
    out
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

/// Every locked stage's key recomputed from the archive: its command, params and outputs from
/// the archived manifests, the blake3 of every dependency as archived, its splits recomputed,
/// the preregistration digest and effective status from the archived ledger, and the values
/// of the declared environment variables the lock records. A key that differs (`stale-stage`)
/// means the archived results were not produced from the archived inputs: the release is stale,
/// or something it holds was edited. The lock's key is the one its successful `ended` record
/// carries (checked with the file drawer).
/// What the semantic checks judge the archived campaign by: the effective statuses under the
/// archived ledger, and what the archived `dossier.yaml` declares.
struct Judged<'a> {
    statuses: &'a crate::ledger::rules::Statuses,
    markers: &'a BTreeMap<crate::project::manifest::Status, String>,
    /// The declared `env:` variables.
    env: &'a [crate::base::source::Sp<String>],
}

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
                v.findings.push(finding(
                    "stale-stage",
                    &format!("data/{}", crate::store::lockfile::LOCK_FILE),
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
            v.findings.push(finding(
                "stale-stage",
                &format!("data/{}", crate::store::lockfile::LOCK_FILE),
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
                v.findings.push(finding(
                    "missing-file",
                    &format!("data/{rel}"),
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
            StageKind::Table => {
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
        let mut cmd = crate::run::executor::command(stage);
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
        let prereg = crate::run::executor::prereg_digest(stage, ledger);
        let status = (stage.kind() != StageKind::Run)
            .then(|| crate::ledger::rules::status_str(statuses.stages[i]));
        let key = crate::run::executor::KeyInput {
            format: crate::store::lockfile::FORMAT_VERSION,
            cmd: &cmd,
            params: &params,
            deps: &deps,
            splits: &splits,
            env: &env,
            outs: &stage.outs,
            prereg_digest: prereg.as_deref(),
            status,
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
        v.findings.push(finding(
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
fn stage_records(a: &Archived, id: &str) -> Vec<crate::store::record::Line> {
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
        finding(
            "bad-record",
            &format!("data/{rel}"),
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
                out.push(finding(
                    "stale-stage",
                    &format!("data/{rel}"),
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

/// Where an archived result and its recomputation differ, with both values: the result's own
/// fields first, then what it names of its inputs (`inputs`: the hashes of what it read, so a
/// changed input is named after the numbers it moved).
fn result_difference(archived: &serde_json::Value, now: &serde_json::Value) -> Option<String> {
    let strip = |v: &serde_json::Value| {
        let mut v = v.clone();
        if let Some(m) = v.as_object_mut() {
            m.remove("inputs");
        }
        v
    };
    let (at, pointer) = first_difference(&strip(archived), &strip(now), "", "")
        .or_else(|| first_difference(archived, now, "", ""))?;
    let show = |v: &serde_json::Value| {
        let text = v
            .pointer(&pointer)
            .map_or_else(|| "(absent)".to_owned(), |x| x.to_string());
        if text.chars().count() > 80 {
            format!("{}…", text.chars().take(80).collect::<String>())
        } else {
            text
        }
    };
    Some(format!(
        "`{at}`: archived {}, recomputed {}",
        show(archived),
        show(now)
    ))
}

/// The first path at which two results differ (numbers within 1e-12 relative), if any: as
/// shown (`a.b[2]`) and as a JSON pointer (`/a/b/2`, which keys with dots or slashes need).
fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    at: &str,
    ptr: &str,
) -> Option<(String, String)> {
    use serde_json::Value as V;
    let here = || {
        let shown = if at.is_empty() { "(the result)" } else { at };
        (shown.to_owned(), ptr.to_owned())
    };
    match (a, b) {
        (V::Number(x), V::Number(y)) => {
            let (x, y) = (x.as_f64()?, y.as_f64()?);
            let scale = x.abs().max(y.abs()).max(f64::MIN_POSITIVE);
            ((x - y).abs() / scale > 1e-12).then(here)
        }
        (V::Object(x), V::Object(y)) => {
            for k in x.keys().chain(y.keys()) {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                let pointer = format!("{ptr}/{}", k.replace('~', "~0").replace('/', "~1"));
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => {
                        if let Some(d) = first_difference(p, q, &path, &pointer) {
                            return Some(d);
                        }
                    }
                    _ => return Some((path, pointer)),
                }
            }
            None
        }
        (V::Array(x), V::Array(y)) => {
            if x.len() != y.len() {
                return Some(here());
            }
            x.iter().zip(y).enumerate().find_map(|(i, (p, q))| {
                first_difference(p, q, &format!("{}[{i}]", here().0), &format!("{ptr}/{i}"))
            })
        }
        _ => (a != b).then(here),
    }
}
