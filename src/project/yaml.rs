//! Reading YAML: one set of parser options for every file dossier reads, and the translation of
//! parser errors into [`Diagnostic`]s.
//!
//! YAML is read with the 1.2 core schema (`yes`, `on` are strings; only `true`/`false` are
//! booleans), duplicate keys are errors, and alias replay is bounded so an alias bomb ("billion
//! laughs") is refused after a bounded amount of work and memory.

use serde::de::DeserializeOwned;
use serde_saphyr::MessageFormatter;
use serde_saphyr::options::DuplicateKeyPolicy;

use crate::base::diagnostic::{Diagnostic, did_you_mean, name_list};
use crate::base::source::{FileId, Loc, SourceMap};

mod indent;

/// Largest manifest file dossier reads.
pub const MAX_FILE_BYTES: usize = 16 * 1024 * 1024;

/// Most events that aliases may replay in one file. A manifest that reuses a block a few times
/// stays far below this; a nested alias bomb crosses it within microseconds.
pub const MAX_ALIAS_REPLAY: usize = 100_000;

/// A parser error: the message fragment and where it points.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    pub message: String,
    pub loc: Option<Loc>,
    pub hint: Option<String>,
    /// Secondary facts (what the parser itself said, when an indentation mistake explains it).
    pub notes: Vec<String>,
}

fn options() -> serde_saphyr::Options {
    let mut o = serde_saphyr::Options::default();
    o.strict_booleans = true;
    o.duplicate_keys = DuplicateKeyPolicy::Error;
    o.alias_limits.max_total_replayed_events = MAX_ALIAS_REPLAY;
    o.alias_limits.max_replay_stack_depth = 32;
    o.alias_limits.max_alias_expansions_per_anchor = 10_000;
    o
}

/// Parses `text` as a `T`. Never panics, whatever the input.
pub fn parse<T: DeserializeOwned>(text: &str) -> Result<T, ParseError> {
    if text.len() > MAX_FILE_BYTES {
        return Err(ParseError {
            message: format!(
                "file is {} bytes, more than the {} a manifest may have",
                text.len(),
                MAX_FILE_BYTES
            ),
            loc: None,
            hint: None,
            notes: Vec::new(),
        });
    }
    serde_saphyr::from_str_with_options::<T>(text, options()).map_err(|e| translate(&e, text))
}

/// Where an error sits in the document, as section and id (`runs`, `train`), read off the
/// indentation of its line and the lines above it. Good enough for block-style YAML, which is what manifests
/// are; flow-style documents just get a less specific message.
fn enclosing_keys(text: &str, loc: Loc) -> Vec<String> {
    let lines: Vec<&str> = text.split('\n').collect();
    let Some(mut idx) = (loc.line as usize).checked_sub(1) else {
        return Vec::new();
    };
    if idx >= lines.len() {
        return Vec::new();
    }
    let mut indent = (loc.col as usize).saturating_sub(1);
    let mut keys = Vec::new();
    // The error's own line counts when the error is in its value (`params: {lr: 1}`).
    idx += 1;
    while idx > 0 && indent > 0 {
        idx -= 1;
        let line = lines[idx];
        let trimmed = line.trim_start();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let ind = line.len() - trimmed.len();
        if ind < indent {
            if let Some((key, _)) = trimmed.split_once(':') {
                let key = key
                    .trim()
                    .trim_start_matches("- ")
                    .trim_matches(['"', '\'']);
                keys.push(key.to_owned());
            }
            indent = ind;
        }
    }
    keys.reverse();
    keys
}

fn singular(section: &str) -> Option<&'static str> {
    Some(match section {
        "splits" => "split",
        "preregistrations" => "preregistration",
        "amendments" => "amendment",
        "invalidations" => "invalidation",
        "artifacts" => "artifact",
        "sealed" => "sealed file",
        "runs" => "run",
        "audits" => "audit",
        "tables" => "table",
        "figures" => "figure",
        _ => return None,
    })
}

/// `run `train``, `split `forget``, ... for the declaration around `loc`, if any.
fn context(text: &str, loc: Loc) -> Option<String> {
    let keys = enclosing_keys(text, loc);
    if keys.first().map(String::as_str) == Some("release") {
        return Some("`release`".to_owned());
    }
    match keys.as_slice() {
        [section, id, ..] => singular(section).map(|s| format!("{s} `{id}`")),
        _ => None,
    }
}

/// The section, its singular and the id of the declaration around `loc`, if any.
fn entry(text: &str, loc: Loc) -> Option<(String, &'static str, String)> {
    match enclosing_keys(text, loc).as_slice() {
        [section, id, ..] => Some((section.clone(), singular(section)?, id.clone())),
        _ => None,
    }
}

/// Backticked names in `s`, in order (serde's `expected one of `a`, `b`` lists).
fn backticked(s: &str) -> Vec<&str> {
    s.split('`').skip(1).step_by(2).collect()
}

