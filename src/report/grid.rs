//! A rendered table's `tabular` as a grid of cells for the HTML page, and LaTeX made plain
//! for a person to read. Rows and columns are counted exactly as the renderer counts them for
//! the sidecar (a row at every `\\` or `\tabularnewline`, a column at every `&`, whatever the
//! braces; comments skipped), so a sidecar cell's `row` and `column` name the grid cell that
//! shows it; and a value is placed only where its text is found, or the grid is not drawn.

use serde::Serialize;

use super::CellRow;

/// One cell of the grid.
#[derive(Debug, Clone, Serialize)]
pub struct GridCell {
    pub text: String,
    /// A header cell (a row before the rule that ends the header).
    pub header: bool,
    pub colspan: usize,
    /// The values shown in it: (anchor of the value's provenance, its status, how it is
    /// shown: `value`, `placeholder`, `refused`…).
    pub values: Vec<(String, String, String)>,
    /// The text cut around its values, each value's part linked to its own provenance.
    pub parts: Vec<Part>,
}

/// A piece of a cell's text: plain, or one value (its anchor, status and how it is shown).
#[derive(Debug, Clone, Serialize)]
pub struct Part {
    pub text: String,
    pub value: Option<(String, String, String)>,
}

/// `text` cut around the values' own texts, found in order; a value whose text is not found
/// is appended as a part of its own (so each keeps its link).
fn parts(text: &str, values: &[(&CellRow, (String, String, String))]) -> Vec<Part> {
    let mut out = Vec::new();
    let mut rest = text;
    for (c, v) in values {
        let shown = if c.shown == "placeholder" {
            "??".to_owned()
        } else {
            c.shown_text.clone()
        };
        match (!shown.is_empty())
            .then(|| rest.find(shown.as_str()))
            .flatten()
        {
            Some(i) => {
                if i > 0 {
                    out.push(Part {
                        text: rest[..i].to_owned(),
                        value: None,
                    });
                }
                out.push(Part {
                    text: shown.clone(),
                    value: Some(v.clone()),
                });
                rest = &rest[i + shown.len()..];
            }
            None => out.push(Part {
                text: if shown.is_empty() {
                    "•".to_owned()
                } else {
                    shown
                },
                value: Some(v.clone()),
            }),
        }
    }
    if !rest.is_empty() {
        out.push(Part {
            text: rest.to_owned(),
            value: None,
        });
    }
    out
}

/// One row as split: its cells' LaTeX, and whether it held a rule that ends a header
/// (`\midrule`, `\hline`).
struct Row {
    cells: Vec<String>,
    rule: bool,
}

