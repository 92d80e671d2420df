//! The validator: turns a loaded [`Project`] into a [`Campaign`], or into every reason it can't.
//!
//! It checks what no single file can: ids unique project-wide, references (splits, preregs,
//! seals, artifacts, audits), split evaluation and assertions, matrix expansion, strict template
//! rendering, output paths, and — through the planner — the DAG. It collects every problem
//! instead of stopping at the first; a declaration with a problem is skipped by the later
//! checks that depend on it, so one mistake is reported once.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Component, Path};

use minijinja::value::Value;

use crate::base::diagnostic::{Diagnostic, did_you_mean, location, name_list};
use crate::base::source::{FileId, Loc, SourceMap, Sp};
pub use crate::project::campaign::normalize;
use crate::project::campaign::{Campaign, FileState, Stage, StageKind, Work};
use crate::project::ids::{is_valid_id, stage_id};
use crate::project::kinds::{self, FieldType};
use crate::project::loader::Project;
use crate::project::manifest::{
    AmendedPredictionStatus, AmendmentDecl, AuditDecl, DeclaredStatus, InvalidationDecl,
    ManifestFile, MatrixValue, Node, PreregDecl, RunDecl, Status, TableDecl,
};
use crate::project::matrix;
use crate::project::planner;
use crate::project::selector::{Selector, StageIndex};
use crate::project::splits::{self, SplitInput};
use crate::project::template::{self, RunOutputs, Scope, Shared, Templates};

mod audits;
mod decisions;
mod grid;
pub use decisions::{PlanCount, plan_count, plan_key};
mod runs;
mod tables;

/// A declaration with its id and file.
struct Entry<'a, T> {
    id: &'a Sp<String>,
    decl: &'a Sp<T>,
    file: FileId,
}

/// The sections in the order their ids are registered (and reported).
const SECTIONS: [(&str, &str); 10] = [
    ("splits", "split"),
    ("preregistrations", "preregistration"),
    ("amendments", "amendment"),
    ("invalidations", "invalidation"),
    ("artifacts", "artifact"),
    ("sealed", "sealed file"),
    ("runs", "run"),
    ("audits", "audit"),
    ("tables", "table"),
    ("figures", "figure"),
];

struct Validator<'a> {
    project: &'a Project,
    /// The loaded files; project table templates are added as validation reads them, so
    /// diagnostics can point into them.
    sources: &'a mut SourceMap,
    diags: Vec<Diagnostic>,
    consulted: BTreeMap<String, FileState>,
    /// Project templates already added to `sources`.
    template_files: HashMap<String, FileId>,
}

/// Validates `project`; the campaign is returned only when no problem was found. Project table
/// templates are added to `sources` (diagnostics may point into them).
pub fn validate(project: &Project, sources: &mut SourceMap) -> (Option<Campaign>, Vec<Diagnostic>) {
    let mut v = Validator {
        project,
        sources,
        diags: Vec::new(),
        consulted: BTreeMap::new(),
        template_files: HashMap::new(),
    };
    let campaign = v.run();
    if v.diags.is_empty() {
        (Some(campaign), v.diags)
    } else {
        (None, v.diags)
    }
}

fn entries<'a, T>(
    files: &'a [(FileId, ManifestFile)],
    section: impl Fn(&'a ManifestFile) -> &'a crate::project::manifest::Decls<Sp<T>>,
) -> Vec<Entry<'a, T>> {
    files
        .iter()
        .flat_map(|(file, m)| {
            section(m).iter().map(move |(id, decl)| Entry {
                id,
                decl,
                file: *file,
            })
        })
        .collect()
}

impl<'a> Validator<'a> {
    /// The expansions of a declaration's matrix, within what is left of the campaign's
    /// [`matrix::MAX_STAGES`] once `so_far` stages exist.
    fn expand(
        &mut self,
        matrix: Option<&crate::base::source::Sp<crate::project::manifest::Matrix>>,
        what: &str,
        file: FileId,
        so_far: usize,
    ) -> Option<Vec<BTreeMap<String, crate::project::manifest::MatrixValue>>> {
        matrix::expand(
            matrix,
            what,
            file,
            &mut self.diags,
            matrix::MAX_STAGES.saturating_sub(so_far),
        )
    }

