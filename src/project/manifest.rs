//! The manifest format: typed serde models of `dossier.yaml` and of manifest files.
//!
//! These types are the format: they are what the loader deserializes, what `dossier schema`
//! describes and what the validator turns into a campaign. Unknown keys are refused
//! (`deny_unknown_fields`); every value a diagnostic may point at is wrapped in [`Sp`] so it
//! keeps its `line:col`. Sections are [`Decls`]: ordered maps whose keys keep their positions,
//! because declaration order is part of the meaning (`out()` lists follow it).
//!
//! Audits are the one exception to plain serde typing: the fields an audit takes depend on its
//! `kind`, so an audit's fields are read as spanned [`Node`]s and checked against the kind's
//! field table in [`crate::project::kinds`], which also generates their JSON Schema.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fmt;

use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};

use crate::base::source::Sp;

/// The manifest format version this build reads and writes.
pub const FORMAT_VERSION: u64 = 1;

/// An ordered map whose keys keep their source positions. Duplicate keys are refused by the
/// parser; `null` (an empty section) reads as empty.
#[derive(Clone, Debug)]
pub struct Decls<T>(pub Vec<(Sp<String>, T)>);

impl<T> Default for Decls<T> {
    fn default() -> Self {
        Decls(Vec::new())
    }
}

impl<T> Decls<T> {
    pub fn iter(&self) -> impl Iterator<Item = (&Sp<String>, &T)> {
        self.0.iter().map(|(k, v)| (k, v))
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    pub fn len(&self) -> usize {
        self.0.len()
    }
    pub fn get(&self, key: &str) -> Option<&T> {
        self.0.iter().find(|(k, _)| k.value == key).map(|(_, v)| v)
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Decls<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Decls<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a mapping of ids to declarations")
            }
            fn visit_unit<E>(self) -> Result<Self::Value, E> {
                Ok(Decls::default())
            }
            fn visit_none<E>(self) -> Result<Self::Value, E> {
                Ok(Decls::default())
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some(entry) = map.next_entry::<Sp<String>, T>()? {
                    out.push(entry);
                }
                Ok(Decls(out))
            }
        }
        d.deserialize_any(V(std::marker::PhantomData))
    }
}

impl<T: Serialize> Serialize for Decls<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(&k.value, v)?;
        }
        map.end()
    }
}

impl<T: JsonSchema> JsonSchema for Decls<T> {
    fn schema_name() -> Cow<'static, str> {
        format!("Decls_{}", T::schema_name()).into()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let inner = generator.subschema_for::<T>();
        json_schema!({
            "type": ["object", "null"],
            "propertyNames": { "pattern": crate::project::ids::ID_PATTERN },
            "additionalProperties": inner,
        })
    }
}

/// A YAML value with positions, for fields whose type depends on another field (audits).
#[derive(Clone, Debug)]
pub enum Node {
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<Sp<Node>>),
    Map(Vec<(Sp<String>, Sp<Node>)>),
}

