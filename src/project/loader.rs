//! The loader: reads `dossier.yaml` and every manifest file its `include:` globs name.
//!
//! The loader only reads and parses; cross-file meaning (duplicate ids, references, splits,
//! templates, the graph) is the validator's. It never panics and never stops at the first bad
//! file: each file is parsed on its own, and every failure becomes a diagnostic.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::base::diagnostic::Diagnostic;
use crate::base::source::{FileId, SourceMap, Sp, display_path};
use crate::project::manifest::{FORMAT_VERSION, ManifestFile, Node, RootConfig};
use crate::project::yaml;

/// The project file at the root.
pub const ROOT_FILE: &str = "dossier.yaml";

/// A project as read from disk (or, for the release verifier, from memory).
#[derive(Debug)]
pub struct Project {
    pub root: PathBuf,
    pub config: RootConfig,
    pub config_file: FileId,
    pub manifests: Vec<(FileId, ManifestFile)>,
    /// Where the project's files are read from.
    pub files: Files,
}

/// Where a project's files come from: the disk under the root, or a map of project-relative
/// paths held in memory (an archive being verified, which is never extracted). A file in the
/// map without bytes exists but was too large to hold; reading it fails.
#[derive(Debug, Clone, Default)]
pub enum Files {
    #[default]
    Disk,
    Memory(Arc<BTreeMap<String, Option<Arc<Vec<u8>>>>>),
}

impl Files {
    /// The bytes of `rel` (relative to `root`).
    pub fn read(&self, root: &Path, rel: &str) -> std::io::Result<Vec<u8>> {
        match self {
            Files::Disk => std::fs::read(root.join(rel)),
            Files::Memory(map) => match map.get(rel) {
                Some(Some(bytes)) => Ok(bytes.as_ref().clone()),
                Some(None) => Err(std::io::Error::other("too large to hold in memory")),
                None => Err(std::io::ErrorKind::NotFound.into()),
            },
        }
    }

    /// The text of `rel`.
    pub fn read_to_string(&self, root: &Path, rel: &str) -> std::io::Result<String> {
        String::from_utf8(self.read(root, rel)?)
            .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not valid UTF-8"))
    }

    /// Whether `rel` is a regular file.
    pub fn is_file(&self, root: &Path, rel: &str) -> bool {
        match self {
            Files::Disk => root.join(rel).is_file(),
            Files::Memory(map) => map.contains_key(rel),
        }
    }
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
    read_from(root, Files::Disk)
}

/// Reads and parses a project held in memory (paths relative to the project root); `root`
/// is only shown in messages.
pub fn load_memory(root: &Path, files: Files) -> Loaded {
    parse(read_from(root, files))
}

/// [`read`] from `files`.
pub fn read_from(root: &Path, files: Files) -> Loaded {
    let mut sources = SourceMap::default();
    let mut diagnostics = Vec::new();
    let root_path = root.join(ROOT_FILE);
    let text = match files.read_to_string(root, ROOT_FILE) {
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
    for path in expand_includes(root, &files, &config, config_file, &mut diagnostics) {
        let display = display_path(root, &path);
        let text = match files.read(root, &display) {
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
            files,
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
    source: &Files,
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
        let found = match source {
            Files::Disk => glob::glob(&full_pattern).map(|paths| {
                paths
                    .filter_map(Result::ok)
                    .filter(|m| m.is_file())
                    .collect::<Vec<_>>()
            }),
            // The same matching as the directory walk: `*` stays inside one component.
            Files::Memory(map) => glob::Pattern::new(p).map(|pat| {
                let opts = glob::MatchOptions {
                    require_literal_separator: true,
                    ..glob::MatchOptions::new()
                };
                map.keys()
                    .filter(|k| pat.matches_with(k, opts))
                    .map(|k| root.join(k))
                    .collect::<Vec<_>>()
            }),
        };
        let matches = match found {
            Ok(paths) => paths,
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
