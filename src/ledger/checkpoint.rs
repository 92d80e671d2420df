//! Checkpoints: ledger entries that bind the execution records and the lock into the chain.
//!
//! Execution records (`records/*.jsonl`) are the evidence of the rules, and they are
//! append-only. A `checkpoint` entry (id `records`) commits to the size and sha256 of every
//! records file and of `dossier.lock` at the moment it is written: its `records` holds the
//! files that changed since the previous checkpoint (path → `{"size", "sha256"}`), its `lock`
//! the lock's, and its `content` is the sha256 of the canonical bytes (RFC 8785) of the whole
//! state, `{"lock": {"sha256", "size"} | null, "records": {path: {"sha256", "size"}, …}}`,
//! folded over every checkpoint so far. `dossier run` appends one when it has executed
//! something, `pack` before it archives.
//!
//! Because records only grow, a later state is checked against a checkpoint by its prefix: the
//! first `size` bytes of a records file must still hash to the `sha256` the last checkpoint
//! covering it committed to. A deleted execution, an altered line or an inserted fake success
//! in what a checkpoint covered is found; lines appended after it are not covered by it.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::canonical;
use crate::base::clock::Clock;
use crate::ledger::chain::{Entry, Kind, Ledger, LedgerError};
use crate::ledger::git::Git;
use crate::store::record::RECORDS_DIR;

/// The id of every checkpoint entry.
pub const ID: &str = "records";

/// A file's size and sha256.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sum {
    pub sha256: String,
    pub size: u64,
}

impl Sum {
    pub fn of(bytes: &[u8]) -> Sum {
        Sum {
            sha256: canonical::sha256_hex(bytes),
            size: bytes.len() as u64,
        }
    }
}

/// What a checkpoint commits to: every records file and the lock.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct State {
    pub lock: Option<Sum>,
    pub records: BTreeMap<String, Sum>,
}

impl State {
    /// The `content` of a checkpoint of this state.
    pub fn content(&self) -> String {
        canonical::digest(self)
    }

    /// The state of a tree: `files` lists its paths (relative, `/`-separated); `read` gives a
    /// file's bytes.
    pub fn of<'a>(
        files: impl IntoIterator<Item = &'a str>,
        read: &dyn Fn(&str) -> Option<Vec<u8>>,
    ) -> State {
        let mut state = State::default();
        for path in files {
            if is_records_file(path)
                && let Some(bytes) = read(path)
            {
                state.records.insert(path.to_owned(), Sum::of(&bytes));
            }
        }
        state.lock = read(crate::store::lockfile::LOCK_FILE).map(|b| Sum::of(&b));
        state
    }

    /// The state of the project at `root`.
    pub fn of_project(root: &Path) -> State {
        let mut files: Vec<String> = std::fs::read_dir(root.join(RECORDS_DIR))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| e.file_name().into_string().ok())
            .map(|name| format!("{RECORDS_DIR}/{name}"))
            .collect();
        files.sort();
        State::of(files.iter().map(String::as_str), &|rel| {
            std::fs::read(root.join(rel)).ok()
        })
    }
}

/// Whether `path` is a records file that checkpoints cover.
pub fn is_records_file(path: &str) -> bool {
    path.strip_prefix(RECORDS_DIR)
        .and_then(|p| p.strip_prefix('/'))
        .is_some_and(|name| name.ends_with(".jsonl") && !name.contains('/'))
}

/// The body of one checkpoint entry.
#[derive(Debug, Deserialize)]
struct Body {
    lock: Option<Sum>,
    #[serde(default)]
    records: BTreeMap<String, Sum>,
}

/// Every checkpoint of a ledger, folded: for each records file every checkpoint that covered
/// it and what it committed to.
#[derive(Clone, Debug, Default)]
pub struct Committed {
    /// Path → (the entry's seq, its size and sha256 then), oldest first.
    pub records: BTreeMap<String, Vec<(u64, Sum)>>,
    /// The last checkpoint: its seq and the lock it committed to.
    pub last: Option<(u64, Option<Sum>)>,
}

impl Committed {
    /// The state the checkpoints committed to (without their seqs).
    pub fn state(&self) -> State {
        State {
            lock: self.last.as_ref().and_then(|(_, l)| l.clone()),
            records: self
                .records
                .iter()
                .filter_map(|(p, all)| Some((p.clone(), all.last()?.1.clone())))
                .collect(),
        }
    }

