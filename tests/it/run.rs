//! `dossier run`, `status` and `checkout`: staleness, failures, parallelism, crashes, the project
//! lock, the cache and what is refused as an output.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::harness::{Project, lock, ok, record_types, records, text, wait_for};

/// The ids of the `run ID (reason)` progress lines, in order.
fn ran(stderr: &str) -> Vec<String> {
    stderr
        .lines()
        .filter_map(|l| l.strip_prefix("run "))
        .map(|rest| rest.split(" (").next().unwrap_or(rest).to_owned())
        .collect()
}

fn bytes(p: &Project, rel: &str) -> Vec<u8> {
    std::fs::read(p.join(rel)).unwrap_or_else(|e| panic!("read {rel}: {e}"))
}

fn write(p: &Project, rel: &str, contents: &str) {
    std::fs::write(p.join(rel), contents).unwrap_or_else(|e| panic!("write {rel}: {e}"));
}

/// `dossier -C ROOT ARGS...` as a child process, stderr piped.
fn spawn(p: &Project, args: &[&str], env: &[(&str, &str)]) -> Child {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_dossier"));
    cmd.arg("-C")
        .arg(p.path())
        .args(args)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.spawn().expect("spawn dossier")
}

/// Whether `records/ID.jsonl` holds a started line.
fn has_started(p: &Project, id: &str) -> bool {
    std::fs::read_to_string(p.join(&format!("records/{id}.jsonl")))
        .is_ok_and(|t| t.contains("\"_type\":\"started\""))
}

const CAMPAIGN: &str = r#"runs:
  gen:
    matrix: {seed: [1, 2]}
    cmd: echo "seed {{ seed }}" > {{ outs.data }}
    outs: {data: "out/gen{{ seed }}.txt"}
    status: exploratory
  join:
    cmd: cat {{ out("gen@*", "data") }} input.txt > {{ outs.all }}
    deps: [input.txt]
    outs: {all: out/all.txt}
    status: exploratory
"#;

const CAMPAIGN_IDS: [&str; 3] = ["gen@seed=1", "gen@seed=2", "join"];
const CAMPAIGN_OUTS: [&str; 3] = ["out/gen1.txt", "out/gen2.txt", "out/all.txt"];

#[test]
fn second_run_is_up_to_date_and_touches_nothing() {
    let p = Project::with_manifest(CAMPAIGN).file("input.txt", "input\n");
    let first = ok(&p, &["run", "-j", "1"]);
    assert_eq!(ran(&first.stderr), CAMPAIGN_IDS, "{}", first.stderr);
    assert!(
        first.stderr.contains("3 ran, 0 up to date"),
        "{}",
        first.stderr
    );
    assert_eq!(text(&p, "out/all.txt"), "seed 1\nseed 2\ninput\n");

    let outs: Vec<(Vec<u8>, std::time::SystemTime)> = CAMPAIGN_OUTS
        .iter()
        .map(|o| {
            (
                bytes(&p, o),
                std::fs::metadata(p.join(o)).unwrap().modified().unwrap(),
            )
        })
        .collect();
    let lock_before = bytes(&p, "dossier.lock");
    let records_before: Vec<Vec<u8>> = CAMPAIGN_IDS
        .iter()
        .map(|id| bytes(&p, &format!("records/{id}.jsonl")))
        .collect();
    for id in CAMPAIGN_IDS {
        assert_eq!(record_types(&p, id), ["started", "ended"], "{id}");
    }

    let second = ok(&p, &["run", "-j", "1"]);
    assert!(ran(&second.stderr).is_empty(), "{}", second.stderr);
    assert!(
        second.stderr.contains("0 ran, 3 up to date"),
        "{}",
        second.stderr
    );
    for (o, (b, mtime)) in CAMPAIGN_OUTS.iter().zip(&outs) {
        assert_eq!(&bytes(&p, o), b, "{o} changed");
        let now = std::fs::metadata(p.join(o)).unwrap().modified().unwrap();
        assert_eq!(&now, mtime, "{o} was rewritten");
    }
    assert_eq!(bytes(&p, "dossier.lock"), lock_before, "the lock changed");
    for (id, before) in CAMPAIGN_IDS.iter().zip(&records_before) {
        assert_eq!(
            &bytes(&p, &format!("records/{id}.jsonl")),
            before,
            "records of {id} changed"
        );
    }
    let status = ok(&p, &["status"]);
    assert_eq!(status.stdout, "");
    assert!(
        status.stderr.contains("0 of 3 stages stale"),
        "{}",
        status.stderr
    );
}

