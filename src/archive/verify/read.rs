//! Stage 1, the streaming read: every file of the archive hashed in one pass, the small and
//! control files held in memory ([`read`], into an [`Archived`]); and `--recompute`'s second
//! pass, which copies what the audits read that the first did not hold into a [`Spool`]
//! ([`fetch_needed`]), checked against the first pass's hashes.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{self, Read, Seek as _, SeekFrom, Write as _};
use std::sync::{Arc, Mutex};

use sha2::{Digest as _, Sha256, Sha512};

use super::super::bagit::{self, Sums};
use super::super::tar_read::{self, Entry, Kind, Limits, Reject};
use super::{Finding, Options, Reopen};
use crate::project::campaign::{Campaign, StageKind};

/// Tag files and control files up to this size are held in memory.
const HOLD_CONTROL: u64 = 256 << 20;
/// Other payload files up to this size are held too (split sources and texts validation reads).
const HOLD_SMALL: u64 = 1 << 20;
/// At most this much is held in all.
const HOLD_TOTAL: u64 = 2 << 30;
/// A records file larger than this is not held (and is a `bad-record` finding): executions
/// take a few hundred bytes a line, so this is millions of them.
pub const HOLD_RECORDS: u64 = 64 << 20;

/// One archived file, by its path inside the bag.
#[derive(Debug, Clone)]
pub struct ArchivedFile {
    pub sums: Sums,
    /// Its blake3 (what stage keys are computed over).
    pub blake3: String,
    /// Its bytes, when held.
    pub bytes: Option<Arc<Vec<u8>>>,
    /// Whether its tar header gives it an execute bit (`pack` writes 0755 for an executable).
    pub executable: bool,
}

/// The archive as the single pass saw it.
#[derive(Debug, Clone, Default)]
pub struct Archived {
    pub top: String,
    pub gzip: bool,
    /// Path inside the bag (`bagit.txt`, `data/…`) → file.
    pub files: BTreeMap<String, ArchivedFile>,
    /// `--recompute`: the files the first pass did not hold and an audit reads, copied by a
    /// second pass.
    pub spool: Option<Arc<Spool>>,
    /// Why the files an audit reads and the first pass did not hold were not copied.
    pub unfetched: Option<String>,
    /// The sha256 of the tar stream (the archive's identity), when [`Options::identity`]
    /// asked for it.
    pub identity: Option<String>,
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
                Err(_) => Err(Finding::new(
                    "not-text",
                    format!("data/{rel}"),
                    "not UTF-8 text",
                )),
            },
            None => Err(Finding::new(
                "not-held",
                format!("data/{rel}"),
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
                Some(spool) => spool.read(&format!("data/{rel}")),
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
    executable: bool,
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
            executable: e.mode & 0o111 != 0,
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
                    executable: c.executable,
                },
            );
        }
        Ok(())
    }
}

/// Stage 1: reads the archive into memory (hashes and held files), or the rejection.
pub fn read(
    input: impl Read,
    limits: &Limits,
    hold_all: bool,
    identity: bool,
) -> Result<Archived, Finding> {
    let mut c = Collector {
        archived: Archived::default(),
        hold_all,
        held: 0,
        current: None,
        top_seen: None,
    };
    let summary = tar_read::read_with(input, limits, &mut c, identity)?;
    c.archived.top = summary.top;
    c.archived.gzip = summary.gzip;
    c.archived.identity = summary.sha256;
    Ok(c.archived)
}

/// Builds an [`Archived`] from files that are not in a tar (a working project, as `pack` would
/// archive it), holding what a read of the archive would hold.
pub struct Holder {
    c: Collector,
}

impl Holder {
    /// Files will sit under `top/` as in a bag.
    pub fn new(top: &str) -> Holder {
        let archived = Archived {
            top: top.to_owned(),
            ..Archived::default()
        };
        Holder {
            c: Collector {
                archived,
                hold_all: false,
                held: 0,
                current: None,
                top_seen: Some(top.to_owned()),
            },
        }
    }

    /// Adds the file at `rel_in_bag` (`data/…`), `size` bytes read from `r`.
    pub fn add(&mut self, rel_in_bag: &str, size: u64, r: &mut dyn Read) -> io::Result<()> {
        let entry = Entry {
            path: format!("{}/{rel_in_bag}", self.c.archived.top),
            kind: Kind::File,
            size,
            mode: 0o644,
        };
        tar_read::Sink::entry(&mut self.c, &entry).map_err(|r| io::Error::other(r.message))?;
        let mut buf = vec![0u8; 1 << 16];
        loop {
            match r.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => tar_read::Sink::data(&mut self.c, &buf[..n]),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        tar_read::Sink::end(&mut self.c).map_err(|r| io::Error::other(r.message))
    }

    pub fn finish(self) -> Archived {
        self.c.archived
    }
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
    /// The spool's file.
    out: io::BufWriter<&'a std::fs::File>,
    /// Path inside the bag → where its bytes are in the spool (offset, length).
    at: BTreeMap<String, (u64, u64)>,
    got: BTreeMap<String, Sha256>,
    /// The file being copied, and where its bytes start in the spool.
    current: Option<(String, u64)>,
    /// Where the next bytes go in the spool.
    end: u64,
    failed: Option<(String, io::Error)>,
}

impl tar_read::Sink for Fetcher<'_> {
    fn entry(&mut self, e: &Entry) -> Result<(), Reject> {
        let rel = e.path.split_once('/').map(|(_, r)| r).unwrap_or_default();
        if e.kind == Kind::Dir || !self.want.contains_key(rel) || self.failed.is_some() {
            return Ok(());
        }
        self.got.insert(rel.to_owned(), Sha256::new());
        self.current = Some((rel.to_owned(), self.end));
        Ok(())
    }

