//! The hardened streaming tar reader of `dossier verify`.
//!
//! It parses the 512-byte headers itself — the `tar` crate's reader is forgiving where this
//! one must not be — and hands every regular file's bytes to a [`Sink`] as they stream, so
//! nothing is ever extracted. It accepts POSIX ustar and GNU headers, PAX `x` extended headers
//! (`path`, `size`, and ignored informational keys) and GNU `L` long names, and rejects, with a
//! stable code naming the entry: `..` or `.` components, absolute paths and other unsafe names
//! (`unsafe-path`), symlinks, hardlinks, devices, FIFOs and other entry types
//! (`unsupported-entry`), sparse entries (`sparse-entry`), PAX global headers (`pax-global`),
//! a ustar name that is neither empty nor a truncation of the long path (`path-mismatch`), a
//! PAX size other than the ustar size (`size-mismatch`), bad checksums (`bad-checksum`), other
//! malformed headers (`bad-header`), truncation (`truncated`), a missing end-of-archive marker
//! (`no-end-marker`), non-zero bytes after it (`trailing-data`), a second gzip member
//! (`second-gzip-member`), corrupt gzip (`bad-gzip`), entries outside one top-level directory
//! (`top-level`), duplicate paths, also after NFC normalization and case folding
//! (`duplicate-path`), a file where a directory is needed (`path-conflict`), and the size caps
//! (`size-cap`, `too-many-entries`, `compression-ratio`). The first rejection ends the read:
//! nothing after it can be trusted.

use std::cell::Cell;
use std::collections::{HashMap, HashSet};
use std::io::{BufRead, BufReader, Read};
use std::rc::Rc;

use serde::Serialize;
use sha2::{Digest as _, Sha256};

const BLOCK: usize = 512;
/// Extended headers (PAX `x`, GNU `L`) larger than this are refused.
const MAX_EXTENDED: u64 = 1 << 20;
/// Below this many uncompressed bytes the compression ratio is not judged (a small archive of
/// padding compresses very well and is harmless).
const RATIO_SLACK: u64 = 16 << 20;
/// How much data is handed to the sink at a time.
const CHUNK: usize = 1 << 20;

/// The size caps (all configurable from the command line).
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Largest regular file, in bytes.
    pub max_entry: u64,
    /// Largest sum of regular file sizes.
    pub max_total: u64,
    /// Most headers (entries, including extended headers).
    pub max_entries: u64,
    /// Largest ratio of uncompressed to compressed bytes (gzip only).
    pub max_ratio: u64,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            max_entry: 64 << 30,
            max_total: 256 << 30,
            max_entries: 1_000_000,
            max_ratio: 200,
        }
    }
}

/// Why the archive was rejected: a stable code, the entry it concerns, and a message.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Reject {
    pub code: &'static str,
    pub entry: String,
    pub message: String,
}

fn reject<T>(code: &'static str, entry: &str, message: impl Into<String>) -> Result<T, Reject> {
    Err(Reject {
        code,
        entry: entry.to_owned(),
        message: message.into(),
    })
}

/// What kind of accepted entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    File,
    Dir,
}

/// An accepted entry: its full path (with the top-level directory, no trailing slash), kind,
/// size and mode bits.
#[derive(Debug, Clone)]
pub struct Entry {
    pub path: String,
    pub kind: Kind,
    pub size: u64,
    pub mode: u32,
}

/// Receives the archive as it streams.
pub trait Sink {
    /// A new entry; its data follows through [`Sink::data`] (files only).
    fn entry(&mut self, entry: &Entry) -> Result<(), Reject>;
    /// The next bytes of the current file.
    fn data(&mut self, chunk: &[u8]);
    /// The current file is complete.
    fn end(&mut self) -> Result<(), Reject>;
}

