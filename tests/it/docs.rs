//! The user documentation is checked as it is written: the runnable examples of README.md and
//! docs/*.md run with the built binary and must do what the page says, every relative link
//! resolves (a path to an existing file of the repository, an `#anchor` to a heading of the
//! target, as GitHub makes it), and no page names what a user does not have.
//!
//! The markers (docs/development.md, "Runnable examples") are words of a fence's info string:
//!
//! - ```` ```sh runnable ```` runs the block with `sh -e` in the page's project, with the built
//!   `dossier` first on `PATH`; it must exit 0, or N with `exit=N`;
//! - ```` ```LANG file=PATH ```` writes the block to PATH in the page's project when the page
//!   reaches it;
//! - ```` ```text output ```` right after a runnable block: each of its non-empty lines must
//!   occur in what the block printed (stdout and stderr together), in order.
//!
//! Each page gets one fresh empty directory; its blocks run in page order.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

/// One fenced block.
#[derive(Debug)]
struct Block {
    /// The info string's words (`["sh", "runnable", "exit=1"]`).
    info: Vec<String>,
    text: String,
    /// The 1-based line of the opening fence.
    line: usize,
}

impl Block {
    fn has(&self, word: &str) -> bool {
        self.info.iter().any(|w| w == word)
    }

    fn value(&self, key: &str) -> Option<&str> {
        self.info
            .iter()
            .find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
    }
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every docs/*.md, as paths relative to the repository.
fn pages() -> Vec<PathBuf> {
    let mut out = vec![PathBuf::from("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo().join("docs"))
        .expect("read docs/")
        .map(|e| e.expect("docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .map(|p| PathBuf::from("docs").join(p.file_name().expect("file name")))
        .collect();
    docs.sort();
    assert!(!docs.is_empty(), "docs/ has no page");
    out.extend(docs);
    out
}

fn read(page: &Path) -> String {
    std::fs::read_to_string(repo().join(page)).unwrap_or_else(|e| panic!("{page:?}: {e}"))
}

/// The fenced blocks of a page, with a list item's indentation removed from their lines.
fn blocks(text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut open: Option<(String, usize, Block)> = None;
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        let indent = &line[..line.len() - trimmed.len()];
        match &mut open {
            None => {
                if let Some(info) = trimmed.strip_prefix("```") {
                    let block = Block {
                        info: info.split_whitespace().map(str::to_owned).collect(),
                        text: String::new(),
                        line: n + 1,
                    };
                    open = Some((indent.to_owned(), n, block));
                }
            }
            Some((fence_indent, _, block)) => {
                if trimmed == "```" {
                    let (_, _, block) = open.take().expect("an open block");
                    out.push(block);
                } else {
                    block
                        .text
                        .push_str(line.strip_prefix(fence_indent.as_str()).unwrap_or(line));
                    block.text.push('\n');
                }
            }
        }
    }
    assert!(open.is_none(), "a fenced block is never closed");
    out
}

/// Runs `script` with `sh -e` in `dir`, the built binary first on `PATH`; returns the exit code
/// and what it printed, stdout and stderr in the order written.
fn sh(dir: &Path, script: &str) -> (i32, String) {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_dossier"));
    let bin_dir = bin.parent().expect("the binary's directory");
    let path = std::env::join_paths(std::iter::once(bin_dir.to_path_buf()).chain(
        std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()),
    ))
    .expect("PATH");
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!("exec 2>&1\nset -e\n{script}"))
        .current_dir(dir)
        .env("PATH", path)
        .env("NO_COLOR", "1")
        .env_remove("SOURCE_DATE_EPOCH")
        .output()
        .expect("run sh");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

/// Where each expected line occurs in `printed`, in order; the first one that does not.
fn missing_line<'e>(expected: &'e str, printed: &str) -> Option<&'e str> {
    let mut from = 0;
    for want in expected
        .lines()
        .map(str::trim_end)
        .filter(|l| !l.trim().is_empty())
    {
        match printed[from..].find(want) {
            Some(at) => from += at + want.len(),
            None => return Some(want),
        }
    }
    None
}

/// Runs the examples of one page; returns how many runnable blocks ran.
fn run_page(page: &Path) -> usize {
    let text = read(page);
    let blocks = blocks(&text);
    if !blocks.iter().any(|b| b.has("runnable")) {
        return 0;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let mut ran = 0;
    let mut last: Option<(usize, String)> = None;
    for b in &blocks {
        let at = format!("{}:{}", page.display(), b.line);
        if let Some(rel) = b.value("file") {
            assert!(
                !rel.starts_with('/') && !rel.split('/').any(|c| c == ".."),
                "{at}: `file={rel}` must stay inside the project"
            );
            let path = dir.path().join(rel);
            std::fs::create_dir_all(path.parent().expect("a parent")).expect("create dirs");
            std::fs::write(&path, &b.text).expect("write file");
            last = None;
        } else if b.has("runnable") {
            let want: i32 = b.value("exit").map_or(0, |v| {
                v.parse().unwrap_or_else(|_| panic!("{at}: exit={v}"))
            });
            let (code, printed) = sh(dir.path(), &b.text);
            assert_eq!(
                code, want,
                "{at}: the block exited {code}, not {want}\n--- block:\n{}--- printed:\n{printed}",
                b.text
            );
            ran += 1;
            last = Some((b.line, printed));
        } else if b.has("output") {
            let (line, printed) = last
                .take()
                .unwrap_or_else(|| panic!("{at}: an `output` block must follow a runnable one"));
            if let Some(gone) = missing_line(&b.text, &printed) {
                panic!(
                    "{at}: the block at line {line} did not print (in this order)\n  {gone}\n--- printed:\n{printed}"
                );
            }
        } else {
            last = None;
        }
    }
    ran
}

#[test]
fn the_runnable_examples_of_the_docs_run_as_written() {
    let mut ran = BTreeMap::new();
    for page in pages() {
        let n = run_page(&page);
        if n > 0 {
            ran.insert(page.display().to_string(), n);
        }
    }
    // The quick start and the reference pages' examples are among them.
    for page in [
        "README.md",
        "docs/manifest.md",
        "docs/audits.md",
        "docs/formats.md",
        "docs/templates.md",
        "docs/rules.md",
        "docs/release.md",
        "docs/cli.md",
    ] {
        assert!(ran.contains_key(page), "{page} runs no example: {ran:?}");
    }
}

/// A heading's anchor, as GitHub makes it: the text without its markup, lowercased, with
/// every character that is not a letter, a digit, a space, `-` or `_` removed and spaces made
/// `-`.
fn slug(heading: &str) -> String {
    let mut text = String::new();
    let mut rest = heading;
    // Links keep their text: `[text](target)` → `text`.
    while let Some(open) = rest.find('[') {
        text.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        match after
            .find("](")
            .and_then(|close| after[close..].find(')').map(|end| (close, close + end + 1)))
        {
            Some((close, end)) => {
                text.push_str(&after[..close]);
                rest = &after[end..];
            }
            None => {
                text.push('[');
                rest = after;
            }
        }
    }
    text.push_str(rest);
    text.to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, ' ' | '-' | '_'))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a page's headings (outside fenced blocks), with GitHub's `-1`, `-2` for a
/// repeated one.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = BTreeSet::new();
    for line in prose_lines(text) {
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if !(1..=6).contains(&hashes) || !line[hashes..].starts_with(' ') {
            continue;
        }
        let base = slug(line[hashes..].trim().trim_end_matches('#').trim());
        let n = seen.entry(base.clone()).or_insert(0);
        out.insert(if *n == 0 {
            base.clone()
        } else {
            format!("{base}-{n}")
        });
        *n += 1;
    }
    out
}

/// The lines of a page outside fenced blocks.
fn prose_lines(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            out.push(line);
        }
    }
    out
}

/// The targets of the inline links `[text](target)` of a line, outside code spans.
fn link_targets(line: &str) -> Vec<String> {
    // Code spans are not markup: blank them out first.
    let mut plain = String::new();
    let mut in_code = false;
    for c in line.chars() {
        if c == '`' {
            in_code = !in_code;
            plain.push(' ');
        } else {
            plain.push(if in_code { ' ' } else { c });
        }
    }
    let mut out = Vec::new();
    let mut rest = plain.as_str();
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        let Some(end) = after.find(')') else { break };
        let target = after[..end].trim();
        let target = target.split_whitespace().next().unwrap_or("");
        out.push(target.to_owned());
        rest = &after[end..];
    }
    out
}

#[test]
fn every_relative_link_of_the_docs_resolves() {
    let root = repo().canonicalize().expect("repository root");
    let mut problems = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = read(&page);
        let mut fenced = false;
        for (n, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("```") {
                fenced = !fenced;
                continue;
            }
            if fenced {
                continue;
            }
            for target in link_targets(line) {
                if target.contains("://") || target.starts_with("mailto:") {
                    continue;
                }
                checked += 1;
                let at = format!("{}:{}: `{target}`", page.display(), n + 1);
                let (path, anchor) = match target.split_once('#') {
                    Some((p, a)) => (p, Some(a)),
                    None => (target.as_str(), None),
                };
                let file = if path.is_empty() {
                    root.join(&page)
                } else {
                    root.join(page.parent().expect("a page's directory"))
                        .join(path)
                };
                let Ok(file) = file.canonicalize() else {
                    problems.push(format!("{at}: no such file"));
                    continue;
                };
                if !file.starts_with(&root) {
                    problems.push(format!("{at}: outside the repository"));
                    continue;
                }
                if let Some(anchor) = anchor {
                    let target_text = std::fs::read_to_string(&file).unwrap_or_default();
                    if !anchors(&target_text).contains(anchor) {
                        problems.push(format!("{at}: no heading has the anchor `#{anchor}`"));
                    }
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert!(checked > 20, "only {checked} links checked");
}

#[test]
fn the_docs_name_nothing_a_user_does_not_have() {
    let mut problems = Vec::new();
    for page in pages() {
        for (n, line) in read(&page).lines().enumerate() {
            if crate::tidy::cites_what_a_user_lacks(line) {
                problems.push(format!("{}:{}: {line}", page.display(), n + 1));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn slugs_are_githubs() {
    assert_eq!(
        slug("`dossier stats`: one statistic by hand"),
        "dossier-stats-one-statistic-by-hand"
    );
    assert_eq!(slug("R7: the file drawer"), "r7-the-file-drawer");
    assert_eq!(slug("`.tex.json` sidecars"), "texjson-sidecars");
    assert_eq!(
        slug("Statuses, the ledger and the rules R1–R7"),
        "statuses-the-ledger-and-the-rules-r1r7"
    );
    assert_eq!(slug("`records/ID.jsonl`"), "recordsidjsonl");
    assert_eq!(slug("[A link](x.md) here"), "a-link-here");
    let a = anchors("# T\n## Same\n```\n## not a heading\n```\n## Same\n");
    assert_eq!(
        a,
        BTreeSet::from(["t".to_owned(), "same".to_owned(), "same-1".to_owned()])
    );
    assert_eq!(missing_line("a\n\nc\n", "xa b c"), None);
    assert_eq!(missing_line("c\na\n", "a c"), Some("a"));
}
