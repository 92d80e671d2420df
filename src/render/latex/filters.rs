//! The table filters: `num`, `pct`, `signed`, `ci`, `pm`, `p`, `frac`, and the
//! helpers `yesno`, `at`, `label`, `raw`.
//!
//! A filter applied to a [`Cell`] reads one or more fields relative to it and returns a cell
//! carrying the formatted text (or the fact that a field is missing or null) and the fields it
//! read, so the formatter can still check the status and the sidecar can name the fields. A
//! filter applied to plain data (`context` numbers) returns a safe string, without status.

use minijinja::value::Value;
use minijinja::{Error, ErrorKind};

use super::cell::{Cell, Look, Read, Seg, Shown, node, path_string, read, status_at};
use super::format::{self, MAX_DIGITS, escape, fixed, fixed_math, p_value, signed, strip_brackets};

/// What a filter is applied to.
enum Target {
    Cell(Cell),
    Plain(serde_json::Value),
    Undefined,
}

fn target(name: &str, value: &Value) -> Result<Target, Error> {
    if let Some(cell) = value.downcast_object_ref::<Cell>() {
        if let Some(s) = &cell.shown {
            return Err(invalid(format!(
                "`{name}` cannot format `{}` of `{}` again: `{}` already formatted it",
                path_string(&cell.path),
                cell.origin.audit,
                s.filter
            )));
        }
        return Ok(Target::Cell(cell.clone()));
    }
    if value.is_undefined() {
        return Ok(Target::Undefined);
    }
    let json = serde_json::to_value(value)
        .map_err(|e| invalid(format!("`{name}` cannot read its input: {e}")))?;
    Ok(Target::Plain(json))
}

fn invalid(msg: String) -> Error {
    Error::new(ErrorKind::InvalidOperation, msg)
}

fn digits(name: &str, d: Option<u32>, default: u32) -> Result<u32, Error> {
    let d = d.unwrap_or(default);
    if d > MAX_DIGITS {
        return Err(invalid(format!(
            "`{name}({d})` asks for more than {MAX_DIGITS} digits"
        )));
    }
    Ok(d)
}

fn with(base: &[Seg], key: impl Into<String>) -> Vec<Seg> {
    let mut p = base.to_vec();
    p.push(Seg::Key(key.into()));
    p
}

/// The last key of `base` and the path of its parent.
fn leaf(base: &[Seg]) -> Option<(&str, &[Seg])> {
    match base.split_last() {
        Some((Seg::Key(k), parent)) => Some((k.as_str(), parent)),
        _ => None,
    }
}

fn has(root: Option<&serde_json::Value>, parent: &[Seg], key: &str) -> bool {
    root.and_then(|r| node(r, parent))
        .and_then(|p| p.get(key))
        .is_some()
}

fn is_object(root: Option<&serde_json::Value>, base: &[Seg]) -> bool {
    matches!(
        root.and_then(|r| node(r, base)),
        Some(serde_json::Value::Object(_))
    )
}

/// Applies a filter: `paths` says which fields it reads, `show` formats their values.
fn apply(
    name: &'static str,
    value: &Value,
    paths: impl Fn(Option<&serde_json::Value>, &[Seg]) -> Vec<Vec<Seg>>,
    show: impl Fn(&[&serde_json::Value]) -> Result<String, String>,
) -> Result<Value, Error> {
    let (root, base, cell) = match target(name, value)? {
        Target::Undefined => return Ok(Value::UNDEFINED),
        Target::Cell(c) => (c.root().cloned(), c.path.clone(), Some(c)),
        Target::Plain(j) => (Some(j), Vec::new(), None),
    };
    let paths = paths(root.as_ref(), &base);
    let mut values = Vec::new();
    let mut look = None;
    for p in &paths {
        match root.as_ref().map_or(Read::Missing, |r| read(r, p)) {
            Read::Missing => look = Some(Look::Missing),
            Read::Null(reason) => {
                if look.is_none() {
                    look = Some(Look::Null(reason));
                }
            }
            Read::Value(v) => values.push(v),
        }
    }
    let origin = cell.as_ref().map(|c| c.origin.audit.as_str());
    let look = match look {
        Some(l) => l,
        None => Look::Text(show(&values).map_err(|why| {
            let what = match origin {
                Some(a) => format!("`{}` of `{a}`", path_string(&base)),
                None => "its input".to_owned(),
            };
            invalid(format!("`{name}` cannot format {what}: {why}"))
        })?),
    };
    match cell {
        Some(c) => Ok(Value::from_object(
            c.with_shown(Shown {
                filter: name,
                reads: paths.iter().map(|p| path_string(p)).collect(),
                look,
                status: paths
                    .iter()
                    .filter_map(|p| status_at(&c.origin, p))
                    .max()
                    .or(c.origin.status),
                plot: None,
            }),
        )),
        None => Ok(match look {
            Look::Text(t) => Value::from_safe_string(t),
            Look::Null(_) => Value::from_safe_string(super::NULL_TEXT.to_owned()),
            Look::Missing => Value::UNDEFINED,
        }),
    }
}

