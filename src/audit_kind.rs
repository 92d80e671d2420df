//! The audit kinds and the fields each takes (SPEC §6).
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
    pub fields: &'static [FieldSpec],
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

/// Every audit kind, in the order of SPEC §6.1.
pub const KINDS: &[KindSpec] = &[
    KindSpec {
        name: "wilson",
        doc: "Wilson score interval of a success rate",
        fields: &[
            req("outcomes", Source, "per-trial 0/1 outcomes"),
            opt("level", Level, "interval level (default 0.95)"),
            opt("field", Name, "the CSV column or JSON key of the outcomes"),
        ],
    },
    KindSpec {
        name: "mcnemar",
        doc: "exact two-sided McNemar test of paired 0/1 outcomes",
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
        fields: &[
            req("a", Sources, "first sample"),
            req("b", Sources, "second sample"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    KindSpec {
        name: "stouffer",
        doc: "Stouffer's combination of one-sided p-values",
        fields: &[
            req("p", Sources, "one-sided p-values"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    KindSpec {
        name: "auc",
        doc: "rank AUC of member versus non-member scores",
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
        fields: &[
            req("model", Source, "per-episode losses of the audited model"),
            req("references", Sources, "losses of the reference retrains"),
            req("members", Split, "member episodes"),
        ],
    },
    KindSpec {
        name: "permutation",
        doc: "permutation test of the membership AUC",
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
        fields: &[
            req("banks", Sources, "at least two retrains' action banks"),
            req("regions", Source, "region label per observation"),
            req("horizon", Horizon, "half-open step slice"),
        ],
    },
    KindSpec {
        name: "closure",
        doc: "percentage of the gap to the floor that an edit closes",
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
        fields: &[
            req("values", Sources, "the numbers"),
            opt("field", Name, "the value to read from each file"),
        ],
    },
    KindSpec {
        name: "derive",
        doc: "a value computed by an expression over other audits",
        fields: &[req(
            "expr",
            Expr,
            "a minijinja expression over `audits[...]`",
        )],
    },
    KindSpec {
        name: "tally",
        doc: "counts per label of labelled rows",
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
