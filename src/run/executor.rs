//! The executor: decides what is stale, runs it, and records everything.
//!
//! Only this module and its launchers ([`crate::run::launcher`], [`crate::run::slurm`]) spawn processes
//! (stage commands through `sh -c`, Slurm's commands, and `git` and the declared tools'
//! `--version` once per run for provenance). Planning, keys, rule checks and recording are one
//! code path whatever the executor; only launching and waiting differ (`run --executor local`:
//! threads here; `--executor slurm`: batch jobs for run stages). For each stage in dependency
//! order it computes the stage key — blake3 over a [`KeyInput`]: the rendered command, params,
//! the content hash of every dependency, the hashes of the splits it uses, the `env:` values and
//! the format version — and compares it, and the outputs on disk, with `dossier.lock`. A stale
//! stage runs with its declared outputs cleared (after stashing whatever was there in the
//! cache, so nothing is lost); on success its outputs are hashed (blake3 and sha256 in one
//! read), cached, and journalled into the lock. Every execution gets a `started` and an
//! `ended` record, failures included.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use serde::Serialize;

use crate::base::clock::{Clock, rfc3339};
use crate::base::exit_code;
use crate::ledger::chain::Ledger;
use crate::ledger::rules::Statuses;
use crate::project::campaign::{Campaign, Stage, StageKind, Work as StageWork};
use crate::project::manifest::RootConfig;
use crate::project::manifest::Status;
use crate::project::selector::{Selector, StageIndex};
use crate::project::template::split_path;
use crate::run::launcher::{Event, Launch, Launcher, Local, Work, log_path};
use crate::store::cache;
use crate::store::hashing::{self, HashError};
use crate::store::lockfile::Lock;
use crate::store::record::{self, Git, Line, Outcome, Started};
use crate::store::stat_cache::StatCache;

pub const STAT_CACHE: &str = ".dossier/stat-cache.msgpack";
const RUN_LOCK: &str = ".dossier/run.lock";

/// What goes into a stage key. Serialized as JSON (sorted maps) and hashed with blake3. The
/// verifier recomputes it from an archive ([`KeyInput::key`]).
#[derive(Serialize)]
pub struct KeyInput<'a> {
    pub format: u32,
    pub cmd: &'a str,
    pub params: &'a serde_json::Value,
    /// Dependency path (as declared) → blake3.
    pub deps: &'a BTreeMap<String, String>,
    pub splits: &'a BTreeMap<String, String>,
    pub env: &'a BTreeMap<String, String>,
    pub outs: &'a BTreeMap<String, String>,
    /// The digest of the frozen preregistration governing a confirmatory run.
    pub prereg_digest: Option<&'a str>,
    /// The effective status of an audit or table (a later invalidation recomputes it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub status: Option<&'a str>,
}

impl KeyInput<'_> {
    /// The key: blake3 of the JSON, streamed into the hasher (unbuffered).
    pub fn key(&self) -> String {
        let mut hasher = blake3::Hasher::new();
        let _ = serde_json::to_writer(&mut hasher, self);
        hasher.finalize().to_hex().to_string()
    }
}

/// The digest of the frozen preregistration in a confirmatory stage's key (`None` otherwise).
pub fn prereg_digest(stage: &Stage, ledger: &Ledger) -> Option<String> {
    if stage.status != Some(crate::project::manifest::DeclaredStatus::Confirmatory) {
        return None;
    }
    let p = stage.prereg.as_deref()?;
    ledger.frozen(p).map(|e| e.digest.clone())
}