const EXPLAIN_V1: &str = r#"runs:
  cmdchg:
    cmd: echo one > {{ outs.x }}
    outs: {x: out/cmdchg.txt}
    status: exploratory
  depchg:
    cmd: cat input.txt > {{ outs.x }}
    deps: [input.txt]
    outs: {x: out/depchg.txt}
    status: exploratory
  down:
    cmd: cat {{ out("depchg", "x") }} > {{ outs.x }}
    outs: {x: out/down.txt}
    status: exploratory
  depadd:
    cmd: echo a > {{ outs.x }}
    deps: [other.txt]
    outs: {x: out/depadd.txt}
    status: exploratory
  deprm:
    cmd: echo r > {{ outs.x }}
    deps: [extra.txt, other.txt]
    outs: {x: out/deprm.txt}
    status: exploratory
  outmiss:
    cmd: echo miss > {{ outs.x }}
    outs: {x: out/outmiss.txt}
    status: exploratory
  outmod:
    cmd: echo mod > {{ outs.x }}
    outs: {x: out/outmod.txt}
    status: exploratory
  parchg:
    cmd: echo p > {{ outs.x }}
    params: {lr: 0.1}
    outs: {x: out/parchg.txt}
    status: exploratory
  same:
    cmd: echo s > {{ outs.x }}
    outs: {x: out/same.txt}
    status: exploratory
"#;

#[test]
fn status_explain_names_every_reason() {
    let p = Project::with_manifest(EXPLAIN_V1)
        .file("input.txt", "input\n")
        .file("extra.txt", "extra\n")
        .file("other.txt", "other\n");
    ok(&p, &["run"]);
    let clean = ok(&p, &["status", "--explain"]);
    assert_eq!(clean.stdout, "", "everything is up to date after a run");

    let v2 = EXPLAIN_V1
        .replace("echo one", "echo two")
        .replace("{lr: 0.1}", "{lr: 0.2}")
        .replace(
            "echo a > {{ outs.x }}\n    deps: [other.txt]",
            "echo a > {{ outs.x }}\n    deps: [other.txt, extra.txt]",
        )
        .replace("[extra.txt, other.txt]", "[extra.txt]")
        + "  fresh:\n    cmd: echo f > {{ outs.x }}\n    outs: {x: out/fresh.txt}\n    status: exploratory\n";
    assert_ne!(v2, EXPLAIN_V1);
    write(&p, "manifests/main.yaml", &v2);
    write(&p, "input.txt", "input, edited\n");
    std::fs::remove_file(p.join("out/outmiss.txt")).unwrap();
    write(&p, "out/outmod.txt", "edited by hand\n");

    let out = ok(&p, &["status", "--explain"]);
    assert!(
        out.stderr.contains("9 of 10 stages stale"),
        "{}",
        out.stderr
    );
    insta::assert_snapshot!(out.stdout);

    // Without --explain: one line per stale run, in the same order.
    let short = ok(&p, &["status"]);
    let ids: Vec<&str> = out
        .stdout
        .lines()
        .filter(|l| l.starts_with("stale "))
        .collect();
    assert_eq!(short.stdout.lines().collect::<Vec<_>>(), ids);
}

#[test]
fn mtime_only_change_reruns_nothing() {
    let p = Project::with_manifest(CAMPAIGN).file("input.txt", "input\n");
    ok(&p, &["run"]);
    let lock_before = bytes(&p, "dossier.lock");
    // Same bytes, new mtime: the input rewritten, and an output's mtime set explicitly.
    let later = std::time::SystemTime::now() + Duration::from_secs(3600);
    write(&p, "input.txt", "input\n");
    std::fs::File::options()
        .write(true)
        .open(p.join("input.txt"))
        .unwrap()
        .set_modified(later)
        .unwrap();
    std::fs::File::options()
        .write(true)
        .open(p.join("out/gen1.txt"))
        .unwrap()
        .set_modified(later)
        .unwrap();

    let status = ok(&p, &["status", "--explain"]);
    assert_eq!(status.stdout, "", "{}", status.stderr);
    let again = ok(&p, &["run"]);
    assert!(ran(&again.stderr).is_empty(), "{}", again.stderr);
    assert!(
        again.stderr.contains("0 ran, 3 up to date"),
        "{}",
        again.stderr
    );
    assert_eq!(bytes(&p, "dossier.lock"), lock_before);
    for id in CAMPAIGN_IDS {
        assert_eq!(record_types(&p, id).len(), 2, "{id}");
    }
}

const FANOUT: &str = r#"runs:
  px:
    cmd: cat x.txt > {{ outs.o }}
    deps: [x.txt]
    outs: {o: out/px.txt}
    status: exploratory
  py:
    cmd: cat y.txt > {{ outs.o }}
    deps: [y.txt]
    outs: {o: out/py.txt}
    status: exploratory
  both:
    cmd: cat {{ out("px", "o") }} {{ out("py", "o") }} > {{ outs.o }}
    outs: {o: out/both.txt}
    status: exploratory
  onlyy:
    cmd: cat {{ out("py", "o") }} > {{ outs.o }}
    outs: {o: out/onlyy.txt}
    status: exploratory
  alone:
    cmd: echo alone > {{ outs.o }}
    outs: {o: out/alone.txt}
    status: exploratory
