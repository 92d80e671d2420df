//! git, behind a trait so that rules can be tested without a repository. Only the executor
//! (once per run) and the ledger (once per entry) ask it anything.

use std::path::{Path, PathBuf};
use std::process::Stdio;

pub use crate::store::record::Git as Head;

pub trait Git: Send + Sync {
    /// The commit checked out and whether the tree is dirty, ignoring dossier's own files
    /// (lock, ledger, records, `.dossier/`). `None` outside a repository.
    fn head(&self) -> Option<Head>;
    /// Whether git tracks `path` (relative to the project root).
    fn tracks(&self, path: &str) -> bool;
}

/// The `git` program, run in the project root.
#[derive(Debug, Clone)]
pub struct SystemGit {
    pub root: PathBuf,
}

impl SystemGit {
    pub fn new(root: &Path) -> SystemGit {
        SystemGit {
            root: root.to_path_buf(),
        }
    }

    fn git(&self, args: &[&str]) -> Option<std::process::Output> {
        crate::base::process::command("git")
            .arg("-C")
            .arg(&self.root)
            .args(args)
            .stderr(Stdio::null())
            .output()
            .ok()
    }
}

impl Git for SystemGit {
    fn head(&self) -> Option<Head> {
        let out = self.git(&["rev-parse", "HEAD"])?;
        if !out.status.success() {
            return None;
        }
        let commit = String::from_utf8_lossy(&out.stdout).trim().to_owned();
        let status = self.git(&[
            "status",
            "--porcelain",
            "--untracked-files=no",
            "--",
            ".",
            ":(exclude)dossier.lock",
            ":(exclude)dossier.ledger",
            ":(exclude)records",
            ":(exclude).dossier",
        ])?;
        Some(Head {
            commit,
            dirty: !status.stdout.is_empty(),
        })
    }

    fn tracks(&self, path: &str) -> bool {
        self.git(&["ls-files", "--error-unmatch", "--", path])
            .is_some_and(|o| o.status.success())
    }
}

/// No repository: for tests, and for projects outside git.
#[derive(Debug, Clone, Default)]
pub struct NoGit;

impl Git for NoGit {
    fn head(&self) -> Option<Head> {
        None
    }
    fn tracks(&self, _: &str) -> bool {
        false
    }
}

/// A repository that says what it is told (tests).
#[derive(Debug, Clone, Default)]
pub struct FakeGit {
    pub head: Option<Head>,
    pub tracked: Vec<String>,
}

impl Git for FakeGit {
    fn head(&self) -> Option<Head> {
        self.head.clone()
    }
    fn tracks(&self, path: &str) -> bool {
        self.tracked.iter().any(|t| t == path)
    }
}
