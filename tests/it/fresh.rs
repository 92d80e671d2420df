//! The freshness snapshot (`.dossier/fresh.msgpack`): a no-op `status` or `run` answers from
//! it, and every kind of change that makes a stage stale also makes the snapshot not hold, so
//! the full check (from content hashes) runs and names the reason.

use std::time::Duration;

use crate::harness::{Output, Project};

const ROOT: &str = "dossier: 1\nproject: t\nversion: \"1\"\ninclude: [manifests/*.yaml]\nenv: [DOSSIER_TEST_KNOB]\n";

const CAMPAIGN: &str = r#"runs:
  gen:
    cmd: echo gen > {{ outs.o }}
    outs: {o: out/gen.txt}
    status: exploratory
  join:
    cmd: cat {{ out("gen", "o") }} input.txt > {{ outs.o }}
    deps: [input.txt]
    outs: {o: out/join.txt}
    status: exploratory
  tree:
    cmd: mkdir -p {{ outs.t }}/sub && echo x > {{ outs.t }}/sub/x.txt
    outs: {t: out/tree}
    status: exploratory
"#;

fn ok(p: &Project, args: &[&str]) -> Output {
    ok_env(p, args, "")
}

fn ok_env(p: &Project, args: &[&str], knob: &str) -> Output {
    let mut all = vec!["-C", p.path().to_str().unwrap()];
    all.extend_from_slice(args);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dossier"))
        .args(&all)
        .env("NO_COLOR", "1")
        .env("DOSSIER_TEST_KNOB", knob)
        .output()
        .expect("run dossier");
    let out = Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    assert_eq!(out.code, 0, "`dossier {}`: {}", args.join(" "), out.stderr);
    out
}

fn snapshot(p: &Project) -> bool {
    p.join(".dossier/fresh.msgpack").exists()
}

/// A project that ran, with files older than the snapshot's racy margin and a snapshot
/// written by a no-op `status`.
fn settled() -> Project {
    let p = Project::empty()
        .file("dossier.yaml", ROOT)
        .file("manifests/main.yaml", CAMPAIGN)
        .file("input.txt", "input\n");
    ok(&p, &["run"]);
    std::thread::sleep(Duration::from_millis(300));
    let st = ok(&p, &["status"]);
    assert_eq!(st.stdout, "");
    assert!(snapshot(&p), "a no-op status writes the snapshot");
    p
}

/// `status --explain` after `change`: the stale lines it prints.
fn after(p: &Project, change: impl FnOnce(&Project)) -> String {
    change(p);
    ok(p, &["status", "--explain"]).stdout
}

#[test]
fn a_noop_answers_from_the_snapshot_with_the_same_words() {
    let p = settled();
    let st = ok(&p, &["status"]);
    assert_eq!(st.stdout, "");
    assert_eq!(st.stderr, "0 of 3 stages stale\n");
    let run = ok(&p, &["run"]);
    assert_eq!(run.stderr, "0 ran, 3 up to date\n");
    assert_eq!(ok(&p, &["run", "-q"]).stderr, "");
    // The snapshot is what answered: the plan cache, deleted, is not written again (the full
    // path validates and stores it).
    std::fs::remove_file(p.join(".dossier/plan.msgpack")).unwrap();
    assert_eq!(ok(&p, &["status"]).stderr, "0 of 3 stages stale\n");
    assert!(
        !p.join(".dossier/plan.msgpack").exists(),
        "answered from the snapshot"
    );
    // The lock's bytes replaced in place with its size and mtime kept are seen all the same:
    // the change time is part of a file's identity.
    let lock = p.join("dossier.lock");
    let mtime = std::fs::metadata(&lock).unwrap().modified().unwrap();
    let size = std::fs::metadata(&lock).unwrap().len() as usize;
    let saved = std::fs::read(&lock).unwrap();
    std::fs::write(&lock, "x".repeat(size)).unwrap();
    let f = std::fs::File::options().write(true).open(&lock).unwrap();
    f.set_modified(mtime).unwrap();
    drop(f);
    let st = p.run(&["status"]);
    assert_eq!(st.code, 1, "{}", st.stderr);
    std::fs::write(&lock, saved).unwrap();
    // --json and selectors take the full path and agree.
    let json = ok(&p, &["status", "--json"]).stdout;
    assert_eq!(json.matches("up-to-date").count(), 3, "{json}");
    assert_eq!(ok(&p, &["status", "join"]).stderr, "0 of 2 stages stale\n");
}

#[test]
fn a_dependency_rewritten_with_its_size_and_mtime_kept_is_seen() {
    let p = settled();
    let out = after(&p, |p| {
        let path = p.join("input.txt");
        let mtime = std::fs::metadata(&path).unwrap().modified().unwrap();
        std::fs::write(&path, "INPUX\n").unwrap();
        let f = std::fs::File::options().write(true).open(&path).unwrap();
        f.set_modified(mtime).unwrap();
    });
    assert_eq!(out, "stale join\n  - dependency `input.txt` changed\n");
}

#[test]
fn a_changed_dependency_is_seen() {
    let p = settled();
    let out = after(&p, |p| {
        std::fs::write(p.join("input.txt"), "INPUT\n").unwrap()
    });
    assert_eq!(out, "stale join\n  - dependency `input.txt` changed\n");
}

#[test]
fn a_deleted_or_modified_output_is_seen() {
    let p = settled();
    let out = after(&p, |p| std::fs::remove_file(p.join("out/gen.txt")).unwrap());
    assert!(
        out.starts_with("stale gen\n  - output `o` (`out/gen.txt`) is missing\n"),
        "{out}"
    );
    ok(&p, &["run"]);
    std::thread::sleep(Duration::from_millis(300));
    ok(&p, &["status"]);
    assert!(snapshot(&p));
    let out = after(&p, |p| {
        std::fs::write(p.join("out/join.txt"), "forged\n").unwrap()
    });
    assert_eq!(
        out,
        "stale join\n  - output `o` (`out/join.txt`) was modified\n"
    );
}

#[test]
fn a_file_added_deep_in_a_directory_output_is_seen() {
    let p = settled();
    let out = after(&p, |p| {
        std::fs::write(p.join("out/tree/sub/extra.txt"), "extra\n").unwrap()
    });
    assert_eq!(
        out,
        "stale tree\n  - output `t` (`out/tree`) was modified\n"
    );
}

#[test]
fn an_edited_manifest_is_seen() {
    let p = settled();
    let out = after(&p, |p| {
        let m = CAMPAIGN.replace("echo gen >", "echo GEN >");
        std::fs::write(p.join("manifests/main.yaml"), m).unwrap()
    });
    assert!(out.starts_with("stale gen\n  - command changed\n"), "{out}");
}

#[test]
fn a_changed_environment_variable_is_seen() {
    let p = settled();
    let out = ok_env(&p, &["status", "--explain"], "other").stdout;
    assert!(
        out.starts_with("stale gen\n  - environment variable `DOSSIER_TEST_KNOB` changed\n"),
        "{out}"
    );
}

#[test]
fn a_run_that_executes_forgets_the_snapshot() {
    let p = settled();
    std::fs::write(p.join("input.txt"), "changed\n").unwrap();
    ok(&p, &["run"]);
    assert!(
        !snapshot(&p),
        "a run that executed something drops the snapshot"
    );
    assert_eq!(ok(&p, &["status"]).stdout, "");
}
