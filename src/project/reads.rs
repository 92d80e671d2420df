//! What a table template or a prediction rule reads, found in its syntax tree (minijinja's
//! parser, through its `unstable_machinery`; the version is pinned by `Cargo.lock`).
//!
//! A template reaches audit results only through `audits`: `audits["id"]` or `audits.id` (a
//! literal id), `audits[row.audit]` (an id taken from `context`, whose strings validation
//! already makes inputs of the table) or a key of `audits` itself (`{% for id in audits %}`).
//! Anything else that builds an id (`audits[name ~ "-x"]`, a macro argument, a value of
//! `predictions`) cannot be resolved before the audits run, so it is reported: the table would
//! otherwise render before the audit it reads and show a placeholder that no later `run` fixes.
//!
//! Values are tracked through `{% set %}`, `{% with %}` and `for` loops. A lookup on a literal
//! audit is followed along its attribute path (`audits["mia-x"].vs_null`, also through `set`
//! and `| at("a.b")`), so the fields it reads can be checked against its kind's result fields.

use std::collections::{BTreeSet, HashMap};

use minijinja::machinery::ast::{self, CallArg, Expr, Stmt};
use minijinja::machinery::{Span, parse, parse_expr};

/// Where something is written: a byte range of the template or expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct At {
    pub offset: usize,
    pub len: usize,
}

impl At {
    fn of(span: Span) -> At {
        At {
            offset: span.start_offset as usize,
            len: span.end_offset.saturating_sub(span.start_offset) as usize,
        }
    }
}

/// One step of a path read from a literal audit: a name, or a key computed at render time.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    Name(String, At),
    Dynamic,
}

/// A path read from the result of the literal audit `audit`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldRead {
    pub audit: String,
    pub path: Vec<Step>,
}

/// What a template or expression reads.
#[derive(Debug, Default)]
pub struct Reads {
    /// Audits named literally, with where.
    pub audits: Vec<(String, At)>,
    /// Paths read from literal audits (every prefix that was looked up).
    pub fields: Vec<FieldRead>,
    /// Lookups in `audits` whose id cannot be known before rendering: where, and what it was.
    pub unresolved: Vec<(At, String)>,
    /// The other globals it uses: `predictions`, `runs`, `splits`, `ledger`.
    pub globals: BTreeSet<String>,
}

/// Where a value comes from.
#[derive(Clone, Debug)]
enum Prov {
    Unknown,
    /// Navigated from `context` (its strings are already inputs of the table).
    Context,
    /// Constant strings (one of them).
    Strings(Vec<String>),
    /// A constant list of strings.
    List(Vec<String>),
    /// The `audits` global itself.
    Audits,
    /// A key of `audits` (one of the table's inputs).
    AuditKey,
    /// A value of an audit result: the literal audit and the path, when known.
    Cell(Option<(String, Vec<Step>)>),
}

/// Reads of a table template (`Err`: it does not parse; the renderer reports that).
pub fn template(source: &str) -> Result<Reads, String> {
    let mut syntax = minijinja::syntax::SyntaxConfig::builder();
    syntax.trim_blocks(true).lstrip_blocks(true);
    let syntax = syntax.build().map_err(|e| e.to_string())?;
    let tree = parse(source, "<template>", syntax).map_err(|e| e.to_string())?;
    let mut w = Walker::default();
    w.stmt(&tree);
    Ok(w.reads)
}

/// Reads of an expression (a prediction rule).
pub fn expression(source: &str) -> Result<Reads, String> {
    let e = parse_expr(source).map_err(|e| e.to_string())?;
    let mut w = Walker::default();
    w.expr(&e);
    Ok(w.reads)
}

#[derive(Default)]
struct Walker {
    scopes: Vec<HashMap<String, Prov>>,
    reads: Reads,
}

