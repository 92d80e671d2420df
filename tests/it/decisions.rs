//! The built-in `decisions` table: the ledger's decision entries as rows (date, kind, id,
//! title or reason, what each affects), each cell's provenance the entry's hash; its key
//! covers exactly the decision rows (a new freeze makes it stale, a run's checkpoint or a
//! signature does not); `verify` re-renders it from the archived ledger, so a forged cell is a
//! `table-mismatch`.

use sha2::{Digest, Sha256};

use crate::archive::{edit, files_of, findings, has, pack, rebag, tar_of, verify};
use crate::harness::{Project, ok, text};

const MANIFEST: &str = r#"preregistrations:
  plan_a:
    title: "The plan: 50% & more_than_that"
    text: prereg/plan.md
runs:
  train:
    matrix: {seed: [1, 2, 3, 4]}
    cmd: echo {{ seed }} > {{ outs.o }}
    outs: {o: "out/train{{ seed }}.txt"}
    status: confirmatory
    prereg: plan_a
  sweep:
    matrix: {lr: ["0.5", "1.5"]}
    cmd: echo {{ lr }} > {{ outs.o }}
    outs: {o: "out/sweep{{ lr }}.txt"}
    status: exploratory
amendments:
  fix_1:
    amends: plan_a
    date: "2026-12-01"
    reason: seed 1 was the pilot
    affects: ["train@seed={2,3,4}"]
invalidations:
  bad_lr:
    date: "2026-12-02"
    reason: "the rates diverged (lr > 1 & unstable)"
    runs: ["sweep@*"]
artifacts:
  trials:
    path: data/trials.csv
    status: confirmatory
    prereg: plan_a
tables:
  dec:
    template: decisions
    out: tables/dec.tex
  recorded:
    template: decisions
    out: tables/recorded.tex
    context: {kinds: [record, amend], max_affects: 0}
"#;

/// A project with a frozen preregistration, an amendment with a selector, an invalidation
/// and a recorded artifact, run once.
fn decided() -> Project {
    let p = Project::with_manifest(MANIFEST)
        .file("prereg/plan.md", "# The plan\nFour seeds.\n")
        .file("data/trials.csv", "trial,ok\n1,1\n");
    for id in ["plan_a", "fix_1", "bad_lr"] {
        ok(&p, &["freeze", id, "--yes"]);
    }
    ok(&p, &["record", "trials"]);
    ok(&p, &["run"]);
    p
}

/// What `dossier ARGS` printed, stdout then stderr.
fn said(p: &Project, args: &[&str]) -> String {
    let out = ok(p, args);
    format!("{}{}", out.stdout, out.stderr)
}

fn ledger_lines(p: &Project) -> Vec<String> {
    text(p, "dossier.ledger")
        .lines()
        .map(str::to_owned)
        .collect()
}

fn sha256_hex(b: &[u8]) -> String {
    Sha256::digest(b)
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect()
}

/// The entries' days are today's: the snapshot shows them as `DATE`.
fn dated(p: &Project, tex: &str) -> String {
    let first: serde_json::Value = serde_json::from_str(&ledger_lines(p)[0]).unwrap();
    let day = &first["at"].as_str().unwrap()[..10];
    tex.replace(day, "DATE")
}

