//! The integration tests: one binary, a module per feature, all running the real `dossier`
//! binary in temporary projects through [`harness`].

mod harness;

mod archive;
mod audits;
mod campaign;
mod cli;
mod docs;
mod freeze;
mod fresh;
mod fuzz_loader;
mod ledger;
mod paper_tables;
mod plan_cache;
mod readme;
mod run;
mod schema;
mod slurm;
mod splits;
mod stats;
mod table_stages;
mod tables;
mod templating;
mod tidy;
mod validate;
