//! The integration tests: one binary, a module per feature, all running the real `dossier`
//! binary in temporary projects through [`harness`].

mod harness;

mod archive;
mod cli;
mod fresh;
mod fuzz_loader;
mod ledger;
mod plan_cache;
mod run;
mod schema;
mod splits;
mod templating;
mod validate;
