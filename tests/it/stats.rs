//! `dossier stats KIND ... [--json]`: the audit statistics on inline numbers, through the real
//! binary. Reference values come from tests/reference/stats_reference.py (scipy, statsmodels,
//! numpy, scikit-learn, and a replay of the seeded draws with an independent ChaCha20); each
//! test names the section it took its numbers from.

use serde_json::Value;

use crate::harness::{Output, Project};

fn stats(p: &Project, args: &[&str]) -> Output {
    let mut all = vec!["stats"];
    all.extend_from_slice(args);
    p.run(&all)
}

/// Runs a stats command that must succeed with `--json`; returns the parsed result.
fn json(p: &Project, args: &[&str]) -> Value {
    let mut all = args.to_vec();
    all.push("--json");
    let out = stats(p, &all);
    assert_eq!(out.code, 0, "{args:?}\nstderr:\n{}", out.stderr);
    assert!(out.stderr.is_empty(), "{}", out.stderr);
    serde_json::from_str(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", out.stdout))
}

/// Runs a stats command that must fail with `code`; returns stderr.
fn fails(p: &Project, args: &[&str], code: i32) -> String {
    crate::harness::stats_fails(p, args, code)
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

/// The paper's hardware trial table: success k/20 and its Wilson 95% CI, as printed.
#[test]
fn wilson_reproduces_the_hardware_table() {
    let p = Project::empty();
    for (k, lo, hi) in [
        (18, 0.70, 0.97),
        (5, 0.11, 0.47),
        (2, 0.03, 0.30),
        (20, 0.84, 1.0),
    ] {
        let k_arg = k.to_string();
        let v = json(&p, &["wilson", "--successes", &k_arg, "--trials", "20"]);
        assert_eq!(
            (round2(f(&v, "lo")), round2(f(&v, "hi"))),
            (lo, hi),
            "{k}/20"
        );
        assert_eq!(f(&v, "estimate"), k as f64 / 20.0);
        assert_eq!(f(&v, "level"), 0.95);
        assert_eq!(v["successes"], k);
        assert_eq!(v["trials"], 20);
    }
}

/// statsmodels proportion_confint(18, 20, 0.05, method="wilson") (section `wilson`); the
/// JSON fields come in the documented order.
#[test]
fn wilson_json_is_exact_and_ordered() {
    let p = Project::empty();
    let out = stats(
        &p,
        &["wilson", "--successes", "18", "--trials", "20", "--json"],
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let keys: Vec<&str> = out
        .stdout
        .lines()
        .filter_map(|l| l.trim().strip_prefix('"')?.split('"').next())
        .collect();
    assert_eq!(
        keys,
        ["estimate", "lo", "hi", "level", "successes", "trials"]
    );
    let v: Value = serde_json::from_str(&out.stdout).unwrap();
    assert!((f(&v, "lo") - 0.6989663547715127).abs() < 1e-12);
    assert!((f(&v, "hi") - 0.9721335187862318).abs() < 1e-12);
}

/// The paper's table: (2, 0) → 0.500, (3, 1) → 0.625, (12, 1) → 0.0034 (scipy binomtest
/// gives 0.00341796875; section `mcnemar`).
#[test]
fn exact_mcnemar_from_counts_and_from_paired_vectors() {
    let p = Project::empty();
    for (b, c, want) in [(2, 0, 0.5), (3, 1, 0.625), (12, 1, 0.00341796875)] {
        let v = json(
            &p,
            &["mcnemar", "--b", &b.to_string(), "--c", &c.to_string()],
        );
        assert_eq!(v, serde_json::json!({"b": b, "c": c, "p": want}));
    }
    // Trials where the reference succeeded and the condition failed count toward b.
    let v = json(
        &p,
        &[
            "mcnemar",
            "--condition",
            "1,0,0,1,1,0",
            "--reference",
            "1,1,1,1,0,1",
        ],
    );
    assert_eq!((v["b"].as_u64(), v["c"].as_u64()), (Some(3), Some(1)));
    assert_eq!(f(&v, "p"), 0.625);
}

/// The PushT gate seeds: scipy.stats.ttest_ind(a, b, equal_var=False) → t =
/// 3.7845467904776506, df = 4.230831453332457, p = 0.017471415095697756 (section `welch`); the
/// paper prints t ≈ 3.78, p ≈ 0.018.
#[test]
fn welch_reproduces_the_pusht_gate() {
    let p = Project::empty();
    let v = json(
        &p,
        &[
            "welch",
            "--a",
            "75.6,76.0,70.4,64.4,76.8",
            "--b",
            "52.4, 58.0, 63.2",
        ],
    );
    assert!((f(&v, "t") - 3.7845467904776506).abs() < 1e-12);
    assert!((f(&v, "df") - 4.230831453332457).abs() < 1e-10);
    assert!((f(&v, "p") - 0.017471415095697756).abs() < 1e-9);
    assert!((f(&v, "p") - 0.018).abs() < 0.001);
    assert_eq!(f(&v, "mean_a"), 72.64);
    assert!((f(&v, "sd_b") - 5.40123442680776).abs() < 1e-12);
    let out = stats(
        &p,
        &[
            "welch",
            "--a",
            "75.6,76.0,70.4,64.4,76.8",
            "--b",
            "52.4,58.0,63.2",
        ],
    );
    assert_eq!(
        out.stdout,
        "mean 72.64 (sd 5.251, n 5) vs 57.87 (sd 5.401, n 3): Welch t = 3.785, df = 4.231, p = 0.01747\n"
    );
}

/// scipy.stats.combine_pvalues([0.01, 0.2, 0.3, 0.04], method="stouffer") (section
/// `stouffer`), with the list in a file, whitespace-separated.
#[test]
fn stouffer_from_a_file() {
    let p = Project::empty().file("p.txt", "0.01 0.2\n0.3\t0.04\n");
    let v = json(&p, &["stouffer", "--p", "@p.txt"]);
    assert!((f(&v, "z") - 2.7215278457869827).abs() < 1e-12);
    // statrs' normal quantile agrees with scipy's to about 1e-12 relative.
    assert!((f(&v, "p") - 0.0032490455152471517).abs() < 1e-10 * 0.0032490455152471517);
    assert_eq!(v["k"], 4);
}

/// The example with ties of section `auc` (losses, lower is member-like).
const MEMBERS: &str = "0.12, 0.30, 0.30, 0.05, 0.41, 0.22, 0.30, 0.18, 0.09, 0.27, 0.33, 0.15";
const NONMEMBERS: &str = "[0.30, 0.44, 0.52, 0.27, 0.61, 0.38, 0.30, 0.47, 0.22, 0.58]";

fn auc_project() -> Project {
    Project::empty()
        .file("m.txt", MEMBERS)
        .file("n.json", NONMEMBERS)
}

/// sklearn.metrics.roc_auc_score([1]*12 + [0]*10, -scores) = 0.8333333333333334; without
/// `--bootstrap` the interval is null.
#[test]
fn auc_matches_sklearn_on_ties_and_has_null_interval_without_bootstrap() {
    let p = auc_project();
    let v = json(
        &p,
        &[
            "auc",
            "--members",
            "@m.txt",
            "--nonmembers",
            "@n.json",
            "--lower-is-member",
        ],
    );
    assert_eq!(f(&v, "auc"), 0.8333333333333334);
    assert!(v["lo"].is_null() && v["hi"].is_null());
    assert_eq!(
        (v["n_members"].as_u64(), v["n_nonmembers"].as_u64()),
        (Some(12), Some(10))
    );
    let v = json(
        &p,
        &["auc", "--members", "@m.txt", "--nonmembers", "@n.json"],
    );
    assert_eq!(f(&v, "auc"), 0.16666666666666666);
}

/// Section `auc` replays dossier's documented draw order (stream r for resample r, members
/// first) with its own ChaCha20, scores every resample with sklearn and takes numpy.quantile:
/// 200 resamples, seed 7 → [0.6623958333333333, 0.9544791666666668].
#[test]
fn auc_bootstrap_matches_the_python_replay_bit_for_bit() {
    let p = auc_project();
    let args = [
        "auc",
        "--members",
        "@m.txt",
        "--nonmembers",
        "@n.json",
        "--lower-is-member",
        "--bootstrap",
        "200",
        "--seed",
        "7",
        "--level",
        "0.95",
    ];
    let v = json(&p, &args);
    assert_eq!(f(&v, "lo"), 0.6623958333333333);
    assert_eq!(f(&v, "hi"), 0.9544791666666668);
    assert!(f(&v, "lo") <= f(&v, "auc") && f(&v, "auc") <= f(&v, "hi"));
    assert_eq!(
        (v["resamples"].as_u64(), v["seed"].as_u64()),
        (Some(200), Some(7))
    );
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let p = auc_project();
    let run = |seed: &str| {
        let out = stats(
            &p,
            &[
                "--json",
                "auc",
                "--members",
                "@m.txt",
                "--nonmembers",
                "@n.json",
                "--bootstrap",
                "500",
                "--seed",
                seed,
            ],
        );
        assert_eq!(out.code, 0, "{}", out.stderr);
        out.stdout
    };
    assert_eq!(run("3"), run("3"));
    assert_ne!(run("3"), run("4"));
    let perm = |seed: &str| {
        stats(
            &p,
            &[
                "permutation",
                "--members",
                "@m.txt",
                "--nonmembers",
                "@n.json",
                "--permutations",
                "300",
                "--seed",
                seed,
                "--json",
            ],
        )
        .stdout
    };
    assert_eq!(perm("1"), perm("1"));
    assert_ne!(perm("1"), perm("2"));
}

/// The paper's Proposition 1 through the CLI: exp() of every score (strictly increasing)
/// leaves the AUC, its interval and the permutation p unchanged.
#[test]
fn auc_is_unchanged_by_a_strictly_increasing_transform() {
    let parse = |s: &str| -> Vec<f64> {
        s.trim_matches(|c| c == '[' || c == ']')
            .split(',')
            .map(|x| x.trim().parse().unwrap())
            .collect()
    };
    let exp = |xs: Vec<f64>| {
        xs.iter()
            .map(|x: &f64| format!("{:?}", (10.0 * x).exp()))
            .collect::<Vec<_>>()
            .join(",")
    };
    let p = auc_project()
        .file("em.txt", &exp(parse(MEMBERS)))
        .file("en.txt", &exp(parse(NONMEMBERS)));
    for kind in ["auc", "permutation"] {
        let run = |m: &str, n: &str| {
            let mut args = vec![kind, "--members", m, "--nonmembers", n, "--lower-is-member"];
            if kind == "auc" {
                args.extend(["--bootstrap", "300", "--seed", "5"]);
            } else {
                args.extend(["--permutations", "300", "--seed", "5"]);
            }
            json(&p, &args)
        };
        assert_eq!(
            run("@m.txt", "@n.json"),
            run("@em.txt", "@en.txt"),
            "{kind}"
        );
    }
}

/// Section `auc`: 199 permutations, seed 3 → observed AUC 0.8333…, p = 0.01.
#[test]
fn permutation_matches_the_python_replay() {
    let p = auc_project();
    let v = json(
        &p,
        &[
            "permutation",
            "--members",
            "@m.txt",
            "--nonmembers",
            "@n.json",
            "--lower-is-member",
            "--permutations",
            "199",
            "--seed",
            "3",
        ],
    );
    assert_eq!(f(&v, "auc"), 0.8333333333333334);
    assert_eq!(f(&v, "p"), 0.01);
    assert!((f(&v, "band_lo") - 0.24145833333333333).abs() < 1e-15);
    assert!((f(&v, "band_hi") - 0.7545833333333333).abs() < 1e-15);
}

/// Section `conformal`: the 19-replica fleet it prints, and a candidate more atypical than
/// every replica (score 71.149…) → the attainable minimum p = 1/20 = 0.05, rejected.
const FLEET: &str = "[[1.8, 0.0, 0.0], [1.861803, 0.082843, 0.036603], [1.823607, 0.165686, 0.023205], [1.88541, 0.048528, 0.009808], [1.847214, 0.131371, 0.04641], [1.809017, 0.014214, 0.033013], [1.87082, 0.097057, 0.019615], [1.832624, 0.1799, 0.006218], [1.894427, 0.062742, 0.04282], [1.856231, 0.145585, 0.029423], [1.818034, 0.028428, 0.016026], [1.879837, 0.111271, 0.002628], [1.841641, 0.194114, 0.039231], [1.803444, 0.076956, 0.025833], [1.865248, 0.159799, 0.012436], [1.827051, 0.042642, 0.049038], [1.888854, 0.125485, 0.035641], [1.850658, 0.008328, 0.022243], [1.812461, 0.09117, 0.008846]]";
const FLEET_LOO: [f64; 19] = [
    1.7754688221991595,
    0.8605753620296954,
    1.2969557235038063,
    1.418627887019679,
    1.6137485553592588,
    1.4155350380085836,
    0.8686050076711289,
    1.5825692728640417,
    1.7923678658946827,
    0.9182395052777951,
    1.1392997239910876,
    1.5545018177666092,
    1.8884897434499104,
    1.5212696434018818,
    1.1833951242479306,
    1.8380253396647535,
    1.557566916185785,
    1.5346972921942612,
    1.1683042525810623,
];

#[test]
fn conformal_candidate_beyond_all_19_replicas_gets_p_005() {
    let p = Project::empty().file("fleet.json", FLEET);
    let v = json(
        &p,
        &[
            "conformal",
            "--replicas",
            "@fleet.json",
            "--candidate",
            "4.0,1.54,0.34",
        ],
    );
    assert_eq!(f(&v, "p"), 0.05);
    assert_eq!(v["reject"], true);
    assert_eq!(v["K"], 19);
    assert!((f(&v, "score") - 71.14906220305338).abs() < 1e-10);
    let scores = v["replica_scores"].as_array().unwrap();
    for (got, want) in scores.iter().zip(FLEET_LOO) {
        assert!(
            (got.as_f64().unwrap() - want).abs() < 1e-12,
            "{got} vs {want}"
        );
    }
    // A typical candidate (score 0.2748…, below every replica) → p = 1, not rejected.
    let v = json(
        &p,
        &[
            "conformal",
            "--replicas",
            "@fleet.json",
            "--candidate",
            "1.85,0.1,0.02",
            "--alpha",
            "0.1",
        ],
    );
    assert!((f(&v, "score") - 0.2748425038872379).abs() < 1e-12);
    assert_eq!((f(&v, "p"), &v["reject"]), (1.0, &Value::Bool(false)));
}

#[test]
fn conformal_zero_sd_coordinate_gives_null_with_a_reason() {
    let p = Project::empty();
    let v = json(
        &p,
        &[
            "conformal",
            "--replicas",
            "[[1, 2], [1, 3], [1, 5]]",
            "--candidate",
            "1, 4",
        ],
    );
    assert!(v["p"].is_null() && v["score"].is_null() && v["reject"].is_null());
    assert_eq!(
        v["reason"],
        "coordinate 0 has zero SD across the 3 replicas"
    );
}

/// numpy: mean, std(ddof=1), min, max, median of the gate seeds (section `welch`).
#[test]
fn summary_of_a_list() {
    let p = Project::empty();
    let v = json(&p, &["summary", "--values", "75.6 76.0 70.4 64.4 76.8"]);
    assert_eq!(v["n"], 5);
    assert_eq!(f(&v, "mean"), 72.64);
    assert!((f(&v, "sd") - 5.250523783395325).abs() < 1e-12);
    assert_eq!(
        (f(&v, "min"), f(&v, "max"), f(&v, "median")),
        (64.4, 76.8, 75.6)
    );
}

#[test]
fn json_flag_goes_before_or_after_the_kind() {
    let p = Project::empty();
    let before = stats(&p, &["--json", "mcnemar", "--b", "3", "--c", "1"]);
    let after = stats(&p, &["mcnemar", "--b", "3", "--c", "1", "--json"]);
    assert_eq!(before.code, 0, "{}", before.stderr);
    assert_eq!(before.stdout, after.stdout);
    let human = stats(&p, &["mcnemar", "--b", "3", "--c", "1"]);
    assert_eq!(human.stdout, "b = 3, c = 1, exact McNemar p = 0.625\n");
}

/// Scores artifacts work as lists: a JSON `scores` object, a CSV (per-frame losses averaged
/// per episode) and a `.npy` array.
#[test]
fn lists_from_scores_artifacts() {
    let npy = {
        let header = "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }";
        let mut h = header.as_bytes().to_vec();
        while !(10 + h.len() + 1).is_multiple_of(64) {
            h.push(b' ');
        }
        h.push(b'\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(h.len() as u16).to_le_bytes());
        out.extend_from_slice(&h);
        for x in [0.5f64, 0.9] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    };
    let p = Project::empty()
        .file("m.json", r#"{"scores": {"1": 0.1, "2": 0.2, "3": 0.6}}"#)
        .file("n.csv", "episode,frame,loss\n7,0,0.4\n7,1,0.6\n8,0,0.3\n");
    std::fs::write(p.join("n.npy"), npy).unwrap();
    // Non-members from the CSV average to 0.5 (episode 7) and 0.3 (episode 8).
    let v = json(
        &p,
        &["auc", "--members", "@m.json", "--nonmembers", "@n.csv"],
    );
    assert_eq!(f(&v, "auc"), 2.0 / 6.0);
    // From the .npy: 0.5 and 0.9; only member 0.6 beats one of them.
    let v = json(
        &p,
        &["auc", "--members", "@m.json", "--nonmembers", "@n.npy"],
    );
    assert_eq!(f(&v, "auc"), 1.0 / 6.0);
}

#[test]
fn malformed_input_is_a_clear_error_never_a_panic() {
    let p = Project::empty()
        .file("bad.json", "[[1, 2],\n [3, x]]")
        .file("bad.csv", "episode,score\n1,0.5\n2,oops\n")
        .file("bad.npy", "\u{93}NUMPY nonsense")
        .file("bad.txt", "1, 2\n3,,4\n");
    let e = fails(&p, &["welch", "--a", "1,2,abc", "--b", "1,2"], 2);
    assert_eq!(
        e,
        "error: `--a`:1:5: expected a finite number, found `abc`\n"
    );
    let e = fails(&p, &["summary", "--values", "@missing.txt"], 2);
    assert!(
        e.starts_with("error: `--values`: cannot read `missing.txt`: "),
        "{e}"
    );
    let e = fails(&p, &["summary", "--values", "@bad.txt"], 1);
    assert_eq!(
        e,
        "error: `bad.txt`:2:3: expected a number before this comma, found none\n"
    );
    let e = fails(
        &p,
        &["conformal", "--replicas", "@bad.json", "--candidate", "1,2"],
        1,
    );
    assert_eq!(e, "error: `bad.json`:2:6: expected value\n");
    let e = fails(&p, &["summary", "--values", "@bad.csv"], 1);
    assert_eq!(
        e,
        "error: `bad.csv`: row 2 (line 3): column `score`: expected a finite number, found `oops`\n"
    );
    let e = fails(&p, &["summary", "--values", "@bad.npy"], 1);
    assert!(e.starts_with("error: `bad.npy`: header: "), "{e}");
    let e = fails(&p, &["wilson", "--successes", "21", "--trials", "20"], 2);
    assert_eq!(e, "error: successes (21) exceed trials (20)\n");
    let e = fails(
        &p,
        &[
            "wilson",
            "--successes",
            "1",
            "--trials",
            "2",
            "--level",
            "95",
        ],
        2,
    );
    assert_eq!(
        e,
        "error: `level` must lie strictly between 0 and 1, got 95\n"
    );
    let e = fails(&p, &["welch", "--a", "1", "--b", "1,2"], 2);
    assert_eq!(e, "error: `a` needs at least 2 values, got 1\n");
    let e = fails(
        &p,
        &["mcnemar", "--condition", "1,0", "--reference", "1"],
        2,
    );
    assert!(e.contains("must be paired one to one"), "{e}");
    fails(&p, &["auc", "--members", "", "--nonmembers", "1"], 2);
    fails(
        &p,
        &["auc", "--members", "1", "--nonmembers", "2", "--seed", "1"],
        2,
    );
    fails(&p, &["mcnemar", "--b", "1"], 2);
    fails(&p, &["kolmogorov"], 2);
    fails(&p, &["stouffer", "--p", "0.5,1"], 2);
    // Regression: b + c overflowed and panicked; an absurd resample count must be refused
    // before anything is allocated for it.
    let e = fails(
        &p,
        &["mcnemar", "--b", "18446744073709551615", "--c", "1"],
        2,
    );
    assert!(e.contains("overflows"), "{e}");
    let e = fails(
        &p,
        &[
            "auc",
            "--members",
            "1",
            "--nonmembers",
            "2",
            "--bootstrap",
            "100000000000",
            "--seed",
            "1",
        ],
        2,
    );
    assert!(e.contains("more than the 10000000 one call takes"), "{e}");
    fails(
        &p,
        &[
            "auc",
            "--members",
            "1",
            "--nonmembers",
            "2",
            "--bootstrap",
            "0",
            "--seed",
            "1",
        ],
        2,
    );
}

/// A list may start with a negative number, comma- or space-separated, for every list option
/// of every kind (clap read `-0.71,...` as an unknown flag).
#[test]
fn lists_may_start_with_a_negative_number() {
    let p = Project::empty();
    for (a, b) in [("-0.71,1.74", "-2,-1.5,-3"), ("-0.71 1.74", "-2 -1.5 -3")] {
        let v = json(&p, &["welch", "--a", a, "--b", b]);
        assert_eq!(f(&v, "mean_a"), (-0.71 + 1.74) / 2.0);
        assert_eq!(f(&v, "mean_b"), -6.5 / 3.0);
    }
    let v = json(&p, &["summary", "--values", "-1,2,3"]);
    assert_eq!((f(&v, "min"), f(&v, "mean")), (-1.0, 4.0 / 3.0));
    let v = json(&p, &["summary", "--values", "-1 2 3"]);
    assert_eq!(f(&v, "min"), -1.0);
    // Member scores -1 and 3 against non-members -2 and 0: 3 of 4 pairs favour members.
    let v = json(&p, &["auc", "--members", "-1,3", "--nonmembers", "-2 0"]);
    assert_eq!(f(&v, "auc"), 0.75);
    let v = json(
        &p,
        &[
            "permutation",
            "--members",
            "-1,3",
            "--nonmembers",
            "-2,0",
            "--permutations",
            "9",
            "--seed",
            "1",
        ],
    );
    assert_eq!(f(&v, "auc"), 0.75);
    // A negative "one-sided p" is refused by the statistic, not by the command line.
    let e = fails(&p, &["stouffer", "--p", "-0.5,0.5"], 2);
    assert_eq!(
        e,
        "error: `p` must lie strictly between 0 and 1, got -0.5 at position 0\n"
    );
    let e = fails(
        &p,
        &["mcnemar", "--condition", "-1,0", "--reference", "1,0"],
        2,
    );
    assert_eq!(
        e,
        "error: `condition` must be 0 or 1, got -1 at position 0\n"
    );
    let v = json(
        &p,
        &[
            "conformal",
            "--replicas",
            "[[-1, 2], [0, 3], [1, 5]]",
            "--candidate",
            "-4,1",
        ],
    );
    assert!(f(&v, "score") > 0.0, "{v}");
}

/// `dossier stats quantiles`: numpy's default (linear) interpolation. Reference:
/// `numpy.percentile(xs, [5, 25, 50, 75, 95, 10, 90])` on these eight numbers
/// (stats_reference.py, `quantile_summary`, which prints the same with `numpy.quantile`).
#[test]
fn quantiles_match_numpy_percentile() {
    let p = Project::empty();
    let xs = "3.1,0.4,2.2,9.7,5.5,1.0,7.3,4.4";
    let v = json(&p, &["quantiles", "--values", xs, "--levels", "0.1,0.9"]);
    assert_eq!(v["n"], 8);
    let numpy = [
        ("q05", 0.6100000000000001),
        ("q25", 1.9000000000000001),
        ("q50", 3.75),
        ("q75", 5.95),
        ("q95", 8.859999999999998),
    ];
    for (key, want) in numpy {
        assert!((f(&v, key) - want).abs() < 1e-12, "{key}: {v}");
    }
    let text = stats(&p, &["quantiles", "--values", xs, "--levels", "0.1,0.9"]);
    assert_eq!(text.code, 0, "{}", text.stderr);
    assert!(
        text.stdout.contains("q(0.1) 0.82, q(0.9) 8.02"),
        "{}",
        text.stdout
    );
    let err = fails(&p, &["quantiles", "--values", xs, "--levels", "1.5"], 2);
    assert!(err.contains("1.5"), "{err}");
}