    /// Folds in one checkpoint entry; `Err` says why its body or `content` is wrong.
    pub fn apply(&mut self, e: &Entry) -> Result<(), String> {
        let v = serde_json::Value::Object(e.body.clone().into_iter().collect());
        let body: Body = serde_json::from_value(v).map_err(|err| {
            format!("its `records` or `lock` is not what a checkpoint holds: {err}")
        })?;
        if let Some(bad) = body.records.keys().find(|p| !is_records_file(p)) {
            return Err(format!("it covers `{bad}`, which is not a records file"));
        }
        for (path, sum) in body.records {
            self.records.entry(path).or_default().push((e.seq, sum));
        }
        self.last = Some((e.seq, body.lock));
        if self.state().content() != e.content_digest() {
            return Err(
                "its `content` is not the digest of the records and lock it commits to".to_owned(),
            );
        }
        Ok(())
    }

    /// The checkpoints of `ledger`, folded (a bad one ends the fold; `Ledger::verify` names it).
    pub fn of(ledger: &Ledger) -> Committed {
        let mut c = Committed::default();
        for e in ledger.entries.iter().filter(|e| e.kind == Kind::Checkpoint) {
            if c.apply(e).is_err() {
                break;
            }
        }
        c
    }

    /// The last checkpoint covering `path`: its seq and what it committed to.
    pub fn last_covering(&self, path: &str) -> Option<&(u64, Sum)> {
        self.records.get(path)?.last()
    }

    /// How `now` differs from what the checkpoints committed to: each records file whose
    /// prefix covered by any checkpoint is gone or changed (the first such checkpoint, by seq,
    /// and why). Every checkpoint is checked, not only the last: a later checkpoint rewritten
    /// around edited records does not make an earlier one's prefix match. `read` gives a
    /// file's bytes. A file longer than it was (appended since) is not a difference.
    pub fn differences(&self, read: &dyn Fn(&str) -> Option<Vec<u8>>) -> Vec<Difference> {
        let mut out = Vec::new();
        for (path, all) in &self.records {
            let bytes = read(path);
            let first_bad = all
                .iter()
                .find_map(|(seq, sum)| Some((*seq, Self::difference(bytes.as_deref(), sum)?)));
            if let Some((seq, why)) = first_bad {
                out.push(Difference {
                    path: path.clone(),
                    seq,
                    why,
                });
            }
        }
        out
    }

    /// Why `bytes` (`None`: missing) do not begin with what `sum` committed to.
    fn difference(bytes: Option<&[u8]>, sum: &Sum) -> Option<String> {
        {
            match bytes {
                None => Some("it is missing".to_owned()),
                Some(bytes) if (bytes.len() as u64) < sum.size => Some(format!(
                    "it has {} bytes where the checkpoint covered {} (executions were deleted)",
                    bytes.len(),
                    sum.size
                )),
                Some(bytes) => {
                    let prefix = &bytes[..sum.size as usize];
                    (canonical::sha256_hex(prefix) != sum.sha256).then(|| {
                        format!(
                            "its first {} bytes hash to {} where the checkpoint committed to {} (executions were altered, deleted or inserted)",
                            sum.size,
                            canonical::sha256_hex(prefix),
                            sum.sha256
                        )
                    })
                }
            }
        }
    }
}

/// A records file that differs from the checkpoint that covered it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Difference {
    pub path: String,
    pub seq: u64,
    pub why: String,
}

/// Appends a checkpoint of the project at `root` when its records or lock differ from what the
/// ledger's checkpoints committed to; `None` when they do not.
pub fn append_if_changed(
    root: &Path,
    ledger: &mut Ledger,
    clock: &dyn Clock,
    git: &dyn Git,
) -> Result<Option<Entry>, LedgerError> {
    match next_if_changed(root, ledger, clock, git)? {
        Some(entry) => ledger.push(root, entry).map(Some),
        None => Ok(None),
    }
}

/// The checkpoint [`append_if_changed`] would append, without writing it.
pub fn next_if_changed(
    root: &Path,
    ledger: &Ledger,
    clock: &dyn Clock,
    git: &dyn Git,
) -> Result<Option<Entry>, LedgerError> {
    let Some((content, body)) = due(root, ledger) else {
        return Ok(None);
    };
    ledger
        .next(clock, git, Kind::Checkpoint, ID, content, body)
        .map(Some)
}

