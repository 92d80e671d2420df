//! Predictions: the frozen rules of a preregistration, evaluated over audit results.
//!
//! A prediction's text and rule are those frozen with its preregistration (never the manifest's
//! current ones, which R2 keeps equal anyway); a frozen amendment may declare it
//! `not_applicable` (with its reason) or replace its text and rule. The outcome is `confirmed`
//! (the rule is true), `refuted` (false), `not_evaluated` (no rule, the preregistration is not
//! frozen, or an audit it reads has no result yet) or `not_applicable`.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::ledger::chain::Ledger;
use crate::project::campaign::Campaign;

pub use crate::project::campaign::audit_result_path;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Confirmed,
    Refuted,
    NotEvaluated,
    NotApplicable,
}

/// One prediction and its outcome.
#[derive(Clone, Debug, Serialize)]
pub struct Prediction {
    pub id: String,
    pub prereg: String,
    pub text: String,
    pub rule: Option<String>,
    pub outcome: Outcome,
    /// Why it is `not_evaluated` or `not_applicable`.
    pub reason: Option<String>,
    /// The amendment that changed it.
    pub amended_by: Option<String>,
    /// The weakest status of the results its rule read (amended when an amendment changed
    /// it): what a table shows of it carries this status, as a cell does its result's.
    pub status: crate::project::manifest::Status,
}

/// Every prediction of every preregistration, in declaration order of preregistrations.
pub fn evaluate_all<T: crate::base::tree::Tree + ?Sized>(
    root: &T,
    c: &Campaign,
    ledger: &Ledger,
) -> Vec<Prediction> {
    // Only the results the rules name are read (a table's key evaluates every prediction).
    let mut audits: BTreeMap<String, serde_json::Value> = BTreeMap::new();
    let mut tried: std::collections::BTreeSet<String> = Default::default();
    let mut load = |rule: &str, audits: &mut BTreeMap<String, serde_json::Value>| {
        for name in crate::project::validator::audit_refs(rule) {
            if !tried.insert(name.to_owned()) {
                continue;
            }
            // An expanded id, or a declaration that has exactly one expansion.
            let audits_named: Vec<&crate::project::campaign::Stage> = c
                .stages
                .iter()
                .filter(|s| s.kind() == crate::project::campaign::StageKind::Audit)
                .filter(|s| s.id == name || s.decl == name)
                .collect();
            let stage = match audits_named.as_slice() {
                [one] => *one,
                many => match many.iter().find(|s| s.id == name) {
                    Some(s) => *s,
                    None => continue,
                },
            };
            let v = root
                .read(&audit_result_path(&stage.id))
                .ok()
                .and_then(|b| serde_json::from_slice(&b).ok());
            if let Some(v) = v {
                audits.insert(name.to_owned(), v);
            }
        }
    };
    let mut out = Vec::new();
    for (pid, p) in &c.decisions.preregs {
        let frozen = ledger.frozen(pid);
        let decl = frozen
            .and_then(|e| e.body.get("declaration"))
            .unwrap_or(&p.declaration);
        let Some(serde_json::Value::Object(preds)) = decl.get("predictions") else {
            continue;
        };
        for (id, pred) in preds {
            let mut text = pred
                .get("text")
                .and_then(|t| t.as_str())
                .unwrap_or("")
                .to_owned();
            let mut rule = pred.get("rule").and_then(|r| r.as_str()).map(str::to_owned);
            let mut amended_by = None;
            let mut not_applicable = None;
            for (aid, a) in &c.decisions.amendments {
                if a.prereg.as_deref() != Some(pid.as_str()) {
                    continue;
                }
                let Some(entry) = ledger.frozen(aid) else {
                    continue;
                };
                let Some(change) = entry
                    .body
                    .get("declaration")
                    .and_then(|d| d.get("predictions"))
                    .and_then(|ps| ps.get(id))
                else {
                    continue;
                };
                amended_by = Some(aid.clone());
                if change.get("status").and_then(|s| s.as_str()) == Some("not_applicable") {
                    not_applicable = Some(
                        change
                            .get("reason")
                            .and_then(|r| r.as_str())
                            .unwrap_or("")
                            .to_owned(),
                    );
                } else {
                    if let Some(t) = change.get("text").and_then(|t| t.as_str()) {
                        text = t.to_owned();
                    }
                    rule = change
                        .get("rule")
                        .and_then(|r| r.as_str())
                        .map(str::to_owned);
                }
            }
            let (outcome, reason) = if let Some(why) = not_applicable {
                (Outcome::NotApplicable, Some(why))
            } else if frozen.is_none() {
                (
                    Outcome::NotEvaluated,
                    Some(format!("`{pid}` is not frozen")),
                )
            } else {
                match &rule {
                    None => (Outcome::NotEvaluated, Some("no machine rule".to_owned())),
                    Some(r) => {
                        load(r, &mut audits);
                        judge(r, &audits)
                    }
                }
            };
            let mut status = if amended_by.is_some() {
                crate::project::manifest::Status::Amended
            } else {
                crate::project::manifest::Status::Confirmatory
            };
            for name in rule
                .as_deref()
                .map(crate::project::validator::audit_refs)
                .unwrap_or_default()
            {
                let read = audits
                    .get(name)
                    .and_then(|r| r.get("status"))
                    .and_then(|s| serde_json::from_value(s.clone()).ok());
                if let Some(st) = read {
                    status = status.max(st);
                }
            }
            out.push(Prediction {
                id: id.clone(),
                prereg: pid.clone(),
                text,
                rule,
                outcome,
                reason,
                amended_by,
                status,
            });
        }
    }
    out
}

