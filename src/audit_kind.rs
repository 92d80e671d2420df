//! The audit kinds and the fields each takes.
//!
//! One table drives both validation (unknown, missing and mistyped fields, references to splits,
//! audits and files) and the JSON Schema of audits, so the two cannot drift apart. The
//! statistics themselves live in the auditor; this file only says what each kind reads.

use schemars::{Schema, SchemaGenerator, json_schema};
use serde_json::{Map, Value, json};

/// The type of an audit field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldType {
    /// A split id.
    Split,
    /// An audit id (expanded or a declaration whose single expansion is meant).
    Audit,
    /// A list of audit ids.
    Audits,
    /// One file: a project path, `out(SELECTOR, NAME)` or `artifact(ID)`.
    Source,
    /// Several files: a list of sources, or one `out()` whose selector has a glob.
    Sources,
    /// A non-negative integer.
    Count,
    /// A number.
    Number,
    /// A probability level in (0, 1).
    Level,
    Bool,
    /// `{resamples, seed, level}`.
    Bootstrap,
    /// A half-open step slice `[start, end]`.
    Horizon,
    /// A minijinja expression over `audits[...]`.
    Expr,
    /// A list of expressions.
    Exprs,
    /// A plain name (a column, an orientation).
    Name,
}

impl FieldType {
    pub fn describe(self) -> &'static str {
        match self {
            FieldType::Split => "a split id",
            FieldType::Audit => "an audit id",
            FieldType::Audits => "a list of audit ids",
            FieldType::Source => "a file source (a path, `out(...)` or `artifact(ID)`)",
            FieldType::Sources => "a list of file sources, or an `out()` whose selector has a glob",
            FieldType::Count => "a non-negative integer",
            FieldType::Number => "a number",
            FieldType::Level => "a level between 0 and 1",
            FieldType::Bool => "`true` or `false`",
            FieldType::Bootstrap => "a mapping `{resamples, seed, level}`",
            FieldType::Horizon => "a step slice `[start, end]`",
            FieldType::Expr => "an expression (a string)",
            FieldType::Exprs => "a list of expressions",
            FieldType::Name => "a name (a string)",
        }
    }

    fn schema(self) -> Value {
        let source = json!({ "type": "string", "minLength": 1 });
        match self {
            FieldType::Split | FieldType::Audit => {
                json!({ "type": "string", "pattern": crate::ids::ID_PATTERN_LOOSE })
            }
            FieldType::Audits => json!({ "type": "array", "items": { "type": "string" } }),
            FieldType::Source | FieldType::Expr | FieldType::Name => source,
            FieldType::Sources => json!({
                "oneOf": [ source, { "type": "array", "items": source, "minItems": 1 } ]
            }),
            FieldType::Count => json!({ "type": "integer", "minimum": 0 }),
            FieldType::Number => json!({ "type": "number" }),
            FieldType::Level => {
                json!({ "type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1 })
            }
            FieldType::Bool => json!({ "type": "boolean" }),
            FieldType::Bootstrap => json!({
                "type": "object",
                "additionalProperties": false,
                "required": ["resamples", "seed"],
                "properties": {
                    "resamples": { "type": "integer", "minimum": 1 },
                    "seed": { "type": "integer", "minimum": 0 },
                    "level": { "type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1 }
                }
            }),
            FieldType::Horizon => json!({
                "type": "array", "items": { "type": "integer", "minimum": 0 },
                "minItems": 2, "maxItems": 2
            }),
            FieldType::Exprs => {
                json!({ "type": "array", "items": { "type": "string" }, "minItems": 1 })
            }
        }
    }
}

/// One field of a kind.
#[derive(Clone, Copy, Debug)]
pub struct FieldSpec {
    pub name: &'static str,
    pub ty: FieldType,
    pub required: bool,
    pub doc: &'static str,
}

/// One audit kind.
#[derive(Clone, Copy, Debug)]
pub struct KindSpec {
    pub name: &'static str,
    pub doc: &'static str,
    /// The fields its result has (besides [`COMMON_RESULT`]), as dotted paths: `*` is any
    /// key (a region, a candidate id), and a trailing `**` anything below (a list, a value).
    pub result: &'static [&'static str],
    pub fields: &'static [FieldSpec],
}

/// The fields every result has (`field_status` only where a part's status differs).
pub const COMMON_RESULT: &[&str] = &[
    "kind",
    "status",
    "inputs.*",
    "params.**",
    "splits.*",
    "field_status.*",
];

/// Why a path cannot be read from a kind's result.
#[derive(Debug, PartialEq, Eq)]
pub struct NoField {
    /// The index of the first segment no declared field allows.
    pub at: usize,
    /// The names allowed there (for a did-you-mean).
    pub expected: Vec<&'static str>,
}

/// Checks a path read from a result of `kind` (`None` segments are keys computed at render
/// time, allowed where any key is, and the end of what can be checked elsewhere).
pub fn check_result_path(kind: &KindSpec, path: &[Option<&str>]) -> Result<(), NoField> {
    let patterns: Vec<Vec<&str>> = kind
        .result
        .iter()
        .chain(COMMON_RESULT)
        .map(|p| p.split('.').collect())
        .collect();
    let mut alive: Vec<&Vec<&str>> = patterns.iter().collect();
    for (i, seg) in path.iter().enumerate() {
        // A pattern that reached `**` allows anything below.
        if alive.iter().any(|p| p.get(i) == Some(&"**")) {
            return Ok(());
        }
        let Some(name) = seg else {
            // A computed key: it matches wherever any key may stand; elsewhere nothing more
            // can be said.
            let wild: Vec<&Vec<&str>> = alive
                .iter()
                .copied()
                .filter(|p| p.get(i) == Some(&"*"))
                .collect();
            if wild.is_empty() {
                return Ok(());
            }
            alive = wild;
            continue;
        };
        let next: Vec<&Vec<&str>> = alive
            .iter()
            .copied()
            .filter(|p| p.get(i).is_some_and(|s| *s == "*" || s == name))
            .collect();
        if next.is_empty() {
            let mut expected: Vec<&'static str> = Vec::new();
            for p in kind.result.iter().chain(COMMON_RESULT) {
                let parts: Vec<&'static str> = p.split('.').collect();
                let prefix_ok = (0..i).all(|k| match (parts.get(k), path[k]) {
                    (Some(&"*"), _) | (Some(&"**"), _) => true,
                    (Some(a), Some(b)) => *a == b,
                    (Some(_), None) => true,
                    (None, _) => false,
                });
                if let Some(&s) = parts.get(i)
                    && prefix_ok
                    && s != "*"
                    && s != "**"
                    && !expected.contains(&s)
                {
                    expected.push(s);
                }
            }
            return Err(NoField { at: i, expected });
        }
        alive = next;
    }
    Ok(())
}

impl KindSpec {
    pub fn field(&self, name: &str) -> Option<&FieldSpec> {
        self.fields.iter().find(|f| f.name == name)
    }
}

const fn req(name: &'static str, ty: FieldType, doc: &'static str) -> FieldSpec {
    FieldSpec {
        name,
        ty,
        required: true,
        doc,
    }
}

const fn opt(name: &'static str, ty: FieldType, doc: &'static str) -> FieldSpec {
    FieldSpec {
        name,
        ty,
        required: false,
        doc,
    }
}

use FieldType::*;

/// Every audit kind, in the order the README lists them.
pub const KINDS: &[KindSpec] = &[
    KindSpec {
        name: "wilson",
        doc: "Wilson score interval of a success rate",
        result: &["estimate", "lo", "hi", "level", "successes", "trials"],
        fields: &[
            req("outcomes", Source, "per-trial 0/1 outcomes"),
            opt("level", Level, "interval level (default 0.95)"),
            opt("field", Name, "the CSV column or JSON key of the outcomes"),
        ],
    },
    KindSpec {
        name: "mcnemar",
        doc: "exact two-sided McNemar test of paired 0/1 outcomes",
        result: &["b", "c", "p"],
        fields: &[
            req(
                "condition",
                Source,
                "per-trial 0/1 outcomes of the condition",
            ),
            req(
                "reference",
                Source,
                "per-trial 0/1 outcomes of the reference, matched by trial",
            ),
            opt("field", Name, "the CSV column or JSON key of the outcomes"),
        ],
    },
    KindSpec {
        name: "welch",
        doc: "Welch's two-sample t test",
        result: &[
            "mean_a", "mean_b", "sd_a", "sd_b", "t", "df", "p", "n_a", "n_b",
        ],
        fields: &[
            req("a", Sources, "first sample"),
            req("b", Sources, "second sample"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    KindSpec {
        name: "stouffer",
        doc: "Stouffer's combination of one-sided p-values",
        result: &["z", "p", "k"],
        fields: &[
            req("p", Sources, "one-sided p-values"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    KindSpec {
        name: "auc",
        doc: "rank AUC of member versus non-member scores",
        result: &[
            "auc",
            "lo",
            "hi",
            "n_members",
            "n_nonmembers",
            "lower_is_member",
            "level",
            "resamples",
            "seed",
        ],
        fields: &[
            req("scores", Source, "per-episode scores"),
            req("members", Split, "member episodes"),
            req("nonmembers", Split, "non-member episodes"),
            opt(
                "lower_is_member",
                Bool,
                "members have lower scores (losses)",
            ),
            opt("bootstrap", Bootstrap, "stratified bootstrap CI"),
        ],
    },
    KindSpec {
        name: "mia",
        doc: "membership AUC against a retrain null",
        result: &[
            "auc",
            "auc_lo",
            "auc_hi",
            "null_auc_mean",
            "null_auc_sd",
            "null_readings",
            "margin",
            "vs_null",
            "mem_level",
            "null_mem_level",
            "mem_over_null",
            "mem_over_null_lo",
            "mem_over_null_hi",
            "n_members",
            "n_nonmembers",
            "draws",
            "bootstrap.resamples",
            "bootstrap.seed",
            "bootstrap.level",
            "by_region.*.mem_level",
            "by_region.*.null_mem_level",
            "by_region.*.mem_over_null",
            "by_region.*.frames",
        ],
        fields: &[
            req(
                "model",
                Source,
                "per-episode or per-frame losses of the audited model",
            ),
            req(
                "null_models",
                Sources,
                "losses of the retrains (one file per null model)",
            ),
            req("members", Split, "member episodes"),
            req("nonmembers", Split, "non-member episodes"),
            opt(
                "frames",
                Count,
                "frames drawn per episode (per-frame losses only)",
            ),
            opt("draws", Count, "frame draws"),
            opt("frame_seed", Count, "seed of the frame draws"),
            opt("bootstrap", Bootstrap, "stratified episode bootstrap"),
        ],
    },
    KindSpec {
        name: "lira",
        doc: "per-example likelihood-ratio z scores against reference retrains",
        result: &[
            "mean_z",
            "share_member_side",
            "share_nonmember_side",
            "null_mean_z_min",
            "null_mean_z_max",
            "n",
            "references",
        ],
        fields: &[
            req("model", Source, "per-episode losses of the audited model"),
            req("references", Sources, "losses of the reference retrains"),
            req("members", Split, "member episodes"),
        ],
    },
    KindSpec {
        name: "permutation",
        doc: "permutation test of the membership AUC",
        result: &[
            "auc",
            "p",
            "band_lo",
            "band_hi",
            "band_level",
            "permutations",
            "seed",
            "n_members",
            "n_nonmembers",
            "lower_is_member",
        ],
        fields: &[
            req("scores", Source, "per-episode scores"),
            req("members", Split, "member episodes"),
            req("nonmembers", Split, "non-member episodes"),
            req("permutations", Count, "number of permutations"),
            req("seed", Count, "permutation seed"),
            opt(
                "lower_is_member",
                Bool,
                "members have lower scores (losses)",
            ),
        ],
    },
    KindSpec {
        name: "divergence",
        doc: "action-bank divergence of a model from references, per region",
        result: &[
            "regions.*.mean",
            "regions.*.lo",
            "regions.*.hi",
            "regions.*.obs",
            "profile.*.**",
            "per_obs.*.**",
            "horizon.**",
            "references",
            "bootstrap.resamples",
            "bootstrap.seed",
            "bootstrap.level",
        ],
        fields: &[
            req("bank", Source, "the model's action bank (.npy)"),
            req("references", Sources, "the references' action banks"),
            req("regions", Source, "region label per observation"),
            req("horizon", Horizon, "half-open step slice"),
            opt("bootstrap", Bootstrap, "paired bootstrap over observations"),
        ],
    },
    KindSpec {
        name: "floor",
        doc: "divergence between independent retrains, per region",
        result: &[
            "regions.*.mean",
            "regions.*.sd",
            "regions.*.pairs",
            "profile.*.**",
            "per_obs.*.**",
            "horizon.**",
            "banks",
        ],
        fields: &[
            req("banks", Sources, "at least two retrains' action banks"),
            req("regions", Source, "region label per observation"),
            req("horizon", Horizon, "half-open step slice"),
        ],
    },
    KindSpec {
        name: "closure",
        doc: "percentage of the gap to the floor that an edit closes",
        result: &[
            "regions.*.closure_pct",
            "regions.*.lo",
            "regions.*.hi",
            "regions.*.reason",
            "bootstrap.resamples",
            "bootstrap.seed",
            "bootstrap.level",
        ],
        fields: &[
            req("model", Audit, "divergence audit of the edited model"),
            req("base", Audit, "divergence audit of the unedited model"),
            req("floor", Audit, "floor audit (or any reference level)"),
            opt("bootstrap", Bootstrap, "joint bootstrap over observations"),
        ],
    },
    KindSpec {
        name: "conformal",
        doc: "conformal joint test of candidates against replicas",
        result: &[
            "K",
            "replica_scores.**",
            "candidates.*.score",
            "candidates.*.p",
            "candidates.*.reject",
            "candidates.*.K",
            "candidates.*.alpha",
            "candidates.*.reason",
            "alpha",
        ],
        fields: &[
            req("replicas", Audits, "the K >= 3 replica audits"),
            req("candidates", Audits, "the candidate audits"),
            req(
                "coordinates",
                Exprs,
                "expressions over `audits[...]`, one per coordinate",
            ),
            opt("alpha", Level, "rejection level (default 0.05)"),
        ],
    },
    KindSpec {
        name: "summary",
        doc: "n, mean, SD, min, max and median of a list of numbers",
        result: &["n", "mean", "sd", "min", "max", "median"],
        fields: &[
            req("values", Sources, "the numbers"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    KindSpec {
        name: "derive",
        doc: "a value computed by an expression over other audits",
        result: &["value.**"],
        fields: &[req(
            "expr",
            Expr,
            "a minijinja expression over `audits[...]`",
        )],
    },
    KindSpec {
        name: "tally",
        doc: "counts per label of labelled rows",
        result: &["counts.*", "dominant", "n", "unlabelled"],
        fields: &[
            req("source", Source, "a CSV or JSON of labelled rows"),
            req("by", Name, "the label column"),
        ],
    },
];

/// The kind named `name`.
pub fn kind(name: &str) -> Option<&'static KindSpec> {
    KINDS.iter().find(|k| k.name == name)
}

/// The JSON Schema of an audit declaration: `kind` plus, per kind, exactly its fields.
pub fn schema(generator: &mut SchemaGenerator) -> Schema {
    let matrix = generator
        .subschema_for::<crate::manifest::Matrix>()
        .to_value();
    let variants: Vec<Value> = KINDS
        .iter()
        .map(|k| {
            let mut props = Map::new();
            props.insert("kind".into(), json!({ "const": k.name }));
            props.insert("matrix".into(), matrix.clone());
            let mut required = vec![Value::from("kind")];
            for f in k.fields {
                let mut s = f.ty.schema();
                if let Value::Object(o) = &mut s {
                    o.insert("description".into(), Value::from(f.doc));
                }
                props.insert(f.name.into(), s);
                if f.required {
                    required.push(Value::from(f.name));
                }
            }
            json!({
                "description": k.doc,
                "type": "object",
                "properties": props,
                "required": required,
                "additionalProperties": false,
            })
        })
        .collect();
    json_schema!({ "oneOf": variants })
}

#[cfg(test)]
mod tests {
    //! Every kind computed on small data: the result's fields are exactly the declared ones
    //! (nothing undeclared is written, and every declared shape occurs), so the table cannot
    //! drift from what the auditor and `stats` write.

    use std::collections::BTreeMap;
    use std::path::Path;

    use serde_json::{Value, json};

    use super::*;
    use crate::auditor::Job;
    use crate::manifest::Status;

    fn npy(shape: &[usize], data: &[f64]) -> Vec<u8> {
        let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
        let mut header = format!(
            "{{'descr': '<f8', 'fortran_order': False, 'shape': ({},), }}",
            dims.join(", ")
        );
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend((header.len() as u16).to_le_bytes());
        out.extend(header.as_bytes());
        for x in data {
            out.extend(x.to_le_bytes());
        }
        out
    }

    fn job(id: &str, kind: &str, fields: Value) -> Job {
        let fields: BTreeMap<String, Value> = serde_json::from_value(fields).unwrap();
        let splits: BTreeMap<String, Vec<u64>> = BTreeMap::from([
            ("m".to_owned(), vec![1, 2, 3]),
            ("n".to_owned(), vec![4, 5, 6]),
        ]);
        let named: Vec<&str> = ["members", "nonmembers"]
            .iter()
            .filter_map(|f| fields.get(*f).and_then(Value::as_str))
            .collect();
        Job {
            id: id.to_owned(),
            kind: kind.to_owned(),
            splits: splits
                .iter()
                .filter(|(k, _)| named.contains(&k.as_str()))
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect(),
            split_hashes: named
                .iter()
                .map(|n| (n.to_string(), "h".to_owned()))
                .collect(),
            fields,
            status: Status::Exploratory,
            result: crate::campaign::audit_result_path(id),
            reads_only_audits: false,
        }
    }

    /// Every path to a leaf (a scalar, a list, an empty mapping).
    fn leaves(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            Value::Object(m) if !m.is_empty() => {
                for (k, x) in m {
                    prefix.push(k.clone());
                    leaves(x, prefix, out);
                    prefix.pop();
                }
            }
            _ => out.push(prefix.clone()),
        }
    }

    fn matches(pattern: &[&str], path: &[String]) -> bool {
        match (pattern.first(), path.first()) {
            (Some(&"**"), _) => true,
            (Some(p), Some(x)) => (*p == "*" || p == x) && matches(&pattern[1..], &path[1..]),
            (None, None) => true,
            _ => false,
        }
    }

    fn files(root: &Path) {
        let w = |rel: &str, bytes: &[u8]| std::fs::write(root.join(rel), bytes).unwrap();
        w("o.txt", b"1\n0\n1\n1\n");
        w("r.txt", b"1\n1\n0\n1\n");
        w("a.txt", b"1\n2\n4\n");
        w("b.txt", b"2\n3\n7\n");
        w("p.txt", b"0.01\n0.2\n");
        let scores = |off: f64| {
            let m: BTreeMap<String, f64> = (1..=6)
                .map(|e| (e.to_string(), e as f64 * 0.1 + off))
                .collect();
            serde_json::to_vec(&json!({ "scores": m })).unwrap()
        };
        w("s.json", &scores(0.0));
        w("s1.json", &scores(0.05));
        w("s2.json", &scores(-0.03));
        w("s3.json", &scores(0.11));
        let frames = |off: f64| {
            let mut t = "episode,frame,region,loss\n".to_owned();
            for e in 1..=6 {
                for (f, r) in [(0, "PRE"), (1, "BRANCH")] {
                    t.push_str(&format!(
                        "{e},{f},{r},{}\n",
                        e as f64 * 0.1 + f as f64 + off
                    ));
                }
            }
            t
        };
        w("f.csv", frames(0.0).as_bytes());
        w("f1.csv", frames(0.2).as_bytes());
        w("f2.csv", frames(0.3).as_bytes());
        // Banks [obs 4, samples 2, horizon 2, dim 1].
        let bank = |scale: f64| {
            let data: Vec<f64> = (0..16).map(|i| (i as f64 * 0.37).sin() * scale).collect();
            npy(&[4, 2, 2, 1], &data)
        };
        w("m.npy", &bank(3.0));
        w("base.npy", &bank(9.0));
        w("r1.npy", &bank(1.0));
        w("r2.npy", &bank(1.1));
        w("r3.npy", &bank(0.9));
        w(
            "regions.json",
            b"[\"PRE\", \"BRANCH\", \"PRE\", \"BRANCH\"]",
        );
        w("t.csv", b"trial,mode\n0,slip\n1,\n2,grasp\n3,grasp\n");
    }

    #[test]
    fn every_kind_writes_exactly_its_declared_result_fields() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::create_dir_all(root.join("results/audits")).unwrap();
        files(root);
        let boot = json!({"resamples": 20, "seed": 3});
        let div = |bank: &str| {
            json!({"bank": bank, "references": ["r1.npy", "r2.npy"], "regions": "regions.json",
                   "horizon": [0, 2], "bootstrap": boot})
        };
        // In dependency order: closure, conformal and derive read earlier results.
        let jobs = [
            job("wilson", "wilson", json!({"outcomes": "o.txt"})),
            job(
                "mcnemar",
                "mcnemar",
                json!({"condition": "o.txt", "reference": "r.txt"}),
            ),
            job("welch", "welch", json!({"a": ["a.txt"], "b": ["b.txt"]})),
            job("stouffer", "stouffer", json!({"p": ["p.txt"]})),
            job("summary", "summary", json!({"values": ["a.txt"]})),
            job("s2", "summary", json!({"values": ["b.txt"]})),
            job("s3", "summary", json!({"values": ["a.txt", "b.txt"]})),
            job("s4", "summary", json!({"values": ["p.txt"]})),
            job(
                "auc",
                "auc",
                json!({"scores": "s.json", "members": "m", "nonmembers": "n",
                                     "lower_is_member": true, "bootstrap": boot}),
            ),
            job(
                "permutation",
                "permutation",
                json!({"scores": "s.json", "members": "m",
                 "nonmembers": "n", "permutations": 9, "seed": 1}),
            ),
            job(
                "mia",
                "mia",
                json!({"model": "f.csv", "null_models": ["f1.csv", "f2.csv"],
                 "members": "m", "nonmembers": "n", "bootstrap": boot}),
            ),
            job(
                "lira",
                "lira",
                json!({"model": "s.json", "references": ["s1.json", "s2.json", "s3.json"],
                 "members": "m"}),
            ),
            job("divergence", "divergence", div("m.npy")),
            job("div-base", "divergence", div("base.npy")),
            job(
                "floor",
                "floor",
                json!({"banks": ["r1.npy", "r2.npy", "r3.npy"],
                 "regions": "regions.json", "horizon": [0, 2]}),
            ),
            job(
                "closure",
                "closure",
                json!({"model": "divergence", "base": "div-base",
                 "floor": "floor", "bootstrap": boot}),
            ),
            job(
                "conformal",
                "conformal",
                json!({"replicas": ["summary", "s2", "s3"],
                 "candidates": ["s4"], "coordinates": ["this.mean", "this.sd"]}),
            ),
            job(
                "derive",
                "derive",
                json!({"expr": "audits[\"summary\"].mean + 1"}),
            ),
            job("tally", "tally", json!({"source": "t.csv", "by": "mode"})),
        ];
        let mut seen = std::collections::BTreeSet::new();
        for j in &jobs {
            j.run(root).unwrap_or_else(|e| panic!("{}: {e}", j.id));
            let text = std::fs::read_to_string(root.join(&j.result)).unwrap();
            let v: Value = serde_json::from_str(&text).unwrap();
            let spec = kind(&j.kind).unwrap();
            let mut paths = Vec::new();
            leaves(&v, &mut Vec::new(), &mut paths);
            // Nothing undeclared is written...
            for p in &paths {
                let segs: Vec<Option<&str>> = p.iter().map(|s| Some(s.as_str())).collect();
                assert!(
                    check_result_path(spec, &segs).is_ok(),
                    "{}: `{}` is not declared in {:?}",
                    j.id,
                    p.join("."),
                    spec.result
                );
            }
            // ...and every declared field is written.
            for pattern in spec.result.iter().chain(&COMMON_RESULT[..4]) {
                let parts: Vec<&str> = pattern.split('.').collect();
                assert!(
                    paths.iter().any(|p| matches(&parts, p)),
                    "{}: declared `{pattern}` is not in {text}",
                    j.id
                );
            }
            seen.insert(j.kind.clone());
        }
        let all: std::collections::BTreeSet<String> =
            KINDS.iter().map(|k| k.name.to_owned()).collect();
        assert_eq!(seen, all, "every kind is run");
    }

    #[test]
    fn a_path_is_checked_against_the_declared_shapes() {
        let mia = kind("mia").unwrap();
        assert!(check_result_path(mia, &[Some("vs_null")]).is_ok());
        assert!(
            check_result_path(mia, &[Some("by_region"), Some("BRANCH"), Some("frames")]).is_ok()
        );
        assert!(check_result_path(mia, &[Some("by_region"), None, Some("frames")]).is_ok());
        assert!(check_result_path(mia, &[Some("params"), Some("bootstrap"), Some("seed")]).is_ok());
        let e = check_result_path(mia, &[Some("vs_nul")]).unwrap_err();
        assert_eq!(e.at, 0);
        assert!(e.expected.contains(&"vs_null"));
        let e =
            check_result_path(mia, &[Some("by_region"), Some("B"), Some("framez")]).unwrap_err();
        assert_eq!(e.at, 2);
        assert!(e.expected.contains(&"frames"), "{:?}", e.expected);
        let div = kind("divergence").unwrap();
        assert!(check_result_path(div, &[Some("profile"), Some("B"), Some("3")]).is_ok());
        assert!(check_result_path(div, &[Some("regions"), Some("B"), Some("sd")]).is_err());
    }
}
