//! The house rules, read off the source as text (in the manner of rust-analyzer's tidy tests):
//!
//! - the crate's folders form layers, and a module imports only from its own folder or from the
//!   folders before it in [`LAYERS`] (the order `src/lib.rs` and ARCHITECTURE.md state);
//! - every source file opens with its `//!` header;
//! - every `crate::…` path a comment names resolves to a module and, when it names one, to an
//!   item of that module;
//! - every `src/…` path ARCHITECTURE.md names exists;
//! - `clippy.toml` disallows the methods of a few capabilities (the wall clock, spawning a
//!   process, OS and seeded randomness) everywhere but in their owners: an
//!   `allow(clippy::disallowed_methods)` (or `expect`, or of a group that holds the lint) is
//!   only in a file of [`DISALLOWED_OWNERS`], on one function (not a module, not an `impl`),
//!   and every owner that exists has one.
//!
//! - imports are read off the code with comments and literals blanked, as use trees (groups
//!   over many lines, nested groups) rooted at `crate` or at a `super::` chain resolved from the
//!   file's module; what tidy cannot see through (`$crate`, `extern crate`, `#[path]`,
//!   `include!`, an alias of the crate root, `allow(warnings)`, a lint switched off in
//!   `Cargo.toml` or by rustflags) is refused;
//! - the pure folders ([`PURE`]: the statistics, the renderer, the typed-number lint) use only
//!   [`PURE_STD`] of `std` and name no file, clock, process or environment; only
//!   [`PROCESS_CALLERS`] use
//!   `base::process`; the verifier does not import the packer;
//! - no source file and no `--help` text cites the design reference, an issue number or a path
//!   outside the repository.
//!
//! `check` runs over `src/` (where it must find nothing) and over the fixture in
//! `tests/fixtures/tidy/` (where it must find each planted violation).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The folders of `src/`, lowest first.
const LAYERS: &[&str] = &[
    "base", "stats", "project", "store", "ledger", "audit", "render", "run", "archive", "report",
    "cli",
];

/// Files of `src/` that belong to no layer (the crate root and the binary).
const ROOTS: &[&str] = &["lib.rs", "main.rs"];

/// The files that own a capability `clippy.toml` disallows everywhere else, with the methods
/// each calls (under `allow(clippy::disallowed_methods)` on one function).
/// The one function of each owner that may carry the allow.
const DISALLOWED_FNS: &[(&str, &str)] = &[
    ("src/base/clock.rs", "now"),
    ("src/base/process.rs", "command"),
    ("src/base/rng.rs", "with_stream"),
    ("src/ledger/decide.rs", "seal_nonce"),
];

const DISALLOWED_OWNERS: &[(&str, &str)] = &[
    (
        "src/base/clock.rs",
        "`std::time::SystemTime::now` (`SystemClock`)",
    ),
    (
        "src/base/process.rs",
        "`std::process::Command::new` (`command`)",
    ),
    (
        "src/base/rng.rs",
        "`rand_core::SeedableRng::from_seed` (`PortableRng`)",
    ),
    ("src/ledger/decide.rs", "`getrandom::fill` (`seal_nonce`)"),
];

/// The folders whose code is pure: the statistics (numbers in, results out), the renderer
/// (results in, text out) and the typed-number lint (results and text in, findings out). They
/// touch no file, clock, process, environment or randomness.
const PURE: &[&str] = &["src/stats/", "src/render/latex/", "src/render/typed.rs"];

/// The modules of `std` (and `core`, `alloc`) pure code may use.
const PURE_STD: &[&str] = &[
    "borrow",
    "cell",
    "char",
    "cmp",
    "collections",
    "convert",
    "default",
    "error",
    "f32",
    "f64",
    "fmt",
    "hash",
    "iter",
    "marker",
    "mem",
    "num",
    "ops",
    "option",
    "rc",
    "result",
    "slice",
    "str",
    "string",
    "sync",
    "vec",
];

/// Paths of the crate pure code may not use, and what else it may not name.
const PURE_FORBIDDEN_PATHS: &[&[&str]] = &[
    &["base", "clock"],
    &["base", "process"],
    &["base", "atomic"],
    &["base", "tree"],
    &["audit", "inputs"],
];
const PURE_FORBIDDEN_WORDS: &[&str] = &[
    "tempfile",
    "getrandom",
    "ctrlc",
    ".exists()",
    ".is_file()",
    ".is_dir()",
    "metadata(",
    "read_dir(",
    "read_link(",
    "canonicalize(",
    "File::",
    "OpenOptions",
    "SystemClock",
    "Instant",
    "SystemTime",
];

