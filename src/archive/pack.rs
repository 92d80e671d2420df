//! The packer: `dossier pack` writes the release archive, a BagIt bag in a deterministic tar.
//!
//! What goes in `data/`, every path relative to the project root: `dossier.yaml`,
//! the manifests, `templates/` and `schemas/`, the ledger, the lock, `records/`, every output
//! the lock records, every external artifact, every file a preregistration, amendment or
//! invalidation names, split `file:` sources and the generated split lists
//! (`.dossier/splits/NAME.txt`, written from the campaign, not read from disk), run
//! dependencies inside the project, audit results, rendered tables and their sidecars, unsealed
//! files, `archive/checklist.yaml`, and what `release.include` matches (less `release.exclude`,
//! which applies to those matches only). A file still sealed in the ledger is never packed.
//!
//! The tar is deterministic: entries in byte order of their paths (the top-level directory
//! `NAME-VERSION/`, `bag-info.txt`, `bagit.txt`, the payload, then the manifests), POSIX ustar
//! headers with mtime `SOURCE_DATE_EPOCH` (else [`DEFAULT_EPOCH`]), uid/gid 0, no user or group
//! names, modes 0644/0755, and no PAX headers at all. A path too long for ustar's name and
//! prefix fields gets a GNU `L` long-name entry (what the `tar` crate writes), whose header
//! name is a truncation of the path; the verifier accepts exactly that. gzip (for an `--out`
//! ending in `.gz` or `.tgz`) has no name, mtime 0 and OS 255. Each payload file is read once:
//! its sha256 and sha512 are computed on two threads as its bytes go into the tar.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use sha2::{Digest as _, Sha256, Sha512};

use super::bagit::{self, Sums};
use super::checklist;
use super::layout::base_name;
use crate::ledger::chain::{Kind, Ledger};
use crate::project::campaign::{Campaign, StageKind};
use crate::project::loader::Project;
use crate::render::latex::PLACEHOLDER;

/// The mtime of every entry when `SOURCE_DATE_EPOCH` is unset: 1980-01-01T00:00:00Z.
pub const DEFAULT_EPOCH: u64 = 315_532_800;
const CHUNK: usize = 1 << 20;

/// How to pack.
#[derive(Debug, Clone, Default)]
pub struct Options {
    pub out: Option<PathBuf>,
    pub allow_placeholders: bool,
    /// Pack although stages are stale (as `dossier status` judges them).
    pub allow_stale: bool,
    /// Pack although `dossier verify` would report findings of the archive.
    pub allow_findings: bool,
    /// Seconds since the epoch for every mtime and the Bagging-Date.
    pub epoch: u64,
}

/// The epoch from `SOURCE_DATE_EPOCH`, else [`DEFAULT_EPOCH`]; an unreadable value is an error.
pub fn epoch_from_env() -> Result<u64, String> {
    match std::env::var("SOURCE_DATE_EPOCH") {
        Ok(v) => v.trim().parse().map_err(|_| {
            format!("`SOURCE_DATE_EPOCH` is `{v}`, not a number of seconds since 1970")
        }),
        Err(_) => Ok(DEFAULT_EPOCH),
    }
}

/// What was written.
#[derive(Debug, Clone)]
pub struct Packed {
    pub path: PathBuf,
    pub identity_file: PathBuf,
    /// sha256 of the uncompressed tar.
    pub identity: String,
    pub files: usize,
    pub bytes: u64,
    /// Warnings (no checklist, skipped sealed files).
    pub warnings: Vec<String>,
    /// How many failed or killed executions the packed records disclose (R7).
    pub disclosed: usize,
}

/// Where a payload file's bytes come from.
#[derive(Debug, Clone)]
enum Source {
    Disk { executable: bool },
    Generated(Vec<u8>),
}

/// The payload being collected, with the problems found on the way.
struct Payload<'a> {
    root: &'a Path,
    files: BTreeMap<String, Source>,
    problems: Vec<String>,
    skip: BTreeSet<String>,
}

