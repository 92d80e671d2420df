//! The Slurm executor's files under `.dossier/slurm/` (not committed), which let a killed
//! controller's successor adopt its jobs, and the nodes report to the controller:
//!
//! - `jobs.jsonl`, the journal of the jobs in flight. JSON Lines, format version 1, only
//!   appended (one fsynced line each); a torn last line is dropped on read:
//!   `{"_type":"submit","version":1,"launch":{…}}` before `sbatch` runs (the whole
//!   [`Launch`]: what the execution's `ended` line and lock entry will say);
//!   `{"_type":"job","execution":"…","job_id":"…"}` once `sbatch` has answered;
//!   `{"_type":"settled","execution":"…"}` once the controller has recorded how it ended (the
//!   `ended` line, and on success the lock journal). An execution with a `submit` and no
//!   `settled` is open. The file is removed when a run ends with nothing open.
//! - `done/<execution>.json`, a [`JobRecord`]: what `dossier exec` on the node saw — its
//!   outcome, exit code and output hashes — written atomically.
//! - `scripts/<execution>.sh`, the batch script; `out/<execution>.out`, the job's own
//!   stdout and stderr (Slurm's messages, `dossier exec`'s errors; the command's output goes
//!   to `.dossier/logs/<stage>.log` as everywhere).

use std::collections::BTreeMap;
use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::run::launcher::Launch;
use crate::store::lockfile::LockedOut;
use crate::store::record::Outcome;

pub const DIR: &str = ".dossier/slurm";
pub const JOURNAL: &str = ".dossier/slurm/jobs.jsonl";
pub const DONE_DIR: &str = ".dossier/slurm/done";
pub const SCRIPTS_DIR: &str = ".dossier/slurm/scripts";
pub const OUT_DIR: &str = ".dossier/slurm/out";
const VERSION: u32 = 1;

/// One line of `jobs.jsonl`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(tag = "_type", rename_all = "lowercase")]
pub enum Entry {
    Submit { version: u32, launch: Box<Launch> },
    Job { execution: String, job_id: String },
    Settled { execution: String },
}

impl Entry {
    pub fn submit(launch: &Launch) -> Entry {
        Entry::Submit {
            version: VERSION,
            launch: Box::new(launch.clone()),
        }
    }
}

/// An execution submitted and not settled.
#[derive(Debug, Clone)]
pub struct Open {
    pub launch: Launch,
    pub job_id: Option<String>,
}

pub fn append(root: &Path, entry: &Entry) -> io::Result<()> {
    let line = serde_json::to_string(entry).map_err(io::Error::other)?;
    crate::base::atomic::append_line(&root.join(JOURNAL), &line)
}

/// Ends a torn last line (left by a controller killed mid-write) with a newline, so that the
/// lines appended after it stay lines of their own. The controller calls it before it writes.
pub fn repair(root: &Path) -> io::Result<()> {
    use std::io::{Seek, Write};
    let path = root.join(JOURNAL);
    let mut f = match std::fs::OpenOptions::new()
        .read(true)
        .append(true)
        .open(&path)
    {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e),
    };
    let len = f.metadata()?.len();
    if len == 0 {
        return Ok(());
    }
    let mut last = [0u8; 1];
    f.seek(io::SeekFrom::Start(len - 1))?;
    io::Read::read_exact(&mut f, &mut last)?;
    if last[0] != b'\n' {
        f.write_all(b"\n")?;
        f.sync_data()?;
    }
    Ok(())
}

/// The open executions of the journal, in the order they were submitted.
pub fn read(root: &Path) -> Result<Vec<Open>, String> {
    let text = match std::fs::read_to_string(root.join(JOURNAL)) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(format!("cannot read `{JOURNAL}`: {e}")),
    };
    fold(&text, None)
}

/// Folds journal lines (only those containing `only`, when given) into the open executions.
fn fold(text: &str, only: Option<&str>) -> Result<Vec<Open>, String> {
    let mut order: Vec<String> = Vec::new();
    let mut open: BTreeMap<String, Open> = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        if only.is_some_and(|o| !line.contains(o)) {
            continue;
        }
        // A torn last line (a crash mid-write) does not parse: it is dropped.
        let Ok(entry) = serde_json::from_str::<Entry>(line) else {
            continue;
        };
        match entry {
            Entry::Submit { version, launch } => {
                if version > VERSION {
                    return Err(format!(
                        "`{JOURNAL}:{}` has format version {version}, newer than this dossier's {VERSION}; upgrade dossier",
                        n + 1
                    ));
                }
                order.push(launch.execution.clone());
                open.insert(
                    launch.execution.clone(),
                    Open {
                        launch: *launch,
                        job_id: None,
                    },
                );
            }
            Entry::Job { execution, job_id } => {
                if let Some(o) = open.get_mut(&execution) {
                    o.job_id = Some(job_id);
                }
            }
            Entry::Settled { execution } => {
                open.remove(&execution);
            }
        }
    }
    Ok(order.into_iter().filter_map(|e| open.remove(&e)).collect())
}

/// The open execution `execution`, read without parsing the rest of the journal (what a node
/// checks before it runs anything).
pub fn find_open(root: &Path, execution: &str) -> Result<Option<Open>, String> {
    let text = match std::fs::read_to_string(root.join(JOURNAL)) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("cannot read `{JOURNAL}`: {e}")),
    };
    Ok(fold(&text, Some(execution))?
        .into_iter()
        .find(|o| o.launch.execution == execution))
}

/// How many executions are open (0 when the journal cannot be read: nothing to adopt).
pub fn open_count(root: &Path) -> usize {
    if !root.join(JOURNAL).exists() {
        return 0;
    }
    read(root).map_or(0, |o| o.len())
}

