//! The commands that write the ledger: `freeze`, `record`, `seal` and `unseal`.
//!
//! Each one checks what it can of the rules first (R3 at `freeze` of an amendment, R5 at
//! `record`, R6 at `unseal`), says exactly what it commits to, and appends one entry. Doing the
//! same thing twice is a no-op that says so; doing a different thing under the same id is
//! refused — the ledger only ever grows.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::Path;

use crate::base::clock::Clock;
use crate::ledger::chain::{Kind, Ledger, seal_commitment};
use crate::ledger::git::Git;
use crate::project::campaign::{Campaign, Decision};
use crate::project::manifest::DeclaredStatus;

/// Where the nonce of seal `id` is kept until it is unsealed.
pub fn nonce_path(id: &str) -> String {
    format!(".dossier/seals/{id}.nonce")
}

/// A fresh seal nonce: 32 bytes from the operating system, the one use of OS randomness
/// (everything seeded draws from [`crate::base::rng::PortableRng`]).
#[allow(clippy::disallowed_methods, reason = "the one draw of OS randomness")]
pub(crate) fn seal_nonce() -> Result<[u8; 32], getrandom::Error> {
    let mut nonce = [0u8; 32];
    getrandom::fill(&mut nonce)?;
    Ok(nonce)
}

/// How a ledger command ended.
#[derive(Debug, PartialEq, Eq)]
pub enum Done {
    /// An entry was appended.
    Appended(u64),
    /// Nothing to do (already done).
    AlreadyDone,
    /// The user said no at the prompt.
    Declined,
}

/// Why a ledger command refused.
#[derive(Debug, PartialEq, Eq)]
pub enum Refusal {
    /// A rule or a state forbids it (exit 1).
    Problem(String),
    /// It needs `--yes` (exit 2).
    Usage(String),
}

impl From<crate::ledger::chain::LedgerError> for Refusal {
    fn from(e: crate::ledger::chain::LedgerError) -> Self {
        Refusal::Problem(e.to_string())
    }
}

/// Everything a ledger command needs.
pub struct Context<'a> {
    pub root: &'a Path,
    pub campaign: &'a Campaign,
    pub ledger: Ledger,
    pub clock: &'a dyn Clock,
    pub git: &'a dyn Git,
    /// Where the command says what it does (stderr).
    pub say: &'a mut dyn FnMut(&str),
}

/// Asks for confirmation: `yes` answers for scripts; a terminal is asked; anything else is
/// refused.
fn confirm(yes: bool, question: &str) -> Result<bool, Refusal> {
    use std::io::IsTerminal;
    if yes {
        return Ok(true);
    }
    if !std::io::stdin().is_terminal() {
        return Err(Refusal::Usage(
            "refusing to commit without confirmation: stdin is not a terminal\n  = hint: pass `--yes` to confirm from a script".to_owned(),
        ));
    }
    eprint!("{question} [y/N] ");
    let _ = std::io::stderr().flush();
    let mut answer = String::new();
    let _ = std::io::stdin().read_line(&mut answer);
    Ok(matches!(answer.trim(), "y" | "Y" | "yes"))
}

fn unknown(what: &str, id: &str, names: impl Iterator<Item = String>) -> Refusal {
    let names: Vec<String> = names.collect();
    let hint = crate::base::diagnostic::did_you_mean(id, names.iter().map(String::as_str));
    let mut msg = format!("no {what} `{id}` is declared");
    if let Some(h) = hint {
        msg.push_str(&format!("\n  = hint: {h}"));
    }
    Refusal::Problem(msg)
}

