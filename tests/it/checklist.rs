//! The release checklist that counts: `every:` items fail naming each missing thing (a split's
//! list, a confirmatory run's records or outputs, a recorded artifact, a table's sidecar, a
//! frozen text, an unfrozen preregistration), `min`/`max` bound a count, in the text summary,
//! the JSON and the report page; a malformed checklist is refused naming its line and column.

use crate::archive::{dossier, edit, files_of, findings, has, pack, rebag, tar_of, verify};
use crate::harness::{Output, Project};

const MANIFEST: &str = r#"splits:
  all: {range: [0, 10]}
  dev: {range: [10, 14]}
  spare: {range: [20, 22]}
preregistrations:
  plan:
    title: The plan
    text: prereg/plan.md
    files: [scripts/train.sh]
artifacts:
  trials:
    path: data/trials.csv
    status: confirmatory
    prereg: plan
runs:
  train:
    matrix: {seed: [1, 2]}
    cmd: sh scripts/train.sh {{ seed }} {{ split("all") }} {{ split("dev") }} > {{ outs.o }}
    deps: [scripts/train.sh]
    outs: {o: "out/train{{ seed }}.txt"}
    status: confirmatory
    prereg: plan
  explore:
    cmd: echo x > {{ outs.o }}
    outs: {o: out/explore.txt}
    status: exploratory
audits:
  summary:
    kind: summary
    values: out("train@seed=1", "o")
tables:
  main:
    template: templates/t.tex.j2
    out: tables/main.tex
    context: {audit: summary}
"#;

const CHECKLIST: &str = r#"items:
  - id: splits
    text: Every split used is released.
    every: [splits]
  - id: runs
    text: Every confirmatory run is released with its records and outputs.
    every: [confirmatory-runs]
  - id: artifacts
    text: Every recorded artifact is released.
    every: [artifacts]
  - id: tables
    text: Every table is released with its sidecar.
    every: [tables]
  - id: texts
    text: Every preregistration is frozen and every frozen text is released.
    every: [preregistrations, frozen]
  - id: outputs
    text: Both training outputs are released.
    require: ["out/train*.txt", "out/*.txt"]
    min: 2
    max: 3
"#;

const EPOCH: &str = "1700000000";

fn ok(p: &Project, args: &[&str]) -> Output {
    let out = dossier(p.path(), EPOCH, args);
    assert_eq!(
        out.code,
        0,
        "`dossier {}`\n{}\n{}",
        args.join(" "),
        out.stdout,
        out.stderr
    );
    out
}

/// A campaign with three splits (two used), two confirmatory runs and an exploratory one, a
/// recorded artifact, a frozen preregistration and a table, from `manifest` (some edit of
/// [`MANIFEST`]), with `checklist` as its checklist.
fn campaign_with(manifest: &str, checklist: &str) -> Project {
    let p = Project::with_manifest(manifest)
        .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
        .file("prereg/later.md", "# Later\n")
        .file("scripts/train.sh", "echo \"$1\"\n")
        .file(
            "templates/t.tex.j2",
            "mean & {{ audits[context.audit].mean | num(2) }} \\\\\n",
        )
        .file("data/trials.csv", "trial,ok\n1,1\n")
        .file("archive/checklist.yaml", checklist);
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["run"]);
    ok(&p, &["record", "trials"]);
    p
}

fn campaign() -> Project {
    campaign_with(MANIFEST, CHECKLIST)
}

/// The JSON of checklist item `id`.
fn item<'a>(json: &'a serde_json::Value, id: &str) -> &'a serde_json::Value {
    json["checklist"]
        .as_array()
        .expect("a checklist")
        .iter()
        .find(|i| i["id"] == id)
        .unwrap_or_else(|| panic!("no item `{id}` in {}", json["checklist"]))
}

/// `(every, count, missing)` of each `every` entry of item `id`.
fn every(json: &serde_json::Value, id: &str) -> Vec<(String, u64, Vec<String>)> {
    item(json, id)["every"]
        .as_array()
        .expect("an `every` array")
        .iter()
        .map(|e| {
            (
                e["every"].as_str().unwrap().to_owned(),
                e["count"].as_u64().unwrap(),
                e["missing"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|m| m.as_str().unwrap().to_owned())
                    .collect(),
            )
        })
        .collect()
}

fn codes(json: &serde_json::Value) -> Vec<String> {
    let mut c: Vec<String> = findings(json).into_iter().map(|(c, _)| c).collect();
    c.sort();
    c
}

