//! The reviewer's report: one self-contained HTML page of what `verify` checked — the verdict,
//! the checklist, a timeline of the ledger and the executions with the rules that order them,
//! every stage's status and why, the predictions, every table and figure cell with where its
//! number came from, and the findings.
//!
//! [`build`] reads everything from what a verify pass held ([`Archived`]): the archive itself
//! for `dossier verify --report`, or the working project collected as `pack` would archive it
//! for `dossier report` ([`crate::archive::pack::preview`]), so both pages are one page. The
//! [`Page`] is plain data; `page.html` (minijinja, HTML auto-escaping on) turns it into bytes,
//! and the timeline's geometry is computed in [`timeline`]. Nothing on the page comes from
//! the clock or the network: the same archive gives the same bytes.

mod grid;
mod timeline;

use std::collections::BTreeMap;

use serde::Serialize;

use crate::archive::verify::{self, Archived, Finding};
use crate::base::tree::Tree as _;
use crate::ledger::chain::Ledger;
use crate::ledger::rules::{Disclosure, status_str};
use crate::project::campaign::{Campaign, StageKind};
use crate::store::lockfile::Lock;

pub use timeline::Timeline;

/// Where the page's contents came from.
#[derive(Debug, Clone)]
pub enum Origin {
    /// A release archive: its file name, the sha256 of its (uncompressed) tar — what `pack`
    /// printed and wrote beside it — when it could be read twice, and whether `--recompute` ran.
    Archive {
        name: String,
        identity: Option<String>,
        /// The sha256 of the archive file, when it was rejected before its tar could be hashed.
        file_sha256: Option<String>,
        recompute: bool,
    },
    /// A working project, before it is packed: what `pack` would refuse besides findings.
    Project { refusals: Vec<String> },
}

/// Everything the page shows, as plain data.
#[derive(Debug, Clone, Serialize)]
pub struct Page {
    pub verdict: Verdict,
    pub checklist: Option<Vec<ChecklistItem>>,
    pub timeline: Timeline,
    pub ledger: Vec<LedgerRow>,
    pub orders: Vec<timeline::Order>,
    pub stages: Vec<StageRow>,
    pub predictions: Vec<PredictionRow>,
    pub exhibits: Vec<Exhibit>,
    pub findings: Vec<Finding>,
    pub disclosed: Vec<Disclosure>,
    pub warnings: Vec<String>,
}

/// The top of the page.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// `archive` or `project`.
    pub origin: &'static str,
    /// The archive's file name, or the release's name for a project.
    pub source: String,
    pub identity: Option<String>,
    /// The file's sha256, for an archive rejected before its tar could be hashed.
    pub file_sha256: Option<String>,
    pub top: String,
    pub name: Option<String>,
    pub version: Option<String>,
    pub ledger_head: Option<String>,
    pub ok: bool,
    pub findings: usize,
    pub recompute: bool,
    pub semantics: bool,
    pub campaign_valid: bool,
    pub files: usize,
    pub bytes: u64,
    pub checked: verify::Checked,
    /// What `pack` would refuse (a project only).
    pub refusals: Vec<String>,
    /// The `--allow-…` flags the release was packed with (`Dossier-Packed-Allowing`).
    pub allowed: Option<String>,
    /// Who signed which head and which times are proven, as `verify` prints it.
    pub attestations: Vec<String>,
    /// How far what the reviewer trusts fixes the ledger, as `verify` prints it.
    pub fixed: Option<String>,
    /// The last entry it fixes.
    pub fixed_until: Option<u64>,
    /// `provably after their freeze: N of M`, when the campaign draws seeds from its freezes.
    pub after_freeze: Option<(usize, usize)>,
}

/// One checklist item.
#[derive(Debug, Clone, Serialize)]
pub struct ChecklistItem {
    pub id: String,
    pub text: String,
    pub ok: bool,
    pub evidence: Vec<crate::archive::checklist::Evidence>,
    /// What each `every:` entry expected and found missing.
    pub every: Vec<crate::archive::checklist::EveryEvidence>,
    /// With `min` or `max`: the count they bound, and the bounds.
    pub count: Option<usize>,
    pub min: Option<u64>,
    pub max: Option<u64>,
    /// Whether the count is within its bounds.
    pub in_bounds: bool,
}

