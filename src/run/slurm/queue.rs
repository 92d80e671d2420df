//! Talking to Slurm through its commands — `sbatch`, `squeue` (or `sacct` where accounting
//! exists), `scancel`, `scontrol` — each with a time limit, in a process group of its own (a
//! Ctrl-C at the terminal is the controller's to handle, never a half-run `sbatch`'s); and
//! reading what they print.

use std::collections::BTreeMap;
use std::io::Read;
use std::os::unix::process::CommandExt;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// How long one Slurm command may take (a busy controller answers slowly; a dead one never).
const COMMAND_TIMEOUT: Duration = Duration::from_secs(120);

/// The states in which a job has ended for good (Slurm prints them in upper case; they are
/// compared ignoring case).
const TERMINAL: &[&str] = &[
    "completed",
    "failed",
    "timeout",
    "out_of_memory",
    "node_fail",
    "cancelled",
    "preempted",
    "boot_fail",
    "deadline",
    "revoked",
    "special_exit",
];

/// Whether a job in `state` has ended (a preempted job that Slurm requeues comes back as
/// `PENDING`, so `PREEMPTED` is an end).
pub fn terminal(state: &str) -> bool {
    TERMINAL.iter().any(|t| t.eq_ignore_ascii_case(state))
}

/// How a job's batch script exited, as Slurm tells it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    Code(i32),
    Signal(i32),
    Unknown,
}

/// What Slurm says of one job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JobState {
    pub state: String,
    pub exit: Exit,
}

/// The cluster, as its commands reach it.
#[derive(Debug)]
pub struct Queue {
    /// `sacct` answers (accounting is configured); otherwise states come from `squeue`,
    /// which knows a finished job for `MinJobAge` (five minutes by default).
    accounting: bool,
}

impl Queue {
    /// Checks that the controller answers, and whether accounting exists.
    pub fn connect() -> Result<Queue, String> {
        let ping = run("scontrol", &["ping".to_owned()])?;
        if !ping.contains("is UP") {
            return Err(format!("`scontrol ping` says: {}", ping.trim()));
        }
        let config = run("scontrol", &["show".to_owned(), "config".to_owned()])?;
        Ok(Queue {
            accounting: accounting_enabled(&config),
        })
    }

    /// Submits a batch job with `sbatch --parsable ARGS`; returns its job id.
    pub fn submit(&self, args: &[String]) -> Result<String, String> {
        let mut all = vec!["--parsable".to_owned()];
        all.extend_from_slice(args);
        let out = run("sbatch", &all)?;
        parse_job_id(&out).ok_or_else(|| format!("`sbatch --parsable` printed no job id: {out:?}"))
    }

    /// The states of the jobs `ids`, in one call; a job Slurm no longer knows is absent.
    pub fn states(&self, ids: &[String]) -> Result<BTreeMap<String, JobState>, String> {
        if ids.is_empty() {
            return Ok(BTreeMap::new());
        }
        let mut found = BTreeMap::new();
        if self.accounting {
            let out = run(
                "sacct",
                &[
                    "--noheader".to_owned(),
                    "--parsable2".to_owned(),
                    "--allocations".to_owned(),
                    format!("--jobs={}", ids.join(",")),
                    "--format=JobIDRaw,State,ExitCode".to_owned(),
                ],
            )?;
            found = parse_sacct(&out);
            // A job accounting has not heard of yet (just submitted) is still in the queue.
            if ids.iter().all(|id| found.contains_key(id)) {
                return Ok(found);
            }
        }
        let missing: Vec<&str> = ids
            .iter()
            .filter(|id| !found.contains_key(*id))
            .map(String::as_str)
            .collect();
        let args = [
            "--noheader".to_owned(),
            "--states=all".to_owned(),
            format!("--jobs={}", missing.join(",")),
            "--Format=JobID:|,State:|,exit_code:|".to_owned(),
        ];
        match run("squeue", &args) {
            Ok(out) => found.extend(parse_squeue(&out)),
            // `squeue --jobs=ID` of one job it does not know fails; of several, it lists the
            // others.
            Err(e) if e.contains("Invalid job id") => {}
            Err(e) => return Err(e),
        }
        Ok(found)
    }

    /// Cancels jobs `ids` (one `scancel`).
    pub fn cancel(&self, ids: &[String]) -> Result<(), String> {
        if ids.is_empty() {
            return Ok(());
        }
        run("scancel", ids).map(|_| ())
    }

    /// The job of this user whose comment contains `needle` (an execution whose `sbatch`
    /// may or may not have gone through).
    pub fn find(&self, needle: &str) -> Result<Option<String>, String> {
        let out = run(
            "squeue",
            &[
                "--me".to_owned(),
                "--noheader".to_owned(),
                "--states=all".to_owned(),
                "--Format=JobID:|,Comment:".to_owned(),
            ],
        )?;
        Ok(out.lines().find_map(|l| {
            let (id, comment) = l.split_once('|')?;
            comment
                .split_whitespace()
                .any(|w| w == needle)
                .then(|| id.trim().to_owned())
        }))
    }
}