    fn push(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn run(&mut self) -> Campaign {
        let files = &self.project.manifests;
        let split_entries = entries(files, |m| &m.splits);
        let preregs = entries(files, |m| &m.preregistrations);
        let amendments = entries(files, |m| &m.amendments);
        let invalidations = entries(files, |m| &m.invalidations);
        let artifacts = entries(files, |m| &m.artifacts);
        let sealed = entries(files, |m| &m.sealed);
        let runs = entries(files, |m| &m.runs);
        let audits = entries(files, |m| &m.audits);
        let tables = entries(files, |m| &m.tables);
        let figures = entries(files, |m| &m.figures);

        let mut campaign = Campaign::default();
        for ((section, _), n) in SECTIONS.iter().zip([
            split_entries.len(),
            preregs.len(),
            amendments.len(),
            invalidations.len(),
            artifacts.len(),
            sealed.len(),
            runs.len(),
            audits.len(),
            tables.len(),
            figures.len(),
        ]) {
            campaign.counts.insert((*section).to_owned(), n);
        }

        self.check_ids(&[
            ids_of(&split_entries, 0),
            ids_of(&preregs, 1),
            ids_of(&amendments, 2),
            ids_of(&invalidations, 3),
            ids_of(&artifacts, 4),
            ids_of(&sealed, 5),
            ids_of(&runs, 6),
            ids_of(&audits, 7),
            ids_of(&tables, 8),
            ids_of(&figures, 9),
        ]);
        self.check_root_config();
        self.check_release();

        // Splits.
        let inputs: Vec<SplitInput<'_>> = split_entries
            .iter()
            .map(|e| SplitInput {
                name: e.id,
                decl: e.decl,
                file: e.file,
            })
            .collect();
        for e in &split_entries {
            if let Some(f) = &e.decl.value.file {
                self.check_path(
                    &f.value,
                    e.file,
                    f.loc,
                    &format!("`file` of split `{}`", e.id.value),
                );
            }
        }
        let root = self.project.root.clone();
        let files = self.project.files.clone();
        let consulted = std::cell::RefCell::new(BTreeMap::new());
        let read = |p: &str| -> Result<String, String> {
            let result = files.read_to_string(&root, p);
            let state = match &result {
                Ok(t) => FileState::Content(blake3::hash(t.as_bytes()).to_hex().to_string()),
                Err(_) => FileState::Missing,
            };
            consulted.borrow_mut().insert(p.to_owned(), state);
            match result {
                Ok(t) => Ok(t),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    Err("no such file".to_owned())
                }
                Err(e) => Err(e.to_string()),
            }
        };
        let (split_values, split_diags) = splits::evaluate(&inputs, &read);
        self.consulted.extend(consulted.into_inner());
        self.diags.extend(split_diags);
        campaign.splits = split_values;

        let prereg_ids: BTreeMap<&str, &Entry<'_, _>> =
            preregs.iter().map(|e| (e.id.value.as_str(), e)).collect();
        let seal_ids: BTreeSet<&str> = sealed.iter().map(|e| e.id.value.as_str()).collect();

        // Preregistrations, seals and artifacts.
        self.check_preregs(&preregs);
        for e in &sealed {
            self.check_path(
                &e.decl.value.path.value,
                e.file,
                e.decl.value.path.loc,
                &format!("`path` of sealed file `{}`", e.id.value),
            );
        }
        let mut artifact_paths = BTreeMap::new();
        for e in &artifacts {
            let d = &e.decl.value;
            let what = format!("artifact `{}`", e.id.value);
            self.check_path(
                &d.path.value,
                e.file,
                d.path.loc,
                &format!("`path` of {what}"),
            );
            artifact_paths.insert(e.id.value.clone(), d.path.value.clone());
            self.check_status_prereg(&what, e.file, &d.status, d.prereg.as_ref(), &prereg_ids);
            self.check_seal_ref(&what, e.file, d.blind_to.as_ref(), &seal_ids);
        }

        // Runs: expand, render outputs, then dependencies and commands.
        // `freeze_seed` reads the ledger (which is then consulted: a freeze changes the
        // command it renders).
        let freezes = if runs
            .iter()
            .any(|e| e.decl.value.cmd.value.contains("freeze_seed"))
        {
            self.read_ledger_freezes()
        } else {
            BTreeMap::new()
        };
        let mut templates = Templates::new(Shared {
            splits: campaign.splits.keys().cloned().collect(),
            artifacts: artifact_paths,
            preregs: prereg_ids.keys().map(|k| (*k).to_owned()).collect(),
            freezes,
            ..Shared::default()
        });
        let mut stages: Vec<Stage> = Vec::new();
        let run_decls = self.expand_runs(&runs, &prereg_ids, &seal_ids, &mut stages);
        self.render_runs(&runs, &run_decls, &mut templates, &mut stages);

        // Audits and tables.
        let audit_range = self.expand_audits(&audits, &mut stages);
        self.resolve_audits(&audits, &audit_range, &templates, &mut stages);
        // Every audit a prediction rule reads: a table showing `predictions` reads them too.
        let mut rule_audits = BTreeSet::new();
        for e in &preregs {
            for (_, p) in e.decl.value.predictions.iter() {
                if let Some(r) = &p.value.rule {
                    rule_audits.extend(audit_refs(&r.value).into_iter().map(str::to_owned));
                }
            }
        }
        for e in &amendments {
            for (_, p) in e.decl.value.predictions.iter() {
                if let Some(r) = &p.value.rule {
                    rule_audits.extend(audit_refs(&r.value).into_iter().map(str::to_owned));
                }
            }
        }
        self.expand_tables(&tables, false, &templates, &rule_audits, &mut stages);
        self.expand_tables(&figures, true, &templates, &rule_audits, &mut stages);
        internal_stages(&mut stages);

        for e in &preregs {
            if let Some(plan) = &e.decl.value.plan {
                self.check_plan(
                    plan,
                    e.file,
                    &format!("preregistration `{}`", e.id.value),
                    &stages,
                );
            }
        }
        self.check_prediction_rules(&preregs, &amendments, &stages);

        self.check_amendments(&amendments, &invalidations, &prereg_ids, &stages);

        self.check_outputs(&stages);
        campaign.decisions = decisions::decisions(
            &preregs,
            &amendments,
            &invalidations,
            &artifacts,
            &sealed,
            &runs,
            &audits,
            &stages,
        );
        campaign.stages = stages;
        if let Some(plan) = planner::plan(&campaign, &mut self.diags) {
            campaign.edges = plan.edges;
            campaign.order = plan.order;
        }
        campaign.consulted = std::mem::take(&mut self.consulted);
        campaign
    }

