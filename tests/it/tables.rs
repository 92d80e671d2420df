//! Tables: every built-in template rendered from realistic synthetic audit results
//! (numbers after the tables of the paper dossier was first built for), snapshotted and compiled with
//! pdflatex; and `dossier templates`.
//!
//! Statuses are mixed on purpose (an exploratory PushT rung, an amended prediction's audit)
//! and two tables have a cell whose audit has not run, so the snapshots show markers and the
//! red placeholder, and the compile test proves both typeset.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use dossier::project::manifest::Status;
use dossier::render::latex::{self, AuditInput, Rendered, Shown, TableInput};
use serde_json::{Value, json};

use crate::harness::{Project, run_in};

/// Audit results and a context for one template.
pub(crate) struct Fixture {
    pub(crate) audits: BTreeMap<String, AuditInput>,
    pub(crate) context: Value,
    predictions: Value,
    ledger: Value,
}

impl Fixture {
    pub(crate) fn new(context: Value) -> Fixture {
        Fixture {
            audits: BTreeMap::new(),
            context,
            predictions: json!([]),
            ledger: json!([]),
        }
    }

    pub(crate) fn add(&mut self, id: &str, status: Status, result: Value) {
        let hash = dossier::base::canonical::sha256_hex(&serde_json::to_vec(&result).unwrap());
        self.audits.insert(
            id.to_owned(),
            AuditInput {
                result,
                status,
                hash,
            },
        );
    }

    pub(crate) fn render(&self, name: &str) -> Rendered {
        let markers = BTreeMap::new();
        let source = dossier::project::builtins::builtin(name).expect("a built-in template");
        let mut input = TableInput::new(name, source, &self.audits, &markers);
        input.context = self.context.clone();
        input.predictions = self.predictions.clone();
        input.ledger = self.ledger.clone();
        latex::render(&input).unwrap_or_else(|e| panic!("{e}"))
    }
}

pub(crate) const C: Status = Status::Confirmatory;
pub(crate) const E: Status = Status::Exploratory;

pub(crate) fn mia(auc: f64, lo: f64, hi: f64, null: f64, mem: f64) -> Value {
    json!({"kind": "mia", "auc": auc, "auc_lo": lo, "auc_hi": hi, "null_auc_mean": null,
           "null_auc_sd": 0.0521, "vs_null": auc - null, "mem_over_null": mem,
           "mem_over_null_lo": mem * 0.9, "mem_over_null_hi": mem * 1.1,
           "n_members": 30, "n_nonmembers": 10})
}

pub(crate) fn closure(pct: f64) -> Value {
    json!({"kind": "closure", "regions": {"BRANCH": {"closure_pct": pct, "lo": pct - 6.0,
           "hi": pct + 6.0, "reason": null}}})
}

fn two_axis() -> Fixture {
    let mut f = Fixture::new(json!({"blocks": [
        {"tex": "ACT (chunk-50)", "note": "behavior = executed-slice BRANCH closure vs. 3-retrain floor; retrain null AUC 0.639",
         "rows": [
            {"tex": "$\\theta_0$", "behavior": "closure-theta0", "evidence": "mia-theta0"},
            {"label": "redirect R200", "behavior": "closure-r200", "evidence": "mia-r200"},
            {"label": "ascent B400", "behavior": "closure-b400", "evidence": "mia-b400"},
            {"label": "FT200", "behavior": "closure-ft200", "evidence": "mia-ft200"}]},
        {"label": "diffusion-PushT (s1000)", "behavior_field": "value",
         "rows": [
            {"tex": "$\\theta_0$", "behavior": "gap-pusht-theta0", "evidence": "mia-pusht-theta0"},
            {"label": "ascent @0.50 (exploratory)", "behavior": "gap-pusht-r050", "evidence": "mia-pusht-r050"}]},
        {"tex": "$\\pi_{0.5}$ (robot checkpoints)",
         "rows": [
            {"label": "FT (robot)", "behavior": "closure-pi-ft", "evidence": "mia-pi-ft"}]}
    ]}));
    f.add("closure-theta0", C, closure(0.0));
    f.add("closure-r200", C, closure(24.94));
    f.add("closure-b400", C, closure(-182.31));
    f.add("closure-ft200", C, closure(3.42));
    f.add("mia-theta0", C, mia(1.0, 1.0, 1.0, 0.639, 0.2213));
    f.add("mia-r200", C, mia(1.0, 1.0, 1.0, 0.639, 0.4021));
    f.add("mia-b400", C, mia(0.5333, 0.30, 0.75, 0.639, 1.8310));
    f.add("mia-ft200", C, mia(1.0, 1.0, 1.0, 0.639, 0.1902));
    f.add(
        "gap-pusht-theta0",
        C,
        json!({"kind": "derive", "value": 0.0}),
    );
    f.add(
        "gap-pusht-r050",
        E,
        json!({"kind": "derive", "value": 39.46}),
    );
    f.add("mia-pusht-theta0", C, mia(0.9810, 0.95, 1.0, 0.534, 0.1105));
    f.add("mia-pusht-r050", E, mia(0.9641, 0.93, 0.99, 0.534, 0.2690));
    // The π0.5 block: the closure is undefined (its gap is within the floor's noise) and
    // the membership audit has not run.
    f.add(
        "closure-pi-ft",
        C,
        json!({"kind": "closure", "regions": {"BRANCH": {"closure_pct": null, "lo": null,
               "hi": null, "reason": "base - floor (0.04) is within 2 SD of the floor (0.05)"}}}),
    );
    f
}