/// One ledger entry.
#[derive(Debug, Clone, Serialize)]
pub struct LedgerRow {
    pub seq: u64,
    pub kind: String,
    pub id: String,
    pub at: String,
    pub hash: String,
    pub digest: String,
}

/// One stage: its effective status and why.
#[derive(Debug, Clone, Serialize)]
pub struct StageRow {
    pub id: String,
    pub kind: &'static str,
    pub decl: String,
    pub status: &'static str,
    /// `amended: amendment `a` selects it`.
    pub reason: String,
    /// The reason without its status.
    pub why: String,
    pub prereg: Option<String>,
    pub executions: usize,
    /// Executions that failed, were killed or missed an output.
    pub unsuccessful: usize,
    /// The outcome of the last execution.
    pub last: Option<String>,
    /// Findings naming this stage.
    pub findings: Vec<String>,
}

/// One prediction: its frozen text and rule, amendment and outcome.
#[derive(Debug, Clone, Serialize)]
pub struct PredictionRow {
    pub id: String,
    pub prereg: String,
    pub text: String,
    pub rule: Option<String>,
    pub outcome: String,
    pub reason: Option<String>,
    pub amended_by: Option<String>,
    pub status: &'static str,
    /// `ledger entry N at T`, or `None` when the preregistration is not frozen.
    pub frozen: Option<String>,
    /// The amendment's `ledger entry N at T`: the text and rule shown are the amended ones.
    pub amended: Option<String>,
    /// What the rule reads, as the archived results hold it: (`audit.path`, value or why not).
    pub reads: Vec<(String, String)>,
}

/// One table or figure.
#[derive(Debug, Clone, Serialize)]
pub struct Exhibit {
    pub id: String,
    /// `table` or `figure`.
    pub kind: &'static str,
    pub anchor: String,
    pub tex: String,
    pub template: Option<String>,
    pub status: &'static str,
    pub placeholders: usize,
    /// The table's `tabular`, cell by cell (`None` when the `.tex` has none, or for a figure).
    pub grid: Option<Vec<Vec<grid::GridCell>>>,
    /// A figure's values by series.
    pub series: Vec<Series>,
    /// Every value the sidecar lists, with its provenance.
    pub cells: Vec<CellRow>,
    /// The audit results its values come from, once each: the result's sha256 and the input
    /// files the audit read.
    pub audits: Vec<AuditBlock>,
    /// Why no sidecar could be read, if none was.
    pub problem: Option<String>,
    /// The rendered `.tex`, shown when it has no grid to draw (a list, a figure's code).
    pub source: Option<String>,
    /// Findings about this stage or its files: (code, message).
    pub findings: Vec<(String, String)>,
}

/// One audit result an exhibit shows values of.
#[derive(Debug, Clone, Serialize)]
pub struct AuditBlock {
    pub anchor: String,
    pub audit: String,
    pub result: String,
    /// The sha256 the sidecar names for it.
    pub hash: Option<String>,
    /// Whether the archived result still has that sha256.
    pub matches: Option<bool>,
    /// The files the audit read, with the sha256 its result recorded.
    pub inputs: Vec<(String, String)>,
    /// How many of the exhibit's values come from it.
    pub values: usize,
}

/// A figure's series: its points.
#[derive(Debug, Clone, Serialize)]
pub struct Series {
    pub name: String,
    pub points: Vec<Point>,
    /// Its inline drawing, when its points have numbers.
    pub plot: Option<timeline::Plot>,
}

/// One x of a series: each role's value (`y`, `lo`, `hi`, `q50`…), linking to its cell.
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    pub x: String,
    pub values: Vec<(String, String, String)>,
}