/// The files that may call `base::process` (spawn a process), besides itself.
const PROCESS_CALLERS: &[&str] = &[
    "src/base/process.rs",
    "src/run/launcher.rs",
    "src/run/slurm/queue.rs",
    "src/run/executor.rs",
    "src/ledger/git.rs",
];

/// Constructs tidy cannot see through, refused anywhere in `src/`.
const OPAQUE: &[(&str, &str)] = &[
    (
        "$crate",
        "a macro's `$crate` path is not checked against the layers",
    ),
    (
        "extern crate",
        "an `extern crate` alias hides what a path imports",
    ),
    ("#[path", "a `#[path]` module is not where its name says"),
    ("#![path", "a `#[path]` module is not where its name says"),
    ("include!(", "`include!` pastes code tidy does not read"),
    (
        "allow(warnings",
        "`allow(warnings)` silences every lint, clippy's rules included",
    ),
    (
        "expect(warnings",
        "`expect(warnings)` silences every lint, clippy's rules included",
    ),
];

/// The lint names whose `allow` silences `clippy::disallowed_methods` (the lint and its groups).
const DISALLOWED_LINTS: &[&str] = &["clippy::disallowed_methods", "clippy::style", "clippy::all"];

/// An attribute (`#[…]` or `#![…]`) that starts on line `start` (0-based) of `lines`: its text
/// (code only, comments dropped) and the line after it.
fn attribute(lines: &[&str], start: usize) -> (String, usize) {
    let mut text = String::new();
    let mut depth = 0i32;
    let mut n = start;
    while n < lines.len() {
        let (code, _) = split_comment(lines[n]);
        text.push_str(code.trim());
        text.push(' ');
        depth += code.matches('[').count() as i32 - code.matches(']').count() as i32;
        n += 1;
        if depth <= 0 {
            break;
        }
    }
    (text, n)
}

/// Whether a line of code begins a function (after its visibility and qualifiers).
fn starts_fn(code: &str) -> bool {
    let mut words = code.split_whitespace().skip_while(|w| {
        w.starts_with("pub") || ["const", "async", "unsafe", "default", "extern"].contains(w)
    });
    words.next() == Some("fn")
}

/// The findings about `allow(clippy::disallowed_methods)` in the file `rel` whose text is
/// `text`: outside the owners, for a whole module, on anything but a function, and an owner
/// that allows nothing.
fn disallowed_allows(rel: &str, text: &str, code: &str, found: &mut Vec<String>) {
    let owner = DISALLOWED_OWNERS.iter().find(|(f, _)| *f == rel);
    let lines: Vec<&str> = text.lines().collect();
    let mut allows = 0;
    let mut n = 0;
    while n < lines.len() {
        let (code, _) = split_comment(lines[n]);
        let code = code.trim_start();
        if !code.starts_with("#[") && !code.starts_with("#![") {
            n += 1;
            continue;
        }
        let (attr, after) = attribute(&lines, n);
        let allows_lint = (attr.contains("allow(") || attr.contains("expect("))
            && DISALLOWED_LINTS.iter().any(|l| attr.contains(l));
        if allows_lint {
            allows += 1;
            let at = format!("{rel}:{}", n + 1);
            if owner.is_none() {
                let owners: Vec<&str> = DISALLOWED_OWNERS.iter().map(|(f, _)| *f).collect();
                found.push(format!(
                    "{at}: allows `clippy::disallowed_methods` outside the files that own a disallowed capability ({})",
                    owners.join(", ")
                ));
            } else if code.starts_with("#![") {
                found.push(format!(
                    "{at}: allows `clippy::disallowed_methods` for a whole module; put it on the one function that needs it"
                ));
            } else {
                // The item the attribute is on: past doc comments and other attributes.
                let mut m = after;
                while m < lines.len() {
                    let (next, _) = split_comment(lines[m]);
                    let next = next.trim_start();
                    if next.is_empty() {
                        m += 1;
                    } else if next.starts_with("#[") {
                        m = attribute(&lines, m).1;
                    } else {
                        break;
                    }
                }
                let item = lines.get(m).map_or("", |l| split_comment(l).0);
                if !starts_fn(item) {
                    found.push(format!(
                        "{at}: allows `clippy::disallowed_methods` on something other than a function (`{}`)",
                        item.trim()
                    ));
                } else if let Some((_, name)) = DISALLOWED_FNS.iter().find(|(f, _)| *f == rel)
                    && !item.contains(&format!("fn {name}("))
                {
                    found.push(format!(
                        "{at}: allows `clippy::disallowed_methods` on a function other than `{name}`, the one its file owns it for"
                    ));
                }
            }
        }
        n = after;
    }
    let mentions = DISALLOWED_LINTS
        .iter()
        .map(|l| code.matches(l).count())
        .sum::<usize>();
    if mentions > allows {
        found.push(format!(
            "{rel}: names a lint that silences `clippy::disallowed_methods` where tidy cannot check it (mid-line, or in a macro)"
        ));
    }
    if let Some((_, methods)) = owner
        && allows == 0
    {
        found.push(format!(
            "{rel}: may allow `clippy::disallowed_methods` (for {methods}) but allows it nowhere (drop it from `DISALLOWED_OWNERS`)"
        ));
    }
}

