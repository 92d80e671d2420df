//! `typed-number`: a number typed by hand in the release's LaTeX that equals an archived audit
//! result ([`crate::render::typed`]). Checked: every archived `.tex` that has no `.tex.json`
//! sidecar beside it (a table dossier rendered is re-rendered instead), and the literal text of
//! every archived template (the project's `.tex.j2` files and the built-ins under
//! `.dossier/templates/`).

use super::{Archived, Checked, Finding};
use crate::ledger::rules::Statuses;
use crate::project::campaign::Campaign;
use crate::render::typed::{self, Values};

/// The findings of every archived text against the archived results; counts the texts in
/// `checked`.
pub(super) fn typed_checks(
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
    for (path, f) in &a.files {
        let template = path.ends_with(".tex.j2");
        let paper = path.ends_with(".tex") && !a.files.contains_key(&format!("{path}.json"));
        let (true, Some(bytes)) = (path.starts_with("data/") && (template || paper), &f.bytes)
        else {
            continue;
        };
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
