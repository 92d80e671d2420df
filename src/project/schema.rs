//! `dossier schema`: the JSON Schema (draft 2020-12) of `dossier.yaml` and manifest files,
//! generated from the serde models in [`crate::project::manifest`] so it cannot drift from the loader.
//! `schemas/dossier.schema.json` is this output, checked in; a test fails when it is stale.

use schemars::JsonSchema;
use schemars::generate::SchemaSettings;

use crate::project::manifest::{ManifestFile, RootConfig};

/// Either file of a project: editors point both at the one schema.
#[derive(JsonSchema)]
#[serde(untagged)]
#[allow(dead_code)]
enum DossierFile {
    /// `dossier.yaml`, the project root.
    Root(RootConfig),
    /// A manifest file named by `include:`.
    Manifest(ManifestFile),
}

/// The schema as pretty-printed JSON, ending in a newline.
pub fn schema_json() -> String {
    let generator = SchemaSettings::draft2020_12().into_generator();
    let mut schema = generator.into_root_schema_for::<DossierFile>();
    schema.insert(
        "$id".into(),
        "https://dossier.invalid/schemas/dossier.schema.json".into(),
    );
    schema.insert("title".into(), "dossier project and manifest files".into());
    let mut text = serde_json::to_string_pretty(&schema).unwrap_or_else(|_| String::from("{}"));
    text.push('\n');
    text
}

/// The field names of the entries of manifest section `section` (`runs` → `cmd`, `status`,
/// ...; every kind's fields for `audits`), read off the schema so they cannot drift from the
/// loader. Empty for a section without entries.
pub fn entry_fields(section: &str) -> Vec<String> {
    static SCHEMA: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    let root = SCHEMA.get_or_init(|| {
        let generator = SchemaSettings::draft2020_12().into_generator();
        serde_json::to_value(generator.into_root_schema_for::<ManifestFile>()).unwrap_or_default()
    });
    let resolve = |v: &'_ serde_json::Value| -> serde_json::Value {
        match v.get("$ref").and_then(|r| r.as_str()) {
            Some(r) => r
                .strip_prefix("#/")
                .and_then(|p| root.pointer(&format!("/{p}")))
                .cloned()
                .unwrap_or_default(),
            None => v.clone(),
        }
    };
    fn properties(v: &serde_json::Value, out: &mut std::collections::BTreeSet<String>) {
        if let Some(props) = v.get("properties").and_then(|p| p.as_object()) {
            out.extend(props.keys().cloned());
        }
        for combinator in ["oneOf", "anyOf", "allOf"] {
            for alt in v
                .get(combinator)
                .and_then(|a| a.as_array())
                .into_iter()
                .flatten()
            {
                properties(alt, out);
            }
        }
    }
    let decls = root
        .pointer(&format!("/properties/{section}"))
        .map(&resolve)
        .unwrap_or_default();
    let entry = decls
        .get("additionalProperties")
        .map(&resolve)
        .unwrap_or_default();
    let mut out = std::collections::BTreeSet::new();
    properties(&entry, &mut out);
    out.into_iter().collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn entry_fields_come_from_the_manifest_types() {
        let runs = super::entry_fields("runs");
        for f in [
            "cmd", "status", "params", "outs", "deps", "matrix", "prereg",
        ] {
            assert!(runs.iter().any(|r| r == f), "{f} in {runs:?}");
        }
        let audits = super::entry_fields("audits");
        assert!(audits.iter().any(|a| a == "kind") && audits.iter().any(|a| a == "model"));
        assert!(super::entry_fields("release").is_empty());
    }
}
