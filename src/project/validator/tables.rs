//! Tables and figures: their template, output path and the audits their context names.

use super::*;

impl Validator<'_> {
    pub(super) fn expand_tables(
        &mut self,
        tables: &[Entry<'_, TableDecl>],
        figure: bool,
        templates: &Templates,
        rule_audits: &BTreeSet<String>,
        stages: &mut Vec<Stage>,
    ) {
        // `\dv` keys, across every `values` table: key → the table that gives it.
        let mut value_keys: BTreeMap<String, String> = BTreeMap::new();
        // Audit ids named in a table's context are the audits it reads.
        let mut audit_by_id: HashMap<String, usize> = HashMap::new();
        let mut audit_by_decl: HashMap<String, Vec<usize>> = HashMap::new();
        for (i, s) in stages.iter().enumerate() {
            if s.kind() == StageKind::Audit {
                audit_by_id.insert(s.id.clone(), i);
                audit_by_decl.entry(s.decl.clone()).or_default().push(i);
            }
        }
        for e in tables {
            let d = &e.decl.value;
            let noun = if figure { "figure" } else { "table" };
            let what = format!("{noun} `{}`", e.id.value);
            let t = &d.template.value;
            if t.contains('/') || t.ends_with(".j2") {
                self.check_existing_file(
                    t,
                    e.file,
                    d.template.loc,
                    &format!("`template` of {what}"),
                );
            } else if let Some(b) = crate::project::builtins::find(t) {
                if b.figure != figure {
                    let (is, want) = if b.figure {
                        ("figure", "table")
                    } else {
                        ("table", "figure")
                    };
                    self.push(
                        Diagnostic::at(
                            format!("`{t}` is a built-in {is} template, not a {want} template, in {what}"),
                            e.file,
                            d.template.loc,
                        )
                        .with_hint(format!(
                            "declare it under `{is}s:`, or name a {want} template (`dossier templates` lists them)"
                        )),
                    );
                }
            } else {
                let names = crate::project::builtins::builtins()
                    .iter()
                    .filter(|b| b.figure == figure)
                    .map(|b| b.name);
                let hint = crate::base::diagnostic::did_you_mean(t, names).unwrap_or_else(|| {
                    "`dossier templates` lists the built-in templates; or give the path of a \
                     `.tex.j2` file of the project"
                        .to_owned()
                });
                self.push(
                    Diagnostic::at(
                        format!("unknown built-in template `{t}` in {what}"),
                        e.file,
                        d.template.loc,
                    )
                    .with_hint(hint),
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
            if t == "decisions"
                && let Some(ctx) = &d.context
            {
                self.check_decisions(&ctx.value, &what, e.file, ctx.loc);
            }
            if t == "grid"
                && let Some(ctx) = &d.context
            {
                let kinds = audit_kinds(stages);
                let declared = super::grid::Declared {
                    by_id: &audit_by_id,
                    by_decl: &audit_by_decl,
                    kinds: &kinds,
                };
                self.check_grid(&ctx.value, &what, e.file, ctx.loc, &declared);
            }
            if t == "values"
                && let Some(ctx) = &d.context
            {
                let kinds = audit_kinds(stages);
                self.check_values(&ctx.value, &what, e.file, ctx.loc, &kinds, &mut value_keys);
            }
            let Some(expansions) = self.expand(d.matrix.as_ref(), &what, e.file, stages.len())
            else {
                continue;
            };
            let vars = matrix_keys(d.matrix.as_ref());
            let Some(out_t) = self.compile(
                templates,
                &d.out.value,
                d.out.loc,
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
            let mut globals = BTreeSet::new();
            if let Some(r) = self.template_reads(e, &what, &audit_by_id, &audit_by_decl, stages) {
                reads.extend(r.inputs);
                if r.globals.contains("predictions") {
                    // The predictions' outcomes are the rules' results over these audits.
                    for name in rule_audits {
                        if let Some(&i) = audit_by_id.get(name) {
                            reads.insert(i);
                        } else if let Some(list) = audit_by_decl.get(name) {
                            reads.extend(list.iter().copied());
                        }
                    }
                }
                globals = r.globals;
            }
            if let Some(ctx) = &d.context
                && let Some(b) = crate::project::builtins::find(t)
            {
                self.check_context_keys(&ctx.value, b, &what, e.file, ctx.loc);
                self.check_context_audits(
                    &ctx.value,
                    &what,
                    e.file,
                    ctx.loc,
                    &audit_by_id,
                    &audit_by_decl,
                );
            }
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
                let work = if figure {
                    Work::Figure {
                        template: t.clone(),
                    }
                } else {
                    Work::Table {
                        template: t.clone(),
                    }
                };
                let mut s = new_stage(e.id, &vars, work, e.file, None, None);
                s.after = reads.clone();
                s.globals = globals.clone();
                if let Some(c) = &d.context {
                    s.fields.insert("context".to_owned(), c.value.clone());
                }
                if let Some(r) = &d.require {
                    s.fields
                        .insert("require".to_owned(), serde_json::json!(r.value));
                }
                if !d.allow.is_empty() {
                    let allow: Vec<_> = d.allow.iter().map(|a| a.value).collect();
                    s.fields
                        .insert("allow".to_owned(), serde_json::json!(allow));
                }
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
}

impl Validator<'_> {
    /// The context of a `decisions` table: `kinds` a list of decision kinds of the ledger,
    /// `max_affects` a whole number.
    fn check_decisions(&mut self, ctx: &serde_json::Value, what: &str, file: FileId, loc: Loc) {
        const KINDS: [&str; 6] = ["freeze", "amend", "invalidate", "record", "seal", "unseal"];
        if let Some(kinds) = ctx.get("kinds") {
            let listed: Option<Vec<&str>> = kinds
                .as_array()
                .and_then(|l| l.iter().map(serde_json::Value::as_str).collect());
            match listed {
                None => self.push(
                    Diagnostic::at(
                        format!("`kinds` in the context of {what} is not a list of entry kinds"),
                        file,
                        loc,
                    )
                    .with_hint(format!(
                        "e.g. `kinds: [freeze, amend, invalidate]`; the kinds are {}",
                        KINDS.join(", ")
                    )),
                ),
                Some(list) => {
                    for k in list.into_iter().filter(|k| !KINDS.contains(k)) {
                        let hint = match k {
                            "checkpoint" | "sign" | "timestamp" => format!(
                                "`{k}` entries are bookkeeping, not decisions, and are never rows; the kinds are {}",
                                KINDS.join(", ")
                            ),
                            _ => did_you_mean(k, KINDS.iter().copied())
                                .unwrap_or_else(|| format!("the kinds are {}", KINDS.join(", "))),
                        };
                        self.push(
                            Diagnostic::at(
                                format!("`kinds` in the context of {what} lists `{k}`, which is not a decision kind of the ledger"),
                                file,
                                loc,
                            )
                            .with_hint(hint),
                        );
                    }
                }
            }
        }
        if let Some(m) = ctx.get("max_affects")
            && m.as_u64().is_none()
        {
            self.push(
                Diagnostic::at(
                    format!("`max_affects` in the context of {what} is `{m}`, not a whole number"),
                    file,
                    loc,
                )
                .with_hint(
                    "the most items of what an entry affects to show, e.g. `max_affects: 3`",
                ),
            );
        }
    }

    /// The entries of a `values` table: each a mapping with a `key` that `\dv{key}` can name
    /// (`[a-z0-9][a-z0-9.-]*`), given once, and an `audit`.
    fn check_values(
        &mut self,
        ctx: &serde_json::Value,
        what: &str,
        file: FileId,
        loc: Loc,
        kinds: &HashMap<&str, &str>,
        given: &mut BTreeMap<String, String>,
    ) {
        let Some(list) = crate::project::builtins::value_entries(ctx) else {
            self.push(
                Diagnostic::at(format!("the context of {what} lists no values"), file, loc)
                    .with_hint("write `context: {values: [{key, audit, field, format}, ...]}`"),
            );
            return;
        };
        for (i, entry) in list.iter().enumerate() {
            let key = entry.get("key").and_then(|k| k.as_str());
            // Keys are unique across the project's `values` tables: `\dv{key}` prints one value.
            let before = key.and_then(|k| {
                let other = given.get(k).cloned();
                given.entry(k.to_owned()).or_insert_with(|| what.to_owned());
                other
            });
            let problem = match key {
                None => Some(format!("value {} of {what} has no `key`", i + 1)),
                Some(k) if !is_value_key(k) => Some(format!(
                    "value key `{k}` of {what} is not of the form `[a-z0-9][a-z0-9.-]*`"
                )),
                Some(k) if before.as_deref() == Some(what) => {
                    Some(format!("value key `{k}` is given twice in {what}"))
                }
                Some(k) if let Some(other) = &before => {
                    Some(format!("value key `{k}` of {what} is given by {other} too"))
                }
                Some(k) if entry.get("audit").and_then(|a| a.as_str()).is_none() => {
                    Some(format!("value `{k}` of {what} names no `audit`"))
                }
                Some(k) => {
                    let format = entry.get("format").and_then(|f| f.as_str()).unwrap_or("");
                    match crate::project::builtins::value_format(format) {
                        Err(why) => Some(format!("the `format` of value `{k}` of {what}: {why}")),
                        // Without a field, the format reads the whole result: only those that
                        // read a mapping can.
                        Ok((name, _))
                            if entry.get("field").is_none()
                                && !matches!(name, "frac" | "ci" | "pm") =>
                        {
                            Some(format!(
                                "value `{k}` of {what} has no `field`, and `{}` formats one value, not a whole result",
                                if name.is_empty() {
                                    "the value as it is"
                                } else {
                                    name
                                }
                            ))
                        }
                        Ok(_) => unknown_value_field(entry, kinds)
                            .map(|why| format!("value `{k}` of {what} reads {why}")),
                    }
                }
            };
            if let Some(p) = problem {
                self.push(Diagnostic::at(p, file, loc).with_hint(
                    "each value is `{key, audit, field, format}`; `\\dv{key}` prints it in the paper",
                ));
            }
        }
    }
}

impl Validator<'_> {
    /// A built-in template's context may hold only the keys its leading comment documents (and
    /// `KEY_tex` for a label `KEY`): a misspelt key would leave the template drawing nothing.
    fn check_context_keys(
        &mut self,
        ctx: &serde_json::Value,
        b: &crate::project::builtins::Builtin,
        what: &str,
        file: FileId,
        loc: Loc,
    ) {
        let Some(map) = ctx.as_object() else {
            return;
        };
        let known = crate::project::builtins::context_keys(b.source);
        for key in map.keys() {
            let base = key.strip_suffix("_tex").unwrap_or(key);
            if known.iter().any(|k| k == key || k == base) {
                continue;
            }
            let hint = match did_you_mean(key, known.iter().map(String::as_str)) {
                Some(h) => h,
                None if known.is_empty() => format!("`{}` reads no context", b.name),
                None => format!("`{}` reads {}", b.name, known.join(", ")),
            };
            self.push(
                Diagnostic::at(
                    format!("the context of {what} has the key `{key}`, which the built-in template `{}` does not read", b.name),
                    file,
                    loc,
                )
                .with_hint(format!("{hint} (`dossier templates show {}`)", b.name)),
            );
        }
    }

    /// Every `audit:` (and `audits:` list) of a built-in template's context must name a
    /// declared audit: the template would show a placeholder for ever otherwise.
    fn check_context_audits(
        &mut self,
        ctx: &serde_json::Value,
        what: &str,
        file: FileId,
        loc: Loc,
        by_id: &HashMap<String, usize>,
        by_decl: &HashMap<String, Vec<usize>>,
    ) {
        let mut named = Vec::new();
        collect_audit_keys(ctx, &mut named);
        let mut told = BTreeSet::new();
        for name in named {
            if by_id.contains_key(&name)
                || by_decl.contains_key(&name)
                || !told.insert(name.clone())
            {
                continue;
            }
            let all = by_id.keys().chain(by_decl.keys()).map(String::as_str);
            self.push(
                Diagnostic::at(
                    format!("the context of {what} names audit `{name}`, which is not declared"),
                    file,
                    loc,
                )
                .with_hint_opt(did_you_mean(&name, all)),
            );
        }
    }
}

/// The strings under `audit` keys, and in `audits` lists, anywhere in `v`.
fn collect_audit_keys(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Array(items) => items.iter().for_each(|i| collect_audit_keys(i, out)),
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str(), x) {
                    ("audit", serde_json::Value::String(s)) => out.push(s.clone()),
                    ("audits", serde_json::Value::Array(list)) => {
                        out.extend(list.iter().filter_map(|a| a.as_str().map(str::to_owned)))
                    }
                    _ => collect_audit_keys(x, out),
                }
            }
        }
        _ => {}
    }
}