/// What the read saw.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// The single top-level directory.
    pub top: String,
    pub gzip: bool,
    /// Bytes of the (uncompressed) tar stream.
    pub tar_bytes: u64,
    pub entries: u64,
    /// The sha256 of the (uncompressed) tar stream, when asked for ([`read_with`]): the
    /// archive's identity as `pack` printed it.
    pub sha256: Option<String>,
}

/// Counts the bytes read through it.
struct Counting<R> {
    inner: R,
    count: Rc<Cell<u64>>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count.set(self.count.get() + n as u64);
        Ok(n)
    }
}

/// Reads a tar or gzipped tar (detected by its magic bytes) from `input` into `sink`.
pub fn read(input: impl Read, limits: &Limits, sink: &mut dyn Sink) -> Result<Summary, Reject> {
    read_with(input, limits, sink, false)
}

/// [`read`], also hashing the tar stream (sha256) in the same pass when `identity`.
pub fn read_with(
    input: impl Read,
    limits: &Limits,
    sink: &mut dyn Sink,
    identity: bool,
) -> Result<Summary, Reject> {
    let compressed = Rc::new(Cell::new(0u64));
    let mut buffered = BufReader::with_capacity(
        CHUNK,
        Counting {
            inner: input,
            count: compressed.clone(),
        },
    );
    let head = match buffered.fill_buf() {
        Ok(b) => b,
        Err(e) => return reject("io", "", format!("cannot read the archive: {e}")),
    };
    if head.len() >= 2 && head[0] == 0x1f && head[1] == 0x8b {
        let mut gz = flate2::bufread::GzDecoder::new(buffered);
        let mut tar = Tar::new(&mut gz, limits, Some(compressed.clone()));
        tar.sha = identity.then(Sha256::new);
        let mut summary = tar.run(sink)?;
        summary.gzip = true;
        // The decoder stops after one member; anything after it is refused.
        let mut rest = gz.into_inner();
        match rest.fill_buf() {
            Ok([]) => {}
            Ok([0x1f, 0x8b, ..]) => {
                return reject(
                    "second-gzip-member",
                    "",
                    "a second gzip member follows the first",
                );
            }
            Ok([0x1f]) => {
                return reject(
                    "second-gzip-member",
                    "",
                    "a second gzip member follows the first",
                );
            }
            Ok(_) => return reject("trailing-data", "", "bytes follow the gzip stream"),
            Err(e) => return reject("io", "", format!("cannot read the archive: {e}")),
        }
        Ok(summary)
    } else {
        let mut tar = Tar::new(&mut buffered, limits, None);
        tar.sha = identity.then(Sha256::new);
        tar.run(sink)
    }
}

/// The state of one read.
struct Tar<'a, R> {
    r: &'a mut R,
    limits: &'a Limits,
    /// Compressed bytes read so far (gzip only).
    compressed: Option<Rc<Cell<u64>>>,
    /// Uncompressed bytes read so far.
    offset: u64,
    total: u64,
    headers: u64,
    top: Option<String>,
    /// Collision keys of every path, with the path first seen.
    seen: HashMap<String, String>,
    /// Collision keys of every file, and of every ancestor directory of any entry.
    files: HashSet<String>,
    ancestors: HashSet<String>,
    buf: Vec<u8>,
    /// The sha256 of the tar stream read so far, when asked for.
    sha: Option<Sha256>,
}

/// An io error while reading: an unexpected end is truncation; gzip problems are `bad-gzip`.
fn io_reject<T>(e: std::io::Error, entry: &str) -> Result<T, Reject> {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        reject(
            "truncated",
            entry,
            "the archive ends in the middle of an entry",
        )
    } else if e.kind() == std::io::ErrorKind::InvalidInput
        || e.kind() == std::io::ErrorKind::InvalidData
    {
        reject("bad-gzip", entry, format!("corrupt gzip stream: {e}"))
    } else {
        reject("io", entry, format!("cannot read the archive: {e}"))
    }
}

