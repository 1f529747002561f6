//! Unix-time clock that cannot jump: the Unix time read once at start plus a monotonic elapsed time.
//! Every stamp on the wire is Unix seconds (docs/INTERFACES.md), so input ages are `now − stamp`.
use std::time::{Instant, SystemTime, UNIX_EPOCH};

#[derive(Clone, Copy, Debug)]
pub struct UnixClock {
    anchor: f64,
    start: Instant,
}

impl UnixClock {
    pub fn new() -> Self {
        let anchor = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0);
        UnixClock { anchor, start: Instant::now() }
    }

    /// Unix seconds.
    pub fn now(&self) -> f64 {
        self.anchor + self.start.elapsed().as_secs_f64()
    }

    /// Milliseconds since start (MAVLink `time_boot_ms` of our messages).
    pub fn boot_ms(&self) -> u32 {
        self.start.elapsed().as_millis() as u32
    }

    /// Unix nanoseconds of a Unix-seconds time (MCAP log times).
    pub fn ns(t: f64) -> u64 {
        (t.max(0.0) * 1e9) as u64
    }
}

impl Default for UnixClock {
    fn default() -> Self {
        Self::new()
    }
}
