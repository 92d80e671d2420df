//! The stat cache: `.dossier/stat-cache.msgpack`, so an unchanged file is never read twice.
//!
//! A file's digest is reused while its (device, inode, size, mtime in nanoseconds) are those
//! recorded with it; any change of those re-reads the file, and a change of the mtime alone
//! re-reads it but changes no key (keys use content hashes only). Format, version 1:
//! MessagePack of `{"version": 1, "entries": {PATH: [dev, ino, size, mtime_ns, blake3, sha256 | null]}}`
//! (binary: it is read on every `status`, and only dossier reads it).
//! A missing, unreadable or newer-version file is an empty cache: the cache only ever saves
//! work, never decides anything.

use std::collections::{BTreeMap, HashMap};
use std::fs::Metadata;
use std::io;
use std::os::unix::fs::MetadataExt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::hashing::{self, Digest};

const VERSION: u32 = 1;

type Row = (u64, u64, u64, i128, String, Option<String>);

#[derive(Serialize, Deserialize)]
struct OnDisk {
    version: u32,
    entries: BTreeMap<String, Row>,
}

/// File digests keyed by path and stat identity. (A hash map: looked up once per dependency
/// and output on every no-op; sorted only when written.)
#[derive(Debug, Default)]
pub struct StatCache {
    entries: HashMap<String, Row>,
    dirty: bool,
}

fn identity(meta: &Metadata) -> (u64, u64, u64, i128) {
    let mtime = i128::from(meta.mtime()) * 1_000_000_000 + i128::from(meta.mtime_nsec());
    (meta.dev(), meta.ino(), meta.size(), mtime)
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
        crate::atomic::write(path, &bytes)
    }

    /// Takes in what `other` learned (a worker's cache).
    pub fn merge(&mut self, other: StatCache) {
        if other.dirty {
            self.entries.extend(other.entries);
            self.dirty = true;
        }
    }

    /// The digest of regular file `path` with metadata `meta`, from the cache when its stat
    /// identity is unchanged.
    pub fn file(&mut self, path: &Path, meta: &Metadata, with_sha256: bool) -> io::Result<Digest> {
        let (dev, ino, size, mtime) = identity(meta);
        let key = path.to_string_lossy();
        if let Some((d, i, s, m, b3, sha)) = self.entries.get(key.as_ref())
            && (*d, *i, *s, *m) == (dev, ino, size, mtime)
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
        self.entries.insert(
            key.into_owned(),
            (
                dev,
                ino,
                size,
                mtime,
                digest.blake3.clone(),
                digest.sha256.clone(),
            ),
        );
        self.dirty = true;
        Ok(digest)
    }
}
