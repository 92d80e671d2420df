//! The clock, behind a trait so that rules about time can be tested with a fake. Only the
//! recorder (execution records) and, later, the ledger read it.

use std::time::SystemTime;

pub trait Clock: Send + Sync {
    fn now(&self) -> SystemTime;
}

/// The machine's clock.
#[derive(Debug, Default, Clone, Copy)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now(&self) -> SystemTime {
        SystemTime::now()
    }
}

/// `t` as RFC 3339 UTC with microseconds (`2026-12-13T14:08:43.123456Z`).
pub fn rfc3339(t: SystemTime) -> String {
    humantime::format_rfc3339_micros(t).to_string()
}