impl Node {
    /// What this node is, for messages (`expected a split id, found a list`).
    pub fn describe(&self) -> &'static str {
        match self {
            Node::Null => "null",
            Node::Bool(_) => "a boolean",
            Node::Int(_) => "an integer",
            Node::Float(_) => "a number",
            Node::Str(_) => "a string",
            Node::Seq(_) => "a list",
            Node::Map(_) => "a mapping",
        }
    }

    /// Plain JSON data (positions dropped).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value;
        match self {
            Node::Null => Value::Null,
            Node::Bool(b) => Value::Bool(*b),
            Node::Int(i) => Value::from(*i),
            Node::Float(f) => serde_json::Number::from_f64(*f).map_or(Value::Null, Value::Number),
            Node::Str(s) => Value::String(s.clone()),
            Node::Seq(items) => Value::Array(items.iter().map(|n| n.value.to_json()).collect()),
            Node::Map(entries) => Value::Object(
                entries
                    .iter()
                    .map(|(k, v)| (k.value.clone(), v.value.to_json()))
                    .collect(),
            ),
        }
    }
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Node;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a value")
            }
            fn visit_bool<E>(self, v: bool) -> Result<Node, E> {
                Ok(Node::Bool(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Node, E> {
                Ok(Node::Int(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Node, E> {
                i64::try_from(v)
                    .map(Node::Int)
                    .map_err(|_| E::custom("integer too large"))
            }
            fn visit_f64<E>(self, v: f64) -> Result<Node, E> {
                Ok(Node::Float(v))
            }
            fn visit_str<E>(self, v: &str) -> Result<Node, E> {
                Ok(Node::Str(v.to_owned()))
            }
            fn visit_string<E>(self, v: String) -> Result<Node, E> {
                Ok(Node::Str(v))
            }
            fn visit_unit<E>(self) -> Result<Node, E> {
                Ok(Node::Null)
            }
            fn visit_none<E>(self) -> Result<Node, E> {
                Ok(Node::Null)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Node, A::Error> {
                let mut items = Vec::new();
                while let Some(item) = seq.next_element()? {
                    items.push(item);
                }
                Ok(Node::Seq(items))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Node, A::Error> {
                let mut entries = Vec::new();
                while let Some(entry) = map.next_entry()? {
                    entries.push(entry);
                }
                Ok(Node::Map(entries))
            }
        }
        d.deserialize_any(V)
    }
}

/// A matrix value: an integer or a string in the id character set.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(untagged)]
pub enum MatrixValue {
    Int(i64),
    Str(String),
}

impl fmt::Display for MatrixValue {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            MatrixValue::Int(i) => write!(f, "{i}"),
            MatrixValue::Str(s) => f.write_str(s),
        }
    }
}

impl<'de> Deserialize<'de> for MatrixValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        const EXPECTED: &str = "an integer or a string (floats, booleans and nulls must be quoted)";
        impl<'de> Visitor<'de> for V {
            type Value = MatrixValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(EXPECTED)
            }
            fn visit_i64<E>(self, v: i64) -> Result<MatrixValue, E> {
                Ok(MatrixValue::Int(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<MatrixValue, E> {
                i64::try_from(v)
                    .map(MatrixValue::Int)
                    .map_err(|_| E::custom("matrix integer too large"))
            }
            fn visit_str<E>(self, v: &str) -> Result<MatrixValue, E> {
                Ok(MatrixValue::Str(v.to_owned()))
            }
            // These messages are recognised by `yaml::translate`, which adds the source token.
            fn visit_f64<E: de::Error>(self, _: f64) -> Result<MatrixValue, E> {
                Err(E::custom("matrix value is a float"))
            }
            fn visit_bool<E: de::Error>(self, _: bool) -> Result<MatrixValue, E> {
                Err(E::custom("matrix value is a boolean"))
            }
            fn visit_unit<E: de::Error>(self) -> Result<MatrixValue, E> {
                Err(E::custom("matrix value is null"))
            }
        }
        d.deserialize_any(V)
    }
}

impl JsonSchema for MatrixValue {
    fn schema_name() -> Cow<'static, str> {
        "MatrixValue".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "oneOf": [
                { "type": "integer" },
                { "type": "string", "pattern": crate::project::ids::ID_PATTERN }
            ]
        })
    }
}

/// A matrix: variable name → the values it takes, in declaration order.
pub type Matrix = Decls<Sp<Vec<Sp<MatrixValue>>>>;

/// The status a run or artifact declares (its effective status is computed).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum DeclaredStatus {
    Confirmatory,
    Exploratory,
}

/// Any status, weakest last: what tables `require` and `allow`.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Confirmatory,
    Amended,
    Exploratory,
    Invalidated,
}

impl From<DeclaredStatus> for Status {
    fn from(s: DeclaredStatus) -> Self {
        match s {
            DeclaredStatus::Confirmatory => Status::Confirmatory,
            DeclaredStatus::Exploratory => Status::Exploratory,
        }
    }
}

/// `dossier.yaml`, the project root.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RootConfig {
    /// Format version of the project files; this build reads 1.
    pub dossier: Sp<u64>,
    /// Project name (the release archive's name).
    pub project: Sp<String>,
    /// Project version (the release archive's version).
    pub version: Sp<String>,
    /// Globs, relative to the root, of the manifest files.
    pub include: Vec<Sp<String>>,
    /// LaTeX marker appended to a table cell of each non-confirmatory status.
    #[serde(default)]
    pub markers: BTreeMap<Status, String>,
    /// Environment variables whose values enter every stage key.
    #[serde(default)]
    pub env: Vec<Sp<String>>,
    /// Commands whose `--version` output every execution record captures.
    #[serde(default)]
    pub tools: Vec<Sp<String>>,
}

