//! Runs: matrix expansion, then two rendering passes — every run's outputs first (so `out()`
//! can name any run), then dependencies and commands.

use minijinja::value::Value;

use super::*;

impl Validator<'_> {
    /// Expands every run; returns, per run declaration, the range of its stages (or `None` when
    /// the declaration has a problem that stops expansion).
    pub(super) fn expand_runs(
        &mut self,
        runs: &[Entry<'_, RunDecl>],
        preregs: &BTreeMap<&str, &Entry<'_, crate::project::manifest::PreregDecl>>,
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
            let Some(expansions) = self.expand(d.matrix.as_ref(), &what, e.file, stages.len())
            else {
                ranges.push(None);
                continue;
            };
            let start = stages.len();
            let params = d
                .params
                .as_ref()
                .map(|p| serde_json::Value::Object(p.value.clone()));
            for vars in expansions {
                let mut stage = new_stage(
                    e.id,
                    &vars,
                    Work::Run { cmd: String::new() },
                    e.file,
                    Some(d.status.value),
                    d.prereg.as_ref().map(|p| p.value.clone()),
                );
                stage.params = params.clone();
                stage.blind_to = d.blind_to.as_ref().map(|b| b.value.clone());
                stages.push(stage);
            }
            ranges.push(Some(start..stages.len()));
        }
        ranges
    }

    pub(super) fn render_runs(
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
                    &path.value,
                    path.loc,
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
                    &dep.value,
                    dep.loc,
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
                &d.cmd.value,
                d.cmd.loc,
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
                        // What the command reads through `out()` is a dependency too, so a
                        // changed upstream output changes this stage's key.
                        for p in log.paths {
                            if !deps.contains(&p) {
                                deps.push(p);
                            }
                        }
                        stage.freeze_seeds.extend(log.freeze_seeds);
                        stage.work = Work::Run { cmd: rendered };
                    }
                    Err(err) => {
                        failures.record(self, templates, &err, &d.cmd, e.file, &what, &stage.id)
                    }
                }
                stage.deps = deps;
            }
            failures.finish(self);
        }
        self.render_resources(runs, ranges, templates, stages);
    }

    /// `resources:` of every run: its strings are templates over the matrix variables and
    /// `params` (as `outs` are); each rendered value is checked as `sbatch` would read it.
    fn render_resources(
        &mut self,
        runs: &[Entry<'_, RunDecl>],
        ranges: &[Option<std::ops::Range<usize>>],
        templates: &Templates,
        stages: &mut [Stage],
    ) {
        use crate::project::resources as check;
        for (k, e) in runs.iter().enumerate() {
            let (Some(range), Some(res)) = (ranges[k].clone(), e.decl.value.resources.as_ref())
            else {
                continue;
            };
            let d = &e.decl.value;
            let what = format!("run `{}`", e.id.value);
            for (name, n) in [("cpus", &res.cpus), ("gpus", &res.gpus)] {
                if let Some(n) = n
                    && let Err(why) = check::check_count(n.value)
                {
                    self.push(Diagnostic::at(
                        format!("`resources.{name}` of {what} {why}"),
                        e.file,
                        n.loc,
                    ));
                }
            }
            // The string fields, each compiled once: (field, template text, check).
            type Check = fn(&str) -> Result<(), check::ResourceError>;
            let time: Check = |t| check::check_time(t).map(|_| ());
            let mut fields: Vec<(String, &Sp<String>, Check)> = Vec::new();
            if let Some(m) = &res.mem {
                fields.push(("mem".to_owned(), m, check::check_mem));
            }
            if let Some(t) = &res.time {
                fields.push(("time".to_owned(), t, time));
            }
            if let Some(p) = &res.partition {
                fields.push(("partition".to_owned(), p, check::check_partition));
            }
            for (i, a) in res.sbatch.iter().enumerate() {
                fields.push((format!("sbatch[{i}]"), a, check::check_sbatch_arg));
            }
            let vars = matrix_keys(d.matrix.as_ref());
            let params = d.params.as_ref().map(|p| &p.value);
            let mut compiled = Vec::new();
            for (name, text, check) in &fields {
                // A value without template syntax is the same in every expansion: checked once.
                let plain = !text.value.contains("{{") && !text.value.contains("{%");
                if plain && let Err(why) = check(&text.value) {
                    self.push(Diagnostic::at(
                        format!("`resources.{name}` of {what}: {why}"),
                        e.file,
                        text.loc,
                    ));
                    continue;
                }
                let t = self.compile(
                    templates,
                    &text.value,
                    text.loc,
                    e.file,
                    &what,
                    &vars,
                    params,
                    &[],
                    Scope::Outs,
                );
                if let Some(t) = t {
                    compiled.push((name, *text, *check, t, FirstFailure::default()));
                }
            }
            let cpus = res.cpus.as_ref().map(|n| n.value);
            let gpus = res.gpus.as_ref().map(|n| n.value);
            let params_value = params.map(|p| Value::from(minijinja::value::Serde(p)));
            for stage in &mut stages[range] {
                let ctx = context(&stage.vars, params_value.as_ref(), None, None);
                let mut r = crate::project::campaign::Resources {
                    cpus,
                    gpus,
                    ..Default::default()
                };
                for (name, text, check, t, failures) in &mut compiled {
                    templates.take_log();
                    let value = match t.render(&ctx) {
                        Ok(v) => v,
                        Err(err) => {
                            failures.record(self, templates, &err, text, e.file, &what, &stage.id);
                            continue;
                        }
                    };
                    if let Err(why) = check(&value) {
                        let d = Diagnostic::at(
                            format!("`resources.{name}` of {what}: {why}"),
                            e.file,
                            text.loc,
                        );
                        failures.first(self, d, &stage.id);
                        continue;
                    }
                    match name.as_str() {
                        "mem" => r.mem = Some(value),
                        "time" => r.time = Some(value),
                        "partition" => r.partition = Some(value),
                        _ => r.sbatch.push(value),
                    }
                }
                stage.resources = Some(r);
            }
            for (.., failures) in compiled {
                failures.finish(self);
            }
        }
    }

    /// Compiles one template field and checks the variables it uses.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn compile<'t>(
        &mut self,
        templates: &'t Templates,
        text: &'t str,
        at: Loc,
        file: FileId,
        what: &str,
        vars: &[&str],
        params: Option<&serde_json::Map<String, serde_json::Value>>,
        outs: &[&str],
        scope: Scope,
    ) -> Option<minijinja::Template<'t, 't>> {
        let t = match templates.env.template_from_str(text) {
            Ok(t) => t,
            Err(err) => {
                let needle = err
                    .range()
                    .and_then(|r| text.get(r))
                    .unwrap_or("")
                    .to_owned();
                let loc = locate(self.sources, file, at, &needle);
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
            let loc = locate(self.sources, file, at, &u.name);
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
}
