//! `dossier run --executor slurm` against a real Slurm (`.ci/slurm-up.sh` starts a private
//! single-node one; `SLURM_CONF` names it). Without one these tests say so and pass, unless
//! `DOSSIER_SLURM_TESTS=require` (CI), where a missing Slurm fails them.
//!
//! They cover: a fan-out/fan-in campaign giving the lock and outputs of the local executor; a
//! failing job; a job killed by its time limit; Ctrl-C and SIGTERM cancelling the jobs in flight;
//! a controller killed mid-campaign and started again; an execution whose `ended` line was
//! written by a controller that died before settling it; output hashes that disagree with the
//! job's record. The tests that need no Slurm (`dossier exec` refusals, option checks,
//! `resources:` validation) always run.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use crate::harness::{Project, lock, ok, record_types, records, text, wait_for};

/// One Slurm test at a time: on a two-CPU node, jobs of concurrent tests would queue behind
/// each other and blur what each test waits for. (The time-limit test runs beside them: its
/// job only sleeps.)
static SERIAL: Mutex<()> = Mutex::new(());

/// Whether a Slurm answers here: `SLURM_CONF` names a configuration and `sinfo` answers.
fn reachable() -> Result<(), String> {
    let conf = std::env::var_os("SLURM_CONF").ok_or("`SLURM_CONF` is not set")?;
    if !Path::new(&conf).is_file() {
        return Err(format!(
            "`SLURM_CONF` ({}) names no file",
            conf.to_string_lossy()
        ));
    }
    let mut child = Command::new("sinfo")
        .args(["--noheader", "--format=%t"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot run `sinfo`: {e}"))?;
    let begun = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(s)) if s.success() => return Ok(()),
            Ok(Some(s)) => return Err(format!("`sinfo` failed ({s})")),
            Ok(None) if begun.elapsed() > Duration::from_secs(20) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err("`sinfo` did not answer within 20 s".to_owned());
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => return Err(format!("cannot wait for `sinfo`: {e}")),
        }
    }
}

/// `true` when the test may use Slurm; prints why not otherwise (and fails under
/// `DOSSIER_SLURM_TESTS=require`).
fn slurm_or_skip() -> bool {
    match reachable() {
        Ok(()) => true,
        Err(why) if std::env::var("DOSSIER_SLURM_TESTS").as_deref() == Ok("require") => {
            panic!("DOSSIER_SLURM_TESTS=require, but no Slurm is reachable: {why}")
        }
        Err(why) => {
            eprintln!("skipped: no Slurm ({why})");
            false
        }
    }
}

/// [`slurm_or_skip`], then the turn of this test.
fn slurm() -> Option<MutexGuard<'static, ()>> {
    slurm_or_skip().then(|| SERIAL.lock().unwrap_or_else(|e| e.into_inner()))
}

/// The `ended` line of `id` (its only one).
fn ended(p: &Project, id: &str) -> serde_json::Value {
    let all: Vec<serde_json::Value> = records(p, id)
        .into_iter()
        .filter(|r| r["_type"] == "ended")
        .collect();
    assert_eq!(all.len(), 1, "one ended line of {id}: {all:?}");
    all.into_iter().next().unwrap_or_default()
}

/// `dossier -C ROOT ARGS...` in the background, its stderr in `.dossier-test-stderr`.
fn spawn(p: &Project, args: &[&str]) -> Child {
    let log = std::fs::File::create(p.join(".dossier-test-stderr")).expect("stderr file");
    Command::new(env!("CARGO_BIN_EXE_dossier"))
        .arg("-C")
        .arg(p.path())
        .args(args)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .expect("spawn dossier")
}