/// One value of a table or figure and where it came from.
#[derive(Debug, Clone, Serialize)]
pub struct CellRow {
    pub index: usize,
    pub anchor: String,
    /// The cell's text, for a person (LaTeX made plain).
    pub shown_text: String,
    /// The LaTeX inserted, marker included.
    pub tex: String,
    pub audit: Option<String>,
    pub fields: Vec<String>,
    pub filter: Option<String>,
    pub status: Option<String>,
    /// `value`, `placeholder`, `refused`…
    pub shown: String,
    pub reason: Option<String>,
    pub hash: Option<String>,
    pub result: Option<String>,
    /// Whether the archived result's sha256 is the one the cell names.
    pub result_matches: Option<bool>,
    /// The anchor of its audit's block ([`AuditBlock`]).
    pub block: Option<String>,
    /// The `\dv{key}` a `values` table defines with it.
    pub key: Option<String>,
    pub series: Option<String>,
    pub x: Option<String>,
    pub role: Option<String>,
    pub row: Option<usize>,
    pub column: Option<usize>,
}

/// The page of what a verify pass held and found.
pub fn build(origin: &Origin, report: &verify::Report, a: &Archived) -> Page {
    let (project, campaign) = verify::loaded(a);
    let ledger = match a.text(crate::ledger::chain::LEDGER_FILE) {
        Ok(Some(t)) => Ledger::parse(&t),
        _ => Ledger::default(),
    };
    let lock: Option<Lock> = a
        .text(crate::store::lockfile::LOCK_FILE)
        .ok()
        .flatten()
        .and_then(|t| serde_json::from_str(&t).ok());
    let (source, identity, file_sha256, recompute, refusals) = match origin {
        Origin::Archive {
            name,
            identity,
            file_sha256,
            recompute,
        } => (
            name.clone(),
            identity.clone(),
            file_sha256.clone(),
            *recompute,
            Vec::new(),
        ),
        Origin::Project { refusals } => (a.top.clone(), None, None, false, refusals.clone()),
    };
    let verdict = Verdict {
        origin: match origin {
            Origin::Archive { .. } => "archive",
            Origin::Project { .. } => "project",
        },
        source,
        identity,
        file_sha256,
        top: a.top.clone(),
        name: project.as_ref().map(|p| p.config.project.value.clone()),
        version: project.as_ref().map(|p| p.config.version.value.clone()),
        ledger_head: report.ledger_head.clone(),
        ok: report.ok,
        findings: report.findings.len(),
        recompute,
        semantics: report.checked_semantics,
        campaign_valid: campaign.is_some(),
        files: report.files,
        bytes: report.bytes,
        checked: report.checked.clone(),
        refusals,
        allowed: a.bag_info_field(crate::archive::bagit::ALLOWED),
        attestations: report.attestations.lines(),
        fixed: report.fixed_line(),
        fixed_until: report.fixed_until,
        after_freeze: report.after_freeze.iter().any(|f| f.uses_seed).then(|| {
            (
                report.after_freeze.iter().filter(|f| f.provable).count(),
                report.after_freeze.len(),
            )
        }),
    };
    let checklist = report.checklist.as_ref().map(|items| {
        items
            .iter()
            .map(|i| ChecklistItem {
                id: i.id.clone(),
                text: i.text.clone(),
                ok: i.satisfied,
                evidence: i.evidence.clone(),
                every: i.every.clone(),
                count: i.count,
                min: i.min,
                max: i.max,
                in_bounds: i.out_of_bounds.is_none(),
            })
            .collect()
    });
    let ledger_rows = ledger
        .entries
        .iter()
        .map(|e| LedgerRow {
            seq: e.seq,
            kind: e.kind.as_str().to_owned(),
            id: e.id.clone(),
            at: e.at.clone(),
            hash: e.hash(),
            digest: e.digest.clone(),
        })
        .collect();
    let mut page = Page {
        verdict,
        checklist,
        timeline: Timeline::default(),
        ledger: ledger_rows,
        orders: Vec::new(),
        stages: Vec::new(),
        predictions: Vec::new(),
        exhibits: Vec::new(),
        findings: report.findings.clone(),
        disclosed: report.disclosed.clone(),
        warnings: report.warnings.clone(),
    };
    if let Some(c) = &campaign {
        campaign_sections(&mut page, c, &ledger, lock.as_ref(), report, a);
    }
    page
}

