//! `dossier schema`: the JSON Schema (draft 2020-12) of `dossier.yaml` and manifest files,
//! generated from the serde models in [`crate::manifest`] so it cannot drift from the loader.
//! `schemas/dossier.schema.json` is this output, checked in; a test fails when it is stale.

use schemars::JsonSchema;
use schemars::generate::SchemaSettings;

use crate::manifest::{ManifestFile, RootConfig};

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
