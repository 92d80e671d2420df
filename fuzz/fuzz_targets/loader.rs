//! Fuzz target: `dossier::yaml::parse` never panics, whatever the bytes, whether read as a
//! manifest file (`ManifestFile`) or as the root config (`RootConfig`).
#![no_main]

use dossier::manifest::{ManifestFile, RootConfig};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    // Errors are fine; only a panic (or a hang, or running out of memory) is a finding.
    let _ = dossier::yaml::parse::<ManifestFile>(&text);
    let _ = dossier::yaml::parse::<RootConfig>(&text);
});
