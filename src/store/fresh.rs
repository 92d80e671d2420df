//! The freshness snapshot: `.dossier/fresh.msgpack`, so that a `status` or `run` with nothing
//! to do costs one `stat` per dependency and output, like ninja's no-op.
//!
//! When a whole-campaign `status` or `run` finds every run up to date, it writes what that
//! verdict rested on: the plan digest (manifest bytes and the dossier executable, as in
//! [`crate::store::plan_cache`]), the files validation consulted, the stat identity (device, inode,
//! size, mtime and ctime in nanoseconds) of `dossier.lock`, of the ledger and of every file and directory
//! it hashed, and the `env:` values. A later `status` or `run` that finds all of these unchanged
//! (and no lock journal) reports "up to date" without reading the lock, the stat cache or the
//! plan. Anything else — a missing, corrupt or older snapshot, one changed identity — takes the
//! full path, which judges from content hashes as always; the snapshot can only save work.
//!
//! Racily clean files (git's term): an identity is only trusted if its mtime and ctime are older than the
//! snapshot by more than [`RACY_MARGIN`], so a file rewritten within the file system's timestamp
//! granularity right after it was hashed cannot hide behind an unchanged identity. A snapshot
//! with a younger file is not written. Format: MessagePack of [`Snapshot`], version 1.

use std::fs::Metadata;
use std::os::unix::fs::MetadataExt;
use std::path::Path;
use std::time::{Duration, SystemTime};

use serde::{Deserialize, Serialize};

use crate::base::clock::{Clock, SystemClock};
use crate::project::campaign::FileState;

pub const FRESH: &str = ".dossier/fresh.msgpack";
/// The ledger's path (its identity is part of what a verdict rests on).
pub const LEDGER: &str = "dossier.ledger";
const VERSION: u32 = 2;
/// Identities younger than this when a snapshot is written are not trusted.
pub const RACY_MARGIN: Duration = Duration::from_millis(100);

/// (device, inode, size, mtime ns, ctime ns). The change time is there because a content
/// change can keep the modification time (`touch -r`, `cp -p`, a restore), but not the change
/// time, which only the kernel sets.
pub type Identity = (u64, u64, u64, i128, i128);

pub fn identity(meta: &Metadata) -> Identity {
    let mtime = i128::from(meta.mtime()) * 1_000_000_000 + i128::from(meta.mtime_nsec());
    let ctime = i128::from(meta.ctime()) * 1_000_000_000 + i128::from(meta.ctime_nsec());
    (meta.dev(), meta.ino(), meta.size(), mtime, ctime)
}

fn identity_of(path: &Path) -> Option<Identity> {
    std::fs::symlink_metadata(path).ok().map(|m| identity(&m))
}

/// What the verdict "everything is up to date" rested on.
#[derive(Serialize, Deserialize)]
struct Snapshot<'a> {
    version: u32,
    plan: &'a str,
    lock: Option<Identity>,
    ledger: Option<Identity>,
    #[serde(borrow)]
    env: Vec<(&'a str, Option<&'a str>)>,
    #[serde(borrow)]
    consulted: Vec<(&'a str, FileState)>,
    runs: usize,
    notes: Vec<String>,
    /// Project-relative paths of every file and directory hashed, with their identities.
    #[serde(borrow)]
    files: Vec<(&'a str, Identity)>,
}

/// The counts an up-to-date `status` or `run` prints.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UpToDate {
    pub runs: usize,
    /// What up-to-date stages still say (a table's placeholders).
    pub notes: Vec<String>,
}

/// What a whole-campaign check saw, to be written as a snapshot if everything was fresh.
pub struct Verdict<'a> {
    pub plan: &'a str,
    pub env: Vec<(String, Option<String>)>,
    pub consulted: &'a std::collections::BTreeMap<String, FileState>,
    pub counts: UpToDate,
    /// Paths as the stat cache saw them (under `root`) with their identities.
    pub witnessed: Vec<(String, Identity)>,
}

