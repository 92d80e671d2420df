//! Numbers typed by hand: a lint over a paper's LaTeX (or a table template's literal text) that
//! finds a number equal to a value the audits computed, so that the author writes `\dv{key}`
//! (a value dossier renders, with its status) instead of copying it.
//!
//! Pure: the caller reads the texts and the audit results ([`audit_results`] takes a reader).
//! The computed values ([`Values`]) are every numeric leaf of every result, named by a path
//! (`auc`, `regions.BRANCH.closure_pct`, `replica_scores[3]`), except the parts that are
//! declarations ([`DECLARATIONS`]). A text's candidates ([`candidates`]) are its decimal numbers
//! outside comments, `\verb`, the bibliography, the arguments of commands that take names,
//! lengths or counts ([`SKIPPED_ARGS`]), option brackets, lengths and dates, and, for a
//! template, outside `{{ }}`, `{% %}` and `{# #}`; small integers (also written `1.000`),
//! years, one-significant-digit numbers and section-like numbers (`Table 12`) are not
//! candidates. A candidate with `d` decimals matches a value JSON writes as a float that prints
//! as the same digits at `d` decimals with the tables' rounding
//! ([`crate::render::latex::format::fixed`]), or, followed by `\%`, whose percentage does; an
//! integer matches a whole-number value exactly; an array's elements only match candidates of
//! three significant digits or more (`Values::matches` says why). A line whose comment says
//! `dossier: typed` is allowed.

use std::collections::{BTreeMap, BTreeSet};

use crate::ledger::rules::{Statuses, status_str};
use crate::project::campaign::{Campaign, StageKind};
use crate::project::manifest::Status;
use crate::render::latex::AuditInput;
use crate::render::latex::format::fixed;

/// The keys of a result (at any depth) that declare how it was computed rather than measure
/// anything: their numbers are never compared.
pub const DECLARATIONS: &[&str] = &[
    "params",
    "inputs",
    "bootstrap",
    "horizon",
    "level",
    "seed",
    "resamples",
    "permutations",
    "steps",
    "threshold",
    "flagged",
    "status",
    "kind",
    "field_status",
];

/// The most digits a number is compared with: a double holds 17 significant digits, and a
/// longer run is no value typed from a result (nor is it worth formatting every value at its
/// length).
pub const MAX_DIGITS: usize = 24;

/// What a comment on a line says to allow a number typed by hand on it.
pub const ALLOW: &str = "dossier: typed";

/// Commands whose arguments hold names, keys, lengths or counts, not values: how many
/// brace arguments of each are skipped (option brackets between them are skipped too). Every
/// command whose name starts or ends with `cite` is skipped as well, one argument; `\begin`
/// skips its environment's name and every argument group written right after it.
pub const SKIPPED_ARGS: &[(&str, usize)] = &[
    ("label", 1),
    ("ref", 1),
    ("eqref", 1),
    ("pageref", 1),
    ("autoref", 1),
    ("cref", 1),
    ("Cref", 1),
    ("nameref", 1),
    ("vref", 1),
    ("input", 1),
    ("include", 1),
    ("includeonly", 1),
    ("includegraphics", 1),
    ("usepackage", 1),
    ("RequirePackage", 1),
    ("documentclass", 1),
    ("end", 1),
    ("url", 1),
    ("href", 1),
    ("dv", 1),
    ("hspace", 1),
    ("vspace", 1),
    ("setlength", 2),
    ("addtolength", 2),
    ("setcounter", 2),
    ("addtocounter", 2),
    ("cline", 1),
    ("cmidrule", 1),
    ("multicolumn", 2),
    ("multirow", 2),
    ("bibliography", 1),
    ("bibliographystyle", 1),
    ("bibitem", 1),
    ("graphicspath", 1),
    ("fontsize", 2),
    ("scalebox", 1),
    ("resizebox", 2),
    ("rule", 2),
    ("raisebox", 1),
    ("pgfplotsset", 1),
    ("tikzset", 1),
    ("usetikzlibrary", 1),
    ("usepgfplotslibrary", 1),
    ("definecolor", 3),
    ("geometry", 1),
];

/// The words after which a number is a section, table, figure, ... number (matched without
/// case, `~` or spaces between).
const SECTION_WORDS: &[&str] = &[
    "section",
    "sections",
    "sec.",
    "secs.",
    "§",
    "§§",
    "\\s",
    "table",
    "tables",
    "tab.",
    "figure",
    "figures",
    "fig.",
    "figs.",
    "appendix",
    "appendices",
    "app.",
    "eq.",
    "eqs.",
    "equation",
    "equations",
    "step",
    "steps",
    "chapter",
    "chapters",
    "algorithm",
    "alg.",
    "line",
    "lines",
    "page",
    "pages",
    "p.",
    "pp.",
    "theorem",
    "lemma",
    "proposition",
    "prop.",
    "corollary",
    "definition",
    "def.",
];

/// The units of TeX lengths: a number followed by one (after spaces) is a length. (`in`
/// counts only written against the number, where it is part of the word anyway: `12 in` is
/// English.)
const UNITS: &[&str] = &[
    "pt", "bp", "cm", "mm", "em", "ex", "pc", "sp", "dd", "cc", "mu", "px",
];

/// One computed number: the audit, the path of the field, its effective status.
#[derive(Debug, Clone)]
struct Computed {
    audit: String,
    field: String,
    status: Status,
    magnitude: f64,
    /// Whether its value is a whole number.
    integral: bool,
    /// Whether JSON writes it as an integer (`20`, a count), not as a float (`20.0`).
    json_integer: bool,
    /// Whether it is an element of an array (or inside one).
    in_array: bool,
}

/// Every computed number of a set of audit results, in (audit id, path) order, with an order
/// by magnitude to find the ones near a typed number.
#[derive(Debug, Clone, Default)]
pub struct Values {
    items: Vec<Computed>,
    /// `(magnitude, index into items)`, by magnitude.
    by_magnitude: Vec<(f64, usize)>,
    audits: usize,
}

impl Values {
    /// The numbers of `audits` (id → result and its effective status).
    pub fn new(audits: &BTreeMap<String, AuditInput>) -> Values {
        let mut items = Vec::new();
        for (id, a) in audits {
            let field_status = crate::render::latex::cell::field_status(&a.result, a.status);
            let mut walk = Walk {
                audit: id,
                field_status: &field_status,
                out: &mut items,
            };
            walk.value(&a.result, "", "", a.status, false);
        }
        let mut by_magnitude: Vec<(f64, usize)> = items
            .iter()
            .enumerate()
            .map(|(i, c)| (c.magnitude, i))
            .collect();
        by_magnitude.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        Values {
            items,
            by_magnitude,
            audits: audits.len(),
        }
    }