    fn select(
        &mut self,
        index: &StageIndex,
        sel: &Sp<String>,
        file: FileId,
        what: &str,
    ) -> Vec<usize> {
        let parsed = match Selector::parse(&sel.value) {
            Ok(p) => p,
            Err(msg) => {
                self.push(Diagnostic::at(format!("{msg} in {what}"), file, sel.loc));
                return Vec::new();
            }
        };
        match index.select(&parsed) {
            Ok(hits) => hits,
            Err(no) => {
                self.push(
                    Diagnostic::at(
                        format!("selector `{}` in {what} matches no run", sel.value),
                        file,
                        sel.loc,
                    )
                    .with_hint_opt(no.hint),
                );
                Vec::new()
            }
        }
    }

    fn check_ids(&mut self, groups: &[Vec<(&Sp<String>, FileId, usize)>]) {
        let mut seen: HashMap<&str, (FileId, Loc, usize)> = HashMap::new();
        for group in groups {
            for &(id, file, section) in group {
                let kind = SECTIONS[section].1;
                if !is_valid_id(&id.value) {
                    self.push(invalid_id(id, file, kind));
                    continue;
                }
                match seen.get(id.value.as_str()) {
                    Some(&(f0, l0, s0)) => {
                        let first = location(self.sources, f0, l0);
                        let d =
                            Diagnostic::at(format!("duplicate id `{}`", id.value), file, id.loc)
                                .with_note(format!(
                                    "first declared as {} {} at {first}",
                                    if SECTIONS[s0].1.starts_with(['a', 'e', 'i', 'o', 'u']) {
                                        "an"
                                    } else {
                                        "a"
                                    },
                                    SECTIONS[s0].1
                                ))
                                .with_hint(
                                    "ids are unique across the whole project; rename one of them",
                                );
                        self.push(d);
                    }
                    None => {
                        seen.insert(&id.value, (file, id.loc, section));
                    }
                }
            }
        }
    }

    fn check_id_chars(&mut self, id: &Sp<String>, file: FileId, kind: &str) {
        if !is_valid_id(&id.value) {
            self.push(invalid_id(id, file, kind));
        }
    }

