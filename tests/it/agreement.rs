//! The kinds `agreement` (label agreement, Cohen's κ) and `spearman` (rank correlation):
//! `dossier stats agreement|spearman` through the real binary (text, `--json`, errors), and both
//! as audit stages in a temporary project, equal to the command on the same data. Reference
//! values come from tests/reference/agreement_cases.json, written by
//! tests/reference/agreement_reference.py (scikit-learn, statsmodels, scipy, and the seeded
//! draws replayed with an independent ChaCha20); the statistics' own tests check every case.

use serde_json::Value;

use crate::harness::{Output, Project, audit_result as result, ok};

fn cases() -> Value {
    serde_json::from_str(include_str!("../reference/agreement_cases.json")).unwrap()
}

fn stats(p: &Project, args: &[&str]) -> Output {
    let mut all = vec!["stats"];
    all.extend_from_slice(args);
    p.run(&all)
}

fn json(p: &Project, args: &[&str]) -> Value {
    crate::harness::stats_json(p, args)
}

fn text(p: &Project, args: &[&str]) -> String {
    let out = stats(p, args);
    assert_eq!(out.code, 0, "{args:?}\nstderr:\n{}", out.stderr);
    out.stdout
}

fn fails(p: &Project, args: &[&str], code: i32) -> String {
    crate::harness::stats_fails(p, args, code)
}

/// A JSON list of labels as the command's inline text.
fn inline(v: &Value) -> String {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().map_or_else(|| x.to_string(), str::to_owned))
        .collect::<Vec<_>>()
        .join(",")
}

/// The paper's "199 of 200": the first reference case, its labels given as a text file and a
/// JSON array; statsmodels `proportion_confint(199, 200, method="wilson")`, and κ and its SE
/// from scikit-learn and statsmodels, within 1e-12.
#[test]
fn agreement_reproduces_the_papers_199_of_200() {
    let all = cases();
    let c = &all["agreement"][0];
    let p = Project::empty()
        .file("live.txt", &inline(&c["a"]).replace(',', "\n"))
        .file("blind.json", &c["b"].to_string());
    let v = json(&p, &["agreement", "--a", "@live.txt", "--b", "@blind.json"]);
    assert_eq!(
        (v["agree"].as_u64(), v["n"].as_u64()),
        (Some(199), Some(200))
    );
    assert_eq!(v["rate"], 0.995);
    for (got, want) in [("lo", "lo"), ("hi", "hi"), ("kappa", "kappa_sklearn")] {
        let (g, w) = (v[got].as_f64().unwrap(), c[want].as_f64().unwrap());
        assert!((g - w).abs() < 1e-12, "{got}: {g} vs {w}");
    }
    let (g, w) = (
        v["kappa_se"].as_f64().unwrap(),
        c["kappa_se"].as_f64().unwrap(),
    );
    assert!((g - w).abs() < 1e-12 * w, "kappa_se: {g} vs {w}");
    assert_eq!(v["categories"], 3);
    assert_eq!(v["kappa_reason"], Value::Null);
    // Exactly the declared fields (serde_json's map here is sorted).
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "agree",
            "categories",
            "hi",
            "kappa",
            "kappa_reason",
            "kappa_se",
            "level",
            "lo",
            "n",
            "rate"
        ]
    );
}

