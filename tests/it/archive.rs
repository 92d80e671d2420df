//! The release archive: `dossier pack` is deterministic and writes a bag the Library
//! of Congress `bagit` tool accepts; `dossier verify` passes it, names each tampering with its
//! own code and file, and rejects adversarial tars built here header by header — never writing
//! anything, never panicking.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::Command;

use sha2::{Digest, Sha256, Sha512};

use crate::harness::{Output, Project};

const MANIFEST: &str = r#"splits:
  all: {range: [0, 10]}
preregistrations:
  plan:
    title: The plan
    text: prereg/plan.md
runs:
  train:
    matrix: {seed: [1, 2]}
    cmd: sh scripts/train.sh {{ seed }} {{ split("all") }} > {{ outs.o }}
    deps: [scripts/train.sh]
    outs: {o: "out/train{{ seed }}.txt"}
    status: confirmatory
    prereg: plan
audits:
  summary:
    kind: summary
    values: out("train@seed=1", "o")
tables:
  main:
    template: templates/t.tex.j2
    out: tables/main.tex
    context: {audit: summary}
  preds:
    template: predictions
    out: tables/preds.tex
"#;

const CHECKLIST: &str = r#"items:
  - id: prereg
    text: The preregistration text is released.
    require: [preregistrations, "prereg/*.md"]
  - id: tables
    text: The tables come from audit results.
    require: [tables, audits, "tables/*.tex.json"]
  - id: records
    text: Every execution is recorded, with the splits.
    require: [records, splits, ".dossier/splits/*.txt"]
"#;

fn sha256_hex(b: &[u8]) -> String {
    hex(&Sha256::digest(b))
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Runs the binary with `SOURCE_DATE_EPOCH` set, in `cwd`.
pub(crate) fn dossier(cwd: &Path, epoch: &str, args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_dossier"))
        .current_dir(cwd)
        .args(args)
        .env("NO_COLOR", "1")
        .env("SOURCE_DATE_EPOCH", epoch)
        .env_remove("CI_NEVER_SET")
        .output()
        .expect("run dossier");
    Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn ok(p: &Project, args: &[&str]) -> Output {
    let out = dossier(p.path(), "1700000000", args);
    assert_eq!(
        out.code,
        0,
        "`dossier {}`\nstdout:\n{}\nstderr:\n{}",
        args.join(" "),
        out.stdout,
        out.stderr
    );
    out
}

/// A campaign that ran: a frozen preregistration, two executed runs, an audit result, a table
/// with its sidecar, a checklist.
pub(crate) fn campaign() -> Project {
    let p = Project::with_manifest(MANIFEST)
        .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
        .file("scripts/train.sh", "echo \"$1\"\n")
        .file(
            "templates/t.tex.j2",
            "mean & {{ audits[context.audit].mean | num(2) }} \\\\\n",
        )
        .file("archive/checklist.yaml", CHECKLIST)
        .file("notes/unrelated.txt", "not released\n");
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["run"]);
    p
}

/// Packs `p` (to `out` relative to the project, default name when `None`); returns the
/// archive's bytes and the identity printed.
pub(crate) fn pack(p: &Project, epoch: &str, out: Option<&str>) -> (Vec<u8>, String, PathBuf) {
    let mut args = vec!["pack"];
    if let Some(o) = out {
        args.extend(["--out", o]);
    }
    let o = dossier(p.path(), epoch, &args);
    assert_eq!(o.code, 0, "pack failed:\n{}", o.stderr);
    let path = p.join(out.unwrap_or("t-1.tar"));
    let bytes = std::fs::read(&path).expect("archive written");
    (bytes, o.stdout.trim().to_owned(), path)
}

/// What an author who insists gets: `pack --allow-findings` (after checking that plain `pack`
/// refuses); the archive's bytes.
fn pack_despite_findings(p: &Project) -> Vec<u8> {
    let o = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(
        o.code, 1,
        "pack refuses what verify would find:\n{}",
        o.stderr
    );
    let o = dossier(p.path(), "1700000000", &["pack", "--allow-findings"]);
    assert_eq!(o.code, 0, "pack --allow-findings failed:\n{}", o.stderr);
    std::fs::read(p.join("t-1.tar")).expect("archive written")
}

/// `dossier verify ARCHIVE --json ARGS` in an empty directory, which must stay empty.
pub(crate) fn verify(archive: &[u8], args: &[&str]) -> (Output, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let cwd = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.tar");
    std::fs::write(&path, archive).unwrap();
    let mut all = vec!["verify", path.to_str().unwrap(), "--json"];
    all.extend_from_slice(args);
    let out = dossier(cwd.path(), "0", &all);
    assert!(
        out.code == 0 || out.code == 1,
        "exit {} (a panic?)\n{}",
        out.code,
        out.stderr
    );
    let names = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect::<Vec<_>>()
    };
    assert!(names(cwd.path()).is_empty(), "verify wrote into its cwd");
    assert_eq!(
        names(dir.path()).len(),
        1,
        "verify wrote beside the archive"
    );
    let json: serde_json::Value = serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}):\n{}\n{}", out.stdout, out.stderr));
    (out, json)
}

/// `(code, subject)` of every finding.
pub(crate) fn findings(json: &serde_json::Value) -> Vec<(String, String)> {
    json["findings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["code"].as_str().unwrap().to_owned(),
                f["subject"].as_str().unwrap().to_owned(),
            )
        })
        .collect()
}

pub(crate) fn has(json: &serde_json::Value, code: &str, subject: &str) -> bool {
    findings(json)
        .iter()
        .any(|(c, s)| c == code && s == subject)
}

/// The files of a tar: `(path, bytes, mode)`, directories left out.
pub(crate) fn files_of(tar_bytes: &[u8]) -> Vec<(String, Vec<u8>, u32)> {
    let mut a = tar::Archive::new(tar_bytes);
    let mut out = Vec::new();
    for e in a.entries().unwrap() {
        let mut e = e.unwrap();
        if e.header().entry_type().is_dir() {
            continue;
        }
        let path = e.path().unwrap().to_string_lossy().into_owned();
        let mode = e.header().mode().unwrap();
        let mut b = Vec::new();
        e.read_to_end(&mut b).unwrap();
        out.push((path, b, mode));
    }
    out
}

/// Writes files into a tar with plain ustar headers (no directories).
pub(crate) fn tar_of(files: &[(String, Vec<u8>, u32)]) -> Vec<u8> {
    let mut b = tar::Builder::new(Vec::new());
    for (path, bytes, mode) in files {
        let mut h = tar::Header::new_ustar();
        h.set_size(bytes.len() as u64);
        h.set_mode(*mode);
        h.set_entry_type(tar::EntryType::Regular);
        b.append_data(&mut h, path, bytes.as_slice()).unwrap();
    }
    b.into_inner().unwrap()
}

/// What a forger does after editing payload: recompute both manifests, the Payload-Oxum and
/// the tag manifest, so that only dossier's semantic checks can tell.
pub(crate) fn rebag(files: &mut Vec<(String, Vec<u8>, u32)>) {
    rebag_with(files, true)
}

