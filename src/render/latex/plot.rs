//! What figures add to the table filters: `coord` (a value as a pgfplots coordinate), `mark`
//! (a series' status marker for its legend entry), `hole` (why a point is not drawn), the
//! tests `plottable` and `missing`, the function `fail`, and `fmt` (a filter named by data,
//! for the `values` template).
//!
//! A coordinate is a cell like any other, so its audit, fields, hash and status reach the
//! sidecar, with the series, x and role the template gives. It never carries a status marker
//! (text inside `coordinates {…}` must be a number), and a null value becomes `nan`, which
//! pgfplots skips. A value that does not exist must not be plotted at all: templates test
//! `is plottable` first and draw [`super::PLACEHOLDER`] where the point would be, and in the
//! series' legend entry, where `mark` shows it (so it is counted as a placeholder).

use minijinja::value::{Kwargs, Value};
use minijinja::{Error, ErrorKind};

use super::cell::{Cell, Look, Read, Shown, path_string, status_at};
use super::sidecar::Plot;
use crate::project::manifest::Status;

/// What a null coordinate is written as: pgfplots skips it.
pub const NAN: &str = "nan";

fn invalid(msg: String) -> Error {
    Error::new(ErrorKind::InvalidOperation, msg)
}

fn unformatted<'a>(name: &str, value: &'a Value) -> Result<Option<&'a Cell>, Error> {
    match value.downcast_object_ref::<Cell>() {
        Some(c) if c.shown.is_some() => Err(invalid(format!(
            "`{name}` cannot take `{}` of `{}`: it is already formatted",
            path_string(&c.path),
            c.origin.audit
        ))),
        other => Ok(other),
    }
}

/// A JSON value as pgfplots reads a number (`-0.25`, `1e-05`), or why it is none.
fn number_text(v: &serde_json::Value) -> Result<String, String> {
    match v {
        serde_json::Value::Number(n) if n.as_f64().is_some_and(f64::is_finite) => Ok(n.to_string()),
        serde_json::Value::Number(_) => Ok(NAN.to_owned()),
        other => Err(format!(
            "it is {}, not a number",
            match other {
                serde_json::Value::Bool(_) => "a boolean",
                serde_json::Value::String(_) => "a string",
                serde_json::Value::Array(_) => "a list",
                _ => "a mapping",
            }
        )),
    }
}

/// `coord(series=…, x=…, role=…)`: a value as a pgfplots coordinate, plain digits and no
/// marker; the keyword arguments are recorded in the sidecar. Plain data (a `context`
/// number, an x position) comes out as its digits, unrecorded.
pub fn coord(value: Value, kwargs: Kwargs) -> Result<Value, Error> {
    let series: Option<Value> = kwargs.get("series")?;
    let x: Option<Value> = kwargs.get("x")?;
    let role: Option<String> = kwargs.get("role")?;
    kwargs.assert_all_used()?;
    let Some(cell) = unformatted("coord", &value)? else {
        if value.is_undefined() {
            return Ok(Value::UNDEFINED);
        }
        if series.is_some() || role.is_some() {
            return Err(invalid(format!(
                "`coord(series=…, role=…)` is for audit values, and {value} is plain data: a \
                 plotted value must come from an audit result"
            )));
        }
        let json = serde_json::to_value(&value)
            .map_err(|e| invalid(format!("`coord` cannot read its input: {e}")))?;
        return number_text(&json)
            .map(Value::from_safe_string)
            .map_err(|why| invalid(format!("`coord` cannot plot {json}: {why}")));
    };
    let look = match cell.read_at(&cell.path) {
        Read::Missing => Look::Missing,
        Read::Null(reason) => Look::Null(reason),
        Read::Value(v) => Look::Text(number_text(v).map_err(|why| {
            invalid(format!(
                "`coord` cannot plot `{}` of `{}`: {why}",
                path_string(&cell.path),
                cell.origin.audit
            ))
        })?),
    };
    let plain = |v: Option<Value>| {
        v.filter(|v| !v.is_undefined() && !v.is_none())
            .and_then(|v| match v.downcast_object_ref::<Cell>() {
                Some(c) => c.node().cloned(),
                None => serde_json::to_value(&v).ok(),
            })
    };
    let plot = Plot {
        series: plain(series).map(|s| match s {
            serde_json::Value::String(s) => s,
            other => other.to_string(),
        }),
        x: plain(x),
        role,
    };
    Ok(Value::from_object(cell.with_shown(Shown {
        filter: "coord",
        reads: vec![path_string(&cell.path)],
        look,
        status: status_at(&cell.origin, &cell.path),
        plot: Some(plot),
    })))
}

/// The cells `value` holds: one cell, or a list of them (plain items are ignored).
fn cells(name: &str, value: &Value) -> Result<Vec<Cell>, Error> {
    if let Some(c) = unformatted(name, value)? {
        return Ok(vec![c.clone()]);
    }
    let mut out = Vec::new();
    if let Ok(items) = value.try_iter() {
        for item in items {
            if let Some(c) = unformatted(name, &item)? {
                out.push(c.clone());
            }
        }
    }
    Ok(out)
}

fn exists(c: &Cell) -> bool {
    matches!(c.read_at(&c.path), Read::Value(_) | Read::Null(_))
}

