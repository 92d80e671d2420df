//! The ledger: `dossier.ledger`, the append-only, hash-chained timeline of decisions.
//!
//! One entry per line. Each line is the entry's **canonical bytes** — RFC 8785 JSON
//! ([`crate::base::canonical`]) — so the hash of an entry is simply `sha256` of its line (without the
//! newline), which anyone can recompute with `sha256sum`. Fields: `seq` (1, 2, …), `kind`,
//! `id`, `at` (UTC, RFC 3339, never decreasing), `digest` (sha256 of what the entry commits
//! to), `prev` (the hash of the previous entry; 64 zeros for the first), optional `git`
//! (`commit`, `dirty`) and the kind's own fields:
//!
//! | kind | own fields | `digest` |
//! |---|---|---|
//! | `freeze`, `amend`, `invalidate` | `declaration` (the declaration without positions), `files` (path → sha256 of the bytes) | sha256 of the canonical bytes of `{"declaration", "files", "id", "kind"}` |
//! | `record` | `path`, `size` | sha256 of the artifact's bytes (a directory: of its canonical `[path, sha256]` listing) |
//! | `seal` | `path` | the commitment `sha256("dossier-seal-v1\0" ‖ nonce ‖ bytes)` |
//! | `unseal` | `nonce` (hex) | the same commitment, which anyone can now recompute |
//!
//! `verify` recomputes every `prev`, every digest it can (all but `record`'s and `seal`'s, whose
//! inputs are files), the sequence numbers and the order of times, and names the first bad
//! entry. A change to the last entry's time or git fields is only evident against an anchored
//! head (`dossier ledger head`, published elsewhere): that is the trust model (docs/rules.md, "Trust model").

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::time::SystemTime;

use serde::{Deserialize, Serialize};

use crate::base::canonical;
use crate::base::clock::{Clock, rfc3339};
use crate::ledger::git::{Git, Head};

pub const LEDGER_FILE: &str = "dossier.ledger";
/// The domain tag of seal commitments.
pub const SEAL_TAG: &[u8] = b"dossier-seal-v1\0";
const ZERO: &str = "0000000000000000000000000000000000000000000000000000000000000000";

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    Freeze,
    Amend,
    Invalidate,
    Record,
    Seal,
    Unseal,
}

impl Kind {
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Freeze => "freeze",
            Kind::Amend => "amend",
            Kind::Invalidate => "invalidate",
            Kind::Record => "record",
            Kind::Seal => "seal",
            Kind::Unseal => "unseal",
        }
    }
}

/// One ledger entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    pub seq: u64,
    pub kind: Kind,
    pub id: String,
    pub at: String,
    pub digest: String,
    pub prev: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git: Option<Head>,
    /// The kind's own fields.
    #[serde(flatten)]
    pub body: BTreeMap<String, serde_json::Value>,
}

impl Entry {
    /// The entry's hash: sha256 of its canonical bytes.
    pub fn hash(&self) -> String {
        canonical::digest(self)
    }

    pub fn at_time(&self) -> Option<SystemTime> {
        humantime::parse_rfc3339(&self.at).ok()
    }

    /// `path → sha256` of a freeze, amend or invalidate entry.
    pub fn files(&self) -> BTreeMap<String, String> {
        self.body
            .get("files")
            .and_then(|f| serde_json::from_value(f.clone()).ok())
            .unwrap_or_default()
    }

    /// What a freeze, amend or invalidate entry commits to besides its own declaration and
    /// files (`runs`, `stages`, `audits`); `None` in entries written before it existed.
    pub fn commits(&self) -> Option<Commits> {
        self.body
            .get("commits")
            .and_then(|c| serde_json::from_value(c.clone()).ok())
    }
}

/// What a decision's freeze commits to besides its own declaration and files: the declarations
/// of the runs it governs or affects and of the audits its rules read, and the expanded ids its
/// selectors matched then.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Commits {
    /// Run declaration name → declaration.
    #[serde(default)]
    pub runs: BTreeMap<String, serde_json::Value>,
    /// Expanded run ids.
    #[serde(default)]
    pub stages: Vec<String>,
    /// Audit declaration name → declaration.
    #[serde(default)]
    pub audits: BTreeMap<String, serde_json::Value>,
    /// Split name → its hash, for every split those runs and audits use: a split is a
    /// definition by value (a range, a file, a sample's seed), and changing it changes them.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub splits: BTreeMap<String, String>,
}

