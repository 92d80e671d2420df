//! What a freeze commits besides the preregistration itself: the declarations of the
//! confirmatory runs that name it and of the audits its rules read, the expanded ids of
//! amendment and invalidation selectors; amendments that carry new versions of frozen files and
//! declarations (and mark what they affect as amended); and plans that count what they name.

use crate::harness::{Project, ok};

const MANIFEST: &str = r#"preregistrations:
  plan:
    title: The plan
    text: prereg/plan.md
    files: [scripts/train.sh]
    plan: {train: {seeds: 2}}
    predictions:
      gate:
        text: the mean passes
        rule: audits["summary"].mean > 1
runs:
  train:
    matrix: {seed: [1, 2]}
    cmd: sh scripts/train.sh {{ seed }} {{ params.lr }} > {{ outs.o }}
    deps: [scripts/train.sh]
    outs: {o: "out/train{{ seed }}.txt"}
    params: {lr: "0.1"}
    status: confirmatory
    prereg: plan
  explore:
    matrix: {k: [1]}
    cmd: echo {{ k }} > {{ outs.o }}
    outs: {o: "out/explore{{ k }}.txt"}
    status: exploratory
audits:
  summary:
    kind: summary
    values: out("train@seed=1", "o")
  other:
    kind: summary
    values: out("train@seed=2", "o")
"#;

fn project() -> Project {
    Project::with_manifest(MANIFEST)
        .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
        .file("scripts/train.sh", "echo $1\n")
}

fn fails(p: &Project, args: &[&str]) -> String {
    let out = p.run(args);
    assert_eq!(
        out.code,
        1,
        "`dossier {}`\nstdout:\n{}\nstderr:\n{}",
        args.join(" "),
        out.stdout,
        out.stderr
    );
    out.stderr
}

fn entries(p: &Project) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p.join("dossier.ledger"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).expect("ledger line is JSON"))
        .collect()
}

fn edit(p: &Project, from: &str, to: &str) {
    let text = std::fs::read_to_string(p.join("manifests/main.yaml")).unwrap();
    assert!(text.contains(from), "`{from}` is in the manifest");
    std::fs::write(p.join("manifests/main.yaml"), text.replacen(from, to, 1)).unwrap();
}

fn add(p: &Project, yaml: &str) {
    let text = std::fs::read_to_string(p.join("manifests/main.yaml")).unwrap();
    std::fs::write(p.join("manifests/main.yaml"), format!("{text}{yaml}")).unwrap();
}

/// `dossier status --all --json`'s effective status of `stage`.
fn status_of(p: &Project, stage: &str) -> String {
    let out = ok(p, &["status", "--all", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).expect("status --json");
    let found = v["stages"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|s| s["id"] == stage)
        .unwrap_or_else(|| panic!("{stage} in {v}"));
    found["status"].as_str().expect("status").to_owned()
}

#[test]
fn a_freeze_commits_the_runs_that_name_it_and_the_audits_its_rules_read() {
    let p = project();
    let out = ok(&p, &["freeze", "plan", "--yes"]);
    assert!(
        out.stderr.contains("  run `train`  sha256 "),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains("  audit `summary`  sha256 "),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr
            .contains("  governs 2 runs: `train@seed=1` and `train@seed=2`"),
        "{}",
        out.stderr
    );
    let e = &entries(&p)[0];
    let commits = &e["commits"];
    assert_eq!(commits["runs"]["train"]["params"]["lr"], "0.1");
    assert_eq!(commits["runs"]["train"]["status"], "confirmatory");
    assert!(commits["runs"].get("explore").is_none(), "{commits}");
    assert_eq!(
        commits["stages"],
        serde_json::json!(["train@seed=1", "train@seed=2"])
    );
    assert_eq!(commits["audits"]["summary"]["kind"], "summary");
    assert!(commits["audits"].get("other").is_none(), "{commits}");
    ok(&p, &["ledger", "verify"]);
    // The commitments are in the digest: editing them breaks the chain.
    let text = std::fs::read_to_string(p.join("dossier.ledger")).unwrap();
    std::fs::write(p.join("dossier.ledger"), text.replace("\"0.1\"", "\"0.5\"")).unwrap();
    let err = fails(&p, &["ledger", "verify"]);
    assert!(err.contains("entry 1"), "{err}");
}

#[test]
fn a_confirmatory_runs_params_changed_after_the_freeze_is_refused_as_r2() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    edit(&p, "lr: \"0.1\"", "lr: \"0.5\"");
    let err = fails(&p, &["validate"]);
    let at = entries(&p)[0]["at"].as_str().unwrap().to_owned();
    assert!(
        err.starts_with(&format!(
            "error: confirmatory run `train` changed since preregistration `plan` was frozen at {at} (ledger entry 1) (field `params`) (R2)\n  --> manifests/main.yaml:12:3\n"
        )),
        "{err}"
    );
    assert!(
        err.contains("declare an amendment of `plan` that affects every expansion of it"),
        "{err}"
    );
    // Nothing runs, and the rules say so too.
    fails(&p, &["run"]);
    assert!(!p.join("out").exists());
    // Restored, it validates again.
    edit(&p, "lr: \"0.5\"", "lr: \"0.1\"");
    ok(&p, &["validate"]);
}

