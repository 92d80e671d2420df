//! Ledger cells: the `entry` filter turns a field of a row of the `ledger` global into an
//! [`EntryCell`], which remembers the ledger entry it came from, so the sidecar gives the cell
//! the entry's hash (sha256 of its line) as its provenance, the way an audit cell carries its
//! result's hash.
//!
//! `{{ row | entry("title") }}` writes the field escaped for LaTeX; a list (`affects`) is
//! joined with `, `, and `{{ row | entry("affects", 3) }}` shows at most three items and then
//! `and N more`. The row is looked up by its `seq` among the rows the renderer was given, so a
//! cell never shows text or a hash that is not the entry's.

use std::collections::BTreeMap;
use std::sync::Arc;

use minijinja::value::{Object, ObjectRepr, Value};
use minijinja::{Error, ErrorKind};

use super::format;
use super::sidecar::{Emitted, Shown};

/// A field of one decision entry, as the formatter writes it.
#[derive(Debug)]
pub struct EntryCell {
    pub seq: u64,
    /// The entry's hash.
    pub hash: String,
    pub field: String,
    /// The LaTeX written (escaped).
    pub text: String,
}

impl Object for EntryCell {
    fn repr(self: &Arc<Self>) -> ObjectRepr {
        ObjectRepr::Plain
    }

    fn render(self: &Arc<Self>, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

impl EntryCell {
    /// What the formatter records of it.
    pub fn emitted(&self) -> Emitted {
        Emitted {
            audit: None,
            fields: vec![self.field.clone()],
            filter: Some("entry"),
            status: None,
            hash: Some(self.hash.clone()),
            shown: Shown::Value,
            reason: None,
            text: self.text.clone(),
            marker: None,
            plot: None,
            entry: Some(self.seq),
        }
    }
}

/// The rows of the `ledger` global by `seq`, as the `entry` filter looks them up.
pub fn by_seq(rows: &serde_json::Value) -> BTreeMap<u64, serde_json::Value> {
    rows.as_array()
        .into_iter()
        .flatten()
        .filter_map(|r| Some((r.get("seq")?.as_u64()?, r.clone())))
        .collect()
}

/// The `entry` filter over `rows` (the `ledger` global as given to the renderer, [`by_seq`]).
pub fn entry(
    rows: &BTreeMap<u64, serde_json::Value>,
    row: &Value,
    field: &str,
    most: Option<usize>,
) -> Result<Value, Error> {
    let not_a_row = || {
        Error::new(
            ErrorKind::InvalidOperation,
            "`entry` takes a row of the `ledger` global",
        )
    };
    let seq = row
        .get_attr("seq")
        .ok()
        .and_then(|s| u64::try_from(s).ok())
        .ok_or_else(not_a_row)?;
    let found = rows.get(&seq).ok_or_else(not_a_row)?;
    let hash = found
        .get("hash")
        .and_then(serde_json::Value::as_str)
        .unwrap_or_default()
        .to_owned();
    let text = match found.get(field) {
        Some(serde_json::Value::String(s)) => format::escape(s),
        Some(serde_json::Value::Number(n)) => format::plain_number(n),
        Some(serde_json::Value::Array(items)) => {
            let items: Vec<String> = items
                .iter()
                .map(|i| format::escape(i.as_str().unwrap_or_default()))
                .collect();
            match most {
                Some(n) if items.len() > n => format!(
                    "{}{}and {} more",
                    items[..n].join(", "),
                    if n == 0 { "" } else { ", " },
                    items.len() - n
                ),
                _ => items.join(", "),
            }
        }
        _ => {
            return Err(Error::new(
                ErrorKind::InvalidOperation,
                format!(
                    "a row of `ledger` has no field `{field}`: it has seq, kind, id, at, date, \
                     title, affects and hash"
                ),
            ));
        }
    };
    Ok(Value::from_object(EntryCell {
        seq,
        hash,
        field: field.to_owned(),
        text,
    }))
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use crate::render::latex::{TableInput, render};

    fn rows() -> serde_json::Value {
        serde_json::json!([{"seq": 4, "kind": "amend", "id": "a_b", "at": "2026-01-02T03:04:05Z",
            "date": "2026-01-02", "title": "50% & more", "affects": ["x@k={1,2}", "y", "z"],
            "hash": "ab"}])
    }

    fn with(source: &str) -> Result<crate::render::latex::Rendered, String> {
        let audits = BTreeMap::new();
        let markers = BTreeMap::new();
        let mut input = TableInput::new("t", source, &audits, &markers);
        input.ledger = rows();
        render(&input).map_err(|e| e.to_string())
    }

    #[test]
    fn an_entry_cell_is_escaped_capped_and_carries_the_entry() {
        let r = with(
            "{% for r in ledger %}{{ r | entry(\"title\") }}|{{ r | entry(\"affects\", 2) }}|\
             {{ r | entry(\"affects\") }}|{{ r | entry(\"seq\") }}{% endfor %}",
        )
        .unwrap();
        assert_eq!(
            r.tex,
            "50\\% \\& more|x@k=\\{1,2\\}, y, and 1 more|x@k=\\{1,2\\}, y, z|4\n"
        );
        assert_eq!(r.sidecar.cells.len(), 4);
        for c in &r.sidecar.cells {
            assert_eq!(
                (c.entry, c.hash.as_deref(), c.filter),
                (Some(4), Some("ab"), Some("entry"))
            );
        }
        assert_eq!(r.placeholders, 0);
    }

    #[test]
    fn entry_takes_only_a_row_of_the_ledger_and_one_of_its_fields() {
        let forged = with("{{ {\"seq\": 5, \"title\": \"x\"} | entry(\"title\") }}").unwrap_err();
        assert!(forged.contains("a row of the `ledger` global"), "{forged}");
        let field = with("{{ ledger[0] | entry(\"titel\") }}").unwrap_err();
        assert!(field.contains("has no field `titel`"), "{field}");
    }
}
