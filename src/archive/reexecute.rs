//! `dossier verify ARCHIVE --reexecute N`: re-execution spot checks, the one part of verify that
//! writes files and runs the release's own code.
//!
//! After the checks of [`super::verify`], N run stages are drawn ([`draw`]) from those the
//! archived lock records a success of, uniformly without replacement with a seeded
//! [`PortableRng`] (ChaCha20): the ids sorted first, so a seed names one draw, and the default
//! seed derived from the archive's identity ([`default_seed`]). The release is extracted
//! ([`run`]) into a private temporary directory (mode 0700, removed at the end and on an
//! interrupt) by a second pass over the archive, every file checked against the sha256 the
//! first pass computed; each drawn stage then runs as `dossier run` runs it
//! ([`crate::run::launcher::execute`] of [`crate::run::keys::command`], `sh -c` in the project
//! root), its declared outputs moved aside first so that a stale file cannot pass, and its
//! outputs, hashed as the lock hashes them, are compared with the sha256 the lock records.
//! Afterwards the archived outputs are put back, so every stage reads the inputs as archived.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};

use serde::Serialize;
use sha2::{Digest as _, Sha256};

use super::tar_read::{self, Entry, Kind, Limits, Reject};
use super::verify::{Archived, Finding};
use crate::base::rng::PortableRng;
use crate::project::campaign::{Campaign, Stage, StageKind, normalize};
use crate::run::launcher::{self, Work};
use crate::store::hashing;
use crate::store::lockfile::{LOCK_FILE, Lock, LockEntry};
use crate::store::record::Outcome;
use crate::store::stat_cache::StatCache;

/// The exit status `sh` gives a command it cannot find.
const NOT_FOUND: i32 = 127;
/// At most this many of a failed command's last lines of output are quoted.
const TAIL_LINES: usize = 12;
/// At most this many characters of each quoted line.
const TAIL_WIDTH: usize = 240;

/// The default seed of an archive: the first 8 bytes, big-endian, of
/// sha256(`dossier-reexecute` NUL, then the identity's hex digits).
pub fn default_seed(identity: &str) -> u64 {
    let mut h = Sha256::new();
    h.update(b"dossier-reexecute\0");
    h.update(identity.as_bytes());
    let digest = h.finalize();
    let mut first = [0u8; 8];
    first.copy_from_slice(&digest[..8]);
    u64::from_be_bytes(first)
}

/// A seed given as decimal digits or as `0x` and hex digits.
pub fn parse_seed(text: &str) -> Result<u64, String> {
    let parsed = match text.strip_prefix("0x").or_else(|| text.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => text.parse::<u64>(),
    };
    parsed
        .map_err(|_| format!("`{text}` is not a seed: give a number below 2^64, decimal or 0x-hex"))
}

/// A seed as it is printed: `0x` and 16 hex digits (what `--seed` takes back).
pub fn seed_text(seed: u64) -> String {
    format!("0x{seed:016x}")
}

/// What re-execution reads of the archived release: its campaign, its lock, and the `env:`
/// variables its `dossier.yaml` declares.
#[derive(Debug)]
pub struct Release {
    pub campaign: Campaign,
    pub lock: Lock,
    pub env: Vec<String>,
}

impl Release {
    /// The archived project and lock, as the checks read them; `Err` says why there is
    /// nothing to re-execute from.
    pub fn of(a: &Archived) -> Result<Release, String> {
        let (project, campaign) = super::verify::loaded(a);
        let (Some(project), Some(campaign)) = (project, campaign) else {
            return Err("the archived project does not validate".to_owned());
        };
        let lock = match a.text(LOCK_FILE) {
            Ok(Some(text)) => serde_json::from_str::<Lock>(&text)
                .map_err(|e| format!("the archived `{LOCK_FILE}` is not a lock file: {e}"))?,
            Ok(None) => Lock::default(),
            Err(f) => return Err(format!("the archived `{LOCK_FILE}`: {}", f.message)),
        };
        Ok(Release {
            campaign,
            lock,
            env: project.config.env.iter().map(|v| v.value.clone()).collect(),
        })
    }
}