"#;

#[test]
fn content_change_reruns_exactly_its_dependents() {
    let p = Project::with_manifest(FANOUT)
        .file("x.txt", "x1\n")
        .file("y.txt", "y1\n");
    let first = ok(&p, &["run", "-j", "1"]);
    assert_eq!(
        ran(&first.stderr),
        ["px", "py", "both", "onlyy", "alone"],
        "{}",
        first.stderr
    );

    write(&p, "x.txt", "x2\n");
    let status = ok(&p, &["status", "--explain"]);
    assert_eq!(
        status.stdout,
        "stale px\n  - dependency `x.txt` changed\nstale both\n  - upstream `px` is stale\n"
    );
    let second = ok(&p, &["run", "-j", "1"]);
    assert_eq!(ran(&second.stderr), ["px", "both"], "{}", second.stderr);
    assert!(
        second
            .stderr
            .contains("run px (dependency `x.txt` changed)"),
        "{}",
        second.stderr
    );
    assert!(
        second.stderr.contains("2 ran, 3 up to date"),
        "{}",
        second.stderr
    );
    assert_eq!(text(&p, "out/both.txt"), "x2\ny1\n");
    for (id, lines) in [
        ("px", 4),
        ("both", 4),
        ("py", 2),
        ("onlyy", 2),
        ("alone", 2),
    ] {
        assert_eq!(record_types(&p, id).len(), lines, "records of {id}");
    }
}

const FAILING: &str = r#"runs:
  a:
    cmd: echo a > {{ outs.o }}
    outs: {o: out/a.txt}
    status: exploratory
  dep:
    cmd: cat {{ out("a", "o") }} > {{ outs.o }}
    outs: {o: out/dep.txt}
    status: exploratory
"#;

const INDEPENDENT: &str = "  other:\n    cmd: echo other > {{ outs.o }}\n    outs: {o: out/other.txt}\n    status: exploratory\n";