#[test]
fn the_decisions_table_shows_each_decision_with_what_it_affects_and_the_entry_hashes() {
    let p = decided();
    let tex = text(&p, "tables/dec.tex");
    insta::assert_snapshot!("decisions_table", dated(&p, &tex));
    // Escaped for LaTeX; the amendment's selector resolved to the runs it selects.
    assert!(tex.contains(r"The plan: 50\% \& more\_than\_that"), "{tex}");
    assert!(tex.contains(r"train@seed=\{2..4\}"), "{tex}");
    assert!(tex.contains(r"sweep@lr=\{0.5,1.5\}"), "{tex}");
    // A record is not shown by default; asked for, with what it affects capped.
    assert!(!tex.contains("trials.csv"), "{tex}");
    let recorded = text(&p, "tables/recorded.tex");
    assert!(
        recorded.contains(r"record & trials & confirmatory, under plan\_a & and 1 more"),
        "{recorded}"
    );
    assert!(!recorded.contains("freeze"), "{recorded}");

    // Every cell names its entry: the sha256 of the entry's line, and its number.
    let lines = ledger_lines(&p);
    let sidecar: serde_json::Value =
        serde_json::from_str(&text(&p, "tables/dec.tex.json")).unwrap();
    let cells = sidecar["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 3 * 5, "{sidecar:#}");
    for c in cells {
        let seq = c["entry"].as_u64().unwrap() as usize;
        assert_eq!(
            c["hash"].as_str().unwrap(),
            sha256_hex(lines[seq - 1].as_bytes())
        );
        assert_eq!(c["filter"], "entry");
        assert!(c["audit"].is_null());
    }
    let shown: Vec<(u64, &str)> = cells
        .iter()
        .filter(|c| c["fields"][0] == "id")
        .map(|c| (c["entry"].as_u64().unwrap(), c["text"].as_str().unwrap()))
        .collect();
    assert_eq!(shown, [(1, r"plan\_a"), (2, r"fix\_1"), (3, r"bad\_lr")]);
}

#[test]
fn a_new_decision_makes_the_table_stale_and_a_checkpoint_or_a_signature_does_not() {
    let p = decided();
    let before = ledger_lines(&p).len();
    // `run` appended a checkpoint after the table rendered; it is up to date all the same.
    assert!(
        ledger_lines(&p)
            .last()
            .unwrap()
            .contains("\"kind\":\"checkpoint\""),
        "{:?}",
        ledger_lines(&p)
    );
    let out = said(&p, &["status"]);
    assert!(out.contains("0 of 8 stages stale"), "{out}");

    // A run made stale and run again: another checkpoint, and the table still up to date.
    std::fs::write(p.join("out/train1.txt"), "edited\n").unwrap();
    let out = said(&p, &["run"]);
    assert!(out.contains("1 ran"), "{out}");
    assert!(
        ledger_lines(&p).len() > before,
        "no checkpoint was appended"
    );
    assert!(
        ledger_lines(&p)
            .last()
            .unwrap()
            .contains("\"kind\":\"checkpoint\""),
        "{:?}",
        ledger_lines(&p)
    );
    let out = said(&p, &["status"]);
    assert!(out.contains("0 of 8 stages stale"), "{out}");

    // A signature of the head: bookkeeping too, the tables stay up to date.
    let keys = tempfile::tempdir().unwrap();
    let key = keys.path().join("alice");
    let made = std::process::Command::new("ssh-keygen")
        .args(["-q", "-N", "", "-C", "alice", "-t", "ed25519", "-f"])
        .arg(&key)
        .output()
        .expect("ssh-keygen");
    assert!(made.status.success(), "{made:?}");
    ok(&p, &["ledger", "sign", "--key", key.to_str().unwrap()]);
    assert!(
        ledger_lines(&p)
            .last()
            .unwrap()
            .contains("\"kind\":\"sign\""),
        "{:?}",
        ledger_lines(&p)
    );
    let out = said(&p, &["status"]);
    assert!(out.contains("0 of 8 stages stale"), "{out}");

    // A new freeze: both tables that read the ledger are stale, and `--explain` says why.
    std::fs::write(
        p.join("manifests/more.yaml"),
        "preregistrations:\n  other:\n    title: Another plan\n    text: prereg/other.md\n",
    )
    .unwrap();
    std::fs::write(p.join("prereg/other.md"), "# Another\n").unwrap();
    ok(&p, &["freeze", "other", "--yes"]);
    let out = p.run(&["status", "--explain"]);
    assert!(
        out.stdout.contains("stale dec\n")
            && out
                .stdout
                .contains("ledger entry 8 (`freeze other`) is new"),
        "{}",
        out.stdout
    );
    ok(&p, &["run"]);
    let tex = text(&p, "tables/dec.tex");
    assert!(tex.contains("Another plan & ---"), "{tex}");
    let out = said(&p, &["status"]);
    assert!(out.contains("0 of 8 stages stale"), "{out}");
}

#[test]
fn verify_re_renders_the_decisions_table_and_finds_a_forged_cell() {
    let p = decided();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    for args in [&[][..], &["--recompute"][..]] {
        let (out, json) = verify(&bytes, args);
        assert_eq!(out.code, 0, "{json}");
        assert_eq!(findings(&json), Vec::<(String, String)>::new());
    }

    // A reason edited in the table, the bag's manifests redone: not what the ledger renders.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/tables/dec.tex", |b| {
        let t = String::from_utf8_lossy(b).replace("diverged", "converged");
        *b = t.into_bytes();
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{json}");
    assert!(
        has(&json, "table-mismatch", "data/tables/dec.tex"),
        "{json}"
    );

    // The sidecar's provenance forged to another entry: caught the same way.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/tables/dec.tex.json", |b| {
        let t = String::from_utf8_lossy(b).replace("\"entry\": 3", "\"entry\": 2");
        *b = t.into_bytes();
    });
    rebag(&mut f);
    let (_, json) = verify(&tar_of(&f), &[]);
    assert!(
        has(&json, "table-mismatch", "data/tables/dec.tex.json"),
        "{json}"
    );
}

#[test]
fn with_no_decision_the_table_has_one_row_saying_so() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: echo 1 > {{ outs.o }}\n    outs: {o: out/a.txt}\n    status: exploratory\n\
         tables:\n  dec:\n    template: decisions\n    out: tables/dec.tex\n",
    );
    ok(&p, &["run"]);
    let tex = text(&p, "tables/dec.tex");
    assert!(
        tex.contains(r"\multicolumn{5}{@{}l}{\emph{No decisions in the ledger.}} \\"),
        "{tex}"
    );
    // Only the checkpoint of that run is in the ledger: the table stays up to date.
    assert!(text(&p, "dossier.ledger").contains("\"kind\":\"checkpoint\""));
    let out = said(&p, &["status"]);
    assert!(out.contains("0 of 2 stages stale"), "{out}");
}

#[test]
fn the_template_documents_its_context_and_validation_checks_it() {
    let source = dossier::project::builtins::builtin("decisions").unwrap();
    assert_eq!(
        dossier::project::builtins::context_keys(source),
        ["kinds", "max_affects", "title_width", "affects_width"]
    );
    let dir = tempfile::tempdir().unwrap();
    let out = crate::harness::run_in(dir.path(), &["templates", "show", "decisions"]);
    assert_eq!(out.stdout, source);
    assert!(out.stdout.contains("max_affects:"), "{}", out.stdout);

    let p = Project::with_manifest(
        "tables:\n  dec:\n    template: decisions\n    out: tables/dec.tex\n    \
         context: {kinds: [freeze, checkpoint, amendd], max_affects: many, colour: red}\n",
    );
    let err = p.validate_err();
    assert!(
        err.contains("lists `checkpoint`, which is not a decision kind of the ledger")
            && err.contains("bookkeeping, not decisions"),
        "{err}"
    );
    assert!(
        err.contains("lists `amendd`") && err.contains("did you mean `amend`?"),
        "{err}"
    );
    assert!(
        err.contains("`max_affects` in the context of table `dec` is `\"many\"`"),
        "{err}"
    );
    assert!(err.contains("has the key `colour`"), "{err}");
}
