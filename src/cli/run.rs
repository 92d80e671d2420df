//! The commands that run the campaign: `run`, `exec` (one stage on a cluster node), `status`
//! and `checkout`, all over [`crate::run::executor::Executor`].

use std::fmt::Write as _;
use std::path::Path;

use clap::ValueEnum;
use serde::Serialize;

use super::Printer;
use super::open::{Fast, with_executor};
use crate::base::exit_code;
use crate::ledger::rules::status_str;
use crate::run::executor::{ExecutorKind, RunOptions};
use crate::run::keys::Reason;
use crate::run::scheduler::Summary;
use crate::store::fresh::UpToDate;

/// The arguments of `dossier run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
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
}

/// Where `dossier run` runs its run stages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExecutorArg {
    /// Threads of this process, `-j` at a time.
    Local,
    /// Slurm batch jobs (`sbatch`), `--max-jobs` at a time.
    Slurm,
}

impl RunArgs {
    /// The run these arguments ask for; `Err` for options that do not fit together.
    fn request(self) -> Result<RunOptions, String> {
        let executor = executor(self.executor, self.max_jobs, self.partition)?;
        Ok(RunOptions {
            selectors: self.selectors,
            jobs: self
                .jobs
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
            dry_run: self.dry_run,
            keep_going: self.keep_going,
            no_wait: self.no_wait,
            quiet: self.quiet,
            strict: self.strict,
            executor,
        })
    }
}

/// The executor `run` was asked for; `Err` for options that do not fit it.
fn executor(
    executor: ExecutorArg,
    max_jobs: Option<usize>,
    partition: Option<String>,
) -> Result<ExecutorKind, String> {
    if executor == ExecutorArg::Local {
        let given = [
            ("--max-jobs", max_jobs.is_some()),
            ("--partition", partition.is_some()),
        ];
        if let Some((flag, _)) = given.iter().find(|(_, g)| *g) {
            return Err(format!("`{flag}` needs `--executor slurm`"));
        }
        return Ok(ExecutorKind::Local);
    }
    if max_jobs == Some(0) {
        return Err("`--max-jobs` must be at least 1".to_owned());
    }
    if let Some(p) = &partition {
        crate::project::resources::check_partition(p).map_err(|e| format!("`--partition`: {e}"))?;
    }
    Ok(ExecutorKind::Slurm(crate::run::slurm::SlurmOptions {
        max_jobs: max_jobs.unwrap_or(crate::run::slurm::DEFAULT_MAX_JOBS),
        partition,
    }))
}

/// `dossier run`: the stale stages, or the snapshot's word that every run is up to date.
pub(super) fn run(printer: &Printer, root: Option<&Path>, args: RunArgs) -> i32 {
    let opts = match args.request() {
        Ok(o) => o,
        Err(why) => {
            printer.error(&why);
            return exit_code::USAGE;
        }
    };
    let answer = |counts: UpToDate| {
        report(
            &Summary {
                up_to_date: counts.runs,
                notes: counts.notes,
                ..Default::default()
            },
            &opts,
        )
    };
    let fast = (opts.selectors.is_empty() && !opts.dry_run && !opts.strict).then_some(Fast {
        run_lock: true,
        answer: &answer,
    });
    with_executor(printer, root, fast, |ex| {
        let summary = ex.run(&opts)?;
        Ok(report(&summary, &opts))
    })
}