    fn check_root_config(&mut self) {
        let config = &self.project.config;
        let file = self.project.config_file;
        for var in &config.env {
            let ok = !var.value.is_empty()
                && var
                    .value
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !var.value.starts_with(|c: char| c.is_ascii_digit());
            if !ok {
                self.push(
                    Diagnostic::at(
                        format!("invalid environment variable name `{}`", var.value),
                        file,
                        var.loc,
                    )
                    .with_hint("names are letters, digits and `_`, not starting with a digit"),
                );
            }
        }
        for tool in &config.tools {
            if tool.value.trim().is_empty() {
                self.push(Diagnostic::at("empty tool name", file, tool.loc));
            }
        }
        for (status, m) in &config.markers {
            // A marker follows a number: a digit in it would print another number.
            if m.chars().any(|c| c.is_ascii_digit()) {
                let name = serde_json::to_value(status)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_owned))
                    .unwrap_or_default();
                self.push(
                    Diagnostic::at(
                        format!("the marker of `{name}` contains a digit: `{m}`"),
                        file,
                        config.project.loc,
                    )
                    .with_hint("a marker is printed right after a number, so it must not hold digits (e.g. `$^\\dagger$`)"),
                );
            }
        }
        if config.markers.contains_key(&Status::Confirmatory) {
            let loc = config.project.loc;
            self.push(
                Diagnostic::at("`markers` gives a marker for `confirmatory`", file, loc)
                    .with_hint("confirmatory cells carry no marker; markers are for `amended`, `exploratory` and `invalidated`"),
            );
        }
        if config.project.value.trim().is_empty() {
            self.push(Diagnostic::at(
                "empty `project` name",
                file,
                config.project.loc,
            ));
        }
    }

    fn check_release(&mut self) {
        let mut first: Option<(FileId, Loc)> = None;
        for (file, m) in &self.project.manifests {
            if let Some(r) = &m.release {
                if let Some((f0, l0)) = first {
                    let at = location(self.sources, f0, l0);
                    self.push(
                        Diagnostic::at("a second `release` section", *file, r.loc)
                            .with_note(format!("the first is at {at}"))
                            .with_hint("a project has one release; merge them"),
                    );
                } else {
                    first = Some((*file, r.loc));
                }
                for g in r.value.include.iter().chain(&r.value.exclude) {
                    if let Err(e) = globset::Glob::new(&g.value) {
                        self.push(Diagnostic::at(
                            format!("invalid glob `{}` in `release`: {}", g.value, e.kind()),
                            *file,
                            g.loc,
                        ));
                    }
                }
            }
        }
    }

    /// A project path: relative, inside the root, not under `.dossier/`.
    fn check_path(&mut self, path: &str, file: FileId, loc: Loc, what: &str) -> bool {
        match path_problem(path) {
            None => true,
            Some((problem, hint)) => {
                self.push(
                    Diagnostic::at(format!("{what} `{path}` {problem}"), file, loc).with_hint(hint),
                );
                false
            }
        }
    }

    /// The freeze entries of the project's ledger ([`crate::project::template::freezes_of`]);
    /// the ledger is recorded as consulted.
    fn read_ledger_freezes(&mut self) -> BTreeMap<String, String> {
        const LEDGER: &str = "dossier.ledger";
        let text = self
            .project
            .files
            .read_to_string(&self.project.root, LEDGER);
        let state = match &text {
            Ok(t) => FileState::Content(blake3::hash(t.as_bytes()).to_hex().to_string()),
            Err(_) => FileState::Missing,
        };
        self.consulted.insert(LEDGER.to_owned(), state);
        text.map(|t| crate::project::template::freezes_of(&t))
            .unwrap_or_default()
    }

    fn check_existing_file(&mut self, path: &str, file: FileId, loc: Loc, what: &str) {
        if !self.check_path(path, file, loc, what) {
            return;
        }
        let present = self.project.files.is_file(&self.project.root, path);
        let state = if present {
            FileState::Present
        } else {
            FileState::Missing
        };
        self.consulted.entry(path.to_owned()).or_insert(state);
        if !present {
            self.push(
                Diagnostic::at(format!("{what} `{path}` does not exist"), file, loc)
                    .with_hint("paths are relative to the project root"),
            );
        }
    }

    fn check_date(&mut self, date: &Sp<String>, file: FileId, what: &str) {
        if !is_iso_date(&date.value) {
            self.push(
                Diagnostic::at(
                    format!("`date` of {what} is not a date: `{}`", date.value),
                    file,
                    date.loc,
                )
                .with_hint("write `YYYY-MM-DD`"),
            );
        }
    }

    /// Reports a reference to something nobody declared, suggesting the nearest name.
    fn unknown_ref<'k>(
        &mut self,
        kind: &str,
        r: &Sp<String>,
        file: FileId,
        context: &str,
        known: impl IntoIterator<Item = &'k str>,
    ) {
        self.push(
            Diagnostic::at(
                format!("unknown {kind} `{}` in {context}", r.value),
                file,
                r.loc,
            )
            .with_hint_opt(did_you_mean(&r.value, known)),
        );
    }

    fn check_status_prereg(
        &mut self,
        what: &str,
        file: FileId,
        status: &Sp<DeclaredStatus>,
        prereg: Option<&Sp<String>>,
        preregs: &BTreeMap<&str, &Entry<'_, crate::project::manifest::PreregDecl>>,
    ) {
        match prereg {
            None if status.value == DeclaredStatus::Confirmatory => self.push(
                Diagnostic::at(
                    format!("confirmatory {what} has no `prereg`"),
                    file,
                    status.loc,
                )
                .with_hint(
                    "name the preregistration that governs it, or declare `status: exploratory`",
                ),
            ),
            Some(p) if !preregs.contains_key(p.value.as_str()) => {
                self.unknown_ref("preregistration", p, file, what, preregs.keys().copied())
            }
            _ => {}
        }
    }

    fn check_seal_ref(
        &mut self,
        what: &str,
        file: FileId,
        seal: Option<&Sp<String>>,
        seals: &BTreeSet<&str>,
    ) {
        if let Some(s) = seal
            && !seals.contains(s.value.as_str())
        {
            let context = format!("`blind_to` of {what}");
            self.unknown_ref("sealed file", s, file, &context, seals.iter().copied());
        }
    }

    /// Output paths: safe, and declared by one stage only.
    fn check_outputs(&mut self, stages: &[Stage]) {
        let mut owner: HashMap<String, (usize, &str)> = HashMap::new();
        let mut reported = BTreeSet::new();
        for (i, s) in stages.iter().enumerate() {
            for (name, path) in &s.outs {
                let loc = s.out_locs.get(name).copied().unwrap_or(s.loc);
                if let Some((problem, hint)) = path_problem(path) {
                    if reported.insert((s.decl.clone(), name.clone())) {
                        self.push(
                            Diagnostic::at(
                                format!(
                                    "output `{name}` of {} `{}` is `{path}`, which {problem}",
                                    s.kind().as_str(),
                                    s.id
                                ),
                                s.file,
                                loc,
                            )
                            .with_hint(hint),
                        );
                    }
                    continue;
                }
                let key = normalize(path);
                match owner.get(&key) {
                    Some(&(j, _)) if j != i => {
                        let other = &stages[j];
                        let first_loc =
                            other.out_locs.values().next().copied().unwrap_or(other.loc);
                        let at = location(self.sources, other.file, first_loc);
                        self.push(
                            Diagnostic::at(format!("output `{path}` is declared by both `{}` and `{}`", other.id, s.id), s.file, loc)
                                .with_note(format!("`{}` declares it at {at}", other.id))
                                .with_hint("each output has exactly one producer; include a matrix variable in the path"),
                        );
                    }
                    Some(_) => {
                        self.push(Diagnostic::at(
                            format!("`{}` declares output `{path}` twice", s.id),
                            s.file,
                            loc,
                        ));
                    }
                    None => {
                        owner.insert(key, (i, name.as_str()));
                    }
                }
            }
        }
    }
}

