//! The crossing of a mean paired difference curve: `dossier stats crossing` (text and
//! `--json`) and the `crossing` audit kind in a temporary project, on cases worked by hand;
//! the numpy reference over random cases is checked by the unit tests of
//! `src/stats/crossing.rs` (tests/reference/crossing_cases.json, from
//! tests/reference/stats_reference.py).

use serde_json::{Value, json};

use crate::harness::{Project, audit_result, npy, ok};

/// Two observations over the rungs 100, 200, 300 (by hand): d = a − b is [−2, −1, 1] and
/// [−4, −1, 3], so the mean curve is −3, −1, 2 and first leaves the negative side between 200
/// and 300, at 200 + 100·(−1)/(−1 − 2) = 233.33.
const A: &str = "[[0, 1, 3], [0, 2, 5]]";
const B: &str = "[[2, 2, 2], [4, 3, 2]]";

fn project() -> Project {
    Project::empty().file("a.json", A).file("b.json", B)
}

fn stats_json(p: &Project, args: &[&str]) -> Value {
    crate::harness::stats_json(p, &[&["crossing"], args].concat())
}

fn fails(p: &Project, args: &[&str], code: i32) -> String {
    crate::harness::stats_fails(p, &[&["crossing"], args].concat(), code)
}

#[test]
fn the_crossing_is_interpolated_between_rungs() {
    let p = project();
    let args = ["--a", "@a.json", "--b", "@b.json", "--steps", "100,200,300"];
    let v = stats_json(&p, &args);
    assert_eq!(v["step"].as_f64(), Some(200.0 + 100.0 / 3.0));
    assert_eq!(v["between"], json!([200.0, 300.0]));
    assert_eq!(v["diff"], json!([-3.0, -1.0, 2.0]));
    assert_eq!(v["reason"], Value::Null);
    for k in ["lo", "hi", "level", "bootstrap", "seed", "crossed", "never"] {
        assert_eq!(v[k], Value::Null, "`{k}` without a bootstrap");
    }
    let out = ok(&p, &[&["stats", "crossing"][..], &args].concat());
    assert_eq!(
        out.stdout,
        "mean a − b crosses 0 at step 233.3 (between 200 and 300; 2 observations)\n"
    );
    // Default steps 0, 1, 2 and a threshold of 1: the curve −4, −2, 1 crosses at
    // 1 + (−2)/(−2 − 1) = 1.667; inline matrices work too.
    let v = stats_json(&p, &["--a", A, "--b", B, "--threshold", "1"]);
    assert_eq!(v["step"].as_f64(), Some(1.0 + 2.0 / 3.0));
    assert_eq!(v["threshold"].as_f64(), Some(1.0));
    // A negative threshold below the whole curve: it never crosses.
    let out = ok(
        &p,
        &["stats", "crossing", "--a", A, "--b", B, "--threshold", "-5"],
    );
    assert_eq!(
        out.stdout,
        "mean a − b: no crossing of -5, it never crosses (2 observations)\n"
    );
    let v = stats_json(&p, &["--a", "[[1, 2]]", "--b", "[[1, 0]]"]);
    assert_eq!(
        (v["step"].clone(), v["reason"].clone()),
        (Value::Null, json!("starts at the threshold"))
    );
}