/// The grid of the one `tabular` in `tex`. `None` when there is none or more than one, or when
/// a value the sidecar places in it is not found in the cell it names: the values are then
/// listed without the grid, never drawn in the wrong place.
pub fn grid(tex: &str, cells: &[CellRow]) -> Option<Vec<Vec<GridCell>>> {
    let text = strip_comments(tex);
    if text.matches("\\begin{tabular").count() != 1 {
        return None;
    }
    let start = text.find("\\begin{tabular")?;
    let after = &text[start + "\\begin{tabular".len()..];
    // The body ends at the first `\end{tabular` after the start (or with the text: a macro may
    // close it), as the renderer's count does.
    let body = after.find("\\end{tabular").map_or(after, |e| &after[..e]);
    // `}{@{}lc@{}}`: the rest of the environment's name, an optional `[pos]`, the column
    // specification (balanced braces). The renderer's count of row 0 starts here too.
    // `tabularx` and `tabular*` take a width before the column specification.
    let (body, width) = match body.strip_prefix("x}").or_else(|| body.strip_prefix("*}")) {
        Some(rest) => (rest, true),
        None => (body.strip_prefix('}').unwrap_or(body), false),
    };
    let mut body = body.trim_start();
    if width {
        body = skip_group(body).unwrap_or("").trim_start();
    }
    if body.starts_with('[') {
        body = body.find(']').map_or(body, |i| &body[i + 1..]);
    }
    let body = skip_group(body.trim_start()).unwrap_or("");
    let rows: Vec<Row> = split_rows(body)
        .into_iter()
        .map(|r| {
            let mut rule = false;
            let cells = split_columns(&r)
                .into_iter()
                .map(|c| {
                    let (c, ends) = strip_rules(&c);
                    rule |= ends;
                    c
                })
                .collect();
            Row { cells, rule }
        })
        .collect();
    let blank = |r: &Row| r.cells.iter().all(|c| plain(c).trim().is_empty());
    // Every value must be found where the sidecar says it is.
    for c in cells {
        let (Some(r), Some(col)) = (c.row, c.column) else {
            continue;
        };
        let raw = rows.get(r).and_then(|row| row.cells.get(col))?;
        if !c.tex.is_empty() && !raw.contains(c.tex.as_str()) {
            return None;
        }
    }
    // The header: the rows before the first rule that has a row of content after it and one
    // before it (a frame of `\hline`s around the body is no header).
    let content: Vec<usize> = (0..rows.len()).filter(|&r| !blank(&rows[r])).collect();
    let header_end = (1..rows.len())
        .find(|&r| {
            rows[r].rule && content.iter().any(|&k| k < r) && content.iter().any(|&k| k >= r)
        })
        .unwrap_or(0);
    // A row that shows a value is no header: then the table has none.
    let header_end = if cells.iter().any(|c| c.row.is_some_and(|r| r < header_end)) {
        0
    } else {
        header_end
    };
    let mut out = Vec::new();
    for (r, row) in rows.iter().enumerate() {
        if blank(row) && !cells.iter().any(|c| c.row == Some(r)) {
            continue;
        }
        out.push(
            row.cells
                .iter()
                .enumerate()
                .map(|(col, raw)| {
                    let (colspan, inner) = multicolumn(raw);
                    let text = plain(&inner);
                    let here: Vec<(&CellRow, (String, String, String))> = cells
                        .iter()
                        .filter(|c| c.row == Some(r) && c.column == Some(col))
                        .map(|c| {
                            (
                                c,
                                (
                                    c.anchor.clone(),
                                    c.status.clone().unwrap_or_default(),
                                    c.shown.clone(),
                                ),
                            )
                        })
                        .collect();
                    GridCell {
                        parts: parts(&text, &here),
                        text,
                        header: r < header_end,
                        colspan,
                        values: here.into_iter().map(|(_, v)| v).collect(),
                    }
                })
                .collect(),
        );
    }
    (!out.is_empty()).then_some(out)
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

/// What follows one balanced `{…}` group at the start of `s` (`s` itself when it does not
/// start with one); `None` when the group is not closed.
fn skip_group(s: &str) -> Option<&str> {
    if !s.starts_with('{') {
        return Some(s);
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
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    return Some(&s[i + 1..]);
                }
            }
            _ => {}
        }
        escaped = false;
    }
    None
}

/// The rows: split at every `\\` and `\tabularnewline` (with an optional `[len]` after it),
/// whatever the braces, as the renderer counts them.
fn split_rows(s: &str) -> Vec<String> {
    let mut parts = Vec::new();
    let mut cur = String::new();
    let mut chars = s.chars().peekable();
    while let Some(ch) = chars.next() {
        if ch != '\\' {
            cur.push(ch);
            continue;
        }
        if chars.peek() == Some(&'\\') {
            chars.next();
            skip_length(&mut chars);
            parts.push(std::mem::take(&mut cur));
            continue;
        }
        let word = control_word(&mut chars);
        if word == "tabularnewline" {
            skip_length(&mut chars);
            parts.push(std::mem::take(&mut cur));
            continue;
        }
        // A control word is copied whole; a control symbol (`\&`, `\%`) too.
        cur.push('\\');
        cur.push_str(&word);
        if word.is_empty()
            && let Some(c) = chars.next()
        {
            cur.push(c);
        }
    }
    parts.push(cur);
    parts
}

