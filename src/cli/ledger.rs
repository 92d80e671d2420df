//! The commands of the ledger: `freeze`, `record`, `seal`, `unseal` (one entry each, through
//! [`crate::ledger::decide`]) and `ledger list|verify|head|rules`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Subcommand;
use serde::Serialize;

use super::open::{with_project, with_project_pending};
use super::{Printer, project_root};
use crate::base::exit_code;
use crate::ledger::chain::{Entry, Ledger, LedgerError};
use crate::ledger::decide::{Context, Done, Refusal};
use crate::ledger::rules::{Disclosure, Finding};
use crate::project::campaign::Campaign;
use crate::project::loader::Project;

/// The arguments of `dossier freeze`.
#[derive(clap::Args, Debug)]
pub struct FreezeArgs {
    id: String,
    /// Confirm without asking (required when stdin is not a terminal).
    #[arg(long)]
    yes: bool,
}

/// The argument of `dossier record`, `seal` and `unseal`: what the entry is about.
#[derive(clap::Args, Debug)]
pub struct IdArgs {
    pub(super) id: String,
}

/// The arguments of `dossier ledger`.
#[derive(clap::Args, Debug)]
pub struct LedgerArgs {
    #[command(subcommand)]
    action: LedgerAction,
    /// Print JSON.
    #[arg(long, global = true)]
    json: bool,
}

/// What `dossier ledger` does.
#[derive(Subcommand, Debug)]
pub enum LedgerAction {
    /// Print every entry.
    List,
    /// Recompute every `prev` and `digest`, and compare the records with the checkpoints that
    /// cover them; name the first bad entry. Check every signature and time-stamp token, and
    /// say who signed which head and which times are proven.
    Verify(TrustArgs),
    /// Sign the head with an SSH key and append a `sign` entry (the SSHSIG format of
    /// `ssh-keygen -Y sign -n dossier-ledger`, over the head's 64 hex characters).
    Sign {
        /// The private key (default: `~/.ssh/id_ed25519`, then `id_ecdsa`, then `id_rsa`).
        #[arg(long, value_name = "PATH")]
        key: Option<PathBuf>,
    },
    /// Ask an RFC 3161 time-stamping authority for a token over the head and append a
    /// `timestamp` entry: proof that every entry so far existed before the token's time.
    Timestamp {
        /// The authority's URL (HTTP POST of `application/timestamp-query`).
        /// (The exchange must finish within 30 seconds.)
        #[arg(long, value_name = "URL")]
        tsa: String,
    },
    /// Print the head hash (publish it elsewhere to anchor the chain).
    Head,
    /// Judge the ledger and the execution records against rules R1–R7; list the failed and
    /// killed executions the records disclose.
    Rules,
}

/// What a reviewer trusts, for `ledger verify` and `verify`: whose keys sign, which
/// authorities time-stamp.
#[derive(clap::Args, Debug, Default, Clone)]
pub struct TrustArgs {
    /// An OpenSSH allowed-signers file (`ssh-keygen(1)`, ALLOWED SIGNERS): each signature must
    /// be by a key it allows for the namespace `dossier-ledger`.
    #[arg(long, value_name = "FILE")]
    pub allowed_signers: Option<PathBuf>,
    /// The CA certificates (PEM) time-stamping authorities must chain to; without it a token's
    /// signature is checked, but its time is reported as not trusted.
    #[arg(long, value_name = "FILE")]
    pub tsa_ca: Option<PathBuf>,
}

/// What [`TrustArgs`] name, read.
pub struct TrustFiles {
    pub allowed_signers: Option<crate::ledger::sshsig::AllowedSigners>,
    pub tsa_ca: Option<Vec<u8>>,
    /// The verifier's clock, seconds since the epoch (a signing key's validity is judged then).
    pub now: i64,
}

impl TrustArgs {
    /// Reads the files; `Err` names the one that does not read or parse.
    pub fn read(&self) -> Result<TrustFiles, String> {
        let allowed_signers = match &self.allowed_signers {
            None => None,
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| format!("cannot read `{}`: {e}", p.display()))?;
                Some(
                    crate::ledger::sshsig::AllowedSigners::parse(&text, &p.display().to_string())
                        .map_err(|e| e.to_string())?,
                )
            }
        };
        let tsa_ca = match &self.tsa_ca {
            None => None,
            Some(p) => {
                let pem =
                    std::fs::read(p).map_err(|e| format!("cannot read `{}`: {e}", p.display()))?;
                crate::ledger::tsa::ca_certificates(&pem)
                    .map_err(|e| format!("`--tsa-ca` `{}`: {e}", p.display()))?;
                Some(pem)
            }
        };
        use crate::base::clock::Clock as _;
        let now = crate::base::clock::SystemClock
            .now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs() as i64);
        Ok(TrustFiles {
            allowed_signers,
            tsa_ca,
            now,
        })
    }
}

