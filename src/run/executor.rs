//! The executor: decides what is stale, runs it, and records everything.
//!
//! Only this module and its launchers ([`crate::run::launcher`], [`crate::run::slurm`]) spawn processes
//! (stage commands through `sh -c`, Slurm's commands, and `git` and the declared tools'
//! `--version` once per run for provenance). Planning, keys, rule checks and recording are one
//! code path whatever the executor; only launching and waiting differ (`run --executor local`:
//! threads here; `--executor slurm`: batch jobs for run stages). The scheduler
//! ([`crate::run::scheduler`]) hands out the target stages in dependency order; for each, the
//! executor computes the stage key ([`crate::run::keys`]) and compares it, and the outputs on
//! disk, with `dossier.lock`. A stale stage runs with its declared outputs cleared (after
//! stashing whatever was there in the cache, so nothing is lost); on success its outputs are
//! hashed (blake3 and sha256 in one read), cached, and journalled into the lock. Every
//! execution gets a `started` and an `ended` record, failures included. What happens is
//! emitted as events ([`crate::run::events`]) for the reporter ([`crate::run::reporter`]).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use crate::base::clock::{Clock, rfc3339};
use crate::ledger::chain::Ledger;
use crate::ledger::rules::Statuses;
use crate::project::campaign::{Campaign, Producers, Stage, StageKind};
use crate::project::manifest::RootConfig;
use crate::project::selector::{Selector, StageIndex};
use crate::project::template::split_path;
use crate::run::events::{RunEvent, Sink};
use crate::run::keys::{Inputs, Keys, env_values};
use crate::run::launcher::{Event, Launch, Launcher, Local, Work, log_path};
use crate::run::reporter::Reporter;
use crate::run::scheduler::{CLUSTER, Next, Policy, Scheduler};
use crate::run::slurm::Slurm;
use crate::store::cache;
use crate::store::hashing::{self, HashError};
use crate::store::lockfile::Lock;
use crate::store::record::{self, Git, Line, Outcome, Started};
use crate::store::stat_cache::StatCache;

pub const STAT_CACHE: &str = ".dossier/stat-cache.msgpack";
const RUN_LOCK: &str = ".dossier/run.lock";

// Their homes are `keys` and `scheduler`; the verifier and the command line name them here.
use crate::run::keys::{Reason, command, prereg_digest};
use crate::run::scheduler::Summary;

/// Everything a run, `status` or `checkout` works on.
pub struct Executor<'a> {
    pub root: &'a Path,
    pub campaign: &'a Campaign,
    pub config: &'a RootConfig,
    pub clock: Arc<dyn Clock>,
    lock: Lock,
    /// Identity of `dossier.lock` when it was read.
    lock_identity: Option<(u64, u64, std::time::SystemTime)>,
    stat: StatCache,
    producers: Producers,
    pub ledger: Ledger,
    /// `--strict`: a table with a placeholder fails.
    pub strict: bool,
    /// Effective statuses, from the campaign and the ledger.
    pub statuses: Statuses,
    /// The plan digest, when a whole-campaign verdict "up to date" may be snapshotted
    /// ([`crate::store::fresh`]).
    pub snapshot_plan: Option<String>,
}

/// What an executor reads before it can judge anything — the lock and the stat cache — loaded
/// on a thread of its own while the manifests are read.
pub struct State {
    identity: Option<(u64, u64, std::time::SystemTime)>,
    lock: Result<Lock, crate::store::lockfile::LockError>,
    stat: StatCache,
    ledger: Result<Ledger, crate::ledger::chain::LedgerError>,
}

impl State {
    pub fn load(root: &Path) -> State {
        std::thread::scope(|s| {
            let stat = s.spawn(|| StatCache::load(&root.join(STAT_CACHE)));
            let identity = lock_identity(root);
            let lock = Lock::load(root);
            State {
                identity,
                lock,
                stat: stat.join().unwrap_or_default(),
                ledger: Ledger::load(root),
            }
        })
    }
}

/// Options of `dossier run`.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub selectors: Vec<String>,
    pub jobs: usize,
    pub dry_run: bool,
    pub keep_going: bool,
    pub no_wait: bool,
    pub quiet: bool,
    /// Fail a table with a placeholder.
    pub strict: bool,
    /// Where run stages execute.
    pub executor: ExecutorKind,
}

/// A problem that stops a command before or outside any stage.
#[derive(Debug)]
pub struct Problem(pub String);

