//! The ledger and the rules: freeze, amend, invalidate, record, seal/unseal, the
//! chain's verification, effective statuses, and one test per rule violation with its exact
//! message.

use std::time::SystemTime;

use crate::harness::{Project, ok};

fn fails(p: &Project, args: &[&str], code: i32) -> String {
    let out = p.run(args);
    assert_eq!(
        out.code,
        code,
        "`dossier {}`\nstdout:\n{}\nstderr:\n{}",
        args.join(" "),
        out.stdout,
        out.stderr
    );
    out.stderr
}

/// The ledger's entries, parsed.
fn entries(p: &Project) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p.join("dossier.ledger"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).expect("ledger line is JSON"))
        .collect()
}

fn at(p: &Project, seq: usize) -> String {
    entries(p)[seq - 1]["at"].as_str().unwrap().to_owned()
}

const PREREG: &str = r#"preregistrations:
  plan:
    title: The plan
    text: prereg/plan.md
    plan: {train: {seeds: 2}}
    predictions:
      gate:
        text: the gate passes
        rule: audits["summary"].mean > 1
amendments:
  late:
    amends: plan
    date: "2026-12-01"
    reason: the gate moved
    affects: ["train@seed=2"]
    predictions:
      gate: {status: not_applicable, reason: the gate moved}
invalidations:
  bad-seed:
    date: "2026-12-02"
    reason: a broken GPU
    runs: ["train@seed=1"]
runs:
  train:
    matrix: {seed: [1, 2]}
    cmd: echo {{ seed }} > {{ outs.o }}
    outs: {o: "out/train{{ seed }}.txt"}
    status: confirmatory
    prereg: plan
  explore:
    cmd: echo 3 > {{ outs.o }}
    outs: {o: out/explore.txt}
    status: exploratory
audits:
  summary:
    kind: summary
    values: out("train@seed=1", "o")
tables:
  main:
    template: templates/t.tex.j2
    out: tables/main.tex
    context: {audit: summary}
"#;

fn project() -> Project {
    Project::with_manifest(PREREG)
        .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
        .file("templates/t.tex.j2", "{{ context.audit }}\n")
}

#[test]
fn a_confirmatory_run_with_an_unfrozen_prereg_executes_nothing() {
    let p = project();
    let err = fails(&p, &["run"], 1);
    assert_eq!(
        err,
        "error: run `train@seed=1` is confirmatory but its preregistration `plan` is not frozen (R1)\n  = hint: freeze it first with `dossier freeze plan`, or declare the run `status: exploratory`\n\
         error: run `train@seed=2` is confirmatory but its preregistration `plan` is not frozen (R1)\n  = hint: freeze it first with `dossier freeze plan`, or declare the run `status: exploratory`\n\
         error: run `train@seed=2` is affected by amendment `late`, which is not frozen (R3)\n  = hint: an amendment must be frozen before the first execution of any run it affects: `dossier freeze late`\n\
         error: nothing was run\n"
    );
    assert!(!p.join("records").exists(), "nothing executed");
    assert!(!p.join("out").exists());
    // The exploratory run alone may go.
    ok(&p, &["run", "explore"]);
}

#[test]
fn freeze_says_what_it_commits_needs_yes_off_a_terminal_and_is_idempotent() {
    let p = project();
    let err = fails(&p, &["freeze", "plan"], 2);
    assert!(
        err.starts_with("freeze preregistration `plan`, committing to:\n  declaration  sha256 "),
        "{err}"
    );
    assert!(err.contains("  prereg/plan.md  sha256 "), "{err}");
    assert!(
        err.ends_with("error: refusing to commit without confirmation: stdin is not a terminal\n  = hint: pass `--yes` to confirm from a script\n"),
        "{err}"
    );
    assert!(!p.join("dossier.ledger").exists());

    let out = ok(&p, &["freeze", "plan", "--yes"]);
    let e = &entries(&p)[0];
    assert_eq!(e["seq"], 1);
    assert_eq!(e["kind"], "freeze");
    assert_eq!(e["id"], "plan");
    assert_eq!(e["prev"], "0".repeat(64));
    // The file's hash in the entry is the sha256 of its bytes.
    let want = sha256_hex_python(b"# The plan\nTwo seeds.\n");
    assert_eq!(e["files"]["prereg/plan.md"], want.as_str());
    assert!(
        out.stderr
            .contains(&format!("  prereg/plan.md  sha256 {want}")),
        "{}",
        out.stderr
    );
    let again = ok(&p, &["freeze", "plan", "--yes"]);
    assert_eq!(
        again.stderr,
        format!(
            "preregistration `plan` is already frozen (ledger entry 1, at {}); nothing to do\n",
            at(&p, 1)
        )
    );
    assert_eq!(entries(&p).len(), 1);
}

