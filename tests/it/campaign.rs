//! The example campaign, reduced: the repository's own manifests with smaller matrices (8
//! retrains instead of 19, shorter training), run end to end in a temporary project with the
//! real `toybc` binary — freeze, amendment, run, blind sheet sealed and recorded, invalidation,
//! run again, unseal, as `examples/toybc/history.sh` made the shipped history — checking that
//! every audit has a result, every table renders without a placeholder and compiles with
//! pdflatex, the predictions are evaluated and the ledger rules find nothing but the reduced
//! sample.
//!
//! The manifests are transformed by exact text replacements that must each apply, so a change
//! to the shipped campaign that this reduction no longer fits fails here instead of silently
//! testing something else.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::harness::{Output, Project};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Builds `toybc` (release, its own workspace, into this one's target directory) and returns
/// its path.
fn toybc() -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target"));
    let status = Command::new(cargo)
        .args(["build", "--release", "--locked", "--quiet"])
        .args([
            "--manifest-path",
            "examples/toybc/Cargo.toml",
            "--target-dir",
        ])
        .arg(&target)
        .current_dir(repo())
        .status()
        .expect("run cargo");
    assert!(status.success(), "cargo build of examples/toybc failed");
    let bin = target.join("release/toybc");
    assert!(bin.is_file(), "`{}` was not built", bin.display());
    bin
}

/// `text` with `from` replaced by `to`, which must occur exactly `times` times.
fn replace(text: &str, from: &str, to: &str, times: usize) -> String {
    assert_eq!(
        text.matches(from).count(),
        times,
        "the reduction expects `{from}` {times} time(s) in the shipped manifests"
    );
    text.replace(from, to)
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(repo().join(rel)).unwrap_or_else(|e| panic!("read `{rel}`: {e}"))
}

/// The fleet of the reduced campaign: retrains 1-8; floor 1-2, null 1-3, all 8 replicas.
fn reduced_act(bin: &Path) -> String {
    let s = read("manifests/act.yaml");
    let build = format!(
        "cmd: 'mkdir -p target/release && cp \"{}\" target/release/toybc'",
        bin.display()
    );
    let s = replace(
        &s,
        "cmd: >-\n      TOYBC_FREEZE_SEED={{ freeze_seed(\"act-c50\") }}\n      cargo build --release --locked --quiet --manifest-path examples/toybc/Cargo.toml\n      --target-dir target",
        &build,
        1,
    );
    let s = replace(
        &s,
        "matrix: {seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}",
        "matrix: {seed: [1, 2, 3, 4, 5, 6, 7, 8]}",
        1,
    );
    let s = replace(
        &s,
        "  theta0:\n    matrix: {seed: [1, 2, 3]}",
        "  theta0:\n    matrix: {seed: [1, 2]}",
        1,
    );
    let s = replace(&s, "params: {steps: 2000}", "params: {steps: 300}", 2);
    let s = replace(
        &s,
        "  losses-retrain:\n    matrix: {seed: [1, 2, 3, 4, 5]}",
        "  losses-retrain:\n    matrix: {seed: [1, 2, 3]}",
        1,
    );
    let s = replace(
        &s,
        "  bank-retrain:\n    matrix: {seed: [1, 2, 3]}",
        "  bank-retrain:\n    matrix: {seed: [1, 2]}",
        1,
    );
    let s = replace(
        &s,
        "  losses-fleet:\n    matrix: {seed: [6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}",
        "  losses-fleet:\n    matrix: {seed: [4, 5, 6, 7, 8]}",
        1,
    );
    replace(
        &s,
        "  bank-fleet:\n    matrix: {seed: [4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}",
        "  bank-fleet:\n    matrix: {seed: [3, 4, 5, 6, 7, 8]}",
        1,
    )
}

/// The conformal audits of the reduced fleet, written by the same generator as the shipped
/// `manifests/conformal.yaml` (which must be what the generator writes at full size).
fn reduced_conformal() -> String {
    conformal(&["--fleet", "8", "--null", "3", "--floor", "2"])
}