impl<'a> Executor<'a> {
    pub fn new(
        root: &'a Path,
        campaign: &'a Campaign,
        config: &'a RootConfig,
        clock: Arc<dyn Clock>,
        state: State,
    ) -> Result<Self, Problem> {
        let producers = campaign.producers();
        let lock = state.lock.map_err(|e| Problem(e.to_string()))?;
        let ledger = state.ledger.map_err(|e| Problem(e.to_string()))?;
        let statuses = crate::ledger::rules::effective(campaign, &ledger);
        Ok(Executor {
            root,
            campaign,
            config,
            clock,
            lock,
            lock_identity: state.identity,
            stat: state.stat,
            producers,
            ledger,
            strict: false,
            statuses,
            snapshot_plan: None,
        })
    }

    /// Reads the lock again if it changed since it was read (another run finished meanwhile).
    fn reload_lock(&mut self) -> Result<(), Problem> {
        let now = lock_identity(self.root);
        if now.is_none()
            || now != self.lock_identity
            || self.root.join(crate::store::lockfile::JOURNAL).exists()
        {
            self.lock = Lock::load(self.root).map_err(|e| Problem(e.to_string()))?;
            self.lock_identity = now;
        }
        Ok(())
    }

    /// The stage numbers `selectors` name (every stage when empty), plus everything upstream.
    pub fn targets(&self, selectors: &[String]) -> Result<Vec<usize>, Problem> {
        let stages = &self.campaign.stages;
        let mut chosen = BTreeSet::new();
        if selectors.is_empty() {
            chosen.extend(0..stages.len());
        } else {
            let mut index = StageIndex::default();
            for s in stages {
                index.push(&s.decl, s.vars.clone());
            }
            for text in selectors {
                let sel = Selector::parse(text).map_err(Problem)?;
                match index.select(&sel) {
                    Ok(hits) => chosen.extend(hits),
                    Err(no) => {
                        let mut msg = format!("selector `{text}` matches no stage");
                        if let Some(h) = no.hint {
                            let _ = write!(msg, "\n  = hint: {h}");
                        }
                        return Err(Problem(msg));
                    }
                }
            }
        }
        // Everything upstream of a target is a target too.
        let inputs = self.campaign.inputs_of();
        let mut stack: Vec<usize> = chosen.iter().copied().collect();
        while let Some(i) = stack.pop() {
            for &j in &inputs[i] {
                if chosen.insert(j) {
                    stack.push(j);
                }
            }
        }
        Ok(self
            .campaign
            .order
            .iter()
            .copied()
            .filter(|i| chosen.contains(i))
            .collect())
    }