/// The paired bootstrap, checked by hand where it can be: with two observations a resample
/// is {0, 0}, {0, 1} / {1, 0}, or {1, 1}, whose mean curves (−2, −1, 1), (−3, −1, 2) and
/// (−4, −1, 3) cross at 250, 233.33 and 225; so every resample crosses, and the interval
/// lies in [225, 250].
#[test]
fn the_bootstrap_interval_is_over_resamples_that_cross() {
    let p = project();
    let args = [
        "--a",
        "@a.json",
        "--b",
        "@b.json",
        "--steps",
        "100,200,300",
        "--bootstrap",
        "200",
        "--seed",
        "7",
    ];
    let v = stats_json(&p, &args);
    assert_eq!(
        (v["bootstrap"].as_u64(), v["seed"].as_u64()),
        (Some(200), Some(7))
    );
    assert_eq!(
        (v["crossed"].as_u64(), v["never"].as_f64()),
        (Some(200), Some(0.0))
    );
    assert_eq!(v["level"].as_f64(), Some(0.95));
    let (lo, hi) = (v["lo"].as_f64().unwrap(), v["hi"].as_f64().unwrap());
    assert!(
        (225.0..=250.0).contains(&lo) && lo < hi && hi <= 250.0,
        "{lo} {hi}"
    );
    assert_eq!(
        stats_json(&p, &args),
        v,
        "the same seed gives the same bytes"
    );
    let out = ok(&p, &[&["stats", "crossing"][..], &args].concat());
    assert!(
        out.stdout.starts_with(
            "mean a − b crosses 0 at step 233.3 (between 200 and 300; 2 observations), 95% paired bootstrap CI ["
        ) && out.stdout.ends_with("] over the 200 of 200 resamples that cross (0% never do; seed 7)\n"),
        "{}",
        out.stdout
    );
    // A curve that never crosses: no resample does either.
    let v = stats_json(
        &p,
        &[
            "--a",
            A,
            "--b",
            B,
            "--threshold",
            "-5",
            "--bootstrap",
            "50",
            "--seed",
            "1",
        ],
    );
    assert_eq!(
        (v["crossed"].as_u64(), v["never"].as_f64()),
        (Some(0), Some(1.0))
    );
    assert_eq!(
        (v["lo"].clone(), v["hi"].clone()),
        (Value::Null, Value::Null)
    );
}