fn evidence_ladder() -> Fixture {
    let mut f = Fixture::new(json!({"rows": [
        {"tex": "$\\theta_0$", "audit": "mia-theta0"},
        {"label": "R400", "audit": "mia-r400"},
        {"label": "B100", "audit": "mia-b100"},
        {"label": "B300", "audit": "mia-b300"}]}));
    f.add("mia-theta0", C, mia(1.0, 1.0, 1.0, 0.639, 0.2213));
    f.add("mia-r400", C, mia(0.9897, 0.9610, 1.0, 0.639, 0.4408));
    f.add("mia-b100", C, mia(0.9400, 0.8567, 1.0, 0.639, 0.5702));
    f.add("mia-b300", C, mia(0.5567, 0.3400, 0.7633, 0.639, 1.5871));
    f
}

fn wilson(k: u64, n: u64, lo: f64, hi: f64) -> Value {
    json!({"kind": "wilson", "estimate": k as f64 / n as f64, "lo": lo, "hi": hi,
           "level": 0.95, "successes": k, "trials": n})
}

fn mcnemar(b: u64, c: u64, p: f64) -> Value {
    json!({"kind": "mcnemar", "b": b, "c": c, "p": p})
}

fn tally(mode: Option<(&str, u64)>, n: u64) -> Value {
    match mode {
        Some((label, k)) => json!({"kind": "tally", "counts": {label: k, "other": n - k},
                                   "dominant": label, "n": n}),
        None => json!({"kind": "tally", "counts": {}, "dominant": null, "n": 0,
                       "reason": "no failed trials"}),
    }
}

fn trials() -> Fixture {
    let mut f = Fixture::new(json!({"arms": [
        {"label": "ACT", "rows": [
            {"label": "ceiling", "wilson": "w-act-ceiling", "failures": "t-act-ceiling"},
            {"label": "redirect", "wilson": "w-act-redirect", "mcnemar": "m-act-redirect", "failures": "t-act-redirect"},
            {"label": "FT", "wilson": "w-act-ft", "mcnemar": "m-act-ft", "failures": "t-act-ft"},
            {"tex": "$\\theta_0$", "wilson": "w-act-theta0", "mcnemar": "m-act-theta0", "failures": "t-act-theta0"}]},
        {"tex": "$\\pi_{0.5}$", "rows": [
            {"label": "ceiling", "wilson": "w-pi-ceiling", "failures": "t-pi-ceiling"},
            {"label": "redirect", "wilson": "w-pi-redirect", "mcnemar": "m-pi-redirect", "failures": "t-pi-redirect"},
            {"label": "ascent", "wilson": "w-pi-ascent", "mcnemar": "m-pi-ascent", "failures": "t-pi-ascent"}]}
    ]}));
    // Wilson bounds and exact McNemar p from the closed forms (Python: statsmodels'
    // proportion_confint(method="wilson") and 2·binom.cdf(min(b,c), b+c, ½)).
    f.add("w-act-ceiling", C, wilson(20, 20, 0.8389, 1.0));
    f.add("w-act-redirect", C, wilson(18, 20, 0.6990, 0.9721));
    f.add("w-act-ft", C, wilson(9, 20, 0.2582, 0.6579));
    f.add("w-act-theta0", C, wilson(5, 20, 0.1119, 0.4687));
    f.add("m-act-redirect", C, mcnemar(2, 0, 0.5));
    f.add("m-act-ft", C, mcnemar(11, 0, 0.0009765625));
    f.add("m-act-theta0", C, mcnemar(15, 0, 6.103515625e-05));
    f.add("t-act-ceiling", C, tally(None, 0));
    f.add("t-act-redirect", C, tally(Some(("dropped_short", 1)), 2));
    f.add("t-act-ft", C, tally(Some(("sway_and_knock", 8)), 11));
    f.add("t-act-theta0", C, tally(Some(("sway_and_knock", 14)), 15));
    f.add("w-pi-ceiling", C, wilson(19, 20, 0.7639, 0.9911));
    f.add("w-pi-redirect", C, wilson(17, 20, 0.6396, 0.9476));
    f.add("w-pi-ascent", E, wilson(8, 20, 0.2188, 0.6134));
    f.add("m-pi-redirect", C, mcnemar(3, 1, 0.625));
    f.add("m-pi-ascent", E, mcnemar(12, 1, 0.00341796875));
    f.add("t-pi-ceiling", C, tally(Some(("dropped_short", 1)), 1));
    f.add("t-pi-redirect", C, tally(Some(("dropped_short", 3)), 3));
    // The π0.5 ascent failures have not been tallied yet: a placeholder.
    f
}