/// The code of a source file with comments and the contents of string and character
/// literals blanked (newlines kept, so byte offsets and line numbers still hold).
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let blank = |out: &mut Vec<u8>, from: usize, to: usize| {
        for c in &mut out[from..to.min(b.len())] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
    };
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                let end = text[i..].find('\n').map_or(b.len(), |e| i + e);
                blank(&mut out, i, end);
                i = end;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let (mut depth, mut j) = (1, i + 2);
                while j < b.len() && depth > 0 {
                    if b[j] == b'/' && b.get(j + 1) == Some(&b'*') {
                        depth += 1;
                        j += 1;
                    } else if b[j] == b'*' && b.get(j + 1) == Some(&b'/') {
                        depth -= 1;
                        j += 1;
                    }
                    j += 1;
                }
                blank(&mut out, i, j);
                i = j;
            }
            b'r' if (i == 0 || !ident(b[i - 1]))
                && matches!(b.get(i + 1), Some(b'"') | Some(b'#')) =>
            {
                let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
                if b.get(i + 1 + hashes) != Some(&b'"') {
                    i += 1;
                    continue;
                }
                let close = format!("\"{}", "#".repeat(hashes));
                let start = i + 2 + hashes;
                let end = text[start..].find(&close).map_or(b.len(), |e| start + e);
                blank(&mut out, start, end);
                i = end + close.len();
            }
            b'"' => {
                let mut j = i + 1;
                while j < b.len() && b[j] != b'"' {
                    j += if b[j] == b'\\' { 2 } else { 1 };
                }
                blank(&mut out, i + 1, j);
                i = j + 1;
            }
            b'\'' => {
                // A character literal ('x', '\n', '\u{..}'), not a lifetime ('a).
                let end = if b.get(i + 1) == Some(&b'\\') {
                    text[i + 2..].find('\'').map(|e| i + 2 + e)
                } else {
                    let ch = text[i + 1..].chars().next().map_or(1, char::len_utf8);
                    (b.get(i + 1 + ch) == Some(&b'\'')).then_some(i + 1 + ch)
                };
                match end {
                    Some(e) => {
                        blank(&mut out, i + 1, e);
                        i = e + 1;
                    }
                    None => i += 1,
                }
            }
            _ => i += 1,
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The paths a use tree (or a plain path) starting right after its root keyword names, each
/// as its segments: `::a::{b, c::{d, e}}` gives `[a, b]`, `[a, c, d]`, `[a, c, e]`.
fn use_paths(s: &str) -> Vec<Vec<String>> {
    fn skip_ws(s: &[u8], mut i: usize) -> usize {
        while i < s.len() && s[i].is_ascii_whitespace() {
            i += 1;
        }
        i
    }
    fn ident(s: &[u8], i: usize) -> (String, usize) {
        let mut j = i;
        while j < s.len() && (s[j].is_ascii_alphanumeric() || s[j] == b'_') {
            j += 1;
        }
        (String::from_utf8_lossy(&s[i..j]).into_owned(), j)
    }
    /// After a prefix: `:: segment ...` or nothing.
    fn tail(s: &[u8], i: usize, prefix: &[String], out: &mut Vec<Vec<String>>) -> usize {
        let j = skip_ws(s, i);
        if !(s.get(j) == Some(&b':') && s.get(j + 1) == Some(&b':')) {
            out.push(prefix.to_vec());
            return i;
        }
        let j = skip_ws(s, j + 2);
        if s.get(j) == Some(&b'{') {
            let mut k = j + 1;
            loop {
                k = skip_ws(s, k);
                match s.get(k) {
                    None => return k,
                    Some(b'}') => return k + 1,
                    Some(b',') => k += 1,
                    _ => {
                        let (name, e) = ident(s, k);
                        if name.is_empty() {
                            k += 1; // `*` or anything else
                            continue;
                        }
                        let mut p = prefix.to_vec();
                        if name != "self" {
                            p.push(name);
                        }
                        k = tail(s, e, &p, out);
                        // Skip an `as alias`.
                        let a = skip_ws(s, k);
                        if s[a..].starts_with(b"as ") {
                            k = ident(s, skip_ws(s, a + 3)).1;
                        }
                    }
                }
            }
        }
        let (name, e) = ident(s, j);
        if name.is_empty() {
            out.push(prefix.to_vec());
            return j;
        }
        let mut p = prefix.to_vec();
        p.push(name);
        tail(s, e, &p, out)
    }
    let mut out = Vec::new();
    tail(s.as_bytes(), 0, &[], &mut out);
    out
}

