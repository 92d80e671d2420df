//! Audits as DAG nodes: computed in-process by `dossier run`, their JSON results hashed,
//! recorded and cached like any output, carrying inputs, parameters and effective status; and
//! equal to what `dossier stats` prints for the same data.

use crate::harness::{Output, Project};

fn ok(p: &Project, args: &[&str]) -> Output {
    let out = p.run(args);
    assert_eq!(
        out.code,
        0,
        "`dossier {}` failed\nstdout:\n{}\nstderr:\n{}",
        args.join(" "),
        out.stdout,
        out.stderr
    );
    out
}

fn result(p: &Project, id: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(p.join(&format!("results/audits/{id}.json")))
        .unwrap_or_else(|e| panic!("result of {id}: {e}"));
    serde_json::from_str(&text).expect("a result is JSON")
}

/// Member scores 0.3 above the non-members' on the same pattern: a known AUC.
const CAMPAIGN: &str = r#"splits:
  members: {range: [0, 20]}
  holdout: {range: [20, 40]}
preregistrations:
  plan:
    title: T
    text: plan.md
invalidations:
  broken:
    date: "2026-12-01"
    reason: the scorer was broken
    runs: [score]
runs:
  score:
    cmd: cp scores.json {{ outs.s }}
    deps: [scores.json]
    outs: {s: out/scores.json}
    status: exploratory
  trials:
    cmd: cp trials.csv {{ outs.t }}
    deps: [trials.csv]
    outs: {t: out/trials.csv}
    status: exploratory
audits:
  auc:
    kind: auc
    scores: out("score", "s")
    members: members
    nonmembers: holdout
    bootstrap: {resamples: 500, seed: 7}
  success:
    kind: wilson
    outcomes: out("trials", "t")
    field: ok
    level: 0.95
  gap:
    kind: derive
    expr: audits["auc"].auc - 0.5
  modes:
    kind: tally
    source: out("trials", "t")
    by: mode
"#;

fn scores() -> String {
    let mut s = String::from("{\"scores\": {");
    for i in 0..40 {
        let x = f64::from(i % 7) / 7.0 + if i < 20 { 0.3 } else { 0.0 };
        s.push_str(&format!("{}\"{i}\": {x}", if i > 0 { ", " } else { "" }));
    }
    s.push_str("}}\n");
    s
}

const TRIALS: &str =
    "trial,ok,mode\n1,1,none\n2,1,none\n3,0,grasp\n4,1,none\n5,0,grasp\n6,0,slip\n";

fn project() -> Project {
    Project::with_manifest(CAMPAIGN)
        .file("plan.md", "plan\n")
        .file("scores.json", &scores())
        .file("trials.csv", TRIALS)
}

#[test]
fn audits_run_as_stages_and_carry_inputs_params_and_status() {
    let p = project();
    let out = ok(&p, &["run", "-j", "2"]);
    assert!(out.stderr.contains("6 ran, 0 up to date"), "{}", out.stderr);
    let auc = result(&p, "auc");
    assert_eq!(auc["kind"], "auc");
    assert_eq!(auc["status"], "exploratory");
    assert_eq!(auc["n_members"], 20);
    assert_eq!(auc["params"]["bootstrap"]["resamples"], 500);
    assert_eq!(auc["params"]["bootstrap"]["seed"], 7);
    assert_eq!(auc["splits"].as_object().unwrap().len(), 2);
    let sha = auc["inputs"]["out/scores.json"].as_str().unwrap();
    assert_eq!(sha.len(), 64);
    let lo = auc["lo"].as_f64().unwrap();
    let hi = auc["hi"].as_f64().unwrap();
    let est = auc["auc"].as_f64().unwrap();
    assert!(lo <= est && est <= hi, "{auc}");

    // 3 of 6 trials succeeded; Wilson 95% by hand: centre (p + z²/2n)/(1 + z²/n) = 0.5,
    // half-width z·sqrt(p(1-p)/n + z²/4n²)/(1 + z²/n) = 0.3124 with z = 1.95996.
    let success = result(&p, "success");
    assert_eq!(success["successes"], 3);
    assert_eq!(success["trials"], 6);
    assert!(
        (success["lo"].as_f64().unwrap() - 0.1876).abs() < 1e-4,
        "{success}"
    );
    assert!(
        (success["hi"].as_f64().unwrap() - 0.8124).abs() < 1e-4,
        "{success}"
    );
    let gap = result(&p, "gap");
    assert!(
        (gap["value"].as_f64().unwrap() - (est - 0.5)).abs() < 1e-15,
        "{gap}"
    );
    let modes = result(&p, "modes");
    assert_eq!(modes["counts"]["none"], 3);
    assert_eq!(modes["counts"]["grasp"], 2);
    assert_eq!(modes["dominant"], "none");
    assert_eq!(modes["n"], 6);

    // Recorded like runs: an ended record with the effective status; the lock has the result.
    let rec = std::fs::read_to_string(p.join("records/auc.jsonl")).unwrap();
    let ended: serde_json::Value = serde_json::from_str(rec.lines().nth(1).unwrap()).unwrap();
    assert_eq!(ended["outcome"], "succeeded");
    assert_eq!(ended["status"], "exploratory");
    let lock: serde_json::Value =
        serde_json::from_slice(&std::fs::read(p.join("dossier.lock")).unwrap()).unwrap();
    assert_eq!(
        lock["stages"]["auc"]["outs"]["result"]["path"],
        "results/audits/auc.json"
    );
    // `show` prints it.
    let shown: serde_json::Value =
        serde_json::from_str(&ok(&p, &["show", "auc", "--json"]).stdout).unwrap();
    assert_eq!(shown["result"], auc);

    // Nothing changed: nothing recomputed.
    let again = ok(&p, &["run"]);
    assert!(
        again.stderr.contains("0 ran, 6 up to date"),
        "{}",
        again.stderr
    );
}