/// The digest a decision entry commits to (`commits` is absent from entries of the first
/// form, and then from the digest).
pub fn decision_digest(
    kind: Kind,
    id: &str,
    declaration: &serde_json::Value,
    files: &BTreeMap<String, String>,
    commits: Option<&Commits>,
) -> String {
    let mut v = serde_json::json!({
        "kind": kind.as_str(),
        "id": id,
        "declaration": declaration,
        "files": files,
    });
    if let Some(c) = commits {
        v["commits"] = serde_json::to_value(c).unwrap_or_default();
    }
    canonical::digest(&v)
}

/// The seal commitment of `bytes` under `nonce`.
pub fn seal_commitment(nonce: &[u8], bytes: &[u8]) -> String {
    use sha2::{Digest as _, Sha256};
    let mut h = Sha256::new();
    h.update(SEAL_TAG);
    h.update(nonce);
    h.update(bytes);
    hex::encode(h.finalize())
}

/// What is wrong with a ledger.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LedgerError {
    Io(String),
    /// Entry `seq` (1-based line) is bad: why.
    Bad {
        entry: u64,
        why: String,
    },
    /// Appending is refused: why.
    Refused(String),
}

impl fmt::Display for LedgerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LedgerError::Io(e) => write!(f, "{e}"),
            LedgerError::Bad { entry, why } => write!(f, "`{LEDGER_FILE}` entry {entry}: {why}"),
            LedgerError::Refused(why) => write!(f, "{why}"),
        }
    }
}

/// The ledger as read: the entries that parse, in file order, and the first problem, if any.
#[derive(Debug, Default, Clone)]
pub struct Ledger {
    pub entries: Vec<Entry>,
    /// The first entry that does not parse (entries after it are not read).
    pub unreadable: Option<LedgerError>,
    /// The file does not end with a newline (an append was cut short).
    pub torn: bool,
    /// The first entry (1-based) whose line is not its entry's canonical bytes: its hash by
    /// `sha256sum` would not be the hash the chain uses.
    pub noncanonical: Option<u64>,
}

impl Ledger {
    /// Reads `dossier.ledger` under `root` (a missing file is an empty ledger).
    pub fn load(root: &Path) -> Result<Ledger, LedgerError> {
        match std::fs::read_to_string(root.join(LEDGER_FILE)) {
            Ok(text) => Ok(Ledger::parse(&text)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Ledger::default()),
            Err(e) => Err(LedgerError::Io(format!("cannot read `{LEDGER_FILE}`: {e}"))),
        }
    }

    pub fn parse(text: &str) -> Ledger {
        let mut ledger = Ledger {
            torn: !text.is_empty() && !text.ends_with('\n'),
            ..Ledger::default()
        };
        let body = text.strip_suffix('\n').unwrap_or(text);
        let lines = body.split('\n').filter(|_| !text.is_empty());
        for (n, line) in lines.enumerate() {
            match serde_json::from_str::<Entry>(line) {
                Ok(e) => {
                    if ledger.noncanonical.is_none() && canonical::bytes(&e) != line.as_bytes() {
                        ledger.noncanonical = Some(n as u64 + 1);
                    }
                    ledger.entries.push(e)
                }
                Err(e) => {
                    ledger.unreadable = Some(LedgerError::Bad {
                        entry: n as u64 + 1,
                        why: format!(
                            "not a ledger entry ({LEDGER_FILE}:{}:{}: {e})",
                            n + 1,
                            e.column()
                        ),
                    });
                    break;
                }
            }
        }
        ledger
    }

    /// The hash of the last entry (64 zeros for an empty ledger).
    pub fn head(&self) -> String {
        self.entries
            .last()
            .map_or_else(|| ZERO.to_owned(), Entry::hash)
    }