#[test]
fn agreement_text_and_undefined_kappa() {
    let p = Project::empty();
    assert_eq!(
        text(&p, &["agreement", "--a", "1,2,3,1,x", "--b", "1,2,2,1,x"]),
        "4/5 agree = 0.8, 95% Wilson CI [0.3755, 0.9638]; Cohen's kappa = 0.7222 (SE 0.2189); 4 categories\n"
    );
    // String and integer labels, compared as text; a CSV's last column.
    let p = Project::empty().file("b.csv", "episode,mode\n1,slip\n2,3\n3,grasp\n");
    let v = json(
        &p,
        &[
            "agreement",
            "--a",
            r#"["slip", 3, "drop"]"#,
            "--b",
            "@b.csv",
        ],
    );
    assert_eq!(
        (v["agree"].as_u64(), v["categories"].as_u64()),
        (Some(2), Some(4))
    );
    // All one label on both sides: κ is null with its reason, never NaN.
    let v = json(
        &p,
        &[
            "agreement",
            "--a",
            "ok ok ok",
            "--b",
            "ok,ok,ok",
            "--level",
            "0.9",
        ],
    );
    assert_eq!((&v["kappa"], &v["kappa_se"]), (&Value::Null, &Value::Null));
    assert!(v["kappa_reason"].as_str().unwrap().contains("`ok`"), "{v}");
    assert_eq!(v["level"], 0.9);
    assert_eq!(
        text(&p, &["agreement", "--a", "ok", "--b", "ok"]),
        "1/1 agree = 1, 95% Wilson CI [0.2065, 1]; Cohen's kappa undefined: every label on both sides is `ok`, so the agreement expected by chance is 1 and κ is 0/0; 1 category\n"
    );
}

/// The first `spearman_t` case (scipy `spearmanr`), the first exact case (scipy
/// `permutation_test`, pairings) and the first seeded case (the replay), within 1e-12 for ρ
/// and 1e-10 for p.
#[test]
fn spearman_matches_scipy_through_the_command() {
    let all = cases();
    let p = Project::empty();
    let list = |v: &Value| inline(v);
    let close = |v: &Value, c: &Value, key: &str, tol: f64| {
        let (g, w) = (v[key].as_f64().unwrap(), c[key].as_f64().unwrap());
        assert!((g - w).abs() <= tol * w.abs() + 1e-15, "{key}: {g} vs {w}");
    };
    let c = &all["spearman_t"][0];
    let v = json(
        &p,
        &["spearman", "--x", &list(&c["x"]), "--y", &list(&c["y"])],
    );
    close(&v, c, "rho", 1e-12);
    close(&v, c, "p", 1e-10);
    assert_eq!(v["method"], "t");
    let c = &all["spearman_exact"][0];
    let perms = c["permutations"].to_string();
    let v = json(
        &p,
        &[
            "spearman",
            "--x",
            &list(&c["x"]),
            "--y",
            &list(&c["y"]),
            "--permutations",
            &perms,
        ],
    );
    close(&v, c, "p", 1e-12);
    assert_eq!(
        (&v["exact"], &v["permutations"]),
        (&Value::Bool(true), &c["used"])
    );
    let c = &all["spearman_random"][0];
    let (perms, seed) = (c["permutations"].to_string(), c["seed"].to_string());
    let v = json(
        &p,
        &[
            "spearman",
            "--x",
            &list(&c["x"]),
            "--y",
            &list(&c["y"]),
            "--permutations",
            &perms,
            "--seed",
            &seed,
        ],
    );
    close(&v, c, "p", 1e-12);
    assert_eq!(
        (&v["exact"], &v["method"]),
        (&Value::Bool(false), &"permutation".into())
    );
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "exact",
            "method",
            "n",
            "p",
            "permutations",
            "reason",
            "rho",
            "seed"
        ]
    );
}

#[test]
fn spearman_text() {
    let p = Project::empty();
    let xy = ["spearman", "--x", "1,2,3,4,5", "--y", "2,1,4,3,5"];
    assert_eq!(
        text(&p, &xy),
        "Spearman rho = 0.8 (n = 5), two-sided t-approximation p = 0.1041\n"
    );
    let mut exact = xy.to_vec();
    exact.extend(["--permutations", "200"]);
    assert_eq!(
        text(&p, &exact),
        "Spearman rho = 0.8 (n = 5), two-sided exact permutation p = 0.1333 (120 permutations)\n"
    );
    let nine = [
        "spearman",
        "--x",
        "1,2,3,4,5,6,7,8,9",
        "--y",
        "2,1,4,3,5,7,6,9,8",
        "--permutations",
        "200",
        "--seed",
        "3",
    ];
    assert_eq!(
        text(&p, &nine),
        "Spearman rho = 0.9333 (n = 9), two-sided permutation p = 0.00995 (200 permutations, seed 3)\n"
    );
    assert_eq!(
        text(&p, &["spearman", "--x", "1,1,1", "--y", "1,2,3"]),
        "Spearman rho undefined (n = 3): `x` is constant (every value is 1), so ρ is undefined\n"
    );
    let v = json(&p, &["spearman", "--x", "1,1,1", "--y", "1,2,3"]);
    assert_eq!((&v["rho"], &v["p"]), (&Value::Null, &Value::Null));
}