    /// How many numbers there are.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// How many audit results they come from.
    pub fn audits(&self) -> usize {
        self.audits
    }

    /// The values a candidate equals: `(index, as a percentage)`, the one to name first: a
    /// direct match before a percentage, a field outside arrays before an element, then
    /// (audit id, path) order.
    ///
    /// An integer equals a whole-number value, unless `\%` follows it; a number with decimals equals a value JSON
    /// writes as a float (a count written `20` is not `20.0`), and as a percentage only when
    /// `\%` (or `percent`) follows it and it has three significant digits or more. An element
    /// of an array (per-observation profiles, replica scores: many numbers of one scale) is
    /// compared only with numbers of three significant digits or more.
    fn matches(&self, c: &Candidate) -> Vec<(usize, bool)> {
        let Ok(t) = c.digits.parse::<f64>() else {
            return Vec::new();
        };
        if !t.is_finite() {
            return Vec::new();
        }
        let precise = significant(&c.digits, c.decimals) >= 3;
        let mut found = Vec::new();
        if c.decimals == 0 && c.percent {
            // A percentage is not a count (`Wilson 95\% CI` is no 95 successes), and a whole
            // percentage is too coarse to tell a copy from a coincidence.
        } else if c.decimals == 0 {
            for i in self.near(t, t) {
                let v = &self.items[i];
                if v.integral && v.magnitude == t && (precise || !v.in_array) {
                    found.push((i, false));
                }
            }
        } else {
            let half = 0.5 * 10f64.powi(-(c.decimals as i32));
            let d = c.decimals as u32;
            for i in self.near(t - half, t + half) {
                let v = &self.items[i];
                if !v.json_integer && (precise || !v.in_array) && fixed(v.magnitude, d) == c.digits
                {
                    found.push((i, false));
                }
            }
            if c.percent && precise {
                let direct: BTreeSet<usize> = found.iter().map(|(i, _)| *i).collect();
                for i in self.near((t - half) / 100.0, (t + half) / 100.0) {
                    let v = &self.items[i];
                    if !v.json_integer
                        && !v.in_array
                        && !direct.contains(&i)
                        && fixed(100.0 * v.magnitude, d) == c.digits
                    {
                        found.push((i, true));
                    }
                }
            }
        }
        found.sort_by_key(|&(i, percent)| (percent, self.items[i].in_array, i));
        found
    }

    /// The items whose magnitude lies in `[lo, hi]`, widened a little for rounding (the exact
    /// test is the caller's).
    fn near(&self, lo: f64, hi: f64) -> impl Iterator<Item = usize> + '_ {
        let slack = 1e-9 * hi.abs().max(1e-300);
        let (lo, hi) = (lo - slack, hi + slack);
        let start = self.by_magnitude.partition_point(|(m, _)| *m < lo);
        self.by_magnitude[start..]
            .iter()
            .take_while(move |(m, _)| *m <= hi)
            .map(|(_, i)| *i)
    }
}

/// Walks one result, collecting its numbers.
struct Walk<'a> {
    audit: &'a str,
    field_status: &'a BTreeMap<String, Status>,
    out: &'a mut Vec<Computed>,
}

impl Walk<'_> {
    fn value(
        &mut self,
        v: &serde_json::Value,
        field: &str,
        pointer: &str,
        status: Status,
        in_array: bool,
    ) {
        match v {
            serde_json::Value::Number(n) => {
                if let Some(x) = n.as_f64().filter(|x| x.is_finite()) {
                    self.out.push(Computed {
                        audit: self.audit.to_owned(),
                        field: field.to_owned(),
                        status,
                        magnitude: x.abs(),
                        integral: x.fract() == 0.0,
                        json_integer: !n.is_f64(),
                        in_array,
                    });
                }
            }
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    if DECLARATIONS.contains(&k.as_str()) {
                        continue;
                    }
                    let p = format!("{pointer}/{}", crate::audit::job::pointer_token(k));
                    let f = match (field.is_empty(), is_identifier(k)) {
                        (true, true) => k.clone(),
                        (false, true) => format!("{field}.{k}"),
                        (_, false) => format!("{field}[{}]", quoted(k)),
                    };
                    let s = self.field_status.get(&p).copied().unwrap_or(status);
                    self.value(x, &f, &p, s, in_array);
                }
            }
            serde_json::Value::Array(xs) => {
                for (i, x) in xs.iter().enumerate() {
                    let p = format!("{pointer}/{i}");
                    let s = self.field_status.get(&p).copied().unwrap_or(status);
                    self.value(x, &format!("{field}[{i}]"), &p, s, true);
                }
            }
            // Booleans, strings and nulls are not numbers.
            _ => {}
        }
    }
}

/// Whether `k` can follow a dot in a path (`regions.BRANCH`), else it is written `["k"]`.
fn is_identifier(k: &str) -> bool {
    let mut chars = k.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// `"s"`, with `"` and `\` escaped.
fn quoted(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// The result of every audit stage of `c` that has one, with its effective status; `read`
/// gives the bytes of a project file (the caller's disk or archive), `None` when absent.
pub fn audit_results(
    c: &Campaign,
    statuses: &Statuses,
    read: impl Fn(&str) -> Option<Vec<u8>>,
) -> BTreeMap<String, AuditInput> {
    let mut out = BTreeMap::new();
    for (j, s) in c.stages.iter().enumerate() {
        if s.kind() != StageKind::Audit {
            continue;
        }
        let path = crate::project::campaign::audit_result_path(&s.id);
        let Some(bytes) = read(&path) else { continue };
        let Ok(result) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
            continue;
        };
        let status = statuses
            .stages
            .get(j)
            .copied()
            .unwrap_or(Status::Exploratory);
        out.insert(
            s.id.clone(),
            AuditInput {
                result,
                status,
                hash: crate::base::canonical::sha256_hex(&bytes),
            },
        );
    }
    out
}

/// A number of a text that could have been typed from a computed value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Candidate {
    /// 1-based line and column (in characters).
    pub line: usize,
    pub col: usize,
    /// As written (`12,345.6`, never a sign).
    pub typed: String,
    /// Its digits, without thousands separators (`12345.6`).
    pub digits: String,
    pub decimals: usize,
    /// Whether `\%` or `percent` follows it (it may then be a value times 100).
    pub percent: bool,
}

/// A number typed by hand that equals a computed value.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    /// 1-based line and column (in characters).
    pub line: usize,
    pub col: usize,
    /// As written (`0.562`, never a sign).
    pub typed: String,
    /// The first value it equals, in (audit id, path) order, a direct match before a
    /// percentage: its audit, its path, its effective status.
    pub audit: String,
    pub field: String,
    pub status: Status,
    /// Whether it is the value times 100 (`15.7` for 0.157).
    pub as_percent: bool,
    /// How many other values it equals too.
    pub others: usize,
}

