//! The JSON Schema: real draft 2020-12, in sync with `dossier schema`, and accepting every
//! example manifest in the repository (checked with the `jsonschema` validator).

use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn schema() -> serde_json::Value {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dossier"))
        .arg("schema")
        .output()
        .unwrap();
    assert!(out.status.success());
    serde_json::from_slice(&out.stdout).unwrap()
}

fn yaml_to_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap();
    serde_saphyr::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn checked_in_schema_is_current() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dossier"))
        .arg("schema")
        .output()
        .unwrap();
    let checked_in = std::fs::read_to_string(repo().join("schemas/dossier.schema.json")).unwrap();
    assert!(
        checked_in == String::from_utf8_lossy(&out.stdout),
        "schemas/dossier.schema.json is stale: run `cargo run -- schema > schemas/dossier.schema.json`"
    );
}

#[test]
fn schema_is_valid_draft_2020_12() {
    let s = schema();
    assert_eq!(s["$schema"], "https://json-schema.org/draft/2020-12/schema");
    assert!(
        jsonschema::meta::is_valid(&s),
        "the schema does not validate against its metaschema"
    );
}

/// Every YAML file of a dossier project in the repository: the example campaign, the `init`
/// scaffold, and any other example project.
fn example_files() -> Vec<PathBuf> {
    let mut files = vec![
        repo().join("dossier.yaml"),
        repo().join("src/cli/scaffold/dossier.yaml"),
    ];
    for dir in ["manifests", "src/cli/scaffold"] {
        for entry in std::fs::read_dir(repo().join(dir)).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "yaml") && !p.ends_with("dossier.yaml") {
                files.push(p);
            }
        }
    }
    if let Ok(examples) = std::fs::read_dir(repo().join("examples")) {
        for ex in examples.flatten() {
            let root = ex.path().join("dossier.yaml");
            if root.is_file() {
                files.push(root);
                if let Ok(ms) = std::fs::read_dir(ex.path().join("manifests")) {
                    files.extend(ms.flatten().map(|m| m.path()));
                }
            }
        }
    }
    files.sort();
    files
}

#[test]
fn every_example_manifest_validates_against_the_schema() {
    let validator = jsonschema::validator_for(&schema()).unwrap();
    let files = example_files();
    assert!(files.len() >= 8, "found only {files:?}");
    for f in files {
        let instance = yaml_to_json(&f);
        let errors: Vec<String> = validator
            .iter_errors(&instance)
            .map(|e| format!("{} at {}", e, e.instance_path))
            .collect();
        assert!(errors.is_empty(), "{}: {errors:#?}", f.display());
    }
}

#[test]
fn schema_rejects_what_the_loader_rejects() {
    let validator = jsonschema::validator_for(&schema()).unwrap();
    let bad = [
        "runs:\n  a:\n    cmd: x\n    status: exploratory\n    dpes: []\n",
        "rums: {}\n",
        "runs:\n  a:\n    cmd: x\n    status: maybe\n",
        "audits:\n  a:\n    kind: mia\n    model: m.json\n",
        "audits:\n  a:\n    kind: auc\n    scores: s.json\n    members: f\n    nonmembers: h\n    nulls: x\n",
        "dossier: 1\nproject: p\nversion: \"1\"\n",
        "splits:\n  Bad:\n    range: [0, 1]\n",
    ];
    for yaml in bad {
        let instance: serde_json::Value = serde_saphyr::from_str(yaml).unwrap();
        assert!(!validator.is_valid(&instance), "schema accepted:\n{yaml}");
    }
}

#[test]
fn schema_accepts_templated_audit_ids_that_the_validator_accepts() {
    // An audit field that names an audit may be a template, with spaces inside `{{ }}` only.
    let validator = jsonschema::validator_for(&schema()).unwrap();
    let closure = |model: &str| {
        format!(
            "audits:\n  c:\n    kind: closure\n    matrix: {{m: [a]}}\n    model: \"{model}\"\n    base: d\n    floor: f\n"
        )
    };
    for good in ["div-{{ m }}", "div-{{m}}", "div@m={{ m }}", "div"] {
        let instance: serde_json::Value = serde_saphyr::from_str(&closure(good)).unwrap();
        assert!(validator.is_valid(&instance), "schema refused `{good}`");
    }
    for bad in ["div {{ m }}", "div m", ""] {
        let instance: serde_json::Value = serde_saphyr::from_str(&closure(bad)).unwrap();
        assert!(!validator.is_valid(&instance), "schema accepted `{bad}`");
    }
}
