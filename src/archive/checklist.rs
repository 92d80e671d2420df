//! `archive/checklist.yaml`: the reproducibility statement as checkable items.
//!
//! Format:
//!
//! ```yaml
//! items:
//!   - id: prereg-texts
//!     text: The pre-registration and amendment texts are released.
//!     require: [preregistrations, amendments, "prereg/*.md"]
//!   - id: splits
//!     text: Every split is released.
//!     every: [splits]
//!   - id: audit-scores
//!     text: The three per-demonstration loss files are released.
//!     require: ["runs/losses/*.csv"]
//!     min: 3
//! ```
//!
//! Each `require` entry is either a kind ([`KINDS`]), which must be present in the archive, or
//! a glob (relative to the project root, `*` within one path component, `**` across them),
//! which must match at least one archived file. Each `every` entry ([`EVERY`]) names a family
//! of things the release must hold all of: what it expects and what of it is missing are
//! computed by the verifier ([`Present::every`]). `min` and `max` bound the item's count
//! ([`Verdict::count`]): the archived files matching any of its globs, each file once, plus
//! the things of each kind it requires. An item is satisfied when every `require` entry
//! matches, nothing any `every` entry expects is missing, and its count is within its bounds.

use std::collections::{BTreeMap, BTreeSet};

use serde::Deserialize;

use crate::base::source::Sp;

/// Where the checklist lives, relative to the project root.
pub const CHECKLIST: &str = "archive/checklist.yaml";

/// The kinds a `require` entry may name.
pub const KINDS: [&str; 8] = [
    "splits",
    "preregistrations",
    "amendments",
    "records",
    "invalidated-runs",
    "seals",
    "tables",
    "audits",
];

/// The families an `every` entry may name (what each expects is documented in
/// `docs/release.md`, and computed by the verifier).
pub const EVERY: [&str; 6] = [
    "splits",
    "confirmatory-runs",
    "artifacts",
    "tables",
    "frozen",
    "preregistrations",
];

/// The parsed checklist.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checklist {
    pub items: Vec<Item>,
}

/// One item: a sentence of the statement and what makes it true.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Item {
    pub id: Sp<String>,
    pub text: String,
    /// Kinds that must be present and globs that must match an archived file.
    #[serde(default)]
    pub require: Vec<Sp<String>>,
    /// Families of things of which every one must be archived ([`EVERY`]).
    #[serde(default)]
    pub every: Vec<Sp<String>>,
    /// The least count allowed ([`Verdict::count`]).
    #[serde(default)]
    pub min: Option<Sp<u64>>,
    /// The greatest count allowed.
    #[serde(default)]
    pub max: Option<Sp<u64>>,
}

/// What one `every` family expects of the archive, as the verifier found it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Expected {
    /// How many things the family expects.
    pub count: usize,
    /// Those not archived, by name (`split dev`, `run train (records)`), in a stable order.
    pub missing: Vec<String>,
}

/// What the archive holds, as the checklist's kinds see it.
#[derive(Debug, Clone, Default)]
pub struct Present {
    /// Payload paths relative to the project root.
    pub files: Vec<String>,
    /// How many of each kind are present.
    pub kinds: BTreeMap<&'static str, usize>,
    /// What each `every` family ([`EVERY`]) expects and what of it is missing.
    pub every: BTreeMap<&'static str, Expected>,
}

/// The verdict on one item: what of its `require` and `every` is missing, and its count.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Verdict {
    pub id: String,
    pub text: String,
    /// The `require` entries that matched nothing, then the names of what the `every`
    /// entries found missing.
    pub missing: Vec<String>,
    /// What each requirement found, in the order required.
    pub evidence: Vec<Evidence>,
    /// What each `every` entry expected and found missing, in the order listed.
    pub every: Vec<EveryEvidence>,
    /// With `min` or `max`: the archived files matching any of the item's globs (each once)
    /// plus the things of each kind it requires.
    pub count: Option<usize>,
    pub min: Option<u64>,
    pub max: Option<u64>,
}

impl Verdict {
    /// Whether the count is within `min` and `max` (true when unbounded).
    pub fn in_bounds(&self) -> bool {
        let n = self.count.unwrap_or(0) as u64;
        self.min.is_none_or(|m| n >= m) && self.max.is_none_or(|m| n <= m)
    }

    /// Nothing missing and the count within its bounds.
    pub fn satisfied(&self) -> bool {
        self.missing.is_empty() && self.in_bounds()
    }

