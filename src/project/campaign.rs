//! The validated campaign: what the validator produces and every later stage consumes.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use serde::{Deserialize, Serialize};

use crate::base::source::{FileId, Loc};
use crate::project::kinds::AuditKind;
use crate::project::manifest::{DeclaredStatus, MatrixValue};
use crate::project::splits::Split;

/// What a stage is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StageKind {
    Run,
    Audit,
    Table,
    Figure,
}

impl StageKind {
    pub fn as_str(self) -> &'static str {
        match self {
            StageKind::Run => "run",
            StageKind::Audit => "audit",
            StageKind::Table => "table",
            StageKind::Figure => "figure",
        }
    }

    /// A table or a figure: a `.tex` and its sidecar, rendered by dossier from a template.
    pub fn is_rendered(self) -> bool {
        matches!(self, StageKind::Table | StageKind::Figure)
    }
}

/// What a stage does, with what each kind of stage needs.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Work {
    /// A shell command, rendered.
    Run { cmd: String },
    /// An audit dossier computes.
    Audit { kind: AuditKind },
    /// A table dossier renders from `template`: a built-in template's name or a project path.
    Table { template: String },
    /// A figure (a pgfplots `tikzpicture`) dossier renders from `template`, as a table.
    Figure { template: String },
}

impl Work {
    pub fn kind(&self) -> StageKind {
        match self {
            Work::Run { .. } => StageKind::Run,
            Work::Audit { .. } => StageKind::Audit,
            Work::Table { .. } => StageKind::Table,
            Work::Figure { .. } => StageKind::Figure,
        }
    }
}

/// One expanded stage of the DAG.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Stage {
    /// Expanded id (`name@k=v,...`).
    pub id: String,
    /// The declaration it expands.
    pub decl: String,
    /// What it does: a command, an audit kind, a table template.
    pub work: Work,
    pub vars: BTreeMap<String, MatrixValue>,
    /// Where it is declared.
    pub file: FileId,
    pub loc: Loc,
    pub status: Option<DeclaredStatus>,
    pub prereg: Option<String>,
    /// Rendered dependency paths (runs), file sources (audits).
    pub deps: Vec<String>,
    /// Output name → rendered path, and where each is declared.
    pub outs: BTreeMap<String, String>,
    pub out_locs: BTreeMap<String, Loc>,
    /// Stages this one reads directly (through `out()` or an audit reference).
    pub after: BTreeSet<usize>,
    /// Splits its templates or fields use.
    pub splits: BTreeSet<String>,
    /// `params` of a run (plain data; part of its key).
    pub params: Option<serde_json::Value>,
    /// Resolved audit fields (paths of sources, split names, audit ids, numbers).
    pub fields: BTreeMap<String, serde_json::Value>,
    /// The seal a run is blind to.
    #[serde(default)]
    pub blind_to: Option<String>,
    /// The template globals besides `audits` and `context` a table reads (`predictions`,
    /// `runs`, `splits`, `ledger`): what they show is part of its key.
    #[serde(default)]
    pub globals: BTreeSet<String>,
    /// A run's `resources:` for `run --executor slurm`, rendered and checked (never part of its
    /// key: where a command runs does not change what it computes).
    #[serde(default)]
    pub resources: Option<Resources>,
    /// The preregistrations whose `freeze_seed` its command uses → the hash of the freeze
    /// entry the seed came from (`None`: not frozen when the campaign was read). Part of its
    /// key.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub freeze_seeds: BTreeMap<String, Option<String>>,
}

/// What a run asks of a Slurm cluster; each maps to an `sbatch` option ([`crate::run::slurm`]).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Resources {
    /// `--cpus-per-task`.
    pub cpus: Option<u32>,
    /// `--mem`: a size in megabytes, or with a `K`, `M`, `G` or `T` suffix.
    pub mem: Option<String>,
    /// `--time`: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`, or `UNLIMITED`.
    pub time: Option<String>,
    /// `--gpus`.
    pub gpus: Option<u32>,
    /// `--partition` (overrides `run --partition`).
    pub partition: Option<String>,
    /// More `sbatch` arguments, passed as they are, after the others.
    pub sbatch: Vec<String>,
}

impl Stage {
    pub fn kind(&self) -> StageKind {
        self.work.kind()
    }

