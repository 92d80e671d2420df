//! What an indentation mistake made of a document, for the messages of [`super::translate`].
//!
//! A parser reports the consequence of a mis-indented line, not the line: a dedented field
//! of a run becomes a run of its own (so the run it belonged to lacks a field), and an
//! over-indented key continues the value above it (so "mapping values are not allowed"). This
//! module reads the indentation of the lines around an error, as `enclosing_keys` does, and says
//! what the parser read instead. It works on block-style YAML, which is what manifests are;
//! anything else gets no explanation, never a wrong one it could avoid.

use crate::base::source::Loc;

/// One non-blank, non-comment line.
struct Line<'a> {
    /// 1-based line number.
    number: u32,
    /// Byte offset of the line in the text.
    offset: usize,
    indent: usize,
    /// The line without its indentation.
    text: &'a str,
}

impl Line<'_> {
    /// The key of a `key: value` or `key:` line (plain or quoted), and the value after it
    /// (without a trailing comment; empty for a block opener).
    fn key_value(&self) -> Option<(&str, &str)> {
        let t = self.text;
        let (key, rest) = if let Some(q @ ('"' | '\'')) = t.chars().next() {
            let end = t[1..].find(q)? + 1;
            (&t[1..end], &t[end + 1..])
        } else {
            let colon = t
                .find(": ")
                .or_else(|| t.ends_with(':').then(|| t.len() - 1))?;
            (&t[..colon], &t[colon..])
        };
        let plain_key = !key.is_empty()
            && key
                .chars()
                .all(|c| c.is_alphanumeric() || matches!(c, '_' | '-' | '.' | '@' | '=' | '/'));
        if !plain_key || key.starts_with('-') {
            return None;
        }
        let value = rest.strip_prefix(':')?;
        if !(value.is_empty() || value.starts_with([' ', '\t'])) {
            return None;
        }
        let value = value.trim();
        let value = match value.find(" #") {
            Some(i) => value[..i].trim_end(),
            None if value.starts_with('#') => "",
            None => value,
        };
        Some((key, value))
    }

    fn loc(&self, len: usize) -> Loc {
        Loc {
            line: self.number,
            col: self.indent as u32 + 1,
            offset: (self.offset + self.indent) as u32,
            len: len as u32,
        }
    }
}

fn lines(text: &str) -> Vec<Line<'_>> {
    let mut out = Vec::new();
    let mut offset = 0;
    for (i, raw) in text.split('\n').enumerate() {
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        let trimmed = line.trim_start_matches(' ');
        if !trimmed.is_empty() && !trimmed.starts_with('#') && !trimmed.trim().is_empty() {
            out.push(Line {
                number: i as u32 + 1,
                offset,
                indent: line.len() - trimmed.len(),
                text: trimmed.trim_end(),
            });
        }
        offset += raw.len() + 1;
    }
    out
}

/// What the indentation made of the document near a parser error.
#[derive(Debug, PartialEq, Eq)]
pub struct Explanation {
    pub message: String,
    /// The mis-indented key.
    pub loc: Loc,
    pub hint: String,
}

/// Explains the error at `loc` by an indentation mistake, when the lines around it show one.
/// `fields` gives the field names of a section's entries (`runs` → `cmd`, `status`, ...);
/// `entry` is the declaration around the error (`runs`, `run`, `train`) and `raw` the parser's
/// message (`missing field `status``, `unknown field `lr`, expected ...`).
pub fn explain(
    text: &str,
    loc: Loc,
    entry: Option<(&str, &str, &str)>,
    raw: &str,
    fields: &dyn Fn(&str) -> Vec<String>,
) -> Option<Explanation> {
    let lines = lines(text);
    let named = |prefix: &str| raw.strip_prefix(prefix).and_then(|r| r.split('`').nth(1));
    over_indented(&lines, loc)
        .or_else(|| {
            let entry = entry?;
            dedented(
                &lines,
                loc,
                named("missing field "),
                entry,
                &fields(entry.0),
            )
        })
        .or_else(|| {
            let entry = entry?;
            emptied(
                &lines,
                loc,
                named("unknown field ")?,
                entry,
                &fields(entry.0),
            )
        })
}