/// [`rebag`], leaving bag-info's ledger head as it was when `recompute_head` is false.
fn rebag_with(files: &mut Vec<(String, Vec<u8>, u32)>, recompute_head: bool) {
    let top = files[0].0.split('/').next().unwrap().to_owned();
    let data = format!("{top}/data/");
    let mut payload: Vec<(String, Vec<u8>)> = files
        .iter()
        .filter(|f| f.0.starts_with(&data))
        .map(|f| (f.0[top.len() + 1..].to_owned(), f.1.clone()))
        .collect();
    payload.sort();
    let m256: String = payload
        .iter()
        .map(|(p, b)| format!("{}  {p}\n", sha256_hex(b)))
        .collect();
    let m512: String = payload
        .iter()
        .map(|(p, b)| format!("{}  {p}\n", hex(&Sha512::digest(b))))
        .collect();
    let octets: usize = payload.iter().map(|(_, b)| b.len()).sum();
    // A consistent forger publishes the head of the ledger they ship.
    let head = payload
        .iter()
        .find(|(p, _)| p == "data/dossier.ledger")
        .and_then(|(_, b)| String::from_utf8(b.clone()).ok())
        .and_then(|t| t.lines().last().map(|l| sha256_hex(l.as_bytes())))
        .unwrap_or_else(|| "0".repeat(64));
    let set = |files: &mut Vec<(String, Vec<u8>, u32)>, name: &str, bytes: Vec<u8>| {
        let path = format!("{top}/{name}");
        files.retain(|f| f.0 != path);
        files.push((path, bytes, 0o644));
    };
    let info_path = format!("{top}/bag-info.txt");
    let info = files.iter().find(|f| f.0 == info_path).unwrap().1.clone();
    let info: String = String::from_utf8(info)
        .unwrap()
        .lines()
        .map(|l| {
            if l.starts_with("Payload-Oxum:") {
                format!("Payload-Oxum: {octets}.{}\n", payload.len())
            } else if recompute_head && l.starts_with("Dossier-Ledger-Head:") {
                format!("Dossier-Ledger-Head: {head}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    set(files, "bag-info.txt", info.into_bytes());
    set(files, "manifest-sha256.txt", m256.into_bytes());
    set(files, "manifest-sha512.txt", m512.into_bytes());
    let tag = |name: &str, files: &Vec<(String, Vec<u8>, u32)>| {
        let path = format!("{top}/{name}");
        let b = &files.iter().find(|f| f.0 == path).unwrap().1;
        format!("{}  {name}\n", sha256_hex(b))
    };
    let tm: String = [
        "bag-info.txt",
        "bagit.txt",
        "manifest-sha256.txt",
        "manifest-sha512.txt",
    ]
    .iter()
    .map(|n| tag(n, files))
    .collect();
    set(files, "tagmanifest-sha256.txt", tm.into_bytes());
    files.sort();
}

pub(crate) fn edit(
    files: &mut [(String, Vec<u8>, u32)],
    suffix: &str,
    f: impl FnOnce(&mut Vec<u8>),
) {
    let e = files
        .iter_mut()
        .find(|e| e.0.ends_with(suffix))
        .unwrap_or_else(|| panic!("no `{suffix}` in the archive"));
    f(&mut e.1);
}

#[test]
fn a_packed_campaign_verifies_with_its_checklist_and_published_head() {
    let p = campaign();
    let head = ok(&p, &["ledger", "head"]).stdout.trim().to_owned();
    let (bytes, identity, path) = pack(&p, "1700000000", None);
    // The identity is the sha256 of the tar, and is written beside it.
    assert_eq!(identity, sha256_hex(&bytes));
    assert_eq!(
        std::fs::read_to_string(path.with_file_name("t-1.sha256")).unwrap(),
        format!("{identity}  t-1.tar\n")
    );
    let names: Vec<String> = files_of(&bytes).into_iter().map(|f| f.0).collect();
    for want in [
        "t-1/bagit.txt",
        "t-1/data/dossier.yaml",
        "t-1/data/manifests/main.yaml",
        "t-1/data/dossier.ledger",
        "t-1/data/dossier.lock",
        "t-1/data/records/train@seed=1.jsonl",
        "t-1/data/out/train2.txt",
        "t-1/data/prereg/plan.md",
        "t-1/data/scripts/train.sh",
        "t-1/data/templates/t.tex.j2",
        "t-1/data/results/audits/summary.json",
        "t-1/data/tables/main.tex",
        "t-1/data/tables/main.tex.json",
        "t-1/data/.dossier/splits/all.txt",
        "t-1/data/archive/checklist.yaml",
    ] {
        assert!(names.contains(&want.to_owned()), "{want} not in {names:?}");
    }
    assert!(!names.iter().any(|n| n.contains("unrelated")), "{names:?}");
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(names, sorted, "entries in byte order");

    let (out, json) = verify(&bytes, &["--expect-head", &head]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(json["ok"], true);
    assert_eq!(json["ledger_head"], head.as_str());
    assert!(
        out.stderr
            .contains("  ok    prereg: The preregistration text is released.\n"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.ends_with("verified: no finding\n"),
        "{}",
        out.stderr
    );
    let items: Vec<&str> = json["checklist"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["id"].as_str().unwrap())
        .collect();
    assert_eq!(items, ["prereg", "tables", "records"]);

    // Another published head: a wholly regenerated ledger would not pass.
    let (out, json) = verify(&bytes, &["--expect-head", &"ab".repeat(32)]);
    assert_eq!(out.code, 1);
    assert!(has(&json, "head-mismatch", "data/dossier.ledger"), "{json}");

    // A gzipped archive holds the same tar.
    let (gz, gz_identity, _) = pack(&p, "1700000000", Some("t-1.tar.gz"));
    assert_eq!(&gz[..2], [0x1f, 0x8b]);
    assert_eq!(gz_identity, identity);
    let mut tar = Vec::new();
    flate2::read::GzDecoder::new(gz.as_slice())
        .read_to_end(&mut tar)
        .unwrap();
    assert_eq!(tar, bytes);
    let (out, json) = verify(&gz, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(json["gzip"], true);
}

#[test]
fn packing_twice_gives_the_same_bytes_and_another_epoch_only_other_times() {
    let p = campaign();
    let (a, _, _) = pack(&p, "1700000000", None);
    let (b, _, _) = pack(&p, "1700000000", None);
    assert!(a == b, "same state, same epoch: byte-identical archives");
    let (gz1, _, _) = pack(&p, "1700000000", Some("x.tgz"));
    let (gz2, _, _) = pack(&p, "1700000000", Some("x.tgz"));
    assert!(gz1 == gz2, "gzip is deterministic too");
    let (c, _, _) = pack(&p, "1800000000", None);
    assert!(a != c, "another SOURCE_DATE_EPOCH changes the bytes");
    let manifests = |bytes: &[u8]| -> Vec<(String, Vec<u8>)> {
        files_of(bytes)
            .into_iter()
            .filter(|f| {
                f.0.ends_with("/manifest-sha256.txt") || f.0.ends_with("/manifest-sha512.txt")
            })
            .map(|f| (f.0, f.1))
            .collect()
    };
    assert_eq!(manifests(&a).len(), 2);
    assert_eq!(manifests(&a), manifests(&c), "the same payload");
    // Every header carries the epoch, uid/gid 0, no names, and 0644/0755.
    let mut arch = tar::Archive::new(a.as_slice());
    for e in arch.entries().unwrap() {
        let e = e.unwrap();
        let h = e.header();
        assert_eq!(h.mtime().unwrap(), 1_700_000_000);
        assert_eq!((h.uid().unwrap(), h.gid().unwrap()), (0, 0));
        assert_eq!(h.username_bytes(), Some(&b""[..]));
        assert!(
            matches!(h.mode().unwrap(), 0o644 | 0o755),
            "{:o}",
            h.mode().unwrap()
        );
        assert!(h.as_ustar().is_some(), "ustar headers, no PAX");
    }
}

#[test]
fn the_extracted_bag_validates_with_the_library_of_congress_bagit_tool() {
    let have = Command::new("python3")
        .args(["-c", "import bagit"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install the bagit Python package (`pip install bagit`)"
        );
        eprintln!("skipped: the Python `bagit` package is missing (`pip install bagit`)");
        return;
    }
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let dir = tempfile::tempdir().unwrap();
    tar::Archive::new(bytes.as_slice())
        .unpack(dir.path())
        .unwrap();
    let out = Command::new("python3")
        .args(["-m", "bagit", "--validate"])
        .arg(dir.path().join("t-1"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("is valid"), "{stderr}");
    // And the tool notices a flipped byte, as dossier does.
    let f = dir.path().join("t-1/data/out/train1.txt");
    let mut b = std::fs::read(&f).unwrap();
    b[0] ^= 1;
    std::fs::write(&f, b).unwrap();
    let out = Command::new("python3")
        .args(["-m", "bagit", "--validate"])
        .arg(dir.path().join("t-1"))
        .output()
        .unwrap();
    assert!(!out.status.success());
}

#[test]
fn tampering_is_named_with_its_own_code_and_file() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let files = files_of(&bytes);
    let check = |files: &[(String, Vec<u8>, u32)], code: &str, subject: &str| {
        let (out, json) = verify(&tar_of(files), &[]);
        assert_eq!(out.code, 1, "{}", out.stderr);
        assert!(
            has(&json, code, subject),
            "want {code} {subject}: {:?}",
            findings(&json)
        );
        assert!(
            out.stderr.contains(&format!("error[{code}] `{subject}`")),
            "{}",
            out.stderr
        );
    };
    // Rewritten without any change, the archive still verifies: what follows is the edit.
    let (out, _) = verify(&tar_of(&files), &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);

    let mut f = files.clone();
    edit(&mut f, "data/out/train1.txt", |b| b[0] ^= 1);
    check(&f, "hash-mismatch", "data/out/train1.txt");

    let mut f = files.clone();
    f.push(("t-1/data/extra.txt".to_owned(), b"x\n".to_vec(), 0o644));
    check(&f, "unlisted-file", "data/extra.txt");

    let mut f = files.clone();
    f.retain(|e| !e.0.ends_with("data/scripts/train.sh"));
    check(&f, "missing-file", "data/scripts/train.sh");

    let mut f = files.clone();
    edit(&mut f, "/manifest-sha256.txt", |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        let line = text
            .lines()
            .find(|l| l.ends_with("data/dossier.yaml"))
            .unwrap();
        let edited = format!("{}{}", "0".repeat(64), &line[64..]);
        *b = text.replace(line, &edited).into_bytes();
    });
    check(&f, "tag-hash-mismatch", "manifest-sha256.txt");
    check(&f, "hash-mismatch", "data/dossier.yaml");

    // A forger who also re-bags: the semantic checks still tell.
    let mut f = files.clone();
    edit(&mut f, "data/dossier.ledger", |b| {
        *b = String::from_utf8(b.clone())
            .unwrap()
            .replace("The plan", "The plot")
            .into_bytes();
    });
    rebag_with(&mut f, false);
    check(&f, "ledger-chain", "data/dossier.ledger");

    let mut f = files.clone();
    edit(&mut f, "data/prereg/plan.md", |b| {
        b.extend_from_slice(b"And a third.\n")
    });
    rebag(&mut f);
    check(&f, "frozen-edited", "data/prereg/plan.md");

    let mut f = files.clone();
    edit(&mut f, "data/results/audits/summary.json", |b| {
        *b = b"{\"mean\": 9.5}\n".to_vec();
    });
    rebag(&mut f);
    check(&f, "sidecar-mismatch", "data/results/audits/summary.json");

    let mut f = files.clone();
    edit(&mut f, "data/out/train2.txt", |b| b.push(b'!'));
    rebag(&mut f);
    check(&f, "lock-mismatch", "data/out/train2.txt");

    // A placeholder slipped into a table after packing (and the bag redone).
    let mut f = files.clone();
    edit(&mut f, "data/tables/main.tex", |b| {
        b.extend_from_slice(b"\\textcolor{red}{\\textbf{??}}\n")
    });
    rebag(&mut f);
    check(&f, "placeholder", "data/tables/main.tex");

    // A frozen confirmatory run's declaration edited in the archived manifest (the bag redone):
    // the freeze committed it.
    let mut f = files.clone();
    edit(&mut f, "data/manifests/main.yaml", |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        *b = text.replace("seed: [1, 2]", "seed: [2, 1]").into_bytes();
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    // Named where the archived manifest declares it.
    assert!(
        findings(&json)
            .iter()
            .any(|(code, subject)| code == "frozen-edited"
                && subject.starts_with("data/manifests/main.yaml:")),
        "{:?}",
        findings(&json)
    );
    assert!(
        out.stderr
            .contains("confirmatory run `train` changed since preregistration `plan` was frozen"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_table_with_a_placeholder_is_not_packed_unless_allowed() {
    // The template asks for a field the audit does not have: the table shows a placeholder.
    let p = campaign().file(
        "templates/t.tex.j2",
        "mean & {{ audits[context.audit].no_such | num(2) }} \\\\\n",
    );
    let run = ok(&p, &["run"]);
    assert!(run.stderr.contains("has 1 placeholder"), "{}", run.stderr);
    let out = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("error: table `main` (`tables/main.tex`) has 1 placeholder where a value is missing; run its audits, or pass `--allow-placeholders`"),
        "{}",
        out.stderr
    );
    assert!(!p.join("t-1.tar").exists());
    let (bytes, _, _) = {
        let o = dossier(p.path(), "1700000000", &["pack", "--allow-placeholders"]);
        assert_eq!(o.code, 0, "{}", o.stderr);
        (std::fs::read(p.join("t-1.tar")).unwrap(), (), ())
    };
    let (_, json) = verify(&bytes, &[]);
    assert!(has(&json, "placeholder", "data/tables/main.tex"), "{json}");
}

#[test]
fn names_bagit_cannot_carry_or_that_collide_are_refused_at_pack_time() {
    let manifest = format!("{MANIFEST}release:\n  include: [\"extra/**\"]\n");
    let p = Project::with_manifest(&manifest)
        .file("prereg/plan.md", "# The plan\n")
        .file("scripts/train.sh", "echo\n")
        .file("templates/t.tex.j2", "x\n")
        .file("extra/100%.txt", "a\n")
        .file("extra/Read.me", "b\n")
        .file("extra/read.ME", "c\n")
        .file("extra/caf\u{e9}.txt", "d\n")
        .file("extra/cafe\u{301}.txt", "e\n");
    let out = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    for want in [
        "error: cannot pack `extra/100%.txt`: its name contains `%`",
        "error: cannot pack both `extra/Read.me` and `extra/read.ME`: their names collide under Unicode normalization or case folding",
        "under Unicode normalization or case folding",
    ] {
        assert!(out.stderr.contains(want), "{want}\n{}", out.stderr);
    }
    assert!(out.stderr.contains("caf"), "{}", out.stderr);
    assert!(!p.join("t-1.tar").exists());
}

#[test]
fn without_a_checklist_it_packs_and_verifies_with_a_warning_and_unmet_items_are_findings() {
    let p = campaign();
    std::fs::remove_file(p.join("archive/checklist.yaml")).unwrap();
    let o = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stderr.contains("warning: no `archive/checklist.yaml`"),
        "{}",
        o.stderr
    );
    let bytes = std::fs::read(p.join("t-1.tar")).unwrap();
    let (out, json) = verify(&bytes, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(json["checklist"].is_null());
    assert!(
        out.stderr
            .contains("warning: the archive has no `archive/checklist.yaml`")
    );

    let p = p.file(
        "archive/checklist.yaml",
        "items:\n  - id: seals\n    text: The key is sealed.\n    require: [seals, \"keys/*.json\"]\n",
    );
    // An item that would fail is refused at pack time, unless allowed.
    std::fs::remove_file(p.join("t-1.tar")).unwrap();
    let refused = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(refused.code, 1, "{}", refused.stderr);
    assert_eq!(
        refused.stderr,
        "error: `dossier verify` would report error[checklist-unsatisfied] `data/archive/checklist.yaml#seals`: item `seals` is not satisfied: nothing archived for `seals`, `keys/*.json`; fix it, or pass `--allow-findings`\nerror: nothing was packed: 1 problem\n"
    );
    assert!(!p.join("t-1.tar").exists());
    let o = dossier(p.path(), "1700000000", &["pack", "--allow-findings"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let bytes = std::fs::read(p.join("t-1.tar")).unwrap();
    let (out, json) = verify(&bytes, &[]);
    assert_eq!(out.code, 1);
    assert!(
        has(
            &json,
            "checklist-unsatisfied",
            "data/archive/checklist.yaml#seals"
        ),
        "{json}"
    );
    assert!(
        out.stderr
            .contains("  FAIL  seals: The key is sealed. (missing: seals, keys/*.json)"),
        "{}",
        out.stderr
    );
}

/// `pack` refuses a release `verify` or `status` would object to, naming each stale stage and
/// each finding, and writes nothing; `--allow-stale` and `--allow-findings` pack it anyway.
#[test]
fn pack_refuses_stale_stages_and_findings_unless_allowed() {
    let p = campaign();
    // A dependency edited since the runs: every stage is stale.
    std::fs::write(p.join("scripts/train.sh"), "echo \"$(( $1 + 10 ))\"\n").unwrap();
    let out = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    let errors: Vec<&str> = out.stderr.lines().collect();
    assert_eq!(
        errors,
        [
            "error: stage `train@seed=1` is stale (dependency `scripts/train.sh` changed); run `dossier run`, or pass `--allow-stale`",
            "error: stage `train@seed=2` is stale (dependency `scripts/train.sh` changed); run `dossier run`, or pass `--allow-stale`",
            "error: stage `summary` is stale (upstream `train@seed=1` is stale); run `dossier run`, or pass `--allow-stale`",
            "error: stage `main` is stale (upstream `summary` is stale); run `dossier run`, or pass `--allow-stale`",
            "error: nothing was packed: 4 problems",
        ],
        "{}",
        out.stderr
    );
    assert!(!p.join("t-1.tar").exists());
    assert!(!p.join("t-1.sha256").exists());
    let allowed = dossier(p.path(), "1700000000", &["pack", "--allow-stale"]);
    assert_eq!(allowed.code, 0, "{}", allowed.stderr);
    std::fs::remove_file(p.join("t-1.tar")).unwrap();
    ok(&p, &["run"]);

    // A history the rules reject: the first execution of a confirmatory run dated before its
    // preregistration's freeze (R1), as `dossier ledger rules` reports it.
    let rec = p.join("records/train@seed=2.jsonl");
    let text = std::fs::read_to_string(&rec).unwrap();
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let start = first["start"].as_str().unwrap().to_owned();
    std::fs::write(&rec, text.replace(&start, "2001-01-01T00:00:00Z")).unwrap();
    let rules = dossier(p.path(), "1700000000", &["ledger", "rules"]);
    assert_eq!(rules.code, 1, "{}", rules.stderr);
    let out = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    // The checkpoint of the run that recorded the line says it was edited, too.
    assert!(
        out.stderr.starts_with("error: `dossier verify` would report error[checkpoint-records] `data/records/train@seed=2.jsonl`: differs from what checkpoint ledger entry 2 committed to"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.ends_with(
        "error: `dossier verify` would report error[rule-R1] `train@seed=2`: confirmatory run `train@seed=2` executed at 2001-01-01T00:00:00Z, before `plan` was frozen; fix it, or pass `--allow-findings`\nerror: nothing was packed: 2 problems\n"
        ),
        "{}",
        out.stderr
    );
    assert!(!p.join("t-1.tar").exists());
    let forced = dossier(p.path(), "1700000000", &["pack", "--allow-findings"]);
    assert_eq!(forced.code, 0, "{}", forced.stderr);
    let (verified, json) = verify(&std::fs::read(p.join("t-1.tar")).unwrap(), &[]);
    assert_eq!(verified.code, 1);
    assert!(has(&json, "rule-R1", "train@seed=2"), "{json}");
    std::fs::remove_file(p.join("t-1.tar")).unwrap();
    std::fs::write(&rec, &text).unwrap();

    // A frozen document edited: the project does not validate, so nothing is packed.
    std::fs::write(p.join("prereg/plan.md"), "# The plan\nThree seeds.\n").unwrap();
    let out = dossier(
        p.path(),
        "1700000000",
        &["pack", "--allow-findings", "--allow-stale"],
    );
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("; `prereg/plan.md` changed since (R2)\n"),
        "{}",
        out.stderr
    );
    assert!(!p.join("t-1.tar").exists());
}

/// The archive is an ordinary file: the mode `File::create` gives (0644 under umask 022), not
/// a temp file's 0600.
#[cfg(unix)]
#[test]
fn the_archive_gets_the_mode_of_an_ordinary_file() {
    use std::os::unix::fs::PermissionsExt;
    let p = campaign();
    let (_, _, path) = pack(&p, "1700000000", None);
    let probe = p.join("probe.txt");
    std::fs::File::create(&probe).unwrap();
    let mode = |f: &Path| std::fs::metadata(f).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&path), mode(&probe));
    assert_eq!(
        mode(&p.join("t-1.sha256")),
        mode(&probe),
        "the identity file too"
    );
    if mode(&probe) == 0o644 {
        assert_ne!(mode(&path), 0o600, "readable by others, as any file is");
    }
}

#[test]
fn recompute_reproduces_every_audit_and_table_and_names_what_differs() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (out, json) = verify(&bytes, &["--recompute"]);
    assert_eq!(out.code, 0, "{json}");
    assert_eq!(findings(&json), Vec::<(String, String)>::new());
    // The built-in template a table used is archived (and must be this dossier's own copy).
    let archived = files_of(&bytes)
        .into_iter()
        .find(|(p, _, _)| p.ends_with("/data/.dossier/templates/predictions.tex.j2"))
        .map(|(_, b, _)| b);
    assert_eq!(
        archived.as_deref(),
        Some(
            dossier::project::builtins::builtin("predictions")
                .unwrap()
                .as_bytes()
        )
    );

    let mut f = files_of(&bytes);
    edit(&mut f, "data/.dossier/splits/all.txt", |b| {
        b.extend_from_slice(b"10\n")
    });
    rebag(&mut f);
    let (_, json) = verify(&tar_of(&f), &["--recompute"]);
    assert!(
        has(&json, "split-mismatch", "data/.dossier/splits/all.txt"),
        "{json}"
    );

    // A table edited by hand (and the bag redone): it is not what its audits render.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/tables/main.tex", |b| {
        *b = String::from_utf8_lossy(b)
            .replace("1.00", "1.01")
            .into_bytes()
    });
    rebag(&mut f);
    let (_, json) = verify(&tar_of(&f), &["--recompute"]);
    assert!(
        has(&json, "table-mismatch", "data/tables/main.tex"),
        "{json}"
    );

    // An audit result edited: not what the archived artifacts give.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/results/audits/summary.json", |b| {
        *b = String::from_utf8_lossy(b)
            .replace("\"mean\": 1.0", "\"mean\": 1.5")
            .into_bytes()
    });
    rebag(&mut f);
    let (_, json) = verify(&tar_of(&f), &["--recompute"]);
    assert!(
        has(
            &json,
            "recompute-mismatch",
            "data/results/audits/summary.json"
        ),
        "{json}"
    );
}

#[test]
fn caps_are_configurable() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (_, json) = verify(&bytes, &["--max-entry", "10"]);
    assert_eq!(findings(&json)[0].0, "size-cap");
    let (_, json) = verify(&bytes, &["--max-entries", "3"]);
    assert_eq!(findings(&json)[0].0, "too-many-entries");
    let (_, json) = verify(&bytes, &["--max-total", "100"]);
    assert_eq!(findings(&json)[0].0, "size-cap");
}

// ---- Adversarial archives, header by header ----

fn checksum(h: &mut [u8; 512]) {
    h[148..156].fill(b' ');
    let sum: u32 = h.iter().map(|&b| b as u32).sum();
    h[148..156].copy_from_slice(format!("{sum:06o}\0 ").as_bytes());
}

fn header(name: &str, typeflag: u8, size: u64) -> [u8; 512] {
    let mut h = [0u8; 512];
    h[..name.len()].copy_from_slice(name.as_bytes());
    h[100..108].copy_from_slice(b"0000644\0");
    h[108..116].copy_from_slice(b"0000000\0");
    h[116..124].copy_from_slice(b"0000000\0");
    h[124..136].copy_from_slice(format!("{size:011o}\0").as_bytes());
    h[136..148].copy_from_slice(b"00000000000\0");
    h[156] = typeflag;
    h[257..263].copy_from_slice(b"ustar\0");
    h[263..265].copy_from_slice(b"00");
    checksum(&mut h);
    h
}

fn entry(name: &str, typeflag: u8, data: &[u8]) -> Vec<u8> {
    let mut v = header(name, typeflag, data.len() as u64).to_vec();
    v.extend_from_slice(data);
    v.resize(v.len().div_ceil(512) * 512, 0);
    v
}

fn pax(typeflag: u8, records: &[(&str, &str)]) -> Vec<u8> {
    let mut body = String::new();
    for (k, v) in records {
        let rest = k.len() + v.len() + 3; // ' ', '=', '\n'
        let mut len = rest + 1;
        while len.to_string().len() + rest != len {
            len = len.to_string().len() + rest;
        }
        body.push_str(&format!("{len} {k}={v}\n"));
    }
    entry("PaxHeader", typeflag, body.as_bytes())
}

fn end() -> Vec<u8> {
    vec![0; 1024]
}

fn cat(parts: &[Vec<u8>]) -> Vec<u8> {
    parts.concat()
}

fn gzip(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

fn rejected(archive: Vec<u8>, code: &str) {
    let (out, json) = verify(&archive, &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    let got = findings(&json);
    assert_eq!(got.len(), 1, "the first rejection ends the read: {got:?}");
    assert_eq!(got[0].0, code, "{got:?}\n{}", out.stderr);
    assert_eq!(json["checked_semantics"], false);
    assert!(
        out.stderr
            .contains("the archive was rejected while reading it"),
        "{}",
        out.stderr
    );
}

#[test]
fn adversarial_archives_are_rejected_without_writing_or_panicking() {
    let ok_file = entry("top/data/a.txt", b'0', b"a\n");
    // The baseline parses: its findings are about the bag, not the tar.
    let (_, json) = verify(&cat(&[ok_file.clone(), end()]), &[]);
    assert_eq!(json["checked_semantics"], true, "{json}");

    rejected(cat(&[entry("top/../x", b'0', b"x"), end()]), "unsafe-path");
    rejected(cat(&[entry("/top/x", b'0', b"x"), end()]), "unsafe-path");
    rejected(cat(&[entry("top/./x", b'0', b"x"), end()]), "unsafe-path");
    rejected(
        cat(&[entry("top/l", b'2', b""), end()]),
        "unsupported-entry",
    );
    rejected(
        cat(&[entry("top/h", b'1', b""), end()]),
        "unsupported-entry",
    );
    rejected(
        cat(&[entry("top/c", b'3', b""), end()]),
        "unsupported-entry",
    );
    rejected(
        cat(&[entry("top/b", b'4', b""), end()]),
        "unsupported-entry",
    );
    rejected(
        cat(&[entry("top/f", b'6', b""), end()]),
        "unsupported-entry",
    );
    rejected(
        cat(&[ok_file.clone(), ok_file.clone(), end()]),
        "duplicate-path",
    );
    rejected(
        cat(&[
            entry("top/caf\u{e9}", b'0', b"1"),
            entry("top/cafe\u{301}", b'0', b"2"),
            end(),
        ]),
        "duplicate-path",
    );
    rejected(cat(&[entry("top/s", b'S', b""), end()]), "sparse-entry");
    rejected(
        cat(&[
            pax(b'x', &[("GNU.sparse.map", "0,1")]),
            entry("top/s", b'0', b"x"),
            end(),
        ]),
        "sparse-entry",
    );
    rejected(
        cat(&[pax(b'g', &[("comment", "x")]), ok_file.clone(), end()]),
        "pax-global",
    );
    let long = format!("top/{}/file.txt", "d".repeat(150));
    rejected(
        cat(&[
            pax(b'x', &[("path", &long)]),
            entry("top/other.txt", b'0', b"x"),
            end(),
        ]),
        "path-mismatch",
    );
    // A truncation of the long path is how a long name is meant to look: accepted.
    let (_, json) = verify(
        &cat(&[
            pax(b'x', &[("path", &long)]),
            entry(&long[..100], b'0', b"x"),
            end(),
        ]),
        &[],
    );
    assert_eq!(json["checked_semantics"], true, "{json}");
    rejected(
        cat(&[
            pax(b'x', &[("size", "5")]),
            entry("top/a.txt", b'0', b"abc"),
            end(),
        ]),
        "size-mismatch",
    );
    let mut bad = ok_file.clone();
    bad[0] = b'T';
    rejected(cat(&[bad, end()]), "bad-checksum");
    let mut truncated = header("top/a.txt", b'0', 1000).to_vec();
    truncated.extend_from_slice(&[b'x'; 512]);
    rejected(truncated, "truncated");
    rejected(ok_file.clone(), "no-end-marker");
    rejected(cat(&[ok_file.clone(), vec![0; 512]]), "no-end-marker");
    rejected(
        cat(&[ok_file.clone(), end(), entry("top/b.txt", b'0', b"b")]),
        "trailing-data",
    );
    // Zero padding after the marker (as GNU tar writes to fill a record) is fine.
    let (_, json) = verify(&cat(&[ok_file.clone(), end(), vec![0; 8192]]), &[]);
    assert_eq!(json["checked_semantics"], true, "{json}");
    let good = cat(&[ok_file.clone(), end()]);
    rejected(cat(&[gzip(&good), gzip(b"more")]), "second-gzip-member");
    rejected(
        cat(&[ok_file.clone(), entry("other/b.txt", b'0', b"b"), end()]),
        "top-level",
    );
    rejected(cat(&[entry("a.txt", b'0', b"b"), end()]), "top-level");
    // 24 MiB of zeros gzip to a few kilobytes: past the default ratio cap.
    let size = 24u64 << 20;
    let mut bomb = header("top/data/zeros", b'0', size).to_vec();
    bomb.resize(512 + size as usize, 0);
    bomb.extend(end());
    rejected(gzip(&bomb), "compression-ratio");
    let mut cut = gzip(&good);
    cut.truncate(cut.len() - 12);
    let (out, json) = verify(&cut, &[]);
    assert_eq!(out.code, 1);
    assert!(
        ["truncated", "bad-gzip"].contains(&findings(&json)[0].0.as_str()),
        "{json}"
    );
}

/// Random damage to a real archive: whatever the bytes, verify answers 0 or 1 and writes
/// nothing (the cargo-fuzz target `verify` does this coverage-guided).
#[test]
fn random_damage_never_panics() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    for _ in 0..12 {
        let mut b = bytes.clone();
        for _ in 0..(next() % 8 + 1) {
            let i = (next() % b.len() as u64) as usize;
            b[i] = next() as u8;
        }
        if next() % 3 == 0 {
            b.truncate((next() % b.len() as u64) as usize);
        }
        let (out, _) = verify(&b, &[]);
        assert!(out.code == 0 || out.code == 1);
    }
}

/// A project whose `secret/map.json` is sealed, frozen and run (not unsealed).
fn sealed_and_run() -> Project {
    let manifest = format!(
        "{MANIFEST}sealed:\n  map:\n    path: secret/map.json\n    purpose: the blind map\n"
    );
    let p = Project::with_manifest(&manifest)
        .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
        .file("scripts/train.sh", "echo \"$1\"\n")
        .file(
            "templates/t.tex.j2",
            "mean & {{ audits[context.audit].mean | num(2) }} \\\\\n",
        )
        .file("archive/checklist.yaml", CHECKLIST)
        .file("secret/map.json", "{\"1\": \"a\"}\n");
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["seal", "map"]);
    ok(&p, &["run"]);
    p
}

#[test]
fn a_file_still_sealed_is_never_packed() {
    let p = sealed_and_run();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let files = files_of(&bytes);
    assert!(
        !files.iter().any(|f| f.0.contains("secret/map.json")),
        "a still-sealed file was packed"
    );
    let secret = b"{\"1\": \"a\"}";
    assert!(
        !bytes.windows(secret.len()).any(|w| w == secret),
        "the sealed bytes are somewhere in the archive"
    );
}

#[test]
fn an_unsealed_file_replaced_or_missing_in_the_release_is_found() {
    let p = sealed_and_run();
    ok(&p, &["unseal", "map"]);
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let files = files_of(&bytes);
    let (out, _) = verify(&bytes, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(files.iter().any(|f| f.0.ends_with("data/secret/map.json")));

    // Replaced after the unseal, the bag recomputed: the commitment says it is another file.
    let mut f = files.clone();
    edit(&mut f, "data/secret/map.json", |b| {
        *b = b"{\"1\": \"b\"}\n".to_vec();
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "seal-mismatch", "data/secret/map.json"),
        "{:?}",
        findings(&json)
    );

    // Left out of the release.
    let mut f = files.clone();
    f.retain(|e| !e.0.ends_with("data/secret/map.json"));
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "seal-missing", "data/secret/map.json"),
        "{:?}",
        findings(&json)
    );
}

#[test]
fn a_confirmatory_artifact_whose_record_entry_was_dropped_is_found() {
    let manifest = format!(
        "{MANIFEST}artifacts:\n  trials:\n    path: data/trials.csv\n    status: confirmatory\n    prereg: plan\n"
    );
    let p = Project::with_manifest(&manifest)
        .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
        .file("scripts/train.sh", "echo \"$1\"\n")
        .file(
            "templates/t.tex.j2",
            "mean & {{ audits[context.audit].mean | num(2) }} \\\\\n",
        )
        .file("archive/checklist.yaml", CHECKLIST)
        .file("data/trials.csv", "trial,ok\n1,1\n");
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["run"]);
    ok(&p, &["record", "trials"]);
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (out, _) = verify(&bytes, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    // The last entry (the record) dropped, the head and the bag recomputed: the chain holds,
    // but the artifact is declared confirmatory with nothing recording it.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/dossier.ledger", |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        assert!(lines.last().unwrap().contains("\"kind\":\"record\""));
        lines.pop();
        *b = (lines.join("\n") + "\n").into_bytes();
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(has(&json, "rule-R5", "trials"), "{:?}", findings(&json));
}

#[test]
fn an_anchor_published_earlier_must_be_an_entry_of_the_ledger() {
    let p = campaign();
    let anchor = ok(&p, &["ledger", "head"]).stdout.trim().to_owned();
    // A later decision: the anchor is no longer the head, but still an entry.
    std::fs::write(
        p.join("manifests/more.yaml"),
        "invalidations:\n  late:\n    date: \"2026-12-02\"\n    reason: a broken GPU\n    runs: [\"train@seed=2\"]\n",
    )
    .unwrap();
    ok(&p, &["freeze", "late", "--yes"]);
    ok(&p, &["run"]);
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (out, _) = verify(&bytes, &["--anchor", &anchor]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    // The same campaign frozen again elsewhere (a ledger made anew) verifies on its own, but
    // not against the anchor the authors published.
    std::thread::sleep(std::time::Duration::from_millis(5));
    let q = campaign();
    let (bytes, _, _) = pack(&q, "1700000000", None);
    let (out, _) = verify(&bytes, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let (out, json) = verify(&bytes, &["--anchor", &anchor]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "anchor-missing", "data/dossier.ledger"),
        "{:?}",
        findings(&json)
    );
}

/// [`campaign`], where `train@seed=1` failed once (while `fail.flag` existed) before it
/// succeeded.
fn campaign_that_failed_once() -> Project {
    let p = Project::with_manifest(&MANIFEST.replace(
        "    cmd: sh scripts/train.sh",
        "    cmd: test ! -e fail{{ seed }}.flag && sh scripts/train.sh",
    ))
    .file("prereg/plan.md", "# The plan\nTwo seeds.\n")
    .file("scripts/train.sh", "echo \"$1\"\n")
    .file(
        "templates/t.tex.j2",
        "mean & {{ audits[context.audit].mean | num(2) }} \\\\\n",
    )
    .file("archive/checklist.yaml", CHECKLIST)
    .file("fail1.flag", "");
    ok(&p, &["freeze", "plan", "--yes"]);
    let failed = dossier(p.path(), "1700000000", &["run", "--keep-going"]);
    assert_eq!(failed.code, 3, "{}", failed.stderr);
    std::fs::remove_file(p.join("fail1.flag")).unwrap();
    ok(&p, &["run"]);
    p
}

#[test]
fn a_run_that_failed_then_succeeded_is_disclosed_and_its_release_verifies() {
    let p = campaign_that_failed_once();
    let rules = dossier(p.path(), "0", &["ledger", "rules"]);
    assert_eq!(rules.code, 0, "{}{}", rules.stdout, rules.stderr);
    let lines: Vec<&str> = rules.stdout.lines().collect();
    assert_eq!(
        lines[0], "disclosed (R7: failed and killed executions, kept in the record):",
        "{}",
        rules.stdout
    );
    assert_eq!(lines.len(), 2, "{}", rules.stdout);
    assert!(
        lines[1].starts_with("  train@seed=1  execution ")
            && lines[1].contains(" failed (exit code 1), started "),
        "{}",
        rules.stdout
    );
    assert!(
        rules.stderr.contains("0 findings, 1 disclosed execution"),
        "{}",
        rules.stderr
    );
    let json = ok(&p, &["ledger", "rules", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json.stdout).unwrap();
    assert_eq!(v["findings"], serde_json::json!([]));
    let d = &v["disclosed"][0];
    assert_eq!(
        (&d["stage"], &d["outcome"], &d["exit_code"]),
        (
            &serde_json::json!("train@seed=1"),
            &serde_json::json!("failed"),
            &serde_json::json!(1)
        ),
        "{v:#}"
    );

    let packed = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(packed.code, 0, "{}", packed.stderr);
    assert!(
        packed
            .stderr
            .contains("note: the records disclose 1 failed or killed execution (R7;"),
        "{}",
        packed.stderr
    );
    let archive = std::fs::read(p.join("t-1.tar")).unwrap();
    let info = files_of(&archive)
        .into_iter()
        .find(|f| f.0.ends_with("/bag-info.txt"))
        .unwrap();
    assert!(
        String::from_utf8(info.1)
            .unwrap()
            .contains("Dossier-Disclosed-Executions: 1\n")
    );
    let (out, report) = verify(&archive, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(findings(&report), vec![]);
    assert_eq!(
        report["disclosed"].as_array().unwrap().len(),
        1,
        "{report:#}"
    );
    assert_eq!(report["disclosed"][0]["stage"], "train@seed=1");
    assert!(
        out.stderr.contains(
            "disclosed (R7: failed and killed executions, kept in the record):\n  train@seed=1  execution "
        ),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.ends_with("verified: no finding\n"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_failed_execution_deleted_from_a_release_with_the_bag_recomputed_is_a_finding() {
    let p = campaign_that_failed_once();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (out, _) = verify(&bytes, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stderr.contains("disclosed (R7"), "{}", out.stderr);
    // The failed execution's two lines, deleted; the last checkpoint and the bag recomputed
    // around them: R7 cannot see it (nothing refers to a failure), the checkpoints can.
    let rel = "data/records/train@seed=1.jsonl";
    let mut f = files_of(&bytes);
    let text = String::from_utf8(archived(&f, rel).to_vec()).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[1].contains("\"outcome\":\"failed\""), "{text}");
    let kept = lines[2..].join("\n") + "\n";
    edit(&mut f, rel, |b| *b = kept.into_bytes());
    edit(&mut f, "bag-info.txt", |b| {
        *b = String::from_utf8(b.clone())
            .unwrap()
            .replace(
                "Dossier-Disclosed-Executions: 1",
                "Dossier-Disclosed-Executions: 0",
            )
            .into_bytes()
    });
    recheckpoint(&mut f);
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert_eq!(
        findings(&json),
        vec![("checkpoint-records".to_owned(), rel.to_owned())],
        "{}",
        out.stderr
    );
    assert!(
        out.stderr
            .contains("differs from what checkpoint ledger entry 2 committed to"),
        "{}",
        out.stderr
    );
    assert!(!out.stderr.contains("disclosed (R7"), "{}", out.stderr);
}

#[test]
fn a_deleted_ended_line_or_record_file_is_an_r7_error_in_rules_and_verify() {
    // The `ended` line of the success the lock relies on, deleted: the execution is hidden.
    let p = campaign_that_failed_once();
    let rel = "records/train@seed=1.jsonl";
    let text = std::fs::read_to_string(p.join(rel)).unwrap();
    let kept: Vec<&str> = text.lines().take(3).collect();
    assert_eq!(kept.len(), 3, "{text}");
    std::fs::write(p.join(rel), format!("{}\n", kept.join("\n"))).unwrap();
    let rules = dossier(p.path(), "0", &["ledger", "rules"]);
    assert_eq!(rules.code, 1, "{}{}", rules.stdout, rules.stderr);
    assert!(
        rules.stdout.contains("R7  execution ")
            && rules.stdout.contains(" of `train@seed=1` started at ")
            && rules.stdout.contains("but its `ended` line is missing"),
        "{}",
        rules.stdout
    );
    assert!(
        rules.stdout.contains(
            "R7  the lock records `train@seed=1` with key "
        ) && rules
            .stdout
            .contains("but no successful execution of that key is on record in `records/train@seed=1.jsonl`"),
        "{}",
        rules.stdout
    );
    let archive = pack_despite_findings(&p);
    let (out, report) = verify(&archive, &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert_eq!(
        findings(&report),
        vec![
            (
                "checkpoint-records".to_owned(),
                "data/records/train@seed=1.jsonl".to_owned()
            ),
            ("rule-R7".to_owned(), "train@seed=1".to_owned()),
            ("rule-R7".to_owned(), "train@seed=1".to_owned())
        ],
        "{report:#}"
    );
    assert_eq!(report["disclosed"].as_array().unwrap().len(), 1);

    // The whole record file of a locked stage, deleted.
    let p = campaign();
    std::fs::remove_file(p.join("records/train@seed=2.jsonl")).unwrap();
    let rules = dossier(p.path(), "0", &["ledger", "rules"]);
    assert_eq!(rules.code, 1, "{}{}", rules.stdout, rules.stderr);
    assert_eq!(
        rules.stdout,
        "R7  the lock records `train@seed=2`, but its record `records/train@seed=2.jsonl` is missing\nR7  `records/train@seed=2.jsonl` differs from what checkpoint ledger entry 2 committed to: it is missing; the executions disclosed below may be incomplete (restore the file from version control or a backup)\n"
    );
    let archive = pack_despite_findings(&p);
    let (out, report) = verify(&archive, &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    // The checkpoint of the run that recorded it names it too.
    assert_eq!(
        findings(&report),
        vec![
            (
                "checkpoint-records".to_owned(),
                "data/records/train@seed=2.jsonl".to_owned()
            ),
            ("rule-R7".to_owned(), "train@seed=2".to_owned())
        ]
    );
    assert!(
        out.stderr.contains("error[rule-R7] `train@seed=2`: the lock records `train@seed=2`, but its record `records/train@seed=2.jsonl` is missing"),
        "{}",
        out.stderr
    );
}

#[test]
fn recompute_compares_the_status_of_every_part_of_a_result() {
    let p = Project::with_manifest(crate::audits::JOINT)
        .file("plan.md", "plan\n")
        .file("t.tex.j2", crate::audits::JOINT_TEMPLATE);
    ok(&p, &["freeze", "plan", "--yes"]);
    ok(&p, &["freeze", "gate", "--yes"]);
    ok(&p, &["run"]);
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (out, json) = verify(&bytes, &["--recompute"]);
    assert_eq!(out.code, 0, "{json}");
    // One part's status claimed weaker than the archived inputs give: a mismatch there.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/results/audits/joint.json", |b| {
        let text = String::from_utf8_lossy(b).into_owned();
        let edited = text.replace(
            "\"/candidates/s-theta0\": \"confirmatory\"",
            "\"/candidates/s-theta0\": \"exploratory\"",
        );
        assert_ne!(edited, text);
        *b = edited.into_bytes();
    });
    rebag(&mut f);
    let (_, json) = verify(&tar_of(&f), &["--recompute"]);
    let mismatch = json["findings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["code"] == "recompute-mismatch")
        .unwrap_or_else(|| panic!("{json:#}"));
    assert_eq!(mismatch["subject"], "data/results/audits/joint.json");
    assert!(
        mismatch["message"]
            .as_str()
            .unwrap()
            .contains(
                "differs at `field_status./candidates/s-theta0`: archived \"exploratory\", recomputed \"confirmatory\""
            ),
        "{mismatch}"
    );
}

#[test]
fn a_forged_archived_built_in_template_is_found_by_plain_verify() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    assert!(
        f.iter()
            .any(|e| e.0.ends_with("data/.dossier/templates/predictions.tex.j2")),
        "the built-in template a table used is archived"
    );
    edit(&mut f, "data/.dossier/templates/predictions.tex.j2", |b| {
        b.extend_from_slice(b"{# forged #}\n")
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(
            &json,
            "template-mismatch",
            "data/.dossier/templates/predictions.tex.j2"
        ),
        "{:?}",
        findings(&json)
    );
    // --recompute renders with the verifier's own copy, so its tables still match.
    let (out, json) = verify(&tar_of(&f), &["--recompute"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        !findings(&json).iter().any(|(c, _)| c == "table-mismatch"),
        "{:?}",
        findings(&json)
    );
}

#[test]
fn a_bag_info_field_stated_twice_is_a_finding() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    edit(&mut f, "/bag-info.txt", |b| {
        b.extend_from_slice(b"Dossier-Disclosed-Executions: 0\n")
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "bad-bag-info", "bag-info.txt"),
        "{:?}",
        findings(&json)
    );
}

#[test]
fn records_that_do_not_read_are_findings_not_skipped() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let files = files_of(&bytes);
    let forged = |f: &mut Vec<(String, Vec<u8>, u32)>| {
        rebag(f);
        let (out, json) = verify(&tar_of(f), &[]);
        assert_eq!(out.code, 1, "{}", out.stderr);
        findings(&json)
    };
    let bad = |found: &[(String, String)], subject: &str| {
        found
            .iter()
            .any(|(c, s)| c == "bad-record" && s.starts_with(subject))
    };
    // A line that is no record.
    let mut f = files.clone();
    edit(&mut f, "data/records/train@seed=1.jsonl", |b| {
        b.extend_from_slice(b"hello world\n")
    });
    let found = forged(&mut f);
    assert!(
        bad(&found, "data/records/train@seed=1.jsonl:3"),
        "{found:?}"
    );
    // A start time nobody can compare (R1 must not be skipped silently).
    let mut f = files.clone();
    edit(&mut f, "data/records/train@seed=1.jsonl", |b| {
        let t = String::from_utf8(b.clone()).unwrap();
        let start = t
            .split("\"start\":\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .to_owned();
        *b = t.replace(&start, "yesterday").into_bytes();
    });
    let found = forged(&mut f);
    assert!(
        bad(&found, "data/records/train@seed=1.jsonl:1"),
        "{found:?}"
    );
    // Another stage's lines moved into a file of their own.
    let mut f = files.clone();
    let lines = f
        .iter()
        .find(|e| e.0.ends_with("data/records/train@seed=1.jsonl"))
        .unwrap()
        .1
        .clone();
    let top = f[0].0.split('/').next().unwrap().to_owned();
    f.push((format!("{top}/data/records/zz-old.jsonl"), lines, 0o644));
    let found = forged(&mut f);
    assert!(bad(&found, "data/records/zz-old.jsonl"), "{found:?}");
    // And `ledger rules` says the same of the project.
    let mut text = std::fs::read_to_string(p.join("records/train@seed=1.jsonl")).unwrap();
    text.push_str("hello world\n");
    std::fs::write(p.join("records/train@seed=1.jsonl"), text).unwrap();
    let out = p.run(&["ledger", "rules"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stdout
            .contains("record  `records/train@seed=1.jsonl:3`: not a record line"),
        "{}",
        out.stdout
    );
}

#[test]
fn a_release_packed_with_allow_flags_says_so_to_its_reviewer() {
    let p = campaign();
    std::fs::write(p.join("scripts/train.sh"), "echo \"$1\" changed\n").unwrap();
    let o = dossier(p.path(), "1700000000", &["pack"]);
    assert_eq!(o.code, 1, "{}", o.stderr);
    let o = dossier(
        p.path(),
        "1700000000",
        &["pack", "--allow-stale", "--allow-findings"],
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    let bytes = std::fs::read(p.join("t-1.tar")).unwrap();
    let info = files_of(&bytes)
        .into_iter()
        .find(|f| f.0.ends_with("/bag-info.txt"))
        .unwrap()
        .1;
    let info = String::from_utf8(info).unwrap();
    assert!(
        info.contains("Dossier-Packed-Allowing: --allow-stale --allow-findings\n"),
        "{info}"
    );
    let (out, _) = verify(&bytes, &[]);
    assert!(
        out.stderr
            .contains("the release was packed with `--allow-stale --allow-findings`"),
        "{}",
        out.stderr
    );
}

/// What a forger does after editing an output from `old` to `new`: its sha256 and blake3
/// rewritten in the lock and in the stage's record.
pub(crate) fn rehash(files: &mut [(String, Vec<u8>, u32)], old: &[u8], new: &[u8], record: &str) {
    for (from, to) in [
        (sha256_hex(old), sha256_hex(new)),
        (
            blake3::hash(old).to_hex().to_string(),
            blake3::hash(new).to_hex().to_string(),
        ),
    ] {
        replace_in(files, "data/dossier.lock", &from, &to);
        replace_in(files, record, &from, &to);
    }
}

/// Removes stage `id` from the archived lock.
fn drop_lock_entry(files: &mut [(String, Vec<u8>, u32)], id: &str) {
    edit(files, "data/dossier.lock", |b| {
        let mut lock: serde_json::Value = serde_json::from_slice(b).unwrap();
        lock["stages"].as_object_mut().unwrap().remove(id);
        *b = serde_json::to_vec_pretty(&lock).unwrap();
    });
}

/// Replaces every occurrence of `from` by `to` in the archived file ending in `suffix`.
fn replace_in(files: &mut [(String, Vec<u8>, u32)], suffix: &str, from: &str, to: &str) {
    edit(files, suffix, |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        assert!(text.contains(from), "no `{from}` in `{suffix}`");
        *b = text.replace(from, to).into_bytes();
    });
}

/// The forger's next step after rewriting records or the lock: the ledger's last entry, a
/// checkpoint, recomputed to commit to them (its sums, `content` and whole-entry digest), as
/// nothing after it can catch. Call [`rebag`] after.
pub(crate) fn recheckpoint(files: &mut [(String, Vec<u8>, u32)]) {
    use dossier::ledger::chain::{Kind, Ledger};
    use dossier::ledger::checkpoint::{Committed, Sum};
    let text = String::from_utf8(archived(files, "data/dossier.ledger").to_vec()).unwrap();
    let mut ledger = Ledger::parse(&text);
    let mut entry = ledger.entries.pop().unwrap();
    assert_eq!(
        entry.kind,
        Kind::Checkpoint,
        "the last entry is not a checkpoint"
    );
    let mut earlier = Committed::default();
    for e in ledger.entries.iter().filter(|e| e.kind == Kind::Checkpoint) {
        earlier.apply(e).unwrap();
    }
    let read = |rel: &str| -> Option<Vec<u8>> {
        files
            .iter()
            .find(|f| f.0.ends_with(&format!("/data/{rel}")))
            .map(|f| f.1.clone())
    };
    let mut state = earlier.state();
    let mut records = serde_json::Map::new();
    for path in entry.body["records"].as_object().unwrap().keys() {
        let sum = Sum::of(&read(path).unwrap_or_default());
        state.records.insert(path.clone(), sum.clone());
        records.insert(path.clone(), serde_json::to_value(sum).unwrap());
    }
    state.lock = read("dossier.lock").map(|b| Sum::of(&b));
    entry
        .body
        .insert("records".to_owned(), serde_json::Value::Object(records));
    entry.body.insert(
        "lock".to_owned(),
        serde_json::to_value(&state.lock).unwrap(),
    );
    entry.content = Some(state.content());
    entry.digest = entry.whole_digest();
    ledger.entries.push(entry);
    let bytes = ledger.to_bytes();
    edit(files, "data/dossier.ledger", |b| *b = bytes);
}

pub(crate) fn archived<'a>(files: &'a [(String, Vec<u8>, u32)], suffix: &str) -> &'a [u8] {
    &files
        .iter()
        .find(|e| e.0.ends_with(suffix))
        .unwrap_or_else(|| panic!("no `{suffix}` in the archive"))
        .1
}

#[test]
fn a_stale_release_is_found_by_plain_verify_from_the_keys_it_recomputes() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (out, _) = verify(&bytes, &[]);
    assert_eq!(out.code, 0, "the honest release verifies:\n{}", out.stderr);

    // The project template edited after the table was rendered: the table's key names the
    // template's blake3, so the lock's key is not the one the archive gives.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/templates/t.tex.j2", |b| {
        b.extend_from_slice(b"% edited\n")
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "stale-stage", "data/dossier.lock"),
        "{:?}",
        findings(&json)
    );
    assert!(
        out.stderr.contains("`main`")
            && out
                .stderr
                .contains("dependency `templates/t.tex.j2` differs"),
        "{}",
        out.stderr
    );

    // A run's script edited: both expansions of the run are stale.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/scripts/train.sh", |b| {
        b.extend_from_slice(b"# edited\n")
    });
    rebag(&mut f);
    let (out, _) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    for id in ["train@seed=1", "train@seed=2"] {
        assert!(
            out.stderr.contains(&format!("records `{id}` with key"))
                && out.stderr.contains("dependency `scripts/train.sh` differs"),
            "{id}:\n{}",
            out.stderr
        );
    }

    // The split's range edited in the archived manifest, its generated list rewritten to
    // match: the runs that read it are stale (and the frozen split changed, R2).
    let mut f = files_of(&bytes);
    replace_in(
        &mut f,
        "data/manifests/main.yaml",
        "all: {range: [0, 10]}",
        "all: {range: [0, 11]}",
    );
    let list: String = (0..11).map(|i| format!("{i}\n")).collect();
    edit(&mut f, "data/.dossier/splits/all.txt", |b| {
        *b = list.into_bytes()
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("split `all` differs"),
        "{:?}\n{}",
        findings(&json),
        out.stderr
    );
}

#[test]
fn a_table_edited_with_its_lock_and_record_is_found_by_plain_verify() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    let old = archived(&f, "data/tables/main.tex").to_vec();
    let text = String::from_utf8(old.clone()).unwrap();
    // One digit of the number changed: the same size, so only the hashes move.
    let at = text.rfind(|c: char| c.is_ascii_digit()).unwrap();
    let digit = text.as_bytes()[at];
    let mut new = old.clone();
    new[at] = if digit == b'9' { b'1' } else { digit + 1 };
    edit(&mut f, "data/tables/main.tex", |b| *b = new.clone());
    // The forger rewrites the lock and the record to the new hashes.
    rehash(&mut f, &old, &new, "data/records/main.jsonl");
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    // The checkpoint catches the rewritten record and lock; re-rendering, the table.
    assert_eq!(
        findings(&json),
        vec![
            (
                "checkpoint-records".to_owned(),
                "data/records/main.jsonl".to_owned()
            ),
            ("checkpoint-lock".to_owned(), "data/dossier.lock".to_owned()),
            (
                "table-mismatch".to_owned(),
                "data/tables/main.tex".to_owned()
            )
        ],
        "{}",
        out.stderr
    );
}

/// A campaign whose audit reads a file larger than what plain verify holds in memory.
fn campaign_with_a_large_input(lines: usize) -> Project {
    let manifest = format!(
        r#"runs:
  big:
    cmd: seq 1 {lines} > {{{{ outs.o }}}}
    outs: {{o: out/big.txt}}
    status: exploratory
audits:
  total:
    kind: summary
    values: out("big", "o")
"#
    );
    let p = Project::with_manifest(&manifest);
    ok(&p, &["run"]);
    p
}

/// `dossier verify ARCHIVE --recompute --json` with its own private temporary directory.
fn verify_recompute_in(archive: &Path, tmp: &Path) -> std::process::Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dossier"));
    c.args(["verify", archive.to_str().unwrap(), "--recompute", "--json"])
        .env("NO_COLOR", "1")
        .env("TMPDIR", tmp);
    c
}

/// The names in directory `dir`.
fn names_in(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn recompute_of_an_input_too_large_to_hold_names_no_file() {
    // 300,000 lines: about 2 MB, over the 1 MiB of a payload file the first pass holds, so a
    // second pass copies it into the spool.
    let p = campaign_with_a_large_input(300_000);
    let (_, _, path) = pack(&p, "1700000000", None);
    assert!(std::fs::metadata(p.join("out/big.txt")).unwrap().len() > 1 << 20);
    let tmp = tempfile::tempdir().unwrap();
    let mut child = verify_recompute_in(&path, tmp.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let drain = |r: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut b = Vec::new();
            r.unwrap().read_to_end(&mut b).unwrap();
            b
        })
    };
    let stdout = drain(child.stdout.take().map(|r| Box::new(r) as _));
    let stderr = drain(child.stderr.take().map(|r| Box::new(r) as _));
    // Watched while it runs: nothing named ever appears in its TMPDIR.
    let mut seen = std::collections::BTreeSet::new();
    let status = loop {
        seen.extend(names_in(tmp.path()));
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    };
    let (stdout, stderr) = (stdout.join().unwrap(), stderr.join().unwrap());
    let stderr = String::from_utf8_lossy(&stderr);
    assert_eq!(status.code(), Some(0), "{stderr}");
    let json: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(findings(&json), vec![], "{stderr}");
    assert_eq!(json["checked"]["audits"], 1, "{json:#}");
    assert!(seen.is_empty(), "named in TMPDIR while it ran: {seen:?}");
    assert_eq!(
        names_in(tmp.path()),
        Vec::<String>::new(),
        "nothing is left"
    );
}

