//! The reporter: renders a run's [`RunEvent`]s. Progress and problems go to stderr — through
//! a progress bar on a terminal (unless `DOSSIER_NO_BAR` is set), as plain lines otherwise;
//! `--quiet` keeps only problems. What `--dry-run` would run goes to stdout.

use std::io::IsTerminal;

use crate::run::events::{RunEvent, Sink};
use crate::run::launcher::{Finished, log_path};
use crate::store::record::Outcome;

/// Renders events to stderr (and stdout for `--dry-run`).
pub struct Reporter {
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
}

impl Reporter {
    /// A reporter for a run of `total` stages; `quiet`: problems only.
    pub fn new(total: usize, quiet: bool) -> Reporter {
        let tty = std::io::stderr().is_terminal() && std::env::var_os("DOSSIER_NO_BAR").is_none();
        let bar = (tty && !quiet && total > 0).then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            let color = std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty());
            let template = if color {
                "{bar:30.cyan/blue} {pos}/{len} {wide_msg}"
            } else {
                "{bar:30} {pos}/{len} {wide_msg}"
            };
            if let Ok(style) = indicatif::ProgressStyle::with_template(template) {
                b.set_style(style);
            }
            b
        });
        Reporter { bar, quiet }
    }

    /// Whether the commands' own output must not be shown as it comes (`--quiet`, or a
    /// progress bar that it would tear).
    pub fn hides_command_output(&self) -> bool {
        self.quiet || self.bar.is_some()
    }

    /// A line of progress (not with `--quiet`).
    fn line(&self, text: &str) {
        if self.quiet {
            return;
        }
        self.problem(text);
    }

    /// A problem: shown even with `--quiet`.
    fn problem(&self, text: &str) {
        match &self.bar {
            Some(b) => b.println(text),
            None => eprintln!("{text}"),
        }
    }

    /// An execution this run launched has ended.
    fn finished(&self, f: &Finished) {
        let id = &f.launch.stage;
        let job = job(f);
        if f.outcome == Outcome::Succeeded {
            let secs = f.elapsed.as_secs_f64();
            self.line(&format!("done {id} in {secs:.2}s{job}"));
            if let Some(w) = &f.message {
                self.problem(&format!("warning: {w}"));
            }
            return;
        }
        let log = log_path(id);
        let what = match (f.outcome, f.exit_code) {
            (Outcome::MissingOutput, _) => f.message.clone().unwrap_or_default(),
            (Outcome::Killed, _) => f.message.clone().unwrap_or_else(|| "killed".to_owned()),
            (_, Some(c)) if f.slurm.is_none() => format!("exit code {c}"),
            (_, Some(c)) => match &f.message {
                Some(m) => format!("exit code {c}: {m}"),
                None => format!("exit code {c}"),
            },
            _ => f
                .message
                .clone()
                .unwrap_or_else(|| "killed by a signal".to_owned()),
        };
        self.problem(&format!("error: `{id}` failed: {what}{job} (log: `{log}`)"));
    }

    /// An adopted execution has ended.
    fn adopted_ended(&self, f: &Finished) {
        let id = &f.launch.stage;
        let job = job(f);
        if f.outcome == Outcome::Succeeded {
            self.line(&format!("recorded adopted {id}{job}"));
            return;
        }
        let what = f
            .message
            .as_deref()
            .map(|m| format!(": {m}"))
            .unwrap_or_default();
        self.problem(&format!(
            "recorded adopted {id} as {}{what}{job}",
            outcome_str(f.outcome)
        ));
    }
}

impl Sink for Reporter {
    fn emit(&self, event: RunEvent<'_>) {
        match event {
            RunEvent::WouldRun { stage, reasons } => {
                println!("would run {stage} ({})", because(reasons));
            }
            RunEvent::Waiting(what) => self.problem(what),
            RunEvent::Adopting { stage } => self.line(&format!(
                "adopt {stage} (its job from an earlier run is still to be recorded)"
            )),
            RunEvent::Stale { stage, reasons } => {
                self.line(&format!("run {stage} ({})", because(reasons)));
            }
            RunEvent::UpToDate { .. } => {}
            RunEvent::Placeholders { note } => self.problem(&format!("error: {note}")),
            RunEvent::CannotStart { stage, why } => {
                self.problem(&format!("error: cannot run `{stage}`: {why}"));
            }
            RunEvent::Skipped { stage } => {
                self.line(&format!("skipped {stage} (an upstream stage failed)"));
            }
            RunEvent::Finished(f) => self.finished(f),
            RunEvent::AdoptedEnded(f) => self.adopted_ended(f),
            RunEvent::AdoptedGone { stage } => {
                self.line(&format!(
                    "recorded adopted {stage} (no longer in the campaign)"
                ));
            }
            RunEvent::Interrupted { in_flight } => self.problem(&format!(
                "interrupted: cancelling {in_flight} stage{} in flight",
                if in_flight == 1 { "" } else { "s" }
            )),
            RunEvent::InterruptedAgain => {
                self.problem("interrupted again: recording what is in flight as killed");
            }
            RunEvent::Warning(w) => self.problem(&format!("warning: {w}")),
            RunEvent::Progress { settled, running } => {
                if let Some(b) = &self.bar {
                    b.set_position(settled as u64);
                    b.set_message(running.join(", "));
                }
            }
            RunEvent::Ended => {
                if let Some(b) = &self.bar {
                    b.finish_and_clear();
                }
            }
        }
    }
}

/// Reasons, as a run line gives them.
fn because(reasons: &[crate::run::keys::Reason]) -> String {
    let why: Vec<String> = reasons.iter().map(ToString::to_string).collect();
    why.join("; ")
}

/// ` (slurm job ID: STATE)` for an execution that ran as a Slurm job, else nothing.
fn job(f: &Finished) -> String {
    f.slurm
        .as_ref()
        .map(|j| format!(" (slurm job {}: {})", j.job_id, j.state))
        .unwrap_or_default()
}

/// How an outcome reads in a message.
pub fn outcome_str(o: Outcome) -> &'static str {
    match o {
        Outcome::Succeeded => "succeeded",
        Outcome::Failed => "failed",
        Outcome::MissingOutput => "missing an output",
        Outcome::Killed => "killed",
    }
}