    /// A run's shell command.
    pub fn cmd(&self) -> Option<&str> {
        match &self.work {
            Work::Run { cmd } => Some(cmd),
            _ => None,
        }
    }

    /// An audit's kind.
    pub fn audit_kind(&self) -> Option<AuditKind> {
        match self.work {
            Work::Audit { kind } => Some(kind),
            _ => None,
        }
    }

    /// A table's or a figure's template.
    pub fn template(&self) -> Option<&str> {
        match &self.work {
            Work::Table { template } | Work::Figure { template } => Some(template),
            _ => None,
        }
    }
}

/// A validated campaign.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Campaign {
    pub splits: BTreeMap<String, Split>,
    pub stages: Vec<Stage>,
    /// Declaration counts per section, for summaries.
    pub counts: BTreeMap<String, usize>,
    /// Edges `(from, to)`: `to` reads what `from` produces. Sorted, unique.
    pub edges: Vec<(usize, usize)>,
    /// Stage numbers in a dependency-respecting order.
    pub order: Vec<usize>,
    /// Every file besides the manifests whose content or existence validation depended on
    /// (split sources, preregistration texts, templates): what a cached plan must re-check.
    pub consulted: BTreeMap<String, FileState>,
    /// Preregistrations, amendments, invalidations, external artifacts and seals.
    pub decisions: Decisions,
}

/// What the ledger freezes, records and seals.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Decisions {
    pub preregs: BTreeMap<String, Decision>,
    pub amendments: BTreeMap<String, Decision>,
    pub invalidations: BTreeMap<String, Decision>,
    pub artifacts: BTreeMap<String, Decision>,
    pub seals: BTreeMap<String, Decision>,
    /// Every run declaration (by name) as a freeze commits it: positions dropped.
    #[serde(default)]
    pub runs: BTreeMap<String, serde_json::Value>,
    /// Every audit declaration (by name), the same way.
    #[serde(default)]
    pub audits: BTreeMap<String, serde_json::Value>,
}

/// One declaration of the decision sections.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Decision {
    pub file: FileId,
    pub loc: Loc,
    /// The declaration without positions: what `freeze` commits to, with the files' bytes.
    pub declaration: serde_json::Value,
    /// Project-relative paths of the documents frozen with it (`text`, then `files`), or the
    /// artifact's or sealed file's `path`.
    pub files: Vec<String>,
    /// An amendment's preregistration; an artifact's `prereg`.
    pub prereg: Option<String>,
    /// The stages an amendment `affects` or an invalidation's `runs` select.
    pub selects: Vec<usize>,
    /// An artifact's declared status.
    pub status: Option<DeclaredStatus>,
    /// An artifact's `blind_to`.
    pub blind_to: Option<String>,
    /// The audit declarations its prediction rules read (a preregistration's rules; an
    /// amendment's replacement rules), by declaration name.
    #[serde(default)]
    pub rule_audits: BTreeSet<String>,
}

/// The decision sections, each by what one of its declarations is called, in the order of
/// [`Decisions::sections`]: first the three that `freeze` takes.
const SECTIONS: [&str; 5] = [
    "preregistration",
    "amendment",
    "invalidation",
    "artifact",
    "seal",
];

/// How many of [`SECTIONS`] `freeze` takes (the first ones).
const FROZEN_SECTIONS: usize = 3;

impl Decisions {
    /// Every decision section, as `(what one declaration of it is called, its declarations)`:
    /// `preregistration`, `amendment`, `invalidation` (what the ledger freezes), `artifact`,
    /// `seal`.
    pub fn sections(&self) -> impl Iterator<Item = (&'static str, &BTreeMap<String, Decision>)> {
        let maps = [
            &self.preregs,
            &self.amendments,
            &self.invalidations,
            &self.artifacts,
            &self.seals,
        ];
        SECTIONS.into_iter().zip(maps)
    }

    /// The sections that `freeze` takes (preregistrations, amendments, invalidations), as
    /// [`Decisions::sections`] gives them.
    pub fn frozen_sections(
        &self,
    ) -> impl Iterator<Item = (&'static str, &BTreeMap<String, Decision>)> {
        self.sections().take(FROZEN_SECTIONS)
    }

