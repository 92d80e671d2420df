//! Diagnostics: every problem dossier reports about a project, with where it is and how to fix it.
//!
//! A diagnostic renders like a compiler error:
//!
//! ```text
//! error: unknown field `cmdd` in run `train`
//!   --> manifests/act.yaml:4:5
//!    |
//!  4 |     cmdd: echo
//!    |     ^^^^
//!    = hint: did you mean `cmd`?
//! ```
//!
//! Messages are lowercase fragments without a trailing period; paths are in backticks.

use std::fmt::Write as _;

use crate::base::source::{FileId, Loc, SourceMap};

/// Where a diagnostic points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Label {
    pub file: FileId,
    pub loc: Loc,
}

/// One problem.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub message: String,
    pub label: Option<Label>,
    /// Secondary facts (`first defined at ...`), each rendered as `= note: ...`.
    pub notes: Vec<String>,
    pub hint: Option<String>,
}

impl Diagnostic {
    pub fn new(message: impl Into<String>) -> Self {
        Diagnostic {
            message: message.into(),
            label: None,
            notes: Vec::new(),
            hint: None,
        }
    }

    pub fn at(message: impl Into<String>, file: FileId, loc: Loc) -> Self {
        Diagnostic::new(message).with_label(file, loc)
    }

    pub fn with_label(mut self, file: FileId, loc: Loc) -> Self {
        self.label = Some(Label { file, loc });
        self
    }

    pub fn with_hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }

    pub fn with_hint_opt(mut self, hint: Option<String>) -> Self {
        if hint.is_some() {
            self.hint = hint;
        }
        self
    }

    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.notes.push(note.into());
        self
    }

    /// Renders the diagnostic with its source line and caret.
    pub fn render(&self, sources: &SourceMap) -> String {
        let mut out = format!("error: {}\n", self.message);
        if let Some(label) = self.label {
            let file = sources.get(label.file);
            let loc = label.loc;
            let gutter = loc.line.to_string().len();
            let pad = " ".repeat(gutter);
            let _ = writeln!(out, "{pad}--> {}:{}:{}", file.display, loc.line, loc.col);
            if let Some(line) = sources.line(label.file, loc.line) {
                let line = line.replace('\t', " ");
                let start = (loc.col as usize).saturating_sub(1);
                let carets = caret_width(&line, start, loc.len as usize);
                let _ = writeln!(out, "{pad} |");
                let _ = writeln!(out, "{} | {}", loc.line, line.trim_end());
                let _ = writeln!(
                    out,
                    "{pad} | {}{}",
                    " ".repeat(start.min(line.chars().count())),
                    "^".repeat(carets)
                );
            }
            for note in &self.notes {
                let _ = writeln!(out, "{pad} = note: {note}");
            }
            if let Some(hint) = &self.hint {
                let _ = writeln!(out, "{pad} = hint: {hint}");
            }
        } else {
            for note in &self.notes {
                let _ = writeln!(out, "  = note: {note}");
            }
            if let Some(hint) = &self.hint {
                let _ = writeln!(out, "  = hint: {hint}");
            }
        }
        out
    }
}

/// How many carets to draw under a token of `len_bytes` bytes starting at character `start`.
fn caret_width(line: &str, start: usize, len_bytes: usize) -> usize {
    let rest: String = line.chars().skip(start).collect();
    if rest.is_empty() {
        return 1;
    }
    let mut bytes = 0;
    let mut chars = 0;
    for c in rest.chars() {
        if bytes >= len_bytes {
            break;
        }
        bytes += c.len_utf8();
        chars += 1;
    }
    chars.max(1)
}

/// Renders a location as `file:line:col`.
pub fn location(sources: &SourceMap, file: FileId, loc: Loc) -> String {
    format!("{}:{}:{}", sources.get(file).display, loc.line, loc.col)
}

/// The candidate closest to `word`, when it is close enough to be a plausible typo.
pub fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<String> {
    let mut best: Option<(f64, &str)> = None;
    for cand in candidates {
        let score = strsim::jaro_winkler(word, cand);
        if score >= 0.8 && best.is_none_or(|(s, _)| score > s) {
            best = Some((score, cand));
        }
    }
    best.map(|(_, c)| format!("did you mean `{c}`?"))
}

/// A list of names for a hint: `a`, `b` and `c`, cut after `max`.
pub fn name_list<'a>(names: impl IntoIterator<Item = &'a str>, max: usize) -> String {
    let names: Vec<&str> = names.into_iter().collect();
    let mut shown: Vec<String> = names.iter().take(max).map(|n| format!("`{n}`")).collect();
    if names.len() > max {
        shown.push(format!("{} more", names.len() - max));
    }
    match shown.len() {
        0 => String::from("none"),
        1 => shown.remove(0),
        _ => {
            let last = shown.pop().unwrap_or_default();
            format!("{} and {last}", shown.join(", "))
        }
    }
}
