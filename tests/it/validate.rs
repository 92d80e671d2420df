//! `dossier validate`: one test per kind of problem, each with its exact message (snapshots in
//! `snapshots/`), and the collect-everything behaviour.

use std::time::{Duration, Instant};

use crate::harness::{Project, ROOT};

const PREREG: &str = "preregistrations:\n  p1:\n    title: T\n    text: prereg.md\n";

fn with_prereg(yaml: &str) -> Project {
    Project::with_manifest(&format!("{PREREG}{yaml}")).file("prereg.md", "the plan\n")
}

#[test]
fn yaml_syntax_error() {
    let p =
        Project::with_manifest("runs:\n  a:\n    cmd: \"unterminated\n    status: exploratory\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn unquoted_template_in_flow_mapping() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    matrix: {seed: [1]}\n    cmd: echo\n    outs: {model: runs/{{ seed }}/m.json}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn unknown_top_level_key() {
    let p = Project::with_manifest("rums:\n  a:\n    cmd: echo\n    status: exploratory\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn unknown_field_in_run() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo\n    status: exploratory\n    dpes: [a.txt]\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn unknown_status_value() {
    let p = Project::with_manifest("runs:\n  train:\n    cmd: echo\n    status: exploratroy\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn duplicate_id_across_two_files() {
    let p = Project::with_manifest("runs:\n  train:\n    cmd: echo a\n    status: exploratory\n")
        .file("manifests/other.yaml", "splits:\n  all:\n    range: [0, 10]\nruns:\n  train:\n    cmd: echo b\n    status: exploratory\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn duplicate_key_in_one_file() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo a\n    status: exploratory\n  train:\n    cmd: echo b\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn invalid_id_characters() {
    let p =
        Project::with_manifest("runs:\n  Train_Model:\n    cmd: echo\n    status: exploratory\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn selector_that_matches_nothing() {
    let p = Project::with_manifest(
        "runs:\n  retrain:\n    matrix: {seed: [1, 2]}\n    cmd: echo {{ seed }} > {{ outs.m }}\n    outs: {m: \"m{{ seed }}.txt\"}\n    status: exploratory\n  eval:\n    cmd: cat {{ out(\"retrain@seed=9\", \"m\") }}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn selector_with_unknown_key() {
    let p = Project::with_manifest(
        "runs:\n  retrain:\n    matrix: {seed: [1, 2]}\n    cmd: echo {{ seed }} > {{ outs.m }}\n    outs: {m: \"m{{ seed }}.txt\"}\n    status: exploratory\ninvalidations:\n  bad:\n    date: 2024-05-01\n    reason: wrong learning rate\n    runs: [\"retrain@sed=1\"]\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn undefined_template_variable() {
    let p = Project::with_manifest(
        "runs:\n  retrain:\n    matrix: {seed: [1, 2]}\n    cmd: train --seed {{ sed }}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn undefined_param() {
    let p = Project::with_manifest(
        "runs:\n  retrain:\n    cmd: train --lr {{ params.lrr }}\n    params: {lr: 0.01}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn empty_matrix_list() {
    let p = Project::with_manifest(
        "runs:\n  retrain:\n    matrix: {seed: []}\n    cmd: train --seed {{ seed }}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn matrix_float_value() {
    let p = Project::with_manifest(
        "runs:\n  sweep:\n    matrix: {lr: [1e-5, 2.5e-6]}\n    cmd: train --lr {{ lr }}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn split_referring_to_unknown_split() {
    let p = Project::with_manifest(
        "splits:\n  episodes:\n    range: [0, 130]\n  forget:\n    range: [0, 30]\n  retain:\n    minus: [episodes, forgt]\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn failed_size_assertion() {
    let p = Project::with_manifest("splits:\n  forget:\n    range: [0, 29]\n    size: 30\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn failed_disjoint_assertion() {
    let p = Project::with_manifest(
        "splits:\n  forget:\n    range: [0, 30]\n  retain:\n    range: [22, 130]\n    disjoint_from: [forget]\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn failed_subset_assertion() {
    let p = Project::with_manifest(
        "splits:\n  forget:\n    range: [0, 30]\n  audit:\n    ids: [1, 2, 31, 40]\n    subset_of: forget\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn sample_larger_than_source() {
    let p = Project::with_manifest(
        "splits:\n  forget:\n    range: [0, 30]\n  audit:\n    sample: {from: forget, n: 40, seed: 7}\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn missing_split_file() {
    let p = Project::with_manifest("splits:\n  holdout:\n    file: data/holdout.txt\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn malformed_split_file() {
    let p = Project::with_manifest("splits:\n  holdout:\n    file: data/holdout.txt\n")
        .file("data/holdout.txt", "1\n2\nthree\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn split_cycle() {
    let p = Project::with_manifest("splits:\n  a:\n    union: [b]\n  b:\n    union: [a]\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn confirmatory_run_without_prereg() {
    let p = Project::with_manifest("runs:\n  retrain:\n    cmd: train\n    status: confirmatory\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn unknown_prereg_id() {
    let p = with_prereg(
        "runs:\n  retrain:\n    cmd: train\n    status: confirmatory\n    prereg: p2\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn output_path_absolute() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: train > {{ outs.model }}\n    outs: {model: /tmp/model.json}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn output_path_escaping_the_root() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: train > {{ outs.model }}\n    outs: {model: runs/../../model.json}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn output_path_inside_dossier_dir() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: train > {{ outs.model }}\n    outs: {model: .dossier/model.json}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn two_stages_declaring_one_output() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    matrix: {seed: [1, 2]}\n    cmd: train > {{ outs.model }}\n    outs: {model: runs/model.json}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn dependency_cycle() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: cat {{ out(\"b\", \"x\") }} > {{ outs.x }}\n    outs: {x: a.txt}\n    status: exploratory\n  b:\n    cmd: cat {{ out(\"a\", \"x\") }} > {{ outs.x }}\n    outs: {x: b.txt}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn dependency_cycle_through_paths() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: cat b.txt > a.txt\n    deps: [b.txt]\n    outs: {x: a.txt}\n    status: exploratory\n  b:\n    cmd: cat c.txt > b.txt\n    deps: [c.txt]\n    outs: {x: b.txt}\n    status: exploratory\n  c:\n    cmd: cat a.txt > c.txt\n    deps: [a.txt]\n    outs: {x: c.txt}\n    status: exploratory\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn include_glob_matching_nothing() {
    let p = Project::empty()
        .file("dossier.yaml", "dossier: 1\nproject: t\nversion: \"1\"\ninclude:\n  - manifests/*.yaml\n  - manifest/*.yml\n")
        .file("manifests/a.yaml", "splits:\n  all:\n    range: [0, 3]\n");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn unsupported_format_version() {
    let p = Project::empty().file(
        "dossier.yaml",
        "dossier: 2\nproject: t\nversion: \"1\"\ninclude: [manifests/*.yaml]\nfuture_key: 1\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn missing_root_file() {
    let p = Project::empty();
    let err = p.validate_err();
    assert!(err.starts_with("error: no `dossier.yaml` in `"), "{err}");
    assert!(err.contains("hint: run `dossier init`"), "{err}");
}

#[test]
fn unknown_audit_kind_and_field() {
    let p = Project::with_manifest(
        "splits:\n  forget:\n    range: [0, 3]\n  holdout:\n    range: [3, 6]\naudits:\n  a1:\n    kind: mai\n  a2:\n    kind: auc\n    scores: s.json\n    members: forget\n    nonmembers: holdout\n    lower_is_memeber: true\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn audit_with_unknown_split_and_missing_field() {
    let p = Project::with_manifest(
        "splits:\n  forget:\n    range: [0, 3]\naudits:\n  a1:\n    kind: auc\n    scores: s.json\n    members: forget\n    nonmembers: holdot\n  a2:\n    kind: auc\n    scores: s.json\n    members: forget\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

/// A field that is wrong in itself is reported once, not once per matrix expansion.
#[test]
fn audit_field_error_reported_once_per_declaration() {
    let p = Project::with_manifest(
        "splits:\n  f:\n    range: [0, 3]\n  h:\n    range: [3, 6]\naudits:\n  m:\n    kind: mia\n    matrix: {k: [1, 2, 3]}\n    model: \"m{{ k }}.csv\"\n    null_models: [n1.csv, n2.csv]\n    members: f\n    nonmembers: h\n    frames: many\n",
    );
    insta::assert_snapshot!(p.validate_err());
}

/// A YAML alias bomb ("billion laughs", 10^9 leaves when expanded) must be refused quickly and
/// without expanding it.
#[test]
fn yaml_alias_bomb() {
    let mut bomb = String::from(
        "tables:\n  t:\n    template: x.tex.j2\n    out: t.tex\n    context:\n      a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]\n",
    );
    for i in 1..10 {
        let p = i - 1;
        bomb.push_str(&format!(
            "      a{i}: &a{i} [*a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}]\n"
        ));
    }
    let p = Project::with_manifest(&bomb);
    let start = Instant::now();
    let err = p.validate_err();
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "took {:?}",
        start.elapsed()
    );
    insta::assert_snapshot!(err);
}

/// Every problem is reported, not just the first: four independent mistakes in two files.
#[test]
fn collects_every_problem() {
    let p = Project::with_manifest(
        "splits:\n  forget:\n    range: [0, 29]\n    size: 30\nruns:\n  a:\n    cmd: echo {{ sed }}\n    status: exploratory\n  b:\n    cmd: echo\n    status: confirmatory\n",
    )
    .file("manifests/second.yaml", "runs:\n  c:\n    cmd: echo\n    status: exploratory\n    blind_to: nope\n");
    let err = p.validate_err();
    assert_eq!(
        err.matches("\nerror: ").count() + usize::from(err.starts_with("error: ")),
        5,
        "{err}"
    );
    assert!(
        err.ends_with("error: validation found 4 problems\n"),
        "{err}"
    );
}

#[test]
fn valid_project_prints_a_summary() {
    let p = with_prereg(
        "splits:\n  all:\n    range: [0, 10]\nruns:\n  train:\n    matrix: {seed: [1, 2, 3]}\n    cmd: echo {{ seed }} > {{ outs.m }}\n    outs: {m: \"m{{ seed }}.txt\"}\n    status: confirmatory\n    prereg: p1\n",
    );
    assert_eq!(
        p.validate_ok(),
        "ok: 3 stages (3 runs, 0 audits, 0 tables), 1 splits, 1 preregistrations\n"
    );
}

#[test]
fn root_is_found_from_a_subdirectory() {
    let p = Project::with_manifest("splits:\n  all:\n    range: [0, 10]\n");
    std::fs::create_dir_all(p.join("sub/dir")).unwrap();
    let out = crate::harness::run_in(&p.join("sub/dir"), &["validate"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
}

#[test]
fn empty_sections_are_allowed() {
    let p = Project::with_manifest("splits:\nruns:\n");
    p.validate_ok();
    let _ = ROOT;
}

/// A run's `params:` dedented to the indentation of the run ids: YAML reads a run named
/// `params`, which takes `status` with it. The message says so, at the dedented key, instead
/// of only "missing field `status`" (with a quoting hint for the templated line above).
#[test]
fn dedented_field_is_explained_as_the_entry_it_became() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo hi > {{ outs.o }}\n    outs: {o: out.txt}\n  params:\n    lr: 0.1\n    status: exploratory\n",
    );
    assert_eq!(
        p.validate_err(),
        "error: `params` is at the indentation of `runs` entries, so it is read as a run named `params`; `status` after it belongs to that run, not to `train`
 --> manifests/main.yaml:5:3
  |
5 |   params:
  |   ^^^^^^
  = note: as read: missing field `status` in run `train`
  = hint: indent `params:` and the lines under it by 2 more spaces, under `train`

error: validation found 1 problem
"
    );
    // Two dedented fields; and one with a flow value, whose own field is the parser's error.
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo\n  params:\n    lr: 1\n  status: exploratory\n",
    );
    let err = p.validate_err();
    assert!(
        err.starts_with("error: `params` and `status` are at the indentation of `runs` entries, so they are read as runs of those names\n --> manifests/main.yaml:4:3\n"),
        "{err}"
    );
    assert!(
        err.contains("  = hint: indent `params` and `status` and the lines under them by 2 more spaces, under `train`\n"),
        "{err}"
    );
    let p =
        Project::with_manifest("audits:\n  mia:\n      kind: mia\n  model: out(\"a\", \"m\")\n");
    assert_eq!(
        p.validate_err(),
        "error: `model` is at the indentation of `audits` entries, so it is read as an audit named `model`
 --> manifests/main.yaml:4:3
  |
4 |   model: out(\"a\", \"m\")
  |   ^^^^^
  = note: as read: expected mapping start in audit `model`
  = hint: indent `model:` by 4 more spaces, under `mia`

error: validation found 1 problem
"
    );
    // Fields with no id above them.
    let p = Project::with_manifest("runs:\n  cmd: echo hi\n  status: exploratory\n");
    let err = p.validate_err();
    assert!(
        err.contains("  = hint: each entry of `runs` is an id with its fields under it: add a line `ID:` above `cmd` and `status` and indent them under it\n"),
        "{err}"
    );
}

/// A key indented deeper than the `key: value` line above it continues that value; the
/// message names both keys and their indentation, at the over-indented key, and gives no
/// quoting hint although the line holds a template.
#[test]
fn over_indented_key_is_explained_as_part_of_the_value_above() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo hi\n      outs: {o: \"runs/{{ seed }}.txt\"}\n    status: exploratory\n",
    );
    assert_eq!(
        p.validate_err(),
        "error: `outs` is indented more than `cmd` on the line above (6 spaces, not 4), so it is read as part of the value of `cmd`, not as a key beside it
 --> manifests/main.yaml:4:7
  |
4 |       outs: {o: \"runs/{{ seed }}.txt\"}
  |       ^^^^
  = note: as read: invalid yaml: mapping values are not allowed in this context
  = hint: indent `outs:` as `cmd:` is (4 spaces)

error: validation found 1 problem
"
    );
    // After a flow value, and after a scalar the parser reads on into the next line.
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo\n    outs: {o: out.txt}\n      status: exploratory\n",
    );
    let err = p.validate_err();
    assert!(
        err.starts_with("error: `status` is indented more than `outs` on the line above (6 spaces, not 4), so it is read as part of the value of `outs`, not as a key beside it\n --> manifests/main.yaml:5:7\n"),
        "{err}"
    );
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo\n    status: exploratory\n      prereg: p\n",
    );
    let err = p.validate_err();
    assert!(
        err.starts_with("error: `prereg` is indented more than `status` on the line above (6 spaces, not 4), so it is read as part of the value of `status`, not as a key beside it\n --> manifests/main.yaml:5:7\n"),
        "{err}"
    );
    assert!(
        err.contains("  = note: as read: unknown value `exploratory prereg` in run `train`\n"),
        "{err}"
    );
}

/// A mapping's first key left at the indentation of its opener: the opener is empty and the
/// key is read as a field of the run. A misspelt field after an empty key stays a typo.
#[test]
fn key_not_indented_under_its_opener_is_explained() {
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo\n    status: exploratory\n    params:\n    lr: 1\n",
    );
    assert_eq!(
        p.validate_err(),
        "error: `lr` is at the indentation of `params` above it, so `params` is read as empty and `lr` as a field of run `train`
 --> manifests/main.yaml:6:5
  |
6 |     lr: 1
  |     ^^
  = note: as read: unknown field `lr` in run `train`
  = hint: indent `lr:` (and what else belongs to `params`) under `params:`

error: validation found 1 problem
"
    );
    let p = Project::with_manifest(
        "runs:\n  train:\n    cmd: echo\n    status: exploratory\n    params:\n    dpes: [a]\n",
    );
    let err = p.validate_err();
    assert!(
        err.starts_with("error: unknown field `dpes` in run `train`\n"),
        "{err}"
    );
    assert!(err.contains("did you mean `deps`?"), "{err}");
}

#[test]
fn a_matrix_that_would_expand_past_the_cap_is_refused_before_it_is_expanded() {
    let values: Vec<String> = (0..150).map(|i| i.to_string()).collect();
    let list = values.join(", ");
    let p = crate::harness::Project::with_manifest(&format!(
        "runs:\n  r:\n    matrix: {{a: [{list}], b: [{list}], c: [{list}]}}\n    cmd: echo {{{{ a }}}}\n    outs: {{o: \"o/{{{{ a }}}}-{{{{ b }}}}-{{{{ c }}}}\"}}\n    status: exploratory\n"
    ));
    let err = p.validate_err();
    assert!(
        err.contains("the matrix of run `r` expands to 3375000 stages, more than the 1000000"),
        "{err}"
    );
}
