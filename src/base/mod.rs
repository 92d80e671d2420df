//! The shared leaves every job uses: positions in source files and the diagnostics that point
//! at them, atomic writes, the clock, canonical JSON, the portable RNG, the exit codes, the
//! `Tree` a job reads its files from, and the one place a process is spawned. Nothing here
//! imports another folder of the crate.

pub mod atomic;
pub mod canonical;
pub mod clock;
pub mod diagnostic;
pub mod exit_code;
pub mod process;
pub mod rng;
pub mod source;
pub mod tree;
