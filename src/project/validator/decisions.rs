//! The decisions a ledger will freeze: preregistrations (their texts, files and prediction
//! rules), amendments and invalidations (dates, the runs they select, the predictions they
//! touch).

use super::*;
use crate::project::manifest::{ArtifactDecl, SealDecl};

impl Validator<'_> {
    /// A `plan:` names runs: `{RUN: {KEYs: n}}` needs the matrix key `KEY` (or `KEYs`), `{RUN:
    /// n}` counts expansions. An entry that names no run (e.g. `trials: 20`, counted outside
    /// dossier) is taken as it is.
    pub(super) fn check_plan(
        &mut self,
        plan: &Sp<serde_json::Value>,
        file: FileId,
        what: &str,
        stages: &[Stage],
    ) {
        let serde_json::Value::Object(entries) = &plan.value else {
            self.push(
                Diagnostic::at(format!("`plan` of {what} is not a mapping"), file, plan.loc)
                    .with_hint("write e.g. `plan: {retrain: {seeds: 19}, trials: 20}`"),
            );
            return;
        };
        for (name, want) in entries {
            let loc = locate(self.sources, file, plan.loc, name);
            let runs: Vec<&Stage> = stages
                .iter()
                .filter(|s| s.kind() == StageKind::Run && &s.decl == name)
                .collect();
            match plan_count(want) {
                None => self.push(
                    Diagnostic::at(
                        format!(
                            "`plan` entry `{name}` of {what} is not a count: expected a non-negative integer or a one-key mapping such as `{{seeds: 19}}`"
                        ),
                        file,
                        loc,
                    ),
                ),
                Some(PlanCount::Values(key, _)) if !runs.is_empty() => {
                    let vars: BTreeSet<&str> = runs
                        .iter()
                        .flat_map(|s| s.vars.keys().map(String::as_str))
                        .collect();
                    if plan_key(key, &vars).is_none() {
                        let listed = if vars.is_empty() {
                            "it has no matrix".to_owned()
                        } else {
                            format!("its matrix keys are {}", crate::base::diagnostic::name_list(vars.iter().copied(), 10))
                        };
                        self.push(
                            Diagnostic::at(
                                format!(
                                    "`plan` entry `{name}` of {what} counts `{key}`, but run `{name}` has no matrix key `{key}` or `{}` ({listed})",
                                    key.strip_suffix('s').unwrap_or(key)
                                ),
                                file,
                                loc,
                            )
                            .with_hint("a plan entry `{RUN: {KEYs: n}}` counts the distinct values of the run's matrix key `KEY`; a plain number counts its expansions"),
                        );
                    }
                }
                Some(_) => {}
            }
        }
    }

    pub(super) fn check_preregs(&mut self, preregs: &[Entry<'_, PreregDecl>]) {
        let env_for_rules = minijinja::Environment::new();
        for e in preregs {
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
    }

    /// Rules name audits by id: each must exist.
    pub(super) fn check_prediction_rules(
        &mut self,
        preregs: &[Entry<'_, PreregDecl>],
        amendments: &[Entry<'_, AmendmentDecl>],
        stages: &[Stage],
    ) {
        let audit_names: BTreeSet<&str> = stages
            .iter()
            .filter(|s| s.kind() == StageKind::Audit)
            .flat_map(|s| [s.id.as_str(), s.decl.as_str()])
            .collect();
        let kinds = audit_kinds(stages);
        for e in preregs {
            for (pid, p) in e.decl.value.predictions.iter() {
                let Some(rule) = &p.value.rule else { continue };
                self.check_rule(&pid.value, rule, e.file, &audit_names, &kinds);
            }
        }
        // An amendment's replacement rules are frozen with it: the same checks.
        let env_for_rules = minijinja::Environment::new();
        for e in amendments {
            for (pid, p) in e.decl.value.predictions.iter() {
                let Some(rule) = &p.value.rule else { continue };
                if let Err(err) = env_for_rules.compile_expression(&rule.value) {
                    self.push(
                        Diagnostic::at(
                            format!(
                                "rule of prediction `{}` in amendment `{}` does not parse: {}",
                                pid.value,
                                e.id.value,
                                err.detail().unwrap_or("syntax error")
                            ),
                            e.file,
                            rule.loc,
                        )
                        .with_hint(
                            "a rule is a minijinja expression, e.g. `audits[\"gate\"].p < 0.05`",
                        ),
                    );
                    continue;
                }
                self.check_rule(&pid.value, rule, e.file, &audit_names, &kinds);
            }
        }
    }

    /// A rule reads declared audits, and of each only fields its kind writes: the rule is
    /// frozen before any result exists, and a typo could not be fixed afterwards.
    fn check_rule(
        &mut self,
        pid: &str,
        rule: &Sp<String>,
        file: FileId,
        audit_names: &BTreeSet<&str>,
        kinds: &HashMap<&str, &str>,
    ) {
        let reads = crate::project::reads::expression(&rule.value).unwrap_or_default();
        let mut told = BTreeSet::new();
        for read in &reads.fields {
            let Some(u) = unknown_field(kinds, read) else {
                continue;
            };
            if !told.insert(u.at.offset) {
                continue;
            }
            let loc = loc_in_value(self.sources, file, rule.loc, &rule.value, u.at, &u.name);
            self.push(
                Diagnostic::at(
                    format!("rule of prediction `{pid}` reads {}", u.message),
                    file,
                    loc,
                )
                .with_hint(u.hint),
            );
        }
        for name in audit_refs(&rule.value) {
            // A declaration's name stands for its one expansion; `name@…` ids are expansions.
            if audit_names.contains(name) && !name.contains('@') {
                let ids: Vec<&str> = audit_names
                    .iter()
                    .copied()
                    .filter(|n| n.starts_with(&format!("{name}@")))
                    .collect();
                if ids.len() > 1 {
                    let loc = locate(self.sources, file, rule.loc, name);
                    self.push(
                        Diagnostic::at(
                            format!(
                                "rule of prediction `{pid}` reads audit `{name}`, a declaration with {} expansions",
                                ids.len()
                            ),
                            file,
                            loc,
                        )
                        .with_hint(format!(
                            "name one of them, e.g. `{}`",
                            ids.first().copied().unwrap_or_default()
                        )),
                    );
                }
                continue;
            }
            if !audit_names.contains(name) {
                let loc = locate(self.sources, file, rule.loc, name);
                self.push(
                    Diagnostic::at(
                        format!(
                            "rule of prediction `{pid}` reads audit `{name}`, which is not declared"
                        ),
                        file,
                        loc,
                    )
                    .with_hint_opt(did_you_mean(name, audit_names.iter().copied())),
                );
            }
        }
    }

    /// Amendments and invalidations select runs; an amendment also names its preregistration
    /// and the predictions it changes.
    pub(super) fn check_amendments(
        &mut self,
        amendments: &[Entry<'_, AmendmentDecl>],
        invalidations: &[Entry<'_, InvalidationDecl>],
        prereg_ids: &BTreeMap<&str, &Entry<'_, PreregDecl>>,
        stages: &[Stage],
    ) {
        let mut run_index = StageIndex::default();
        let mut run_stage = Vec::new();
        for (i, s) in stages.iter().enumerate() {
            if s.kind() == StageKind::Run {
                run_index.push(&s.decl, s.vars.clone());
                run_stage.push(i);
            }
        }
        for e in amendments {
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
            for f in &d.files {
                self.check_existing_file(&f.value, e.file, f.loc, &format!("a file of {what}"));
            }
            if let Some(plan) = &d.plan {
                self.check_plan(plan, e.file, &what, stages);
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
        for e in invalidations {
            let d = &e.decl.value;
            let what = format!("invalidation `{}`", e.id.value);
            self.check_date(&d.date, e.file, &what);
            for sel in &d.runs {
                self.select(&run_index, sel, e.file, &what);
            }
        }
    }
}

/// The decisions of the campaign, resolved (selectors that match nothing were reported by
/// [`Validator::check_amendments`] and select nothing here).
#[allow(clippy::too_many_arguments)] // one slice per section of the manifest
pub(super) fn decisions(
    preregs: &[Entry<'_, PreregDecl>],
    amendments: &[Entry<'_, AmendmentDecl>],
    invalidations: &[Entry<'_, InvalidationDecl>],
    artifacts: &[Entry<'_, ArtifactDecl>],
    sealed: &[Entry<'_, SealDecl>],
    runs: &[Entry<'_, RunDecl>],
    audits: &[Entry<'_, AuditDecl>],
    stages: &[Stage],
) -> crate::project::campaign::Decisions {
    use crate::project::campaign::Decision;
    let mut run_index = StageIndex::default();
    let mut run_stage = Vec::new();
    for (i, s) in stages.iter().enumerate() {
        if s.kind() == StageKind::Run {
            run_index.push(&s.decl, s.vars.clone());
            run_stage.push(i);
        }
    }
    let select = |sels: &[Sp<String>]| -> Vec<usize> {
        let mut hits: BTreeSet<usize> = BTreeSet::new();
        for sel in sels {
            if let Ok(parsed) = Selector::parse(&sel.value)
                && let Ok(found) = run_index.select(&parsed)
            {
                hits.extend(found.into_iter().map(|i| run_stage[i]));
            }
        }
        hits.into_iter().collect()
    };
    fn base<T: serde::Serialize>(e: &Entry<'_, T>, files: Vec<String>) -> Decision {
        Decision {
            file: e.file,
            loc: e.id.loc,
            declaration: serde_json::to_value(&e.decl.value).unwrap_or(serde_json::Value::Null),
            files,
            prereg: None,
            selects: Vec::new(),
            status: None,
            blind_to: None,
            rule_audits: BTreeSet::new(),
        }
    }
    // The audit declaration each name a rule can use (an expanded id, or a declaration's
    // name) stands for.
    let audit_decl: BTreeMap<&str, &str> = stages
        .iter()
        .filter(|s| s.kind() == StageKind::Audit)
        .flat_map(|s| {
            [
                (s.id.as_str(), s.decl.as_str()),
                (s.decl.as_str(), s.decl.as_str()),
            ]
        })
        .collect();
    // The audits a rule reads, and every audit those read in turn (a `derive` or `conformal`
    // over others): a rule is only as frozen as everything its value is computed from.
    let rule_audits = |rules: &mut dyn Iterator<Item = &str>| -> BTreeSet<String> {
        let direct: BTreeSet<&str> = rules
            .flat_map(audit_refs)
            .filter_map(|name| audit_decl.get(name).copied())
            .collect();
        let mut seen: BTreeSet<usize> = BTreeSet::new();
        let mut stack: Vec<usize> = stages
            .iter()
            .enumerate()
            .filter(|(_, s)| s.kind() == StageKind::Audit && direct.contains(s.decl.as_str()))
            .map(|(i, _)| i)
            .collect();
        while let Some(i) = stack.pop() {
            if !seen.insert(i) {
                continue;
            }
            stack.extend(
                stages[i]
                    .after
                    .iter()
                    .copied()
                    .filter(|&j| stages[j].kind() == StageKind::Audit),
            );
        }
        seen.into_iter().map(|i| stages[i].decl.clone()).collect()
    };
    let mut out = crate::project::campaign::Decisions::default();
    for e in runs {
        out.runs.insert(
            e.id.value.clone(),
            serde_json::to_value(&e.decl.value).unwrap_or(serde_json::Value::Null),
        );
    }
    for e in audits {
        out.audits
            .insert(e.id.value.clone(), e.decl.value.to_json());
    }
    for e in preregs {
        let d = &e.decl.value;
        let mut files = vec![d.text.value.clone()];
        files.extend(d.files.iter().map(|f| f.value.clone()));
        let mut decision = base(e, files);
        decision.rule_audits = rule_audits(
            &mut d
                .predictions
                .iter()
                .filter_map(|(_, p)| p.value.rule.as_ref().map(|r| r.value.as_str())),
        );
        out.preregs.insert(e.id.value.clone(), decision);
    }
    for e in amendments {
        let d = &e.decl.value;
        let mut files: Vec<String> = d.text.iter().map(|t| t.value.clone()).collect();
        files.extend(d.files.iter().map(|f| f.value.clone()));
        let mut decision = base(e, files);
        decision.prereg = Some(d.amends.value.clone());
        decision.selects = select(&d.affects);
        decision.rule_audits = rule_audits(
            &mut d
                .predictions
                .iter()
                .filter_map(|(_, p)| p.value.rule.as_ref().map(|r| r.value.as_str())),
        );
        out.amendments.insert(e.id.value.clone(), decision);
    }
    for e in invalidations {
        let mut decision = base(e, Vec::new());
        decision.selects = select(&e.decl.value.runs);
        out.invalidations.insert(e.id.value.clone(), decision);
    }
    for e in artifacts {
        let d = &e.decl.value;
        let mut decision = base(e, vec![d.path.value.clone()]);
        decision.prereg = d.prereg.as_ref().map(|p| p.value.clone());
        decision.status = Some(d.status.value);
        decision.blind_to = d.blind_to.as_ref().map(|b| b.value.clone());
        out.artifacts.insert(e.id.value.clone(), decision);
    }
    for e in sealed {
        out.seals.insert(
            e.id.value.clone(),
            base(e, vec![e.decl.value.path.value.clone()]),
        );
    }
    out
}

/// A planned count: the expansions of a run, or the distinct values of one of its matrix keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanCount<'a> {
    Expansions(u64),
    Values(&'a str, u64),
}

/// A plan entry's count: a number, or a one-key mapping such as `{seeds: 19}`.
pub fn plan_count(v: &serde_json::Value) -> Option<PlanCount<'_>> {
    match v {
        serde_json::Value::Number(n) => n.as_u64().map(PlanCount::Expansions),
        serde_json::Value::Object(m) if m.len() == 1 => {
            let (k, n) = m.iter().next()?;
            n.as_u64().map(|n| PlanCount::Values(k.as_str(), n))
        }
        _ => None,
    }
}

/// The matrix key a plan's `KEYs` counts: `KEYs` itself when the run has it, else `KEY`.
pub fn plan_key<'k>(counted: &'k str, vars: &BTreeSet<&str>) -> Option<&'k str> {
    if vars.contains(counted) {
        return Some(counted);
    }
    counted.strip_suffix('s').filter(|k| vars.contains(k))
}
