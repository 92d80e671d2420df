//! Fuzz target: `dossier::project::yaml::parse` never panics, whatever the bytes, whether read as a
//! manifest file (`ManifestFile`) or as the root config (`RootConfig`).
#![no_main]

use dossier::project::manifest::{ManifestFile, RootConfig};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    // Errors are fine; only a panic (or a hang, or running out of memory) is a finding.
    let _ = dossier::project::yaml::parse::<ManifestFile>(&text);
    let _ = dossier::project::yaml::parse::<RootConfig>(&text);
});