impl<'a, R: Read> Tar<'a, R> {
    fn new(r: &'a mut R, limits: &'a Limits, compressed: Option<Rc<Cell<u64>>>) -> Self {
        Tar {
            r,
            limits,
            compressed,
            offset: 0,
            total: 0,
            headers: 0,
            top: None,
            seen: HashMap::new(),
            files: HashSet::new(),
            ancestors: HashSet::new(),
            buf: vec![0u8; CHUNK],
            sha: None,
        }
    }

    /// Reads until `buf` is full or the stream ends; returns how much was read.
    fn fill(&mut self, buf: &mut [u8], entry: &str) -> Result<usize, Reject> {
        let mut n = 0;
        while n < buf.len() {
            match self.r.read(&mut buf[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return io_reject(e, entry),
            }
        }
        self.offset += n as u64;
        if let Some(sha) = &mut self.sha {
            sha.update(&buf[..n]);
        }
        self.check_ratio(entry)?;
        Ok(n)
    }

    fn check_ratio(&self, entry: &str) -> Result<(), Reject> {
        if let Some(c) = &self.compressed
            && self.offset > RATIO_SLACK
            && self.offset / c.get().max(1) > self.limits.max_ratio
        {
            return reject(
                "compression-ratio",
                entry,
                format!(
                    "more than {} uncompressed bytes per compressed byte (a decompression bomb?); raise `--max-ratio` if this archive is trusted",
                    self.limits.max_ratio
                ),
            );
        }
        Ok(())
    }

    fn block(&mut self, entry: &str) -> Result<Option<[u8; BLOCK]>, Reject> {
        let mut block = [0u8; BLOCK];
        match self.fill(&mut block, entry)? {
            0 => Ok(None),
            BLOCK => Ok(Some(block)),
            _ => reject(
                "truncated",
                entry,
                "the archive ends in the middle of a header",
            ),
        }
    }

    /// Reads `size` bytes of an extended header, and its padding.
    fn extended(&mut self, size: u64, what: &str) -> Result<Vec<u8>, Reject> {
        if size > MAX_EXTENDED {
            return reject(
                "size-cap",
                what,
                format!("a {size}-byte extended header (at most {MAX_EXTENDED})"),
            );
        }
        let padded = size.div_ceil(BLOCK as u64) * BLOCK as u64;
        let mut data = vec![0u8; padded as usize];
        if self.fill(&mut data, what)? != data.len() {
            return reject(
                "truncated",
                what,
                "the archive ends inside an extended header",
            );
        }
        data.truncate(size as usize);
        Ok(data)
    }

    fn run(&mut self, sink: &mut dyn Sink) -> Result<Summary, Reject> {
        let mut long_path: Option<String> = None;
        let mut pax_size: Option<u64> = None;
        let mut extended_before = false;
        loop {
            let at = self.offset;
            let Some(block) = self.block("")? else {
                return reject(
                    "no-end-marker",
                    "",
                    "the archive ends without its two end-of-archive blocks",
                );
            };
            if block.iter().all(|&b| b == 0) {
                if extended_before {
                    return reject(
                        "bad-header",
                        long_path.as_deref().unwrap_or(""),
                        "an extended header is followed by the end of the archive",
                    );
                }
                match self.block("")? {
                    None => {
                        return reject(
                            "no-end-marker",
                            "",
                            "the archive ends after one of its two end-of-archive blocks",
                        );
                    }
                    Some(b) if b.iter().any(|&x| x != 0) => {
                        return reject(
                            "bad-header",
                            "",
                            format!("a zero block at byte {at} is followed by a header"),
                        );
                    }
                    Some(_) => {}
                }
                self.trailing()?;
                let top = self.top.clone().unwrap_or_default();
                if top.is_empty() {
                    return reject("top-level", "", "the archive holds no entry");
                }
                return Ok(Summary {
                    top,
                    gzip: false,
                    tar_bytes: self.offset,
                    entries: self.headers,
                    sha256: self.sha.take().map(|s| hex::encode(s.finalize())),
                });
            }
            self.headers += 1;
            if self.headers > self.limits.max_entries {
                return reject(
                    "too-many-entries",
                    "",
                    format!(
                        "more than {} entries; raise `--max-entries` if this archive is trusted",
                        self.limits.max_entries
                    ),
                );
            }
            let h = Header::parse(&block, at)?;
            let shown = long_path.clone().unwrap_or_else(|| h.name.clone());
            match h.typeflag {
                b'x' => {
                    if extended_before {
                        return reject("bad-header", &shown, "two extended headers for one entry");
                    }
                    let data = self.extended(h.size, &shown)?;
                    let pax = parse_pax(&data, &shown)?;
                    long_path = pax.path.or(long_path);
                    pax_size = pax.size;
                    extended_before = true;
                    continue;
                }
                b'L' => {
                    if long_path.is_some() {
                        return reject("bad-header", &shown, "two long names for one entry");
                    }
                    let data = self.extended(h.size, &shown)?;
                    let name = data.split(|&b| b == 0).next().unwrap_or(&[]);
                    match std::str::from_utf8(name) {
                        Ok(s) => long_path = Some(s.to_owned()),
                        Err(_) => return reject("unsafe-path", &shown, "a name that is not UTF-8"),
                    }
                    extended_before = true;
                    continue;
                }
                b'g' => {
                    return reject(
                        "pax-global",
                        &shown,
                        "a PAX global header (it would change how every later entry reads)",
                    );
                }
                b'S' => return reject("sparse-entry", &shown, "a GNU sparse entry"),
                b'1' => return reject("unsupported-entry", &shown, "a hardlink"),
                b'2' => return reject("unsupported-entry", &shown, "a symbolic link"),
                b'3' => return reject("unsupported-entry", &shown, "a character device"),
                b'4' => return reject("unsupported-entry", &shown, "a block device"),
                b'6' => return reject("unsupported-entry", &shown, "a FIFO"),
                b'K' => return reject("unsupported-entry", &shown, "a GNU long link name"),
                b'0' | 0 | b'5' => {}
                t => {
                    return reject(
                        "unsupported-entry",
                        &shown,
                        format!("an entry of type `{}`", t.escape_ascii()),
                    );
                }
            }
            extended_before = false;
            let path = match long_path.take() {
                Some(long) => {
                    if !h.name.is_empty() && !long.starts_with(h.name.as_str()) {
                        return reject(
                            "path-mismatch",
                            &long,
                            format!(
                                "the header name `{}` contradicts the long path `{long}`",
                                h.name.escape_debug()
                            ),
                        );
                    }
                    long
                }
                None => h.name.clone(),
            };
            if let Some(ps) = pax_size.take()
                && ps != h.size
            {
                return reject(
                    "size-mismatch",
                    &path,
                    format!("the PAX size {ps} contradicts the header size {}", h.size),
                );
            }
            let kind = if h.typeflag == b'5' {
                Kind::Dir
            } else {
                Kind::File
            };
            let path = self.check_path(path, kind, h.size)?;
            let entry = Entry {
                path,
                kind,
                size: h.size,
                mode: h.mode,
            };
            sink.entry(&entry)?;
            if kind == Kind::File {
                self.data(&entry, sink)?;
                sink.end()?;
            }
        }
    }

    /// Streams a file's data (and skips its padding).
    fn data(&mut self, entry: &Entry, sink: &mut dyn Sink) -> Result<(), Reject> {
        let mut left = entry.size;
        let mut buf = std::mem::take(&mut self.buf);
        while left > 0 {
            let want = left.min(buf.len() as u64) as usize;
            let n = self.fill(&mut buf[..want], &entry.path)?;
            if n < want {
                self.buf = buf;
                return reject(
                    "truncated",
                    &entry.path,
                    format!(
                        "the archive ends {} bytes into this entry",
                        entry.size - left + n as u64
                    ),
                );
            }
            sink.data(&buf[..n]);
            left -= n as u64;
        }
        self.buf = buf;
        let pad = (BLOCK as u64 - entry.size % BLOCK as u64) % BLOCK as u64;
        let mut padding = [0u8; BLOCK];
        if self.fill(&mut padding[..pad as usize], &entry.path)? != pad as usize {
            return reject(
                "truncated",
                &entry.path,
                "the archive ends inside an entry's padding",
            );
        }
        Ok(())
    }

    /// After the end marker only zero bytes (record padding) may follow.
    fn trailing(&mut self) -> Result<(), Reject> {
        let mut buf = std::mem::take(&mut self.buf);
        loop {
            let n = self.fill(&mut buf, "")?;
            if buf[..n].iter().any(|&b| b != 0) {
                return reject(
                    "trailing-data",
                    "",
                    "data follows the end-of-archive marker",
                );
            }
            if n < buf.len() {
                self.buf = buf;
                return Ok(());
            }
        }
    }

    /// The path rules, the single top-level directory, duplicates and caps; returns the path
    /// without a trailing slash.
    fn check_path(&mut self, raw: String, kind: Kind, size: u64) -> Result<String, Reject> {
        let path = match kind {
            Kind::Dir => raw.strip_suffix('/').unwrap_or(&raw).to_owned(),
            Kind::File => raw.clone(),
        };
        if let Some(why) = unsafe_path(&path) {
            return reject("unsafe-path", &raw, why);
        }
        if kind == Kind::Dir && size != 0 {
            return reject("bad-header", &path, "a directory with data");
        }
        let first = path.split('/').next().unwrap_or("");
        match &self.top {
            None => self.top = Some(first.to_owned()),
            Some(top) if top != first => {
                return reject(
                    "top-level",
                    &path,
                    format!("outside the top-level directory `{top}/`"),
                );
            }
            Some(_) => {}
        }
        if kind == Kind::File && !path.contains('/') {
            return reject(
                "top-level",
                &path,
                "a file at the top level, not inside a directory",
            );
        }
        let key = super::bagit::collision_key(&path);
        if let Some(first) = self.seen.get(&key) {
            let twin = if first == &path {
                "appears twice".to_owned()
            } else {
                format!("collides with `{first}` under Unicode normalization or case folding")
            };
            return reject("duplicate-path", &path, twin);
        }
        if self.ancestors.contains(&key) && kind == Kind::File {
            return reject(
                "path-conflict",
                &path,
                "a file where a directory holds entries",
            );
        }
        let mut prefix = String::new();
        for (i, c) in key.split('/').enumerate() {
            if i > 0 {
                prefix.push('/');
            }
            prefix.push_str(c);
            if prefix.len() == key.len() {
                break;
            }
            if self.files.contains(&prefix) {
                return reject("path-conflict", &path, "inside a path that is a file");
            }
            self.ancestors.insert(prefix.clone());
        }
        self.seen.insert(key.clone(), path.clone());
        if kind == Kind::File {
            self.files.insert(key);
            if size > self.limits.max_entry {
                return reject(
                    "size-cap",
                    &path,
                    format!(
                        "{size} bytes, more than the {}-byte cap per entry; raise `--max-entry` if this archive is trusted",
                        self.limits.max_entry
                    ),
                );
            }
            self.total = self.total.saturating_add(size);
            if self.total > self.limits.max_total {
                return reject(
                    "size-cap",
                    &path,
                    format!(
                        "the files add up to more than the {}-byte cap; raise `--max-total` if this archive is trusted",
                        self.limits.max_total
                    ),
                );
            }
        }
        Ok(path)
    }
}

/// Why `path` is unsafe to extract anywhere, if it is.
pub fn unsafe_path(path: &str) -> Option<&'static str> {
    if path.is_empty() {
        return Some("an empty name");
    }
    if path.starts_with('/') {
        return Some("an absolute path");
    }
    if path.contains('\\') || path.contains('\0') {
        return Some("a name with a backslash or NUL");
    }
    for c in path.split('/') {
        match c {
            "" => return Some("an empty path component"),
            "." => {
                return Some(
                    "a `.` component (a tar of a release is made from the bag's parent: `tar -C PARENT -cf ARCHIVE NAME-VERSION`, not with `./` or from inside the bag)",
                );
            }
            ".." => return Some("a `..` component"),
            _ => {}
        }
    }
    None
}

