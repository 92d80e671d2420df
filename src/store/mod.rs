//! What a project records on disk besides its ledger: content hashes (and the stat cache that
//! spares rehashing), the content-addressed cache, `dossier.lock` and its journal, the
//! `records/` of every execution, the freshness snapshot and the plan cache.

pub mod cache;
pub mod fresh;
pub mod hashing;
pub mod lockfile;
pub mod plan_cache;
pub mod record;
pub mod stat_cache;
