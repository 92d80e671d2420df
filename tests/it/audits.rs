//! Audits as DAG nodes: computed in-process by `dossier run`, their JSON results hashed,
//! recorded and cached like any output, carrying inputs, parameters and effective status; and
//! equal to what `dossier stats` prints for the same data.

use crate::harness::{Project, audit_result as result, npy, ok};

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
    let why = ok(&p, &["status", "--explain", "auc"]).stdout;
    assert!(
        why.contains("effective status changed from exploratory to invalidated"),
        "{why}"
    );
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
    // A no-op still says so (from the sidecar), also when the freshness snapshot answers.
    for _ in 0..2 {
        let again = ok(&p, &["run"]);
        assert!(
            again.stderr.contains("0 ran, 7 up to date"),
            "{}",
            again.stderr
        );
        assert!(
            again
                .stderr
                .contains("warning: table `main` has 1 placeholder"),
            "{}",
            again.stderr
        );
        std::thread::sleep(std::time::Duration::from_millis(300));
    }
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

/// A bank of 4 observations × 2 samples × 3 steps × 2 dims, every action `v`.
fn bank(v: f64) -> Vec<u8> {
    npy(&[4, 2, 3, 2], &[v; 48])
}

const BANKS: &str = r#"runs:
  banks:
    cmd: cp -r banks/. {{ outs.d }}
    deps: [banks]
    outs: {d: out/banks}
    status: exploratory
audits:
  floor:
    kind: floor
    banks: [banks/r1.npy, banks/r2.npy, banks/r3.npy]
    regions: regions.json
    horizon: [0, 3]
  div-model:
    kind: divergence
    bank: banks/model.npy
    references: [banks/r1.npy, banks/r2.npy, banks/r3.npy]
    regions: regions.json
    horizon: [0, 3]
    bootstrap: {resamples: 100, seed: 1}
  div-base:
    kind: divergence
    bank: banks/base.npy
    references: [banks/r1.npy, banks/r2.npy, banks/r3.npy]
    regions: regions.json
    horizon: [0, 3]
    bootstrap: {resamples: 100, seed: 1}
  closure:
    kind: closure
    model: div-model
    base: div-base
    floor: floor
    bootstrap: {resamples: 100, seed: 1}
"#;

#[test]
fn bank_audits_divergence_floor_and_closure_as_stages() {
    let p = Project::with_manifest(BANKS).file(
        "regions.json",
        "[\"PRE\", \"BRANCH\", \"BRANCH\", \"POST\"]\n",
    );
    std::fs::create_dir_all(p.join("banks")).unwrap();
    for (name, v) in [
        ("r1", 0.1),
        ("r2", 0.2),
        ("r3", 0.3),
        ("model", 0.0),
        ("base", 1.0),
    ] {
        std::fs::write(p.join(&format!("banks/{name}.npy")), bank(v)).unwrap();
    }
    ok(&p, &["run"]);
    // By hand: every action of retrain k is 0.1k, so a pair's divergence is the L1 norm over
    // the 2 dims of the difference: 0.2|a - b|; pairs (1,2), (1,3), (2,3) give 0.2, 0.4, 0.2.
    let floor = result(&p, "floor");
    let branch = &floor["regions"]["BRANCH"];
    assert!(
        (branch["mean"].as_f64().unwrap() - 0.8 / 3.0).abs() < 1e-12,
        "{floor}"
    );
    // Sample SD of [0.2, 0.4, 0.2] = 0.2/sqrt(3).
    assert!(
        (branch["sd"].as_f64().unwrap() - 0.2 / 3f64.sqrt()).abs() < 1e-12,
        "{floor}"
    );
    assert_eq!(branch["pairs"], 3);
    // The model (all 0) is 0.2k from retrain k: 0.4 on average; the base (all 1) 1.6.
    let model = result(&p, "div-model");
    assert!(
        (model["regions"]["PRE"]["mean"].as_f64().unwrap() - 0.4).abs() < 1e-12,
        "{model}"
    );
    let base = result(&p, "div-base");
    assert!(
        (base["regions"]["POST"]["mean"].as_f64().unwrap() - 1.6).abs() < 1e-12,
        "{base}"
    );
    // Closure = 100 (base - model) / (base - floor) = 100 · 1.2 / (1.6 - 0.8/3) = 90.
    let closure = result(&p, "closure");
    let c = closure["regions"]["BRANCH"]["closure_pct"]
        .as_f64()
        .unwrap();
    assert!((c - 90.0).abs() < 1e-9, "{closure}");
    assert_eq!(
        closure["inputs"].as_object().unwrap().len(),
        3,
        "reads the three results"
    );
}