/// Why a stage must run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "reason", rename_all = "kebab-case")]
pub enum Reason {
    NeverRun,
    /// Not in the lock, and its last execution ended without success.
    Failed {
        end: String,
        outcome: Outcome,
        exit_code: Option<i32>,
        message: Option<String>,
    },
    /// Not in the lock, and its last execution has a `started` record but no `ended` one.
    NeverEnded {
        start: String,
    },
    CommandChanged,
    ParamsChanged,
    EnvChanged {
        var: String,
    },
    SplitChanged {
        split: String,
    },
    DependencyChanged {
        path: String,
    },
    DependencyAdded {
        path: String,
    },
    DependencyRemoved {
        path: String,
    },
    OutputsRedeclared,
    OutputMissing {
        name: String,
        path: String,
    },
    OutputModified {
        name: String,
        path: String,
    },
    UpstreamStale {
        stage: String,
    },
    StatusChanged {
        from: String,
        to: String,
    },
    PreregChanged {
        prereg: String,
    },
    /// A table shows a prediction whose outcome, text, rule or reason is not what it showed.
    PredictionChanged {
        prediction: String,
        change: String,
    },
    /// A table shows run statuses, splits or markers that are not what it showed.
    ShownChanged {
        what: String,
    },
    FormatChanged,
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reason::NeverRun => write!(f, "never run"),
            Reason::Failed {
                end,
                outcome,
                exit_code,
                message,
            } => {
                // As `dossier run` said it when it failed.
                let what = match (outcome, exit_code, message) {
                    (Outcome::MissingOutput | Outcome::Killed, _, m) => m.clone(),
                    (_, Some(c), Some(m)) => Some(format!("exit code {c}: {m}")),
                    (_, Some(c), None) => Some(format!("exit code {c}")),
                    (_, None, m) => Some(m.clone().unwrap_or_else(|| "killed by a signal".into())),
                };
                let word = if *outcome == Outcome::Killed {
                    "killed"
                } else {
                    "failed"
                };
                match what {
                    Some(w) => write!(f, "{word} at {end}: {w}"),
                    None => write!(f, "{word} at {end}"),
                }
            }
            Reason::NeverEnded { start } => write!(
                f,
                "started at {start} and never ended (killed, or still running)"
            ),
            Reason::CommandChanged => write!(f, "command changed"),
            Reason::ParamsChanged => write!(f, "params changed"),
            Reason::EnvChanged { var } => write!(f, "environment variable `{var}` changed"),
            Reason::SplitChanged { split } => write!(f, "split `{split}` changed"),
            Reason::DependencyChanged { path } => write!(f, "dependency `{path}` changed"),
            Reason::DependencyAdded { path } => write!(f, "dependency `{path}` added"),
            Reason::DependencyRemoved { path } => write!(f, "dependency `{path}` removed"),
            Reason::OutputsRedeclared => write!(f, "declared outputs changed"),
            Reason::OutputMissing { name, path } => {
                write!(f, "output `{name}` (`{path}`) is missing")
            }
            Reason::OutputModified { name, path } => {
                write!(f, "output `{name}` (`{path}`) was modified")
            }
            Reason::UpstreamStale { stage } => write!(f, "upstream `{stage}` is stale"),
            Reason::StatusChanged { from, to } => {
                write!(f, "effective status changed from {from} to {to}")
            }
            Reason::PreregChanged { prereg } => {
                write!(f, "preregistration `{prereg}` was frozen since")
            }
            Reason::PredictionChanged { prediction, change } => {
                write!(f, "prediction `{prediction}` {change}")
            }
            Reason::ShownChanged { what } => write!(f, "{what} changed"),
            Reason::FormatChanged => write!(f, "recorded by another dossier format"),
        }
    }
}

