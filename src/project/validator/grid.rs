//! The context of a `grid` table, checked before anything runs: the keys of its columns,
//! groups, rows and cells, `best`, `align`, `order` and `format`, that every cell names a
//! declared column, that every audit id is declared, and that the field a column (or a cell)
//! reads is one its audit's kind writes. Otherwise a typo would render as a placeholder, an
//! empty cell or a LaTeX error, found only at `run`.

use std::collections::{BTreeSet, HashMap};

use serde_json::Value;

use super::Validator;
use super::tables::unknown_value_field;
use crate::base::diagnostic::{Diagnostic, did_you_mean};
use crate::base::source::{FileId, Loc};

const COLUMN_KEYS: &[&str] = &[
    "key",
    "header",
    "header_tex",
    "group",
    "group_tex",
    "field",
    "format",
    "align",
    "best",
    "unit",
    "unit_tex",
    "sep",
    "range_sep",
    "notes",
];
const GROUP_KEYS: &[&str] = &["label", "tex", "note", "note_tex", "rows"];
const ROW_KEYS: &[&str] = &["label", "tex", "cells"];
const CELL_KEYS: &[&str] = &[
    "audit",
    "values",
    "range",
    "field",
    "format",
    "order",
    "before",
    "before_tex",
    "after",
    "after_tex",
    "text",
    "tex",
];
const ITEM_KEYS: &[&str] = &["audit", "field", "format"];

/// One problem: where in the context (`columns[2].best`), what, and a hint.
struct Problem {
    at: String,
    what: String,
    hint: Option<String>,
}

/// What the checks of one grid context need to know of the project.
pub(super) struct Declared<'a> {
    pub by_id: &'a HashMap<String, usize>,
    pub by_decl: &'a HashMap<String, Vec<usize>>,
    pub kinds: &'a HashMap<&'a str, &'a str>,
}

fn unknown_keys(
    m: &serde_json::Map<String, Value>,
    known: &[&str],
    at: &str,
    out: &mut Vec<Problem>,
) {
    for k in m.keys() {
        if !known.contains(&k.as_str()) {
            out.push(Problem {
                at: at.to_owned(),
                what: format!("has the key `{k}`, which a grid does not read there"),
                hint: did_you_mean(k, known.iter().copied())
                    .or_else(|| Some(format!("the keys there are {}", known.join(", ")))),
            });
        }
    }
}

fn format_problem(v: Option<&Value>, at: &str, out: &mut Vec<Problem>) {
    let Some(v) = v else { return };
    let Some(spec) = v.as_str() else {
        out.push(Problem {
            at: format!("{at}.format"),
            what: "is not a string".to_owned(),
            hint: Some(
                "a table filter with its arguments: num(3), signed(1), pct(1), pm(2), frac"
                    .to_owned(),
            ),
        });
        return;
    };
    if let Err(why) = crate::project::builtins::value_format(spec) {
        out.push(Problem {
            at: format!("{at}.format"),
            what: why,
            hint: None,
        });
    }
}

/// `l`, `c`, `r`, or `p{…}`, `m{…}`, `b{…}`.
fn is_align(s: &str) -> bool {
    matches!(s, "l" | "c" | "r")
        || (s.len() > 3
            && matches!(&s[..2], "p{" | "m{" | "b{")
            && s.ends_with('}')
            && !s[2..s.len() - 1].contains(['{', '}']))
}

