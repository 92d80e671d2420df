//! Audits: kind and field checks against `kinds::KINDS`, then per expansion the
//! resolution of every field into a path, split, audit id or number.

use minijinja::value::Value;

use super::*;

/// What every field of every expansion of one audit declaration shares.
pub(super) struct AuditScope<'t> {
    file: FileId,
    what: String,
    vars: Vec<&'t str>,
    templates: &'t Templates,
    audits: &'t StageIndex,
    audit_stage: &'t [usize],
    /// String templates and `out()`/`artifact()` expressions, compiled once per declaration
    /// and keyed by their byte offset in the file (`None`: it failed and was reported).
    compiled: HashMap<u32, Option<minijinja::Template<'t, 't>>>,
    exprs: HashMap<u32, Option<minijinja::Expression<'t, 't>>>,
}

impl Validator<'_> {
    /// Expands every audit; returns the stage range of each declaration.
    pub(super) fn expand_audits(
        &mut self,
        audits: &[Entry<'_, AuditDecl>],
        stages: &mut Vec<Stage>,
    ) -> Vec<Option<std::ops::Range<usize>>> {
        let mut ranges = Vec::new();
        for e in audits {
            let d = &e.decl.value;
            let what = format!("audit `{}`", e.id.value);
            let Some(spec) = kinds::kind(&d.kind.value) else {
                self.push(
                    Diagnostic::at(
                        format!("unknown audit kind `{}` in {what}", d.kind.value),
                        e.file,
                        d.kind.loc,
                    )
                    .with_hint(
                        did_you_mean(&d.kind.value, kinds::KINDS.iter().map(|k| k.name))
                            .unwrap_or_else(|| {
                                format!(
                                    "kinds are {}",
                                    name_list(kinds::KINDS.iter().map(|k| k.name), 20)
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
            for (msg, loc, hint) in field_dependencies(spec.name, &d.fields) {
                ok = false;
                self.push(
                    Diagnostic::at(
                        format!("{msg} in {what} of kind `{}`", spec.name),
                        e.file,
                        loc,
                    )
                    .with_hint(hint),
                );
            }
            let Some(expansions) = self.expand(d.matrix.as_ref(), &what, e.file, stages.len())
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
                let work = Work::Audit { kind: spec.kind };
                let s = new_stage(e.id, &vars, work, e.file, None, None);
                stages.push(s);
            }
            ranges.push(Some(start..stages.len()));
        }
        ranges
    }

    pub(super) fn resolve_audits(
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
            let Some(spec) = kinds::kind(&d.kind.value) else {
                continue;
            };
            let mut sc = AuditScope {
                file: e.file,
                what: format!("audit `{}`", e.id.value),
                vars: matrix_keys(d.matrix.as_ref()),
                templates,
                audits: &index,
                audit_stage: &stage_of,
                compiled: HashMap::new(),
                exprs: HashMap::new(),
            };
            let mut failures = FirstFailure::default();
            let first_diag = self.diags.len();
            for i in range {
                let ctx = context(&stages[i].vars, None, None, None);
                for (name, node) in &d.fields {
                    let Some(f) = spec.field(&name.value) else {
                        continue;
                    };
                    let resolved = self.resolve_field(
                        &mut sc,
                        f.ty,
                        &name.value,
                        node,
                        &ctx,
                        &mut stages[i],
                        &mut failures,
                    );
                    if let Some(v) = resolved {
                        stages[i].fields.insert(name.value.clone(), v);
                    }
                }
            }
            failures.finish(self);
            // A field that is wrong in itself is wrong in every expansion: report it once.
            let mut seen = Vec::new();
            let mut kept = Vec::new();
            for d in self.diags.drain(first_diag..) {
                if !seen.contains(&(d.message.clone(), d.label)) {
                    seen.push((d.message.clone(), d.label));
                    kept.push(d);
                }
            }
            self.diags.extend(kept);
        }
    }

    /// Resolves one field of one expansion into plain JSON (paths, split names, audit ids,
    /// numbers), recording the splits and stages it reads.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn resolve_field<'t>(
        &mut self,
        sc: &mut AuditScope<'t>,
        ty: FieldType,
        field: &str,
        node: &'t Sp<Node>,
        ctx: &Value,
        stage: &mut Stage,
        failures: &mut FirstFailure,
    ) -> Option<serde_json::Value> {
        let file = sc.file;
        let what = sc.what.clone();
        let what = what.as_str();
        let templates = sc.templates;
        let audits = sc.audits;
        let audit_stage = sc.audit_stage;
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
                let name = self.render_str(sc, s, node, ctx, stage, failures)?;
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
                let items: Vec<&'t Sp<Node>> = match (&node.value, ty) {
                    (Node::Str(_), FieldType::Audit) => vec![node],
                    (Node::Seq(items), FieldType::Audits) => items.iter().collect(),
                    _ => return mismatch(self),
                };
                let mut ids = Vec::new();
                for item in items {
                    let Node::Str(s) = &item.value else {
                        return mismatch(self);
                    };
                    let text = self.render_str(sc, s, item, ctx, stage, failures)?;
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
                let items: Vec<&'t Sp<Node>> = match &node.value {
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
                        let key = item.loc.offset;
                        if let std::collections::hash_map::Entry::Vacant(slot) = sc.exprs.entry(key)
                        {
                            let compiled = match templates.env.compile_expression(t) {
                                Ok(x) => Some(x),
                                Err(err) => {
                                    self.push(Diagnostic::at(
                                        format!(
                                            "`{field}` of {what} does not parse: {}",
                                            err.detail().unwrap_or("syntax error")
                                        ),
                                        file,
                                        item.loc,
                                    ));
                                    None
                                }
                            };
                            slot.insert(compiled);
                        }
                        let expr = sc.exprs.get(&key)?.as_ref()?;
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
                        let p = self.render_str(sc, s, item, ctx, stage, failures)?;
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
                let items: Vec<&'t Sp<Node>> = match (&node.value, ty) {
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
            FieldType::Numbers => {
                let Node::Seq(items) = &node.value else {
                    return mismatch(self);
                };
                if items.is_empty() {
                    return mismatch(self);
                }
                let mut out = Vec::new();
                for (i, item) in items.iter().enumerate() {
                    match item.value {
                        Node::Int(n) => out.push(J::from(n)),
                        Node::Float(x) if x.is_finite() => out.push(J::from(x)),
                        _ => {
                            self.push(Diagnostic::at(
                                format!(
                                    "item {i} of `{field}` of {what} must be a finite number, found {}",
                                    item.value.describe()
                                ),
                                file,
                                item.loc,
                            ));
                            return None;
                        }
                    }
                }
                Some(J::Array(out))
            }
        }
    }

    /// Renders a string field as a template (plain strings render as themselves).
    pub(super) fn render_str<'t>(
        &mut self,
        sc: &mut AuditScope<'t>,
        s: &'t str,
        node: &'t Sp<Node>,
        ctx: &Value,
        stage: &mut Stage,
        failures: &mut FirstFailure,
    ) -> Option<String> {
        if !s.contains("{{") && !s.contains("{%") {
            return Some(s.to_owned());
        }
        let key = node.loc.offset;
        if !sc.compiled.contains_key(&key) {
            let t = self.compile(
                sc.templates,
                s,
                node.loc,
                sc.file,
                &sc.what,
                &sc.vars,
                None,
                &[],
                Scope::Full,
            );
            sc.compiled.insert(key, t);
        }
        let t = sc.compiled.get(&key)?.as_ref()?;
        sc.templates.take_log();
        match t.render(ctx) {
            Ok(r) => {
                let log = sc.templates.take_log();
                stage.after.extend(log.outs);
                stage.splits.extend(log.splits);
                stage.deps.extend(log.paths);
                Some(r)
            }
            Err(err) => {
                let text = Sp::new(s.to_owned(), node.loc);
                failures.record(
                    self,
                    sc.templates,
                    &err,
                    &text,
                    sc.file,
                    &sc.what,
                    &stage.id,
                );
                None
            }
        }
    }
}

/// What the fields of a kind need of each other, and the bounds of their literal values, that
/// its computation would refuse at run time (where a typo would become a disclosed failed
/// execution): `(message, where, hint)` each.
fn field_dependencies(kind: &str, fields: &[(Sp<String>, Sp<Node>)]) -> Vec<(String, Loc, String)> {
    let get = |k: &str| {
        fields
            .iter()
            .find(|(n, _)| n.value == k)
            .map(|(n, v)| (n.loc, v))
    };
    let mut out = Vec::new();
    let needs = |field: &str, other: &str, why: &str, out: &mut Vec<(String, Loc, String)>| {
        if let Some((loc, _)) = get(field)
            && get(other).is_none()
        {
            out.push((format!("`{field}` without `{other}`"), loc, why.to_owned()));
        }
    };
    match kind {
        "spearman" => needs(
            "seed",
            "permutations",
            "the seed draws permutations: give `permutations: N`, or leave the seed out for the t approximation",
            &mut out,
        ),
        "crossing" => {
            needs(
                "bootstrap",
                "seed",
                "a bootstrap is drawn from a seed: give `seed: S`",
                &mut out,
            );
            needs(
                "seed",
                "bootstrap",
                "the seed is the bootstrap's: give `bootstrap: R`, or leave the seed out",
                &mut out,
            );
            needs(
                "level",
                "bootstrap",
                "the level is the bootstrap interval's: give `bootstrap: R`, or leave the level out",
                &mut out,
            );
            if let Some((_, v)) = get("steps")
                && let Node::Seq(items) = &v.value
            {
                let xs: Vec<(f64, Loc)> = items
                    .iter()
                    .filter_map(|i| match i.value {
                        Node::Int(n) => Some((n as f64, i.loc)),
                        Node::Float(x) => Some((x, i.loc)),
                        _ => None,
                    })
                    .collect();
                if let Some(w) = xs.windows(2).find(|w| w[1].0 <= w[0].0) {
                    out.push((
                        format!("`steps` do not increase ({} after {})", w[1].0, w[0].0),
                        w[1].1,
                        "`steps` are the x-coordinates of the columns, in increasing order"
                            .to_owned(),
                    ));
                }
            }
        }
        "precision" => {
            if let Some((_, v)) = get("k")
                && matches!(v.value, Node::Int(n) if n < 1)
            {
                out.push((
                    "`k` below 1".to_owned(),
                    v.loc,
                    "precision at k flags the k best-scored items: k is 1 to the number of scores"
                        .to_owned(),
                ));
            }
        }
        _ => {}
    }
    out
}
