//! The stat cache: `.dossier/stat-cache.msgpack`, so an unchanged file is never read twice.
//!
//! A file's digest is reused while its (device, inode, size, mtime and ctime in nanoseconds)
//! are those recorded with it; any change of those re-reads the file, and a change of the times
//! alone re-reads it but changes no key (keys use content hashes only). The change time is
//! there because an edit can keep the mtime (`touch -r`), never the ctime. Format, version 2:
//! MessagePack of `{"version": 2, "entries": {PATH: [dev, ino, size, mtime_ns, ctime_ns, blake3, sha256 | null]}}`
//! (binary: it is read on every `status`, and only dossier reads it).
//! A file whose mtime or ctime is less than [`crate::store::fresh::RACY_MARGIN`] old when it is hashed is not
//! remembered (it is "racily clean": rewritten within the timestamp granularity, it could keep
//! its identity), so it is hashed again next time.
//! A missing, unreadable or newer-version file is an empty cache: the cache only ever saves
//! work, never decides anything.

use std::collections::{BTreeMap, HashMap};
use std::fs::Metadata;
use std::io;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::clock::{Clock, SystemClock};
use crate::store::fresh::{Identity, identity};
use crate::store::hashing::{self, Digest};

const VERSION: u32 = 2;

type Row = (u64, u64, u64, i128, i128, String, Option<String>);

#[derive(Serialize, Deserialize)]
struct OnDisk {
    version: u32,
    entries: BTreeMap<String, Row>,
}

/// File digests keyed by path and stat identity. (A hash map: looked up once per dependency
/// and output on every no-op; sorted only when written.)
#[derive(Debug)]
pub struct StatCache {
    entries: HashMap<String, Row>,
    dirty: bool,
    /// When on, every path looked up with the identity it had ([`crate::store::fresh`]).
    witnessed: Option<Vec<(String, Identity)>>,
    /// Files whose mtime (ns) is not older than this are hashed but not remembered: they are
    /// racily clean (git's term), and could change again within the file system's timestamp
    /// granularity without changing their identity.
    young_after: i128,
}

impl Default for StatCache {
    fn default() -> StatCache {
        StatCache {
            entries: HashMap::new(),
            dirty: false,
            witnessed: None,
            young_after: racy_limit(),
        }
    }
}

/// Nanoseconds since the epoch, [`crate::store::fresh::RACY_MARGIN`] ago (on the machine's
/// clock: the file system stamps files with it).
fn racy_limit() -> i128 {
    SystemClock
        .now()
        .duration_since(std::time::UNIX_EPOCH)
        .ok()
        .and_then(|d| d.checked_sub(crate::store::fresh::RACY_MARGIN))
        .map_or(0, |d| d.as_nanos() as i128)
}

impl StatCache {
    pub fn load(path: &Path) -> StatCache {
        let entries = std::fs::read(path)
            .ok()
            .and_then(|bytes| rmp_serde::from_slice::<OnDisk>(&bytes).ok())
            .filter(|d| d.version == VERSION)
            .map(|d| d.entries.into_iter().collect())
            .unwrap_or_default();
        StatCache {
            entries,
            dirty: false,
            witnessed: None,
            young_after: racy_limit(),
        }
    }

    /// Writes the cache if anything changed (atomically; a failure only costs re-hashing).
    pub fn save(&self, path: &Path) -> io::Result<()> {
        if !self.dirty {
            return Ok(());
        }
        let on_disk = OnDisk {
            version: VERSION,
            entries: self
                .entries
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect(),
        };
        let bytes = rmp_serde::to_vec(&on_disk).map_err(io::Error::other)?;
        crate::base::atomic::write(path, &bytes)
    }

    /// Takes in what `other` learned (a worker's cache).
    pub fn merge(&mut self, other: StatCache) {
        if other.dirty {
            self.entries.extend(other.entries);
            self.dirty = true;
        }
    }

    /// Starts remembering every path looked up, with its identity.
    pub fn witness(&mut self) {
        self.witnessed = Some(Vec::new());
    }

    /// What was looked up since [`StatCache::witness`] (empty if it was not called).
    pub fn take_witnessed(&mut self) -> Vec<(String, Identity)> {
        self.witnessed.take().unwrap_or_default()
    }

    /// Remembers a directory that was listed (its identity changes when entries come or go).
    pub fn witness_dir(&mut self, path: &Path, meta: &Metadata) {
        if let Some(w) = &mut self.witnessed {
            w.push((path.to_string_lossy().into_owned(), identity(meta)));
        }
    }

    /// The digest of regular file `path` with metadata `meta`, from the cache when its stat
    /// identity is unchanged.
    pub fn file(&mut self, path: &Path, meta: &Metadata, with_sha256: bool) -> io::Result<Digest> {
        let (dev, ino, size, mtime, ctime) = identity(meta);
        let key = path.to_string_lossy();
        if let Some(w) = &mut self.witnessed {
            w.push((key.to_string(), (dev, ino, size, mtime, ctime)));
        }
        if let Some((d, i, s, m, c, b3, sha)) = self.entries.get(key.as_ref())
            && (*d, *i, *s, *m, *c) == (dev, ino, size, mtime, ctime)
            && (sha.is_some() || !with_sha256)
        {
            return Ok(Digest {
                blake3: b3.clone(),
                sha256: sha.clone(),
                size,
            });
        }
        let digest = if with_sha256 {
            hashing::both_file(path)?
        } else {
            hashing::blake3_file(path)?
        };
        if mtime.max(ctime) >= self.young_after {
            return Ok(digest);
        }
        self.entries.insert(
            key.into_owned(),
            (
                dev,
                ino,
                size,
                mtime,
                ctime,
                digest.blake3.clone(),
                digest.sha256.clone(),
            ),
        );
        self.dirty = true;
        Ok(digest)
    }
}
