//! Exit codes: documented constants, the same for every command.

/// Everything is fine.
pub const OK: i32 = 0;
/// A check found problems: invalid manifest, rule violation, verification finding.
pub const PROBLEMS: i32 = 1;
/// The command line is wrong (clap uses this code for its own errors too).
pub const USAGE: i32 = 2;
/// A stage's command failed.
pub const STAGE_FAILED: i32 = 3;
/// Interrupted (Ctrl-C or SIGTERM) while stages were in flight; what was in flight is recorded
/// as killed. 128 + SIGINT, as shells report an interrupted command.
pub const INTERRUPTED: i32 = 130;