fn conformal() -> Fixture {
    let mut f = Fixture::new(json!({
        "audit": "conformal-act",
        "coordinates": [
            {"label": "BRANCH div.", "field": "regions.BRANCH.mean"},
            {"tex": "$|\\log$ \\texttt{m/n}$|$", "field": "value"},
            {"tex": "$|\\Delta$AUC$|$", "field": "value"}],
        "rows": [
            {"tex": "$\\theta_0$", "candidate": "theta0", "coordinates": ["div-theta0", "logmn-theta0", "dauc-theta0"]},
            {"label": "redirect R200", "candidate": "r200", "coordinates": ["div-r200", "logmn-r200", "dauc-r200"]},
            {"label": "ascent B300", "candidate": "b300", "coordinates": ["div-b300", "logmn-b300", "dauc-b300"]}]}));
    f.add(
        "conformal-act",
        C,
        json!({"kind": "conformal", "K": 19, "alpha": 0.05,
               "replica_scores": [0.38, 1.04, 3.32],
               "candidates": {
                   "theta0": {"score": 31.2, "p": 0.05, "reject": true},
                   "r200": {"score": 17.8, "p": 0.05, "reject": true},
                   "b300": {"score": 56.9, "p": 0.05, "reject": true}}}),
    );
    for (m, div, logmn, dauc) in [
        ("theta0", 3.9967, 1.5377, 0.3610),
        ("r200", 3.4712, 0.9160, 0.3610),
        ("b300", 7.9901, 0.4520, 0.1123),
    ] {
        f.add(
            &format!("div-{m}"),
            C,
            json!({"kind": "divergence", "regions": {"BRANCH": {"mean": div, "lo": div - 0.1, "hi": div + 0.1, "obs": 103}}}),
        );
        f.add(
            &format!("logmn-{m}"),
            C,
            json!({"kind": "derive", "value": logmn}),
        );
        f.add(
            &format!("dauc-{m}"),
            C,
            json!({"kind": "derive", "value": dauc}),
        );
    }
    f
}

