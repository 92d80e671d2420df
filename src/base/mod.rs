//! The shared leaves every job uses: positions in source files and the diagnostics that point
//! at them, atomic writes, the clock, canonical JSON, the portable RNG, the exit codes, and
//! the `Tree` a job reads its files from. Nothing here imports another folder of the crate.

pub mod atomic;
pub mod canonical;
pub mod clock;
pub mod diagnostic;
pub mod exit_code;
pub mod rng;
pub mod source;
pub mod tree;
