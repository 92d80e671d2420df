//! Fuzz target: `dossier::archive::verify::verify` never panics on a *valid* bag whose payload
//! is anything at all, so mutations land in verify's semantic layer (ledger, records, lock,
//! sidecars, manifests, checklist, seals, tables) instead of the tar reader.
//!
//! The input is a bag description, not a tar: a list of entries, each
//!
//! ```text
//! u16 LE  path length      (clamped to the bytes left)
//!         path             (UTF-8, relative to `data/`)
//! u32 LE  content length   (clamped to the bytes left)
//!         content
//! ```
//!
//! until fewer than 2 bytes are left (those are ignored). An entry is skipped when its path is
//! not UTF-8 or not a clean relative path (empty, a leading `/`, an empty, `.` or `..`
//! component, or a name `dossier pack` refuses: `%`, a backslash, NUL, a line break, a
//! component starting or ending with a space), when it collides with an earlier entry's path
//! (also under NFC and case folding), when one of the two would have to be a directory of the
//! other, or when taking it would pass the target's caps (1 MiB per file, 3 MiB of payload,
//! 4,000 tar headers): the tar reader's rules are not this target's business. The entry named
//! `@bag-info` is not payload: its text (up to 64 KiB in all) is appended to `bag-info.txt`;
//! the seeds carry the release's own extra fields (`Dossier-Disclosed-Executions`,
//! `Dossier-Packed-Allowing`) there.
//!
//! The builder then makes the release the way `dossier pack` does: top directory `fuzz-1/`,
//! `bagit.txt`, `bag-info.txt` (`External-Identifier`, `Dossier-Ledger-Head` from
//! `dossier.ledger` when there is one, the `@bag-info` text, a correct `Payload-Oxum`),
//! `manifest-sha256.txt`, `manifest-sha512.txt` and `tagmanifest-sha256.txt`, all recomputed,
//! in a ustar tar in memory, and verifies it with `--recompute` and small caps.
#![no_main]

use std::collections::{BTreeMap, BTreeSet};

use dossier::archive::bagit::{self, collision_key};
use dossier::archive::tar_read::{Limits, unsafe_path};
use dossier::archive::verify::{Options, Report, verify};
use hex::encode as hex;
use libfuzzer_sys::fuzz_target;
use sha2::{Digest as _, Sha256, Sha512};

const TOP: &str = "fuzz-1";
/// The entry whose text goes into `bag-info.txt` instead of the payload.
const BAG_INFO_EXTRA: &str = "@bag-info";
/// The target's caps, below the verifier's (1 MiB per entry, 4 MiB in all, 10,000 entries), so
/// that a description never builds a bag the tar reader refuses for its size.
const MAX_FILE: usize = 1 << 20;
const MAX_PAYLOAD: usize = 3 << 20;
const MAX_HEADERS: usize = 4_000;
const MAX_BAG_INFO_EXTRA: usize = 64 << 10;

/// The payload (path relative to `data/` → bytes) and the extra `bag-info.txt` text.
#[derive(Default)]
struct Description<'a> {
    payload: BTreeMap<String, &'a [u8]>,
    bag_info_extra: String,
}

fn take<'a>(data: &mut &'a [u8], n: usize) -> &'a [u8] {
    let n = n.min(data.len());
    let (head, rest) = data.split_at(n);
    *data = rest;
    head
}

fn parse(mut data: &[u8]) -> Description<'_> {
    let mut d = Description::default();
    // Collision keys of the files and of the directories they need.
    let mut files: BTreeSet<String> = BTreeSet::new();
    let mut dirs: BTreeSet<String> = BTreeSet::new();
    // The top directory, `data/`, four tag files and three manifests.
    let mut headers = 9usize;
    let mut payload_bytes = 0usize;
    // The largest manifest (sha512) is held in one entry too.
    let mut manifest_bytes = 0usize;
    while data.len() >= 2 {
        let plen = u16::from_le_bytes([data[0], data[1]]) as usize;
        data = &data[2..];
        let path = take(&mut data, plen);
        let clen = if data.len() >= 4 {
            let n = u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize;
            data = &data[4..];
            n
        } else {
            data = &[];
            0
        };
        let content = take(&mut data, clen);
        let Ok(path) = std::str::from_utf8(path) else {
            continue;
        };
        if path == BAG_INFO_EXTRA {
            let text = String::from_utf8_lossy(content).replace('\r', "");
            if d.bag_info_extra.len() + text.len() < MAX_BAG_INFO_EXTRA {
                d.bag_info_extra.push_str(&text);
                if !d.bag_info_extra.is_empty() && !d.bag_info_extra.ends_with('\n') {
                    d.bag_info_extra.push('\n');
                }
            }
            continue;
        }
        if unsafe_path(path).is_some() || bagit::name_problem(path).is_some() {
            continue;
        }
        let key = collision_key(path);
        let parents: Vec<&str> = key.match_indices('/').map(|(i, _)| &key[..i]).collect();
        if files.contains(&key) || dirs.contains(&key) || parents.iter().any(|p| files.contains(*p))
        {
            continue;
        }
        let new_dirs = parents.iter().filter(|p| !dirs.contains(**p)).count();
        // A name over 100 bytes takes a GNU long-name header too.
        let cost = |name_len: usize| {
            if name_len + TOP.len() + 6 >= 100 {
                2
            } else {
                1
            }
        };
        let more_headers = cost(path.len()) + new_dirs * cost(path.len());
        let line = 128 + 2 + "data/".len() + path.len() + 1;
        if content.len() > MAX_FILE
            || payload_bytes + content.len() > MAX_PAYLOAD
            || headers + more_headers > MAX_HEADERS
            || manifest_bytes + line > MAX_FILE
        {
            continue;
        }
        headers += more_headers;
        payload_bytes += content.len();
        manifest_bytes += line;
        dirs.extend(parents.iter().map(|p| (*p).to_owned()));
        files.insert(key);
        d.payload.insert(path.to_owned(), content);
    }
    d
}

