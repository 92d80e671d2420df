//! Table stages as `dossier run` computes them: what makes a table stale (every audit its
//! template reads, the predictions it shows), what `--strict` and R4 refusals do to it, and
//! what its placeholder report says.

use crate::harness::{Project, lock, ok, text};

/// Two exploratory runs, each summarized by an audit, and one table per audit. `dossier.yaml`
/// lists nothing else; the templates are given by each test.
const TWO: &str = r#"invalidations:
  bad-a:
    date: "2026-12-02"
    reason: a broken GPU
    runs: [a]
runs:
  a:
    cmd: printf '1\n2\n' > {{ outs.o }}
    outs: {o: out/a.txt}
    status: exploratory
  b:
    cmd: printf '3\n5\n' > {{ outs.o }}
    outs: {o: out/b.txt}
    status: exploratory
audits:
  sum-a:
    kind: summary
    values: out("a", "o")
  sum-b:
    kind: summary
    values: out("b", "o")
tables:
  ta:
    template: templates/t.tex.j2
    out: tables/a.tex
    context: {audit: sum-a}
  tb:
    template: templates/t.tex.j2
    out: tables/b.tex
    context: {audit: sum-b}
"#;

const MEAN: &str = "mean {{ audits[context.audit].mean | num(1) }}\n";

fn two() -> Project {
    Project::with_manifest(TWO).file("templates/t.tex.j2", MEAN)
}

#[test]
fn an_up_to_date_table_with_placeholders_fails_run_strict() {
    let p = two().file(
        "templates/t.tex.j2",
        "mean {{ audits[context.audit].mean | num(1) }} {{ audits[context.audit].nope }}\n",
    );
    let first = ok(&p, &["run"]);
    assert!(
        first
            .stderr
            .contains("warning: table `ta` has 1 placeholder"),
        "{}",
        first.stderr
    );
    // Everything is up to date now, and both tables still show a placeholder.
    let strict = p.run(&["run", "--strict"]);
    assert_eq!(strict.code, 1, "{}", strict.stderr);
    for t in ["ta", "tb"] {
        assert!(
            strict.stderr.contains(&format!(
                "error: table `{t}` has 1 placeholder (`??`: a value that does not exist), and `--strict` refuses any"
            )),
            "{}",
            strict.stderr
        );
    }
    assert!(
        strict
            .stderr
            .contains("0 ran, 6 up to date, 2 with placeholders (`--strict`)"),
        "{}",
        strict.stderr
    );
    // Without --strict the same state is a warning.
    ok(&p, &["run"]);
}