fn floor() -> Fixture {
    let regions = ["BRANCH", "POST", "PRE", "TAIL"];
    let mut f = Fixture::new(json!({
        "regions": regions,
        "conventions": [
            {"label": "executed slice (25 steps, primary)", "floor": "floor-25"},
            {"label": "full plan (50 steps, diagnostic)", "floor": "floor-50"}],
        "floor_row": {"label": "floor (3 pairs)"},
        "rows": [
            {"tex": "$\\theta_0$", "audits": ["div-theta0-25", "div-theta0-50"]},
            {"label": "R200", "audits": ["div-r200-25", "div-r200-50"]},
            {"label": "B300", "audits": ["div-b300-25", "div-b300-50"]}]}));
    let floor = |means: [f64; 4], sds: [f64; 4]| {
        let mut r = serde_json::Map::new();
        for i in 0..4 {
            r.insert(
                regions[i].into(),
                json!({"mean": means[i], "sd": sds[i], "pairs": 3}),
            );
        }
        json!({"kind": "floor", "regions": r})
    };
    f.add(
        "floor-25",
        C,
        floor([1.81, 2.01, 2.83, 7.27], [0.07, 0.08, 0.14, 0.97]),
    );
    f.add(
        "floor-50",
        C,
        floor([1.83, 3.27, 3.44, 8.93], [0.06, 0.03, 0.11, 0.64]),
    );
    let div = |means: [f64; 4]| {
        let mut r = serde_json::Map::new();
        for i in 0..4 {
            r.insert(
                regions[i].into(),
                json!({"mean": means[i], "lo": means[i] - 0.2, "hi": means[i] + 0.2, "obs": 300}),
            );
        }
        json!({"kind": "divergence", "regions": r})
    };
    f.add("div-theta0-25", C, div([3.99, 13.25, 4.48, 16.51]));
    f.add("div-theta0-50", C, div([9.70, 16.86, 6.03, 22.73]));
    f.add("div-r200-25", C, div([3.45, 7.21, 4.10, 15.90]));
    f.add("div-r200-50", C, div([3.79, 9.02, 5.09, 22.12]));
    f.add("div-b300-25", C, div([8.01, 19.26, 9.90, 29.12]));
    f.add("div-b300-50", C, div([19.82, 26.84, 13.73, 33.49]));
    f
}

fn pusht_gate() -> Fixture {
    let mut f = Fixture::new(json!({
        "rows": [
            {"label": "ceiling (5 retrains)", "seeds": ["pg-c1", "pg-c2", "pg-c3", "pg-c4", "pg-c5"], "summary": "pg-ceiling"},
            {"tex": "$\\theta_0$ (3 seeds)", "seeds": ["pg-t1", "pg-t2", "pg-t3"], "summary": "pg-theta0"}],
        "welch": "pg-welch"}));
    for (id, k) in [
        ("pg-c1", 189),
        ("pg-c2", 190),
        ("pg-c3", 176),
        ("pg-c4", 161),
        ("pg-c5", 192),
        ("pg-t1", 131),
        ("pg-t2", 145),
        ("pg-t3", 158),
    ] {
        f.add(id, C, wilson(k, 250, 0.0, 1.0));
    }
    // Summaries over the per-seed rates in percent (Python: statistics.mean / stdev).
    f.add(
        "pg-ceiling",
        C,
        json!({"kind": "summary", "n": 5, "mean": 72.64, "sd": 5.250523783395325, "min": 64.4, "max": 76.8, "median": 75.6}),
    );
    f.add(
        "pg-theta0",
        C,
        json!({"kind": "summary", "n": 3, "mean": 57.86666666666667, "sd": 5.40123442680776, "min": 52.4, "max": 63.2, "median": 58.0}),
    );
    f.add(
        "pg-welch",
        C,
        json!({"kind": "welch", "mean_a": 72.64, "mean_b": 57.8667, "sd_a": 5.2505, "sd_b": 5.4012,
               "t": 3.7788, "df": 4.2721, "p": 0.01757, "n_a": 5, "n_b": 3}),
    );
    f
}

fn predictions() -> Fixture {
    let mut f = Fixture::new(json!({"prereg": "pusht", "labels": {"p1": "P1 (expression)"}}));
    f.predictions = json!([
        {"id": "p1", "prereg": "pusht", "text": "theta_0 sits >= 10 pts below the ceiling (the GATE)",
         "rule": "audits[\"pusht-gate\"].p < 0.05", "outcome": "confirmed", "reason": null},
        {"id": "p2", "prereg": "pusht", "text": "branch-redirect recovers success toward the ceiling",
         "rule": null, "outcome": "not_applicable",
         "reason": "the feasibility diagnostic found a 3.65% editable intersection, under the 5% bar"},
        {"id": "p3", "prereg": "pusht", "text": "ascent erases membership evidence & moves behavior away",
         "rule": "audits[\"mia-b300\"].vs_null < 0.05", "outcome": "refuted", "reason": null},
        {"id": "p5", "prereg": "pusht", "text": "redirect stays at theta_0's level", "rule": "audits[\"mia-r\"].auc > 0.9",
         "outcome": "not_evaluated", "reason": "`mia-r` has no result yet"},
        {"id": "q1", "prereg": "act-c50", "text": "another preregistration's prediction",
         "rule": null, "outcome": "confirmed", "reason": null}
    ]);
    f
}