/// The message of finding `code` about `subject`.
fn message(json: &serde_json::Value, code: &str, subject: &str) -> String {
    json["findings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["code"] == code && f["subject"] == subject)
        .and_then(|f| f["message"].as_str())
        .unwrap_or_else(|| panic!("no {code} {subject}: {:?}", findings(json)))
        .to_owned()
}

/// The release of `p` with the payload file `rel` deleted and the bag's manifests recomputed.
fn without(bytes: &[u8], rel: &str) -> Vec<u8> {
    let mut f = files_of(bytes);
    let suffix = format!("/data/{rel}");
    let before = f.len();
    f.retain(|e| !e.0.ends_with(&suffix));
    assert_eq!(f.len(), before - 1, "no `{rel}` in the release");
    rebag(&mut f);
    tar_of(&f)
}

#[test]
fn every_family_passes_with_what_it_counted() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, EPOCH, None);
    let (out, json) = verify(&bytes, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    // Two of the three splits are used by a stage; two runs are confirmatory.
    assert_eq!(
        every(&json, "splits"),
        vec![("splits".to_owned(), 2, vec![])]
    );
    assert_eq!(
        every(&json, "runs"),
        vec![("confirmatory-runs".to_owned(), 2, vec![])]
    );
    assert_eq!(
        every(&json, "artifacts"),
        vec![("artifacts".to_owned(), 1, vec![])]
    );
    assert_eq!(
        every(&json, "tables"),
        vec![("tables".to_owned(), 1, vec![])]
    );
    assert_eq!(
        every(&json, "texts"),
        vec![
            ("preregistrations".to_owned(), 1, vec![]),
            ("frozen".to_owned(), 2, vec![])
        ]
    );
    // Three files match the globs (`out/train1.txt` matches both, counted once).
    let outputs = item(&json, "outputs");
    assert_eq!(outputs["count"], 3);
    assert_eq!(outputs["min"], 2);
    assert_eq!(outputs["max"], 3);
    assert_eq!(outputs["satisfied"], true);
    assert!(outputs.get("every").is_none(), "{outputs}");
    // An item without `every` or bounds has exactly today's fields.
    let splits = item(&json, "splits");
    assert!(splits.get("count").is_none(), "{splits}");
    assert_eq!(splits["missing"], serde_json::json!([]));
    assert!(
        out.stderr
            .contains("  ok    splits: Every split used is released. (splits: 2 of 2)\n"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr
            .contains("(preregistrations: 1 of 1; frozen: 2 of 2)\n")
            && out.stderr.contains("(3 counted, min 2, max 3)\n"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_split_list_removed_from_the_release_fails_the_splits_item_naming_it() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, EPOCH, None);
    let forged = without(&bytes, ".dossier/splits/dev.txt");
    let (out, json) = verify(&forged, &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert_eq!(
        every(&json, "splits"),
        vec![("splits".to_owned(), 2, vec!["split dev".to_owned()])]
    );
    assert_eq!(item(&json, "splits")["satisfied"], false);
    assert_eq!(
        item(&json, "splits")["missing"],
        serde_json::json!(["split dev"])
    );
    assert!(
        out.stderr
            .contains("  FAIL  splits: Every split used is released. (missing: split dev)\n"),
        "{}",
        out.stderr
    );
    assert_eq!(
        message(
            &json,
            "checklist-unsatisfied",
            "data/archive/checklist.yaml#splits"
        ),
        "item `splits` is not satisfied: missing split dev"
    );
    // What verify says in total: the split checks find the list missing too, and nothing
    // else (the runs' keys are recomputed from the split, not from its archived list).
    assert_eq!(
        codes(&json),
        vec!["checklist-unsatisfied", "missing-file"],
        "{:?}",
        findings(&json)
    );
    assert!(has(&json, "missing-file", "data/.dossier/splits/dev.txt"));
    // The unused split's list is not something `every: [splits]` expects.
    let forged = without(&bytes, ".dossier/splits/spare.txt");
    let (_, json) = verify(&forged, &[]);
    assert_eq!(item(&json, "splits")["satisfied"], true);
    assert_eq!(codes(&json), vec!["missing-file"], "{:?}", findings(&json));
}

#[test]
fn a_confirmatory_run_without_its_output_or_records_is_named() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, EPOCH, None);
    let (out, json) = verify(&without(&bytes, "out/train2.txt"), &[]);
    assert_eq!(out.code, 1);
    assert_eq!(
        every(&json, "runs"),
        vec![(
            "confirmatory-runs".to_owned(),
            2,
            vec!["run train@seed=2 (output o)".to_owned()]
        )]
    );
    assert!(
        has(&json, "missing-artifact", "data/out/train2.txt"),
        "{:?}",
        findings(&json)
    );
    // The records of the other run.
    let (_, json) = verify(&without(&bytes, "records/train@seed=1.jsonl"), &[]);
    assert_eq!(
        every(&json, "runs")[0].2,
        vec!["run train@seed=1 (records)".to_owned()]
    );
    // An exploratory run is not expected: its output missing fails only the findings of
    // its own and the count.
    let (_, json) = verify(&without(&bytes, "out/explore.txt"), &[]);
    assert_eq!(every(&json, "runs")[0].2, Vec::<String>::new());
    assert_eq!(item(&json, "outputs")["count"], 2);
    assert_eq!(item(&json, "outputs")["satisfied"], true);
}

#[test]
fn a_recorded_artifact_a_table_sidecar_and_a_frozen_text_missing_are_named() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, EPOCH, None);
    let (out, json) = verify(&without(&bytes, "data/trials.csv"), &[]);
    assert_eq!(
        every(&json, "artifacts"),
        vec![(
            "artifacts".to_owned(),
            1,
            vec!["artifact trials".to_owned()]
        )]
    );
    assert!(
        out.stderr.contains("(missing: artifact trials)\n"),
        "{}",
        out.stderr
    );
    let (_, json) = verify(&without(&bytes, "tables/main.tex.json"), &[]);
    assert_eq!(
        every(&json, "tables"),
        vec![(
            "tables".to_owned(),
            1,
            vec!["table main (tables/main.tex.json)".to_owned()]
        )]
    );
    // A frozen text removed: the archived project no longer validates (its preregistration
    // names the text), so `preregistrations` cannot count, and `frozen` names the file.
    let (out, json) = verify(&without(&bytes, "prereg/plan.md"), &[]);
    assert_eq!(
        every(&json, "texts"),
        vec![
            (
                "preregistrations".to_owned(),
                0,
                vec!["(nothing countable: the archived project does not validate)".to_owned()]
            ),
            (
                "frozen".to_owned(),
                2,
                vec!["frozen prereg/plan.md".to_owned()]
            )
        ]
    );
    assert_eq!(
        message(
            &json,
            "checklist-unsatisfied",
            "data/archive/checklist.yaml#texts"
        ),
        "item `texts` is not satisfied: missing (nothing countable: the archived project does not validate), frozen prereg/plan.md"
    );
    assert!(
        out.stderr.contains("frozen prereg/plan.md)\n"),
        "{}",
        out.stderr
    );
    assert!(
        has(&json, "frozen-missing", "data/prereg/plan.md"),
        "{:?}",
        findings(&json)
    );
}

