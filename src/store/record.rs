//! Execution records: `records/<stage>.jsonl`, every execution of a stage, append-only (the file
//! drawer: failed and killed executions too). Committed with the project.
//!
//! Each execution writes a `started` line before the command runs and an `ended` line after; a
//! `started` without its `ended` is an execution that was killed. A torn last line is dropped
//! on read. The `ended` line follows the in-toto Link / SLSA provenance vocabulary: `command`,
//! `materials` (inputs and their hashes), `products` (outputs and their hashes) and
//! `byproducts` (the log, the exit code). Format version 1:
//!
//! ```json
//! {"_type":"started","version":1,"execution":"…","stage":"…","key":"…","command":"…","start":"RFC 3339 UTC","host":"…"}
//! {"_type":"ended","version":1,"execution":"…","stage":"…","key":"…","command":"…","start":"…","end":"…",
//!  "outcome":"succeeded|failed|missing-output","exit_code":0,"host":"…","dossier_version":"…",
//!  "git":{"commit":"…","dirty":false},"status":"confirmatory","prereg":"…","prereg_digest":null,
//!  "materials":{"path":{"blake3":"…"}},"products":{"name":{"path":"…","blake3":"…","sha256":"…","size":1}},
//!  "byproducts":{"log":".dossier/logs/…","message":null},"env":{},"tools":{}}
//! ```
//!
//! An execution through Slurm (`run --executor slurm`) has the same lines, with times from the
//! controller's clock, plus `"slurm":{"job_id":"…","state":"COMPLETED","node":"…",
//! "node_start":"…","node_end":"…"}` on its `ended` line (the node's own times are kept there,
//! never compared by a rule); a job cancelled or preempted ends `"outcome":"killed"`.

use std::collections::BTreeMap;
use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::store::lockfile::LockedOut;

pub const RECORDS_DIR: &str = "records";
const VERSION: u32 = 1;
/// The records file of `stage` (ids too long for a file name end in a hash of the id).
pub fn path(root: &Path, stage: &str) -> PathBuf {
    let name = crate::project::ids::file_stem(stage);
    root.join(RECORDS_DIR).join(format!("{name}.jsonl"))
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Git {
    pub commit: String,
    pub dirty: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Started {
    pub version: u32,
    pub execution: String,
    pub stage: String,
    pub key: String,
    pub command: String,
    pub start: String,
    pub host: String,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Byproducts {
    pub log: String,
    #[serde(default)]
    pub message: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Ended {
    pub version: u32,
    pub execution: String,
    pub stage: String,
    pub key: String,
    pub command: String,
    pub start: String,
    pub end: String,
    pub outcome: Outcome,
    pub exit_code: Option<i32>,
    pub host: String,
    pub dossier_version: String,
    pub git: Option<Git>,
    /// The effective status when it ran.
    pub status: Option<crate::project::manifest::Status>,
    pub prereg: Option<String>,
    pub prereg_digest: Option<String>,
    pub materials: BTreeMap<String, Material>,
    pub products: BTreeMap<String, LockedOut>,
    pub byproducts: Byproducts,
    pub env: BTreeMap<String, String>,
    pub tools: BTreeMap<String, String>,
    /// The Slurm job that ran it (`run --executor slurm`); absent for local executions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm: Option<SlurmJob>,
}

/// The Slurm side of an execution: the job, the state Slurm ended it in, and what the node
/// said of it (host and times on the node's clock: informative, never judged by a rule).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SlurmJob {
    pub job_id: String,
    /// Slurm's job state at the end (`COMPLETED`, `FAILED`, `TIMEOUT`, `OUT_OF_MEMORY`,
    /// `NODE_FAIL`, `CANCELLED`, `PREEMPTED`, …), or `UNKNOWN` when Slurm no longer knew it.
    pub state: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node_start: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node_end: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Material {
    pub blake3: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Succeeded,
    Failed,
    /// The command succeeded but a declared output is missing (or unusable).
    MissingOutput,
    /// Stopped from outside before it could end: cancelled (an interrupted `dossier run
    /// --executor slurm`, `scancel`), preempted, or lost with its node.
    Killed,
}

/// One line of a records file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "_type", rename_all = "lowercase")]
pub enum Line {
    Started(Started),
    Ended(Box<Ended>),
}

pub fn append(root: &Path, stage: &str, line: &Line) -> io::Result<()> {
    let text = serde_json::to_string(line).map_err(io::Error::other)?;
    crate::base::atomic::append_line(&path(root, stage), &text)
}

/// Every parseable line of a stage's records (a torn last line is dropped).
pub fn read(root: &Path, stage: &str) -> io::Result<Vec<Line>> {
    let text = match std::fs::read_to_string(path(root, stage)) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    Ok(parse(&text))
}

/// Every parseable line of a records file's text (a torn last line is dropped).
pub fn parse(text: &str) -> Vec<Line> {
    text.lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// What is wrong with a records file's text, line by line (1-based): a line that is not a
/// record (a torn last line, one an append cut short, excepted), a time that is not an RFC 3339
/// UTC time, or a record of another stage than `stage` (the file's own). A record that cannot
/// be read must not be skipped by the rules it would fail.
pub fn problems(text: &str, stage: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let lines: Vec<&str> = text.split('\n').collect();
    let last = lines.len().saturating_sub(1);
    for (i, l) in lines.iter().enumerate() {
        if l.is_empty() && i == last {
            continue;
        }
        let line: Line = match serde_json::from_str(l) {
            Ok(line) => line,
            Err(_) if i == last => continue, // torn: the last append was cut short
            Err(e) => {
                out.push((i + 1, format!("not a record line ({e})")));
                continue;
            }
        };
        let (of, times) = match &line {
            Line::Started(s) => (&s.stage, vec![("start", &s.start)]),
            Line::Ended(e) => (&e.stage, vec![("start", &e.start), ("end", &e.end)]),
        };
        if of != stage {
            out.push((
                i + 1,
                format!("a record of stage `{of}` in the file of `{stage}`"),
            ));
        }
        for (name, t) in times {
            if !t.ends_with('Z') || humantime::parse_rfc3339(t).is_err() {
                out.push((
                    i + 1,
                    format!("`{name}` is `{t}`, not an RFC 3339 UTC time"),
                ));
            }
        }
    }
    out
}

pub const FORMAT_VERSION: u32 = VERSION;

#[cfg(test)]
mod tests {
    use super::*;

    const STARTED: &str = r#"{"_type":"started","version":1,"execution":"e1","stage":"s","key":"k","command":"true","start":"2026-12-16T06:37:49.295678Z","host":"h"}"#;

    #[test]
    fn a_torn_last_line_is_dropped_and_a_torn_middle_line_is_a_problem() {
        // A crash mid-append leaves the last line cut short: readers drop it.
        let torn = &STARTED[..STARTED.len() / 2];
        let text = format!("{STARTED}\n{torn}");
        assert_eq!(parse(&text).len(), 1);
        assert!(
            problems(&text, "s").is_empty(),
            "{:?}",
            problems(&text, "s")
        );
        // The same bytes before another line are not a torn append but a damaged record.
        let text = format!("{torn}\n{STARTED}\n");
        assert_eq!(parse(&text).len(), 1);
        let found = problems(&text, "s");
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].0, 1);
    }
}