    /// The decision `id` of any section that `freeze` takes, with the ledger kind.
    pub fn freezable(&self, id: &str) -> Option<(&'static str, &Decision)> {
        if let Some(d) = self.preregs.get(id) {
            return Some(("freeze", d));
        }
        if let Some(d) = self.amendments.get(id) {
            return Some(("amend", d));
        }
        self.invalidations.get(id).map(|d| ("invalidate", d))
    }
}

impl Campaign {
    /// For each stage, the stages it reads from directly (from `edges`, in edge order).
    pub fn inputs_of(&self) -> Vec<Vec<usize>> {
        let mut inputs = vec![Vec::new(); self.stages.len()];
        for &(a, b) in &self.edges {
            inputs[b].push(a);
        }
        inputs
    }

    /// Which stage produces which path: the stage declaring each output.
    pub fn producers(&self) -> Producers {
        let mut by_path = HashMap::new();
        for (i, s) in self.stages.iter().enumerate() {
            for path in s.outs.values() {
                by_path.insert(normalize(path), i);
            }
        }
        Producers(by_path)
    }
}

/// The stage declaring each output, by the output's path in normal form ([`normalize`]).
/// Validation allows one producer per path; should a campaign that failed validation
/// declare one twice, the later stage counts.
#[derive(Debug, Default)]
pub struct Producers(HashMap<String, usize>);

impl Producers {
    /// The stage declaring `path` as one of its outputs.
    pub fn of(&self, path: &str) -> Option<usize> {
        self.0.get(&normalize(path)).copied()
    }

    /// The stage declaring `path`, or a directory containing it, as one of its outputs.
    pub fn of_or_above(&self, path: &str) -> Option<usize> {
        let mut p = normalize(path);
        loop {
            if let Some(&j) = self.0.get(&p) {
                return Some(j);
            }
            match p.rfind('/') {
                Some(cut) => p.truncate(cut),
                None => return None,
            }
        }
    }
}

/// `a/./b/../c/` → `a/c`: a lexical normal form for comparing paths.
pub fn normalize(path: &str) -> String {
    let mut parts: Vec<&str> = Vec::new();
    for c in path.split(['/', '\\']) {
        match c {
            "" | "." => {}
            ".." => {
                parts.pop();
            }
            other => parts.push(other),
        }
    }
    parts.join("/")
}

/// What validation saw of a file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FileState {
    Missing,
    Present,
    /// Read: its blake3.
    Content(String),
}

impl FileState {
    /// The state of `path` now, observed the way `self` was.
    pub fn now(&self, path: &std::path::Path) -> FileState {
        match self {
            FileState::Content(_) => match std::fs::read(path) {
                Ok(bytes) => FileState::Content(blake3::hash(&bytes).to_hex().to_string()),
                Err(_) => FileState::Missing,
            },
            _ if path.is_file() => FileState::Present,
            _ => FileState::Missing,
        }
    }
}

/// Where the result of audit `id` is written (by the auditor; tables, predictions and
/// `dossier show` read it). Long ids are shortened as record files are.
pub fn audit_result_path(id: &str) -> String {
    format!("results/audits/{}.json", crate::project::ids::file_stem(id))
}

#[cfg(test)]
mod tests {
    //! The decision sections, in order.
    use super::*;

    #[test]
    fn the_sections_are_every_section_and_freeze_takes_the_first_three() {
        let mut d = Decisions::default();
        let decision = Decision {
            file: FileId(0),
            loc: Loc::default(),
            declaration: serde_json::Value::Null,
            files: Vec::new(),
            prereg: None,
            selects: Vec::new(),
            status: None,
            blind_to: None,
            rule_audits: BTreeSet::new(),
        };
        for (i, map) in [
            &mut d.preregs,
            &mut d.amendments,
            &mut d.invalidations,
            &mut d.artifacts,
            &mut d.seals,
        ]
        .into_iter()
        .enumerate()
        {
            map.insert(format!("d{i}"), decision.clone());
        }
        let ids = |it: &mut dyn Iterator<Item = (&'static str, &BTreeMap<String, Decision>)>| {
            it.map(|(kind, m)| format!("{kind} {}", m.keys().next().map_or("", |k| k)))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            ids(&mut d.sections()),
            [
                "preregistration d0",
                "amendment d1",
                "invalidation d2",
                "artifact d3",
                "seal d4"
            ]
        );
        assert_eq!(
            ids(&mut d.frozen_sections()),
            ["preregistration d0", "amendment d1", "invalidation d2"]
        );
    }
}
