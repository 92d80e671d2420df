//! Audit stages: reading the measured artifacts (`inputs`), computing an audit's statistics
//! through `stats` and writing its result (`job`), and the outcomes of frozen prediction rules
//! over those results (`predictions`).

pub mod inputs;
pub mod job;
pub mod predictions;