impl Payload<'_> {
    /// Adds `rel` if it is a regular file or a directory (every file under it); `required`:
    /// its absence is a problem.
    fn add(&mut self, rel: &str, required: Option<&str>) {
        let rel = crate::project::validator::normalize(rel);
        if rel.is_empty() || self.skip.contains(&rel) {
            return;
        }
        let full = self.root.join(&rel);
        let meta = match std::fs::symlink_metadata(&full) {
            Ok(m) => m,
            Err(_) => {
                if let Some(why) = required {
                    self.problems.push(format!("`{rel}` is missing ({why})"));
                }
                return;
            }
        };
        if meta.file_type().is_symlink() {
            self.problems
                .push(format!("`{rel}` is a symbolic link, which is never packed"));
        } else if meta.is_file() {
            self.files.insert(
                rel,
                Source::Disk {
                    executable: is_executable(&meta),
                },
            );
        } else if meta.is_dir() {
            match crate::store::hashing::list_tree(&full) {
                Ok(list) => {
                    for f in list {
                        let child = format!("{rel}/{f}");
                        if self.skip.contains(&child) {
                            continue;
                        }
                        match std::fs::metadata(self.root.join(&child)) {
                            Ok(m) => {
                                self.files.insert(
                                    child,
                                    Source::Disk {
                                        executable: is_executable(&m),
                                    },
                                );
                            }
                            Err(e) => self.problems.push(format!("cannot read `{child}`: {e}")),
                        }
                    }
                }
                Err(e) => self.problems.push(format!("cannot pack `{rel}`: {e}")),
            }
        } else {
            self.problems
                .push(format!("`{rel}` is not a regular file or directory"));
        }
    }
}

#[cfg(unix)]
fn is_executable(meta: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::PermissionsExt;
    meta.permissions().mode() & 0o111 != 0
}

#[cfg(not(unix))]
fn is_executable(_: &std::fs::Metadata) -> bool {
    false
}

/// Files still sealed: a seal's path whose seal the ledger has not opened.
pub(crate) fn still_sealed(c: &Campaign, ledger: &Ledger) -> Vec<String> {
    c.decisions
        .seals
        .iter()
        .filter(|(id, _)| ledger.find(Kind::Unseal, id).is_none())
        .filter_map(|(_, d)| {
            d.files
                .first()
                .map(|f| crate::project::validator::normalize(f))
        })
        .collect()
}

fn under(path: &str, dir: &str) -> bool {
    path == dir || path.starts_with(&format!("{dir}/"))
}