    /// What stage keys and staleness are judged from, lent from this executor.
    pub fn keys(&mut self) -> Keys<'_> {
        Keys {
            root: self.root,
            campaign: self.campaign,
            config: self.config,
            ledger: &self.ledger,
            statuses: &self.statuses,
            lock: &self.lock,
            stat: &mut self.stat,
        }
    }

    /// The ledger digest of the frozen preregistration of a confirmatory run.
    fn prereg_digest(&self, stage: &Stage) -> Option<String> {
        prereg_digest(stage, &self.ledger)
    }

    /// Starts witnessing what a whole-campaign verdict rests on, if it may be snapshotted.
    fn begin_verdict(&mut self, selectors: &[String]) -> bool {
        let on = selectors.is_empty() && self.snapshot_plan.is_some();
        if on {
            self.stat.witness();
        }
        on
    }

    /// Snapshots the verdict "every run is up to date" (`fresh`: it was).
    fn end_verdict(&mut self, on: bool, fresh: bool, counts: crate::store::fresh::UpToDate) {
        let witnessed = self.stat.take_witnessed();
        let Some(plan) = self.snapshot_plan.as_deref().filter(|_| on && fresh) else {
            return;
        };
        let env = self
            .config
            .env
            .iter()
            .map(|v| (v.value.clone(), std::env::var(&v.value).ok()))
            .collect();
        crate::store::fresh::store(
            self.root,
            &crate::store::fresh::Verdict {
                plan,
                env,
                consulted: &self.campaign.consulted,
                counts,
                witnessed,
            },
        );
    }

    /// Staleness of every target stage this build computes, in order, propagating staleness
    /// downstream.
    pub fn status(&mut self, selectors: &[String]) -> Result<Vec<(usize, Vec<Reason>)>, Problem> {
        let targets = self.targets(selectors)?;
        let verdict = self.begin_verdict(selectors);
        let env = env_values(self.config);
        let mut stale: BTreeSet<usize> = BTreeSet::new();
        let mut out = Vec::new();
        let inputs_of = self.campaign.inputs_of();
        for i in targets {
            let stage = &self.campaign.stages[i];
            let upstream: Vec<Reason> = inputs_of[i]
                .iter()
                .filter(|j| stale.contains(j))
                .map(|&j| Reason::UpstreamStale {
                    stage: self.campaign.stages[j].id.clone(),
                })
                .collect();
            let reasons = if !upstream.is_empty() {
                upstream
            } else {
                match self.keys().inputs(stage, &env) {
                    Ok(inputs) => self.keys().reasons(stage, &inputs),
                    Err((dep, HashError::Missing)) if self.producers.of(&dep).is_some() => {
                        vec![Reason::DependencyAdded { path: dep }]
                    }
                    Err((dep, HashError::Missing)) => {
                        return Err(Problem(format!(
                            "dependency `{dep}` of `{}` does not exist, and no stage produces it",
                            stage.id
                        )));
                    }
                    Err((dep, e)) => {
                        return Err(Problem(format!(
                            "dependency `{dep}` of `{}`: {e}",
                            stage.id
                        )));
                    }
                }
            };
            if !reasons.is_empty() {
                stale.insert(i);
            }
            out.push((i, reasons));
        }
        let counts = crate::store::fresh::UpToDate {
            runs: out.len(),
            notes: Vec::new(),
        };
        self.end_verdict(verdict, stale.is_empty(), counts);
        let _ = self.stat.save(&self.root.join(STAT_CACHE));
        Ok(out)
    }

    /// `dossier checkout`: restores recorded outputs from the cache. Whatever it overwrites is
    /// stashed in the cache first (`stash`), and `say` gets a warning naming its blake3.
    /// Returns the problems (modified outputs not overwritten, objects missing from the cache,
    /// what cannot be stashed and so was not overwritten).
    pub fn checkout(
        &mut self,
        selectors: &[String],
        force: bool,
        say: &mut dyn FnMut(String),
    ) -> Result<Vec<String>, Problem> {
        let targets = if selectors.is_empty() {
            (0..self.campaign.stages.len()).collect()
        } else {
            self.targets(selectors)?
        };
        let mut problems = Vec::new();
        for i in targets {
            let stage = &self.campaign.stages[i];
            let Some(entry) = self.lock.stages.get(&stage.id).cloned() else {
                continue;
            };
            for (name, out) in &entry.outs {
                let path = self.root.join(&out.path);
                let seen = match hashing::hash_path(&path, false, &mut self.stat) {
                    Ok(d) if d.blake3 == out.blake3 => continue,
                    Ok(_) if !force => {
                        problems.push(format!(
                            "output `{name}` of `{}` (`{}`) was modified; not overwritten (use `--force`)",
                            stage.id, out.path
                        ));
                        continue;
                    }
                    seen => seen,
                };
                if !cache::has(self.root, out) {
                    problems.push(format!(
                        "output `{}` of `{}` is not in the cache",
                        out.path, stage.id
                    ));
                    continue;
                }
                match stash(self.root, &path, seen, &mut self.stat) {
                    Ok(None) => {}
                    Ok(Some(stashed)) => say(stashed.warning(self.root, &out.path, &stage.id)),
                    Err(why) => {
                        problems.push(format!(
                            "output `{name}` of `{}` (`{}`) cannot be stashed in the cache, so it was not overwritten: {why}",
                            stage.id, out.path
                        ));
                        continue;
                    }
                }
                cache::restore(self.root, out, &path)
                    .map_err(|e| Problem(format!("cannot restore `{}`: {e}", out.path)))?;
                say(format!("restored `{}` ({})", out.path, stage.id));
            }
        }
        let _ = self.stat.save(&self.root.join(STAT_CACHE));
        Ok(problems)
    }
}

/// What `checkout` stashed in the cache before overwriting it.
enum Stashed {
    /// A file or a directory, stored as the run's stash stores outputs: the object is named by
    /// its blake3 (a directory's object is its listing, each file stored on its own).
    Content { blake3: String, dir: bool },
    /// A symbolic link, replaced and never followed: the object is its target text.
    Link { blake3: String, target: String },
}

impl Stashed {
    /// The warning line naming the overwritten output and where its old content went.
    fn warning(&self, root: &Path, path: &str, stage: &str) -> String {
        let object = |blake3: &str| {
            let full = cache::object_path(root, blake3);
            full.strip_prefix(root)
                .unwrap_or(&full)
                .display()
                .to_string()
        };
        match self {
            Stashed::Content { blake3, dir } => format!(
                "warning: stashed what was at `{path}` ({stage}) in the cache before overwriting it: blake3 {blake3} (`{}`{})",
                object(blake3),
                if *dir { ", a directory's listing" } else { "" }
            ),
            Stashed::Link { blake3, target } => format!(
                "warning: stashed the symbolic link `{path}` ({stage}) → `{target}` in the cache before replacing it: its target text has blake3 {blake3} (`{}`)",
                object(blake3)
            ),
        }
    }
}

