//! Tables: their template, output path and the audits their context names.

use super::*;

impl Validator<'_> {
    pub(super) fn expand_tables(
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
            } else if crate::latex::builtin(t).is_none() {
                let names = crate::latex::builtins().iter().map(|(n, _)| *n);
                let hint = crate::diagnostic::did_you_mean(t, names).unwrap_or_else(|| {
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
            let Some(expansions) =
                matrix::expand(d.matrix.as_ref(), &what, e.file, &mut self.diags)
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
