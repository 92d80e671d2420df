//! `dossier.lock`: for every stage, the key and the output hashes of its last successful
//! execution, plus what went into the key (so `status --explain` can say what changed).
//!
//! Format, version 1 — pretty JSON, keys sorted, one stage per object, so it diffs well:
//!
//! ```json
//! { "dossier_lock": 1,
//!   "stages": { "retrain@seed=1": { "key": "<blake3>", "cmd": "...", "params": {...},
//!               "deps": {"path": "<blake3>"}, "splits": {"retain": "<blake3>"},
//!               "env": {"VAR": "value"},
//!               "outs": {"model": {"path": "...", "blake3": "...", "sha256": "...", "size": 1}} } } }
//! ```
//!
//! Rewriting the whole lock after every stage would be quadratic, so each success is first
//! appended (one line, fsynced) to `.dossier/journal.jsonl`; the journal is compacted into the
//! lock (write temp, fsync, rename) at the end of a run and when the next run starts after a
//! crash. A torn last journal line is dropped.

use std::collections::BTreeMap;
use std::io;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::store::hashing::Digest;

pub const LOCK_FILE: &str = "dossier.lock";
pub const JOURNAL: &str = ".dossier/journal.jsonl";
const VERSION: u32 = 1;
/// The lock format version (also part of every stage key).
pub const FORMAT_VERSION: u32 = VERSION;

/// One output as recorded.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LockedOut {
    pub path: String,
    /// A directory output: its cache object is the listing its hash is taken over.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub dir: bool,
    // The fields of a `Digest`, spelled out: `#[serde(flatten)]` would buffer every output
    // through serde's generic content on each load of the lock.
    pub blake3: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
    pub size: u64,
}

impl LockedOut {
    pub fn new(path: String, dir: bool, digest: Digest) -> LockedOut {
        LockedOut {
            path,
            dir,
            blake3: digest.blake3,
            sha256: digest.sha256,
            size: digest.size,
        }
    }
}

/// What the lock knows of one stage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LockEntry {
    pub key: String,
    pub cmd: String,
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub params: serde_json::Value,
    #[serde(default)]
    pub deps: BTreeMap<String, String>,
    #[serde(default)]
    pub splits: BTreeMap<String, String>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub env: BTreeMap<String, String>,
    pub outs: BTreeMap<String, LockedOut>,
}

#[derive(Debug, Default, Serialize, Deserialize)]
pub struct Lock {
    pub dossier_lock: u32,
    pub stages: BTreeMap<String, LockEntry>,
    /// Entries not yet in `dossier.lock` (journalled, or applied from a crashed run's journal).
    #[serde(skip)]
    pub pending: bool,
}

#[derive(Serialize, Deserialize)]
struct JournalLine {
    stage: String,
    entry: LockEntry,
}

/// Why the lock could not be read.
#[derive(Debug)]
pub enum LockError {
    Io(io::Error),
    /// Not valid lock JSON: line and column, and serde's message.
    Malformed(usize, usize, String),
    Newer(u32),
}

impl std::fmt::Display for LockError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LockError::Io(e) => write!(f, "cannot read `{LOCK_FILE}`: {e}"),
            LockError::Malformed(l, c, m) => {
                write!(f, "`{LOCK_FILE}:{l}:{c}` is not a valid lock file: {m}")
            }
            LockError::Newer(v) => write!(
                f,
                "`{LOCK_FILE}` has format version {v}, newer than this dossier's {VERSION}; upgrade dossier"
            ),
        }
    }
}

impl Lock {
    /// Reads the lock of `root` and applies any journal left by an interrupted run.
    pub fn load(root: &Path) -> Result<Lock, LockError> {
        let mut lock = match std::fs::read(root.join(LOCK_FILE)) {
            Ok(bytes) => {
                let lock: Lock = serde_json::from_slice(&bytes)
                    .map_err(|e| LockError::Malformed(e.line(), e.column(), e.to_string()))?;
                if lock.dossier_lock > VERSION {
                    return Err(LockError::Newer(lock.dossier_lock));
                }
                lock
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => Lock {
                dossier_lock: VERSION,
                stages: BTreeMap::new(),
                pending: false,
            },
            Err(e) => return Err(LockError::Io(e)),
        };
        if let Ok(text) = std::fs::read_to_string(root.join(JOURNAL)) {
            for line in text.lines() {
                // A torn last line (a crash mid-write) does not parse: it is dropped.
                if let Ok(j) = serde_json::from_str::<JournalLine>(line) {
                    lock.stages.insert(j.stage, j.entry);
                    lock.pending = true;
                }
            }
        }
        Ok(lock)
    }

    /// Records a success durably (one fsynced journal line) and in memory.
    pub fn record(&mut self, root: &Path, stage: &str, entry: LockEntry) -> io::Result<()> {
        let line = serde_json::to_string(&JournalLine {
            stage: stage.to_owned(),
            entry: entry.clone(),
        })
        .map_err(io::Error::other)?;
        crate::base::atomic::append_line(&root.join(JOURNAL), &line)?;
        self.stages.insert(stage.to_owned(), entry);
        self.pending = true;
        Ok(())
    }

    /// Writes the lock atomically, then removes the journal it absorbed; nothing to do when
    /// nothing is pending.
    pub fn compact(&mut self, root: &Path) -> io::Result<()> {
        if !self.pending && root.join(LOCK_FILE).exists() {
            return Ok(());
        }
        let mut text = serde_json::to_string_pretty(self).map_err(io::Error::other)?;
        text.push('\n');
        let path = root.join(LOCK_FILE);
        let unchanged = std::fs::read(&path).is_ok_and(|old| old == text.as_bytes());
        if !unchanged {
            crate::base::atomic::write(&path, text.as_bytes())?;
        }
        match std::fs::remove_file(root.join(JOURNAL)) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
        self.pending = false;
        Ok(())
    }
}