impl TrustFiles {
    pub fn trusted(&self) -> crate::ledger::attest::Trusted<'_> {
        crate::ledger::attest::Trusted {
            allowed_signers: self.allowed_signers.as_ref(),
            tsa_ca: self.tsa_ca.as_deref(),
            now: Some(self.now),
        }
    }
}

/// Which entry a ledger command appends.
#[derive(Debug, Clone, Copy)]
pub(super) enum Write {
    Freeze { yes: bool },
    Record,
    Seal,
    Unseal,
}

/// `dossier freeze ID [--yes]`.
pub(super) fn freeze(printer: &Printer, root: Option<&Path>, args: FreezeArgs) -> i32 {
    write(printer, root, Write::Freeze { yes: args.yes }, &args.id)
}

/// `freeze`, `record`, `seal`, `unseal`: one entry, under the project lock.
pub(super) fn write(printer: &Printer, root: Option<&Path>, what: Write, id: &str) -> i32 {
    let body = |project: &Project, c: &Campaign| {
        let _lock = match crate::run::executor::RunLock::acquire(&project.root, false, &mut |m| {
            eprintln!("{m}")
        }) {
            Ok(l) => l,
            Err(p) => {
                printer.error(&p.0);
                return exit_code::PROBLEMS;
            }
        };
        let ledger = match Ledger::load(&project.root) {
            Ok(l) => l,
            Err(e) => {
                printer.error(&e.to_string());
                return exit_code::PROBLEMS;
            }
        };
        let git = crate::ledger::git::SystemGit::new(&project.root);
        let mut say = |m: &str| eprintln!("{m}");
        let mut cx = Context {
            root: &project.root,
            campaign: c,
            ledger,
            clock: &crate::base::clock::SystemClock,
            git: &git,
            say: &mut say,
        };
        let result = match what {
            Write::Freeze { yes } => cx.freeze(id, yes),
            Write::Record => cx.record(id),
            Write::Seal => cx.seal(id),
            Write::Unseal => cx.unseal(id),
        };
        match result {
            Ok(Done::Appended(_) | Done::AlreadyDone) => exit_code::OK,
            Ok(Done::Declined) => exit_code::PROBLEMS,
            Err(Refusal::Problem(m)) => {
                printer.error(&m);
                exit_code::PROBLEMS
            }
            Err(Refusal::Usage(m)) => {
                printer.error(&m);
                exit_code::USAGE
            }
        }
    };
    match what {
        // An amendment being frozen carries new forms: they count while it is checked.
        Write::Freeze { .. } => with_project_pending(printer, root, id, body),
        _ => with_project(printer, root, true, body),
    }
}

/// `dossier ledger list|verify|head|rules [--json]`.
pub(super) fn ledger(printer: &Printer, root: Option<&Path>, args: LedgerArgs) -> i32 {
    let json = args.json;
    match args.action {
        LedgerAction::List => with_ledger(printer, root, |l| list(printer, l, json)),
        LedgerAction::Verify(trust) => {
            let files = match trust.read() {
                Ok(f) => f,
                Err(why) => {
                    printer.error(&why);
                    return exit_code::USAGE;
                }
            };
            let dir = project_root(root);
            with_ledger(printer, root, |l| verify(printer, &dir, l, &files, json))
        }
        LedgerAction::Sign { key } => attest(printer, root, Attest::Sign(key)),
        LedgerAction::Timestamp { tsa } => attest(printer, root, Attest::Timestamp(tsa)),
        LedgerAction::Head => with_ledger(printer, root, |l| head(printer, l, json)),
        LedgerAction::Rules => rules(printer, root, json),
    }
}

/// Runs `f` on the project's ledger, read alone (no manifests needed).
fn with_ledger(printer: &Printer, root: Option<&Path>, f: impl FnOnce(&Ledger) -> i32) -> i32 {
    match Ledger::load(&project_root(root)) {
        Ok(l) => f(&l),
        Err(e) => {
            printer.error(&e.to_string());
            exit_code::PROBLEMS
        }
    }
}

/// An entry as `dossier ledger list --json` prints it: its fields and its `hash` (the sha256 of
/// its line: what `--anchor` takes).
#[derive(Serialize)]
struct Listed<'a> {
    #[serde(flatten)]
    entry: &'a Entry,
    hash: String,
}

