//! `dossier pack` and `dossier verify`: the command-line side of [`crate::archive`].

use std::path::{Path, PathBuf};

use super::Printer;
use super::open::with_project;
use crate::archive::{pack as packer, reexecute, tar_read::Limits, verify as verifier};
use crate::base::exit_code;

/// The arguments of `dossier verify`.
#[derive(clap::Args, Debug)]
pub struct VerifyArgs {
    /// The archive (`.tar` or gzipped; detected from its first bytes).
    archive: PathBuf,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Also recompute what can be recomputed from the archived artifacts.
    #[arg(long)]
    recompute: bool,
    /// Also write the reviewer's HTML report of what was checked to PATH: one self-contained
    /// page (verdict, checklist, timeline, stages, predictions, every table and figure value
    /// with its provenance, findings). The exit code is verify's.
    #[arg(long, value_name = "PATH")]
    report: Option<PathBuf>,
    /// The ledger head hash the authors published; the archived ledger must end there.
    #[arg(long, value_name = "HASH")]
    expect_head: Option<String>,
    /// A head hash published earlier (repeatable): the archived ledger must contain an entry
    /// whose line hashes to it, so everything up to it is fixed.
    #[arg(long = "anchor", value_name = "HASH")]
    anchors: Vec<String>,
    #[command(flatten)]
    trust: super::ledger::TrustArgs,
    /// With `--recompute`: most bytes copied into a private, unnamed temporary file (the files
    /// an audit reads that are too large to hold in memory; it vanishes with the verifier).
    #[arg(long, value_name = "BYTES", default_value_t = verifier::MAX_SPOOL, requires = "recompute")]
    max_spool: u64,
    /// Also run N of the release's run stages again, drawn at random (all of them when it has
    /// no more), in a private temporary copy of the release, and compare their outputs with
    /// the hashes the lock records. This executes the release's own commands.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    reexecute: Option<u64>,
    /// With `--reexecute`: the seed of the draw, decimal or 0x-hex (default: derived from the
    /// archive's identity; the seed used is printed, to repeat a draw).
    #[arg(long, value_name = "SEED", requires = "reexecute", value_parser = reexecute::parse_seed)]
    seed: Option<u64>,
    /// Largest file accepted, in bytes.
    #[arg(long, value_name = "BYTES", default_value_t = Limits::default().max_entry)]
    max_entry: u64,
    /// Largest total of file sizes accepted, in bytes.
    #[arg(long, value_name = "BYTES", default_value_t = Limits::default().max_total)]
    max_total: u64,
    /// Most entries accepted.
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_entries)]
    max_entries: u64,
    /// Largest ratio of uncompressed to compressed size accepted (gzip).
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_ratio)]
    max_ratio: u64,
}

/// The arguments of `dossier pack`.
#[derive(clap::Args, Debug)]
pub struct PackArgs {
    /// Where to write it (default `NAME-VERSION.tar` in the project root; `.tar.gz` or
    /// `.tgz` compresses).
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Pack tables that still show placeholders.
    #[arg(long)]
    allow_placeholders: bool,
    /// Pack although stages are stale (`dossier status` names them).
    #[arg(long)]
    allow_stale: bool,
    /// Pack although `dossier verify` would report findings (rules, checklist, ...).
    #[arg(long)]
    allow_findings: bool,
}

impl PackArgs {
    /// The pack these arguments ask for; `Err` when `SOURCE_DATE_EPOCH` is not a number.
    fn request(self) -> Result<packer::Options, String> {
        let epoch = packer::epoch_from_env()?;
        // A relative `--out` is relative to where dossier was started, as usual for paths
        // given on the command line.
        let out = self.out.map(|o| {
            if o.is_absolute() {
                o
            } else {
                std::env::current_dir().map(|d| d.join(&o)).unwrap_or(o)
            }
        });
        Ok(packer::Options {
            out,
            allow_placeholders: self.allow_placeholders,
            allow_stale: self.allow_stale,
            allow_findings: self.allow_findings,
            epoch,
        })
    }
}