fn collect(
    root: &Path,
    project: &Project,
    c: &Campaign,
    ledger: &Ledger,
    lock: &crate::store::lockfile::Lock,
    skip: BTreeSet<String>,
) -> (BTreeMap<String, Source>, Vec<String>, Vec<String>) {
    let mut p = Payload {
        root,
        files: BTreeMap::new(),
        problems: Vec::new(),
        skip,
    };
    let mut warnings = Vec::new();
    p.add(crate::project::loader::ROOT_FILE, Some("the project file"));
    for (_, f) in crate::project::loader::read(root).sources.files() {
        p.add(&f.display, Some("a manifest"));
    }
    for dir in ["templates", "schemas", crate::store::record::RECORDS_DIR] {
        p.add(dir, None);
    }
    p.add(crate::ledger::chain::LEDGER_FILE, None);
    p.add(crate::store::lockfile::LOCK_FILE, None);
    p.add(checklist::CHECKLIST, None);
    for (stage, entry) in &lock.stages {
        for out in entry.outs.values() {
            p.add(
                &out.path,
                Some(&format!("an output the lock records for `{stage}`")),
            );
        }
    }
    let decisions = &c.decisions;
    for (what, section) in decisions.frozen_sections() {
        for (id, d) in section {
            for f in &d.files {
                p.add(f, Some(&format!("named by {what} `{id}`")));
            }
        }
    }
    for entry in &ledger.entries {
        if matches!(entry.kind, Kind::Freeze | Kind::Amend | Kind::Invalidate) {
            for f in entry.files().keys() {
                p.add(f, Some(&format!("frozen by `{}`", entry.id)));
            }
        }
    }
    for (id, d) in &decisions.artifacts {
        let recorded = ledger.find(Kind::Record, id).is_some();
        for f in &d.files {
            p.add(
                f,
                recorded.then_some(format!("artifact `{id}` is recorded in the ledger").as_str()),
            );
        }
    }
    for (id, d) in &decisions.seals {
        if ledger.find(Kind::Unseal, id).is_some() {
            for f in &d.files {
                p.add(f, Some(&format!("the unsealed file of `{id}`")));
            }
        }
    }
    // Whatever validation read (split sources, texts, templates).
    for path in c.consulted.keys() {
        p.add(path, None);
    }
    for s in &c.stages {
        match s.kind() {
            StageKind::Run => {
                for d in &s.deps {
                    let d = crate::project::validator::normalize(d);
                    if !d.starts_with(".dossier/") && !d.is_empty() {
                        p.add(&d, None);
                    }
                }
            }
            StageKind::Audit => {
                p.add(&crate::project::campaign::audit_result_path(&s.id), None);
                for d in &s.deps {
                    p.add(d, None);
                }
            }
            StageKind::Table | StageKind::Figure => {
                if let Some(t) = s.template() {
                    p.add(t, None);
                }
                for key in ["tex", "sidecar"] {
                    if let Some(path) = s.outs.get(key) {
                        p.add(path, None);
                    }
                }
            }
        }
    }
    let release = project
        .manifests
        .iter()
        .find_map(|(_, m)| m.release.as_ref());
    if let Some(r) = release
        && !r.value.include.is_empty()
    {
        let build = |globs: &[crate::base::source::Sp<String>]| {
            let mut set = globset::GlobSetBuilder::new();
            for g in globs {
                if let Ok(g) = globset::GlobBuilder::new(&g.value)
                    .literal_separator(true)
                    .build()
                {
                    set.add(g);
                }
            }
            set.build().unwrap_or_else(|_| globset::GlobSet::empty())
        };
        let include = build(&r.value.include);
        let exclude = build(&r.value.exclude);
        for f in project_files(root) {
            if include.is_match(&f) && !exclude.is_match(&f) {
                p.add(&f, None);
            }
        }
    }
    // Generated split lists, exactly as `split()` hands them to commands.
    for (name, split) in &c.splits {
        p.files.insert(
            crate::project::template::split_path(name),
            Source::Generated(split.listing().into_bytes()),
        );
    }
    // The built-in templates the tables used, as this build of dossier has them.
    for s in &c.stages {
        if s.kind().is_rendered()
            && let Some(name) = s.template()
            && let Some(source) = crate::project::builtins::builtin(name)
        {
            p.files.insert(
                crate::project::builtins::archived_path(name),
                Source::Generated(source.as_bytes().to_vec()),
            );
        }
    }
    let sealed = still_sealed(c, ledger);
    p.files.retain(|path, _| {
        let keep = !sealed.iter().any(|s| under(path, s));
        if !keep {
            warnings.push(format!("`{path}` is still sealed and is not packed"));
        }
        keep
    });
    if !root.join(checklist::CHECKLIST).is_file() {
        warnings.push(format!(
            "no `{}`: the archive declares no reproducibility statement to check",
            checklist::CHECKLIST
        ));
    }
    (p.files, p.problems, warnings)
}

/// Every regular file of the project outside `.git/`, `.dossier/` and `target/`, relative.
fn project_files(root: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![String::new()];
    while let Some(rel) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(root.join(&rel)) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let child = if rel.is_empty() {
                name.clone()
            } else {
                format!("{rel}/{name}")
            };
            let Ok(ty) = e.file_type() else { continue };
            if ty.is_dir() {
                if rel.is_empty() && matches!(name.as_str(), ".git" | ".dossier" | "target") {
                    continue;
                }
                stack.push(child);
            } else if ty.is_file() {
                out.push(child);
            }
        }
    }
    out.sort();
    out
}