#[test]
fn a_confirmatory_run_declared_after_the_freeze_is_refused_as_r2() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    std::fs::write(
        p.join("manifests/main.yaml"),
        MANIFEST.replace(
            "  explore:\n",
            "  late:\n    cmd: echo late > {{ outs.o }}\n    outs: {o: out/late.txt}\n    status: confirmatory\n    prereg: plan\n  explore:\n",
        ),
    )
    .unwrap();
    let err = fails(&p, &["validate"]);
    assert!(
        err.starts_with("error: confirmatory run `late` was declared after `plan` was frozen at "),
        "{err}"
    );
    // A new expansion of a frozen run changes its declaration (the matrix).
    std::fs::write(
        p.join("manifests/main.yaml"),
        MANIFEST.replace("[1, 2]", "[1, 2, 3]"),
    )
    .unwrap();
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains("confirmatory run `train` changed since preregistration `plan` was frozen at")
            && err.contains("(field `matrix`) (R2)"),
        "{err}"
    );
}

#[test]
fn an_audit_the_rules_read_changed_after_the_freeze_is_refused_as_r2() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    edit(
        &p,
        "values: out(\"train@seed=1\", \"o\")",
        "values: out(\"train@seed=2\", \"o\")",
    );
    let err = fails(&p, &["validate"]);
    assert!(
        err.starts_with("error: audit `summary`, which the rules of `plan` read, changed since preregistration `plan` was frozen at ")
            && err.contains("(field `values`) (R2)"),
        "{err}"
    );
    // An audit no rule reads is not frozen.
    edit(
        &p,
        "values: out(\"train@seed=2\", \"o\")",
        "values: out(\"train@seed=1\", \"o\")",
    );
    edit(
        &p,
        "values: out(\"train@seed=2\", \"o\")",
        "values: out(\"train@seed=1\", \"o\")",
    );
    ok(&p, &["validate"]);
}

#[test]
fn an_amendment_carries_the_new_version_of_a_frozen_file_and_marks_what_reads_it_amended() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    assert_eq!(status_of(&p, "train@seed=2"), "confirmatory");
    std::fs::write(p.join("scripts/train.sh"), "echo $1 # fixed\n").unwrap();
    let err = fails(&p, &["validate"]);
    assert!(
        err.starts_with("error: preregistration `plan` was frozen at ")
            && err.contains("`scripts/train.sh` changed since (R2)"),
        "{err}"
    );
    // The amendment lists the new version; until it is frozen the hint says how.
    add(
        &p,
        "amendments:\n  fix-script:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: the script printed the wrong line\n    affects: [\"train@seed=2\"]\n    files: [scripts/train.sh]\n",
    );
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains("= hint: amendment `fix-script` carries the change but is not frozen: `dossier freeze fix-script` commits it"),
        "{err}"
    );
    let out = ok(&p, &["freeze", "fix-script", "--yes"]);
    assert!(
        out.stderr.contains("  scripts/train.sh  sha256 ") && out.stderr.contains("(changed)"),
        "{}",
        out.stderr
    );
    let e = &entries(&p)[1];
    assert_eq!(e["kind"], "amend");
    assert!(e["files"]["scripts/train.sh"].is_string(), "{e}");
    assert_eq!(e["commits"]["stages"], serde_json::json!(["train@seed=2"]));
    ok(&p, &["validate"]);
    // What reads the new version is amended, downstream too.
    ok(&p, &["run"]);
    assert_eq!(status_of(&p, "train@seed=1"), "amended");
    assert_eq!(status_of(&p, "train@seed=2"), "amended");
    assert_eq!(status_of(&p, "summary"), "amended");
    assert_eq!(status_of(&p, "explore@k=1"), "exploratory");
}

