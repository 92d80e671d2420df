//! The built-in table and figure templates, embedded from `templates/` (a manifest names one by name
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
        if line.trim_end() == "context:" {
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

/// Where a release's payload keeps the built-in template `name` its tables used.
pub fn archived_path(name: &str) -> String {
    format!(".dossier/templates/{name}.tex.j2")
}