/// sha256 as Python's hashlib computes it (an implementation independent of dossier's).
fn sha256_hex_python(data: &[u8]) -> String {
    let hex: String = data.iter().map(|b| format!("{b:02x}")).collect();
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import hashlib,sys; print(hashlib.sha256(bytes.fromhex(sys.argv[1])).hexdigest())",
            &hex,
        ])
        .output()
        .expect("python3");
    String::from_utf8(out.stdout).unwrap().trim().to_owned()
}

#[test]
fn editing_a_frozen_text_file_is_a_validation_error_naming_file_and_time() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    std::fs::write(p.join("prereg/plan.md"), "# The plan\nThree seeds.\n").unwrap();
    let err = p.validate_err();
    let want = format!(
        "error: preregistration `plan` was frozen at {} (ledger entry 1); `prereg/plan.md` changed since (R2)\n --> manifests/main.yaml:2:3\n",
        at(&p, 1)
    );
    assert!(err.starts_with(&want), "{err}");
    assert!(
        err.contains("= hint: a frozen document is never edited"),
        "{err}"
    );
    // status and run refuse too (the cached plan is not trusted).
    fails(&p, &["status"], 1);
}

#[test]
fn editing_a_frozen_declaration_is_a_validation_error_naming_the_field() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    std::fs::write(
        p.join("manifests/main.yaml"),
        PREREG.replace("title: The plan", "title: A better plan"),
    )
    .unwrap();
    let err = p.validate_err();
    let want = format!(
        "error: preregistration `plan` was frozen at {} (ledger entry 1); its declaration changed since (field `title`) (R2)\n --> manifests/main.yaml:2:3\n",
        at(&p, 1)
    );
    assert!(err.starts_with(&want), "{err}");
    // Formatting and comments are not the declaration.
    std::fs::write(
        p.join("manifests/main.yaml"),
        PREREG.replace(
            "    title: The plan\n",
            "    # a comment\n    title:   \"The plan\"\n",
        ),
    )
    .unwrap();
    p.validate_ok();
}

#[test]
fn an_amendment_frozen_after_an_affected_run_started_is_refused() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    // Without the amendment frozen, the run it affects may not start (R3).
    let err = fails(&p, &["run", "train@seed=2"], 1);
    assert!(
        err.contains(
            "run `train@seed=2` is affected by amendment `late`, which is not frozen (R3)"
        ),
        "{err}"
    );
    // Run it as if the amendment did not exist, then try to freeze the amendment.
    std::fs::write(
        p.join("manifests/main.yaml"),
        PREREG.replace("affects: [\"train@seed=2\"]", "affects: [\"train@seed=1\"]"),
    )
    .unwrap();
    // The declaration of the prereg is unchanged: only the amendment moved.
    ok(&p, &["run", "train@seed=2"]);
    std::fs::write(p.join("manifests/main.yaml"), PREREG).unwrap();
    let records = std::fs::read_to_string(p.join("records/train@seed=2.jsonl")).unwrap();
    let started: serde_json::Value = serde_json::from_str(records.lines().next().unwrap()).unwrap();
    let err = fails(&p, &["freeze", "late", "--yes"], 1);
    assert_eq!(
        err,
        format!(
            "error: amendment `late` comes too late: `train@seed=2` first started at {} (R3)\n  = hint: an amendment must be frozen before the first execution of any run it affects; declare new runs, or an invalidation\n",
            started["start"].as_str().unwrap()
        )
    );
    // Nothing was appended: the freeze, and the checkpoint of the run.
    let kinds: Vec<_> = entries(&p).iter().map(|e| e["kind"].clone()).collect();
    assert_eq!(kinds, ["freeze", "checkpoint"]);
}