/// What only a validated campaign can show: stages, timeline, predictions, exhibits.
fn campaign_sections(
    page: &mut Page,
    c: &Campaign,
    ledger: &Ledger,
    _lock: Option<&Lock>,
    report: &verify::Report,
    a: &Archived,
) {
    let statuses = crate::ledger::rules::effective(c, ledger);
    let executions: Vec<Vec<crate::ledger::rules::Execution>> = c
        .stages
        .iter()
        .map(|s| crate::ledger::rules::executions_of(verify::stage_records(a, &s.id)))
        .collect();
    // A finding concerns a stage when it names the stage, one of its outputs, or its record.
    let mut owner: BTreeMap<String, &str> = BTreeMap::new();
    for s in &c.stages {
        owner.insert(s.id.clone(), s.id.as_str());
        for out in s.outs.values() {
            owner.insert(
                format!("data/{}", crate::project::validator::normalize(out)),
                s.id.as_str(),
            );
        }
        let record = crate::store::record::path(std::path::Path::new(""), &s.id);
        owner.insert(
            format!("data/{}", record.to_string_lossy().replace('\\', "/")),
            s.id.as_str(),
        );
    }
    let mut by_stage: BTreeMap<&str, Vec<&Finding>> = BTreeMap::new();
    for f in &report.findings {
        // A finding about a shared file (the lock, the ledger) names its stage in its message:
        // the first `id` there that is a stage's.
        let named = || {
            f.message
                .split('`')
                .skip(1)
                .step_by(2)
                .find_map(|quoted| owner.get(quoted).filter(|id| **id == quoted))
        };
        if let Some(id) = owner.get(f.subject.as_str()).or_else(named) {
            by_stage.entry(id).or_default().push(f);
        }
    }
    page.stages = c
        .stages
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let xs = &executions[i];
            StageRow {
                id: s.id.clone(),
                kind: s.kind().as_str(),
                decl: s.decl.clone(),
                status: status_str(statuses.stages[i]),
                reason: statuses.reasons[i].clone(),
                why: statuses.reasons[i]
                    .split_once(": ")
                    .map_or(statuses.reasons[i].clone(), |(_, w)| w.to_owned()),
                prereg: s.prereg.clone(),
                executions: xs.len(),
                unsuccessful: xs
                    .iter()
                    .filter(|x| {
                        x.outcome
                            .is_some_and(|o| o != crate::store::record::Outcome::Succeeded)
                    })
                    .count(),
                last: xs.last().map(|x| outcome_str(x.outcome)),
                findings: by_stage
                    .get(s.id.as_str())
                    .map(|fs| fs.iter().map(|f| f.code.clone()).collect())
                    .unwrap_or_default(),
            }
        })
        .collect();
    let (tl, orders) = timeline::build(c, ledger, &statuses, &executions, &report.findings);
    page.timeline = tl;
    page.orders = orders;
    page.predictions = crate::audit::predictions::evaluate_all(a, c, ledger)
        .into_iter()
        .map(|p| PredictionRow {
            frozen: ledger
                .frozen(&p.prereg)
                .map(|e| format!("ledger entry {} at {}", e.seq, e.at)),
            reads: p
                .rule
                .as_deref()
                .map(|r| rule_reads(r, c, a))
                .unwrap_or_default(),
            amended: p
                .amended_by
                .as_deref()
                .and_then(|a| ledger.frozen(a))
                .map(|e| format!("ledger entry {} at {}", e.seq, e.at)),
            outcome: serde_json::to_value(p.outcome)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default(),
            status: status_str(p.status),
            id: p.id,
            prereg: p.prereg,
            text: p.text,
            rule: p.rule,
            reason: p.reason,
            amended_by: p.amended_by,
        })
        .collect();
    page.exhibits = c
        .stages
        .iter()
        .enumerate()
        .filter(|(_, s)| s.kind().is_rendered())
        .map(|(i, s)| {
            let mut ex = exhibit(s, status_str(statuses.stages[i]), a);
            ex.findings = by_stage
                .get(s.id.as_str())
                .map(|fs| {
                    fs.iter()
                        .map(|f| (f.code.clone(), f.message.clone()))
                        .collect()
                })
                .unwrap_or_default();
            ex
        })
        .collect();
}

fn outcome_str(o: Option<crate::store::record::Outcome>) -> String {
    match o {
        None => "no result".to_owned(),
        Some(o) => serde_json::to_value(o)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default(),
    }
}