fn ids_of<'a, T>(entries: &[Entry<'a, T>], section: usize) -> Vec<(&'a Sp<String>, FileId, usize)> {
    entries.iter().map(|e| (e.id, e.file, section)).collect()
}

fn invalid_id(id: &Sp<String>, file: FileId, kind: &str) -> Diagnostic {
    let lower = id.value.to_lowercase().replace([' ', '/'], "-");
    let hint = if is_valid_id(&lower) {
        format!("ids match `[a-z0-9][a-z0-9_.-]*`; e.g. `{lower}`")
    } else {
        "ids match `[a-z0-9][a-z0-9_.-]*`".to_owned()
    };
    Diagnostic::at(format!("invalid {kind} id `{}`", id.value), file, id.loc).with_hint(hint)
}

fn new_stage(
    id: &Sp<String>,
    vars: &BTreeMap<String, MatrixValue>,
    work: Work,
    file: FileId,
    status: Option<DeclaredStatus>,
    prereg: Option<String>,
) -> Stage {
    Stage {
        id: stage_id(&id.value, vars),
        decl: id.value.clone(),
        work,
        vars: vars.clone(),
        file,
        loc: id.loc,
        status,
        prereg,
        deps: Vec::new(),
        outs: BTreeMap::new(),
        out_locs: BTreeMap::new(),
        after: BTreeSet::new(),
        splits: BTreeSet::new(),
        params: None,
        fields: BTreeMap::new(),
        blind_to: None,
        resources: None,
        globals: BTreeSet::new(),
        freeze_seeds: BTreeMap::new(),
    }
}

fn matrix_keys(m: Option<&Sp<crate::project::manifest::Matrix>>) -> Vec<&str> {
    m.map(|m| m.value.iter().map(|(k, _)| k.value.as_str()).collect())
        .unwrap_or_default()
}

/// The render context of a stage.
fn context(
    vars: &BTreeMap<String, MatrixValue>,
    params: Option<&Value>,
    outs: Option<&Value>,
    deps: Option<&Value>,
) -> Value {
    let mut ctx: BTreeMap<&str, Value> = BTreeMap::new();
    for (k, v) in vars {
        let value = match v {
            MatrixValue::Int(i) => Value::from(*i),
            MatrixValue::Str(s) => Value::from(s.as_str()),
        };
        ctx.insert(k, value);
    }
    ctx.insert(
        "params",
        params
            .cloned()
            .unwrap_or_else(|| Value::from(BTreeMap::<String, Value>::new())),
    );
    if let Some(o) = outs {
        ctx.insert("outs", o.clone());
    }
    if let Some(d) = deps {
        ctx.insert("deps", d.clone());
    }
    Value::from(
        ctx.into_iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect::<BTreeMap<String, Value>>(),
    )
}

/// Reports the first rendering failure of a declaration field, with how many expansions share it.
#[derive(Default)]
struct FirstFailure {
    first: Option<Diagnostic>,
    more: usize,
    first_stage: String,
    last_stage: String,
}

