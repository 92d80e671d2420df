//! `dossier run --executor slurm`: run stages as Slurm batch jobs.
//!
//! The scheduler is the local one ([`crate::run::executor`]): it plans, computes keys, checks the
//! rules, clears and stashes outputs, writes the `started` line and records successes in the
//! lock, holding the project lock throughout. What this launcher has to say goes to the run's
//! event sink ([`crate::run::events`]). [`Slurm`] is its [`Launcher`] for run stages:
//! it journals the execution ([`journal`]), writes a batch script that runs
//! `dossier exec STAGE --key KEY --execution ID` ([`node`]), submits it with
//! `sbatch --parsable` (job name and comment naming project, stage and execution; the stage's
//! `resources:` as options, [`resources`]), and a poller thread asks Slurm about every job in
//! flight in one call ([`queue`]), 0.2 s apart doubling to 5 s, back to 0.2 s when anything
//! changes. When a job has ended, the controller reads the job's record from the shared
//! filesystem, hashes the outputs itself (a hash that differs from the record's is a
//! failure), and writes the `ended` line with its own clock and the job's Slurm state.
//!
//! A controller that dies leaves its jobs running and its journal open; the next
//! `run --executor slurm` adopts them — waits for those still in flight, records those that
//! ended, never twice (an execution whose `ended` line exists is not recorded again). On
//! Ctrl-C or SIGTERM every job in flight is cancelled with `scancel` and recorded as killed.

pub mod journal;
pub mod node;
pub mod queue;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::base::clock::Clock;
use crate::project::campaign::Stage;
use crate::project::resources;
use crate::run::events::{RunEvent, Sink};
use crate::run::launcher::{self, Done, Event, Finished, Launch, Launcher, Work};
use crate::store::record::{Line, Outcome, SlurmJob};
use crate::store::stat_cache::StatCache;

use journal::{Entry, JobRecord};
use queue::{Exit, JobState, Queue};

pub use journal::JOURNAL;

/// `--max-jobs` when not given.
pub const DEFAULT_MAX_JOBS: usize = 100;
/// The environment variable naming the `dossier` the batch scripts run (default: this one).
pub const EXE_VAR: &str = "DOSSIER_EXE";

/// The first wait between polls, and the longest.
const POLL_MIN: Duration = Duration::from_millis(200);
const POLL_MAX: Duration = Duration::from_secs(5);
/// How long a job Slurm says has completed or failed may take to show its record on the
/// shared filesystem (attribute caches of NFS clients), and a job that ended otherwise.
const RECORD_GRACE: Duration = Duration::from_secs(30);
const KILLED_GRACE: Duration = Duration::from_secs(2);
/// How long cancelled jobs may take to end before they are recorded as killed anyway.
const CANCEL_GRACE: Duration = Duration::from_secs(30);

/// Options of `run --executor slurm`.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// At most this many jobs in flight.
    pub max_jobs: usize,
    /// `--partition` of stages whose `resources:` name none.
    pub partition: Option<String>,
}

/// How many executions of an earlier `run --executor slurm` are still open (0 without a
/// journal): a local run refuses to start while there are any.
pub fn open_jobs(root: &Path) -> usize {
    journal::open_count(root)
}

/// The Slurm launcher of one run.
pub struct Slurm {
    root: PathBuf,
    project: String,
    exe: PathBuf,
    partition: Option<String>,
    queue: Arc<Queue>,
    clock: Arc<dyn Clock>,
    sink: Arc<dyn Sink>,
    /// Executions the journal says are open, to adopt.
    open: Vec<journal::Open>,
    poller: Option<(mpsc::Sender<Msg>, JoinHandle<()>)>,
}