impl Finding {
    /// `0.562 equals audits["mia-r200"].auc (exploratory); write \dv{...} instead`, with the
    /// percentage and the other values said.
    pub fn message(&self) -> String {
        self.message_with(None)
    }

    /// [`Finding::message`], naming the `\dv` key that prints this value when a `values`
    /// table has one.
    pub fn message_with(&self, key: Option<&str>) -> String {
        let path = if self.field.starts_with('[') {
            format!("audits[{}]{}", quoted(&self.audit), self.field)
        } else {
            format!("audits[{}].{}", quoted(&self.audit), self.field)
        };
        let percent = if self.as_percent {
            " as a percentage"
        } else {
            ""
        };
        let others = match self.others {
            0 => String::new(),
            1 => " (and 1 other value)".to_owned(),
            n => format!(" (and {n} other values)"),
        };
        format!(
            "{} equals {path}{percent} ({}){others}; write \\dv{{{}}} instead",
            self.typed,
            status_str(self.status),
            key.unwrap_or("...")
        )
    }
}

/// What a number matched: the value to name, whether as a percentage, how many match.
type Matched = (usize, bool, usize);

/// Every number of `text` (a template's literal text when `template`) that equals one of
/// `values`, in text order.
pub fn check(text: &str, template: bool, values: &Values) -> Vec<Finding> {
    let mut out = Vec::new();
    // Each number once, however often the text repeats it.
    let mut seen: BTreeMap<(String, usize, bool), Option<Matched>> = BTreeMap::new();
    for c in candidates(text, template) {
        let key = (c.digits.clone(), c.decimals, c.percent);
        let found = *seen.entry(key).or_insert_with(|| {
            let all = values.matches(&c);
            all.first().map(|&(i, p)| (i, p, all.len()))
        });
        let Some((first, as_percent, n)) = found else {
            continue;
        };
        let v = &values.items[first];
        out.push(Finding {
            line: c.line,
            col: c.col,
            typed: c.typed,
            audit: v.audit.clone(),
            field: v.field.clone(),
            status: v.status,
            as_percent,
            others: n - 1,
        });
    }
    out
}

/// The numbers of `text` that could have been typed from a computed value, in text order.
pub fn candidates(text: &str, template: bool) -> Vec<Candidate> {
    let mut chars: Vec<char> = text.chars().collect();
    let mut allowed = BTreeSet::new();
    if template {
        literal_text(&mut chars, &mut allowed);
    }
    let lines = LineIndex::new(&chars);
    let skipped = skipped(&chars, &lines, &mut allowed);
    let mut out = Vec::new();
    let mut previous: Option<(usize, bool)> = None; // (end, section-like)
    let mut i = 0;
    while i < chars.len() {
        if skipped[i] || !chars[i].is_ascii_digit() {
            i += 1;
            continue;
        }
        if let Some(end) = date_at(&chars, i) {
            previous = None;
            i = end;
            continue;
        }
        let Some(run) = number_at(&chars, i) else {
            // Not a number of its own: skip the rest of the run.
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            continue;
        };
        let start = i;
        i = run.end;
        if run.end <= start || (start..run.end).any(|k| skipped[k]) {
            continue;
        }
        // `black!10`: a colour mix's percentage.
        let mix = start > 0 && chars[start - 1] == '!';
        if mix || !stands_alone(&chars, start, run.end) || is_length(&chars, run.end) {
            previous = None;
            continue;
        }
        // `Tables 12--13 and 14`, `Sections 3.1 and 3.2`: the numbers of a list after one.
        // A section number never starts with `0.` (`Sec. 0.566` is no section).
        let section = (section_like(&chars, start) && !run.digits.starts_with("0."))
            || (run.decimals <= 1
                && previous.is_some_and(|(end, s)| s && only_separators(&chars[end..start])));
        previous = Some((run.end, section));
        let (line, col) = lines.position(start);
        if section || allowed.contains(&line) || !counts(&run.digits, run.decimals) {
            continue;
        }
        out.push(Candidate {
            line,
            col,
            typed: chars[start..run.end].iter().collect(),
            digits: run.digits,
            decimals: run.decimals,
            percent: percent_follows(&chars, run.end),
        });
    }
    out
}

/// A `\dv{key}` of a paper.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DvUse {
    /// 1-based line and column.
    pub line: usize,
    pub col: usize,
    pub key: String,
    /// A digit (or a decimal point) right before `\dv` or right after its `}`: the number
    /// printed would not be the value (`1\dv{auc}`).
    pub touches_digit: bool,
}

/// The text of each line before its comment (an unescaped `%`).
fn before_comment(line: &str) -> &str {
    let b = line.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'%' => return &line[..i],
            _ => i += 1,
        }
    }
    line
}

/// Every `\dv{key}` of `text` outside comments.
pub fn dv_uses(text: &str) -> Vec<DvUse> {
    let chars: Vec<char> = text.chars().collect();
    let lines = LineIndex::new(&chars);
    let digit = |k: Option<usize>| {
        k.and_then(|k| chars.get(k))
            .is_some_and(|c| c.is_ascii_digit())
    };
    let dot = |k: Option<usize>| k.and_then(|k| chars.get(k)) == Some(&'.');
    command_args(&chars, &["dv"])
        .into_iter()
        .map(|(i, key, end)| {
            let (line, col) = lines.position(i);
            // `1\dv{x}`, `0.\dv{x}`, `\dv{x}7`, `\dv{x}.5`; a full stop ends a sentence.
            let touches_digit = digit(i.checked_sub(1))
                || (dot(i.checked_sub(1)) && digit(i.checked_sub(2)))
                || digit(Some(end))
                || (dot(Some(end)) && digit(Some(end + 1)));
            DvUse {
                line,
                col,
                key: key.trim().to_owned(),
                touches_digit,
            }
        })
        .collect()
}

/// Where `text` defines or redefines `\dv` or what it prints (`\dv@key`, `\dvmissing`):
/// only the rendered values file may, or a paper could print any number for a key.
pub fn dv_redefinitions(text: &str) -> Vec<(usize, usize)> {
    const PATTERNS: &[&str] = &[
        "dv@",
        "\\dvmissing",
        "\\def\\dv",
        "\\gdef\\dv",
        "\\edef\\dv",
        "\\xdef\\dv",
        "\\let\\dv",
        "command{\\dv}",
        "command*{\\dv}",
        "command\\dv",
        "command*\\dv",
    ];
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = before_comment(line);
        if let Some(at) = PATTERNS.iter().filter_map(|p| code.find(p)).min() {
            out.push((n + 1, code[..at].chars().count() + 1));
        }
    }
    out
}