#[test]
fn errors_name_what_was_wrong() {
    let p = Project::empty()
        .file("bad.json", "[\"a\",\n 1.5]")
        .file("hole.csv", "id,label\n1,a\n2,\n");
    let e = fails(&p, &["agreement", "--a", "1,2,3", "--b", "1,2"], 2);
    assert_eq!(
        e,
        "error: `a` has 3 values but `b` has 2; they must be paired one to one\n"
    );
    let e = fails(&p, &["agreement", "--a", "", "--b", ""], 2);
    assert_eq!(
        e,
        "error: `a` has 0 labels and `b` has 0: agreement needs at least one pair\n"
    );
    let e = fails(
        &p,
        &["agreement", "--a", "1", "--b", "1", "--level", "95"],
        2,
    );
    assert_eq!(
        e,
        "error: `level` must lie strictly between 0 and 1, got 95\n"
    );
    let e = fails(&p, &["agreement", "--a", "1,,2", "--b", "1,2"], 2);
    assert_eq!(
        e,
        "error: `--a`:1:3: expected a label before this comma, found none\n"
    );
    let e = fails(&p, &["agreement", "--a", "@bad.json", "--b", "1,2"], 1);
    assert!(e.starts_with("error: `bad.json`:2:"), "{e}");
    assert!(e.contains("expected a label"), "{e}");
    let e = fails(&p, &["agreement", "--a", "@hole.csv", "--b", "1,2"], 1);
    assert_eq!(
        e,
        "error: `hole.csv`: row 2 (line 3): expected a label in column `label`, found none\n"
    );
    let e = fails(&p, &["agreement", "--a", "@none.txt", "--b", "1"], 2);
    assert!(e.starts_with("error: `--a`: cannot read `none.txt`"), "{e}");
    fails(&p, &["agreement", "--a", "1"], 2);
    let e = fails(&p, &["spearman", "--x", "1,2,3", "--y", "1,2"], 2);
    assert_eq!(
        e,
        "error: `x` has 3 values but `y` has 2; they must be paired one to one\n"
    );
    let e = fails(&p, &["spearman", "--x", "", "--y", ""], 2);
    assert_eq!(e, "error: `x` is empty\n");
    let e = fails(&p, &["spearman", "--x", "1,2", "--y", "2,1"], 2);
    assert!(
        e.contains("the t approximation needs at least 3 pairs, got 2"),
        "{e}"
    );
    let e = fails(&p, &["spearman", "--x", "1,2,x", "--y", "1,2,3"], 2);
    assert_eq!(e, "error: `--x`:1:5: expected a finite number, found `x`\n");
    let many = "1,2,3,4,5,6,7,8,9,10";
    let e = fails(
        &p,
        &[
            "spearman",
            "--x",
            many,
            "--y",
            many,
            "--permutations",
            "100",
        ],
        2,
    );
    assert!(e.starts_with("error: a seed is needed"), "{e}");
    // --seed without --permutations is a usage error of the command line.
    fails(
        &p,
        &["spearman", "--x", many, "--y", many, "--seed", "1"],
        2,
    );
    let e = fails(
        &p,
        &["spearman", "--x", many, "--y", many, "--permutations", "0"],
        2,
    );
    assert_eq!(e, "error: `permutations` must be at least 1\n");
}

const CAMPAIGN: &str = r#"runs:
  key:
    cmd: cp live.json {{ outs.k }}
    deps: [live.json]
    outs: {k: out/live.json}
    status: exploratory
audits:
  keys:
    kind: agreement
    a: out("key", "k")
    b: blind.csv
    field: label
    level: 0.9
  rank:
    kind: spearman
    x: x.txt
    y: y.json
  rank-perm:
    kind: spearman
    x: x.txt
    y: y.json
    permutations: 300
    seed: 11
"#;