/// The decision rows of a ledger (as `dossier::render::decisions::rows` gives them): a freeze,
/// an amendment, a record (not shown by default), a seal with no purpose and a long
/// invalidation; what the amendment affects is capped at two items.
fn decisions() -> Fixture {
    let mut f = Fixture::new(json!({"max_affects": 2}));
    let row = |seq: u64, kind: &str, id: &str, title: &str, affects: &[&str]| {
        json!({"seq": seq, "kind": kind, "id": id, "at": "2026-08-01T09:30:00Z",
               "date": "2026-08-01", "title": title, "affects": affects,
               "hash": format!("{seq:064x}")})
    };
    f.ledger = json!([
        row(
            1,
            "freeze",
            "act-c50",
            "Retrain-calibrated deletion audit of the toy ACT-style policy",
            &["retrain@seed={1..19}", "theta0@seed={1..3}"]
        ),
        row(
            2,
            "amend",
            "feasibility_gate",
            "Redirect needs a retrieved clean counterfactual & a gate",
            &["redirect@budget={200,400}", "redirect-x@budget=50", "probe"]
        ),
        row(
            3,
            "record",
            "trials",
            "confirmatory, under act-c50",
            &["data/trials.csv"]
        ),
        row(4, "seal", "trial-map", "", &["data/trial_map.csv"]),
        row(
            5,
            "invalidate",
            "lr-sweep",
            "The fine-tuning learning-rate sweep used an unstable rate; its checkpoints diverged (100% of them).",
            &["ft-sweep@lr={0.5,1.5,2.5}"]
        )
    ]);
    f
}

/// The fixture of the built-in table template `name`.
pub(crate) fn fixture(name: &str) -> Fixture {
    fixtures()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, f)| f)
        .unwrap_or_else(|| panic!("no fixture for `{name}`"))
}

fn fixtures() -> Vec<(&'static str, Fixture)> {
    vec![
        ("two-axis", two_axis()),
        ("evidence-ladder", evidence_ladder()),
        ("trials", trials()),
        ("conformal", conformal()),
        ("floor", floor()),
        ("pusht-gate", pusht_gate()),
        ("predictions", predictions()),
        ("values", values()),
        ("grid", grid()),
        ("decisions", decisions()),
    ]
}

fn summary(mean: f64) -> Value {
    json!({"kind": "summary", "n": 1, "mean": mean, "sd": null, "min": mean, "max": mean, "median": mean})
}

/// The 14-method comparison's shape: grouped columns, a range over two audits, values joined,
/// a notes column, row groups, an exploratory value, and one method whose AUC audit has not
/// run (so the AUC column has no best value yet, and nothing in it is bold).
fn grid() -> Fixture {
    let mut f = Fixture::new(json!({
    "stub": "method",
    "columns": [
        {"key": "rec", "header": "recovery", "group": "behavior", "field": "mean", "format": "signed(0)", "unit_tex": "\\%", "best": "max"},
        {"key": "auc", "header": "AUC-dist", "group": "evidence", "field": "mean", "format": "num(3)", "best": "min"},
        {"key": "seeds", "header": "per seed", "group": "evidence", "field": "mean", "format": "num(2)"},
        {"key": "note", "header": "note", "notes": true, "align": "l"}
    ],
    "groups": [
        {"rows": [
            {"label": "redirect (ours)", "cells": {"rec": {"range": ["rec-r1", "rec-r2"]}, "auc": "auc-r", "seeds": ["s1", "s2", "s3"], "note": "only positive & calibrated"}},
            {"label": "fine-tune", "cells": {"rec": {"audit": "rec-ft", "format": "signed(1)"}, "auc": "auc-ft", "note": {"before": "seed range ", "range": ["rec-r2", "rec-ft", "rec-r1"], "field": "mean", "format": "signed(1)", "order": "descending"}}}
        ]},
        {"tex": "\\emph{baselines}", "note": "(tuned)", "rows": [
            {"label": "EU-k", "cells": {"rec": "rec-euk", "auc": "auc-euk", "note": {"text": "---"}}},
            {"label": "NPO", "cells": {"rec": "rec-npo", "auc": "auc-npo"}}
        ]}
    ]}));
    for (id, v) in [
        ("rec-r1", 12.0),
        ("rec-r2", 33.0),
        ("rec-ft", -3.5),
        ("rec-euk", -101.0),
        ("auc-r", 0.21),
        ("auc-ft", 0.249),
        ("auc-euk", 0.008),
        ("s1", 0.964),
        ("s2", 0.981),
        ("s3", 0.985),
    ] {
        f.add(id, C, summary(v));
    }
    f.add("rec-npo", E, summary(-68.0));
    f
}