/// `dossier pack`: the release archive of a valid project; its identity on stdout.
pub(super) fn pack(printer: &Printer, root: Option<&Path>, args: PackArgs) -> i32 {
    let opts = match args.request() {
        Ok(o) => o,
        Err(e) => {
            printer.error(&e);
            return exit_code::USAGE;
        }
    };
    with_project(printer, root, false, |project, c| {
        match packer::pack(&project.root, project, c, &opts) {
            Ok(p) => {
                for w in &p.warnings {
                    eprintln!("warning: {w}");
                }
                if p.disclosed > 0 {
                    eprintln!(
                        "note: the records disclose {} failed or killed execution{} (R7; `dossier ledger rules` lists them)",
                        p.disclosed,
                        if p.disclosed == 1 { "" } else { "s" }
                    );
                }
                eprintln!(
                    "packed {} files ({} bytes) into `{}`; identity in `{}`",
                    p.files,
                    p.bytes,
                    p.path.display(),
                    p.identity_file.display()
                );
                printer.out(&format!("{}\n", p.identity));
                exit_code::OK
            }
            Err(problems) => {
                for p in &problems {
                    printer.error(p);
                }
                printer.error(&format!(
                    "nothing was packed: {} problem{}",
                    problems.len(),
                    if problems.len() == 1 { "" } else { "s" }
                ));
                exit_code::PROBLEMS
            }
        }
    })
}

impl VerifyArgs {
    /// The verification these arguments ask for; `Err` for a hash that is not one.
    fn request(&self) -> Result<verifier::Options, String> {
        let hashes = self
            .expect_head
            .iter()
            .map(|h| ("--expect-head", h))
            .chain(self.anchors.iter().map(|h| ("--anchor", h)));
        for (flag, h) in hashes {
            if h.len() != 64 || !h.bytes().all(|b| b.is_ascii_hexdigit()) {
                return Err(format!(
                    "`{flag}` takes a 64-digit hex hash (`dossier ledger head`), not `{h}`"
                ));
            }
        }
        let trust = self.trust.read()?;
        Ok(verifier::Options {
            limits: Limits {
                max_entry: self.max_entry,
                max_total: self.max_total,
                max_entries: self.max_entries,
                max_ratio: self.max_ratio,
            },
            expect_head: self.expect_head.clone(),
            anchors: self.anchors.clone(),
            recompute: self.recompute,
            max_spool: self.max_spool,
            allowed_signers: trust.allowed_signers,
            tsa_ca: trust.tsa_ca,
            now: Some(trust.now),
            // `--reexecute` derives its default seed from the identity.
            identity: self.report.is_some() || self.reexecute.is_some(),
            reexecute: self.reexecute.is_some(),
        })
    }
}

/// `dossier verify ARCHIVE`: the summary on stderr, the report as JSON on stdout with `--json`.
pub(super) fn verify(printer: &Printer, args: &VerifyArgs) -> i32 {
    let opts = match args.request() {
        Ok(o) => o,
        Err(e) => {
            printer.error(&e);
            return exit_code::USAGE;
        }
    };
    if let Some(out) = &args.report
        && let Err(e) = super::report::check_destination(out, Some(&args.archive))
    {
        printer.error(&e);
        return exit_code::USAGE;
    }
    let (mut report, archived) = match verifier::examine_file(&args.archive, &opts) {
        Ok(r) => r,
        Err(e) => {
            printer.error(&format!("cannot read `{}`: {e}", args.archive.display()));
            return exit_code::USAGE;
        }
    };
    if let Some(n) = args.reexecute {
        let n = usize::try_from(n).unwrap_or(usize::MAX);
        reexecute(
            &args.archive,
            &mut report,
            archived.as_ref(),
            n,
            args.seed,
            &opts,
        );
    }
    eprint!("{}", human(&args.archive, &report));
    if args.json {
        printer.json(&report);
    }
    if let Some(out) = &args.report {
        // Relative to where dossier was started, as every path on the command line.
        if let Some(code) = super::report::for_archive(
            printer,
            &args.archive,
            &report,
            archived.as_ref(),
            args.recompute,
            out,
        ) {
            return code;
        }
    }
    if report.ok {
        exit_code::OK
    } else {
        exit_code::PROBLEMS
    }
}