/// Prints a run's summary line (unless `--quiet` and all went well) and its warnings on
/// stderr; returns its exit code.
fn report(summary: &Summary, opts: &RunOptions) -> i32 {
    let mut parts = vec![format!("{} ran", summary.ran)];
    if opts.dry_run {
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
    if !opts.quiet || summary.exit_code() != exit_code::OK {
        eprintln!("{}", parts.join(", "));
    }
    for n in &summary.notes {
        eprintln!("warning: {n}");
    }
    summary.exit_code()
}

/// The arguments of `dossier exec`.
#[derive(clap::Args, Debug)]
pub struct ExecArgs {
    /// The stage id.
    stage: String,
    /// The stage key the controller computed; the node must compute the same.
    #[arg(long)]
    key: String,
    /// The execution id the controller journalled.
    #[arg(long)]
    execution: String,
}

/// `dossier exec STAGE --key KEY --execution ID`: [`crate::run::slurm::node::exec`].
pub(super) fn exec(printer: &Printer, root: Option<&Path>, args: ExecArgs) -> i32 {
    with_executor(printer, root, None, |ex| {
        Ok(crate::run::slurm::node::exec(
            ex,
            &args.stage,
            &args.key,
            &args.execution,
        ))
    })
}

/// The arguments of `dossier status`.
#[derive(clap::Args, Debug)]
pub struct StatusArgs {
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
}

/// One target stage as `dossier status` reports it (`--json` prints it with sorted keys).
#[derive(Serialize)]
struct StageState<'a> {
    id: &'a str,
    /// `up-to-date` or `stale`.
    state: &'static str,
    /// The effective status.
    status: &'static str,
    /// Why it is stale (none: it is up to date).
    reasons: &'a [Reason],
}

/// `dossier status` as JSON: every target stage.
#[derive(Serialize)]
struct StatusReport<'a> {
    stages: Vec<StageState<'a>>,
}

/// `dossier status`: the stale stages on stdout (every target with `--all`), the count on
/// stderr; or the snapshot's word that none is stale.
pub(super) fn status(printer: &Printer, root: Option<&Path>, args: StatusArgs) -> i32 {
    let answer = |counts: UpToDate| {
        eprintln!("0 of {} stages stale", counts.runs);
        exit_code::OK
    };
    let fast = (args.selectors.is_empty() && !args.json && !args.all).then_some(Fast {
        run_lock: false,
        answer: &answer,
    });
    with_executor(printer, root, fast, |ex| {
        let status = ex.status(&args.selectors)?;
        let stages: Vec<StageState<'_>> = status
            .iter()
            .map(|(i, reasons)| StageState {
                id: &ex.campaign.stages[*i].id,
                state: if reasons.is_empty() {
                    "up-to-date"
                } else {
                    "stale"
                },
                status: status_str(ex.statuses.stages[*i]),
                reasons,
            })
            .collect();
        if args.json {
            printer.json_sorted(&StatusReport { stages });
        } else {
            printer.out(&status_text(&stages, &args));
            let stale = stages.iter().filter(|s| !s.reasons.is_empty()).count();
            eprintln!("{stale} of {} stages stale", stages.len());
        }
        Ok(exit_code::OK)
    })
}

/// `stale ID` per stale stage, or with `--all` a `state  status  id` row per stage; with
/// `--explain` each reason below.
fn status_text(stages: &[StageState<'_>], args: &StatusArgs) -> String {
    let mut text = String::new();
    for s in stages {
        if args.all {
            let _ = writeln!(text, "{:<10}  {:<12}  {}", s.state, s.status, s.id);
        } else if s.reasons.is_empty() {
            continue;
        } else {
            let _ = writeln!(text, "stale {}", s.id);
        }
        if args.explain {
            for r in s.reasons {
                let _ = writeln!(text, "  - {r}");
            }
        }
    }
    text
}

/// The arguments of `dossier checkout`.
#[derive(clap::Args, Debug)]
pub struct CheckoutArgs {
    selectors: Vec<String>,
    /// Overwrite outputs that were modified (stashing them in the cache first).
    #[arg(long)]
    force: bool,
}

/// `dossier checkout`: restores the outputs of the selected stages from the cache.
pub(super) fn checkout(printer: &Printer, root: Option<&Path>, args: CheckoutArgs) -> i32 {
    with_executor(printer, root, None, |ex| {
        let problems = ex.checkout(&args.selectors, args.force, &mut |m| eprintln!("{m}"))?;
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
