//! What a release is called: the name both the packer gives a bag and the verifier checks it
//! by.

use crate::project::loader::Project;

/// The archive's base name `NAME-VERSION`: the bag's top directory and `External-Identifier`
/// (`NAME` from `release.name`, else the project's name).
pub fn base_name(project: &Project) -> String {
    let name = project
        .manifests
        .iter()
        .find_map(|(_, m)| m.release.as_ref().and_then(|r| r.value.name.clone()))
        .map(|n| n.value)
        .unwrap_or_else(|| project.config.project.value.clone());
    format!("{name}-{}", project.config.version.value)
}