/// The numbers of a paper's prose: a closure with its CI, a Wilson count, an exploratory AUC,
/// and a value whose audit has not run.
fn values() -> Fixture {
    let mut f = Fixture::new(json!({"values": [
        {"key": "r200-closure", "audit": "closure-r200", "field": "regions.BRANCH.closure_pct", "format": "num(1)"},
        {"key": "r200-closure-ci", "audit": "closure-r200", "field": "regions.BRANCH", "format": "ci(1)"},
        {"key": "ceiling", "audit": "w-ceiling", "format": "frac"},
        {"key": "mia.r200", "audit": "mia-r200", "field": "auc", "format": "num(3)"},
        {"key": "not-run", "audit": "mia-missing", "field": "auc", "format": "num(3)"}
    ]}));
    f.add("closure-r200", C, closure(73.21));
    f.add("w-ceiling", C, wilson(19, 20, 0.764, 0.991));
    f.add("mia-r200", E, mia(0.562, 0.38, 0.75, 0.434, 0.96));
    f
}

#[test]
fn tables_every_builtin_has_a_fixture() {
    let mut names: Vec<_> = dossier::project::builtins::builtins()
        .iter()
        .filter(|b| !b.figure)
        .map(|b| b.name)
        .collect();
    let mut covered: Vec<_> = fixtures().into_iter().map(|(n, _)| n).collect();
    names.sort_unstable();
    covered.sort_unstable();
    assert_eq!(names, covered);
}

#[test]
fn tables_builtin_snapshots() {
    for (name, f) in fixtures() {
        let r = f.render(name);
        insta::assert_snapshot!(format!("tables_{name}"), r.tex);
    }
}

/// `behavior_only` renders the matrix's closure column alone: no evidence cell is looked up,
/// so the π0.5 block, whose membership audit has not run, shows no placeholder.
#[test]
fn tables_two_axis_behavior_only_snapshot() {
    let mut f = two_axis();
    f.context["behavior_only"] = json!(true);
    let r = f.render("two-axis");
    assert_eq!(r.placeholders, 0, "{}", r.tex);
    assert!(!r.tex.contains("rank AUC"), "{}", r.tex);
    insta::assert_snapshot!(r.tex);
    if pdflatex().is_some() {
        let dir = tempfile::tempdir().unwrap();
        if let Err(log) = compile(dir.path(), "behavior", &r.tex) {
            panic!("does not compile:\n{}\n--- log ---\n{log}", r.tex);
        }
    }
}

#[test]
fn tables_trials_sidecar_snapshot() {
    let r = trials().render("trials");
    insta::assert_snapshot!(serde_json::to_string_pretty(&r.sidecar).unwrap());
}

#[test]
fn tables_placeholders_are_counted_and_never_numbers() {
    let r = trials().render("trials");
    assert_eq!(r.placeholders, 1, "{}", r.tex);
    let line = r.tex.lines().find(|l| l.contains("ascent")).unwrap();
    assert!(
        line.ends_with(r"& \textcolor{red}{\textbf{??}} \\"),
        "{line}"
    );
    let r = two_axis().render("two-axis");
    assert_eq!(r.placeholders, 3);
    let ft = r.tex.lines().find(|l| l.contains("FT (robot)")).unwrap();
    assert_eq!(
        ft,
        r"\quad FT (robot) & --- & \textcolor{red}{\textbf{??}} & \textcolor{red}{\textbf{??}} & \textcolor{red}{\textbf{??}} \\"
    );
}