/// A parsed header: name (ustar prefix joined), type, size, mode.
struct Header {
    name: String,
    typeflag: u8,
    size: u64,
    mode: u32,
}

impl Header {
    fn parse(b: &[u8; BLOCK], at: u64) -> Result<Header, Reject> {
        let raw_name = cstr(&b[0..100]);
        let shown = String::from_utf8_lossy(raw_name).into_owned();
        let stored = match octal(&b[148..156]) {
            Some(v) => v,
            None => {
                return reject(
                    "bad-checksum",
                    &shown,
                    format!("the header at byte {at} has an unreadable checksum"),
                );
            }
        };
        let sum: u64 = b
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                if (148..156).contains(&i) {
                    32
                } else {
                    x as u64
                }
            })
            .sum();
        if sum != stored {
            if at == 0 {
                return reject(
                    "bad-checksum",
                    "",
                    "not a tar archive (nor a gzipped one): its first header's checksum does not match",
                );
            }
            return reject(
                "bad-checksum",
                &shown,
                format!("the header at byte {at} has a bad checksum"),
            );
        }
        let magic = &b[257..263];
        let version = &b[263..265];
        let posix = magic == b"ustar\0" && version == b"00";
        let gnu = magic == b"ustar " && version == b" \0";
        if !posix && !gnu {
            return reject(
                "bad-header",
                &shown,
                format!("the header at byte {at} is neither ustar nor GNU"),
            );
        }
        let prefix = if posix { cstr(&b[345..500]) } else { &[] };
        let mut name = Vec::with_capacity(prefix.len() + 1 + raw_name.len());
        if !prefix.is_empty() {
            name.extend_from_slice(prefix);
            name.push(b'/');
        }
        name.extend_from_slice(raw_name);
        let Ok(name) = String::from_utf8(name) else {
            return reject("unsafe-path", &shown, "a name that is not UTF-8");
        };
        let Some(size) = number(&b[124..136]) else {
            return reject("bad-header", &name, "an unreadable size field");
        };
        let Some(mode) = octal(&b[100..108]) else {
            return reject("bad-header", &name, "an unreadable mode field");
        };
        Ok(Header {
            name,
            typeflag: b[156],
            size,
            mode: (mode & 0o7777) as u32,
        })
    }
}