/// The run stages drawn.
#[derive(Debug, Clone)]
pub struct Draw {
    pub seed: u64,
    /// How many run stages have a success in the lock (what was drawn from).
    pub candidates: usize,
    /// The drawn stages, by number in the campaign, in the campaign's order.
    pub stages: Vec<usize>,
}

/// Draws `n` of the run stages the lock records a success of (all of them when there are no
/// more), uniformly without replacement: ids in byte order, then a partial Fisher–Yates
/// shuffle of [`PortableRng`] seeded with `seed`.
pub fn draw(release: &Release, n: usize, seed: u64) -> Draw {
    let c = &release.campaign;
    let mut ids: Vec<(&str, usize)> = c
        .stages
        .iter()
        .enumerate()
        .filter(|(_, s)| s.kind() == StageKind::Run && release.lock.stages.contains_key(&s.id))
        .map(|(i, s)| (s.id.as_str(), i))
        .collect();
    ids.sort_unstable();
    let k = n.min(ids.len());
    let picked: BTreeSet<usize> = PortableRng::new(seed)
        .sample_indices(ids.len(), k)
        .into_iter()
        .map(|j| ids[j].1)
        .collect();
    Draw {
        seed,
        candidates: ids.len(),
        stages: c
            .order
            .iter()
            .copied()
            .filter(|i| picked.contains(i))
            .collect(),
    }
}

/// What the re-execution of one stage gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Every output the lock records came out byte for byte.
    Reproduced,
    /// An output differs from, or is missing against, what the lock records.
    NotReproduced,
    /// The command failed.
    Failed,
    /// A program the command runs is not on this machine's `PATH`: not re-executed.
    MissingTool,
    /// An input of the stage is not in the archive: not re-executed.
    MissingInput,
    /// The stage could not be prepared or put back (the temporary directory).
    Unavailable,
}

/// One output of a re-executed stage against the lock.
#[derive(Debug, Clone, Serialize)]
pub struct ComparedOutput {
    /// The output's name in the stage (`outs:`).
    pub name: String,
    pub path: String,
    /// The sha256 the lock records (`blake3:` and the blake3 for an entry without one).
    pub recorded: String,
    /// The same hash of what the re-execution wrote; `None` when it wrote nothing there.
    pub reexecuted: Option<String>,
    pub same: bool,
}

/// One drawn stage and what its re-execution gave.
#[derive(Debug, Clone, Serialize)]
pub struct Reexecuted {
    pub stage: String,
    pub outcome: Verdict,
    /// Each output the lock records (empty when the command did not complete).
    pub outputs: Vec<ComparedOutput>,
    pub exit_code: Option<i32>,
    /// How it failed or why it was not re-executed.
    pub message: Option<String>,
    /// The inputs not in the archive (`missing-input`), or the program not found
    /// (`missing-tool`, when its name could be read from the shell's complaint).
    pub missing: Vec<String>,
}

