//! What the ledger holds frozen of a campaign, with amendments applied.
//!
//! Freezing a preregistration commits, besides its own declaration and files, the declarations
//! of every run that names it and of every audit its prediction rules read; an amendment's
//! freeze commits the declarations of the runs it affects, of the audits the (amended) rules
//! read, and new versions of files (`files:`); amendment and invalidation selectors are frozen
//! as the expanded ids they matched then ([`commits`]). [`governed`] folds a preregistration's
//! freeze and its frozen amendments, in ledger order, into the one form of each run, audit and
//! file that the campaign must still have — the reference R2 compares against — and remembers
//! which entry committed it, so that what an amendment changed is marked amended.

use std::collections::{BTreeMap, BTreeSet};

use crate::ledger::chain::{Commits, Entry, Kind, Ledger};
use crate::project::campaign::{Campaign, Decision, StageKind};

/// What a freeze of decision `id` (of `kind`) commits to now, besides its declaration and files.
pub fn commits(c: &Campaign, kind: Kind, id: &str, d: &Decision) -> Commits {
    let ids = |stages: &mut dyn Iterator<Item = usize>| -> Vec<String> {
        let set: BTreeSet<&str> = stages.map(|i| c.stages[i].id.as_str()).collect();
        set.into_iter().map(str::to_owned).collect()
    };
    let decls = |stages: &[String]| -> BTreeMap<String, serde_json::Value> {
        let by_id: BTreeMap<&str, &str> = c
            .stages
            .iter()
            .map(|s| (s.id.as_str(), s.decl.as_str()))
            .collect();
        stages
            .iter()
            .filter_map(|s| by_id.get(s.as_str()))
            .filter_map(|name| {
                c.decisions
                    .runs
                    .get(*name)
                    .map(|v| ((*name).to_owned(), v.clone()))
            })
            .collect()
    };
    let audits = |names: &mut dyn Iterator<Item = &String>| -> BTreeMap<String, serde_json::Value> {
        names
            .filter_map(|n| c.decisions.audits.get(n).map(|v| (n.clone(), v.clone())))
            .collect()
    };
    // The splits the committed runs and audits use, by hash.
    let splits = |stages: &[String], audits: &BTreeMap<String, serde_json::Value>| {
        let ids: BTreeSet<&str> = stages.iter().map(String::as_str).collect();
        c.stages
            .iter()
            .filter(|s| {
                ids.contains(s.id.as_str())
                    || (s.kind() == StageKind::Audit && audits.contains_key(&s.decl))
            })
            .flat_map(|s| s.splits.iter())
            .filter_map(|name| c.splits.get(name).map(|sp| (name.clone(), sp.hash.clone())))
            .collect::<BTreeMap<String, String>>()
    };
    let with_splits = |mut commits: Commits| {
        commits.splits = splits(&commits.stages, &commits.audits);
        commits
    };
    match kind {
        Kind::Freeze => {
            let stages = ids(&mut c
                .stages
                .iter()
                .enumerate()
                .filter(|(_, s)| s.kind() == StageKind::Run && s.prereg.as_deref() == Some(id))
                .map(|(i, _)| i));
            with_splits(Commits {
                runs: decls(&stages),
                stages,
                audits: audits(&mut d.rule_audits.iter()),
                ..Commits::default()
            })
        }
        Kind::Amend => {
            let stages = ids(&mut d.selects.iter().copied());
            let prereg_rules = d
                .prereg
                .as_deref()
                .and_then(|p| c.decisions.preregs.get(p))
                .map(|p| p.rule_audits.clone())
                .unwrap_or_default();
            with_splits(Commits {
                runs: decls(&stages),
                stages,
                audits: audits(&mut prereg_rules.iter().chain(d.rule_audits.iter())),
                ..Commits::default()
            })
        }
        _ => Commits {
            stages: ids(&mut d.selects.iter().copied()),
            ..Commits::default()
        },
    }
}

/// Which entry committed a form: the preregistration's freeze, or an amendment (by id).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct By {
    pub seq: u64,
    pub at: String,
    /// `None`: the preregistration's own freeze; `Some(id)`: amendment `id` (or, when `seq` is
    /// 0, the amendment being frozen now).
    pub amendment: Option<String>,
    /// It differs from what the preregistration's freeze committed (or that had none).
    pub changed: bool,
}

impl By {
    /// `\`P\` was frozen at T (ledger entry N)` or `amendment \`A\` committed it at T (…)`.
    pub fn describe(&self, prereg: &str) -> String {
        match (&self.amendment, self.seq) {
            (Some(a), 0) => format!("amendment `{a}` commits it now"),
            (Some(a), _) => format!(
                "amendment `{a}` committed it at {} (ledger entry {})",
                self.at, self.seq
            ),
            (None, _) => format!(
                "preregistration `{prereg}` was frozen at {} (ledger entry {})",
                self.at, self.seq
            ),
        }
    }
}

/// A preregistration's frozen forms, amendments applied.
#[derive(Clone, Debug)]
pub struct Governed<'a> {
    /// The preregistration's freeze entry.
    pub freeze: &'a Entry,
    /// The freeze predates committed declarations: only its own declaration and files can be
    /// checked.
    pub legacy: bool,
    pub runs: BTreeMap<String, (serde_json::Value, By)>,
    pub stages: BTreeSet<String>,
    pub audits: BTreeMap<String, (serde_json::Value, By)>,
    /// Split name → (hash, by).
    pub splits: BTreeMap<String, (String, By)>,
    /// Path → (sha256, by).
    pub files: BTreeMap<String, (String, By)>,
    /// The plan in force: entry name → (count, by).
    pub plan: BTreeMap<String, (serde_json::Value, By)>,
    /// The frozen amendments of this preregistration, in ledger order.
    pub amendments: Vec<&'a Entry>,
}

