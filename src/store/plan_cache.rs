//! The plan cache: `.dossier/plan.msgpack`, the validated campaign of the last validation, so a
//! `status` or `run` with nothing changed skips parsing and validating every manifest.
//!
//! A cached plan is used only when all of these equal what they were when it was made: the
//! bytes of `dossier.yaml` and of every manifest file the include globs name now (in order),
//! the dossier executable (path, size and mtime), and every other file validation consulted
//! (`Campaign::consulted`: split sources by content, referenced texts and templates by
//! existence). Anything else — a missing, unreadable, older or corrupt cache — means a full
//! validation, which writes a fresh cache. The cache can only save work, never change a result.
//! Format: MessagePack of [`Plan`], version 1.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::source::SourceMap;
use crate::project::campaign::Campaign;

pub const PLAN_CACHE: &str = ".dossier/plan.msgpack";
const VERSION: u32 = 2;

#[derive(Serialize, Deserialize)]
struct Plan {
    version: u32,
    digest: String,
    campaign: Campaign,
}

/// The identity of the loaded sources and of this executable.
pub fn digest(sources: &SourceMap) -> String {
    let mut h = blake3::Hasher::new();
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    if let Ok(exe) = std::env::current_exe()
        && let Ok(meta) = std::fs::metadata(&exe)
    {
        h.update(exe.to_string_lossy().as_bytes());
        h.update(&meta.len().to_le_bytes());
        if let Ok(m) = meta.modified()
            && let Ok(d) = m.duration_since(std::time::UNIX_EPOCH)
        {
            h.update(&d.as_nanos().to_le_bytes());
        }
    }
    for (_, file) in sources.files() {
        h.update(&(file.display.len() as u64).to_le_bytes());
        h.update(file.display.as_bytes());
        h.update(&(file.text.len() as u64).to_le_bytes());
        h.update(file.text.as_bytes());
    }
    h.finalize().to_hex().to_string()
}

/// The cached campaign of `root`, if it still holds for `digest`.
pub fn lookup(root: &Path, digest: &str) -> Option<Campaign> {
    let bytes = std::fs::read(root.join(PLAN_CACHE)).ok()?;
    let plan: Plan = rmp_serde::from_slice(&bytes).ok()?;
    if plan.version != VERSION || plan.digest != digest {
        return None;
    }
    let still = plan
        .campaign
        .consulted
        .iter()
        .all(|(path, state)| state.now(&root.join(path)) == *state);
    still.then_some(plan.campaign)
}

/// Caches `campaign` for `digest` (best effort: a failure only costs the next validation).
pub fn store(root: &Path, digest: &str, campaign: Campaign) -> Campaign {
    let plan = Plan {
        version: VERSION,
        digest: digest.to_owned(),
        campaign,
    };
    if let Ok(bytes) = rmp_serde::to_vec(&plan) {
        let _ = crate::base::atomic::write(&root.join(PLAN_CACHE), &bytes);
    }
    plan.campaign
}
