//! A rendered table's `tabular` as a grid of cells for the HTML page, and LaTeX made plain
//! for a person to read. Rows and columns are counted as the renderer counts them for the
//! sidecar (rows split at `\\`, columns at `&`, both from 0, comments skipped), so a sidecar
//! cell's `row` and `column` name the grid cell that shows it.

use serde::Serialize;

use super::CellRow;

/// One cell of the grid.
#[derive(Debug, Clone, Serialize)]
pub struct GridCell {
    pub text: String,
    /// A header cell (a row before the first `\midrule`).
    pub header: bool,
    pub colspan: usize,
    /// The values shown in it: (anchor of the value's provenance, its status, how it is
    /// shown: `value`, `placeholder`, `refused`…).
    pub values: Vec<(String, String, String)>,
}

/// The grid of the one `tabular` in `tex` (`None` when there is none, or more than one: the
/// cells are then listed without it).
pub fn grid(tex: &str, cells: &[CellRow]) -> Option<Vec<Vec<GridCell>>> {
    let text = strip_comments(tex);
    if text.matches("\\begin{tabular").count() != 1 {
        return None;
    }
    let start = text.find("\\begin{tabular")?;
    let end = text.find("\\end{tabular}")?;
    let mut body = &text[start + "\\begin{tabular".len()..end];
    // `}{@{}lc@{}}`: skip the environment's name rest and its column spec (balanced braces),
    // and an optional `[pos]` before the column specification.
    body = body.strip_prefix('}').unwrap_or(body);
    body = body.trim_start();
    if body.starts_with('[') {
        body = body.find(']').map_or(body, |i| &body[i + 1..]);
    }
    body = skip_group(body.trim_start());
    let mut rows = Vec::new();
    // Rows before the first `\midrule` (or `\hline` after the first row) are the header; a
    // table with neither has none.
    let mut header = body.contains("\\midrule") || body.contains("\\hline");
    for (r, row) in split_unescaped(body, Sep::Row).into_iter().enumerate() {
        let mut out = Vec::new();
        let mut ends_header = false;
        for (col, raw) in split_unescaped(&row, Sep::Column).into_iter().enumerate() {
            let (raw, rule) = strip_rules(&raw);
            ends_header |= rule;
            let (colspan, inner) = multicolumn(&raw);
            let values = cells
                .iter()
                .filter(|c| c.row == Some(r) && c.column == Some(col))
                .map(|c| {
                    (
                        c.anchor.clone(),
                        c.status.clone().unwrap_or_default(),
                        c.shown.clone(),
                    )
                })
                .collect();
            out.push(GridCell {
                text: plain(&inner),
                header,
                colspan,
                values,
            });
        }
        // A rule after this row's `\\` ends the header: it is read with the next row.
        if ends_header && r > 0 && !rows.is_empty() {
            header = false;
            for c in &mut out {
                c.header = false;
            }
        }
        if out
            .iter()
            .all(|c: &GridCell| c.text.trim().is_empty() && c.values.is_empty())
        {
            // Only rules (`\bottomrule`) or nothing: no row of its own.
            rows.push(Vec::new());
            continue;
        }
        rows.push(out);
    }
    // The rows a reader sees (empty ones kept their index above, so cells still matched).
    let rows: Vec<Vec<GridCell>> = rows.into_iter().filter(|r| !r.is_empty()).collect();
    (!rows.is_empty()).then_some(rows)
}

#[derive(Clone, Copy, PartialEq)]
enum Sep {
    Row,
    Column,
}

/// `%` comments removed (not `\%`).
fn strip_comments(tex: &str) -> String {
    let mut out = String::with_capacity(tex.len());
    for line in tex.split_inclusive('\n') {
        let mut escaped = false;
        let mut cut = line.len();
        for (i, ch) in line.char_indices() {
            match ch {
                '\\' => escaped = !escaped,
                '%' if !escaped => {
                    cut = i;
                    break;
                }
                _ => escaped = false,
            }
        }
        out.push_str(&line[..cut]);
        if cut < line.len() && line.ends_with('\n') {
            out.push('\n');
        }
    }
    out
}

/// Skips one `{…}` group at the start of `s` (balanced, escapes respected).
fn skip_group(s: &str) -> &str {
    if !s.starts_with('{') {
        return s;
    }
    let mut depth = 0usize;
    let mut escaped = false;
    for (i, ch) in s.char_indices() {
        match ch {
            '\\' => {
                escaped = !escaped;
                continue;
            }
            '{' if !escaped => depth += 1,
            '}' if !escaped => {
                depth -= 1;
                if depth == 0 {
                    return &s[i + 1..];
                }
            }
            _ => {}
        }
        escaped = false;
    }
    ""
}

