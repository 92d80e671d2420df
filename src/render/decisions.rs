//! The `ledger` global of a table: one row per decision entry of `dossier.ledger` (`freeze`,
//! `amend`, `invalidate`, `record`, `seal`, `unseal`; never the bookkeeping kinds `checkpoint`,
//! `sign` and `timestamp`), each with its date, kind, id, title or reason (from the entry's
//! declaration), what it affects (resolved against the campaign, written compactly) and the
//! entry's hash.
//!
//! The rows are what a table reading `ledger` shows, so they are its parameter in the lock
//! ([`crate::render::table::shown_params`]): a new decision makes it stale, and a checkpoint,
//! signature or time-stamp (appended after every run) does not.

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::Value;

use crate::ledger::chain::{Kind, Ledger};
use crate::project::campaign::{Campaign, Stage, StageKind};
use crate::project::manifest::MatrixValue;
use crate::project::selector::Selector;

/// The ledger kinds that are decisions (rows of the `ledger` global), in the order the ledger
/// commands name them.
pub const DECISION_KINDS: [Kind; 6] = [
    Kind::Freeze,
    Kind::Amend,
    Kind::Invalidate,
    Kind::Record,
    Kind::Seal,
    Kind::Unseal,
];

/// One decision entry, as a table shows it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct DecisionRow {
    /// The entry's sequence number.
    pub seq: u64,
    pub kind: &'static str,
    pub id: String,
    /// The entry's `at` (UTC, RFC 3339).
    pub at: String,
    /// Its UTC day, `YYYY-MM-DD`.
    pub date: String,
    /// A preregistration's title, an amendment's or invalidation's reason, an artifact's
    /// declared status (empty for a seal, whose entry records no purpose).
    pub title: String,
    /// What it affects, compactly: the runs and audits a preregistration governs (then the
    /// external artifacts declared under it, by id), the runs an
    /// amendment's or invalidation's selectors select (a declaration with the matrix values
    /// selected, `redirect@budget={200,400}`), the file a record or seal names.
    pub affects: Vec<String>,
    /// The entry's hash: sha256 of its line in `dossier.ledger`.
    pub hash: String,
}

/// Whether entries of `kind` are rows of the `ledger` global.
pub fn is_decision(kind: Kind) -> bool {
    DECISION_KINDS.contains(&kind)
}

