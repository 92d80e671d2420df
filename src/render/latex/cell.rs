//! Cells: values looked up in audit results that remember where they came from.
//!
//! `audits[id]` is an [`Audits`] lookup returning a [`Cell`]; attribute and item access on a
//! cell return cells with a longer path, and filters return cells whose text is formatted but
//! whose origin (audit id, fields read, status, hash) is kept. A lookup never fails: a path
//! that leads nowhere is a cell that renders as a placeholder when it reaches the output. Only
//! the environment's formatter turns a cell into text, which is where statuses are checked and
//! markers appended (see [`super::Policy`]).

use std::collections::BTreeMap;
use std::fmt;
use std::sync::{Arc, Mutex};

use minijinja::value::{Enumerator, Object, ObjectRepr, Value};

use crate::project::manifest::Status;

/// One audit as the template sees it.
#[derive(Debug)]
pub struct Origin {
    pub audit: String,
    /// `None`: the audit has no result (not run yet, or not an audit at all).
    pub result: Option<Arc<serde_json::Value>>,
    pub status: Option<Status>,
    /// The statuses of parts of the result that differ from `status` (the result's
    /// `field_status`: JSON pointer → status); see [`status_at`].
    pub field_status: BTreeMap<String, Status>,
    pub hash: Option<String>,
    /// Counts cells that were turned into strings behind the formatter's back (`~`, `join`,
    /// `string`): those would lose their status, so rendering fails if any occurred.
    pub strays: Arc<Mutex<usize>>,
}

/// One step of a path into a result.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// A path as the sidecar shows it: `regions.BRANCH.closure_pct`, `replica_scores[3]`.
pub fn path_string(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The JSON pointer (RFC 6901) of a path: `/candidates/r200/score`, `/replica_scores/3`.
pub fn pointer(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        s.push('/');
        match seg {
            Seg::Key(k) => s.push_str(&crate::audit::job::pointer_token(k)),
            Seg::Index(i) => s.push_str(&i.to_string()),
        }
    }
    s
}

/// The status of the value at `path`: that of the most specific part of the result that
/// has one (`field_status`), else the result's.
pub fn status_at(origin: &Origin, path: &[Seg]) -> Option<Status> {
    let status = origin.status?;
    if origin.field_status.is_empty() {
        return Some(status);
    }
    (0..=path.len())
        .rev()
        .find_map(|n| origin.field_status.get(&pointer(&path[..n])).copied())
        .or(Some(status))
}

/// A result's `field_status`, when it states the status the caller knows it has (otherwise
/// its parts cannot be trusted to be stronger, and none is).
pub fn field_status(result: &serde_json::Value, status: Status) -> BTreeMap<String, Status> {
    let stated: Option<Status> = result
        .get("status")
        .and_then(|s| serde_json::from_value(s.clone()).ok());
    if stated != Some(status) {
        return BTreeMap::new();
    }
    result
        .get("field_status")
        .and_then(|m| serde_json::from_value(m.clone()).ok())
        .unwrap_or_default()
}

/// What a formatted cell shows.
#[derive(Debug, Clone, PartialEq)]
pub enum Look {
    /// Formatted LaTeX.
    Text(String),
    /// The value exists and is null (undefined by the audit), with the audit's reason if any.
    Null(Option<String>),
    /// A field it needs does not exist.
    Missing,
}

/// The result of a filter: its text and what it read.
#[derive(Debug, Clone)]
pub struct Shown {
    pub filter: &'static str,
    pub reads: Vec<String>,
    pub look: Look,
    /// The weakest status of the fields read ([`status_at`]).
    pub status: Option<Status>,
    /// Where a figure plots it (set by `coord`).
    pub plot: Option<super::sidecar::Plot>,
}

/// A value from an audit result.
#[derive(Debug, Clone)]
pub struct Cell {
    pub origin: Arc<Origin>,
    pub path: Vec<Seg>,
    /// Set by a filter; a formatted cell has no fields of its own.
    pub shown: Option<Shown>,
}

/// What reading one path gives.
#[derive(Debug)]
pub enum Read<'a> {
    Value(&'a serde_json::Value),
    Null(Option<String>),
    Missing,
}

/// Walks `path` from `root`.
pub fn node<'a>(root: &'a serde_json::Value, path: &[Seg]) -> Option<&'a serde_json::Value> {
    let mut v = root;
    for seg in path {
        v = match seg {
            Seg::Key(k) => v.as_object()?.get(k)?,
            Seg::Index(i) => v.as_array()?.get(*i)?,
        };
    }
    Some(v)
}

/// Reads `path`; a null carries the reason its parent gives (`reason`, or `<field>_reason`).
pub fn read<'a>(root: &'a serde_json::Value, path: &[Seg]) -> Read<'a> {
    match node(root, path) {
        None => Read::Missing,
        Some(serde_json::Value::Null) => {
            let reason = match path.split_last() {
                Some((Seg::Key(k), parent)) => node(root, parent).and_then(|p| {
                    let own = p.get(format!("{k}_reason")).and_then(|r| r.as_str());
                    own.or_else(|| p.get("reason").and_then(|r| r.as_str()))
                        .map(str::to_owned)
                }),
                // An element of a list: the reason is the list's owner's.
                Some((Seg::Index(_), parent)) => parent.split_last().and_then(|(_, owner)| {
                    node(root, owner)?
                        .get("reason")
                        .and_then(|r| r.as_str())
                        .map(str::to_owned)
                }),
                None => None,
            };
            Read::Null(reason)
        }
        Some(v) => Read::Value(v),
    }
}

