//! Stage keys and staleness: what a stage's key hashes ([`KeyInput`]: its command, params,
//! the content of every dependency, its splits, `env:` values, outputs, preregistration
//! digest and effective status), and why a stage is stale ([`Reason`]) — its key differs
//! from the lock's, or its outputs on disk from what the lock recorded.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::ledger::chain::Ledger;
use crate::ledger::rules::Statuses;
use crate::project::campaign::{Campaign, Stage, StageKind, Work};
use crate::project::manifest::{RootConfig, Status};
use crate::store::hashing::{self, HashError};
use crate::store::lockfile::Lock;
use crate::store::record::{self, Line, Outcome};
use crate::store::stat_cache::StatCache;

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
    /// The freeze entries whose `freeze_seed` the command uses (preregistration → entry hash).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub freezes: BTreeMap<&'a str, &'a str>,
}

/// The freeze entry hashes a stage's key includes: those its `freeze_seed` calls used.
pub fn freezes_of(stage: &Stage) -> BTreeMap<&str, &str> {
    stage
        .freeze_seeds
        .iter()
        .filter_map(|(p, h)| Some((p.as_str(), h.as_deref()?)))
        .collect()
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
    ledger.frozen(p).map(|e| e.content_digest().to_owned())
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
    /// A table shows a decision entry of the ledger that is new, changed (what it affects
    /// resolves to other stages, or its declaration's title) or gone.
    DecisionChanged {
        /// `freeze act-c50` (entry 1)
        entry: String,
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
            Reason::DecisionChanged { entry, change } => {
                write!(f, "ledger entry {entry} {change}")
            }
            Reason::ShownChanged { what } => write!(f, "{what} changed"),
            Reason::FormatChanged => write!(f, "recorded by another dossier format"),
        }
    }
}

/// A stage's inputs as they are now, and the key they make.
pub struct Inputs {
    /// Its parameters: a run's `params`, an audit's fields, a table's fields and what it shows
    /// besides audit results ([`crate::render::table::shown_params`]).
    pub params: serde_json::Value,
    /// Dependency path (as declared) → blake3.
    pub deps: BTreeMap<String, String>,
    /// Split name → the hash of its ids.
    pub splits: BTreeMap<String, String>,
    /// The `env:` variables that are set → their values.
    pub env: BTreeMap<String, String>,
    /// The stage key these make ([`KeyInput::key`]).
    pub key: String,
}

/// The values of the `env:` variables of `dossier.yaml` that are set.
pub fn env_values(config: &RootConfig) -> BTreeMap<String, String> {
    config
        .env
        .iter()
        .filter_map(|v| std::env::var(&v.value).ok().map(|x| (v.value.clone(), x)))
        .collect()
}

/// What stage keys and staleness are judged from: the campaign, the effective statuses, the
/// ledger, the lock, and the stat cache that hashing consults and fills. An executor lends
/// its own ([`crate::run::executor::Executor::keys`]).
pub struct Keys<'k> {
    /// The project root, which dependency and output paths are relative to.
    pub root: &'k Path,
    pub campaign: &'k Campaign,
    /// `dossier.yaml`: its `env:` variables and table markers.
    pub config: &'k RootConfig,
    /// For the digests of frozen preregistrations.
    pub ledger: &'k Ledger,
    /// Effective statuses, which the keys of audits and tables hold.
    pub statuses: &'k Statuses,
    /// What the last successful executions produced, with their keys.
    pub lock: &'k Lock,
    /// Stat identities of files already hashed, consulted and filled.
    pub stat: &'k mut StatCache,
}

impl Keys<'_> {
    /// The number of stage `id`.
    fn index_of(&self, id: &str) -> Option<usize> {
        self.campaign.stages.iter().position(|s| s.id == id)
    }

    /// Hashes the inputs of `stage` as they are now. `Err` names a dependency that cannot be
    /// hashed: missing (and produced by no stage, or by one that has not run), or a symlink.
    pub fn inputs(
        &mut self,
        stage: &Stage,
        env: &BTreeMap<String, String>,
    ) -> Result<Inputs, (String, HashError)> {
        let mut deps = BTreeMap::new();
        for dep in &stage.deps {
            let d = hashing::hash_path(&self.root.join(dep), false, self.stat)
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
            StageKind::Table | StageKind::Figure => crate::render::table::shown_params(
                self.root,
                self.campaign,
                stage,
                self.statuses,
                self.ledger,
                &self.config.markers,
            ),
            _ => stage.params.clone().unwrap_or(serde_json::Value::Null),
        };
        let prereg_digest = prereg_digest(stage, self.ledger);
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
            freezes: freezes_of(stage),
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
    pub fn reasons(&mut self, stage: &Stage, inputs: &Inputs) -> Vec<Reason> {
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
            match hashing::hash_path(&path, false, self.stat) {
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
            if e.prereg_digest != prereg_digest(stage, self.ledger)
                && let Some(p) = &stage.prereg
            {
                return Reason::PreregChanged { prereg: p.clone() };
            }
        }
        Reason::FormatChanged
    }

    /// The key stage `s` has now (what `dossier exec` checks against the key it was sent).
    pub fn key_of(&mut self, s: usize) -> Result<String, String> {
        let env = env_values(self.config);
        let campaign = self.campaign;
        self.inputs(&campaign.stages[s], &env)
            .map(|i| i.key)
            .map_err(|(dep, e)| format!("dependency `{dep}` {e}"))
    }
}