/// An unknown field right below an empty `key:` at its own indentation: it was meant under
/// that key (`params:` then `lr: 1` not indented), which is read as empty. Only for a name
/// that is not a misspelt field.
fn emptied(
    lines: &[Line<'_>],
    loc: Loc,
    unknown: &str,
    (_, singular, id): (&str, &str, &str),
    fields: &[String],
) -> Option<Explanation> {
    // A misspelt field (`dpes`) is a typo, whatever is above it.
    if crate::base::diagnostic::did_you_mean(unknown, fields.iter().map(String::as_str)).is_some() {
        return None;
    }
    let at = lines.iter().position(|l| l.number == loc.line)?;
    let (below, above) = (&lines[at], lines.get(at.checked_sub(1)?)?);
    let (key, _) = below.key_value()?;
    let (opener, value) = above.key_value()?;
    if key != unknown || below.indent != above.indent || !value.is_empty() {
        return None;
    }
    Some(Explanation {
        message: format!(
            "`{key}` is at the indentation of `{opener}` above it, so `{opener}` is read as empty and `{key}` as a field of {singular} `{id}`"
        ),
        loc: below.loc(key.len()),
        hint: format!("indent `{key}:` (and what else belongs to `{opener}`) under `{opener}:`"),
    })
}

/// A `key:` line indented deeper than the `key: value` line above it: YAML reads it as part of
/// that value (a plain scalar continued, or a flow value followed by garbage). The error is on
/// that line or on the value above it.
fn over_indented(lines: &[Line<'_>], loc: Loc) -> Option<Explanation> {
    let at = lines.iter().position(|l| l.number >= loc.line)?;
    [at, at + 1].into_iter().find_map(|x| {
        let (below, above) = (lines.get(x)?, lines.get(x.checked_sub(1)?)?);
        if x == at + 1 && lines[at].number != loc.line {
            return None;
        }
        let (key, _) = below.key_value()?;
        let (owner, value) = above.key_value()?;
        let blockish = value.is_empty() || value.starts_with(['|', '>', '&', '!']);
        if below.indent <= above.indent || blockish || !complete(value) {
            return None;
        }
        Some(Explanation {
            message: format!(
                "`{key}` is indented more than `{owner}` on the line above ({} spaces, not {}), so it is read as part of the value of `{owner}`, not as a key beside it",
                below.indent, above.indent
            ),
            loc: below.loc(key.len()),
            hint: format!("indent `{key}:` as `{owner}:` is ({} spaces)", above.indent),
        })
    })
}

/// Whether a one-line value is complete: its quotes closed and its brackets balanced (a flow
/// collection or a quoted string may go on over the next lines).
fn complete(value: &str) -> bool {
    let (mut depth, mut quote) = (0i64, None::<char>);
    for c in value.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '"' | '\'' if depth > 0 || value.starts_with(c) => quote = Some(c),
                '{' | '[' => depth += 1,
                '}' | ']' => depth -= 1,
                _ => {}
            },
        }
    }
    quote.is_none() && depth <= 0
}