#[test]
fn recompute_reads_an_input_too_large_to_hold_from_a_private_copy() {
    // 300,000 lines: about 2 MB, over the 1 MiB held for plain checks.
    let p = campaign_with_a_large_input(300_000);
    let (bytes, _, path) = pack(&p, "1700000000", None);
    let tmp = tempfile::tempdir().unwrap();

    // The large input edited (same size), its lock entry and record rewritten: plain verify
    // sees a consistent lock, the recomputed audit does not match its archived result.
    let mut f = files_of(&bytes);
    let old = archived(&f, "data/out/big.txt").to_vec();
    let mut new = old.clone();
    new[0] = b'7';
    edit(&mut f, "data/out/big.txt", |b| *b = new.clone());
    rehash(&mut f, &old, &new, "data/records/big.jsonl");
    rebag(&mut f);
    let forged = p.join("forged.tar");
    std::fs::write(&forged, tar_of(&f)).unwrap();
    let out = verify_recompute_in(&forged, tmp.path()).output().unwrap();
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        has(
            &json,
            "recompute-mismatch",
            "data/results/audits/total.json"
        ),
        "{:?}",
        findings(&json)
    );
    // The numbers that moved, not the input hash, with both values.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("differs at `mean`: archived ") && stderr.contains(", recomputed "),
        "{stderr}"
    );
    assert_eq!(
        names_in(tmp.path()),
        Vec::<String>::new(),
        "nothing is left"
    );

    // A cap on the private copy below what the audit reads: said, not skipped.
    let out = verify_recompute_in(&path, tmp.path())
        .args(["--max-spool", "1000"])
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        has(&json, "recompute-unavailable", "data/out/big.txt"),
        "{:?}",
        findings(&json)
    );
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("not copied: the audits read more than `--max-spool`"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Whether process `pid` has a file open under `dir` (an unlinked one included: Linux names
/// it `DIR/#INODE (deleted)`, or by the name it had).
#[cfg(target_os = "linux")]
fn has_open_under(pid: u32, dir: &Path) -> bool {
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return false;
    };
    fds.flatten()
        .filter_map(|fd| std::fs::read_link(fd.path()).ok())
        .any(|target| target.starts_with(dir))
}

#[cfg(target_os = "linux")]
#[test]
fn an_interrupted_recompute_leaves_nothing_behind() {
    // About 40 MB for the audit to read: the copy is open long enough to interrupt.
    let p = campaign_with_a_large_input(5_000_000);
    let (_, _, path) = pack(&p, "1700000000", None);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().canonicalize().unwrap();
    let mut child = verify_recompute_in(&path, &dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    crate::harness::wait_for(
        std::time::Duration::from_secs(60),
        "the private copy to be open",
        || has_open_under(child.id(), &dir),
    );
    assert_eq!(names_in(&dir), Vec::<String>::new(), "the copy has no name");
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    assert_eq!(
        names_in(&dir),
        Vec::<String>::new(),
        "an interrupt leaves nothing behind"
    );
}

#[test]
fn an_edited_split_list_is_found_by_plain_verify() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    edit(&mut f, "data/.dossier/splits/all.txt", |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        *b = text
            .lines()
            .skip(1)
            .map(|l| format!("{l}\n"))
            .collect::<String>()
            .into_bytes();
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "split-mismatch", "data/.dossier/splits/all.txt"),
        "{:?}",
        findings(&json)
    );
    assert_eq!(json["checked"]["split_lists"], 1);
    assert_eq!(json["checked"]["tables"], 2);
    assert!(
        out.stderr
            .contains("checked: 5 stage keys recomputed, 2 tables re-rendered, 1 split list"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_bag_renamed_or_a_project_version_edited_is_a_finding() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    for e in f.iter_mut() {
        e.0 = e.0.replacen("t-1/", "t-2/", 1);
    }
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "bag-info-mismatch", "bag-info.txt"),
        "{:?}",
        findings(&json)
    );
    assert!(
        has(&json, "bag-info-mismatch", "data/dossier.yaml"),
        "{:?}",
        findings(&json)
    );
}