fn translate(err: &serde_saphyr::Error, text: &str) -> ParseError {
    let raw = serde_saphyr::DefaultMessageFormatter
        .format_message(err)
        .into_owned();
    let loc = Loc::of_error(err);
    let ctx = loc.and_then(|l| context(text, l));
    let in_ctx = ctx.as_ref().map(|c| format!(" in {c}")).unwrap_or_default();
    let mut hint = None;
    let message = if let Some(rest) = raw.strip_prefix("unknown field ") {
        let names = backticked(rest);
        let (field, expected) = names.split_first().map_or(("", &[][..]), |(f, e)| (*f, e));
        let top_level = loc.is_some_and(|l| l.col == 1) && ctx.is_none();
        hint = did_you_mean(field, expected.iter().copied()).or_else(|| {
            Some(format!(
                "expected {}",
                name_list(expected.iter().copied(), expected.len())
            ))
        });
        if top_level
            && (singular(field).is_some() || field == "release")
            && expected.contains(&"include")
        {
            hint = Some(format!(
                "`{field}` is a manifest section: put it in a manifest file that `include` lists \
                 (e.g. `manifests/{field}.yaml`)"
            ));
        }
        if top_level {
            format!("unknown top-level key `{field}`")
        } else {
            format!("unknown field `{field}`{in_ctx}")
        }
    } else if let Some(rest) = raw.strip_prefix("unknown variant ") {
        let names = backticked(rest);
        let (value, expected) = names.split_first().map_or(("", &[][..]), |(f, e)| (*f, e));
        hint = did_you_mean(value, expected.iter().copied()).or_else(|| {
            Some(format!(
                "expected {}",
                name_list(expected.iter().copied(), expected.len())
            ))
        });
        format!("unknown value `{value}`{in_ctx}")
    } else if let Some(rest) = raw.strip_prefix("missing field ") {
        format!("missing field {rest}{in_ctx}")
    } else if let Some(rest) = raw.strip_prefix("duplicate mapping key: ") {
        let key = rest
            .split(", set DuplicateKeyPolicy")
            .next()
            .unwrap_or(rest);
        hint = Some("each key may appear once in a mapping".to_owned());
        format!("duplicate key `{key}`{in_ctx}")
    } else if raw.contains("alias") || raw.starts_with("budget breached") {
        hint = Some(format!(
            "aliases may replay at most {MAX_ALIAS_REPLAY} events per file; this looks like an alias bomb"
        ));
        "yaml aliases expand beyond the limit".to_owned()
    } else if let Some(kind) = raw.strip_prefix("matrix value is ") {
        let token = loc
            .and_then(|l| text.get(l.offset as usize..(l.offset + l.len) as usize))
            .unwrap_or("")
            .to_owned();
        hint = Some(if kind == "a float" {
            format!(
                "matrix values are integers or strings: write \"{token}\" and convert in the command"
            )
        } else {
            "matrix values are integers or strings".to_owned()
        });
        format!("matrix value `{token}`{in_ctx} is {kind}")
    } else if matches!(
        err.without_snippet(),
        serde_saphyr::Error::ExternalMessage { .. }
    ) {
        format!("invalid yaml: {}", raw.trim_end_matches('.'))
    } else {
        let mut m = raw.clone();
        if let Some(first) = m.get(..1) {
            let lower = first.to_lowercase();
            m.replace_range(..1, &lower);
        }
        let m = m.trim_end_matches('.').to_owned();
        if in_ctx.is_empty() {
            m
        } else {
            format!("{m}{in_ctx}")
        }
    };
    // A mis-indented line shows up as its consequence; say what the indentation made of it.
    if let Some(l) = loc {
        let around = entry(text, l);
        let found = indent::explain(
            text,
            l,
            around
                .as_ref()
                .map(|(s, one, id)| (s.as_str(), *one, id.as_str())),
            &raw,
            &crate::project::schema::entry_fields,
        );
        if let Some(e) = found {
            return ParseError {
                message: e.message,
                loc: Some(e.loc),
                hint: Some(e.hint),
                notes: vec![format!("as read: {message}")],
            };
        }
    }
    if hint.is_none()
        && let Some(l) = loc
        && text
            .split('\n')
            .nth(l.line.saturating_sub(1) as usize)
            .is_some_and(indent::unquoted_template_in_flow)
    {
        hint = Some(
            "inside `{...}` and `[...]`, quote a templated string: `\"runs/{{ seed }}.json\"`"
                .to_owned(),
        );
    }
    ParseError {
        message,
        loc,
        hint,
        notes: Vec::new(),
    }
}

/// Parses file `file` of `sources`, reporting a failure as a diagnostic.
pub fn parse_file<T: DeserializeOwned>(sources: &SourceMap, file: FileId) -> Result<T, Diagnostic> {
    parse(&sources.get(file).text).map_err(|e| {
        let mut d = Diagnostic::new(e.message).with_hint_opt(e.hint);
        for note in e.notes {
            d = d.with_note(note);
        }
        match e.loc {
            Some(loc) => d.with_label(file, loc),
            None => d.with_note(format!("in `{}`", sources.get(file).display)),
        }
    })
}
