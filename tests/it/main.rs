//! The integration tests: one binary, a module per feature, all running the real `dossier`
//! binary in temporary projects through [`harness`].

// The tests spawn the binary and the tools they compare with, and read the clock, as they
// need: the invariants of `clippy.toml` are the crate's, not its tests'.
#![allow(clippy::disallowed_methods)]

mod harness;

mod agreement;
mod archive;
mod attest;
mod audits;
mod campaign;
mod check_tex;
mod checklist;
mod cli;
mod crossing;
mod decisions;
mod docs;
mod figures;
mod freeze;
mod freeze_seed;
mod fresh;
mod fuzz_loader;
mod ledger;
mod paper_tables;
mod plan_cache;
mod precision;
mod readme;
mod reexecute;
mod report;
mod run;
mod schema;
mod slurm;
mod splits;
mod sshsig;
mod stats;
mod table_stages;
mod tables;
mod templating;
mod tidy;
mod tsa;
mod tsa_server;
mod validate;