/// `dossier ledger list`: every entry that reads, then the error that stopped the reading.
fn list(printer: &Printer, ledger: &Ledger, json: bool) -> i32 {
    if json {
        let entries: Vec<Listed<'_>> = ledger
            .entries
            .iter()
            .map(|entry| Listed {
                entry,
                hash: entry.hash(),
            })
            .collect();
        printer.json_sorted(&entries);
    } else {
        let mut text = String::new();
        for e in &ledger.entries {
            let _ = writeln!(
                text,
                "{:>4}  {}  {:<10}  {}  digest {}  hash {}",
                e.seq,
                e.at,
                e.kind.as_str(),
                e.id,
                &e.digest[..e.digest.len().min(16)],
                e.hash()
            );
        }
        printer.out(&text);
    }
    match &ledger.unreadable {
        Some(e) => {
            printer.error(&e.to_string());
            exit_code::PROBLEMS
        }
        None => exit_code::OK,
    }
}

/// `dossier ledger verify --json`: the chain's verdict; `entries` and `head` or `bad_entry` as
/// far as they are known.
#[derive(Serialize)]
struct Verdict {
    ok: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    entries: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    head: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    bad_entry: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    why: Option<String>,
    /// The entries of each form, as `[first, last]` runs.
    forms: Forms,
}

/// Which entries are of which form: `first`, whose `digest` covers only what they commit to,
/// and `second`, whose `digest` covers the whole entry.
#[derive(Serialize)]
struct Forms {
    first: Vec<(u64, u64)>,
    second: Vec<(u64, u64)>,
}

impl Forms {
    fn of(ledger: &Ledger) -> Forms {
        let (first, second) = ledger.forms();
        Forms { first, second }
    }

    /// `entries 1–3, 7` / `none`.
    fn runs(runs: &[(u64, u64)]) -> String {
        let parts: Vec<String> = runs
            .iter()
            .map(|&(a, b)| {
                if a == b {
                    a.to_string()
                } else {
                    format!("{a}–{b}")
                }
            })
            .collect();
        parts.join(", ")
    }

    /// The line `ledger verify` prints, or `None` for an empty ledger.
    fn line(&self) -> Option<String> {
        let mut parts = Vec::new();
        if !self.second.is_empty() {
            parts.push(format!(
                "whole-entry digests: entries {}",
                Forms::runs(&self.second)
            ));
        }
        if !self.first.is_empty() {
            parts.push(format!(
                "first form (the digest covers what the entry commits to, not its seq, time, prev or git): entries {}",
                Forms::runs(&self.first)
            ));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }
}

impl Verdict {
    fn of(ledger: &Ledger, result: &Result<(), LedgerError>) -> Verdict {
        let entries = Some(ledger.entries.len());
        match result {
            Ok(()) => Verdict {
                ok: true,
                entries,
                head: Some(ledger.head()),
                bad_entry: None,
                why: None,
                forms: Forms::of(ledger),
            },
            Err(LedgerError::Bad { entry, why }) => Verdict {
                ok: false,
                entries,
                head: None,
                bad_entry: Some(*entry),
                why: Some(why.clone()),
                forms: Forms::of(ledger),
            },
            Err(e) => Verdict {
                ok: false,
                entries: None,
                head: None,
                bad_entry: None,
                why: Some(e.to_string()),
                forms: Forms::of(ledger),
            },
        }
    }
}

/// `dossier ledger verify`: recomputes the chain; names the first bad entry.
fn verify(printer: &Printer, dir: &Path, ledger: &Ledger, trust: &TrustFiles, json: bool) -> i32 {
    let attestations = crate::ledger::attest::check(ledger, &trust.trusted());
    let result = ledger.verify().and_then(|()| {
        // The records as they are now against the checkpoints that covered them.
        let read = |rel: &str| std::fs::read(dir.join(rel)).ok();
        let differences = crate::ledger::checkpoint::Committed::of(ledger).differences(&read);
        match differences.first() {
            None => Ok(()),
            Some(d) => Err(LedgerError::Bad {
                entry: d.seq,
                why: format!(
                    "`{}` differs from what this checkpoint committed to: {}{}",
                    d.path,
                    d.why,
                    match differences.len() {
                        1 => String::new(),
                        n => format!(" (and {} more records files)", n - 1),
                    }
                ),
            }),
        }
    });
    let result = result.and_then(|()| match attestations.problems().first() {
        None => Ok(()),
        Some((entry, why)) => Err(LedgerError::Bad {
            entry: *entry,
            why: why.clone(),
        }),
    });
    if json {
        let mut v = serde_json::to_value(Verdict::of(ledger, &result)).unwrap_or_default();
        v["attestations"] = serde_json::to_value(&attestations).unwrap_or_default();
        printer.json_sorted(&v);
    }
    match result {
        Ok(()) => {
            if !json {
                eprintln!(
                    "ledger ok: {} entr{}, head {}",
                    ledger.entries.len(),
                    if ledger.entries.len() == 1 {
                        "y"
                    } else {
                        "ies"
                    },
                    ledger.head()
                );
                if let Some(line) = Forms::of(ledger).line() {
                    eprintln!("  {line}");
                }
                for line in attestations.lines() {
                    eprintln!("{line}");
                }
            }
            exit_code::OK
        }
        Err(e) => {
            if !json {
                for line in attestations.lines() {
                    eprintln!("{line}");
                }
            }
            printer.error(&e.to_string());
            exit_code::PROBLEMS
        }
    }
}

/// What `ledger sign` and `ledger timestamp` append.
enum Attest {
    Sign(Option<PathBuf>),
    Timestamp(String),
}

/// The key `ledger sign` uses without `--key`: the first of OpenSSH's default identities.
fn default_key() -> Result<PathBuf, String> {
    let home = std::env::var_os("HOME").ok_or("`HOME` is not set; give `--key PATH`")?;
    let ssh = Path::new(&home).join(".ssh");
    ["id_ed25519", "id_ecdsa", "id_rsa"]
        .iter()
        .map(|n| ssh.join(n))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            format!(
                "no SSH key at `{}/id_ed25519`, `id_ecdsa` or `id_rsa`; give `--key PATH`",
                ssh.display()
            )
        })
}