/// The `content` and body of the checkpoint the project at `root` is due, if any.
fn due(root: &Path, ledger: &Ledger) -> Option<(String, BTreeMap<String, serde_json::Value>)> {
    let committed = Committed::of(ledger);
    let now = State::of_project(root);
    let before = committed.state();
    // A records file that vanished cannot be covered again: it stays in the state, and the
    // next verify names it.
    let mut content = now.clone();
    for (p, s) in &before.records {
        content
            .records
            .entry(p.clone())
            .or_insert_with(|| s.clone());
    }
    if content == before {
        return None;
    }
    let changed: BTreeMap<String, Sum> = now
        .records
        .iter()
        .filter(|(p, s)| before.records.get(*p) != Some(*s))
        .map(|(p, s)| (p.clone(), s.clone()))
        .collect();
    let mut body = BTreeMap::new();
    body.insert(
        "records".to_owned(),
        serde_json::to_value(&changed).unwrap_or_default(),
    );
    body.insert(
        "lock".to_owned(),
        serde_json::to_value(&now.lock).unwrap_or_default(),
    );
    Some((content.content(), body))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::clock::FakeClock;
    use crate::ledger::git::NoGit;

    #[test]
    fn a_checkpoint_covers_records_by_prefix_and_is_written_only_on_change() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::create_dir(root.join(RECORDS_DIR)).unwrap();
        let a = root.join("records/a.jsonl");
        std::fs::write(&a, "{\"line\":1}\n{\"line\":2}\n").unwrap();
        std::fs::write(root.join("dossier.lock"), "lock v1\n").unwrap();
        let clock = FakeClock::at(1_800_000_000);
        let mut ledger = Ledger::default();
        let e = append_if_changed(root, &mut ledger, &clock, &NoGit)
            .unwrap()
            .unwrap();
        assert_eq!(e.kind, Kind::Checkpoint);
        assert_eq!(ledger.verify(), Ok(()));
        // Nothing changed: no entry.
        assert!(
            append_if_changed(root, &mut ledger, &clock, &NoGit)
                .unwrap()
                .is_none()
        );
        // Appended lines are not a difference, and the next checkpoint carries only `a`.
        std::fs::write(&a, "{\"line\":1}\n{\"line\":2}\n{\"line\":3}\n").unwrap();
        std::fs::write(root.join("records/b.jsonl"), "{}\n").unwrap();
        let read = |rel: &str| std::fs::read(root.join(rel)).ok();
        assert!(Committed::of(&ledger).differences(&read).is_empty());
        let e2 = append_if_changed(root, &mut ledger, &clock, &NoGit)
            .unwrap()
            .unwrap();
        assert_eq!(
            e2.body["records"]
                .as_object()
                .unwrap()
                .keys()
                .collect::<Vec<_>>(),
            vec!["records/a.jsonl", "records/b.jsonl"]
        );
        assert_eq!(ledger.verify(), Ok(()));
        // The content is the digest of the whole state, recomputable from the files.
        assert_eq!(e2.content_digest(), State::of_project(root).content());
        // Deleting an execution's line is found, and names the first checkpoint that covered
        // it (a later one, rewritten around the edit, would not hide it).
        std::fs::write(&a, "{\"line\":1}\n{\"line\":3}\n").unwrap();
        let d = Committed::of(&ledger).differences(&read);
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!((d[0].path.as_str(), d[0].seq), ("records/a.jsonl", 1));
        assert!(
            d[0].why.contains("were altered, deleted or inserted"),
            "{}",
            d[0].why
        );
        // Cut short: fewer bytes than covered.
        std::fs::write(&a, "{\"line\":1}\n").unwrap();
        let d = Committed::of(&ledger).differences(&read);
        assert!(d[0].why.contains("executions were deleted"), "{}", d[0].why);
        // So is an altered line of the same length.
        std::fs::write(&a, "{\"line\":1}\n{\"line\":9}\n{\"line\":3}\n").unwrap();
        let d = Committed::of(&ledger).differences(&read);
        assert!(d[0].why.contains("hash to"), "{}", d[0].why);
        // And a missing file.
        std::fs::remove_file(root.join("records/b.jsonl")).unwrap();
        let d = Committed::of(&ledger).differences(&read);
        assert!(
            d.iter()
                .any(|d| d.path == "records/b.jsonl" && d.why == "it is missing")
        );
    }

    #[test]
    fn a_checkpoint_whose_content_does_not_fold_is_bad() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::create_dir(root.join(RECORDS_DIR)).unwrap();
        std::fs::write(root.join("records/a.jsonl"), "{}\n").unwrap();
        let clock = FakeClock::at(1_800_000_000);
        let mut ledger = Ledger::default();
        let e = append_if_changed(root, &mut ledger, &clock, &NoGit)
            .unwrap()
            .unwrap();
        let mut forged = e.clone();
        forged.body.insert(
            "records".to_owned(),
            serde_json::json!({"records/a.jsonl": {"sha256": "00", "size": 3}}),
        );
        let mut c = Committed::default();
        assert_eq!(
            c.apply(&forged),
            Err("its `content` is not the digest of the records and lock it commits to".to_owned())
        );
    }
}