    /// The bound the count breaks, in words (`2 counted, fewer than min 3`), if any.
    pub fn out_of_bounds(&self) -> Option<String> {
        let n = self.count.unwrap_or(0);
        if let Some(m) = self.min
            && (n as u64) < m
        {
            return Some(format!("{n} counted, fewer than min {m}"));
        }
        if let Some(m) = self.max
            && (n as u64) > m
        {
            return Some(format!("{n} counted, more than max {m}"));
        }
        None
    }

    /// Why the item is not satisfied, in words (empty when it is): the `require` entries
    /// that matched nothing, the missing things by name, the bound broken.
    pub fn why(&self) -> String {
        let mut parts = Vec::new();
        let absent: Vec<&Evidence> = self.evidence.iter().filter(|e| e.count == 0).collect();
        if !absent.is_empty() {
            parts.push(format!(
                "nothing archived for {}",
                absent
                    .iter()
                    .map(|e| format!("`{}`", e.require))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        let names: Vec<&str> = self
            .every
            .iter()
            .flat_map(|e| e.missing.iter().map(String::as_str))
            .collect();
        if !names.is_empty() {
            parts.push(format!("missing {}", names.join(", ")));
        }
        parts.extend(self.out_of_bounds());
        parts.join("; ")
    }
}

/// What one requirement of an item found: how many archived files (or things of a kind) it
/// matched, and the first few files.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Evidence {
    pub require: String,
    pub count: usize,
    /// The first [`EXAMPLES`] matching files (none for a kind).
    pub files: Vec<String>,
}

/// What one `every` entry of an item found: how many things it expected, and which of them
/// are missing, by name.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct EveryEvidence {
    pub every: String,
    pub count: usize,
    pub missing: Vec<String>,
}

/// How many matching files [`Evidence`] names.
pub const EXAMPLES: usize = 8;

/// `archive/checklist.yaml:LINE:COL: message`.
fn at(loc: crate::base::source::Loc, message: impl std::fmt::Display) -> String {
    format!("{CHECKLIST}:{}:{}: {message}", loc.line, loc.col)
}

/// Parses the checklist; checks ids are unique, every glob compiles, every `every` entry is
/// known and the bounds are coherent. Errors name `archive/checklist.yaml:LINE:COL`.
pub fn parse(text: &str) -> Result<Checklist, String> {
    let list: Checklist = crate::project::yaml::parse(text).map_err(|e| match e.loc {
        Some(loc) => at(loc, e.message),
        None => format!("{CHECKLIST}: {}", e.message),
    })?;
    let mut seen = BTreeSet::new();
    for item in &list.items {
        let id = item.id.value.as_str();
        if !seen.insert(id) {
            return Err(at(item.id.loc, format!("item `{id}` is listed twice")));
        }
        for r in &item.require {
            if !KINDS.contains(&r.as_str())
                && let Err(e) = globset::Glob::new(r)
            {
                return Err(at(
                    r.loc,
                    format!("item `{id}`: invalid glob `{}`: {}", r.value, e.kind()),
                ));
            }
        }
        let mut families = BTreeSet::new();
        for e in &item.every {
            if !EVERY.contains(&e.as_str()) {
                return Err(at(
                    e.loc,
                    format!(
                        "item `{id}`: unknown `every:` value `{}`; expected one of {}",
                        e.value,
                        EVERY.map(|v| format!("`{v}`")).join(", ")
                    ),
                ));
            }
            if !families.insert(e.as_str()) {
                return Err(at(
                    e.loc,
                    format!("item `{id}`: `every:` lists `{}` twice", e.value),
                ));
            }
        }
        for (name, bound) in [("min", &item.min), ("max", &item.max)] {
            if let Some(b) = bound
                && item.require.is_empty()
            {
                return Err(at(
                    b.loc,
                    format!(
                        "item `{id}`: `{name}` bounds the count of what `require:` matches, and the item requires nothing"
                    ),
                ));
            }
        }
        if let (Some(min), Some(max)) = (&item.min, &item.max)
            && min.value > max.value
        {
            return Err(at(
                min.loc,
                format!(
                    "item `{id}`: `min: {}` is more than `max: {}`: no count satisfies both",
                    min.value, max.value
                ),
            ));
        }
    }
    Ok(list)
}

/// Judges every item against what is present, in the checklist's order.
pub fn evaluate(list: &Checklist, present: &Present) -> Vec<Verdict> {
    list.items
        .iter()
        .map(|item| {
            let evidence: Vec<Evidence> = item.require.iter().map(|r| found(r, present)).collect();
            let every: Vec<EveryEvidence> = item
                .every
                .iter()
                .map(|e| {
                    let x = EVERY
                        .iter()
                        .find(|k| **k == e.as_str())
                        .and_then(|k| present.every.get(k))
                        .cloned()
                        .unwrap_or_default();
                    EveryEvidence {
                        every: e.value.clone(),
                        count: x.count,
                        missing: x.missing,
                    }
                })
                .collect();
            let mut missing: Vec<String> = evidence
                .iter()
                .filter(|e| e.count == 0)
                .map(|e| e.require.clone())
                .collect();
            missing.extend(every.iter().flat_map(|e| e.missing.iter().cloned()));
            let bounded = item.min.is_some() || item.max.is_some();
            Verdict {
                id: item.id.value.clone(),
                text: item.text.clone(),
                missing,
                evidence,
                every,
                count: bounded.then(|| counted(item, present)),
                min: item.min.as_ref().map(|m| m.value),
                max: item.max.as_ref().map(|m| m.value),
            }
        })
        .collect()
}

/// The count `min` and `max` bound: the archived files matching any of the item's globs, each
/// file once, plus the things of each kind the item requires.
fn counted(item: &Item, present: &Present) -> usize {
    let mut kinds = 0;
    let mut set = globset::GlobSetBuilder::new();
    for r in &item.require {
        if let Some(kind) = KINDS.iter().find(|k| **k == r.as_str()) {
            kinds += present.kinds.get(kind).copied().unwrap_or(0);
        } else if let Ok(g) = globset::GlobBuilder::new(r).literal_separator(true).build() {
            set.add(g);
        }
    }
    let files = match set.build() {
        Ok(set) if !set.is_empty() => present.files.iter().filter(|f| set.is_match(f)).count(),
        _ => 0,
    };
    files + kinds
}

/// What `require` finds among what is present.
fn found(require: &str, present: &Present) -> Evidence {
    let evidence = |count, files| Evidence {
        require: require.to_owned(),
        count,
        files,
    };
    if let Some(kind) = KINDS.iter().find(|k| **k == require) {
        return evidence(present.kinds.get(kind).copied().unwrap_or(0), Vec::new());
    }
    let Ok(glob) = globset::GlobBuilder::new(require)
        .literal_separator(true)
        .build()
    else {
        return evidence(0, Vec::new());
    };
    let m = glob.compile_matcher();
    let matched: Vec<&String> = present.files.iter().filter(|f| m.is_match(f)).collect();
    evidence(
        matched.len(),
        matched
            .iter()
            .take(EXAMPLES)
            .map(|f| (*f).clone())
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_are_judged_one_by_one() {
        let list = parse(
            "items:\n  - id: a\n    text: A.\n    require: [splits, \"prereg/*.md\"]\n  - id: b\n    text: B.\n    require: [seals, \"*.md\"]\n",
        )
        .unwrap();
        let present = Present {
            files: vec!["prereg/x.md".to_owned()],
            kinds: [("splits", 1)].into_iter().collect(),
            ..Present::default()
        };
        let v = evaluate(&list, &present);
        assert!(v[0].missing.is_empty());
        assert!(v[0].satisfied());
        // `*` stays inside one component, so `*.md` does not match `prereg/x.md`.
        assert_eq!(v[1].missing, vec!["seals".to_owned(), "*.md".to_owned()]);
        assert_eq!(v[0].evidence[0].count, 1);
        assert_eq!(v[0].evidence[1].files, vec!["prereg/x.md".to_owned()]);
        // Unbounded items count nothing.
        assert_eq!(v[0].count, None);
        assert!(v[0].every.is_empty());
    }

    #[test]
    fn duplicate_ids_and_bad_globs_are_refused() {
        assert!(parse("items:\n  - {id: a, text: t}\n  - {id: a, text: u}\n").is_err());
        assert!(parse("items:\n  - {id: a, text: t, require: [\"a[\"]}\n").is_err());
        assert!(parse("items:\n  - {id: a, txt: t}\n").is_err());
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = parse("items:\n  - id: a\n    text: t\n  - id: a\n    text: u\n").unwrap_err();
        assert_eq!(e, "archive/checklist.yaml:4:9: item `a` is listed twice");
        let e = parse("items:\n  - id: a\n    text: t\n    require: [\"a[\"]\n").unwrap_err();
        assert!(
            e.starts_with("archive/checklist.yaml:4:15: item `a`: invalid glob `a[`"),
            "{e}"
        );
        let e = parse("items:\n  - id: a\n    text: t\n    every: [splits, split]\n").unwrap_err();
        assert_eq!(
            e,
            "archive/checklist.yaml:4:21: item `a`: unknown `every:` value `split`; expected one of `splits`, `confirmatory-runs`, `artifacts`, `tables`, `frozen`, `preregistrations`"
        );
        let e = parse("items:\n  - id: a\n    text: t\n    every: [tables, tables]\n").unwrap_err();
        assert_eq!(
            e,
            "archive/checklist.yaml:4:21: item `a`: `every:` lists `tables` twice"
        );
        let e = parse(
            "items:\n  - id: a\n    text: t\n    require: [\"*.csv\"]\n    min: 3\n    max: 2\n",
        )
        .unwrap_err();
        assert_eq!(
            e,
            "archive/checklist.yaml:5:10: item `a`: `min: 3` is more than `max: 2`: no count satisfies both"
        );
        let e =
            parse("items:\n  - id: a\n    text: t\n    every: [splits]\n    max: 2\n").unwrap_err();
        assert_eq!(
            e,
            "archive/checklist.yaml:5:10: item `a`: `max` bounds the count of what `require:` matches, and the item requires nothing"
        );
        let e = parse("items:\n  - id: a\n    text: t\n    require: [\"*.csv\"]\n    min: -1\n")
            .unwrap_err();
        assert!(e.starts_with("archive/checklist.yaml:5:10: "), "{e}");
        let e = parse("items:\n  - id: a\n    text: t\n    every: splits\n").unwrap_err();
        assert!(e.starts_with("archive/checklist.yaml:4:"), "{e}");
    }

    #[test]
    fn every_reports_its_count_and_what_is_missing() {
        let list = parse(
            "items:\n  - id: a\n    text: A.\n    every: [splits, tables]\n  - id: b\n    text: B.\n    every: [frozen]\n",
        )
        .unwrap();
        let present = Present {
            every: [
                (
                    "splits",
                    Expected {
                        count: 3,
                        missing: vec!["split dev".to_owned()],
                    },
                ),
                (
                    "tables",
                    Expected {
                        count: 2,
                        missing: Vec::new(),
                    },
                ),
                (
                    "frozen",
                    Expected {
                        count: 1,
                        missing: Vec::new(),
                    },
                ),
            ]
            .into_iter()
            .collect(),
            ..Present::default()
        };
        let v = evaluate(&list, &present);
        assert!(!v[0].satisfied());
        assert_eq!(v[0].missing, vec!["split dev".to_owned()]);
        assert_eq!(
            v[0].every,
            vec![
                EveryEvidence {
                    every: "splits".to_owned(),
                    count: 3,
                    missing: vec!["split dev".to_owned()]
                },
                EveryEvidence {
                    every: "tables".to_owned(),
                    count: 2,
                    missing: Vec::new()
                }
            ]
        );
        assert_eq!(v[0].why(), "missing split dev");
        assert!(v[1].satisfied());
        assert_eq!(v[1].why(), "");
    }

    #[test]
    fn min_and_max_bound_distinct_files_plus_kinds() {
        let list = parse(
            "items:\n  - id: three\n    text: T.\n    require: [\"runs/*.csv\", \"runs/a*.csv\"]\n    min: 3\n  - id: two\n    text: T.\n    require: [\"runs/*.csv\"]\n    max: 1\n  - id: kinds\n    text: K.\n    require: [seals, \"runs/a.csv\"]\n    min: 3\n    max: 3\n",
        )
        .unwrap();
        let present = Present {
            files: vec!["runs/a.csv".to_owned(), "runs/b.csv".to_owned()],
            kinds: [("seals", 2)].into_iter().collect(),
            ..Present::default()
        };
        let v = evaluate(&list, &present);
        // `runs/a.csv` matches both globs and is counted once.
        assert_eq!(v[0].count, Some(2));
        assert_eq!((v[0].min, v[0].max), (Some(3), None));
        assert!(v[0].missing.is_empty());
        assert!(!v[0].satisfied());
        assert_eq!(v[0].why(), "2 counted, fewer than min 3");
        assert_eq!(v[1].count, Some(2));
        assert_eq!(v[1].why(), "2 counted, more than max 1");
        // Two seals and one file.
        assert_eq!(v[2].count, Some(3));
        assert!(v[2].satisfied());
    }
}
