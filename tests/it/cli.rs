//! The command line: init, graph, completions, exit codes and the command-line conventions.

use crate::harness::{Project, run_in};

#[test]
fn init_scaffolds_a_project_that_validates() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_in(dir.path(), &["init", "study"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stdout.is_empty(), "init prints progress on stderr only");
    let study = dir.path().join("study");
    for f in [
        "dossier.yaml",
        "manifests/campaign.yaml",
        "prereg/main.md",
        "archive/checklist.yaml",
        "schemas/dossier.schema.json",
        ".gitignore",
    ] {
        assert!(study.join(f).is_file(), "{f} missing");
    }
    let out = run_in(&study, &["validate"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(
        out.stdout,
        "ok: 8 stages (6 runs, 1 audits, 1 tables), 3 splits, 1 preregistrations\n"
    );
}

/// The scaffold is a campaign that works, not only one that validates: freeze, run (with
/// `--strict`), a table with no placeholder, clean ledger rules, nothing stale, and a release
/// that packs and verifies with no finding.
#[test]
fn init_scaffold_runs_renders_packs_and_verifies_clean() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_in(dir.path(), &["init", "study"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let study = dir.path().join("study");
    let ok = |args: &[&str]| {
        let out = run_in(&study, args);
        assert_eq!(
            out.code, 0,
            "dossier {args:?}\nstdout:\n{}\nstderr:\n{}",
            out.stdout, out.stderr
        );
        out
    };
    ok(&["freeze", "main", "--yes"]);
    let run = ok(&["run", "--strict"]);
    assert!(
        run.stderr.contains("8 ran, 0 up to date\n"),
        "{}",
        run.stderr
    );
    let table = std::fs::read_to_string(study.join("paper/tables/evidence.tex")).unwrap();
    assert!(!table.contains("??"), "{table}");
    assert!(table.contains("seed 1 & 0."), "{table}");
    let rules = ok(&["ledger", "rules"]);
    assert!(rules.stderr.contains("0 findings"), "{}", rules.stderr);
    let status = ok(&["status", "--explain"]);
    assert_eq!(status.stdout, "");
    assert!(
        status.stderr.contains("0 of 8 stages stale"),
        "{}",
        status.stderr
    );
    let pack = ok(&["pack"]);
    assert!(!pack.stderr.contains("warning"), "{}", pack.stderr);
    let verify = ok(&["verify", "my-study-0.1.0.tar"]);
    assert!(
        verify.stderr.ends_with("verified: no finding\n"),
        "{}",
        verify.stderr
    );
    assert!(!verify.stderr.contains("warning"), "{}", verify.stderr);
}

#[test]
fn init_never_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dossier.yaml"), "mine\n").unwrap();
    let out = run_in(dir.path(), &["init"]);
    assert_eq!(out.code, 1);
    assert!(out.stderr.contains("already exists"), "{}", out.stderr);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("dossier.yaml")).unwrap(),
        "mine\n"
    );
}

const FLEET: &str = "splits:
  retain:
    range: [0, 10]
runs:
  retrain:
    matrix: {seed: [1, 2]}
    cmd: train --episodes {{ split(\"retain\") }} --seed {{ seed }} --out {{ outs.model }}
    outs: {model: \"runs/s{{ seed }}.json\"}
    status: exploratory
  eval:
    matrix: {seed: [1, 2]}
    cmd: eval {{ out(\"retrain@seed=\" ~ seed, \"model\") }} > {{ outs.losses }}
    outs: {losses: \"runs/l{{ seed }}.json\"}
    status: exploratory
  pool:
    cmd: pool {{ out(\"eval@*\", \"losses\") }} > {{ outs.all }}
    outs: {all: \"runs/all 1.json\"}
    status: exploratory
";

#[test]
fn graph_text_and_dot() {
    let p = Project::with_manifest(FLEET);
    let text = p.run(&["graph"]);
    assert_eq!(text.code, 0, "{}", text.stderr);
    insta::assert_snapshot!("graph_text", text.stdout);
    let dot = p.run(&["graph", "--format", "dot"]);
    assert_eq!(dot.code, 0, "{}", dot.stderr);
    insta::assert_snapshot!("graph_dot", dot.stdout);
}

#[test]
fn usage_error_exits_2() {
    let p = Project::with_manifest(FLEET);
    let out = p.run(&["graph", "--format", "png"]);
    assert_eq!(out.code, 2);
    assert!(out.stderr.contains("invalid value 'png'"), "{}", out.stderr);
    assert_eq!(p.run(&["no-such-command"]).code, 2);
}

#[test]
fn completions_for_every_shell() {
    let p = Project::empty();
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let out = p.run(&["completions", shell]);
        assert_eq!(out.code, 0, "{shell}: {}", out.stderr);
        assert!(
            out.stdout.contains("validate"),
            "{shell} completion lacks subcommands"
        );
    }
}

#[test]
fn help_and_version_exit_0() {
    let p = Project::empty();
    let help = p.run(&["--help"]);
    assert_eq!(help.code, 0);
    assert!(help.stdout.contains("validate"));
    let version = p.run(&["--version"]);
    assert_eq!(version.code, 0);
    assert!(version.stdout.starts_with("dossier "));
}
