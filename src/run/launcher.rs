//! Launching and waiting: the one part of execution that differs between executors.
//!
//! The scheduler ([`crate::run::executor`]) computes keys, checks the rules, clears and stashes a
//! stale stage's outputs and writes its `started` record line; then it hands the stage's
//! [`Work`] and its [`Launch`] (everything the rest of its record and its lock entry will say)
//! to a [`Launcher`]. A launcher runs the work somewhere and, when it has ended, writes the
//! `ended` line through [`finish`] and sends a [`Finished`] on the scheduler's channel; the
//! scheduler records successes in the lock. Two launchers: [`Local`] (a thread of this
//! process: `sh -c`, or in-process work for audits and tables) and [`crate::run::slurm::Slurm`]
//! (a batch job per run stage, through `sbatch`).

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::base::clock::{Clock, rfc3339};
use crate::project::campaign::Stage;
use crate::project::manifest::Status;
use crate::store::cache;
use crate::store::hashing;
use crate::store::lockfile::{LockEntry, LockedOut};
use crate::store::record::{self, Byproducts, Ended, Git, Line, Material, Outcome, SlurmJob};
use crate::store::stat_cache::StatCache;

pub const LOGS_DIR: &str = ".dossier/logs";

/// What a stage executes: a shell command (runs), or dossier's own computation (audits,
/// tables), which writes the stage's outputs itself.
pub enum Work {
    Shell(String),
    Internal(InternalWork),
}

/// Computes a stage's outputs under the project root; `Ok` carries warnings to report, `Err`
/// says why it failed.
pub type InternalWork = Box<dyn FnOnce(&Path) -> Result<Vec<String>, String> + Send>;

/// One execution, fixed when it starts: what its `ended` record line and its lock entry will
/// say besides how it ended. The Slurm launcher keeps it in its journal, so that a restarted
/// controller records a job exactly as the controller that submitted it would have.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Launch {
    pub stage: String,
    pub execution: String,
    pub key: String,
    pub command: String,
    /// When it started, on the controller's clock (RFC 3339 UTC).
    pub start: String,
    pub host: String,
    pub git: Option<Git>,
    pub tools: BTreeMap<String, String>,
    /// The effective status when it started.
    pub status: Status,
    pub prereg: Option<String>,
    pub prereg_digest: Option<String>,
    pub params: serde_json::Value,
    /// Dependency path → blake3 (the key's input, and the record's materials).
    pub deps: BTreeMap<String, String>,
    pub splits: BTreeMap<String, String>,
    pub env: BTreeMap<String, String>,
    /// Declared outputs: name → path.
    pub outs: BTreeMap<String, String>,
}

impl Launch {
    /// The lock entry of this execution, had it produced `outs`.
    pub fn lock_entry(&self, outs: BTreeMap<String, LockedOut>) -> LockEntry {
        LockEntry {
            key: self.key.clone(),
            cmd: self.command.clone(),
            params: self.params.clone(),
            deps: self.deps.clone(),
            splits: self.splits.clone(),
            env: self.env.clone(),
            outs,
        }
    }
}

/// How a stage's work ended, before it is recorded.
#[derive(Debug)]
pub struct Done {
    pub outcome: Outcome,
    pub exit_code: Option<i32>,
    pub message: Option<String>,
    pub products: BTreeMap<String, LockedOut>,
    /// What hashing the outputs learned (merged into the run's stat cache).
    pub stat: StatCache,
}

impl Done {
    pub fn failed(message: String) -> Done {
        Done::ended(Outcome::Failed, None, message)
    }

    pub fn ended(outcome: Outcome, exit_code: Option<i32>, message: String) -> Done {
        Done {
            outcome,
            exit_code,
            message: Some(message),
            products: BTreeMap::new(),
            stat: StatCache::default(),
        }
    }
}

/// How one execution ended, once its `ended` line is written.
pub struct Finished {
    /// The stage's number in the campaign.
    pub stage: usize,
    pub launch: Launch,
    pub outcome: Outcome,
    pub exit_code: Option<i32>,
    pub message: Option<String>,
    pub products: BTreeMap<String, LockedOut>,
    pub stat: StatCache,
    pub elapsed: Duration,
    pub slurm: Option<SlurmJob>,
}

/// What the scheduler waits for.
pub enum Event {
    Finished(Box<Finished>),
    /// Ctrl-C or SIGTERM (only the Slurm executor listens for them).
    Interrupted,
}

