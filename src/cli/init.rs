//! `dossier init`: scaffolds a small, commented project that validates, runs (after
//! `dossier freeze main`), renders its table, packs and verifies.

use std::path::{Path, PathBuf};

use super::Printer;
use crate::base::exit_code;

/// The arguments of `dossier init`.
#[derive(clap::Args, Debug)]
pub struct InitArgs {
    /// Where to create it (default: the current directory, or `-C DIR`).
    dir: Option<PathBuf>,
}

/// `dossier init [DIR]`: writes the scaffold into `DIR`, else `-C DIR`, else the current
/// directory, and names each file written (on stderr).
pub(super) fn run(printer: &Printer, root: Option<&Path>, args: InitArgs) -> i32 {
    let dir = args
        .dir
        .or_else(|| root.map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."));
    match init(&dir) {
        Ok(files) => {
            for f in files {
                eprintln!("created `{}`", f.display());
            }
            eprintln!("next: `dossier -C {} validate`", dir.display());
            exit_code::OK
        }
        Err(e) => {
            printer.error(&e);
            exit_code::PROBLEMS
        }
    }
}

/// The files of a new project: path relative to its root, and contents.
pub const FILES: [(&str, &str); 4] = [
    ("dossier.yaml", include_str!("scaffold/dossier.yaml")),
    (
        "manifests/campaign.yaml",
        include_str!("scaffold/campaign.yaml"),
    ),
    ("prereg/main.md", include_str!("scaffold/prereg.md")),
    (
        crate::archive::checklist::CHECKLIST,
        include_str!("scaffold/archive/checklist.yaml"),
    ),
];

/// Writes the scaffold into `dir` (created if needed); refuses to overwrite any file.
/// Returns the files written.
pub fn init(dir: &Path) -> Result<Vec<PathBuf>, String> {
    for (rel, _) in FILES {
        let path = dir.join(rel);
        if path.exists() {
            return Err(format!(
                "`{}` already exists; `dossier init` never overwrites a file",
                path.display()
            ));
        }
    }
    let mut written = Vec::new();
    for (rel, text) in FILES {
        let path = dir.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| format!("cannot create `{}`: {e}", parent.display()))?;
        }
        std::fs::write(&path, text)
            .map_err(|e| format!("cannot write `{}`: {e}", path.display()))?;
        written.push(path);
    }
    let schema = dir.join("schemas/dossier.schema.json");
    if !schema.exists() {
        if let Some(parent) = schema.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| format!("cannot create `{}`: {e}", parent.display()))?;
        }
        std::fs::write(&schema, crate::project::schema::schema_json())
            .map_err(|e| format!("cannot write `{}`: {e}", schema.display()))?;
        written.push(schema);
    }
    let ignore = dir.join(".gitignore");
    if !ignore.exists() {
        std::fs::write(&ignore, ".dossier/\n")
            .map_err(|e| format!("cannot write `{}`: {e}", ignore.display()))?;
        written.push(ignore);
    }
    Ok(written)
}
