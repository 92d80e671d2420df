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

use crate::audit_kind::{self, FieldType};
use crate::campaign::{Campaign, Stage, StageKind};
use crate::diagnostic::{Diagnostic, did_you_mean, location, name_list};
use crate::ids::{is_valid_id, stage_id};
use crate::loader::Project;
use crate::manifest::{
    AmendedPredictionStatus, AuditDecl, DeclaredStatus, ManifestFile, MatrixValue, Node, RunDecl,
    Status, TableDecl,
};
use crate::matrix;
use crate::planner;
use crate::selector::{Selector, StageIndex};
use crate::source::{FileId, Loc, SourceMap, Sp};
use crate::splits::{self, SplitInput};
use crate::template::{self, RunOutputs, Scope, Shared, Templates};

/// A declaration with its id and file.
struct Entry<'a, T> {
    id: &'a Sp<String>,
    decl: &'a Sp<T>,
    file: FileId,
}

/// The sections in the order their ids are registered (and reported).
const SECTIONS: [(&str, &str); 9] = [
    ("splits", "split"),
    ("preregistrations", "preregistration"),
    ("amendments", "amendment"),
    ("invalidations", "invalidation"),
    ("artifacts", "artifact"),
    ("sealed", "sealed file"),
    ("runs", "run"),
    ("audits", "audit"),
    ("tables", "table"),
];

struct Validator<'a> {
    project: &'a Project,
    sources: &'a SourceMap,
    diags: Vec<Diagnostic>,
}

