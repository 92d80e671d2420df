//! The built-in table templates, embedded from `templates/` (a manifest names one by name
//! instead of a path), and where a release keeps those its tables used.

/// The built-in templates, embedded from `templates/`: name and source.
const BUILTINS: &[(&str, &str)] = &[
    ("two-axis", include_str!("../../templates/two-axis.tex.j2")),
    (
        "evidence-ladder",
        include_str!("../../templates/evidence-ladder.tex.j2"),
    ),
    ("trials", include_str!("../../templates/trials.tex.j2")),
    (
        "conformal",
        include_str!("../../templates/conformal.tex.j2"),
    ),
    ("floor", include_str!("../../templates/floor.tex.j2")),
    (
        "pusht-gate",
        include_str!("../../templates/pusht-gate.tex.j2"),
    ),
    (
        "predictions",
        include_str!("../../templates/predictions.tex.j2"),
    ),
];

/// Every built-in template: name and source, in the order `dossier templates` lists them.
pub fn builtins() -> &'static [(&'static str, &'static str)] {
    BUILTINS
}

/// The source of the built-in template `name`.
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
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

/// Where a release's payload keeps the built-in template `name` its tables used.
pub fn archived_path(name: &str) -> String {
    format!(".dossier/templates/{name}.tex.j2")
}