/// Freezes `plan`, then changes `train`'s rate and declares (without freezing) the amendment
/// `new-rate` that carries the change.
fn amend_the_rate(p: &Project) {
    ok(p, &["freeze", "plan", "--yes"]);
    edit(p, "lr: \"0.1\"", "lr: \"0.5\"");
    add(
        p,
        "amendments:\n  new-rate:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: the rate was a typo\n    affects: [\"train@*\"]\n",
    );
}

#[test]
fn an_amendment_commits_the_new_declaration_of_a_run_it_affects() {
    let p = project();
    amend_the_rate(&p);
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains("`dossier freeze new-rate` commits it"),
        "{err}"
    );
    let out = ok(&p, &["freeze", "new-rate", "--yes"]);
    assert!(
        out.stderr.contains("  run `train`  sha256 "),
        "{}",
        out.stderr
    );
    assert_eq!(
        entries(&p)[1]["commits"]["runs"]["train"]["params"]["lr"],
        "0.5"
    );
    ok(&p, &["validate"]);
    ok(&p, &["run"]);
    assert_eq!(status_of(&p, "train@seed=1"), "amended");
    // Editing it again needs another amendment.
    edit(&p, "lr: \"0.5\"", "lr: \"0.7\"");
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains(
            "confirmatory run `train` changed since amendment `new-rate` committed it at "
        ),
        "{err}"
    );
}

#[test]
fn freezing_a_preregistration_again_after_a_frozen_amendment_is_a_no_op() {
    let p = project();
    amend_the_rate(&p);
    // Before the amendment is frozen, the change is R2: freezing again says so.
    let err = fails(&p, &["freeze", "plan", "--yes"]);
    assert!(err.contains("(R2)"), "{err}");
    ok(&p, &["freeze", "new-rate", "--yes"]);
    let before = entries(&p).len();
    let out = ok(&p, &["freeze", "plan", "--yes"]);
    assert!(
        out.stderr.contains("is already frozen (ledger entry 1")
            && out
                .stderr
                .contains("only as frozen amendments allow; nothing to do"),
        "{}",
        out.stderr
    );
    assert_eq!(entries(&p).len(), before, "nothing is appended");
    // An edit no amendment carries is R2 again.
    edit(&p, "lr: \"0.5\"", "lr: \"0.7\"");
    let err = fails(&p, &["freeze", "plan", "--yes"]);
    assert!(err.contains("(R2)"), "{err}");
}

#[test]
fn an_audit_changed_by_an_amendment_is_amended() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    edit(
        &p,
        "values: out(\"train@seed=1\", \"o\")",
        "values: out(\"train@seed=2\", \"o\")",
    );
    add(
        &p,
        "amendments:\n  other-seed:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: seed 1 was the pilot\n    affects: [\"train@seed=2\"]\n",
    );
    ok(&p, &["freeze", "other-seed", "--yes"]);
    ok(&p, &["validate"]);
    assert_eq!(status_of(&p, "summary"), "amended");
    assert_eq!(status_of(&p, "other"), "amended");
}

#[test]
fn a_declined_amendment_freeze_leaves_the_change_refused() {
    let p = project();
    amend_the_rate(&p);
    // Without `--yes` off a terminal the freeze refuses; the campaign checked under the
    // amendment must not be remembered as valid.
    assert_eq!(p.run(&["freeze", "new-rate"]).code, 2);
    fails(&p, &["status"]);
    fails(&p, &["run"]);
}

