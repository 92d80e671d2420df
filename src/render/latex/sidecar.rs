//! The `.tex.json` sidecar: every cell of a rendered table, in output order, with its position
//! and provenance.
//!
//! While rendering, the formatter writes each cell as `U+E000 index U+E001 text`, and keeps
//! what it knows of the cell under that index. Afterwards [`finish`] walks the output once,
//! removes the brackets and records, for each occurrence, its line and — inside a `tabular` —
//! its row (the number of `\\` since `\begin{tabular}`, header rows included, counting from 0)
//! and column (the number of `&` since the row began). Walking the final text rather than
//! counting formatter calls means a cell captured by `{% set %}` and never printed is not
//! listed, and one printed twice is listed twice.
//!
//! Format (version 1):
//!
//! ```json
//! {"version": 1, "template": "trials", "placeholders": 0, "refused": [],
//!  "cells": [{"index": 0, "line": 7, "row": 2, "column": 2, "audit": "wilson-act-ceiling",
//!             "fields": ["successes", "trials"], "filter": "frac", "status": "confirmatory",
//!             "hash": "<sha256 of the result file>", "shown": "value", "reason": null,
//!             "text": "20/20"}]}
//! ```
//!
//! `shown` is `value`, `null` (the audit gives no value, e.g. an undefined closure; `reason`
//! says why), `placeholder` (a value that does not exist) or `refused` (its status is weaker
//! than the table accepts). `audit` is null for a placeholder that is not an audit lookup; a
//! placeholder whose audit has a result names the field that result lacks in `missing`
//! (`"missing": "aucc"`; `"regions.BRNCH"` for the shortest absent prefix of a path).
//! `status` is the status of the fields the cell shows (a part of a result may have one of its
//! own), and `text` carries the marker only where it was printed: once per cell group. A field
//! of a ledger entry (the `entry` filter over a row of the `ledger` global) has no `audit` and
//! no `status`; its `hash` is the entry's (sha256 of its line) and `entry` its sequence number
//! (`"filter": "entry", "fields": ["title"], "entry": 7`).

use serde::Serialize;

use super::format::{CLOSE, OPEN, digit_value, is_reserved};
use crate::project::manifest::Status;

/// The sidecar format version.
pub const VERSION: u64 = 1;

/// What a cell shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Shown {
    Value,
    Null,
    Placeholder,
    Refused,
}

/// A cell as the formatter saw it.
#[derive(Clone, Debug)]
pub struct Emitted {
    pub audit: Option<String>,
    pub fields: Vec<String>,
    pub filter: Option<&'static str>,
    pub status: Option<Status>,
    pub hash: Option<String>,
    pub shown: Shown,
    pub reason: Option<String>,
    /// The text, without the marker.
    pub text: String,
    /// The marker of its status, if any: [`finish`] appends it once per cell group.
    pub marker: Option<String>,
    /// Where a figure plots it (the `coord` filter's `series`, `x` and `role`).
    pub plot: Option<Plot>,
    /// The sequence number of the ledger entry it shows (a cell of the `entry` filter, whose
    /// `hash` is the entry's).
    pub entry: Option<u64>,
}

/// Where a figure plots a value: its series, its x, and what it is to the point (`y`, `lo`,
/// `hi`, `q25`, ...). Absent from the sidecar for a table's cells.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Plot {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub series: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub role: Option<String>,
}

/// One cell of the sidecar.
#[derive(Clone, Debug, Serialize)]
pub struct SidecarCell {
    pub index: usize,
    /// 1-based line in the `.tex`.
    pub line: usize,
    /// Row and column in the innermost `tabular`; null outside one.
    pub row: Option<usize>,
    pub column: Option<usize>,
    pub audit: Option<String>,
    pub fields: Vec<String>,
    pub filter: Option<&'static str>,
    pub status: Option<Status>,
    pub hash: Option<String>,
    pub shown: Shown,
    pub reason: Option<String>,
    /// A placeholder's missing field: the shortest path among those it reads that its audit's
    /// result does not have (absent when the audit has no result, or the cell is no audit
    /// lookup).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub missing: Option<String>,
    /// A figure's value: its series, x and role.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub plot: Option<Plot>,
    /// A field of a ledger entry (the `entry` filter): the entry's sequence number; `hash` is
    /// the entry's (sha256 of its line in `dossier.ledger`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub entry: Option<u64>,
    /// The LaTeX inserted, marker included.
    pub text: String,
}