impl Reexecuted {
    /// Its line in the summary: `reproduced ID: N outputs byte for byte`, and so on.
    pub fn line(&self) -> String {
        let id = &self.stage;
        let plural = |n: usize| if n == 1 { "" } else { "s" };
        let ticks = |v: &[String]| {
            v.iter()
                .map(|p| format!("`{p}`"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        match self.outcome {
            Verdict::Reproduced => {
                let n = self.outputs.len();
                format!("reproduced {id}: {n} output{} byte for byte", plural(n))
            }
            Verdict::NotReproduced => {
                let differ: Vec<String> = self
                    .outputs
                    .iter()
                    .filter(|o| !o.same)
                    .map(|o| o.path.clone())
                    .collect();
                format!(
                    "NOT reproduced {id}: {} of {} output{} differ{} ({})",
                    differ.len(),
                    self.outputs.len(),
                    plural(self.outputs.len()),
                    if differ.len() == 1 { "s" } else { "" },
                    ticks(&differ)
                )
            }
            Verdict::Failed => format!(
                "FAILED {id}: {}",
                self.exit_code.map_or_else(
                    || self.message.clone().unwrap_or_default(),
                    |c| format!("exit status {c}")
                )
            ),
            Verdict::MissingTool => match self.missing.first() {
                Some(tool) => format!("not re-executed {id}: `{tool}` not found"),
                None => format!("not re-executed {id}: a program it runs was not found"),
            },
            Verdict::MissingInput => format!(
                "not re-executed {id}: the archive does not contain {} {}",
                if self.missing.len() == 1 {
                    "its input"
                } else {
                    "its inputs"
                },
                ticks(&self.missing)
            ),
            Verdict::Unavailable => format!(
                "not re-executed {id}: {}",
                self.message.clone().unwrap_or_default()
            ),
        }
    }
}

/// Everything the re-execution gave.
#[derive(Debug, Default)]
pub struct Reexecution {
    /// Each drawn stage, in the campaign's order (empty when the release could not be
    /// extracted).
    pub stages: Vec<Reexecuted>,
    pub findings: Vec<Finding>,
}

/// Extracts the release at `path` (read as the checks read it, `a`) into a private temporary
/// directory and re-executes the stages of `draw`, telling `progress` (stage, its place in the
/// draw) before each starts. The directory is removed before this returns.
pub fn run(
    path: &Path,
    a: &Archived,
    release: &Release,
    draw: &Draw,
    limits: &Limits,
    progress: &mut dyn FnMut(&str, usize),
) -> Reexecution {
    let mut out = Reexecution::default();
    if draw.stages.is_empty() {
        return out;
    }
    let temp = match private_dir() {
        Ok(t) => t,
        Err(e) => {
            out.findings.push(unavailable(format!(
                "cannot create a private temporary directory: {e}"
            )));
            return out;
        }
    };
    if let Ok(mut dir) = super::verify::REMOVE_ON_INTERRUPT.lock() {
        *dir = Some(temp.path().to_path_buf());
    }
    super::verify::exit_on_interrupt();
    // `release/NAME-VERSION/` is the project; `stash/` holds the outputs moved aside.
    let root = temp.path().join("release").join(&a.top);
    let stash = temp.path().join("stash");
    let extracted = [&stash, &temp.path().join("release")]
        .into_iter()
        .try_for_each(std::fs::create_dir)
        .map_err(|e| {
            unavailable(format!(
                "cannot create a directory in `{}`: {e}",
                temp.path().display()
            ))
        })
        .and_then(|()| extract(path, a, limits, &root));
    match extracted {
        Err(f) => out.findings.push(f),
        Ok(unheld) => {
            let env = EnvFix::new(release);
            for (n, &i) in draw.stages.iter().enumerate() {
                let stage = &release.campaign.stages[i];
                let Some(entry) = release.lock.stages.get(&stage.id) else {
                    continue;
                };
                progress(&stage.id, n + 1);
                let (r, findings) = one(&root, &stash, stage, entry, &env, &unheld);
                out.stages.push(r);
                out.findings.extend(findings);
            }
        }
    }
    if let Ok(mut dir) = super::verify::REMOVE_ON_INTERRUPT.lock() {
        *dir = None;
    }
    if let Err(e) = make_removable(temp.path()).and_then(|()| temp.close()) {
        out.findings.push(unavailable(format!(
            "cannot remove the private temporary directory: {e}"
        )));
    }
    out
}

/// A `reexecute-unavailable` finding: the re-execution itself could not be carried out.
fn unavailable(message: String) -> Finding {
    Finding::new("reexecute-unavailable", "", message)
}

/// A new temporary directory that only this user can enter (0700).
fn private_dir() -> io::Result<tempfile::TempDir> {
    let dir = tempfile::Builder::new()
        .prefix("dossier-reexecute-")
        .tempdir()?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o700))?;
    }
    Ok(dir)
}