/// `dossier ledger sign|timestamp`: one attestation entry, under the project lock.
fn attest(printer: &Printer, root: Option<&Path>, what: Attest) -> i32 {
    let dir = project_root(root);
    let _lock = match crate::run::executor::RunLock::acquire(&dir, false, &mut |m| eprintln!("{m}"))
    {
        Ok(l) => l,
        Err(p) => {
            printer.error(&p.0);
            return exit_code::PROBLEMS;
        }
    };
    let mut ledger = match Ledger::load(&dir) {
        Ok(l) => l,
        Err(e) => {
            printer.error(&e.to_string());
            return exit_code::PROBLEMS;
        }
    };
    let git = crate::ledger::git::SystemGit::new(&dir);
    let clock = crate::base::clock::SystemClock;
    let said = match what {
        Attest::Sign(key) => {
            let key = match key.map_or_else(default_key, Ok) {
                Ok(k) if k.exists() => k,
                Ok(k) => {
                    printer.error(&format!("`--key` `{}`: no such file", k.display()));
                    return exit_code::USAGE;
                }
                Err(why) => {
                    printer.error(&why);
                    return exit_code::USAGE;
                }
            };
            crate::ledger::attest::sign(&dir, &mut ledger, &clock, &git, &key).map(|(e, s)| {
                format!(
                    "signed head {} (entry {}) with {}: ledger entry {}",
                    e.prev,
                    e.seq - 1,
                    s.fingerprint,
                    e.seq
                )
            })
        }
        Attest::Timestamp(url) => {
            crate::ledger::attest::timestamp(&dir, &mut ledger, &clock, &git, &url).map(|(e, i)| {
                format!(
                    "timestamped head {} (entry {}) at {} by {}: ledger entry {}",
                    e.prev,
                    e.seq - 1,
                    i.gen_time,
                    i.tsa,
                    e.seq
                )
            })
        }
    };
    match said {
        Ok(line) => {
            eprintln!("{line}");
            exit_code::OK
        }
        Err(e) => {
            printer.error(&e.to_string());
            exit_code::PROBLEMS
        }
    }
}

/// `dossier ledger head --json`.
#[derive(Serialize)]
struct Head {
    entries: usize,
    head: String,
}

/// `dossier ledger head`: the head hash.
fn head(printer: &Printer, ledger: &Ledger, json: bool) -> i32 {
    if json {
        printer.json_sorted(&Head {
            entries: ledger.entries.len(),
            head: ledger.head(),
        });
    } else {
        printer.out(&format!("{}\n", ledger.head()));
    }
    exit_code::OK
}

