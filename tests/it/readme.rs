//! The README's walk-through ("Writing your own campaign") is run as written: its code blocks
//! become the files of a temporary project, and its commands must succeed with the outcome the
//! text describes (a confirmed prediction, a table whose cells carry no status marker).

use std::process::Command;

use crate::harness::{Output, Project};

/// The fenced blocks of one README section, in order, with the list indentation removed.
fn blocks(section: &str) -> Vec<(String, String)> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("read README.md");
    let start = readme
        .find(&format!("## {section}\n"))
        .unwrap_or_else(|| panic!("README has no section `{section}`"));
    let body = &readme[start + 3..];
    let body = &body[..body.find("\n## ").unwrap_or(body.len())];
    let mut out = Vec::new();
    let mut current: Option<(String, String)> = None;
    for line in body.lines() {
        let trimmed = line.trim_start();
        match (&mut current, trimmed.strip_prefix("```")) {
            (None, Some(lang)) => current = Some((lang.to_owned(), String::new())),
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
fn the_readme_walk_through_runs_as_written() {
    if !python3() {
        eprintln!("skipping: python3 is not installed");
        return;
    }
    let b = blocks("Writing your own campaign");
    let langs: Vec<&str> = b.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(langs, ["yaml", "python", "python", "yaml", "sh"], "{b:#?}");
    let p = Project::empty()
        .file("dossier.yaml", &b[0].1)
        .file("train.py", &b[1].1)
        .file("score.py", &b[2].1)
        .file("manifests/study.yaml", &b[3].1)
        .file("prereg.md", "# Pre-registration: main\n");
    // The commands of the last block, in order (comments dropped).
    let commands: Vec<Vec<&str>> = b[4]
        .1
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
}
