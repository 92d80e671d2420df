//! Ids, expanded stage ids and matrix variable names.
//!
//! Ids match `[a-z0-9][a-z0-9_.-]*`. A matrix expands a declaration `name` into stages
//! `name@k1=v1,k2=v2` with the keys sorted, so an expanded id is canonical whatever order the
//! matrix was written in.

use std::collections::BTreeMap;

use crate::project::manifest::MatrixValue;

/// The id pattern, as a JSON Schema / regex pattern.
pub const ID_PATTERN: &str = "^[a-z0-9][a-z0-9_.-]*$";

/// An id or an expanded id (`name@k=v,...`), or a template producing one: no whitespace,
/// except inside `{{ ... }}`.
pub const ID_PATTERN_LOOSE: &str = "^(?:[^\\s{]|\\{\\{[^}]*\\}\\}|\\{[^\\s{])+$";

/// Whether `id` is a valid declaration id.
pub fn is_valid_id(id: &str) -> bool {
    let mut chars = id.chars();
    match chars.next() {
        Some(c) if c.is_ascii_lowercase() || c.is_ascii_digit() => {}
        _ => return false,
    }
    chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || matches!(c, '_' | '.' | '-'))
}

/// Whether `name` is a valid matrix variable: it becomes a template variable, so it must be an
/// identifier (`[a-z_][a-z0-9_]*`).
pub fn is_valid_matrix_key(name: &str) -> bool {
    let mut chars = name.chars();
    match chars.next() {
        Some(c) if c.is_ascii_lowercase() || c == '_' => {}
        _ => return false,
    }
    chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

/// Whether a string matrix value may appear in an expanded id.
pub fn is_valid_matrix_string(value: &str) -> bool {
    !value.is_empty()
        && value
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || matches!(c, '_' | '.' | '-'))
}

/// The expanded id of `name` under `vars`: `name` alone without variables, else
/// `name@k1=v1,k2=v2` with keys sorted.
pub fn stage_id(name: &str, vars: &BTreeMap<String, MatrixValue>) -> String {
    if vars.is_empty() {
        return name.to_owned();
    }
    let mut id = String::with_capacity(name.len() + 8 * vars.len());
    id.push_str(name);
    id.push('@');
    for (i, (k, v)) in vars.iter().enumerate() {
        if i > 0 {
            id.push(',');
        }
        id.push_str(k);
        id.push('=');
        id.push_str(&v.to_string());
    }
    id
}

/// Longest file name most file systems accept, less room for an extension (`.jsonl`, `.json`).
const MAX_NAME: usize = 240;

/// A stage id as the stem of a file named after it (its records, an audit's result): the id
/// itself, or, for an id too long for a file name, its first 200 bytes and a hash of the whole.
pub fn file_stem(stage: &str) -> String {
    if stage.len() <= MAX_NAME {
        return stage.to_owned();
    }
    let mut cut = 200;
    while !stage.is_char_boundary(cut) {
        cut -= 1;
    }
    let hash = blake3::hash(stage.as_bytes()).to_hex();
    format!("{}-{}", &stage[..cut], &hash[..16])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids() {
        assert!(is_valid_id("retrain"));
        assert!(is_valid_id("act-c50.v2_x"));
        assert!(is_valid_id("0abc"));
        assert!(!is_valid_id("Retrain"));
        assert!(!is_valid_id("-x"));
        assert!(!is_valid_id("a b"));
        assert!(!is_valid_id("a@b"));
        assert!(!is_valid_id(""));
    }

    #[test]
    fn stage_ids_sort_keys() {
        let mut vars = BTreeMap::new();
        vars.insert("seed".to_owned(), MatrixValue::Int(3));
        vars.insert("arm".to_owned(), MatrixValue::Str("act".into()));
        assert_eq!(stage_id("retrain", &vars), "retrain@arm=act,seed=3");
        assert_eq!(stage_id("retrain", &BTreeMap::new()), "retrain");
    }
}
