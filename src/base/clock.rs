//! The clock, behind a trait so that rules about time can be tested with a fake. Nothing reads
//! the wall clock but through it (`clippy.toml` disallows `SystemTime::now` outside
//! [`SystemClock`]): the recorder (execution records) and the ledger, which take a `Clock`, and
//! the racy-margin checks of the stat cache and the freshness snapshot, which compare file
//! times with the machine's clock ([`SystemClock`]). Elapsed time is measured with `Instant`.

use std::time::SystemTime;

pub trait Clock: Send + Sync {
    fn now(&self) -> SystemTime;
}

/// The machine's clock.
#[derive(Debug, Default, Clone, Copy)]
pub struct SystemClock;

impl Clock for SystemClock {
    #[allow(
        clippy::disallowed_methods,
        reason = "the one reader of the wall clock"
    )]
    fn now(&self) -> SystemTime {
        SystemTime::now()
    }
}

/// A clock that says what it is told (tests of the rules about time).
#[derive(Debug)]
pub struct FakeClock(std::sync::Mutex<SystemTime>);

impl FakeClock {
    /// A clock at `secs` seconds after the epoch.
    pub fn at(secs: u64) -> FakeClock {
        FakeClock(std::sync::Mutex::new(
            SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(secs),
        ))
    }

    pub fn set(&self, secs: u64) {
        if let Ok(mut t) = self.0.lock() {
            *t = SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(secs);
        }
    }
}

impl Clock for FakeClock {
    fn now(&self) -> SystemTime {
        self.0.lock().map_or(SystemTime::UNIX_EPOCH, |t| *t)
    }
}

/// `t` as RFC 3339 UTC with microseconds (`2026-12-13T14:08:43.123456Z`).
pub fn rfc3339(t: SystemTime) -> String {
    humantime::format_rfc3339_micros(t).to_string()
}
