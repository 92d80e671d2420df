//! dossier: a declarative experiment-manifest and provenance system.
//!
//! The pipeline is visible in the module names: [`loader`] → [`validator`] → [`planner`], with
//! the manifest format in [`manifest`], diagnostics in [`diagnostic`] and the command line in
//! [`cli`]. See ARCHITECTURE.md for the map and the invariants.

pub mod archive;
pub mod atomic;
pub mod audit_kind;
pub mod auditor;
pub mod cache;
pub mod campaign;
pub mod canonical;
pub mod cli;
pub mod cli_stats;
pub mod cli_templates;
pub mod clock;
pub mod decide;
pub mod diagnostic;
pub mod executor;
pub mod exit_code;
pub mod fresh;
pub mod frozen;
pub mod git;
pub mod graph_format;
pub mod hashing;
pub mod ids;
pub mod init;
pub mod latex;
pub mod launcher;
pub mod ledger;
pub mod loader;
pub mod lockfile;
pub mod manifest;
pub mod matrix;
pub mod plan_cache;
pub mod planner;
pub mod predictions;
pub mod reads;
pub mod record;
pub mod rng;
pub mod rules;
pub mod schema;
pub mod selector;
pub mod slurm;
pub mod source;
pub mod splits;
pub mod stat_cache;
pub mod stats;
pub mod tabler;
pub mod template;
pub mod tree;
pub mod validator;
pub mod yaml;