#[test]
fn per_frame_mia_with_draws_as_a_stage() {
    // 20 episodes of 8 frames; members (0..10) have low losses under the model, the three
    // null models see no difference.
    let frames = |shift: f64, member_gap: f64| {
        let mut s = String::from("episode,frame,region,loss\n");
        for e in 0..20 {
            for f in 0..8 {
                let region = if f < 4 { "PRE" } else { "BRANCH" };
                let base = 1.0 + shift + f64::from((e * 7 + f * 3) % 5) / 10.0;
                let loss = if e < 10 { base - member_gap } else { base };
                s.push_str(&format!("{e},{f},{region},{loss}\n"));
            }
        }
        s
    };
    let p = Project::with_manifest(
        r#"splits:
  members: {range: [0, 10]}
  holdout: {range: [10, 20]}
audits:
  mia:
    kind: mia
    model: model.csv
    null_models: [n1.csv, n2.csv, n3.csv]
    members: members
    nonmembers: holdout
    frames: 4
    draws: 2
    frame_seed: 3
    bootstrap: {resamples: 100, seed: 7}
"#,
    )
    .file("model.csv", &frames(0.0, 0.5))
    .file("n1.csv", &frames(0.01, 0.0))
    .file("n2.csv", &frames(0.02, 0.0))
    .file("n3.csv", &frames(0.03, 0.0));
    ok(&p, &["run"]);
    let mia = result(&p, "mia");
    assert_eq!(mia["n_members"], 10, "{mia}");
    assert_eq!(mia["null_readings"], 6, "3 null models × 2 draws: {mia}");
    let auc = mia["auc"].as_f64().unwrap();
    assert!(auc > 0.9, "members have lower loss: {mia}");
    assert!(mia["mem_over_null"].as_f64().unwrap() < 1.0, "{mia}");
    assert!(
        mia["by_region"]["BRANCH"]["mem_over_null"].is_number(),
        "{mia}"
    );
}

#[test]
fn a_conformal_audit_reads_its_coordinates_from_other_audits() {
    let p = Project::with_manifest(
        r#"audits:
  r1: {kind: derive, expr: "1.1"}
  r2: {kind: derive, expr: "1.2"}
  r3: {kind: derive, expr: "0.9"}
  r4: {kind: derive, expr: "1.05"}
  cand:
    kind: derive
    expr: "5.0"
  joint:
    kind: conformal
    replicas: [r1, r2, r3, r4]
    candidates: [cand]
    coordinates: ["this.value"]
"#,
    );
    ok(&p, &["run"]);
    let joint = result(&p, "joint");
    assert_eq!(joint["K"], 4, "{joint}");
    // More atypical than all 4 replicas: p = (1 + 0)/(4 + 1).
    assert!(
        (joint["candidates"]["cand"]["p"].as_f64().unwrap() - 0.2).abs() < 1e-12,
        "{joint}"
    );
    assert_eq!(joint["candidates"]["cand"]["reject"], false);
    assert_eq!(joint["replica_scores"].as_array().unwrap().len(), 4);
}

/// Four confirmatory replicas, a confirmatory candidate `theta0` and a candidate `r200` whose
/// run a frozen amendment affects; `w-r200` a Wilson interval over the amended run.
pub(crate) const JOINT: &str = r#"preregistrations:
  plan:
    title: T
    text: plan.md
amendments:
  gate:
    amends: plan
    date: "2026-12-01"
    reason: the gate moved
    affects: [r200]
runs:
  rep:
    matrix: {seed: [1, 2, 3, 4]}
    cmd: printf '1\n{{ seed }}\n' > {{ outs.o }}
    outs: {o: "out/rep{{ seed }}.txt"}
    status: confirmatory
    prereg: plan
  theta0:
    cmd: printf '9\n8\n' > {{ outs.o }}
    outs: {o: out/theta0.txt}
    status: confirmatory
    prereg: plan
  r200:
    cmd: printf '1\n0\n1\n1\n' > {{ outs.o }}
    outs: {o: out/r200.txt}
    status: confirmatory
    prereg: plan