/// `mark`: the status marker of a cell, or of a series of cells (a list): nothing for
/// confirmatory values, the weakest status's marker otherwise, the placeholder when any value
/// does not exist, `refused` when the weakest is refused. For a legend entry.
pub fn mark(value: Value) -> Result<Value, Error> {
    let list = cells("mark", &value)?;
    if list.is_empty() {
        // Nothing to show a status of: a value that does not exist.
        return Ok(Value::UNDEFINED);
    }
    let chosen = list.iter().find(|c| !exists(c)).unwrap_or_else(|| {
        list.iter()
            .max_by_key(|c| status_at(&c.origin, &c.path).unwrap_or(Status::Invalidated))
            .unwrap_or(&list[0])
    });
    let look = if exists(chosen) {
        Look::Text(String::new())
    } else {
        Look::Missing
    };
    Ok(shown_as(chosen, "mark", look))
}

/// `c` as `filter` shows it: its own path read, with `look`.
fn shown_as(c: &Cell, filter: &'static str, look: Look) -> Value {
    Value::from_object(c.with_shown(Shown {
        filter,
        reads: vec![path_string(&c.path)],
        look,
        status: status_at(&c.origin, &c.path),
        plot: None,
    }))
}

/// The test `plottable`: a value that exists, is a number (not null), and whose audit's status
/// the figure accepts (`refuses` says which it does not).
pub fn plottable(value: &Value, refuses: &dyn Fn(Status) -> bool) -> bool {
    let Some(c) = value.downcast_object_ref::<Cell>() else {
        // A list: every value in it.
        if let Ok(items) = value.try_iter()
            && value.as_str().is_none()
        {
            let items: Vec<Value> = items.collect();
            return !items.is_empty() && items.iter().all(|v| plottable(v, refuses));
        }
        return !value.is_undefined() && !value.is_none() && value.as_str().is_none();
    };
    if c.shown.is_some() {
        return false;
    }
    let numeric =
        matches!(c.read_at(&c.path), Read::Value(v) if v.as_f64().is_some_and(f64::is_finite));
    numeric && !c.origin.status.is_some_and(refuses)
}

/// `hole`: why a point (a value, or a list of values) cannot be plotted, shown where it would
/// be: the placeholder for the first that does not exist, `refused` for the first whose status
/// the figure does not accept, `---` for the first that is null; empty when every value is
/// plottable. `refuses` is the figure's policy.
pub fn hole(value: Value, refuses: impl Fn(Status) -> bool) -> Result<Value, Error> {
    let list = cells("hole", &value)?;
    if list.is_empty() {
        return Ok(Value::UNDEFINED);
    }
    let refused = |c: &Cell| c.origin.status.is_some_and(&refuses);
    let null = |c: &Cell| matches!(c.read_at(&c.path), Read::Null(_));
    let chosen = list
        .iter()
        .find(|c| !exists(c))
        .or_else(|| list.iter().find(|c| refused(c)))
        .or_else(|| list.iter().find(|c| null(c)));
    let Some(c) = chosen else {
        return Ok(Value::from_safe_string(String::new()));
    };
    let look = match c.read_at(&c.path) {
        Read::Missing => Look::Missing,
        Read::Null(reason) => Look::Null(reason),
        Read::Value(_) => Look::Text(String::new()),
    };
    Ok(shown_as(c, "hole", look))
}

/// `fail(message)`: stops the rendering with `message` (a template refusing a context it
/// cannot draw: a log axis with x ≤ 0, a band without a series).
pub fn fail(message: String) -> Result<Value, Error> {
    Err(invalid(message))
}

/// The test `missing`: a value that does not exist (its audit has no result, or the result
/// lacks a field it needs), formatted or not; it renders as the placeholder.
pub fn missing(value: &Value) -> bool {
    let Some(c) = value.downcast_object_ref::<Cell>() else {
        return value.is_undefined();
    };
    if c.origin.result.is_none() {
        return true;
    }
    match &c.shown {
        Some(s) => s.look == Look::Missing,
        None => matches!(c.read_at(&c.path), Read::Missing),
    }
}

/// `fmt(spec)`: applies the table filter that `spec` names, with its arguments (`num(3)`,
/// `pct(1)`, `signed(2)`, `ci(2)`, `pm(2)`, `p(3)`, `frac`; empty: the value as it is).
pub fn fmt(value: Value, spec: String) -> Result<Value, Error> {
    use super::filters;
    use crate::project::builtins::{FormatArg, value_format};
    // The name, the arity and the kinds of the arguments were checked by `value_format`.
    let (name, args) = value_format(&spec).map_err(invalid)?;
    let n = |i: usize| match args.get(i) {
        Some(FormatArg::Digits(d)) => Ok(Some(*d)),
        Some(FormatArg::Name(_)) => Err(invalid(format!(
            "argument {} of `{spec}` must be a whole number",
            i + 1
        ))),
        None => Ok(None),
    };
    let s = |i: usize| match args.get(i) {
        Some(FormatArg::Name(n)) => Some(n.clone()),
        _ => None,
    };
    match name {
        "num" => filters::num(value, n(0)?),
        "pct" => filters::pct(value, n(0)?),
        "signed" => filters::signed_filter(value, n(0)?),
        "ci" => filters::ci(value, n(0)?, s(1)),
        "pm" => filters::pm(value, n(0)?, n(1)?),
        "p" => filters::p(value, n(0)?, s(1)),
        "frac" => filters::frac(value),
        _ => Ok(value),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_plain_digits_for_pgfplots() {
        assert_eq!(number_text(&serde_json::json!(-0.25)).unwrap(), "-0.25");
        assert_eq!(number_text(&serde_json::json!(3)).unwrap(), "3");
        assert!(number_text(&serde_json::json!("x")).is_err());
    }
}
