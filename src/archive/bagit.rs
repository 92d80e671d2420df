//! BagIt 1.0 (RFC 8493) as dossier writes and reads it: the tag files, the manifests and
//! Payload-Oxum, and the payload-name rules.
//!
//! A bag is `bagit.txt` (exactly [`BAGIT_TXT`]), `bag-info.txt` (`Label: value` lines),
//! `manifest-sha256.txt` and `manifest-sha512.txt` (one `HEX  data/PATH` line per payload file,
//! sorted by path bytes), `tagmanifest-sha256.txt` (the same for the other tag files), and the
//! payload under `data/`. Paths in manifests are percent-encoded only for `%`, CR and LF
//! (RFC 8493 §2.1.3); dossier refuses such names at pack time, so it never needs to encode.

use std::collections::{BTreeMap, HashMap};

use unicode_normalization::UnicodeNormalization;

/// The exact bytes of `bagit.txt`.
pub const BAGIT_TXT: &str = "BagIt-Version: 1.0\nTag-File-Character-Encoding: UTF-8\n";
pub const BAG_INFO: &str = "bag-info.txt";
/// The `bag-info.txt` field stating how many failed or killed executions the records disclose.
pub const DISCLOSED: &str = "Dossier-Disclosed-Executions";
/// The bag-info field naming the `dossier pack --allow-…` flags a release was packed with:
/// what its author let through (stale stages, findings, placeholders), for the reviewer to see.
pub const ALLOWED: &str = "Dossier-Packed-Allowing";
pub const BAGIT: &str = "bagit.txt";
pub const MANIFEST_SHA256: &str = "manifest-sha256.txt";
pub const MANIFEST_SHA512: &str = "manifest-sha512.txt";
pub const TAGMANIFEST_SHA256: &str = "tagmanifest-sha256.txt";
pub const FETCH: &str = "fetch.txt";

/// The two digests of one file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sums {
    pub sha256: String,
    pub sha512: String,
    pub size: u64,
}

/// A manifest: `HEX  PATH` lines sorted by path bytes.
pub fn manifest<'a>(entries: impl IntoIterator<Item = (&'a str, &'a str)>) -> String {
    let mut lines: Vec<(&str, &str)> = entries.into_iter().collect();
    lines.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    let mut text = String::new();
    for (path, hex) in lines {
        text.push_str(hex);
        text.push_str("  ");
        text.push_str(path);
        text.push('\n');
    }
    text
}

/// `Payload-Oxum`: `OCTETS.COUNT`.
pub fn payload_oxum(octets: u64, count: u64) -> String {
    format!("{octets}.{count}")
}

/// `bag-info.txt` from its fields, in the order given.
pub fn bag_info(fields: &[(&str, String)]) -> String {
    let mut text = String::new();
    for (label, value) in fields {
        // A value never spans lines: line breaks in a project name become spaces.
        let value = value.replace(['\r', '\n'], " ");
        text.push_str(&format!("{label}: {value}\n"));
    }
    text
}

/// One problem in a manifest or tag file, with the 1-based line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LineError {
    pub line: usize,
    pub message: String,
}

/// Parses a manifest: path → hex digest. `hex_len` is the digest length in hex digits.
pub fn parse_manifest(
    text: &str,
    hex_len: usize,
) -> Result<BTreeMap<String, String>, Vec<LineError>> {
    let mut out = BTreeMap::new();
    let mut errors = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.strip_suffix('\r').unwrap_or(line);
        if line.is_empty() {
            continue;
        }
        let Some((hex, path)) = line.split_once([' ', '\t']) else {
            errors.push(LineError {
                line: i + 1,
                message: "not `CHECKSUM  PATH`".to_owned(),
            });
            continue;
        };
        let path = decode_path(path.trim_start_matches([' ', '\t']));
        let hex = hex.to_ascii_lowercase();
        if hex.len() != hex_len || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
            errors.push(LineError {
                line: i + 1,
                message: format!("`{hex}` is not a {hex_len}-digit hex checksum"),
            });
            continue;
        }
        if out.insert(path.clone(), hex).is_some() {
            errors.push(LineError {
                line: i + 1,
                message: format!("`{path}` is listed twice"),
            });
        }
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(errors)
    }
}