/// Every path rooted at the word `root` (`crate`, `std`, `super`, …) in `code`, with the byte
/// offset of the root; `super::super::x` is one path with the root repeated in its segments.
fn rooted(code: &str, root: &str) -> Vec<(usize, Vec<String>)> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = code[from..].find(root).map(|i| from + i) {
        from = i + root.len();
        let before = i.checked_sub(1).map(|j| b[j]);
        let after = b.get(from).copied();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_' || c == b'$' || c == b':')
            || after.is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_')
        {
            continue;
        }
        for p in use_paths(&code[from..]) {
            out.push((i, p));
        }
    }
    out
}

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset].matches('\n').count() + 1
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("read {}: {e}", dir.display()))
        .map(|e| e.expect("dir entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file below `src/` (`src/a/b.rs` and `src/a/b/mod.rs` → `[a, b]`).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("below src");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().expect("a file name");
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" {
        parts.push(stem.to_owned());
    }
    parts
}

/// The layer of a top-level module, or `None` for a name that is not a folder of the crate.
fn layer(name: &str) -> Option<usize> {
    LAYERS.iter().position(|l| *l == name)
}

/// Splits a line into code and comment (`//` outside a string literal, roughly: good enough
/// for this crate, whose string literals do not hold `//` before code on the same line).
fn split_comment(line: &str) -> (&str, &str) {
    let mut in_str = false;
    let mut prev = ' ';
    for (i, c) in line.char_indices() {
        if c == '"' && prev != '\\' && prev != '\'' {
            in_str = !in_str;
        }
        if !in_str && c == '/' && prev == '/' {
            return (&line[..i - 1], &line[i - 1..]);
        }
        prev = c;
    }
    (line, "")
}

/// Whether `name` is an item the module file `text` defines or re-exports.
fn defines(text: &str, name: &str) -> bool {
    const KEYWORDS: &[&str] = &[
        "fn", "struct", "enum", "const", "static", "trait", "type", "mod", "union",
    ];
    text.lines().any(|l| {
        let words: Vec<&str> = l
            .split(|c: char| !(c.is_alphanumeric() || c == '_'))
            .filter(|w| !w.is_empty())
            .collect();
        words
            .windows(2)
            .any(|w| KEYWORDS.contains(&w[0]) && w[1] == name)
            || (l.trim_start().starts_with("pub use") && words.contains(&name))
            || l.contains(&format!("macro_rules! {name}"))
    })
}

/// The file of a module path, if there is one.
fn module_file(src: &Path, path: &[&str]) -> Option<PathBuf> {
    let base = path.iter().fold(src.to_path_buf(), |p, s| p.join(s));
    let file = base.with_extension("rs");
    if path.is_empty() {
        return Some(src.join("lib.rs"));
    }
    if file.is_file() {
        return Some(file);
    }
    let m = base.join("mod.rs");
    m.is_file().then_some(m)
}