/// Gives the owner write and execute permission on every directory under `dir` (a command may
/// have left one read-only), so that the tree can be removed.
fn make_removable(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let meta = std::fs::symlink_metadata(dir)?;
        if !meta.is_dir() {
            return Ok(());
        }
        let mode = meta.permissions().mode();
        if mode & 0o700 != 0o700 {
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(mode | 0o700))?;
        }
        for e in std::fs::read_dir(dir)? {
            let e = e?;
            if e.file_type()?.is_dir() {
                make_removable(&e.path())?;
            }
        }
    }
    Ok(())
}

/// `root` joined with a path of the project (normalized: no `..` leaves the tree).
fn under(root: &Path, rel: &str) -> PathBuf {
    root.join(normalize(rel))
}

/// Writes the archive's payload into `root` as the project it was packed from: a second pass
/// over the file at `path`, or, for an archive that cannot be read twice, the files the one
/// pass held. `Ok` carries the payload files that could not be written that way (not held).
fn extract(
    path: &Path,
    a: &Archived,
    limits: &Limits,
    root: &Path,
) -> Result<BTreeSet<String>, Finding> {
    std::fs::create_dir(root)
        .map_err(|e| unavailable(format!("cannot create `{}`: {e}", root.display())))?;
    let regular = std::fs::metadata(path).is_ok_and(|m| m.is_file());
    let payload = a
        .files
        .iter()
        .filter_map(|(p, f)| p.strip_prefix("data/").map(|r| (r, f)));
    if !regular {
        let mut unheld = BTreeSet::new();
        for (rel, f) in payload {
            match &f.bytes {
                Some(bytes) => write_file(root, rel, f.executable, bytes)
                    .map_err(|e| unavailable(format!("cannot extract `data/{rel}`: {e}")))?,
                None => {
                    unheld.insert(rel.to_owned());
                }
            }
        }
        return Ok(unheld);
    }
    let mut sink = Extractor {
        root,
        want: payload
            .map(|(rel, f)| (rel.to_owned(), (f.sums.size, f.sums.sha256.clone())))
            .collect(),
        current: None,
        done: BTreeSet::new(),
        failed: None,
    };
    let pass = std::fs::File::open(path)
        .map_err(|e| e.to_string())
        .and_then(|f| {
            tar_read::read(io::BufReader::new(f), limits, &mut sink)
                .map(|_| ())
                .map_err(|r| r.message)
        });
    if let Some(f) = sink.failed.take() {
        return Err(f);
    }
    if let Err(why) = pass {
        return Err(changed(
            "",
            format!("the archive no longer reads as it did on the first pass: {why}"),
        ));
    }
    if let Some(rel) = sink.want.keys().find(|r| !sink.done.contains(*r)) {
        return Err(changed(
            &format!("data/{rel}"),
            "it is not in the archive on the second pass".to_owned(),
        ));
    }
    Ok(BTreeSet::new())
}

/// An `archive-changed` finding: the second pass read other bytes than the first.
fn changed(subject: &str, message: String) -> Finding {
    Finding::new("archive-changed", subject, message)
}

/// Creates the file `rel` under `root` with `bytes` (and its parent directories).
fn write_file(root: &Path, rel: &str, executable: bool, bytes: &[u8]) -> io::Result<()> {
    let mut f = create(root, rel, executable)?;
    f.write_all(bytes)?;
    f.flush()
}