/// Writes the release archive of the project.
pub fn pack(
    root: &Path,
    project: &Project,
    c: &Campaign,
    opts: &Options,
) -> Result<Packed, Vec<String>> {
    let mut ledger = crate::ledger::chain::Ledger::load(root).map_err(|e| vec![e.to_string()])?;
    if let Err(e) = ledger.verify() {
        return Err(vec![e.to_string()]);
    }
    let lock = crate::store::lockfile::Lock::load(root).map_err(|e| vec![e.to_string()])?;
    // The archived lock is `dossier.lock` as it is on disk: what an interrupted run left in the
    // journal would be missing from it, and the verifier would find those stages unlocked.
    if lock.pending {
        return Err(vec![format!(
            "an interrupted run left successes in `{}` that `{}` does not hold yet; run `dossier run` to settle them, then pack",
            crate::store::lockfile::JOURNAL,
            crate::store::lockfile::LOCK_FILE
        )]);
    }
    // What is stale would be released as it was last computed: refused, but the archive is
    // still written to a temp file and verified below, so every refusal is named at once.
    let stale = if opts.allow_stale {
        Vec::new()
    } else {
        stale_stages(root, project, c).map_err(|e| vec![e])?
    };
    // The records and the lock as released are bound into the chain (no entry when the last
    // checkpoint already covers them, so packing twice gives the same archive).
    crate::ledger::checkpoint::append_if_changed(
        root,
        &mut ledger,
        &crate::base::clock::SystemClock,
        &crate::ledger::git::SystemGit::new(root),
    )
    .map_err(|e| vec![e.to_string()])?;
    let base = base_name(project);
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| root.join(format!("{base}.tar")));
    let gzip = {
        let name = out.to_string_lossy();
        name.ends_with(".gz") || name.ends_with(".tgz")
    };
    let identity_file = identity_path(&out);
    let mut skip = BTreeSet::new();
    for p in [&out, &identity_file] {
        if let Ok(rel) = p.strip_prefix(root) {
            skip.insert(rel.to_string_lossy().replace('\\', "/"));
        }
    }
    let (files, mut problems, mut warnings) = collect(root, project, c, &ledger, &lock, skip);
    // R7: the failed and killed executions the records disclose are counted in bag-info.txt;
    // a record the verifier will find hidden or missing is said now.
    let records = |stage: &str| {
        crate::store::record::path(root, stage)
            .exists()
            .then(|| crate::store::record::read(root, stage).unwrap_or_default())
    };
    let drawer = crate::ledger::rules::file_drawer(c, Some(&lock), &records, &|_, _| false);
    for f in &drawer.errors {
        warnings.push(format!(
            "{} (R7); `dossier verify` will report it",
            f.message
        ));
    }
    let disclosed = drawer.disclosed.len();
    // Names (RFC 8493) and collisions.
    for path in files.keys() {
        if let Some(why) = bagit::name_problem(path) {
            problems.push(format!(
                "cannot pack `{}`: its name {why}",
                path.escape_debug()
            ));
        }
    }
    for (a, b) in bagit::collisions(files.keys().map(String::as_str)) {
        problems.push(format!(
            "cannot pack both `{a}` and `{b}`: their names collide under Unicode normalization or case folding"
        ));
    }
    // Placeholders.
    for s in c.stages.iter().filter(|s| s.kind().is_rendered()) {
        if let Some(tex) = s.outs.get("tex")
            && let Ok(text) = std::fs::read_to_string(root.join(tex))
        {
            let n = text.matches(PLACEHOLDER).count();
            if n > 0 && !opts.allow_placeholders {
                problems.push(format!(
                    "table `{}` (`{tex}`) has {n} placeholder{} where a value is missing; run its audits, or pass `--allow-placeholders`",
                    s.id,
                    if n == 1 { "" } else { "s" }
                ));
            }
        }
    }
    if let Ok(text) = std::fs::read_to_string(root.join(checklist::CHECKLIST))
        && let Err(e) = checklist::parse(&text)
    {
        problems.push(e);
    }
    if !problems.is_empty() {
        return Err(stale.into_iter().chain(problems).collect());
    }
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let head = ledger.head();
    // What the author told pack to let through is said in the release itself.
    let allowed: Vec<&str> = [
        (opts.allow_stale, "--allow-stale"),
        (opts.allow_findings, "--allow-findings"),
        (opts.allow_placeholders, "--allow-placeholders"),
    ]
    .into_iter()
    .filter_map(|(on, flag)| on.then_some(flag))
    .collect();
    let stated = Stated {
        head: &head,
        disclosed,
        allowed: allowed.join(" "),
    };
    let written = write(root, &base, &files, &stated, opts.epoch, gzip, dir)
        .map_err(|e| vec![format!("cannot write `{}`: {e}", out.display())])?;
    // The packed bytes must be what the lock and the ledger recorded.
    let sums = &written.sums;
    let stale_count = stale.len();
    let mut problems = stale;
    for m in super::verify::lock_mismatches(&lock, sums) {
        problems.push(format!(
            "{}; run `dossier run` (or `dossier checkout`) before packing",
            m.message
        ));
    }
    for m in super::verify::frozen_mismatches(&ledger, sums) {
        problems.push(m.message);
    }
    for m in super::verify::artifact_mismatches(&ledger, sums) {
        problems.push(m.message);
    }
    // The reviewer's check, run on the archive as written: a release that would not verify
    // is not released (the tables' placeholders were judged above).
    if problems.len() == stale_count && !(opts.allow_findings && opts.allow_placeholders) {
        let report = std::fs::File::open(written.temp.path())
            .map(|f| {
                super::verify::verify(io::BufReader::new(f), &super::verify::Options::default())
            })
            .map_err(|e| {
                vec![format!(
                    "cannot read back `{}`: {e}",
                    written.temp.path().display()
                )]
            })?;
        for f in report.findings {
            let flag = if f.code == "placeholder" {
                if opts.allow_placeholders {
                    continue;
                }
                "--allow-placeholders"
            } else if f.code == "stale-stage" {
                // What `status` judges stale (reported above), seen again from the archive;
                // let through, it is said, since the release will not verify.
                if opts.allow_stale || opts.allow_findings {
                    warnings.push(format!(
                        "`dossier verify` will report error[stale-stage]: {}",
                        f.message
                    ));
                    continue;
                }
                if stale_count > 0 {
                    continue;
                }
                "--allow-stale"
            } else {
                if opts.allow_findings {
                    continue;
                }
                "--allow-findings"
            };
            let subject = if f.subject.is_empty() {
                String::new()
            } else {
                format!(" `{}`", f.subject)
            };
            problems.push(format!(
                "`dossier verify` would report error[{}]{subject}: {}; fix it, or pass `{flag}`",
                f.code, f.message
            ));
        }
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    written
        .temp
        .persist(&out)
        .map_err(|e| vec![format!("cannot write `{}`: {e}", out.display())])?;
    let archive_name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tar_name = archive_name
        .strip_suffix(".gz")
        .map(str::to_owned)
        .or_else(|| {
            archive_name
                .strip_suffix(".tgz")
                .map(|s| format!("{s}.tar"))
        })
        .unwrap_or(archive_name);
    crate::base::atomic::write(
        &identity_file,
        format!("{}  {tar_name}\n", written.identity).as_bytes(),
    )
    .map_err(|e| vec![format!("cannot write `{}`: {e}", identity_file.display())])?;
    // The identity file is as ordinary a file as the archive: the same mode.
    if let Ok(m) = std::fs::metadata(&out) {
        let _ = std::fs::set_permissions(&identity_file, m.permissions());
    }
    Ok(Packed {
        path: out,
        identity_file,
        identity: written.identity,
        files: files.len(),
        bytes: written.bytes,
        warnings,
        disclosed,
    })
}

