//! Figures: every built-in figure template rendered from synthetic audit results, compiled
//! with pdflatex (with pgfplots), on complete inputs and on inputs with a value missing; the
//! sidecar's plotted values; refusals; and the `values` template's `\dv`.

use serde_json::{Value, json};

use crate::tables::{C, E, Fixture, closure, compile, mia, pdflatex};
use dossier::project::manifest::Status;
use dossier::render::latex::Shown;

const PLACEHOLDER: &str = r"\textcolor{red}{\textbf{??}}";

fn divergence(scale: f64) -> Value {
    let profile =
        |base: f64| -> Vec<f64> { (0..6).map(|k| scale * (base + 0.1 * k as f64)).collect() };
    json!({"kind": "divergence",
           "profile": {"PRE": profile(0.2), "BRANCH": profile(1.0), "POST": profile(0.3)},
           "regions": {"PRE": {"mean": 0.45 * scale, "lo": 0.4, "hi": 0.5},
                       "BRANCH": {"mean": 1.25 * scale, "lo": 1.1, "hi": 1.4},
                       "POST": {"mean": 0.55 * scale, "lo": 0.5, "hi": 0.6}}})
}

fn floor() -> Value {
    json!({"kind": "floor", "regions": {
        "PRE": {"mean": 0.21, "sd": 0.02, "pairs": 3},
        "BRANCH": {"mean": 0.33, "sd": 0.04, "pairs": 3},
        "POST": {"mean": 0.25, "sd": 0.03, "pairs": 3}}})
}

fn quantiles(q: [f64; 5]) -> Value {
    json!({"kind": "quantiles", "n": 19, "q05": q[0], "q25": q[1], "q50": q[2], "q75": q[3], "q95": q[4]})
}

/// The context each template documents, with every audit present (`missing`: one audit of a
/// series has no result).
fn profile(missing: bool) -> Fixture {
    let mut f = Fixture::new(json!({
        "regions": ["PRE", "BRANCH", "POST"], "steps": 6,
        "ylabel": "divergence from the retrains",
        "series": [{"tex": "$\\theta_0$", "audit": "div-theta0"},
                   {"label": "redirect (R200)", "audit": "div-r200"}],
        "band": {"label": "floor (retrains 1-3)", "audit": "floor"}}));
    f.add("div-theta0", C, divergence(1.0));
    if !missing {
        f.add("div-r200", E, divergence(0.5));
    }
    f.add("floor", C, floor());
    f
}

fn ladder(missing: bool) -> Fixture {
    let mut f = Fixture::new(json!({
        "xlabel": "ascent budget (steps)", "ylabel": "membership AUC", "xmode": "log",
        "series": [{"label": "ascent", "y": "auc", "lo": "auc_lo", "hi": "auc_hi",
                    "points": [{"x": 50, "audit": "mia-a50"}, {"x": 100, "audit": "mia-a100"},
                               {"x": 200, "audit": "mia-a200"}]}],
        "band": {"label": "retrain null", "audit": "mia-a50", "center": "null_auc_mean",
                 "halfwidth": "null_auc_sd"}}));
    f.add("mia-a50", C, mia(0.61, 0.52, 0.70, 0.43, 1.0));
    f.add("mia-a100", E, mia(0.83, 0.75, 0.90, 0.43, 1.4));
    if !missing {
        f.add("mia-a200", C, mia(0.964, 0.93, 0.99, 0.43, 2.1));
    }
    f
}

fn intervals(missing: bool) -> Fixture {
    let mut f = Fixture::new(json!({
        "ylabel": "gap closed at BRANCH (\\%)",
        "y": "regions.BRANCH.closure_pct", "lo": "regions.BRANCH.lo", "hi": "regions.BRANCH.hi",
        "rows": [{"label": "FT", "audit": "closure-ft"}, {"label": "redirect", "audit": "closure-r200"},
                 {"label": "ascent", "audit": "closure-a400"}],
        "lines": [{"y": 0, "label": "theta0"}, {"y": 100, "label": "floor"}]}));
    f.add("closure-ft", C, closure(4.2));
    f.add("closure-r200", E, closure(73.2));
    if !missing {
        f.add("closure-a400", C, closure(31.5));
    }
    f
}

