//! The walk-through ("Writing your own campaign", in docs/tutorial.md) is run as written: its
//! blocks marked `file=PATH` become the files of a temporary project, and the commands of its
//! shell block must succeed with the outcome the text describes (a confirmed prediction, a
//! table whose cells carry no status marker).

use std::process::Command;

use crate::harness::{Output, Project};

/// The walk-through's page and section.
const PAGE: &str = "docs/tutorial.md";
const SECTION: &str = "Writing your own campaign";

/// The fenced blocks of the section, in order: the info string's words and the text, with the
/// list indentation removed.
fn blocks() -> Vec<(Vec<String>, String)> {
    let path = format!("{}/{PAGE}", env!("CARGO_MANIFEST_DIR"));
    let page = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("read {path}: {e}"));
    let start = page
        .find(&format!("## {SECTION}\n"))
        .unwrap_or_else(|| panic!("{PAGE} has no section `{SECTION}`"));
    let body = &page[start + 3..];
    let body = &body[..body.find("\n## ").unwrap_or(body.len())];
    let mut out = Vec::new();
    let mut current: Option<(Vec<String>, String)> = None;
    for line in body.lines() {
        let trimmed = line.trim_start();
        match (&mut current, trimmed.strip_prefix("```")) {
            (None, Some(info)) => {
                let words = info.split_whitespace().map(str::to_owned).collect();
                current = Some((words, String::new()));
            }
            (Some(_), Some("")) => out.extend(current.take()),
            (Some((_, text)), _) => {
                text.push_str(line.strip_prefix("   ").unwrap_or(line));
                text.push('\n');
            }
            (None, None) => {}
        }
    }
    out
}

fn python3() -> bool {
    let found = Command::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !found && std::env::var_os("CI").is_some() {
        panic!("python3 is required in CI");
    }
    found
}

fn ok(p: &Project, args: &[&str]) -> Output {
    let out = p.run(args);
    assert_eq!(
        out.code, 0,
        "dossier {args:?} failed\nstdout:\n{}\nstderr:\n{}",
        out.stdout, out.stderr
    );
    out
}

#[test]
fn the_walk_through_runs_as_written() {
    if !python3() {
        eprintln!("skipping: python3 is not installed");
        return;
    }
    let b = blocks();
    let files: Vec<(&str, &str)> = b
        .iter()
        .filter_map(|(info, text)| {
            let path = info.iter().find_map(|w| w.strip_prefix("file="))?;
            Some((path, text.as_str()))
        })
        .collect();
    let paths: Vec<&str> = files.iter().map(|(p, _)| *p).collect();
    assert_eq!(
        paths,
        [
            "dossier.yaml",
            "train.py",
            "score.py",
            "prereg.md",
            "manifests/study.yaml"
        ],
        "{b:#?}"
    );
    let shell: Vec<&String> = b
        .iter()
        .filter(|(info, _)| info.first().is_some_and(|l| l == "sh"))
        .map(|(_, text)| text)
        .collect();
    assert_eq!(shell.len(), 1, "one block of commands: {b:#?}");
    let p = files
        .iter()
        .fold(Project::empty(), |p, (path, text)| p.file(path, text));
    // The commands of the shell block, in order (comments dropped).
    let commands: Vec<Vec<&str>> = shell[0]
        .lines()
        .map(|l| {
            l.split('#')
                .next()
                .unwrap()
                .split_whitespace()
                .collect::<Vec<_>>()
        })
        .filter(|words| !words.is_empty())
        .collect();
    for words in &commands {
        assert_eq!(words[0], "dossier", "{words:?}");
        ok(&p, &words[1..]);
    }
    let shown = ok(&p, &["show", "prediction", "p1"]).stdout;
    assert!(shown.contains(": confirmed"), "{shown}");
    let table = std::fs::read_to_string(p.join("tables/evidence.tex")).unwrap();
    assert!(table.contains("trained on everything"), "{table}");
    assert!(
        !table.contains("dagger") && !table.contains("??"),
        "{table}"
    );
    assert_eq!(commands.len(), 5, "{commands:?}");
    // The release the last step describes packs and verifies.
    ok(&p, &["pack"]);
    ok(&p, &["verify", "my-study-0.1.0.tar", "--recompute"]);
}
