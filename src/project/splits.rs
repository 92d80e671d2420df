//! Splits: episode identity sets, by value.
//!
//! Episode ids are non-negative integers, kept sorted and unique; a split's hash is the blake3
//! of its ids in ascending numeric order, as canonical decimal strings joined by `\n`.
//! Evaluation is pure: file contents come through a reader closure.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use crate::base::diagnostic::{Diagnostic, did_you_mean, name_list};
use crate::base::rng::PortableRng;
use crate::base::source::{FileId, Loc, Sp};
use crate::project::manifest::SplitDecl;

/// The most ids a split may hold (ten million): a split is materialized, and a hostile
/// manifest (`range: [0, 18446744073709551615]`) must end in an error, not in an allocation.
pub const MAX_IDS: u64 = 10_000_000;

/// The most ids all the splits of a project may hold together (fifty million).
pub const MAX_TOTAL_IDS: u64 = 50_000_000;

/// An evaluated split.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Split {
    /// Sorted, unique.
    pub ids: Vec<u64>,
    /// blake3 (hex) of the ids joined by `\n`.
    pub hash: String,
}

impl Split {
    pub fn new(ids: Vec<u64>) -> Split {
        let mut hasher = blake3::Hasher::new();
        let mut buf = String::new();
        for (i, id) in ids.iter().enumerate() {
            buf.clear();
            if i > 0 {
                buf.push('\n');
            }
            let _ = write!(buf, "{id}");
            hasher.update(buf.as_bytes());
        }
        Split {
            hash: hasher.finalize().to_hex().to_string(),
            ids,
        }
    }

    pub fn contains(&self, id: u64) -> bool {
        self.ids.binary_search(&id).is_ok()
    }

    /// The ids of this split that are (`true`) or are not (`false`) in `other`.
    pub fn ids_in(&self, other: &Split, inside: bool) -> BTreeSet<u64> {
        self.ids
            .iter()
            .copied()
            .filter(|&id| other.contains(id) == inside)
            .collect()
    }

    /// The ids one per line, as written to `.dossier/splits/NAME.txt`.
    pub fn listing(&self) -> String {
        let mut out = String::with_capacity(self.ids.len() * 4);
        for id in &self.ids {
            let _ = writeln!(out, "{id}");
        }
        out
    }
}

/// One split declaration with the file it came from.
pub struct SplitInput<'a> {
    pub name: &'a Sp<String>,
    pub decl: &'a Sp<SplitDecl>,
    pub file: FileId,
}

/// Reads a split's `file:` source (a project-relative path) into text.
pub type Reader<'a> = dyn Fn(&str) -> Result<String, String> + 'a;

/// Evaluates every split, then checks every assertion; returns what could be computed and every
/// problem found.
pub fn evaluate(
    inputs: &[SplitInput<'_>],
    read: &Reader<'_>,
) -> (BTreeMap<String, Split>, Vec<Diagnostic>) {
    let mut ev = Evaluator {
        inputs,
        by_name: inputs
            .iter()
            .enumerate()
            .map(|(i, s)| (s.name.value.as_str(), i))
            .collect(),
        state: vec![State::Todo; inputs.len()],
        stack: Vec::new(),
        read,
        diags: Vec::new(),
        total: 0,
    };
    for i in 0..inputs.len() {
        ev.eval(i);
    }
    let mut done = BTreeMap::new();
    for (i, state) in ev.state.iter().enumerate() {
        if let State::Done(split) = state {
            done.insert(inputs[i].name.value.clone(), split.clone());
        }
    }
    let mut diags = ev.diags;
    for input in inputs {
        check_assertions(input, &done, &mut diags);
    }
    (done, diags)
}

#[derive(Clone)]
enum State {
    Todo,
    InProgress,
    Done(Split),
    Failed,
}

struct Evaluator<'a, 'r> {
    inputs: &'a [SplitInput<'a>],
    by_name: BTreeMap<&'a str, usize>,
    state: Vec<State>,
    stack: Vec<usize>,
    read: &'r Reader<'r>,
    diags: Vec<Diagnostic>,
    /// Ids held by the splits evaluated so far.
    total: u64,
}

const OPERATIONS: [&str; 7] = [
    "range",
    "ids",
    "file",
    "union",
    "intersect",
    "minus",
    "sample",
];