/// Writes the snapshot for `verdict` (best effort: a failure only costs the next no-op).
pub fn store(root: &Path, verdict: &Verdict<'_>) {
    // The machine's clock, which the file system stamps files with.
    let Some(now) = SystemClock
        .now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .ok()
        .and_then(|d| d.checked_sub(RACY_MARGIN))
    else {
        return;
    };
    let limit = now.as_nanos() as i128;
    let prefix = format!("{}/", root.to_string_lossy().trim_end_matches('/'));
    let mut files = Vec::with_capacity(verdict.witnessed.len());
    for (path, id) in &verdict.witnessed {
        let Some(rel) = path.strip_prefix(&prefix) else {
            return;
        };
        if id.3.max(id.4) >= limit {
            return;
        }
        files.push((rel, *id));
    }
    files.sort_unstable();
    files.dedup();
    let snapshot = Snapshot {
        version: VERSION,
        plan: verdict.plan,
        lock: identity_of(&root.join(crate::store::lockfile::LOCK_FILE)),
        ledger: identity_of(&root.join(LEDGER)),
        env: verdict
            .env
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_deref()))
            .collect(),
        consulted: verdict
            .consulted
            .iter()
            .map(|(k, v)| (k.as_str(), v.clone()))
            .collect(),
        runs: verdict.counts.runs,
        notes: verdict.counts.notes.clone(),
        files,
    };
    if let Ok(bytes) = rmp_serde::to_vec(&snapshot) {
        let _ = crate::base::atomic::write(&root.join(FRESH), &bytes);
    }
}

/// Forgets the snapshot (before anything that may change the project's state).
pub fn clear(root: &Path) {
    let _ = std::fs::remove_file(root.join(FRESH));
}

/// The counts of the last up-to-date verdict, if everything it rested on is unchanged.
pub fn check(root: &Path, plan: &str) -> Option<UpToDate> {
    let bytes = std::fs::read(root.join(FRESH)).ok()?;
    let s: Snapshot<'_> = rmp_serde::from_slice(&bytes).ok()?;
    if s.version != VERSION || s.plan != plan {
        return None;
    }
    if s.lock.is_none()
        || identity_of(&root.join(crate::store::lockfile::LOCK_FILE)) != s.lock
        || identity_of(&root.join(LEDGER)) != s.ledger
        || root.join(crate::store::lockfile::JOURNAL).exists()
    {
        return None;
    }
    let env_same = s
        .env
        .iter()
        .all(|(k, v)| std::env::var(k).ok().as_deref() == *v);
    if !env_same {
        return None;
    }
    if !s
        .consulted
        .iter()
        .all(|(path, state)| state.now(&root.join(path)) == *state)
    {
        return None;
    }
    if !s
        .files
        .iter()
        .all(|(rel, id)| identity_of(&root.join(rel)) == Some(*id))
    {
        return None;
    }
    Some(UpToDate {
        runs: s.runs,
        notes: s.notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn verdict<'a>(
        consulted: &'a std::collections::BTreeMap<String, FileState>,
        witnessed: Vec<(String, Identity)>,
    ) -> Verdict<'a> {
        Verdict {
            plan: "plan",
            env: Vec::new(),
            consulted,
            counts: UpToDate {
                runs: 1,
                notes: Vec::new(),
            },
            witnessed,
        }
    }

    #[test]
    fn a_racily_young_file_prevents_the_snapshot_and_an_old_one_is_checked() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::write(root.join(crate::store::lockfile::LOCK_FILE), "{}").unwrap();
        let file = root.join("a.txt");
        std::fs::write(&file, "a").unwrap();
        let consulted = Default::default();
        let witnessed = |path: &Path| {
            let id = identity(&std::fs::metadata(path).unwrap());
            vec![(path.to_string_lossy().into_owned(), id)]
        };

        // Just written: within the margin, so nothing is snapshotted.
        store(root, &verdict(&consulted, witnessed(&file)));
        assert!(!root.join(FRESH).exists());

        // Older than the margin (its change time too, which no one can set back): snapshotted,
        // and it holds until the file changes.
        std::thread::sleep(RACY_MARGIN + Duration::from_millis(50));
        store(root, &verdict(&consulted, witnessed(&file)));
        let counts = UpToDate {
            runs: 1,
            notes: Vec::new(),
        };
        assert_eq!(check(root, "plan"), Some(counts));
        assert_eq!(check(root, "another plan"), None);
        std::fs::write(&file, "b").unwrap();
        assert_eq!(check(root, "plan"), None);
    }

    #[test]
    fn a_path_outside_the_root_prevents_the_snapshot() {
        let dir = tempfile::tempdir().unwrap();
        let consulted = Default::default();
        let witnessed = vec![("/elsewhere/x".to_owned(), (1, 2, 3, 4, 5))];
        store(dir.path(), &verdict(&consulted, witnessed));
        assert!(!dir.path().join(FRESH).exists());
    }
}