/// What `text` reads with `\input{x}` or `\include{x}` outside comments: the 1-based line and
/// the name as written (the caller resolves it, with or without `.tex`).
pub fn inputs(text: &str) -> Vec<(usize, String)> {
    let chars: Vec<char> = text.chars().collect();
    let lines = LineIndex::new(&chars);
    command_args(&chars, &["input", "include"])
        .into_iter()
        .map(|(i, arg, _)| (lines.line(i), arg.trim().to_owned()))
        .collect()
}

/// Every `\NAME{arg}` of `chars` outside comments whose NAME is one of `names` (spaces may
/// stand before the brace): the index of its backslash, the argument as written, and the index
/// just past its closing brace.
fn command_args(chars: &[char], names: &[&str]) -> Vec<(usize, String, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        match chars[i] {
            '%' => i = line_end(chars, i),
            '\\' => {
                let mut j = i + 1;
                while j < chars.len() && chars[j].is_ascii_alphabetic() {
                    j += 1;
                }
                let name: String = chars[i + 1..j].iter().collect();
                let k = after_space(chars, j);
                if names.contains(&name.as_str()) && chars.get(k) == Some(&'{') {
                    let end = group(chars, k, '{', '}');
                    let arg: String = chars[k + 1..end.saturating_sub(1).max(k + 1)]
                        .iter()
                        .collect();
                    out.push((i, arg, end));
                    j = end;
                }
                i = j.max(i + 2);
            }
            _ => i += 1,
        }
    }
    out
}

/// Where lines start, for 1-based line and column numbers.
struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    fn new(chars: &[char]) -> LineIndex {
        let mut starts = vec![0];
        starts.extend(
            chars
                .iter()
                .enumerate()
                .filter(|(_, c)| **c == '\n')
                .map(|(i, _)| i + 1),
        );
        LineIndex { starts }
    }

    /// The 1-based line and column of character `i`.
    fn position(&self, i: usize) -> (usize, usize) {
        let line = self.starts.partition_point(|s| *s <= i);
        (line, i - self.starts[line - 1] + 1)
    }

    fn line(&self, i: usize) -> usize {
        self.position(i).0
    }
}

/// Blanks what is not a template's literal text: `{{ }}`, `{% %}` and `{# #}` become spaces
/// (newlines kept, so positions stay); a `{% raw %}` block's text stays literal. The lines of a
/// `{# #}` comment that says [`ALLOW`] are allowed.
fn literal_text(chars: &mut [char], allowed: &mut BTreeSet<usize>) {
    let lines = LineIndex::new(chars);
    let mut i = 0;
    let mut raw = false;
    while i + 1 < chars.len() {
        let close = match (chars[i], chars[i + 1]) {
            ('{', '{') if !raw => Some('}'),
            ('{', '%') => Some('%'),
            ('{', '#') if !raw => Some('#'),
            _ => None,
        };
        let Some(close) = close else {
            i += 1;
            continue;
        };
        let end = find_pair(chars, i + 2, close, '}').unwrap_or(chars.len());
        let inner: String = chars[i + 2..end.saturating_sub(2).max(i + 2)]
            .iter()
            .collect();
        let word = inner
            .trim_matches(|c: char| c == '-' || c == '+' || c.is_whitespace())
            .to_owned();
        if close == '%' {
            match word.as_str() {
                "raw" => raw = true,
                "endraw" => raw = false,
                _ if raw => {
                    i += 2;
                    continue;
                }
                _ => {}
            }
        }
        if close == '#' && inner.contains(ALLOW) {
            let (first, last) = (lines.line(i), lines.line(end.saturating_sub(1).max(i)));
            allowed.extend(first..=last);
        }
        // An expression or a statement prints its string and number literals as they are
        // (`{{ "0.912" }}`, `{{ 0.913 }}`): those are kept, the code around them blanked.
        // In a statement, only strings (`{% set x = "0.912" %}`): its numbers are code
        // (`{% if p < 0.05 %}`).
        let keep = match close {
            '#' => Vec::new(),
            '%' => code_literals(&chars[i..end], false),
            _ => code_literals(&chars[i..end], true),
        };
        for (k, c) in chars[i..end].iter_mut().enumerate() {
            if *c != '\n' && !keep.contains(&k) {
                *c = ' ';
            }
        }
        i = end;
    }
}

/// The positions (in `code`) of the characters of its string literals' contents and of its
/// number literals: what a template's code could print by hand.
fn code_literals(code: &[char], numbers: bool) -> Vec<usize> {
    let mut keep = Vec::new();
    let mut k = 0;
    while k < code.len() {
        let c = code[k];
        if c == '"' || c == '\'' {
            let mut j = k + 1;
            while j < code.len() && code[j] != c {
                if code[j] == '\\' {
                    j += 1;
                }
                j += 1;
            }
            keep.extend(k + 1..j.min(code.len()));
            k = j + 1;
            continue;
        }
        let word = |c: char| c.is_alphanumeric() || c == '_' || c == '.';
        if numbers && c.is_ascii_digit() && (k == 0 || !word(code[k - 1])) {
            let mut j = k;
            while j < code.len() && (code[j].is_ascii_digit() || code[j] == '.') {
                j += 1;
            }
            keep.extend(k..j);
            k = j;
            continue;
        }
        k += 1;
    }
    keep
}

/// The index where `needle` starts at or after `from` (the text's end if nowhere).
fn find_text(chars: &[char], from: usize, needle: &str) -> usize {
    let needle: Vec<char> = needle.chars().collect();
    (from..chars.len())
        .find(|&k| chars[k..].starts_with(&needle))
        .unwrap_or(chars.len())
}

/// The index just past the first `a b` pair at or after `from`.
fn find_pair(chars: &[char], from: usize, a: char, b: char) -> Option<usize> {
    (from..chars.len().saturating_sub(1))
        .find(|&k| chars[k] == a && chars[k + 1] == b)
        .map(|k| k + 2)
}