/// The cells of a row: split at every `&` that is not `\&`, whatever the braces.
fn split_columns(s: &str) -> Vec<String> {
    let mut parts = Vec::new();
    let mut cur = String::new();
    let mut chars = s.chars();
    while let Some(ch) = chars.next() {
        match ch {
            '\\' => {
                cur.push(ch);
                if let Some(c) = chars.next() {
                    cur.push(c);
                }
            }
            '&' => parts.push(std::mem::take(&mut cur)),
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
/// whether it had a `\midrule` or `\hline` (what can end a header).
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
        let mut from = 0;
        while let Some(k) = s[from..].find(rule) {
            let i = from + k;
            let after = &s[i + rule.len()..];
            if after
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic())
            {
                from = i + rule.len();
                continue;
            }
            ends |= rule == "\\midrule" || rule == "\\hline";
            let mut rest = after.trim_start();
            if rest.starts_with('[') {
                rest = rest.find(']').map_or(rest, |k| &rest[k + 1..]);
            }
            s = format!("{}{}", &s[..i], rest);
            from = i;
        }
    }
    while let Some(i) = s.find("\\cmidrule") {
        let mut rest = &s[i + "\\cmidrule".len()..];
        if rest.starts_with('(') {
            rest = rest.find(')').map_or(rest, |k| &rest[k + 1..]);
        }
        let rest = skip_group(rest).unwrap_or("");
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
    let parsed = (|| {
        let rest = rest.trim_start();
        let n = group(rest)?.trim().parse::<usize>().ok()?;
        let after_n = skip_group(rest)?.trim_start();
        let after_spec = skip_group(after_n)?.trim_start();
        Some((n, group(after_spec)?.to_owned()))
    })();
    match parsed {
        Some((n, text)) if n > 0 => (n, text),
        _ => (1, cell.to_owned()),
    }
}

/// The contents of the `{…}` group at the start of `s` (`None` when there is none, or it is
/// not closed).
fn group(s: &str) -> Option<&str> {
    if !s.starts_with('{') {
        return None;
    }
    let rest = skip_group(s)?;
    s.get(1..s.len() - rest.len() - 1)
}

/// LaTeX made plain for a person: formatting commands dropped (their arguments are the
/// text), common symbols, accents-free Greek letters and math operators as Unicode or words.
/// Not a LaTeX interpreter: a command it does not know stays as written (`\\foo`), so no text
/// is silently lost.
pub fn plain(tex: &str) -> String {
    const SYMBOLS: &[(&str, &str)] = &[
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
        ("S", "§"),
        ("P", "¶"),
        ("pm", "±"),
        ("mp", "∓"),
        ("times", "×"),
        ("div", "÷"),
        ("cdot", "·"),
        ("ast", "∗"),
        ("star", "⋆"),
        ("le", "≤"),
        ("leq", "≤"),
        ("ge", "≥"),
        ("geq", "≥"),
        ("ne", "≠"),
        ("neq", "≠"),
        ("approx", "≈"),
        ("sim", "∼"),
        ("equiv", "≡"),
        ("infty", "∞"),
        ("to", "→"),
        ("rightarrow", "→"),
        ("leftarrow", "←"),
        ("uparrow", "↑"),
        ("downarrow", "↓"),
        ("in", "∈"),
        ("sum", "∑"),
        ("prod", "∏"),
        ("sqrt", "√"),
        ("partial", "∂"),
        ("nabla", "∇"),
        ("ldots", "…"),
        ("dots", "…"),
        ("cdots", "⋯"),
        ("textendash", "–"),
        ("textemdash", "—"),
        ("alpha", "α"),
        ("beta", "β"),
        ("gamma", "γ"),
        ("delta", "δ"),
        ("epsilon", "ε"),
        ("varepsilon", "ε"),
        ("zeta", "ζ"),
        ("eta", "η"),
        ("theta", "θ"),
        ("vartheta", "ϑ"),
        ("iota", "ι"),
        ("kappa", "κ"),
        ("lambda", "λ"),
        ("mu", "μ"),
        ("nu", "ν"),
        ("xi", "ξ"),
        ("pi", "π"),
        ("rho", "ρ"),
        ("sigma", "σ"),
        ("tau", "τ"),
        ("upsilon", "υ"),
        ("phi", "φ"),
        ("varphi", "φ"),
        ("chi", "χ"),
        ("psi", "ψ"),
        ("omega", "ω"),
        ("Gamma", "Γ"),
        ("Delta", "Δ"),
        ("Theta", "Θ"),
        ("Lambda", "Λ"),
        ("Xi", "Ξ"),
        ("Pi", "Π"),
        ("Sigma", "Σ"),
        ("Phi", "Φ"),
        ("Psi", "Ψ"),
        ("Omega", "Ω"),
        ("log", "log"),
        ("ln", "ln"),
        ("exp", "exp"),
        ("min", "min"),
        ("max", "max"),
        ("sin", "sin"),
        ("cos", "cos"),
        ("arg", "arg"),
        ("det", "det"),
        ("Pr", "Pr"),
        ("quad", " "),
        ("qquad", " "),
        ("newline", " "),
        ("par", " "),
    ];
    // Commands whose arguments are the text, or that only set how it looks.
    const FORMATTING: &[&str] = &[
        "textbf",
        "textit",
        "textsl",
        "textsc",
        "textsf",
        "texttt",
        "textrm",
        "textup",
        "textmd",
        "textnormal",
        "emph",
        "underline",
        "text",
        "mathrm",
        "mathbf",
        "mathit",
        "mathsf",
        "mathtt",
        "mathcal",
        "mathbb",
        "boldsymbol",
        "bm",
        "operatorname",
        "ensuremath",
        "mbox",
        "makebox",
        "fbox",
        "hbox",
        "num",
        "si",
        "SI",
        "makecell",
        "shortstack",
        "thead",
        "bfseries",
        "itshape",
        "mdseries",
        "rmfamily",
        "sffamily",
        "ttfamily",
        "scshape",
        "upshape",
        "normalfont",
        "tiny",
        "scriptsize",
        "footnotesize",
        "small",
        "normalsize",
        "large",
        "Large",
        "LARGE",
        "huge",
        "Huge",
        "centering",
        "raggedright",
        "raggedleft",
        "left",
        "right",
        "big",
        "Big",
        "bigg",
        "Bigg",
        "displaystyle",
        "textstyle",
        "scriptstyle",
        "relax",
        "strut",
        "noindent",
        "protect",
        "phantom",
        "hphantom",
        "vphantom",
        "unskip",
        "ignorespaces",
        "null",
    ];
    // Commands whose first argument is not text (a colour, a length).
    const SKIP_ARGUMENT: &[&str] = &[
        "textcolor",
        "color",
        "colorbox",
        "hspace",
        "vspace",
        "rule",
        "raisebox",
        "label",
        "setlength",
        "arraystretch",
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
                        Some('!') | Some('/') => {}
                        Some('\\') => out.push(' '),
                        Some(c) => out.push(c),
                        None => out.push('\\'),
                    }
                    continue;
                }
                if let Some((_, sym)) = SYMBOLS.iter().find(|(w, _)| *w == word) {
                    out.push_str(sym);
                } else if SKIP_ARGUMENT.contains(&word.as_str()) {
                    // Skip `*`, spaces and the first `{…}` group (unclosed: nothing skipped).
                    let rest: String = chars.clone().collect();
                    let arg = rest.trim_start_matches('*').trim_start();
                    if arg.starts_with('{')
                        && let Some(after) = skip_group(arg)
                    {
                        let skip = rest.len() - after.len();
                        let mut eaten = 0;
                        while eaten < skip {
                            match chars.next() {
                                Some(c) => eaten += c.len_utf8(),
                                None => break,
                            }
                        }
                    }
                } else if !FORMATTING.contains(&word.as_str()) {
                    // Unknown: kept as written, so that nothing is silently lost.
                    out.push('\\');
                    out.push_str(&word);
                }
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
        valued(row, column, anchor, "")
    }

    fn valued(row: usize, column: usize, anchor: &str, tex: &str) -> CellRow {
        CellRow {
            index: 0,
            anchor: anchor.to_owned(),
            shown_text: String::new(),
            tex: tex.to_owned(),
            audit: None,
            fields: Vec::new(),
            filter: None,
            status: Some("confirmatory".to_owned()),
            shown: "value".to_owned(),
            reason: None,
            hash: None,
            result: None,
            result_matches: None,
            block: None,
            key: None,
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
    fn rows_split_inside_braces_as_the_sidecar_counts_them_so_values_keep_their_cells() {
        // `\\makecell{a\\\\b}`: the sidecar starts a row at every `\\\\`; so does the grid.
        let tex = "\\begin{tabular}{lc}\n\\toprule\ncondition & \\makecell{mean\\\\(seed 1)} \\\\\n\\midrule\ntrain & 1.00 \\\\\nexplore & 3.500 \\\\\n\\end{tabular}\n";
        let g = grid(
            tex,
            &[valued(2, 1, "a", "1.00"), valued(3, 1, "b", "3.500")],
        )
        .unwrap();
        let at = |text: &str| {
            g.iter()
                .flatten()
                .find(|c| c.text == text)
                .map(|c| c.values.iter().map(|v| v.0.clone()).collect::<Vec<_>>())
        };
        assert_eq!(at("1.00"), Some(vec!["a".to_owned()]));
        assert_eq!(at("3.500"), Some(vec!["b".to_owned()]));
    }

    #[test]
    fn a_value_not_found_where_the_sidecar_puts_it_gives_no_grid() {
        let tex = "\\begin{tabular}{lc}\nx & 1.00 \\\\\ny & 2.00\n\\end{tabular}";
        assert!(grid(tex, &[valued(0, 1, "a", "1.00")]).is_some());
        assert!(grid(tex, &[valued(1, 1, "a", "1.00")]).is_none());
        assert!(grid(tex, &[valued(7, 1, "a", "1.00")]).is_none());
    }

    #[test]
    fn two_values_in_one_cell_each_link_to_their_own_provenance() {
        let tex =
            "\\begin{tabular}{lc}\nx & 1.00 / \\textcolor{red}{\\textbf{??}} \\\\\n\\end{tabular}";
        let mut a = valued(0, 1, "a", "1.00");
        a.shown_text = "1.00".to_owned();
        a.shown = "value".to_owned();
        let mut b = valued(0, 1, "b", "\\textcolor{red}{\\textbf{??}}");
        b.shown = "placeholder".to_owned();
        let g = grid(tex, &[a, b]).unwrap();
        let linked: Vec<(String, String)> = g[0][1]
            .parts
            .iter()
            .filter_map(|p| p.value.as_ref().map(|v| (p.text.clone(), v.0.clone())))
            .collect();
        assert_eq!(
            linked,
            [
                ("1.00".to_owned(), "a".to_owned()),
                ("??".to_owned(), "b".to_owned())
            ]
        );
    }

    #[test]
    fn a_row_that_shows_a_value_is_never_a_header() {
        let tex = "\\begin{tabular}{lc}\n\\hline\nA & 1.00 \\\\ \\hline\nB & 2.00 \\\\ \\hline\n\\end{tabular}";
        let g = grid(tex, &[valued(0, 1, "a", "1.00"), valued(1, 1, "b", "2.00")]).unwrap();
        assert!(g.iter().flatten().all(|c| !c.header));
    }

    #[test]
    fn a_frame_of_hlines_is_no_header() {
        let tex = "\\begin{tabular}{lc}\n\\hline\ntrain & 1.00 \\\\\nexplore & 3.500 \\\\\n\\hline\n\\end{tabular}";
        let g = grid(tex, &[valued(0, 1, "a", "1.00")]).unwrap();
        assert!(g.iter().flatten().all(|c| !c.header));
        let tex = "\\begin{tabular}{lc}\n\\hline\nname & value \\\\ \\hline\ntrain & 1.00 \\\\\n\\hline\n\\end{tabular}";
        let g = grid(tex, &[]).unwrap();
        assert!(g[0][0].header && !g[1][0].header);
    }

    #[test]
    fn no_text_makes_the_grid_or_the_plain_text_panic() {
        let samples = [
            "\\newcommand{\\closetab}{\\end{tabular}}\n\\begin{tabular}{lc}\nmean & 1.00 \\\\\n\\closetab\n",
            "\\end{tabular}\n\\begin{tabular}{l}\nx \\\\\n",
            "\\begin{tabular}{l}\n\\multicolumn{\\end{tabular}\n",
            "\\begin{tabular}{@{}l{c}\n\\multicolumn{2}{c}{A} & \\textcolor{red \\\\[2pt\n\\cmidrule(lr{2-3}\n\\end{tabular}",
        ];
        for sample in samples {
            for (i, _) in sample.char_indices() {
                for part in [&sample[..i], &sample[i..]] {
                    let _ = grid(part, &[valued(0, 0, "a", "x"), cell(1, 1, "b")]);
                    let _ = plain(part);
                }
            }
        }
        assert!(grid(samples[0], &[valued(0, 1, "a", "1.00")]).is_some());
    }

    #[test]
    fn plain_text_keeps_arguments_and_turns_symbols_into_unicode() {
        assert_eq!(
            plain("\\textbf{0.61} [0.5, 0.7]$^\\ddagger$"),
            "0.61 [0.5, 0.7]‡"
        );
        assert_eq!(plain("$2.1 \\pm 0.3$ -- ok~x"), "2.1 ± 0.3 – ok\u{a0}x");
        assert_eq!(plain("\\textless{}b\\textgreater{}"), "<b>");
        assert_eq!(plain("$\\theta_0$ (3 seeds)"), "θ0 (3 seeds)");
        assert_eq!(plain("$|\\log \\texttt{mem/null}|$"), "|log mem/null|");
        assert_eq!(plain("\\textcolor{red}{\\textbf{??}}"), "??");
        assert_eq!(plain("\\weird{x}"), "\\weirdx");
        assert_eq!(plain("FT\\\\(B200)"), "FT (B200)");
    }
}