#[test]
fn failing_command_keeps_the_good_entry_and_skips_dependents() {
    let p = Project::with_manifest(FAILING);
    ok(&p, &["run", "-j", "1"]);
    let good = lock(&p)["stages"]["a"].clone();
    assert!(good.is_object(), "{good}");
    let dep_good = lock(&p)["stages"]["dep"].clone();

    // `a` now fails; `other` is new and independent, declared after it.
    let broken = FAILING.replace("echo a > {{ outs.o }}", "echo broken; false") + INDEPENDENT;
    write(&p, "manifests/main.yaml", &broken);

    let out = p.run(&["run", "-j", "1"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert_eq!(ran(&out.stderr), ["a"], "nothing starts after a failure");
    assert!(
        out.stderr
            .contains("error: `a` failed: exit code 1 (log: `.dossier/logs/a.log`)"),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("a | broken"), "{}", out.stderr);
    assert_eq!(text(&p, ".dossier/logs/a.log"), "broken\n");
    assert!(
        out.stderr
            .contains("0 ran, 0 up to date, 1 failed, 2 skipped"),
        "{}",
        out.stderr
    );
    assert!(!p.join("out/other.txt").exists());
    assert!(records(&p, "other").is_empty());
    let after = lock(&p);
    assert_eq!(after["stages"]["a"], good, "the good entry of `a` is kept");
    assert_eq!(after["stages"]["dep"], dep_good);
    assert!(after["stages"].get("other").is_none());
    let recs = records(&p, "a");
    assert_eq!(recs.len(), 4);
    assert_eq!(recs[3]["_type"], "ended");
    assert_eq!(recs[3]["outcome"], "failed");
    assert_eq!(recs[3]["exit_code"], 1);
    assert_eq!(records(&p, "dep").len(), 2, "`dep` did not run again");

    // With --keep-going the independent stage runs; the dependent is still skipped.
    let kg = p.run(&["run", "-j", "1", "--keep-going"]);
    assert_eq!(kg.code, 3, "{}", kg.stderr);
    assert_eq!(ran(&kg.stderr), ["a", "other"], "{}", kg.stderr);
    assert!(
        kg.stderr.contains("skipped dep (an upstream stage failed)"),
        "{}",
        kg.stderr
    );
    assert!(
        kg.stderr
            .contains("1 ran, 0 up to date, 1 failed, 1 skipped"),
        "{}",
        kg.stderr
    );
    assert_eq!(text(&p, "out/other.txt"), "other\n");
    assert_eq!(record_types(&p, "other"), ["started", "ended"]);
    assert_eq!(records(&p, "dep").len(), 2);
    let after = lock(&p);
    assert_eq!(after["stages"]["a"], good);
    assert!(after["stages"]["other"].is_object());
}

#[test]
fn declared_output_missing_fails_the_stage() {
    let p = Project::with_manifest(
        "runs:\n  lazy:\n    cmd: \"true\"\n    outs: {o: out/never.txt}\n    status: exploratory\n  after:\n    cmd: cat {{ out(\"lazy\", \"o\") }} > {{ outs.o }}\n    outs: {o: out/after.txt}\n    status: exploratory\n",
    );
    let out = p.run(&["run", "-j", "1"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("error: `lazy` failed: declared output `o` (`out/never.txt`) does not exist"),
        "{}",
        out.stderr
    );
    assert_eq!(ran(&out.stderr), ["lazy"]);
    let recs = records(&p, "lazy");
    assert_eq!(recs.len(), 2);
    assert_eq!(recs[1]["outcome"], "missing-output");
    assert_eq!(recs[1]["exit_code"], 0);
    assert!(records(&p, "after").is_empty());
    assert!(lock(&p)["stages"].get("lazy").is_none());
    let status = ok(&p, &["status", "--explain"]);
    let want = format!(
        "stale lazy\n  - failed at {}: declared output `o` (`out/never.txt`) does not exist\n",
        recs[1]["end"].as_str().unwrap()
    );
    assert!(status.stdout.starts_with(&want), "{}", status.stdout);
}

/// A stage that ran and failed is not "never run": `status --explain` says when its last
/// execution ended and with which exit code (and `--json` carries the same).
#[test]
fn status_explain_says_when_a_stage_failed_and_its_exit_code() {
    let p = Project::with_manifest(
        "runs:\n  bad:\n    cmd: exit 3\n    outs: {o: out/bad.txt}\n    status: exploratory\n  fresh:\n    cmd: \"true\"\n    outs: {o: out/fresh.txt}\n    status: exploratory\n",
    );
    let out = p.run(&["run", "bad"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    let recs = records(&p, "bad");
    let end = recs[1]["end"].as_str().unwrap().to_owned();
    let status = ok(&p, &["status", "--explain"]);
    assert_eq!(
        status.stdout,
        format!("stale bad\n  - failed at {end}: exit code 3\nstale fresh\n  - never run\n")
    );
    let json: serde_json::Value =
        serde_json::from_str(&ok(&p, &["status", "--json"]).stdout).unwrap();
    assert_eq!(
        json["stages"][0]["reasons"],
        serde_json::json!([{"reason": "failed", "end": end, "outcome": "failed",
            "exit_code": 3, "message": null}])
    );
}

#[test]
fn two_jobs_run_two_stages_at_once() {
    let stage = |name: &str| {
        format!(
            "  {name}:\n    cmd: date +%s.%N > {{{{ outs.t }}}}; sleep 1; date +%s.%N >> {{{{ outs.t }}}}\n    outs: {{t: out/{name}.txt}}\n    status: exploratory\n"
        )
    };
    let p = Project::with_manifest(&format!("runs:\n{}{}", stage("a"), stage("b")));
    let out = ok(&p, &["run", "-j", "2"]);
    assert!(out.stderr.contains("2 ran, 0 up to date"), "{}", out.stderr);
    let interval = |name: &str| -> (f64, f64) {
        let t = text(&p, &format!("out/{name}.txt"));
        let v: Vec<f64> = t
            .lines()
            .map(|l| l.parse().unwrap_or_else(|e| panic!("{name}: {e}: {l:?}")))
            .collect();
        assert_eq!(v.len(), 2, "{name}: {t}");
        assert!(v[0] < v[1], "{name}: {t}");
        (v[0], v[1])
    };
    let (a0, a1) = interval("a");
    let (b0, b1) = interval("b");
    assert!(
        a0 < b1 && b0 < a1,
        "the stages did not overlap: a {a0}..{a1}, b {b0}..{b1}"
    );
}

/// Every complete (newline-terminated) line of `path` is JSON; returns how many there are.
fn complete_lines_parse(path: &Path) -> usize {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let complete = match t.rfind('\n') {
        Some(i) => &t[..=i],
        None => "",
    };
    for l in complete.lines() {
        serde_json::from_str::<serde_json::Value>(l)
            .unwrap_or_else(|e| panic!("{}: {e}: {l}", path.display()));
    }
    complete.lines().count()
}

#[test]
fn kill_9_mid_stage_leaves_a_consistent_project() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: echo a > {{ outs.o }}\n    outs: {o: out/a.txt}\n    status: exploratory\n  b:\n    cmd: cat {{ out(\"a\", \"o\") }} > /dev/null; echo $$ > b.pid; sleep ${DOSSIER_TEST_SLEEP:-0}; echo b > {{ outs.o }}\n    outs: {o: out/b.txt}\n    status: exploratory\n",
    );
    let mut child = spawn(&p, &["run", "-j", "1"], &[("DOSSIER_TEST_SLEEP", "30")]);
    wait_for(Duration::from_secs(20), "b to start", || {
        has_started(&p, "b")
            && std::fs::read_to_string(p.join("b.pid")).is_ok_and(|s| s.ends_with('\n'))
    });
    child.kill().expect("SIGKILL dossier");
    child.wait().expect("reap dossier");
    // The stage's shell outlives dossier: kill its children (the sleep), then the shell.
    let pid = text(&p, "b.pid").trim().to_owned();
    assert!(pid.parse::<u32>().is_ok(), "{pid:?}");
    let _ = Command::new("pkill").args(["-KILL", "-P", &pid]).status();
    let _ = Command::new("kill").args(["-KILL", &pid]).status();

    let a_out = bytes(&p, "out/a.txt");
    assert!(!p.join("out/b.txt").exists());
    if p.join("dossier.lock").exists() {
        lock(&p);
    }
    if p.join(".dossier/journal.jsonl").exists() {
        complete_lines_parse(&p.join(".dossier/journal.jsonl"));
    }
    for entry in std::fs::read_dir(p.join("records")).unwrap() {
        complete_lines_parse(&entry.unwrap().path());
    }
    assert_eq!(record_types(&p, "a"), ["started", "ended"]);
    assert_eq!(record_types(&p, "b"), ["started"], "a killed execution");
    // Nothing holds the project lock: a `started` without `ended` is a record hiding how an
    // execution ended (R7) until a run records it.
    let rules = p.run(&["ledger", "rules"]);
    assert_eq!(rules.code, 1, "{}{}", rules.stdout, rules.stderr);
    assert!(
        rules.stdout.starts_with("R7  execution ") && rules.stdout.contains("of `b` started at "),
        "{}",
        rules.stdout
    );

    let status = ok(&p, &["status", "--explain"]);
    assert_eq!(
        status.stdout,
        format!(
            "stale b\n  - started at {} and never ended (killed, or still running)\n",
            records(&p, "b")[0]["start"].as_str().unwrap()
        ),
        "{}",
        status.stderr
    );

    let rerun = ok(&p, &["run", "-j", "1"]);
    assert_eq!(ran(&rerun.stderr), ["b"], "{}", rerun.stderr);
    assert!(
        rerun.stderr.contains("1 ran, 1 up to date"),
        "{}",
        rerun.stderr
    );
    assert_eq!(bytes(&p, "out/a.txt"), a_out);
    assert_eq!(text(&p, "out/b.txt"), "b\n");
    assert_eq!(record_types(&p, "a"), ["started", "ended"]);
    // The next run recorded the killed execution's end before it ran `b` again: disclosed.
    assert_eq!(
        record_types(&p, "b"),
        ["started", "ended", "started", "ended"]
    );
    let b = records(&p, "b");
    assert_eq!(b[1]["outcome"], "killed");
    assert_eq!(b[1]["execution"], b[0]["execution"]);
    let rules = ok(&p, &["ledger", "rules"]);
    assert!(
        rules.stdout.starts_with(
            "disclosed (R7: failed and killed executions, kept in the record):\n  b  execution "
        ) && rules
            .stdout
            .contains(" was killed: the `dossier run` that started it ended"),
        "{}",
        rules.stdout
    );
    let l = lock(&p);
    assert!(l["stages"]["a"].is_object() && l["stages"]["b"].is_object());
    assert!(!p.join(".dossier/journal.jsonl").exists());
}

#[test]
fn concurrent_runs_take_turns_on_the_project_lock() {
    // The stage holds the lock until the test creates `release` (or 20 s pass).
    let p = Project::with_manifest(
        "runs:\n  w:\n    cmd: i=0; while [ ! -f release ] && [ $i -lt 400 ]; do sleep 0.05; i=$((i+1)); done; echo w > {{ outs.o }}\n    outs: {o: out/w.txt}\n    status: exploratory\n",
    );
    let first = spawn(&p, &["run"], &[]);
    wait_for(Duration::from_secs(20), "the first run to start w", || {
        has_started(&p, "w")
    });

    let busy = p.run(&["run", "--no-wait"]);
    assert_eq!(busy.code, 1, "{}", busy.stderr);
    assert!(
        busy.stderr.contains("holds the project lock"),
        "{}",
        busy.stderr
    );
    assert!(ran(&busy.stderr).is_empty());

    let mut second = spawn(&p, &["run"], &[]);
    let (tx, rx) = mpsc::channel();
    let pipe = second.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(pipe).lines() {
            let line = line.expect("stderr line");
            all.push_str(&line);
            all.push('\n');
            let _ = tx.send(line);
        }
        all
    });
    let waiting = rx
        .recv_timeout(Duration::from_secs(20))
        .expect("the second run says it waits");
    assert!(
        waiting.starts_with("waiting for another `dossier run`"),
        "{waiting}"
    );
    std::fs::write(p.join("release"), "").unwrap();

    let first = first.wait_with_output().expect("first run");
    let first_err = String::from_utf8_lossy(&first.stderr);
    assert_eq!(first.status.code(), Some(0), "{first_err}");
    assert!(first_err.contains("1 ran, 0 up to date"), "{first_err}");
    let status = second.wait().expect("second run");
    let second_err = reader.join().expect("reader");
    assert_eq!(status.code(), Some(0), "{second_err}");
    assert!(second_err.contains("0 ran, 1 up to date"), "{second_err}");
    assert!(ran(&second_err).is_empty(), "{second_err}");
    assert!(lock(&p)["stages"]["w"].is_object());
    assert_eq!(record_types(&p, "w"), ["started", "ended"]);
    assert_eq!(text(&p, "out/w.txt"), "w\n");
}

#[test]
fn checkout_restores_missing_and_refuses_modified() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: printf 'line 1\\nline 2\\n' > {{ outs.o }}\n    outs: {o: out/a.txt}\n    status: exploratory\n",
    );
    ok(&p, &["run"]);
    let original = bytes(&p, "out/a.txt");
    assert_eq!(original, b"line 1\nline 2\n");

    std::fs::remove_file(p.join("out/a.txt")).unwrap();
    let out = ok(&p, &["checkout"]);
    assert!(
        out.stderr.contains("restored `out/a.txt` (a)"),
        "{}",
        out.stderr
    );
    assert_eq!(bytes(&p, "out/a.txt"), original);
    assert!(
        !std::fs::metadata(p.join("out/a.txt"))
            .unwrap()
            .permissions()
            .readonly(),
        "a restored output is an ordinary, writable file"
    );
    assert_eq!(ok(&p, &["status"]).stdout, "");

    write(&p, "out/a.txt", "my edits\n");
    let refused = p.run(&["checkout"]);
    assert_eq!(refused.code, 1, "{}", refused.stderr);
    assert!(
        refused.stderr.contains("not overwritten"),
        "{}",
        refused.stderr
    );
    assert_eq!(text(&p, "out/a.txt"), "my edits\n");

    let forced = ok(&p, &["checkout", "--force"]);
    assert!(
        forced.stderr.contains("restored `out/a.txt` (a)"),
        "{}",
        forced.stderr
    );
    assert_eq!(bytes(&p, "out/a.txt"), original);
    assert_eq!(ok(&p, &["status"]).stdout, "");
    assert_eq!(record_types(&p, "a").len(), 2, "checkout runs nothing");
}

/// The `(blake3, object path)` of the stash warning about `path` in `stderr`.
fn stashed(stderr: &str, path: &str) -> (String, String) {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("warning: stashed") && l.contains(&format!("`{path}`")))
        .unwrap_or_else(|| panic!("no stash warning about `{path}`:\n{stderr}"));
    let hash = line
        .split("blake3 ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no blake3 in {line:?}"));
    let object = line
        .rsplit("(`")
        .next()
        .and_then(|r| r.split('`').next())
        .unwrap_or_else(|| panic!("no object path in {line:?}"));
    (hash.to_owned(), object.to_owned())
}