/// sha256 of a file, or of a directory's canonical `[path, sha256]` listing, and the bytes the
/// seal commitment is taken over (the file's bytes or that listing).
fn content(root: &Path, rel: &str) -> Result<(String, Vec<u8>, u64), Refusal> {
    let path = root.join(rel);
    let meta = std::fs::symlink_metadata(&path)
        .map_err(|e| Refusal::Problem(format!("cannot read `{rel}`: {e}")))?;
    if meta.is_dir() {
        let files = crate::store::hashing::list_tree(&path)
            .map_err(|e| Refusal::Problem(format!("cannot read `{rel}`: {e}")))?;
        let mut pairs = Vec::new();
        let mut size = 0;
        for f in files {
            let bytes = std::fs::read(path.join(&f))
                .map_err(|e| Refusal::Problem(format!("cannot read `{rel}/{f}`: {e}")))?;
            size += bytes.len() as u64;
            pairs.push((f, crate::base::canonical::sha256_hex(&bytes)));
        }
        let listing = crate::store::hashing::listing(&pairs);
        Ok((crate::base::canonical::sha256_hex(&listing), listing, size))
    } else if meta.is_file() {
        let bytes = std::fs::read(&path)
            .map_err(|e| Refusal::Problem(format!("cannot read `{rel}`: {e}")))?;
        Ok((
            crate::base::canonical::sha256_hex(&bytes),
            bytes,
            meta.len(),
        ))
    } else {
        Err(Refusal::Problem(format!(
            "`{rel}` is not a regular file or directory"
        )))
    }
}

