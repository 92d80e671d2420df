//! The house rules, read off the source as text (in the manner of rust-analyzer's tidy tests):
//!
//! - the crate's folders form layers, and a module imports only from its own folder or from the
//!   folders before it in [`LAYERS`] (the order `src/lib.rs` and ARCHITECTURE.md state);
//! - every source file opens with its `//!` header;
//! - every `crate::…` path a comment names resolves to a module and, when it names one, to an
//!   item of that module;
//! - every `src/…` path ARCHITECTURE.md names exists.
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
        let module = module_of(&src, file);
        let own = module.first().map(String::as_str).unwrap_or("");
        let own_layer = layer(own);
        if own_layer.is_none() && !ROOTS.contains(&rel.trim_start_matches("src/")) {
            found.push(format!(
                "{rel}: `{own}` is not one of the layers {LAYERS:?} (a new top-level module needs a place in the order)"
            ));
        }
        for (n, line) in text.lines().enumerate() {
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