#[test]
fn a_release_without_its_lock_or_one_of_its_entries_is_found() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    // The whole lock left out.
    let mut f = files_of(&bytes);
    f.retain(|e| !e.0.ends_with("data/dossier.lock"));
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "missing-file", "data/dossier.lock"),
        "{:?}",
        findings(&json)
    );
    assert!(
        out.stderr.contains("`train@seed=1` succeeded on record")
            && out.stderr.contains("but the lock does not record it"),
        "{}",
        out.stderr
    );
    // One entry dropped from the lock.
    let mut f = files_of(&bytes);
    drop_lock_entry(&mut f, "train@seed=2");
    rebag(&mut f);
    let (out, _) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("`train@seed=2` succeeded on record"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_seal_declared_without_its_ledger_entry_does_not_excuse_a_missing_dependency() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    let top = f[0].0.split('/').next().unwrap().to_owned();
    f.push((
        format!("{top}/data/manifests/zz.yaml"),
        b"sealed:\n  mat:\n    path: scripts/train.sh\n".to_vec(),
        0o644,
    ));
    f.retain(|e| !e.0.ends_with("data/scripts/train.sh"));
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "missing-file", "data/scripts/train.sh"),
        "{:?}\n{}",
        findings(&json),
        out.stderr
    );
    assert!(!out.stderr.contains("still sealed"), "{}", out.stderr);
}