#[test]
fn invalidation_selectors_are_frozen_as_the_ids_they_matched() {
    let p = project();
    add(
        &p,
        "invalidations:\n  bad:\n    date: \"2026-12-02\"\n    reason: broken\n    runs: [\"explore@*\"]\n",
    );
    ok(&p, &["freeze", "bad", "--yes"]);
    assert_eq!(
        entries(&p)[0]["commits"]["stages"],
        serde_json::json!(["explore@k=1"])
    );
    assert_eq!(status_of(&p, "explore@k=1"), "invalidated");
    // A later expansion is not invalidated by a decision that could not have seen it.
    edit(&p, "matrix: {k: [1]}", "matrix: {k: [1, 2]}");
    assert_eq!(status_of(&p, "explore@k=1"), "invalidated");
    assert_eq!(status_of(&p, "explore@k=2"), "exploratory");
}

const DATA_SEED: &str = r#"preregistrations:
  plan:
    title: The plan
    text: prereg/plan.md
    plan: {train: {seeds: 3}}
runs:
  train:
    matrix: {data: [a, b], seed: [1, 2, 3]}
    cmd: test "{{ data }}{{ seed }}" != b3 && echo {{ seed }} > {{ outs.o }}
    outs: {o: "out/{{ data }}{{ seed }}.txt"}
    status: confirmatory
    prereg: plan
"#;

#[test]
fn a_plan_counts_the_distinct_values_of_the_matrix_key_it_names() {
    let p = Project::with_manifest(DATA_SEED).file("prereg/plan.md", "three seeds\n");
    ok(&p, &["freeze", "plan", "--yes"]);
    let out = p.run(&["run", "--keep-going"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    let out = p.run(&["ledger", "rules"]);
    let plan: Vec<&str> = out
        .stdout
        .lines()
        .chain(out.stderr.lines())
        .filter(|l| l.contains("plans"))
        .collect();
    assert_eq!(
        plan,
        [
            "R7  `plan` plans 3 seeds of `train`; 2 succeeded for `train@data=b` (seed 1, 2; not seed 3)"
        ],
        "{}\n{}",
        out.stdout,
        out.stderr
    );
}

#[test]
fn a_plan_that_names_a_missing_matrix_key_is_a_validation_error() {
    let p = Project::with_manifest(&DATA_SEED.replace("seeds: 3", "sedes: 3"))
        .file("prereg/plan.md", "three seeds\n");
    let err = fails(&p, &["validate"]);
    assert!(
        err.starts_with("error: `plan` entry `train` of preregistration `plan` counts `sedes`, but run `train` has no matrix key `sedes` or `sede` (its matrix keys are `data` and `seed`)\n --> manifests/main.yaml:5:12"),
        "{err}"
    );
}

#[test]
fn an_amendment_changes_the_plan() {
    let p = Project::with_manifest(&DATA_SEED.replace("&& echo", "|| true; echo"))
        .file("prereg/plan.md", "three seeds\n");
    ok(&p, &["freeze", "plan", "--yes"]);
    // Before anything ran, the budget shrank to two seeds.
    let text = std::fs::read_to_string(p.join("manifests/main.yaml")).unwrap();
    std::fs::write(
        p.join("manifests/main.yaml"),
        text.replace("seed: [1, 2, 3]", "seed: [1, 2]")
            + "amendments:\n  budget:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: half the GPUs went away\n    affects: [\"train@*\"]\n    plan: {train: {seeds: 2}}\n",
    )
    .unwrap();
    ok(&p, &["freeze", "budget", "--yes"]);
    ok(&p, &["run"]);
    let out = ok(&p, &["ledger", "rules"]);
    assert!(!out.stdout.contains("plans"), "{}", out.stdout);
}

#[test]
fn an_amendments_replacement_rule_is_checked_like_a_preregistrations() {
    let p = project();
    std::fs::write(
        p.join("manifests/more.yaml"),
        "amendments:\n  new-gate:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: the gate moved\n    affects: [\"train@seed=2\"]\n    predictions:\n      gate:\n        text: the mean passes two\n        rule: audits[\"summary\"].meen > 2\n",
    )
    .unwrap();
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains("rule of prediction `gate` reads") && err.contains("meen"),
        "{err}"
    );
    // A declaration with several expansions is not one audit.
    let p = Project::with_manifest(&MANIFEST.replace(
        "  summary:\n    kind: summary\n    values: out(\"train@seed=1\", \"o\")\n",
        "  summary:\n    kind: summary\n    matrix: {s: [1, 2]}\n    values: out(\"train@seed={{ s }}\", \"o\")\n",
    ))
    .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
    .file("scripts/train.sh", "echo $1\n");
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains(
            "rule of prediction `gate` reads audit `summary`, a declaration with 2 expansions"
        ) && err.contains("= hint: name one of them, e.g. `summary@s=1`"),
        "{err}"
    );
}