#[test]
fn checkout_force_stashes_what_it_overwrites() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: printf 'line 1\\n' > {{ outs.o }}\n    outs: {o: out/a.txt}\n    status: exploratory\n",
    );
    ok(&p, &["run"]);
    let original = bytes(&p, "out/a.txt");

    // Restoring a missing output overwrites nothing, so nothing is stashed.
    std::fs::remove_file(p.join("out/a.txt")).unwrap();
    let out = ok(&p, &["checkout"]);
    assert!(!out.stderr.contains("warning"), "{}", out.stderr);

    write(&p, "out/a.txt", "my edits\n");
    let forced = ok(&p, &["checkout", "--force"]);
    let (hash, object) = stashed(&forced.stderr, "out/a.txt");
    assert_eq!(hash, blake3::hash(b"my edits\n").to_hex().as_str());
    assert_eq!(
        object,
        format!(".dossier/cache/{}/{}", &hash[..2], &hash[2..])
    );
    assert!(
        forced.stderr.contains(&format!(
            "warning: stashed what was at `out/a.txt` (a) in the cache before overwriting it: blake3 {hash} (`{object}`)\nrestored `out/a.txt` (a)\n"
        )),
        "{}",
        forced.stderr
    );
    assert_eq!(bytes(&p, "out/a.txt"), original);
    // The overwritten bytes are restorable from the cache.
    assert_eq!(bytes(&p, &object), b"my edits\n");
    assert_eq!(ok(&p, &["status"]).stdout, "");
}

