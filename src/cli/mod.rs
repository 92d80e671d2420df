//! The command line: clap parses raw arguments, [`main`] resolves them into a project root and
//! dispatches. Data goes to stdout, progress and diagnostics to stderr.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use clap::{CommandFactory, Parser, Subcommand, ValueEnum};

use crate::base::diagnostic::Diagnostic;
use crate::base::exit_code;
use crate::base::source::SourceMap;
use crate::project::campaign::Campaign;
use crate::project::loader::{self, ROOT_FILE};
use crate::run::executor::{Executor, RunOptions};

mod archive;
pub mod graph;
pub mod init;
mod ledger;
pub mod stats;
pub mod templates;

#[derive(Parser, Debug)]
#[command(
    name = "dossier",
    version,
    about = "Declarative experiment manifests with enforced pre-registration and provenance",
    propagate_version = true
)]
pub struct Args {
    /// Run as if started in DIR (the project root).
    #[arg(short = 'C', long = "root", global = true, value_name = "DIR")]
    pub root: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Create a commented example project that validates.
    Init {
        /// Where to create it (default: the current directory, or `-C DIR`).
        dir: Option<PathBuf>,
    },
    /// Check every manifest; report every problem with file:line:col.
    Validate,
    /// List the splits with their sizes and hashes, or show one split's ids.
    Splits {
        #[command(subcommand)]
        action: Option<SplitsAction>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Print the DAG of expanded stages.
    Graph {
        #[arg(long, value_enum, default_value_t = GraphFormat::Text)]
        format: GraphFormat,
    },
    /// Run the stale stages (all runs, or those SELECTORs name and what they need).
    Run {
        selectors: Vec<String>,
        /// Run N commands at a time (default: the number of cores).
        #[arg(short = 'j', long = "jobs", value_name = "N")]
        jobs: Option<usize>,
        /// Say what would run, and why; run nothing.
        #[arg(long)]
        dry_run: bool,
        /// After a failure, go on with every stage that does not depend on it.
        #[arg(long)]
        keep_going: bool,
        /// Fail at once if another `dossier run` holds the project lock.
        #[arg(long)]
        no_wait: bool,
        /// Print only problems.
        #[arg(short, long)]
        quiet: bool,
        /// Fail a table that shows a placeholder (a value that does not exist).
        #[arg(long)]
        strict: bool,
        /// Where run stages execute: here, or as Slurm batch jobs (audits and tables always
        /// run here).
        #[arg(long, value_enum, default_value_t = ExecutorArg::Local)]
        executor: ExecutorArg,
        /// With `--executor slurm`: at most N jobs in flight [default: 100].
        #[arg(long, value_name = "N")]
        max_jobs: Option<usize>,
        /// With `--executor slurm`: the partition of stages whose `resources:` name none.
        #[arg(long, value_name = "P")]
        partition: Option<String>,
    },
    /// Run one stage on a cluster node: what the batch jobs of `run --executor slurm` run.
    Exec {
        /// The stage id.
        stage: String,
        /// The stage key the controller computed; the node must compute the same.
        #[arg(long)]
        key: String,
        /// The execution id the controller journalled.
        #[arg(long)]
        execution: String,
    },
    /// Say which stages are stale.
    Status {
        selectors: Vec<String>,
        /// Say exactly why each stale stage is stale.
        #[arg(long)]
        explain: bool,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// List every target stage with its state and effective status.
        #[arg(long)]
        all: bool,
    },
    /// Freeze a preregistration, amendment or invalidation into the ledger.
    Freeze {
        id: String,
        /// Confirm without asking (required when stdin is not a terminal).
        #[arg(long)]
        yes: bool,
    },
    /// Record an external artifact's content hash in the ledger.
    Record { id: String },
    /// Commit to a secret file with a fresh nonce (kept under `.dossier/seals/`).
    Seal { id: String },
    /// Publish a seal's nonce, once everything blind to it has finished.
    Unseal { id: String },
    /// Read the ledger: list its entries, verify the chain, or print its head hash.
    Ledger {
        #[command(subcommand)]
        action: ledger::LedgerAction,
        /// Print JSON.
        #[arg(long, global = true)]
        json: bool,
    },
    /// Show one stage (with its effective status), or `prediction ID`.
    Show {
        #[arg(required = true, num_args = 1..=2)]
        what: Vec<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Restore recorded outputs from the cache.
    ///
    /// An output that matches the lock is left alone; a modified one is reported and not
    /// overwritten, unless `--force`. Whatever checkout overwrites is stashed in the cache
    /// (`.dossier/cache/`) first, with a warning naming its path and blake3: a file or a
    /// directory as its content, a symbolic link as its target text. A symbolic link where an
    /// output belongs counts as a missing output (dossier never records one), so it is replaced
    /// without `--force`; the link is replaced, never followed. What cannot be stashed (a
    /// special file, a directory holding a link, an unreadable file) is reported and left as it
    /// is.
    Checkout {
        selectors: Vec<String>,
        /// Overwrite outputs that were modified (stashing them in the cache first).
        #[arg(long)]
        force: bool,
    },
    /// Compute one audit statistic on inline numbers.
    Stats {
        #[command(subcommand)]
        kind: crate::cli::stats::StatsKind,
        /// Print the result as JSON.
        #[arg(long, global = true)]
        json: bool,
    },
    /// Write the release archive: a deterministic BagIt bag in a tar.
    Pack {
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
    },
    /// Verify a release archive in one streaming pass, without extracting it.
    Verify(archive::VerifyArgs),
    /// Print the JSON Schema of dossier.yaml and manifest files.
    Schema,
    /// List the built-in table templates, or print one (`show NAME`).
    Templates {
        #[command(subcommand)]
        action: Option<crate::cli::templates::TemplatesAction>,
    },
    /// Print a shell completion script.
    Completions { shell: clap_complete::Shell },
}

#[derive(Subcommand, Debug)]
pub enum SplitsAction {
    /// Print the ids of one split, one per line.
    Show { name: String },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExecutorArg {
    /// Threads of this process, `-j` at a time.
    Local,
    /// Slurm batch jobs (`sbatch`), `--max-jobs` at a time.
    Slurm,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum GraphFormat {
    Text,
    Dot,
}

/// Runs the command line; returns the exit code.
pub fn main() -> i32 {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                exit_code::USAGE
            } else {
                exit_code::OK
            };
        }
    };
    run(args)
}

/// Styles diagnostics for stderr: colour only on a terminal and without NO_COLOR.
struct Printer {
    color: bool,
}

impl Printer {
    fn new() -> Printer {
        let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
        Printer {
            color: !no_color && std::io::stderr().is_terminal(),
        }
    }

