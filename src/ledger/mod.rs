//! The ledger and its rules: the hash-chained `dossier.ledger` (`chain`), the commands that
//! append to it (`decide`: freeze, record, seal, unseal), what a freeze commits (`frozen`),
//! effective statuses and rules R1–R7 (`rules`), and git (`git`).

pub mod chain;
pub mod decide;
pub mod frozen;
pub mod git;
pub mod rules;