/// The bytes of a NUL-terminated field.
fn cstr(field: &[u8]) -> &[u8] {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    &field[..end]
}

/// An octal field: optional leading spaces, digits, then NULs or spaces.
fn octal(field: &[u8]) -> Option<u64> {
    let s = field.iter().skip_while(|&&b| b == b' ');
    let mut v: u64 = 0;
    let mut ended = false;
    for &b in s {
        match b {
            b'0'..=b'7' if !ended => v = v.checked_mul(8)?.checked_add((b - b'0') as u64)?,
            b' ' | 0 => ended = true,
            _ => return None,
        }
    }
    Some(v)
}

/// A numeric field: octal, or GNU base-256 (high bit set, non-negative).
fn number(field: &[u8]) -> Option<u64> {
    if field.first().is_some_and(|b| b & 0x80 != 0) {
        if field[0] & 0x40 != 0 {
            return None;
        }
        let mut v: u64 = (field[0] & 0x3f) as u64;
        for &b in &field[1..] {
            v = v.checked_mul(256)?.checked_add(b as u64)?;
        }
        return Some(v);
    }
    octal(field)
}

/// What a PAX extended header says.
#[derive(Default)]
struct Pax {
    path: Option<String>,
    size: Option<u64>,
}

/// Keys a PAX header may carry that do not change how the entry is read.
const PAX_INFORMATIONAL: [&str; 10] = [
    "mtime",
    "atime",
    "ctime",
    "uid",
    "gid",
    "uname",
    "gname",
    "comment",
    "charset",
    "hdrcharset",
];