/// The values a prediction's rule reads (`audits["x"].a.b`, `audits.x.a`), looked up in the
/// archived results, for the reader to see what the outcome rests on. Display only: the
/// outcome itself is the evaluator's.
fn rule_reads(rule: &str, c: &Campaign, a: &Archived) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    let bytes = rule.as_bytes();
    let mut at = 0;
    while let Some(k) = rule[at..].find("audits") {
        let mut i = at + k + "audits".len();
        at = i;
        let mut path: Vec<String> = Vec::new();
        // Segments: `["key"]`, `['key']`, `[0]`, `.name`.
        loop {
            match bytes.get(i) {
                Some(b'.') => {
                    let start = i + 1;
                    let mut j = start;
                    while bytes
                        .get(j)
                        .is_some_and(|b| b.is_ascii_alphanumeric() || *b == b'_')
                    {
                        j += 1;
                    }
                    if j == start {
                        break;
                    }
                    path.push(rule[start..j].to_owned());
                    i = j;
                }
                Some(b'[') => {
                    let Some(close) = rule[i..].find(']') else {
                        break;
                    };
                    let inner = rule[i + 1..i + close].trim();
                    let key = inner.trim_matches(|ch| ch == '"' || ch == '\'');
                    if key.is_empty() {
                        break;
                    }
                    path.push(key.to_owned());
                    i += close + 1;
                }
                _ => break,
            }
        }
        let Some((audit, fields)) = path.split_first() else {
            continue;
        };
        let label = format!("{audit}.{}", fields.join("."));
        if fields.is_empty() || out.iter().any(|(l, _)| *l == label) {
            continue;
        }
        let stage = c
            .stages
            .iter()
            .filter(|s| s.kind() == StageKind::Audit)
            .find(|s| s.id == *audit)
            .or_else(|| {
                let mut named = c
                    .stages
                    .iter()
                    .filter(|s| s.kind() == StageKind::Audit && s.decl == *audit);
                named.next().filter(|_| named.next().is_none())
            });
        let value = match stage.map(|s| crate::project::campaign::audit_result_path(&s.id)) {
            None => "no such audit".to_owned(),
            Some(path) => match a
                .read(&path)
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            {
                None => "no result".to_owned(),
                Some(v) => {
                    let found = fields.iter().try_fold(&v, |v, f| match v {
                        serde_json::Value::Array(xs) => {
                            f.parse::<usize>().ok().and_then(|n| xs.get(n))
                        }
                        _ => v.get(f),
                    });
                    match found {
                        Some(x) => x.to_string(),
                        None => "not in its result".to_owned(),
                    }
                }
            },
        };
        out.push((label, value));
    }
    out
}

/// A page-wide anchor for `id` (`#` ids keep only `[A-Za-z0-9_-]`; the rest is hex-escaped,
/// so two ids never share an anchor).
pub fn anchor(prefix: &str, id: &str) -> String {
    let mut out = String::from(prefix);
    for ch in id.chars() {
        if ch.is_ascii_alphanumeric() || ch == '-' {
            out.push(ch);
        } else {
            out.push_str(&format!("_{:x}_", ch as u32));
        }
    }
    out
}

