//! The content-addressed cache: `.dossier/cache/<2 hex>/<rest of blake3>`.
//!
//! A file output is stored under its blake3; a directory output under the blake3 of its
//! listing, with the listing itself as the object (so every object's name is its content's
//! hash) and each file stored on its own. Objects are written to a temporary name and renamed,
//! then made read-only: a half-written object never exists under a hash name. Copies use
//! `std::fs::copy`, which reflinks on file systems that can (copy_file_range), and copies
//! otherwise.

use std::io;
use std::path::{Path, PathBuf};

use crate::store::hashing::{self, Digest};
use crate::store::lockfile::LockedOut;
use crate::store::stat_cache::StatCache;

pub const CACHE_DIR: &str = ".dossier/cache";

pub fn object_path(root: &Path, blake3: &str) -> PathBuf {
    let (a, b) = blake3.split_at(2.min(blake3.len()));
    root.join(CACHE_DIR).join(a).join(b)
}

/// Stores `src` (a file) as object `blake3`, unless the object exists already.
fn store_file(root: &Path, src: &Path, blake3: &str) -> io::Result<()> {
    let obj = object_path(root, blake3);
    if obj.exists() {
        return Ok(());
    }
    let dir = obj.parent().unwrap_or(root);
    std::fs::create_dir_all(dir)?;
    // A fresh temporary name per store: two stages of one run may store the same content at
    // once, and each must rename only a file it wrote completely. (Renaming over an object
    // another store just put in place is harmless: same name, same bytes.)
    let tmp = tempfile::Builder::new().prefix(".tmp-").tempfile_in(dir)?;
    std::fs::copy(src, tmp.path())?;
    let mut perms = std::fs::metadata(tmp.path())?.permissions();
    perms.set_readonly(true);
    std::fs::set_permissions(tmp.path(), perms)?;
    tmp.persist(&obj).map_err(|e| e.error)?;
    Ok(())
}

/// Stores `bytes` as object `blake3` (their hash), unless the object exists already.
pub fn store_bytes(root: &Path, bytes: &[u8], blake3: &str) -> io::Result<()> {
    let obj = object_path(root, blake3);
    if obj.exists() {
        return Ok(());
    }
    crate::base::atomic::write(&obj, bytes)?;
    let mut perms = std::fs::metadata(&obj)?.permissions();
    perms.set_readonly(true);
    std::fs::set_permissions(&obj, perms)
}

/// Stores output `path` (file or directory) whose digest is `digest`.
pub fn store(
    root: &Path,
    path: &Path,
    dir: bool,
    digest: &Digest,
    stat: &mut StatCache,
) -> io::Result<()> {
    if !dir {
        return store_file(root, path, &digest.blake3);
    }
    let files = hashing::list_tree(path).map_err(|e| io::Error::other(e.to_string()))?;
    let mut pairs = Vec::with_capacity(files.len());
    for rel in files {
        let full = path.join(&rel);
        let meta = std::fs::symlink_metadata(&full)?;
        let d = stat.file(&full, &meta, false)?;
        store_file(root, &full, &d.blake3)?;
        pairs.push((rel, d.blake3));
    }
    store_bytes(root, &hashing::listing(&pairs), &digest.blake3)
}

/// Whether every object needed to restore `out` is in the cache.
pub fn has(root: &Path, out: &LockedOut) -> bool {
    object_path(root, &out.blake3).is_file()
}

/// Writes the recorded output `out` to `dest` (replacing what is there), byte-identical.
pub fn restore(root: &Path, out: &LockedOut, dest: &Path) -> io::Result<()> {
    let obj = object_path(root, &out.blake3);
    if !out.dir {
        return copy_writable(&obj, dest);
    }
    let listing: Vec<(String, String)> =
        serde_json::from_slice(&std::fs::read(&obj)?).map_err(io::Error::other)?;
    if dest.exists() {
        std::fs::remove_dir_all(dest)?;
    }
    std::fs::create_dir_all(dest)?;
    for (rel, hash) in listing {
        if rel.split('/').any(|c| c == ".." || c.is_empty()) {
            return Err(io::Error::other(format!("cache listing names `{rel}`")));
        }
        copy_writable(&object_path(root, &hash), &dest.join(&rel))?;
    }
    Ok(())
}

/// Copies a read-only cache object to `dest` as an ordinary, writable file.
fn copy_writable(obj: &Path, dest: &Path) -> io::Result<()> {
    if let Some(parent) = dest.parent() {
        std::fs::create_dir_all(parent)?;
    }
    if dest.is_dir() {
        std::fs::remove_dir_all(dest)?;
    }
    let tmp = dest.with_file_name(format!(
        ".dossier-restore-{}",
        dest.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    ));
    std::fs::copy(obj, &tmp)?;
    let mut perms = std::fs::metadata(&tmp)?.permissions();
    #[allow(clippy::permissions_set_readonly_false)]
    perms.set_readonly(false);
    std::fs::set_permissions(&tmp, perms)?;
    std::fs::rename(&tmp, dest)
}
