//! `dossier exec STAGE --key KEY --execution ID`: what a Slurm job runs on its node.
//!
//! It does not take the project lock (the controller holds it) and writes nothing the
//! controller owns — no record line, no lock, no stat cache. It checks that the controller
//! submitted this execution (so no stage runs outside the file drawer), that the stage's
//! key on the node is the key it was submitted with (the node sees the inputs the controller
//! hashed), runs the command with `sh -c` in the project root with its output in
//! `.dossier/logs/<stage>.log`, hashes and caches its outputs as the local executor does, and
//! writes the job's record (`.dossier/slurm/done/<execution>.json`) atomically. Its exit
//! code is the command's, so that Slurm's own job state agrees.
//!
//! It needs of the executor only what a stage key is computed from ([`Keys`]), so this
//! module does not depend on the executor, which depends on the Slurm launcher.

use std::path::Path;

use crate::base::clock::{Clock, SystemClock, rfc3339};
use crate::base::exit_code;
use crate::project::campaign::StageKind;
use crate::run::keys::{self, Keys};
use crate::run::launcher::{self, Done, Work};
use crate::store::record::Outcome;

use super::journal::{self, JobRecord};

/// Runs execution `execution` of stage `id`, whose key was `key` on the controller, on the
/// campaign as `keys` (an executor, or what it lends) reads it; returns the exit code.
pub fn exec<'k>(keys: impl Into<Keys<'k>>, id: &str, key: &str, execution: &str) -> i32 {
    let mut keys = keys.into();
    let root = keys.root;
    let start = rfc3339(SystemClock.now());
    let write = |done: Done| -> i32 {
        // The command's exit code when it failed with one, else "a stage failed".
        let code = match (done.outcome, done.exit_code) {
            (Outcome::Succeeded, _) => exit_code::OK,
            (_, Some(c)) if c != 0 => c,
            _ => exit_code::STAGE_FAILED,
        };
        let record = JobRecord {
            version: JobRecord::VERSION,
            execution: execution.to_owned(),
            stage: id.to_owned(),
            key: key.to_owned(),
            job_id: std::env::var("SLURM_JOB_ID").ok(),
            node: gethostname::gethostname().to_string_lossy().into_owned(),
            start: start.clone(),
            end: rfc3339(SystemClock.now()),
            outcome: done.outcome,
            exit_code: done.exit_code,
            message: done.message.clone(),
            products: done.products,
        };
        if let Some(m) = &done.message {
            eprintln!("dossier exec: `{id}`: {m}");
        }
        match journal::write_done(root, &record) {
            Ok(()) => code,
            Err(e) => {
                eprintln!(
                    "error: cannot write the job's record `{}`: {e}",
                    journal::done_path(root, execution).display()
                );
                exit_code::PROBLEMS
            }
        }
    };
    // Only what a controller submitted runs: anything else would execute outside the records.
    match journal::find_open(root, execution) {
        Ok(Some(open)) if open.launch.stage == id && open.launch.key == key => {}
        Ok(_) => {
            eprintln!(
                "error: no `dossier run --executor slurm` of this project submitted execution {execution} of `{id}` with key {key} (see `{}`)\n  = hint: `dossier exec` is what the batch jobs of `run --executor slurm` run; use `dossier run` to run a stage",
                journal::JOURNAL
            );
            return exit_code::PROBLEMS;
        }
        Err(e) => {
            eprintln!("error: {e}");
            return exit_code::PROBLEMS;
        }
    }
    let Some(s) = keys.campaign.stages.iter().position(|st| st.id == id) else {
        return write(Done::failed(format!(
            "the campaign as this node reads it has no stage `{id}`"
        )));
    };
    let stage = &keys.campaign.stages[s];
    if stage.kind() != StageKind::Run {
        return write(Done::failed(format!(
            "`{id}` is {} stage; only runs execute as Slurm jobs",
            if stage.kind() == StageKind::Audit {
                "an audit"
            } else {
                "a table"
            }
        )));
    }
    match keys.key_of(s) {
        Ok(k) if k == key => {}
        Ok(k) => {
            return write(Done::failed(format!(
                "the stage key on this node is {k}, not the {key} it was submitted with: the node reads other inputs than the controller hashed (is the project on a filesystem both share? are the `env:` variables exported to the job?)"
            )));
        }
        Err(why) => return write(Done::failed(format!("on this node, {why}"))),
    }
    let stage = keys.campaign.stages[s].clone();
    let cmd = keys::command(&stage);
    let done = launcher::execute(
        Path::new(root),
        &stage,
        Work::Shell(cmd),
        &launcher::log_path(&stage.id),
        true,
    );
    write(done)
}