#[test]
fn checkout_force_stashes_a_modified_directory() {
    let p = Project::with_manifest(
        "runs:\n  d:\n    cmd: mkdir -p {{ outs.tree }}/sub && echo one > {{ outs.tree }}/a.txt && echo two > {{ outs.tree }}/sub/b.txt\n    outs: {tree: out/tree}\n    status: exploratory\n",
    );
    ok(&p, &["run"]);
    let before = tree(&p.join("out/tree"));
    write(&p, "out/tree/a.txt", "changed\n");
    write(&p, "out/tree/new.txt", "added\n");
    let forced = ok(&p, &["checkout", "--force"]);
    assert!(
        forced.stderr.contains("a directory's listing"),
        "{}",
        forced.stderr
    );
    let (_, object) = stashed(&forced.stderr, "out/tree");
    assert_eq!(tree(&p.join("out/tree")), before);
    // The listing names every file of the overwritten directory by its object.
    let listing: Vec<(String, String)> = serde_json::from_slice(&bytes(&p, &object)).unwrap();
    let held: std::collections::BTreeMap<String, Vec<u8>> = listing
        .into_iter()
        .map(|(rel, h)| {
            (
                rel,
                bytes(&p, &format!(".dossier/cache/{}/{}", &h[..2], &h[2..])),
            )
        })
        .collect();
    assert_eq!(held["a.txt"], b"changed\n");
    assert_eq!(held["new.txt"], b"added\n");
    assert_eq!(held["sub/b.txt"], b"two\n");
    assert_eq!(held.len(), 3, "{held:?}");
}

