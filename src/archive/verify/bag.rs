//! Stage 2: the BagIt checks — the required tag files, every manifest against the files it
//! lists and the files against the manifests, `bag-info.txt` and its Payload-Oxum.

use std::collections::BTreeSet;

use super::super::bagit;
use super::{Archived, Finding};

/// Stage 2: BagIt completeness and validity.
pub fn bag_checks(a: &Archived) -> Vec<Finding> {
    let mut out = Vec::new();
    let text = |name: &str, out: &mut Vec<Finding>| -> Option<String> {
        match a.files.get(name) {
            None => {
                out.push(Finding::new(
                    "missing-file",
                    name,
                    "a required tag file is missing",
                ));
                None
            }
            Some(f) => match f.bytes.as_deref().map(|b| std::str::from_utf8(b)) {
                Some(Ok(t)) => Some(t.to_owned()),
                Some(Err(_)) => {
                    out.push(Finding::new("bad-tag-file", name, "not UTF-8 text"));
                    None
                }
                None => {
                    out.push(Finding::new(
                        "not-held",
                        name,
                        "too large to hold in memory",
                    ));
                    None
                }
            },
        }
    };
    if let Some(t) = text(bagit::BAGIT, &mut out)
        && t != bagit::BAGIT_TXT
    {
        out.push(Finding::new(
            "bad-bagit",
            bagit::BAGIT,
            "is not exactly `BagIt-Version: 1.0` and `Tag-File-Character-Encoding: UTF-8`",
        ));
    }
    if a.files.contains_key(bagit::FETCH) {
        out.push(Finding::new(
            "fetch-file",
            bagit::FETCH,
            "a bag with `fetch.txt` is not complete: every file must be in the archive",
        ));
    }
    let payload: BTreeSet<&str> = a
        .files
        .keys()
        .filter(|p| p.starts_with("data/"))
        .map(String::as_str)
        .collect();
    // Payload manifests: the two dossier writes are required; any other must be valid too.
    let mut manifests: Vec<(String, usize, bool)> = Vec::new();
    for name in a.files.keys().filter(|p| !p.contains('/')) {
        if let Some(alg) = name
            .strip_prefix("manifest-")
            .and_then(|r| r.strip_suffix(".txt"))
        {
            manifests.push((name.clone(), hex_len(alg), false));
        } else if let Some(alg) = name
            .strip_prefix("tagmanifest-")
            .and_then(|r| r.strip_suffix(".txt"))
        {
            manifests.push((name.clone(), hex_len(alg), true));
        }
    }
    for required in [
        bagit::MANIFEST_SHA256,
        bagit::MANIFEST_SHA512,
        bagit::TAGMANIFEST_SHA256,
    ] {
        if !a.files.contains_key(required) {
            out.push(Finding::new(
                "missing-file",
                required,
                "a required manifest is missing",
            ));
        }
    }
    let mut tag_listed: BTreeSet<String> = BTreeSet::new();
    for (name, len, tag) in &manifests {
        let Some(t) = text(name, &mut out) else {
            continue;
        };
        if *len == 0 {
            out.push(Finding::new(
                "bad-manifest",
                name,
                "an algorithm dossier does not check (only sha256 and sha512)",
            ));
            continue;
        }
        let entries = match bagit::parse_manifest(&t, *len) {
            Ok(m) => m,
            Err(errors) => {
                for e in errors {
                    out.push(Finding::new(
                        "bad-manifest",
                        format!("{name}:{}", e.line),
                        e.message,
                    ));
                }
                continue;
            }
        };
        let sha512 = name.contains("sha512");
        for (path, want) in &entries {
            let in_payload = path.starts_with("data/");
            if *tag == in_payload || !path.split('/').all(|c| !c.is_empty() && c != "..") {
                out.push(Finding::new(
                    "bad-manifest",
                    name,
                    format!("lists `{path}`, which does not belong in it"),
                ));
                continue;
            }
            let Some(f) = a.files.get(path) else {
                out.push(Finding::new(
                    "missing-file",
                    path,
                    format!("listed in `{name}` but not in the archive"),
                ));
                continue;
            };
            let got = if sha512 {
                &f.sums.sha512
            } else {
                &f.sums.sha256
            };
            if got != want {
                let code = if *tag {
                    "tag-hash-mismatch"
                } else {
                    "hash-mismatch"
                };
                out.push(Finding::new(
                    code,
                    path,
                    format!("its checksum is not the one `{name}` lists"),
                ));
            }
            if *tag {
                tag_listed.insert(path.clone());
            }
        }
        if !tag {
            for p in &payload {
                if !entries.contains_key(*p) {
                    out.push(Finding::new(
                        "unlisted-file",
                        *p,
                        format!("a payload file `{name}` does not list"),
                    ));
                }
            }
        }
    }
    // Tag files besides the manifests must be listed in a tag manifest.
    for name in a.files.keys().filter(|p| !p.starts_with("data/")) {
        let is_manifest =
            manifests.iter().any(|(m, _, tag)| m == name && *tag) || name.starts_with("manifest-");
        if !is_manifest && !tag_listed.contains(name) {
            out.push(Finding::new(
                "unlisted-file",
                name,
                "a tag file no tag manifest lists",
            ));
        }
    }
    if let Some(t) = text(bagit::BAG_INFO, &mut out) {
        match bagit::parse_bag_info(&t) {
            Ok(fields) => {
                // A field dossier reads (or BagIt's own Payload-Oxum) stated twice could say
                // two things: one reader would take the first, another the last.
                let mut seen = BTreeSet::new();
                for (k, _) in &fields {
                    let single = k.eq_ignore_ascii_case("Payload-Oxum")
                        || k.eq_ignore_ascii_case("Bagging-Date")
                        || k.to_ascii_lowercase().starts_with("dossier-");
                    if single && !seen.insert(k.to_ascii_lowercase()) {
                        out.push(Finding::new(
                            "bad-bag-info",
                            bagit::BAG_INFO,
                            format!("`{k}` is stated more than once"),
                        ));
                    }
                }
                let oxum = fields
                    .iter()
                    .find(|(k, _)| k.eq_ignore_ascii_case("Payload-Oxum"))
                    .map(|(_, v)| v.clone());
                let octets: u64 = payload.iter().map(|p| a.files[*p].sums.size).sum();
                let want = bagit::payload_oxum(octets, payload.len() as u64);
                match oxum {
                    Some(v) if v == want => {}
                    Some(v) => out.push(Finding::new(
                        "payload-oxum",
                        bagit::BAG_INFO,
                        format!("Payload-Oxum is `{v}` but the payload is `{want}`"),
                    )),
                    None => out.push(Finding::new(
                        "payload-oxum",
                        bagit::BAG_INFO,
                        "no Payload-Oxum",
                    )),
                }
            }
            Err(errors) => {
                for e in errors {
                    out.push(Finding::new(
                        "bad-bag-info",
                        format!("{}:{}", bagit::BAG_INFO, e.line),
                        e.message,
                    ));
                }
            }
        }
    }
    out
}

/// The length in hex digits of a manifest algorithm's digest (0: one dossier does not check).
fn hex_len(alg: &str) -> usize {
    match alg {
        "sha256" => 64,
        "sha512" => 128,
        _ => 0,
    }
}