fn conformal(args: &[&str]) -> String {
    let out = Command::new("python3")
        .arg(repo().join("examples/toybc/conformal.py"))
        .args(args)
        .output()
        .expect("python3 runs examples/toybc/conformal.py");
    assert!(
        out.status.success(),
        "conformal.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn the_shipped_conformal_manifest_is_what_its_generator_writes() {
    assert_eq!(read("manifests/conformal.yaml"), conformal(&[]));
}

fn reduced_project(bin: &Path) -> Project {
    let mut p = Project::empty()
        .file("dossier.yaml", &read("dossier.yaml"))
        .file("manifests/act.yaml", &reduced_act(bin))
        .file("manifests/conformal.yaml", &reduced_conformal());
    for rel in [
        "manifests/splits.yaml",
        "manifests/prereg.yaml",
        "manifests/audits.yaml",
        "manifests/tables.yaml",
        "prereg/act-c50.md",
        "prereg/amendment-feasibility-gate.md",
        "templates/evidence-ladder.tex.j2",
        "paper/templates/exhibit.tex.j2",
        // The program's source: frozen with the preregistration, declared by the build.
        "examples/toybc/Cargo.toml",
        "examples/toybc/Cargo.lock",
    ] {
        p = p.file(rel, &read(rel));
    }
    for entry in std::fs::read_dir(repo().join("examples/toybc/src")).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let rel = format!("examples/toybc/src/{name}");
        p = p.file(&rel, &read(&rel));
    }
    p
}

fn ok(p: &Project, args: &[&str]) -> Output {
    let out = p.run(args);
    assert_eq!(
        out.code, 0,
        "dossier {args:?} failed\nstdout:\n{}\nstderr:\n{}",
        out.stdout, out.stderr
    );
    out
}