/// `--reexecute N`: after the checks, `n` drawn run stages executed again in a private copy of
/// the release (the warning first, on stderr); what they gave goes into `report`.
fn reexecute(
    path: &Path,
    report: &mut verifier::Report,
    archived: Option<&verifier::Archived>,
    n: usize,
    seed: Option<u64>,
    opts: &verifier::Options,
) {
    let Some(a) = archived else {
        eprintln!(
            "reexecute: the archive was rejected while reading it, so nothing was re-executed"
        );
        return;
    };
    let release = match reexecute::Release::of(a) {
        Ok(r) => r,
        Err(why) => {
            eprintln!("reexecute: {why}, so nothing was re-executed");
            return;
        }
    };
    let opts_seed_is_default = seed.is_none();
    let seed = seed.unwrap_or_else(|| reexecute::default_seed(a.identity.as_deref().unwrap_or("")));
    let draw = reexecute::draw(&release, n, seed);
    let seed_text = reexecute::seed_text(seed);
    report.reexecute_seed = Some(seed_text.clone());
    report.reexecute_candidates = Some(draw.candidates);
    report.reexecuted = Some(Vec::new());
    let k = draw.stages.len();
    let plural = |k: usize| if k == 1 { "" } else { "s" };
    if k == 0 {
        eprintln!(
            "reexecute: the release has no run stage with a success in its lock: nothing to re-execute"
        );
        return;
    }
    if k < n {
        eprintln!(
            "reexecute: the release has {k} run stage{} with a success in its lock, fewer than the {n} asked: all of them are run",
            plural(k)
        );
    }
    eprintln!(
        "reexecute: running {k} of the release's {} run stage{} (seed {seed_text}) in a private temporary directory; these are the release's own commands",
        draw.candidates,
        plural(draw.candidates)
    );
    if opts_seed_is_default {
        eprintln!(
            "reexecute: the seed comes from the archive's identity, which its author could steer; give your own with `--seed`"
        );
    }
    let done = reexecute::run(path, a, &release, &draw, &opts.limits, &mut |id, i| {
        eprintln!("reexecute: [{i}/{k}] {id}");
    });
    report.findings.extend(done.findings);
    report.ok = report.findings.is_empty();
    report.reexecuted = Some(done.stages);
}

/// `checked: …`: what was recomputed and compared (a mismatch is a finding below), and with
/// `--reexecute` how many runs were re-executed and reproduced.
fn checked_line(c: &verifier::Checked, reexecuted: Option<&[reexecute::Reexecuted]>) -> String {
    let n = |k: usize, one: &str, many: &str| format!("{k} {}", if k == 1 { one } else { many });
    let mut parts = vec![
        n(
            c.stage_keys,
            "stage key recomputed",
            "stage keys recomputed",
        ),
        n(c.tables, "table re-rendered", "tables re-rendered"),
        n(c.split_lists, "split list", "split lists"),
    ];
    if c.figures > 0 {
        parts.insert(2, n(c.figures, "figure re-rendered", "figures re-rendered"));
    }
    if c.audits > 0 {
        parts.push(n(c.audits, "audit recomputed", "audits recomputed"));
    }
    if c.checkpointed_records > 0 {
        parts.push(n(
            c.checkpointed_records,
            "records file against its checkpoint",
            "records files against their checkpoints",
        ));
    }
    if c.expect_head {
        parts.push("the published head".to_owned());
    }
    if c.anchors > 0 {
        parts.push(n(c.anchors, "anchor", "anchors"));
    }
    if c.typed_texts > 0 {
        parts.push(n(
            c.typed_texts,
            "text searched for typed numbers",
            "texts searched for typed numbers",
        ));
    }
    if let Some(stages) = reexecuted {
        use reexecute::Verdict;
        let ran = stages
            .iter()
            .filter(|s| {
                matches!(
                    s.outcome,
                    Verdict::Reproduced | Verdict::NotReproduced | Verdict::Failed
                )
            })
            .count();
        let reproduced = stages
            .iter()
            .filter(|s| s.outcome == Verdict::Reproduced)
            .count();
        parts.push(n(ran, "run re-executed", "runs re-executed"));
        parts.push(format!("{reproduced} reproduced"));
        if ran < stages.len() {
            parts.push(format!("{} not re-executed", stages.len() - ran));
        }
    }
    format!("checked: {}\n", parts.join(", "))
}

