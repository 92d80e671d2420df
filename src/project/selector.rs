//! Selectors: names for sets of expanded stage ids.
//!
//! `name@k=PATTERN,...` matches an expanded id key by key; each PATTERN is a glob on that key's
//! value (`{1,2,3}` alternation allowed); keys left out match any value; `name@*` or `name`
//! alone matches every expansion. The name part may itself be a glob (`sweep-*`). Because the
//! patterns apply per key, `retrain@seed=1*` never matches across keys.

use std::collections::BTreeMap;

use globset::{GlobBuilder, GlobMatcher};

use crate::project::manifest::MatrixValue;

/// A parsed selector.
#[derive(Clone, Debug)]
pub struct Selector {
    pub text: String,
    pub name: Pattern,
    pub keys: Vec<(String, Pattern)>,
}

/// A glob, or a literal when it has no glob character (the common, fast case).
#[derive(Clone, Debug)]
pub enum Pattern {
    Exact(String),
    Glob(GlobMatcher),
}

impl Pattern {
    fn parse(text: &str) -> Result<Pattern, String> {
        if !has_glob_chars(text) {
            return Ok(Pattern::Exact(text.to_owned()));
        }
        GlobBuilder::new(text)
            .literal_separator(false)
            .build()
            .map(|g| Pattern::Glob(g.compile_matcher()))
            .map_err(|e| format!("invalid pattern `{text}`: {}", e.kind()))
    }

    pub fn matches(&self, value: &str) -> bool {
        match self {
            Pattern::Exact(s) => s == value,
            Pattern::Glob(g) => g.is_match(value),
        }
    }

    pub fn exact(&self) -> Option<&str> {
        match self {
            Pattern::Exact(s) => Some(s),
            Pattern::Glob(_) => None,
        }
    }
}

fn has_glob_chars(s: &str) -> bool {
    s.contains(['*', '?', '[', '{'])
}

impl Selector {
    /// Parses `text`; the error is a message fragment (`invalid selector ...`).
    pub fn parse(text: &str) -> Result<Selector, String> {
        let (name, rest) = match text.split_once('@') {
            Some((n, r)) => (n, Some(r)),
            None => (text, None),
        };
        if name.is_empty() {
            return Err(format!(
                "invalid selector `{text}`: no declaration name before `@`"
            ));
        }
        let name = Pattern::parse(name)?;
        let mut keys = Vec::new();
        match rest {
            None | Some("*") => {}
            Some("") => {
                return Err(format!("invalid selector `{text}`: nothing after `@`"));
            }
            Some(rest) => {
                for part in split_top_level(rest) {
                    let Some((k, pat)) = part.split_once('=') else {
                        return Err(format!(
                            "invalid selector `{text}`: `{part}` is not `key=pattern`"
                        ));
                    };
                    if k.is_empty() || pat.is_empty() {
                        return Err(format!(
                            "invalid selector `{text}`: `{part}` is not `key=pattern`"
                        ));
                    }
                    if keys.iter().any(|(seen, _)| seen == k) {
                        return Err(format!("invalid selector `{text}`: key `{k}` given twice"));
                    }
                    keys.push((k.to_owned(), Pattern::parse(pat)?));
                }
            }
        }
        Ok(Selector {
            text: text.to_owned(),
            name,
            keys,
        })
    }

    /// Whether the selector contains a glob character: then `out()` returns a list, otherwise
    /// it must match exactly one stage and returns a path.
    pub fn is_multi(&self) -> bool {
        has_glob_chars(&self.text)
    }

    /// Whether the stage `decl` expanded with `vars` is selected.
    pub fn matches(&self, decl: &str, vars: &BTreeMap<String, MatrixValue>) -> bool {
        self.name.matches(decl)
            && self.keys.iter().all(|(k, pat)| match vars.get(k) {
                Some(v) => pat.matches(&v.to_string()),
                None => false,
            })
    }

    /// Keys of this selector that `vars` lacks (a selector typo, reported with did-you-mean).
    pub fn unknown_keys<'a>(&'a self, vars: &BTreeMap<String, MatrixValue>) -> Vec<&'a str> {
        self.keys
            .iter()
            .filter(|(k, _)| !vars.contains_key(k))
            .map(|(k, _)| k.as_str())
            .collect()
    }
}