    fn diagnostics(&self, sources: &SourceMap, diags: &[Diagnostic]) {
        let mut err = std::io::stderr().lock();
        for d in diags {
            let text = d.render(sources);
            let text = if self.color {
                text.replacen("error:", "\x1b[1;31merror\x1b[0m:", 1)
            } else {
                text
            };
            let _ = writeln!(err, "{text}");
        }
    }

    fn error(&self, message: &str) {
        let mut err = std::io::stderr().lock();
        if self.color {
            let _ = writeln!(err, "\x1b[1;31merror\x1b[0m: {message}");
        } else {
            let _ = writeln!(err, "error: {message}");
        }
    }

    fn out(&self, text: &str) {
        let mut out = std::io::stdout().lock();
        let _ = out.write_all(text.as_bytes());
        let _ = out.flush();
    }
}

/// The project root: `-C DIR` as given, else the nearest directory upward holding
/// `dossier.yaml`, else the current directory.
fn project_root(explicit: Option<&Path>) -> PathBuf {
    if let Some(dir) = explicit {
        return dir.to_path_buf();
    }
    let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
    let mut dir = cwd.as_path();
    loop {
        if dir.join(ROOT_FILE).is_file() {
            return dir.to_path_buf();
        }
        match dir.parent() {
            Some(p) => dir = p,
            None => return cwd,
        }
    }
}

fn run(args: Args) -> i32 {
    let printer = Printer::new();
    match args.command {
        Command::Init { dir } => {
            let dir = dir.or(args.root).unwrap_or_else(|| PathBuf::from("."));
            match crate::cli::init::init(&dir) {
                Ok(files) => {
                    for f in files {
                        eprintln!("created `{}`", f.display());
                    }
                    eprintln!("next: `dossier -C {} validate`", dir.display());
                    exit_code::OK
                }
                Err(e) => {
                    printer.error(&e);
                    exit_code::PROBLEMS
                }
            }
        }
        Command::Stats { kind, json } => {
            crate::cli::stats::run(kind, json, args.root.as_deref().unwrap_or(Path::new(".")))
        }
        Command::Schema => {
            printer.out(&crate::project::schema::schema_json());
            exit_code::OK
        }
        Command::Templates { action } => crate::cli::templates::run(action),
        Command::Completions { shell } => {
            let mut cmd = Args::command();
            clap_complete::generate(shell, &mut cmd, "dossier", &mut std::io::stdout());
            exit_code::OK
        }
        // `validate` always validates in full (and refreshes the plan cache).
        Command::Validate => with_project(&printer, args.root.as_deref(), false, |_, c| {
            let runs = c
                .stages
                .iter()
                .filter(|s| s.kind() == crate::project::campaign::StageKind::Run)
                .count();
            let audits = c
                .stages
                .iter()
                .filter(|s| s.kind() == crate::project::campaign::StageKind::Audit)
                .count();
            let tables = c.stages.len() - runs - audits;
            printer.out(&format!(
                "ok: {} stages ({runs} runs, {audits} audits, {tables} tables), {} splits, {} preregistrations\n",
                c.stages.len(),
                c.splits.len(),
                c.counts.get("preregistrations").copied().unwrap_or(0),
            ));
            exit_code::OK
        }),
        Command::Splits { action, json } => {
            with_campaign(&printer, args.root.as_deref(), |c| match action {
                None => {
                    if json {
                        let list: serde_json::Map<String, serde_json::Value> = c
                            .splits
                            .iter()
                            .map(|(name, s)| {
                                (
                                    name.clone(),
                                    serde_json::json!({ "size": s.ids.len(), "hash": s.hash }),
                                )
                            })
                            .collect();
                        let mut text = serde_json::to_string_pretty(&list).unwrap_or_default();
                        text.push('\n');
                        printer.out(&text);
                    } else {
                        let width = c.splits.keys().map(String::len).max().unwrap_or(4).max(4);
                        let mut text = format!("{:width$}  {:>6}  blake3\n", "name", "size");
                        for (name, s) in &c.splits {
                            text.push_str(&format!(
                                "{name:width$}  {:>6}  {}\n",
                                s.ids.len(),
                                s.hash
                            ));
                        }
                        printer.out(&text);
                    }
                    exit_code::OK
                }
                Some(SplitsAction::Show { name }) => match c.splits.get(&name) {
                    Some(s) => {
                        if json {
                            printer.out(&format!("{}\n", serde_json::json!(s.ids)));
                        } else {
                            printer.out(&s.listing());
                        }
                        exit_code::OK
                    }
                    None => {
                        let hint = crate::base::diagnostic::did_you_mean(
                            &name,
                            c.splits.keys().map(String::as_str),
                        );
                        let d =
                            Diagnostic::new(format!("unknown split `{name}`")).with_hint_opt(hint);
                        printer.diagnostics(&SourceMap::default(), &[d]);
                        exit_code::PROBLEMS
                    }
                },
            })
        }
        Command::Run {
            selectors,
            jobs,
            dry_run,
            keep_going,
            no_wait,
            quiet,
            strict,
            executor,
            max_jobs,
            partition,
        } => {
            let executor = match run_executor(executor, max_jobs, partition) {
                Ok(e) => e,
                Err(why) => {
                    printer.error(&why);
                    return exit_code::USAGE;
                }
            };
            let opts = RunOptions {
                selectors,
                jobs: jobs
                    .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
                dry_run,
                keep_going,
                no_wait,
                quiet,
                strict,
                executor,
            };
            let report = |summary: &crate::run::executor::Summary| {
                let mut parts = vec![format!("{} ran", summary.ran)];
                if dry_run {
                    parts = vec![format!("{} would run", summary.ran)];
                }
                parts.push(format!("{} up to date", summary.up_to_date));
                if summary.adopted > 0 {
                    parts.push(format!("{} adopted", summary.adopted));
                }
                if summary.failed > 0 {
                    parts.push(format!("{} failed", summary.failed));
                }
                if summary.skipped > 0 {
                    parts.push(format!("{} skipped", summary.skipped));
                }
                if summary.problems > 0 {
                    parts.push(format!("{} could not start", summary.problems));
                }
                if summary.strict > 0 {
                    parts.push(format!("{} with placeholders (`--strict`)", summary.strict));
                }
                if !quiet || summary.exit_code() != exit_code::OK {
                    eprintln!("{}", parts.join(", "));
                }
                for n in &summary.notes {
                    eprintln!("warning: {n}");
                }
                summary.exit_code()
            };
            let answer = |counts: crate::store::fresh::UpToDate| {
                report(&crate::run::executor::Summary {
                    up_to_date: counts.runs,
                    notes: counts.notes,
                    ..Default::default()
                })
            };
            let fast = (opts.selectors.is_empty() && !dry_run && !strict).then_some(Fast {
                run_lock: true,
                answer: &answer,
            });
            with_executor(&printer, args.root.as_deref(), fast, |ex| {
                let summary = ex.run(&opts)?;
                Ok(report(&summary))
            })
        }
        Command::Exec {
            stage,
            key,
            execution,
        } => with_executor(&printer, args.root.as_deref(), None, |ex| {
            Ok(crate::run::slurm::node::exec(ex, &stage, &key, &execution))
        }),
        Command::Status {
            selectors,
            explain,
            json,
            all,
        } => {
            let answer = |counts: crate::store::fresh::UpToDate| {
                eprintln!("0 of {} stages stale", counts.runs);
                exit_code::OK
            };
            let fast = (selectors.is_empty() && !json && !all).then_some(Fast {
                run_lock: false,
                answer: &answer,
            });
            with_executor(&printer, args.root.as_deref(), fast, |ex| {
                let status = ex.status(&selectors)?;
                let stale = status.iter().filter(|(_, r)| !r.is_empty()).count();
                if json {
                    let stages: Vec<serde_json::Value> = status
                        .iter()
                        .map(|(i, reasons)| {
                            serde_json::json!({
                                "id": ex.campaign.stages[*i].id,
                                "state": if reasons.is_empty() { "up-to-date" } else { "stale" },
                            "status": crate::ledger::rules::status_str(ex.statuses.stages[*i]),
                                "reasons": reasons,
                            })
                        })
                        .collect();
                    let mut text =
                        serde_json::to_string_pretty(&serde_json::json!({ "stages": stages }))
                            .unwrap_or_default();
                    text.push('\n');
                    printer.out(&text);
                } else {
                    let mut text = String::new();
                    for (i, reasons) in &status {
                        let id = &ex.campaign.stages[*i].id;
                        if all {
                            let state = if reasons.is_empty() {
                                "up-to-date"
                            } else {
                                "stale"
                            };
                            let label = crate::ledger::rules::status_str(ex.statuses.stages[*i]);
                            text.push_str(&format!("{state:<10}  {label:<12}  {id}\n"));
                            if explain {
                                for r in reasons {
                                    text.push_str(&format!("  - {r}\n"));
                                }
                            }
                            continue;
                        }
                        if reasons.is_empty() {
                            continue;
                        }
                        if explain {
                            text.push_str(&format!("stale {id}\n"));
                            for r in reasons {
                                text.push_str(&format!("  - {r}\n"));
                            }
                        } else {
                            text.push_str(&format!("stale {id}\n"));
                        }
                    }
                    printer.out(&text);
                    eprintln!("{stale} of {} stages stale", status.len());
                }
                Ok(exit_code::OK)
            })
        }
        Command::Checkout { selectors, force } => {
            with_executor(&printer, args.root.as_deref(), None, |ex| {
                let problems = ex.checkout(&selectors, force, &mut |m| eprintln!("{m}"))?;
                for p in &problems {
                    printer.error(p);
                }
                Ok(if problems.is_empty() {
                    exit_code::OK
                } else {
                    exit_code::PROBLEMS
                })
            })
        }
        Command::Freeze { id, yes } => ledger::write(
            &printer,
            args.root.as_deref(),
            ledger::Write::Freeze { yes },
            &id,
        ),
        Command::Record { id } => {
            ledger::write(&printer, args.root.as_deref(), ledger::Write::Record, &id)
        }
        Command::Seal { id } => {
            ledger::write(&printer, args.root.as_deref(), ledger::Write::Seal, &id)
        }
        Command::Unseal { id } => {
            ledger::write(&printer, args.root.as_deref(), ledger::Write::Unseal, &id)
        }
        Command::Ledger { action, json } => {
            ledger::ledger(&printer, args.root.as_deref(), &action, json)
        }
        Command::Pack {
            out,
            allow_placeholders,
            allow_stale,
            allow_findings,
        } => archive::pack(
            &printer,
            args.root.as_deref(),
            out,
            archive::Allow {
                placeholders: allow_placeholders,
                stale: allow_stale,
                findings: allow_findings,
            },
        ),
        Command::Verify(v) => archive::verify(&printer, &v),
        Command::Show { what, json } => ledger::show(&printer, args.root.as_deref(), &what, json),
        Command::Graph { format } => with_campaign(&printer, args.root.as_deref(), |c| {
            printer.out(&match format {
                GraphFormat::Text => crate::cli::graph::text(c),
                GraphFormat::Dot => crate::cli::graph::dot(c),
            });
            exit_code::OK
        }),
    }
}

/// The executor `run` was asked for; `Err` for options that do not fit it.
fn run_executor(
    executor: ExecutorArg,
    max_jobs: Option<usize>,
    partition: Option<String>,
) -> Result<crate::run::executor::ExecutorKind, String> {
    if executor == ExecutorArg::Local {
        let given = [
            ("--max-jobs", max_jobs.is_some()),
            ("--partition", partition.is_some()),
        ];
        if let Some((flag, _)) = given.iter().find(|(_, g)| *g) {
            return Err(format!("`{flag}` needs `--executor slurm`"));
        }
        return Ok(crate::run::executor::ExecutorKind::Local);
    }
    if max_jobs == Some(0) {
        return Err("`--max-jobs` must be at least 1".to_owned());
    }
    if let Some(p) = &partition {
        crate::project::resources::check_partition(p).map_err(|e| format!("`--partition`: {e}"))?;
    }
    Ok(crate::run::executor::ExecutorKind::Slurm(
        crate::run::slurm::SlurmOptions {
            max_jobs: max_jobs.unwrap_or(crate::run::slurm::DEFAULT_MAX_JOBS),
            partition,
        },
    ))
}

/// Runs `f` with an executor over the valid campaign of the project. The executor's state
/// (lock, stat cache) loads on a second thread while the manifests are read.
/// How a command answers when the freshness snapshot says every run is up to date
/// ([`crate::store::fresh`]); `run_lock`: only while holding the project lock.
struct Fast<'a> {
    run_lock: bool,
    answer: &'a dyn Fn(crate::store::fresh::UpToDate) -> i32,
}

