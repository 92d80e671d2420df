//! Number formatting and LaTeX escaping: the text a filter or a plain value becomes.
//!
//! Rounding is Rust's `{:.d}`: the exact binary value rounded to nearest, ties to even — the
//! same digits as Python's `format(x, ".df")` and numpy's printing, so a table rendered here
//! matches one rendered by a Python script from the same numbers. A value that rounds to zero
//! never shows a sign (`-0.0004` at 3 digits is `0.000`).
//!
//! Outside math mode a hyphen is not a minus sign, so negative numbers in text-mode output
//! are written `\ensuremath{-}0.11`: a true minus that is also correct when the template puts
//! the value inside `$...$`. Outputs that are already math (`pm`, `p`) use a plain `-`.

/// The private-use characters that bracket a cell's index in the raw output (see
/// [`super::sidecar`]). Escaping removes them from inserted text so data can never forge a cell.
pub const OPEN: char = '\u{E000}';
pub const CLOSE: char = '\u{E001}';
/// The index between them is written in private-use digits (U+E010 is 0), never in ASCII, so
/// a template that slices a captured mark gets no digit it could print.
pub const DIGIT_ZERO: u32 = 0xE010;

/// Whether `c` is one of the characters the renderer reserves for its marks
/// (U+E000 to U+E01F).
pub fn is_reserved(c: char) -> bool {
    ('\u{E000}'..='\u{E01F}').contains(&c)
}

/// A cell's mark: `OPEN`, its index in private-use digits, `CLOSE`.
pub fn mark(index: usize) -> String {
    let mut s = String::new();
    s.push(OPEN);
    for d in index.to_string().bytes() {
        s.push(char::from_u32(DIGIT_ZERO + u32::from(d - b'0')).unwrap_or(OPEN));
    }
    s.push(CLOSE);
    s
}

/// The value of a private-use digit.
pub fn digit_value(c: char) -> Option<usize> {
    let v = (c as u32).checked_sub(DIGIT_ZERO)?;
    (v < 10).then_some(v as usize)
}

/// The most digits a filter accepts (more is a template mistake, not a precision).
pub const MAX_DIGITS: u32 = crate::project::builtins::MAX_FORMAT_DIGITS;

/// A text-mode minus sign.
pub const TEXT_MINUS: &str = "\\ensuremath{-}";

/// Escapes text for LaTeX: the ten special characters, and `<`, `>` (which the default OT1
/// font encoding would print as `¡` and `¿`).
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars().peekable();
    while let Some(ch) = chars.next() {
        match ch {
            // A line break in text is a space: a blank line would be a paragraph break, which
            // a table cell or a figure's options cannot hold.
            '\n' | '\r' => {
                while chars.next_if(|c| c.is_whitespace()).is_some() {}
                if !out.ends_with(' ') {
                    out.push(' ');
                }
            }
            '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                out.push('\\');
                out.push(ch);
            }
            '~' => out.push_str("\\textasciitilde{}"),
            '^' => out.push_str("\\textasciicircum{}"),
            '\\' => out.push_str("\\textbackslash{}"),
            '<' => out.push_str("\\textless{}"),
            '>' => out.push_str("\\textgreater{}"),
            c if is_reserved(c) => {}
            _ => out.push(ch),
        }
    }
    out
}

/// Removes the cell brackets from text inserted raw.
pub fn strip_brackets(s: &str) -> String {
    s.chars().filter(|&c| !is_reserved(c)).collect()
}

/// `x` with `digits` decimals: `(negative, magnitude)`, with a value that rounds to zero
/// counted as non-negative.
fn parts(x: f64, digits: u32) -> (bool, String) {
    let d = digits as usize;
    let s = format!("{:.d$}", x.abs());
    let zero = s.chars().all(|c| c == '0' || c == '.');
    (x < 0.0 && !zero, s)
}

/// `x` rounded to `digits` decimals, minus sign for text mode.
pub fn fixed(x: f64, digits: u32) -> String {
    match parts(x, digits) {
        (true, m) => format!("{TEXT_MINUS}{m}"),
        (false, m) => m,
    }
}

/// `x` rounded to `digits` decimals, minus sign for math mode.
pub fn fixed_math(x: f64, digits: u32) -> String {
    match parts(x, digits) {
        (true, m) => format!("-{m}"),
        (false, m) => m,
    }
}

/// `x` with an explicit sign: `+0.012`, `\ensuremath{-}0.012`; zero is `+0.000`.
pub fn signed(x: f64, digits: u32) -> String {
    match parts(x, digits) {
        (true, m) => format!("{TEXT_MINUS}{m}"),
        (false, m) => format!("+{m}"),
    }
}

/// A p-value: `$<10^{-d}$` below `10^-d`, else `d` decimals. With a `name` (LaTeX math, e.g.
/// `p`) the relation is part of the output, tight as in the paper: `$p{=}0.500$`,
/// `$p{<}10^{-3}$`.
pub fn p_value(p: f64, digits: u32, name: Option<&str>) -> String {
    let threshold = 10f64.powi(-(digits as i32));
    match name {
        Some(n) if p < threshold => format!("${n}{{<}}10^{{-{digits}}}$"),
        Some(n) => format!("${n}{{=}}{}$", fixed_math(p, digits)),
        None if p < threshold => format!("$<10^{{-{digits}}}$"),
        None => fixed(p, digits),
    }
}

/// A plain number as JSON would print it, with a text-mode minus.
pub fn plain_number(n: &serde_json::Number) -> String {
    let s = n.to_string();
    match s.strip_prefix('-') {
        Some(rest) => format!("{TEXT_MINUS}{rest}"),
        None => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_covers_every_special_character() {
        assert_eq!(
            escape(r"a_b & 5% $x$ #1 {y} ~ ^ \ <>"),
            r"a\_b \& 5\% \$x\$ \#1 \{y\} \textasciitilde{} \textasciicircum{} \textbackslash{} \textless{}\textgreater{}"
        );
    }

    #[test]
    fn escape_drops_cell_brackets() {
        assert_eq!(escape("a\u{E000}0\u{E001}b"), "a0b");
    }

    #[test]
    fn rounding_matches_python_format() {
        // Reference digits from Python 3: format(x, ".2f") for each x.
        for (x, want) in [
            (0.125, "0.12"),
            (0.375, "0.38"),
            (2.675, "2.67"),
            (18.25, "18.25"),
        ] {
            assert_eq!(fixed(x, 2), want, "{x}");
        }
    }

    #[test]
    fn negative_numbers_use_a_true_minus_and_negative_zero_has_no_sign() {
        assert_eq!(fixed(-0.11, 2), r"\ensuremath{-}0.11");
        assert_eq!(fixed(-0.0004, 3), "0.000");
        assert_eq!(fixed_math(-1.5, 1), "-1.5");
        assert_eq!(signed(0.012, 3), "+0.012");
        assert_eq!(signed(-0.012, 3), r"\ensuremath{-}0.012");
        assert_eq!(signed(-0.0001, 1), "+0.0");
    }

    #[test]
    fn p_values_below_the_last_digit_are_bounds() {
        assert_eq!(p_value(0.0004, 3, None), "$<10^{-3}$");
        assert_eq!(p_value(0.5, 3, None), "0.500");
        assert_eq!(p_value(0.5, 3, Some("p")), "$p{=}0.500$");
        assert_eq!(p_value(0.001, 3, None), "0.001");
        assert_eq!(p_value(0.0009999, 3, Some("p")), "$p{<}10^{-3}$");
    }
}