/// The decision rows of `ledger`, in ledger order, resolved against campaign `c`.
pub fn rows(c: &Campaign, ledger: &Ledger) -> Vec<DecisionRow> {
    let mut seal_paths: BTreeMap<&str, String> = BTreeMap::new();
    let mut out = Vec::new();
    for e in &ledger.entries {
        if !is_decision(e.kind) {
            continue;
        }
        let decl = e.body.get("declaration").unwrap_or(&Value::Null);
        let text = |key: &str| decl.get(key).and_then(Value::as_str).unwrap_or("");
        let path = e
            .body
            .get("path")
            .and_then(Value::as_str)
            .map(str::to_owned);
        // Only what the entry itself holds: a seal entry records its file, not the manifest's
        // `purpose`, and a cell whose provenance is the entry must not show a manifest's text.
        let purpose = || text("purpose").to_owned();
        let (title, affects) = match e.kind {
            Kind::Freeze => {
                // The runs the freeze committed, when it says (a run an amendment declared
                // later is the amendment's, not the preregistration's as frozen).
                let committed: Option<Vec<&str>> = e
                    .body
                    .get("commits")
                    .and_then(|x| x.get("stages"))
                    .and_then(Value::as_array)
                    .map(|l| l.iter().filter_map(Value::as_str).collect());
                let governed: Vec<&Stage> = c
                    .stages
                    .iter()
                    .filter(|s| s.prereg.as_deref() == Some(e.id.as_str()))
                    .filter(|s| matches!(s.kind(), StageKind::Run | StageKind::Audit))
                    .filter(|s| {
                        s.kind() != StageKind::Run
                            || committed
                                .as_ref()
                                .is_none_or(|l| l.contains(&s.id.as_str()))
                    })
                    .collect();
                let mut affects = compact(&governed);
                // The external artifacts declared under it: recorded against its freeze.
                affects.extend(
                    c.decisions
                        .artifacts
                        .iter()
                        .filter(|(_, a)| a.prereg.as_deref() == Some(e.id.as_str()))
                        .map(|(id, _)| id.clone()),
                );
                (text("title").to_owned(), affects)
            }
            Kind::Amend | Kind::Invalidate => {
                let key = if e.kind == Kind::Amend {
                    "affects"
                } else {
                    "runs"
                };
                let selectors: Vec<Selector> = decl
                    .get(key)
                    .and_then(Value::as_array)
                    .into_iter()
                    .flatten()
                    .filter_map(Value::as_str)
                    .filter_map(|s| Selector::parse(s).ok())
                    .collect();
                let selected: Vec<&Stage> = c
                    .stages
                    .iter()
                    .filter(|s| s.kind() == StageKind::Run)
                    .filter(|s| selectors.iter().any(|sel| sel.matches(&s.decl, &s.vars)))
                    .collect();
                (text("reason").to_owned(), compact(&selected))
            }
            Kind::Record => {
                let mut title = text("status").to_owned();
                if !text("prereg").is_empty() {
                    title.push_str(&format!(", under {}", text("prereg")));
                }
                if !text("blind_to").is_empty() {
                    title.push_str(&format!(", blind to {}", text("blind_to")));
                }
                (title, path.into_iter().collect())
            }
            Kind::Seal => {
                if let Some(p) = &path {
                    seal_paths.insert(&e.id, p.clone());
                }
                (purpose(), path.into_iter().collect())
            }
            _ => {
                // An unseal names its seal; the file is the seal's.
                let p = seal_paths.get(e.id.as_str()).cloned().or_else(|| {
                    c.decisions
                        .seals
                        .get(&e.id)
                        .and_then(|d| d.files.first().cloned())
                });
                (purpose(), p.into_iter().collect())
            }
        };
        out.push(DecisionRow {
            seq: e.seq,
            kind: e.kind.as_str(),
            id: e.id.clone(),
            date: day(&e.at),
            at: e.at.clone(),
            title,
            affects,
            hash: e.hash(),
        });
    }
    out
}

/// The rows as the `ledger` global (and parameter) holds them.
pub fn rows_value(c: &Campaign, ledger: &Ledger) -> Value {
    serde_json::to_value(rows(c, ledger)).unwrap_or(Value::Null)
}

/// The UTC day of an RFC 3339 time (`at` itself when it is not one).
fn day(at: &str) -> String {
    match humantime::parse_rfc3339(at) {
        Ok(t) => humantime::format_rfc3339(t)
            .to_string()
            .chars()
            .take(10)
            .collect(),
        Err(_) => at.to_owned(),
    }
}

/// Stages written compactly, one item per declaration (in the order they come): a stage
/// without a matrix by its name; a declaration whose selected expansions differ in one matrix
/// key by `name@key={v1,v2}` (the other keys written `key=v`; three or more consecutive
/// integers as `a..b`); any other by its expanded ids.
pub fn compact(stages: &[&Stage]) -> Vec<String> {
    let mut groups: Vec<(&str, Vec<&Stage>)> = Vec::new();
    let mut at: BTreeMap<&str, usize> = BTreeMap::new();
    for s in stages {
        match at.get(s.decl.as_str()) {
            Some(&i) => groups[i].1.push(s),
            None => {
                at.insert(&s.decl, groups.len());
                groups.push((&s.decl, vec![s]));
            }
        }
    }
    let mut out = Vec::new();
    for (decl, list) in groups {
        if list.len() == 1 {
            out.push(list[0].id.clone());
            continue;
        }
        let keys: Vec<&String> = list[0].vars.keys().collect();
        let same_keys = list.iter().all(|s| s.vars.keys().eq(keys.iter().copied()));
        let varying: Vec<&String> = keys
            .iter()
            .copied()
            .filter(|k| list.iter().any(|s| s.vars.get(*k) != list[0].vars.get(*k)))
            .collect();
        let distinct = {
            let mut seen: Vec<&MatrixValue> = Vec::new();
            let mut set = std::collections::BTreeSet::new();
            for s in &list {
                if let Some(v) = varying.first().and_then(|k| s.vars.get(*k))
                    && set.insert(v)
                {
                    seen.push(v);
                }
            }
            seen
        };
        if !same_keys || varying.len() != 1 || distinct.len() != list.len() {
            out.extend(list.iter().map(|s| s.id.clone()));
            continue;
        }
        let parts: Vec<String> = keys
            .iter()
            .map(|k| {
                if *k == varying[0] {
                    format!("{k}={{{}}}", values(&distinct))
                } else {
                    let v = list[0].vars.get(*k).map(ToString::to_string);
                    format!("{k}={}", v.unwrap_or_default())
                }
            })
            .collect();
        out.push(format!("{decl}@{}", parts.join(",")));
    }
    out
}

