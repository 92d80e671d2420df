//! `archive/checklist.yaml`: the reproducibility statement as checkable items.
//!
//! Format:
//!
//! ```yaml
//! items:
//!   - id: prereg-texts
//!     text: The pre-registration and amendment texts are released.
//!     require: [preregistrations, amendments, "prereg/*.md"]
//! ```
//!
//! Each `require` entry is either a kind ([`KINDS`]), which must be present in the archive, or
//! a glob (relative to the project root, `*` within one path component, `**` across them),
//! which must match at least one archived file. An item is satisfied when every entry is.

use serde::Deserialize;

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

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checklist {
    pub items: Vec<Item>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Item {
    pub id: String,
    pub text: String,
    #[serde(default)]
    pub require: Vec<String>,
}

/// What the archive holds, as the checklist's kinds see it.
#[derive(Debug, Clone, Default)]
pub struct Present {
    /// Payload paths relative to the project root.
    pub files: Vec<String>,
    /// How many of each kind are present.
    pub kinds: std::collections::BTreeMap<&'static str, usize>,
}

/// The verdict on one item: what of its `require` is missing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Verdict {
    pub id: String,
    pub text: String,
    pub missing: Vec<String>,
    /// What each requirement found, in the order required.
    pub evidence: Vec<Evidence>,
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

/// How many matching files [`Evidence`] names.
pub const EXAMPLES: usize = 8;

/// Parses the checklist; checks ids are unique and every glob compiles.
pub fn parse(text: &str) -> Result<Checklist, String> {
    let list: Checklist = crate::project::yaml::parse(text).map_err(|e| match e.loc {
        Some(loc) => format!("{CHECKLIST}:{}:{}: {}", loc.line, loc.col, e.message),
        None => format!("{CHECKLIST}: {}", e.message),
    })?;
    let mut seen = std::collections::BTreeSet::new();
    for item in &list.items {
        if !seen.insert(item.id.as_str()) {
            return Err(format!("{CHECKLIST}: item `{}` is listed twice", item.id));
        }
        for r in &item.require {
            if !KINDS.contains(&r.as_str())
                && let Err(e) = globset::Glob::new(r)
            {
                return Err(format!(
                    "{CHECKLIST}: item `{}`: invalid glob `{r}`: {}",
                    item.id,
                    e.kind()
                ));
            }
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
            let missing = evidence
                .iter()
                .filter(|e| e.count == 0)
                .map(|e| e.require.clone())
                .collect();
            Verdict {
                id: item.id.clone(),
                text: item.text.clone(),
                missing,
                evidence,
            }
        })
        .collect()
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
        };
        let v = evaluate(&list, &present);
        assert!(v[0].missing.is_empty());
        // `*` stays inside one component, so `*.md` does not match `prereg/x.md`.
        assert_eq!(v[1].missing, vec!["seals".to_owned(), "*.md".to_owned()]);
        assert_eq!(v[0].evidence[0].count, 1);
        assert_eq!(v[0].evidence[1].files, vec!["prereg/x.md".to_owned()]);
    }

    #[test]
    fn duplicate_ids_and_bad_globs_are_refused() {
        assert!(parse("items:\n  - {id: a, text: t}\n  - {id: a, text: u}\n").is_err());
        assert!(parse("items:\n  - {id: a, text: t, require: [\"a[\"]}\n").is_err());
        assert!(parse("items:\n  - {id: a, txt: t}\n").is_err());
    }
}