/// The sidecar of one table.
#[derive(Clone, Debug, Serialize)]
pub struct Sidecar {
    pub version: u64,
    pub template: String,
    pub placeholders: usize,
    pub refused: Vec<String>,
    pub cells: Vec<SidecarCell>,
}

/// Removes the brackets from `raw`, places every cell and appends the status markers. `Err`
/// names a bracket that does not belong to a cell (text inserted raw that contained one).
///
/// One marker per cell group: cells of one audit with the same marker that follow each other
/// in one cell of a table (on one line, with no `&` or `\\` between them, inside a `tabular`
/// or not) are one group, and the marker follows the last of them (`0.655 [0.48,
/// 0.81]$^\ddagger$`).
pub fn finish(raw: &str, emitted: &[Emitted]) -> Result<(String, Vec<SidecarCell>), String> {
    let raw = with_texts(raw, emitted);
    let (mut out, mut cells, ends) = place(&raw, emitted)?;
    let markers: Vec<Option<&String>> = cells
        .iter()
        .zip(&ends)
        .map(|(c, end)| {
            emitted[end.emitted]
                .marker
                .as_ref()
                .filter(|_| c.audit.is_some())
        })
        .collect();
    let same_group = |a: usize, b: usize| {
        let (x, y) = (&cells[a], &cells[b]);
        x.audit == y.audit && markers[a] == markers[b] && ends[a].segment == ends[b].segment
    };
    let printed: Vec<bool> = (0..cells.len())
        .map(|i| markers[i].is_some() && (i + 1 == cells.len() || !same_group(i, i + 1)))
        .collect();
    for i in (0..cells.len()).rev() {
        if let (true, Some(m)) = (printed[i], markers[i]) {
            out.insert_str(ends[i].offset, m);
        }
    }
    for (i, c) in cells.iter_mut().enumerate() {
        if let (true, Some(m)) = (printed[i], markers[i]) {
            c.text.push_str(m);
        }
    }
    Ok((out, cells))
}

/// The output with each cell's text put in after its bracket. The formatter writes only the
/// bracket (`U+E000 index U+E001`), so a template that captures output (`{% set %}`) and cuts
/// or replaces it can change no value: it can only break a bracket, which [`place`] refuses,
/// or drop a cell whole, which then is not listed.
fn with_texts(raw: &str, emitted: &[Emitted]) -> String {
    let mut out = String::with_capacity(raw.len());
    let mut chars = raw.chars().peekable();
    while let Some(c) = chars.next() {
        out.push(c);
        if c != OPEN {
            continue;
        }
        let mut k = 0usize;
        let mut n = 0;
        while let Some(d) = chars.peek().and_then(|&d| digit_value(d)) {
            out.push(chars.next().unwrap_or(OPEN));
            k = k.saturating_mul(10).saturating_add(d);
            n += 1;
        }
        // A whole mark gets its text; a broken one is left as it is, for `place` to report.
        if n > 0 && chars.peek() == Some(&CLOSE) {
            out.push(chars.next().unwrap_or(CLOSE));
            if let Some(e) = emitted.get(k) {
                out.push_str(&e.text);
            }
        }
    }
    out
}

/// Where a placed cell's text ends.
struct End {
    /// The index of what was emitted.
    emitted: usize,
    /// The offset in the output.
    offset: usize,
    /// The stretch of output it is in: a new one starts at every line, `&` and `\\`.
    segment: usize,
}

/// [`finish`] without the markers: the output, the cells, and where each cell's text ends.
type Placed = (String, Vec<SidecarCell>, Vec<End>);