impl<'a> Evaluator<'a, '_> {
    fn eval(&mut self, i: usize) -> Option<Split> {
        match &self.state[i] {
            State::Done(s) => return Some(s.clone()),
            State::Failed => return None,
            State::InProgress => {
                let start = self.stack.iter().position(|&j| j == i).unwrap_or(0);
                let mut cycle: Vec<&str> = self.stack[start..]
                    .iter()
                    .map(|&j| self.inputs[j].name.value.as_str())
                    .collect();
                cycle.push(&self.inputs[i].name.value);
                let input = &self.inputs[i];
                self.diags.push(Diagnostic::at(
                    format!(
                        "splits refer to each other in a cycle: {}",
                        cycle.join(" -> ")
                    ),
                    input.file,
                    input.name.loc,
                ));
                for &j in &self.stack[start..] {
                    self.state[j] = State::Failed;
                }
                return None;
            }
            State::Todo => {}
        }
        self.state[i] = State::InProgress;
        self.stack.push(i);
        let mut result = self.compute(i);
        self.stack.pop();
        if let Some(s) = &result {
            self.total += s.ids.len() as u64;
            if self.total > MAX_TOTAL_IDS {
                let input = &self.inputs[i];
                self.diags.push(
                    Diagnostic::at(
                        format!(
                            "the splits up to `{}` hold {} ids, more than the {MAX_TOTAL_IDS} a project's splits may hold together",
                            input.name.value, self.total
                        ),
                        input.file,
                        input.name.loc,
                    ),
                );
                self.state[i] = State::Failed;
                result = None;
            }
        }
        if matches!(self.state[i], State::InProgress) {
            self.state[i] = match &result {
                Some(s) => State::Done(s.clone()),
                None => State::Failed,
            };
        }
        result
    }

    /// The split named by `r`, evaluating it first; reports an unknown name.
    fn reference(&mut self, from: usize, r: &Sp<String>) -> Option<Split> {
        match self.by_name.get(r.value.as_str()) {
            Some(&j) => self.eval(j),
            None => {
                let input = &self.inputs[from];
                let names = self.by_name.keys().copied();
                self.diags.push(
                    Diagnostic::at(
                        format!(
                            "unknown split `{}` in split `{}`",
                            r.value, input.name.value
                        ),
                        input.file,
                        r.loc,
                    )
                    .with_hint_opt(did_you_mean(&r.value, names)),
                );
                None
            }
        }
    }

    fn references(&mut self, from: usize, refs: &Sp<Vec<Sp<String>>>) -> Option<Vec<Split>> {
        let mut out = Vec::new();
        let mut ok = true;
        for r in &refs.value {
            match self.reference(from, r) {
                Some(s) => out.push(s),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn error(&mut self, i: usize, loc: Loc, message: String) -> Option<Split> {
        self.diags
            .push(Diagnostic::at(message, self.inputs[i].file, loc));
        None
    }

    fn compute(&mut self, i: usize) -> Option<Split> {
        let input = &self.inputs[i];
        let d = &input.decl.value;
        let name = &input.name.value;
        let given: Vec<(&str, Loc)> = [
            d.range.as_ref().map(|x| ("range", x.loc)),
            d.ids.as_ref().map(|x| ("ids", x.loc)),
            d.file.as_ref().map(|x| ("file", x.loc)),
            d.union.as_ref().map(|x| ("union", x.loc)),
            d.intersect.as_ref().map(|x| ("intersect", x.loc)),
            d.minus.as_ref().map(|x| ("minus", x.loc)),
            d.sample.as_ref().map(|x| ("sample", x.loc)),
        ]
        .into_iter()
        .flatten()
        .collect();
        match given.as_slice() {
            [] => {
                self.diags.push(
                    Diagnostic::at(
                        format!("split `{name}` declares no operation"),
                        input.file,
                        input.name.loc,
                    )
                    .with_hint(format!("give exactly one of {}", name_list(OPERATIONS, 7))),
                );
                return None;
            }
            [_] => {}
            [(first, _), (second, loc), ..] => {
                let msg = format!("split `{name}` declares both `{first}` and `{second}`");
                self.diags
                    .push(Diagnostic::at(msg, input.file, *loc).with_hint(
                        "a split is exactly one operation; declare another split for the rest",
                    ));
                return None;
            }
        }
        if let Some(range) = &d.range {
            let [a, b] = range.value[..] else {
                return self.error(
                    i,
                    range.loc,
                    format!("`range` of split `{name}` must be two numbers `[start, end]`"),
                );
            };
            if a > b {
                return self.error(
                    i,
                    range.loc,
                    format!("`range` of split `{name}` is empty or reversed: {a} > {b}"),
                );
            }
            if b - a > MAX_IDS || self.total + (b - a) > MAX_TOTAL_IDS {
                return self.error(
                    i,
                    range.loc,
                    format!(
                        "`range` of split `{name}` holds {} ids, more than a split may hold ({MAX_IDS}, and {MAX_TOTAL_IDS} for all of a project's splits together)",
                        b - a
                    ),
                );
            }
            return Some(Split::new((a..b).collect()));
        }
        if let Some(ids) = &d.ids {
            return self.unique(i, ids.loc, ids.value.clone(), "`ids`");
        }
        if let Some(file) = &d.file {
            let text = match (self.read)(&file.value) {
                Ok(t) => t,
                Err(e) => {
                    return self.error(
                        i,
                        file.loc,
                        format!("cannot read `{}` (split `{name}`): {e}", file.value),
                    );
                }
            };
            let mut ids = Vec::new();
            for (n, line) in text.lines().enumerate() {
                let line = line.trim();
                if line.is_empty() || line.starts_with('#') {
                    continue;
                }
                match parse_id(line) {
                    Some(_) if ids.len() as u64 >= MAX_IDS => {
                        return self.error(
                            i,
                            file.loc,
                            format!(
                                "`{}` (split `{name}`) lists more than the {MAX_IDS} ids a split may hold",
                                file.value
                            ),
                        );
                    }
                    Some(id) => ids.push(id),
                    None => {
                        return self.error(
                            i,
                            file.loc,
                            format!(
                                "`{}:{}` (split `{name}`): expected an episode id (a non-negative integer), found `{line}`",
                                file.value,
                                n + 1
                            ),
                        );
                    }
                }
            }
            return self.unique(i, file.loc, ids, &format!("`{}`", file.value));
        }
        if let Some(refs) = &d.union {
            let sets = self.references(i, refs)?;
            let all: BTreeSet<u64> = sets.iter().flat_map(|s| s.ids.iter().copied()).collect();
            if all.len() as u64 > MAX_IDS {
                return self.error(
                    i,
                    refs.loc,
                    format!(
                        "the union of split `{name}` holds {} ids, more than the {MAX_IDS} a split may hold",
                        all.len()
                    ),
                );
            }
            return Some(Split::new(all.into_iter().collect()));
        }
        for (op, refs, keep_common) in [
            ("intersect", &d.intersect, true),
            ("minus", &d.minus, false),
        ] {
            let Some(refs) = refs else { continue };
            let sets = self.references(i, refs)?;
            let Some((first, rest)) = sets.split_first() else {
                return self.error(i, refs.loc, format!("`{op}` of split `{name}` is empty"));
            };
            // intersect keeps the first split's ids found in all others; minus, those in none.
            let ids = first
                .ids
                .iter()
                .copied()
                .filter(|id| {
                    if keep_common {
                        rest.iter().all(|s| s.contains(*id))
                    } else {
                        !rest.iter().any(|s| s.contains(*id))
                    }
                })
                .collect();
            return Some(Split::new(ids));
        }
        if let Some(sample) = &d.sample {
            let from = self.reference(i, &sample.value.from)?;
            let n = sample.value.n.value;
            if n > from.ids.len() as u64 {
                return self.error(
                    i,
                    sample.value.n.loc,
                    format!(
                        "split `{name}` samples {n} ids from `{}`, which has only {}",
                        sample.value.from.value,
                        from.ids.len()
                    ),
                );
            }
            let mut rng = PortableRng::new(sample.value.seed.value);
            let mut ids: Vec<u64> = rng
                .sample_indices(from.ids.len(), n as usize)
                .into_iter()
                .map(|k| from.ids[k])
                .collect();
            ids.sort_unstable();
            return Some(Split::new(ids));
        }
        None
    }

    fn unique(&mut self, i: usize, loc: Loc, mut ids: Vec<u64>, what: &str) -> Option<Split> {
        ids.sort_unstable();
        let dups: BTreeSet<u64> = ids
            .windows(2)
            .filter(|w| w[0] == w[1])
            .map(|w| w[0])
            .collect();
        if !dups.is_empty() {
            let name = &self.inputs[i].name.value;
            return self.error(
                i,
                loc,
                format!(
                    "{what} of split `{name}` lists {} more than once",
                    id_list(&dups)
                ),
            );
        }
        Some(Split::new(ids))
    }
}

/// Parses a canonical-or-not decimal id (`007` is 7); `None` for anything else.
fn parse_id(s: &str) -> Option<u64> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

fn check_assertions(
    input: &SplitInput<'_>,
    done: &BTreeMap<String, Split>,
    diags: &mut Vec<Diagnostic>,
) {
    let d = &input.decl.value;
    let name = &input.name.value;
    let Some(split) = done.get(name) else { return };
    if let Some(size) = &d.size
        && split.ids.len() as u64 != size.value
    {
        diags.push(Diagnostic::at(
            format!(
                "split `{name}` has {} ids, but `size` asserts {}",
                split.ids.len(),
                size.value
            ),
            input.file,
            size.loc,
        ));
    }
    for other in d.disjoint_from.iter().flatten() {
        match done.get(&other.value) {
            Some(o) => {
                let shared = split.ids_in(o, true);
                if !shared.is_empty() {
                    diags.push(Diagnostic::at(
                        format!(
                            "splits `{name}` and `{}` are not disjoint: both contain {}",
                            other.value,
                            id_list(&shared)
                        ),
                        input.file,
                        other.loc,
                    ));
                }
            }
            None => unknown_assertion_ref(input, other, done, diags),
        }
    }
    if let Some(sup) = &d.subset_of {
        match done.get(&sup.value) {
            Some(o) => {
                let extra = split.ids_in(o, false);
                if !extra.is_empty() {
                    diags.push(Diagnostic::at(
                        format!(
                            "split `{name}` is not a subset of `{}`: {} not in `{}`",
                            sup.value,
                            id_list_verb(&extra),
                            sup.value
                        ),
                        input.file,
                        sup.loc,
                    ));
                }
            }
            None => unknown_assertion_ref(input, sup, done, diags),
        }
    }
}

fn unknown_assertion_ref(
    input: &SplitInput<'_>,
    r: &Sp<String>,
    done: &BTreeMap<String, Split>,
    diags: &mut Vec<Diagnostic>,
) {
    // A split that failed to evaluate was already reported; only a name nobody declared is new.
    if done.contains_key(&r.value) {
        return;
    }
    diags.push(
        Diagnostic::at(
            format!(
                "unknown split `{}` in split `{}`",
                r.value, input.name.value
            ),
            input.file,
            r.loc,
        )
        .with_hint_opt(did_you_mean(&r.value, done.keys().map(String::as_str))),
    );
}

/// `id 3` / `ids 3, 7, 12 and 9 more` (the first five).
fn id_list(ids: &BTreeSet<u64>) -> String {
    let shown: Vec<String> = ids.iter().take(5).map(u64::to_string).collect();
    let more = ids.len().saturating_sub(5);
    let word = if ids.len() == 1 { "id" } else { "ids" };
    if more > 0 {
        format!("{word} {} and {more} more", shown.join(", "))
    } else {
        format!("{word} {}", shown.join(", "))
    }
}

fn id_list_verb(ids: &BTreeSet<u64>) -> String {
    let verb = if ids.len() == 1 { "is" } else { "are" };
    format!("{} {verb}", id_list(ids))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_is_blake3_of_sorted_decimal_ids() {
        let s = Split::new(vec![2, 10, 17]);
        assert_eq!(s.hash, blake3::hash(b"2\n10\n17").to_hex().to_string());
        assert_eq!(
            Split::new(vec![]).hash,
            blake3::hash(b"").to_hex().to_string()
        );
    }

    #[test]
    fn ids_parse_canonically() {
        assert_eq!(parse_id("17"), Some(17));
        assert_eq!(parse_id("017"), Some(17));
        assert_eq!(parse_id("-1"), None);
        assert_eq!(parse_id("1.0"), None);
    }
}