#[test]
fn an_audit_result_computed_from_another_input_and_a_record_that_disagrees_are_found() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    // The run's output edited with the lock and the record: the audit's result names the
    // sha256 of the output it read.
    let mut f = files_of(&bytes);
    let old = archived(&f, "data/out/train1.txt").to_vec();
    let new = b"forged\n".to_vec();
    edit(&mut f, "data/out/train1.txt", |b| *b = new.clone());
    rehash(&mut f, &old, &new, "data/records/train@seed=1.jsonl");
    replace_in(
        &mut f,
        "data/dossier.lock",
        &format!("\"size\": {}", old.len()),
        &format!("\"size\": {}", new.len()),
    );
    replace_in(
        &mut f,
        "data/records/train@seed=1.jsonl",
        &format!("\"size\":{}", old.len()),
        &format!("\"size\":{}", new.len()),
    );
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "stale-stage", "data/results/audits/summary.json"),
        "{:?}\n{}",
        findings(&json),
        out.stderr
    );
    assert!(
        out.stderr
            .contains("audit `summary` was computed from a `out/train1.txt`"),
        "{}",
        out.stderr
    );

    // The successful execution the lock relies on, with another command.
    let mut f = files_of(&bytes);
    edit_ended(&mut f, "data/records/train@seed=1.jsonl", |v| {
        v["command"] = serde_json::json!("sh scripts/other.sh");
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "bad-record", "data/records/train@seed=1.jsonl"),
        "{:?}\n{}",
        findings(&json),
        out.stderr
    );
    assert!(
        out.stderr.contains("its command is not the lock's"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_rendered_table_no_declared_table_renders_is_a_finding() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    let top = f[0].0.split('/').next().unwrap().to_owned();
    let sidecar = archived(&f, "data/tables/main.tex.json").to_vec();
    let tex = archived(&f, "data/tables/main.tex").to_vec();
    f.push((format!("{top}/data/tables/old.tex.json"), sidecar, 0o644));
    f.push((format!("{top}/data/tables/old.tex"), tex, 0o644));
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "undeclared-table", "data/tables/old.tex.json"),
        "{:?}",
        findings(&json)
    );
}