    fn data(&mut self, chunk: &[u8]) {
        let Some((rel, _)) = &self.current else {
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
                io::Error::other("it is larger than on the first pass over the archive"),
            ));
            self.current = None;
            return;
        }
        if let Some(sha) = self.got.get_mut(rel.as_str()) {
            sha.update(chunk);
        }
        match self.out.write_all(chunk) {
            Ok(()) => self.end += chunk.len() as u64,
            Err(e) => {
                self.failed = Some((rel.clone(), e));
                self.current = None;
            }
        }
    }

    fn end(&mut self) -> Result<(), Reject> {
        if let Some((rel, start)) = self.current.take() {
            match self.out.flush() {
                Ok(()) => {
                    self.at.insert(rel, (start, self.end - start));
                }
                Err(e) => self.failed = Some((rel, e)),
            }
        }
        Ok(())
    }
}

/// The private temporary directory `--reexecute` extracted the release into, while it exists:
/// what an interrupt removes before exiting.
pub(crate) static REMOVE_ON_INTERRUPT: Mutex<Option<std::path::PathBuf>> = Mutex::new(None);

/// Makes an interrupt (Ctrl-C, SIGTERM) exit 130, once per process. The spool needs no
/// cleaning up (it has no name, and the system frees it with the process); the directory of
/// [`REMOVE_ON_INTERRUPT`], when there is one, is removed first.
pub(crate) fn exit_on_interrupt() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            if let Ok(dir) = REMOVE_ON_INTERRUPT.lock()
                && let Some(dir) = dir.as_deref()
            {
                let _ = std::fs::remove_dir_all(dir);
            }
            eprintln!("interrupted");
            std::process::exit(130);
        });
    });
}

/// The files an audit reads and the first pass did not hold, copied one after another into
/// one anonymous temporary file ([`tempfile::tempfile`]: unlinked as it is created, so nothing
/// named appears on the file system, and nothing is left behind however the process ends), and
/// read back from where each starts.
#[derive(Debug)]
pub struct Spool {
    file: Mutex<std::fs::File>,
    /// Path inside the bag → where its bytes are in the file (offset, length).
    at: BTreeMap<String, (u64, u64)>,
}

impl Spool {
    /// The bytes of the copied file `path` (inside the bag); an error when it was not copied.
    pub fn read(&self, path: &str) -> io::Result<Vec<u8>> {
        let Some(&(start, len)) = self.at.get(path) else {
            return Err(io::Error::new(
                io::ErrorKind::NotFound,
                "not in the private temporary copy",
            ));
        };
        let len = usize::try_from(len).map_err(io::Error::other)?;
        let mut file = self
            .file
            .lock()
            .map_err(|_| io::Error::other("the private temporary copy is unusable"))?;
        file.seek(SeekFrom::Start(start))?;
        let mut bytes = vec![0; len];
        file.read_exact(&mut bytes)?;
        Ok(bytes)
    }
}

/// `--recompute` on a file: copies what the audits and tables read and the first pass did not
/// hold into a private [`Spool`], in a second pass, at most `max_spool` bytes; the bytes must be
/// those the first pass hashed (`archive-changed`). Only one input file at a time is then in
/// memory.
pub(super) fn fetch_needed(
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
        return vec![Finding::new(
            "recompute-unavailable",
            &first,
            format!(
                "the audits read {bytes} bytes of files too large to hold in memory ({} files, this one first), more than the {}-byte cap on the private temporary copy; raise `--max-spool` to recompute them",
                want.len(),
                opts.max_spool
            ),
        )];
    }
    exit_on_interrupt();
    let file = match tempfile::tempfile() {
        Ok(f) => f,
        Err(e) => {
            return vec![Finding::new(
                "recompute-unavailable",
                "",
                format!("cannot create a private temporary file: {e}"),
            )];
        }
    };
    // The copy is flushed at the end of every file; the writer is done with the pass.
    let (pass, at, got, failed) = {
        let mut fetcher = Fetcher {
            want: want
                .iter()
                .map(|p| (p.clone(), a.files.get(p).map_or(0, |f| f.sums.size)))
                .collect(),
            out: io::BufWriter::new(&file),
            at: BTreeMap::new(),
            got: BTreeMap::new(),
            current: None,
            end: 0,
            failed: None,
        };
        let pass = reopen().map_err(|e| e.to_string()).and_then(|input| {
            tar_read::read(input, &opts.limits, &mut fetcher)
                .map(|_| ())
                .map_err(|r| r.message)
        });
        (pass, fetcher.at, fetcher.got, fetcher.failed)
    };
    if let Err(why) = pass {
        return vec![Finding::new(
            "archive-changed",
            "",
            format!("the archive no longer reads as it did on the first pass: {why}"),
        )];
    }
    if let Some((rel, e)) = failed {
        return vec![Finding::new(
            "recompute-unavailable",
            &rel,
            format!("cannot copy it into the private temporary file: {e}"),
        )];
    }
    let mut spool = Spool {
        file: Mutex::new(file),
        at,
    };
    let mut out = Vec::new();
    for (path, sha) in got {
        if a.files
            .get(&path)
            .is_some_and(|f| hex::encode(sha.finalize()) != f.sums.sha256)
        {
            out.push(Finding::new(
                "archive-changed",
                &path,
                "its bytes changed between the two passes over the archive",
            ));
            spool.at.remove(&path);
        }
    }
    a.spool = Some(Arc::new(spool));
    out
}
