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