/// Creates the new file `rel` under `root`, 0755 when `executable`, else 0644; `rel` must be a
/// plain relative path (the tar reader refuses anything else, and this checks again).
fn create(root: &Path, rel: &str, executable: bool) -> io::Result<io::BufWriter<std::fs::File>> {
    let plain = !rel.is_empty()
        && rel
            .split('/')
            .all(|c| !c.is_empty() && c != "." && c != ".." && !c.contains('\\'));
    if !plain {
        return Err(io::Error::other(format!(
            "`{rel}` is not a plain relative path"
        )));
    }
    let full = root.join(rel);
    if let Some(parent) = full.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let mut open = std::fs::OpenOptions::new();
    open.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        open.mode(if executable { 0o755 } else { 0o644 });
    }
    #[cfg(not(unix))]
    let _ = executable;
    Ok(io::BufWriter::new(open.open(full)?))
}

/// The file being written by the second pass.
struct Writing {
    rel: String,
    file: io::BufWriter<std::fs::File>,
    sha256: Sha256,
    /// Bytes the first pass saw that have not arrived yet (never more is written).
    left: u64,
}

/// Writes the payload as it streams, each file checked against the first pass.
struct Extractor<'a> {
    root: &'a Path,
    /// Payload path → its size and sha256 on the first pass.
    want: BTreeMap<String, (u64, String)>,
    current: Option<Writing>,
    done: BTreeSet<String>,
    failed: Option<Finding>,
}

impl Extractor<'_> {
    fn fail(&mut self, f: Finding) {
        self.failed.get_or_insert(f);
        self.current = None;
    }
}

impl tar_read::Sink for Extractor<'_> {
    fn entry(&mut self, e: &Entry) -> Result<(), Reject> {
        if e.kind == Kind::Dir || self.failed.is_some() {
            return Ok(());
        }
        let in_bag = e.path.split_once('/').map_or("", |(_, r)| r);
        let Some(rel) = in_bag.strip_prefix("data/") else {
            return Ok(());
        };
        let Some((size, _)) = self.want.get(rel) else {
            self.fail(changed(
                &format!("data/{rel}"),
                "it was not in the archive on the first pass".to_owned(),
            ));
            return Ok(());
        };
        let left = *size;
        match create(self.root, rel, e.mode & 0o111 != 0) {
            Ok(file) => {
                self.current = Some(Writing {
                    rel: rel.to_owned(),
                    file,
                    sha256: Sha256::new(),
                    left,
                });
            }
            Err(err) => self.fail(unavailable(format!("cannot extract `data/{rel}`: {err}"))),
        }
        Ok(())
    }

    fn data(&mut self, chunk: &[u8]) {
        let Some(w) = &mut self.current else {
            return;
        };
        let subject = format!("data/{}", w.rel);
        if chunk.len() as u64 > w.left {
            // Never more than the first pass saw: an archive swapped between the passes
            // cannot fill the disk.
            self.fail(changed(
                &subject,
                "it is larger than on the first pass over the archive".to_owned(),
            ));
            return;
        }
        w.left -= chunk.len() as u64;
        w.sha256.update(chunk);
        if let Err(e) = w.file.write_all(chunk) {
            self.fail(unavailable(format!("cannot extract `{subject}`: {e}")));
        }
    }

    fn end(&mut self) -> Result<(), Reject> {
        let Some(mut w) = self.current.take() else {
            return Ok(());
        };
        let subject = format!("data/{}", w.rel);
        if let Err(e) = w.file.flush() {
            self.fail(unavailable(format!("cannot extract `{subject}`: {e}")));
            return Ok(());
        }
        let same = self
            .want
            .get(&w.rel)
            .is_some_and(|(_, sha)| *sha == hex::encode(w.sha256.finalize()));
        if !same || w.left != 0 {
            self.fail(changed(
                &subject,
                "its bytes changed between the two passes over the archive".to_owned(),
            ));
            return Ok(());
        }
        self.done.insert(w.rel);
        Ok(())
    }
}

/// The `env:` variables whose value here is not the one a stage's lock entry records: set (or
/// unset) for its command, by a line the command is prefixed with, so that it runs with the
/// environment it was recorded with.
struct EnvFix {
    /// The declared variables and their values in this process.
    here: Vec<(String, Option<String>)>,
}

