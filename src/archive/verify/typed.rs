//! `typed-number`: a number typed by hand in the release's LaTeX that equals an archived audit
//! result ([`crate::render::typed`]). Checked: every archived `.tex` that has no `.tex.json`
//! sidecar beside it (a table dossier rendered is re-rendered instead; a sidecar no declared
//! table renders is `undeclared-table`, and a `.tex.json` that is no sidecar exempts nothing),
//! and the literal text of every archived template (the project's `.tex.j2` files and the
//! built-ins under `.dossier/templates/`). A text larger than [`MAX_TEXT`] (no paper is) is
//! not read.

use super::{Archived, Checked, Finding};
use crate::ledger::rules::Statuses;
use crate::project::campaign::Campaign;
use crate::render::typed::{self, Values};

/// The largest text searched, in bytes.
pub const MAX_TEXT: usize = 16 << 20;

/// The findings of every archived text against the archived results; counts the texts in
/// `checked`.
pub(super) fn checks(
    c: &Campaign,
    a: &Archived,
    statuses: &Statuses,
    checked: &mut Checked,
) -> Vec<Finding> {
    let results = typed::audit_results(c, statuses, |rel| {
        crate::base::tree::Tree::read(a, rel).ok()
    });
    let values = Values::new(&results);
    let mut out = Vec::new();
    // Files a paper `\input`s that are not named `.tex` (`\input{body.txt}`): searched too.
    let mut inputs = std::collections::BTreeSet::new();
    for (path, f) in &a.files {
        let paper = path.starts_with("data/") && path.ends_with(".tex") && !rendered(a, path);
        let (true, Some(bytes)) = (paper, &f.bytes) else {
            continue;
        };
        let dir = path.rsplit_once('/').map_or("data", |(d, _)| d);
        for (_, name) in typed::inputs(&String::from_utf8_lossy(bytes)) {
            for candidate in [format!("{dir}/{name}"), format!("data/{name}")] {
                let p = crate::project::campaign::normalize(&candidate);
                if !p.ends_with(".tex") && !p.ends_with(".tex.j2") && a.files.contains_key(&p) {
                    inputs.insert(p);
                }
            }
        }
    }
    for (path, f) in &a.files {
        let template = path.ends_with(".tex.j2");
        let paper = (path.ends_with(".tex") && !rendered(a, path)) || inputs.contains(path);
        let (true, Some(bytes)) = (path.starts_with("data/") && (template || paper), &f.bytes)
        else {
            continue;
        };
        if bytes.len() > MAX_TEXT {
            continue;
        }
        checked.typed_texts += 1;
        if values.is_empty() {
            continue;
        }
        for t in typed::check(&String::from_utf8_lossy(bytes), template, &values) {
            out.push(Finding::new(
                "typed-number",
                format!("{path}:{}:{}", t.line, t.col),
                t.message(),
            ));
        }
    }
    out
}

/// Whether the archived `.tex` at `path` has a rendered table's sidecar beside it.
fn rendered(a: &Archived, path: &str) -> bool {
    a.files
        .get(&format!("{path}.json"))
        .and_then(|f| f.bytes.as_ref())
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(b).ok())
        .is_some_and(|v| v.get("cells").is_some() && v.get("template").is_some())
}