fn project() -> Project {
    Project::with_manifest(CAMPAIGN)
        .file(
            "live.json",
            r#"{"label": ["slip", "grasp", 3, "slip", "drop", "slip"]}"#,
        )
        .file(
            "blind.csv",
            "episode,label\n1,slip\n2,grasp\n3,3\n4,drop\n5,drop\n6,slip\n",
        )
        .file("x.txt", "0.3 1.2 -0.4 2.2 0.9 1.1 0.0 3.1\n")
        .file("y.json", "[0.1, 0.8, 0.2, 1.9, 0.5, 1.4, -0.3, 2.0]")
}

/// Both kinds as audit stages: an `out()` JSON list under a key (`field`) against a CSV
/// column, and numbers from text and JSON; each equal to `dossier stats` on the same data.
#[test]
fn audits_equal_the_command_on_the_same_data() {
    let p = project();
    ok(&p, &["run"]);
    let keys = result(&p, "keys");
    assert_eq!(keys["kind"], "agreement");
    assert_eq!(
        (keys["agree"].as_u64(), keys["n"].as_u64()),
        (Some(5), Some(6))
    );
    assert_eq!(keys["params"]["level"], 0.9);
    assert!(keys["inputs"]["out/live.json"].is_string(), "{keys}");
    let by_hand = json(
        &p,
        &[
            "agreement",
            "--a",
            "slip,grasp,3,slip,drop,slip",
            "--b",
            "slip,grasp,3,drop,drop,slip",
            "--level",
            "0.9",
        ],
    );
    for field in [
        "agree",
        "n",
        "rate",
        "lo",
        "hi",
        "kappa",
        "kappa_se",
        "categories",
    ] {
        assert_eq!(keys[field], by_hand[field], "{field}");
    }
    let x = "0.3,1.2,-0.4,2.2,0.9,1.1,0.0,3.1";
    let y = "0.1,0.8,0.2,1.9,0.5,1.4,-0.3,2.0";
    let rank = result(&p, "rank");
    let by_hand = json(&p, &["spearman", "--x", x, "--y", y]);
    for field in ["rho", "p", "n", "method"] {
        assert_eq!(rank[field], by_hand[field], "{field}");
    }
    let perm = result(&p, "rank-perm");
    let by_hand = json(
        &p,
        &[
            "spearman",
            "--x",
            x,
            "--y",
            y,
            "--permutations",
            "300",
            "--seed",
            "11",
        ],
    );
    for field in ["rho", "p", "permutations", "exact", "seed"] {
        assert_eq!(perm[field], by_hand[field], "{field}");
    }
    assert_eq!(perm["exact"], false);
}

#[test]
fn a_bad_audit_input_fails_the_stage_and_says_why() {
    let p = project().file(
        "blind.csv",
        "episode,label\n1,slip\n2,grasp\n3,3\n4,drop\n5,drop\n",
    );
    let out = p.run(&["run", "--keep-going"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("`a` has 6 values but `b` has 5; they must be paired one to one"),
        "{}",
        out.stderr
    );
    // Validation checks the fields against the table of kinds.
    let p = Project::with_manifest(
        "audits:\n  r:\n    kind: spearman\n    x: x.txt\n    y: y.txt\n    permutations: many\n",
    )
    .file("x.txt", "1 2 3\n")
    .file("y.txt", "1 2 3\n");
    let e = p.validate_err();
    assert!(e.contains("permutations"), "{e}");
    let p = Project::with_manifest("audits:\n  k:\n    kind: agreement\n    a: x.txt\n")
        .file("x.txt", "1 2 3\n");
    let e = p.validate_err();
    assert!(e.contains("`b`"), "{e}");
}

#[test]
fn the_schema_lists_both_kinds_and_their_fields() {
    let p = Project::empty();
    let out = ok(&p, &["schema"]);
    let schema: Value = serde_json::from_str(&out.stdout).unwrap();
    let text = schema.to_string();
    for needle in [
        r#""const":"agreement""#,
        r#""const":"spearman""#,
        "Cohen's kappa",
        "Spearman's rank correlation",
    ] {
        assert!(text.contains(needle), "{needle}");
    }
}