fn quantile_boxes(missing: bool) -> Fixture {
    let mut f = Fixture::new(json!({
        "ylabel": "final training loss",
        "groups": [{"label": "fleet", "audit": "q-fleet"}, {"tex": "$\\theta_0$", "audit": "q-theta0"}]}));
    f.add(
        "q-fleet",
        C,
        quantiles([0.150, 0.151, 0.1513, 0.1517, 0.152]),
    );
    if !missing {
        f.add("q-theta0", E, quantiles([0.18, 0.183, 0.185, 0.186, 0.188]));
    }
    f
}

fn fixtures(missing: bool) -> Vec<(&'static str, Fixture)> {
    vec![
        ("profile", profile(missing)),
        ("ladder", ladder(missing)),
        ("intervals", intervals(missing)),
        ("quantiles", quantile_boxes(missing)),
    ]
}

#[test]
fn figures_every_builtin_has_a_fixture() {
    let mut names: Vec<_> = dossier::project::builtins::builtins()
        .iter()
        .filter(|b| b.figure)
        .map(|b| b.name)
        .collect();
    let mut covered: Vec<_> = fixtures(false).into_iter().map(|(n, _)| n).collect();
    names.sort_unstable();
    covered.sort_unstable();
    assert_eq!(names, covered);
}

#[test]
fn figures_compile_with_pdflatex_complete_and_with_a_value_missing() {
    let Some(_) = pdflatex() else { return };
    let dir = tempfile::tempdir().unwrap();
    for missing in [false, true] {
        for (name, f) in fixtures(missing) {
            let r = f.render(name);
            let file = format!("{name}-{missing}");
            if let Err(log) = compile(dir.path(), &file, &r.tex) {
                panic!(
                    "`{name}` (missing: {missing}) does not compile:\n{}\n--- log ---\n{log}",
                    r.tex
                );
            }
        }
    }
}

#[test]
fn figures_a_missing_value_is_a_red_placeholder_never_a_number() {
    for (name, f) in fixtures(false) {
        let r = f.render(name);
        assert_eq!(r.placeholders, 0, "{name}:\n{}", r.tex);
        assert!(!r.tex.contains(PLACEHOLDER), "{name}");
    }
    for (name, f) in fixtures(true) {
        let r = f.render(name);
        let shown = r.tex.matches(PLACEHOLDER).count();
        assert!(r.placeholders >= 1, "{name}:\n{}", r.tex);
        assert_eq!(r.placeholders, shown, "{name}:\n{}", r.tex);
        // Drawn in the plot, where the point would be.
        assert!(
            r.tex
                .lines()
                .any(|l| l.starts_with(r"\node[text=red") && l.contains(PLACEHOLDER)),
            "{name}:\n{}",
            r.tex
        );
        for c in r
            .sidecar
            .cells
            .iter()
            .filter(|c| c.shown == Shown::Placeholder)
        {
            assert_eq!(c.hash, None, "{name}: {c:?}");
        }
    }
    // A series with a missing point shows the placeholder in its legend entry too.
    for name in ["profile", "ladder"] {
        let f = fixtures(true)
            .into_iter()
            .find(|(n, _)| *n == name)
            .unwrap()
            .1;
        let r = f.render(name);
        assert!(
            r.tex
                .lines()
                .any(|l| l.starts_with(r"\addlegendentry") && l.contains(PLACEHOLDER)),
            "{name}:\n{}",
            r.tex
        );
    }
}