impl Slurm {
    /// Reaches the cluster, reads the journal (under the project lock, which the caller
    /// holds) and starts the poller, which reports ends on `events` and everything else to
    /// `sink`.
    pub(crate) fn connect(
        root: &Path,
        project: &str,
        opts: &SlurmOptions,
        clock: Arc<dyn Clock>,
        events: mpsc::Sender<Event>,
        sink: Arc<dyn Sink>,
    ) -> Result<Slurm, String> {
        let queue = Queue::connect().map_err(|e| {
            format!(
                "cannot reach Slurm: {e}\n  = hint: `--executor slurm` needs Slurm's commands (`sbatch`, `squeue`, `scancel`, `scontrol`) and a controller that answers; is `SLURM_CONF` set?"
            )
        })?;
        let exe = match std::env::var_os(EXE_VAR) {
            Some(p) if !p.is_empty() => PathBuf::from(p),
            _ => std::env::current_exe().map_err(|e| {
                format!("cannot tell where this `dossier` is ({e}); set `{EXE_VAR}`")
            })?,
        };
        for dir in [
            journal::DIR,
            journal::DONE_DIR,
            journal::SCRIPTS_DIR,
            journal::OUT_DIR,
        ] {
            let d = root.join(dir);
            std::fs::create_dir_all(&d)
                .map_err(|e| format!("cannot create `{}`: {e}", d.display()))?;
        }
        journal::repair(root).map_err(|e| format!("cannot repair `{JOURNAL}`: {e}"))?;
        let open = journal::read(root)?;
        let queue = Arc::new(queue);
        let (to_poller, from_launcher) = mpsc::channel();
        let poller = Poller {
            root: root.to_path_buf(),
            queue: Arc::clone(&queue),
            clock: Arc::clone(&clock),
            events,
            sink: Arc::clone(&sink),
            tracked: BTreeMap::new(),
            cancel_by: None,
            failures: 0,
        };
        let handle = std::thread::spawn(move || poller.run(&from_launcher));
        Ok(Slurm {
            root: root.to_path_buf(),
            project: project.to_owned(),
            exe,
            partition: opts.partition.clone(),
            queue,
            clock,
            sink,
            open,
            poller: Some((to_poller, handle)),
        })
    }

    fn track(&self, t: Tracked) {
        if let Some((tx, _)) = &self.poller {
            let _ = tx.send(Msg::Track(Box::new(t)));
        }
    }

    /// The batch script of an execution: it only hands over to `dossier exec`.
    fn script(&self, launch: &Launch) -> Result<String, String> {
        let quote = |s: &str| {
            shlex::try_quote(s)
                .map(|q| q.into_owned())
                .map_err(|e| format!("cannot quote `{s}` for the batch script: {e}"))
        };
        let exe = self
            .exe
            .to_str()
            .ok_or_else(|| format!("the path of `dossier` is not UTF-8: {}", self.exe.display()))?;
        let root = self.root.to_str().ok_or_else(|| {
            format!(
                "the project root is not a UTF-8 path: {}",
                self.root.display()
            )
        })?;
        Ok(format!(
            "#!/bin/sh\n\
             # Written by `dossier run --executor slurm`: execution {e} of stage `{stage}` of\n\
             # project `{project}`. `dossier exec` checks the stage key, runs the stage's command\n\
             # in the project root and writes the job's record for the controller.\n\
             exec {exe} -C {root} exec {stage_q} --key {key} --execution {e}\n",
            e = launch.execution,
            stage = launch.stage,
            project = self.project.replace('\n', " "),
            exe = quote(exe)?,
            root = quote(root)?,
            stage_q = quote(&launch.stage)?,
            key = quote(&launch.key)?,
        ))
    }

    /// The `sbatch` arguments of an execution of `def`, script last.
    fn sbatch_args(&self, def: &Stage, launch: &Launch, script: &Path) -> Vec<String> {
        let root = self.root.display().to_string();
        // `sbatch` reads `%` in a file name as a pattern (`%j`: the job id); `%%` is `%`.
        let out_root = root.replace('%', "%%");
        let e = &launch.execution;
        // A job name of word characters only (some sites' tools choke on others), short
        // enough for `squeue`; the comment carries the exact ids.
        let project: String = self
            .project
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "_.-".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let mut name = format!("dossier:{project}:{}", launch.stage);
        if name.len() > 200 {
            let mut cut = 200;
            while !name.is_char_boundary(cut) {
                cut -= 1;
            }
            name.truncate(cut);
        }
        let mut args = vec![
            format!("--job-name={name}"),
            format!(
                "--comment=dossier stage={} execution={e} project={}",
                launch.stage,
                self.project.replace('\n', " ")
            ),
            format!("--chdir={root}"),
            format!("--output={out_root}/{}/{e}.out", journal::OUT_DIR),
        ];
        args.extend(resources::sbatch_args(
            def.resources.as_ref(),
            self.partition.as_deref(),
        ));
        args.push(script.display().to_string());
        args
    }

