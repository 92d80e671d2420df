//! Spawning processes: the one place a [`std::process::Command`] is made (`clippy.toml`
//! disallows `Command::new` everywhere else), so that what dossier runs can be found by
//! following one function's callers — stage commands (`sh -c`, in [`crate::run::launcher`]),
//! Slurm's commands ([`crate::run::slurm`]), `git` ([`crate::ledger::git`]) and the declared
//! tools' `--version` (the executor's provenance).

use std::ffi::OsStr;
use std::process::{Command, Stdio};

/// A command that runs `program` (looked up in `PATH` as [`Command::new`] does) with its stdin
/// on `/dev/null`: no process dossier starts reads the terminal's input. Everything else
/// (arguments, directory, environment, stdout and stderr, process group) is the caller's.
#[allow(clippy::disallowed_methods, reason = "the one place a process is made")]
pub fn command(program: impl AsRef<OsStr>) -> Command {
    let mut command = Command::new(program);
    command.stdin(Stdio::null());
    command
}
