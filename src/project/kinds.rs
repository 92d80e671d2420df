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
    /// A list of numbers, inline.
    Numbers,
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
            FieldType::Numbers => "a list of numbers",
        }
    }

    fn schema(self) -> Value {
        let source = json!({ "type": "string", "minLength": 1 });
        match self {
            FieldType::Split | FieldType::Audit => {
                json!({ "type": "string", "pattern": crate::project::ids::ID_PATTERN_LOOSE })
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
            FieldType::Numbers => {
                json!({ "type": "array", "items": { "type": "number" }, "minItems": 1 })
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
    pub kind: AuditKind,
    pub name: &'static str,
    /// The revision of the kind's computation, part of every audit key: bump it whenever what
    /// the kind computes or writes changes, so results computed by the old code are recomputed
    /// (the version string alone does not change between builds).
    pub revision: u32,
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

/// Every audit kind, in the order the documentation lists them: the one table from which the
/// [`AuditKind`] enum, [`KINDS`] and everything that lists kinds are generated.
macro_rules! kinds {
    ($($variant:ident => KindSpec { $($body:tt)* },)*) => {
        /// An audit kind: what an audit computes.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum AuditKind {
            $($variant,)*
        }

        /// Every kind's specification, in [`AuditKind`] order.
        pub const KINDS: &[KindSpec] = &[$(KindSpec { kind: AuditKind::$variant, $($body)* },)*];

        impl AuditKind {
            /// Every kind, in table order.
            pub const ALL: &[AuditKind] = &[$(AuditKind::$variant,)*];
        }
    };
}

kinds! {
    Wilson => KindSpec {
        name: "wilson",
        revision: 1,
        doc: "Wilson score interval of a success rate",
        result: &["estimate", "lo", "hi", "level", "successes", "trials"],
        fields: &[
            req("outcomes", Source, "per-trial 0/1 outcomes"),
            opt("level", Level, "interval level (default 0.95)"),
            opt("field", Name, "the CSV column or JSON key of the outcomes"),
        ],
    },
    Mcnemar => KindSpec {
        name: "mcnemar",
        revision: 1,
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
    Agreement => KindSpec {
        name: "agreement",
        revision: 1,
        doc: "agreement of two label vectors: rate with its Wilson interval, and Cohen's kappa",
        result: &[
            "agree",
            "n",
            "rate",
            "lo",
            "hi",
            "level",
            "kappa",
            "kappa_se",
            "kappa_reason",
            "categories",
        ],
        fields: &[
            req("a", Source, "the first label per item (strings or integers)"),
            req("b", Source, "the second label per item, matched by position"),
            opt("level", Level, "interval level (default 0.95)"),
            opt("field", Name, "the CSV column or JSON key of the labels"),
        ],
    },
    Welch => KindSpec {
        name: "welch",
        revision: 1,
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
    Stouffer => KindSpec {
        name: "stouffer",
        revision: 1,
        doc: "Stouffer's combination of one-sided p-values",
        result: &["z", "p", "k"],
        fields: &[
            req("p", Sources, "one-sided p-values"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    Auc => KindSpec {
        name: "auc",
        revision: 1,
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
    Mia => KindSpec {
        name: "mia",
        revision: 1,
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
    Lira => KindSpec {
        name: "lira",
        revision: 1,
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
    Permutation => KindSpec {
        name: "permutation",
        revision: 1,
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
    Divergence => KindSpec {
        name: "divergence",
        revision: 1,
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
    Floor => KindSpec {
        name: "floor",
        revision: 1,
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
    Closure => KindSpec {
        name: "closure",
        revision: 1,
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
    Conformal => KindSpec {
        name: "conformal",
        // 2: `field_status`, the status of the parts computed from fewer inputs.
        revision: 2,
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
    Summary => KindSpec {
        name: "summary",
        revision: 1,
        doc: "n, mean, SD, min, max and median of a list of numbers",
        result: &["n", "mean", "sd", "min", "max", "median"],
        fields: &[
            req("values", Sources, "the numbers"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    Quantiles => KindSpec {
        name: "quantiles",
        revision: 1,
        doc: "the 5th, 25th, 50th, 75th and 95th percentiles of a list of numbers (numpy's linear interpolation)",
        result: &["n", "q05", "q25", "q50", "q75", "q95"],
        fields: &[
            req("values", Sources, "the numbers"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    Spearman => KindSpec {
        name: "spearman",
        revision: 1,
        doc: "Spearman's rank correlation with a two-sided p (t approximation or permutation test)",
        result: &[
            "rho",
            "p",
            "n",
            "method",
            "permutations",
            "exact",
            "seed",
            "reason",
        ],
        fields: &[
            req("x", Source, "the first numbers"),
            req("y", Source, "the second numbers, matched by position"),
            opt(
                "permutations",
                Count,
                "permutation test of this many permutations (exact when n! is at most it)",
            ),
            opt("seed", Count, "seed of the random permutations"),
            opt("field", Name, "the CSV column or JSON key of the numbers"),
        ],
    },
    Derive => KindSpec {
        name: "derive",
        revision: 1,
        doc: "a value computed by an expression over other audits",
        result: &["value.**"],
        fields: &[req(
            "expr",
            Expr,
            "a minijinja expression over `audits[...]`",
        )],
    },
    Tally => KindSpec {
        name: "tally",
        // 2: `unlabelled` counts empty labels instead of counting them as a label.
        revision: 2,
        doc: "counts per label of labelled rows",
        result: &["counts.*", "dominant", "n", "unlabelled"],
        fields: &[
            req("source", Source, "a CSV or JSON of labelled rows"),
            req("by", Name, "the label column"),
        ],
    },
    Precision => KindSpec {
        name: "precision",
        revision: 1,
        doc: "precision at k of a ranking of scores against known positives, with the range ties at the cut allow",
        result: &[
            "precision",
            "hits",
            "k",
            "flagged",
            "tied",
            "precision_min",
            "precision_max",
            "n",
            "n_positives",
            "lower_is_positive",
        ],
        fields: &[
            req("scores", Source, "one score per item (a file of numbers)"),
            req(
                "positives",
                Source,
                "the 0-based indices of the true positives (a file of numbers)",
            ),
            req("k", Count, "how many items are flagged"),
            opt(
                "lower_is_positive",
                Bool,
                "lower scores are flagged first (default false)",
            ),
        ],
    },
    Crossing => KindSpec {
        name: "crossing",
        revision: 1,
        doc: "the step at which a mean paired difference curve crosses a threshold, with a paired bootstrap interval",
        result: &[
            "step",
            "reason",
            "between",
            "lo",
            "hi",
            "level",
            "bootstrap",
            "seed",
            "crossed",
            "never",
            "n",
            "threshold",
            "steps",
            "diff",
        ],
        fields: &[
            req(
                "a",
                Source,
                "observations × steps (a 2-D `.npy` or a JSON array of arrays)",
            ),
            req("b", Source, "the same observations at the same steps, paired with `a`"),
            opt(
                "steps",
                Numbers,
                "the x-coordinate of each step, increasing (default 0, 1, 2, ...)",
            ),
            opt("threshold", Number, "the level crossed (default 0)"),
            opt(
                "bootstrap",
                Count,
                "paired bootstrap resamples of the observations (needs `seed`)",
            ),
            opt("seed", Count, "seed of the bootstrap"),
            opt("level", Level, "interval level (default 0.95)"),
        ],
    },
}

/// The kind named `name`.
pub fn kind(name: &str) -> Option<&'static KindSpec> {
    KINDS.iter().find(|k| k.name == name)
}

impl AuditKind {
    /// The kind named `name` (as a manifest spells it).
    pub fn parse(name: &str) -> Option<AuditKind> {
        kind(name).map(|k| k.kind)
    }

    /// Its specification: fields, result fields, revision.
    pub fn spec(self) -> &'static KindSpec {
        &KINDS[self as usize]
    }

    /// Its name, as a manifest spells it.
    pub fn name(self) -> &'static str {
        self.spec().name
    }
}

impl std::fmt::Display for AuditKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl serde::Serialize for AuditKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for AuditKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        AuditKind::parse(&name)
            .ok_or_else(|| serde::de::Error::custom(format!("no audit kind `{name}`")))
    }
}

/// The JSON Schema of an audit declaration: `kind` plus, per kind, exactly its fields.
pub fn schema(generator: &mut SchemaGenerator) -> Schema {
    let matrix = generator
        .subschema_for::<crate::project::manifest::Matrix>()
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
    use super::*;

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