    /// Submits `launch`; `Err` when no job exists for it.
    fn submit(&self, def: &Stage, launch: &Launch) -> Result<String, String> {
        let e = &launch.execution;
        journal::append(&self.root, &Entry::submit(launch))
            .map_err(|err| format!("cannot write `{JOURNAL}`: {err}"))?;
        let script = self.root.join(journal::SCRIPTS_DIR).join(format!("{e}.sh"));
        crate::base::atomic::write(&script, self.script(launch)?.as_bytes())
            .map_err(|err| format!("cannot write `{}`: {err}", script.display()))?;
        let args = self.sbatch_args(def, launch, &script);
        match self.queue.submit(&args) {
            Ok(id) => Ok(id),
            // `sbatch` may have failed after the controller took the job (a timeout): a job
            // that carries this execution's id is this execution's.
            Err(why) => match self.queue.find(&format!("execution={e}")) {
                Ok(Some(id)) => Ok(id),
                _ => Err(why),
            },
        }
    }
}

impl Launcher for Slurm {
    fn launch(
        &mut self,
        stage: usize,
        def: &Stage,
        launch: Launch,
        work: Work,
        tx: &mpsc::Sender<Event>,
    ) {
        let begun = Instant::now();
        let fail = |launch: Launch, why: String| {
            let f = launcher::finish(
                &self.root,
                stage,
                launch,
                Done::failed(why),
                &*self.clock,
                None,
                begun.elapsed(),
            );
            let _ = tx.send(Event::Finished(Box::new(f)));
        };
        if let Work::Internal(_) = work {
            // The scheduler keeps audits and tables on this machine.
            return fail(
                launch,
                "dossier's own work (an audit or a table) cannot run as a Slurm job".to_owned(),
            );
        }
        let job_id = match self.submit(def, &launch) {
            Ok(id) => id,
            Err(why) => return fail(launch, format!("cannot submit its job: {why}")),
        };
        let entry = Entry::Job {
            execution: launch.execution.clone(),
            job_id: job_id.clone(),
        };
        if let Err(e) = journal::append(&self.root, &entry) {
            // The job runs; only a restart after a crash would miss its id (and find it by
            // its comment).
            self.sink.emit(RunEvent::Warning(&format!(
                "cannot journal job {job_id} of `{}` in `{JOURNAL}`: {e}",
                def.id
            )));
        }
        self.track(Tracked {
            stage: Some(stage),
            launch,
            job_id: Some(job_id),
            since: begun,
            adopted: false,
            state: None,
            ended_at: None,
            cancelled: false,
        });
    }

    fn adopt(&mut self, index_of: &dyn Fn(&str) -> Option<usize>) -> Vec<(usize, Launch)> {
        let mut adopted = Vec::new();
        for open in std::mem::take(&mut self.open) {
            let e = open.launch.execution.clone();
            // An execution whose `sbatch` never answered: its job, if any, is found by its
            // record or its comment.
            let job_id = open
                .job_id
                .or_else(|| {
                    journal::read_done(&self.root, &e)
                        .ok()
                        .flatten()
                        .and_then(|r| r.job_id)
                })
                .or_else(|| self.queue.find(&format!("execution={e}")).ok().flatten());
            if let Some(id) = &job_id {
                let _ = journal::append(
                    &self.root,
                    &Entry::Job {
                        execution: e.clone(),
                        job_id: id.clone(),
                    },
                );
            }
            let stage = index_of(&open.launch.stage);
            if let Some(s) = stage {
                adopted.push((s, open.launch.clone()));
            }
            self.track(Tracked {
                stage,
                launch: open.launch,
                job_id,
                since: Instant::now(),
                adopted: true,
                state: None,
                ended_at: None,
                cancelled: false,
            });
        }
        adopted
    }

    fn settled(&mut self, f: &Finished) {
        settle(&self.root, &f.launch.execution, &*self.sink);
    }

    fn cancel(&mut self) {
        if let Some((tx, _)) = &self.poller {
            let _ = tx.send(Msg::Cancel);
        }
    }

    fn abandon(&mut self) {
        if let Some((tx, _)) = &self.poller {
            let _ = tx.send(Msg::Abandon);
        }
    }

    fn close(&mut self) {
        if let Some((tx, handle)) = self.poller.take() {
            let _ = tx.send(Msg::Stop);
            let _ = handle.join();
        }
        journal::remove_if_settled(&self.root);
    }
}

/// Marks an execution settled in the journal and cleans up after it.
fn settle(root: &Path, execution: &str, sink: &dyn Sink) {
    let entry = Entry::Settled {
        execution: execution.to_owned(),
    };
    match journal::append(root, &entry) {
        // Its record stays, should the journal need it.
        Err(e) => sink.emit(RunEvent::Warning(&format!(
            "cannot mark execution {execution} settled in `{JOURNAL}`: {e} (a later run records it no second time)"
        ))),
        Ok(()) => journal::clean(root, execution),
    }
}