/// What is wrong with a `values` entry's `field`, if its audit's kind has no such result field.
pub(super) fn unknown_value_field(
    entry: &serde_json::Value,
    kinds: &HashMap<&str, &str>,
) -> Option<String> {
    let audit = entry.get("audit")?.as_str()?;
    let field = entry.get("field")?.as_str()?;
    let first = field.split('.').next().unwrap_or("");
    if matches!(
        first,
        "params" | "inputs" | "kind" | "status" | "field_status"
    ) {
        return Some(format!(
            "`{field}` of `{audit}`: `{first}` says how the result was computed, not what it measured"
        ));
    }
    let spec = crate::project::kinds::kind(kinds.get(audit)?)?;
    let path: Vec<Option<&str>> = field.split('.').map(Some).collect();
    let err = crate::project::kinds::check_result_path(spec, &path).err()?;
    let shown = field
        .split('.')
        .take(err.at + 1)
        .collect::<Vec<_>>()
        .join(".");
    let name = field.split('.').nth(err.at).unwrap_or("");
    let hint = did_you_mean(name, err.expected.iter().copied())
        .map(|h| format!(": {h}"))
        .unwrap_or_default();
    Some(format!(
        "`{shown}` of `{audit}`, which a `{}` result does not have{hint}",
        spec.name
    ))
}

