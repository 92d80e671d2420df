//! `dossier splits`: sizes, hashes and ids, computed by value.

use crate::harness::Project;

const SPLITS: &str = "splits:
  episodes:
    range: [0, 130]
    size: 130
  forget:
    sample: {from: episodes, n: 30, seed: 7}
  retain:
    minus: [episodes, forget]
    disjoint_from: [forget]
    size: 100
  listed:
    ids: [17, 3, 101]
  from_file:
    file: data/ids.txt
  both:
    union: [listed, from_file]
  common:
    intersect: [both, forget]
    subset_of: forget
";

fn project() -> Project {
    Project::with_manifest(SPLITS).file("data/ids.txt", "# held out\n5\n017\n\n3\n")
}

#[test]
fn lists_sizes_and_hashes() {
    let out = project().run(&["splits", "--json"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(v["episodes"]["size"], 130);
    assert_eq!(v["forget"]["size"], 30);
    assert_eq!(v["retain"]["size"], 100);
    assert_eq!(v["listed"]["size"], 3);
    assert_eq!(v["from_file"]["size"], 3);
    assert_eq!(v["both"]["size"], 4);
    // blake3 of the sorted canonical ids joined by newlines: 3, 17, 101.
    assert_eq!(
        v["listed"]["hash"],
        blake3::hash(b"3\n17\n101").to_hex().as_str()
    );
    // `017` in the file is episode 17: the same split as ids 3, 5, 17.
    let same =
        Project::with_manifest("splits:\n  x:\n    ids: [5, 3, 17]\n").run(&["splits", "--json"]);
    let w: serde_json::Value = serde_json::from_str(&same.stdout).unwrap();
    assert_eq!(v["from_file"]["hash"], w["x"]["hash"]);
}

/// The sample is pinned: these ids were computed by `tests/reference/rng_reference.py`
/// (an independent ChaCha20 + Lemire implementation), sampling 30 of 0..130 with seed 7.
#[test]
fn sample_is_golden() {
    let out = project().run(&["splits", "show", "forget"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let ids: Vec<u64> = out.stdout.lines().map(|l| l.parse().unwrap()).collect();
    assert_eq!(ids, GOLDEN_FORGET);
    let again = project().run(&["splits", "show", "forget"]);
    assert_eq!(out.stdout, again.stdout);
}

const GOLDEN_FORGET: [u64; 30] = [
    6, 7, 9, 14, 16, 18, 23, 24, 31, 34, 41, 42, 43, 45, 48, 51, 53, 57, 61, 64, 65, 84, 103, 111,
    119, 120, 122, 125, 126, 128,
];

#[test]
fn another_seed_gives_another_sample() {
    let a = project().run(&["splits", "show", "forget"]).stdout;
    let b = Project::with_manifest(&SPLITS.replace("seed: 7", "seed: 8"))
        .file("data/ids.txt", "5\n")
        .run(&["splits", "show", "forget"])
        .stdout;
    assert_ne!(a, b);
}

#[test]
fn table_output() {
    let out = project().run(&["splits"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let mut lines = out.stdout.lines();
    assert_eq!(
        lines.next().unwrap().split_whitespace().collect::<Vec<_>>(),
        ["name", "size", "blake3"]
    );
    let names: Vec<&str> = lines
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "both",
            "common",
            "episodes",
            "forget",
            "from_file",
            "listed",
            "retain"
        ]
    );
}

#[test]
fn show_unknown_split() {
    let out = project().run(&["splits", "show", "forgot"]);
    assert_eq!(out.code, 1);
    assert_eq!(
        out.stderr,
        "error: unknown split `forgot`\n  = hint: did you mean `forget`?\n\n"
    );
}

#[test]
fn a_split_larger_than_the_cap_is_an_error_not_an_allocation() {
    for range in [
        "[0, 18446744073709551615]",
        "[0, 4000000000]",
        "[5, 10000006]",
    ] {
        let p = Project::with_manifest(&format!("splits:\n  huge:\n    range: {range}\n"));
        let err = p.validate_err();
        assert!(
            err.starts_with("error: `range` of split `huge` holds ")
                && err.contains("ids, more than a split may hold (10000000, and 50000000 for all of a project's splits together)\n --> manifests/main.yaml:3:12"),
            "{range}: {err}"
        );
    }
}
