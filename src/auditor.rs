//! The auditor: computes audit stages in-process (SPEC §6) from their resolved fields, and
//! writes each result as JSON at `campaign::audit_result_path`.
//!
//! A [`Job`] is built on the scheduler's thread with everything it needs (fields, split ids,
//! effective status), so the computation itself runs on a worker like any command. Every result
//! carries `kind`, `status`, `inputs` (path → sha256 of every file read) and the parameters
//! used, beside the kind's own fields.

use std::collections::BTreeMap;
use std::path::Path;

use crate::campaign::{Campaign, Stage};
use crate::manifest::Status;

/// Whether this build computes audits of `kind`.
pub fn supports(kind: &str) -> bool {
    KINDS.contains(&kind)
}

/// The kinds computed so far.
const KINDS: &[&str] = &[];

/// One audit to compute.
#[derive(Debug, Clone)]
pub struct Job {
    pub id: String,
    pub kind: String,
    pub fields: BTreeMap<String, serde_json::Value>,
    /// The ids of every split the audit names.
    pub splits: BTreeMap<String, Vec<u64>>,
    pub status: Status,
    pub result: String,
}

impl Job {
    pub fn new(c: &Campaign, stage: &Stage, status: Status) -> Job {
        Job {
            id: stage.id.clone(),
            kind: stage.detail.clone().unwrap_or_default(),
            fields: stage.fields.clone(),
            splits: stage
                .splits
                .iter()
                .filter_map(|s| c.splits.get(s).map(|v| (s.clone(), v.ids.clone())))
                .collect(),
            status,
            result: crate::campaign::audit_result_path(&stage.id),
        }
    }

    /// Computes the audit and writes its result.
    pub fn run(&self, _root: &Path) -> Result<(), String> {
        Err(format!(
            "audit kind `{}` is not computed by this build of dossier",
            self.kind
        ))
    }
}
