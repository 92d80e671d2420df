//! Unit tests of the renderer: filters on cells, statuses, placeholders, errors.

use std::collections::BTreeMap;

use serde_json::json;

use super::*;

fn audit(result: serde_json::Value, status: Status) -> AuditInput {
    AuditInput {
        result,
        status,
        hash: format!("{:064x}", 7),
    }
}

fn one(id: &str, result: serde_json::Value, status: Status) -> BTreeMap<String, AuditInput> {
    BTreeMap::from([(id.to_owned(), audit(result, status))])
}

fn render_with(
    source: &str,
    audits: &BTreeMap<String, AuditInput>,
    context: serde_json::Value,
) -> Result<Rendered, RenderError> {
    let markers = BTreeMap::new();
    let mut input = TableInput::new("t", source, audits, &markers);
    input.context = context;
    render(&input)
}

fn tex(source: &str, audits: &BTreeMap<String, AuditInput>) -> String {
    render_with(source, audits, json!({})).unwrap().tex
}

fn mia() -> serde_json::Value {
    json!({"auc": 0.9897, "auc_lo": 0.96, "auc_hi": 1.0, "vs_null": -0.1149,
           "mem_over_null": 0.4412, "mem_over_null_lo": 0.40, "mem_over_null_hi": 0.48})
}

#[test]
fn filters_format_cells() {
    let a = one("m", mia(), Status::Confirmatory);
    assert_eq!(tex("{{ audits.m.auc | num(3) }}", &a), "0.990\n");
    assert_eq!(tex("{{ audits.m.auc | pct(1) }}", &a), "99.0\n");
    assert_eq!(
        tex("{{ audits.m.vs_null | signed(2) }}", &a),
        "\\ensuremath{-}0.11\n"
    );
    assert_eq!(tex("{{ audits.m.auc | ci(2) }}", &a), "[0.96, 1.00]\n");
    assert_eq!(
        tex("{{ audits.m | ci(2, 'mem_over_null') }}", &a),
        "[0.40, 0.48]\n"
    );
}

#[test]
fn ci_pm_and_frac_read_mappings_and_siblings() {
    let w = one(
        "w",
        json!({"estimate": 0.9, "lo": 0.699, "hi": 0.972, "successes": 18, "trials": 20}),
        Status::Confirmatory,
    );
    assert_eq!(tex("{{ audits.w | ci(2) }}", &w), "[0.70, 0.97]\n");
    assert_eq!(tex("{{ audits.w | frac }}", &w), "18/20\n");
    assert_eq!(tex("{{ audits.w.successes | frac }}", &w), "18/20\n");
    let f = one(
        "f",
        json!({"regions": {"BRANCH": {"mean": 1.8123, "sd": 0.0712, "pairs": 3}}}),
        Status::Confirmatory,
    );
    assert_eq!(
        tex("{{ audits.f.regions.BRANCH | pm(2) }}", &f),
        "$1.81\\pm0.07$\n"
    );
    let welch = one(
        "x",
        json!({"mean_a": 72.64, "sd_a": 5.2534, "mean_b": 57.87, "sd_b": 5.4}),
        Status::Confirmatory,
    );
    assert_eq!(
        tex("{{ audits.x.mean_a | pm(1, 2) }}", &welch),
        "$72.6\\pm5.25$\n"
    );
    let c = one(
        "c",
        json!({"regions": {"BRANCH": {"closure_pct": 24.94, "lo": 18.2, "hi": 31.0, "reason": null}}}),
        Status::Confirmatory,
    );
    assert_eq!(
        tex("{{ audits.c.regions.BRANCH.closure_pct | ci(1) }}", &c),
        "[18.2, 31.0]\n"
    );
}

#[test]
fn p_values_and_booleans() {
    let m = one(
        "m",
        json!({"b": 11, "c": 0, "p": 0.000977, "reject": true}),
        Status::Confirmatory,
    );
    assert_eq!(tex("{{ audits.m.p | p(3) }}", &m), "$<10^{-3}$\n");
    assert_eq!(tex("{{ audits.m.p | p(3, 'p') }}", &m), "$p{<}10^{-3}$\n");
    assert_eq!(tex("{{ audits.m.b }}/{{ audits.m.c }}", &m), "11/0\n");
    assert_eq!(
        tex("{{ audits.m.reject | yesno('rejected', 'kept') }}", &m),
        "rejected\n"
    );
}