#[test]
fn bad_input_names_the_row_column_and_option() {
    let p = project()
        .file("ragged.json", "[[1, 2, 3],\n [4, 5]]")
        .file("bad.json", "[[1, 2], [3, x]]");
    let e = |args: &[&str]| fails(&p, args, 2);
    assert_eq!(
        e(&["--a", "@ragged.json", "--b", "@b.json"]),
        "error: `a` row 1 has 2 values, but row 0 has 3 (rows and columns count from 0)\n"
    );
    assert_eq!(
        e(&["--a", "@a.json", "--b", "[[2, 2, 2]]"]),
        "error: `a` is 2 × 3 but `b` is 1 × 3; they must hold the same observations (rows) at the same steps (columns)\n"
    );
    assert_eq!(
        e(&["--a", "@a.json", "--b", "@b.json", "--steps", "100,200"]),
        "error: `steps` has 2 values, but `a` and `b` have 3 columns\n"
    );
    assert_eq!(
        e(&["--a", "@a.json", "--b", "@b.json", "--steps", "100,300,200"]),
        "error: `steps` must increase, but position 2 (200) is not above position 1 (300)\n"
    );
    assert_eq!(
        e(&[
            "--a",
            "@a.json",
            "--b",
            "@b.json",
            "--bootstrap",
            "10",
            "--seed",
            "1",
            "--level",
            "1.5"
        ]),
        "error: `level` must lie strictly between 0 and 1, got 1.5\n"
    );
    assert_eq!(
        e(&["--a", r#"[[1, 2], [3, "x"]]"#, "--b", "@b.json"]),
        "error: `--a`: row 1, column 1 is \"x\", expected a number (counting from 0)\n"
    );
    assert_eq!(
        e(&["--a", "[1, 2]", "--b", "@b.json"]),
        "error: `--a`: row 0 is a number, expected an array of numbers (rows count from 0)\n"
    );
    // A malformed file: exit 1, with its line and column.
    let m = fails(&p, &["--a", "@bad.json", "--b", "@b.json"], 1);
    assert!(m.starts_with("error: `bad.json`:1:14: "), "{m}");
    // --bootstrap needs --seed (a usage error of clap).
    let out = p.run(&["stats", "crossing", "--a", A, "--b", B, "--bootstrap", "10"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
}

const CAMPAIGN: &str = r#"audits:
  cross:
    kind: crossing
    a: a.json
    b: b.npy
    steps: [100, 200, 300]
    bootstrap: 200
    seed: 7
  plain:
    kind: crossing
    a: a.json
    b: b.json
    threshold: 1
  flat:
    kind: crossing
    a: flat.npy
    b: b.npy
"#;

/// The `crossing` audit reads a JSON array of arrays or a 2-D `.npy`, and equals
/// `dossier stats crossing` on the same data; a 3-D array fails the audit, naming its shape.
#[test]
fn the_audit_kind_matches_the_command() {
    let p = Project::with_manifest(CAMPAIGN)
        .file("a.json", A)
        .file("b.json", B);
    std::fs::write(
        p.join("b.npy"),
        npy(&[2, 3], &[2.0, 2.0, 2.0, 4.0, 3.0, 2.0]),
    )
    .unwrap();
    std::fs::write(p.join("flat.npy"), npy(&[2, 3, 1], &[0.0; 6])).unwrap();
    ok(&p, &["run", "cross", "plain"]);
    let out = p.run(&["run", "flat"]);
    assert_ne!(out.code, 0);
    assert!(
        out.stderr.contains(
            "`flat.npy`: expected a 2-D array [observations, steps], found shape [2, 3, 1]"
        ),
        "{}",
        out.stderr
    );
    let result = |id: &str| audit_result(&p, id);
    let r = result("cross");
    assert_eq!(r["kind"], "crossing");
    assert_eq!(r["params"]["steps"], json!([100, 200, 300]));
    assert!(r["inputs"]["b.npy"].is_string(), "{r}");
    let by_hand = stats_json(
        &p,
        &[
            "--a",
            "@a.json",
            "--b",
            "@b.npy",
            "--steps",
            "100,200,300",
            "--bootstrap",
            "200",
            "--seed",
            "7",
        ],
    );
    for (k, v) in by_hand.as_object().unwrap() {
        assert_eq!(&r[k], v, "`{k}`");
    }
    let r = result("plain");
    assert_eq!(r["step"].as_f64(), Some(1.0 + 2.0 / 3.0));
    assert_eq!(r["bootstrap"], Value::Null);
}

/// Validation: `steps` must be a list of numbers, and the item that is not is pointed at.
#[test]
fn steps_must_be_numbers() {
    let p = Project::with_manifest(
        "audits:\n  c:\n    kind: crossing\n    a: a.json\n    b: b.json\n    steps: [100, x, 300]\n",
    )
    .file("a.json", A)
    .file("b.json", B);
    let err = p.validate_err();
    assert!(
        err.contains("item 1 of `steps` of audit `c` must be a finite number, found a string"),
        "{err}"
    );
    assert!(err.contains("main.yaml:6:"), "{err}");
}

/// What a kind's fields need of each other, and literal bounds, are checked by `validate`
/// with the field's position, not found at run time (where a typo would become a disclosed
/// failed execution): `crossing`, `spearman` and `precision`.
#[test]
fn field_dependencies_of_the_new_kinds_are_checked_before_anything_runs() {
    let manifest = r#"audits:
  c1:
    kind: crossing
    a: a.json
    b: b.json
    bootstrap: 100
  c2:
    kind: crossing
    a: a.json
    b: b.json
    level: 0.9
    steps: [1, 2, 2]
  s:
    kind: spearman
    x: x.txt
    y: y.txt
    seed: 3
  p:
    kind: precision
    scores: x.txt
    positives: y.txt
    k: 0
"#;
    let p = Project::with_manifest(manifest);
    let out = p.run(&["validate"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    for want in [
        "error: `bootstrap` without `seed` in audit `c1` of kind `crossing`\n --> manifests/main.yaml:6:5",
        "error: `level` without `bootstrap` in audit `c2` of kind `crossing`\n  --> manifests/main.yaml:11:5",
        "error: `steps` do not increase (2 after 2) in audit `c2` of kind `crossing`\n  --> manifests/main.yaml:12:19",
        "error: `seed` without `permutations` in audit `s` of kind `spearman`\n  --> manifests/main.yaml:17:5",
        "error: `k` below 1 in audit `p` of kind `precision`\n  --> manifests/main.yaml:22:8",
        "validation found 5 problems",
    ] {
        assert!(out.stderr.contains(want), "{want}\n{}", out.stderr);
    }
}