/// What the launcher tells the poller.
enum Msg {
    Track(Box<Tracked>),
    Cancel,
    Abandon,
    Stop,
}

/// A job in flight.
struct Tracked {
    /// Its stage's number; `None`: an adopted job of a stage the campaign no longer has (it
    /// is recorded, never reported to the scheduler).
    stage: Option<usize>,
    launch: Launch,
    job_id: Option<String>,
    since: Instant,
    /// Submitted by an earlier controller (whose `ended` line may exist already).
    adopted: bool,
    /// The last state Slurm gave.
    state: Option<String>,
    /// When Slurm was first seen to have ended it (or forgotten it).
    ended_at: Option<Instant>,
    cancelled: bool,
}

/// Asks Slurm about the jobs in flight and records each that ends.
struct Poller {
    root: PathBuf,
    queue: Arc<Queue>,
    clock: Arc<dyn Clock>,
    events: mpsc::Sender<Event>,
    sink: Arc<dyn Sink>,
    /// By execution id.
    tracked: BTreeMap<String, Tracked>,
    /// After an interrupt: when cancelled jobs are recorded as killed whatever Slurm says.
    cancel_by: Option<Instant>,
    /// Failed queries in a row.
    failures: u32,
}

impl Poller {
    fn run(mut self, rx: &mpsc::Receiver<Msg>) {
        let mut wait = POLL_MIN;
        let mut next = Instant::now() + wait;
        loop {
            let msg = if self.tracked.is_empty() {
                rx.recv().map_err(|_| RecvTimeoutError::Disconnected)
            } else {
                rx.recv_timeout(next.saturating_duration_since(Instant::now()))
            };
            match msg {
                Ok(Msg::Track(t)) => {
                    self.tracked.insert(t.launch.execution.clone(), *t);
                    wait = POLL_MIN;
                    next = next.min(Instant::now() + wait);
                    continue;
                }
                Ok(Msg::Cancel) => {
                    self.cancel();
                    wait = POLL_MIN;
                    next = Instant::now() + wait;
                    continue;
                }
                Ok(Msg::Abandon) => {
                    self.abandon("the controller was interrupted twice and did not wait for Slurm");
                    continue;
                }
                Ok(Msg::Stop) | Err(RecvTimeoutError::Disconnected) => break,
                Err(RecvTimeoutError::Timeout) => {}
            }
            let changed = self.poll();
            wait = if changed {
                POLL_MIN
            } else {
                (wait * 2).min(POLL_MAX)
            };
            if self.cancel_by.is_some() {
                wait = wait.min(Duration::from_secs(1));
            }
            next = Instant::now() + wait;
        }
    }

    /// One query for every job in flight; records those that ended. Whether anything changed.
    fn poll(&mut self) -> bool {
        let ids: Vec<String> = self
            .tracked
            .values()
            .filter_map(|t| t.job_id.clone())
            .collect();
        let states = match self.queue.states(&ids) {
            Ok(s) => {
                self.failures = 0;
                s
            }
            Err(e) => {
                self.failures += 1;
                if self.failures == 1 || self.failures.is_multiple_of(20) {
                    self.sink.emit(RunEvent::Warning(&format!(
                        "cannot ask Slurm about {} job{} in flight: {e} (asking again)",
                        ids.len(),
                        if ids.len() == 1 { "" } else { "s" }
                    )));
                }
                if self.cancel_by.is_some_and(|t| Instant::now() > t) {
                    self.abandon("scancel was sent; Slurm did not answer since");
                }
                return false;
            }
        };
        let now = Instant::now();
        let mut changed = false;
        let mut ended = Vec::new();
        for (e, t) in &mut self.tracked {
            let seen = t.job_id.as_ref().and_then(|id| states.get(id));
            if let Some(js) = seen
                && !queue::terminal(&js.state)
            {
                if t.state.as_deref() != Some(js.state.as_str()) {
                    t.state = Some(js.state.clone());
                    changed = true;
                }
                continue;
            }
            // Ended, or no longer known. Its record may take a moment to show on the shared
            // filesystem; a job that never got one is recorded from its Slurm state.
            let since = *t.ended_at.get_or_insert(now);
            let grace = match seen.map(|s| s.state.as_str()) {
                Some("COMPLETED" | "FAILED") => RECORD_GRACE,
                _ => KILLED_GRACE,
            };
            let recorded = journal::done_path(&self.root, e).exists();
            if recorded || t.job_id.is_none() || now.duration_since(since) >= grace {
                ended.push((e.clone(), seen.cloned()));
            }
        }
        for (e, seen) in ended {
            if let Some(t) = self.tracked.remove(&e) {
                self.conclude(t, seen.as_ref(), None);
                changed = true;
            }
        }
        if self.cancel_by.is_some_and(|t| now > t) {
            self.abandon("scancel was sent; Slurm did not confirm the end in time");
        }
        changed
    }