#[test]
fn missing_audit_or_field_is_a_counted_red_placeholder() {
    let a = one("m", mia(), Status::Confirmatory);
    let r = render_with(
        "{{ audits.nope.auc | num(3) }} & {{ audits.m.nope | num(2) }} & {{ audits.m | ci(2) }} & {{ context.missing }}",
        &a,
        json!({}),
    )
    .unwrap();
    assert_eq!(r.placeholders, 4);
    assert_eq!(r.tex.matches(PLACEHOLDER).count(), 4);
    assert!(
        !r.tex.contains("0."),
        "a placeholder never shows a number: {}",
        r.tex
    );
}

#[test]
fn null_with_a_reason_is_a_dash_not_a_placeholder() {
    let c = one(
        "c",
        json!({"regions": {"BRANCH": {"closure_pct": null, "lo": null, "hi": null,
                                      "reason": "base - floor <= 2 sd"}}}),
        Status::Confirmatory,
    );
    let r = render_with(
        "{{ audits.c.regions.BRANCH.closure_pct | signed(1) }} {{ audits.c.regions.BRANCH | ci(1) }}",
        &c,
        json!({}),
    )
    .unwrap();
    assert_eq!(r.tex, "--- ---\n");
    assert_eq!(r.placeholders, 0);
    assert_eq!(r.sidecar.cells[0].shown, Shown::Null);
    assert_eq!(
        r.sidecar.cells[0].reason.as_deref(),
        Some("base - floor <= 2 sd")
    );
}

#[test]
fn labels_are_escaped_unless_raw() {
    let a = BTreeMap::new();
    let r = render_with(
        "{{ context.rows[0] | label }}|{{ context.rows[1] | label }}|{{ context.x | raw }}|{{ context.x }}",
        &a,
        json!({"rows": [{"label": "B_200 & 5% $x$ #1"}, {"tex": "$\\theta_0$"}], "x": "\\emph{y}"}),
    )
    .unwrap();
    assert_eq!(
        r.tex,
        "B\\_200 \\& 5\\% \\$x\\$ \\#1|$\\theta_0$|\\emph{y}|\\textbackslash{}emph\\{y\\}\n"
    );
}

#[test]
fn strings_from_results_are_escaped() {
    let t = one(
        "t",
        json!({"dominant": "sway_and_knock", "counts": {"sway_and_knock": 8}}),
        Status::Confirmatory,
    );
    assert_eq!(
        tex(
            "{{ audits.t.dominant }} ({{ audits.t.counts[audits.t.dominant] }})",
            &t
        ),
        "sway\\_and\\_knock (8)\n"
    );
}

#[test]
fn non_confirmatory_cells_carry_their_marker() {
    let mut a = one("c", mia(), Status::Confirmatory);
    a.insert("e".into(), audit(mia(), Status::Exploratory));
    a.insert("a".into(), audit(mia(), Status::Amended));
    let source =
        "{{ audits.c.auc | num(2) }} {{ audits.e.auc | num(2) }} {{ audits.a.auc | num(2) }}";
    assert_eq!(tex(source, &a), "0.99 0.99$^\\dagger$ 0.99$^\\ddagger$\n");
    let markers = BTreeMap::from([(Status::Exploratory, "\\textsuperscript{e}".to_owned())]);
    let r = render(&TableInput::new("t", source, &a, &markers)).unwrap();
    assert_eq!(r.tex, "0.99 0.99\\textsuperscript{e} 0.99$^\\ddagger$\n");
}

#[test]
fn an_invalidated_cell_is_refused_unless_allowed() {
    let a = one("m", mia(), Status::Invalidated);
    let markers = BTreeMap::new();
    let source = "{{ audits.m.auc | num(3) }}";
    let r = render(&TableInput::new("t", source, &a, &markers)).unwrap();
    assert_eq!(r.tex, format!("{REFUSED}\n"));
    assert_eq!(r.refused, ["m"]);
    assert_eq!(r.sidecar.cells[0].shown, Shown::Refused);
    let mut input = TableInput::new("t", source, &a, &markers);
    let allow = [Status::Invalidated];
    input.allow = &allow;
    let r = render(&input).unwrap();
    assert_eq!(r.tex, "0.990$^{\\S}$\n");
    assert!(r.refused.is_empty());
}