/// Which characters are not text a number is read from: comments (and the lines whose comment
/// says [`ALLOW`] go into `allowed`), `\verb`, the arguments of [`SKIPPED_ARGS`] and the option
/// brackets written right after a control sequence.
fn skipped(chars: &[char], lines: &LineIndex, allowed: &mut BTreeSet<usize>) -> Vec<bool> {
    let n = chars.len();
    let mut skip = vec![false; n];
    let mut i = 0;
    while i < n {
        match chars[i] {
            '%' => {
                let end = line_end(chars, i);
                let comment: String = chars[i + 1..end].iter().collect();
                if comment.contains(ALLOW) {
                    allowed.insert(lines.line(i));
                }
                mark(&mut skip, i, end);
                i = end;
            }
            '\\' if i + 1 < n && chars[i + 1].is_ascii_alphabetic() => {
                let start = i + 1;
                let mut j = start;
                while j < n && chars[j].is_ascii_alphabetic() {
                    j += 1;
                }
                let name: String = chars[start..j].iter().collect();
                if j < n && chars[j] == '*' {
                    j += 1;
                }
                i = if name == "verb" {
                    verb(chars, j, &mut skip)
                } else if name == "begin" {
                    let k = skip_args(chars, j, 1, &mut skip);
                    let env: String = chars[j..k].iter().collect();
                    if env.trim() == "{thebibliography}" {
                        // Volumes, pages and years, never a computed value.
                        let end = find_text(chars, k, "\\end{thebibliography}");
                        mark(&mut skip, k, end);
                        end
                    } else {
                        adjacent_groups(chars, k, &mut skip)
                    }
                } else if name == "cmidrule" {
                    let k = parenthesized(chars, j, &mut skip);
                    skip_args(chars, k, 1, &mut skip)
                } else if let Some(n) = args_skipped(&name) {
                    skip_args(chars, j, n, &mut skip)
                } else {
                    options(chars, j, false, &mut skip)
                };
            }
            '\\' if i + 1 < n => {
                // A control symbol: `\\` takes an option (after spaces, as LaTeX reads it);
                // `\%`, `\{`, ... are characters.
                i = if chars[i + 1] == '\\' {
                    options(chars, i + 2, true, &mut skip)
                } else {
                    i + 2
                };
            }
            _ => i += 1,
        }
    }
    skip
}

/// How many brace arguments of `\name` are skipped.
fn args_skipped(name: &str) -> Option<usize> {
    SKIPPED_ARGS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, k)| *k)
        .or_else(|| (name.starts_with("cite") || name.ends_with("cite")).then_some(1))
}

fn mark(skip: &mut [bool], from: usize, to: usize) {
    let to = to.min(skip.len());
    for s in &mut skip[from.min(to)..to] {
        *s = true;
    }
}

/// The index of the newline ending the line that holds `i` (or the text's end).
fn line_end(chars: &[char], i: usize) -> usize {
    chars[i..]
        .iter()
        .position(|c| *c == '\n')
        .map_or(chars.len(), |k| i + k)
}

/// `\verb|...|`: skips to the closing delimiter on the same line.
fn verb(chars: &[char], at: usize, skip: &mut [bool]) -> usize {
    let Some(&delim) = chars.get(at) else {
        return at;
    };
    let end = line_end(chars, at);
    let close = (at + 1..end)
        .find(|&k| chars[k] == delim)
        .map_or(end, |k| k + 1);
    mark(skip, at, close);
    close
}

/// Skips `n` brace arguments from `at` (spaces, one newline and option brackets between).
fn skip_args(chars: &[char], at: usize, n: usize, skip: &mut [bool]) -> usize {
    let mut i = at;
    let mut taken = 0;
    loop {
        let j = after_space(chars, i);
        match chars.get(j) {
            Some('[') => {
                let end = group(chars, j, '[', ']');
                mark(skip, j, end);
                i = end;
            }
            Some('{') if taken < n => {
                let end = group(chars, j, '{', '}');
                mark(skip, j, end);
                i = end;
                taken += 1;
            }
            _ => return i,
        }
    }
}

/// Skips every `{...}` or `[...]` group written right after `at` (a `\begin`'s arguments).
fn adjacent_groups(chars: &[char], at: usize, skip: &mut [bool]) -> usize {
    let mut i = at;
    while let Some(&c) = chars.get(i) {
        let close = match c {
            '{' => '}',
            '[' => ']',
            _ => break,
        };
        let end = group(chars, i, c, close);
        mark(skip, i, end);
        i = end;
    }
    i
}

/// Skips a `(...)` right after `at` (`\cmidrule(lr)`).
fn parenthesized(chars: &[char], at: usize, skip: &mut [bool]) -> usize {
    if chars.get(at) != Some(&'(') {
        return at;
    }
    let end = group(chars, at, '(', ')');
    mark(skip, at, end);
    end
}

/// Skips option brackets after a control sequence: right after it, or (`spaces`) after spaces.
fn options(chars: &[char], at: usize, spaces: bool, skip: &mut [bool]) -> usize {
    let j = if spaces {
        let mut j = at;
        while j < chars.len() && (chars[j] == ' ' || chars[j] == '\t') {
            j += 1;
        }
        j
    } else {
        at
    };
    if chars.get(j) != Some(&'[') {
        return at;
    }
    let end = group(chars, j, '[', ']');
    if is_interval(&chars[j + 1..end.saturating_sub(1).max(j + 1)]) {
        return at;
    }
    mark(skip, j, end);
    end
}

/// Whether the text of a bracket is a list of numbers (`0.38, 0.76`: an interval printed
/// right after `\scriptsize`, not an option).
fn is_interval(inner: &[char]) -> bool {
    let text: String = inner.iter().collect();
    let parts: Vec<&str> = text.split(',').collect();
    parts.len() >= 2
        && parts.iter().all(|p| {
            let p = p
                .replace("\\ensuremath{-}", "")
                .replace(['$', '~', '-', ' '], "");
            !p.is_empty() && p.chars().all(|c| c.is_ascii_digit() || c == '.')
        })
}

/// After spaces, tabs and at most one newline from `at`.
fn after_space(chars: &[char], at: usize) -> usize {
    let mut i = at;
    let mut newlines = 0;
    while let Some(&c) = chars.get(i) {
        match c {
            ' ' | '\t' | '\r' => i += 1,
            '\n' if newlines == 0 => {
                newlines += 1;
                i += 1;
            }
            _ => break,
        }
    }
    i
}

/// The end (just past the closing character) of the group opening at `at` (`{`, `[` or `(`):
/// braces nested, escapes skipped; an unclosed group ends at the paragraph's end (a blank
/// line).
fn group(chars: &[char], at: usize, open: char, close: char) -> usize {
    let mut braces = 0usize;
    let mut i = at + 1;
    if open == '{' {
        braces = 1;
    }
    while i < chars.len() {
        let c = chars[i];
        if c == '\\' {
            i += 2;
            continue;
        }
        if c == '\n' && chars.get(i + 1) == Some(&'\n') {
            return i;
        }
        if c == '{' {
            braces += 1;
        } else if c == '}' {
            braces = braces.saturating_sub(1);
            if open == '{' && braces == 0 {
                return i + 1;
            }
        } else if open != '{' && braces == 0 && c == close {
            return i + 1;
        }
        i += 1;
    }
    chars.len()
}

/// The end of a date starting at `at` (`2026-08-14`, `2026-08`), if one does.
fn date_at(chars: &[char], at: usize) -> Option<usize> {
    let digits = |from: usize, n: usize| {
        (from..from + n).all(|k| chars.get(k).is_some_and(char::is_ascii_digit))
            && !chars.get(from + n).is_some_and(char::is_ascii_digit)
    };
    if !digits(at, 4) || chars.get(at + 4) != Some(&'-') || !digits(at + 5, 2) {
        return None;
    }
    if chars.get(at + 7) == Some(&'-') && digits(at + 8, 2) {
        Some(at + 10)
    } else {
        Some(at + 7)
    }
}