#[test]
fn the_audit_equals_dossier_stats_on_the_same_data() {
    let p = project();
    ok(&p, &["run"]);
    let auc = result(&p, "auc");
    let members: Vec<String> = (0..20)
        .map(|i| format!("{}", f64::from(i % 7) / 7.0 + 0.3))
        .collect();
    let nonmembers: Vec<String> = (20..40)
        .map(|i| format!("{}", f64::from(i % 7) / 7.0))
        .collect();
    let stats = ok(
        &p,
        &[
            "stats",
            "auc",
            "--members",
            &members.join(","),
            "--nonmembers",
            &nonmembers.join(","),
            "--bootstrap",
            "500",
            "--seed",
            "7",
            "--level",
            "0.95",
            "--json",
        ],
    );
    let stats: serde_json::Value = serde_json::from_str(&stats.stdout).unwrap();
    for field in ["auc", "lo", "hi"] {
        assert_eq!(auc[field], stats[field], "{field}: {auc} vs {stats}");
    }
}

#[test]
fn results_are_the_same_bytes_whatever_the_parallelism() {
    let a = project();
    let b = project();
    ok(&a, &["run", "-j", "1"]);
    ok(&b, &["run", "-j", "2"]);
    for id in ["auc", "gap", "modes"] {
        assert_eq!(
            std::fs::read(a.join(&format!("results/audits/{id}.json"))).unwrap(),
            std::fs::read(b.join(&format!("results/audits/{id}.json"))).unwrap(),
            "{id}"
        );
    }
}

#[test]
fn a_changed_input_recomputes_the_audit_and_what_reads_it() {
    let p = project();
    ok(&p, &["run"]);
    let before = result(&p, "auc");
    std::fs::write(
        p.join("scores.json"),
        scores().replace("\"0\": 0.3", "\"0\": 0.01"),
    )
    .unwrap();
    let st = ok(&p, &["status", "--explain"]).stdout;
    assert!(
        st.contains("stale score\n  - dependency `scores.json` changed\n"),
        "{st}"
    );
    assert!(
        st.contains("stale auc\n  - upstream `score` is stale\n"),
        "{st}"
    );
    assert!(
        st.contains("stale gap\n  - upstream `auc` is stale\n"),
        "{st}"
    );
    let out = ok(&p, &["run"]);
    assert!(out.stderr.contains("3 ran, 3 up to date"), "{}", out.stderr);
    assert_ne!(result(&p, "auc")["auc"], before["auc"]);
}

#[test]
fn an_invalidation_recomputes_the_audit_with_its_new_status() {
    let p = project();
    ok(&p, &["run"]);
    assert_eq!(result(&p, "auc")["status"], "exploratory");
    ok(&p, &["freeze", "broken", "--yes"]);
    let st = ok(&p, &["status", "--all"]).stdout;
    assert!(st.contains("stale       invalidated   auc\n"), "{st}");
    ok(&p, &["run"]);
    assert_eq!(result(&p, "auc")["status"], "invalidated");
    assert_eq!(result(&p, "gap")["status"], "invalidated");
    assert_eq!(result(&p, "modes")["status"], "exploratory");
}