#[test]
fn an_amendment_makes_its_runs_amended_and_its_prediction_not_applicable() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["freeze", "late", "--yes"]);
    assert_eq!(entries(&p)[1]["kind"], "amend");
    ok(&p, &["run"]);
    let all = ok(&p, &["status", "--all"]).stdout;
    assert_eq!(
        all,
        "up-to-date  confirmatory  train@seed=1\nup-to-date  amended       train@seed=2\nup-to-date  exploratory   explore\nup-to-date  confirmatory  summary\nup-to-date  confirmatory  main\n"
    );
    let rec = std::fs::read_to_string(p.join("records/train@seed=2.jsonl")).unwrap();
    let ended: serde_json::Value = serde_json::from_str(rec.lines().nth(1).unwrap()).unwrap();
    assert_eq!(ended["status"], "amended");
    assert_eq!(ended["prereg_digest"], entries(&p)[0]["content"]);
    let pred = ok(&p, &["show", "prediction", "gate", "--json"]).stdout;
    let pred: serde_json::Value = serde_json::from_str(&pred).unwrap();
    assert_eq!(pred["outcome"], "not_applicable");
    assert_eq!(pred["reason"], "the gate moved");
    assert_eq!(pred["amended_by"], "late");
}

#[test]
fn an_invalidated_run_invalidates_its_audit_and_a_table_refuses_it() {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["freeze", "late", "--yes"]);
    ok(&p, &["freeze", "bad-seed", "--yes"]);
    assert_eq!(entries(&p)[2]["kind"], "invalidate");
    let show = ok(&p, &["show", "summary", "--json"]).stdout;
    let show: serde_json::Value = serde_json::from_str(&show).unwrap();
    assert_eq!(show["status"], "invalidated");
    std::fs::write(
        p.join("templates/t.tex.j2"),
        "{{ audits[context.audit].mean }}\n",
    )
    .unwrap();
    let err = fails(&p, &["run", "main"], 3);
    assert!(
        err.contains("error: `main` failed: table `main` refuses `summary` (invalidated): weaker than its `require` (exploratory) and not in its `allow`, so those cells show `refused` (R4); an exhibit of invalidated results lists `allow: [invalidated]`"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(p.join("tables/main.tex")).unwrap(),
        "\\textcolor{red}{\\textbf{refused}}\n"
    );
    // An exhibit says so.
    std::fs::write(
        p.join("manifests/main.yaml"),
        PREREG.replace(
            "    context: {audit: summary}\n",
            "    context: {audit: summary}\n    allow: [invalidated]\n",
        ),
    )
    .unwrap();
    ok(&p, &["run", "main"]);
}

const ARTIFACTS: &str = r#"preregistrations:
  plan:
    title: The plan
    text: prereg/plan.md
artifacts:
  trials:
    path: data/trials.csv
    status: confirmatory
    prereg: plan
    blind_to: key
sealed:
  key:
    path: secret/key.json
runs:
  score:
    cmd: cat {{ artifact("trials") }} > {{ outs.o }}
    outs: {o: out/score.txt}
    status: exploratory
    blind_to: key
"#;

fn artifacts() -> Project {
    Project::with_manifest(ARTIFACTS)
        .file("prereg/plan.md", "plan\n")
        .file("data/trials.csv", "trial,ok\n1,1\n")
        .file("secret/key.json", "{\"clip-1\": \"treated\"}\n")
}

#[test]
fn a_confirmatory_artifact_recorded_before_its_prereg_is_refused() {
    let p = artifacts();
    let err = fails(&p, &["record", "trials"], 1);
    assert_eq!(
        err,
        "error: artifact `trials` is confirmatory but its preregistration `plan` is not frozen: a confirmatory measurement is recorded after its plan (R5)\n  = hint: freeze it first with `dossier freeze plan`, or declare the artifact `status: exploratory`\n"
    );
    ok(&p, &["freeze", "plan", "--yes"]);
    let out = ok(&p, &["record", "trials"]);
    let e = &entries(&p)[1];
    assert_eq!(e["kind"], "record");
    assert_eq!(e["content"], sha256_hex_python(b"trial,ok\n1,1\n").as_str());
    assert!(
        out.stderr
            .starts_with("recorded `trials` (`data/trials.csv`, 13 bytes, sha256 "),
        "{}",
        out.stderr
    );
    // The same content again: nothing to do; changed content: refused.
    ok(&p, &["record", "trials"]);
    std::fs::write(p.join("data/trials.csv"), "trial,ok\n1,0\n").unwrap();
    let err = fails(&p, &["record", "trials"], 1);
    assert!(
        err.contains("`data/trials.csv` changed since (R2)"),
        "{err}"
    );
    assert_eq!(entries(&p).len(), 2);
}

