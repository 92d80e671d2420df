//! Matrix expansion: one declaration, many stages.
//!
//! Stages are produced as the cartesian product of the value lists, the first-declared variable
//! varying slowest and each list in its declared order; that order is the "matrix-declaration
//! order" that `out()` lists follow.

use std::collections::{BTreeMap, HashSet};

use crate::base::diagnostic::{Diagnostic, name_list};
use crate::base::source::{FileId, Sp};
use crate::project::ids::{is_valid_matrix_key, is_valid_matrix_string};
use crate::project::manifest::{Matrix, MatrixValue};

/// Names a matrix variable may not take, because templates define them.
pub const RESERVED: [&str; 8] = [
    "params",
    "outs",
    "deps",
    "split",
    "out",
    "artifact",
    "freeze_seed",
    "loop",
];

/// The most stages a campaign expands to, in all (the benchmark validates 20,000 in well under
/// a second; a million stages take about a gigabyte).
pub const MAX_STAGES: usize = 1_000_000;

/// Expands `matrix` of declaration `what` (e.g. "run `retrain`") into at most `room` stages.
/// Without a matrix there is one stage with no variables. On any problem, returns no stage and
/// reports every problem.
pub fn expand(
    matrix: Option<&Sp<Matrix>>,
    what: &str,
    file: FileId,
    diags: &mut Vec<Diagnostic>,
    room: usize,
) -> Option<Vec<BTreeMap<String, MatrixValue>>> {
    let Some(matrix) = matrix else {
        return Some(vec![BTreeMap::new()]);
    };
    let mut ok = true;
    if matrix.value.is_empty() {
        diags.push(
            Diagnostic::at(format!("empty matrix in {what}"), file, matrix.loc)
                .with_hint("give each variable a list of values, or remove `matrix`"),
        );
        return None;
    }
    for (key, values) in matrix.value.iter() {
        if !is_valid_matrix_key(&key.value) {
            ok = false;
            diags.push(
                Diagnostic::at(
                    format!("invalid matrix variable `{}` in {what}", key.value),
                    file,
                    key.loc,
                )
                .with_hint("matrix variables are template variables: use `[a-z_][a-z0-9_]*`"),
            );
        } else if RESERVED.contains(&key.value.as_str()) {
            ok = false;
            diags.push(
                Diagnostic::at(
                    format!(
                        "matrix variable `{}` in {what} shadows a template name",
                        key.value
                    ),
                    file,
                    key.loc,
                )
                .with_hint(format!("reserved names are {}", name_list(RESERVED, 7))),
            );
        }
        if values.value.is_empty() {
            ok = false;
            diags.push(
                Diagnostic::at(
                    format!(
                        "matrix variable `{}` of {what} has an empty list",
                        key.value
                    ),
                    file,
                    values.loc,
                )
                .with_hint("an empty list expands to no stage at all; give at least one value"),
            );
        }
        let mut seen: HashSet<&MatrixValue> = HashSet::with_capacity(values.value.len());
        for v in &values.value {
            if let MatrixValue::Str(s) = &v.value
                && !is_valid_matrix_string(s)
            {
                ok = false;
                diags.push(
                    Diagnostic::at(
                        format!(
                            "matrix value `{s}` of `{}` in {what} is not valid in an id",
                            key.value
                        ),
                        file,
                        v.loc,
                    )
                    .with_hint("string matrix values use `[a-z0-9_.-]`; convert in the command"),
                );
            }
            if !seen.insert(&v.value) {
                ok = false;
                diags.push(Diagnostic::at(
                    format!(
                        "matrix value `{}` of `{}` in {what} is listed twice",
                        v.value, key.value
                    ),
                    file,
                    v.loc,
                ));
            }
        }
    }
    if !ok {
        return None;
    }
    // Counted before anything is expanded: a few lines of YAML can ask for billions.
    let count = matrix
        .value
        .iter()
        .try_fold(1usize, |n, (_, values)| n.checked_mul(values.value.len()));
    if count.is_none_or(|n| n > room) {
        let n = count.map_or_else(|| "more than 2^64".to_owned(), |n| n.to_string());
        diags.push(
            Diagnostic::at(
                format!(
                    "the matrix of {what} expands to {n} stages, more than the {MAX_STAGES} a campaign may have in all"
                ),
                file,
                matrix.loc,
            )
            .with_hint("split the study into campaigns, or list fewer values"),
        );
        return None;
    }
    let mut out: Vec<BTreeMap<String, MatrixValue>> = vec![BTreeMap::new()];
    for (key, values) in matrix.value.iter() {
        let mut next = Vec::with_capacity(out.len() * values.value.len());
        for base in &out {
            for v in &values.value {
                let mut vars = base.clone();
                vars.insert(key.value.clone(), v.value.clone());
                next.push(vars);
            }
        }
        out = next;
    }
    Some(out)
}