impl Context<'_> {
    /// `dossier freeze ID`: a preregistration, amendment or invalidation.
    pub fn freeze(&mut self, id: &str, yes: bool) -> Result<Done, Refusal> {
        let c = self.campaign;
        let Some((kind, d)) = c.decisions.freezable(id) else {
            let names = c
                .decisions
                .preregs
                .keys()
                .chain(c.decisions.amendments.keys())
                .chain(c.decisions.invalidations.keys())
                .cloned();
            return Err(unknown(
                "preregistration, amendment or invalidation",
                id,
                names,
            ));
        };
        let kind = match kind {
            "freeze" => Kind::Freeze,
            "amend" => Kind::Amend,
            _ => Kind::Invalidate,
        };
        let what = match kind {
            Kind::Freeze => "preregistration",
            Kind::Amend => "amendment",
            _ => "invalidation",
        };
        let mut files = BTreeMap::new();
        for f in &d.files {
            let (sha, _, _) = content(self.root, f)?;
            files.insert(f.clone(), sha);
        }
        let commits = crate::ledger::frozen::commits(c, kind, id, d);
        let digest =
            crate::ledger::chain::decision_digest(kind, id, &d.declaration, &files, Some(&commits));
        if let Some(e) = self.ledger.frozen(id) {
            let legacy = e.commits().is_none()
                && e.content_digest()
                    == crate::ledger::chain::decision_digest(
                        kind,
                        id,
                        &d.declaration,
                        &files,
                        None,
                    );
            if e.content_digest() == digest || legacy {
                (self.say)(&format!(
                    "{what} `{id}` is already frozen (ledger entry {}, at {}); nothing to do",
                    e.seq, e.at
                ));
                return Ok(Done::AlreadyDone);
            }
            // What it governs changed, but every change is one its frozen amendments carry
            // (R2 finds nothing): it is still frozen as it was, and there is nothing to freeze.
            let mut judged = c.clone();
            if crate::ledger::rules::check_frozen(self.root, &mut judged, &self.ledger, None)
                .is_empty()
            {
                (self.say)(&format!(
                    "{what} `{id}` is already frozen (ledger entry {}, at {}); what it governs has changed since only as frozen amendments allow; nothing to do",
                    e.seq, e.at
                ));
                return Ok(Done::AlreadyDone);
            }
            return Err(Refusal::Problem(format!(
                "{what} `{id}` was frozen at {} (ledger entry {}) and has changed since (R2)\n  = hint: a frozen document is never edited: restore it, and declare the change as an amendment",
                e.at, e.seq
            )));
        }
        if kind == Kind::Amend {
            self.check_amendment(id, d)?;
        }
        let text = self.describe_freeze(what, id, kind, d, &files, &commits, &digest);
        (self.say)(&text);
        if !confirm(yes, "freeze? this cannot be undone")? {
            (self.say)("not frozen");
            return Ok(Done::Declined);
        }
        let body = BTreeMap::from([
            ("declaration".to_owned(), d.declaration.clone()),
            (
                "files".to_owned(),
                serde_json::to_value(&files).unwrap_or_default(),
            ),
            (
                "commits".to_owned(),
                serde_json::to_value(&commits).unwrap_or_default(),
            ),
        ]);
        let e = self
            .ledger
            .append(self.root, self.clock, self.git, kind, id, digest, body)?;
        (self.say)(&format!(
            "frozen `{id}`: ledger entry {} at {}",
            e.seq, e.at
        ));
        Ok(Done::Appended(e.seq))
    }

    /// What `freeze` shows before it asks: every digest it commits to, and for an amendment
    /// what it changes of the frozen forms.
    #[allow(clippy::too_many_arguments)]
    fn describe_freeze(
        &self,
        what: &str,
        id: &str,
        kind: Kind,
        d: &Decision,
        files: &BTreeMap<String, String>,
        commits: &crate::ledger::chain::Commits,
        digest: &str,
    ) -> String {
        let c = self.campaign;
        // What the ledger holds of the amended preregistration, to say what changes.
        let governed = crate::ledger::frozen::governed(c, &self.ledger, None);
        let before = d.prereg.as_deref().and_then(|p| governed.get(p));
        let mark = |old: Option<bool>| match old {
            Some(true) | None if kind == Kind::Amend && before.is_some() => "  (changed)",
            _ => "",
        };
        let mut text = format!("freeze {what} `{id}`, committing to:\n");
        text.push_str(&format!(
            "  declaration  sha256 {}\n",
            crate::base::canonical::digest(&d.declaration)
        ));
        for (f, sha) in files {
            let old = before.map(|g| g.files.get(f).is_none_or(|(s, _)| s != sha));
            text.push_str(&format!("  {f}  sha256 {sha}{}\n", mark(old)));
        }
        for (name, decl) in &commits.runs {
            let old = before.map(|g| g.runs.get(name).is_none_or(|(v, _)| v != decl));
            text.push_str(&format!(
                "  run `{name}`  sha256 {}{}\n",
                crate::base::canonical::digest(decl),
                mark(old)
            ));
        }
        for (name, decl) in &commits.audits {
            let old = before.map(|g| g.audits.get(name).is_none_or(|(v, _)| v != decl));
            text.push_str(&format!(
                "  audit `{name}`  sha256 {}{}\n",
                crate::base::canonical::digest(decl),
                mark(old)
            ));
        }
        if !commits.stages.is_empty() || kind != Kind::Freeze {
            let n = commits.stages.len();
            let verb = if kind == Kind::Freeze {
                "governs"
            } else {
                "selects"
            };
            text.push_str(&format!(
                "  {verb} {n} run{}: {}\n",
                if n == 1 { "" } else { "s" },
                crate::base::diagnostic::name_list(commits.stages.iter().map(String::as_str), 10)
            ));
        }
        text.push_str(&format!("  digest  {digest}"));
        text
    }

    /// An amendment needs its preregistration frozen, and must come before the first
    /// execution of every run it affects (R3).
    fn check_amendment(&self, id: &str, d: &Decision) -> Result<(), Refusal> {
        let prereg = d.prereg.as_deref().unwrap_or("");
        if self.ledger.frozen(prereg).is_none() {
            return Err(Refusal::Problem(format!(
                "amendment `{id}` amends `{prereg}`, which is not frozen\n  = hint: freeze the preregistration first: `dossier freeze {prereg}`"
            )));
        }
        let c = self.campaign;
        let governed = crate::ledger::frozen::governed(c, &self.ledger, None);
        let g = governed.get(prereg);
        let commits = crate::ledger::frozen::commits(c, Kind::Amend, id, d);
        // A run's declaration is shared by all its expansions: an amendment that changes it
        // affects every one of them.
        for (decl, form) in &commits.runs {
            if g.and_then(|g| g.runs.get(decl))
                .is_some_and(|(f, _)| f == form)
            {
                continue;
            }
            let left: Vec<&str> = c
                .stages
                .iter()
                .enumerate()
                .filter(|(i, s)| &s.decl == decl && !d.selects.contains(i))
                .map(|(_, s)| s.id.as_str())
                .collect();
            if !left.is_empty() {
                return Err(Refusal::Problem(format!(
                    "amendment `{id}` changes run `{decl}`, whose declaration all its expansions share, but does not affect {}\n  = hint: let it affect `{decl}@*` (or declare the changed expansions as a run of their own)",
                    crate::base::diagnostic::name_list(left.iter().copied(), 5)
                )));
            }
        }
        // Files frozen by another preregistration are not this amendment's to replace.
        for f in &d.files {
            let theirs = governed.iter().find(|(p, o)| {
                p.as_str() != prereg
                    && o.files.contains_key(f)
                    && !g.is_some_and(|g| g.files.contains_key(f))
            });
            if let Some((other, _)) = theirs {
                return Err(Refusal::Problem(format!(
                    "amendment `{id}` amends `{prereg}` but lists `{f}`, which `{other}` froze\n  = hint: a new version of `{other}`'s file is an amendment of `{other}`"
                )));
            }
        }
        // What it affects: the runs it selects, and everything that reads what it changes (a
        // new version of a file, an audit or a split its rules or runs use).
        let mut affected: BTreeMap<usize, String> = BTreeMap::new();
        for &i in &d.selects {
            affected.insert(i, String::new());
        }
        let changed_files: Vec<String> = d
            .files
            .iter()
            .filter(|f| {
                let now = crate::ledger::rules::file_sha256(self.root, f);
                g.and_then(|g| g.files.get(*f))
                    .map(|(sha, _)| Some(sha.clone()))
                    != Some(now)
            })
            .map(|f| crate::project::validator::normalize(f))
            .collect();
        for (i, s) in c.stages.iter().enumerate() {
            let reads_file = s
                .deps
                .iter()
                .map(|p| crate::project::validator::normalize(p))
                .find(|p| changed_files.contains(p));
            if let Some(p) = reads_file {
                affected.entry(i).or_insert(format!("it reads `{p}`"));
            }
            let changed_audit = s.kind() == crate::project::campaign::StageKind::Audit
                && commits.audits.get(&s.decl).is_some_and(|form| {
                    g.and_then(|g| g.audits.get(&s.decl))
                        .is_none_or(|(f, _)| f != form)
                });
            if changed_audit {
                affected
                    .entry(i)
                    .or_insert("its declaration changes".to_owned());
            }
            let changed_split = s.splits.iter().find(|n| {
                commits
                    .splits
                    .get(*n)
                    .is_some_and(|h| g.and_then(|g| g.splits.get(*n)).is_none_or(|(f, _)| f != h))
            });
            if let Some(n) = changed_split {
                affected.entry(i).or_insert(format!("it uses split `{n}`"));
            }
        }
        let mut started = Vec::new();
        for (&i, why) in &affected {
            let stage = &c.stages[i];
            if let Some(first) = crate::ledger::rules::executions(self.root, &stage.id).first() {
                let why = if why.is_empty() {
                    String::new()
                } else {
                    format!(" ({why})")
                };
                started.push(format!(
                    "`{}`{why} first started at {}",
                    stage.id, first.start
                ));
            }
        }
        if !started.is_empty() {
            return Err(Refusal::Problem(format!(
                "amendment `{id}` comes too late: {} (R3)\n  = hint: an amendment must be frozen before the first execution of any run it affects; declare new runs, or an invalidation",
                started.join(", ")
            )));
        }
        Ok(())
    }

    /// `dossier record ID`: an external artifact's content hash.
    pub fn record(&mut self, id: &str) -> Result<Done, Refusal> {
        let c = self.campaign;
        let Some(a) = c.decisions.artifacts.get(id) else {
            return Err(unknown(
                "artifact",
                id,
                c.decisions.artifacts.keys().cloned(),
            ));
        };
        let path = a.files.first().cloned().unwrap_or_default();
        if a.status == Some(DeclaredStatus::Confirmatory)
            && let Some(p) = &a.prereg
            && self.ledger.frozen(p).is_none()
        {
            return Err(Refusal::Problem(format!(
                "artifact `{id}` is confirmatory but its preregistration `{p}` is not frozen: a confirmatory measurement is recorded after its plan (R5)\n  = hint: freeze it first with `dossier freeze {p}`, or declare the artifact `status: exploratory`"
            )));
        }
        if let Some(seal) = &a.blind_to
            && let Some(u) = self.ledger.find(Kind::Unseal, seal)
        {
            return Err(Refusal::Problem(format!(
                "artifact `{id}` is blind to `{seal}`, which was unsealed at {} (ledger entry {}): data recorded after the reveal is not blind (R6)",
                u.at, u.seq
            )));
        }
        let (sha, _, size) = content(self.root, &path)?;
        if let Some(e) = self.ledger.find(Kind::Record, id) {
            if e.content_digest() == sha {
                (self.say)(&format!(
                    "artifact `{id}` is already recorded with this content (ledger entry {}, at {}); nothing to do",
                    e.seq, e.at
                ));
                return Ok(Done::AlreadyDone);
            }
            return Err(Refusal::Problem(format!(
                "artifact `{id}` was recorded at {} (ledger entry {}) with sha256 {}; `{path}` has changed since (sha256 {sha})\n  = hint: a recorded measurement is never replaced; declare a new artifact, and invalidate what used the old one",
                e.at,
                e.seq,
                e.content_digest()
            )));
        }
        let body = BTreeMap::from([
            ("path".to_owned(), serde_json::json!(path)),
            ("size".to_owned(), serde_json::json!(size)),
            ("declaration".to_owned(), a.declaration.clone()),
        ]);
        let e = self.ledger.append(
            self.root,
            self.clock,
            self.git,
            Kind::Record,
            id,
            sha.clone(),
            body,
        )?;
        (self.say)(&format!(
            "recorded `{id}` (`{path}`, {size} bytes, sha256 {sha}): ledger entry {} at {}",
            e.seq, e.at
        ));
        Ok(Done::Appended(e.seq))
    }

    /// `dossier seal ID`: commits to a secret file with a fresh nonce kept under `.dossier/`.
    pub fn seal(&mut self, id: &str) -> Result<Done, Refusal> {
        let c = self.campaign;
        let Some(s) = c.decisions.seals.get(id) else {
            return Err(unknown(
                "sealed file",
                id,
                c.decisions.seals.keys().cloned(),
            ));
        };
        let path = s.files.first().cloned().unwrap_or_default();
        if let Some(e) = self.ledger.find(Kind::Seal, id) {
            (self.say)(&format!(
                "`{id}` is already sealed (ledger entry {}, at {}); nothing to do",
                e.seq, e.at
            ));
            return Ok(Done::AlreadyDone);
        }
        if self.git.tracks(&path) {
            return Err(Refusal::Problem(format!(
                "`{path}` is tracked by git: a sealed file must stay secret until it is unsealed\n  = hint: `git rm --cached {path}` and add it to `.gitignore`"
            )));
        }
        let (_, bytes, _) = content(self.root, &path)?;
        let nonce = seal_nonce()
            .map_err(|e| Refusal::Problem(format!("cannot draw a random nonce: {e}")))?;
        let nonce_hex = hex::encode(nonce);
        let nonce_file = self.root.join(nonce_path(id));
        crate::base::atomic::write(&nonce_file, format!("{nonce_hex}\n").as_bytes())
            .map_err(|e| Refusal::Problem(format!("cannot write `{}`: {e}", nonce_path(id))))?;
        let commitment = seal_commitment(&nonce, &bytes);
        let body = BTreeMap::from([("path".to_owned(), serde_json::json!(path))]);
        let e = self.ledger.append(
            self.root,
            self.clock,
            self.git,
            Kind::Seal,
            id,
            commitment.clone(),
            body,
        )?;
        (self.say)(&format!(
            "sealed `{id}` (`{path}`): commitment {commitment}, ledger entry {} at {}\nthe nonce is in `{}`: back it up (it is not in the ledger) until `dossier unseal {id}`",
            e.seq,
            e.at,
            nonce_path(id)
        ));
        Ok(Done::Appended(e.seq))
    }

    /// `dossier unseal ID`: publishes the nonce, once every blind run and artifact is done (R6).
    pub fn unseal(&mut self, id: &str) -> Result<Done, Refusal> {
        let c = self.campaign;
        if !c.decisions.seals.contains_key(id) {
            return Err(unknown(
                "sealed file",
                id,
                c.decisions.seals.keys().cloned(),
            ));
        }
        let Some(seal) = self.ledger.find(Kind::Seal, id).cloned() else {
            return Err(Refusal::Problem(format!(
                "`{id}` was never sealed\n  = hint: `dossier seal {id}` first"
            )));
        };
        if let Some(e) = self.ledger.find(Kind::Unseal, id) {
            (self.say)(&format!(
                "`{id}` is already unsealed (ledger entry {}, at {}); nothing to do",
                e.seq, e.at
            ));
            return Ok(Done::AlreadyDone);
        }
        let mut waiting = Vec::new();
        for s in c
            .stages
            .iter()
            .filter(|s| s.blind_to.as_deref() == Some(id))
        {
            let runs = crate::ledger::rules::executions(self.root, &s.id);
            match runs.last() {
                None => waiting.push(format!("run `{}` (never run)", s.id)),
                Some(x) if x.outcome.is_none() => {
                    waiting.push(format!("run `{}` (running, or killed)", s.id))
                }
                Some(x) if x.outcome != Some(crate::store::record::Outcome::Succeeded) => {
                    waiting.push(format!("run `{}` (its last execution failed)", s.id))
                }
                _ => {}
            }
        }
        for (aid, a) in &c.decisions.artifacts {
            if a.blind_to.as_deref() == Some(id) && self.ledger.find(Kind::Record, aid).is_none() {
                waiting.push(format!("artifact `{aid}` (not recorded)"));
            }
        }
        if !waiting.is_empty() {
            return Err(Refusal::Problem(format!(
                "cannot unseal `{id}`: what is blind to it has not finished: {} (R6)",
                waiting.join(", ")
            )));
        }
        let path = seal.body.get("path").and_then(|p| p.as_str()).unwrap_or("");
        let text = std::fs::read_to_string(self.root.join(nonce_path(id))).map_err(|e| {
            Refusal::Problem(format!(
                "cannot read the nonce `{}`: {e}\n  = hint: restore it from your backup",
                nonce_path(id)
            ))
        })?;
        let nonce = decode_hex(text.trim()).ok_or_else(|| {
            Refusal::Problem(format!("`{}` is not 32 bytes of hex", nonce_path(id)))
        })?;
        let (_, bytes, _) = content(self.root, path)?;
        if seal_commitment(&nonce, &bytes) != seal.content_digest() {
            return Err(Refusal::Problem(format!(
                "`{path}` does not match the commitment of seal `{id}` (ledger entry {}): it changed since it was sealed, or the nonce is wrong",
                seal.seq
            )));
        }
        let body = BTreeMap::from([("nonce".to_owned(), serde_json::json!(text.trim()))]);
        let e = self.ledger.append(
            self.root,
            self.clock,
            self.git,
            Kind::Unseal,
            id,
            seal.content_digest().to_owned(),
            body,
        )?;
        (self.say)(&format!(
            "unsealed `{id}`: nonce {} published in ledger entry {} at {}; anyone can now check sha256(\"dossier-seal-v1\\0\" ‖ nonce ‖ `{path}`) = {}",
            text.trim(),
            e.seq,
            e.at,
            seal.content_digest()
        ));
        Ok(Done::Appended(e.seq))
    }
}

/// 64 hex digits → 32 bytes.
pub fn decode_hex(s: &str) -> Option<Vec<u8>> {
    hex::decode(s).ok().filter(|b| b.len() == 32)
}