impl EnvFix {
    fn new(release: &Release) -> EnvFix {
        EnvFix {
            here: release
                .env
                .iter()
                .map(|v| (v.clone(), std::env::var(v).ok()))
                .collect(),
        }
    }

    /// The command of `stage` (as `dossier run` makes it), after what sets the declared
    /// variables to the values `entry` records, where they differ here.
    fn command(&self, stage: &Stage, entry: &LockEntry) -> String {
        let cmd = crate::run::keys::command(stage);
        let mut prologue = String::new();
        for (var, now) in &self.here {
            let recorded = entry.env.get(var);
            if recorded == now.as_ref() || !is_shell_name(var) {
                continue;
            }
            match recorded.map(|v| shlex::try_quote(v)) {
                Some(Ok(value)) => prologue.push_str(&format!("{var}={value}; export {var}; ")),
                Some(Err(_)) => {}
                None => prologue.push_str(&format!("unset {var}; ")),
            }
        }
        if prologue.is_empty() {
            cmd
        } else {
            format!("{}\n{cmd}", prologue.trim_end())
        }
    }
}

/// Whether `name` can be set by `sh` (letters, digits and `_`, not starting with a digit).
fn is_shell_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The records file of stage `id`, inside the bag: the subject of a finding about the stage.
fn record_subject(id: &str) -> String {
    let rel = crate::store::record::path(Path::new(""), id);
    format!("data/{}", rel.to_string_lossy())
}