impl FirstFailure {
    /// Records `d`, raised while rendering `stage`; stages are counted once however many of
    /// their fields fail.
    fn first(&mut self, _v: &mut Validator<'_>, d: Diagnostic, stage: &str) {
        if self.first.is_none() {
            self.first = Some(d);
            self.first_stage = stage.to_owned();
            self.last_stage = stage.to_owned();
        } else if self.last_stage != stage {
            self.more += 1;
            self.last_stage = stage.to_owned();
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        v: &mut Validator<'_>,
        templates: &Templates,
        err: &minijinja::Error,
        text: &Sp<String>,
        file: FileId,
        what: &str,
        stage: &str,
    ) {
        let log = templates.take_log();
        let d = match log.error {
            Some(fe) if fe.cascade => return,
            Some(fe) => {
                let loc = locate(v.sources, file, text.loc, &fe.needle);
                Diagnostic::at(format!("{what}: {}", fe.message), file, loc).with_hint_opt(fe.hint)
            }
            None => {
                let needle = err
                    .range()
                    .and_then(|r| text.value.get(r))
                    .unwrap_or("")
                    .to_owned();
                let loc = locate(v.sources, file, text.loc, &needle);
                let detail = match err.kind() {
                    minijinja::ErrorKind::UndefinedError => "undefined value".to_owned(),
                    _ => err
                        .detail()
                        .map_or_else(|| err.kind().to_string(), str::to_owned),
                };
                Diagnostic::at(format!("template error in {what}: {detail}"), file, loc)
            }
        };
        self.first(v, d, stage);
    }

    /// Reports what was recorded; `true` when nothing failed.
    fn finish(self, v: &mut Validator<'_>) -> bool {
        match self.first {
            None => true,
            Some(mut d) => {
                if self.more > 0 || !self.first_stage.contains('@') {
                    if self.first_stage.contains('@') {
                        d = d.with_note(format!(
                            "first seen rendering `{}`; {} more expansion{} fail the same way",
                            self.first_stage,
                            self.more,
                            if self.more == 1 { "" } else { "s" }
                        ));
                    }
                } else {
                    d = d.with_note(format!("while rendering `{}`", self.first_stage));
                }
                v.push(d);
                false
            }
        }
    }
}

/// The location of `needle` inside the scalar at `loc` (the first occurrence at or after it),
/// or `loc` itself when it can't be found.
fn locate(sources: &SourceMap, file: FileId, loc: Loc, needle: &str) -> Loc {
    if needle.is_empty() {
        return loc;
    }
    let text = &sources.get(file).text;
    let start = (loc.offset as usize).min(text.len());
    let window_end = if loc.len > 0 {
        (start + loc.len as usize + needle.len()).min(text.len())
    } else {
        (start + 4096).min(text.len())
    };
    let Some(window) = text.get(start..window_end) else {
        return loc;
    };
    let Some(pos) = find_word(window, needle) else {
        return loc;
    };
    let abs = start + pos;
    let before = &text[..abs];
    let line = before.matches('\n').count() as u32 + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = text[line_start..abs].chars().count() as u32 + 1;
    Loc {
        line,
        col,
        offset: abs as u32,
        len: needle.len() as u32,
    }
}

/// Audit name (expanded id, or declaration) → its kind.
fn audit_kinds(stages: &[Stage]) -> HashMap<&str, &str> {
    let mut out = HashMap::new();
    for s in stages.iter() {
        let Some(kind) = s.audit_kind() else { continue };
        let kind = kind.name();
        out.insert(s.id.as_str(), kind);
        out.insert(s.decl.as_str(), kind);
    }
    out
}

/// A field read from a literal audit that its kind's result does not have.
struct UnknownField {
    name: String,
    at: crate::project::reads::At,
    message: String,
    hint: String,
}

/// Checks `read` against the result fields of its audit's kind (`None`: fine, or nothing to
/// check: an undeclared audit is reported elsewhere).
fn unknown_field(
    kinds: &HashMap<&str, &str>,
    read: &crate::project::reads::FieldRead,
) -> Option<UnknownField> {
    let spec = kinds::kind(kinds.get(read.audit.as_str())?)?;
    let path: Vec<Option<&str>> = read
        .path
        .iter()
        .map(|s| match s {
            crate::project::reads::Step::Name(n, _) => Some(n.as_str()),
            crate::project::reads::Step::Dynamic => None,
        })
        .collect();
    let err = kinds::check_result_path(spec, &path).err()?;
    let crate::project::reads::Step::Name(name, at) = &read.path[err.at] else {
        return None;
    };
    let shown: Vec<String> = read.path[..=err.at]
        .iter()
        .map(|s| match s {
            crate::project::reads::Step::Name(n, _) => n.clone(),
            crate::project::reads::Step::Dynamic => "*".to_owned(),
        })
        .collect();
    let hint = did_you_mean(name, err.expected.iter().copied()).unwrap_or_else(|| {
        format!(
            "a `{}` result has {}",
            spec.name,
            name_list(err.expected.iter().copied(), 12)
        )
    });
    Some(UnknownField {
        name: name.clone(),
        at: *at,
        message: format!(
            "`{}` of audit `{}`, which a `{}` result does not have",
            shown.join("."),
            read.audit,
            spec.name
        ),
        hint,
    })
}

/// The position in `file` of byte range `at` of the string `value` that starts at `loc` (a
/// YAML scalar, plain or quoted); found by searching for `needle` when escapes make the
/// offsets differ.
fn loc_in_value(
    sources: &SourceMap,
    file: FileId,
    loc: Loc,
    value: &str,
    at: crate::project::reads::At,
    needle: &str,
) -> Loc {
    let text = &sources.get(file).text;
    let start = (loc.offset as usize).min(text.len());
    let rest = &text[start..];
    let base = if rest.starts_with(value) {
        Some(start)
    } else if (rest.starts_with('"') || rest.starts_with('\'')) && rest[1..].starts_with(value) {
        Some(start + 1)
    } else {
        None
    };
    let Some(abs) = base
        .map(|b| b + at.offset)
        .filter(|&a| text.get(a..a + needle.len()) == Some(needle))
    else {
        return locate(sources, file, loc, needle);
    };
    let before = &text[..abs];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    Loc {
        line: before.matches('\n').count() as u32 + 1,
        col: text[line_start..abs].chars().count() as u32 + 1,
        offset: abs as u32,
        len: needle.len() as u32,
    }
}

/// The first occurrence of `needle` in `hay` not inside a longer identifier.
fn find_word(hay: &str, needle: &str) -> Option<usize> {
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut from = 0;
    while let Some(p) = hay[from..].find(needle) {
        let at = from + p;
        let before_ok = hay[..at].chars().next_back().is_none_or(|c| !is_ident(c));
        let after_ok = hay[at + needle.len()..]
            .chars()
            .next()
            .is_none_or(|c| !is_ident(c));
        let needle_ident = needle.chars().all(is_ident);
        if !needle_ident || (before_ok && after_ok) {
            return Some(at);
        }
        from = at + needle.len().max(1);
    }
    None
}

/// Why `path` is not a valid project path, with a hint; `None` when it is.
fn path_problem(path: &str) -> Option<(&'static str, &'static str)> {
    let p = Path::new(path);
    if path.is_empty() {
        return Some(("is empty", "give a path relative to the project root"));
    }
    if p.is_absolute() || path.starts_with('/') || path.starts_with('\\') {
        return Some((
            "is absolute",
            "paths are relative to the project root, so a fresh clone finds them",
        ));
    }
    let mut depth = 0i32;
    for c in p.components() {
        match c {
            Component::ParentDir => {
                depth -= 1;
                if depth < 0 {
                    return Some((
                        "escapes the project root",
                        "keep every path inside the project",
                    ));
                }
            }
            Component::Normal(_) => depth += 1,
            _ => {}
        }
    }
    let norm = normalize(path);
    if norm == ".dossier" || norm.starts_with(".dossier/") {
        return Some((
            "lies in `.dossier/`",
            "`.dossier/` is dossier's own cache; put outputs elsewhere",
        ));
    }
    None
}

fn is_iso_date(s: &str) -> bool {
    let b = s.as_bytes();
    if b.len() != 10 || b[4] != b'-' || b[7] != b'-' {
        return false;
    }
    let num = |r: std::ops::Range<usize>| s.get(r).and_then(|x| x.parse::<u32>().ok());
    let (Some(y), Some(m), Some(d)) = (num(0..4), num(5..7), num(8..10)) else {
        return false;
    };
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let days = match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if leap => 29,
        2 => 28,
        _ => return false,
    };
    (1..=days).contains(&d)
}