    /// Cancels every job in flight.
    fn cancel(&mut self) {
        let ids: Vec<String> = self
            .tracked
            .values_mut()
            .filter_map(|t| {
                t.cancelled = true;
                t.job_id.clone()
            })
            .collect();
        if let Err(e) = self.queue.cancel(&ids) {
            self.sink.emit(RunEvent::Warning(&format!(
                "cannot cancel the Slurm jobs: {e}"
            )));
        }
        self.cancel_by = Some(Instant::now() + CANCEL_GRACE);
    }

    /// Records every job in flight as killed, now.
    fn abandon(&mut self, why: &str) {
        for (_, t) in std::mem::take(&mut self.tracked) {
            self.conclude(t, None, Some(why));
        }
    }

    /// Records how job `t` ended (`seen`: its last state; `killed`: it is recorded as killed
    /// without asking further) and reports it to the scheduler.
    fn conclude(&self, t: Tracked, seen: Option<&JobState>, killed: Option<&str>) {
        let root = &self.root;
        let e = t.launch.execution.clone();
        let f = match self.recorded(&t) {
            Some(f) => f,
            None => {
                let record = journal::read_done(root, &e);
                let state = match (seen, killed) {
                    (Some(s), _) => s.state.clone(),
                    (None, Some(_)) => t.state.clone().unwrap_or_else(|| "UNKNOWN".to_owned()),
                    (None, None) => "UNKNOWN".to_owned(),
                };
                let (node, node_start, node_end) = match &record {
                    Ok(Some(r)) => (
                        Some(r.node.clone()),
                        Some(r.start.clone()),
                        Some(r.end.clone()),
                    ),
                    _ => (None, None, None),
                };
                let done = match killed {
                    Some(why) if !matches!(&record, Ok(Some(_))) => {
                        let why = if t.cancelled {
                            format!("cancelled on interrupt; {why}")
                        } else {
                            why.to_owned()
                        };
                        Done::ended(Outcome::Killed, None, why)
                    }
                    _ => judge(root, &t, record, seen),
                };
                let job = SlurmJob {
                    job_id: t.job_id.clone().unwrap_or_else(|| "none".to_owned()),
                    state,
                    node,
                    node_start,
                    node_end,
                };
                launcher::finish(
                    root,
                    t.stage.unwrap_or(usize::MAX),
                    t.launch,
                    done,
                    &*self.clock,
                    Some(job),
                    t.since.elapsed(),
                )
            }
        };
        match t.stage {
            Some(_) => {
                let _ = self.events.send(Event::Finished(Box::new(f)));
            }
            None => {
                self.sink.emit(RunEvent::AdoptedGone {
                    stage: &f.launch.stage,
                });
                settle(root, &e, &*self.sink);
            }
        }
    }

    /// An adopted execution whose `ended` line an earlier controller wrote already: how it
    /// ended, from that line, without writing another (a success only if its outputs still
    /// hash as recorded).
    fn recorded(&self, t: &Tracked) -> Option<Finished> {
        if !t.adopted {
            return None;
        }
        let lines = crate::store::record::read(&self.root, &t.launch.stage).ok()?;
        let ended = lines.into_iter().find_map(|l| match l {
            Line::Ended(e) if e.execution == t.launch.execution => Some(e),
            _ => None,
        })?;
        let mut outcome = ended.outcome;
        let mut message = ended.byproducts.message.clone();
        let mut products = ended.products.clone();
        let mut stat = StatCache::default();
        if outcome == Outcome::Succeeded {
            let here = launcher::hash_products(&self.root, &t.launch.outs, StatCache::default());
            stat = here.stat;
            if here.products != ended.products {
                outcome = Outcome::Failed;
                message = Some(
                    "its outputs changed after it was recorded; the lock keeps them out".to_owned(),
                );
                products = BTreeMap::new();
            }
        }
        Some(Finished {
            stage: t.stage.unwrap_or(usize::MAX),
            launch: t.launch.clone(),
            outcome,
            exit_code: ended.exit_code,
            message,
            products,
            stat,
            elapsed: Duration::ZERO,
            slurm: ended.slurm.clone(),
        })
    }
}