/// Stashes what is at `path` in the cache before `checkout` overwrites it; `seen` is what
/// hashing it found. Nothing is there: `None`. A file or directory is stored as its content; a
/// symbolic link as its target text (what `ln -s` needs to put it back). `Err` says why it
/// cannot be stashed (a special file, a directory holding a link, a read error): then it must
/// not be overwritten.
fn stash(
    root: &Path,
    path: &Path,
    seen: Result<hashing::Digest, HashError>,
    stat: &mut StatCache,
) -> Result<Option<Stashed>, String> {
    use std::os::unix::ffi::OsStrExt as _;
    match seen {
        Err(HashError::Missing) => Ok(None),
        Ok(digest) => {
            let dir = std::fs::symlink_metadata(path).is_ok_and(|m| m.is_dir());
            cache::store(root, path, dir, &digest, stat).map_err(|e| e.to_string())?;
            Ok(Some(Stashed::Content {
                blake3: digest.blake3,
                dir,
            }))
        }
        Err(HashError::Symlink(link)) if link == path => {
            let target = std::fs::read_link(path)
                .map_err(|e| format!("cannot read the symbolic link: {e}"))?;
            let bytes = target.as_os_str().as_bytes();
            let blake3 = blake3::hash(bytes).to_hex().to_string();
            cache::store_bytes(root, bytes, &blake3).map_err(|e| e.to_string())?;
            Ok(Some(Stashed::Link {
                blake3,
                target: target.display().to_string(),
            }))
        }
        Err(e) => Err(e.to_string()),
    }
}

/// Inode, size and mtime of `dossier.lock`: it is only ever replaced by a rename, so a new
/// lock is a new inode.
fn lock_identity(root: &Path) -> Option<(u64, u64, std::time::SystemTime)> {
    use std::os::unix::fs::MetadataExt;
    let meta = std::fs::metadata(root.join(crate::store::lockfile::LOCK_FILE)).ok()?;
    Some((meta.ino(), meta.len(), meta.modified().ok()?))
}

/// The project lock: one `dossier run` at a time per project.
pub struct RunLock {
    _file: std::fs::File,
}

impl RunLock {
    /// The project lock if nobody holds it (without waiting, without a message).
    pub fn try_acquire(root: &Path) -> Option<RunLock> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(root.join(RUN_LOCK))
            .ok()?;
        file.try_lock().ok()?;
        Some(RunLock { _file: file })
    }

    /// Whether a `dossier run` holds the project lock now (nothing is created to ask).
    pub fn held(root: &Path) -> bool {
        let Ok(file) = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(root.join(RUN_LOCK))
        else {
            return false;
        };
        matches!(file.try_lock(), Err(std::fs::TryLockError::WouldBlock))
    }

    pub fn acquire(
        root: &Path,
        no_wait: bool,
        say: &mut dyn FnMut(String),
    ) -> Result<RunLock, Problem> {
        let path = root.join(RUN_LOCK);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .map_err(|e| Problem(format!("cannot create `{}`: {e}", dir.display())))?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| Problem(format!("cannot open `{}`: {e}", path.display())))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                let holder = holder.trim();
                let who = if holder.is_empty() {
                    String::new()
                } else {
                    format!(" (pid {holder})")
                };
                if no_wait {
                    return Err(Problem(format!(
                        "another `dossier run`{who} holds the project lock"
                    )));
                }
                say(format!("waiting for another `dossier run`{who} to finish"));
                file.lock()
                    .map_err(|e| Problem(format!("cannot lock `{}`: {e}", path.display())))?;
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(Problem(format!("cannot lock `{}`: {e}", path.display())));
            }
        }
        let _ = file.set_len(0);
        let _ = (&file).write_all(std::process::id().to_string().as_bytes());
        Ok(RunLock { _file: file })
    }
}

/// Provenance asked once per run.
struct RunFacts {
    host: String,
    git: Option<Git>,
    tools: BTreeMap<String, String>,
}

fn run_facts(root: &Path, config: &RootConfig) -> RunFacts {
    let git = crate::ledger::git::Git::head(&crate::ledger::git::SystemGit::new(root));
    let tools = config
        .tools
        .iter()
        .map(|t| {
            let version = crate::base::process::command(&t.value)
                .arg("--version")
                .stderr(Stdio::null())
                .output()
                .ok()
                .filter(|o| o.status.success())
                .and_then(|o| {
                    String::from_utf8_lossy(&o.stdout)
                        .lines()
                        .next()
                        .map(str::to_owned)
                })
                .unwrap_or_else(|| "unavailable".to_owned());
            (t.value.clone(), version)
        })
        .collect();
    RunFacts {
        host: gethostname::gethostname().to_string_lossy().into_owned(),
        git,
        tools,
    }
}

/// Where run stages execute.
#[derive(Clone, Debug, Default)]
pub enum ExecutorKind {
    /// Threads of this process, `-j` at a time.
    #[default]
    Local,
    /// Batch jobs of a Slurm cluster ([`crate::run::slurm`]).
    Slurm(crate::run::slurm::SlurmOptions),
}