/// The audit ids an expression reads as `audits["ID"]` or `audits['ID']`.
pub fn audit_refs(expr: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = expr;
    while let Some(p) = rest.find("audits[") {
        rest = &rest[p + "audits[".len()..];
        let trimmed = rest.trim_start();
        let Some(q) = trimmed.chars().next().filter(|c| *c == '"' || *c == '\'') else {
            continue;
        };
        let body = &trimmed[1..];
        if let Some(end) = body.find(q) {
            out.push(&body[..end]);
        }
    }
    out
}

fn collect_strings(v: &serde_json::Value, f: &mut impl FnMut(&str)) {
    match v {
        serde_json::Value::String(s) => f(s),
        serde_json::Value::Array(items) => items.iter().for_each(|i| collect_strings(i, f)),
        serde_json::Value::Object(m) => m.values().for_each(|i| collect_strings(i, f)),
        _ => {}
    }
}

/// Audits and tables are computed by dossier itself: each gets its command line (what records
/// show and keys hash, with dossier's version, since the numbers are its code's), its
/// parameters, its result outputs, and a dependency on every audit result it reads.
fn internal_stages(stages: &mut [Stage]) {
    let results: Vec<Option<String>> = stages
        .iter()
        .map(|s| {
            (s.kind() == StageKind::Audit)
                .then(|| crate::project::campaign::audit_result_path(&s.id))
        })
        .collect();
    // Audits that expressions name (`derive`'s `expr`, `conformal`'s `coordinates`) are
    // inputs too: by expanded id, or by a declaration's single expansion.
    let mut by_name: HashMap<&str, Vec<usize>> = HashMap::new();
    for (i, s) in stages.iter().enumerate() {
        if s.kind() == StageKind::Audit {
            by_name.entry(s.id.as_str()).or_default().push(i);
            if s.id != s.decl {
                by_name.entry(s.decl.as_str()).or_default().push(i);
            }
        }
    }
    let named: Vec<Vec<usize>> = stages
        .iter()
        .map(|s| {
            let exprs = ["expr", "coordinates"]
                .iter()
                .filter_map(|f| s.fields.get(*f))
                .flat_map(|v| match v {
                    serde_json::Value::String(x) => vec![x.clone()],
                    serde_json::Value::Array(xs) => xs
                        .iter()
                        .filter_map(|x| x.as_str().map(str::to_owned))
                        .collect(),
                    _ => Vec::new(),
                })
                .collect::<Vec<_>>();
            exprs
                .iter()
                .flat_map(|e| {
                    audit_refs(e)
                        .into_iter()
                        .map(str::to_owned)
                        .collect::<Vec<_>>()
                })
                .filter_map(|n| {
                    by_name
                        .get(n.as_str())
                        .filter(|v| v.len() == 1)
                        .map(|v| v[0])
                })
                .collect()
        })
        .collect();
    for (i, s) in stages.iter_mut().enumerate() {
        if s.kind() == StageKind::Audit {
            s.after.extend(named[i].iter().copied().filter(|&j| j != i));
        }
    }
    for s in stages.iter_mut() {
        match s.kind() {
            StageKind::Run => continue,
            StageKind::Audit => {
                s.params = Some(serde_json::Value::Object(
                    s.fields
                        .iter()
                        .map(|(k, v)| (k.clone(), v.clone()))
                        .collect(),
                ));
                s.outs.insert(
                    "result".to_owned(),
                    crate::project::campaign::audit_result_path(&s.id),
                );
            }
            StageKind::Table | StageKind::Figure => {
                let template = s.template().unwrap_or_default().to_owned();
                s.params = Some(serde_json::Value::Object(
                    s.fields
                        .iter()
                        .map(|(k, v)| (k.clone(), v.clone()))
                        .collect(),
                ));
                match crate::project::builtins::builtin(&template) {
                    // A built-in template's text is part of the key (it can change with a
                    // rebuild of dossier that keeps its version).
                    Some(source) => {
                        if let Some(serde_json::Value::Object(params)) = &mut s.params {
                            params.insert(
                                "template_sha256".to_owned(),
                                serde_json::json!(crate::base::canonical::sha256_hex(
                                    source.as_bytes()
                                )),
                            );
                        }
                    }
                    None => s.deps.push(template.clone()),
                }
                if let Some(tex) = s.outs.get("tex").cloned() {
                    s.outs.insert("sidecar".to_owned(), format!("{tex}.json"));
                    if let Some(loc) = s.out_locs.get("tex").copied() {
                        s.out_locs.insert("sidecar".to_owned(), loc);
                    }
                }
            }
        }
        let mut deps: BTreeSet<String> = s.deps.iter().cloned().collect();
        for &j in &s.after {
            if let Some(r) = &results[j] {
                deps.insert(r.clone());
            }
        }
        s.deps = deps.into_iter().collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths() {
        assert!(path_problem("runs/a.json").is_none());
        assert!(path_problem("runs/../a.json").is_none());
        assert_eq!(path_problem("/tmp/a").unwrap().0, "is absolute");
        assert_eq!(path_problem("../a").unwrap().0, "escapes the project root");
        assert_eq!(
            path_problem("a/../../b").unwrap().0,
            "escapes the project root"
        );
        assert_eq!(path_problem(".dossier/x").unwrap().0, "lies in `.dossier/`");
        assert_eq!(
            path_problem("./.dossier/x").unwrap().0,
            "lies in `.dossier/`"
        );
        assert_eq!(normalize("a/./b/../c/"), "a/c");
    }

    #[test]
    fn dates() {
        assert!(is_iso_date("2024-02-29"));
        assert!(!is_iso_date("2023-02-29"));
        assert!(!is_iso_date("2024-13-01"));
        assert!(!is_iso_date("24-01-01"));
    }

    #[test]
    fn audit_references() {
        assert_eq!(
            audit_refs("audits[\"a\"].p < 0.05 and audits[ 'b@k=1' ].gap >= 10"),
            ["a", "b@k=1"]
        );
        assert!(audit_refs("audits[x]").is_empty());
    }

    #[test]
    fn words() {
        assert_eq!(find_word("{{ seeds }} {{ seed }}", "seed"), Some(15));
        assert_eq!(find_word("abc", "x"), None);
    }
}