#[test]
fn the_rules_audit_flags_a_record_that_precedes_its_freeze() {
    // Recorded while declared exploratory, then declared confirmatory and frozen: R5 by history.
    let p = Project::with_manifest(&ARTIFACTS.replace(
        "    status: confirmatory\n    prereg: plan\n    blind_to: key\n",
        "    status: exploratory\n",
    ))
    .file("prereg/plan.md", "plan\n")
    .file("data/trials.csv", "trial,ok\n1,1\n")
    .file("secret/key.json", "{}\n");
    ok(&p, &["record", "trials"]);
    std::fs::write(
        p.join("manifests/main.yaml"),
        ARTIFACTS
            .replace("    blind_to: key\n    status", "    status")
            .replace(
                "    prereg: plan\n    blind_to: key\n",
                "    prereg: plan\n",
            ),
    )
    .unwrap();
    ok(&p, &["freeze", "plan", "--yes"]);
    let out = p.run(&["ledger", "rules"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert_eq!(
        out.stdout,
        "R5  confirmatory artifact `trials` was recorded (entry 1) before `plan` was frozen (entry 2)\n"
    );
}

#[test]
fn unseal_waits_for_every_blind_run_and_the_commitment_is_checkable_by_hand() {
    let p = artifacts();
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["seal", "key"]);
    let seal = entries(&p)[1].clone();
    assert_eq!(seal["kind"], "seal");
    assert!(
        seal.get("nonce").is_none(),
        "the nonce is not in the ledger"
    );
    let err = fails(&p, &["unseal", "key"], 1);
    assert_eq!(
        err,
        "error: cannot unseal `key`: what is blind to it has not finished: run `score` (never run), artifact `trials` (not recorded) (R6)\n"
    );
    ok(&p, &["record", "trials"]);
    ok(&p, &["run"]);
    ok(&p, &["unseal", "key"]);
    let unseal = entries(&p)
        .into_iter()
        .rfind(|e| e["kind"] == "unseal")
        .unwrap();
    assert_eq!(unseal["kind"], "unseal");
    let nonce = unseal["nonce"].as_str().unwrap();
    assert_eq!(nonce.len(), 64);
    // Independently: sha256("dossier-seal-v1\0" ‖ nonce ‖ bytes), computed by Python.
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import hashlib,sys; print(hashlib.sha256(b'dossier-seal-v1\\0' + bytes.fromhex(sys.argv[1]) + open(sys.argv[2],'rb').read()).hexdigest())",
            nonce,
            p.join("secret/key.json").to_str().unwrap(),
        ])
        .output()
        .expect("python3");
    let by_hand = String::from_utf8(out.stdout).unwrap();
    assert_eq!(by_hand.trim(), seal["content"].as_str().unwrap());
    assert_eq!(unseal["content"], seal["content"]);
    ok(&p, &["ledger", "verify"]);
    // Once unsealed, no blind data may be recorded any more.
    let out = p.run(&["ledger", "rules"]);
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
}

#[test]
fn a_blind_run_may_not_read_its_sealed_file() {
    let p = Project::with_manifest(&ARTIFACTS.replace(
        "    cmd: cat {{ artifact(\"trials\") }} > {{ outs.o }}\n",
        "    cmd: cat secret/key.json > {{ outs.o }}\n    deps: [secret/key.json]\n",
    ))
    .file("prereg/plan.md", "plan\n")
    .file("data/trials.csv", "x\n")
    .file("secret/key.json", "{}\n");
    let err = p.validate_err();
    assert!(
        err.starts_with("error: run `score` is blind to `key` but depends on its sealed file `secret/key.json` (R6)\n"),
        "{err}"
    );
}

