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
//! `check` runs over `src/` (where it must find nothing) and over the fixture in
//! `tests/fixtures/tidy/` (where it must find each planted violation).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The folders of `src/`, lowest first.
const LAYERS: &[&str] = &[
    "base", "stats", "project", "store", "ledger", "audit", "render", "run", "archive", "cli",
];

/// Files of `src/` that belong to no layer (the crate root and the binary).
const ROOTS: &[&str] = &["lib.rs", "main.rs"];

/// The files that own a capability `clippy.toml` disallows everywhere else, with the methods
/// each calls (under `allow(clippy::disallowed_methods)` on one function).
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

/// Code that a folder (or file) of `src/` must not contain, and why: the pure statistics and
/// the renderer touch no file and no clock; the verifier never calls into the packer.
const FORBIDDEN: &[(&str, &[&str], &str)] = &[
    (
        "src/stats/",
        &["std::fs", "File::", "SystemTime", "Instant", "std::env"],
        "the statistics are pure functions of numbers: no file, clock or environment",
    ),
    (
        "src/render/latex/",
        &["std::fs", "File::", "SystemTime", "Instant", "std::env"],
        "the renderer formats the numbers it is given: no file, clock or environment",
    ),
    (
        "src/archive/verify/",
        &["archive::pack", "super::pack", "super::super::pack"],
        "the verifier judges what any packer wrote: it does not import the packer",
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
fn disallowed_allows(rel: &str, text: &str, found: &mut Vec<String>) {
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
                }
            }
        }
        n = after;
    }
    if let Some((_, methods)) = owner
        && allows == 0
    {
        found.push(format!(
            "{rel}: may allow `clippy::disallowed_methods` (for {methods}) but allows it nowhere (drop it from `DISALLOWED_OWNERS`)"
        ));
    }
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

/// The top-level modules a line of code imports through `crate::` (plain paths and the first
/// segment of every item of a `crate::{…}` group).
fn imports(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 1;
            let mut item = String::new();
            let mut at_item_start = true;
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    _ => {}
                }
                if depth == 0 {
                    break;
                }
                if depth == 1 && c == ',' {
                    at_item_start = true;
                    item.clear();
                    continue;
                }
                if at_item_start {
                    if c.is_alphanumeric() || c == '_' {
                        item.push(c);
                    } else if !item.is_empty() {
                        out.push(std::mem::take(&mut item));
                        at_item_start = false;
                    }
                }
            }
            if at_item_start && !item.is_empty() {
                out.push(item);
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            out.push(name);
        }
    }
    out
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
        disallowed_allows(&rel, &text, &mut found);
        let module = module_of(&src, file);
        let own = module.first().map(String::as_str).unwrap_or("");
        let own_layer = layer(own);
        if own_layer.is_none() && !ROOTS.contains(&rel.trim_start_matches("src/")) {
            found.push(format!(
                "{rel}: `{own}` is not one of the layers {LAYERS:?} (a new top-level module needs a place in the order)"
            ));
        }
        let forbidden: Vec<&(&str, &[&str], &str)> = FORBIDDEN
            .iter()
            .filter(|(prefix, _, _)| rel.starts_with(prefix))
            .collect();
        for (n, line) in text.lines().enumerate() {
            let code = split_comment(line).0;
            for (_, words, why) in &forbidden {
                for w in words.iter().filter(|w| code.contains(*w)) {
                    found.push(format!("{rel}:{}: `{w}` here: {why}", n + 1));
                }
            }
            let (code, comment) = split_comment(line);
            if let Some(own_layer) = own_layer {
                for import in imports(code) {
                    match layer(&import) {
                        Some(l) if l > own_layer => found.push(format!(
                            "{rel}:{}: `{own}` imports `{import}`, a later layer (order: {})",
                            n + 1,
                            LAYERS.join(" < ")
                        )),
                        Some(_) => {}
                        None => found.push(format!(
                            "{rel}:{}: `crate::{import}` is not a layer of the crate",
                            n + 1
                        )),
                    }
                }
            }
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
        "src/stats/mod.rs:1: `std::fs` here: the statistics are pure functions",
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