/// An amendment about to be frozen, whose forms count as committed while its own freeze is
/// being checked.
#[derive(Clone, Debug)]
pub struct Pending {
    pub id: String,
    pub prereg: String,
    pub commits: Commits,
    pub files: BTreeMap<String, String>,
    pub plan: Option<serde_json::Value>,
}

/// Every frozen preregistration's forms, its frozen amendments (and `pending`) applied in
/// ledger order.
pub fn governed<'a>(
    c: &Campaign,
    ledger: &'a Ledger,
    pending: Option<&Pending>,
) -> BTreeMap<String, Governed<'a>> {
    let mut out = BTreeMap::new();
    for pid in c.decisions.preregs.keys() {
        let Some(freeze) = ledger.frozen(pid).filter(|e| e.kind == Kind::Freeze) else {
            continue;
        };
        let commits = freeze.commits();
        let by = By {
            seq: freeze.seq,
            at: freeze.at.clone(),
            amendment: None,
            changed: false,
        };
        let mut g = Governed {
            freeze,
            legacy: commits.is_none(),
            runs: BTreeMap::new(),
            stages: BTreeSet::new(),
            audits: BTreeMap::new(),
            splits: BTreeMap::new(),
            files: BTreeMap::new(),
            plan: BTreeMap::new(),
            amendments: Vec::new(),
        };
        let commits = commits.unwrap_or_default();
        for (k, v) in commits.runs {
            g.runs.insert(k, (v, by.clone()));
        }
        g.stages.extend(commits.stages);
        for (k, v) in commits.audits {
            g.audits.insert(k, (v, by.clone()));
        }
        for (k, v) in commits.splits {
            g.splits.insert(k, (v, by.clone()));
        }
        for (k, v) in freeze.files() {
            g.files.insert(k, (v, by.clone()));
        }
        if let Some(serde_json::Value::Object(plan)) =
            freeze.body.get("declaration").and_then(|d| d.get("plan"))
        {
            for (k, v) in plan {
                g.plan.insert(k.clone(), (v.clone(), by.clone()));
            }
        }
        // The amendments of this preregistration, frozen, in ledger order; then `pending`.
        let amends: Vec<&Entry> = ledger
            .entries
            .iter()
            .filter(|e| e.kind == Kind::Amend)
            .filter(|e| {
                e.body
                    .get("declaration")
                    .and_then(|d| d.get("amends"))
                    .and_then(|a| a.as_str())
                    == Some(pid.as_str())
            })
            .collect();
        for e in &amends {
            let by = By {
                seq: e.seq,
                at: e.at.clone(),
                amendment: Some(e.id.clone()),
                changed: false,
            };
            let plan = e
                .body
                .get("declaration")
                .and_then(|d| d.get("plan"))
                .cloned();
            apply(
                &mut g,
                e.commits().unwrap_or_default(),
                e.files(),
                plan,
                &by,
            );
        }
        g.amendments = amends;
        if let Some(p) = pending.filter(|p| &p.prereg == pid) {
            let by = By {
                seq: 0,
                at: String::new(),
                amendment: Some(p.id.clone()),
                changed: false,
            };
            apply(
                &mut g,
                p.commits.clone(),
                p.files.clone(),
                p.plan.clone(),
                &by,
            );
        }
        out.insert(pid.clone(), g);
    }
    out
}

/// Lays an amendment's commitments over a preregistration's forms.
fn apply(
    g: &mut Governed<'_>,
    commits: Commits,
    files: BTreeMap<String, String>,
    plan: Option<serde_json::Value>,
    by: &By,
) {
    let original = g.freeze.commits().unwrap_or_default();
    let original_files = g.freeze.files();
    for (k, v) in commits.runs {
        let changed = original.runs.get(&k) != Some(&v);
        g.runs.insert(
            k,
            (
                v,
                By {
                    changed,
                    ..by.clone()
                },
            ),
        );
    }
    g.stages.extend(commits.stages);
    for (k, v) in commits.audits {
        let changed = original.audits.get(&k) != Some(&v);
        g.audits.insert(
            k,
            (
                v,
                By {
                    changed,
                    ..by.clone()
                },
            ),
        );
    }
    for (k, v) in commits.splits {
        let changed = original.splits.get(&k) != Some(&v);
        g.splits.insert(
            k,
            (
                v,
                By {
                    changed,
                    ..by.clone()
                },
            ),
        );
    }
    for (k, v) in files {
        let changed = original_files.get(&k) != Some(&v);
        g.files.insert(
            k,
            (
                v,
                By {
                    changed,
                    ..by.clone()
                },
            ),
        );
    }
    if let Some(serde_json::Value::Object(plan)) = plan {
        for (k, v) in plan {
            g.plan.insert(
                k,
                (
                    v,
                    By {
                        changed: true,
                        ..by.clone()
                    },
                ),
            );
        }
    }
}

/// The stages a decision selects: for a frozen amendment or invalidation whose entry holds the
/// expanded ids, those (as far as the campaign still has them); else what its selectors match
/// now.
pub fn selected(c: &Campaign, ledger: &Ledger, id: &str, d: &Decision) -> Vec<usize> {
    match ledger.frozen(id).and_then(Entry::commits) {
        Some(commits) => {
            let frozen: BTreeSet<&str> = commits.stages.iter().map(String::as_str).collect();
            c.stages
                .iter()
                .enumerate()
                .filter(|(_, s)| frozen.contains(s.id.as_str()))
                .map(|(i, _)| i)
                .collect()
        }
        None => d.selects.clone(),
    }
}