/// One table or figure from its archived `.tex` and sidecar.
fn exhibit(s: &crate::project::campaign::Stage, status: &'static str, a: &Archived) -> Exhibit {
    let kind = s.kind().as_str();
    let tex = s.outs.get("tex").cloned().unwrap_or_default();
    let mut ex = Exhibit {
        id: s.id.clone(),
        kind,
        anchor: anchor("x-", &s.id),
        tex: tex.clone(),
        template: s.template().map(str::to_owned),
        status,
        placeholders: 0,
        grid: None,
        series: Vec::new(),
        cells: Vec::new(),
        audits: Vec::new(),
        problem: None,
        source: None,
        findings: Vec::new(),
    };
    let sidecar_path = s
        .outs
        .get("sidecar")
        .cloned()
        .unwrap_or_else(|| format!("{tex}.json"));
    let sidecar: serde_json::Value = match a.text(&sidecar_path) {
        Ok(Some(t)) => match serde_json::from_str(&t) {
            Ok(v) => v,
            Err(e) => {
                ex.problem = Some(format!("`{sidecar_path}` is not JSON: {e}"));
                return ex;
            }
        },
        Ok(None) => {
            ex.problem = Some(format!("`{sidecar_path}` is not in the release"));
            return ex;
        }
        Err(f) => {
            ex.problem = Some(f.message);
            return ex;
        }
    };
    ex.placeholders = sidecar["placeholders"].as_u64().unwrap_or(0) as usize;
    let tex_text = a.text(&tex).ok().flatten();
    let tex_lines: Vec<&str> = tex_text
        .as_deref()
        .map_or(Vec::new(), |t| t.lines().collect());
    let cells = sidecar["cells"].as_array().cloned().unwrap_or_default();
    for (k, cell) in cells.iter().enumerate() {
        let text = |key: &str| cell[key].as_str().map(str::to_owned);
        let audit = text("audit");
        let hash = text("hash");
        let result = audit
            .as_ref()
            .map(|id| crate::project::campaign::audit_result_path(id));
        let mut block_anchor = None;
        let mut result_matches = None;
        if let (Some(id), Some(path)) = (&audit, &result) {
            let at = match ex
                .audits
                .iter()
                .position(|b| &b.audit == id && b.hash == hash)
            {
                Some(i) => i,
                None => {
                    let bytes = a.read(path).ok();
                    let parsed = bytes
                        .as_ref()
                        .and_then(|b| serde_json::from_slice::<serde_json::Value>(b).ok());
                    let matches = hash.as_ref().map(|h| {
                        bytes
                            .as_ref()
                            .is_some_and(|b| &crate::base::canonical::sha256_hex(b) == h)
                    });
                    let inputs = parsed
                        .as_ref()
                        .and_then(|v| v["inputs"].as_object().cloned())
                        .map(|m| {
                            m.into_iter()
                                .map(|(p, h)| (p, h.as_str().unwrap_or_default().to_owned()))
                                .collect()
                        })
                        .unwrap_or_default();
                    ex.audits.push(AuditBlock {
                        anchor: format!("{}-a{}", ex.anchor, ex.audits.len()),
                        audit: id.clone(),
                        result: path.clone(),
                        hash: hash.clone(),
                        matches,
                        inputs,
                        values: 0,
                    });
                    ex.audits.len() - 1
                }
            };
            ex.audits[at].values += 1;
            block_anchor = Some(ex.audits[at].anchor.clone());
            result_matches = ex.audits[at].matches;
        }
        let line = cell["line"].as_u64().map(|n| n as usize);
        let key = line
            .and_then(|l| tex_lines.get(l.wrapping_sub(1)))
            .and_then(|l| l.split_once("\\csname dv@"))
            .and_then(|(_, rest)| rest.split_once("\\endcsname"))
            .map(|(key, _)| key.to_owned());
        let tex_cell = text("text").unwrap_or_default();
        ex.cells.push(CellRow {
            index: cell["index"].as_u64().map_or(k, |n| n as usize),
            anchor: format!("{}-{k}", ex.anchor),
            shown_text: grid::plain(&tex_cell),
            tex: tex_cell,
            audit,
            fields: cell["fields"]
                .as_array()
                .map(|f| {
                    f.iter()
                        .filter_map(|x| x.as_str().map(str::to_owned))
                        .collect()
                })
                .unwrap_or_default(),
            filter: text("filter"),
            status: text("status"),
            shown: text("shown").unwrap_or_default(),
            reason: text("reason"),
            hash,
            result,
            result_matches,
            block: block_anchor,
            key,
            series: text("series"),
            x: cell.get("x").filter(|v| !v.is_null()).map(|v| match v {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            }),
            role: text("role"),
            row: cell["row"].as_u64().map(|n| n as usize),
            column: cell["column"].as_u64().map(|n| n as usize),
        });
    }
    match s.kind() {
        StageKind::Figure => ex.series = series(&ex.cells),
        _ => ex.grid = tex_text.as_deref().and_then(|t| grid::grid(t, &ex.cells)),
    }
    if ex.grid.is_none() {
        ex.source = tex_text;
    }
    ex
}