#[test]
fn tables_sidecar_lists_every_cell_with_hash_and_status() {
    for (name, f) in fixtures() {
        let r = f.render(name);
        let shown = r.tex.matches(r"\textcolor{red}{\textbf{??}}").count();
        assert_eq!(r.placeholders, shown, "{name}");
        for c in &r.sidecar.cells {
            assert!(r.tex.contains(&c.text), "{name}: {c:?}");
            if let Some(a) = c.audit.as_deref().and_then(|a| f.audits.get(a)) {
                assert_eq!(c.hash.as_deref(), Some(a.hash.as_str()), "{name}");
                assert_eq!(c.status, Some(a.status), "{name}");
            } else if let Some(seq) = c.entry {
                // A field of a ledger entry: its provenance is the entry's hash.
                let row = f
                    .ledger
                    .as_array()
                    .into_iter()
                    .flatten()
                    .find(|r| r["seq"] == seq);
                let hash = row.and_then(|r| r["hash"].as_str());
                assert_eq!(c.hash.as_deref(), hash, "{name}: {c:?}");
                assert_eq!((c.audit.as_deref(), c.status), (None, None), "{name}");
            } else {
                assert_eq!(c.shown, Shown::Placeholder, "{name}: {c:?}");
            }
        }
    }
    // The trials table: per row, success and CI, then b, c and p, then the failure mode and
    // its count. The reference rows' McNemar column is the template's ---, not a cell; a
    // null or missing mode is one cell.
    let r = trials().render("trials");
    let act = (2 + 1) + 3 * (2 + 3 + 2);
    let pi = (2 + 2) + (2 + 3 + 2) + (2 + 3 + 1);
    assert_eq!(r.sidecar.cells.len(), act + pi);
    let first = &r.sidecar.cells[0];
    assert_eq!(
        (
            first.audit.as_deref(),
            first.row,
            first.column,
            first.text.as_str()
        ),
        (Some("w-act-ceiling"), Some(1), Some(2), "20/20")
    );
}

/// `best` decides from the values: the recovery column (all measured) bolds its greatest
/// single value, never a range; the AUC column, with one audit not run, bolds nothing; once
/// it has run, its least value is bold. A range prints least to greatest, or the reverse
/// with `order: descending`.
#[test]
fn tables_grid_best_is_decided_from_the_values() {
    let f = grid();
    let r = f.render("grid");
    assert_eq!(r.placeholders, 1, "{}", r.tex);
    let row = |r: &Rendered, label: &str| {
        r.tex
            .lines()
            .find(|l| l.contains(label))
            .unwrap_or_else(|| panic!("no row {label}:\n{}", r.tex))
            .to_owned()
    };
    // The greatest recovery is redirect's +33, inside a range: nothing in that column is
    // bold, and fine-tune's -3.5 is not the greatest single value either.
    assert!(!r.tex.contains(r"\textbf{+"), "{}", r.tex);
    assert_eq!(
        row(&r, "redirect"),
        r"redirect (ours) & +12 to +33\% & 0.210 & 0.96 / 0.98 / 0.98 & only positive \& calibrated \\"
    );
    assert_eq!(
        row(&r, "fine-tune"),
        r"fine-tune & \ensuremath{-}3.5\% & 0.249 &  & seed range +33.0 to \ensuremath{-}3.5 \\"
    );
    assert!(!row(&r, "EU-k").contains(r"\textbf"), "{}", r.tex);
    assert!(
        row(&r, "NPO").contains(r"\textcolor{red}{\textbf{??}}"),
        "{}",
        r.tex
    );

    let mut f = grid();
    f.add("auc-npo", C, summary(0.135));
    // Without ranges, the greatest recovery (-3.5 beats -68 and -101) is bold.
    f.context["groups"][0]["rows"][0]["cells"]["rec"] = json!("rec-r1");
    let r = f.render("grid");
    assert_eq!(r.placeholders, 0, "{}", r.tex);
    assert_eq!(
        row(&r, "EU-k"),
        r"\quad EU-k & \ensuremath{-}101\% & \textbf{0.008} &  & --- \\"
    );
    assert!(row(&r, "redirect").contains(r"\textbf{+12}\%"), "{}", r.tex);
    assert!(
        row(&r, "NPO").contains(r"\ensuremath{-}68$^\dagger$\%"),
        "{}",
        r.tex
    );
    // The group headings span the columns of each group and are ruled below.
    assert!(
        r.tex
            .contains(r" & \multicolumn{1}{c}{behavior} & \multicolumn{2}{c}{evidence} &  \\"),
        "{}",
        r.tex
    );
    assert!(
        r.tex.contains(r"\cmidrule(lr){2-2}\cmidrule(lr){3-4}"),
        "{}",
        r.tex
    );

    // Two values that print the same (`num(3)`: 0.0081 and 0.008 are both 0.008) are both
    // the best: the table shows no difference between them.
    f.add("auc-npo", C, summary(0.0081));
    let r = f.render("grid");
    assert!(row(&r, "EU-k").contains(r"\textbf{0.008}"), "{}", r.tex);
    assert!(row(&r, "NPO").contains(r"\textbf{0.008}"), "{}", r.tex);
}