const WITH_SPLIT: &str = r#"splits:
  episodes: {range: [0, 10]}
  forget: {sample: {from: episodes, n: 3, seed: 7}}
preregistrations:
  plan:
    title: The plan
    text: prereg/plan.md
runs:
  train:
    cmd: wc -l < {{ split("forget") }} > {{ outs.o }}
    outs: {o: out/train.txt}
    status: confirmatory
    prereg: plan
"#;

#[test]
fn a_split_a_frozen_run_uses_is_frozen_with_it() {
    let p = Project::with_manifest(WITH_SPLIT).file("prereg/plan.md", "plan\n");
    ok(&p, &["freeze", "plan", "--yes"]);
    assert!(entries(&p)[0]["commits"]["splits"]["forget"].is_string());
    ok(&p, &["run"]);
    // The same declaration of the run, another sample: R2.
    edit(&p, "seed: 7", "seed: 8");
    let err = fails(&p, &["validate"]);
    assert!(
        err.starts_with("error: split `forget`, which what `plan` governs uses, changed (its ids are not the ones frozen) since preregistration `plan` was frozen at "),
        "{err}"
    );
    // A change of `episodes` reaches `forget` too.
    edit(&p, "seed: 8", "seed: 7");
    ok(&p, &["validate"]);
    edit(&p, "range: [0, 10]", "range: [100, 110]");
    let err = fails(&p, &["validate"]);
    assert!(err.contains("split `forget`"), "{err}");
}

#[test]
fn an_amendment_is_too_late_for_what_reads_its_files_once_that_ran() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["run", "train@seed=1"]);
    std::fs::write(p.join("scripts/train.sh"), "echo $1 # fixed\n").unwrap();
    add(
        &p,
        "amendments:\n  fix-script:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: the script printed the wrong line\n    affects: []\n    files: [scripts/train.sh]\n",
    );
    let err = fails(&p, &["freeze", "fix-script", "--yes"]);
    assert!(
        err.starts_with("error: amendment `fix-script` comes too late: `train@seed=1` (it reads `scripts/train.sh`) first started at "),
        "{err}"
    );
}

#[test]
fn an_amendment_that_changes_a_run_affects_all_its_expansions() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["run", "train@seed=2"]);
    edit(&p, "lr: \"0.1\"", "lr: \"0.5\"");
    add(
        &p,
        "amendments:\n  tweak:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: a new rate\n    affects: [\"train@seed=1\"]\n",
    );
    let err = fails(&p, &["freeze", "tweak", "--yes"]);
    assert!(
        err.starts_with("error: amendment `tweak` changes run `train`, whose declaration all its expansions share, but does not affect `train@seed=2`"),
        "{err}"
    );
    // And the R2 error, since seed 2 ran, says an amendment cannot help.
    let err = fails(&p, &["validate"]);
    assert!(err.contains("it has run already (`train@seed=2`)"), "{err}");
}

