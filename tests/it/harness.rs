//! A small builder for temporary projects and a runner for the real binary.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The root file most tests use.
pub const ROOT: &str = "dossier: 1\nproject: t\nversion: \"1\"\ninclude: [manifests/*.yaml]\n";

/// A temporary project directory.
pub struct Project {
    dir: tempfile::TempDir,
}

/// What one run of the binary printed, and its exit code.
#[derive(Debug)]
pub struct Output {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Project {
    /// An empty directory.
    pub fn empty() -> Project {
        Project {
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }

    /// A project with the standard root file and one manifest.
    pub fn with_manifest(yaml: &str) -> Project {
        Project::empty()
            .file("dossier.yaml", ROOT)
            .file("manifests/main.yaml", yaml)
    }

    /// Writes `contents` to `rel` (creating directories).
    pub fn file(self, rel: &str, contents: &str) -> Project {
        let path = self.dir.path().join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).expect("create dirs");
        }
        std::fs::write(&path, contents).expect("write file");
        self
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    pub fn join(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }

    /// Runs `dossier -C ROOT ARGS...`.
    pub fn run(&self, args: &[&str]) -> Output {
        let mut all = vec!["-C", self.dir.path().to_str().expect("utf-8 temp path")];
        all.extend_from_slice(args);
        run_in(self.dir.path(), &all)
    }

    /// Runs `dossier validate`, expecting failure (exit 1); returns stderr.
    pub fn validate_err(&self) -> String {
        let out = self.run(&["validate"]);
        assert_eq!(
            out.code, 1,
            "expected exit 1\nstdout:\n{}\nstderr:\n{}",
            out.stdout, out.stderr
        );
        assert!(
            out.stdout.is_empty(),
            "nothing on stdout on failure: {}",
            out.stdout
        );
        out.stderr
    }

    /// Runs `dossier validate`, expecting success; returns stdout.
    pub fn validate_ok(&self) -> String {
        let out = self.run(&["validate"]);
        assert_eq!(out.code, 0, "expected success\nstderr:\n{}", out.stderr);
        out.stdout
    }
}

/// Runs the binary with no `-C` in `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_dossier"))
        .current_dir(dir)
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run dossier");
    Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs `dossier ARGS...` in `p`, expecting exit 0.
pub fn ok(p: &Project, args: &[&str]) -> Output {
    let out = p.run(args);
    assert_eq!(
        out.code,
        0,
        "`dossier {}` failed\nstdout:\n{}\nstderr:\n{}",
        args.join(" "),
        out.stdout,
        out.stderr
    );
    out
}

/// The text of `rel` in the project.
pub fn text(p: &Project, rel: &str) -> String {
    std::fs::read_to_string(p.join(rel)).unwrap_or_else(|e| panic!("read {rel}: {e}"))
}

/// `dossier.lock`, parsed.
pub fn lock(p: &Project) -> serde_json::Value {
    serde_json::from_str(&text(p, "dossier.lock")).expect("dossier.lock is JSON")
}

/// The lines of `records/ID.jsonl`, parsed (none when the file does not exist).
pub fn records(p: &Project, id: &str) -> Vec<serde_json::Value> {
    match std::fs::read_to_string(p.join(&format!("records/{id}.jsonl"))) {
        Ok(t) => t
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{id}: {e}: {l}")))
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => panic!("records of {id}: {e}"),
    }
}

/// The `_type` of every record line of `id`.
pub fn record_types(p: &Project, id: &str) -> Vec<String> {
    records(p, id)
        .iter()
        .map(|r| r["_type"].as_str().expect("_type").to_owned())
        .collect()
}

/// Polls `cond` every 20 ms for at most `limit`.
pub fn wait_for(limit: std::time::Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let start = std::time::Instant::now();
    while !cond() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Runs `dossier stats ARGS --json` (`ARGS` starting with the kind), which must succeed, and
/// returns its result.
pub fn stats_json(p: &Project, args: &[&str]) -> serde_json::Value {
    let all = [&["stats"], args, &["--json"]].concat();
    let out = p.run(&all);
    assert_eq!(out.code, 0, "{args:?}\nstderr:\n{}", out.stderr);
    serde_json::from_str(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", out.stdout))
}

/// Runs `dossier stats ARGS`, which must fail with `code`, print nothing on stdout and not
/// panic; returns stderr.
pub fn stats_fails(p: &Project, args: &[&str], code: i32) -> String {
    let out = p.run(&[&["stats"], args].concat());
    assert_eq!(
        out.code, code,
        "{args:?}\nstdout:\n{}\nstderr:\n{}",
        out.stdout, out.stderr
    );
    assert!(out.stdout.is_empty(), "nothing on stdout on failure");
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
    out.stderr
}

/// The result of audit `id` (`results/audits/ID.json`).
pub fn audit_result(p: &Project, id: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(p.join(&format!("results/audits/{id}.json")))
        .unwrap_or_else(|e| panic!("result of {id}: {e}"));
    serde_json::from_str(&text).expect("a result is JSON")
}

/// A `.npy` file (format 1.0) of little-endian float64 in C order.
pub fn npy(shape: &[usize], data: &[f64]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
    let mut header = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({},), }}",
        dims.join(", ")
    );
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    for x in data {
        out.extend(x.to_le_bytes());
    }
    out
}