/// What `dossier report` shows of a working project: the files `pack` would archive, held as
/// the verifier holds an archive's, and the verifier's semantic checks over them — the page a
/// reviewer would get, before anything is packed. What `pack` would refuse is returned beside
/// (its warnings too); nothing is written.
pub fn preview(root: &Path, project: &Project, c: &Campaign) -> Result<Preview, String> {
    let ledger = crate::ledger::chain::Ledger::load(root).map_err(|e| e.to_string())?;
    let lock = crate::store::lockfile::Lock::load(root).map_err(|e| e.to_string())?;
    let (mut files, collected, warnings) =
        collect(root, project, c, &ledger, &lock, BTreeSet::new());
    // The checkpoint `pack` would append, in the ledger as it would archive it.
    let checkpoint = crate::ledger::checkpoint::next_if_changed(
        root,
        &ledger,
        &crate::base::clock::SystemClock,
        &crate::ledger::git::SystemGit::new(root),
    )
    .ok()
    .flatten();
    if let Some(e) = checkpoint {
        let mut ledger = ledger.clone();
        ledger.entries.push(e);
        files.insert(
            crate::ledger::chain::LEDGER_FILE.to_owned(),
            Source::Generated(ledger.to_bytes()),
        );
    }
    // What pack refuses before it writes anything, as it says it.
    let mut problems = Vec::new();
    if lock.pending {
        problems.push(format!(
            "an interrupted run left successes in `{}` that `{}` does not hold yet; run `dossier run` to settle them",
            crate::store::lockfile::JOURNAL,
            crate::store::lockfile::LOCK_FILE
        ));
    }
    problems.extend(stale_stages(root, project, c)?);
    problems.extend(collected);
    let mut holder = super::verify::Holder::new(&base_name(project));
    for (rel, source) in &files {
        let bag_path = format!("data/{rel}");
        match source {
            Source::Disk { .. } => {
                let path = root.join(rel);
                let mut f = std::fs::File::open(&path)
                    .map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
                let size = f.metadata().map(|m| m.len()).unwrap_or(0);
                holder
                    .add(&bag_path, size, &mut f)
                    .map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
            }
            Source::Generated(bytes) => holder
                .add(&bag_path, bytes.len() as u64, &mut bytes.as_slice())
                .map_err(|e| format!("cannot hold `{rel}`: {e}"))?,
        }
    }
    let (report, archived) =
        super::verify::examine_unpacked(holder.finish(), &super::verify::Options::default());
    Ok(Preview {
        report,
        archived,
        refusals: problems,
        warnings,
    })
}