#[test]
fn figures_sidecar_lists_every_plotted_value_with_its_series_hash_and_status() {
    let f = ladder(false);
    let r = f.render("ladder");
    let ys: Vec<_> = r
        .sidecar
        .cells
        .iter()
        .filter(|c| c.plot.as_ref().and_then(|p| p.role.as_deref()) == Some("y"))
        .collect();
    assert_eq!(ys.len(), 3);
    for (c, (x, audit)) in ys
        .iter()
        .zip([(50, "mia-a50"), (100, "mia-a100"), (200, "mia-a200")])
    {
        let plot = c.plot.as_ref().unwrap();
        assert_eq!(plot.series.as_deref(), Some("ascent"));
        assert_eq!(plot.x, Some(json!(x)));
        assert_eq!(c.audit.as_deref(), Some(audit));
        assert_eq!(c.fields, vec!["auc".to_owned()]);
        let a = &f.audits[audit];
        assert_eq!(c.hash.as_deref(), Some(a.hash.as_str()));
        assert_eq!(c.status, Some(a.status));
        // The number plotted is the result's own, to the last digit, with no marker.
        assert_eq!(c.text, a.result["auc"].to_string());
        assert!(r.tex.contains(&format!("{x} {}", c.text)), "{}", r.tex);
    }
    // The exploratory point marks the series' legend entry, once.
    let legend = r
        .tex
        .lines()
        .find(|l| l.starts_with(r"\addlegendentry{ascent"))
        .unwrap();
    assert_eq!(legend, r"\addlegendentry{ascent$^\dagger$}");
    // Every value plotted in the profile comes from a `coord` cell.
    let r = profile(false).render("profile");
    let coords = r
        .sidecar
        .cells
        .iter()
        .filter(|c| {
            c.filter == Some("coord")
                && c.plot
                    .as_ref()
                    .is_some_and(|p| p.role.as_deref() == Some("y"))
        })
        .count();
    assert_eq!(coords, 2 * 3 * 6);
}

#[test]
fn figures_a_series_weaker_than_required_is_refused() {
    let f = ladder(false);
    let source = dossier::project::builtins::builtin("ladder").unwrap();
    let markers = Default::default();
    let mut input = dossier::render::latex::TableInput::new("ladder", source, &f.audits, &markers);
    input.context = f.context.clone();
    input.require = Status::Confirmatory;
    let r = dossier::render::latex::render(&input).unwrap();
    assert_eq!(r.refused, vec!["mia-a100".to_owned()]);
    assert!(
        r.tex.contains(r"\textcolor{red}{\textbf{refused}}"),
        "{}",
        r.tex
    );
    // Its number is drawn nowhere.
    assert!(!r.tex.contains("0.83"), "{}", r.tex);
}

#[test]
fn values_define_every_key_with_its_marker_and_a_missing_one_warns() {
    let r = crate::tables::fixture("values").render("values");
    let def = |key: &str| {
        r.tex
            .lines()
            .find(|l| l.contains(&format!(r"\csname dv@{key}\endcsname")))
            .unwrap_or_else(|| panic!("{key}:\n{}", r.tex))
            .to_owned()
    };
    assert!(def("r200-closure").ends_with("{73.2}"), "{}", r.tex);
    assert!(
        def("r200-closure-ci").ends_with("{[67.2, 79.2]}"),
        "{}",
        r.tex
    );
    assert!(def("ceiling").ends_with("{19/20}"), "{}", r.tex);
    assert!(def("mia.r200").ends_with(r"{0.562$^\dagger$}"), "{}", r.tex);
    let missing = def("not-run");
    assert!(missing.contains(r"\dvmissing{not-run}"), "{missing}");
    assert!(missing.ends_with(&format!("{PLACEHOLDER}}}")), "{missing}");
    assert_eq!(r.placeholders, 1);

    let Some(_) = pdflatex() else { return };
    let dir = tempfile::tempdir().unwrap();
    let body = format!(
        "{}\nclosure \\dv{{r200-closure}} {{\\dv{{r200-closure-ci}}}}, AUC \\dv{{mia.r200}}, \\dv{{not-run}}, \\dv{{no-such-key}}\n",
        r.tex
    );
    compile(dir.path(), "values", &body).unwrap_or_else(|log| panic!("{log}"));
    let log = std::fs::read_to_string(dir.path().join("values.log")).unwrap();
    assert!(
        log.contains("Package dossier Warning: the value `not-run' is missing"),
        "{log}"
    );
    assert!(
        log.contains(r"Package dossier Warning: \dv{no-such-key} is not defined"),
        "{log}"
    );
    assert!(!log.contains("r200-closure' is missing"), "{log}");
}

