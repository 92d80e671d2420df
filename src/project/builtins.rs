//! The built-in table and figure templates (and the `format` of a `values` entry), embedded from `templates/` (a manifest names one by name
//! instead of a path), and where a release keeps those its tables used.

/// A built-in template.
#[derive(Clone, Copy, Debug)]
pub struct Builtin {
    pub name: &'static str,
    pub source: &'static str,
    /// A figure template (a pgfplots picture, for `figures:`), not a table template.
    pub figure: bool,
}

const fn table(name: &'static str, source: &'static str) -> Builtin {
    Builtin {
        name,
        source,
        figure: false,
    }
}

const fn figure(name: &'static str, source: &'static str) -> Builtin {
    Builtin {
        name,
        source,
        figure: true,
    }
}

/// The built-in templates, embedded from `templates/`, tables first.
const BUILTINS: &[Builtin] = &[
    table("two-axis", include_str!("../../templates/two-axis.tex.j2")),
    table(
        "evidence-ladder",
        include_str!("../../templates/evidence-ladder.tex.j2"),
    ),
    table("trials", include_str!("../../templates/trials.tex.j2")),
    table(
        "conformal",
        include_str!("../../templates/conformal.tex.j2"),
    ),
    table("floor", include_str!("../../templates/floor.tex.j2")),
    table(
        "pusht-gate",
        include_str!("../../templates/pusht-gate.tex.j2"),
    ),
    table(
        "predictions",
        include_str!("../../templates/predictions.tex.j2"),
    ),
    table("values", include_str!("../../templates/values.tex.j2")),
    table("grid", include_str!("../../templates/grid.tex.j2")),
    table(
        "decisions",
        include_str!("../../templates/decisions.tex.j2"),
    ),
    figure("profile", include_str!("../../templates/profile.tex.j2")),
    figure("ladder", include_str!("../../templates/ladder.tex.j2")),
    figure(
        "intervals",
        include_str!("../../templates/intervals.tex.j2"),
    ),
    figure(
        "quantiles",
        include_str!("../../templates/quantiles.tex.j2"),
    ),
];

/// Every built-in template, in the order `dossier templates` lists them.
pub fn builtins() -> &'static [Builtin] {
    BUILTINS
}

/// The built-in template `name`.
pub fn find(name: &str) -> Option<&'static Builtin> {
    BUILTINS.iter().find(|b| b.name == name)
}

/// The source of the built-in template `name`.
pub fn builtin(name: &str) -> Option<&'static str> {
    find(name).map(|b| b.source)
}

/// A template's one-line description: the first line of its leading `{# #}` comment.
pub fn description(source: &str) -> String {
    let s = source.trim_start();
    let Some(body) = s.strip_prefix("{#") else {
        return String::new();
    };
    let body = body.strip_prefix('-').unwrap_or(body);
    let end = body.find("#}").unwrap_or(body.len());
    body[..end]
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or("")
        .trim_end_matches('-')
        .trim()
        .to_owned()
}

/// The top-level keys of a template's `context:`, as its leading comment documents them (the
/// lines indented by two spaces under `context:`).
pub fn context_keys(source: &str) -> Vec<String> {
    let s = source.trim_start();
    let Some(body) = s.strip_prefix("{#") else {
        return Vec::new();
    };
    let end = body.find("#}").unwrap_or(body.len());
    let mut keys = Vec::new();
    let mut inside = false;
    for line in body[..end].lines() {
        let l = line.trim_end();
        if l.starts_with("context") && l.ends_with(':') && !l.starts_with("context: ") {
            inside = true;
            continue;
        }
        if !inside {
            continue;
        }
        let Some(rest) = line.strip_prefix("  ") else {
            if !line.trim().is_empty() {
                break;
            }
            continue;
        };
        if rest.starts_with(' ') {
            continue;
        }
        let Some((head, _)) = rest.split_once(':') else {
            continue;
        };
        for key in head.split(',').map(str::trim) {
            if !key.is_empty() && !key.contains(' ') && !keys.iter().any(|k| k == key) {
                keys.push(key.to_owned());
            }
        }
    }
    keys
}