/// A working project seen as its release would be ([`preview`]).
pub struct Preview {
    pub report: super::verify::Report,
    pub archived: super::verify::Archived,
    /// What `pack` would refuse besides the findings.
    pub refusals: Vec<String>,
    pub warnings: Vec<String>,
}

/// Every stale stage, as `dossier status` judges it, with its reasons.
fn stale_stages(root: &Path, project: &Project, c: &Campaign) -> Result<Vec<String>, String> {
    let state = crate::run::executor::State::load(root);
    let clock = std::sync::Arc::new(crate::base::clock::SystemClock);
    let mut ex = crate::run::executor::Executor::new(root, c, &project.config, clock, state)
        .map_err(|p| p.0)?;
    let status = ex.status(&[]).map_err(|p| p.0)?;
    Ok(status
        .into_iter()
        .filter(|(_, reasons)| !reasons.is_empty())
        .map(|(i, reasons)| {
            let why: Vec<String> = reasons.iter().map(ToString::to_string).collect();
            format!(
                "stage `{}` is stale ({}); run `dossier run`, or pass `--allow-stale`",
                c.stages[i].id,
                why.join("; ")
            )
        })
        .collect())
}

/// `NAME-VERSION.sha256` beside the archive (its name less `.tar`, `.tar.gz` or `.tgz`).
fn identity_path(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = [".tar.gz", ".tgz", ".tar", ".gz"]
        .iter()
        .find_map(|s| name.strip_suffix(s))
        .unwrap_or(&name);
    out.with_file_name(format!("{stem}.sha256"))
}

struct Written {
    temp: tempfile::NamedTempFile,
    identity: String,
    sums: BTreeMap<String, Sums>,
    bytes: u64,
}

/// The archive file, gzipped or not.
enum Out {
    Plain(io::BufWriter<std::fs::File>),
    Gz(flate2::write::GzEncoder<io::BufWriter<std::fs::File>>),
}

impl Out {
    /// Writes the gzip trailer (if any) and flushes.
    fn finish(self) -> io::Result<()> {
        match self {
            Out::Plain(mut w) => w.flush(),
            Out::Gz(gz) => gz.finish()?.flush(),
        }
    }
}

impl Write for Out {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self {
            Out::Plain(w) => w.write(buf),
            Out::Gz(w) => w.write(buf),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match self {
            Out::Plain(w) => w.flush(),
            Out::Gz(w) => w.flush(),
        }
    }
}

/// sha256 of everything written through it (the uncompressed tar).
struct Hashing<W> {
    inner: W,
    sha: Sha256,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.sha.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// Reads a file in large chunks, hashing each with sha256 and sha512 on two threads.
struct SumReader<R> {
    inner: R,
    buf: Vec<u8>,
    pos: usize,
    len: usize,
    sha256: Sha256,
    sha512: Sha512,
    size: u64,
}

impl<R: Read> SumReader<R> {
    fn new(inner: R) -> Self {
        SumReader {
            inner,
            buf: vec![0; CHUNK],
            pos: 0,
            len: 0,
            sha256: Sha256::new(),
            sha512: Sha512::new(),
            size: 0,
        }
    }

