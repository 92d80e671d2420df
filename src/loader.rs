//! The loader: reads `dossier.yaml` and every manifest file its `include:` globs name.
//!
//! The loader only reads and parses; cross-file meaning (duplicate ids, references, splits,
//! templates, the graph) is the validator's. It never panics and never stops at the first bad
//! file: each file is parsed on its own, and every failure becomes a diagnostic.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::diagnostic::Diagnostic;
use crate::manifest::{FORMAT_VERSION, ManifestFile, Node, RootConfig};
use crate::source::{FileId, SourceMap, Sp, display_path};
use crate::yaml;

/// The project file at the root.
pub const ROOT_FILE: &str = "dossier.yaml";

/// A project as read from disk.
#[derive(Debug)]
pub struct Project {
    pub root: PathBuf,
    pub config: RootConfig,
    pub config_file: FileId,
    pub manifests: Vec<(FileId, ManifestFile)>,
}

/// What loading produced: every file read (for rendering diagnostics), the project when its
/// root file parsed, and every problem.
#[derive(Debug)]
pub struct Loaded {
    pub sources: SourceMap,
    pub project: Option<Project>,
    pub diagnostics: Vec<Diagnostic>,
    /// Manifest files read but not parsed yet (between [`read`] and [`parse`]).
    pub unparsed: Vec<FileId>,
}

/// Just the version field, read before anything else so a newer format is reported as such
/// rather than as a pile of unknown keys.
#[derive(Deserialize)]
struct VersionProbe {
    dossier: Option<Sp<Node>>,
}

/// Loads the project rooted at `root`: reads every file, then parses the manifests.
pub fn load(root: &Path) -> Loaded {
    parse(read(root))
}

/// Phase one of loading: reads and parses `dossier.yaml`, expands its includes and reads
/// (without parsing) every manifest file, so a caller can decide from their bytes whether a
/// cached plan still holds.
pub fn read(root: &Path) -> Loaded {
    let mut sources = SourceMap::default();
    let mut diagnostics = Vec::new();
    let root_path = root.join(ROOT_FILE);
    let text = match std::fs::read_to_string(&root_path) {
        Ok(t) => t,
        Err(e) => {
            let d = if e.kind() == std::io::ErrorKind::NotFound {
                Diagnostic::new(format!("no `{ROOT_FILE}` in `{}`", root.display()))
                    .with_hint("run `dossier init` to create a project, or pass `-C DIR`")
            } else {
                Diagnostic::new(format!("cannot read `{}`: {e}", root_path.display()))
            };
            return Loaded {
                sources,
                project: None,
                diagnostics: vec![d],
                unparsed: Vec::new(),
            };
        }
    };
    let config_file = sources.add(ROOT_FILE.to_owned(), root_path, text);
    if let Some(d) = check_version(&sources, config_file) {
        return Loaded {
            sources,
            project: None,
            diagnostics: vec![d],
            unparsed: Vec::new(),
        };
    }
    let config: RootConfig = match yaml::parse_file(&sources, config_file) {
        Ok(c) => c,
        Err(d) => {
            return Loaded {
                sources,
                project: None,
                diagnostics: vec![d],
                unparsed: Vec::new(),
            };
        }
    };
    let mut manifest_files = Vec::new();
    for path in expand_includes(root, &config, config_file, &mut diagnostics) {
        let display = display_path(root, &path);
        let text = match std::fs::read(&path) {
            Ok(bytes) => match String::from_utf8(bytes) {
                Ok(t) => t,
                Err(_) => {
                    diagnostics.push(Diagnostic::new(format!("`{display}` is not valid UTF-8")));
                    continue;
                }
            },
            Err(e) => {
                diagnostics.push(Diagnostic::new(format!("cannot read `{display}`: {e}")));
                continue;
            }
        };
        manifest_files.push(sources.add(display, path, text));
    }
    Loaded {
        sources,
        project: Some(Project {
            root: root.to_path_buf(),
            config,
            config_file,
            manifests: Vec::new(),
        }),
        diagnostics,
        unparsed: manifest_files,
    }
}

/// Parses the manifest files [`read`] read (phase two of loading).
pub fn parse(mut loaded: Loaded) -> Loaded {
    let files = std::mem::take(&mut loaded.unparsed);
    if let Some(project) = &mut loaded.project {
        for file in files {
            match yaml::parse_file::<ManifestFile>(&loaded.sources, file) {
                Ok(m) => project.manifests.push((file, m)),
                Err(d) => loaded.diagnostics.push(d),
            }
        }
    }
    loaded
}

fn check_version(sources: &SourceMap, file: FileId) -> Option<Diagnostic> {
    let probe: VersionProbe = match yaml::parse_file(sources, file) {
        Ok(p) => p,
        Err(d) => return Some(d),
    };
    let v = probe.dossier?;
    let supported = matches!(v.value, Node::Int(n) if n == FORMAT_VERSION as i64);
    if supported {
        return None;
    }
    let shown = match &v.value {
        Node::Int(n) => n.to_string(),
        Node::Str(s) => format!("`{s}`"),
        other => other.describe().to_owned(),
    };
    let newer = matches!(v.value, Node::Int(n) if n > FORMAT_VERSION as i64);
    let hint = if newer {
        format!(
            "this dossier reads format {FORMAT_VERSION}; the project was written by a newer dossier, so upgrade dossier"
        )
    } else {
        format!("the format version is the integer {FORMAT_VERSION}")
    };
    Some(Diagnostic::at(format!("unsupported format version {shown}"), file, v.loc).with_hint(hint))
}

/// The manifest files the `include:` globs name, sorted and without repeats. A glob that
/// matches nothing, is absolute or climbs out of the root is an error.
fn expand_includes(
    root: &Path,
    config: &RootConfig,
    config_file: FileId,
    diagnostics: &mut Vec<Diagnostic>,
) -> Vec<PathBuf> {
    let mut files = BTreeSet::new();
    for pattern in &config.include {
        let p = pattern.value.as_str();
        if Path::new(p).is_absolute() || p.split(['/', '\\']).any(|c| c == "..") {
            diagnostics.push(
                Diagnostic::at(
                    format!("include glob `{p}` leaves the project root"),
                    config_file,
                    pattern.loc,
                )
                .with_hint("include globs are relative to the directory of `dossier.yaml`"),
            );
            continue;
        }
        let escaped_root = glob::Pattern::escape(&root.to_string_lossy());
        let full_pattern = format!("{escaped_root}/{p}");
        let matches = match glob::glob(&full_pattern) {
            Ok(paths) => paths
                .filter_map(Result::ok)
                .filter(|m| m.is_file())
                .collect::<Vec<_>>(),
            Err(e) => {
                diagnostics.push(Diagnostic::at(
                    format!("invalid include glob `{p}`: {}", e.msg),
                    config_file,
                    pattern.loc,
                ));
                continue;
            }
        };
        if matches.is_empty() {
            diagnostics.push(
                Diagnostic::at(
                    format!("include glob `{p}` matches no file"),
                    config_file,
                    pattern.loc,
                )
                .with_hint("globs are relative to the project root, e.g. `manifests/*.yaml`"),
            );
        }
        files.extend(matches);
    }
    files.into_iter().collect()
}
