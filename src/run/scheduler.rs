//! The scheduler: which target stage starts next, and what a stage's end releases or skips.
//!
//! Kahn's algorithm over the targets: a stage is ready when every target it reads from is
//! done; the ready stage declared first starts first, in each of two pools as it has room
//! (work on this machine, and run stages sent to the cluster). A failed stage skips
//! everything downstream of it. The scheduler does no I/O: the executor
//! ([`crate::run::executor`]) judges and starts the stages it hands out and records their
//! ends; the scheduler counts them into the run's [`Summary`] and emits them as
//! [`RunEvent`]s.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::base::exit_code;
use crate::project::campaign::{Campaign, Stage, StageKind};
use crate::run::events::{RunEvent, Sink};
use crate::run::launcher::Finished;
use crate::store::record::Outcome;

/// The two pools stages launch in: work on this machine (every stage locally; audits and
/// tables with `--executor slurm`), and run stages sent to the cluster.
pub const HERE: usize = 0;
pub const CLUSTER: usize = 1;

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
    /// The exit code of a run that ended so.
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

/// How a run schedules.
pub struct Policy {
    /// At most this many stages in flight in each pool (`-j`, `--max-jobs`).
    pub capacity: [usize; 2],
    /// Run stages go to the cluster pool (`--executor slurm`).
    pub to_cluster: bool,
    /// `--keep-going`: a failure skips only what is downstream of it.
    pub keep_going: bool,
    /// `--strict`: an up-to-date table that still shows placeholders fails.
    pub strict: bool,
}

/// What the executor is to do with the stage the scheduler hands out.
pub enum Next {
    /// Judge stage `stage`, and start it in pool `pool` if it is stale.
    Start { stage: usize, pool: usize },
    /// A stage whose adopted job is still in flight: the run waits for the job; the executor
    /// says what the stage's key is now ([`Scheduler::reached`]).
    Adopted(usize),
}

/// A job an earlier controller left in flight, adopted by this run.
struct Adopted {
    key: String,
    /// The scheduler reached the stage while the job was in flight (it waits for it).
    reached: bool,
    /// ...and found that its inputs changed since the job started: once it ends, the stage
    /// is judged again.
    rerun: bool,
}

/// The state of one run's schedule.
pub struct Scheduler<'r> {
    stages: &'r [Stage],
    sink: &'r dyn Sink,
    policy: Policy,
    /// How many targets there are.
    total: usize,
    /// A target's place in the order: the earlier, the sooner it starts when ready.
    position: HashMap<usize, usize>,
    /// How many targets each target still waits for.
    waiting: HashMap<usize, usize>,
    dependents: HashMap<usize, Vec<usize>>,
    /// Per pool: ready stages by position.
    ready: [BTreeSet<(usize, usize)>; 2],
    in_flight: [usize; 2],
    /// Stages in flight: number → id.
    running: BTreeMap<usize, &'r str>,
    /// Targets up to date, ended, skipped or unable to start.
    settled: usize,
    skipped: BTreeSet<usize>,
    adopted: HashMap<usize, Adopted>,
    /// Nothing more starts (a failure without `--keep-going`, or an interrupt).
    stop: bool,
    /// An interrupt was caught.
    cancelled: bool,
    summary: Summary,
}

