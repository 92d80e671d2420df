//! The verifier: `dossier verify ARCHIVE`, the reviewer's command.
//!
//! Four stages over one streaming pass, a file each. (1) `read`: [`read()`] reads the tar (or
//! gzipped tar) once through [`super::tar_read`], rejecting anything unsafe, while every file
//! is hashed (sha512 on one thread, sha256 and blake3 on another) and only small or control
//! files (the ledger, lock, records, manifests, checklist, tables, sidecars, audit results) are
//! held in memory: nothing is extracted, nothing is written. (2) `bag`: BagIt completeness and
//! validity ([`bag_checks`]). (3) `semantics`: the ledger chain and `--expect-head`/`--anchor`,
//! frozen documents and seals, the archived project re-validated from memory, rules R1–R7 over
//! the archived records, the lock against the archived artifacts and records, every locked
//! stage's key recomputed, every table re-rendered in memory, recorded artifacts,
//! placeholders, sidecars, numbers typed by hand (`typed`), and the checklist item by item.
//! (4) `recompute`: with `--recompute`, [`recompute()`], in memory through
//! [`crate::base::tree::Tree`]; what an audit reads that the first pass did not hold is copied
//! by a second pass (in `read`) into a [`Spool`], one anonymous temporary file (unlinked from
//! the start, so nothing named is left behind, even by a `kill -9`).
//!
//! Every problem is a [`Finding`] with a stable code and the file or entry it concerns; the
//! codes are listed in docs/release.md ("Finding codes").

mod bag;
mod read;
mod recompute;
mod semantics;
mod typed;

use std::io::Read;
use std::path::Path;

use serde::Serialize;

use super::tar_read::{Limits, Reject};
pub use crate::ledger::rules::Finding;
pub use bag::bag_checks;
pub use read::{Archived, ArchivedFile, HOLD_RECORDS, Holder, Spool, read};
pub(crate) use read::{REMOVE_ON_INTERRUPT, exit_on_interrupt};
pub use recompute::recompute;
pub(crate) use semantics::{artifact_mismatches, frozen_mismatches, lock_mismatches};
pub use semantics::{campaign, loaded, stage_records};

impl From<Reject> for Finding {
    /// The reader's rejection of an entry: its code, the entry, why.
    fn from(r: Reject) -> Finding {
        Finding::new(r.code, r.entry, r.message)
    }
}

/// How to verify.
#[derive(Debug, Clone)]
pub struct Options {
    pub limits: Limits,
    pub expect_head: Option<String>,
    /// Heads published earlier (`--anchor`): the ledger must hold an entry whose line hashes to
    /// each, so everything up to it is fixed.
    pub anchors: Vec<String>,
    pub recompute: bool,
    /// `--recompute`: at most this many bytes are copied into the private temporary file (the
    /// files an audit reads that are too large to hold in memory).
    pub max_spool: u64,
    /// Also hash the tar stream in the same pass ([`Archived::identity`]), for the report (and
    /// `--reexecute`'s default seed).
    pub identity: bool,
    /// Whose keys may sign the ledger (`--allowed-signers`).
    pub allowed_signers: Option<crate::ledger::sshsig::AllowedSigners>,
    /// The CA certificates (PEM) time-stamping authorities must chain to (`--tsa-ca`).
    pub tsa_ca: Option<Vec<u8>>,
    /// The verifier's clock (seconds since the epoch), at which signing keys are judged valid
    /// when no trusted time-stamp covers a signature.
    pub now: Option<i64>,
    /// The release will be extracted after the checks (`--reexecute`,
    /// [`crate::archive::reexecute`]): an archive that cannot be read twice (a pipe) then has
    /// every file held by the one pass.
    pub reexecute: bool,
}

/// The default of [`Options::max_spool`]: 16 GiB.
pub const MAX_SPOOL: u64 = 16 << 30;

impl Default for Options {
    fn default() -> Options {
        Options {
            limits: Limits::default(),
            expect_head: None,
            anchors: Vec::new(),
            recompute: false,
            max_spool: MAX_SPOOL,
            identity: false,
            allowed_signers: None,
            tsa_ca: None,
            now: None,
            reexecute: false,
        }
    }
}