/// Evaluates `rule` over `audits`: true confirms, false refutes, a missing input (or a rule
/// that does not evaluate) leaves it not evaluated.
fn judge(rule: &str, audits: &BTreeMap<String, serde_json::Value>) -> (Outcome, Option<String>) {
    let env = crate::audit::job::expression_env();
    let expr = match env.compile_expression(rule) {
        Ok(e) => e,
        Err(e) => {
            return (
                Outcome::NotEvaluated,
                Some(format!("rule does not parse: {e}")),
            );
        }
    };
    for name in crate::project::validator::audit_refs(rule) {
        if !audits.contains_key(name) {
            return (
                Outcome::NotEvaluated,
                Some(format!("audit `{name}` has no result yet")),
            );
        }
    }
    let ctx =
        minijinja::context! { audits => minijinja::Value::from(minijinja::value::Serde(audits)) };
    match expr.eval(ctx) {
        Ok(v) if v.is_true() => (Outcome::Confirmed, None),
        Ok(_) => (Outcome::Refuted, None),
        Err(e) => (
            Outcome::NotEvaluated,
            Some(format!("rule does not evaluate: {e}")),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn audits() -> BTreeMap<String, serde_json::Value> {
        BTreeMap::from([(
            "gate".to_owned(),
            serde_json::json!({"p": 0.018, "gap": 12.5}),
        )])
    }

    #[test]
    fn a_true_rule_confirms_and_a_false_one_refutes() {
        let a = audits();
        assert_eq!(
            judge(
                r#"audits["gate"].p < 0.05 and audits["gate"].gap >= 10"#,
                &a
            )
            .0,
            Outcome::Confirmed
        );
        assert_eq!(judge(r#"audits["gate"].p < 0.01"#, &a).0, Outcome::Refuted);
    }

    #[test]
    fn a_missing_input_is_not_evaluated() {
        let (o, why) = judge(r#"audits["other"].p < 0.05"#, &audits());
        assert_eq!(o, Outcome::NotEvaluated);
        assert_eq!(why.as_deref(), Some("audit `other` has no result yet"));
        let (o, _) = judge(r#"audits["gate"].missing_field < 0.05"#, &audits());
        assert_eq!(o, Outcome::NotEvaluated);
    }
}