/// The summary on stderr: what was read, the checklist item by item, the disclosed executions,
/// then every finding.
fn human(path: &Path, r: &verifier::Report) -> String {
    let mut s = String::new();
    if r.checked_semantics {
        s.push_str(&format!(
            "read `{}`: {} files, {} bytes in `{}/` (payload: {} files, {} bytes){}\n",
            path.display(),
            r.files,
            r.bytes,
            r.top,
            r.payload_files,
            r.payload_bytes,
            if r.gzip { " (gzip)" } else { "" }
        ));
        if let Some(head) = &r.ledger_head {
            s.push_str(&format!("ledger head {head}\n"));
        }
        s.push_str(&checked_line(&r.checked, r.reexecuted.as_deref()));
        if let Some(stages) = r.reexecuted.as_deref().filter(|s| !s.is_empty()) {
            let of = r.reexecute_candidates.unwrap_or(stages.len());
            s.push_str(&format!(
                "re-executed (seed {}, {} of {of} run stage{}):\n",
                r.reexecute_seed.as_deref().unwrap_or(""),
                stages.len(),
                if of == 1 { "" } else { "s" }
            ));
            for stage in stages {
                s.push_str(&format!("  {}\n", stage.line()));
            }
        }
    }
    match &r.checklist {
        Some(items) => {
            s.push_str("checklist:\n");
            for i in items {
                if i.satisfied {
                    // What it counted: every family's size, and a bounded count.
                    let mut counted: Vec<String> = i
                        .every
                        .iter()
                        .map(|e| format!("{}: {} of {}", e.every, e.count, e.count))
                        .collect();
                    if let Some(n) = i.count {
                        let mut b = format!("{n} counted");
                        if let Some(m) = i.min {
                            b.push_str(&format!(", min {m}"));
                        }
                        if let Some(m) = i.max {
                            b.push_str(&format!(", max {m}"));
                        }
                        counted.push(b);
                    }
                    let counted = if counted.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", counted.join("; "))
                    };
                    s.push_str(&format!("  ok    {}: {}{counted}\n", i.id, i.text.trim()));
                } else {
                    // What is missing by name, then the bound the count breaks.
                    let mut why = Vec::new();
                    if !i.missing.is_empty() {
                        why.push(format!("missing: {}", i.missing.join(", ")));
                    }
                    why.extend(i.out_of_bounds.clone());
                    s.push_str(&format!(
                        "  FAIL  {}: {} ({})\n",
                        i.id,
                        i.text.trim(),
                        why.join("; ")
                    ));
                }
            }
        }
        None if r.checked_semantics => {}
        None => {}
    }
    // Said when the campaign draws seeds from its freezes at all.
    if r.after_freeze.iter().any(|a| a.uses_seed) {
        let provable = r.after_freeze.iter().filter(|a| a.provable).count();
        s.push_str(&format!(
            "provably after their freeze: {provable} of {} confirmatory runs (their commands carry a seed drawn from the freeze entry)\n",
            r.after_freeze.len()
        ));
        let not: Vec<_> = r.after_freeze.iter().filter(|a| !a.provable).collect();
        for a in not.iter().take(8) {
            s.push_str(&format!("  not provably: {}: {}\n", a.stage, a.why));
        }
        if not.len() > 8 {
            s.push_str(&format!("  … and {} more\n", not.len() - 8));
        }
    }
    for line in r.attestations.lines() {
        s.push_str(&format!("{line}\n"));
    }
    if let Some(line) = r.fixed_line() {
        s.push_str(&format!("{line}\n"));
    }
    if !r.disclosed.is_empty() {
        s.push_str("disclosed (R7: failed and killed executions, kept in the record):\n");
        for d in &r.disclosed {
            s.push_str(&format!("  {}\n", d.line()));
        }
    }
    for w in &r.warnings {
        s.push_str(&format!("warning: {w}\n"));
    }
    for f in &r.findings {
        let subject = if f.subject.is_empty() {
            String::new()
        } else {
            format!(" `{}`", f.subject)
        };
        s.push_str(&format!("error[{}]{subject}: {}\n", f.code, f.message));
    }
    if r.ok {
        s.push_str("verified: no finding\n");
    } else {
        let n = r.findings.len();
        s.push_str(&format!(
            "error: verification found {n} problem{}{}\n",
            if n == 1 { "" } else { "s" },
            if r.checked_semantics {
                ""
            } else {
                "; the archive was rejected while reading it, and nothing else was checked"
            }
        ));
    }
    s
}