/// Splits at `\\` (or `\tabularnewline`, with an optional `[len]`) for rows, or `&` for
/// columns, outside braces and never at an escaped `\&`.
fn split_unescaped(s: &str, sep: Sep) -> Vec<String> {
    let mut parts = Vec::new();
    let mut cur = String::new();
    let mut depth = 0usize;
    let mut chars = s.chars().peekable();
    while let Some(ch) = chars.next() {
        match ch {
            '\\' => {
                let next = chars.peek().copied();
                if next == Some('\\') && sep == Sep::Row && depth == 0 {
                    chars.next();
                    skip_length(&mut chars);
                    parts.push(std::mem::take(&mut cur));
                    continue;
                }
                // A control word is copied whole; a control symbol (`\&`, `\\`) too.
                cur.push('\\');
                let word = control_word(&mut chars);
                if word.is_empty() {
                    if let Some(c) = chars.next() {
                        cur.push(c);
                    }
                } else if word == "tabularnewline" && sep == Sep::Row && depth == 0 {
                    cur.pop();
                    skip_length(&mut chars);
                    parts.push(std::mem::take(&mut cur));
                } else {
                    cur.push_str(&word);
                }
            }
            '{' => {
                depth += 1;
                cur.push(ch);
            }
            '}' => {
                depth = depth.saturating_sub(1);
                cur.push(ch);
            }
            '&' if sep == Sep::Column && depth == 0 => parts.push(std::mem::take(&mut cur)),
            _ => cur.push(ch),
        }
    }
    parts.push(cur);
    parts
}

/// The letters of a control word right after its backslash (empty for a control symbol).
fn control_word(chars: &mut std::iter::Peekable<std::str::Chars<'_>>) -> String {
    let mut word = String::new();
    while let Some(&c) = chars.peek() {
        if !c.is_ascii_alphabetic() {
            break;
        }
        word.push(c);
        chars.next();
    }
    word
}

/// Skips `[2pt]` after a row break.
fn skip_length(chars: &mut std::iter::Peekable<std::str::Chars<'_>>) {
    let mut look = chars.clone();
    while look.peek().is_some_and(|c| *c == ' ') {
        look.next();
    }
    if look.peek() == Some(&'[') {
        for c in look.by_ref() {
            if c == ']' {
                *chars = look;
                return;
            }
        }
    }
}

/// The cell without its rule commands (`\toprule`, `\midrule`, `\cmidrule(lr){2-3}`…), and
/// whether it had a `\midrule` or `\hline` (the end of a header).
fn strip_rules(cell: &str) -> (String, bool) {
    let mut s = cell.to_owned();
    let mut ends = false;
    for rule in [
        "\\toprule",
        "\\bottomrule",
        "\\midrule",
        "\\hline",
        "\\addlinespace",
    ] {
        while let Some(i) = s.find(rule) {
            let after = &s[i + rule.len()..];
            if after
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic())
            {
                break;
            }
            ends |= rule == "\\midrule" || rule == "\\hline";
            let mut rest = after.trim_start();
            if rest.starts_with('[') {
                rest = rest.find(']').map_or(rest, |k| &rest[k + 1..]);
            }
            s = format!("{}{}", &s[..i], rest);
        }
    }
    while let Some(i) = s.find("\\cmidrule") {
        let mut rest = &s[i + "\\cmidrule".len()..];
        if rest.starts_with('(') {
            rest = rest.find(')').map_or(rest, |k| &rest[k + 1..]);
        }
        rest = skip_group(rest);
        s = format!("{}{}", &s[..i], rest);
    }
    (s, ends)
}

/// `\multicolumn{n}{spec}{text}` → (n, text); anything else → (1, itself).
fn multicolumn(cell: &str) -> (usize, String) {
    let t = cell.trim();
    let Some(rest) = t.strip_prefix("\\multicolumn") else {
        return (1, cell.to_owned());
    };
    let rest = rest.trim_start();
    let n = group(rest).and_then(|g| g.trim().parse::<usize>().ok());
    let after_n = skip_group(rest).trim_start();
    let after_spec = skip_group(after_n).trim_start();
    match (n, group(after_spec)) {
        (Some(n), Some(text)) if n > 0 => (n, text.to_owned()),
        _ => (1, cell.to_owned()),
    }
}

/// The contents of the `{…}` group at the start of `s`.
fn group(s: &str) -> Option<&str> {
    let rest = skip_group(s);
    (s.starts_with('{') && s.len() > rest.len()).then(|| &s[1..s.len() - rest.len() - 1])
}