/// The checklist verdict on one item, as reported.
#[derive(Debug, Clone, Serialize)]
pub struct ItemReport {
    pub id: String,
    pub text: String,
    pub satisfied: bool,
    pub missing: Vec<String>,
    /// What each requirement matched: how many, and the first few files.
    pub evidence: Vec<super::checklist::Evidence>,
    /// What each `every:` entry expected (`count`) and found missing, by name (absent when
    /// the item has none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub every: Vec<super::checklist::EveryEvidence>,
    /// With `min` or `max`: the count they bound (the archived files matching any of the
    /// item's globs, each once, plus the things of each kind it requires).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<u64>,
    /// The bound the count breaks, in words (`2 counted, fewer than min 3`), for the text
    /// summary (the JSON has `count`, `min` and `max`).
    #[serde(skip)]
    pub out_of_bounds: Option<String>,
}

/// Everything `verify` says.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Report {
    pub ok: bool,
    pub top: String,
    pub gzip: bool,
    /// Every file of the bag (tag files too), and their bytes.
    pub files: usize,
    pub bytes: u64,
    /// The files under `data/` (what `pack` counts), and their bytes.
    pub payload_files: usize,
    pub payload_bytes: u64,
    pub ledger_head: Option<String>,
    pub findings: Vec<Finding>,
    /// The failed and killed executions the archived records disclose (R7): reported, not
    /// findings.
    pub disclosed: Vec<crate::ledger::rules::Disclosure>,
    /// `None` when the archive has no checklist.
    pub checklist: Option<Vec<ItemReport>>,
    pub warnings: Vec<String>,
    /// Whether the semantic stage ran (it does not after a rejection in stage 1).
    pub checked_semantics: bool,
    /// What was recomputed and compared (whether it matched is in `findings`).
    pub checked: Checked,
    /// For every confirmatory run, whether it is provably computed after its freeze (its
    /// command carries the seed drawn from the archived freeze entry).
    pub after_freeze: Vec<crate::ledger::rules::AfterFreeze>,
    /// The ledger's signatures and time-stamp tokens, checked against what the reviewer
    /// trusts.
    pub attestations: crate::ledger::attest::Attestations,
    /// The last ledger entry that something the reviewer trusts fixes: the head they expect
    /// (`--expect-head`), an `--anchor` found, or a signature or time-stamp checked against
    /// `--allowed-signers` / `--tsa-ca`. Everything after it, checkpoints included, is the
    /// author's claim. `None`: nothing is fixed.
    pub fixed_until: Option<u64>,
    /// How many entries the archived ledger has.
    pub ledger_entries: Option<u64>,
    /// `--reexecute`: the seed the run stages were drawn with (`0x` and 16 hex digits), once
    /// they were drawn.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reexecute_seed: Option<String>,
    /// `--reexecute`: how many run stages the draw was made from (those with a success in the
    /// archived lock).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reexecute_candidates: Option<usize>,
    /// `--reexecute`: each drawn run stage and what its re-execution gave, in the campaign's
    /// order (a mismatch is also in `findings`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reexecuted: Option<Vec<super::reexecute::Reexecuted>>,
}

impl Report {
    /// `fixed by what you trust: …`: how far the reviewer's trust fixes the ledger (`None` for
    /// an empty ledger).
    pub fn fixed_line(&self) -> Option<String> {
        let entries = self.ledger_entries.filter(|&n| n > 0)?;
        Some(match self.fixed_until {
            Some(n) if n >= entries => format!(
                "fixed by what you trust: the whole ledger (entries 1–{entries}), the records its checkpoints cover included"
            ),
            Some(n) if n + 1 == entries => format!(
                "fixed by what you trust: entries 1–{n}; entry {entries} could have been rewritten by the author"
            ),
            Some(n) => format!(
                "fixed by what you trust: entries 1–{n}; entries {}–{entries} (checkpoints included) could have been rewritten by the author",
                n + 1
            ),
            None => format!(
                "fixed by what you trust: nothing (no signature checked against `--allowed-signers`, no time-stamp against `--tsa-ca`, no published head): all {entries} entries, checkpoints and the records they cover included, could have been rewritten by the author"
            ),
        })
    }
}

/// What a verify recomputed and compared.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Checked {
    /// Locked stages whose key was recomputed from the archive.
    pub stage_keys: usize,
    /// Tables re-rendered (from the archived results, or with `--recompute` the recomputed).
    pub tables: usize,
    /// Figures re-rendered, as tables are.
    pub figures: usize,
    pub split_lists: usize,
    /// Audits recomputed (`--recompute`).
    pub audits: usize,
    /// Whether the ledger was compared with `--expect-head`.
    pub expect_head: bool,
    /// How many `--anchor`s were looked for.
    pub anchors: usize,
    /// LaTeX files and templates searched for numbers typed by hand (`typed-number`).
    pub typed_texts: usize,
    /// Records files compared with the checkpoints that cover them.
    #[serde(default)]
    pub checkpointed_records: usize,
}