    fn sums(self) -> Sums {
        Sums {
            sha256: hex::encode(self.sha256.finalize()),
            sha512: hex::encode(self.sha512.finalize()),
            size: self.size,
        }
    }
}

/// Both digests of one chunk, on two threads when it is large.
pub(crate) fn update_both(sha256: &mut Sha256, sha512: &mut Sha512, chunk: &[u8]) {
    if chunk.len() >= 1 << 16 {
        std::thread::scope(|s| {
            s.spawn(|| sha256.update(chunk));
            sha512.update(chunk);
        });
    } else {
        sha256.update(chunk);
        sha512.update(chunk);
    }
}

impl<R: Read> Read for SumReader<R> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        if self.pos == self.len {
            let mut n = 0;
            while n < self.buf.len() {
                match self.inner.read(&mut self.buf[n..]) {
                    Ok(0) => break,
                    Ok(k) => n += k,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(e),
                }
            }
            update_both(&mut self.sha256, &mut self.sha512, &self.buf[..n]);
            self.size += n as u64;
            self.pos = 0;
            self.len = n;
            if n == 0 {
                return Ok(0);
            }
        }
        let k = out.len().min(self.len - self.pos);
        out[..k].copy_from_slice(&self.buf[self.pos..self.pos + k]);
        self.pos += k;
        Ok(k)
    }
}

fn header(size: u64, mode: u32, epoch: u64, kind: tar::EntryType) -> tar::Header {
    let mut h = tar::Header::new_ustar();
    h.set_size(size);
    h.set_mode(mode);
    h.set_mtime(epoch);
    h.set_uid(0);
    h.set_gid(0);
    h.set_entry_type(kind);
    h
}

/// What `bag-info.txt` states besides BagIt's own fields.
struct Stated<'a> {
    head: &'a str,
    disclosed: usize,
    /// `pack`'s `--allow-…` flags given (`Dossier-Packed-Allowing`), space-separated.
    allowed: String,
}

