//! Precision at k: `dossier stats precision` (text and `--json`) and the `precision` audit
//! kind in a temporary project, on cases worked by hand; the numpy reference over random
//! cases is checked by the unit tests of `src/stats/precision.rs`
//! (tests/reference/precision_cases.json, from tests/reference/stats_reference.py).

use serde_json::Value;

use crate::harness::{Project, audit_result, ok};

fn stats_json(p: &Project, args: &[&str]) -> Value {
    crate::harness::stats_json(p, &[&["precision"], args].concat())
}

fn fails(p: &Project, args: &[&str], code: i32) -> String {
    crate::harness::stats_fails(p, &[&["precision"], args].concat(), code)
}

/// By hand: scores 0.9 0.8 0.8 0.8 0.1, positives {1, 4}, k = 2. Ranked 0, 1, 2, 3, 4
/// (ties in index order): flagged [0, 1], 1 hit, P@2 = 0.5. The second score, 0.8, is shared
/// by indices 1, 2 and 3 across the cut (tied 3): flagging 2 or 3 instead of 1 gives 0/2, so
/// the range over tie-breaks is [0, 0.5].
#[test]
fn ties_at_the_cut_are_reported_in_text_and_json() {
    let p = Project::empty();
    let args = [
        "--scores",
        "0.9,0.8,0.8,0.8,0.1",
        "--positives",
        "1,4",
        "--k",
        "2",
    ];
    let out = ok(&p, &[&["stats", "precision"][..], &args].concat());
    assert_eq!(
        out.stdout,
        "P@2 = 0.5 (1 of 2 flagged are positives; 5 scores, 2 positives); 3 scores tie at the cut: 0 to 0.5 over tie-breaks\n"
    );
    let v = stats_json(&p, &args);
    assert_eq!(
        v,
        serde_json::json!({
            "precision": 0.5, "hits": 1, "k": 2, "flagged": [0, 1], "tied": 3,
            "precision_min": 0.0, "precision_max": 0.5, "n": 5, "n_positives": 2,
            "lower_is_positive": false
        })
    );
    // Losses: the lowest first. 0.1 (index 4, a positive), then the three 0.8: k = 4 takes
    // the whole tie group, a clean cut: flagged [4, 1, 2, 3], hits 2, P@4 = 0.5.
    let v = stats_json(
        &p,
        &[&args[..4], &["--k", "4", "--lower-is-positive"]].concat(),
    );
    assert_eq!(v["flagged"], serde_json::json!([4, 1, 2, 3]));
    assert_eq!((v["hits"].as_u64(), v["tied"].as_u64()), (Some(2), Some(0)));
    assert_eq!(v["precision_min"], v["precision_max"]);
}

/// The paper's "P@60 = 1.000 on constructed corr60": 60 corrupted items among 200, scored
/// above every clean one, read from files.
#[test]
fn separated_corruptions_give_p_at_60_of_one() {
    let scores: Vec<String> = (0..200)
        .map(|i| {
            if i % 3 == 0 && i < 180 {
                format!("{}", 5.0 + f64::from(i) / 100.0)
            } else {
                format!("{}", f64::from(i) / 1000.0)
            }
        })
        .collect();
    let positives: Vec<String> = (0..180).step_by(3).map(|i: i32| i.to_string()).collect();
    let p = Project::empty()
        .file("scores.txt", &scores.join("\n"))
        .file("corr60.json", &format!("[{}]", positives.join(", ")));
    let v = stats_json(
        &p,
        &[
            "--scores",
            "@scores.txt",
            "--positives",
            "@corr60.json",
            "--k",
            "60",
        ],
    );
    assert_eq!(
        (v["precision"].as_f64(), v["hits"].as_u64()),
        (Some(1.0), Some(60))
    );
    assert_eq!((v["k"].as_u64(), v["tied"].as_u64()), (Some(60), Some(0)));
    let out = ok(
        &p,
        &[
            "stats",
            "precision",
            "--scores",
            "@scores.txt",
            "--positives",
            "@corr60.json",
            "--k",
            "60",
        ],
    );
    assert_eq!(
        out.stdout,
        "P@60 = 1 (60 of 60 flagged are positives; 200 scores, 60 positives)\n"
    );
}

