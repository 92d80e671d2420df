//! `dossier verify ARCHIVE --reexecute N`: drawn run stages are executed again in a private
//! temporary copy of the release and must give the outputs the lock records, byte for byte; a
//! seed names a draw; an output forged together with its lock entry (which no hash can tell)
//! is not reproduced; a program missing from `PATH` is said to be missing, not a failure to
//! reproduce; nothing is left behind.

use std::path::Path;
use std::process::Command;

use crate::archive::{
    archived, edit, files_of, findings, has, rebag, recheckpoint, rehash, tar_of,
};
use crate::harness::{Output, Project};

/// Five deterministic runs (one of them also reading another's output and a split), with a
/// declared `env:` variable that the runs print.
const MANIFEST: &str = r#"splits:
  all: {range: [0, 4]}
runs:
  gen:
    matrix: {seed: [1, 2, 3, 4]}
    cmd: >-
      printf 'seed %s %s\n' {{ seed }} "$RX_GREETING" > {{ outs.a }} &&
      printf '%s\n' {{ seed }} | sha256sum > {{ outs.b }}
    outs: {a: "out/gen{{ seed }}.txt", b: "out/gen{{ seed }}.sha"}
    status: exploratory
  sum:
    cmd: cat {{ out("gen@seed=1", "a") }} {{ split("all") }} | sha256sum > {{ outs.s }}
    outs: {s: out/sum.txt}
    status: exploratory
"#;

const ROOT: &str =
    "dossier: 1\nproject: t\nversion: \"1\"\ninclude: [manifests/*.yaml]\nenv: [RX_GREETING]\n";

/// Runs the binary in `cwd` with `TMPDIR` set to `tmp`, `RX_GREETING` set only when given,
/// and `path_first` (a directory) first on `PATH` when given.
fn dossier(
    cwd: &Path,
    tmp: &Path,
    greeting: Option<&str>,
    path_first: Option<&Path>,
    args: &[&str],
) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_dossier"));
    cmd.current_dir(cwd)
        .args(args)
        .env("NO_COLOR", "1")
        .env("SOURCE_DATE_EPOCH", "1700000000")
        .env("TMPDIR", tmp)
        .env_remove("RX_GREETING");
    if let Some(g) = greeting {
        cmd.env("RX_GREETING", g);
    }
    if let Some(dir) = path_first {
        let path = std::env::join_paths(std::iter::once(dir.to_path_buf()).chain(
            std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()),
        ))
        .unwrap();
        cmd.env("PATH", path);
    }
    let out = cmd.output().expect("run dossier");
    Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// The project after `dossier run` (with `RX_GREETING=hello`, `path_first` on `PATH`), and its
/// packed archive's bytes.
fn packed(manifest: &str, path_first: Option<&Path>) -> (Project, Vec<u8>) {
    let p = Project::empty()
        .file("dossier.yaml", ROOT)
        .file("manifests/main.yaml", manifest);
    let tmp = tempfile::tempdir().unwrap();
    for args in [&["run", "-q"][..], &["pack", "--out", "t.tar"]] {
        let o = dossier(p.path(), tmp.path(), Some("hello"), path_first, args);
        assert_eq!(o.code, 0, "`dossier {}`:\n{}", args.join(" "), o.stderr);
    }
    let bytes = std::fs::read(p.join("t.tar")).unwrap();
    (p, bytes)
}

/// `dossier verify ARCHIVE --json ARGS` from an empty directory, with `RX_GREETING` unset (the
/// runs must get the recorded value anyway) and a private `TMPDIR` that must be empty after.
fn verify(archive: &[u8], args: &[&str], path_first: Option<&Path>) -> (Output, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let cwd = tempfile::tempdir().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.tar");
    std::fs::write(&path, archive).unwrap();
    let mut all = vec!["verify", path.to_str().unwrap(), "--json"];
    all.extend_from_slice(args);
    let out = dossier(cwd.path(), tmp.path(), None, path_first, &all);
    assert!(
        out.code == 0 || out.code == 1,
        "exit {} (a panic?)\n{}",
        out.code,
        out.stderr
    );
    let names = |d: &Path| std::fs::read_dir(d).unwrap().count();
    assert_eq!(names(cwd.path()), 0, "verify wrote into its cwd");
    assert_eq!(names(dir.path()), 1, "verify wrote beside the archive");
    assert_eq!(
        names(tmp.path()),
        0,
        "the private temporary directory is left behind"
    );
    let json: serde_json::Value = serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}):\n{}\n{}", out.stdout, out.stderr));
    (out, json)
}

/// The drawn stages of a report, with their outcomes.
fn drawn(json: &serde_json::Value) -> Vec<(String, String)> {
    json["reexecuted"]
        .as_array()
        .expect("reexecuted")
        .iter()
        .map(|r| {
            (
                r["stage"].as_str().unwrap().to_owned(),
                r["outcome"].as_str().unwrap().to_owned(),
            )
        })
        .collect()
}