/// What `dossier ledger rules` found: the problems, and the disclosed executions (which are
/// not problems).
#[derive(Serialize)]
struct Judged {
    #[serde(serialize_with = "as_rules")]
    findings: Vec<Finding>,
    disclosed: Vec<Disclosure>,
}

/// The findings as `ledger rules --json` lists them (each with its code named `rule`).
fn as_rules<S: serde::Serializer>(findings: &[Finding], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(findings.iter().map(Finding::as_rule))
}

/// `dossier ledger rules`: every finding of [`crate::ledger::rules::audit`] and of R7's
/// [`crate::ledger::rules::file_drawer`], then the disclosed (failed and killed) executions; exit 1
/// when a finding is a violation (a disclosure is not, nor is R7's planned sample size alone).
fn rules(printer: &Printer, root: Option<&Path>, json: bool) -> i32 {
    with_project(printer, root, true, |project, c| {
        let judged = match judge(project, c) {
            Ok(j) => j,
            Err(e) => {
                printer.error(&e);
                return exit_code::PROBLEMS;
            }
        };
        if json {
            printer.json_sorted(&judged);
        } else {
            printer.out(&judged.text());
            let n = judged.findings.len();
            let d = judged.disclosed.len();
            eprintln!(
                "{n} finding{}, {d} disclosed execution{}",
                if n == 1 { "" } else { "s" },
                if d == 1 { "" } else { "s" }
            );
        }
        if !judged.findings.is_empty() {
            exit_code::PROBLEMS
        } else {
            exit_code::OK
        }
    })
}

/// Judges the ledger and the execution records of a valid campaign; `Err` when the ledger or
/// the lock does not read.
fn judge(project: &Project, c: &Campaign) -> Result<Judged, String> {
    let ledger = Ledger::load(&project.root).map_err(|e| e.to_string())?;
    let lock = crate::store::lockfile::Lock::load(&project.root).map_err(|e| e.to_string())?;
    // Every finding is a problem (a planned sample not met included); a disclosure is not.
    let mut findings = crate::ledger::rules::audit(&project.root, c, &ledger);
    // The newest execution of a stage may still be running: under a `dossier run` that
    // holds the project lock, or as a Slurm job the next `run --executor slurm` adopts.
    let running = crate::run::executor::RunLock::held(&project.root);
    let open: std::collections::BTreeSet<String> = crate::run::slurm::journal::read(&project.root)
        .unwrap_or_default()
        .into_iter()
        .map(|o| o.launch.execution)
        .collect();
    let in_progress = |_: &str, execution: &str| running || open.contains(execution);
    let records = |stage: &str| {
        crate::store::record::path(&project.root, stage)
            .exists()
            .then(|| crate::store::record::read(&project.root, stage).unwrap_or_default())
    };
    let drawer = crate::ledger::rules::file_drawer(c, Some(&lock), &records, &in_progress);
    // Every records file reads, and belongs to a declared stage.
    let dir = project.root.join("records");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".jsonl"))
        .collect();
    names.sort();
    let files = names.into_iter().map(|n| {
        let text = match std::fs::read(dir.join(&n)) {
            Ok(b) => String::from_utf8(b).map_err(|_| "not UTF-8 text".to_owned()),
            Err(e) => Err(e.to_string()),
        };
        (format!("records/{n}"), text)
    });
    for (subject, message) in crate::ledger::rules::record_findings(c, files) {
        let message = format!("`{subject}`: {message}");
        findings.push(Finding::new("record", subject, message));
    }
    findings.extend(drawer.errors);
    // The drawer is only as complete as the records: they must be what the checkpoints fixed.
    let read = |rel: &str| std::fs::read(project.root.join(rel)).ok();
    for d in crate::ledger::checkpoint::Committed::of(&ledger).differences(&read) {
        let message = format!(
            "`{}` differs from what checkpoint ledger entry {} committed to: {}; the executions disclosed below may be incomplete (restore the file from version control or a backup)",
            d.path, d.seq, d.why
        );
        findings.push(Finding::new("R7", d.path, message));
    }
    Ok(Judged {
        findings,
        disclosed: drawer.disclosed,
    })
}

impl Judged {
    /// A line per finding (`RULE  MESSAGE`), then the disclosed executions.
    fn text(&self) -> String {
        let mut text = String::new();
        for f in &self.findings {
            let _ = writeln!(text, "{}  {}", f.code, f.message);
        }
        if !self.disclosed.is_empty() {
            text.push_str("disclosed (R7: failed and killed executions, kept in the record):\n");
            for d in &self.disclosed {
                let _ = writeln!(text, "  {}", d.line());
            }
        }
        text
    }
}