fn kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "a list",
        serde_json::Value::Object(_) => "a mapping",
    }
}

fn number(v: &serde_json::Value) -> Result<f64, String> {
    v.as_f64()
        .ok_or_else(|| format!("it is {}, not a number", kind(v)))
}

fn count(v: &serde_json::Value) -> Result<u64, String> {
    match v.as_u64() {
        Some(n) => Ok(n),
        None => match v.as_f64() {
            Some(x) if x >= 0.0 && x.fract() == 0.0 && x < 9.0e15 => Ok(x as u64),
            _ => Err(format!("it is {}, not a whole count", kind(v))),
        },
    }
}

fn itself(_: Option<&serde_json::Value>, base: &[Seg]) -> Vec<Vec<Seg>> {
    vec![base.to_vec()]
}

/// `num(d)`: `d` decimals (default 2).
pub fn num(value: Value, d: Option<u32>) -> Result<Value, Error> {
    let d = digits("num", d, 2)?;
    apply("num", &value, itself, |v| Ok(fixed(number(v[0])?, d)))
}

/// `pct(d)`: a fraction as a percentage, `d` decimals (default 1): 0.249 → 24.9.
pub fn pct(value: Value, d: Option<u32>) -> Result<Value, Error> {
    let d = digits("pct", d, 1)?;
    apply("pct", &value, itself, |v| {
        Ok(fixed(100.0 * number(v[0])?, d))
    })
}

/// `signed(d)`: with an explicit sign, `d` decimals (default 2).
pub fn signed_filter(value: Value, d: Option<u32>) -> Result<Value, Error> {
    let d = digits("signed", d, 2)?;
    apply("signed", &value, itself, |v| Ok(signed(number(v[0])?, d)))
}

/// `p(d, name)`: a p-value (default 3 decimals); see [`format::p_value`].
pub fn p(value: Value, d: Option<u32>, name: Option<String>) -> Result<Value, Error> {
    let d = digits("p", d, 3)?;
    apply("p", &value, itself, |v| {
        Ok(p_value(number(v[0])?, d, name.as_deref()))
    })
}

/// `ci(d, field)`: `[lo, hi]`. On a mapping it reads `lo`/`hi` (or `<field>_lo`/`<field>_hi`
/// when `field` is given); on a field `f` it reads the siblings `f_lo`/`f_hi`, else the
/// siblings `lo`/`hi` (a closure's `closure_pct` sits beside `lo` and `hi`).
pub fn ci(value: Value, d: Option<u32>, field: Option<String>) -> Result<Value, Error> {
    let d = digits("ci", d, 2)?;
    apply(
        "ci",
        &value,
        |root, base| {
            if let Some(f) = &field {
                return vec![with(base, format!("{f}_lo")), with(base, format!("{f}_hi"))];
            }
            if !is_object(root, base)
                && let Some((k, parent)) = leaf(base)
            {
                let (lo, hi) = (format!("{k}_lo"), format!("{k}_hi"));
                if has(root, parent, &lo) || !has(root, parent, "lo") {
                    return vec![with(parent, lo), with(parent, hi)];
                }
                return vec![with(parent, "lo"), with(parent, "hi")];
            }
            vec![with(base, "lo"), with(base, "hi")]
        },
        |v| {
            Ok(format!(
                "[{}, {}]",
                fixed(number(v[0])?, d),
                fixed(number(v[1])?, d)
            ))
        },
    )
}