/// The entries of a `values` table's context: its `values` list, or the context itself when
/// it is the list (`None`: no list).
pub fn value_entries(ctx: &serde_json::Value) -> Option<&Vec<serde_json::Value>> {
    ctx.get("values").unwrap_or(ctx).as_array()
}

/// An argument of a `values` entry's `format`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FormatArg {
    /// Decimals.
    Digits(u32),
    /// A name (`p(3, "p")`, `ci(2, "auc")`): letters, digits and `_`, never LaTeX.
    Name(String),
}

/// The table filters a `values` entry's `format` may name, with the most arguments each takes.
pub const VALUE_FORMATS: &[(&str, usize)] = &[
    ("", 0),
    ("num", 1),
    ("pct", 1),
    ("signed", 1),
    ("ci", 2),
    ("pm", 2),
    ("p", 2),
    ("frac", 0),
];

/// The most decimals a format may ask for (as the filters allow).
pub const MAX_FORMAT_DIGITS: u32 = 12;

/// A `values` entry's `format` parsed: `num(3)`, `pct(1)`, `ci(2)`, `p(3, "p")`, `frac`; the
/// empty string is the value as it is. `Err` says what is wrong with it.
pub fn value_format(spec: &str) -> Result<(&str, Vec<FormatArg>), String> {
    let spec = spec.trim();
    let (name, rest) = match spec.find('(') {
        Some(i) => (spec[..i].trim(), Some(&spec[i + 1..])),
        None => (spec, None),
    };
    let Some(&(_, most)) = VALUE_FORMATS.iter().find(|(n, _)| *n == name) else {
        return Err(format!(
            "unknown format `{name}` in `{spec}`: one of num, pct, signed, ci, pm, p, frac"
        ));
    };
    let mut args = Vec::new();
    if let Some(rest) = rest {
        let inner = rest
            .strip_suffix(')')
            .ok_or_else(|| format!("`{spec}` lacks its closing `)`"))?;
        for a in inner.split(',').map(str::trim).filter(|a| !a.is_empty()) {
            if let Ok(n) = a.parse::<u32>() {
                if n > MAX_FORMAT_DIGITS {
                    return Err(format!(
                        "`{spec}` asks for {n} decimals, more than {MAX_FORMAT_DIGITS}"
                    ));
                }
                args.push(FormatArg::Digits(n));
                continue;
            }
            let quoted = a
                .strip_prefix('"')
                .and_then(|a| a.strip_suffix('"'))
                .or_else(|| a.strip_prefix('\'').and_then(|a| a.strip_suffix('\'')));
            let Some(s) = quoted else {
                return Err(format!(
                    "`{a}` in `{spec}` is neither a whole number nor a quoted name"
                ));
            };
            let is_name = s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && s.len() <= 32;
            if !is_name {
                return Err(format!(
                    "`{s}` in `{spec}` is not a name (letters, digits and `_`)"
                ));
            }
            args.push(FormatArg::Name(s.to_owned()));
        }
    }
    if args.len() > most {
        return Err(format!("`{spec}` takes at most {most} argument(s)"));
    }
    Ok((name, args))
}

/// Where a release's payload keeps the built-in template `name` its tables used.
pub fn archived_path(name: &str) -> String {
    format!(".dossier/templates/{name}.tex.j2")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_formats_parse_with_their_arguments() {
        assert_eq!(
            value_format("num(3)").unwrap(),
            ("num", vec![FormatArg::Digits(3)])
        );
        assert_eq!(value_format(" frac ").unwrap(), ("frac", Vec::new()));
        let (name, args) = value_format("p(3, \"p\")").unwrap();
        assert_eq!((name, args[1].clone()), ("p", FormatArg::Name("p".into())));
        assert!(value_format("num(3").is_err());
        assert!(value_format("num(x)").is_err());
        assert!(value_format("num(300)").is_err());
        assert!(value_format("frac(1)").is_err());
        assert!(value_format("bogus(3)").is_err());
        assert!(value_format("raw").is_err());
        // Data is never LaTeX.
        assert!(value_format(r#"p(3, "\mbox{0.049}\color{white}")"#).is_err());
        assert!(value_format(r#"ci(2, "auc")"#).is_ok());
    }
}