#[test]
fn a_clean_release_reproduces_three_runs_and_a_seed_names_its_draw() {
    let (_p, bytes) = packed(MANIFEST, None);
    let (out, json) = verify(&bytes, &["--reexecute", "3"], None);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let seed = json["reexecute_seed"]
        .as_str()
        .expect("the seed")
        .to_owned();
    assert!(seed.starts_with("0x") && seed.len() == 18, "{seed}");
    assert_eq!(json["reexecute_candidates"], 5);
    let first = drawn(&json);
    assert_eq!(first.len(), 3, "{first:?}");
    assert!(first.iter().all(|(_, o)| o == "reproduced"), "{first:?}");
    for r in json["reexecuted"].as_array().unwrap() {
        for o in r["outputs"].as_array().unwrap() {
            assert_eq!(o["recorded"], o["reexecuted"], "{o}");
        }
    }
    // Said before anything runs, with the seed; then one line per stage and the count.
    let warning = format!(
        "reexecute: running 3 of the release's 5 run stages (seed {seed}) in a private temporary directory; these are the release's own commands"
    );
    let at = out
        .stderr
        .find(&warning)
        .unwrap_or_else(|| panic!("{}", out.stderr));
    assert!(
        at < out.stderr.find("reexecute: [1/3]").unwrap(),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains("3 runs re-executed, 3 reproduced\n"),
        "{}",
        out.stderr
    );
    for (id, _) in &first {
        let outputs = if id == "sum" { "1 output" } else { "2 outputs" };
        assert!(
            out.stderr
                .contains(&format!("  reproduced {id}: {outputs} byte for byte\n")),
            "{}",
            out.stderr
        );
    }

    // The printed seed repeats the draw, decimal or hex; another seed draws others.
    let (_, again) = verify(&bytes, &["--reexecute", "3", "--seed", &seed], None);
    assert_eq!(drawn(&again), first);
    let decimal = u64::from_str_radix(&seed[2..], 16).unwrap().to_string();
    let (_, again) = verify(&bytes, &["--reexecute", "3", "--seed", &decimal], None);
    assert_eq!(again["reexecute_seed"], seed.as_str());
    assert_eq!(drawn(&again), first);
    let other = (1..20)
        .map(|s| {
            verify(
                &bytes,
                &["--reexecute", "3", "--seed", &s.to_string()],
                None,
            )
            .1
        })
        .map(|j| drawn(&j))
        .find(|d| *d != first);
    assert!(other.is_some(), "every seed drew {first:?}");

    // More than there are: all of them, said so.
    let (out, json) = verify(&bytes, &["--reexecute", "9"], None);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(drawn(&json).len(), 5);
    assert!(
        out.stderr
            .contains("fewer than the 9 asked: all of them are run")
            && out.stderr.contains("5 runs re-executed, 5 reproduced"),
        "{}",
        out.stderr
    );

    // Plain verify says nothing of it.
    let (out, json) = verify(&bytes, &[], None);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(json.get("reexecuted").is_none() && json.get("reexecute_seed").is_none());
    assert!(!out.stderr.contains("reexecute"), "{}", out.stderr);
}