/// Writes the tar (gzipped or not) to a temp file in `dir`.
fn write(
    root: &Path,
    base: &str,
    files: &BTreeMap<String, Source>,
    stated: &Stated<'_>,
    epoch: u64,
    gzip: bool,
    dir: &Path,
) -> io::Result<Written> {
    // Temp files are created private (0600); the archive is an ordinary file, so it gets what
    // `File::create` would give (0666 less the umask).
    let mut temp = tempfile::Builder::new();
    temp.prefix(".dossier-pack-");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        temp.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let temp = temp.tempfile_in(dir)?;
    let file = temp.reopen()?;
    let sink = if gzip {
        Out::Gz(
            flate2::GzBuilder::new()
                .mtime(0)
                .operating_system(255)
                .write(io::BufWriter::new(file), flate2::Compression::default()),
        )
    } else {
        Out::Plain(io::BufWriter::new(file))
    };
    let mut builder = tar::Builder::new(Hashing {
        inner: sink,
        sha: Sha256::new(),
    });
    builder.mode(tar::HeaderMode::Deterministic);
    let dir_entry = |b: &mut tar::Builder<_>, path: &str| -> io::Result<()> {
        let mut h = header(0, 0o755, epoch, tar::EntryType::Directory);
        b.append_data(&mut h, format!("{path}/"), io::empty())
    };
    let file_entry = |b: &mut tar::Builder<_>, path: &str, bytes: &[u8]| -> io::Result<()> {
        let mut h = header(bytes.len() as u64, 0o644, epoch, tar::EntryType::Regular);
        b.append_data(&mut h, path, bytes)
    };
    let octets: u64 = {
        let mut total = 0u64;
        for (rel, src) in files {
            total += match src {
                Source::Generated(b) => b.len() as u64,
                Source::Disk { .. } => std::fs::metadata(root.join(rel))?.len(),
            };
        }
        total
    };
    let date =
        humantime::format_rfc3339(std::time::UNIX_EPOCH + std::time::Duration::from_secs(epoch))
            .to_string();
    let mut fields = vec![
        (
            "Bag-Software-Agent",
            format!("dossier {}", env!("CARGO_PKG_VERSION")),
        ),
        ("Bagging-Date", date.get(..10).unwrap_or("").to_owned()),
        ("External-Identifier", base.to_owned()),
        ("Dossier-Ledger-Head", stated.head.to_owned()),
        (bagit::DISCLOSED, stated.disclosed.to_string()),
    ];
    if !stated.allowed.is_empty() {
        fields.push((bagit::ALLOWED, stated.allowed.clone()));
    }
    fields.push((
        "Payload-Oxum",
        bagit::payload_oxum(octets, files.len() as u64),
    ));
    let info = bagit::bag_info(&fields);
    dir_entry(&mut builder, base)?;
    file_entry(
        &mut builder,
        &format!("{base}/{}", bagit::BAG_INFO),
        info.as_bytes(),
    )?;
    file_entry(
        &mut builder,
        &format!("{base}/{}", bagit::BAGIT),
        bagit::BAGIT_TXT.as_bytes(),
    )?;
    // Payload directories and files, in byte order of the full path.
    let mut entries: BTreeMap<String, Option<&str>> = BTreeMap::new();
    entries.insert("data".to_owned(), None);
    for rel in files.keys() {
        let mut dir = String::from("data");
        let parts: Vec<&str> = rel.split('/').collect();
        for c in &parts[..parts.len().saturating_sub(1)] {
            dir.push('/');
            dir.push_str(c);
            entries.insert(dir.clone(), None);
        }
        entries.insert(format!("data/{rel}"), Some(rel.as_str()));
    }
    let mut sums: BTreeMap<String, Sums> = BTreeMap::new();
    let mut bytes = 0u64;
    for (path, rel) in &entries {
        let full = format!("{base}/{path}");
        let Some(rel) = rel else {
            dir_entry(&mut builder, &full)?;
            continue;
        };
        match &files[*rel] {
            Source::Generated(b) => {
                let mut r = SumReader::new(b.as_slice());
                let mut h = header(b.len() as u64, 0o644, epoch, tar::EntryType::Regular);
                builder.append_data(&mut h, &full, &mut r)?;
                sums.insert(path.clone(), r.sums());
            }
            Source::Disk { executable } => {
                let f = std::fs::File::open(root.join(rel))?;
                let size = f.metadata()?.len();
                let mode = if *executable { 0o755 } else { 0o644 };
                let mut h = header(size, mode, epoch, tar::EntryType::Regular);
                let mut r = SumReader::new(f.take(size));
                builder.append_data(&mut h, &full, &mut r)?;
                let s = r.sums();
                if s.size != size {
                    return Err(io::Error::other(format!(
                        "`{rel}` changed while it was packed"
                    )));
                }
                sums.insert(path.clone(), s);
            }
        }
        bytes += sums.get(path.as_str()).map_or(0, |s| s.size);
    }
    let m256 = bagit::manifest(sums.iter().map(|(p, s)| (p.as_str(), s.sha256.as_str())));
    let m512 = bagit::manifest(sums.iter().map(|(p, s)| (p.as_str(), s.sha512.as_str())));
    file_entry(
        &mut builder,
        &format!("{base}/{}", bagit::MANIFEST_SHA256),
        m256.as_bytes(),
    )?;
    file_entry(
        &mut builder,
        &format!("{base}/{}", bagit::MANIFEST_SHA512),
        m512.as_bytes(),
    )?;
    let tags: Vec<(&str, String)> = [
        (bagit::BAG_INFO, info.as_bytes()),
        (bagit::BAGIT, bagit::BAGIT_TXT.as_bytes()),
        (bagit::MANIFEST_SHA256, m256.as_bytes()),
        (bagit::MANIFEST_SHA512, m512.as_bytes()),
    ]
    .into_iter()
    .map(|(n, b)| (n, hex::encode(Sha256::digest(b))))
    .collect();
    let tagm = bagit::manifest(tags.iter().map(|(n, h)| (*n, h.as_str())));
    file_entry(
        &mut builder,
        &format!("{base}/{}", bagit::TAGMANIFEST_SHA256),
        tagm.as_bytes(),
    )?;
    let hashing = builder.into_inner()?;
    let identity = hex::encode(hashing.sha.finalize());
    hashing.inner.finish()?;
    temp.as_file().sync_all()?;
    Ok(Written {
        temp,
        identity,
        sums: sums
            .into_iter()
            .filter_map(|(p, s)| p.strip_prefix("data/").map(|r| (r.to_owned(), s)))
            .collect(),
        bytes,
    })
}