/// Decodes the three escapes RFC 8493 defines for manifest paths.
fn decode_path(path: &str) -> String {
    path.replace("%0A", "\n")
        .replace("%0a", "\n")
        .replace("%0D", "\r")
        .replace("%0d", "\r")
        .replace("%25", "%")
}

/// Parses `bag-info.txt` into `(label, value)` pairs; continuation lines (starting with
/// whitespace) join the previous value.
pub fn parse_bag_info(text: &str) -> Result<Vec<(String, String)>, Vec<LineError>> {
    let mut out: Vec<(String, String)> = Vec::new();
    let mut errors = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.strip_suffix('\r').unwrap_or(line);
        if line.starts_with([' ', '\t']) {
            match out.last_mut() {
                Some((_, v)) => {
                    v.push(' ');
                    v.push_str(line.trim());
                }
                None => errors.push(LineError {
                    line: i + 1,
                    message: "a continuation line before any label".to_owned(),
                }),
            }
            continue;
        }
        if line.is_empty() {
            continue;
        }
        match line.split_once(':') {
            Some((label, value)) => out.push((label.trim().to_owned(), value.trim().to_owned())),
            None => errors.push(LineError {
                line: i + 1,
                message: "not `Label: value`".to_owned(),
            }),
        }
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(errors)
    }
}

/// Why a payload name is refused (RFC 8493 path rules, and what dossier adds for portable
/// extraction); `None` when it is fine.
pub fn name_problem(path: &str) -> Option<&'static str> {
    if path.contains('%') {
        return Some("contains `%`");
    }
    if path.contains('\r') || path.contains('\n') {
        return Some("contains a line break");
    }
    if path.contains('\\') {
        return Some("contains a backslash");
    }
    if path.contains('\0') {
        return Some("contains a NUL byte");
    }
    if path
        .split('/')
        .any(|c| c.starts_with(' ') || c.ends_with(' '))
    {
        return Some("has a name starting or ending with a space");
    }
    None
}

/// The key two names collide under: NFC, then lower case (a portable stand-in for case
/// folding on case-insensitive file systems).
pub fn collision_key(path: &str) -> String {
    path.nfc().collect::<String>().to_lowercase()
}

/// Pairs of distinct names that collide under [`collision_key`].
pub fn collisions<'a>(paths: impl IntoIterator<Item = &'a str>) -> Vec<(&'a str, &'a str)> {
    let mut seen: HashMap<String, &str> = HashMap::new();
    let mut out = Vec::new();
    for p in paths {
        match seen.get(&collision_key(p)) {
            Some(&first) if first != p => out.push((first, p)),
            Some(_) => {}
            None => {
                seen.insert(collision_key(p), p);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manifests_are_sorted_by_path_bytes_and_parse_back() {
        let text = manifest([("data/b", "bb"), ("data/B", "aa"), ("data/a", "cc")]);
        assert_eq!(text, "aa  data/B\ncc  data/a\nbb  data/b\n");
        let m = parse_manifest("AB  data/x y\n", 2).unwrap();
        assert_eq!(m.get("data/x y").map(String::as_str), Some("ab"));
        let err = parse_manifest("ab  data/x\nzz  data/y\nab data/x\n", 2).unwrap_err();
        assert_eq!(err.len(), 2);
        assert_eq!(err[0].line, 2);
    }

    #[test]
    fn names_refused_and_collisions_found() {
        assert!(name_problem("data/a%b").is_some());
        assert!(name_problem("data/ a").is_some());
        assert!(name_problem("data/a /b").is_some());
        assert!(name_problem("a\\b").is_some());
        assert_eq!(name_problem("data/a b.txt"), None);
        // "é" precomposed and decomposed; and two cases.
        let c = collisions(["caf\u{e9}", "cafe\u{301}", "Read.me", "read.ME", "x"]);
        assert_eq!(
            c,
            vec![("caf\u{e9}", "cafe\u{301}"), ("Read.me", "read.ME")]
        );
    }

    #[test]
    fn bag_info_round_trips() {
        let text = bag_info(&[("Payload-Oxum", payload_oxum(10, 2))]);
        assert_eq!(text, "Payload-Oxum: 10.2\n");
        let parsed = parse_bag_info("A: 1\n  more\nB:2\n").unwrap();
        assert_eq!(
            parsed,
            vec![
                ("A".to_owned(), "1 more".to_owned()),
                ("B".to_owned(), "2".to_owned())
            ]
        );
    }
}
