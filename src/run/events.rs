//! What a run reports as it goes: the scheduler, the executor and the launchers emit typed
//! [`RunEvent`]s into a [`Sink`], and the reporter ([`crate::run::reporter`]) renders them.
//! Nothing that emits an event formats a line of output; nothing that renders one decides
//! what runs.

use crate::run::keys::Reason;
use crate::run::launcher::Finished;

/// One thing that happened in a run.
pub enum RunEvent<'a> {
    /// `--dry-run`: the stage is stale and would run, for these reasons.
    WouldRun {
        stage: &'a str,
        reasons: &'a [Reason],
    },
    /// Another `dossier run` holds the project lock; this one waits (what it says about the
    /// holder).
    Waiting(&'a str),
    /// A job an earlier controller left in flight is adopted: this run waits for it.
    Adopting { stage: &'a str },
    /// The stage is stale and starts, for these reasons (it may still fail to start).
    Stale {
        stage: &'a str,
        reasons: &'a [Reason],
    },
    /// The stage is up to date: it does not run.
    UpToDate { stage: &'a str },
    /// An up-to-date table still shows placeholders, and `--strict` fails it.
    Placeholders { note: &'a str },
    /// The stage could not start (nothing was executed).
    CannotStart { stage: &'a str, why: &'a str },
    /// The stage is skipped: a stage upstream of it failed.
    Skipped { stage: &'a str },
    /// An execution this run launched has ended and is recorded.
    Finished(&'a Finished),
    /// An adopted execution has ended and is recorded.
    AdoptedEnded(&'a Finished),
    /// An adopted execution of a stage the campaign no longer has is recorded.
    AdoptedGone { stage: &'a str },
    /// Ctrl-C or SIGTERM: nothing more starts; this many stages in flight are cancelled.
    Interrupted { in_flight: usize },
    /// A second interrupt: what is in flight is recorded as killed without waiting.
    InterruptedAgain,
    /// Something went wrong that fails no stage (a journal line not written, a query not
    /// answered).
    Warning(&'a str),
    /// How far the run is: stages settled (up to date, ended, skipped or unable to start)
    /// and the ids of the stages in flight, sorted.
    Progress {
        settled: usize,
        running: &'a [&'a str],
    },
    /// Nothing is in flight any more and nothing more starts.
    Ended,
}

/// Where events go. Shared between the scheduler and the launchers' threads.
pub trait Sink: Send + Sync {
    /// Takes one event.
    fn emit(&self, event: RunEvent<'_>);
}