#[test]
fn the_reduced_example_campaign_runs_end_to_end() {
    let bin = toybc();
    let p = reduced_project(&bin);
    let validated = ok(&p, &["validate"]).stdout;
    // "ok: N stages (R runs, A audits, T tables), ..."
    let count = |word: &str| -> usize {
        let before = validated.split(&format!(" {word}")).next().unwrap();
        before
            .rsplit(|c: char| !c.is_ascii_digit())
            .next()
            .unwrap()
            .parse()
            .unwrap_or_else(|_| panic!("no `{word}` count in {validated}"))
    };
    let (audits, tables) = (count("audits"), count("tables"));

    ok(&p, &["freeze", "act-c50", "--yes"]);
    ok(&p, &["freeze", "feasibility-gate", "--yes"]);
    ok(&p, &["run", "rollouts", "-j", "2", "-q"]);
    // The blind scoring sheet and its sealed map, as the shipped campaign made them.
    let path = |rel: &str| p.join(rel).display().to_string();
    let blind = Command::new(&bin)
        .args(["blind", "--trials"])
        .args(["ceiling", "theta0", "r200"].map(|c| path(&format!("runs/rollouts/{c}.csv"))))
        .args(["--conditions", "ceiling", "theta0", "r200", "--seed", "1"])
        .args(["--out", &path("data/trials.csv")])
        .args(["--map", &path("secret/trial-map.json")])
        .status()
        .unwrap();
    assert!(blind.success());
    ok(&p, &["seal", "trial-map"]);
    ok(&p, &["record", "trials"]);
    ok(&p, &["run", "-j", "2", "-q", "--strict"]);
    ok(&p, &["freeze", "lr-sweep", "--yes"]);
    let rerun = ok(&p, &["run", "-j", "2", "--strict"]);
    assert!(
        rerun.stderr.contains("lr-cliff-table"),
        "the invalidation re-renders the exhibit: {}",
        rerun.stderr
    );
    // The blind work is done: the map is opened, its nonce published in the ledger.
    ok(&p, &["unseal", "trial-map"]);
    let after = ok(&p, &["run", "-j", "2", "--strict"]);
    assert!(after.stderr.contains("0 ran"), "{}", after.stderr);

    // Every audit has a result; the joint test saw all eight replicas.
    let results = std::fs::read_dir(p.join("results/audits"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "json")
        })
        .count();
    assert_eq!(results, audits, "one result per audit");
    let joint: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(p.join("results/audits/joint.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(joint["K"], 8, "{joint}");

    // Every table rendered, with no placeholder, and the statuses marked as the ledger says.
    let rendered: Vec<PathBuf> = std::fs::read_dir(p.join("paper/tables"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|f| f.extension().is_some_and(|x| x == "tex"))
        .collect();
    assert_eq!(rendered.len(), tables, "{rendered:?}");
    let latex = crate::tables::pdflatex();
    let build = tempfile::tempdir().unwrap();
    for f in &rendered {
        let tex = std::fs::read_to_string(f).unwrap();
        assert!(
            !tex.contains("??"),
            "placeholder in `{}`:\n{tex}",
            f.display()
        );
        assert!(
            !tex.contains("refused"),
            "refusal in `{}`:\n{tex}",
            f.display()
        );
        if latex.is_some() {
            let name = f.file_stem().unwrap().to_str().unwrap();
            if let Err(log) = crate::tables::compile(build.path(), name, &tex) {
                panic!("`{name}` does not compile:\n{tex}\n--- log ---\n{log}");
            }
        }
    }
    let cliff = std::fs::read_to_string(p.join("paper/tables/lr-cliff.tex")).unwrap();
    assert!(
        cliff.contains("$^{\\S}$"),
        "invalidated cells marked:\n{cliff}"
    );
    let two_axis = std::fs::read_to_string(p.join("paper/tables/two-axis.tex")).unwrap();
    let row = |label: &str| {
        two_axis
            .lines()
            .find(|l| l.contains(label))
            .unwrap_or_else(|| panic!("no `{label}` row:\n{two_axis}"))
    };
    assert!(
        row("redirect (R200)").contains("$^\\ddagger$"),
        "amended:\n{two_axis}"
    );
    assert!(
        !row("FT (B200)").contains("dagger"),
        "confirmatory:\n{two_axis}"
    );

    // The predictions were evaluated (whatever the reduced campaign measured).
    let predictions = std::fs::read_to_string(p.join("paper/tables/predictions.tex")).unwrap();
    assert!(!predictions.contains("Not evaluated"), "{predictions}");

    // The rules find nothing but the smaller sample than the preregistration planned: a
    // finding (exit 1).
    let rules = p.run(&["ledger", "rules", "--json"]);
    assert_eq!(rules.code, 1, "{}", rules.stderr);
    let rules: serde_json::Value = serde_json::from_str(&rules.stdout).unwrap();
    let findings = rules["findings"].as_array().unwrap();
    assert!(findings.iter().all(|f| f["rule"] == "R7"), "{findings:#?}");
    assert!(
        findings
            .iter()
            .any(|f| f["message"].as_str().is_some_and(|m| m.contains("retrain"))),
        "the reduced fleet is reported against the plan: {findings:#?}"
    );

    // The release: packed, then verified with every audit recomputed and every table
    // re-rendered from the archived artifacts. The only findings are R7's: the reduced
    // campaign ran fewer retrains and θ0 seeds than the preregistration plans, so packing it
    // takes `--allow-findings` (pack refuses what verify would report).
    ok(&p, &["pack", "--out", "release.tar", "--allow-findings"]);
    let verified = p.run(&["verify", "release.tar", "--recompute", "--json"]);
    let report: serde_json::Value = serde_json::from_str(&verified.stdout).unwrap();
    let codes: Vec<&str> = report["findings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["code"].as_str().unwrap())
        .collect();
    assert!(
        !codes.is_empty() && codes.iter().all(|c| *c == "rule-R7"),
        "{report:#}"
    );
    assert!(report["checked_semantics"].as_bool().unwrap());

    // The reviewer's page of that release, in a real browser: every ledger entry, stage,
    // prediction, finding and table or figure value; the same bytes twice.
    let page = |name: &str| {
        let out = p.run(&["verify", "release.tar", "--recompute", "--report", name]);
        assert_eq!(out.code, 1, "{}", out.stderr);
        std::fs::read(p.join(name)).unwrap()
    };
    let (first, second) = (page("report.html"), page("again.html"));
    assert!(first == second, "the same release gives the same page");
    let Some(browser) = crate::report::browser() else {
        return;
    };
    let seen = browser.open(&p.join("report.html"));
    let html = String::from_utf8(first).unwrap();
    crate::report::assert_page_shows_everything(&seen, &html, p.path(), count("stages"), &report);
    let predictions = read("manifests/prereg.yaml")
        .lines()
        .filter(|l| l.starts_with("      p") && l.ends_with(':'))
        .count();
    assert_eq!(predictions, 5);
    assert_eq!(
        crate::report::select_all(&seen, "tr[data-prediction]"),
        predictions
    );
}

/// The shipped `build` stage (its command verbatim, status made exploratory so that it runs
/// without the freeze) writes its declared binary whatever cargo's configuration names as the
/// target directory: `CARGO_TARGET_DIR`, `CARGO_BUILD_TARGET_DIR` and a `build.target-dir` in
/// a cargo config all point elsewhere. The workspace is a stand-in with a dependency-free
/// `toybc`, so the build takes a second.
#[test]
fn the_build_stage_writes_its_binary_whatever_cargo_s_target_dir() {
    let act = read("manifests/act.yaml");
    let start = act.find("\n  build:\n").expect("a `build` run") + 1;
    let len = act[start..]
        .find("\n  retrain:\n")
        .expect("`retrain` after `build`")
        + 1;
    let build = replace(
        &act[start..start + len],
        "    status: confirmatory\n    prereg: act-c50\n",
        "    status: exploratory\n",
        1,
    );
    // Nor is there a freeze to draw a seed from.
    let build = replace(
        &build,
        "TOYBC_FREEZE_SEED={{ freeze_seed(\"act-c50\") }}",
        "TOYBC_FREEZE_SEED=0",
        1,
    );
    assert!(
        build.contains("    outs: {bin: target/release/toybc}\n"),
        "{build}"
    );
    let mut p = Project::empty()
        .file(
            "dossier.yaml",
            "dossier: 1\nproject: t\nversion: \"1\"\ninclude: [manifests/*.yaml]\n",
        )
        .file("manifests/act.yaml", &format!("runs:\n{build}"))
        .file(
            "examples/toybc/Cargo.lock",
            "version = 4\n\n[[package]]\nname = \"toybc\"\nversion = \"0.1.0\"\n",
        )
        .file(
            "examples/toybc/Cargo.toml",
            "[package]\nname = \"toybc\"\nversion = \"0.1.0\"\nedition = \"2024\"\n\n[workspace]\n",
        )
        .file("examples/toybc/src/main.rs", "fn main() {}\n")
        .file(
            ".cargo/config.toml",
            "[build]\ntarget-dir = \"config-target\"\n",
        );
    for module in ["measure", "model", "operators", "rng", "task", "train"] {
        p = p.file(&format!("examples/toybc/src/{module}.rs"), "\n");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_dossier"))
        .args(["-C", p.path().to_str().unwrap(), "run", "build", "-q"])
        .env("NO_COLOR", "1")
        .env("CARGO_TARGET_DIR", p.join("env-target"))
        .env("CARGO_BUILD_TARGET_DIR", p.join("build-env-target"))
        .output()
        .expect("run dossier");
    assert!(
        out.status.success(),
        "stderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(p.join("target/release/toybc").is_file());
}