impl<'r> Scheduler<'r> {
    /// The schedule of `targets` (stage numbers in the campaign's order), reporting to `sink`.
    pub fn new(
        campaign: &'r Campaign,
        targets: &[usize],
        policy: Policy,
        sink: &'r dyn Sink,
    ) -> Scheduler<'r> {
        let position: HashMap<usize, usize> =
            targets.iter().enumerate().map(|(p, &s)| (s, p)).collect();
        let mut waiting: HashMap<usize, usize> = targets.iter().map(|&s| (s, 0)).collect();
        let mut dependents: HashMap<usize, Vec<usize>> = HashMap::new();
        for &(a, b) in &campaign.edges {
            if position.contains_key(&a) && position.contains_key(&b) {
                *waiting.entry(b).or_default() += 1;
                dependents.entry(a).or_default().push(b);
            }
        }
        let mut sched = Scheduler {
            stages: &campaign.stages,
            sink,
            policy,
            total: targets.len(),
            position,
            waiting,
            dependents,
            ready: Default::default(),
            in_flight: [0; 2],
            running: BTreeMap::new(),
            settled: 0,
            skipped: BTreeSet::new(),
            adopted: HashMap::new(),
            stop: false,
            cancelled: false,
            summary: Summary::default(),
        };
        for &s in targets.iter().filter(|s| sched.waiting[s] == 0) {
            let p = sched.pool(s);
            sched.ready[p].insert((sched.position[&s], s));
        }
        sched
    }

    /// The pool stage `s` launches in.
    pub fn pool(&self, s: usize) -> usize {
        if self.policy.to_cluster && self.stages[s].kind() == StageKind::Run {
            CLUSTER
        } else {
            HERE
        }
    }

    /// Stage `s` has a job of an earlier run in flight, started with `key`: it is waited for
    /// like the jobs this run submits.
    pub fn adopt(&mut self, s: usize, key: String) {
        let stages = self.stages;
        self.sink.emit(RunEvent::Adopting {
            stage: &stages[s].id,
        });
        self.running.insert(s, &stages[s].id);
        self.in_flight[CLUSTER] += 1;
        self.adopted.insert(
            s,
            Adopted {
                key,
                reached: false,
                rerun: false,
            },
        );
    }

    /// The next stage: the earliest ready one of a pool that has room. `None` when nothing
    /// more may start now: nothing is ready or has room, the run stops, or `interrupted`.
    pub fn next(&mut self, interrupted: &AtomicBool) -> Option<Next> {
        while !self.stop && !interrupted.load(Ordering::SeqCst) {
            let next = (0..2)
                .filter(|&p| self.in_flight[p] < self.policy.capacity[p])
                .filter_map(|p| self.ready[p].first().map(|&x| (x, p)))
                .min();
            let ((pos, s), p) = next?;
            self.ready[p].remove(&(pos, s));
            if self.skipped.contains(&s) {
                continue;
            }
            if self.adopted.contains_key(&s) {
                return Some(Next::Adopted(s));
            }
            return Some(Next::Start { stage: s, pool: p });
        }
        None
    }

    /// Stage `s`, whose adopted job is in flight, is reached and waits for the job; `current`
    /// is its key now (`None`: its inputs cannot be hashed). If that is not the job's key, the
    /// stage is judged again once the job has ended.
    pub fn reached(&mut self, s: usize, current: Option<&str>) {
        if let Some(a) = self.adopted.get_mut(&s) {
            a.reached = true;
            a.rerun = current != Some(a.key.as_str());
        }
    }

    /// Stage `s` is up to date; `placeholders`: what it still shows if it is a table with
    /// placeholders.
    pub fn up_to_date(&mut self, s: usize, placeholders: Option<String>) {
        self.summary.up_to_date += 1;
        self.sink.emit(RunEvent::UpToDate {
            stage: &self.stages[s].id,
        });
        if let Some(note) = placeholders {
            if self.policy.strict {
                // Up to date, and still not publishable: `--strict` fails it.
                self.sink.emit(RunEvent::Placeholders { note: &note });
                self.summary.strict += 1;
            } else {
                self.summary.notes.push(note);
            }
        }
        self.settled += 1;
        self.release(s);
        self.progress();
    }

    /// Stage `s` was launched in pool `pool`.
    pub fn launched(&mut self, s: usize, pool: usize) {
        self.running.insert(s, &self.stages[s].id);
        self.in_flight[pool] += 1;
        self.progress();
    }

    /// Stage `s` could not start (`why`); nothing was executed.
    pub fn cannot_start(&mut self, s: usize, why: &str) {
        self.sink.emit(RunEvent::CannotStart {
            stage: &self.stages[s].id,
            why,
        });
        self.summary.problems += 1;
        self.settled += 1;
        self.skip_downstream(s);
        self.stop |= !self.policy.keep_going;
        self.progress();
    }

    /// Ctrl-C or SIGTERM was caught: nothing more starts. `true` the first time: the caller
    /// cancels what is in flight (which still ends, as killed).
    pub fn interrupt(&mut self) -> bool {
        if self.cancelled {
            return false;
        }
        self.cancelled = true;
        self.stop = true;
        self.summary.interrupted = true;
        self.sink.emit(RunEvent::Interrupted {
            in_flight: self.running.len(),
        });
        true
    }

    /// Whether an interrupt was caught.
    pub fn cancelled(&self) -> bool {
        self.cancelled
    }

    /// Whether the run is over: nothing is in flight, and (asked after [`Scheduler::next`])
    /// nothing more may start. What is left was never reached: it counts as skipped.
    pub fn over(&mut self) -> bool {
        if !self.running.is_empty() {
            return false;
        }
        self.summary.skipped += self.total - self.settled;
        true
    }

    /// Execution `f` has ended and is recorded (in the lock journal, on success).
    pub fn finished(&mut self, f: &Finished) {
        let s = f.stage;
        self.running.remove(&s);
        let p = self.pool(s);
        self.in_flight[p] = self.in_flight[p].saturating_sub(1);
        let ok = f.outcome == Outcome::Succeeded;
        if let Some(a) = self.adopted.remove(&s) {
            // A job of an earlier run: recorded now. A success the scheduler has reached
            // counts as up to date; anything else is judged as any stage is, when reached
            // (again): up to date, or stale and run.
            self.sink.emit(RunEvent::AdoptedEnded(f));
            if ok {
                self.summary.adopted += 1;
            }
            if ok && a.reached && !a.rerun {
                self.settled += 1;
                self.summary.up_to_date += 1;
                self.sink.emit(RunEvent::UpToDate {
                    stage: &self.stages[s].id,
                });
                self.release(s);
            } else if a.reached {
                self.ready[p].insert((self.position[&s], s));
            }
            self.progress();
            return;
        }
        self.settled += 1;
        self.sink.emit(RunEvent::Finished(f));
        if ok {
            self.summary.ran += 1;
            if f.message.is_some() {
                self.summary.warnings += 1;
            }
            self.release(s);
        } else {
            self.summary.failed += 1;
            self.skip_downstream(s);
            // A table's R4 refusal fails that table alone: everything else runs.
            let refusal = self.stages[s].kind().is_rendered()
                && f.message
                    .as_deref()
                    .is_some_and(crate::render::table::is_refusal);
            self.stop |= !self.policy.keep_going && !refusal;
        }
        self.progress();
    }

    /// What the run counted.
    pub fn summary(self) -> Summary {
        self.summary
    }

    /// A finished stage releases its dependents.
    fn release(&mut self, s: usize) {
        for &d in self.dependents.get(&s).into_iter().flatten() {
            let w = self.waiting.entry(d).or_default();
            *w -= 1;
            if *w == 0 {
                let p = self.pool(d);
                self.ready[p].insert((self.position[&d], d));
            }
        }
    }

    /// A failed stage skips everything downstream of it.
    fn skip_downstream(&mut self, s: usize) {
        let mut stack = vec![s];
        while let Some(x) = stack.pop() {
            for &d in self.dependents.get(&x).into_iter().flatten() {
                if self.skipped.insert(d) {
                    self.summary.skipped += 1;
                    self.settled += 1;
                    self.sink.emit(RunEvent::Skipped {
                        stage: &self.stages[d].id,
                    });
                    stack.push(d);
                }
            }
        }
    }

    /// How far the run is; the stages in flight by id.
    fn progress(&self) {
        let mut running: Vec<&str> = self.running.values().copied().collect();
        running.sort_unstable();
        self.sink.emit(RunEvent::Progress {
            settled: self.settled,
            running: &running,
        });
    }
}
