//! dossier: a declarative experiment-manifest and provenance system.
//!
//! The crate is one folder per job, in layer order — a module imports only from the folders
//! before it (the tidy test checks it):
//!
//! [`base`] → [`stats`] → [`project`] → [`store`] → [`ledger`] → [`audit`] → [`render`] →
//! [`run`] → [`archive`] → [`report`] → [`cli`].
//!
//! See ARCHITECTURE.md for the map and the invariants.

pub mod archive;
pub mod audit;
pub mod base;
pub mod cli;
pub mod ledger;
pub mod project;
pub mod render;
pub mod report;
pub mod run;
pub mod stats;
pub mod store;