/// A stage's inputs as they are now.
struct Inputs {
    /// Its parameters: a run's `params`, an audit's fields, a table's fields and what it shows
    /// besides audit results ([`crate::render::table::shown_params`]).
    params: serde_json::Value,
    deps: BTreeMap<String, String>,
    splits: BTreeMap<String, String>,
    env: BTreeMap<String, String>,
    key: String,
}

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
    producer: HashMap<String, usize>,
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
        let mut producer = HashMap::new();
        for (i, st) in campaign.stages.iter().enumerate() {
            for p in st.outs.values() {
                producer.insert(crate::project::validator::normalize(p), i);
            }
        }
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
            producer,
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

    /// The number of stage `id`.
    fn index_of(&self, id: &str) -> Option<usize> {
        self.campaign.stages.iter().position(|s| s.id == id)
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

    fn env_values(&self) -> BTreeMap<String, String> {
        self.config
            .env
            .iter()
            .filter_map(|v| std::env::var(&v.value).ok().map(|x| (v.value.clone(), x)))
            .collect()
    }

    /// Hashes the inputs of `stage` as they are now. `Err` names a dependency that cannot be
    /// hashed: missing (and produced by no stage, or by one that has not run), or a symlink.
    fn inputs(
        &mut self,
        stage: &Stage,
        env: &BTreeMap<String, String>,
    ) -> Result<Inputs, (String, HashError)> {
        let mut deps = BTreeMap::new();
        for dep in &stage.deps {
            let d = hashing::hash_path(&self.root.join(dep), false, &mut self.stat)
                .map_err(|e| (dep.clone(), e))?;
            deps.insert(dep.clone(), d.blake3);
        }
        let splits: BTreeMap<String, String> = stage
            .splits
            .iter()
            .filter_map(|s| {
                self.campaign
                    .splits
                    .get(s)
                    .map(|v| (s.clone(), v.hash.clone()))
            })
            .collect();
        let params = match stage.kind() {
            StageKind::Table => crate::render::table::shown_params(
                self.root,
                self.campaign,
                stage,
                &self.statuses,
                &self.ledger,
                &self.config.markers,
            ),
            _ => stage.params.clone().unwrap_or(serde_json::Value::Null),
        };
        let prereg_digest = self.prereg_digest(stage);
        let status = (stage.kind() != StageKind::Run).then(|| {
            let i = self.index_of(&stage.id);
            crate::ledger::rules::status_str(
                i.map_or(Status::Exploratory, |i| self.statuses.stages[i]),
            )
        });
        let command = command(stage);
        let key_input = KeyInput {
            format: crate::store::lockfile::FORMAT_VERSION,
            cmd: &command,
            params: &params,
            deps: &deps,
            splits: &splits,
            env,
            outs: &stage.outs,
            prereg_digest: prereg_digest.as_deref(),
            status,
        };
        Ok(Inputs {
            key: key_input.key(),
            params,
            deps,
            splits,
            env: env.clone(),
        })
    }

    /// Why `stage` is stale given its current inputs (empty: up to date).
    fn reasons(&mut self, stage: &Stage, inputs: &Inputs) -> Vec<Reason> {
        let Some(entry) = self.lock.stages.get(&stage.id) else {
            return vec![self.unlocked_reason(stage)];
        };
        let mut reasons = Vec::new();
        if entry.key == inputs.key {
            // Same key: only the outputs on disk can make it stale.
        } else {
            if entry.cmd != command(stage) {
                reasons.push(Reason::CommandChanged);
            }
            if entry.params != inputs.params {
                reasons.extend(params_reasons(&entry.params, &inputs.params));
            }
            for (var, value) in &inputs.env {
                if entry.env.get(var) != Some(value) {
                    reasons.push(Reason::EnvChanged { var: var.clone() });
                }
            }
            for var in entry.env.keys() {
                if !inputs.env.contains_key(var) {
                    reasons.push(Reason::EnvChanged { var: var.clone() });
                }
            }
            for (split, hash) in &inputs.splits {
                if entry.splits.get(split).is_some_and(|h| h != hash) {
                    reasons.push(Reason::SplitChanged {
                        split: split.clone(),
                    });
                }
            }
            for (path, hash) in &inputs.deps {
                match entry.deps.get(path) {
                    Some(h) if h != hash => {
                        reasons.push(Reason::DependencyChanged { path: path.clone() })
                    }
                    None => reasons.push(Reason::DependencyAdded { path: path.clone() }),
                    _ => {}
                }
            }
            for path in entry.deps.keys() {
                if !inputs.deps.contains_key(path) {
                    reasons.push(Reason::DependencyRemoved { path: path.clone() });
                }
            }
            let declared: BTreeMap<&String, &String> = stage.outs.iter().collect();
            let recorded: BTreeMap<&String, &String> =
                entry.outs.iter().map(|(k, v)| (k, &v.path)).collect();
            if declared != recorded {
                reasons.push(Reason::OutputsRedeclared);
            }
            if reasons.is_empty() {
                reasons.push(self.key_reason(stage, &entry.key));
            }
        }
        for (name, out) in &entry.outs {
            let path = self.root.join(&out.path);
            match hashing::hash_path(&path, false, &mut self.stat) {
                Ok(d) if d.blake3 == out.blake3 => {}
                Ok(_) => reasons.push(Reason::OutputModified {
                    name: name.clone(),
                    path: out.path.clone(),
                }),
                Err(_) => reasons.push(Reason::OutputMissing {
                    name: name.clone(),
                    path: out.path.clone(),
                }),
            }
        }
        reasons
    }

    /// Why a stage the lock does not know is stale: its last execution failed, was killed or
    /// never ended, as its records say; else it never ran.
    fn unlocked_reason(&self, stage: &Stage) -> Reason {
        let lines = record::read(self.root, &stage.id).unwrap_or_default();
        match lines.into_iter().next_back() {
            Some(Line::Ended(e)) if e.outcome != Outcome::Succeeded => Reason::Failed {
                end: e.end,
                outcome: e.outcome,
                exit_code: e.exit_code,
                message: e.byproducts.message,
            },
            Some(Line::Started(s)) => Reason::NeverEnded { start: s.start },
            _ => Reason::NeverRun,
        }
    }

    /// Why the key changed when nothing the lock keeps did: what the last successful
    /// execution with the lock's key recorded (effective status, prereg digest), else the
    /// format of the key itself.
    fn key_reason(&self, stage: &Stage, locked_key: &str) -> Reason {
        let lines = record::read(self.root, &stage.id).unwrap_or_default();
        let last = lines.into_iter().rev().find_map(|l| match l {
            Line::Ended(e) if e.key == locked_key && e.outcome == Outcome::Succeeded => Some(e),
            _ => None,
        });
        if let (Some(e), Some(i)) = (last, self.index_of(&stage.id)) {
            let now = self.statuses.stages[i];
            if let Some(then) = e.status
                && then != now
            {
                return Reason::StatusChanged {
                    from: crate::ledger::rules::status_str(then).to_owned(),
                    to: crate::ledger::rules::status_str(now).to_owned(),
                };
            }
            if e.prereg_digest != self.prereg_digest(stage)
                && let Some(p) = &stage.prereg
            {
                return Reason::PreregChanged { prereg: p.clone() };
            }
        }
        Reason::FormatChanged
    }

    /// Staleness of every target stage this build computes, in order, propagating staleness
    /// downstream.
    pub fn status(&mut self, selectors: &[String]) -> Result<Vec<(usize, Vec<Reason>)>, Problem> {
        let targets = self.targets(selectors)?;
        let verdict = self.begin_verdict(selectors);
        let env = self.env_values();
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
                match self.inputs(stage, &env) {
                    Ok(inputs) => self.reasons(stage, &inputs),
                    Err((dep, HashError::Missing))
                        if self
                            .producer
                            .contains_key(&crate::project::validator::normalize(&dep)) =>
                    {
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

/// Why parameters changed: for a table, each prediction, and the run statuses, splits or
/// markers it shows, that differ from what it showed; anything else is `params changed`.
fn params_reasons(old: &serde_json::Value, new: &serde_json::Value) -> Vec<Reason> {
    let (Some(o), Some(n)) = (old.as_object(), new.as_object()) else {
        return vec![Reason::ParamsChanged];
    };
    let null = serde_json::Value::Null;
    let mut out = Vec::new();
    let shown = ["predictions", "runs", "splits", "markers"];
    let rest = |m: &serde_json::Map<String, serde_json::Value>| {
        m.iter()
            .filter(|(k, _)| !shown.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect::<serde_json::Map<_, _>>()
    };
    if rest(o) != rest(n) {
        out.push(Reason::ParamsChanged);
    }
    let (po, pn) = (
        o.get("predictions").unwrap_or(&null),
        n.get("predictions").unwrap_or(&null),
    );
    if po != pn {
        let by_id = |v: &serde_json::Value| -> BTreeMap<String, serde_json::Value> {
            v.as_array()
                .into_iter()
                .flatten()
                .filter_map(|p| Some((p.get("id")?.as_str()?.to_owned(), p.clone())))
                .collect()
        };
        let (bo, bn) = (by_id(po), by_id(pn));
        let outcome = |p: &serde_json::Value| {
            p.get("outcome")
                .and_then(|o| o.as_str())
                .unwrap_or("")
                .replace('_', " ")
        };
        for (id, p) in &bn {
            let change = match bo.get(id) {
                None => "is new".to_owned(),
                Some(q) if outcome(q) != outcome(p) => {
                    format!("is now {} (was {})", outcome(p), outcome(q))
                }
                Some(q) if q != p => "changed its text, rule or reason".to_owned(),
                Some(_) => continue,
            };
            out.push(Reason::PredictionChanged {
                prediction: id.clone(),
                change,
            });
        }
        for id in bo.keys().filter(|id| !bn.contains_key(*id)) {
            out.push(Reason::PredictionChanged {
                prediction: id.clone(),
                change: "is no longer shown".to_owned(),
            });
        }
        if bo == bn {
            out.push(Reason::ShownChanged {
                what: "the order of the predictions".to_owned(),
            });
        }
    }
    for (key, what) in [
        ("runs", "the statuses of `runs`"),
        ("splits", "`splits`"),
        ("markers", "the `markers` of `dossier.yaml`"),
    ] {
        if o.get(key) != n.get(key) {
            out.push(Reason::ShownChanged {
                what: what.to_owned(),
            });
        }
    }
    if out.is_empty() {
        out.push(Reason::ParamsChanged);
    }
    out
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

/// Writes progress to stderr: a bar on a terminal, plain lines otherwise.
#[derive(Clone)]
pub(crate) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
}

impl Progress {
    fn new(total: usize, quiet: bool) -> Progress {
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
        Progress { bar, quiet }
    }

    pub(crate) fn line(&self, text: &str) {
        if self.quiet {
            return;
        }
        match &self.bar {
            Some(b) => b.println(text),
            None => eprintln!("{text}"),
        }
    }

    /// A problem: shown even with `--quiet`.
    pub(crate) fn problem(&self, text: &str) {
        match &self.bar {
            Some(b) => b.println(text),
            None => eprintln!("{text}"),
        }
    }

    fn running(&self, done: usize, running: &BTreeSet<String>) {
        if let Some(b) = &self.bar {
            b.set_position(done as u64);
            b.set_message(running.iter().cloned().collect::<Vec<_>>().join(", "));
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// The result of `dossier run`.
#[derive(Debug, Default)]
pub struct Summary {
    pub ran: usize,
    /// Stages that succeeded with a warning (tables with placeholders).
    pub warnings: usize,
    /// What up-to-date stages still say (a table's placeholders).
    pub notes: Vec<String>,
    pub up_to_date: usize,
    pub failed: usize,
    pub skipped: usize,
    pub problems: usize,
    /// Up-to-date tables that `--strict` fails: they still show placeholders.
    pub strict: usize,
    /// Ctrl-C or SIGTERM stopped the run (`--executor slurm`).
    pub interrupted: bool,
    /// Jobs of an earlier `run --executor slurm` this run waited for and recorded.
    pub adopted: usize,
}

impl Summary {
    pub fn exit_code(&self) -> i32 {
        if self.interrupted {
            exit_code::INTERRUPTED
        } else if self.failed > 0 {
            exit_code::STAGE_FAILED
        } else if self.problems > 0 || self.strict > 0 {
            exit_code::PROBLEMS
        } else {
            exit_code::OK
        }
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

/// The two pools stages launch in: work on this machine (every stage locally; audits and
/// tables with `--executor slurm`), and run stages sent to the cluster.
const HERE: usize = 0;
const CLUSTER: usize = 1;

/// A job an earlier controller left in flight, adopted by this run.
struct Adopted {
    key: String,
    /// The scheduler reached the stage while the job was in flight (it waits for it).
    reached: bool,
    /// ...and found that its inputs changed since the job started: once it ends, the stage
    /// is judged again.
    rerun: bool,
}

impl Executor<'_> {
    /// `dossier run`.
    pub fn run(&mut self, opts: &RunOptions) -> Result<Summary, Problem> {
        self.strict = opts.strict;
        let targets = self.targets(&opts.selectors)?;
        let stages = &self.campaign.stages;
        // R1 and R3 refuse before anything starts; a table's refused cells (R4) render as
        // refused and fail that table alone.
        let refused = crate::ledger::rules::preflight(self.campaign, &self.ledger, &targets);
        let runs = targets;
        if !refused.is_empty() {
            return Err(Problem(format!(
                "{}\nerror: nothing was run",
                refused.join("\nerror: ")
            )));
        }
        let progress = Progress::new(runs.len(), opts.quiet);
        let mut summary = Summary {
            ..Summary::default()
        };
        if opts.dry_run {
            for (i, reasons) in self.status(&opts.selectors)? {
                if !reasons.is_empty() {
                    let why: Vec<String> = reasons.iter().map(ToString::to_string).collect();
                    println!("would run {} ({})", stages[i].id, why.join("; "));
                    summary.ran += 1;
                } else {
                    summary.up_to_date += 1;
                }
            }
            return Ok(summary);
        }
        let _lock = RunLock::acquire(self.root, opts.no_wait, &mut |m| progress.problem(&m))?;
        let verdict = self.begin_verdict(&opts.selectors);
        // Re-read the lock under the project lock (another run may just have finished), and
        // fold in the journal of a run that was killed.
        self.reload_lock()?;
        self.lock
            .compact(self.root)
            .map_err(|e| Problem(format!("cannot write `dossier.lock`: {e}")))?;
        let mut facts: Option<Arc<RunFacts>> = None;
        let env = self.env_values();
        let silent = opts.quiet || progress.bar.is_some();
        let (tx, rx) = mpsc::channel::<Event>();
        let interrupted = Arc::new(AtomicBool::new(false));

        // Run stages go to the cluster or stay here; audits and tables always run here.
        let mut here = Local::new(self.root, Arc::clone(&self.clock), silent);
        let mut cluster = match &opts.executor {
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
                let slurm = crate::run::slurm::Slurm::connect(
                    self.root,
                    &self.config.project.value,
                    o,
                    Arc::clone(&self.clock),
                    tx.clone(),
                    progress.clone(),
                )
                .map_err(Problem)?;
                // Ctrl-C and SIGTERM cancel the jobs in flight instead of orphaning them.
                let (tx, flag) = (tx.clone(), Arc::clone(&interrupted));
                if let Err(e) = ctrlc::set_handler(move || {
                    flag.store(true, Ordering::SeqCst);
                    let _ = tx.send(Event::Interrupted);
                }) {
                    progress.problem(&format!(
                        "warning: cannot catch Ctrl-C ({e}); an interrupt will not cancel the Slurm jobs"
                    ));
                }
                Some(slurm)
            }
        };
        let capacity = [
            opts.jobs.max(1),
            match &opts.executor {
                ExecutorKind::Slurm(o) => o.max_jobs.max(1),
                ExecutorKind::Local => 0,
            },
        ];
        let to_cluster = cluster.is_some();
        let pool = |s: usize| {
            if to_cluster && stages[s].kind() == StageKind::Run {
                CLUSTER
            } else {
                HERE
            }
        };

        // Kahn's algorithm over the targets: a stage is ready when every target it reads from
        // is done; the ready stage declared first starts first (in each pool, as it has room).
        let position: HashMap<usize, usize> =
            runs.iter().enumerate().map(|(p, &s)| (s, p)).collect();
        let mut waiting: HashMap<usize, usize> = runs.iter().map(|&s| (s, 0)).collect();
        let mut dependents: HashMap<usize, Vec<usize>> = HashMap::new();
        for &(a, b) in &self.campaign.edges {
            if position.contains_key(&a) && position.contains_key(&b) {
                *waiting.entry(b).or_default() += 1;
                dependents.entry(a).or_default().push(b);
            }
        }
        let mut ready: [BTreeSet<(usize, usize)>; 2] = Default::default();
        for &s in runs.iter().filter(|s| waiting[s] == 0) {
            ready[pool(s)].insert((position[&s], s));
        }
        let mut settled = 0usize;
        let mut running: BTreeMap<usize, String> = BTreeMap::new();
        let mut in_flight = [0usize; 2];
        let mut stop = false;
        let mut cancelled = false;

        // Jobs a killed controller left in flight: waited for like the ones this run submits.
        let mut adopted: HashMap<usize, Adopted> = HashMap::new();
        if let Some(c) = cluster.as_mut() {
            let index: HashMap<&str, usize> = stages
                .iter()
                .enumerate()
                .map(|(i, s)| (s.id.as_str(), i))
                .collect();
            let jobs = c.adopt(&|id| index.get(id).copied());
            if !jobs.is_empty() {
                crate::store::fresh::clear(self.root);
            }
            for (s, launch) in jobs {
                progress.line(&format!(
                    "adopt {} (its job from an earlier run is still to be recorded)",
                    stages[s].id
                ));
                running.insert(s, stages[s].id.clone());
                in_flight[CLUSTER] += 1;
                adopted.insert(
                    s,
                    Adopted {
                        key: launch.key,
                        reached: false,
                        rerun: false,
                    },
                );
            }
        }

        // A finished stage releases its dependents; a failed one skips all of them.
        let release = |s: usize,
                       ready: &mut [BTreeSet<(usize, usize)>; 2],
                       waiting: &mut HashMap<usize, usize>| {
            for &d in dependents.get(&s).into_iter().flatten() {
                let w = waiting.entry(d).or_default();
                *w -= 1;
                if *w == 0 {
                    ready[pool(d)].insert((position[&d], d));
                }
            }
        };
        let skip_downstream = |s: usize,
                               summary: &mut Summary,
                               settled: &mut usize,
                               skipped: &mut BTreeSet<usize>| {
            let mut stack = vec![s];
            while let Some(x) = stack.pop() {
                for &d in dependents.get(&x).into_iter().flatten() {
                    if skipped.insert(d) {
                        summary.skipped += 1;
                        *settled += 1;
                        progress.line(&format!(
                            "skipped {} (an upstream stage failed)",
                            stages[d].id
                        ));
                        stack.push(d);
                    }
                }
            }
        };
        let mut skipped: BTreeSet<usize> = BTreeSet::new();

        loop {
            while !stop && !interrupted.load(Ordering::SeqCst) {
                // The earliest ready stage of a pool that has room.
                let next = (0..2)
                    .filter(|&p| in_flight[p] < capacity[p])
                    .filter_map(|p| ready[p].first().map(|&x| (x, p)))
                    .min();
                let Some(((pos, s), p)) = next else {
                    break;
                };
                ready[p].remove(&(pos, s));
                if skipped.contains(&s) {
                    continue;
                }
                if let Some(a) = adopted.get_mut(&s) {
                    // Its adopted job is still in flight: wait for it, and judge the stage
                    // again afterwards if what it reads changed since the job started.
                    a.reached = true;
                    let current = self.inputs(&stages[s], &env).ok().map(|i| i.key);
                    a.rerun = current.as_deref() != Some(a.key.as_str());
                    continue;
                }
                let launcher: &mut dyn Launcher = match cluster.as_mut() {
                    Some(c) if p == CLUSTER => c,
                    _ => &mut here,
                };
                match self.start(s, &env, &mut facts, launcher, &tx, &progress) {
                    Ok(false) => {
                        summary.up_to_date += 1;
                        if stages[s].kind() == StageKind::Table
                            && let Some(note) = crate::render::table::placeholder_note(
                                self.root,
                                &stages[s],
                                opts.strict,
                            )
                        {
                            if opts.strict {
                                // Up to date, and still not publishable: `--strict` fails it.
                                progress.problem(&format!("error: {note}"));
                                summary.strict += 1;
                            } else {
                                summary.notes.push(note);
                            }
                        }
                        settled += 1;
                        release(s, &mut ready, &mut waiting);
                    }
                    Ok(true) => {
                        running.insert(s, stages[s].id.clone());
                        in_flight[p] += 1;
                    }
                    Err(why) => {
                        // Nothing was executed (no record was written): the stage cannot start.
                        progress.problem(&format!("error: cannot run `{}`: {why}", stages[s].id));
                        summary.problems += 1;
                        settled += 1;
                        skip_downstream(s, &mut summary, &mut settled, &mut skipped);
                        stop |= !opts.keep_going;
                    }
                }
                progress.running(settled, &running.values().cloned().collect());
            }
            if interrupted.load(Ordering::SeqCst) && !cancelled {
                // Stop launching; what is in flight is cancelled and still reported, as killed.
                cancelled = true;
                stop = true;
                summary.interrupted = true;
                progress.problem(&format!(
                    "interrupted: cancelling {} stage{} in flight",
                    running.len(),
                    if running.len() == 1 { "" } else { "s" }
                ));
                if let Some(c) = cluster.as_mut() {
                    c.cancel();
                }
            }
            if running.is_empty() {
                // Nothing runs and nothing more may start: what is left was never reached.
                summary.skipped += runs.len() - settled;
                break;
            }
            let f = match rx.recv() {
                Ok(Event::Finished(f)) => f,
                Ok(Event::Interrupted) => {
                    if cancelled && let Some(c) = cluster.as_mut() {
                        progress
                            .problem("interrupted again: recording what is in flight as killed");
                        c.abandon();
                    }
                    continue;
                }
                Err(_) => break,
            };
            let s = f.stage;
            running.remove(&s);
            let p = pool(s);
            in_flight[p] = in_flight[p].saturating_sub(1);
            let f = *f;
            let stage = &stages[s];
            let secs = f.elapsed.as_secs_f64();
            if f.outcome == Outcome::Succeeded {
                let entry = f.launch.lock_entry(f.products.clone());
                self.lock
                    .record(self.root, &stage.id, entry)
                    .map_err(|e| Problem(format!("cannot write the lock journal: {e}")))?;
            }
            if let Some(c) = cluster.as_mut()
                && p == CLUSTER
            {
                c.settled(&f);
            }
            self.stat.merge(f.stat);
            let job = f
                .slurm
                .as_ref()
                .map(|j| format!(" (slurm job {}: {})", j.job_id, j.state))
                .unwrap_or_default();
            if let Some(a) = adopted.remove(&s) {
                // A job of an earlier run: recorded now. A success the scheduler has reached
                // counts as up to date; anything else is judged as any stage is, when reached
                // (again): up to date, or stale and run.
                let ok = f.outcome == Outcome::Succeeded;
                let what = f
                    .message
                    .as_deref()
                    .map(|m| format!(": {m}"))
                    .unwrap_or_default();
                if ok {
                    summary.adopted += 1;
                    progress.line(&format!("recorded adopted {}{job}", stage.id));
                } else {
                    progress.problem(&format!(
                        "recorded adopted {} as {}{what}{job}",
                        stage.id,
                        crate::run::slurm::outcome_str(f.outcome)
                    ));
                }
                if ok && a.reached && !a.rerun {
                    settled += 1;
                    summary.up_to_date += 1;
                    release(s, &mut ready, &mut waiting);
                } else if a.reached {
                    ready[pool(s)].insert((position[&s], s));
                }
                progress.running(settled, &running.values().cloned().collect());
                continue;
            }
            settled += 1;
            match f.outcome {
                Outcome::Succeeded => {
                    summary.ran += 1;
                    progress.line(&format!("done {} in {secs:.2}s{job}", stage.id));
                    if let Some(w) = &f.message {
                        progress.problem(&format!("warning: {w}"));
                        summary.warnings += 1;
                    }
                    release(s, &mut ready, &mut waiting);
                }
                _ => {
                    summary.failed += 1;
                    let log = log_path(&stage.id);
                    let what = match (f.outcome, f.exit_code) {
                        (Outcome::MissingOutput, _) => f.message.clone().unwrap_or_default(),
                        (Outcome::Killed, _) => {
                            f.message.clone().unwrap_or_else(|| "killed".to_owned())
                        }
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
                    progress.problem(&format!(
                        "error: `{}` failed: {what}{job} (log: `{log}`)",
                        stage.id
                    ));
                    skip_downstream(s, &mut summary, &mut settled, &mut skipped);
                    // A table's R4 refusal fails that table alone: everything else runs.
                    let refusal = stage.kind() == StageKind::Table
                        && f.message
                            .as_deref()
                            .is_some_and(crate::render::table::is_refusal);
                    stop |= !opts.keep_going && !refusal;
                }
            }
            progress.running(settled, &running.values().cloned().collect());
        }
        if let Some(c) = cluster.as_mut() {
            c.close();
        }
        progress.finish();
        self.lock
            .compact(self.root)
            .map_err(|e| Problem(format!("cannot write `dossier.lock`: {e}")))?;
        // A run that recorded adopted jobs changed the lock without judging their outputs
        // through the stat cache: its verdict is not snapshotted.
        let fresh = summary.up_to_date == runs.len() && summary.adopted == 0;
        let counts = crate::store::fresh::UpToDate {
            runs: runs.len(),
            notes: summary.notes.clone(),
        };
        self.end_verdict(verdict, fresh, counts);
        let _ = self.stat.save(&self.root.join(STAT_CACHE));
        Ok(summary)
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
        progress: &Progress,
    ) -> Result<bool, String> {
        let stage = &self.campaign.stages[s];
        let inputs = self
            .inputs(stage, env)
            .map_err(|(dep, e)| format!("dependency `{dep}` {e}"))?;
        let reasons = self.reasons(stage, &inputs);
        if reasons.is_empty() {
            return Ok(false);
        }
        self.write_split_lists(stage)
            .map_err(|e| format!("cannot write its split lists: {e}"))?;
        let why: Vec<String> = reasons.iter().map(ToString::to_string).collect();
        progress.line(&format!("run {} ({})", stage.id, why.join("; ")));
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
                    job.run(root).map(|()| Vec::new())
                }))
            }
            StageKind::Table => {
                let job = crate::render::table::Job::new(
                    self.root,
                    self.campaign,
                    stage,
                    &self.statuses,
                    &self.ledger,
                    &self.config.markers,
                    self.strict,
                );
                Work::Internal(Box::new(move |root: &Path| job.run(root)))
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
        let env = self.env_values();
        let stage = &self.campaign.stages[s];
        self.inputs(stage, &env)
            .map(|i| i.key)
            .map_err(|(dep, e)| format!("dependency `{dep}` {e}"))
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

/// The command a stage's key hashes and its records name: a run's shell command; for an audit
/// or a table, dossier's own computation: its version, the kind or template, and the revision
/// of that code (an audit kind's, or the renderer's).
pub fn command(stage: &Stage) -> String {
    let version = env!("CARGO_PKG_VERSION");
    match &stage.work {
        StageWork::Run { cmd } => cmd.clone(),
        StageWork::Audit { kind } => {
            format!("dossier {version} audit {kind} r{}", kind.spec().revision)
        }
        StageWork::Table { template } => format!(
            "dossier {version} table {template} r{}",
            crate::render::table::REVISION
        ),
    }
}