/// A cell that is none of the forms the grid knows fails the rendering, naming its column.
#[test]
fn tables_grid_refuses_a_cell_it_cannot_read() {
    let mut f = grid();
    f.context["groups"][0]["rows"][0]["cells"]["auc"] = json!({"oops": 1});
    let source = dossier::project::builtins::builtin("grid").unwrap();
    let markers = BTreeMap::new();
    let mut input = TableInput::new("grid", source, &f.audits, &markers);
    input.context = f.context.clone();
    let err = latex::render(&input).unwrap_err().to_string();
    assert!(err.contains("the cell `auc`"), "{err}");
}

#[test]
fn tables_exploratory_cells_are_marked() {
    let r = two_axis().render("two-axis");
    let row = r.tex.lines().find(|l| l.contains("@0.50")).unwrap();
    assert_eq!(
        row,
        r"\quad ascent @0.50 (exploratory) & +39.5$^\dagger$ & 0.964$^\dagger$ & +0.43$^\dagger$ & 0.27$^\dagger$ \\"
    );
    let theta = r
        .tex
        .lines()
        .find(|l| l.contains(r"\theta_0$ & +0.0"))
        .unwrap();
    assert!(!theta.contains("dagger"), "{theta}");
}

/// pdflatex, when installed; in CI its absence fails the test.
pub(crate) fn pdflatex() -> Option<&'static str> {
    let found = Command::new("pdflatex")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if found {
        return Some("pdflatex");
    }
    if std::env::var_os("CI").is_some() {
        panic!(
            "pdflatex is required in CI (apt-get install texlive-latex-base texlive-latex-recommended)"
        );
    }
    eprintln!("skipping: pdflatex is not installed");
    None
}

pub(crate) fn compile(dir: &Path, name: &str, tex: &str) -> Result<(), String> {
    let doc = format!(
        "\\documentclass{{article}}\n\\usepackage{{booktabs,xcolor,amsmath,pgfplots}}\n\\pgfplotsset{{compat=1.18}}\n\\begin{{document}}\n{tex}\\end{{document}}\n"
    );
    let file = format!("{name}.tex");
    std::fs::write(dir.join(&file), doc).unwrap();
    let out = Command::new("pdflatex")
        .args([
            "-interaction=nonstopmode",
            "-halt-on-error",
            "-no-shell-escape",
            &file,
        ])
        .current_dir(dir)
        .output()
        .map_err(|e| e.to_string())?;
    if out.status.success() && dir.join(format!("{name}.pdf")).is_file() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stdout).into_owned())
    }
}

#[test]
fn tables_builtins_compile_with_pdflatex() {
    let Some(_) = pdflatex() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (name, f) in fixtures() {
        let r = f.render(name);
        if let Err(log) = compile(dir.path(), name, &r.tex) {
            panic!("`{name}` does not compile:\n{}\n--- log ---\n{log}", r.tex);
        }
    }
    // The compile check itself can fail: an unescaped `_` in text does not compile.
    assert!(compile(dir.path(), "bad", "a_b\n").is_err());
}

#[test]
fn tables_templates_lists_every_builtin() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_in(dir.path(), &["templates"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    insta::assert_snapshot!(out.stdout);
}

#[test]
fn tables_templates_show_prints_the_embedded_file() {
    let dir = tempfile::tempdir().unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    for b in dossier::project::builtins::builtins() {
        let name = b.name;
        let out = run_in(dir.path(), &["templates", "show", name]);
        assert_eq!(out.code, 0, "{}", out.stderr);
        let file = std::fs::read_to_string(repo.join(format!("templates/{name}.tex.j2"))).unwrap();
        assert_eq!(out.stdout, file);
    }
    let out = run_in(dir.path(), &["templates", "show", "trial"]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("did you mean `trials`?"),
        "{}",
        out.stderr
    );
}

#[test]
fn tables_builtin_names_validate_and_unknown_names_get_a_hint() {
    let p = Project::with_manifest(
        "tables:\n  t:\n    template: trials\n    out: paper/t.tex\n  u:\n    template: floors\n    out: paper/u.tex\n",
    );
    let err = p.validate_err();
    assert!(err.contains("unknown built-in template `floors`"), "{err}");
    assert!(err.contains("did you mean `floor`?"), "{err}");
    assert!(!err.contains("`trials`"), "{err}");
}