/// Matrix values, comma-separated: integers sorted, with three or more consecutive ones as
/// `a..b`; strings in the order given.
fn values(vs: &[&MatrixValue]) -> String {
    let ints: Option<Vec<i64>> = vs
        .iter()
        .map(|v| match v {
            MatrixValue::Int(i) => Some(*i),
            MatrixValue::Str(_) => None,
        })
        .collect();
    let Some(mut ints) = ints else {
        let s: Vec<String> = vs.iter().map(ToString::to_string).collect();
        return s.join(",");
    };
    ints.sort_unstable();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < ints.len() {
        let mut j = i;
        while j + 1 < ints.len() && ints[j].checked_add(1) == Some(ints[j + 1]) {
            j += 1;
        }
        if j >= i + 2 {
            parts.push(format!("{}..{}", ints[i], ints[j]));
        } else {
            parts.extend(ints[i..=j].iter().map(ToString::to_string));
        }
        i = j + 1;
    }
    parts.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::project::campaign::Work;

    fn stage(decl: &str, vars: &[(&str, MatrixValue)]) -> Stage {
        let vars: BTreeMap<String, MatrixValue> = vars
            .iter()
            .map(|(k, v)| ((*k).to_owned(), v.clone()))
            .collect();
        Stage {
            id: crate::project::ids::stage_id(decl, &vars),
            decl: decl.to_owned(),
            work: Work::Run { cmd: String::new() },
            vars,
            file: crate::base::source::FileId(0),
            loc: Default::default(),
            status: None,
            prereg: None,
            deps: Vec::new(),
            outs: BTreeMap::new(),
            out_locs: BTreeMap::new(),
            after: Default::default(),
            splits: Default::default(),
            params: None,
            fields: BTreeMap::new(),
            blind_to: None,
            globals: Default::default(),
            resources: None,
            freeze_seeds: BTreeMap::new(),
        }
    }

    #[test]
    fn stages_are_written_one_item_per_declaration_with_their_matrix_values() {
        use MatrixValue::{Int, Str};
        let s = [
            stage("build", &[]),
            stage("train", &[("seed", Int(3))]),
            stage("train", &[("seed", Int(1))]),
            stage("train", &[("seed", Int(2))]),
            stage("train", &[("seed", Int(7))]),
            stage(
                "sweep",
                &[("lr", Str("0.5".into())), ("opt", Str("sgd".into()))],
            ),
            stage(
                "sweep",
                &[("lr", Str("1.5".into())), ("opt", Str("sgd".into()))],
            ),
            stage("grid", &[("a", Int(1)), ("b", Int(1))]),
            stage("grid", &[("a", Int(2)), ("b", Int(2))]),
            stage("one", &[("k", Int(4))]),
        ];
        let refs: Vec<&Stage> = s.iter().collect();
        assert_eq!(
            compact(&refs),
            [
                "build",
                "train@seed={1..3,7}",
                "sweep@lr={0.5,1.5},opt=sgd",
                "grid@a=1,b=1",
                "grid@a=2,b=2",
                "one@k=4",
            ]
        );
        assert_eq!(values(&[&Int(1), &Int(2)]), "1,2");
        assert_eq!(
            values(&[&Int(i64::MAX), &Int(i64::MAX - 1)]),
            format!("{},{}", i64::MAX - 1, i64::MAX)
        );
    }

    #[test]
    fn the_day_is_the_utc_day_of_the_entry() {
        assert_eq!(day("2026-12-16T23:59:59.5Z"), "2026-12-16");
        assert_eq!(day("not a time"), "not a time");
    }
}