#[test]
fn require_confirmatory_refuses_exploratory_cells() {
    let a = one("m", mia(), Status::Exploratory);
    let markers = BTreeMap::new();
    let mut input = TableInput::new("t", "{{ audits.m.auc | num(3) }}", &a, &markers);
    input.require = Status::Confirmatory;
    assert_eq!(render(&input).unwrap().refused, ["m"]);
}

#[test]
fn a_cell_made_into_a_string_fails_the_rendering() {
    let a = one("m", mia(), Status::Exploratory);
    let e = render_with("{{ 'AUC ' ~ audits.m.auc }}", &a, json!({})).unwrap_err();
    assert!(e.what.contains("lose their status"), "{e}");
}

#[test]
fn template_errors_name_the_template_and_line() {
    let a = one("m", mia(), Status::Confirmatory);
    let e = render_with("a\n{{ audits.m.auc | nope }}", &a, json!({})).unwrap_err();
    assert_eq!((e.template.as_str(), e.line), ("t", Some(2)));
    assert!(e.what.contains("nope"), "{e}");
    let e = render_with("a\nb\n{% for x in %}", &a, json!({})).unwrap_err();
    assert_eq!(e.line, Some(3), "{e}");
    let e = render_with("\n{{ audits.m | num(2) }}", &a, json!({})).unwrap_err();
    assert_eq!(e.line, Some(2));
    assert!(e.what.contains("not a number"), "{e}");
    let e = render_with("{{ audits.m }}", &a, json!({})).unwrap_err();
    assert!(e.what.contains("is a mapping"), "{e}");
    let e = render_with("{{ audits.m.auc | num(3) | num(2) }}", &a, json!({})).unwrap_err();
    assert!(e.what.contains("already formatted"), "{e}");
}

#[test]
fn the_sidecar_places_every_cell_with_hash_and_status() {
    let mut a = one("m", mia(), Status::Confirmatory);
    a.insert("e".into(), audit(mia(), Status::Exploratory));
    let source = "\\begin{tabular}{lcc}\nx & y \\& z & w \\\\\n{{ context.name }} & {{ audits.m.auc | ci(2) }} & {{ audits.e.vs_null | signed(2) }} \\\\\n{{ audits.gone.auc | num(3) }} & & \\\\\n\\end{tabular}";
    let r = render_with(source, &a, json!({"name": "r_200"})).unwrap();
    let cells: Vec<_> = r
        .sidecar
        .cells
        .iter()
        .map(|c| {
            (
                c.line,
                c.row,
                c.column,
                c.audit.as_deref(),
                c.fields.join(","),
                c.status,
                c.hash.is_some(),
                c.shown,
            )
        })
        .collect();
    assert_eq!(
        cells,
        [
            (
                3,
                Some(1),
                Some(1),
                Some("m"),
                "auc_lo,auc_hi".to_owned(),
                Some(Status::Confirmatory),
                true,
                Shown::Value
            ),
            (
                3,
                Some(1),
                Some(2),
                Some("e"),
                "vs_null".to_owned(),
                Some(Status::Exploratory),
                true,
                Shown::Value
            ),
            (
                4,
                Some(2),
                Some(0),
                Some("gone"),
                "auc".to_owned(),
                None,
                false,
                Shown::Placeholder
            ),
        ]
    );
    assert_eq!(r.sidecar.cells[1].text, "\\ensuremath{-}0.11$^\\dagger$");
    assert_eq!(r.sidecar.placeholders, 1);
    assert!(r.tex.contains("r\\_200 & [0.96, 1.00] &"), "{}", r.tex);
}

#[test]
fn a_missing_result_iterates_as_empty_and_is_false() {
    let a = BTreeMap::new();
    assert_eq!(
        tex(
            "{% for k in audits.x.regions %}{{ k }}{% endfor %}{% if audits.x %}y{% else %}n{% endif %}",
            &a
        ),
        "n\n"
    );
}