/// A decimal number starting at `at`: its end, its digits (thousands separators `,` and `{,}`
/// dropped) and decimals; `None` for a run that is no one number (`1.2.3`).
struct Run {
    end: usize,
    digits: String,
    decimals: usize,
}

fn number_at(chars: &[char], at: usize) -> Option<Run> {
    let digit = |k: usize| chars.get(k).is_some_and(char::is_ascii_digit);
    let mut i = at;
    let mut digits = String::new();
    while digit(i) {
        digits.push(chars[i]);
        i += 1;
    }
    // Thousands: `,ddd` or `{,}ddd`, three digits and no more.
    loop {
        let sep = if chars.get(i) == Some(&',') {
            1
        } else if chars.get(i) == Some(&'{')
            && chars.get(i + 1) == Some(&',')
            && chars.get(i + 2) == Some(&'}')
        {
            3
        } else {
            0
        };
        if sep > 0 && (0..3).all(|k| digit(i + sep + k)) && !digit(i + sep + 3) {
            digits.extend(&chars[i + sep..i + sep + 3]);
            i += sep + 3;
        } else {
            break;
        }
    }
    let mut decimals = 0;
    if chars.get(i) == Some(&'.') && digit(i + 1) {
        digits.push('.');
        i += 1;
        while digit(i) {
            digits.push(chars[i]);
            decimals += 1;
            i += 1;
        }
        if chars.get(i) == Some(&'.') && digit(i + 1) {
            return None;
        }
    }
    Some(Run {
        end: i,
        digits,
        decimals,
    })
}

/// Whether the number at `start..end` is not part of a word, a control sequence's name or a
/// longer number (`R200`, `2nd`, `10pt`, `.5`, `x_1`).
fn stands_alone(chars: &[char], start: usize, end: usize) -> bool {
    let word = |c: char| c.is_alphanumeric() || c == '_' || c == '@';
    let before = start.checked_sub(1).map(|k| chars[k]);
    let after = chars.get(end).copied();
    // `\approx0.566`: a control word ends at the first non-letter, so the number is text.
    let mut k = start;
    while k > 0 && chars[k - 1].is_ascii_alphabetic() {
        k -= 1;
    }
    let control_word = k < start && k > 0 && chars[k - 1] == '\\';
    !before.is_some_and(|c| (word(c) && !control_word) || c == '\\' || c == '.')
        && !after.is_some_and(|c| {
            word(c) || (c == '.' && chars.get(end + 1).is_some_and(|d| d.is_ascii_digit()))
        })
}

/// Whether `\%` or `percent` follows the number ending at `end` (after spaces, `$`, `}`,
/// `~` or a thin space): `15.7\%`, `$15.7$\,\%`, `15.7 percent`.
fn percent_follows(chars: &[char], end: usize) -> bool {
    let mut i = end;
    loop {
        match chars.get(i) {
            Some(' ' | '$' | '}' | '~') => i += 1,
            Some('\\') if matches!(chars.get(i + 1), Some(',' | '!' | ';' | ' ')) => i += 2,
            _ => break,
        }
    }
    let rest: String = chars[i.min(chars.len())..(i + 8).min(chars.len())]
        .iter()
        .collect();
    rest.starts_with("\\%") || rest.starts_with("percent") || rest.starts_with("per cent")
}

/// Whether a length unit follows the number ending at `end` (after spaces): `2 cm`,
/// `0.48\linewidth`, `0.5 \textwidth`.
fn is_length(chars: &[char], end: usize) -> bool {
    let mut i = end;
    while i < chars.len() && (chars[i] == ' ' || chars[i] == '\t') {
        i += 1;
    }
    let word_at = |k: usize| {
        let mut j = k;
        while j < chars.len() && chars[j].is_ascii_alphabetic() {
            j += 1;
        }
        chars[k..j].iter().collect::<String>()
    };
    match chars.get(i) {
        Some('\\') => {
            let name = word_at(i + 1);
            ["width", "height", "skip", "sep", "indent"]
                .iter()
                .any(|s| name.ends_with(s))
                || ["hsize", "vsize", "dimexpr", "fill"].contains(&name.as_str())
        }
        Some(c) if c.is_ascii_alphabetic() && i > end => UNITS.contains(&word_at(i).as_str()),
        _ => false,
    }
}

/// Whether the number starting at `start` follows a section-like word (`Table~12`, `\S 3`).
fn section_like(chars: &[char], start: usize) -> bool {
    let mut i = start;
    // Spaces, ties, a parenthesis, a control space or thin space (`pp.\ 17`, `\S\,3`).
    while i > 0
        && (matches!(chars[i - 1], ' ' | '~' | '(' | '\t')
            || (chars[i - 1] == '\\' && matches!(chars.get(i), Some(' ' | ','))))
    {
        i -= 1;
    }
    let end = i;
    while i > 0 && (chars[i - 1].is_alphabetic() || chars[i - 1] == '.' || chars[i - 1] == '§') {
        i -= 1;
    }
    if i > 0 && chars[i - 1] == '\\' {
        i -= 1;
    }
    let word: String = chars[i..end].iter().collect::<String>().to_lowercase();
    SECTION_WORDS.contains(&word.as_str())
}

/// Whether `between` two numbers is only a range or list separator (`--`, `,`, `and`, `to`).
fn only_separators(between: &[char]) -> bool {
    let s: String = between
        .iter()
        .filter(|c| !matches!(c, ' ' | '~' | ',' | '-' | '–' | '—' | '(' | ')' | '\t'))
        .collect();
    matches!(s.as_str(), "" | "and" | "or" | "to" | "\\&")
}

/// Whether a number of these digits is worth comparing: not an integer below 10 (nor one
/// written with decimals, `1.000`, `0.00`: it equals every whole value, a p of 1, a rate of 0),
/// not a year (1900–2100), with at least two significant digits, and no longer than
/// [`MAX_DIGITS`].
fn counts(digits: &str, decimals: usize) -> bool {
    if digits.len() > MAX_DIGITS {
        return false;
    }
    if decimals > 0
        && let Some((int, frac)) = digits.split_once('.')
        && int.len() == 1
        && frac.chars().all(|c| c == '0')
    {
        return false;
    }
    if decimals == 0 {
        let Ok(n) = digits.parse::<u64>() else {
            return significant(digits, 0) >= 2;
        };
        if n < 10 || (1900..=2100).contains(&n) {
            return false;
        }
    }
    significant(digits, decimals) >= 2
}