/// A figure's cells grouped by series, then x (in the order first plotted).
fn series(cells: &[CellRow]) -> Vec<Series> {
    let mut out: Vec<Series> = Vec::new();
    // A cell with no series is the template's own (an anchor, a legend mark), not a point.
    for c in cells
        .iter()
        .filter(|c| c.series.is_some() && !c.tex.is_empty())
    {
        let name = grid::plain(c.series.as_deref().unwrap_or_default());
        let x = c.x.clone().unwrap_or_default();
        let i = match out.iter().position(|s| s.name == name) {
            Some(i) => i,
            None => {
                out.push(Series {
                    name,
                    points: Vec::new(),
                    plot: None,
                });
                out.len() - 1
            }
        };
        let points = &mut out[i].points;
        let j = match points.iter().position(|p| p.x == x) {
            Some(j) => j,
            None => {
                points.push(Point {
                    x,
                    values: Vec::new(),
                });
                points.len() - 1
            }
        };
        points[j].values.push((
            c.role.clone().unwrap_or_else(|| "y".to_owned()),
            c.shown_text.clone(),
            c.anchor.clone(),
        ));
    }
    for s in &mut out {
        s.plot = timeline::plot(&s.points);
    }
    out
}

/// `66,935,595 bytes (66.9 MB)`.
fn size(n: u64) -> String {
    let digits = n.to_string();
    let mut grouped = String::new();
    for (i, ch) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            grouped.push(',');
        }
        grouped.push(ch);
    }
    let unit = [(1e12, "TB"), (1e9, "GB"), (1e6, "MB"), (1e3, "kB")]
        .into_iter()
        .find(|(u, _)| n as f64 >= *u);
    match unit {
        Some((u, name)) => format!("{grouped} bytes ({:.1} {name})", n as f64 / u),
        None => format!("{grouped} byte{}", if n == 1 { "" } else { "s" }),
    }
}

/// `text` HTML-escaped, with each `` `span` `` set as `<code>span</code>` (an unpaired
/// backtick stays as it is).
fn backticks_as_code(text: &str) -> String {
    let parts: Vec<&str> = text.split('`').collect();
    let mut out = String::new();
    for (i, part) in parts.iter().enumerate() {
        let escaped = minijinja::HtmlEscape(part).to_string();
        let paired = i % 2 == 1 && i + 1 < parts.len();
        if paired {
            out.push_str(&format!("<code>{escaped}</code>"));
        } else {
            if i % 2 == 1 {
                out.push('`');
            }
            out.push_str(&escaped);
        }
    }
    out
}

/// The page's script: conveniences only (the stage filter); the page is whole without it.
const SCRIPT: &str = include_str!("page.js");

/// The page's HTML.
pub fn render(page: &Page) -> Result<String, minijinja::Error> {
    let mut env = minijinja::Environment::new();
    env.set_auto_escape_callback(|_| minijinja::AutoEscape::Html);
    env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
    env.add_filter("anchor", |id: String, prefix: String| anchor(&prefix, &id));
    env.add_filter("count", |n: u64, one: String, many: String| {
        format!("{n} {}", if n == 1 { one } else { many })
    });
    env.add_filter("size", |n: u64| size(n));
    env.add_filter("code", |text: String| {
        minijinja::Value::from_safe_string(backticks_as_code(&text))
    });
    env.add_template("page.html", include_str!("page.html"))?;
    // The page's one script, allowed by its hash and nothing else: were a string from the
    // archive ever to reach the page unescaped, the browser would still run no script of it and
    // load nothing from anywhere.
    let script_hash = {
        use base64::Engine as _;
        use sha2::Digest as _;
        let digest = sha2::Sha256::digest(SCRIPT.as_bytes());
        format!(
            "sha256-{}",
            base64::engine::general_purpose::STANDARD.encode(digest)
        )
    };
    env.get_template("page.html")?.render(minijinja::context! {
        page => minijinja::Value::from(minijinja::value::Serde(page)),
        version => env!("CARGO_PKG_VERSION"),
        script => minijinja::Value::from_safe_string(SCRIPT.to_owned()),
        script_hash => script_hash,
    })
}