    /// Recomputes the chain; names the first bad entry.
    pub fn verify(&self) -> Result<(), LedgerError> {
        let mut prev_hash = ZERO.to_owned();
        let mut prev_at: Option<SystemTime> = None;
        let mut seals: BTreeMap<&str, &Entry> = BTreeMap::new();
        for (i, e) in self.entries.iter().enumerate() {
            let k = i as u64 + 1;
            let bad = |why: String| Err(LedgerError::Bad { entry: k, why });
            if self.noncanonical == Some(k) {
                return bad(
                    "its line is not the entry's canonical bytes (RFC 8785: no spaces, sorted keys, shortest numbers), so `sha256sum` of the line is not the hash the chain uses".to_owned(),
                );
            }
            if e.seq != k {
                return bad(format!(
                    "`seq` is {} where {k} was expected (an entry was deleted, inserted or moved)",
                    e.seq
                ));
            }
            if e.prev != prev_hash {
                return if k == 1 {
                    bad("`prev` of the first entry is not all zeros".to_owned())
                } else {
                    Err(LedgerError::Bad {
                        entry: k - 1,
                        why: format!(
                            "its hash is not the `prev` of entry {k}: entry {} was altered after entry {k} was written",
                            k - 1
                        ),
                    })
                };
            }
            let Some(at) = e.at_time() else {
                return bad(format!("`at` is not an RFC 3339 time: `{}`", e.at));
            };
            if prev_at.is_some_and(|p| at < p) {
                return bad(format!("`at` {} is before the previous entry's time", e.at));
            }
            match e.kind {
                Kind::Freeze | Kind::Amend | Kind::Invalidate => {
                    let declaration = e
                        .body
                        .get("declaration")
                        .cloned()
                        .unwrap_or(serde_json::Value::Null);
                    let want = decision_digest(
                        e.kind,
                        &e.id,
                        &declaration,
                        &e.files(),
                        e.commits().as_ref(),
                    );
                    if want != e.digest {
                        return bad(format!(
                            "its `digest` does not match its content ({} `{}` was altered)",
                            e.kind.as_str(),
                            e.id
                        ));
                    }
                }
                Kind::Seal => {
                    seals.insert(&e.id, e);
                }
                Kind::Unseal => {
                    let Some(seal) = seals.get(e.id.as_str()) else {
                        return bad(format!("unseals `{}`, which was never sealed", e.id));
                    };
                    if seal.digest != e.digest {
                        return bad(format!(
                            "its `digest` is not the commitment of seal `{}` (entry {})",
                            e.id, seal.seq
                        ));
                    }
                    let nonce = e.body.get("nonce").and_then(|n| n.as_str()).unwrap_or("");
                    if nonce.len() != 64 || !nonce.bytes().all(|b| b.is_ascii_hexdigit()) {
                        return bad("`nonce` is not 32 bytes of hex".to_owned());
                    }
                }
                Kind::Record => {}
            }
            prev_hash = e.hash();
            prev_at = Some(at);
        }
        if let Some(e) = &self.unreadable {
            return Err(e.clone());
        }
        if self.torn {
            return Err(LedgerError::Bad {
                entry: self.entries.len() as u64 + 1,
                why: "the last line is incomplete (an append was cut short)".to_owned(),
            });
        }
        Ok(())
    }

    /// The last entry of `kind` for `id`.
    pub fn find(&self, kind: Kind, id: &str) -> Option<&Entry> {
        self.entries
            .iter()
            .rev()
            .find(|e| e.kind == kind && e.id == id)
    }

    /// The freeze (or amend, or invalidate) entry of decision `id`.
    pub fn frozen(&self, id: &str) -> Option<&Entry> {
        self.entries
            .iter()
            .find(|e| e.id == id && matches!(e.kind, Kind::Freeze | Kind::Amend | Kind::Invalidate))
    }

