//! Fuzz target: `dossier::archive::verify::verify` never panics, whatever the bytes (a tar, a
//! gzipped tar, or neither), and stays within small caps so each input is cheap.
#![no_main]

use dossier::archive::tar_read::Limits;
use dossier::archive::verify::{Options, verify};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let opts = Options {
        limits: Limits {
            max_entry: 1 << 20,
            max_total: 4 << 20,
            max_entries: 10_000,
            max_ratio: 200,
        },
        recompute: true,
        ..Options::default()
    };
    // Findings are fine; only a panic (or a hang, or running out of memory) is a finding.
    let _ = verify(data, &opts);
});