#[test]
fn a_malformed_input_fails_the_audit_and_names_the_file() {
    let p = project();
    ok(&p, &["run"]);
    let good = result(&p, "auc");
    std::fs::write(p.join("scores.json"), "{\"scores\": {\"0\": 0.1,, }}\n").unwrap();
    let out = p.run(&["run", "--keep-going"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(
        out.stderr.contains("error: `auc` failed: "),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("out/scores.json"), "{}", out.stderr);
    // The result on disk was cleared, the lock keeps the last good result, checkout restores it.
    ok(&p, &["checkout", "auc"]);
    assert_eq!(result(&p, "auc"), good);
}

#[test]
fn an_episode_missing_from_the_scores_is_an_error() {
    let p = project();
    let few = scores().replace(", \"39\": 0", ", \"x39\": 0");
    std::fs::write(p.join("scores.json"), few).unwrap();
    let out = p.run(&["run", "--keep-going"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(out.stderr.contains("39"), "{}", out.stderr);
    assert!(!p.join("results/audits/auc.json").exists());
}

/// Regression: a trials file whose successes have an empty failure mode made the empty string
/// the dominant "mode" (18 successes outvoted 2 failures), and a table showed a blank cell.
#[test]
fn a_tally_does_not_count_empty_labels() {
    let p = Project::with_manifest(
        r#"audits:
  csv:
    kind: tally
    source: trials.csv
    by: mode
  json:
    kind: tally
    source: trials.json
    by: mode
  none:
    kind: tally
    source: none.csv
    by: mode
"#,
    )
    .file(
        "trials.csv",
        "trial,success,mode\n0,1,\n1,0,slip\n2,1,\n3,1, \n4,0,grasp\n5,0,grasp\n",
    )
    .file(
        "trials.json",
        r#"[{"mode": null}, {"mode": "slip"}, {"mode": ""}, {"mode": "grasp"}, {"mode": "grasp"}]"#,
    )
    .file("none.csv", "trial,success,mode\n0,1,\n1,1,\n");
    ok(&p, &["run"]);
    for (id, unlabelled) in [("csv", 3), ("json", 2)] {
        let t = result(&p, id);
        assert_eq!(
            t["counts"],
            serde_json::json!({"grasp": 2, "slip": 1}),
            "{id}"
        );
        assert_eq!(t["dominant"], "grasp", "{id}");
        assert_eq!(t["n"], 3, "{id}");
        assert_eq!(t["unlabelled"], unlabelled, "{id}");
    }
    // No labelled row at all: no dominant label (a table shows ---).
    let t = result(&p, "none");
    assert_eq!(t["counts"], serde_json::json!({}));
    assert_eq!(t["dominant"], serde_json::Value::Null);
    assert_eq!(t["n"], 0);
}

const TABLE: &str = r#"tables:
  main:
    template: templates/main.tex.j2
    out: tables/main.tex
    context: {rows: [{label: "AUC_1 & co", audit: auc}]}
"#;

const TEMPLATE: &str = r#"\begin{tabular}{lcc}
{% for row in context.rows %}{{ row | label }} & {{ audits[row.audit].auc | num(3) }} & {{ audits[row.audit].no_such_field | num(2) }} \\
{% endfor %}\end{tabular}
"#;

#[test]
fn a_table_renders_from_audit_results_reports_placeholders_and_strict_fails() {
    let p = Project::with_manifest(&format!("{CAMPAIGN}{TABLE}"))
        .file("plan.md", "plan\n")
        .file("scores.json", &scores())
        .file("trials.csv", TRIALS)
        .file("templates/main.tex.j2", TEMPLATE);
    let out = ok(&p, &["run"]);
    assert!(
        out.stderr.contains(
            "warning: table `main` has 1 placeholder (`??`: a value that does not exist)"
        ),
        "{}",
        out.stderr
    );
    let auc = result(&p, "auc")["auc"].as_f64().unwrap();
    let tex = std::fs::read_to_string(p.join("tables/main.tex")).unwrap();
    assert_eq!(
        tex,
        format!(
            "\\begin{{tabular}}{{lcc}}\nAUC\\_1 \\& co & {auc:.3}$^\\dagger$ & \\textcolor{{red}}{{\\textbf{{??}}}} \\\\\n\\end{{tabular}}\n"
        )
    );
    let sidecar: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("tables/main.tex.json")).unwrap())
            .unwrap();
    // Every cell is listed, with the sha256 of the result it came from and its status.
    let result_sha = {
        use sha2::Digest as _;
        let bytes = std::fs::read(p.join("results/audits/auc.json")).unwrap();
        sha2::Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect::<String>()
    };
    let cells = sidecar["cells"].as_array().unwrap();
    let from_audits: Vec<_> = cells.iter().filter(|c| c["audit"] == "auc").collect();
    assert_eq!(from_audits.len(), 2, "{sidecar}");
    for c in &from_audits {
        assert_eq!(c["hash"], result_sha.as_str(), "{c}");
        assert_eq!(c["status"], "exploratory", "{c}");
        assert_eq!(c["row"], 0, "{c}");
    }
    assert_eq!(sidecar["placeholders"], 1);
    let again = ok(&p, &["run"]);
    assert!(
        again.stderr.contains("0 ran, 7 up to date"),
        "{}",
        again.stderr
    );
    // --strict refuses any placeholder: the table fails (exit 3) and keeps its last good output.
    std::fs::write(
        p.join("templates/main.tex.j2"),
        TEMPLATE.replace("num(2)", "num(1)"),
    )
    .unwrap();
    let strict = p.run(&["run", "--strict"]);
    assert_eq!(strict.code, 3, "{}", strict.stderr);
    assert!(
        strict.stderr.contains("table `main` has 1 placeholder (`??`: a value that does not exist), and `--strict` refuses any"),
        "{}",
        strict.stderr
    );
}