/// Renders a project template (text) over the ladder fixture's audits.
fn render_text(source: &str, f: &Fixture) -> Result<dossier::render::latex::Rendered, String> {
    let markers = Default::default();
    let mut input = dossier::render::latex::TableInput::new("own", source, &f.audits, &markers);
    input.context = f.context.clone();
    dossier::render::latex::render(&input).map_err(|e| e.to_string())
}

#[test]
fn figures_a_point_without_its_interval_is_not_drawn_silently() {
    // `hi` names a field the results lack: every point is a placeholder, in the plot and in
    // the legend, and no row is drawn.
    let mut f = ladder(false);
    f.context["series"][0]["hi"] = json!("auc_hix");
    let r = f.render("ladder");
    assert_eq!(r.placeholders, 3 + 1, "{}", r.tex);
    assert!(!r.tex.contains(r"\addplot+[thick"), "{}", r.tex);
    // A null bound: the point is not drawn, and `---` says so where it would be.
    let mut f = ladder(false);
    let mut a = f.audits["mia-a100"].result.clone();
    a["auc_lo"] = Value::Null;
    f.add("mia-a100", E, a);
    let r = f.render("ladder");
    assert_eq!(r.placeholders, 0, "{}", r.tex);
    assert!(
        r.tex
            .lines()
            .any(|l| l.starts_with(r"\node[text=red") && l.ends_with("{---};")),
        "{}",
        r.tex
    );
    assert!(!r.tex.contains("\n100 0.83"), "{}", r.tex);
}

#[test]
fn figures_contexts_a_template_cannot_draw_fail_with_a_reason() {
    let mut f = ladder(false);
    f.context["series"][0]["points"][0]["x"] = json!(0);
    let source = dossier::project::builtins::builtin("ladder").unwrap();
    let err = render_text(source, &f).unwrap_err();
    assert!(err.contains("cannot be drawn on a log axis"), "{err}");
    f.context["series"] = json!([]);
    let err = render_text(source, &f).unwrap_err();
    assert!(err.contains("at least one series"), "{err}");
    // The profile's steps come from the profiles; a `steps` too small is refused.
    let mut f = profile(false);
    f.context.as_object_mut().unwrap().remove("steps");
    let r = f.render("profile");
    assert!(r.tex.contains("xmax=18-0.5"), "{}", r.tex);
    f.context["steps"] = json!(2);
    let err = render_text(dossier::project::builtins::builtin("profile").unwrap(), &f).unwrap_err();
    assert!(err.contains("longest profile (6 steps)"), "{err}");
}