/// Removes the journal if nothing in it is open; returns whether it did.
pub fn remove_if_settled(root: &Path) -> bool {
    if read(root).is_ok_and(|o| o.is_empty()) {
        return std::fs::remove_file(root.join(JOURNAL)).is_ok();
    }
    false
}

/// What `dossier exec` reports of one job: `done/<execution>.json`, format version 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    pub version: u32,
    pub execution: String,
    pub stage: String,
    pub key: String,
    /// `SLURM_JOB_ID` on the node.
    pub job_id: Option<String>,
    pub node: String,
    /// On the node's clock (RFC 3339 UTC): informative, never compared by a rule.
    pub start: String,
    pub end: String,
    pub outcome: Outcome,
    pub exit_code: Option<i32>,
    pub message: Option<String>,
    pub products: BTreeMap<String, LockedOut>,
}

impl JobRecord {
    pub const VERSION: u32 = VERSION;
}

/// `done/<execution>.json` under `root`.
pub fn done_path(root: &Path, execution: &str) -> PathBuf {
    root.join(DONE_DIR).join(format!("{execution}.json"))
}

pub fn write_done(root: &Path, record: &JobRecord) -> io::Result<()> {
    let mut text = serde_json::to_string_pretty(record).map_err(io::Error::other)?;
    text.push('\n');
    crate::base::atomic::write(&done_path(root, &record.execution), text.as_bytes())
}

/// The job record of `execution`, if the node wrote one.
pub fn read_done(root: &Path, execution: &str) -> Result<Option<JobRecord>, String> {
    let path = done_path(root, execution);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("cannot read `{}`: {e}", rel(root, &path))),
    };
    let record: JobRecord = serde_json::from_slice(&bytes).map_err(|e| {
        format!(
            "`{}:{}:{}` is not a job record: {e}",
            rel(root, &path),
            e.line(),
            e.column()
        )
    })?;
    if record.version > VERSION {
        return Err(format!(
            "`{}` has format version {}, newer than this dossier's {VERSION}",
            rel(root, &path),
            record.version
        ));
    }
    Ok(Some(record))
}

/// `path` relative to `root`, for messages.
pub fn rel(root: &Path, path: &Path) -> String {
    path.strip_prefix(root)
        .unwrap_or(path)
        .display()
        .to_string()
}

/// Removes what an execution left under `.dossier/slurm/` once it is settled: its script,
/// its job record, and its job output unless that says something.
pub fn clean(root: &Path, execution: &str) {
    let _ = std::fs::remove_file(root.join(SCRIPTS_DIR).join(format!("{execution}.sh")));
    let _ = std::fs::remove_file(done_path(root, execution));
    let out = root.join(OUT_DIR).join(format!("{execution}.out"));
    if std::fs::metadata(&out).is_ok_and(|m| m.len() == 0) {
        let _ = std::fs::remove_file(out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn launch(execution: &str) -> Launch {
        Launch {
            stage: "s".to_owned(),
            execution: execution.to_owned(),
            key: "k".to_owned(),
            command: "true".to_owned(),
            start: "2026-01-01T00:00:00Z".to_owned(),
            host: "h".to_owned(),
            git: None,
            tools: BTreeMap::new(),
            status: crate::project::manifest::Status::Exploratory,
            prereg: None,
            prereg_digest: None,
            params: serde_json::Value::Null,
            deps: BTreeMap::new(),
            splits: BTreeMap::new(),
            env: BTreeMap::new(),
            outs: BTreeMap::new(),
        }
    }

    #[test]
    fn open_executions_survive_a_torn_last_line_and_settled_ones_leave() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        append(root, &Entry::submit(&launch("a"))).unwrap();
        append(root, &Entry::submit(&launch("b"))).unwrap();
        append(
            root,
            &Entry::Job {
                execution: "a".to_owned(),
                job_id: "7".to_owned(),
            },
        )
        .unwrap();
        append(
            root,
            &Entry::Settled {
                execution: "b".to_owned(),
            },
        )
        .unwrap();
        // A crash in the middle of a line.
        let mut text = std::fs::read_to_string(root.join(JOURNAL)).unwrap();
        text.push_str("{\"_type\":\"settled\",\"execu");
        std::fs::write(root.join(JOURNAL), text).unwrap();
        repair(root).unwrap();
        let open = read(root).unwrap();
        assert_eq!(open.len(), 1);
        assert_eq!(open[0].launch, launch("a"));
        assert_eq!(open[0].job_id.as_deref(), Some("7"));
        assert_eq!(
            find_open(root, "a").unwrap().map(|o| o.launch.execution),
            Some("a".to_owned())
        );
        assert!(find_open(root, "b").unwrap().is_none());
        assert!(!remove_if_settled(root));
        append(
            root,
            &Entry::Settled {
                execution: "a".to_owned(),
            },
        )
        .unwrap();
        // The torn line is now in the middle: it is skipped, and nothing is open.
        assert_eq!(open_count(root), 0);
        assert!(remove_if_settled(root));
        assert!(!root.join(JOURNAL).exists());
    }

    #[test]
    fn a_newer_journal_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut line = serde_json::to_value(Entry::submit(&launch("a"))).unwrap();
        line["version"] = 2.into();
        std::fs::create_dir_all(dir.path().join(DIR)).unwrap();
        std::fs::write(dir.path().join(JOURNAL), format!("{line}\n")).unwrap();
        let err = read(dir.path()).unwrap_err();
        assert!(err.contains("newer than this dossier's 1"), "{err}");
    }
}