/// Runs stages' work somewhere and reports each end as an [`Event::Finished`].
pub trait Launcher {
    /// Starts `work` of stage number `stage` (`def`), whose execution `launch` has its
    /// `started` line written. Never fails: a work that cannot start is recorded as failed
    /// and reported like any other end.
    fn launch(
        &mut self,
        stage: usize,
        def: &Stage,
        launch: Launch,
        work: Work,
        tx: &mpsc::Sender<Event>,
    );

    /// Executions an earlier run left in flight that this launcher now waits for, with the
    /// stage number of each (a restarted Slurm controller adopts its jobs); they end like
    /// any other. The scheduler asks once, holding the project lock, before it launches.
    fn adopt(&mut self, _index_of: &dyn Fn(&str) -> Option<usize>) -> Vec<(usize, Launch)> {
        Vec::new()
    }

    /// The scheduler has recorded `f` (in the lock journal, on success): what the launcher
    /// kept to survive a crash can go.
    fn settled(&mut self, _f: &Finished) {}

    /// Stops what is in flight (an interrupt); each still ends through the channel, as
    /// killed.
    fn cancel(&mut self) {}

    /// A second interrupt: ends everything in flight now, as killed, without waiting.
    fn abandon(&mut self) {}

    /// The run is over (nothing is in flight).
    fn close(&mut self) {}
}

/// Writes the `ended` line of `launch` (its end on `clock`) and says how it finished. A line
/// that cannot be written fails the execution: it is never reported as a success.
pub fn finish(
    root: &Path,
    stage: usize,
    launch: Launch,
    done: Done,
    clock: &dyn Clock,
    slurm: Option<SlurmJob>,
    elapsed: Duration,
) -> Finished {
    let ended = Ended {
        version: record::FORMAT_VERSION,
        execution: launch.execution.clone(),
        stage: launch.stage.clone(),
        key: launch.key.clone(),
        command: launch.command.clone(),
        start: launch.start.clone(),
        end: rfc3339(clock.now()),
        outcome: done.outcome,
        exit_code: done.exit_code,
        host: launch.host.clone(),
        dossier_version: env!("CARGO_PKG_VERSION").to_owned(),
        git: launch.git.clone(),
        status: Some(launch.status),
        prereg: launch.prereg.clone(),
        prereg_digest: launch.prereg_digest.clone(),
        materials: launch
            .deps
            .iter()
            .map(|(p, h)| (p.clone(), Material { blake3: h.clone() }))
            .collect(),
        products: done.products.clone(),
        byproducts: Byproducts {
            log: log_path(&launch.stage),
            message: done.message.clone(),
        },
        env: launch.env.clone(),
        tools: launch.tools.clone(),
        slurm: slurm.clone(),
    };
    let (outcome, message) =
        match record::append(root, &launch.stage, &Line::Ended(Box::new(ended))) {
            Ok(()) => (done.outcome, done.message),
            Err(e) => (
                Outcome::Failed,
                Some(format!("cannot write its execution record: {e}")),
            ),
        };
    Finished {
        stage,
        launch,
        outcome,
        exit_code: done.exit_code,
        message,
        products: done.products,
        stat: done.stat,
        elapsed,
        slurm,
    }
}

/// Runs each stage's work on a thread of this process.
pub struct Local {
    root: PathBuf,
    clock: Arc<dyn Clock>,
    /// No live view of the commands' output (`--quiet`, or a progress bar).
    silent: bool,
}

impl Local {
    pub fn new(root: &Path, clock: Arc<dyn Clock>, silent: bool) -> Local {
        Local {
            root: root.to_path_buf(),
            clock,
            silent,
        }
    }
}

impl Launcher for Local {
    fn launch(
        &mut self,
        stage: usize,
        def: &Stage,
        launch: Launch,
        work: Work,
        tx: &mpsc::Sender<Event>,
    ) {
        let root = self.root.clone();
        let clock = Arc::clone(&self.clock);
        let silent = self.silent;
        let def = def.clone();
        let tx = tx.clone();
        let begun = Instant::now();
        std::thread::spawn(move || {
            let done = execute(&root, &def, work, &log_path(&def.id), silent);
            let f = finish(&root, stage, launch, done, &*clock, None, begun.elapsed());
            let _ = tx.send(Event::Finished(Box::new(f)));
        });
    }
}

/// `.dossier/logs/<stage>.log`, relative to the root.
pub fn log_path(stage: &str) -> String {
    let name = record::path(Path::new(""), stage);
    let file = name
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    format!("{LOGS_DIR}/{file}.log")
}