/// A manifest file: any of the sections, each optional.
#[derive(Debug, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ManifestFile {
    #[serde(default)]
    pub splits: Decls<Sp<SplitDecl>>,
    #[serde(default)]
    pub preregistrations: Decls<Sp<PreregDecl>>,
    #[serde(default)]
    pub amendments: Decls<Sp<AmendmentDecl>>,
    #[serde(default)]
    pub invalidations: Decls<Sp<InvalidationDecl>>,
    #[serde(default)]
    pub artifacts: Decls<Sp<ArtifactDecl>>,
    #[serde(default)]
    pub sealed: Decls<Sp<SealDecl>>,
    #[serde(default)]
    pub runs: Decls<Sp<RunDecl>>,
    #[serde(default)]
    pub audits: Decls<Sp<AuditDecl>>,
    #[serde(default)]
    pub tables: Decls<Sp<TableDecl>>,
    /// Figures: pgfplots pictures rendered like tables, from a built-in figure template or the
    /// project's own.
    #[serde(default)]
    pub figures: Decls<Sp<TableDecl>>,
    #[serde(default)]
    pub release: Option<Sp<ReleaseDecl>>,
}

/// A split: exactly one operation, then optional assertions.
#[derive(Debug, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SplitDecl {
    /// Half-open `[a, b]`: the ids a, a+1, ..., b-1.
    pub range: Option<Sp<Vec<u64>>>,
    /// These ids.
    pub ids: Option<Sp<Vec<u64>>>,
    /// A file with one id per line (a dependency).
    pub file: Option<Sp<String>>,
    /// Every id in any of these splits.
    pub union: Option<Sp<Vec<Sp<String>>>>,
    /// The ids in all of these splits.
    pub intersect: Option<Sp<Vec<Sp<String>>>>,
    /// The first split without the ids of the others.
    pub minus: Option<Sp<Vec<Sp<String>>>>,
    /// `n` ids drawn without replacement from `from` with the portable RNG seeded by `seed`.
    pub sample: Option<Sp<SampleDecl>>,
    /// Assertion: the split has exactly this many ids.
    pub size: Option<Sp<u64>>,
    /// Assertion: no id in common with any of these splits.
    pub disjoint_from: Option<Vec<Sp<String>>>,
    /// Assertion: every id is in this split.
    pub subset_of: Option<Sp<String>>,
}

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SampleDecl {
    pub from: Sp<String>,
    pub n: Sp<u64>,
    pub seed: Sp<u64>,
}

#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PreregDecl {
    pub title: Sp<String>,
    /// Path of the verbatim pre-registration document.
    pub text: Sp<String>,
    /// More paths frozen with it.
    #[serde(default)]
    pub files: Vec<Sp<String>>,
    /// The declared sample, e.g. `{retrain: {seeds: 19}, trials: 20}`: a run's entry
    /// `{KEYs: n}` counts the distinct values of its matrix key `KEY` (`seeds` → `seed`), a
    /// plain number its expansions.
    #[serde(default)]
    pub plan: Option<Sp<serde_json::Value>>,
    #[serde(default)]
    pub predictions: Decls<Sp<PredictionDecl>>,
}

#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PredictionDecl {
    /// The prediction, verbatim.
    pub text: Sp<String>,
    /// A minijinja expression over `audits[...]`, e.g. `audits["gate"].p < 0.05`.
    pub rule: Option<Sp<String>>,
}

#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AmendmentDecl {
    /// The preregistration it amends.
    pub amends: Sp<String>,
    /// The human date (`YYYY-MM-DD`); rules compare ledger times, never this.
    pub date: Sp<String>,
    pub reason: Sp<String>,
    /// Selectors of the runs it affects.
    pub affects: Vec<Sp<String>>,
    pub text: Option<Sp<String>>,
    /// New versions of the preregistration's frozen files (or new files), frozen with the
    /// amendment: what reads them becomes amended.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<Sp<String>>,
    /// Entries that replace the preregistration's `plan` entries of the same name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<Sp<serde_json::Value>>,
    #[serde(default)]
    pub predictions: Decls<Sp<AmendedPrediction>>,
}

/// An amendment's word on a prediction: `{status: not_applicable, reason}` or a replacement.
#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AmendedPrediction {
    pub status: Option<Sp<AmendedPredictionStatus>>,
    pub reason: Option<Sp<String>>,
    pub text: Option<Sp<String>>,
    pub rule: Option<Sp<String>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum AmendedPredictionStatus {
    NotApplicable,
}

#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InvalidationDecl {
    pub date: Sp<String>,
    pub reason: Sp<String>,
    /// Selectors of the invalidated runs.
    pub runs: Vec<Sp<String>>,
}

#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ArtifactDecl {
    pub path: Sp<String>,
    pub status: Sp<DeclaredStatus>,
    pub prereg: Option<Sp<String>>,
    /// The seal this data was scored blind to.
    pub blind_to: Option<Sp<String>>,
}