#[test]
fn descriptions_are_the_first_comment_line() {
    use crate::project::builtins::{builtin, builtins, description};
    for b in builtins() {
        let (name, source) = (b.name, b.source);
        let d = description(source);
        assert!(!d.is_empty() && !d.contains('\n'), "{name}: {d:?}");
        check(name, source).unwrap();
    }
    assert!(builtin("trials").is_some());
    assert!(builtin("nope").is_none());
}

/// A conformal result over confirmatory replicas, one confirmatory and one amended candidate.
fn joint() -> serde_json::Value {
    json!({"K": 19, "alpha": 0.05, "replica_scores": [1.0, 2.0],
           "candidates": {"theta0": {"score": 40.2, "p": 0.05, "reject": true},
                          "r200": {"score": 31.7, "p": 0.05, "reject": true}},
           "status": "amended",
           "field_status": {"/K": "confirmatory", "/alpha": "confirmatory",
                            "/replica_scores": "confirmatory",
                            "/candidates/theta0": "confirmatory"}})
}

#[test]
fn a_cell_takes_the_status_of_the_field_it_shows() {
    let a = one("c", joint(), Status::Amended);
    let source = "{{ audits.c.candidates.theta0.score | num(1) }} & {{ audits.c.candidates.theta0.p | num(3) }} \\\\\n\
                  {{ audits.c.candidates.r200.score | num(1) }} & {{ audits.c.candidates.r200.p | num(3) }} \\\\\n\
                  {{ audits.c.K }} & {{ audits.c.alpha | num(2) }} & {{ audits.c.replica_scores[1] }}";
    let r = render_with(source, &a, json!({})).unwrap();
    assert_eq!(
        r.tex,
        "40.2 & 0.050 \\\\\n31.7$^\\ddagger$ & 0.050$^\\ddagger$ \\\\\n19 & 0.05 & 2.0\n"
    );
    let statuses: Vec<_> = r.sidecar.cells.iter().map(|c| c.status).collect();
    let (c, m) = (Some(Status::Confirmatory), Some(Status::Amended));
    assert_eq!(statuses, [c, c, m, m, c, c, c]);
    // A result whose stated status is not the one the table knows: its parts are not trusted.
    let stale = one("c", joint(), Status::Exploratory);
    let r = render_with("{{ audits.c.K }}", &stale, json!({})).unwrap();
    assert_eq!(r.tex, "19$^\\dagger$\n");
}

#[test]
fn a_cell_group_of_one_result_carries_one_marker() {
    let mut a = one("m", mia(), Status::Amended);
    a.insert("e".into(), audit(mia(), Status::Exploratory));
    // `num` then `ci` of one result in one cell: one marker, after the last.
    assert_eq!(
        tex("{{ audits.m.auc | num(3) }} {{ audits.m.auc | ci(2) }}", &a),
        "0.990 [0.96, 1.00]$^\\ddagger$\n"
    );
    // Another column, another result, or another marker is another group.
    let source = "\\begin{tabular}{lll}\n{{ audits.m.auc | num(3) }} {{ audits.m.auc | ci(2) }} & {{ audits.m.vs_null | signed(2) }} & {{ audits.m.auc | num(2) }} {{ audits.e.auc | num(2) }} \\\\\n\\end{tabular}";
    let r = render_with(source, &a, json!({})).unwrap();
    assert_eq!(
        r.tex,
        "\\begin{tabular}{lll}\n0.990 [0.96, 1.00]$^\\ddagger$ & \\ensuremath{-}0.11$^\\ddagger$ & 0.99$^\\ddagger$ 0.99$^\\dagger$ \\\\\n\\end{tabular}\n"
    );
    // The sidecar shows each cell's text as inserted: the marker where it was printed.
    let texts: Vec<_> = r.sidecar.cells.iter().map(|c| c.text.as_str()).collect();
    assert_eq!(
        texts,
        [
            "0.990",
            "[0.96, 1.00]$^\\ddagger$",
            "\\ensuremath{-}0.11$^\\ddagger$",
            "0.99$^\\ddagger$",
            "0.99$^\\dagger$"
        ]
    );
}