impl Cell {
    pub fn root(&self) -> Option<&serde_json::Value> {
        self.origin.result.as_deref()
    }

    /// The value this cell designates (`None`: it does not exist).
    pub fn node(&self) -> Option<&serde_json::Value> {
        node(self.root()?, &self.path)
    }

    pub fn read_at(&self, path: &[Seg]) -> Read<'_> {
        match self.root() {
            Some(root) => read(root, path),
            None => Read::Missing,
        }
    }

    fn child(&self, seg: Seg) -> Cell {
        let mut path = self.path.clone();
        path.push(seg);
        Cell {
            origin: Arc::clone(&self.origin),
            path,
            shown: None,
        }
    }

    /// The same origin, formatted.
    pub fn with_shown(&self, shown: Shown) -> Cell {
        Cell {
            origin: Arc::clone(&self.origin),
            path: self.path.clone(),
            shown: Some(shown),
        }
    }

    /// A cell reached by a dotted path (`at("regions.BRANCH")`); digits index arrays.
    pub fn at(&self, dotted: &str) -> Cell {
        let mut c = self.clone();
        c.shown = None;
        for part in dotted.split('.').filter(|p| !p.is_empty()) {
            let seg = match (c.node(), part.parse::<usize>()) {
                (Some(serde_json::Value::Array(_)), Ok(i)) => Seg::Index(i),
                _ => Seg::Key(part.to_owned()),
            };
            c = c.child(seg);
        }
        c
    }
}

/// How a key value (a string, an integer, or another cell) selects a child.
fn segment(cell: &Cell, key: &Value) -> Seg {
    let key_json: Option<serde_json::Value> = match key.downcast_object_ref::<Cell>() {
        Some(k) if k.shown.is_none() => k.node().cloned(),
        Some(_) => None,
        None => serde_json::to_value(key).ok(),
    };
    let is_array = matches!(cell.node(), Some(serde_json::Value::Array(_)));
    match key_json {
        Some(serde_json::Value::String(s)) => Seg::Key(s),
        Some(serde_json::Value::Number(n)) => match n.as_u64() {
            Some(i) if is_array => Seg::Index(i as usize),
            _ => Seg::Key(n.to_string()),
        },
        // A key that is itself missing selects nothing: the child is missing too.
        _ => Seg::Key("\u{0}missing".to_owned()),
    }
}

impl Object for Cell {
    fn repr(self: &Arc<Self>) -> ObjectRepr {
        if self.shown.is_some() {
            return ObjectRepr::Plain;
        }
        match self.node() {
            Some(serde_json::Value::Array(_)) => ObjectRepr::Seq,
            Some(serde_json::Value::Object(_)) | None => ObjectRepr::Map,
            Some(_) => ObjectRepr::Plain,
        }
    }

    fn get_value(self: &Arc<Self>, key: &Value) -> Option<Value> {
        if self.shown.is_some() {
            return None;
        }
        Some(Value::from_object(self.child(segment(self, key))))
    }

    fn enumerate(self: &Arc<Self>) -> Enumerator {
        if self.shown.is_some() {
            return Enumerator::NonEnumerable;
        }
        match self.node() {
            Some(serde_json::Value::Array(a)) => Enumerator::Seq(a.len()),
            Some(serde_json::Value::Object(m)) => {
                Enumerator::Values(m.keys().map(|k| Value::from(k.as_str())).collect())
            }
            // A missing result iterates as empty: templates iterate over `context`, whose
            // rows then show placeholders, rather than over results.
            None => Enumerator::Empty,
            Some(_) => Enumerator::NonEnumerable,
        }
    }

    fn is_true(self: &Arc<Self>) -> bool {
        if let Some(s) = &self.shown {
            return matches!(s.look, Look::Text(_));
        }
        match self.node() {
            None | Some(serde_json::Value::Null) => false,
            Some(serde_json::Value::Bool(b)) => *b,
            Some(serde_json::Value::Number(n)) => n.as_f64() != Some(0.0),
            Some(serde_json::Value::String(s)) => !s.is_empty(),
            Some(serde_json::Value::Array(a)) => !a.is_empty(),
            Some(serde_json::Value::Object(m)) => !m.is_empty(),
        }
    }

    fn render(self: &Arc<Self>, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Reaching here means the cell became a string outside the formatter (`~`, `join`,
        // `string`, `safe`), which would drop its status and provenance: never show the
        // number, and make the rendering fail.
        let mut n = self.origin.strays.lock().unwrap_or_else(|p| p.into_inner());
        *n += 1;
        f.write_str(super::PLACEHOLDER)
    }
}

/// The `audits` global: id → cell.
#[derive(Debug)]
pub struct Audits {
    pub origins: BTreeMap<String, Arc<Origin>>,
    pub strays: Arc<Mutex<usize>>,
}

impl Object for Audits {
    fn get_value(self: &Arc<Self>, key: &Value) -> Option<Value> {
        let id = key.as_str()?;
        let origin = match self.origins.get(id) {
            Some(o) => Arc::clone(o),
            None => Arc::new(Origin {
                audit: id.to_owned(),
                result: None,
                status: None,
                field_status: BTreeMap::new(),
                hash: None,
                strays: Arc::clone(&self.strays),
            }),
        };
        Some(Value::from_object(Cell {
            origin,
            path: Vec::new(),
            shown: None,
        }))
    }

    fn enumerate(self: &Arc<Self>) -> Enumerator {
        Enumerator::Values(
            self.origins
                .keys()
                .map(|k| Value::from(k.as_str()))
                .collect(),
        )
    }
}