fn place(raw: &str, emitted: &[Emitted]) -> Result<Placed, String> {
    let mut out = String::with_capacity(raw.len());
    let mut cells = Vec::new();
    let mut ends = Vec::new();
    let mut segment = 0;
    // One (row, column) per open tabular.
    let mut tables: Vec<(usize, usize)> = Vec::new();
    let mut line = 1;
    // Inside a `%` comment, `&` and `\\` mean nothing, but cells are still cells.
    let mut comment = false;
    let mut chars = raw.char_indices().peekable();
    while let Some((i, ch)) = chars.next() {
        if ch == OPEN {
            let mut k: Option<usize> = None;
            let mut closed = false;
            for (_, c) in chars.by_ref() {
                if c == CLOSE {
                    closed = true;
                    break;
                }
                k = match (k, digit_value(c)) {
                    (None, Some(d)) => Some(d),
                    (Some(k), Some(d)) => Some(k.saturating_mul(10).saturating_add(d)),
                    _ => {
                        closed = false;
                        break;
                    }
                };
            }
            let k = k
                .filter(|&k| closed && k < emitted.len())
                .ok_or_else(|| format!("a stray cell marker on line {line}"))?;
            let e = &emitted[k];
            // `with_texts` put the text right after the mark; the main loop copies it.
            let rest = chars.peek().map_or("", |&(j, _)| &raw[j..]);
            // A digit touching a value would print another number (`1{{ v }}9`).
            let digit = |c: Option<char>| c.is_some_and(|c| c.is_ascii_digit());
            let after = rest.get(e.text.len()..).and_then(|r| r.chars().next());
            if (digit(e.text.chars().next()) && digit(out.chars().next_back()))
                || (digit(e.text.chars().next_back()) && digit(after))
            {
                return Err(format!(
                    "a digit touches a value on line {line}: the number printed would not be the value"
                ));
            }
            let offset = out.len() + e.text.len();
            ends.push(End {
                emitted: k,
                offset,
                segment,
            });
            let (row, column) = match tables.last() {
                Some(&(r, c)) => (Some(r), Some(c)),
                None => (None, None),
            };
            cells.push(SidecarCell {
                index: cells.len(),
                line,
                row,
                column,
                audit: e.audit.clone(),
                fields: e.fields.clone(),
                filter: e.filter,
                status: e.status,
                hash: e.hash.clone(),
                shown: e.shown,
                reason: e.reason.clone(),
                missing: None,
                plot: e.plot.clone(),
                entry: e.entry,
                text: e.text.clone(),
            });
            continue;
        }
        if is_reserved(ch) {
            return Err(format!("a stray cell marker on line {line}"));
        }
        out.push(ch);
        match ch {
            '\n' => {
                line += 1;
                segment += 1;
                comment = false;
            }
            _ if comment => {}
            '%' => comment = true,
            '&' => {
                segment += 1;
                if let Some(t) = tables.last_mut() {
                    t.1 += 1;
                }
            }
            '\\' => {
                let rest = &raw[i + 1..];
                if rest.starts_with('\\') || rest.starts_with("tabularnewline") {
                    segment += 1;
                    if let Some(t) = tables.last_mut() {
                        *t = (t.0 + 1, 0);
                    }
                } else if rest.starts_with("begin{tabular") {
                    tables.push((0, 0));
                } else if rest.starts_with("end{tabular") {
                    tables.pop();
                }
                // Skip the control sequence's name (or its one symbol), so `\&`, `\%` and
                // `\\` are not read again.
                match chars.peek() {
                    Some(&(_, c)) if c.is_ascii_alphabetic() => {
                        while let Some(&(_, c)) = chars.peek() {
                            if !c.is_ascii_alphabetic() {
                                break;
                            }
                            out.push(c);
                            chars.next();
                        }
                    }
                    Some(&(_, c)) if c != OPEN && c != CLOSE && c != '\n' => {
                        out.push(c);
                        chars.next();
                    }
                    _ => {}
                }
            }
            _ => {}
        }
    }
    Ok((out, cells, ends))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(text: &str) -> Emitted {
        Emitted {
            audit: Some("a".into()),
            fields: vec!["x".into()],
            filter: None,
            status: Some(Status::Confirmatory),
            hash: Some("h".into()),
            shown: Shown::Value,
            reason: None,
            text: text.into(),
            marker: None,
            plot: None,
            entry: None,
        }
    }

    /// What the formatter writes for cell `k`: only its mark (`text` documents it).
    fn cell(k: usize, text: &str) -> String {
        let _ = text;
        super::super::format::mark(k)
    }

    #[test]
    fn positions_count_rows_and_columns_and_skip_escapes() {
        let raw = format!(
            "\\begin{{tabular}}{{lc}}\n\\toprule\na \\& b & c \\\\\n% x & y \\\\\n{} & {} \\\\[2pt]\n{} & z\\%\\\\\n\\end{{tabular}}\n{}\n",
            cell(0, "1"),
            cell(1, "2"),
            cell(2, "3"),
            cell(3, "4")
        );
        let (tex, cells) = finish(&raw, &[e("1"), e("2"), e("3"), e("4")]).unwrap();
        assert!(!tex.contains(OPEN) && !tex.contains(CLOSE));
        let at: Vec<_> = cells.iter().map(|c| (c.line, c.row, c.column)).collect();
        assert_eq!(
            at,
            [
                (5, Some(1), Some(0)),
                (5, Some(1), Some(1)),
                (6, Some(2), Some(0)),
                (8, None, None)
            ]
        );
    }

    #[test]
    fn a_cell_in_a_comment_is_still_listed_and_the_comment_counts_nothing() {
        let raw = format!(
            "\\begin{{tabular}}{{ll}}\n% a & b \\\\ {}\n{} & x \\\\\n\\end{{tabular}}",
            cell(0, "1"),
            cell(1, "2")
        );
        let (tex, cells) = finish(&raw, &[e("1"), e("2")]).unwrap();
        assert!(!tex.contains(OPEN), "{tex}");
        let at: Vec<_> = cells.iter().map(|c| (c.line, c.row, c.column)).collect();
        assert_eq!(at, [(2, Some(0), Some(0)), (3, Some(0), Some(0))]);
    }

    #[test]
    fn a_cell_printed_twice_is_listed_twice() {
        let raw = format!("{} {}", cell(0, "1"), cell(0, "1"));
        let (tex, cells) = finish(&raw, &[e("1")]).unwrap();
        assert_eq!(tex, "1 1");
        assert_eq!(cells.len(), 2);
        assert_eq!(cells[1].index, 1);
    }

    #[test]
    fn a_value_cannot_be_altered_after_it_was_formatted() {
        // A template that captured `0.4` and replaced or sliced it sees only the bracket.
        let m = super::super::format::mark(0);
        let (tex, cells) = finish(&format!("{m} and more"), &[e("0.4")]).unwrap();
        assert_eq!(tex, "0.4 and more");
        assert_eq!(cells[0].text, "0.4");
        // Any piece of a mark (its index digit too) is a stray.
        for cut in [&m[OPEN.len_utf8()..], &m[..m.len() - CLOSE.len_utf8()]] {
            assert!(finish(cut, &[e("0.4")]).is_err(), "{cut:?}");
        }
        let digit: String = m.chars().nth(1).into_iter().collect();
        assert!(finish(&digit, &[e("0.4")]).is_err());
    }

    #[test]
    fn a_digit_touching_a_value_is_an_error() {
        let m = super::super::format::mark(0);
        assert!(finish(&format!("1{m}"), &[e("0.4")]).is_err());
        assert!(finish(&format!("{m}9"), &[e("0.4")]).is_err());
        assert!(finish(&format!("x{m} 9"), &[e("0.4")]).is_ok());
    }

    #[test]
    fn a_stray_marker_is_an_error() {
        assert!(finish(&super::super::format::mark(7), &[e("1")]).is_err());
        assert!(finish(&format!("x{CLOSE}"), &[]).is_err());
    }
}