#[test]
fn a_declared_preregistration_never_frozen_fails_the_item() {
    let manifest = MANIFEST.replace(
        "preregistrations:\n",
        "preregistrations:\n  later:\n    title: Later\n    text: prereg/later.md\n",
    );
    let p = campaign_with(&manifest, CHECKLIST);
    // `pack` refuses what verify would find.
    let o = dossier(p.path(), EPOCH, &["pack"]);
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(
        o.stderr.contains(
            "error[checklist-unsatisfied] `data/archive/checklist.yaml#texts`: item `texts` is not satisfied: missing prereg later (not frozen)"
        ),
        "{}",
        o.stderr
    );
    ok(&p, &["pack", "--allow-findings"]);
    let bytes = std::fs::read(p.join("t-1.tar")).unwrap();
    let (_, json) = verify(&bytes, &[]);
    assert_eq!(
        every(&json, "texts")[0],
        (
            "preregistrations".to_owned(),
            2,
            vec!["prereg later (not frozen)".to_owned()]
        )
    );
    assert_eq!(
        codes(&json),
        vec!["checklist-unsatisfied"],
        "{:?}",
        findings(&json)
    );
}

#[test]
fn min_and_max_pass_and_fail_with_the_count_reported() {
    let checklist = r#"items:
  - id: exact
    text: Exactly the two training outputs.
    require: ["out/train*.txt"]
    min: 2
    max: 2
  - id: too-few
    text: At least five outputs.
    require: ["out/*.txt"]
    min: 5
  - id: too-many
    text: At most one output, and the preregistration.
    require: ["out/*.txt", preregistrations]
    max: 1
"#;
    let p = campaign_with(MANIFEST, checklist);
    let o = dossier(p.path(), EPOCH, &["pack"]);
    assert_eq!(o.code, 1, "{}", o.stderr);
    ok(&p, &["pack", "--allow-findings"]);
    let bytes = std::fs::read(p.join("t-1.tar")).unwrap();
    let (out, json) = verify(&bytes, &[]);
    assert_eq!(out.code, 1);
    let exact = item(&json, "exact");
    assert_eq!(
        (&exact["count"], &exact["satisfied"]),
        (&serde_json::json!(2), &serde_json::json!(true))
    );
    let few = item(&json, "too-few");
    assert_eq!(few["count"], 3);
    assert_eq!(few["min"], 5);
    assert!(few.get("max").is_none());
    assert_eq!(few["satisfied"], false);
    assert_eq!(few["missing"], serde_json::json!([]));
    // Three files and one freeze entry.
    let many = item(&json, "too-many");
    assert_eq!(many["count"], 4);
    assert_eq!(many["satisfied"], false);
    assert!(
        out.stderr
            .contains("  FAIL  too-few: At least five outputs. (3 counted, fewer than min 5)\n"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains("(4 counted, more than max 1)\n"),
        "{}",
        out.stderr
    );
    assert_eq!(
        message(
            &json,
            "checklist-unsatisfied",
            "data/archive/checklist.yaml#too-few"
        ),
        "item `too-few` is not satisfied: 3 counted, fewer than min 5"
    );
    assert_eq!(
        codes(&json),
        vec!["checklist-unsatisfied", "checklist-unsatisfied"]
    );
}

#[test]
fn a_malformed_checklist_is_refused_naming_line_and_column() {
    let cases = [
        (
            "items:\n  - id: a\n    text: t\n    every: [splits, tabels]\n",
            "archive/checklist.yaml:4:21: item `a`: unknown `every:` value `tabels`; expected one of `splits`, `confirmatory-runs`, `artifacts`, `tables`, `frozen`, `preregistrations`",
        ),
        (
            "items:\n  - id: a\n    text: t\n    require: [\"out/*.txt\"]\n    min: 4\n    max: 2\n",
            "archive/checklist.yaml:5:10: item `a`: `min: 4` is more than `max: 2`: no count satisfies both",
        ),
        (
            "items:\n  - id: a\n    text: t\n  - id: a\n    text: u\n",
            "archive/checklist.yaml:4:9: item `a` is listed twice",
        ),
    ];
    for (text, want) in cases {
        let p = campaign_with(MANIFEST, text);
        let o = dossier(p.path(), EPOCH, &["pack"]);
        assert_eq!(o.code, 1, "{}", o.stderr);
        assert!(o.stderr.contains(want), "want {want}\n{}", o.stderr);
    }
    // A release whose checklist was replaced (the bag recomputed): `bad-checklist`, placed.
    let p = campaign();
    let (bytes, _, _) = pack(&p, EPOCH, None);
    let mut f = files_of(&bytes);
    edit(&mut f, "data/archive/checklist.yaml", |b| {
        *b = b"items:\n  - id: a\n    text: t\n    every: [split]\n".to_vec();
    });
    rebag(&mut f);
    let (_, json) = verify(&tar_of(&f), &[]);
    let m = message(&json, "bad-checklist", "data/archive/checklist.yaml");
    assert!(
        m.starts_with("archive/checklist.yaml:4:13: item `a`: unknown `every:` value `split`"),
        "{m}"
    );
}

#[test]
fn the_report_page_shows_what_every_counted_and_the_bound() {
    let p = campaign();
    let page = p.join("r.html");
    let out = dossier(
        p.path(),
        EPOCH,
        &["report", "--out", page.to_str().unwrap()],
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        html.contains("<div data-every=\"splits\">every <code>splits</code>: all 2</div>"),
        "{html}"
    );
    assert!(
        html.contains("<div data-count=\"3\">count 3, min 2, max 3</div>"),
        "{html}"
    );
    // A release missing a split list and two outputs: `verify --report` names them.
    let (bytes, _, _) = pack(&p, EPOCH, None);
    let forged = without(
        &without(
            &without(&bytes, ".dossier/splits/dev.txt"),
            "out/explore.txt",
        ),
        "out/train2.txt",
    );
    let dir = tempfile::tempdir().unwrap();
    let tar = dir.path().join("f.tar");
    std::fs::write(&tar, forged).unwrap();
    let page = dir.path().join("f.html");
    let out = dossier(
        dir.path(),
        "0",
        &[
            "verify",
            tar.to_str().unwrap(),
            "--report",
            page.to_str().unwrap(),
        ],
    );
    assert_eq!(out.code, 1, "{}", out.stderr);
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        html.contains("<div data-every=\"splits\">every <code>splits</code>: 2 expected, <span class=\"fail\">missing</span> <code>split dev</code></div>"),
        "{html}"
    );
    assert!(
        html.contains(
            "<div data-count=\"1\">count <span class=\"fail\">1</span>, min 2, max 3</div>"
        ),
        "{html}"
    );
}