/// Where a run's stages go, and how their ends come back.
struct Launchers {
    /// Every stage, or with `--executor slurm` audits and tables.
    here: Local,
    /// Run stages with `--executor slurm`.
    cluster: Option<Slurm>,
    tx: mpsc::Sender<Event>,
    rx: mpsc::Receiver<Event>,
    /// Ctrl-C or SIGTERM was caught (only with `--executor slurm`).
    interrupted: Arc<AtomicBool>,
}

impl Executor<'_> {
    /// `dossier run`.
    pub fn run(&mut self, opts: &RunOptions) -> Result<Summary, Problem> {
        self.strict = opts.strict;
        let targets = self.targets(&opts.selectors)?;
        // R1 and R3 refuse before anything starts; a table's refused cells (R4) render as
        // refused and fail that table alone.
        let refused = crate::ledger::rules::preflight(self.campaign, &self.ledger, &targets);
        if !refused.is_empty() {
            return Err(Problem(format!(
                "{}\nerror: nothing was run",
                refused.join("\nerror: ")
            )));
        }
        let reporter = Arc::new(Reporter::new(targets.len(), opts.quiet));
        if opts.dry_run {
            return self.dry_run(&opts.selectors, &*reporter);
        }
        let _lock = RunLock::acquire(self.root, opts.no_wait, &mut |m| {
            reporter.emit(RunEvent::Waiting(&m))
        })?;
        let verdict = self.begin_verdict(&opts.selectors);
        // Re-read the lock under the project lock (another run may just have finished), and
        // fold in the journal of a run that was killed.
        self.reload_lock()?;
        self.lock
            .compact(self.root)
            .map_err(|e| Problem(format!("cannot write `dossier.lock`: {e}")))?;
        let mut launchers = self.launchers(opts, &reporter)?;
        let policy = Policy {
            capacity: [
                opts.jobs.max(1),
                match &opts.executor {
                    ExecutorKind::Slurm(o) => o.max_jobs.max(1),
                    ExecutorKind::Local => 0,
                },
            ],
            to_cluster: launchers.cluster.is_some(),
            keep_going: opts.keep_going,
            strict: opts.strict,
        };
        let mut sched = Scheduler::new(self.campaign, &targets, policy, &*reporter);
        self.adopt(&mut launchers, &mut sched);
        self.drive(&mut sched, &mut launchers, &*reporter)?;
        if let Some(c) = launchers.cluster.as_mut() {
            c.close();
        }
        reporter.emit(RunEvent::Ended);
        self.lock
            .compact(self.root)
            .map_err(|e| Problem(format!("cannot write `dossier.lock`: {e}")))?;
        // What this run recorded is bound into the chain (nothing, when nothing executed).
        self.checkpoint(&*reporter);
        let summary = sched.summary();
        // A run that recorded adopted jobs changed the lock without judging their outputs
        // through the stat cache: its verdict is not snapshotted.
        let fresh = summary.up_to_date == targets.len() && summary.adopted == 0;
        let counts = crate::store::fresh::UpToDate {
            runs: targets.len(),
            notes: summary.notes.clone(),
        };
        self.end_verdict(verdict, fresh, counts);
        let _ = self.stat.save(&self.root.join(STAT_CACHE));
        Ok(summary)
    }

    /// Appends a checkpoint of the records and the lock to the ledger, re-read under the
    /// project lock (a failure is a warning: the records themselves are already written).
    fn checkpoint(&mut self, sink: &dyn Sink) {
        let git = crate::ledger::git::SystemGit::new(self.root);
        let result = Ledger::load(self.root).and_then(|mut ledger| {
            let e = crate::ledger::checkpoint::append_if_changed(
                self.root,
                &mut ledger,
                self.clock.as_ref(),
                &git,
            );
            self.ledger = ledger;
            e
        });
        if let Err(e) = result {
            sink.emit(RunEvent::Warning(&format!(
                "the records of this run are not bound into `dossier.ledger` by a checkpoint: {e}"
            )));
        }
    }

    /// `run --dry-run`: what would run, and why; nothing is executed.
    fn dry_run(&mut self, selectors: &[String], sink: &dyn Sink) -> Result<Summary, Problem> {
        let campaign = self.campaign;
        let mut summary = Summary::default();
        for (i, reasons) in self.status(selectors)? {
            if !reasons.is_empty() {
                sink.emit(RunEvent::WouldRun {
                    stage: &campaign.stages[i].id,
                    reasons: &reasons,
                });
                summary.ran += 1;
            } else {
                summary.up_to_date += 1;
            }
        }
        Ok(summary)
    }

    /// The launchers of a run: run stages go to the cluster or stay here; audits and tables
    /// always run here. A local run refuses to start while jobs of an earlier Slurm run are
    /// open.
    fn launchers(&self, opts: &RunOptions, reporter: &Arc<Reporter>) -> Result<Launchers, Problem> {
        let (tx, rx) = mpsc::channel::<Event>();
        let interrupted = Arc::new(AtomicBool::new(false));
        let here = Local::new(
            self.root,
            Arc::clone(&self.clock),
            reporter.hides_command_output(),
        );
        let cluster = match &opts.executor {
            ExecutorKind::Local => {
                let open = crate::run::slurm::open_jobs(self.root);
                if open > 0 {
                    return Err(Problem(format!(
                        "{open} Slurm job{} of an earlier `dossier run --executor slurm` {} not recorded yet (`{}`)\n  = hint: run `dossier run --executor slurm` to adopt and record {}",
                        if open == 1 { "" } else { "s" },
                        if open == 1 { "is" } else { "are" },
                        crate::run::slurm::JOURNAL,
                        if open == 1 { "it" } else { "them" },
                    )));
                }
                None
            }
            ExecutorKind::Slurm(o) => {
                let sink: Arc<dyn Sink> = reporter.clone();
                let slurm = Slurm::connect(
                    self.root,
                    &self.config.project.value,
                    o,
                    Arc::clone(&self.clock),
                    tx.clone(),
                    sink,
                )
                .map_err(Problem)?;
                // Ctrl-C and SIGTERM cancel the jobs in flight instead of orphaning them.
                let (tx, flag) = (tx.clone(), Arc::clone(&interrupted));
                if let Err(e) = ctrlc::set_handler(move || {
                    flag.store(true, Ordering::SeqCst);
                    let _ = tx.send(Event::Interrupted);
                }) {
                    reporter.emit(RunEvent::Warning(&format!(
                        "cannot catch Ctrl-C ({e}); an interrupt will not cancel the Slurm jobs"
                    )));
                }
                Some(slurm)
            }
        };
        Ok(Launchers {
            here,
            cluster,
            tx,
            rx,
            interrupted,
        })
    }

    /// Jobs a killed controller left in flight: waited for like the ones this run submits.
    fn adopt(&self, launchers: &mut Launchers, sched: &mut Scheduler<'_>) {
        let Some(c) = launchers.cluster.as_mut() else {
            return;
        };
        let index: HashMap<&str, usize> = self
            .campaign
            .stages
            .iter()
            .enumerate()
            .map(|(i, s)| (s.id.as_str(), i))
            .collect();
        let jobs = c.adopt(&|id| index.get(id).copied());
        if !jobs.is_empty() {
            crate::store::fresh::clear(self.root);
        }
        for (s, launch) in jobs {
            sched.adopt(s, launch.key);
        }
    }

    /// Starts the stages the scheduler hands out and records how each ended, until nothing
    /// is in flight and nothing more may start.
    fn drive(
        &mut self,
        sched: &mut Scheduler<'_>,
        launchers: &mut Launchers,
        sink: &dyn Sink,
    ) -> Result<(), Problem> {
        let campaign = self.campaign;
        let env = env_values(self.config);
        let mut facts: Option<Arc<RunFacts>> = None;
        loop {
            while let Some(next) = sched.next(&launchers.interrupted) {
                let (s, pool) = match next {
                    Next::Start { stage, pool } => (stage, pool),
                    Next::Adopted(s) => {
                        // Its adopted job is still in flight: wait for it, and judge the stage
                        // again afterwards if what it reads changed since the job started.
                        let current = self.keys().inputs(&campaign.stages[s], &env);
                        sched.reached(s, current.ok().as_ref().map(|i| i.key.as_str()));
                        continue;
                    }
                };
                let launcher: &mut dyn Launcher = match launchers.cluster.as_mut() {
                    Some(c) if pool == CLUSTER => c,
                    _ => &mut launchers.here,
                };
                match self.start(s, &env, &mut facts, launcher, &launchers.tx, sink) {
                    Ok(false) => {
                        let stage = &campaign.stages[s];
                        let note = if stage.kind().is_rendered() {
                            crate::render::table::placeholder_note(self.root, stage, self.strict)
                        } else {
                            None
                        };
                        sched.up_to_date(s, note);
                    }
                    Ok(true) => sched.launched(s, pool),
                    // Nothing was executed (no record was written): the stage cannot start.
                    Err(why) => sched.cannot_start(s, &why),
                }
            }
            if launchers.interrupted.load(Ordering::SeqCst) && sched.interrupt() {
                // Stop launching; what is in flight is cancelled and still reported, as killed.
                if let Some(c) = launchers.cluster.as_mut() {
                    c.cancel();
                }
            }
            if sched.over() {
                return Ok(());
            }
            let mut f = match launchers.rx.recv() {
                Ok(Event::Finished(f)) => f,
                Ok(Event::Interrupted) => {
                    if sched.cancelled()
                        && let Some(c) = launchers.cluster.as_mut()
                    {
                        sink.emit(RunEvent::InterruptedAgain);
                        c.abandon();
                    }
                    continue;
                }
                Err(_) => return Ok(()),
            };
            if f.outcome == Outcome::Succeeded {
                let entry = f.launch.lock_entry(f.products.clone());
                self.lock
                    .record(self.root, &campaign.stages[f.stage].id, entry)
                    .map_err(|e| Problem(format!("cannot write the lock journal: {e}")))?;
            }
            if let Some(c) = launchers.cluster.as_mut()
                && sched.pool(f.stage) == CLUSTER
            {
                c.settled(&f);
            }
            self.stat.merge(std::mem::take(&mut f.stat));
            sched.finished(&f);
        }
    }

    /// Starts stage `s` through `launcher` if it is stale: `Ok(false)` when it is up to date,
    /// `Ok(true)` once it is launched, `Err(why)` when it cannot start (nothing was executed).
    fn start(
        &mut self,
        s: usize,
        env: &BTreeMap<String, String>,
        facts: &mut Option<Arc<RunFacts>>,
        launcher: &mut dyn Launcher,
        tx: &mpsc::Sender<Event>,
        sink: &dyn Sink,
    ) -> Result<bool, String> {
        let stage = &self.campaign.stages[s];
        let inputs = self
            .keys()
            .inputs(stage, env)
            .map_err(|(dep, e)| format!("dependency `{dep}` {e}"))?;
        let reasons = self.keys().reasons(stage, &inputs);
        if reasons.is_empty() {
            return Ok(false);
        }
        self.write_split_lists(stage)
            .map_err(|e| format!("cannot write its split lists: {e}"))?;
        sink.emit(RunEvent::Stale {
            stage: &stage.id,
            reasons: &reasons,
        });
        // git and the tools are asked once, and only when something runs.
        if facts.is_none() {
            crate::store::fresh::clear(self.root);
        }
        let facts =
            Arc::clone(facts.get_or_insert_with(|| Arc::new(run_facts(self.root, self.config))));
        let work = self.work(s);
        let launch = self.prepare(s, inputs, &facts, env).map_err(|p| p.0)?;
        launcher.launch(s, &self.campaign.stages[s], launch, work, tx);
        Ok(true)
    }

    fn write_split_lists(&self, stage: &Stage) -> std::io::Result<()> {
        for name in &stage.splits {
            let Some(split) = self.campaign.splits.get(name) else {
                continue;
            };
            let path = self.root.join(split_path(name));
            let text = split.listing();
            if std::fs::read(&path).ok().as_deref() != Some(text.as_bytes()) {
                crate::base::atomic::write(&path, text.as_bytes())?;
            }
        }
        Ok(())
    }

    /// What stage `s` executes.
    fn work(&self, s: usize) -> Work {
        let stage = &self.campaign.stages[s];
        match stage.kind() {
            StageKind::Run => Work::Shell(command(stage)),
            StageKind::Audit => {
                let job =
                    crate::audit::job::Job::new(self.campaign, stage, self.statuses.stages[s]);
                Work::Internal(Box::new(move |root: &Path| {
                    job.run(root)
                        .map(|()| Vec::new())
                        .map_err(|e| e.to_string())
                }))
            }
            StageKind::Table | StageKind::Figure => {
                let job = crate::render::table::Job::new(
                    self.root,
                    self.campaign,
                    stage,
                    &self.statuses,
                    &self.ledger,
                    &self.config.markers,
                    self.strict,
                );
                Work::Internal(Box::new(move |root: &Path| {
                    job.run(root).map_err(|e| e.to_string())
                }))
            }
        }
    }

    /// Begins an execution of stage `s`: stashes its previous outputs in the cache and clears
    /// them, and writes its `started` record line (on the controller's clock).
    fn prepare(
        &mut self,
        s: usize,
        inputs: Inputs,
        facts: &RunFacts,
        env: &BTreeMap<String, String>,
    ) -> Result<Launch, Problem> {
        let stage = &self.campaign.stages[s];
        let root = self.root;
        let cmd = command(stage);
        let start = self.clock.now();
        let execution = blake3::hash(
            format!(
                "{}\0{}\0{}\0{:?}",
                stage.id,
                inputs.key,
                std::process::id(),
                start
            )
            .as_bytes(),
        )
        .to_hex()[..16]
            .to_owned();
        let started = Started {
            version: record::FORMAT_VERSION,
            execution: execution.clone(),
            stage: stage.id.clone(),
            key: inputs.key.clone(),
            command: cmd.clone(),
            start: rfc3339(start),
            host: facts.host.clone(),
        };
        // Outputs of the previous execution are stashed in the cache, then cleared, so the
        // command starts from nothing and a stale file is never taken for a product.
        for (name, path) in &stage.outs {
            let full = root.join(path);
            let Ok(meta) = std::fs::symlink_metadata(&full) else {
                if let Some(parent) = full.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| {
                        Problem(format!("cannot create `{}`: {e}", parent.display()))
                    })?;
                }
                continue;
            };
            if !meta.is_file() && !meta.is_dir() {
                // A symbolic link (or stranger) left by a refused execution holds no content
                // of its own: remove the link, never what it points to.
                std::fs::remove_file(&full)
                    .map_err(|e| Problem(format!("cannot clear output `{path}`: {e}")))?;
                continue;
            }
            let is_dir = full.is_dir();
            match hashing::hash_path(&full, false, &mut self.stat) {
                Ok(d) => {
                    cache::store(root, &full, is_dir, &d, &mut self.stat).map_err(|e| {
                        Problem(format!(
                            "cannot stash output `{name}` (`{path}`) in the cache: {e}"
                        ))
                    })?;
                }
                Err(e) => return Err(Problem(format!("output `{name}` of `{}`: {e}", stage.id))),
            }
            let removed = if is_dir {
                std::fs::remove_dir_all(&full)
            } else {
                std::fs::remove_file(&full)
            };
            removed.map_err(|e| Problem(format!("cannot clear output `{path}`: {e}")))?;
        }
        close_dangling(root, &stage.id, self.clock.as_ref())?;
        record::append(root, &stage.id, &Line::Started(started)).map_err(|e| {
            Problem(format!(
                "cannot write the execution record of `{}`: {e}",
                stage.id
            ))
        })?;
        Ok(Launch {
            stage: stage.id.clone(),
            execution,
            key: inputs.key,
            command: cmd,
            start: rfc3339(start),
            host: facts.host.clone(),
            git: facts.git.clone(),
            tools: facts.tools.clone(),
            status: self.statuses.stages[s],
            prereg: stage.prereg.clone(),
            prereg_digest: self.prereg_digest(stage),
            params: inputs.params,
            deps: inputs.deps,
            splits: inputs.splits,
            env: env.clone(),
            outs: stage.outs.clone(),
        })
    }

    /// The key stage `s` has now (what `dossier exec` checks against the key it was sent).
    pub fn key_of(&mut self, s: usize) -> Result<String, String> {
        self.keys().key_of(s)
    }
}

