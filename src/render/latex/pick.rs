//! What the `grid` template decides from the values themselves: `best` (which rows hold a
//! column's best value, so the template sets it in bold) and `span` (where the least and the
//! greatest of a list of values are, for a range such as "−36 to +49").
//!
//! Both take cells (audit values, unformatted) and decide from the numbers, never from
//! anything typed. Both refuse to guess: a column with a value that does not exist yet, or is
//! null, has no best value (nothing is bold), and a range with such a value shows it, so its
//! placeholder prints.

use minijinja::value::Value;
use minijinja::{Error, ErrorKind};

use super::cell::{Cell, Read};
use super::format::fixed;

fn invalid(msg: String) -> Error {
    Error::new(ErrorKind::InvalidOperation, msg)
}

/// What one value of a column is, for deciding.
enum Number {
    Value(f64),
    /// Missing, null or not a number: nothing can be decided from the column.
    Unknown,
}

fn number(value: &Value, name: &str) -> Result<Number, Error> {
    let Some(c) = value.downcast_object_ref::<Cell>() else {
        if value.is_undefined() || value.is_none() {
            return Ok(Number::Unknown);
        }
        return Err(invalid(format!(
            "`{name}` decides from audit values, and {value} is plain data: a value compared \
             must come from an audit result"
        )));
    };
    if c.shown.is_some() {
        return Err(invalid(format!(
            "`{name}` takes values before they are formatted"
        )));
    }
    Ok(match c.read_at(&c.path) {
        Read::Value(serde_json::Value::Number(n)) => match n.as_f64() {
            Some(x) if x.is_finite() => Number::Value(x),
            _ => Number::Unknown,
        },
        _ => Number::Unknown,
    })
}

/// The cells of one row's entry: one cell, or the cells of a list (a range, values joined).
fn entries(value: &Value) -> Vec<Value> {
    if value.downcast_object_ref::<Cell>().is_some() {
        return vec![value.clone()];
    }
    match value.try_iter() {
        Ok(it) if !value.is_undefined() && !value.is_none() => it.collect(),
        _ => Vec::new(),
    }
}

/// `best(values, "max"|"min", format)`: one boolean per entry of `values`, true where the entry
/// is a single value equal to the column's greatest (or least), or printing the same as it
/// under the column's `format` (`num(2)`: 0.9641 and 0.9644 are both `0.96`, so both bold). An entry may be a cell, a list of
/// cells (a range or joined values: they count towards the extreme, but a list is never set in
/// bold) or nothing (an empty cell, which does not count). If any value is missing or null,
/// every entry is false: the best of a column cannot be known before all of it is measured.
pub fn best(values: Vec<Value>, how: String, spec: Option<String>) -> Result<Value, Error> {
    let max = match how.as_str() {
        "max" => true,
        "min" => false,
        other => {
            return Err(invalid(format!(
                "`best` takes \"max\" or \"min\", not {other:?}"
            )));
        }
    };
    let mut rows: Vec<(usize, Vec<f64>)> = Vec::new();
    for v in &values {
        let cells = entries(v);
        let mut xs = Vec::new();
        for c in &cells {
            match number(c, "best")? {
                Number::Value(x) => xs.push(x),
                Number::Unknown => return Ok(Value::from(vec![false; values.len()])),
            }
        }
        rows.push((cells.len(), xs));
    }
    let all = rows.iter().flat_map(|(_, xs)| xs.iter().copied());
    let extreme = if max {
        all.fold(f64::NEG_INFINITY, f64::max)
    } else {
        all.fold(f64::INFINITY, f64::min)
    };
    // Values that print the same as the extreme are as good as it: bold one of two equal
    // texts and the table claims a difference it does not show.
    let shown = printed(spec.as_deref())?;
    let same = |x: f64| match shown {
        Some((scale, d)) => fixed(scale * x, d) == fixed(scale * extreme, d),
        None => x == extreme,
    };
    Ok(Value::from(
        rows.iter()
            .map(|(n, xs)| *n == 1 && same(xs[0]))
            .collect::<Vec<bool>>(),
    ))
}

/// How the column's `format` prints a value, when it prints it as a rounded number: the
/// scale (100 for `pct`) and the decimals; `None` for the formats that print more than one
/// number (`pm`, `ci`, `frac`) or a bound (`p`), and for no format.
fn printed(spec: Option<&str>) -> Result<Option<(f64, u32)>, Error> {
    use crate::project::builtins::{FormatArg, value_format};
    let Some(spec) = spec.filter(|s| !s.is_empty()) else {
        return Ok(None);
    };
    let (name, args) = value_format(spec).map_err(invalid)?;
    let d = |default: u32| match args.first() {
        Some(FormatArg::Digits(d)) => *d,
        _ => default,
    };
    Ok(match name {
        "num" | "signed" => Some((1.0, d(2))),
        "pct" => Some((100.0, d(1))),
        _ => None,
    })
}

/// `span(values)`: `[i, j]`, the positions in `values` of the least and the greatest value (the
/// first of equal ones), so the template formats each end as its item says. If one is missing
/// or null, both are its position, so the range prints its placeholder rather than a partial
/// range; an empty list is an error.
pub fn span(values: Vec<Value>) -> Result<Value, Error> {
    let mut lo: Option<(f64, usize)> = None;
    let mut hi: Option<(f64, usize)> = None;
    for (i, v) in values.iter().enumerate() {
        match number(v, "span")? {
            Number::Unknown => return Ok(Value::from(vec![i, i])),
            Number::Value(x) => {
                if lo.is_none_or(|(l, _)| x < l) {
                    lo = Some((x, i));
                }
                if hi.is_none_or(|(h, _)| x > h) {
                    hi = Some((x, i));
                }
            }
        }
    }
    match (lo, hi) {
        (Some((_, l)), Some((_, h))) => Ok(Value::from(vec![l, h])),
        _ => Err(invalid("`span` needs at least one value".to_owned())),
    }
}