/// Checks that a `crate::a::b::c` path named in a comment resolves: the longest prefix that is
/// a module, then (if the path goes on) an item of that module.
fn resolves(src: &Path, path: &str) -> bool {
    let segs: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
    let mut n = 0;
    while n < segs.len() && module_file(src, &segs[..=n]).is_some() {
        n += 1;
    }
    if n == 0 {
        return false;
    }
    match segs.get(n) {
        None => true,
        Some(item) => {
            let file = module_file(src, &segs[..n]).expect("a module");
            let text = std::fs::read_to_string(file).unwrap_or_default();
            defines(&text, item)
        }
    }
}

/// The rules read off a file's code (`code`: comments and literals blanked): imports against
/// the layers (through `crate::` and `super::` paths, use groups over many lines included),
/// constructs tidy cannot see through, the pure folders, who spawns processes, and the
/// verifier's independence of the packer.
fn code_rules(
    rel: &str,
    module: &[String],
    own_layer: Option<usize>,
    text: &str,
    code: &str,
    found: &mut Vec<String>,
) {
    for (pattern, why) in OPAQUE {
        let mut from = 0;
        while let Some(i) = code[from..].find(pattern) {
            found.push(format!(
                "{rel}:{}: `{pattern}`: {why}",
                line_of(code, from + i)
            ));
            from += i + pattern.len();
        }
    }
    // `crate as …` (an alias of the crate root).
    for (at, p) in rooted(code, "crate") {
        let after = code[at + "crate".len()..].trim_start();
        if p.is_empty() && (after.starts_with("as ") || after.starts_with("as\n")) {
            found.push(format!(
                "{rel}:{}: an alias of the crate root hides what a path imports",
                line_of(code, at)
            ));
        }
    }
    // Every crate path, resolved to its full path from the crate root.
    let mut paths: Vec<(usize, Vec<String>)> = rooted(code, "crate");
    for (at, p) in rooted(code, "super") {
        let ups = 1 + p.iter().take_while(|s| *s == "super").count();
        if ups > module.len() {
            continue;
        }
        let mut full: Vec<String> = module[..module.len() - ups].to_vec();
        full.extend(p[ups - 1..].iter().cloned());
        paths.push((at, full));
    }
    let pure = PURE.iter().any(|p| rel.starts_with(p));
    for (at, p) in &paths {
        let Some(top) = p.first() else { continue };
        let line = line_of(code, *at);
        if let Some(own_layer) = own_layer {
            match layer(top) {
                Some(l) if l > own_layer => found.push(format!(
                    "{rel}:{line}: `{}` imports `{top}`, a later layer (order: {})",
                    LAYERS[own_layer],
                    LAYERS.join(" < ")
                )),
                Some(_) => {}
                None => found.push(format!(
                    "{rel}:{line}: `crate::{top}` is not a layer of the crate"
                )),
            }
        }
        if p.len() >= 2 && p[0] == "base" && p[1] == "process" && !PROCESS_CALLERS.contains(&rel) {
            found.push(format!(
                "{rel}:{line}: spawns a process through `base::process` outside {PROCESS_CALLERS:?}"
            ));
        }
        if pure
            && PURE_FORBIDDEN_PATHS
                .iter()
                .any(|f| p.len() >= f.len() && p.iter().zip(f.iter()).all(|(a, b)| a == b))
        {
            found.push(format!(
                "{rel}:{line}: `{}` here: pure code touches no file, clock, process or environment",
                p.join("::")
            ));
        }
        if rel.starts_with("src/archive/verify/")
            && p.len() >= 2
            && p[0] == "archive"
            && p[1] == "pack"
        {
            found.push(format!(
                "{rel}:{line}: the verifier judges what any packer wrote: it does not import the packer"
            ));
        }
    }
    if pure {
        for root in ["std", "core", "alloc"] {
            for (at, p) in rooted(code, root) {
                let in_memory_io = p.first().is_some_and(|m| m == "io")
                    && p.get(1).is_some_and(|x| {
                        ["Write", "Result", "Error", "ErrorKind"].contains(&x.as_str())
                    });
                if let Some(m) = p.first()
                    && !PURE_STD.contains(&m.as_str())
                    && !in_memory_io
                {
                    found.push(format!(
                        "{rel}:{}: `{root}::{m}` here: pure code touches no file, clock, process or environment",
                        line_of(code, at)
                    ));
                }
            }
        }
        let squeezed: String = code.chars().filter(|c| !c.is_whitespace()).collect();
        for w in PURE_FORBIDDEN_WORDS {
            if squeezed.contains(w) {
                found.push(format!(
                    "{rel}: `{w}` here: pure code touches no file, clock, process or environment"
                ));
            }
        }
    }
    // What a user's repository must not cite: the design reference, issue numbers, paths
    // outside the repository.
    for (n, l) in text.lines().enumerate() {
        if cites_what_a_user_lacks(l) {
            found.push(format!(
                "{rel}:{}: cites the design reference, an issue number or a path outside the repository",
                n + 1
            ));
        }
    }
}