/// The significant digits of a number: leading zeros never count, an integer's trailing zeros
/// do not either (`200` has one), a decimal's do (`1.00` has three).
fn significant(digits: &str, decimals: usize) -> usize {
    let all: String = digits.chars().filter(char::is_ascii_digit).collect();
    let s = all.trim_start_matches('0');
    if decimals == 0 {
        s.trim_end_matches('0').len()
    } else {
        s.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn audits(list: &[(&str, Status, serde_json::Value)]) -> BTreeMap<String, AuditInput> {
        list.iter()
            .map(|(id, s, r)| {
                (
                    id.to_string(),
                    AuditInput {
                        result: r.clone(),
                        status: *s,
                        hash: String::new(),
                    },
                )
            })
            .collect()
    }

    fn values() -> Values {
        Values::new(&audits(&[
            (
                "mia-r200",
                Status::Exploratory,
                json!({"kind": "mia", "auc": 0.5616666, "auc_lo": 0.38, "n_members": 24,
                       "bootstrap": {"level": 0.95, "resamples": 2000, "seed": 7},
                       "params": {"frames": 64}, "status": "exploratory"}),
            ),
            (
                "closure-r200",
                Status::Confirmatory,
                json!({"kind": "closure", "regions": {"BRANCH": {"closure_pct": 64.0042,
                       "lo": -12.346}}, "replica_scores": [1.92, 1.0282]}),
            ),
            (
                "trials",
                Status::Confirmatory,
                json!({"kind": "wilson", "estimate": 0.95, "lo": 0.7639, "hi": 0.9911,
                       "successes": 19, "trials": 24, "level": 0.95, "reject": true}),
            ),
        ]))
    }

    fn typed(text: &str) -> Vec<String> {
        candidates(text, false)
            .into_iter()
            .map(|c| c.typed)
            .collect()
    }

    fn found(text: &str, template: bool) -> Vec<(usize, usize, String, String)> {
        check(text, template, &values())
            .into_iter()
            .map(|f| {
                (
                    f.line,
                    f.col,
                    f.typed.clone(),
                    format!("{}.{}", f.audit, f.field),
                )
            })
            .collect()
    }

    #[test]
    fn tokens_are_decimal_numbers_that_stand_alone() {
        assert_eq!(
            typed("AUC 0.562, $-0.11$, \\ensuremath{-}12.5 and 1,234.5 or 12{,}345"),
            ["0.562", "0.11", "12.5", "1,234.5", "12{,}345"]
        );
        // Part of a word, a control sequence's name, a longer number, a leading dot.
        assert!(typed("R200 B400 theta0 2nd 10th 1.2.3 .562 x_12 v1.25").is_empty());
        // A sentence's full stop is not a decimal point.
        assert_eq!(typed("it was 0.562."), ["0.562"]);
    }

    #[test]
    fn names_lengths_options_and_comments_are_skipped() {
        let text = "\\label{tab:12} \\ref{s12} \\cite[p.~45]{k99} \\citep{a} \\input{t/12}
\\includegraphics[width=0.79\\linewidth]{fig12.pdf} \\usepackage[margin=2.5cm]{geometry}
\\begin{tabular}{@{}p{0.45\\linewidth}c@{}} \\end{tabular} \\url{x/12.5} \\href{a/12}{12.5}
\\dv{mia-r200.auc} \\hspace{12.5pt} \\vspace*{1.25em} \\setlength{\\tabcolsep}{12.5pt}
\\addlinespace[2.5pt] \\\\[1.5pt] 0.45\\textwidth 12.5 cm 12.5 in % 0.562 in a comment
\\multicolumn{12}{p{0.35\\linewidth}}{13.5} \\cmidrule(lr){12-13} \\verb|0.562|";
        assert_eq!(typed(text), ["12.5", "12.5", "13.5"]);
        // An escaped percent sign is no comment; `\\%` is a line break, then one.
        assert_eq!(typed("15.7\\% and 0.562 \\\\% 0.75"), ["15.7", "0.562"]);
    }

    #[test]
    fn small_integers_years_one_digit_and_section_numbers_are_not_candidates() {
        assert!(typed("3 runs in 2024, alpha 0.5 or 0.05, 200 and 1000 steps").is_empty());
        // 20 has one significant digit; 1.00 is a small integer written with decimals.
        assert_eq!(
            typed("19 of 20 runs, 0.50, 1.00, 0.000, 10.00, 12"),
            ["19", "0.50", "10.00", "12"]
        );
        // A date is no number of its own.
        assert!(typed("frozen 2026-08-14, amended 2026-09").is_empty());
        assert!(
            typed(
                "Section 12, Sec.~12.1, \\S12.2, \\S 12, §12, Table~15, Tab. 15, Figure 12, Fig.~(13), \
                 Appendix 12, App. 12, Eq.~(12), Equation 12, Step 12, Chapter 12, Tables 12--13 and 14"
            )
            .is_empty()
        );
    }

    #[test]
    fn a_number_equals_a_value_at_its_own_decimals_with_the_tables_rounding() {
        let f = check("AUC 0.562 \\scriptsize[0.38, 0.76]\n", false, &values());
        assert_eq!(f.len(), 3, "{f:?}");
        assert_eq!((f[0].line, f[0].col, f[0].typed.as_str()), (1, 5, "0.562"));
        assert_eq!(
            (f[0].audit.as_str(), f[0].field.as_str()),
            ("mia-r200", "auc")
        );
        assert_eq!(f[0].status, Status::Exploratory);
        assert_eq!(
            (f[1].audit.as_str(), f[1].field.as_str()),
            ("mia-r200", "auc_lo")
        );
        // 0.7639 rounds to 0.76 (an interval in brackets is no option of `\scriptsize`).
        assert_eq!((f[2].audit.as_str(), f[2].field.as_str()), ("trials", "lo"));
        assert_eq!(
            f[0].message(),
            "0.562 equals audits[\"mia-r200\"].auc (exploratory); write \\dv{...} instead"
        );
        assert!(
            found("0.56166 0.5617 0.563 64 2000 64.00 64.004", false)
                .iter()
                .map(|f| f.2.as_str())
                .eq(["0.5617", "64.00", "64.004"])
        );
        // The magnitude: a typed `-12.35` or `12.35` is the value -12.346.
        assert_eq!(
            found("$-$12.35", false)[0].3,
            "closure-r200.regions.BRANCH.lo"
        );
    }

    #[test]
    fn percentages_integers_and_arrays() {
        let f = check(
            "95.0\\% of trials; 76.4\\%; 19/24; 1.03\n",
            false,
            &values(),
        );
        let got: Vec<(String, String, bool)> = f
            .iter()
            .map(|f| (f.typed.clone(), f.field.clone(), f.as_percent))
            .collect();
        assert_eq!(
            got,
            [
                ("95.0".to_owned(), "estimate".to_owned(), true),
                ("76.4".to_owned(), "lo".to_owned(), true),
                ("19".to_owned(), "successes".to_owned(), false),
                ("24".to_owned(), "n_members".to_owned(), false),
                ("1.03".to_owned(), "replica_scores[1]".to_owned(), false),
            ]
        );
        // 24 is `n_members` of mia-r200 and `trials` of trials: the first, and one other.
        assert_eq!(f[3].others, 1);
        assert!(
            f[3].message()
                .ends_with("(and 1 other value); write \\dv{...} instead")
        );
        assert!(
            f[0].message()
                .contains(".estimate as a percentage (confirmatory)")
        );
        // An integer matches only an integer-valued field, exactly: 64 is not 64.0042.
        assert!(found("64", false).is_empty());
        // A whole percentage is no count: `19\%` is not the 19 successes.
        assert!(found("a 19\\% CI", false).is_empty());
        assert_eq!(found("19 of them", false).len(), 1);
        // Nor is a colour mix.
        assert!(found("black!19", false).is_empty());
    }

    #[test]
    fn a_number_right_after_a_control_word_is_text() {
        assert_eq!(found("$p\\approx0.562$\n", false).len(), 1);
        assert_eq!(found("$\\pm0.562$ and R0.562\n", false).len(), 1);
    }

    #[test]
    fn a_template_s_string_and_number_literals_are_its_own_text() {
        let v = values();
        let t = |text: &str| check(text, true, &v).len();
        // 0.562 is mia-r200's AUC in `values()`.
        assert_eq!(t("{{ \"0.562\" }}\n"), 1);
        assert_eq!(t("{{ 0.562 }}\n"), 1);
        assert_eq!(t("{% set x = \"0.562\" %}{{ x }}\n"), 1);
        // Code is not text: a field path, an index, an arithmetic on small numbers.
        assert_eq!(
            t("{{ audits[\"a\"].auc | num(3) }} {{ x.0 }} {{ n * 2 - 0.5 }}\n"),
            0
        );
    }

    #[test]
    fn dv_uses_are_found_outside_comments() {
        let uses =
            dv_uses("a \\dv{r200-auc} b \\% \\dv{x}\n% \\dv{no}\n\\dvx{no} 1\\dv{y} % \\dv{z}\n");
        let keys: Vec<_> = uses
            .iter()
            .map(|u| (u.line, u.col, u.key.as_str(), u.touches_digit))
            .collect();
        assert_eq!(
            keys,
            [
                (1, 3, "r200-auc", false),
                (1, 22, "x", false),
                (3, 11, "y", true)
            ]
        );
    }

    #[test]
    fn redefining_dv_is_found() {
        let text = "\\input{values}\n\\renewcommand{\\dv}[1]{0.999}\n\\expandafter\\def\\csname dv@auc\\endcsname{0.1}\n% \\def\\dv\n";
        assert_eq!(dv_redefinitions(text), [(2, 7), (3, 25)]);
    }

    #[test]
    fn a_line_whose_comment_says_typed_is_allowed() {
        assert!(found("AUC 0.562 % dossier: typed (from the abstract)\n", false).is_empty());
        assert_eq!(found("0.562 % dossier: typed\n0.562\n", false)[0].0, 2);
        // Said in a template's comment, too.
        assert!(found("0.562 {# dossier: typed #}\n", true).is_empty());
    }

    #[test]
    fn a_templates_literal_text_only() {
        let t = "{{ a.auc | num(3) }} & 0.562 {% if x > 0.38 %}19/20{% endif %} {# 0.562 #}\n\
                 {{ \"0.38\" }} {% raw %}0.38{% endraw %}\n";
        let f = found(t, true);
        let got: Vec<(usize, usize, &str)> = f.iter().map(|f| (f.0, f.1, f.2.as_str())).collect();
        // A threshold in a statement is code; a string an expression prints is text.
        assert_eq!(
            got,
            [
                (1, 24, "0.562"),
                (1, 47, "19"),
                (2, 5, "0.38"),
                (2, 23, "0.38")
            ]
        );
    }

    #[test]
    fn inputs_are_read_outside_comments() {
        let text =
            "\\input{sections/intro}\n% \\input{old}\n\\include{ tables/a.tex }\\inputx{y}\n";
        assert_eq!(
            inputs(text),
            [
                (1, "sections/intro".to_owned()),
                (3, "tables/a.tex".to_owned())
            ]
        );
    }

    #[test]
    fn columns_count_characters() {
        let f = found("θ₀: 0.562\n", false);
        assert_eq!((f[0].0, f[0].1), (1, 5));
    }

    #[test]
    fn field_status_gives_a_parts_own_status() {
        let v = Values::new(&audits(&[(
            "joint",
            Status::Exploratory,
            json!({"kind": "conformal", "status": "exploratory", "K": 19, "score": 183.04,
                   "field_status": {"/K": "confirmatory"}}),
        )]));
        let f = check("19 and 183.04", false, &v);
        assert_eq!(f[0].status, Status::Confirmatory);
        assert_eq!(f[1].status, Status::Exploratory);
        // A key that is no identifier is quoted in the path.
        let v = Values::new(&audits(&[(
            "t",
            Status::Confirmatory,
            json!({"counts": {"sway-and-knock": 14}}),
        )]));
        assert_eq!(
            check("14", false, &v)[0].message(),
            "14 equals audits[\"t\"].counts[\"sway-and-knock\"] (confirmatory); write \\dv{...} instead"
        );
    }

    #[test]
    fn no_text_makes_it_panic() {
        // Every string of up to four characters over the characters the scanner treats
        // specially, as LaTeX and as a template, with the values of the other tests.
        let alphabet: Vec<char> = "\\{}[]()%#1.,-~a§\n$".chars().collect();
        let v = values();
        let mut text = Vec::new();
        fn all(alphabet: &[char], text: &mut Vec<char>, v: &Values, depth: usize) {
            let s: String = text.iter().collect();
            for template in [false, true] {
                let _ = check(&s, template, v);
            }
            let _ = inputs(&s);
            if depth == 0 {
                return;
            }
            for &c in alphabet {
                text.push(c);
                all(alphabet, text, v, depth - 1);
                text.pop();
            }
        }
        all(&alphabet, &mut text, &v, 4);
        for odd in [
            "\\begin{thebibliography",
            "\\verb",
            "\\verb|0.562",
            "{{ 0.562",
            "{% raw %}0.562",
            "\\label{0.562",
            "12{,}3",
            "12,34",
            "0.562\\",
            "\\S",
            "2026-08-1",
            "\\cmidrule(",
        ] {
            let _ = check(odd, false, &v);
            let _ = check(odd, true, &v);
        }
    }
}