/// Runs a Slurm command; its stdout, or a message naming it with what it printed on stderr.
fn run(program: &str, args: &[String]) -> Result<String, String> {
    let shown = || {
        let mut s = program.to_owned();
        for a in args.iter().take(6) {
            s.push(' ');
            s.push_str(a);
        }
        if args.len() > 6 {
            s.push_str(" …");
        }
        s
    };
    let mut child = crate::base::process::command(program)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .map_err(|e| format!("cannot run `{program}`: {e} (is Slurm installed here?)"))?;
    let pipes = (child.stdout.take(), child.stderr.take());
    let out = std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(mut p) = pipes.0 {
            let _ = p.read_to_string(&mut text);
        }
        text
    });
    let err = std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(mut p) = pipes.1 {
            let _ = p.read_to_string(&mut text);
        }
        text
    });
    let begun = Instant::now();
    let mut pause = Duration::from_millis(1);
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if begun.elapsed() > COMMAND_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "`{}` did not answer within {} s",
                    shown(),
                    COMMAND_TIMEOUT.as_secs()
                ));
            }
            Ok(None) => {
                std::thread::sleep(pause);
                pause = (pause * 2).min(Duration::from_millis(20));
            }
            Err(e) => return Err(format!("cannot wait for `{}`: {e}", shown())),
        }
    };
    let stdout = out.join().unwrap_or_default();
    let stderr = err.join().unwrap_or_default();
    if status.success() {
        Ok(stdout)
    } else {
        let said = stderr.trim();
        let said = if said.is_empty() { stdout.trim() } else { said };
        Err(format!("`{}` failed ({status}): {said}", shown()))
    }
}

/// Whether `scontrol show config` names an accounting storage.
fn accounting_enabled(config: &str) -> bool {
    config.lines().any(|l| {
        let mut parts = l.splitn(2, '=');
        let key = parts.next().unwrap_or("").trim();
        let value = parts.next().unwrap_or("").trim();
        key == "AccountingStorageType" && !value.is_empty() && value != "accounting_storage/none"
    })
}

/// The job id of `sbatch --parsable` output: `ID` or `ID;CLUSTER`.
fn parse_job_id(out: &str) -> Option<String> {
    let line = out.lines().find(|l| !l.trim().is_empty())?;
    let id = line.split(';').next()?.trim();
    (!id.is_empty() && id.bytes().all(|b| b.is_ascii_digit())).then(|| id.to_owned())
}

/// `squeue --Format=JobID:|,State:|,exit_code:|` lines; the exit code is a wait status.
fn parse_squeue(out: &str) -> BTreeMap<String, JobState> {
    out.lines()
        .filter_map(|l| {
            let mut f = l.split('|').map(str::trim);
            let id = f.next().filter(|s| !s.is_empty())?;
            let state = f.next().filter(|s| !s.is_empty())?;
            let exit = f
                .next()
                .and_then(|s| s.parse::<i32>().ok())
                .map_or(Exit::Unknown, |w| {
                    if w & 0x7f != 0 {
                        Exit::Signal(w & 0x7f)
                    } else {
                        Exit::Code((w >> 8) & 0xff)
                    }
                });
            Some((
                id.to_owned(),
                JobState {
                    state: state.to_owned(),
                    exit,
                },
            ))
        })
        .collect()
}

/// `sacct --parsable2 --format=JobIDRaw,State,ExitCode` lines (`ExitCode` is `CODE:SIGNAL`;
/// a state may carry a suffix, as in `CANCELLED by 0`).
fn parse_sacct(out: &str) -> BTreeMap<String, JobState> {
    out.lines()
        .filter_map(|l| {
            let mut f = l.split('|').map(str::trim);
            let id = f.next().filter(|s| !s.is_empty())?;
            let state = f.next()?.split_whitespace().next()?;
            let exit = f
                .next()
                .and_then(|s| s.split_once(':'))
                .and_then(|(c, s)| Some((c.parse::<i32>().ok()?, s.parse::<i32>().ok()?)))
                .map_or(Exit::Unknown, |(c, s)| {
                    if s != 0 {
                        Exit::Signal(s)
                    } else {
                        Exit::Code(c)
                    }
                });
            Some((
                id.to_owned(),
                JobState {
                    state: state.to_owned(),
                    exit,
                },
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squeue_lines_with_wait_statuses() {
        // As the test cluster's squeue prints them: exit 3; the script killed by its time
        // limit's SIGTERM; running.
        let out = "12|FAILED|768|\n13|TIMEOUT|15|\n14|RUNNING|0|\n";
        let s = parse_squeue(out);
        assert_eq!(s["12"].state, "FAILED");
        assert_eq!(s["12"].exit, Exit::Code(3));
        assert_eq!(s["13"].exit, Exit::Signal(15));
        assert_eq!(s["14"].exit, Exit::Code(0));
        assert!(!terminal(&s["14"].state) && terminal(&s["13"].state));
    }

    #[test]
    fn sacct_lines_with_state_suffixes() {
        // sacct's documented output for a cancelled and a failed allocation.
        let out = "20|CANCELLED by 0|0:15\n21|FAILED|3:0\n22|COMPLETED|0:0\n";
        let s = parse_sacct(out);
        assert_eq!(s["20"].state, "CANCELLED");
        assert_eq!(s["20"].exit, Exit::Signal(15));
        assert_eq!(s["21"].exit, Exit::Code(3));
        assert_eq!(s["22"].state, "COMPLETED");
    }

    #[test]
    fn parsable_job_ids() {
        assert_eq!(parse_job_id("42\n").as_deref(), Some("42"));
        assert_eq!(parse_job_id("42;cluster\n").as_deref(), Some("42"));
        assert_eq!(parse_job_id("Submitted batch job 42\n"), None);
        assert_eq!(parse_job_id(""), None);
    }

    #[test]
    fn accounting_from_the_configuration() {
        let none = "AccountingStorageHost   = localhost\nAccountingStorageType   = accounting_storage/none\n";
        let dbd = "AccountingStorageType   = accounting_storage/slurmdbd\n";
        assert!(!accounting_enabled(none));
        assert!(accounting_enabled(dbd));
        assert!(!accounting_enabled(""));
    }
}