/// A clock for entries written by the library directly.
struct At(SystemTime);
impl dossier::base::clock::Clock for At {
    fn now(&self) -> SystemTime {
        self.0
    }
}

#[test]
fn a_clock_that_goes_backwards_is_refused() {
    let p = project();
    // An entry from the future, written through the library (a valid chain).
    let mut ledger = dossier::ledger::chain::Ledger::load(p.path()).unwrap();
    let future = SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(4_102_444_800); // 2100-01-01
    let decl = serde_json::json!({});
    let digest = dossier::ledger::chain::decision_digest(
        dossier::ledger::chain::Kind::Invalidate,
        "other",
        &decl,
        &Default::default(),
        None,
    );
    ledger
        .append(
            p.path(),
            &At(future),
            &dossier::ledger::git::NoGit,
            dossier::ledger::chain::Kind::Invalidate,
            "other",
            digest,
            [("declaration".to_owned(), decl)].into_iter().collect(),
        )
        .unwrap();
    let err = fails(&p, &["freeze", "plan", "--yes"], 1);
    assert!(
        err.contains("error: the clock went backwards: it says "),
        "{err}"
    );
    assert!(
        err.contains(
            "but entry 1 of `dossier.ledger` was written at 2100-01-01T00:00:00.000000Z\n"
        ),
        "{err}"
    );
    assert_eq!(entries(&p).len(), 1);
}

/// A ledger of four entries.
fn four() -> Project {
    let p = project();
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["freeze", "late", "--yes"]);
    ok(&p, &["freeze", "bad-seed", "--yes"]);
    p
}

fn lines(p: &Project) -> Vec<String> {
    std::fs::read_to_string(p.join("dossier.ledger"))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

fn write_lines(p: &Project, lines: &[String]) {
    std::fs::write(p.join("dossier.ledger"), lines.join("\n") + "\n").unwrap();
}

#[test]
fn verify_names_an_entry_with_one_byte_changed() {
    let p = four();
    let head = ok(&p, &["ledger", "head"]).stdout;
    assert_eq!(head.trim().len(), 64);
    assert_eq!(
        ok(&p, &["ledger", "verify"]).stderr,
        format!(
            "ledger ok: 3 entries, head {}  whole-entry digests: entries 1–3\n",
            head
        )
    );
    // Independently, with Python: each entry's `digest` is the sha256 of its canonical bytes
    // (sorted keys, no spaces) without the `digest` member.
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import hashlib,json,sys\nfor l in open(sys.argv[1]):\n e=json.loads(l); d=e.pop('digest')\n print(d==hashlib.sha256(json.dumps(e,sort_keys=True,separators=(',',':'),ensure_ascii=False).encode()).hexdigest())",
            p.join("dossier.ledger").to_str().unwrap(),
        ])
        .output()
        .expect("python3");
    assert_eq!(String::from_utf8_lossy(&out.stdout), "True\nTrue\nTrue\n");
    // One byte of entry 2's reason (inside its declaration).
    let mut l = lines(&p);
    l[1] = l[1].replacen("the gate moved", "the gate moveD", 1);
    write_lines(&p, &l);
    let err = fails(&p, &["ledger", "verify"], 1);
    assert_eq!(
        err,
        "error: `dossier.ledger` entry 2: its bytes no longer hash to its `digest`: amend `late` was edited after it was written\n"
    );
    // One byte of entry 1's time: its whole-entry digest covers it.
    let p = four();
    let mut l = lines(&p);
    let t = at(&p, 1);
    let changed = t.replacen("Z", "", 1);
    let last = changed.chars().last().unwrap();
    let bumped = if last == '9' {
        '8'
    } else {
        ((last as u8) + 1) as char
    };
    let changed = format!("{}{}Z", &changed[..changed.len() - 1], bumped);
    l[0] = l[0].replacen(&t, &changed, 1);
    write_lines(&p, &l);
    let err = fails(&p, &["ledger", "verify"], 1);
    assert_eq!(
        err,
        "error: `dossier.ledger` entry 1: its bytes no longer hash to its `digest`: freeze `plan` was edited after it was written\n"
    );
    // Nothing is appended to a broken ledger: the project does not even validate.
    let err = fails(&p, &["freeze", "plan", "--yes"], 1);
    assert!(
        err.starts_with(
            "error: `dossier.ledger` entry 1: its bytes no longer hash to its `digest`"
        ),
        "{err}"
    );
    assert_eq!(lines(&p).len(), 3);
}