#[test]
fn a_refused_cell_renders_refused_and_fails_only_its_table() {
    let p = two();
    ok(&p, &["run"]);
    assert_eq!(text(&p, "tables/a.tex"), "mean 1.5$^\\dagger$\n");
    let key_before = lock(&p)["stages"]["ta"]["key"].clone();
    ok(&p, &["freeze", "bad-a", "--yes"]);
    // `b` changes too, so there is other work to do.
    std::fs::write(
        p.join("manifests/main.yaml"),
        TWO.replace("printf '3\\n5\\n'", "printf '3\\n6\\n'"),
    )
    .unwrap();
    // The invalidated audit is recomputed, its table renders the refusal and fails (exit 3);
    // everything else runs, without `--keep-going` too.
    let out = p.run(&["run"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert_eq!(
        text(&p, "tables/b.tex"),
        "mean 4.5$^\\dagger$\n",
        "{}",
        out.stderr
    );
    std::fs::write(p.join("manifests/main.yaml"), TWO).unwrap();
    assert!(
        out.stderr.contains(
            "error: `ta` failed: table `ta` refuses `sum-a` (invalidated): weaker than its `require` (exploratory) and not in its `allow`, so those cells show `refused` (R4); an exhibit of invalidated results lists `allow: [invalidated]`"
        ),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("done sum-a"), "{}", out.stderr);
    // The number is gone from disk: the refused render replaced it.
    assert_eq!(
        text(&p, "tables/a.tex"),
        "mean \\textcolor{red}{\\textbf{refused}}\n"
    );
    let sidecar: serde_json::Value = serde_json::from_str(&text(&p, "tables/a.tex.json")).unwrap();
    assert_eq!(sidecar["refused"], serde_json::json!(["sum-a"]));
    // The lock did not take the refused render as good, and `status` says it is stale.
    assert_eq!(lock(&p)["stages"]["ta"]["key"], key_before);
    let status = ok(&p, &["status", "--explain"]).stderr;
    assert!(status.contains("ta"), "{status}");
    let again = p.run(&["run"]);
    assert_eq!(again.code, 3, "{}", again.stderr);
    // The other table and its inputs were never in question.
    assert_eq!(text(&p, "tables/b.tex"), "mean 4.0$^\\dagger$\n");
    // An exhibit that allows invalidated cells renders the number, marked.
    std::fs::write(
        p.join("manifests/main.yaml"),
        TWO.replace(
            "    context: {audit: sum-a}\n",
            "    context: {audit: sum-a}\n    allow: [invalidated]\n",
        ),
    )
    .unwrap();
    ok(&p, &["run"]);
    assert_eq!(text(&p, "tables/a.tex"), "mean 1.5$^{\\S}$\n");
}

#[test]
fn the_placeholder_report_names_the_audit_and_the_missing_field() {
    let p = two().file(
        "templates/t.tex.j2",
        "mean {{ audits[context.audit].meen | num(1) }}\n\
         sd {{ audits[context.audit].sd | num(1) }} {{ audits[context.audit].by.x }}\n\
         {{ audits[context.audit].meen }} {{ context.nothing }}\n",
    );
    let out = ok(&p, &["run", "ta"]);
    let want = "warning: table `ta` has 4 placeholders (`??`: a value that does not exist): \
                audit `sum-a` has no field `meen` (lines 1, 3); audit `sum-a` has no field `by` \
                (line 2); a value the template does not define (line 3)";
    assert!(out.stderr.contains(want), "{}", out.stderr);
    let sidecar: serde_json::Value = serde_json::from_str(&text(&p, "tables/a.tex.json")).unwrap();
    let missing: Vec<_> = sidecar["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["missing"].clone())
        .collect();
    assert_eq!(
        missing,
        [
            serde_json::json!("meen"),
            serde_json::Value::Null,
            serde_json::json!("by"),
            serde_json::json!("meen"),
            serde_json::Value::Null
        ]
    );
    // An up-to-date table says the same, and so does `--strict`.
    let again = ok(&p, &["run", "ta"]);
    assert!(again.stderr.contains(want), "{}", again.stderr);
    let strict = p.run(&["run", "ta", "--strict"]);
    assert!(
        strict.stderr.contains(
            "error: table `ta` has 4 placeholders (`??`: a value that does not exist), and `--strict` refuses any: audit `sum-a` has no field `meen` (lines 1, 3)"
        ),
        "{}",
        strict.stderr
    );
}

#[test]
fn an_audit_a_project_template_names_literally_is_an_input_of_the_table() {
    // `ta`'s template names `sum-b` literally; its context names only `sum-a`.
    let p = two().file(
        "templates/t.tex.j2",
        "{{ audits[context.audit].mean | num(1) }} / {{ audits[\"sum-b\"].mean | num(1) }}\n",
    );
    let graph = ok(&p, &["graph"]).stdout;
    assert!(graph.contains("ta (table) <- sum-a, sum-b\n"), "{graph}");
    ok(&p, &["run", "ta"]);
    assert_eq!(
        text(&p, "tables/a.tex"),
        "1.5$^\\dagger$ / 4.0$^\\dagger$\n"
    );
    // A changed result of `sum-b` makes `ta` stale.
    std::fs::write(
        p.join("manifests/main.yaml"),
        TWO.replace("printf '3\\n5\\n'", "printf '3\\n7\\n'"),
    )
    .unwrap();
    let status = ok(&p, &["status", "--explain", "ta"]).stderr;
    assert!(status.contains("ta"), "{status}");
    ok(&p, &["run", "ta"]);
    assert_eq!(
        text(&p, "tables/a.tex"),
        "1.5$^\\dagger$ / 5.0$^\\dagger$\n"
    );
}

#[test]
fn a_template_audit_lookup_that_cannot_be_resolved_is_a_validation_error() {
    let p = two().file(
        "templates/t.tex.j2",
        "{% set n = \"sum\" %}\n{{ audits[n ~ \"-a\" ~ context.x].mean }} {{ audits[\"sum-c\"].mean }}\n",
    );
    let err = p.validate_err();
    assert!(
        err.contains(
            "error: the template of table `ta` looks up an audit that cannot be known before it renders: the audit id is a value computed in the template, not taken from `context`\n --> templates/t.tex.j2:2:11\n"
        ),
        "{err}"
    );
    assert!(
        err.contains(
            "error: the template of table `ta` reads audit `sum-c`, which is not declared\n --> templates/t.tex.j2:2:51\n"
        ),
        "{err}"
    );
    assert!(err.contains("= hint: did you mean `sum-a`?"), "{err}");
}

/// A preregistration whose prediction reads `sum-b`, and a table of the predictions.
const PREDICTIONS: &str = r#"preregistrations:
  plan:
    title: The plan
    text: plan.md
    predictions:
      p1:
        text: b is large
        rule: audits["sum-b"].mean > 4.5
amendments:
  drop-p1:
    amends: plan
    date: "2026-12-03"
    reason: the threshold was wrong
    affects: []
    predictions:
      p1: {status: not_applicable, reason: the threshold was wrong}
tables:
  preds:
    template: predictions
    out: tables/preds.tex
"#;

fn predictions() -> Project {
    two()
        .file("manifests/preds.yaml", PREDICTIONS)
        .file("plan.md", "plan\n")
}

#[test]
fn a_table_of_predictions_follows_their_outcomes() {
    let p = predictions();
    ok(&p, &["freeze", "plan", "--yes"]);
    // The table reads the audit the rule reads, so it renders after it.
    let graph = ok(&p, &["graph"]).stdout;
    assert!(graph.contains("preds (table) <- sum-b\n"), "{graph}");
    ok(&p, &["run"]);
    assert!(text(&p, "tables/preds.tex").contains("Refuted"));
    // The audit's result changes and the outcome flips: the table follows.
    std::fs::write(
        p.join("manifests/main.yaml"),
        TWO.replace("printf '3\\n5\\n'", "printf '3\\n7\\n'"),
    )
    .unwrap();
    ok(&p, &["run"]);
    let pred = ok(&p, &["show", "prediction", "p1"]).stdout;
    assert!(pred.contains("confirmed"), "{pred}");
    assert!(
        text(&p, "tables/preds.tex").contains("Confirmed"),
        "{}",
        text(&p, "tables/preds.tex")
    );
    // An amendment makes it not applicable: nothing the table reads from disk changed, yet
    // it is stale, and `status --explain` says why.
    ok(&p, &["freeze", "drop-p1", "--yes"]);
    let status = ok(&p, &["status", "--explain"]).stdout;
    assert!(
        status.contains("stale preds\n  - prediction `p1` is now not applicable (was confirmed)\n"),
        "{status}"
    );
    ok(&p, &["run"]);
    let tex = text(&p, "tables/preds.tex");
    assert!(tex.contains("Not applicable"), "{tex}");
    let again = ok(&p, &["status", "--explain"]);
    assert!(again.stderr.contains("0 of"), "{}", again.stderr);
}

#[test]
fn a_table_key_changes_with_the_markers_it_writes() {
    let p = two();
    ok(&p, &["run"]);
    std::fs::write(
        p.join("dossier.yaml"),
        format!(
            "{}markers: {{exploratory: \"$^{{e}}$\"}}\n",
            crate::harness::ROOT
        ),
    )
    .unwrap();
    let status = ok(&p, &["status", "--explain", "ta"]).stdout;
    assert!(
        status.contains("stale ta\n  - the `markers` of `dossier.yaml` changed\n"),
        "{status}"
    );
    ok(&p, &["run"]);
    assert_eq!(text(&p, "tables/a.tex"), "mean 1.5$^{e}$\n");
}

#[test]
fn a_rule_or_template_field_its_audit_kind_does_not_write_is_a_validation_error() {
    let p = predictions()
        .file(
            "manifests/preds.yaml",
            &PREDICTIONS.replace(
                "rule: audits[\"sum-b\"].mean > 4.5",
                "rule: audits[\"sum-b\"].meen > 4.5",
            ),
        )
        .file(
            "templates/t.tex.j2",
            "{{ audits[context.audit].mean }} {{ audits[\"sum-b\"].sd }} {{ audits[\"sum-b\"].median2 }} {{ audits[\"sum-b\"].params.values }}\n",
        );
    let err = p.validate_err();
    assert!(
        err.contains(
            "error: rule of prediction `p1` reads `meen` of audit `sum-b`, which a `summary` result does not have\n --> manifests/preds.yaml:8:31\n"
        ),
        "{err}"
    );
    assert!(err.contains("= hint: did you mean `mean`?"), "{err}");
    assert!(
        err.contains(
            "error: the template of table `ta` reads `median2` of audit `sum-b`, which a `summary` result does not have\n --> templates/t.tex.j2:1:78\n"
        ),
        "{err}"
    );
    assert!(err.contains("= hint: did you mean `median`?"), "{err}");
    assert!(
        err.ends_with("error: validation found 2 problems\n"),
        "{err}"
    );
    // Nothing with the typo can be frozen.
    let freeze = p.run(&["freeze", "plan", "--yes"]);
    assert_eq!(freeze.code, 1, "{}", freeze.stderr);
    assert!(!p.join("dossier.ledger").exists());
}

#[test]
fn a_template_that_loops_for_ever_or_writes_without_end_fails_its_table_only() {
    for (template, why) in [
        (
            "{% for i in range(100000) %}{% for j in range(100000) %}{% endfor %}{% endfor %}\n",
            "steps: a loop that never ends?",
        ),
        (
            "{% for i in range(100000) %}{% for j in range(1000) %}a long line of text{% endfor %}{% endfor %}\n",
            "MiB: a loop that never ends?",
        ),
    ] {
        let p = two().file("templates/t.tex.j2", template);
        let out = p.run(&["run", "--keep-going"]);
        assert_eq!(out.code, 3, "{}", out.stderr);
        assert!(
            out.stderr.contains("templates/t.tex.j2") && out.stderr.contains(why),
            "{}",
            out.stderr
        );
        // The audits ran all the same.
        assert!(p.join("results/audits/sum-a.json").is_file());
    }
}

#[test]
fn a_prediction_shown_in_a_table_carries_the_status_of_what_its_rule_read() {
    let manifest = format!(
        "{TWO}  preds:\n    template: predictions\n    out: tables/preds.tex\npreregistrations:\n  plan:\n    title: The plan\n    text: plan.md\n    predictions:\n      p1:\n        text: the mean of a passes one\n        rule: audits[\"sum-a\"].mean > 1\n"
    );
    let p = Project::with_manifest(&manifest)
        .file("templates/t.tex.j2", MEAN)
        .file("plan.md", "plan\n");
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["run"]);
    // `a` is exploratory: the outcome carries its marker.
    let tex = text(&p, "tables/preds.tex");
    assert!(tex.contains("{\\bfseries Confirmed}$^\\dagger$"), "{tex}");
    let shown = ok(&p, &["show", "prediction", "p1"]).stdout;
    assert!(shown.contains("  status: exploratory"), "{shown}");
    // Invalidated, it is refused like a cell, and that table fails.
    ok(&p, &["freeze", "bad-a", "--yes"]);
    let out = p.run(&["run"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("table `preds` refuses prediction `p1` (invalidated)"),
        "{}",
        out.stderr
    );
    // A table that shows no prediction is not refused for one: `tb` reads `sum-b` only, and
    // renders (`ta` is refused for the invalidated `sum-a` it shows, not for `p1`).
    assert!(!out.stderr.contains("table `tb`"), "{}", out.stderr);
    assert!(
        !out.stderr
            .contains("table `ta` refuses `sum-a` (invalidated), prediction"),
        "{}",
        out.stderr
    );
    assert!(
        text(&p, "tables/b.tex").contains("mean 4.0"),
        "{}",
        out.stderr
    );
    assert!(
        text(&p, "tables/preds.tex").contains("\\textcolor{red}{\\textbf{refused}}"),
        "{}",
        text(&p, "tables/preds.tex")
    );
}

/// A `grid` table's context is checked by `validate`, before anything runs: each mistake is
/// named by its place in the context, with a did-you-mean where there is one.
#[test]
fn a_grid_context_is_checked_before_anything_runs() {
    let grid = r#"  g:
    template: grid
    out: tables/g.tex
    context:
      columns:
        - {key: m, header: mean, field: maen, best: maximum, align: q}
        - {key: n, hedaer: n, format: "nmu(1)"}
      rows:
        - {label: a, cells: {m: sum-a, n: {range: [sum-a, sum-c], order: up}, o: sum-b}}
        - {label: b, cells: {m: {audit: sum-b, before: "x", field: mean}, n: {values: [sum-a], text: y}}}
"#;
    let p = Project::with_manifest(&format!("{TWO}{grid}")).file("templates/t.tex.j2", MEAN);
    let out = p.run(&["validate"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    for want in [
        "the context of table `g`: `columns[0].best` is \"maximum\", not `max` or `min`",
        "`columns[0].align` is \"q\", not `l`, `c`, `r` or `p{…}`",
        "`columns[1]` has the key `hedaer`, which a grid does not read there",
        "did you mean `header`?",
        "`columns[1].format` unknown format `nmu`",
        "`rows[0].cells.m` reads `maen` of `sum-a`, which a `summary` result does not have: did you mean `mean`?",
        "`rows[0].cells.n.order` is \"up\", not `ascending` or `descending`",
        "`rows[0].cells.n.range[1]` names audit `sum-c`, which is not declared",
        "`rows[0].cells.o` names the column `o`, which `columns` does not declare",
        "`rows[1].cells.n` has more than one of `audit`, `values`, `range`, `text`/`tex`",
    ] {
        assert!(out.stderr.contains(want), "{want}\n{}", out.stderr);
    }
    // The cell that gives its own `field` is not blamed for the column's.
    assert!(!out.stderr.contains("`rows[1].cells.m`"), "{}", out.stderr);
    assert!(
        out.stderr.contains("validation found 10 problems"),
        "{}",
        out.stderr
    );
}