#[test]
fn an_output_forged_with_its_lock_entry_passes_verify_but_is_not_reproduced() {
    let (_p, bytes) = packed(MANIFEST, None);
    let mut f = files_of(&bytes);
    let old = archived(&f, "data/out/gen2.txt").to_vec();
    assert_eq!(old, b"seed 2 hello\n");
    // The same size: only the hashes move, and the forger rewrites them in the lock and the
    // record, then the ledger's last checkpoint of them, and remakes the bag's manifests.
    let new = b"seed 7 hello\n".to_vec();
    edit(&mut f, "data/out/gen2.txt", |b| *b = new.clone());
    rehash(&mut f, &old, &new, "data/records/gen@seed=2.jsonl");
    recheckpoint(&mut f);
    rebag(&mut f);
    let forged = tar_of(&f);
    let (out, json) = verify(&forged, &[], None);
    assert_eq!(out.code, 0, "no hash tells:\n{}", out.stderr);
    assert!(findings(&json).is_empty());

    let (out, json) = verify(&forged, &["--reexecute", "5"], None);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert_eq!(
        findings(&json),
        vec![("not-reproduced".to_owned(), "data/out/gen2.txt".to_owned())],
        "{}",
        out.stderr
    );
    let sha = |b: &[u8]| {
        use sha2::Digest;
        hex::encode(sha2::Sha256::digest(b))
    };
    let gen2 = json["reexecuted"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["stage"] == "gen@seed=2")
        .expect("gen@seed=2 drawn");
    assert_eq!(gen2["outcome"], "not-reproduced");
    let a = gen2["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["name"] == "a")
        .unwrap();
    assert_eq!(a["path"], "out/gen2.txt");
    assert_eq!(a["recorded"], sha(&new).as_str());
    assert_eq!(a["reexecuted"], sha(&old).as_str());
    assert_eq!(a["same"], false);
    assert!(
        out.stderr.contains("  NOT reproduced gen@seed=2: 1 of 2 outputs differs (`out/gen2.txt`)\n")
            && out.stderr.contains("5 runs re-executed, 4 reproduced")
            && out.stderr.contains(&format!(
                "error[not-reproduced] `data/out/gen2.txt`: `gen@seed=2` re-executed does not reproduce its output `a` (`out/gen2.txt`): the lock records sha256 {}, the re-execution wrote {}",
                sha(&new),
                sha(&old)
            )),
        "{}",
        out.stderr
    );
    // Every other run reproduces.
    assert_eq!(
        drawn(&json)
            .iter()
            .filter(|(_, o)| o == "reproduced")
            .count(),
        4
    );
}

#[test]
fn a_program_missing_from_path_is_a_missing_tool_and_a_failure_shows_its_output() {
    let bin = tempfile::tempdir().unwrap();
    let tool = bin.path().join("rx-only-here");
    std::fs::write(&tool, "#!/bin/sh\necho made by a tool > \"$1\"\n").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&tool, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let manifest = r#"runs:
  tooled:
    cmd: rx-only-here {{ outs.o }}
    outs: {o: out/tooled.txt}
    status: exploratory
  plain:
    cmd: printf 'plain\n' > {{ outs.o }}
    outs: {o: out/plain.txt}
    status: exploratory
  flaky:
    cmd: test -n "$RX_GREETING" && echo fine > {{ outs.o }} || { echo "no greeting" >&2; exit 3; }
    outs: {o: out/flaky.txt}
    status: exploratory
"#;
    let (_p, bytes) = packed(manifest, Some(bin.path()));
    // With the tool on `PATH`, all three reproduce.
    let (out, json) = verify(&bytes, &["--reexecute", "3"], Some(bin.path()));
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(drawn(&json).iter().all(|(_, o)| o == "reproduced"));

    // Without it: not a reproduction failure, a finding of its own.
    let (out, json) = verify(&bytes, &["--reexecute", "3"], None);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert_eq!(
        findings(&json),
        vec![(
            "reexecute-missing-tool".to_owned(),
            "data/records/tooled.jsonl".to_owned()
        )],
        "{}",
        out.stderr
    );
    let tooled = &json["reexecuted"].as_array().unwrap()[0];
    assert_eq!(tooled["stage"], "tooled");
    assert_eq!(tooled["outcome"], "missing-tool");
    assert_eq!(tooled["missing"], serde_json::json!(["rx-only-here"]));
    assert!(
        out.stderr
            .contains("  not re-executed tooled: `rx-only-here` not found\n")
            && out
                .stderr
                .contains("2 runs re-executed, 2 reproduced, 1 not re-executed"),
        "{}",
        out.stderr
    );

    // A command that fails where it succeeded: its exit status and the end of its output. (The
    // archived lock's value of `RX_GREETING` is what the runs get: forged empty here.)
    let mut f = files_of(&bytes);
    edit(&mut f, "data/dossier.lock", |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        *b = text
            .replace("\"RX_GREETING\": \"hello\"", "\"RX_GREETING\": \"\"")
            .into_bytes();
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &["--reexecute", "3"], Some(bin.path()));
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "reexecute-failed", "data/records/flaky.jsonl"),
        "{:?}\n{}",
        findings(&json),
        out.stderr
    );
    assert!(
        out.stderr.contains("  FAILED flaky: exit status 3\n")
            && out.stderr.contains(
                "`flaky` re-executed failed (exit status 3); the end of its output:\n    no greeting\n"
            ),
        "{}",
        out.stderr
    );
}

#[test]
fn a_rejected_archive_is_not_reexecuted() {
    let (_p, bytes) = packed(MANIFEST, None);
    let mut cut = bytes.clone();
    cut.truncate(700);
    let (out, json) = verify(&cut, &["--reexecute", "3"], None);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains(
            "reexecute: the archive was rejected while reading it, so nothing was re-executed"
        ),
        "{}",
        out.stderr
    );
    assert!(json.get("reexecuted").is_none());
}

#[test]
fn an_input_the_archive_lacks_is_named_and_its_stage_skipped() {
    let (_p, bytes) = packed(MANIFEST, None);
    let mut f = files_of(&bytes);
    f.retain(|e| !e.0.ends_with("data/.dossier/splits/all.txt"));
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &["--reexecute", "5"], None);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(
            &json,
            "reexecute-missing-input",
            "data/.dossier/splits/all.txt"
        ),
        "{:?}\n{}",
        findings(&json),
        out.stderr
    );
    assert!(
        out.stderr.contains(
            "  not re-executed sum: the archive does not contain its input `.dossier/splits/all.txt`\n"
        ),
        "{}",
        out.stderr
    );
}