/// Why parameters changed: for a table, each prediction and decision entry, and the run
/// statuses, splits or markers it shows, that differ from what it showed; anything else is
/// `params changed`.
fn params_reasons(old: &serde_json::Value, new: &serde_json::Value) -> Vec<Reason> {
    let (Some(o), Some(n)) = (old.as_object(), new.as_object()) else {
        return vec![Reason::ParamsChanged];
    };
    let null = serde_json::Value::Null;
    let mut out = Vec::new();
    let shown = ["predictions", "runs", "splits", "markers", "ledger"];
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
    out.extend(decision_reasons(
        o.get("ledger").unwrap_or(&null),
        n.get("ledger").unwrap_or(&null),
    ));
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

/// Each decision row of the `ledger` global that is new, changed or gone between what a table
/// showed (`old`) and what it would show (`new`), by entry hash.
fn decision_reasons(old: &serde_json::Value, new: &serde_json::Value) -> Vec<Reason> {
    if old == new {
        return Vec::new();
    }
    let rows = |v: &serde_json::Value| -> Vec<serde_json::Value> {
        v.as_array().cloned().unwrap_or_default()
    };
    let (ro, rn) = (rows(old), rows(new));
    let text =
        |r: &serde_json::Value, k: &str| r.get(k).and_then(|x| x.as_str()).unwrap_or("").to_owned();
    let name = |r: &serde_json::Value| {
        format!(
            "{} (`{} {}`)",
            r.get("seq").and_then(|s| s.as_u64()).unwrap_or(0),
            text(r, "kind"),
            text(r, "id")
        )
    };
    let mut out = Vec::new();
    for r in &rn {
        let change = match ro.iter().find(|q| text(q, "hash") == text(r, "hash")) {
            None => "is new",
            Some(q) if q.get("affects") != r.get("affects") => "affects other stages",
            Some(q) if q != r => "shows another title",
            Some(_) => continue,
        };
        out.push(Reason::DecisionChanged {
            entry: name(r),
            change: change.to_owned(),
        });
    }
    for q in ro
        .iter()
        .filter(|q| !rn.iter().any(|r| text(r, "hash") == text(q, "hash")))
    {
        out.push(Reason::DecisionChanged {
            entry: name(q),
            change: "is no longer in the ledger".to_owned(),
        });
    }
    if out.is_empty() {
        out.push(Reason::ShownChanged {
            what: "the ledger's decision entries".to_owned(),
        });
    }
    out
}

/// The command a stage's key hashes and its records name: a run's shell command; for an audit
/// or a table, dossier's own computation: its version, the kind or template, and the revision
/// of that code (an audit kind's, or the renderer's).
pub fn command(stage: &Stage) -> String {
    let version = env!("CARGO_PKG_VERSION");
    match &stage.work {
        Work::Run { cmd } => cmd.clone(),
        Work::Audit { kind } => {
            format!("dossier {version} audit {kind} r{}", kind.spec().revision)
        }
        Work::Table { template } => format!(
            "dossier {version} table {template} r{}",
            crate::render::table::REVISION
        ),
        Work::Figure { template } => format!(
            "dossier {version} figure {template} r{}",
            crate::render::table::REVISION
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn row(seq: u64, kind: &str, id: &str, affects: &[&str]) -> serde_json::Value {
        json!({"seq": seq, "kind": kind, "id": id, "title": "t", "affects": affects,
               "hash": format!("{seq:064x}")})
    }

    #[test]
    fn a_table_showing_the_ledger_names_each_decision_that_is_new_changed_or_gone() {
        let old = json!({"ledger": [row(1, "freeze", "plan", &["train"]), row(2, "amend", "fix", &["a"])]});
        let new = json!({"ledger": [row(1, "freeze", "plan", &["train", "eval"]), row(4, "freeze", "other", &[])]});
        let said: Vec<String> = params_reasons(&old, &new)
            .iter()
            .map(ToString::to_string)
            .collect();
        assert_eq!(
            said,
            [
                "ledger entry 1 (`freeze plan`) affects other stages",
                "ledger entry 4 (`freeze other`) is new",
                "ledger entry 2 (`amend fix`) is no longer in the ledger",
            ]
        );
        // Rows alike but reordered: still said, never silently up to date.
        let swapped = json!({"ledger": [row(2, "amend", "fix", &["a"]), row(1, "freeze", "plan", &["train"])]});
        let said = params_reasons(&old, &swapped);
        assert_eq!(
            said,
            [Reason::ShownChanged {
                what: "the ledger's decision entries".to_owned()
            }]
        );
    }
}
