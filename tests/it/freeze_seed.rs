//! `freeze_seed`: a run's randomness drawn from its preregistration's freeze entry. Before the
//! freeze the run is refused; after it, the command carries the seed anyone can recompute from
//! the ledger line, the freeze enters the key, and `show` and `verify` say the run is provably
//! after its freeze.

use crate::harness::{Project, ok};

const MANIFEST: &str = r#"preregistrations:
  plan:
    title: The plan
    text: prereg/plan.md
runs:
  draw:
    cmd: echo {{ freeze_seed("plan") }} {{ freeze_seed("plan", "bank") }} > {{ outs.o }}
    outs: {o: out/draw.txt}
    status: confirmatory
    prereg: plan
  plain:
    cmd: echo 1 > {{ outs.o }}
    outs: {o: out/plain.txt}
    status: confirmatory
    prereg: plan
"#;

fn project() -> Project {
    Project::with_manifest(MANIFEST).file("prereg/plan.md", "# The plan\n")
}

/// The documented derivation, by Python from the ledger's first line.
fn python_seed(ledger_line: &str, salt: &str) -> u64 {
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import hashlib,sys; h=hashlib.sha256(sys.argv[1].encode()).hexdigest(); d=hashlib.sha256(b'dossier-freeze-seed-v1\\0'+h.encode()+b'\\0'+sys.argv[2].encode()).digest(); print(int.from_bytes(d[:8],'big')>>1)",
            ledger_line,
            salt,
        ])
        .output()
        .expect("python3");
    String::from_utf8(out.stdout)
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

#[test]
fn a_run_drawing_on_its_freeze_is_refused_before_it_and_provably_after_it_once_run() {
    let p = project();
    // Validation passes before the freeze; the run does not.
    ok(&p, &["validate"]);
    let out = p.run(&["run", "draw"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains(
            "run `draw` uses `freeze_seed(\"plan\")`, but preregistration `plan` is not frozen"
        ),
        "{}",
        out.stderr
    );
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["run"]);
    let ledger = std::fs::read_to_string(p.join("dossier.ledger")).unwrap();
    let first = ledger.lines().next().unwrap();
    let want = format!(
        "{} {}\n",
        python_seed(first, ""),
        python_seed(first, "bank")
    );
    assert_eq!(
        std::fs::read_to_string(p.join("out/draw.txt")).unwrap(),
        want
    );
    // `show` says which run is provably after its freeze, and why not the other.
    let shown = ok(&p, &["show", "draw"]).stdout;
    assert!(
        shown.contains("  provably after its freeze: yes: its command, as executed at "),
        "{shown}"
    );
    let shown = ok(&p, &["show", "plain"]).stdout;
    assert!(
        shown.contains(
            "  provably after its freeze: no: its command does not use `freeze_seed(\"plan\")`"
        ),
        "{shown}"
    );
    // The release says the same.
    let archive = p.join("release.tar");
    ok(&p, &["pack", "--out", archive.to_str().unwrap()]);
    let out = ok(&p, &["verify", archive.to_str().unwrap(), "--json"]);
    assert!(
        out.stderr
            .contains("provably after their freeze: 1 of 2 confirmatory runs")
            && out.stderr.contains(
                "  not provably: plain: its command does not use `freeze_seed(\"plan\")`"
            ),
        "{}",
        out.stderr
    );
    let report: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    let draw = &report["after_freeze"][0];
    assert_eq!(
        (draw["stage"].as_str(), draw["provable"].as_bool()),
        (Some("draw"), Some(true))
    );
}

#[test]
fn the_freeze_entry_is_part_of_the_key_and_an_unknown_preregistration_is_named() {
    let p =
        Project::with_manifest(&MANIFEST.replace("freeze_seed(\"plan\")", "freeze_seed(\"plam\")"))
            .file("prereg/plan.md", "# The plan\n");
    let out = p.run(&["validate"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("`freeze_seed`: unknown preregistration `plam`")
            && out.stderr.contains("plan"),
        "{}",
        out.stderr
    );
    // The key: the same command over another freeze entry is another key.
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["run"]);
    let lock = |p: &Project| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p.join("dossier.lock")).unwrap()).unwrap()
    };
    let key = lock(&p)["stages"]["draw"]["key"].clone();
    let q = project();
    ok(&q, &["freeze", "plan", "--yes"]);
    ok(&q, &["run"]);
    assert_ne!(
        lock(&q)["stages"]["draw"]["key"],
        key,
        "two freezes, one key"
    );
    assert_eq!(
        lock(&q)["stages"]["plain"]["key"],
        lock(&p)["stages"]["plain"]["key"]
    );
}