/// A key `\dv{key}` can name: `[a-z0-9][a-z0-9.-]*`.
pub fn is_value_key(k: &str) -> bool {
    let mut chars = k.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_lowercase() || c.is_ascii_digit())
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || matches!(c, '.' | '-'))
}

/// What validation learned of a table's template.
pub(super) struct TemplateReads {
    /// The audits it names literally.
    pub inputs: BTreeSet<usize>,
    /// The globals besides `audits` and `context` it uses (`predictions`, `runs`, `splits`,
    /// `ledger`).
    pub globals: BTreeSet<String>,
}

impl Validator<'_> {
    /// Reads the template of table `e` and checks what it looks up in `audits`: a literal id
    /// must name an audit, and an id must be literal or come from `context`. `None` when the
    /// template cannot be read or parsed (the renderer reports a syntax error).
    fn template_reads(
        &mut self,
        e: &Entry<'_, TableDecl>,
        what: &str,
        audit_by_id: &HashMap<String, usize>,
        audit_by_decl: &HashMap<String, Vec<usize>>,
        stages: &[Stage],
    ) -> Option<TemplateReads> {
        let d = &e.decl.value;
        let t = &d.template.value;
        // Where a diagnostic about the template points: into the project's file, or (a
        // built-in template) at the table's `template:`.
        // A template shared by several tables is reported on once.
        let mut report = true;
        let (text, file) = match crate::project::builtins::builtin(t) {
            Some(src) => (src.to_owned(), None),
            None => {
                let text = self
                    .project
                    .files
                    .read_to_string(&self.project.root, t)
                    .ok()?;
                self.consulted.insert(
                    t.clone(),
                    FileState::Content(blake3::hash(text.as_bytes()).to_hex().to_string()),
                );
                let id = match self.template_files.get(t) {
                    Some(&id) => {
                        report = false;
                        id
                    }
                    None => {
                        let id =
                            self.sources
                                .add(t.clone(), self.project.root.join(t), text.clone());
                        self.template_files.insert(t.clone(), id);
                        id
                    }
                };
                (text, Some(id))
            }
        };
        let reads = crate::project::reads::template(&text).ok()?;
        let place = |at: crate::project::reads::At| match file {
            Some(f) => (f, loc_in(&text, at)),
            None => (e.file, d.template.loc),
        };
        let mut inputs = BTreeSet::new();
        let names = || {
            stages
                .iter()
                .filter(|s| s.kind() == StageKind::Audit)
                .flat_map(|s| [s.id.as_str(), s.decl.as_str()])
                .collect::<BTreeSet<&str>>()
        };
        for (name, at) in &reads.audits {
            if let Some(&i) = audit_by_id.get(name) {
                inputs.insert(i);
            } else if let Some(list) = audit_by_decl.get(name) {
                inputs.extend(list.iter().copied());
            } else if report {
                let (f, loc) = place(*at);
                let all = names();
                self.push(
                    Diagnostic::at(
                        format!(
                            "the template of {what} reads audit `{name}`, which is not declared"
                        ),
                        f,
                        loc,
                    )
                    .with_hint_opt(did_you_mean(name, all.iter().copied())),
                );
            }
        }
        let kinds = audit_kinds(stages);
        let mut told = BTreeSet::new();
        for read in reads.fields.iter().filter(|_| report) {
            let Some(u) = unknown_field(&kinds, read) else {
                continue;
            };
            if !told.insert(u.at.offset) {
                continue;
            }
            let (f, loc) = place(u.at);
            self.push(
                Diagnostic::at(
                    format!("the template of {what} reads {}", u.message),
                    f,
                    loc,
                )
                .with_hint(u.hint),
            );
        }
        for (at, why) in reads.unresolved.iter().filter(|_| report) {
            let (f, loc) = place(*at);
            self.push(
                Diagnostic::at(
                    format!(
                        "the template of {what} looks up an audit that cannot be known before it renders: {why}"
                    ),
                    f,
                    loc,
                )
                .with_hint(
                    "name the audit literally (`audits[\"id\"]`), or give its id in the table's `context` (`audits[row.audit]`), so that it is an input of the table",
                ),
            );
        }
        Some(TemplateReads {
            inputs,
            globals: reads.globals,
        })
    }
}

/// The position of byte range `at` in `text`.
fn loc_in(text: &str, at: crate::project::reads::At) -> Loc {
    let offset = at.offset.min(text.len());
    let before = text.get(..offset).unwrap_or("");
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    Loc {
        line: before.matches('\n').count() as u32 + 1,
        col: before[line_start..].chars().count() as u32 + 1,
        offset: offset as u32,
        len: at.len as u32,
    }
}