/// Re-executes one stage in `root`; its outputs are moved into `stash` meanwhile and put back
/// after.
fn one(
    root: &Path,
    stash: &Path,
    stage: &Stage,
    entry: &LockEntry,
    env: &EnvFix,
    unheld: &BTreeSet<String>,
) -> (Reexecuted, Vec<Finding>) {
    let id = &stage.id;
    let mut r = Reexecuted {
        stage: id.clone(),
        outcome: Verdict::Reproduced,
        outputs: Vec::new(),
        exit_code: None,
        message: None,
        missing: Vec::new(),
    };
    // Its inputs as archived: the dependencies and the split lists it reads.
    let inputs: BTreeSet<String> = stage
        .deps
        .iter()
        .map(|d| normalize(d))
        .chain(
            stage
                .splits
                .iter()
                .map(|s| crate::project::template::split_path(s)),
        )
        .collect();
    let mut findings = Vec::new();
    for input in &inputs {
        let present = std::fs::symlink_metadata(under(root, input)).is_ok();
        if present {
            continue;
        }
        let why = if unheld.contains(input) {
            "is too large to hold in memory, and an archive read from a pipe cannot be read again to extract it"
        } else {
            "is not in the archive"
        };
        findings.push(Finding::new(
            "reexecute-missing-input",
            format!("data/{input}"),
            format!("`{id}` was not re-executed: its input `{input}` {why}"),
        ));
        r.missing.push(input.clone());
    }
    if !r.missing.is_empty() {
        r.outcome = Verdict::MissingInput;
        return (r, findings);
    }
    let moved = match set_aside(root, stash, stage) {
        Ok(m) => m,
        Err(e) => {
            let message = format!("cannot move its archived outputs aside: {e}");
            findings.push(Finding::new(
                "reexecute-unavailable",
                record_subject(id),
                format!("`{id}` was not re-executed: {message}"),
            ));
            r.outcome = Verdict::Unavailable;
            r.message = Some(message);
            return (r, findings);
        }
    };
    let log = launcher::log_path(id);
    let done = launcher::execute(
        root,
        stage,
        Work::Shell(env.command(stage, entry)),
        &log,
        true,
    );
    r.exit_code = done.exit_code;
    match done.outcome {
        Outcome::Succeeded | Outcome::MissingOutput => {
            let mut stat = StatCache::default();
            for (name, locked) in &entry.outs {
                let now = done.products.get(name).cloned().or_else(|| {
                    hashing::hash_path(&under(root, &locked.path), true, &mut stat)
                        .ok()
                        .map(|d| {
                            crate::store::lockfile::LockedOut::new(
                                locked.path.clone(),
                                locked.dir,
                                d,
                            )
                        })
                });
                let (hash, recorded, reexecuted) = match &locked.sha256 {
                    Some(sha) => ("sha256", sha.clone(), now.and_then(|n| n.sha256)),
                    None => (
                        "blake3",
                        format!("blake3:{}", locked.blake3),
                        now.map(|n| format!("blake3:{}", n.blake3)),
                    ),
                };
                let same = reexecuted.as_deref() == Some(recorded.as_str());
                if !same {
                    findings.push(Finding::new(
                        "not-reproduced",
                        format!("data/{}", normalize(&locked.path)),
                        format!(
                            "`{id}` re-executed does not reproduce its output `{name}` (`{}`): the lock records {hash} {recorded}, the re-execution {}",
                            locked.path,
                            match &reexecuted {
                                Some(h) => format!("wrote {h}"),
                                None => "wrote nothing there".to_owned(),
                            }
                        ),
                    ));
                }
                r.outputs.push(ComparedOutput {
                    name: name.clone(),
                    path: locked.path.clone(),
                    recorded,
                    reexecuted,
                    same,
                });
            }
            if r.outputs.iter().any(|o| !o.same) {
                r.outcome = Verdict::NotReproduced;
                r.message = done.message;
            }
        }
        Outcome::Failed | Outcome::Killed => {
            let output = std::fs::read(root.join(&log)).unwrap_or_default();
            let output = String::from_utf8_lossy(&output);
            let cannot_start_sh = done.exit_code.is_none()
                && done
                    .message
                    .as_deref()
                    .is_some_and(|m| m.starts_with("cannot start `sh`"));
            if done.exit_code == Some(NOT_FOUND) || cannot_start_sh {
                let tool = if cannot_start_sh {
                    Some("sh".to_owned())
                } else {
                    not_found(&output)
                };
                let what = match &tool {
                    Some(t) => format!("`{t}` not found"),
                    None => "a program it runs was not found (exit status 127)".to_owned(),
                };
                findings.push(Finding::new(
                    "reexecute-missing-tool",
                    record_subject(id),
                    format!("`{id}` not re-executed: {what} on this machine's `PATH`"),
                ));
                r.outcome = Verdict::MissingTool;
                r.message = Some(what);
                r.missing.extend(tool);
            } else {
                let how = match (done.exit_code, &done.message) {
                    (Some(c), _) => format!("exit status {c}"),
                    (None, Some(m)) => m.clone(),
                    (None, None) => "it did not end normally".to_owned(),
                };
                let tail = tail(&output);
                findings.push(Finding::new(
                    "reexecute-failed",
                    record_subject(id),
                    if tail.is_empty() {
                        format!("`{id}` re-executed failed ({how}), printing nothing")
                    } else {
                        format!("`{id}` re-executed failed ({how}); the end of its output:\n{tail}")
                    },
                ));
                r.outcome = Verdict::Failed;
                r.message = Some(how);
            }
        }
    }
    if let Err(e) = put_back(moved) {
        findings.push(Finding::new(
            "reexecute-unavailable",
            record_subject(id),
            format!(
                "cannot put the archived outputs of `{id}` back after re-executing it ({e}): the stages after it may read its re-executed outputs"
            ),
        ));
    }
    (r, findings)
}

/// Outputs moved aside: where each belongs in the tree, and where it is meanwhile.
type Moved = Vec<(PathBuf, PathBuf)>;

