//! Content hashing of files and directories.
//!
//! blake3 is the hash of keys and of the cache; sha256 is computed beside it, in the same read,
//! for outputs, because the release bag (BagIt) needs it and the verifier then needs no third
//! pass. Large files are hashed with blake3's memory-mapped, multithreaded mode. A directory
//! hashes as the canonical JSON list of `[relative path, hash]` pairs sorted by path (for each
//! of the two hashes), so it has one identity whatever the file system's listing order.

use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

/// Files at least this large are hashed memory-mapped on all cores (blake3 only).
const MMAP_THRESHOLD: u64 = 1 << 20;

/// The identity of a file or directory.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Digest {
    pub blake3: String,
    /// Present for outputs (and whenever asked for).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub sha256: Option<String>,
    /// Bytes (for a directory: of all its files).
    pub size: u64,
}

/// The blake3 of one regular file.
pub fn blake3_file(path: &Path) -> io::Result<Digest> {
    let size = std::fs::metadata(path)?.len();
    let mut hasher = blake3::Hasher::new();
    if size >= MMAP_THRESHOLD {
        hasher.update_mmap_rayon(path)?;
    } else {
        hasher.update_reader(File::open(path)?)?;
    }
    Ok(Digest {
        blake3: hasher.finalize().to_hex().to_string(),
        sha256: None,
        size,
    })
}

/// blake3 and sha256 of one regular file, in one read.
pub fn both_file(path: &Path) -> io::Result<Digest> {
    let mut file = File::open(path)?;
    let mut b3 = blake3::Hasher::new();
    let mut sha = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut size = 0u64;
    loop {
        let n = match file.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        size += n as u64;
        let chunk = &buf[..n];
        if n >= 1 << 17 {
            // Both hashes of a large chunk at once: sha256 on a second thread, blake3 on the
            // rayon pool, so the pass costs about as long as sha256 alone.
            std::thread::scope(|s| {
                s.spawn(|| sha.update(chunk));
                b3.update_rayon(chunk);
            });
        } else {
            b3.update(chunk);
            sha.update(chunk);
        }
    }
    Ok(Digest {
        blake3: b3.finalize().to_hex().to_string(),
        sha256: Some(hex::encode(sha.finalize())),
        size,
    })
}

/// What went wrong hashing a path.
#[derive(Debug)]
pub enum HashError {
    Missing,
    /// A symbolic link (never followed: it could point outside the project).
    Symlink(PathBuf),
    /// Neither a regular file nor a directory.
    Special(PathBuf),
    Io(PathBuf, io::Error),
}

impl std::fmt::Display for HashError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HashError::Missing => write!(f, "does not exist"),
            HashError::Symlink(p) => write!(f, "`{}` is a symbolic link", p.display()),
            HashError::Special(p) => {
                write!(f, "`{}` is not a regular file or directory", p.display())
            }
            HashError::Io(p, e) => write!(f, "cannot read `{}`: {e}", p.display()),
        }
    }
}

/// Hashes a file or a directory tree (`with_sha256` for outputs). Symbolic links are refused
/// anywhere in the tree.
pub fn hash_path(
    path: &Path,
    with_sha256: bool,
    cache: &mut crate::store::stat_cache::StatCache,
) -> Result<Digest, HashError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Err(HashError::Missing),
        Err(e) => return Err(HashError::Io(path.to_path_buf(), e)),
    };
    if meta.file_type().is_symlink() {
        return Err(HashError::Symlink(path.to_path_buf()));
    }
    if meta.is_file() {
        return cache
            .file(path, &meta, with_sha256)
            .map_err(|e| HashError::Io(path.to_path_buf(), e));
    }
    if !meta.is_dir() {
        return Err(HashError::Special(path.to_path_buf()));
    }
    cache.witness_dir(path, &meta);
    let mut files = Vec::new();
    let mut dirs = Vec::new();
    walk(path, Path::new(""), &mut files, &mut dirs)?;
    files.sort();
    for dir in dirs {
        let full = path.join(dir);
        let meta = std::fs::symlink_metadata(&full).map_err(|e| HashError::Io(full.clone(), e))?;
        cache.witness_dir(&full, &meta);
    }
    let mut b3_pairs = Vec::with_capacity(files.len());
    let mut sha_pairs = Vec::with_capacity(files.len());
    let mut size = 0;
    for rel in &files {
        let full = path.join(rel);
        let meta = std::fs::symlink_metadata(&full).map_err(|e| HashError::Io(full.clone(), e))?;
        let d = cache
            .file(&full, &meta, with_sha256)
            .map_err(|e| HashError::Io(full.clone(), e))?;
        size += d.size;
        b3_pairs.push((rel.clone(), d.blake3));
        if let Some(s) = d.sha256 {
            sha_pairs.push((rel.clone(), s));
        }
    }
    Ok(Digest {
        blake3: blake3::hash(&listing(&b3_pairs)).to_hex().to_string(),
        sha256: with_sha256.then(|| hex::encode(Sha256::digest(listing(&sha_pairs)))),
        size,
    })
}

/// Relative paths (with `/`), sorted, of every regular file under directory `dir`.
pub fn list_tree(dir: &Path) -> Result<Vec<String>, HashError> {
    let mut files = Vec::new();
    walk(dir, Path::new(""), &mut files, &mut Vec::new())?;
    files.sort();
    Ok(files)
}

/// The bytes a directory's hash is taken over: the canonical JSON list of `[path, hash]`.
pub fn listing(pairs: &[(String, String)]) -> Vec<u8> {
    let list: Vec<[&str; 2]> = pairs
        .iter()
        .map(|(p, h)| [p.as_str(), h.as_str()])
        .collect();
    serde_json::to_vec(&list).unwrap_or_default()
}

/// Relative paths (with `/`) of every regular file under `dir` into `out`, and of every
/// directory below it into `dirs`.
fn walk(
    root: &Path,
    rel: &Path,
    out: &mut Vec<String>,
    dirs: &mut Vec<std::path::PathBuf>,
) -> Result<(), HashError> {
    let dir = root.join(rel);
    let entries = std::fs::read_dir(&dir).map_err(|e| HashError::Io(dir.clone(), e))?;
    for entry in entries {
        let entry = entry.map_err(|e| HashError::Io(dir.clone(), e))?;
        let child = rel.join(entry.file_name());
        let ty = entry
            .file_type()
            .map_err(|e| HashError::Io(root.join(&child), e))?;
        if ty.is_symlink() {
            return Err(HashError::Symlink(root.join(&child)));
        } else if ty.is_dir() {
            walk(root, &child, out, dirs)?;
            dirs.push(child);
        } else if ty.is_file() {
            out.push(child.to_string_lossy().replace('\\', "/"));
        } else {
            return Err(HashError::Special(root.join(&child)));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values: `printf 'hello\n' | b3sum` and `| sha256sum`.
    #[test]
    fn file_hashes_match_reference_tools() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, "hello\n").unwrap();
        let d = both_file(&p).unwrap();
        assert_eq!(
            d.blake3,
            "8e4c7c1b99dbfd50e7a95185fead5ee1448fa904a2fdd778eaf5f2dbfd629a99"
        );
        assert_eq!(
            d.sha256.as_deref(),
            Some("5891b5b522d5df086d0ff0b110fbd9d21bb4fc7163af34d08286a2e846f6be03")
        );
        assert_eq!(d.size, 6);
        assert_eq!(blake3_file(&p).unwrap().blake3, d.blake3);
    }
}