    /// Appends an entry (fsynced) after checking the chain and the clock; returns it.
    #[allow(clippy::too_many_arguments)]
    pub fn append(
        &mut self,
        root: &Path,
        clock: &dyn Clock,
        git: &dyn Git,
        kind: Kind,
        id: &str,
        digest: String,
        body: BTreeMap<String, serde_json::Value>,
    ) -> Result<Entry, LedgerError> {
        self.verify().map_err(|e| {
            LedgerError::Refused(format!(
                "{e}; the ledger must verify before anything is appended (`dossier ledger verify`)"
            ))
        })?;
        let now = clock.now();
        if let Some(last) = self.entries.last()
            && let Some(last_at) = last.at_time()
            && now < last_at
        {
            return Err(LedgerError::Refused(format!(
                "the clock went backwards: it says {} but entry {} of `{LEDGER_FILE}` was written at {}",
                rfc3339(now),
                last.seq,
                last.at
            )));
        }
        let entry = Entry {
            seq: self.entries.len() as u64 + 1,
            kind,
            id: id.to_owned(),
            at: rfc3339(now),
            digest,
            prev: self.head(),
            git: git.head(),
            body,
        };
        let line = String::from_utf8_lossy(&canonical::bytes(&entry)).into_owned();
        crate::base::atomic::append_line(&root.join(LEDGER_FILE), &line)
            .map_err(|e| LedgerError::Io(format!("cannot append to `{LEDGER_FILE}`: {e}")))?;
        self.entries.push(entry.clone());
        Ok(entry)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::clock::FakeClock;

    fn freeze(ledger: &mut Ledger, root: &Path, clock: &FakeClock, id: &str) -> Entry {
        let decl = serde_json::json!({"title": id});
        let files = BTreeMap::from([("p.md".to_owned(), canonical::sha256_hex(b"text"))]);
        let digest = decision_digest(Kind::Freeze, id, &decl, &files, None);
        let body = BTreeMap::from([
            ("declaration".to_owned(), decl),
            ("files".to_owned(), serde_json::to_value(&files).unwrap()),
        ]);
        ledger
            .append(
                root,
                clock,
                &crate::ledger::git::NoGit,
                Kind::Freeze,
                id,
                digest,
                body,
            )
            .unwrap()
    }

    #[test]
    fn entries_chain_and_lines_are_their_canonical_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let clock = FakeClock::at(1_800_000_000);
        let mut ledger = Ledger::default();
        let a = freeze(&mut ledger, dir.path(), &clock, "a");
        clock.set(1_800_000_060);
        let b = freeze(&mut ledger, dir.path(), &clock, "b");
        assert_eq!(a.prev, ZERO);
        assert_eq!(b.prev, a.hash());
        assert_eq!(a.at, "2027-01-15T08:00:00.000000Z");
        let text = std::fs::read_to_string(dir.path().join(LEDGER_FILE)).unwrap();
        let first = text.lines().next().unwrap();
        // The hash of an entry is the sha256 of its line: `sha256sum` can check the chain.
        assert_eq!(canonical::sha256_hex(first.as_bytes()), b.prev);
        let again = Ledger::load(dir.path()).unwrap();
        assert_eq!(again.entries, vec![a, b.clone()]);
        assert_eq!(again.head(), b.hash());
        assert_eq!(again.verify(), Ok(()));
    }

    #[test]
    fn a_clock_that_goes_backwards_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let clock = FakeClock::at(1_800_000_000);
        let mut ledger = Ledger::default();
        freeze(&mut ledger, dir.path(), &clock, "a");
        clock.set(1_799_999_999);
        let decl = serde_json::json!({});
        let err = ledger
            .append(
                dir.path(),
                &clock,
                &crate::ledger::git::NoGit,
                Kind::Invalidate,
                "x",
                decision_digest(Kind::Invalidate, "x", &decl, &BTreeMap::new(), None),
                BTreeMap::new(),
            )
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "the clock went backwards: it says 2027-01-15T07:59:59.000000Z but entry 1 of `dossier.ledger` was written at 2027-01-15T08:00:00.000000Z"
        );
        assert_eq!(Ledger::load(dir.path()).unwrap().entries.len(), 1);
    }

    #[test]
    fn the_same_time_twice_is_allowed() {
        let dir = tempfile::tempdir().unwrap();
        let clock = FakeClock::at(1_800_000_000);
        let mut ledger = Ledger::default();
        freeze(&mut ledger, dir.path(), &clock, "a");
        freeze(&mut ledger, dir.path(), &clock, "b");
        assert_eq!(ledger.verify(), Ok(()));
    }

    #[test]
    fn seal_commitment_is_sha256_of_tag_nonce_and_bytes() {
        // python3: hashlib.sha256(b'dossier-seal-v1\0' + b'\0' * 32 + b'secret').hexdigest()
        assert_eq!(
            seal_commitment(&[0u8; 32], b"secret"),
            "d89e9f098c092602fde47da785e3081a4d043078ef34f0afbe19ff4d24923954"
        );
    }
}