/// `pm(d, d_sd)`: `$mean\pm sd$`. On a mapping it reads `mean`/`sd`; on `mean_X` it reads the
/// sibling `sd_X`; on another field `f`, the sibling `f_sd`, else `sd`.
pub fn pm(value: Value, d: Option<u32>, d_sd: Option<u32>) -> Result<Value, Error> {
    let d = digits("pm", d, 2)?;
    let d_sd = digits("pm", d_sd, d)?;
    apply(
        "pm",
        &value,
        |root, base| {
            if !is_object(root, base)
                && let Some((k, parent)) = leaf(base)
            {
                let sd = match k.strip_prefix("mean") {
                    Some(rest) => format!("sd{rest}"),
                    None if has(root, parent, &format!("{k}_sd")) => format!("{k}_sd"),
                    None => "sd".to_owned(),
                };
                return vec![base.to_vec(), with(parent, sd)];
            }
            vec![with(base, "mean"), with(base, "sd")]
        },
        |v| {
            Ok(format!(
                "${}\\pm{}$",
                fixed_math(number(v[0])?, d),
                fixed_math(number(v[1])?, d_sd)
            ))
        },
    )
}

/// `frac`: `successes/trials` (a Wilson result, or its `successes` field).
pub fn frac(value: Value) -> Result<Value, Error> {
    apply(
        "frac",
        &value,
        |root, base| match leaf(base) {
            Some(("successes", parent)) if !is_object(root, base) => {
                vec![base.to_vec(), with(parent, "trials")]
            }
            _ => vec![with(base, "successes"), with(base, "trials")],
        },
        |v| Ok(format!("{}/{}", count(v[0])?, count(v[1])?)),
    )
}

/// `yesno(yes, no)`: a boolean as one of two words (default `yes`/`no`), escaped.
pub fn yesno(value: Value, yes: Option<String>, no: Option<String>) -> Result<Value, Error> {
    apply("yesno", &value, itself, |v| match v[0] {
        serde_json::Value::Bool(true) => Ok(escape(yes.as_deref().unwrap_or("yes"))),
        serde_json::Value::Bool(false) => Ok(escape(no.as_deref().unwrap_or("no"))),
        other => Err(format!("it is {}, not a boolean", kind(other))),
    })
}

/// `at(path)`: the cell at a dotted path below this one (`at("regions.BRANCH.mean")`), so a
/// table's `context` can name fields as data.
pub fn at(value: Value, path: String) -> Result<Value, Error> {
    if let Some(cell) = value.downcast_object_ref::<Cell>() {
        if cell.shown.is_some() {
            return Err(invalid(format!(
                "`at` cannot look inside `{}` of `{}`: it is already formatted",
                path_string(&cell.path),
                cell.origin.audit
            )));
        }
        return Ok(Value::from_object(cell.at(&path)));
    }
    let mut v = value;
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let key = part
            .parse::<i64>()
            .map(Value::from)
            .unwrap_or_else(|_| Value::from(part));
        v = v.get_item(&key).unwrap_or(Value::UNDEFINED);
    }
    Ok(v)
}

/// `label(key)`: a context entry's label — its `tex` inserted as LaTeX when present, else its
/// `label` as escaped text; with `key`, `<key>_tex` and `<key>` (`block | label("note")`).
pub fn label(row: Value, key: Option<String>) -> Result<Value, Error> {
    let (tex_key, text_key) = match &key {
        Some(k) => (format!("{k}_tex"), k.clone()),
        None => ("tex".to_owned(), "label".to_owned()),
    };
    if let Ok(tex) = row.get_attr(&tex_key)
        && let Some(s) = tex.as_str()
    {
        return Ok(Value::from_safe_string(strip_brackets(s)));
    }
    Ok(row.get_attr(&text_key).unwrap_or(Value::UNDEFINED))
}

/// `raw`: insert a string as LaTeX, unescaped.
pub fn raw(value: Value) -> Result<Value, Error> {
    if value.downcast_object_ref::<Cell>().is_some() {
        return apply("raw", &value, itself, |v| match v[0] {
            serde_json::Value::String(s) => Ok(strip_brackets(s)),
            other => Err(format!("it is {}, not a string", kind(other))),
        });
    }
    if value.is_undefined() || value.is_none() {
        return Ok(value);
    }
    match value.as_str() {
        Some(s) => Ok(Value::from_safe_string(strip_brackets(s))),
        None => Ok(Value::from_safe_string(format::escape(&value.to_string()))),
    }
}