impl Declared<'_> {
    fn audit(&self, id: &str, at: &str, out: &mut Vec<Problem>) {
        if self.by_id.contains_key(id) || self.by_decl.contains_key(id) {
            return;
        }
        let all = self
            .by_id
            .keys()
            .chain(self.by_decl.keys())
            .map(String::as_str);
        out.push(Problem {
            at: at.to_owned(),
            what: format!("names audit `{id}`, which is not declared"),
            hint: did_you_mean(id, all),
        });
    }

    fn field(&self, id: &str, field: &str, at: &str, out: &mut Vec<Problem>) {
        if field.is_empty() {
            return;
        }
        let entry = serde_json::json!({"audit": id, "field": field});
        if let Some(why) = unknown_value_field(&entry, self.kinds) {
            out.push(Problem {
                at: at.to_owned(),
                what: format!("reads {why}"),
                hint: None,
            });
        }
    }

    /// An item of a list or a range: an id, or `{audit, field, format}`.
    fn item(&self, v: &Value, field: &str, at: &str, out: &mut Vec<Problem>) {
        match v {
            Value::String(id) => {
                self.audit(id, at, out);
                self.field(id, field, at, out);
            }
            Value::Object(m) => {
                unknown_keys(m, ITEM_KEYS, at, out);
                format_problem(m.get("format"), at, out);
                let field = m.get("field").and_then(Value::as_str).unwrap_or(field);
                match m.get("audit").and_then(Value::as_str) {
                    Some(id) => {
                        self.audit(id, at, out);
                        self.field(id, field, at, out);
                    }
                    None => out.push(Problem {
                        at: at.to_owned(),
                        what: "names no `audit`".to_owned(),
                        hint: Some(
                            "an item is an audit id or {audit: ID, field: …, format: …}".to_owned(),
                        ),
                    }),
                }
            }
            _ => out.push(Problem {
                at: at.to_owned(),
                what: "is neither an audit id nor {audit: ID}".to_owned(),
                hint: None,
            }),
        }
    }

    fn list(&self, v: &Value, field: &str, at: &str, out: &mut Vec<Problem>) {
        match v.as_array() {
            Some(items) if !items.is_empty() => {
                for (i, x) in items.iter().enumerate() {
                    self.item(x, field, &format!("{at}[{i}]"), out);
                }
            }
            _ => out.push(Problem {
                at: at.to_owned(),
                what: "is not a non-empty list of audit ids".to_owned(),
                hint: None,
            }),
        }
    }

    /// One cell of column `col`.
    fn cell(&self, v: &Value, col: &Value, at: &str, out: &mut Vec<Problem>) {
        let notes = col.get("notes").and_then(Value::as_bool).unwrap_or(false);
        let field = col.get("field").and_then(Value::as_str).unwrap_or("value");
        match v {
            Value::Null => {}
            Value::String(_) if notes => {}
            Value::String(id) => {
                self.audit(id, at, out);
                self.field(id, field, at, out);
            }
            Value::Array(_) => self.list(v, field, at, out),
            Value::Object(m) => {
                unknown_keys(m, CELL_KEYS, at, out);
                format_problem(m.get("format"), at, out);
                let field = m.get("field").and_then(Value::as_str).unwrap_or(field);
                if let Some(o) = m.get("order")
                    && !matches!(o.as_str(), Some("ascending" | "descending"))
                {
                    out.push(Problem {
                        at: format!("{at}.order"),
                        what: format!("is {o}, not `ascending` or `descending`"),
                        hint: None,
                    });
                }
                let values: Vec<&str> = ["audit", "values", "range"]
                    .into_iter()
                    .filter(|k| m.contains_key(*k))
                    .collect();
                let text = m.contains_key("text") || m.contains_key("tex");
                match (values.as_slice(), text) {
                    ([], true) => {}
                    (["audit"], false) => match m["audit"].as_str() {
                        Some(id) => {
                            self.audit(id, at, out);
                            self.field(id, field, at, out);
                        }
                        None => out.push(Problem {
                            at: format!("{at}.audit"),
                            what: "is not an audit id".to_owned(),
                            hint: None,
                        }),
                    },
                    (["values"], false) => {
                        self.list(&m["values"], field, &format!("{at}.values"), out)
                    }
                    (["range"], false) => {
                        self.list(&m["range"], field, &format!("{at}.range"), out)
                    }
                    ([], false) => out.push(Problem {
                        at: at.to_owned(),
                        what:
                            "shows nothing: it has no `audit`, `values`, `range`, `text` or `tex`"
                                .to_owned(),
                        hint: None,
                    }),
                    _ => out.push(Problem {
                        at: at.to_owned(),
                        what: "has more than one of `audit`, `values`, `range`, `text`/`tex`"
                            .to_owned(),
                        hint: Some("a cell shows one value, a list, a range, or text".to_owned()),
                    }),
                }
            }
            _ => out.push(Problem {
                at: at.to_owned(),
                what: format!("is {v}: a cell is an audit id, a list of ids, a mapping or text"),
                hint: None,
            }),
        }
    }
}