/// Verifies the archive read from `input`, in one pass. With `--recompute` every payload file
/// is held in memory (the input cannot be read twice): for callers whose input is in memory.
pub fn verify(input: impl Read, opts: &Options) -> Report {
    run(input, opts, None).0
}

/// Verifies the archive at `path`. With `--recompute`, the first pass holds what the plain
/// checks read, and a second pass over the file fetches only what the audits and tables read
/// besides (checked against the first pass's hashes), so memory is bounded by what an audit
/// needs, never by the archive. Nothing named is ever written: what an audit reads that is too
/// large to hold is copied into an anonymous temporary file ([`Spool`]).
pub fn verify_file(path: &Path, opts: &Options) -> std::io::Result<Report> {
    examine_file(path, opts).map(|(report, _)| report)
}

/// [`verify_file`], keeping what the pass read (for the HTML report): `None` when the archive
/// was rejected before its files could be read.
pub fn examine_file(path: &Path, opts: &Options) -> std::io::Result<(Report, Option<Archived>)> {
    let file = std::fs::File::open(path)?;
    // A pipe or a FIFO cannot be read twice: one pass then holds every file (within the caps).
    let regular = file.metadata().is_ok_and(|m| m.is_file());
    let first = std::io::BufReader::new(file);
    if !regular {
        let (mut report, archived) = run(first, opts, None);
        let flags: Vec<&str> = [
            (opts.recompute, "`--recompute`"),
            (opts.reexecute, "`--reexecute`"),
        ]
        .into_iter()
        .filter_map(|(on, flag)| on.then_some(flag))
        .collect();
        if !flags.is_empty() {
            report.warnings.push(format!(
                "the archive is not a regular file, so {} held every file in memory",
                flags.join(" and ")
            ));
        }
        return Ok((report, archived));
    }
    let reopen = || -> std::io::Result<Box<dyn Read>> {
        Ok(Box::new(std::io::BufReader::new(std::fs::File::open(
            path,
        )?)))
    };
    Ok(run(first, opts, Some(&reopen)))
}

/// Opens the archive again for a second pass.
type Reopen<'a> = &'a dyn Fn() -> std::io::Result<Box<dyn Read>>;

/// Stages 1 to 4 over `input`; `reopen`, when the archive can be read again, for a second pass.
fn run(input: impl Read, opts: &Options, reopen: Option<Reopen<'_>>) -> (Report, Option<Archived>) {
    let mut report = Report::default();
    let hold_all = (opts.recompute || opts.reexecute) && reopen.is_none();
    let mut archived = match read(input, &opts.limits, hold_all, opts.identity) {
        Ok(a) => a,
        Err(f) => {
            report.findings.push(f);
            return (report, None);
        }
    };
    report.top = archived.top.clone();
    report.gzip = archived.gzip;
    report.files = archived.files.len();
    report.bytes = archived.files.values().map(|f| f.sums.size).sum();
    let payload = || {
        archived
            .files
            .iter()
            .filter(|(p, _)| p.starts_with("data/"))
    };
    report.payload_files = payload().count();
    report.payload_bytes = payload().map(|(_, f)| f.sums.size).sum();
    report.findings.extend(bag_checks(&archived));
    semantics::semantics(&mut archived, opts, reopen, &mut report);
    report.checked_semantics = true;
    report.ok = report.findings.is_empty();
    (report, Some(archived))
}

/// The semantic checks (stage 3) over files that were never in a bag: what `dossier report`
/// shows of a working project, collected as `pack` would archive it (see
/// [`crate::archive::pack::preview`]). No BagIt check applies.
pub fn examine_unpacked(mut archived: Archived, opts: &Options) -> (Report, Archived) {
    let mut report = Report {
        top: archived.top.clone(),
        files: archived.files.len(),
        bytes: archived.files.values().map(|f| f.sums.size).sum(),
        payload_files: archived.files.len(),
        payload_bytes: archived.files.values().map(|f| f.sums.size).sum(),
        ..Report::default()
    };
    semantics::semantics(&mut archived, opts, None, &mut report);
    report.checked_semantics = true;
    report.ok = report.findings.is_empty();
    (report, archived)
}