/// Whether a line cites what a user of the repository does not have: the design reference
/// ("SPEC", "the spec"), an issue ("issue 7", "Issue #12", "issues 3", "the tracker"), or a path
/// outside the repository (`../shared`). Used for the sources, `--help` and the docs.
pub(crate) fn cites_what_a_user_lacks(line: &str) -> bool {
    let lower = line.to_lowercase();
    let issue = ["issue ", "issue #", "issues "].iter().any(|w| {
        lower.match_indices(w).any(|(i, _)| {
            lower[i + w.len()..].starts_with(|c: char| c.is_ascii_digit() || c == '#')
        })
    });
    issue
        || line.contains("SPEC")
        || line.contains("../shared")
        || lower.contains("the tracker")
        || lower.contains("the spec ")
        || lower.contains("the spec.")
}

/// Every violation of the house rules in the crate at `root` (with `src/` and optionally an
/// `ARCHITECTURE.md`), one line each.
fn check(root: &Path) -> Vec<String> {
    let src = root.join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut found = Vec::new();
    for file in &files {
        let rel = file
            .strip_prefix(root)
            .expect("below root")
            .display()
            .to_string();
        let text = std::fs::read_to_string(file).expect("read a source file");
        if !text.starts_with("//!") {
            found.push(format!("{rel}: does not open with a `//!` header"));
        }
        let code = code_only(&text);
        disallowed_allows(&rel, &text, &code, &mut found);
        let module = module_of(&src, file);
        let own = module.first().map(String::as_str).unwrap_or("");
        let own_layer = layer(own);
        if own_layer.is_none() && !ROOTS.contains(&rel.trim_start_matches("src/")) {
            found.push(format!(
                "{rel}: `{own}` is not one of the layers {LAYERS:?} (a new top-level module needs a place in the order)"
            ));
        }
        code_rules(&rel, &module, own_layer, &text, &code, &mut found);
        for (n, line) in text.lines().enumerate() {
            let (_, comment) = split_comment(line);
            let mut rest = comment;
            while let Some(i) = rest.find("crate::") {
                rest = &rest[i + "crate::".len()..];
                let path: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                    .collect();
                let path = path.trim_end_matches(':');
                if !path.is_empty() && !resolves(&src, path) {
                    found.push(format!(
                        "{rel}:{}: the comment names `crate::{path}`, which does not resolve",
                        n + 1
                    ));
                }
            }
        }
    }
    // Nothing switches clippy's rules off: no `[lints]` entry for them (or for `warnings`), no
    // rustflags.
    if let Ok(text) = std::fs::read_to_string(root.join("Cargo.toml")) {
        for (n, l) in text.lines().enumerate() {
            let key = l.split('=').next().unwrap_or("").trim();
            if DISALLOWED_LINTS
                .iter()
                .any(|lint| lint.trim_start_matches("clippy::") == key)
                || key == "warnings"
                || key.contains("disallowed")
            {
                found.push(format!(
                    "Cargo.toml:{}: a `[lints]` table can switch clippy's rules off (`{key}`)",
                    n + 1
                ));
            }
        }
    }
    for file in [".cargo/config.toml", ".cargo/config"] {
        if let Ok(text) = std::fs::read_to_string(root.join(file))
            && text.contains("rustflags")
        {
            found.push(format!("{file}: rustflags can switch clippy's rules off"));
        }
    }
    if let Ok(arch) = std::fs::read_to_string(root.join("ARCHITECTURE.md")) {
        let mut seen = BTreeSet::new();
        for (n, line) in arch.lines().enumerate() {
            for piece in line.split('`').skip(1).step_by(2) {
                let piece = piece.trim_end_matches('/');
                if piece.starts_with("src/")
                    && !piece.contains(['*', ' ', '{', '<'])
                    && seen.insert(piece.to_owned())
                    && !root.join(piece).exists()
                {
                    found.push(format!(
                        "ARCHITECTURE.md:{}: `{piece}` does not exist",
                        n + 1
                    ));
                }
            }
        }
    }
    found
}