/// Entries of a section named like a field of its entries, after the entry the error is in
/// (or containing it): dedented fields, each read as an entry of its own.
fn dedented(
    lines: &[Line<'_>],
    loc: Loc,
    missing: Option<&str>,
    (section, singular, id): (&str, &str, &str),
    fields: &[String],
) -> Option<Explanation> {
    let is_field = |k: &str| fields.iter().any(|f| f == k);
    // The section's line: the last top-level `section:` at or before the error.
    let start = lines.iter().rposition(|l| {
        l.indent == 0 && l.number <= loc.line && l.key_value().map(|k| k.0) == Some(section)
    })?;
    let indent = lines.get(start + 1)?.indent;
    if indent == 0 {
        return None;
    }
    // The section's entries: (line index, key).
    let entries: Vec<(usize, &str)> = lines[start + 1..]
        .iter()
        .enumerate()
        .take_while(|(_, l)| l.indent >= indent)
        .filter(|(_, l)| l.indent == indent)
        .filter_map(|(i, l)| Some((start + 1 + i, l.key_value()?.0)))
        .collect();
    let here = entries
        .iter()
        .rposition(|&(i, k)| k == id && lines[i].number <= loc.line)?;
    // The entry the dedented fields belong to: the nearest one before them not named like a
    // field (none when the section opens with a field).
    let owner = entries[..=here].iter().rposition(|&(_, k)| !is_field(k));
    let first = owner.map_or(0, |o| o + 1);
    let suspects: Vec<(usize, &str)> = entries[first..]
        .iter()
        .take_while(|&&(_, k)| is_field(k))
        .copied()
        .collect();
    if suspects.is_empty() || here >= first + suspects.len() {
        return None;
    }
    // Fields of the owner that the suspects took with them (their own children).
    let mut taken = Vec::new();
    let mut children = false;
    for &(i, _) in &suspects {
        let child = lines.get(i + 1).map_or(0, |l| l.indent);
        if child <= indent {
            continue;
        }
        children = true;
        for l in lines[i + 1..].iter().take_while(|l| l.indent > indent) {
            if l.indent == child
                && let Some((k, _)) = l.key_value()
                && is_field(k)
            {
                taken.push(k);
            }
        }
    }
    let keys: Vec<&str> = suspects.iter().map(|&(_, k)| k).collect();
    // An error in the owner itself is this mistake's only when it misses what was dedented.
    if owner == Some(here) && !missing.is_some_and(|m| keys.contains(&m) || taken.contains(&m)) {
        return None;
    }
    let names = |ks: &[&str]| crate::base::diagnostic::name_list(ks.iter().copied(), ks.len());
    let article = if singular.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    };
    let mut message = if let [key] = keys[..] {
        format!(
            "`{key}` is at the indentation of `{section}` entries, so it is read as {article} {singular} named `{key}`"
        )
    } else {
        format!(
            "{} are at the indentation of `{section}` entries, so they are read as {singular}s of those names",
            names(&keys)
        )
    };
    let it = match (&keys[..], children) {
        ([key], true) => format!("`{key}:` and the lines under it"),
        ([key], false) => format!("`{key}:`"),
        (_, true) => format!("{} and the lines under them", names(&keys)),
        (_, false) => names(&keys),
    };
    let hint = match owner {
        Some(o) => {
            let (owner_line, owner_id) = entries[o];
            if !taken.is_empty() {
                let verb = if taken.len() == 1 {
                    "belongs"
                } else {
                    "belong"
                };
                let after = if keys.len() == 1 { "it" } else { "them" };
                message.push_str(&format!(
                    "; {} after {after} {verb} to that {singular}, not to `{owner_id}`",
                    names(&taken)
                ));
            }
            let field_indent = lines
                .get(owner_line + 1)
                .filter(|l| l.indent > indent)
                .map_or(indent + 2, |l| l.indent);
            format!(
                "indent {it} by {} more spaces, under `{owner_id}`",
                field_indent - indent
            )
        }
        None => format!(
            "each entry of `{section}` is an id with its fields under it: add a line `ID:` above {} and indent them under it",
            names(&keys)
        ),
    };
    Some(Explanation {
        message,
        loc: lines[suspects[0].0].loc(keys[0].len()),
        hint,
    })
}

/// Whether `line` has a `{{ ... }}` or `{% ... %}` template unquoted inside a flow collection
/// (`{...}` or `[...]`) or opening a value, where YAML reads its braces as structure.
pub fn unquoted_template_in_flow(line: &str) -> bool {
    let b = line.as_bytes();
    let (mut depth, mut quote, mut i) = (0usize, None::<u8>, 0);
    while i < b.len() {
        let c = b[i];
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                b'"' | b'\'' => quote = Some(c),
                b'#' if i > 0 && b[i - 1] == b' ' => return false,
                b'{' if matches!(b.get(i + 1), Some(b'{' | b'%')) => {
                    // Inside a flow collection, or opening a value (which YAML then reads as
                    // a flow mapping).
                    let before = line[..i].trim_end();
                    if depth > 0 || before.is_empty() || before.ends_with([':', '-']) {
                        return true;
                    }
                    let close: &[u8] = if b[i + 1] == b'{' { b"}}" } else { b"%}" };
                    match b[i..].windows(2).position(|w| w == close) {
                        Some(p) => i += p + 1,
                        None => return false,
                    }
                }
                b'{' | b'[' => depth += 1,
                b'}' | b']' => depth = depth.saturating_sub(1),
                _ => {}
            },
        }
        i += 1;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn templates_in_flow_collections_are_found_and_others_are_not() {
        assert!(unquoted_template_in_flow(
            "    outs: {model: runs/{{ seed }}/m.json}"
        ));
        assert!(unquoted_template_in_flow("    deps: [a, {{ x }}]"));
        assert!(!unquoted_template_in_flow(
            "    cmd: echo hi > {{ outs.o }}"
        ));
        assert!(!unquoted_template_in_flow(
            "    outs: {model: \"runs/{{ seed }}/m.json\"}"
        ));
        assert!(!unquoted_template_in_flow("    cmd: echo {{ a }} {b}"));
        assert!(unquoted_template_in_flow("    cmd: {{ tool }} --x"));
        assert!(unquoted_template_in_flow("      - {{ out }}"));
    }
}