#[cfg(unix)]
#[test]
fn recompute_of_an_archive_that_is_not_a_regular_file_holds_it_in_one_pass() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("a.tar");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let writer = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::write(fifo, bytes).unwrap())
    };
    let out = Command::new(env!("CARGO_BIN_EXE_dossier"))
        .args(["verify", fifo.to_str().unwrap(), "--recompute"])
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    writer.join().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("not a regular file"), "{stderr}");
}

/// Rewrites every `ended` line of the archived record ending in `suffix` with `f`.
fn edit_ended(
    files: &mut [(String, Vec<u8>, u32)],
    suffix: &str,
    f: impl Fn(&mut serde_json::Value),
) {
    edit(files, suffix, |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        let lines: Vec<String> = text
            .lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                if v["_type"] == "ended" {
                    f(&mut v);
                }
                serde_json::to_string(&v).unwrap()
            })
            .collect();
        *b = (lines.join("\n") + "\n").into_bytes();
    });
}

#[test]
fn an_output_read_downstream_whose_producer_did_not_succeed_on_record_is_found() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    // The producer's lock entry dropped and its success turned into a failure (disclosed).
    drop_lock_entry(&mut f, "train@seed=1");
    edit_ended(&mut f, "data/records/train@seed=1.jsonl", |v| {
        v["outcome"] = serde_json::json!("failed");
        v["exit_code"] = serde_json::json!(1);
    });
    replace_in(
        &mut f,
        "bag-info.txt",
        "Dossier-Disclosed-Executions: 0",
        "Dossier-Disclosed-Executions: 1",
    );
    rebag(&mut f);
    let (out, _) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("`summary` read `out/train1.txt`, an output of `train@seed=1`, which the lock does not record"),
        "{}",
        out.stderr
    );
}