#[test]
fn a_frozen_run_moved_demoted_or_removed_is_r2() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    // Moved to another preregistration.
    std::fs::write(
        p.join("manifests/main.yaml"),
        MANIFEST
            .replace("    prereg: plan\n", "    prereg: second\n")
            .replace(
                "runs:\n",
                "  second:\n    title: Another\n    text: prereg/plan.md\nruns:\n",
            ),
    )
    .unwrap();
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains(
            "confirmatory run `train` changed since preregistration `plan` was frozen at "
        ) && err.contains("(field `prereg`) (R2)"),
        "{err}"
    );
    // Demoted.
    std::fs::write(
        p.join("manifests/main.yaml"),
        MANIFEST.replace(
            "    status: confirmatory\n    prereg: plan\n",
            "    status: exploratory\n",
        ),
    )
    .unwrap();
    let err = fails(&p, &["validate"]);
    assert!(err.contains("(field `prereg`, `status`) (R2)"), "{err}");
    // Removed.
    let text = MANIFEST;
    let start = text.find("  train:\n").unwrap();
    let end = text.find("  explore:\n").unwrap();
    let removed = format!("{}{}", &text[..start], &text[end..])
        .replace(
            "values: out(\"train@seed=1\", \"o\")",
            "values: out(\"explore@k=1\", \"o\")",
        )
        .replace(
            "values: out(\"train@seed=2\", \"o\")",
            "values: out(\"explore@k=1\", \"o\")",
        );
    std::fs::write(p.join("manifests/main.yaml"), removed).unwrap();
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains("confirmatory run `train` is no longer declared, but preregistration `plan` was frozen at "),
        "{err}"
    );
}

#[test]
fn an_amendment_cannot_carry_another_preregistrations_files() {
    let p = project()
        .file("scripts/other.sh", "echo other\n")
        .file(
            "manifests/second.yaml",
            "preregistrations:\n  second:\n    title: Another\n    text: prereg/plan.md\n    files: [scripts/other.sh]\n",
        );
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["freeze", "second", "--yes"]);
    std::fs::write(p.join("scripts/other.sh"), "echo sneaky\n").unwrap();
    std::fs::write(
        p.join("manifests/more.yaml"),
        "amendments:\n  sneaky:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: nothing\n    affects: []\n    files: [scripts/other.sh]\n",
    )
    .unwrap();
    // Every command reports the edited file as `second`'s, whatever `plan`'s amendment says;
    // and freezing that amendment is refused.
    let err = fails(&p, &["validate"]);
    assert!(
        err.contains("preregistration `second` was frozen at ")
            && err.contains("`scripts/other.sh` changed since (R2)"),
        "{err}"
    );
    let err = fails(&p, &["freeze", "sneaky", "--yes"]);
    assert!(
        err.contains("`scripts/other.sh` changed since (R2)"),
        "{err}"
    );
}

#[test]
fn the_audits_a_rules_audit_reads_are_frozen_too() {
    let p = Project::with_manifest(
        &MANIFEST
            .replace(
                "rule: audits[\"summary\"].mean > 1",
                "rule: audits[\"gapd\"].value > 1",
            )
            .replace(
                "audits:\n",
                "audits:\n  gapd:\n    kind: derive\n    expr: audits[\"summary\"].mean\n",
            ),
    )
    .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
    .file("scripts/train.sh", "echo $1\n");
    ok(&p, &["freeze", "plan", "--yes"]);
    let commits = &entries(&p)[0]["commits"]["audits"];
    assert!(
        commits["gapd"].is_object() && commits["summary"].is_object(),
        "{commits}"
    );
    edit(
        &p,
        "values: out(\"train@seed=1\", \"o\")",
        "values: out(\"train@seed=2\", \"o\")",
    );
    let err = fails(&p, &["validate"]);
    assert!(
        err.starts_with("error: audit `summary`, which the rules of `plan` read, changed since"),
        "{err}"
    );
}

#[test]
fn a_recorded_artifact_edited_afterwards_is_r2() {
    let p = project().file("data/trials.csv", "trial,ok\n1,1\n");
    add(
        &p,
        "artifacts:\n  trials:\n    path: data/trials.csv\n    status: confirmatory\n    prereg: plan\n",
    );
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["record", "trials"]);
    ok(&p, &["validate"]);
    std::fs::write(p.join("data/trials.csv"), "trial,ok\n1,0\n").unwrap();
    let err = fails(&p, &["validate"]);
    assert!(
        err.starts_with("error: artifact `trials` was recorded at ")
            && err.contains("`data/trials.csv` changed since (R2)"),
        "{err}"
    );
}