/// Waits (at most `limit`) for a background dossier; its exit code.
fn wait_exit(child: &mut Child, limit: Duration) -> i32 {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("wait") {
            return s.code().unwrap_or(-1);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("dossier did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// How many jobs the Slurm journal says were submitted.
fn jobs_submitted(p: &Project) -> usize {
    std::fs::read_to_string(p.join(".dossier/slurm/jobs.jsonl"))
        .map(|t| t.matches("\"_type\":\"job\"").count())
        .unwrap_or(0)
}

/// `squeue`'s view of job `id`: (state, partition).
fn squeue(id: &str) -> (String, String) {
    let out = Command::new("squeue")
        .args([
            "--noheader",
            "--states=all",
            &format!("--jobs={id}"),
            "--Format=State:|,Partition:|",
        ])
        .output()
        .expect("run squeue");
    let text = String::from_utf8_lossy(&out.stdout);
    let mut f = text.trim().split('|');
    (
        f.next().unwrap_or("").to_owned(),
        f.next().unwrap_or("").to_owned(),
    )
}

/// Fan-out (three generators, one on another partition) and fan-in.
const FAN: &str = r#"runs:
  gen:
    matrix: {i: [1, 2, 3]}
    cmd: echo "gen {{ i }} $(cat input.txt)" > {{ outs.data }}
    deps: [input.txt]
    outs: {data: "out/gen{{ i }}.txt"}
    status: exploratory
    resources: {cpus: 1, mem: "64", time: "5", partition: "{{ 'other' if i == 3 else 'debug' }}"}
  join:
    cmd: cat {{ out("gen@*", "data") }} > {{ outs.all }}
    outs: {all: out/all.txt}
    status: exploratory
"#;
const FAN_IDS: [&str; 4] = ["gen@i=1", "gen@i=2", "gen@i=3", "join"];

#[test]
fn fan_out_fan_in_through_slurm_gives_the_lock_and_outputs_of_the_local_executor() {
    let Some(_turn) = slurm() else { return };
    let local = Project::with_manifest(FAN).file("input.txt", "in\n");
    ok(&local, &["run"]);
    let p = Project::with_manifest(FAN).file("input.txt", "in\n");
    let out = ok(
        &p,
        &[
            "run",
            "--executor",
            "slurm",
            "--max-jobs",
            "2",
            "--partition",
            "debug",
        ],
    );
    assert!(out.stderr.contains("4 ran, 0 up to date"), "{}", out.stderr);
    assert_eq!(text(&p, "out/all.txt"), "gen 1 in\ngen 2 in\ngen 3 in\n");
    assert_eq!(text(&p, "out/all.txt"), text(&local, "out/all.txt"));
    // The same keys and output hashes: the lock does not say where a stage ran.
    assert_eq!(text(&p, "dossier.lock"), text(&local, "dossier.lock"));

    let mut intervals = Vec::new();
    for id in FAN_IDS {
        assert_eq!(record_types(&p, id), ["started", "ended"], "{id}");
        let e = ended(&p, id);
        assert_eq!(e["outcome"], "succeeded", "{id}: {e}");
        assert_eq!(e["exit_code"], 0, "{id}");
        let job = &e["slurm"];
        assert_eq!(job["state"], "COMPLETED", "{id}: {e}");
        let job_id = job["job_id"].as_str().expect("job id");
        let (state, partition) = squeue(job_id);
        assert_eq!(state, "COMPLETED", "{id}");
        // The stage's own partition wins over `--partition`.
        let expected = if id == "gen@i=3" { "other" } else { "debug" };
        assert_eq!(partition, expected, "{id}");
        assert!(
            job["node"].is_string() && job["node_start"].is_string(),
            "{e}"
        );
        // The record's times are the controller's: the start is when it submitted.
        let local_e = ended(&local, id);
        assert_eq!(e["products"], local_e["products"], "{id}");
        assert_eq!(e["materials"], local_e["materials"], "{id}");
        intervals.push((
            e["start"].as_str().unwrap_or("").to_owned(),
            e["end"].as_str().unwrap_or("").to_owned(),
        ));
    }
    // At most two jobs in flight: no instant is inside three intervals.
    for (s, _) in &intervals {
        let inside = intervals
            .iter()
            .filter(|(a, b)| a.as_str() <= s.as_str() && s.as_str() < b.as_str())
            .count();
        assert!(inside <= 2, "{intervals:?}");
    }
    // Nothing is left to adopt, and nothing of the jobs is left behind.
    assert!(!p.join(".dossier/slurm/jobs.jsonl").exists());
    let left: Vec<_> = std::fs::read_dir(p.join(".dossier/slurm/scripts"))
        .map(|d| d.flatten().map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");

    let again = ok(&p, &["run", "--executor", "slurm"]);
    assert!(
        again.stderr.contains("0 ran, 4 up to date"),
        "{}",
        again.stderr
    );
    // A local run sees the Slurm run's results as its own.
    let local_again = ok(&p, &["run"]);
    assert!(
        local_again.stderr.contains("0 ran, 4 up to date"),
        "{}",
        local_again.stderr
    );
}

#[test]
fn a_failing_job_is_recorded_with_its_exit_code_and_slurm_state() {
    let Some(_turn) = slurm() else { return };
    let p = Project::with_manifest(
        r#"runs:
  bad:
    cmd: echo about to fail; exit 3
    outs: {x: out/x.txt}
    status: exploratory
  after:
    cmd: cat {{ out("bad", "x") }} > {{ outs.y }}
    outs: {y: out/y.txt}
    status: exploratory
"#,
    );
    let out = p.run(&["run", "--executor", "slurm"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(
        out.stderr.contains("error: `bad` failed: exit code 3") && out.stderr.contains("FAILED"),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("skipped after"), "{}", out.stderr);
    let e = ended(&p, "bad");
    assert_eq!(e["outcome"], "failed", "{e}");
    assert_eq!(e["exit_code"], 3, "{e}");
    assert_eq!(e["slurm"]["state"], "FAILED", "{e}");
    assert!(e["products"].as_object().is_some_and(|o| o.is_empty()));
    // The command's output is in its log, on the shared filesystem.
    assert_eq!(text(&p, ".dossier/logs/bad.log"), "about to fail\n");
    assert!(lock(&p)["stages"].get("bad").is_none());
    assert!(records(&p, "after").is_empty());
    assert!(!p.join(".dossier/slurm/jobs.jsonl").exists());
}

#[test]
fn a_job_killed_by_its_time_limit_is_recorded_as_a_timeout() {
    // Slurm's shortest limit is a minute; the test cluster enforces it within seconds.
    if !slurm_or_skip() {
        return;
    }
    let p = Project::with_manifest(
        r#"runs:
  slow:
    cmd: sleep 600
    outs: {x: out/x.txt}
    status: exploratory
    resources: {time: "1"}
"#,
    );
    let begun = Instant::now();
    let out = p.run(&["run", "--executor", "slurm"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(
        begun.elapsed() < Duration::from_secs(240),
        "{:?}",
        begun.elapsed()
    );
    assert!(out.stderr.contains("time limit"), "{}", out.stderr);
    let e = ended(&p, "slow");
    assert_eq!(e["outcome"], "failed", "{e}");
    assert_eq!(e["slurm"]["state"], "TIMEOUT", "{e}");
    assert!(lock(&p)["stages"].get("slow").is_none());
}

const SLEEPERS: &str = r#"runs:
  nap:
    matrix: {i: [1, 2]}
    cmd: touch started-{{ i }}; sleep 600; echo {{ i }} > {{ outs.x }}
    outs: {x: "out/nap{{ i }}.txt"}
    status: exploratory
"#;

/// Starts the sleepers, waits until both are submitted and one command runs (the other may
/// wait for a CPU: the time-limit test may hold one), sends `signal` to the controller and
/// checks that both jobs were cancelled and recorded as killed.
fn interrupt_with(signal: &str) {
    let p = Project::with_manifest(SLEEPERS);
    let mut child = spawn(&p, &["run", "--executor", "slurm"]);
    wait_for(
        Duration::from_secs(60),
        "both jobs submitted, one running",
        || {
            jobs_submitted(&p) == 2
                && (p.join("started-1").exists() || p.join("started-2").exists())
        },
    );
    let pid = child.id().to_string();
    let sent = Command::new("kill")
        .args([signal, &pid])
        .status()
        .expect("run kill");
    assert!(sent.success());
    let code = wait_exit(&mut child, Duration::from_secs(60));
    let stderr = text(&p, ".dossier-test-stderr");
    assert_eq!(code, 130, "{signal}: {stderr}");
    assert!(
        stderr.contains("interrupted: cancelling 2 stages"),
        "{stderr}"
    );
    for id in ["nap@i=1", "nap@i=2"] {
        let e = ended(&p, id);
        assert_eq!(e["outcome"], "killed", "{signal} {id}: {e}");
        assert_eq!(e["slurm"]["state"], "CANCELLED", "{signal} {id}: {e}");
        let job_id = e["slurm"]["job_id"].as_str().expect("job id");
        assert_eq!(squeue(job_id).0, "CANCELLED", "{signal} {id}");
    }
    // Everything in flight was recorded: nothing is left to adopt, and a local run may go.
    assert!(!p.join(".dossier/slurm/jobs.jsonl").exists(), "{signal}");
    assert_eq!(
        serde_json::from_str::<serde_json::Value>(&text(&p, "dossier.lock")).unwrap()["stages"],
        serde_json::json!({})
    );
}

#[test]
fn ctrl_c_and_sigterm_cancel_the_jobs_in_flight_and_record_them_killed() {
    let Some(_turn) = slurm() else { return };
    interrupt_with("-INT");
    interrupt_with("-TERM");
}

const STAGGERED: &str = r#"runs:
  gen:
    matrix: {i: [1, 2, 3]}
    cmd: "{{ 'true' if i == 1 else 'sleep 6' }}; echo {{ i }} > {{ outs.x }}"
    outs: {x: "out/gen{{ i }}.txt"}
    status: exploratory
  join:
    cmd: cat {{ out("gen@*", "x") }} > {{ outs.all }}
    outs: {all: out/all.txt}
    status: exploratory
"#;

#[test]
fn a_controller_killed_mid_campaign_is_adopted_by_the_next_run() {
    let Some(_turn) = slurm() else { return };
    let local = Project::with_manifest(STAGGERED);
    ok(&local, &["run"]);
    let p = Project::with_manifest(STAGGERED);
    let mut child = spawn(&p, &["run", "--executor", "slurm"]);
    wait_for(Duration::from_secs(60), "three jobs submitted", || {
        jobs_submitted(&p) == 3
    });
    child.kill().expect("SIGKILL the controller");
    let _ = child.wait();
    // The quick job ends while no controller runs; the others are still in flight.
    wait_for(Duration::from_secs(60), "the quick job's record", || {
        std::fs::read_dir(p.join(".dossier/slurm/done")).is_ok_and(|d| d.count() >= 1)
    });
    for id in ["gen@i=1", "gen@i=2", "gen@i=3"] {
        assert_eq!(record_types(&p, id), ["started"], "{id}");
    }
    // A local run would clear what the jobs write: it refuses.
    let refused = p.run(&["run"]);
    assert_eq!(refused.code, 1, "{}", refused.stderr);
    assert!(
        refused.stderr.contains("3 Slurm jobs of an earlier")
            && refused.stderr.contains("--executor slurm"),
        "{}",
        refused.stderr
    );

    let out = ok(&p, &["run", "--executor", "slurm"]);
    assert!(
        out.stderr.contains("1 ran, 3 up to date, 3 adopted"),
        "{}",
        out.stderr
    );
    for i in 1..=3 {
        assert!(
            out.stderr.contains(&format!("adopt gen@i={i}")),
            "{}",
            out.stderr
        );
    }
    // No job ran twice and none is recorded twice; the join ran once, after them.
    for id in ["gen@i=1", "gen@i=2", "gen@i=3", "join"] {
        assert_eq!(
            record_types(&p, id),
            ["started", "ended"],
            "{id}: {}",
            out.stderr
        );
        let e = ended(&p, id);
        assert_eq!(e["outcome"], "succeeded", "{id}: {e}");
        assert_eq!(e["slurm"]["state"], "COMPLETED", "{id}: {e}");
    }
    assert_eq!(text(&p, "dossier.lock"), text(&local, "dossier.lock"));
    assert_eq!(text(&p, "out/all.txt"), "1\n2\n3\n");
    assert!(!p.join(".dossier/slurm/jobs.jsonl").exists());
    let again = ok(&p, &["run", "--executor", "slurm"]);
    assert!(
        again.stderr.contains("0 ran, 4 up to date"),
        "{}",
        again.stderr
    );
}

#[test]
fn an_execution_recorded_by_a_controller_that_died_before_settling_it_is_not_recorded_again() {
    let Some(_turn) = slurm() else { return };
    let p = Project::with_manifest(
        r#"runs:
  one:
    cmd: echo 1 > {{ outs.x }}
    outs: {x: out/x.txt}
    status: exploratory
"#,
    );
    ok(&p, &["run", "--executor", "slurm"]);
    let e = ended(&p, "one");
    let entry = &lock(&p)["stages"]["one"];
    // The journal as a controller killed right after writing the `ended` line leaves it.
    let launch = serde_json::json!({
        "stage": "one",
        "execution": e["execution"],
        "key": e["key"],
        "command": e["command"],
        "start": e["start"],
        "host": e["host"],
        "git": e["git"],
        "tools": e["tools"],
        "status": e["status"],
        "prereg": e["prereg"],
        "prereg_digest": e["prereg_digest"],
        "params": null,
        "deps": entry["deps"],
        "splits": entry["splits"],
        "env": {},
        "outs": {"x": "out/x.txt"},
    });
    let journal = format!(
        "{}\n{}\n",
        serde_json::json!({"_type": "submit", "version": 1, "launch": launch}),
        serde_json::json!({"_type": "job", "execution": e["execution"], "job_id": e["slurm"]["job_id"]}),
    );
    std::fs::write(p.join(".dossier/slurm/jobs.jsonl"), journal).expect("write journal");
    let lock_before = text(&p, "dossier.lock");
    let records_before = text(&p, "records/one.jsonl");

    let out = ok(&p, &["run", "--executor", "slurm"]);
    assert!(out.stderr.contains("adopt one"), "{}", out.stderr);
    assert!(
        out.stderr.contains("0 ran, 1 up to date, 1 adopted"),
        "{}",
        out.stderr
    );
    assert_eq!(text(&p, "records/one.jsonl"), records_before);
    assert_eq!(text(&p, "dossier.lock"), lock_before);
    assert!(!p.join(".dossier/slurm/jobs.jsonl").exists());
}

#[test]
fn outputs_that_hash_otherwise_than_the_jobs_record_fail_the_stage() {
    let Some(_turn) = slurm() else { return };
    let p = Project::with_manifest(
        r#"runs:
  one:
    cmd: echo 1 > {{ outs.x }}
    outs: {x: out/x.txt}
    status: exploratory
"#,
    );
    // A node that writes its record, then sees the output change under it (what a shared
    // filesystem out of step with the controller's view looks like).
    let wrapper = p.join("tamper.sh");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\n{} \"$@\"\ncode=$?\necho changed > out/x.txt\nexit $code\n",
            env!("CARGO_BIN_EXE_dossier")
        ),
    )
    .expect("write wrapper");
    Command::new("chmod")
        .args(["+x", wrapper.to_str().expect("utf-8")])
        .status()
        .expect("chmod");
    let out = Command::new(env!("CARGO_BIN_EXE_dossier"))
        .arg("-C")
        .arg(p.path())
        .args(["run", "--executor", "slurm"])
        .env("DOSSIER_EXE", &wrapper)
        .env("NO_COLOR", "1")
        .output()
        .expect("run dossier");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("hashes to") && stderr.contains("the job's record"),
        "{stderr}"
    );
    let e = ended(&p, "one");
    assert_eq!(e["outcome"], "failed", "{e}");
    assert_eq!(e["slurm"]["state"], "COMPLETED", "{e}");
    assert!(lock(&p)["stages"].get("one").is_none());
}

#[test]
fn a_node_that_computes_another_key_refuses_to_run_the_command() {
    let Some(_turn) = slurm() else { return };
    // An `env:` variable enters the key; a job that does not get the controller's
    // environment (`--export=NONE`) computes another key on its node.
    let p = Project::empty()
        .file(
            "dossier.yaml",
            "dossier: 1\nproject: t\nversion: \"1\"\ninclude: [manifests/*.yaml]\nenv: [DOSSIER_TEST_MODE]\n",
        )
        .file(
            "manifests/main.yaml",
            r#"runs:
  one:
    cmd: echo ran > {{ outs.x }}
    outs: {x: out/x.txt}
    status: exploratory
    resources: {sbatch: ["--export=NONE"]}
"#,
        );
    let out = Command::new(env!("CARGO_BIN_EXE_dossier"))
        .arg("-C")
        .arg(p.path())
        .args(["run", "--executor", "slurm"])
        .env("DOSSIER_TEST_MODE", "controller")
        .env("NO_COLOR", "1")
        .output()
        .expect("run dossier");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("the stage key on this node is") && stderr.contains("FAILED"),
        "{stderr}"
    );
    assert!(!p.join("out/x.txt").exists(), "the command ran");
    let e = ended(&p, "one");
    assert_eq!(e["outcome"], "failed", "{e}");
    assert_eq!(e["slurm"]["state"], "FAILED", "{e}");
}

#[test]
fn exec_refuses_an_execution_no_controller_submitted() {
    let p = Project::with_manifest(
        r#"runs:
  one:
    cmd: echo ran > ran.txt
    outs: {x: ran.txt}
    status: exploratory
"#,
    );
    let out = p.run(&["exec", "one", "--key", "0000", "--execution", "abcd"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("no `dossier run --executor slurm` of this project submitted execution abcd"),
        "{}",
        out.stderr
    );
    assert!(!p.join("ran.txt").exists());
    assert!(records(&p, "one").is_empty());
}

#[test]
fn slurm_options_need_the_slurm_executor() {
    let p = Project::with_manifest("runs: {}\n");
    let out = p.run(&["run", "--max-jobs", "4"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(
        out.stderr.contains("`--max-jobs` needs `--executor slurm`"),
        "{}",
        out.stderr
    );
    let out = p.run(&["run", "--executor", "slurm", "--max-jobs", "0"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    let out = p.run(&["run", "--executor", "slurm", "--partition", "a b"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(
        out.stderr.contains("not a partition name"),
        "{}",
        out.stderr
    );
}

#[test]
fn resources_are_checked_where_they_are_written() {
    let p = Project::with_manifest(
        r#"runs:
  train:
    matrix: {gb: [4, 0]}
    cmd: "true"
    status: exploratory
    resources:
      cpus: 0
      mem: "{{ gb }}GB"
      time: "2h"
      sbatch: ["--job-name=mine", "--qos=short"]
"#,
    );
    let err = p.validate_err();
    for expected in [
        "`resources.cpus` of run `train` must be at least 1",
        "main.yaml:7:13",
        "`resources.mem` of run `train`: `4GB` is not a memory size",
        "main.yaml:8:12",
        "1 more expansion fail the same way",
        "`resources.time` of run `train`: `2h` is not a Slurm time limit",
        // A value without a template is checked once, not per expansion.
        "main.yaml:9:13\n  |\n9 |       time: \"2h\"\n  |             ^^^^\n\n",
        "`resources.sbatch[0]` of run `train`: `--job-name=mine`: dossier sets `--job-name` itself",
    ] {
        assert!(err.contains(expected), "missing {expected:?} in:\n{err}");
    }
    // An accepted option is not reported (the caret line shows it, in the source only).
    assert!(!err.contains("`--qos=short`"), "{err}");
    assert!(err.contains("validation found 4 problems"), "{err}");
}

#[test]
fn show_prints_a_runs_resources_as_sbatch_options() {
    let p = Project::with_manifest(
        r#"runs:
  train:
    matrix: {gb: [4, 64]}
    cmd: "true"
    status: exploratory
    resources:
      cpus: 2
      mem: "{{ gb }}G"
      time: "1:00:00"
      partition: gpu
      sbatch: ["--qos=short"]
"#,
    );
    let text = ok(&p, &["show", "train@gb=64"]).stdout;
    assert!(
        text.contains(
            "  resources (sbatch): --partition=gpu --cpus-per-task=2 --mem=64G --time=1:00:00 --qos=short\n"
        ),
        "{text}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&ok(&p, &["show", "train@gb=4", "--json"]).stdout).unwrap();
    assert_eq!(json["resources"]["mem"], "4G", "{json}");
    assert_eq!(json["resources"]["cpus"], 2, "{json}");
}