#[test]
fn every_success_of_the_locked_key_must_agree_with_the_lock_runs_too() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    // A run's recorded status changed (promoted, or demoted).
    let mut f = files_of(&bytes);
    edit_ended(&mut f, "data/records/train@seed=1.jsonl", |v| {
        v["status"] = if v["status"] == "confirmatory" {
            serde_json::json!("exploratory")
        } else {
            serde_json::json!("confirmatory")
        };
    });
    rebag(&mut f);
    let (out, _) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("its effective status is not the run's under the archived ledger"),
        "{}",
        out.stderr
    );
    // A forged second success of the locked key placed before the genuine one.
    let mut f = files_of(&bytes);
    edit(&mut f, "data/records/summary.jsonl", |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        let ended = text
            .lines()
            .find(|l| l.contains("\"_type\":\"ended\""))
            .unwrap();
        let mut v: serde_json::Value = serde_json::from_str(ended).unwrap();
        v["status"] = serde_json::json!("confirmatory");
        v["execution"] = serde_json::json!("0000000000000000");
        let started = text
            .lines()
            .find(|l| l.contains("\"_type\":\"started\""))
            .unwrap();
        let mut s: serde_json::Value = serde_json::from_str(started).unwrap();
        s["execution"] = serde_json::json!("0000000000000000");
        *b = format!("{s}\n{v}\n{text}").into_bytes();
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "bad-record", "data/records/summary.jsonl"),
        "{:?}\n{}",
        findings(&json),
        out.stderr
    );
}

