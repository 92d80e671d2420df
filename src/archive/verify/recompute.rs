//! Stage 4, `--recompute`: every audit recomputed in dependency order from the archived
//! artifacts and compared with its archived result, every table re-rendered from the
//! recomputed results; all in memory, over an [`crate::base::tree::Overlay`] of the archive.

use std::collections::BTreeMap;

use super::semantics::rerender;
use super::{Archived, Finding};
use crate::ledger::chain::Ledger;
use crate::project::campaign::{Campaign, StageKind};

/// Stage 4, `--recompute`: every audit is recomputed from the archived artifacts and must
/// equal its archived result field for field (numbers within 1e-12 relative: another
/// platform's libm may differ in the last bit; `recompute-mismatch`);
/// every table is re-rendered from the recomputed results and must equal the archived `.tex`
/// and sidecar byte for byte (`table-mismatch`). Everything is computed in memory: a
/// recomputed result stands in for the archived one for what reads it next.
pub fn recompute(
    campaign: &Campaign,
    a: &Archived,
    ledger: &Ledger,
    statuses: &crate::ledger::rules::Statuses,
    markers: &BTreeMap<crate::project::manifest::Status, String>,
) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut tree = crate::base::tree::Overlay::new(a);
    for &i in &campaign.order {
        let stage = &campaign.stages[i];
        match stage.kind() {
            StageKind::Run => {}
            StageKind::Audit => {
                let job = crate::audit::job::Job::new(campaign, stage, statuses.stages[i]);
                let subject = format!("data/{}", job.result);
                let archived: Option<serde_json::Value> = a
                    .payload(&job.result)
                    .and_then(|f| f.bytes.as_ref())
                    .and_then(|b| serde_json::from_slice(b).ok());
                match job.compute(&tree) {
                    Err(why) => out.push(Finding::new(
                        "recompute-failed",
                        &subject,
                        format!("audit `{}` could not be recomputed: {why}", stage.id),
                    )),
                    Ok(value) => {
                        match &archived {
                            None => out.push(Finding::new(
                                "missing-file",
                                &subject,
                                format!("the result of audit `{}` is not archived", stage.id),
                            )),
                            Some(old) => {
                                if let Some(at) = result_difference(old, &value) {
                                    out.push(Finding::new(
                                        "recompute-mismatch",
                                        &subject,
                                        format!(
                                            "audit `{}` recomputed from the archived artifacts differs at {at}",
                                            stage.id
                                        ),
                                    ));
                                }
                            }
                        }
                        let text = crate::audit::job::result_text(&value).unwrap_or_default();
                        tree.written.insert(job.result.clone(), text.into_bytes());
                    }
                }
            }
            StageKind::Table | StageKind::Figure => out.extend(rerender(
                &tree,
                campaign,
                stage,
                statuses,
                ledger,
                markers,
                a,
                "recomputed results",
            )),
        }
    }
    out
}

/// Where an archived result and its recomputation differ, with both values: the result's own
/// fields first, then what it names of its inputs (`inputs`: the hashes of what it read, so a
/// changed input is named after the numbers it moved).
fn result_difference(archived: &serde_json::Value, now: &serde_json::Value) -> Option<String> {
    let strip = |v: &serde_json::Value| {
        let mut v = v.clone();
        if let Some(m) = v.as_object_mut() {
            m.remove("inputs");
        }
        v
    };
    let (at, pointer) = first_difference(&strip(archived), &strip(now), "", "")
        .or_else(|| first_difference(archived, now, "", ""))?;
    let show = |v: &serde_json::Value| {
        let text = v
            .pointer(&pointer)
            .map_or_else(|| "(absent)".to_owned(), |x| x.to_string());
        if text.chars().count() > 80 {
            format!("{}…", text.chars().take(80).collect::<String>())
        } else {
            text
        }
    };
    Some(format!(
        "`{at}`: archived {}, recomputed {}",
        show(archived),
        show(now)
    ))
}

/// The first path at which two results differ (numbers within 1e-12 relative), if any: as
/// shown (`a.b[2]`) and as a JSON pointer (`/a/b/2`, which keys with dots or slashes need).
fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    at: &str,
    ptr: &str,
) -> Option<(String, String)> {
    use serde_json::Value as V;
    let here = || {
        let shown = if at.is_empty() { "(the result)" } else { at };
        (shown.to_owned(), ptr.to_owned())
    };
    match (a, b) {
        (V::Number(x), V::Number(y)) => {
            let (x, y) = (x.as_f64()?, y.as_f64()?);
            let scale = x.abs().max(y.abs()).max(f64::MIN_POSITIVE);
            ((x - y).abs() / scale > 1e-12).then(here)
        }
        (V::Object(x), V::Object(y)) => {
            for k in x.keys().chain(y.keys()) {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                let pointer = format!("{ptr}/{}", k.replace('~', "~0").replace('/', "~1"));
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => {
                        if let Some(d) = first_difference(p, q, &path, &pointer) {
                            return Some(d);
                        }
                    }
                    _ => return Some((path, pointer)),
                }
            }
            None
        }
        (V::Array(x), V::Array(y)) => {
            if x.len() != y.len() {
                return Some(here());
            }
            x.iter().zip(y).enumerate().find_map(|(i, (p, q))| {
                first_difference(p, q, &format!("{}[{i}]", here().0), &format!("{ptr}/{i}"))
            })
        }
        _ => (a != b).then(here),
    }
}