/// A symbolic link where an output belongs counts as missing, so a plain checkout replaces
/// it; the link's target text is stashed first, and its target is never touched.
#[test]
fn checkout_stashes_a_symlink_as_its_target_text() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: printf 'line 1\\n' > {{ outs.o }}\n    outs: {o: out/a.txt}\n    status: exploratory\n",
    )
    .file("elsewhere.txt", "keep me\n");
    ok(&p, &["run"]);
    let original = bytes(&p, "out/a.txt");
    std::fs::remove_file(p.join("out/a.txt")).unwrap();
    std::os::unix::fs::symlink("../elsewhere.txt", p.join("out/a.txt")).unwrap();

    let out = ok(&p, &["checkout"]);
    let (hash, object) = stashed(&out.stderr, "out/a.txt");
    assert!(
        out.stderr.contains(&format!(
            "warning: stashed the symbolic link `out/a.txt` (a) → `../elsewhere.txt` in the cache before replacing it: its target text has blake3 {hash} (`{object}`)"
        )),
        "{}",
        out.stderr
    );
    assert_eq!(bytes(&p, &object), b"../elsewhere.txt");
    let meta = std::fs::symlink_metadata(p.join("out/a.txt")).unwrap();
    assert!(meta.is_file(), "the link was replaced by the recorded file");
    assert_eq!(bytes(&p, "out/a.txt"), original);
    assert_eq!(text(&p, "elsewhere.txt"), "keep me\n");
}

/// What cannot be stashed (here a directory holding a symbolic link) is reported and left as
/// it is, even with `--force`.
#[test]
fn checkout_does_not_overwrite_what_it_cannot_stash() {
    let p = Project::with_manifest(
        "runs:\n  d:\n    cmd: mkdir -p {{ outs.tree }} && echo one > {{ outs.tree }}/a.txt\n    outs: {tree: out/tree}\n    status: exploratory\n",
    )
    .file("elsewhere.txt", "keep me\n");
    ok(&p, &["run"]);
    write(&p, "out/tree/a.txt", "my edits\n");
    std::os::unix::fs::symlink("../../elsewhere.txt", p.join("out/tree/link")).unwrap();
    for args in [&["checkout"][..], &["checkout", "--force"]] {
        let refused = p.run(args);
        assert_eq!(refused.code, 1, "{}", refused.stderr);
        assert!(
            refused.stderr.contains(
                "output `tree` of `d` (`out/tree`) cannot be stashed in the cache, so it was not overwritten: "
            ) && refused.stderr.contains("out/tree/link` is a symbolic link"),
            "{}",
            refused.stderr
        );
        assert!(!refused.stderr.contains("restored"), "{}", refused.stderr);
        assert_eq!(text(&p, "out/tree/a.txt"), "my edits\n");
        assert!(std::fs::symlink_metadata(p.join("out/tree/link")).is_ok());
    }
}