/// Splits `k=a,k2={1,2}` at commas outside braces and brackets.
fn split_top_level(s: &str) -> Vec<&str> {
    let mut parts = Vec::new();
    let mut depth = 0i32;
    let mut start = 0;
    for (i, c) in s.char_indices() {
        match c {
            '{' | '[' => depth += 1,
            '}' | ']' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&s[start..]);
    parts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(pairs: &[(&str, MatrixValue)]) -> BTreeMap<String, MatrixValue> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect()
    }

    #[test]
    fn alternation_is_not_split_into_keys() {
        let s = Selector::parse("retrain@seed={1,2,3}").unwrap();
        assert_eq!(s.keys.len(), 1);
        for (seed, want) in [(1, true), (3, true), (4, false), (11, false)] {
            assert_eq!(
                s.matches("retrain", &vars(&[("seed", MatrixValue::Int(seed))])),
                want
            );
        }
    }

    #[test]
    fn patterns_never_match_across_keys() {
        let s = Selector::parse("retrain@seed=1*").unwrap();
        let v = vars(&[
            ("arm", MatrixValue::Str("1x".into())),
            ("seed", MatrixValue::Int(2)),
        ]);
        assert!(!s.matches("retrain", &v));
        let v = vars(&[
            ("arm", MatrixValue::Str("a".into())),
            ("seed", MatrixValue::Int(12)),
        ]);
        assert!(s.matches("retrain", &v));
    }

    #[test]
    fn bare_name_and_star_match_every_expansion() {
        let v = vars(&[("seed", MatrixValue::Int(7))]);
        assert!(Selector::parse("retrain").unwrap().matches("retrain", &v));
        assert!(Selector::parse("retrain@*").unwrap().matches("retrain", &v));
        assert!(!Selector::parse("retrain").unwrap().matches("retrain2", &v));
        assert!(Selector::parse("re*").unwrap().matches("retrain2", &v));
    }

    #[test]
    fn malformed_selectors_are_refused() {
        assert!(Selector::parse("@x=1").is_err());
        assert!(Selector::parse("a@").is_err());
        assert!(Selector::parse("a@seed").is_err());
        assert!(Selector::parse("a@seed=1,seed=2").is_err());
    }
}

/// The expanded stages a selector can name, indexed for fast lookup: a selector whose keys are
/// all literal and cover the declaration's matrix is one hash lookup, so a fleet of 20,000
/// stages that each name one peer validates in linear time.
#[derive(Debug, Default)]
pub struct StageIndex {
    entries: Vec<(String, BTreeMap<String, MatrixValue>)>,
    by_decl: std::collections::HashMap<String, Vec<usize>>,
    by_id: std::collections::HashMap<String, usize>,
    decl_names: Vec<String>,
}

/// Why a selector selected nothing.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NoMatch {
    pub hint: Option<String>,
}

impl StageIndex {
    /// Adds a stage; returns its position in the index.
    pub fn push(&mut self, decl: &str, vars: BTreeMap<String, MatrixValue>) -> usize {
        let i = self.entries.len();
        let id = crate::project::ids::stage_id(decl, &vars);
        self.by_id.insert(id, i);
        let list = self.by_decl.entry(decl.to_owned()).or_default();
        if list.is_empty() {
            self.decl_names.push(decl.to_owned());
        }
        list.push(i);
        self.entries.push((decl.to_owned(), vars));
        i
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// The matrix variables of position `i`.
    pub fn vars(&self, i: usize) -> &BTreeMap<String, MatrixValue> {
        &self.entries[i].1
    }

    /// The expanded id of position `i`.
    pub fn stage_id(&self, i: usize) -> String {
        let (decl, vars) = &self.entries[i];
        crate::project::ids::stage_id(decl, vars)
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The positions `sel` selects, in index (declaration) order, or why there are none.
    pub fn select(&self, sel: &Selector) -> Result<Vec<usize>, NoMatch> {
        let candidates: Vec<usize> = match sel.name.exact() {
            Some(name) => match self.by_decl.get(name) {
                Some(list) => {
                    if let Some(i) = self.exact_lookup(name, sel, list) {
                        return Ok(vec![i]);
                    }
                    list.clone()
                }
                None => {
                    return Err(NoMatch {
                        hint: crate::base::diagnostic::did_you_mean(
                            name,
                            self.decl_names.iter().map(String::as_str),
                        ),
                    });
                }
            },
            None => (0..self.entries.len())
                .filter(|&i| sel.name.matches(&self.entries[i].0))
                .collect(),
        };
        let hits: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&i| sel.matches(&self.entries[i].0, &self.entries[i].1))
            .collect();
        if !hits.is_empty() {
            return Ok(hits);
        }
        // Explain: a key that no candidate has is most likely a typo.
        if let Some(&first) = candidates.first() {
            let (decl, vars) = &self.entries[first];
            if let Some(key) = sel.unknown_keys(vars).first() {
                let known: Vec<&str> = vars.keys().map(String::as_str).collect();
                let hint = match crate::base::diagnostic::did_you_mean(key, known.iter().copied()) {
                    Some(dym) => format!("`{key}` is not a matrix variable of `{decl}`; {dym}"),
                    None if known.is_empty() => format!("`{decl}` has no matrix"),
                    None => format!(
                        "`{key}` is not a matrix variable of `{decl}`, whose variables are {}",
                        crate::base::diagnostic::name_list(known, 8)
                    ),
                };
                return Err(NoMatch { hint: Some(hint) });
            }
            let ids: Vec<String> = candidates.iter().map(|&i| self.stage_id(i)).collect();
            return Err(NoMatch {
                hint: Some(format!(
                    "`{decl}` expands to {}",
                    crate::base::diagnostic::name_list(ids.iter().map(String::as_str), 4)
                )),
            });
        }
        Err(NoMatch { hint: None })
    }

    fn exact_lookup(&self, name: &str, sel: &Selector, list: &[usize]) -> Option<usize> {
        let first = *list.first()?;
        let vars = &self.entries[first].1;
        if sel.keys.len() != vars.len() {
            return None;
        }
        let mut keys: BTreeMap<String, MatrixValue> = BTreeMap::new();
        for (k, p) in &sel.keys {
            keys.insert(k.clone(), MatrixValue::Str(p.exact()?.to_owned()));
        }
        let id = crate::project::ids::stage_id(name, &keys);
        self.by_id.get(&id).copied()
    }
}