impl Walker {
    fn lookup(&self, name: &str) -> Option<&Prov> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }

    fn bind(&mut self, target: &Expr<'_>, p: Prov) {
        if self.scopes.is_empty() {
            self.scopes.push(HashMap::new());
        }
        match target {
            Expr::Var(v) => {
                if let Some(s) = self.scopes.last_mut() {
                    s.insert(v.id.to_owned(), p);
                }
            }
            Expr::List(l) => {
                for item in &l.items {
                    let each = match &p {
                        Prov::Context => Prov::Context,
                        _ => Prov::Unknown,
                    };
                    self.bind(item, each);
                }
            }
            Expr::Tuple(t) => {
                for item in &t.items {
                    let each = match &p {
                        Prov::Context => Prov::Context,
                        _ => Prov::Unknown,
                    };
                    self.bind(item, each);
                }
            }
            other => {
                self.expr(other);
            }
        }
    }

    fn body(&mut self, stmts: &[Stmt<'_>]) {
        for s in stmts {
            self.stmt(s);
        }
    }

    fn scoped(&mut self, f: impl FnOnce(&mut Walker)) {
        self.scopes.push(HashMap::new());
        f(self);
        self.scopes.pop();
    }

    fn stmt(&mut self, s: &Stmt<'_>) {
        match s {
            Stmt::Template(t) => self.body(&t.children),
            Stmt::EmitExpr(e) => {
                self.expr(&e.expr);
            }
            Stmt::EmitRaw(_) => {}
            Stmt::ForLoop(f) => {
                let item = match self.expr(&f.iter) {
                    Prov::Context => Prov::Context,
                    Prov::List(xs) => Prov::Strings(xs),
                    Prov::Audits => Prov::AuditKey,
                    Prov::Cell(_) => Prov::Cell(None),
                    _ => Prov::Unknown,
                };
                self.scoped(|w| {
                    w.bind(&f.target, item);
                    if let Some(e) = &f.filter_expr {
                        w.expr(e);
                    }
                    w.body(&f.body);
                });
                self.scoped(|w| w.body(&f.else_body));
            }
            Stmt::IfCond(c) => {
                self.expr(&c.expr);
                self.body(&c.true_body);
                self.body(&c.false_body);
            }
            Stmt::WithBlock(w) => self.scoped(|me| {
                for (target, e) in &w.assignments {
                    let p = me.expr(e);
                    me.bind(target, p);
                }
                me.body(&w.body);
            }),
            Stmt::Set(set) => {
                let p = self.expr(&set.expr);
                self.bind(&set.target, p);
            }
            Stmt::SetBlock(b) => {
                if let Some(f) = &b.filter {
                    self.expr(f);
                }
                self.body(&b.body);
                self.bind(&b.target, Prov::Unknown);
            }
            Stmt::AutoEscape(a) => {
                self.expr(&a.enabled);
                self.body(&a.body);
            }
            Stmt::FilterBlock(f) => {
                self.expr(&f.filter);
                self.body(&f.body);
            }
            Stmt::Block(b) => self.body(&b.body),
            Stmt::Import(i) => {
                self.expr(&i.expr);
                self.bind(&i.name, Prov::Unknown);
            }
            Stmt::FromImport(i) => {
                self.expr(&i.expr);
                for (name, alias) in &i.names {
                    self.bind(alias.as_ref().unwrap_or(name), Prov::Unknown);
                }
            }
            Stmt::Extends(e) => {
                self.expr(&e.name);
            }
            Stmt::Include(i) => {
                self.expr(&i.name);
            }
            Stmt::Macro(m) => self.macro_decl(m),
            Stmt::CallBlock(c) => {
                self.call(&c.call);
                self.macro_decl(&c.macro_decl);
            }
            Stmt::Do(d) => {
                self.call(&d.call);
            }
        }
    }

    fn macro_decl(&mut self, m: &ast::Macro<'_>) {
        for d in &m.defaults {
            self.expr(d);
        }
        // Arguments come from the caller: their origin is unknown here.
        self.scoped(|w| {
            for a in &m.args {
                w.bind(a, Prov::Unknown);
            }
            w.body(&m.body);
        });
        self.bind_name(m.name, Prov::Unknown);
    }

    fn bind_name(&mut self, name: &str, p: Prov) {
        if self.scopes.is_empty() {
            self.scopes.push(HashMap::new());
        }
        if let Some(s) = self.scopes.last_mut() {
            s.insert(name.to_owned(), p);
        }
    }

    fn args(&mut self, args: &[CallArg<'_>]) -> Vec<Prov> {
        args.iter()
            .map(|a| match a {
                CallArg::Pos(e) | CallArg::Kwarg(_, e) | CallArg::PosSplat(e) => self.expr(e),
                CallArg::KwargSplat(e) => self.expr(e),
            })
            .collect()
    }

    fn call(&mut self, c: &ast::Call<'_>) -> Prov {
        // A method of a context value (`context.rows.items()`) stays in the context.
        let base = match &c.expr {
            Expr::GetAttr(g) => {
                let p = self.expr(&g.expr);
                match p {
                    Prov::Context => Prov::Context,
                    Prov::Audits => {
                        self.whole(At::of(g.span()));
                        Prov::Unknown
                    }
                    _ => Prov::Unknown,
                }
            }
            other => {
                self.expr(other);
                Prov::Unknown
            }
        };
        self.args(&c.args);
        base
    }

    /// `audits` used other than by id.
    fn whole(&mut self, at: At) {
        self.reads.unresolved.push((
            at,
            "`audits` is used as a whole, not looked up by id".to_owned(),
        ));
    }

    /// A lookup of `key` in `audits`.
    fn audit_lookup(&mut self, key: Prov, key_at: At) -> Prov {
        match key {
            Prov::Strings(ids) => {
                for id in &ids {
                    self.reads.audits.push((id.clone(), key_at));
                }
                match <[String; 1]>::try_from(ids) {
                    Ok([id]) => Prov::Cell(Some((id, Vec::new()))),
                    Err(_) => Prov::Cell(None),
                }
            }
            Prov::Context | Prov::AuditKey => Prov::Cell(None),
            other => {
                let what = match other {
                    Prov::Cell(_) => "a value of an audit result",
                    Prov::Audits => "the `audits` global",
                    Prov::List(_) => "a list",
                    _ => "a value computed in the template, not taken from `context`",
                };
                self.reads
                    .unresolved
                    .push((key_at, format!("the audit id is {what}")));
                Prov::Cell(None)
            }
        }
    }

    fn step(&mut self, cell: Option<(String, Vec<Step>)>, step: Step) -> Prov {
        match cell {
            Some((audit, mut path)) => {
                path.push(step);
                self.reads.fields.push(FieldRead {
                    audit: audit.clone(),
                    path: path.clone(),
                });
                Prov::Cell(Some((audit, path)))
            }
            None => Prov::Cell(None),
        }
    }

    fn expr(&mut self, e: &Expr<'_>) -> Prov {
        match e {
            Expr::Var(v) => match self.lookup(v.id) {
                Some(p) => p.clone(),
                None => match v.id {
                    "context" => Prov::Context,
                    "audits" => Prov::Audits,
                    g @ ("predictions" | "runs" | "splits" | "ledger") => {
                        self.reads.globals.insert(g.to_owned());
                        Prov::Unknown
                    }
                    _ => Prov::Unknown,
                },
            },
            Expr::Const(c) => match c.value.as_str() {
                Some(s) => Prov::Strings(vec![s.to_owned()]),
                None => Prov::Unknown,
            },
            Expr::List(l) => {
                let items: Vec<Prov> = l.items.iter().map(|i| self.expr(i)).collect();
                let mut strings = Vec::new();
                for p in items {
                    match p {
                        Prov::Strings(s) if s.len() == 1 => strings.extend(s),
                        _ => return Prov::Unknown,
                    }
                }
                Prov::List(strings)
            }
            Expr::GetAttr(g) => {
                let base = self.expr(&g.expr);
                match base {
                    Prov::Audits => {
                        let at = At::of(g.span());
                        self.audit_lookup(Prov::Strings(vec![g.name.to_owned()]), at)
                    }
                    Prov::Context => Prov::Context,
                    Prov::Cell(c) => {
                        let at = name_at(g.span(), g.name);
                        self.step(c, Step::Name(g.name.to_owned(), at))
                    }
                    _ => Prov::Unknown,
                }
            }
            Expr::GetItem(g) => {
                let base = self.expr(&g.expr);
                let key_at = At::of(expr_span(&g.subscript_expr));
                let key = self.expr(&g.subscript_expr);
                match base {
                    Prov::Audits => self.audit_lookup(key, key_at),
                    Prov::Context => Prov::Context,
                    Prov::Cell(c) => {
                        let step = match key {
                            Prov::Strings(s) if s.len() == 1 => {
                                let at = At {
                                    offset: key_at.offset + 1,
                                    len: key_at.len.saturating_sub(2),
                                };
                                Step::Name(s[0].clone(), at)
                            }
                            _ => Step::Dynamic,
                        };
                        self.step(c, step)
                    }
                    _ => Prov::Unknown,
                }
            }
            Expr::Slice(s) => {
                let base = self.expr(&s.expr);
                for x in [&s.start, &s.stop, &s.step].into_iter().flatten() {
                    self.expr(x);
                }
                match base {
                    Prov::Context => Prov::Context,
                    Prov::List(l) => Prov::List(l),
                    _ => Prov::Unknown,
                }
            }
            Expr::UnaryOp(u) => {
                self.expr(&u.expr);
                Prov::Unknown
            }
            Expr::BinOp(b) => {
                let l = self.expr(&b.left);
                let r = self.expr(&b.right);
                match (b.op, l, r) {
                    (
                        ast::BinOpKind::Concat | ast::BinOpKind::Add,
                        Prov::Strings(a),
                        Prov::Strings(c),
                    ) if a.len() == 1 && c.len() == 1 => {
                        Prov::Strings(vec![format!("{}{}", a[0], c[0])])
                    }
                    _ => Prov::Unknown,
                }
            }
            Expr::Compare(c) => {
                self.expr(&c.expr);
                for op in &c.ops {
                    self.expr(&op.expr);
                }
                Prov::Unknown
            }
            Expr::IfExpr(i) => {
                self.expr(&i.test_expr);
                let a = self.expr(&i.true_expr);
                let b = match &i.false_expr {
                    Some(f) => self.expr(f),
                    None => Prov::Unknown,
                };
                match (a, b) {
                    (Prov::Strings(mut x), Prov::Strings(y)) => {
                        x.extend(y);
                        Prov::Strings(x)
                    }
                    (Prov::Context, Prov::Context) => Prov::Context,
                    _ => Prov::Unknown,
                }
            }
            Expr::Filter(f) => {
                let base = match &f.expr {
                    Some(x) => self.expr(x),
                    None => Prov::Unknown,
                };
                let args = self.args(&f.args);
                match (base, f.name) {
                    (Prov::Audits, _) => {
                        let mut span = e_span(e);
                        if let Some(x) = &f.expr {
                            span.start_offset = e_span(x).start_offset;
                        }
                        self.whole(At::of(span));
                        Prov::Unknown
                    }
                    (Prov::Cell(c), "at") => match args.first() {
                        Some(Prov::Strings(s)) if s.len() == 1 => {
                            let mut p = Prov::Cell(c);
                            for part in s[0].split('.').filter(|x| !x.is_empty()) {
                                let Prov::Cell(cur) = p else { break };
                                let at = At::of(e_span(e));
                                p = self.step(cur, Step::Name(part.to_owned(), at));
                            }
                            p
                        }
                        _ => Prov::Cell(None),
                    },
                    (Prov::Cell(_), _) => Prov::Cell(None),
                    (
                        Prov::Context,
                        "list" | "selectattr" | "rejectattr" | "sort" | "reverse" | "first"
                        | "last" | "unique" | "batch" | "slice" | "dictsort" | "items" | "default"
                        | "d",
                    ) => Prov::Context,
                    (Prov::List(l), "list" | "sort" | "reverse" | "unique") => Prov::List(l),
                    _ => Prov::Unknown,
                }
            }
            Expr::Test(t) => {
                self.expr(&t.expr);
                self.args(&t.args);
                Prov::Unknown
            }
            Expr::Call(c) => self.call(c),
            Expr::Tuple(t) => {
                for i in &t.items {
                    self.expr(i);
                }
                Prov::Unknown
            }
            Expr::Map(m) => {
                for k in &m.keys {
                    self.expr(k);
                }
                for v in &m.values {
                    self.expr(v);
                }
                Prov::Unknown
            }
        }
    }
}

/// The span of an expression.
fn expr_span(e: &Expr<'_>) -> Span {
    e_span(e)
}

fn e_span(e: &Expr<'_>) -> Span {
    match e {
        Expr::Var(x) => x.span(),
        Expr::Const(x) => x.span(),
        Expr::Slice(x) => x.span(),
        Expr::UnaryOp(x) => x.span(),
        Expr::BinOp(x) => x.span(),
        Expr::Compare(x) => x.span(),
        Expr::IfExpr(x) => x.span(),
        Expr::Filter(x) => x.span(),
        Expr::Test(x) => x.span(),
        Expr::GetAttr(x) => x.span(),
        Expr::GetItem(x) => x.span(),
        Expr::Call(x) => x.span(),
        Expr::List(x) => x.span(),
        Expr::Tuple(x) => x.span(),
        Expr::Map(x) => x.span(),
    }
}

/// The attribute name at the end of a `x.name` span.
fn name_at(span: Span, name: &str) -> At {
    let end = span.end_offset as usize;
    At {
        offset: end.saturating_sub(name.len()),
        len: name.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(r: &Reads) -> Vec<&str> {
        r.audits.iter().map(|(a, _)| a.as_str()).collect()
    }

    #[test]
    fn literal_audits_are_found_with_their_fields() {
        let src = "{{ audits[\"train-loss\"].mean | num(2) }} {{ audits.other }}\n\
                   {% set a = audits['x'] %}{{ a.regions.BRANCH.mean }} {{ a | at(\"by_region.B.frames\") }}";
        let r = template(src).unwrap();
        assert_eq!(ids(&r), ["train-loss", "other", "x"]);
        let (_, at) = &r.audits[0];
        assert_eq!(&src[at.offset..at.offset + at.len], "\"train-loss\"");
        let paths: Vec<String> = r
            .fields
            .iter()
            .map(|f| {
                let p: Vec<&str> = f
                    .path
                    .iter()
                    .map(|s| match s {
                        Step::Name(n, _) => n.as_str(),
                        Step::Dynamic => "*",
                    })
                    .collect();
                format!("{}:{}", f.audit, p.join("."))
            })
            .collect();
        assert!(paths.contains(&"train-loss:mean".to_owned()), "{paths:?}");
        assert!(
            paths.contains(&"x:regions.BRANCH.mean".to_owned()),
            "{paths:?}"
        );
        assert!(
            paths.contains(&"x:by_region.B.frames".to_owned()),
            "{paths:?}"
        );
        let f = &r.fields[0];
        let Step::Name(_, at) = &f.path[0] else {
            panic!()
        };
        assert_eq!(&src[at.offset..at.offset + at.len], "mean");
        assert!(r.unresolved.is_empty(), "{:?}", r.unresolved);
    }

    #[test]
    fn ids_from_context_and_loops_resolve_and_built_ones_do_not() {
        let ok = "{% for row in context.rows %}{{ audits[row.audit].auc }}{% endfor %}\
                  {% for id in [\"a\", \"b\"] %}{{ audits[id].p }}{% endfor %}\
                  {% for k in audits %}{{ audits[k].p }}{% endfor %}\
                  {{ audits[context.rows[0].audit] }} {{ predictions | length }}";
        let r = template(ok).unwrap();
        assert!(r.unresolved.is_empty(), "{:?}", r.unresolved);
        assert_eq!(ids(&r), ["a", "b"]);
        assert!(r.globals.contains("predictions"));
        let bad = "{% set n = \"train\" %}{{ audits[n ~ context.suffix].mean }}\n\
                   {% macro m(id) %}{{ audits[id] }}{% endmacro %}{{ audits | length }}";
        let r = template(bad).unwrap();
        let at: Vec<&str> = r
            .unresolved
            .iter()
            .map(|(a, _)| &bad[a.offset..a.offset + a.len])
            .collect();
        assert_eq!(at, ["n ~ context.suffix", "id", "audits | length"]);
    }

    #[test]
    fn the_ledger_is_a_global_read_however_it_is_reached() {
        for src in [
            "{% for r in ledger %}{{ r | entry(\"id\") }}{% endfor %}",
            "{% set rows = ledger | selectattr(\"kind\", \"eq\", \"freeze\") %}{{ rows | length }}",
            "{% macro m() %}{{ ledger[0].id }}{% endmacro %}{{ m() }}",
        ] {
            assert!(template(src).unwrap().globals.contains("ledger"), "{src}");
        }
        // A variable of its own named `ledger` is not the global.
        let own = "{% for ledger in context.rows %}{{ ledger }}{% endfor %}";
        assert!(!template(own).unwrap().globals.contains("ledger"));
    }

    #[test]
    fn rules_are_expressions() {
        let r = expression("audits[\"mia-x\"].vs_nul > 0 and audits[\"g\"].p < 0.05").unwrap();
        assert_eq!(ids(&r), ["mia-x", "g"]);
        assert_eq!(r.fields.len(), 2);
    }
}