/// Every file under `dir`, relative path → bytes.
fn tree(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut std::collections::BTreeMap<String, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                let rel = path
                    .strip_prefix(root)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

#[test]
fn directory_outputs_are_hashed_cached_and_restored() {
    let p = Project::with_manifest(
        "runs:\n  d:\n    cmd: mkdir -p {{ outs.tree }}/sub && echo one > {{ outs.tree }}/a.txt && echo two > {{ outs.tree }}/sub/b.txt\n    outs: {tree: out/tree}\n    status: exploratory\n",
    );
    ok(&p, &["run"]);
    let before = tree(&p.join("out/tree"));
    assert_eq!(before.len(), 2, "{before:?}");
    assert_eq!(before["sub/b.txt"], b"two\n");
    let entry = &lock(&p)["stages"]["d"]["outs"]["tree"];
    assert_eq!(entry["dir"], true, "{entry}");
    assert_eq!(entry["size"], 8, "{entry}");

    let again = ok(&p, &["run"]);
    assert!(ran(&again.stderr).is_empty(), "{}", again.stderr);
    assert!(
        again.stderr.contains("0 ran, 1 up to date"),
        "{}",
        again.stderr
    );

    // The whole directory gone: a plain checkout restores it.
    std::fs::remove_dir_all(p.join("out/tree")).unwrap();
    let st = ok(&p, &["status", "--explain"]);
    assert_eq!(
        st.stdout,
        "stale d\n  - output `tree` (`out/tree`) is missing\n"
    );
    ok(&p, &["checkout"]);
    assert_eq!(tree(&p.join("out/tree")), before);

    // One file inside deleted: the directory was modified.
    std::fs::remove_file(p.join("out/tree/sub/b.txt")).unwrap();
    let st = ok(&p, &["status", "--explain"]);
    assert_eq!(
        st.stdout,
        "stale d\n  - output `tree` (`out/tree`) was modified\n"
    );
    let refused = p.run(&["checkout"]);
    assert_eq!(refused.code, 1, "{}", refused.stderr);
    assert!(
        refused.stderr.contains("not overwritten"),
        "{}",
        refused.stderr
    );
    ok(&p, &["checkout", "--force"]);
    assert_eq!(tree(&p.join("out/tree")), before);
    assert_eq!(ok(&p, &["status"]).stdout, "");
    assert_eq!(record_types(&p, "d").len(), 2);
}

#[test]
fn symlink_output_is_refused() {
    let p = Project::with_manifest(
        "runs:\n  s:\n    cmd: ln -s /etc/hostname {{ outs.link }}\n    outs: {link: out/link}\n    status: exploratory\n",
    );
    let out = p.run(&["run"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("error: `s` failed: declared output `link` (`out/link`)"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains("out/link` is a symbolic link"),
        "{}",
        out.stderr
    );
    assert!(
        lock(&p)["stages"].get("s").is_none(),
        "{}",
        text(&p, "dossier.lock")
    );
    let recs = records(&p, "s");
    assert_eq!(recs.len(), 2);
    assert_eq!(recs[1]["outcome"], "missing-output");
    assert_eq!(recs[1]["products"], serde_json::json!({}));
    let status = ok(&p, &["status", "--explain"]);
    assert_eq!(
        status.stdout,
        format!(
            "stale s\n  - failed at {}: {}\n",
            recs[1]["end"].as_str().unwrap(),
            recs[1]["byproducts"]["message"].as_str().unwrap()
        )
    );
}

/// Regression: a symbolic link left by a refused execution stopped every later `dossier run`
/// (stashing the old output failed). The link is removed — never its target — and the fixed
/// command runs.
#[test]
fn symlink_left_by_a_refused_run_does_not_block_the_next() {
    let p = Project::with_manifest(
        "runs:\n  s:\n    cmd: ln -s ../target.txt {{ outs.link }}\n    outs: {link: out/link}\n    status: exploratory\n",
    )
    .file("target.txt", "keep me\n");
    assert_eq!(p.run(&["run"]).code, 3);
    write(
        &p,
        "manifests/main.yaml",
        "runs:\n  s:\n    cmd: echo fixed > {{ outs.link }}\n    outs: {link: out/link}\n    status: exploratory\n",
    );
    let out = ok(&p, &["run"]);
    assert_eq!(ran(&out.stderr), ["s"]);
    assert_eq!(text(&p, "out/link"), "fixed\n");
    assert_eq!(text(&p, "target.txt"), "keep me\n");
}

/// Regression: stages of one run that produce identical bytes stored the same cache object
/// through one shared temporary name, and some failed with "No such file or directory".
#[test]
fn identical_outputs_are_cached_concurrently() {
    let p = Project::with_manifest(
        "runs:\n  same:\n    matrix: {k: [1, 2, 3, 4, 5, 6, 7, 8]}\n    cmd: head -c 4000000 /dev/zero > {{ outs.o }}\n    outs: {o: \"out/{{ k }}.bin\"}\n    status: exploratory\n",
    );
    let out = ok(&p, &["run", "-j", "8"]);
    assert!(out.stderr.contains("8 ran"), "{}", out.stderr);
    let stages = lock(&p)["stages"].as_object().unwrap().len();
    assert_eq!(stages, 8);
}