/// Validates `project`; the campaign is returned only when no problem was found.
pub fn validate(project: &Project, sources: &SourceMap) -> (Option<Campaign>, Vec<Diagnostic>) {
    let mut v = Validator {
        project,
        sources,
        diags: Vec::new(),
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
    section: impl Fn(&'a ManifestFile) -> &'a crate::manifest::Decls<Sp<T>>,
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
        ]) {
            campaign.counts.insert(section, n);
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
        let read = move |p: &str| -> Result<String, String> {
            match std::fs::read_to_string(root.join(p)) {
                Ok(t) => Ok(t),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    Err("no such file".to_owned())
                }
                Err(e) => Err(e.to_string()),
            }
        };
        let (split_values, split_diags) = splits::evaluate(&inputs, &read);
        self.diags.extend(split_diags);
        campaign.splits = split_values;

        let prereg_ids: BTreeMap<&str, &Entry<'_, _>> =
            preregs.iter().map(|e| (e.id.value.as_str(), e)).collect();
        let seal_ids: BTreeSet<&str> = sealed.iter().map(|e| e.id.value.as_str()).collect();

        // Preregistrations, seals and artifacts.
        let env_for_rules = minijinja::Environment::new();
        for e in &preregs {
            let d = &e.decl.value;
            let what = format!("preregistration `{}`", e.id.value);
            self.check_existing_file(
                &d.text.value,
                e.file,
                d.text.loc,
                &format!("`text` of {what}"),
            );
            for f in &d.files {
                self.check_existing_file(&f.value, e.file, f.loc, &format!("a file of {what}"));
            }
            for (pid, p) in d.predictions.iter() {
                self.check_id_chars(pid, e.file, "prediction");
                if let Some(rule) = &p.value.rule
                    && let Err(err) = env_for_rules.compile_expression(&rule.value)
                {
                    self.push(
                        Diagnostic::at(
                            format!(
                                "rule of prediction `{}` in {what} does not parse: {}",
                                pid.value,
                                err.detail().unwrap_or("syntax error")
                            ),
                            e.file,
                            rule.loc,
                        )
                        .with_hint(
                            "a rule is a minijinja expression, e.g. `audits[\"gate\"].p < 0.05`",
                        ),
                    );
                }
            }
        }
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
        let mut templates = Templates::new(Shared {
            splits: campaign.splits.keys().cloned().collect(),
            artifacts: artifact_paths,
            ..Shared::default()
        });
        let mut stages: Vec<Stage> = Vec::new();
        let run_decls = self.expand_runs(&runs, &prereg_ids, &seal_ids, &mut stages);
        self.render_runs(&runs, &run_decls, &mut templates, &mut stages);

        // Audits and tables.
        let audit_range = self.expand_audits(&audits, &mut stages);
        self.resolve_audits(&audits, &audit_range, &templates, &mut stages);
        self.expand_tables(&tables, &templates, &mut stages);

        // Rules name audits by id: each must exist.
        let audit_names: BTreeSet<&str> = stages
            .iter()
            .filter(|s| s.kind == StageKind::Audit)
            .flat_map(|s| [s.id.as_str(), s.decl.as_str()])
            .collect();
        for e in &preregs {
            for (pid, p) in e.decl.value.predictions.iter() {
                let Some(rule) = &p.value.rule else { continue };
                for name in audit_refs(&rule.value) {
                    if !audit_names.contains(name) {
                        let loc = locate(self.sources, e.file, rule.loc, name);
                        self.push(
                            Diagnostic::at(
                                format!(
                                    "rule of prediction `{}` reads audit `{name}`, which is not declared",
                                    pid.value
                                ),
                                e.file,
                                loc,
                            )
                            .with_hint_opt(did_you_mean(name, audit_names.iter().copied())),
                        );
                    }
                }
            }
        }

        // Amendments and invalidations select runs.
        let mut run_index = StageIndex::default();
        let mut run_stage = Vec::new();
        for (i, s) in stages.iter().enumerate() {
            if s.kind == StageKind::Run {
                run_index.push(&s.decl, s.vars.clone());
                run_stage.push(i);
            }
        }
        for e in &amendments {
            let d = &e.decl.value;
            let what = format!("amendment `{}`", e.id.value);
            self.check_date(&d.date, e.file, &what);
            let prereg = prereg_ids.get(d.amends.value.as_str());
            if prereg.is_none() {
                self.unknown_ref(
                    "preregistration",
                    &d.amends,
                    e.file,
                    &what,
                    prereg_ids.keys().copied(),
                );
            }
            if let Some(t) = &d.text {
                self.check_existing_file(&t.value, e.file, t.loc, &format!("`text` of {what}"));
            }
            for sel in &d.affects {
                for i in self.select(&run_index, sel, e.file, &what) {
                    let s = &stages[run_stage[i]];
                    if prereg.is_some() && s.prereg.as_deref() != Some(d.amends.value.as_str()) {
                        let governed = s
                            .prereg
                            .as_ref()
                            .map_or("no preregistration".to_owned(), |p| format!("`{p}`"));
                        self.push(
                            Diagnostic::at(
                                format!(
                                    "{what} amends `{}` but affects run `{}`, which is governed by {governed}",
                                    d.amends.value, s.id
                                ),
                                e.file,
                                sel.loc,
                            )
                            .with_hint("an amendment affects only runs of the preregistration it amends"),
                        );
                        break;
                    }
                }
            }
            if let Some(p) = prereg {
                for (pid, ap) in d.predictions.iter() {
                    if p.decl.value.predictions.get(&pid.value).is_none() {
                        let names = p
                            .decl
                            .value
                            .predictions
                            .iter()
                            .map(|(k, _)| k.value.as_str());
                        self.push(
                            Diagnostic::at(
                                format!(
                                    "{what} names prediction `{}`, which `{}` does not declare",
                                    pid.value, d.amends.value
                                ),
                                e.file,
                                pid.loc,
                            )
                            .with_hint_opt(did_you_mean(&pid.value, names)),
                        );
                    }
                    let ap = &ap.value;
                    match &ap.status {
                        Some(st) if st.value == AmendedPredictionStatus::NotApplicable && ap.reason.is_none() => {
                                self.push(Diagnostic::at(
                                    format!("prediction `{}` of {what} is `not_applicable` without a `reason`", pid.value),
                                    e.file,
                                    st.loc,
                                ));
                        }
                        Some(st) if st.value == AmendedPredictionStatus::NotApplicable => {}
                        _ if ap.text.is_none() => self.push(
                            Diagnostic::at(
                                format!("prediction `{}` of {what} neither replaces the text nor is `not_applicable`", pid.value),
                                e.file,
                                pid.loc,
                            )
                            .with_hint("give `{status: not_applicable, reason}` or a replacement `{text, rule}`"),
                        ),
                        _ => {}
                    }
                }
            }
        }
        for e in &invalidations {
            let d = &e.decl.value;
            let what = format!("invalidation `{}`", e.id.value);
            self.check_date(&d.date, e.file, &what);
            for sel in &d.runs {
                self.select(&run_index, sel, e.file, &what);
            }
        }

        self.check_outputs(&stages);
        campaign.stages = stages;
        if let Some(plan) = planner::plan(&campaign.stages, &mut self.diags) {
            campaign.edges = plan.edges;
            campaign.order = plan.order;
        }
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
                                    "first declared as a {} at {first}",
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

    fn check_existing_file(&mut self, path: &str, file: FileId, loc: Loc, what: &str) {
        if self.check_path(path, file, loc, what) && !self.project.root.join(path).is_file() {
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
        preregs: &BTreeMap<&str, &Entry<'_, crate::manifest::PreregDecl>>,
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

    /// Expands every run; returns, per run declaration, the range of its stages (or `None` when
    /// the declaration has a problem that stops expansion).
    fn expand_runs(
        &mut self,
        runs: &[Entry<'_, RunDecl>],
        preregs: &BTreeMap<&str, &Entry<'_, crate::manifest::PreregDecl>>,
        seals: &BTreeSet<&str>,
        stages: &mut Vec<Stage>,
    ) -> Vec<Option<std::ops::Range<usize>>> {
        let mut ranges = Vec::with_capacity(runs.len());
        for e in runs {
            let d = &e.decl.value;
            let what = format!("run `{}`", e.id.value);
            self.check_status_prereg(&what, e.file, &d.status, d.prereg.as_ref(), preregs);
            self.check_seal_ref(&what, e.file, d.blind_to.as_ref(), seals);
            for (name, _) in d.outs.iter() {
                self.check_id_chars(name, e.file, "output name");
            }
            let Some(expansions) =
                matrix::expand(d.matrix.as_ref(), &what, e.file, &mut self.diags)
            else {
                ranges.push(None);
                continue;
            };
            let start = stages.len();
            for vars in expansions {
                stages.push(new_stage(
                    e.id,
                    &vars,
                    StageKind::Run,
                    e.file,
                    Some(d.status.value),
                    d.prereg.as_ref().map(|p| p.value.clone()),
                ));
            }
            ranges.push(Some(start..stages.len()));
        }
        ranges
    }

    fn render_runs(
        &mut self,
        runs: &[Entry<'_, RunDecl>],
        ranges: &[Option<std::ops::Range<usize>>],
        templates: &mut Templates,
        stages: &mut [Stage],
    ) {
        // Pass 1: outputs, which `out()` of any other stage may name.
        let mut ok_decls = vec![false; runs.len()];
        for (k, e) in runs.iter().enumerate() {
            let Some(range) = ranges[k].clone() else {
                continue;
            };
            let d = &e.decl.value;
            let what = format!("run `{}`", e.id.value);
            let vars = matrix_keys(d.matrix.as_ref());
            let params = d.params.as_ref().map(|p| &p.value);
            let mut ok = true;
            let mut compiled = Vec::new();
            for (name, path) in d.outs.iter() {
                match self.compile(
                    templates,
                    path,
                    e.file,
                    &what,
                    &vars,
                    params,
                    &[],
                    Scope::Outs,
                ) {
                    Some(t) => compiled.push((name, path, t)),
                    None => ok = false,
                }
            }
            if !ok {
                continue;
            }
            let params_value = params.map(|p| Value::from(minijinja::value::Serde(p)));
            let mut failures = FirstFailure::default();
            for stage in &mut stages[range] {
                let ctx = context(&stage.vars, params_value.as_ref(), None, None);
                for (name, path, t) in &compiled {
                    templates.take_log();
                    match t.render(&ctx) {
                        Ok(rendered) => {
                            let log = templates.take_log();
                            stage.splits.extend(log.splits);
                            stage.outs.insert(name.value.clone(), rendered);
                            stage.out_locs.insert(name.value.clone(), path.loc);
                        }
                        Err(err) => {
                            failures.record(self, templates, &err, path, e.file, &what, &stage.id)
                        }
                    }
                }
            }
            ok_decls[k] = failures.finish(self);
        }
        let mut outputs = RunOutputs::default();
        for (k, range) in ranges.iter().enumerate() {
            let Some(range) = range.clone() else { continue };
            for i in range {
                let s = &stages[i];
                outputs.index.push(&s.decl, s.vars.clone());
                outputs.stages.push((s.id.clone(), s.outs.clone()));
                outputs.stage_of.push(i);
                // A run whose outputs did not render was reported already; what reads it
                // is not reported again.
                outputs.broken.push(!ok_decls[k]);
            }
        }
        templates.with_shared(|sh| sh.runs = Some(outputs));

        // Pass 2: dependencies, then the command.
        for (k, e) in runs.iter().enumerate() {
            let Some(range) = ranges[k].clone() else {
                continue;
            };
            if !ok_decls[k] {
                continue;
            }
            let d = &e.decl.value;
            let what = format!("run `{}`", e.id.value);
            let vars = matrix_keys(d.matrix.as_ref());
            let params = d.params.as_ref().map(|p| &p.value);
            let out_names: Vec<&str> = d.outs.iter().map(|(n, _)| n.value.as_str()).collect();
            let mut compiled_deps = Vec::new();
            let mut ok = true;
            for dep in &d.deps {
                match self.compile(
                    templates,
                    dep,
                    e.file,
                    &what,
                    &vars,
                    params,
                    &out_names,
                    Scope::Deps,
                ) {
                    Some(t) => compiled_deps.push((dep, t)),
                    None => ok = false,
                }
            }
            let cmd = self.compile(
                templates,
                &d.cmd,
                e.file,
                &what,
                &vars,
                params,
                &out_names,
                Scope::Full,
            );
            let (Some(cmd), true) = (cmd, ok) else {
                continue;
            };
            let params_value = params.map(|p| Value::from(minijinja::value::Serde(p)));
            let mut failures = FirstFailure::default();
            for stage in &mut stages[range] {
                let outs_value = Value::from(minijinja::value::Serde(&stage.outs));
                let ctx = context(&stage.vars, params_value.as_ref(), Some(&outs_value), None);
                let mut deps = Vec::new();
                let mut deps_ok = true;
                for (dep, t) in &compiled_deps {
                    templates.take_log();
                    match t.render(&ctx) {
                        Ok(rendered) => {
                            let log = templates.take_log();
                            stage.after.extend(log.outs);
                            stage.splits.extend(log.splits);
                            match shlex::split(&rendered) {
                                Some(words) if !words.is_empty() => deps.extend(words),
                                _ => deps.push(rendered),
                            }
                        }
                        Err(err) => {
                            deps_ok = false;
                            failures.record(self, templates, &err, dep, e.file, &what, &stage.id)
                        }
                    }
                }
                if !deps_ok {
                    // The command would only fail again on the missing `deps`.
                    continue;
                }
                let deps_value = Value::from(minijinja::value::Serde(&deps));
                let ctx = context(
                    &stage.vars,
                    params_value.as_ref(),
                    Some(&outs_value),
                    Some(&deps_value),
                );
                templates.take_log();
                match cmd.render(&ctx) {
                    Ok(rendered) => {
                        let log = templates.take_log();
                        stage.after.extend(log.outs);
                        stage.splits.extend(log.splits);
                        stage.cmd = Some(rendered);
                    }
                    Err(err) => {
                        failures.record(self, templates, &err, &d.cmd, e.file, &what, &stage.id)
                    }
                }
                stage.deps = deps;
            }
            failures.finish(self);
        }
    }

    /// Compiles one template field and checks the variables it uses.
    #[allow(clippy::too_many_arguments)]
    fn compile<'t>(
        &mut self,
        templates: &'t Templates,
        text: &'t Sp<String>,
        file: FileId,
        what: &str,
        vars: &[&str],
        params: Option<&serde_json::Map<String, serde_json::Value>>,
        outs: &[&str],
        scope: Scope,
    ) -> Option<minijinja::Template<'t, 't>> {
        let t = match templates.env.template_from_str(&text.value) {
            Ok(t) => t,
            Err(err) => {
                let needle = err
                    .range()
                    .and_then(|r| text.value.get(r))
                    .unwrap_or("")
                    .to_owned();
                let loc = locate(self.sources, file, text.loc, &needle);
                self.push(Diagnostic::at(
                    format!(
                        "template syntax error in {what}: {}",
                        err.detail().unwrap_or("invalid template")
                    ),
                    file,
                    loc,
                ));
                return None;
            }
        };
        let undefined = template::undefined_variables(&t, vars, params, outs, scope);
        if undefined.is_empty() {
            return Some(t);
        }
        for u in undefined {
            let loc = locate(self.sources, file, text.loc, &u.name);
            let (message, hint) = if u.path.contains('.') {
                let (head, _) = u.path.split_once('.').unwrap_or_default();
                (
                    format!("undefined template variable `{}` in {what}", u.path),
                    did_you_mean(&u.name, u.known.iter().map(String::as_str)).or_else(|| {
                        Some(format!(
                            "`{head}` has {}",
                            name_list(u.known.iter().map(String::as_str), 8)
                        ))
                    }),
                )
            } else {
                let hint =
                    did_you_mean(&u.name, u.known.iter().map(String::as_str)).or_else(|| {
                        Some(format!(
                            "variables here are {}",
                            name_list(u.known.iter().map(String::as_str), 12)
                        ))
                    });
                (
                    format!("undefined template variable `{}` in {what}", u.name),
                    hint,
                )
            };
            self.push(Diagnostic::at(message, file, loc).with_hint_opt(hint));
        }
        None
    }

    /// Expands every audit; returns the stage range of each declaration.
    fn expand_audits(
        &mut self,
        audits: &[Entry<'_, AuditDecl>],
        stages: &mut Vec<Stage>,
    ) -> Vec<Option<std::ops::Range<usize>>> {
        let mut ranges = Vec::new();
        for e in audits {
            let d = &e.decl.value;
            let what = format!("audit `{}`", e.id.value);
            let Some(spec) = audit_kind::kind(&d.kind.value) else {
                self.push(
                    Diagnostic::at(
                        format!("unknown audit kind `{}` in {what}", d.kind.value),
                        e.file,
                        d.kind.loc,
                    )
                    .with_hint(
                        did_you_mean(&d.kind.value, audit_kind::KINDS.iter().map(|k| k.name))
                            .unwrap_or_else(|| {
                                format!(
                                    "kinds are {}",
                                    name_list(audit_kind::KINDS.iter().map(|k| k.name), 20)
                                )
                            }),
                    ),
                );
                ranges.push(None);
                continue;
            };
            let mut ok = true;
            for (name, _) in &d.fields {
                if spec.field(&name.value).is_none() {
                    ok = false;
                    let names = spec.fields.iter().map(|f| f.name).chain(["kind", "matrix"]);
                    let hint = did_you_mean(&name.value, names).unwrap_or_else(|| {
                        format!(
                            "fields of `{}` are {}",
                            spec.name,
                            name_list(spec.fields.iter().map(|f| f.name), 12)
                        )
                    });
                    self.push(
                        Diagnostic::at(
                            format!(
                                "unknown field `{}` in {what} of kind `{}`",
                                name.value, spec.name
                            ),
                            e.file,
                            name.loc,
                        )
                        .with_hint(hint),
                    );
                }
            }
            for f in spec.fields.iter().filter(|f| f.required) {
                if !d.fields.iter().any(|(n, _)| n.value == f.name) {
                    ok = false;
                    self.push(
                        Diagnostic::at(
                            format!(
                                "missing field `{}` in {what} of kind `{}`",
                                f.name, spec.name
                            ),
                            e.file,
                            e.id.loc,
                        )
                        .with_hint(format!(
                            "`{}`: {} ({})",
                            f.name,
                            f.doc,
                            f.ty.describe()
                        )),
                    );
                }
            }
            let Some(expansions) =
                matrix::expand(d.matrix.as_ref(), &what, e.file, &mut self.diags)
            else {
                ranges.push(None);
                continue;
            };
            if !ok {
                ranges.push(None);
                continue;
            }
            let start = stages.len();
            for vars in expansions {
                let mut s = new_stage(e.id, &vars, StageKind::Audit, e.file, None, None);
                s.detail = Some(spec.name.to_owned());
                stages.push(s);
            }
            ranges.push(Some(start..stages.len()));
        }
        ranges
    }

    fn resolve_audits(
        &mut self,
        audits: &[Entry<'_, AuditDecl>],
        ranges: &[Option<std::ops::Range<usize>>],
        templates: &Templates,
        stages: &mut [Stage],
    ) {
        let mut index = StageIndex::default();
        let mut stage_of = Vec::new();
        for range in ranges.iter().flatten() {
            for i in range.clone() {
                index.push(&stages[i].decl, stages[i].vars.clone());
                stage_of.push(i);
            }
        }
        for (k, e) in audits.iter().enumerate() {
            let Some(range) = ranges[k].clone() else {
                continue;
            };
            let d = &e.decl.value;
            let Some(spec) = audit_kind::kind(&d.kind.value) else {
                continue;
            };
            let what = format!("audit `{}`", e.id.value);
            let vars = matrix_keys(d.matrix.as_ref());
            let mut failures = FirstFailure::default();
            for i in range {
                let ctx = context(&stages[i].vars, None, None, None);
                for (name, node) in &d.fields {
                    let Some(f) = spec.field(&name.value) else {
                        continue;
                    };
                    let resolved = self.resolve_field(
                        f.ty,
                        node,
                        e.file,
                        &what,
                        &name.value,
                        &vars,
                        &ctx,
                        templates,
                        &index,
                        &stage_of,
                        &mut stages[i],
                        &mut failures,
                    );
                    if let Some(v) = resolved {
                        stages[i].fields.insert(name.value.clone(), v);
                    }
                }
            }
            failures.finish(self);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn resolve_field(
        &mut self,
        ty: FieldType,
        node: &Sp<Node>,
        file: FileId,
        what: &str,
        field: &str,
        vars: &[&str],
        ctx: &Value,
        templates: &Templates,
        audits: &StageIndex,
        audit_stage: &[usize],
        stage: &mut Stage,
        failures: &mut FirstFailure,
    ) -> Option<serde_json::Value> {
        use serde_json::Value as J;
        let mismatch = |v: &mut Self| {
            v.push(Diagnostic::at(
                format!(
                    "`{field}` of {what} must be {}, found {}",
                    ty.describe(),
                    node.value.describe()
                ),
                file,
                node.loc,
            ));
            None
        };
        match ty {
            FieldType::Split => {
                let Node::Str(s) = &node.value else {
                    return mismatch(self);
                };
                let name =
                    self.render_str(s, node, file, what, vars, ctx, templates, stage, failures)?;
                let known = templates.with_shared(|sh| sh.splits.contains(&name));
                if !known {
                    let hint = templates.with_shared(|sh| {
                        did_you_mean(&name, sh.splits.iter().map(String::as_str))
                    });
                    failures.first(
                        self,
                        Diagnostic::at(
                            format!("unknown split `{name}` in `{field}` of {what}"),
                            file,
                            node.loc,
                        )
                        .with_hint_opt(hint),
                        &stage.id,
                    );
                    return None;
                }
                stage.splits.insert(name.clone());
                Some(J::String(name))
            }
            FieldType::Audit | FieldType::Audits => {
                let items: Vec<&Sp<Node>> = match (&node.value, ty) {
                    (Node::Str(_), FieldType::Audit) => vec![node],
                    (Node::Seq(items), FieldType::Audits) => items.iter().collect(),
                    _ => return mismatch(self),
                };
                let mut ids = Vec::new();
                for item in items {
                    let Node::Str(s) = &item.value else {
                        return mismatch(self);
                    };
                    let text = self
                        .render_str(s, item, file, what, vars, ctx, templates, stage, failures)?;
                    let sel = match Selector::parse(&text) {
                        Ok(sel) => sel,
                        Err(msg) => {
                            failures.first(
                                self,
                                Diagnostic::at(
                                    format!("{msg} in `{field}` of {what}"),
                                    file,
                                    item.loc,
                                ),
                                &stage.id,
                            );
                            return None;
                        }
                    };
                    match audits.select(&sel) {
                        Ok(hits) if hits.len() == 1 || sel.is_multi() => {
                            for h in hits {
                                stage.after.insert(audit_stage[h]);
                                ids.push(J::String(audits.stage_id(h)));
                            }
                        }
                        Ok(hits) => {
                            failures.first(
                                self,
                                Diagnostic::at(format!("`{text}` in `{field}` of {what} names {} audits", hits.len()), file, item.loc)
                                    .with_hint("name one expansion (`name@k=v`), or use a glob in a list field"),
                                &stage.id,
                            );
                            return None;
                        }
                        Err(no) => {
                            failures.first(
                                self,
                                Diagnostic::at(
                                    format!("`{text}` in `{field}` of {what} matches no audit"),
                                    file,
                                    item.loc,
                                )
                                .with_hint_opt(no.hint),
                                &stage.id,
                            );
                            return None;
                        }
                    }
                }
                Some(if ty == FieldType::Audit {
                    ids.swap_remove(0)
                } else {
                    J::Array(ids)
                })
            }
            FieldType::Source | FieldType::Sources => {
                let items: Vec<&Sp<Node>> = match &node.value {
                    Node::Str(_) => vec![node],
                    Node::Seq(items) if ty == FieldType::Sources && !items.is_empty() => {
                        items.iter().collect()
                    }
                    _ => return mismatch(self),
                };
                let mut paths = Vec::new();
                let mut multi = false;
                for item in items {
                    let Node::Str(s) = &item.value else {
                        return mismatch(self);
                    };
                    let t = s.trim();
                    if t.starts_with("out(") || t.starts_with("artifact(") {
                        let expr = match templates.env.compile_expression(t) {
                            Ok(x) => x,
                            Err(err) => {
                                self.push(Diagnostic::at(
                                    format!(
                                        "`{field}` of {what} does not parse: {}",
                                        err.detail().unwrap_or("syntax error")
                                    ),
                                    file,
                                    item.loc,
                                ));
                                return None;
                            }
                        };
                        templates.take_log();
                        match expr.eval(ctx) {
                            Ok(v) => {
                                let log = templates.take_log();
                                stage.after.extend(log.outs);
                                if v.kind() == minijinja::value::ValueKind::Seq {
                                    multi = true;
                                    for p in v.try_iter().into_iter().flatten() {
                                        paths.push(p.to_string());
                                    }
                                } else {
                                    paths.push(v.to_string());
                                }
                            }
                            Err(err) => {
                                let item_sp = Sp::new(t.to_owned(), item.loc);
                                failures
                                    .record(self, templates, &err, &item_sp, file, what, &stage.id);
                                return None;
                            }
                        }
                    } else {
                        let p = self.render_str(
                            s, item, file, what, vars, ctx, templates, stage, failures,
                        )?;
                        if !self.check_path(&p, file, item.loc, &format!("`{field}` of {what}")) {
                            return None;
                        }
                        paths.push(p);
                    }
                }
                if ty == FieldType::Source && (multi || paths.len() != 1) {
                    failures.first(
                        self,
                        Diagnostic::at(
                            format!(
                                "`{field}` of {what} must name one file, but names {}",
                                paths.len()
                            ),
                            file,
                            node.loc,
                        )
                        .with_hint("drop the glob from the selector, or name every matrix key"),
                        &stage.id,
                    );
                    return None;
                }
                stage.deps.extend(paths.iter().cloned());
                Some(if ty == FieldType::Source {
                    J::String(paths.swap_remove(0))
                } else {
                    J::Array(paths.into_iter().map(J::String).collect())
                })
            }
            FieldType::Count => match node.value {
                Node::Int(n) if n >= 0 => Some(J::from(n)),
                _ => mismatch(self),
            },
            FieldType::Number => match node.value {
                Node::Int(n) => Some(J::from(n)),
                Node::Float(x) => Some(J::from(x)),
                _ => mismatch(self),
            },
            FieldType::Level => {
                let x = match node.value {
                    Node::Float(x) => x,
                    Node::Int(n) => n as f64,
                    _ => return mismatch(self),
                };
                if x > 0.0 && x < 1.0 {
                    Some(J::from(x))
                } else {
                    mismatch(self)
                }
            }
            FieldType::Bool => match node.value {
                Node::Bool(b) => Some(J::Bool(b)),
                _ => mismatch(self),
            },
            FieldType::Horizon => match &node.value {
                Node::Seq(items) => match items.as_slice() {
                    [a, b] => match (&a.value, &b.value) {
                        (Node::Int(a), Node::Int(b)) if 0 <= *a && a < b => {
                            Some(J::from(vec![*a, *b]))
                        }
                        _ => mismatch(self),
                    },
                    _ => mismatch(self),
                },
                _ => mismatch(self),
            },
            FieldType::Bootstrap => {
                let Node::Map(entries) = &node.value else {
                    return mismatch(self);
                };
                let mut out = serde_json::Map::new();
                for (k, v) in entries {
                    let ok = match (k.value.as_str(), &v.value) {
                        ("resamples", Node::Int(n)) => *n >= 1,
                        ("seed", Node::Int(n)) => *n >= 0,
                        ("level", Node::Float(x)) => *x > 0.0 && *x < 1.0,
                        ("resamples" | "seed" | "level", _) => false,
                        (other, _) => {
                            self.push(
                                Diagnostic::at(
                                    format!("unknown field `{other}` in `{field}` of {what}"),
                                    file,
                                    k.loc,
                                )
                                .with_hint_opt(
                                    did_you_mean(other, ["resamples", "seed", "level"]).or(Some(
                                        "fields are `resamples`, `seed` and `level`".into(),
                                    )),
                                ),
                            );
                            return None;
                        }
                    };
                    if !ok {
                        self.push(Diagnostic::at(
                            format!(
                                "`{}` in `{field}` of {what} is out of range or of the wrong type",
                                k.value
                            ),
                            file,
                            v.loc,
                        ));
                        return None;
                    }
                    out.insert(k.value.clone(), v.value.to_json());
                }
                for required in ["resamples", "seed"] {
                    if !out.contains_key(required) {
                        self.push(Diagnostic::at(
                            format!("missing `{required}` in `{field}` of {what}"),
                            file,
                            node.loc,
                        ));
                        return None;
                    }
                }
                Some(J::Object(out))
            }
            FieldType::Expr | FieldType::Exprs => {
                let items: Vec<&Sp<Node>> = match (&node.value, ty) {
                    (Node::Str(_), FieldType::Expr) => vec![node],
                    (Node::Seq(items), FieldType::Exprs) if !items.is_empty() => {
                        items.iter().collect()
                    }
                    _ => return mismatch(self),
                };
                let mut out = Vec::new();
                for item in items {
                    let Node::Str(s) = &item.value else {
                        return mismatch(self);
                    };
                    if let Err(err) = templates.env.compile_expression(s) {
                        self.push(Diagnostic::at(
                            format!(
                                "expression in `{field}` of {what} does not parse: {}",
                                err.detail().unwrap_or("syntax error")
                            ),
                            file,
                            item.loc,
                        ));
                        return None;
                    }
                    out.push(J::String(s.clone()));
                }
                Some(if ty == FieldType::Expr {
                    out.swap_remove(0)
                } else {
                    J::Array(out)
                })
            }
            FieldType::Name => match &node.value {
                Node::Str(s) if !s.is_empty() => Some(J::String(s.clone())),
                _ => mismatch(self),
            },
        }
    }

    /// Renders a string field as a template (plain strings render as themselves).
    #[allow(clippy::too_many_arguments)]
    fn render_str(
        &mut self,
        s: &str,
        node: &Sp<Node>,
        file: FileId,
        what: &str,
        vars: &[&str],
        ctx: &Value,
        templates: &Templates,
        stage: &mut Stage,
        failures: &mut FirstFailure,
    ) -> Option<String> {
        if !s.contains("{{") && !s.contains("{%") {
            return Some(s.to_owned());
        }
        let text = Sp::new(s.to_owned(), node.loc);
        let t = self.compile(templates, &text, file, what, vars, None, &[], Scope::Full)?;
        templates.take_log();
        match t.render(ctx) {
            Ok(r) => {
                let log = templates.take_log();
                stage.after.extend(log.outs);
                stage.splits.extend(log.splits);
                Some(r)
            }
            Err(err) => {
                failures.record(self, templates, &err, &text, file, what, &stage.id);
                None
            }
        }
    }

    fn expand_tables(
        &mut self,
        tables: &[Entry<'_, TableDecl>],
        templates: &Templates,
        stages: &mut Vec<Stage>,
    ) {
        // Audit ids named in a table's context are the audits it reads.
        let mut audit_by_id: HashMap<String, usize> = HashMap::new();
        let mut audit_by_decl: HashMap<String, Vec<usize>> = HashMap::new();
        for (i, s) in stages.iter().enumerate() {
            if s.kind == StageKind::Audit {
                audit_by_id.insert(s.id.clone(), i);
                audit_by_decl.entry(s.decl.clone()).or_default().push(i);
            }
        }
        for e in tables {
            let d = &e.decl.value;
            let what = format!("table `{}`", e.id.value);
            let t = &d.template.value;
            if t.contains('/') || t.ends_with(".j2") {
                self.check_existing_file(
                    t,
                    e.file,
                    d.template.loc,
                    &format!("`template` of {what}"),
                );
            } else {
                self.push(
                    Diagnostic::at(
                        format!("unknown built-in template `{t}` in {what}"),
                        e.file,
                        d.template.loc,
                    )
                    .with_hint("give the path of a `.tex.j2` file of the project"),
                );
            }
            if let Some(req) = &d.require
                && req.value == Status::Invalidated
            {
                self.push(
                    Diagnostic::at(
                        format!("{what} requires `invalidated`, which every cell satisfies"),
                        e.file,
                        req.loc,
                    )
                    .with_hint(
                        "to show invalidated cells in an exhibit, write `allow: [invalidated]`",
                    ),
                );
            }
            let Some(expansions) =
                matrix::expand(d.matrix.as_ref(), &what, e.file, &mut self.diags)
            else {
                continue;
            };
            let vars = matrix_keys(d.matrix.as_ref());
            let Some(out_t) = self.compile(
                templates,
                &d.out,
                e.file,
                &what,
                &vars,
                None,
                &[],
                Scope::Outs,
            ) else {
                continue;
            };
            let mut reads = BTreeSet::new();
            if let Some(ctx) = &d.context {
                collect_strings(&ctx.value, &mut |s| {
                    if let Some(&i) = audit_by_id.get(s) {
                        reads.insert(i);
                    } else if let Some(list) = audit_by_decl.get(s) {
                        reads.extend(list.iter().copied());
                    }
                });
            }
            let mut failures = FirstFailure::default();
            for vars in expansions {
                let mut s = new_stage(e.id, &vars, StageKind::Table, e.file, None, None);
                s.detail = Some(t.clone());
                s.after = reads.clone();
                let ctx = context(&s.vars, None, None, None);
                templates.take_log();
                match out_t.render(&ctx) {
                    Ok(path) => {
                        templates.take_log();
                        s.outs.insert("tex".to_owned(), path);
                        s.out_locs.insert("tex".to_owned(), d.out.loc);
                    }
                    Err(err) => {
                        failures.record(self, templates, &err, &d.out, e.file, &what, &s.id)
                    }
                }
                stages.push(s);
            }
            failures.finish(self);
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
                                    s.kind.as_str(),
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
    kind: StageKind,
    file: FileId,
    status: Option<DeclaredStatus>,
    prereg: Option<String>,
) -> Stage {
    Stage {
        id: stage_id(&id.value, vars),
        decl: id.value.clone(),
        kind,
        vars: vars.clone(),
        file,
        loc: id.loc,
        status,
        prereg,
        cmd: None,
        deps: Vec::new(),
        outs: BTreeMap::new(),
        out_locs: BTreeMap::new(),
        after: BTreeSet::new(),
        splits: BTreeSet::new(),
        detail: None,
        fields: BTreeMap::new(),
    }
}

fn matrix_keys(m: Option<&Sp<crate::manifest::Matrix>>) -> Vec<&str> {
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
