//! Where the auditor and the tabler read their inputs from: the project on disk, or a release
//! held in memory by the verifier (which re-renders and recomputes without writing anything).

use std::collections::BTreeMap;
use std::io;
use std::path::Path;

/// A tree of files addressed by project-relative paths with `/`.
pub trait Tree {
    /// The bytes of the file at `rel`.
    fn read(&self, rel: &str) -> io::Result<Vec<u8>>;
}

impl Tree for Path {
    fn read(&self, rel: &str) -> io::Result<Vec<u8>> {
        std::fs::read(self.join(rel))
    }
}

impl Tree for std::path::PathBuf {
    fn read(&self, rel: &str) -> io::Result<Vec<u8>> {
        self.as_path().read(rel)
    }
}

/// Files written over a base tree: what the verifier recomputes replaces what was archived
/// for whatever reads it next.
pub struct Overlay<'a, T: Tree + ?Sized> {
    pub base: &'a T,
    pub written: BTreeMap<String, Vec<u8>>,
}

impl<'a, T: Tree + ?Sized> Overlay<'a, T> {
    pub fn new(base: &'a T) -> Self {
        Overlay {
            base,
            written: BTreeMap::new(),
        }
    }
}

impl<T: Tree + ?Sized> Tree for Overlay<'_, T> {
    fn read(&self, rel: &str) -> io::Result<Vec<u8>> {
        match self.written.get(rel) {
            Some(b) => Ok(b.clone()),
            None => self.base.read(rel),
        }
    }
}