#[test]
fn verify_names_a_deleted_entry_and_two_reordered_ones() {
    let p = four();
    let mut l = lines(&p);
    l.remove(1);
    write_lines(&p, &l);
    let err = fails(&p, &["ledger", "verify"], 1);
    assert_eq!(
        err,
        "error: `dossier.ledger` entry 2: `seq` is 3 where 2 was expected (an entry was deleted, inserted or moved)\n"
    );
    let p = four();
    let mut l = lines(&p);
    l.swap(1, 2);
    write_lines(&p, &l);
    let err = fails(&p, &["ledger", "verify"], 1);
    assert_eq!(
        err,
        "error: `dossier.ledger` entry 2: `seq` is 3 where 2 was expected (an entry was deleted, inserted or moved)\n"
    );
    // And validation refuses a broken ledger.
    let err = p.validate_err();
    assert!(
        err.starts_with("error: `dossier.ledger` entry 2: `seq` is 3"),
        "{err}"
    );
}

#[test]
fn a_ledger_line_that_is_not_its_entrys_canonical_bytes_is_named() {
    // The chain a reviewer checks with `sha256sum` is the chain dossier checks: a line with the
    // same entry in other bytes (a space, a CR, reordered keys) fails.
    for (what, spoil) in [
        (
            "a space",
            &(|l: &str| l.replacen("\"seq\":", "\"seq\": ", 1)) as &dyn Fn(&str) -> String,
        ),
        ("a carriage return", &|l: &str| format!("{l}\r")),
        ("reordered keys", &|l: &str| {
            let v: serde_json::Map<String, serde_json::Value> = serde_json::from_str(l).unwrap();
            let mut pairs: Vec<String> = v
                .iter()
                .map(|(k, v)| format!("{}:{}", serde_json::to_string(k).unwrap(), v))
                .collect();
            pairs.reverse();
            format!("{{{}}}", pairs.join(","))
        }),
    ] {
        let p = four();
        let mut l = lines(&p);
        l[2] = spoil(&l[2]);
        write_lines(&p, &l);
        let err = fails(&p, &["ledger", "verify"], 1);
        assert!(
            err.starts_with(
                "error: `dossier.ledger` entry 3: its line is not the entry's canonical bytes"
            ),
            "{what}: {err}"
        );
    }
}

#[test]
fn ledger_list_and_head_print_json() {
    let p = four();
    let list: serde_json::Value =
        serde_json::from_str(&ok(&p, &["ledger", "list", "--json"]).stdout).unwrap();
    assert_eq!(list.as_array().unwrap().len(), 3);
    assert_eq!(list[1]["prev"].as_str().unwrap().len(), 64);
    // Each entry's hash is the sha256 of its line, the next entry's `prev`: what `--anchor`
    // takes.
    let first = lines(&p).remove(0);
    assert_eq!(
        list[0]["hash"],
        sha256_hex_python(first.as_bytes()).as_str()
    );
    assert_eq!(list[0]["hash"], list[1]["prev"]);
    let head: serde_json::Value =
        serde_json::from_str(&ok(&p, &["ledger", "head", "--json"]).stdout).unwrap();
    assert_eq!(head["entries"], 3);
    // The head is the sha256 of the last line (sha256sum can check it).
    let last = lines(&p).pop().unwrap();
    assert_eq!(head["head"], sha256_hex_python(last.as_bytes()).as_str());
    let text = ok(&p, &["ledger", "list"]).stdout;
    assert_eq!(text.lines().count(), 3);
    assert!(
        text.lines().nth(1).unwrap().contains("amend       late"),
        "{text}"
    );
    assert!(
        text.lines()
            .next()
            .unwrap()
            .ends_with(&format!("hash {}", list[0]["hash"].as_str().unwrap())),
        "{text}"
    );
}