/// Moves the declared outputs of `stage` out of the tree (into `stash`), as `dossier run`
/// clears them before a command, and makes the directories they go in.
fn set_aside(root: &Path, stash: &Path, stage: &Stage) -> io::Result<Moved> {
    let mut moved = Vec::new();
    for path in stage.outs.values() {
        let full = under(root, path);
        if std::fs::symlink_metadata(&full).is_err() {
            if let Some(parent) = full.parent() {
                std::fs::create_dir_all(parent)?;
            }
            continue;
        }
        let aside = stash.join(moved.len().to_string());
        if let Err(e) = std::fs::rename(&full, &aside) {
            let _ = put_back(moved);
            return Err(e);
        }
        moved.push((full, aside));
    }
    Ok(moved)
}

/// Removes what the re-execution wrote at each moved output and moves the archived one back.
fn put_back(moved: Moved) -> io::Result<()> {
    let mut first = Ok(());
    for (full, aside) in moved {
        let cleared = match std::fs::symlink_metadata(&full) {
            Ok(m) if m.is_dir() => {
                make_removable(&full).and_then(|()| std::fs::remove_dir_all(&full))
            }
            Ok(_) => std::fs::remove_file(&full),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(e),
        };
        let back = cleared.and_then(|()| {
            if let Some(parent) = full.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::rename(&aside, &full)
        });
        if first.is_ok() {
            first = back;
        }
    }
    first
}

/// The program the shell said it could not find (`sh: 1: NAME: not found`, `sh: NAME: command
/// not found`), the last one named.
fn not_found(output: &str) -> Option<String> {
    output.lines().rev().find_map(|line| {
        let line = line.trim_end();
        let before = line
            .strip_suffix(": command not found")
            .or_else(|| line.strip_suffix(": not found"))?;
        let name = before.rsplit(": ").next()?.trim();
        (!name.is_empty()).then(|| name.to_owned())
    })
}

/// The last lines of a command's output, indented, each cut to a width.
fn tail(output: &str) -> String {
    let lines: Vec<&str> = output.lines().collect();
    let from = lines.len().saturating_sub(TAIL_LINES);
    lines[from..]
        .iter()
        .map(|l| {
            let cut: String = l.chars().take(TAIL_WIDTH).collect();
            let more = if l.chars().count() > TAIL_WIDTH {
                "…"
            } else {
                ""
            };
            format!("    {cut}{more}")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_seed_is_the_first_eight_bytes_of_the_tagged_identity() {
        let id = "ab".repeat(32);
        let digest = Sha256::digest(format!("dossier-reexecute\0{id}").as_bytes());
        let mut first = [0u8; 8];
        first.copy_from_slice(&digest[..8]);
        assert_eq!(default_seed(&id), u64::from_be_bytes(first));
        assert_ne!(default_seed(&id), default_seed(&"cd".repeat(32)));
    }

    #[test]
    fn a_seed_reads_as_decimal_or_hex_and_prints_as_hex() {
        assert_eq!(parse_seed("42"), Ok(42));
        assert_eq!(parse_seed("0x2a"), Ok(42));
        assert_eq!(parse_seed("0X2A"), Ok(42));
        assert_eq!(parse_seed(&seed_text(u64::MAX)), Ok(u64::MAX));
        assert_eq!(seed_text(42), "0x000000000000002a");
        for bad in ["", "0x", "-1", "1e3", "18446744073709551616", "0xg"] {
            assert!(parse_seed(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_shells_complaint_names_the_missing_program() {
        assert_eq!(
            not_found("sh: 1: toybc: not found\n").as_deref(),
            Some("toybc")
        );
        assert_eq!(
            not_found("sh: line 1: toybc: command not found\n").as_deref(),
            Some("toybc")
        );
        assert_eq!(not_found("sh: toybc: not found").as_deref(), Some("toybc"));
        assert_eq!(not_found("all went well\n"), None);
    }

    #[test]
    fn only_shell_names_are_set() {
        assert!(is_shell_name("SEED_2"));
        assert!(is_shell_name("_x"));
        assert!(!is_shell_name("2x"));
        assert!(!is_shell_name("a-b"));
        assert!(!is_shell_name(""));
    }
}