/// A figure and a values file, like a table: re-rendered by every verify from the archived
/// results, so one coordinate edited by hand (the bag redone) is a `figure-mismatch`, and an
/// edited value a `table-mismatch`.
#[test]
fn a_figure_and_its_values_are_recomputed_and_an_edited_coordinate_is_caught() {
    let manifest = r#"runs:
  gen:
    matrix: {seed: [1, 2, 3, 4]}
    cmd: echo {{ seed }}.25 > {{ outs.o }}
    outs: {o: "out/v{{ seed }}.txt"}
    status: exploratory
audits:
  q:
    kind: quantiles
    values: out("gen@*", "o")
figures:
  box:
    template: quantiles
    out: figures/box.tex
    context: {ylabel: value, groups: [{label: all seeds, audit: q}]}
tables:
  vals:
    template: values
    out: values.tex
    context: {values: [{key: median, audit: q, field: q50, format: num(3)}]}
"#;
    let p = Project::with_manifest(manifest);
    ok(&p, &["run", "--strict"]);
    let sidecar: serde_json::Value =
        serde_json::from_slice(&std::fs::read(p.join("figures/box.tex.json")).unwrap()).unwrap();
    let q50 = sidecar["cells"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["role"] == "q50")
        .expect("the median is listed");
    assert_eq!(q50["text"], "2.75");
    assert_eq!(q50["series"], "all seeds");
    let result = std::fs::read(p.join("results/audits/q.json")).unwrap();
    assert_eq!(q50["hash"], sha256_hex(&result));

    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (out, json) = verify(&bytes, &["--recompute"]);
    assert_eq!(out.code, 0, "{json}");
    assert_eq!(findings(&json), Vec::<(String, String)>::new());

    let mut f = files_of(&bytes);
    edit(&mut f, "data/figures/box.tex", |b| {
        *b = String::from_utf8_lossy(b)
            .replacen("2.75", "2.5", 1)
            .into_bytes()
    });
    rebag(&mut f);
    for args in [&[][..], &["--recompute"][..]] {
        let (_, json) = verify(&tar_of(&f), args);
        assert!(
            has(&json, "figure-mismatch", "data/figures/box.tex"),
            "{json}"
        );
    }

    let mut f = files_of(&bytes);
    edit(&mut f, "data/values.tex", |b| {
        *b = String::from_utf8_lossy(b)
            .replace("{2.750", "{2.700")
            .into_bytes()
    });
    rebag(&mut f);
    let (_, json) = verify(&tar_of(&f), &["--recompute"]);
    assert!(has(&json, "table-mismatch", "data/values.tex"), "{json}");
}
