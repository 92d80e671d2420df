//! The ledger and its rules: the hash-chained `dossier.ledger` (`chain`), the commands that
//! append to it (`decide`: freeze, record, seal, unseal), what a freeze commits (`frozen`),
//! effective statuses and rules R1–R7 (`rules`), the checkpoints that bind execution records
//! into the chain (`checkpoint`), and git (`git`).

pub mod attest;
pub mod chain;
pub mod checkpoint;
pub mod decide;
pub mod frozen;
pub mod git;
pub mod rules;
pub mod sshsig;
pub mod tsa;