#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SealDecl {
    /// The secret file; it must not be tracked by git.
    pub path: Sp<String>,
    pub purpose: Option<String>,
}

/// A run as declared. Serialized (positions dropped, `resources` left out: where a command runs
/// does not change what it computes), it is the form a freeze commits to.
#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RunDecl {
    /// Shell command (a minijinja template), run with `sh -c` in the project root.
    pub cmd: Sp<String>,
    pub status: Sp<DeclaredStatus>,
    pub prereg: Option<Sp<String>>,
    pub matrix: Option<Sp<Matrix>>,
    /// Paths the command reads (templates).
    #[serde(default)]
    pub deps: Vec<Sp<String>>,
    /// Output name → path (templates).
    #[serde(default)]
    pub outs: Decls<Sp<String>>,
    /// Plain data, visible to templates as `params` and part of the stage key.
    #[serde(default)]
    pub params: Option<Sp<serde_json::Map<String, serde_json::Value>>>,
    /// The seal this run is blind to.
    pub blind_to: Option<Sp<String>>,
    #[serde(skip_serializing)]
    pub resources: Option<Resources>,
}

/// Slurm resources of a run.
#[derive(Debug, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Resources {
    pub cpus: Option<Sp<u32>>,
    pub mem: Option<Sp<String>>,
    pub time: Option<Sp<String>>,
    pub gpus: Option<Sp<u32>>,
    pub partition: Option<Sp<String>>,
    #[serde(default)]
    pub sbatch: Vec<Sp<String>>,
}

/// An audit: `kind`, an optional `matrix`, and the kind's fields (checked per kind).
#[derive(Debug)]
pub struct AuditDecl {
    pub kind: Sp<String>,
    pub matrix: Option<Sp<Matrix>>,
    pub fields: Vec<(Sp<String>, Sp<Node>)>,
}

impl<'de> Deserialize<'de> for AuditDecl {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = AuditDecl;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an audit declaration (a mapping with `kind`)")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<AuditDecl, A::Error> {
                let mut kind = None;
                let mut matrix = None;
                let mut fields = Vec::new();
                while let Some(key) = map.next_key::<Sp<String>>()? {
                    match key.value.as_str() {
                        "kind" => kind = Some(map.next_value::<Sp<String>>()?),
                        "matrix" => matrix = Some(map.next_value::<Sp<Matrix>>()?),
                        _ => fields.push((key, map.next_value::<Sp<Node>>()?)),
                    }
                }
                let kind = kind.ok_or_else(|| de::Error::missing_field("kind"))?;
                Ok(AuditDecl {
                    kind,
                    matrix,
                    fields,
                })
            }
        }
        d.deserialize_map(V)
    }
}

impl AuditDecl {
    /// The declaration as plain data (positions dropped): the form a freeze commits to.
    pub fn to_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        m.insert(
            "kind".to_owned(),
            serde_json::Value::from(self.kind.value.clone()),
        );
        if let Some(matrix) = &self.matrix {
            m.insert(
                "matrix".to_owned(),
                serde_json::to_value(&matrix.value).unwrap_or_default(),
            );
        }
        for (k, v) in &self.fields {
            m.insert(k.value.clone(), v.value.to_json());
        }
        serde_json::Value::Object(m)
    }
}

impl JsonSchema for AuditDecl {
    fn schema_name() -> Cow<'static, str> {
        "AuditDecl".into()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        crate::project::kinds::schema(generator)
    }
}

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TableDecl {
    /// A built-in template's name, or a path to the project's own `.tex.j2`.
    pub template: Sp<String>,
    /// Where the rendered `.tex` goes (a template).
    pub out: Sp<String>,
    pub matrix: Option<Sp<Matrix>>,
    /// Plain data for the template (row labels, audit ids).
    #[serde(default)]
    pub context: Option<Sp<serde_json::Value>>,
    /// The weakest status a cell may have (default `exploratory`).
    pub require: Option<Sp<Status>>,
    /// Weaker statuses accepted anyway, e.g. `[invalidated]` for an exhibit.
    #[serde(default)]
    pub allow: Vec<Sp<Status>>,
}

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ReleaseDecl {
    /// Archive name (default: the project's).
    pub name: Option<Sp<String>>,
    /// Extra globs to pack.
    #[serde(default)]
    pub include: Vec<Sp<String>>,
    #[serde(default)]
    pub exclude: Vec<Sp<String>>,
}