/// Runs one stage's work to completion in `root`, then hashes and caches its outputs.
pub fn execute(root: &Path, stage: &Stage, work: Work, log_rel: &str, silent: bool) -> Done {
    let stat = StatCache::default();
    let log_path = root.join(log_rel);
    if let Some(dir) = log_path.parent()
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        return Done::failed(format!("cannot create `{}`: {e}", dir.display()));
    }
    let log = match std::fs::File::create(&log_path) {
        Ok(f) => Arc::new(Mutex::new(f)),
        Err(e) => return Done::failed(format!("cannot create `{log_rel}`: {e}")),
    };
    let cmd = match work {
        Work::Shell(cmd) => cmd,
        Work::Internal(f) => {
            let warnings = match f(root) {
                Ok(w) => w,
                Err(why) => {
                    if let Ok(mut log) = log.lock() {
                        let _ = writeln!(log, "{why}");
                        let _ = log.sync_all();
                    }
                    return Done::failed(why);
                }
            };
            if let Ok(mut log) = log.lock() {
                for w in &warnings {
                    let _ = writeln!(log, "warning: {w}");
                }
                let _ = log.sync_all();
            }
            let mut done = hash_products(root, &stage.outs, stat);
            if done.message.is_none() && !warnings.is_empty() {
                done.message = Some(warnings.join("; "));
            }
            return done;
        }
    };
    let child = crate::base::process::command("sh")
        .arg("-c")
        .arg(&cmd)
        .current_dir(root)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = match child {
        Ok(c) => c,
        Err(e) => return Done::failed(format!("cannot start `sh`: {e}")),
    };
    let mut readers = Vec::new();
    for pipe in [
        child
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn std::io::Read + Send>),
        child
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn std::io::Read + Send>),
    ]
    .into_iter()
    .flatten()
    {
        let log = Arc::clone(&log);
        let tag = stage.id.clone();
        readers.push(std::thread::spawn(move || {
            let mut reader = BufReader::new(pipe);
            let mut line = Vec::new();
            while let Ok(n) = reader.read_until(b'\n', &mut line) {
                if n == 0 {
                    break;
                }
                if let Ok(mut f) = log.lock() {
                    let _ = f.write_all(&line);
                }
                if !silent {
                    let text = String::from_utf8_lossy(&line);
                    eprint!("{tag} | {}", text);
                    if !text.ends_with('\n') {
                        eprintln!();
                    }
                }
                line.clear();
            }
        }));
    }
    let status = child.wait();
    for r in readers {
        let _ = r.join();
    }
    if let Ok(f) = log.lock() {
        let _ = f.sync_all();
    }
    let status = match status {
        Ok(s) => s,
        Err(e) => return Done::failed(format!("cannot wait for the command: {e}")),
    };
    if !status.success() {
        let message = if status.code().is_none() {
            use std::os::unix::process::ExitStatusExt;
            status.signal().map(|s| format!("killed by signal {s}"))
        } else {
            None
        };
        return Done {
            outcome: Outcome::Failed,
            exit_code: status.code(),
            message,
            products: BTreeMap::new(),
            stat,
        };
    }
    // The command's own exit code, whatever hashing its outputs found.
    let mut done = hash_products(root, &stage.outs, stat);
    done.exit_code = status.code();
    done
}

/// Hashes (blake3 and sha256 in one read) and caches the declared outputs `outs` (name →
/// path) of a stage whose work succeeded.
pub fn hash_products(root: &Path, outs: &BTreeMap<String, String>, mut stat: StatCache) -> Done {
    let mut products = BTreeMap::new();
    for (name, path) in outs {
        let full = root.join(path);
        let is_dir = full.is_dir();
        let digest = match hashing::hash_path(&full, true, &mut stat) {
            Ok(d) => d,
            Err(e) => {
                let msg = format!("declared output `{name}` (`{path}`) {e}");
                return Done {
                    stat,
                    ..Done::ended(Outcome::MissingOutput, None, msg)
                };
            }
        };
        if let Err(e) = cache::store(root, &full, is_dir, &digest, &mut stat) {
            return Done {
                stat,
                ..Done::failed(format!("cannot cache output `{path}`: {e}"))
            };
        }
        products.insert(name.clone(), LockedOut::new(path.clone(), is_dir, digest));
    }
    Done {
        outcome: Outcome::Succeeded,
        exit_code: Some(0),
        message: None,
        products,
        stat,
    }
}