/// Records as killed the newest execution of `stage` if it never ended: the `dossier run`
/// that started it died (a local run catches no interrupt) and nothing can be running it now,
/// since this run holds the project lock and nothing of an earlier Slurm run is open. The
/// record then discloses it (R7) instead of hiding how it ended.
fn close_dangling(root: &Path, stage: &str, clock: &dyn Clock) -> Result<(), Problem> {
    let lines = record::read(root, stage).unwrap_or_default();
    let Some(last) = crate::ledger::rules::executions_of(lines.clone()).pop() else {
        return Ok(());
    };
    if last.end.is_some() {
        return Ok(());
    }
    let Some(started) = lines.into_iter().rev().find_map(|l| match l {
        Line::Started(s) if s.execution == last.execution => Some(s),
        _ => None,
    }) else {
        return Ok(());
    };
    let ended = record::Ended {
        version: record::FORMAT_VERSION,
        execution: started.execution,
        stage: started.stage,
        key: started.key,
        command: started.command,
        start: started.start,
        end: rfc3339(clock.now()),
        outcome: Outcome::Killed,
        exit_code: None,
        host: started.host,
        dossier_version: env!("CARGO_PKG_VERSION").to_owned(),
        git: None,
        status: None,
        prereg: None,
        prereg_digest: None,
        materials: BTreeMap::new(),
        products: BTreeMap::new(),
        byproducts: record::Byproducts {
            log: log_path(stage),
            message: Some(
                "the `dossier run` that started it ended without recording its end; recorded by the next run"
                    .to_owned(),
            ),
        },
        env: BTreeMap::new(),
        tools: BTreeMap::new(),
        slurm: None,
    };
    record::append(root, stage, &Line::Ended(Box::new(ended))).map_err(|e| {
        Problem(format!(
            "cannot write the execution record of `{stage}`: {e}"
        ))
    })
}

/// An executor lends what keys are judged from (`dossier exec` takes either).
impl<'k> From<&'k mut Executor<'_>> for Keys<'k> {
    fn from(ex: &'k mut Executor<'_>) -> Keys<'k> {
        ex.keys()
    }
}