fn problems(ctx: &Value, d: &Declared<'_>) -> Vec<Problem> {
    let mut out = Vec::new();
    let Some(columns) = ctx.get("columns").and_then(Value::as_array) else {
        out.push(Problem {
            at: "columns".to_owned(),
            what: "is missing or not a list".to_owned(),
            hint: Some(
                "a grid declares its columns: `columns: [{key, header, field, format}, …]`"
                    .to_owned(),
            ),
        });
        return out;
    };
    let mut keys: HashMap<&str, &Value> = HashMap::new();
    for (i, col) in columns.iter().enumerate() {
        let at = format!("columns[{i}]");
        let Some(m) = col.as_object() else {
            out.push(Problem {
                at,
                what: "is not a mapping".to_owned(),
                hint: None,
            });
            continue;
        };
        unknown_keys(m, COLUMN_KEYS, &at, &mut out);
        match m.get("key").and_then(Value::as_str) {
            None => out.push(Problem {
                at: at.clone(),
                what: "has no `key`".to_owned(),
                hint: Some("rows give a column's cell under its `key`".to_owned()),
            }),
            Some(k) => {
                if keys.insert(k, col).is_some() {
                    out.push(Problem {
                        at: at.clone(),
                        what: format!("has the key `{k}` of an earlier column"),
                        hint: None,
                    });
                }
            }
        }
        if let Some(b) = m.get("best")
            && !matches!(b.as_str(), Some("max" | "min"))
        {
            out.push(Problem {
                at: format!("{at}.best"),
                what: format!("is {b}, not `max` or `min`"),
                hint: None,
            });
        }
        if let Some(a) = m.get("align")
            && !a.as_str().is_some_and(is_align)
        {
            out.push(Problem {
                at: format!("{at}.align"),
                what: format!("is {a}, not `l`, `c`, `r` or `p{{…}}`"),
                hint: None,
            });
        }
        format_problem(m.get("format"), &at, &mut out);
    }
    let mut rows: Vec<(String, &Value)> = Vec::new();
    match (ctx.get("rows"), ctx.get("groups")) {
        (Some(_), Some(_)) => out.push(Problem {
            at: "rows".to_owned(),
            what: "is given with `groups`".to_owned(),
            hint: Some("give `rows`, or `groups` each with its `rows`".to_owned()),
        }),
        (None, None) => out.push(Problem {
            at: "rows".to_owned(),
            what: "is missing".to_owned(),
            hint: Some("give `rows`, or `groups` each with its `rows`".to_owned()),
        }),
        (Some(r), None) => match r.as_array() {
            Some(list) => rows.extend(
                list.iter()
                    .enumerate()
                    .map(|(i, x)| (format!("rows[{i}]"), x)),
            ),
            None => out.push(Problem {
                at: "rows".to_owned(),
                what: "is not a list".to_owned(),
                hint: None,
            }),
        },
        (None, Some(g)) => match g.as_array() {
            Some(groups) => {
                for (gi, group) in groups.iter().enumerate() {
                    let at = format!("groups[{gi}]");
                    let Some(m) = group.as_object() else {
                        out.push(Problem {
                            at,
                            what: "is not a mapping".to_owned(),
                            hint: None,
                        });
                        continue;
                    };
                    unknown_keys(m, GROUP_KEYS, &at, &mut out);
                    match m.get("rows").and_then(Value::as_array) {
                        Some(list) => rows.extend(
                            list.iter()
                                .enumerate()
                                .map(|(i, x)| (format!("{at}.rows[{i}]"), x)),
                        ),
                        None => out.push(Problem {
                            at: format!("{at}.rows"),
                            what: "is missing or not a list".to_owned(),
                            hint: None,
                        }),
                    }
                }
            }
            None => out.push(Problem {
                at: "groups".to_owned(),
                what: "is not a list".to_owned(),
                hint: None,
            }),
        },
    }
    let column_keys: BTreeSet<&str> = keys.keys().copied().collect();
    for (at, row) in rows {
        let Some(m) = row.as_object() else {
            out.push(Problem {
                at,
                what: "is not a mapping".to_owned(),
                hint: None,
            });
            continue;
        };
        unknown_keys(m, ROW_KEYS, &at, &mut out);
        let Some(cells) = m.get("cells") else {
            continue;
        };
        let Some(cells) = cells.as_object() else {
            out.push(Problem {
                at: format!("{at}.cells"),
                what: "is not a mapping of column keys to cells".to_owned(),
                hint: None,
            });
            continue;
        };
        for (k, v) in cells {
            let at = format!("{at}.cells.{k}");
            match keys.get(k.as_str()) {
                Some(col) => d.cell(v, col, &at, &mut out),
                None => out.push(Problem {
                    at,
                    what: format!("names the column `{k}`, which `columns` does not declare"),
                    hint: did_you_mean(k, column_keys.iter().copied()),
                }),
            }
        }
    }
    out
}

impl Validator<'_> {
    /// Checks a `grid` table's context (see the module's header).
    pub(super) fn check_grid(
        &mut self,
        ctx: &Value,
        what: &str,
        file: FileId,
        loc: Loc,
        d: &Declared<'_>,
    ) {
        for p in problems(ctx, d) {
            let mut diag = Diagnostic::at(
                format!("the context of {what}: `{}` {}", p.at, p.what),
                file,
                loc,
            );
            diag = diag.with_hint(match p.hint {
                Some(h) => format!("{h} (`dossier templates show grid`)"),
                None => "`dossier templates show grid` says what each key means".to_owned(),
            });
            self.push(diag);
        }
    }
}