#[test]
fn a_value_captured_and_cut_or_replaced_is_still_the_value() {
    let f = ladder(false);
    // `replace` sees only the cell's bracket, never its digits.
    let r = render_text(
        r#"{% set x %}{{ audits["mia-a50"].auc | coord(series="s", x=1, role="y") }}{% endset %}{{ x | replace("0.61", "0.99") }}"#,
        &f,
    )
    .unwrap();
    assert_eq!(r.tex, "0.61\n");
    assert_eq!(r.sidecar.cells[0].text, "0.61");
    // Cutting it breaks the bracket, which fails the rendering.
    for cut in ["x[1:]", "x[:-1]", "x[2:]"] {
        let t = format!(
            r#"{{% set x %}}{{{{ audits["mia-a50"].auc | coord }}}}{{% endset %}}{{{{ {cut} }}}}"#
        );
        let r = render_text(&t, &f);
        assert!(
            r.is_err() || !r.as_ref().unwrap().tex.contains('6'),
            "{cut}: {r:?}"
        );
    }
    // A mark's index is no digit a template could print: a piece sliced out prints nothing.
    let t = r#"{% set x %}{{ audits["mia-a50"].auc | num(2) }}{% endset %}AUC 0.{{ x[1:2] }}{{ x[1:2] }}"#;
    let r = render_text(t, &f);
    assert!(r.as_ref().map_or(true, |r| r.tex == "AUC 0.\n"), "{r:?}");
    // A digit touching a value would print another number.
    let err = render_text(r#"1{{ audits["mia-a50"].auc | num(2) }}9"#, &f).unwrap_err();
    assert!(err.contains("a digit touches a value"), "{err}");
    // A plotted value must come from an audit result.
    let err = render_text(r#"{{ 0.5 | coord(series="s", role="y") }}"#, &f).unwrap_err();
    assert!(err.contains("plain data"), "{err}");
    // A label with a blank line is one line: the options of an axis hold no paragraph break.
    let mut f = intervals(false);
    f.context["rows"][0]["label"] = json!("a\n\nb");
    let r = f.render("intervals");
    assert!(r.tex.contains("{a b}"), "{}", r.tex);
}

/// What a built-in figure's or values table's context names is checked by `validate`, with
/// the manifest's position: an undeclared audit, a format that is no filter (or that smuggles
/// LaTeX in a name), a value without a field.
#[test]
fn validate_checks_figure_and_values_contexts() {
    let manifest = r#"runs:
  gen:
    cmd: echo 1.5 > {{ outs.o }}
    outs: {o: out/v.txt}
    status: exploratory
audits:
  q:
    kind: quantiles
    values: out("gen", "o")
figures:
  box:
    template: quantiles
    out: figures/box.tex
    context: {groups: [{label: all, audit: qq}], ylable: value}
  wrong-kind:
    template: trials
    out: figures/t.tex
tables:
  vals:
    template: values
    out: values.tex
    context:
      values:
        - {key: a, audit: q, field: q50, format: 'p(3, "\mbox{0.049}")'}
        - {key: b, audit: q, format: num(2)}
        - {key: c, audit: q, field: q50, format: bogus(1)}
        - {key: D, audit: q, field: q50}
        - {key: e, audit: q, field: q5O}
        - {key: f, audit: q, field: params.field}
  vals2:
    template: values
    out: values2.tex
    context:
      values:
        - {key: a, audit: q, field: q95}
"#;
    let p = crate::harness::Project::with_manifest(manifest);
    let out = p.run(&["validate"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    for want in [
        "the context of figure `box` names audit `qq`, which is not declared",
        "did you mean `q`?",
        "`trials` is a built-in table template, not a figure template, in figure `wrong-kind`",
        r"`\mbox{0.049}` in `p(3, ",
        "value `b` of table `vals` has no `field`",
        "unknown format `bogus`",
        "value key `D` of table `vals` is not of the form",
        "has the key `ylable`, which the built-in template `quantiles` does not read",
        "did you mean `ylabel`?",
        "value `e` of table `vals` reads `q5O` of `q`, which a `quantiles` result does not have",
        "`params` says how the result was computed, not what it measured",
        "is given by table `",
        "manifests/main.yaml:",
    ] {
        assert!(out.stderr.contains(want), "{want}:\n{}", out.stderr);
    }
}

/// `release:` (or any manifest section) written in `dossier.yaml` says where it goes.
#[test]
fn a_manifest_section_in_the_root_file_says_where_it_goes() {
    let p = crate::harness::Project::empty().file(
        "dossier.yaml",
        "dossier: 1\nproject: t\nversion: \"1\"\ninclude: [manifests/*.yaml]\nrelease:\n  include: [\"paper/*.tex\"]\n",
    );
    let out = p.run(&["validate"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("dossier.yaml:5:1")
            && out.stderr.contains(
                "`release` is a manifest section: put it in a manifest file that `include` lists"
            ),
        "{}",
        out.stderr
    );
}

/// `{{ var }}` inside `out("...")` is text: the hint shows the expression that was meant.
#[test]
fn a_template_variable_inside_an_out_selector_gets_the_expression_as_a_hint() {
    let p = crate::harness::Project::with_manifest(
        "runs:\n  trials:\n    matrix: {budget: [1, 2]}\n    cmd: echo {{ budget }} > {{ outs.t }}\n    outs: {t: \"out/t{{ budget }}.txt\"}\n    status: exploratory\naudits:\n  s:\n    kind: summary\n    matrix: {budget: [1, 2]}\n    values: out(\"trials@budget={{ budget }}\", \"t\")\n",
    );
    let out = p.run(&["validate"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("as in `out(\"trials@budget=\" ~ budget, ...)`"),
        "{}",
        out.stderr
    );
}