/// LaTeX made plain for a person: formatting commands dropped, common symbols as Unicode.
/// Not a LaTeX interpreter: what it does not know it keeps as written, minus braces.
pub fn plain(tex: &str) -> String {
    const SYMBOLS: [(&str, &str); 30] = [
        ("textless", "<"),
        ("textgreater", ">"),
        ("textbackslash", "\\"),
        ("textasciitilde", "~"),
        ("textasciicircum", "^"),
        ("textbar", "|"),
        ("textunderscore", "_"),
        ("textquotesingle", "'"),
        ("dagger", "†"),
        ("ddagger", "‡"),
        ("pm", "±"),
        ("times", "×"),
        ("le", "≤"),
        ("leq", "≤"),
        ("ge", "≥"),
        ("geq", "≥"),
        ("approx", "≈"),
        ("cdot", "·"),
        ("ast", "∗"),
        ("star", "⋆"),
        ("S", "§"),
        ("P", "¶"),
        ("alpha", "α"),
        ("beta", "β"),
        ("gamma", "γ"),
        ("delta", "δ"),
        ("epsilon", "ε"),
        ("mu", "μ"),
        ("sigma", "σ"),
        ("infty", "∞"),
    ];
    let mut out = String::new();
    let mut chars = tex.chars().peekable();
    while let Some(ch) = chars.next() {
        match ch {
            '\\' => {
                let word = control_word(&mut chars);
                if word.is_empty() {
                    match chars.next() {
                        Some(',') | Some(';') | Some(':') | Some(' ') => out.push(' '),
                        Some('!') => {}
                        Some(c) => out.push(c),
                        None => {}
                    }
                    continue;
                }
                if let Some((_, sym)) = SYMBOLS.iter().find(|(w, _)| *w == word) {
                    out.push_str(sym);
                } else if word == "textcolor" || word == "color" {
                    // The colour's name is not text.
                    let rest: String = chars.clone().collect();
                    let after = skip_group(&rest);
                    let skipped = rest.chars().count() - after.chars().count();
                    for _ in 0..skipped {
                        chars.next();
                    }
                } else if word == "quad" || word == "qquad" {
                    out.push(' ');
                }
                // Other commands (\textbf, \emph, \mathrm, \num…): their arguments are the text.
            }
            '{' | '}' | '$' => {}
            '^' | '_' => {}
            '~' => out.push('\u{a0}'),
            '-' if chars.peek() == Some(&'-') => {
                chars.next();
                if chars.peek() == Some(&'-') {
                    chars.next();
                    out.push('—');
                } else {
                    out.push('–');
                }
            }
            '\n' => out.push(' '),
            _ => out.push(ch),
        }
    }
    out.split_ascii_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(row: usize, column: usize, anchor: &str) -> CellRow {
        CellRow {
            index: 0,
            anchor: anchor.to_owned(),
            shown_text: String::new(),
            tex: String::new(),
            audit: None,
            fields: Vec::new(),
            filter: None,
            status: Some("confirmatory".to_owned()),
            shown: "value".to_owned(),
            reason: None,
            hash: None,
            result: None,
            result_matches: None,
            inputs: Vec::new(),
            series: None,
            x: None,
            role: None,
            row: Some(row),
            column: Some(column),
        }
    }

    #[test]
    fn a_booktabs_table_becomes_a_grid_with_its_header_and_values_in_place() {
        let tex = "\\begin{tabular}{@{}lc@{}}\n\\toprule\nbudget & loss \\\\\n\\midrule\nB50 & 0.2442$^\\dagger$ \\\\\n% a & comment \\\\\nB100 & \\textcolor{red}{\\textbf{??}} \\\\[2pt]\n\\bottomrule\n\\end{tabular}\n";
        let g = grid(tex, &[cell(1, 1, "a"), cell(2, 1, "b")]).unwrap();
        assert_eq!(g.len(), 3);
        assert_eq!(g[0][0].text, "budget");
        assert!(g[0][0].header);
        assert!(!g[1][0].header);
        assert_eq!(g[1][1].text, "0.2442†");
        assert_eq!(g[1][1].values[0].0, "a");
        assert_eq!(g[2][1].text, "??");
        assert_eq!(g[2][1].values[0].0, "b");
    }

    #[test]
    fn multicolumn_cells_span_and_escaped_separators_do_not_split() {
        let tex = "\\begin{tabular}{lcc}\n\\multicolumn{2}{c}{A \\& B} & C \\\\\nx & 5\\% & y\n\\end{tabular}";
        let g = grid(tex, &[]).unwrap();
        assert_eq!(g[0].len(), 2);
        assert_eq!(g[0][0].colspan, 2);
        assert_eq!(g[0][0].text, "A & B");
        assert_eq!(g[1][1].text, "5%");
    }

    #[test]
    fn two_tabulars_give_no_grid() {
        assert!(
            grid(
                "\\begin{tabular}{l}a\\end{tabular}\\begin{tabular}{l}b\\end{tabular}",
                &[]
            )
            .is_none()
        );
    }

    #[test]
    fn plain_text_keeps_arguments_and_turns_symbols_into_unicode() {
        assert_eq!(
            plain("\\textbf{0.61} [0.5, 0.7]$^\\ddagger$"),
            "0.61 [0.5, 0.7]‡"
        );
        assert_eq!(plain("$2.1 \\pm 0.3$ -- ok~x"), "2.1 ± 0.3 – ok\u{a0}x");
        assert_eq!(plain("\\textless{}b\\textgreater{}"), "<b>");
    }
}
