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
/// A run of consecutive sequence numbers, `(first, last)`.
pub type Run = (u64, u64);

/// The form new entries are written in: `digest` covers the whole entry.
pub const FORM: u64 = 2;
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
    Checkpoint,
    Sign,
    Timestamp,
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
            Kind::Checkpoint => "checkpoint",
            Kind::Sign => "sign",
            Kind::Timestamp => "timestamp",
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
    /// The entry's form: absent in the first form (whose `digest` is what it commits to),
    /// [`FORM`] in the second (whose `digest` covers the whole entry, and whose `content` is
    /// what it commits to).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub form: Option<u64>,
    /// What an entry of the second form commits to (the first form's `digest`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub content: Option<String>,
    /// The kind's own fields.
    #[serde(flatten)]
    pub body: BTreeMap<String, serde_json::Value>,
}

impl Entry {
    /// The entry's hash: sha256 of its canonical bytes.
    pub fn hash(&self) -> String {
        canonical::digest(self)
    }

    /// What the entry commits to (the table above): its `content` in the second form, its
    /// `digest` in the first.
    pub fn content_digest(&self) -> &str {
        match self.form {
            Some(_) => self.content.as_deref().unwrap_or(""),
            None => &self.digest,
        }
    }

    /// The whole-entry digest of the second form: sha256 of the entry's canonical bytes with
    /// the `digest` member removed.
    pub fn whole_digest(&self) -> String {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.remove("digest");
        }
        canonical::digest(&v)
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
        let mut second_form: Option<u64> = None;
        let mut checkpoints = crate::ledger::checkpoint::Committed::default();
        for (i, e) in self.entries.iter().enumerate() {
            let k = i as u64 + 1;
            let bad = |why: String| Err(LedgerError::Bad { entry: k, why });
            if self.noncanonical == Some(k) {
                return bad(
                    "its line is not the entry's canonical bytes (RFC 8785: no spaces, sorted keys, shortest numbers), so `sha256sum` of the line is not the hash the chain uses".to_owned(),
                );
            }
            match (e.form, &e.content) {
                (Some(FORM), Some(_)) => {
                    if e.whole_digest() != e.digest {
                        return bad(format!(
                            "its bytes no longer hash to its `digest`: {} `{}` was edited after it was written",
                            e.kind.as_str(),
                            e.id
                        ));
                    }
                    second_form = Some(k);
                }
                (Some(FORM), None) => {
                    return bad("it is of the second form but has no `content`".to_owned());
                }
                (Some(f), _) => {
                    return bad(format!(
                        "`form` is {f}, which this dossier does not know (it writes form {FORM})"
                    ));
                }
                (None, Some(_)) => {
                    return bad(
                        "it has a `content`, a field of the second form, but no `form` (its `form` was removed or altered)"
                            .to_owned(),
                    );
                }
                (None, None) => {
                    if let Some(j) = second_form {
                        return bad(format!(
                            "it is of the first form, after entry {j} of the second: a ledger never goes back to the first form (its `form` was removed or altered)"
                        ));
                    }
                }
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
                    if want != e.content_digest() {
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
                    if seal.content_digest() != e.content_digest() {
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
                Kind::Checkpoint => {
                    if let Err(why) = checkpoints.apply(e) {
                        return bad(why);
                    }
                }
                Kind::Sign | Kind::Timestamp => {
                    if e.content_digest() != e.prev {
                        return bad(format!(
                            "it attests `{}`, which is not the hash of the entry before it",
                            e.content_digest()
                        ));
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

    /// The entries of each form, as runs of consecutive sequence numbers: `(first, second)`.
    pub fn forms(&self) -> (Vec<Run>, Vec<Run>) {
        let mut first: Vec<Run> = Vec::new();
        let mut second: Vec<Run> = Vec::new();
        for e in &self.entries {
            let runs = if e.form.is_some() {
                &mut second
            } else {
                &mut first
            };
            match runs.last_mut() {
                Some((_, end)) if *end + 1 == e.seq => *end = e.seq,
                _ => runs.push((e.seq, e.seq)),
            }
        }
        (first, second)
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
        content: String,
        body: BTreeMap<String, serde_json::Value>,
    ) -> Result<Entry, LedgerError> {
        let entry = self.next(clock, git, kind, id, content, body)?;
        self.push(root, entry)
    }

    /// Writes `entry`, made by [`Ledger::next`] of this ledger, as its new last line (fsynced).
    pub fn push(&mut self, root: &Path, entry: Entry) -> Result<Entry, LedgerError> {
        let line = String::from_utf8_lossy(&canonical::bytes(&entry)).into_owned();
        crate::base::atomic::append_line(&root.join(LEDGER_FILE), &line)
            .map_err(|e| LedgerError::Io(format!("cannot append to `{LEDGER_FILE}`: {e}")))?;
        self.entries.push(entry.clone());
        Ok(entry)
    }

    /// The entry [`Ledger::append`] would append, after the same checks; nothing is written.
    pub fn next(
        &self,
        clock: &dyn Clock,
        git: &dyn Git,
        kind: Kind,
        id: &str,
        content: String,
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
        let mut entry = Entry {
            seq: self.entries.len() as u64 + 1,
            kind,
            id: id.to_owned(),
            at: rfc3339(now),
            digest: String::new(),
            prev: self.head(),
            git: git.head(),
            form: Some(FORM),
            content: Some(content),
            body,
        };
        entry.digest = entry.whole_digest();
        Ok(entry)
    }

    /// The ledger's bytes: every entry's canonical bytes, one a line.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        for e in &self.entries {
            out.extend(canonical::bytes(e));
            out.push(b'\n');
        }
        out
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

    /// A ledger of every kind that dossier writes without reading files.
    fn ledger_of_every_kind(root: &Path) -> Ledger {
        let clock = FakeClock::at(1_800_000_000);
        let mut ledger = Ledger::default();
        freeze(&mut ledger, root, &clock, "a");
        let git = crate::ledger::git::NoGit;
        let body = |pairs: &[(&str, serde_json::Value)]| -> BTreeMap<String, serde_json::Value> {
            pairs
                .iter()
                .map(|(k, v)| ((*k).to_owned(), v.clone()))
                .collect()
        };
        clock.set(1_800_000_100);
        let sha = canonical::sha256_hex(b"measured");
        let record = body(&[("path", "m.csv".into()), ("size", 8.into())]);
        ledger
            .append(root, &clock, &git, Kind::Record, "m", sha, record)
            .unwrap();
        let commitment = seal_commitment(&[7u8; 32], b"map");
        let seal = body(&[("path", "map.json".into())]);
        ledger
            .append(
                root,
                &clock,
                &git,
                Kind::Seal,
                "map",
                commitment.clone(),
                seal,
            )
            .unwrap();
        clock.set(1_800_000_200);
        let unseal = body(&[("nonce", hex::encode([7u8; 32]).into())]);
        ledger
            .append(root, &clock, &git, Kind::Unseal, "map", commitment, unseal)
            .unwrap();
        freeze(&mut ledger, root, &clock, "b");
        ledger
    }

    #[test]
    fn every_one_byte_edit_of_every_entry_is_caught_and_names_the_entry() {
        let dir = tempfile::tempdir().unwrap();
        let ledger = ledger_of_every_kind(dir.path());
        assert_eq!(ledger.verify(), Ok(()));
        let text = std::fs::read_to_string(dir.path().join(LEDGER_FILE)).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 5);
        let mut edits = 0;
        for (i, line) in lines.iter().enumerate() {
            for pos in 0..line.len() {
                let b = line.as_bytes()[pos];
                for new in [b ^ 0x01, b ^ 0x20, if b == b'0' { b'1' } else { b'0' }] {
                    if new == b || new == b'\n' {
                        continue;
                    }
                    let mut bytes = text.clone().into_bytes();
                    let offset: usize = lines[..i].iter().map(|l| l.len() + 1).sum();
                    bytes[offset + pos] = new;
                    let edited = String::from_utf8_lossy(&bytes);
                    let result = Ledger::parse(&edited).verify();
                    let k = i as u64 + 1;
                    match result {
                        Err(LedgerError::Bad { entry, .. }) if entry == k => {}
                        other => panic!(
                            "entry {k}, byte {pos}: {:?} -> {:?} gave {other:?}",
                            b as char, new as char
                        ),
                    }
                    edits += 1;
                }
            }
        }
        assert!(edits > 3000, "{edits} edits");
    }

    #[test]
    fn the_last_entry_s_time_is_covered() {
        let dir = tempfile::tempdir().unwrap();
        let ledger = ledger_of_every_kind(dir.path());
        let text = std::fs::read_to_string(dir.path().join(LEDGER_FILE)).unwrap();
        let last = ledger.entries.last().unwrap();
        let cut = text.trim_end().rfind('\n').unwrap() + 1;
        let edited = format!(
            "{}{}",
            &text[..cut],
            text[cut..].replacen(&last.at, &last.at.replacen("2027", "2007", 1), 1)
        );
        assert_ne!(edited, text);
        assert_eq!(
            Ledger::parse(&edited).verify(),
            Err(LedgerError::Bad {
                entry: 5,
                why: "its bytes no longer hash to its `digest`: freeze `b` was edited after it was written".to_owned()
            })
        );
    }

    #[test]
    fn first_form_entries_verify_by_the_first_rule_and_a_ledger_never_goes_back() {
        // An entry of the first form, as dossier wrote them before whole-entry digests.
        let decl = serde_json::json!({"title": "a"});
        let files = BTreeMap::from([("p.md".to_owned(), canonical::sha256_hex(b"text"))]);
        let old = Entry {
            seq: 1,
            kind: Kind::Freeze,
            id: "a".to_owned(),
            at: "2027-01-15T08:00:00.000000Z".to_owned(),
            digest: decision_digest(Kind::Freeze, "a", &decl, &files, None),
            prev: ZERO.to_owned(),
            git: None,
            form: None,
            content: None,
            body: BTreeMap::from([
                ("declaration".to_owned(), decl),
                ("files".to_owned(), serde_json::to_value(&files).unwrap()),
            ]),
        };
        let line = String::from_utf8(canonical::bytes(&old)).unwrap();
        assert!(!line.contains("form"), "{line}");
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(LEDGER_FILE), format!("{line}\n")).unwrap();
        let mut ledger = Ledger::load(dir.path()).unwrap();
        assert_eq!(ledger.verify(), Ok(()));
        let clock = FakeClock::at(1_800_000_100);
        let new = freeze(&mut ledger, dir.path(), &clock, "b");
        assert_eq!(new.form, Some(FORM));
        assert_eq!(ledger.forms(), (vec![(1, 1)], vec![(2, 2)]));
        assert_eq!(ledger.verify(), Ok(()));
        // The first form's weakness, which the second closes: its time is not covered.
        let text = std::fs::read_to_string(dir.path().join(LEDGER_FILE)).unwrap();
        let moved = text.replacen("2027-01-15T08:00:00", "2027-01-15T07:00:00", 1);
        let only_old = moved.lines().next().unwrap().to_owned() + "\n";
        assert_eq!(Ledger::parse(&only_old).verify(), Ok(()));
        // A ledger cannot go back: an entry of the first form after one of the second.
        let mut back = new.clone();
        back.seq = 3;
        back.prev = new.hash();
        back.form = None;
        back.content = None;
        back.digest = new.content_digest().to_owned();
        let appended = format!(
            "{text}{}\n",
            String::from_utf8(canonical::bytes(&back)).unwrap()
        );
        assert_eq!(
            Ledger::parse(&appended).verify(),
            Err(LedgerError::Bad {
                entry: 3,
                why: "it is of the first form, after entry 2 of the second: a ledger never goes back to the first form (its `form` was removed or altered)".to_owned()
            })
        );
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