#[test]
fn the_crate_keeps_its_house_rules() {
    let found = check(Path::new(env!("CARGO_MANIFEST_DIR")));
    assert!(
        found.is_empty(),
        "house rules broken:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_tidy_check_finds_each_planted_violation() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tidy");
    let found = check(&fixture);
    let expect = [
        "src/base/clock.rs:5: `base` imports `cli`, a later layer",
        "src/base/clock.rs:6: `base` imports `run`, a later layer",
        "src/stats/mod.rs: does not open with a `//!` header",
        "src/base/clock.rs:3: the comment names `crate::ledger::nowhere`, which does not resolve",
        "src/extra.rs: `extra` is not one of the layers",
        "ARCHITECTURE.md:3: `src/missing.rs` does not exist",
        "src/run/mod.rs:5: allows `clippy::disallowed_methods` outside the files that own",
        "src/base/process.rs:3: allows `clippy::disallowed_methods` for a whole module",
        "src/base/process.rs:5: allows `clippy::disallowed_methods` on something other than a function (`impl Spawner {`)",
        "src/base/clock.rs: may allow `clippy::disallowed_methods` (for `std::time::SystemTime::now` (`SystemClock`)) but allows it nowhere",
        "src/stats/mod.rs:1: `std::fs` here: pure code touches no file",
        "src/stats/mod.rs:3: `stats` imports `run`, a later layer",
        "src/stats/mod.rs:7: `std::env` here: pure code touches no file",
        "src/base/clock.rs:10: `base` imports `cli`, a later layer",
        "src/run/mod.rs:7: `extern crate`: an `extern crate` alias hides what a path imports",
        "src/ledger/mod.rs:3: cites the design reference",
        "src/cli/mod.rs:5: spawns a process through `base::process` outside",
        "src/base/process.rs:11: allows `clippy::disallowed_methods` on a function other than `command`",
        "Cargo.toml:5: a `[lints]` table can switch clippy's rules off",
    ];
    for e in expect {
        assert!(
            found.iter().any(|f| f.starts_with(e)),
            "expected a finding starting `{e}`; found:\n{}",
            found.join("\n")
        );
    }
    assert_eq!(found.len(), expect.len(), "found:\n{}", found.join("\n"));
}

#[test]
fn no_help_text_cites_what_a_user_does_not_have() {
    let bin = env!("CARGO_BIN_EXE_dossier");
    let help = |args: &[&str]| {
        let out = std::process::Command::new(bin)
            .args(args)
            .output()
            .expect("run dossier");
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    /// The subcommands a help text lists under `Commands:`.
    fn commands(text: &str) -> Vec<String> {
        text.lines()
            .skip_while(|l| !l.starts_with("Commands:"))
            .skip(1)
            .take_while(|l| l.starts_with("  "))
            .filter_map(|l| l.split_whitespace().next().map(str::to_owned))
            .filter(|c| c != "help")
            .collect()
    }
    let top = help(&["--help"]);
    let mut texts = vec![("dossier --help".to_owned(), top.clone())];
    for c in commands(&top) {
        let text = help(&[&c, "--help"]);
        for sub in commands(&text) {
            texts.push((
                format!("dossier {c} {sub} --help"),
                help(&[&c, &sub, "--help"]),
            ));
        }
        texts.push((format!("dossier {c} --help"), text));
    }
    assert!(texts.len() > 20, "{} help texts", texts.len());
    for (what, text) in texts {
        assert!(
            !text.lines().any(cites_what_a_user_lacks) && !text.to_lowercase().contains("issue "),
            "{what} cites what a user does not have:\n{text}"
        );
    }
}
