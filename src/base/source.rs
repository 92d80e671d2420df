//! Source files and positions: what every diagnostic points into.
//!
//! Manifests are parsed by `serde-saphyr`, which reports 1-based, character-based line and
//! column numbers plus byte offsets. [`Sp`] carries such a position next to a value; the file it
//! belongs to is known from context (each declaration remembers its [`FileId`]).

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use schemars::{JsonSchema, Schema, SchemaGenerator};
use serde::{Deserialize, Deserializer};

/// Index of a file in a [`SourceMap`].
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
pub struct FileId(pub usize);

/// A position in a source file: 1-based line and column (in characters), the byte offset and
/// the byte length of the token there (0 when unknown).
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    serde::Serialize,
    serde::Deserialize,
)]
pub struct Loc {
    pub line: u32,
    pub col: u32,
    pub offset: u32,
    pub len: u32,
}

impl Loc {
    fn from_saphyr(loc: serde_saphyr::Location) -> Self {
        let span = loc.span();
        Loc {
            line: clamp(loc.line()),
            col: clamp(loc.column()),
            offset: clamp(span.byte_offset().unwrap_or(0)),
            len: clamp(span.byte_len().unwrap_or(0)),
        }
    }

    /// The location of a parser error, when it has one.
    pub fn of_error(err: &serde_saphyr::Error) -> Option<Loc> {
        err.location()
            .filter(|l| l.line() > 0)
            .map(Loc::from_saphyr)
    }

    /// This location moved `chars` characters (and `bytes` bytes) to the right on its line,
    /// covering `len` bytes.
    pub fn shifted(self, chars: u32, bytes: u32, len: u32) -> Loc {
        Loc {
            line: self.line,
            col: self.col + chars,
            offset: self.offset + bytes,
            len,
        }
    }
}

fn clamp(v: u64) -> u32 {
    u32::try_from(v).unwrap_or(u32::MAX)
}

/// A value with the position it was read from.
#[derive(Clone, Debug)]
pub struct Sp<T> {
    pub value: T,
    pub loc: Loc,
}

impl<T> Sp<T> {
    pub fn new(value: T, loc: Loc) -> Self {
        Sp { value, loc }
    }
}

/// A spanned value serializes as the bare value: spans are where a value was written, never
/// part of what it is (canonical declarations are compared across edits).
impl<T: serde::Serialize> serde::Serialize for Sp<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.value.serialize(s)
    }
}

impl<T> std::ops::Deref for Sp<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.value
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Sp<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = serde_saphyr::Spanned::<T>::deserialize(d)?;
        Ok(Sp {
            value: s.value,
            loc: Loc::from_saphyr(s.referenced),
        })
    }
}

impl<T: JsonSchema> JsonSchema for Sp<T> {
    fn inline_schema() -> bool {
        true
    }
    fn schema_name() -> Cow<'static, str> {
        T::schema_name()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        T::json_schema(generator)
    }
}

/// One loaded file: its path relative to the project root (as shown to users) and its text.
#[derive(Debug)]
pub struct SourceFile {
    pub display: String,
    pub path: PathBuf,
    pub text: String,
}

/// Every file the loader read, so diagnostics can show source lines.
#[derive(Debug, Default)]
pub struct SourceMap {
    files: Vec<SourceFile>,
}

impl SourceMap {
    pub fn add(&mut self, display: String, path: PathBuf, text: String) -> FileId {
        self.files.push(SourceFile {
            display,
            path,
            text,
        });
        FileId(self.files.len() - 1)
    }

    pub fn get(&self, id: FileId) -> &SourceFile {
        &self.files[id.0]
    }

    pub fn files(&self) -> impl Iterator<Item = (FileId, &SourceFile)> {
        self.files.iter().enumerate().map(|(i, f)| (FileId(i), f))
    }

    /// The text of line `line` (1-based) of `file`, without its line break.
    pub fn line(&self, file: FileId, line: u32) -> Option<&str> {
        let text = &self.files.get(file.0)?.text;
        text.split('\n')
            .nth(line.checked_sub(1)? as usize)
            .map(|l| l.strip_suffix('\r').unwrap_or(l))
    }
}

/// Shows `path` relative to `root` with forward slashes, or as given when outside it.
pub fn display_path(root: &Path, path: &Path) -> String {
    let rel = path.strip_prefix(root).unwrap_or(path);
    rel.to_string_lossy().replace('\\', "/")
}