fn with_executor(
    printer: &Printer,
    root: Option<&Path>,
    fast: Option<Fast<'_>>,
    f: impl FnOnce(&mut Executor<'_>) -> Result<i32, crate::run::executor::Problem>,
) -> i32 {
    let root = project_root(root);
    let loaded = loader::read(&root);
    let digest = crate::store::plan_cache::digest(&loaded.sources);
    if let Some(fast) = fast
        && loaded.diagnostics.is_empty()
        && loaded.project.is_some()
    {
        let lock = fast
            .run_lock
            .then(|| crate::run::executor::RunLock::try_acquire(&root));
        if !matches!(lock, Some(None))
            && let Some(counts) = crate::store::fresh::check(&root, &digest)
        {
            let code = (fast.answer)(counts);
            std::mem::forget(loaded);
            return code;
        }
    }
    let plan = digest.clone();
    std::thread::scope(|scope| {
        let state = scope.spawn(|| crate::run::executor::State::load(&root));
        with_loaded(printer, &root, loaded, digest, true, None, |project, c| {
            let state = state
                .join()
                .unwrap_or_else(|_| crate::run::executor::State::load(&project.root));
            let clock: std::sync::Arc<dyn crate::base::clock::Clock> =
                std::sync::Arc::new(crate::base::clock::SystemClock);
            let mut ex = match Executor::new(&project.root, c, &project.config, clock, state) {
                Ok(ex) => ex,
                Err(p) => {
                    printer.error(&p.0);
                    return exit_code::PROBLEMS;
                }
            };
            ex.snapshot_plan = Some(plan);
            let code = match f(&mut ex) {
                Ok(code) => code,
                Err(p) => {
                    printer.error(&p.0);
                    exit_code::PROBLEMS
                }
            };
            std::mem::forget(ex);
            code
        })
    })
}

fn with_campaign(printer: &Printer, root: Option<&Path>, f: impl FnOnce(&Campaign) -> i32) -> i32 {
    with_project(printer, root, true, |_, c| f(c))
}

/// Loads and validates the project, printing every problem; runs `f` on a valid campaign.
/// Loads and validates the project (or takes the plan cache's campaign when `cached` and
/// nothing it depends on changed), printing every problem; runs `f` on a valid campaign.
fn with_project(
    printer: &Printer,
    root: Option<&Path>,
    cached: bool,
    f: impl FnOnce(&crate::project::loader::Project, &Campaign) -> i32,
) -> i32 {
    let root = project_root(root);
    let loaded = loader::read(&root);
    let digest = crate::store::plan_cache::digest(&loaded.sources);
    with_loaded(printer, &root, loaded, digest, cached, None, f)
}

/// [`with_project`] for `dossier freeze AMENDMENT`: what the amendment `pending` commits
/// counts as committed while the campaign is checked (never cached: the freeze may not happen).
fn with_project_pending(
    printer: &Printer,
    root: Option<&Path>,
    pending: &str,
    f: impl FnOnce(&crate::project::loader::Project, &Campaign) -> i32,
) -> i32 {
    let root = project_root(root);
    let loaded = loader::read(&root);
    let digest = crate::store::plan_cache::digest(&loaded.sources);
    with_loaded(printer, &root, loaded, digest, false, Some(pending), f)
}

/// The rules validation checks against the ledger: R2 (frozen documents unchanged) and R6's
/// static half (no blind run reads its sealed file).
fn decision_rules(root: &Path, c: &mut Campaign, pending: Option<&str>) -> Vec<Diagnostic> {
    let ledger = match crate::ledger::chain::Ledger::load(root) {
        Ok(l) => l,
        Err(e) => return vec![Diagnostic::new(e.to_string())],
    };
    let mut diags = crate::ledger::rules::check_frozen(root, c, &ledger, pending);
    diags.extend(crate::ledger::rules::check_blind(c));
    diags
}

/// [`with_project`] once the manifests are read.
fn with_loaded(
    printer: &Printer,
    root: &Path,
    loaded: loader::Loaded,
    digest: String,
    cached: bool,
    pending: Option<&str>,
    f: impl FnOnce(&crate::project::loader::Project, &Campaign) -> i32,
) -> i32 {
    if cached
        && loaded.diagnostics.is_empty()
        && let Some(project) = &loaded.project
        && let Some(campaign) = crate::store::plan_cache::lookup(root, &digest)
    {
        let code = f(project, &campaign);
        // The process exits right after this; freeing a 20,000-stage campaign piece by
        // piece would cost a tenth of the run, so the memory goes back with the process.
        std::mem::forget(campaign);
        std::mem::forget(loaded);
        return code;
    }
    let mut loaded = loader::parse(loaded);
    let mut diags = std::mem::take(&mut loaded.diagnostics);
    let campaign = match &loaded.project {
        Some(project) if diags.is_empty() => {
            let (mut campaign, more) =
                crate::project::validator::validate(project, &mut loaded.sources);
            diags.extend(more);
            if let Some(c) = campaign.as_mut()
                && diags.is_empty()
            {
                diags.extend(decision_rules(root, c, pending));
            }
            campaign
        }
        _ => None,
    };
    if !diags.is_empty() || campaign.is_none() {
        printer.diagnostics(&loaded.sources, &diags);
        let n = diags.len();
        printer.error(&format!(
            "validation found {n} problem{}",
            if n == 1 { "" } else { "s" }
        ));
        return exit_code::PROBLEMS;
    }
    // A campaign checked with an amendment's forms counted as committed is not what later
    // commands may assume.
    let campaign = match pending {
        None => campaign.map(|c| crate::store::plan_cache::store(root, &digest, c)),
        Some(_) => campaign,
    };
    let code = match (&loaded.project, &campaign) {
        (Some(p), Some(c)) => f(p, c),
        _ => exit_code::PROBLEMS,
    };
    std::mem::forget(campaign);
    std::mem::forget(loaded);
    code
}