audits:
  s1: {kind: summary, values: 'out("rep@seed=1", "o")'}
  s2: {kind: summary, values: 'out("rep@seed=2", "o")'}
  s3: {kind: summary, values: 'out("rep@seed=3", "o")'}
  s4: {kind: summary, values: 'out("rep@seed=4", "o")'}
  s-theta0: {kind: summary, values: 'out("theta0", "o")'}
  s-r200: {kind: summary, values: 'out("r200", "o")'}
  w-r200: {kind: wilson, outcomes: 'out("r200", "o")'}
  joint:
    kind: conformal
    replicas: [s1, s2, s3, s4]
    candidates: [s-theta0, s-r200]
    coordinates: ["this.mean"]
tables:
  joint-table:
    template: t.tex.j2
    out: tables/joint.tex
    context: {audit: joint, wilson: w-r200}
"#;

pub(crate) const JOINT_TEMPLATE: &str = r#"{% set c = audits[context.audit] %}
\begin{tabular}{lll}
theta0 & {{ c.candidates["s-theta0"].score | num(1) }} & {{ c.candidates["s-theta0"].p | num(2) }} \\
r200 & {{ c.candidates["s-r200"].score | num(1) }} & {{ c.candidates["s-r200"].p | num(2) }} \\
$K$ = {{ c.K }}, $\alpha$ = {{ c.alpha | num(2) }} & {{ audits[context.wilson].estimate | num(2) }} {{ audits[context.wilson] | ci(2) }} & \\
\end{tabular}
"#;

#[test]
fn conformal_parts_and_their_cells_carry_the_status_of_their_own_inputs() {
    let p = Project::with_manifest(JOINT)
        .file("plan.md", "plan\n")
        .file("t.tex.j2", JOINT_TEMPLATE);
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["freeze", "gate", "--yes"]);
    ok(&p, &["run"]);
    let joint = result(&p, "joint");
    assert_eq!(joint["status"], "amended", "the weakest of all: {joint}");
    assert_eq!(
        joint["field_status"],
        serde_json::json!({
            "/K": "confirmatory",
            "/alpha": "confirmatory",
            "/replica_scores": "confirmatory",
            "/candidates/s-theta0": "confirmatory",
        }),
        "{joint}"
    );
    let tex = std::fs::read_to_string(p.join("tables/joint.tex")).unwrap();
    let rows: Vec<&str> = tex.lines().collect();
    assert!(!rows[1].contains("dagger"), "confirmatory: {tex}");
    assert_eq!(
        rows[2].matches("$^\\ddagger$").count(),
        2,
        "amended: {tex:?}"
    );
    let last = rows[3];
    let (k_alpha, wilson) = last.split_once(" & ").unwrap();
    assert_eq!(k_alpha, "$K$ = 4, $\\alpha$ = 0.05", "{tex}");
    // `num` then `ci` of one amended result in one cell: one marker, after the interval.
    assert_eq!(wilson.matches("dagger").count(), 1, "{tex}");
    assert!(
        wilson.starts_with("0.75 [") && wilson.contains("]$^\\ddagger$"),
        "{tex}"
    );
    // The sidecar records each cell's own status.
    let sidecar: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("tables/joint.tex.json")).unwrap())
            .unwrap();
    let statuses: Vec<&str> = sidecar["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["status"].as_str().unwrap())
        .collect();
    assert_eq!(
        statuses,
        [
            "confirmatory",
            "confirmatory",
            "amended",
            "amended",
            "confirmatory",
            "confirmatory",
            "amended",
            "amended"
        ]
    );
    // The status of a part enters the result's bytes: with the amendment gone (a fresh
    // project without it), the result has no `field_status` and another hash.
    let plain = Project::with_manifest(&JOINT.replace(
        "amendments:\n  gate:\n    amends: plan\n    date: \"2026-12-01\"\n    reason: the gate moved\n    affects: [r200]\n",
        "",
    ))
    .file("plan.md", "plan\n")
    .file("t.tex.j2", JOINT_TEMPLATE);
    ok(&plain, &["freeze", "plan", "--yes"]);
    ok(&plain, &["run"]);
    let plain_joint = result(&plain, "joint");
    assert_eq!(plain_joint["status"], "confirmatory");
    assert!(plain_joint.get("field_status").is_none(), "{plain_joint}");
    assert_eq!(plain_joint["candidates"], joint["candidates"]);
}