/// How a job that Slurm ended (`seen`; `None`: Slurm no longer knows it) went, from the
/// record its node wrote — whose output hashes must be what the controller hashes now — or,
/// without one, from its Slurm state.
fn judge(
    root: &Path,
    t: &Tracked,
    record: Result<Option<JobRecord>, String>,
    seen: Option<&JobState>,
) -> Done {
    let e = &t.launch.execution;
    let done_rel = journal::rel(root, &journal::done_path(root, e));
    let out_rel = format!("{}/{e}.out", journal::OUT_DIR);
    match record {
        Err(why) => Done::failed(why),
        Ok(Some(r)) if r.execution != *e || r.stage != t.launch.stage || r.key != t.launch.key => {
            Done::failed(format!(
                "the job's record `{done_rel}` is of another execution (stage `{}`, key `{}`)",
                r.stage, r.key
            ))
        }
        Ok(Some(r)) if r.outcome == Outcome::Succeeded => {
            let here = launcher::hash_products(root, &t.launch.outs, StatCache::default());
            if here.outcome != Outcome::Succeeded {
                return Done {
                    outcome: Outcome::Failed,
                    exit_code: r.exit_code,
                    message: Some(format!(
                        "the job recorded success, but here {}",
                        here.message.unwrap_or_default()
                    )),
                    products: BTreeMap::new(),
                    stat: here.stat,
                };
            }
            for (name, out) in &here.products {
                let theirs = r.products.get(name);
                if theirs != Some(out) {
                    let said = theirs.map_or_else(|| "nothing".to_owned(), |o| o.blake3.clone());
                    return Done {
                        outcome: Outcome::Failed,
                        exit_code: r.exit_code,
                        message: Some(format!(
                            "output `{name}` (`{}`) hashes to {} here, but the job's record `{done_rel}` says {said}: the shared filesystem disagrees with the node, or something changed the output after the job",
                            out.path, out.blake3
                        )),
                        products: BTreeMap::new(),
                        stat: here.stat,
                    };
                }
            }
            Done {
                outcome: Outcome::Succeeded,
                exit_code: r.exit_code,
                message: r.message,
                products: here.products,
                stat: here.stat,
            }
        }
        Ok(Some(r)) => Done {
            outcome: r.outcome,
            exit_code: r.exit_code,
            message: r.message,
            products: BTreeMap::new(),
            stat: StatCache::default(),
        },
        Ok(None) => {
            let Some(js) = seen else {
                let why = if t.job_id.is_none() {
                    "its submission was interrupted before Slurm took the job"
                } else {
                    "Slurm no longer knows the job, and it left no record"
                };
                return Done::ended(Outcome::Killed, None, why.to_owned());
            };
            let (outcome, why) = match js.state.as_str() {
                "COMPLETED" => (
                    Outcome::Failed,
                    format!(
                        "the job ended without writing its record `{done_rel}` (see `{out_rel}`)"
                    ),
                ),
                "FAILED" => (
                    Outcome::Failed,
                    format!("the job failed before its command could run (see `{out_rel}`)"),
                ),
                "TIMEOUT" => (Outcome::Failed, "the job reached its time limit".to_owned()),
                "OUT_OF_MEMORY" => (Outcome::Failed, "the job ran out of memory".to_owned()),
                "DEADLINE" => (Outcome::Failed, "the job reached its deadline".to_owned()),
                "CANCELLED" if t.cancelled => {
                    (Outcome::Killed, "cancelled on interrupt".to_owned())
                }
                "CANCELLED" => (Outcome::Killed, "the job was cancelled".to_owned()),
                "PREEMPTED" => (Outcome::Killed, "the job was preempted".to_owned()),
                "NODE_FAIL" => (Outcome::Killed, "the job's node failed".to_owned()),
                "BOOT_FAIL" => (Outcome::Killed, "the job's node failed to boot".to_owned()),
                other => (Outcome::Failed, format!("the job ended in state {other}")),
            };
            let code = match (js.state.as_str(), js.exit) {
                ("FAILED", Exit::Code(c)) => Some(c),
                _ => None,
            };
            Done::ended(outcome, code, why)
        }
    }
}