fn parse_pax(data: &[u8], entry: &str) -> Result<Pax, Reject> {
    let mut pax = Pax::default();
    let mut rest = data;
    while !rest.is_empty() {
        let Some(sp) = rest.iter().position(|&b| b == b' ') else {
            return reject("bad-header", entry, "a PAX record without a length");
        };
        let len: usize = match std::str::from_utf8(&rest[..sp])
            .ok()
            .and_then(|s| s.parse().ok())
        {
            Some(n) if n > sp + 1 && n <= rest.len() => n,
            _ => return reject("bad-header", entry, "a PAX record with a bad length"),
        };
        let record = &rest[sp + 1..len];
        rest = &rest[len..];
        let Some(record) = record.strip_suffix(b"\n") else {
            return reject("bad-header", entry, "a PAX record not ending in a newline");
        };
        let Some(eq) = record.iter().position(|&b| b == b'=') else {
            return reject("bad-header", entry, "a PAX record without `=`");
        };
        let (key, value) = (&record[..eq], &record[eq + 1..]);
        let Ok(key) = std::str::from_utf8(key) else {
            return reject("bad-header", entry, "a PAX key that is not UTF-8");
        };
        match key {
            "path" => match std::str::from_utf8(value) {
                Ok(v) if !v.contains('\0') => pax.path = Some(v.to_owned()),
                _ => return reject("unsafe-path", entry, "a PAX path that is not UTF-8 text"),
            },
            "size" => match std::str::from_utf8(value).ok().and_then(|s| s.parse().ok()) {
                Some(n) => pax.size = Some(n),
                None => return reject("bad-header", entry, "a PAX size that is not a number"),
            },
            k if k.starts_with("GNU.sparse.") => {
                return reject("sparse-entry", entry, "a PAX sparse entry");
            }
            "linkpath" => return reject("unsupported-entry", entry, "a PAX link path"),
            k if PAX_INFORMATIONAL.contains(&k) || k.starts_with("SCHILY.") => {}
            k => {
                return reject(
                    "bad-header",
                    entry,
                    format!("an unsupported PAX key `{}`", k.escape_debug()),
                );
            }
        }
    }
    Ok(pax)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_octal_and_base_256() {
        assert_eq!(octal(b"0000644\0"), Some(0o644));
        assert_eq!(octal(b"  17 \0\0\0"), Some(0o17));
        assert_eq!(octal(b"0008\0"), None);
        assert_eq!(octal(b"\0\0\0"), Some(0));
        let mut f = [0u8; 12];
        f[0] = 0x80;
        f[11] = 5;
        assert_eq!(number(&f), Some(5));
        f[0] = 0xff;
        assert_eq!(number(&f), None);
    }

    #[test]
    fn unsafe_paths() {
        assert!(unsafe_path("a/../b").is_some());
        assert!(unsafe_path("/a").is_some());
        assert!(unsafe_path("a//b").is_some());
        assert!(unsafe_path("./a").is_some());
        assert_eq!(unsafe_path("a/b.c"), None);
    }

    #[test]
    fn pax_records() {
        let p = parse_pax(b"12 path=a/b\n11 size=42\n", "e").unwrap_or_default();
        assert_eq!(p.path.as_deref(), Some("a/b"));
        assert_eq!(p.size, Some(42));
        assert_eq!(
            parse_pax(b"20 GNU.sparse.map=1\n", "e")
                .map(|_| ())
                .unwrap_err()
                .code,
            "sparse-entry"
        );
        assert_eq!(
            parse_pax(b"99 path=a\n", "e").map(|_| ()).unwrap_err().code,
            "bad-header"
        );
    }
}