#[test]
fn bad_input_names_the_offending_value() {
    let p = Project::empty().file("s.json", "[1, 2,");
    let e = |args: &[&str]| fails(&p, args, 2);
    assert_eq!(
        e(&["--scores", "1,2", "--positives", "0", "--k", "0"]),
        "error: `k` is 0, but it must lie between 1 and the number of scores (2)\n"
    );
    assert_eq!(
        e(&["--scores", "1,2", "--positives", "0", "--k", "3"]),
        "error: `k` is 3, but it must lie between 1 and the number of scores (2)\n"
    );
    assert_eq!(
        e(&["--scores", "1,2", "--positives", "0,2", "--k", "1"]),
        "error: `positives` has index 2 at position 1, but there are 2 scores (indices 0 to 1)\n"
    );
    assert_eq!(
        e(&["--scores", "1,2,3", "--positives", "1,0,1", "--k", "1"]),
        "error: `positives` repeats index 1 (at positions 0 and 2)\n"
    );
    assert_eq!(
        e(&["--scores", "1,2", "--positives", "1.5", "--k", "1"]),
        "error: `positives` has 1.5 at position 0, expected a 0-based index (a non-negative integer)\n"
    );
    assert_eq!(
        e(&["--scores", "1,nan", "--positives", "0", "--k", "1"]),
        "error: `--scores`:1:3: expected a finite number, found `nan`\n"
    );
    // A malformed file is a problem with the file (exit 1), with its position.
    let m = fails(
        &p,
        &["--scores", "@s.json", "--positives", "0", "--k", "1"],
        1,
    );
    assert!(m.starts_with("error: `s.json`:1:6: "), "{m}");
}

const CAMPAIGN: &str = r#"runs:
  score:
    cmd: cp scores.txt {{ outs.s }}
    deps: [scores.txt]
    outs: {s: out/scores.txt}
    status: exploratory
audits:
  p-at-2:
    kind: precision
    scores: out("score", "s")
    positives: positives.json
    k: 2
  p-at-1:
    kind: precision
    scores: losses.csv
    positives: positives.json
    k: 1
    lower_is_positive: true
  bad:
    kind: precision
    scores: scores.txt
    positives: bad.txt
    k: 2
"#;

/// The `precision` audit equals `dossier stats precision` on the same data, reads scores
/// from a run's output or a CSV column, and fails with the offending index named.
#[test]
fn the_audit_kind_matches_the_command() {
    let p = Project::with_manifest(CAMPAIGN)
        .file("scores.txt", "0.9 0.8 0.8 0.8 0.1\n")
        .file("positives.json", "[1, 4]\n")
        .file("losses.csv", "item,loss\n0,3\n1,1\n2,2\n3,1\n4,5\n")
        .file("bad.txt", "1 7\n");
    ok(&p, &["run", "p-at-2", "p-at-1"]);
    let out = p.run(&["run", "bad"]);
    assert_ne!(out.code, 0);
    assert!(
        out.stderr.contains(
            "`positives` has index 7 at position 1, but there are 5 scores (indices 0 to 4)"
        ),
        "{}",
        out.stderr
    );
    let result = |id: &str| audit_result(&p, id);
    let r = result("p-at-2");
    assert_eq!(r["kind"], "precision");
    assert_eq!(r["params"]["k"], 2);
    assert!(r["inputs"]["out/scores.txt"].is_string(), "{r}");
    let by_hand = stats_json(
        &p,
        &[
            "--scores",
            "@scores.txt",
            "--positives",
            "@positives.json",
            "--k",
            "2",
        ],
    );
    for (k, v) in by_hand.as_object().unwrap() {
        assert_eq!(&r[k], v, "`{k}`");
    }
    // Losses 3 1 2 1 5, lower first: indices 1 and 3 tie at 1 across the cut of k = 1; index
    // 1 is flagged (index order) and is a positive, index 3 is not: P@1 = 1, range [0, 1].
    let r = result("p-at-1");
    assert_eq!(r["flagged"], serde_json::json!([1]));
    assert_eq!(
        (r["precision"].as_f64(), r["tied"].as_u64()),
        (Some(1.0), Some(2))
    );
    assert_eq!(
        (r["precision_min"].as_f64(), r["precision_max"].as_f64()),
        (Some(0.0), Some(1.0))
    );
}