/// A manifest: `HEX  PATH` lines sorted by path bytes.
fn manifest<'a>(lines: impl Iterator<Item = (&'a str, String)>) -> String {
    let lines: Vec<(&str, String)> = lines.collect();
    bagit::manifest(lines.iter().map(|(p, h)| (*p, h.as_str())))
}

/// The release: a ustar tar (GNU long names where needed) of the bag the description
/// describes, laid out as `dossier pack` lays it out. `None` if the tar crate refuses a name.
fn build(d: &Description<'_>) -> Option<Vec<u8>> {
    let payload: BTreeMap<String, &[u8]> = d
        .payload
        .iter()
        .map(|(p, b)| (format!("data/{p}"), *b))
        .collect();
    let octets: usize = payload.values().map(|b| b.len()).sum();
    let mut info = format!("External-Identifier: {TOP}\n");
    if let Some(ledger) = d.payload.get(dossier::ledger::chain::LEDGER_FILE)
        && let Ok(text) = std::str::from_utf8(ledger)
    {
        let head = dossier::ledger::chain::Ledger::parse(text).head();
        info.push_str(&format!("Dossier-Ledger-Head: {head}\n"));
    }
    info.push_str(&d.bag_info_extra);
    info.push_str(&format!(
        "Payload-Oxum: {}\n",
        bagit::payload_oxum(octets as u64, payload.len() as u64)
    ));
    let bagit_txt = bagit::BAGIT_TXT;
    let m256 = manifest(
        payload
            .iter()
            .map(|(p, b)| (p.as_str(), hex(&Sha256::digest(b)))),
    );
    let m512 = manifest(
        payload
            .iter()
            .map(|(p, b)| (p.as_str(), hex(&Sha512::digest(b)))),
    );
    let tags = [
        (bagit::BAG_INFO, info.as_bytes()),
        (bagit::BAGIT, bagit_txt.as_bytes()),
        (bagit::MANIFEST_SHA256, m256.as_bytes()),
        (bagit::MANIFEST_SHA512, m512.as_bytes()),
    ];
    let tagm = manifest(tags.iter().map(|(n, b)| (*n, hex(&Sha256::digest(b)))));

    // Directories and files in byte order of the full path (a directory before what it
    // holds), as pack writes them.
    let mut entries: BTreeMap<String, Option<&[u8]>> = BTreeMap::new();
    entries.insert("data".to_owned(), None);
    for (p, bytes) in &payload {
        for (i, _) in p.match_indices('/') {
            entries.insert(p[..i].to_owned(), None);
        }
        entries.insert(p.clone(), Some(bytes));
    }
    let mut b = tar::Builder::new(Vec::new());
    b.mode(tar::HeaderMode::Deterministic);
    fn append(b: &mut tar::Builder<Vec<u8>>, path: &str, data: Option<&[u8]>) -> Option<()> {
        let mut h = tar::Header::new_ustar();
        h.set_size(data.map_or(0, |d| d.len() as u64));
        h.set_mode(if data.is_some() { 0o644 } else { 0o755 });
        h.set_mtime(0);
        h.set_uid(0);
        h.set_gid(0);
        match data {
            Some(bytes) => {
                h.set_entry_type(tar::EntryType::Regular);
                b.append_data(&mut h, format!("{TOP}/{path}"), bytes).ok()
            }
            None => {
                h.set_entry_type(tar::EntryType::Directory);
                let name = if path.is_empty() {
                    format!("{TOP}/")
                } else {
                    format!("{TOP}/{path}/")
                };
                b.append_data(&mut h, name, std::io::empty()).ok()
            }
        }
    }
    append(&mut b, "", None)?;
    append(&mut b, bagit::BAG_INFO, Some(info.as_bytes()))?;
    append(&mut b, bagit::BAGIT, Some(bagit_txt.as_bytes()))?;
    for (p, bytes) in &entries {
        append(&mut b, p, *bytes)?;
    }
    append(&mut b, bagit::MANIFEST_SHA256, Some(m256.as_bytes()))?;
    append(&mut b, bagit::MANIFEST_SHA512, Some(m512.as_bytes()))?;
    append(&mut b, bagit::TAGMANIFEST_SHA256, Some(tagm.as_bytes()))?;
    b.into_inner().ok()
}

fn run(data: &[u8]) -> Option<Report> {
    let tar = build(&parse(data))?;
    let opts = Options {
        limits: Limits {
            max_entry: 1 << 20,
            max_total: 4 << 20,
            max_entries: 10_000,
            max_ratio: 200,
        },
        recompute: true,
        ..Options::default()
    };
    Some(verify(&tar[..], &opts))
}

fuzz_target!(|data: &[u8]| {
    // Findings are fine; only a panic (or a hang, or running out of memory) is a finding.
    let report = run(data);
    // DOSSIER_FUZZ_SHOW=1: print what verify found (to check that the seeds make valid bags).
    if std::env::var_os("DOSSIER_FUZZ_SHOW").is_some() {
        let Some(report) = report else {
            eprintln!("semantic: the tar crate refused a name; nothing verified");
            return;
        };
        eprintln!(
            "semantic: {} files, {} findings, semantics checked: {}",
            report.files,
            report.findings.len(),
            report.checked_semantics
        );
        for f in &report.findings {
            eprintln!("  {} {}: {}", f.code, f.subject, f.message);
        }
        for w in &report.warnings {
            eprintln!("  warning: {w}");
        }
    }
});
