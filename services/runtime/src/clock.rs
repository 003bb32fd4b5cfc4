//! The two ways the stack keeps time, and the absolute-deadline ticker of the realtime mode.

use std::time::Duration;

/// How the plant advances time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// Deterministic: the plant waits for the command answering each state, then steps.
    /// Runs as fast as the processes allow; the same task gives the same trace every time.
    Lockstep,
    /// The plant steps on a wall-clock cycle; a late command means hold still.
    Realtime,
}

impl ClockMode {
    /// The name used on command lines.
    pub fn name(self) -> &'static str {
        match self {
            ClockMode::Lockstep => "lockstep",
            ClockMode::Realtime => "realtime",
        }
    }
}

impl std::str::FromStr for ClockMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "lockstep" => Ok(ClockMode::Lockstep),
            "realtime" => Ok(ClockMode::Realtime),
            other => Err(format!(
                "unknown clock mode `{other}` (expected `lockstep` or `realtime`)"
            )),
        }
    }
}

/// Monotonic time in nanoseconds.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps to absolute deadlines `start + n * period`, so that lateness in one cycle does not
/// shift all later ones.
#[derive(Debug)]
pub struct Ticker {
    period_ns: u64,
    next_ns: u64,
}

impl Ticker {
    /// A ticker whose first deadline is one period from now.
    pub fn new(period: Duration) -> Self {
        let period_ns = period.as_nanos() as u64;
        Self {
            period_ns,
            next_ns: now_ns() + period_ns,
        }
    }

    /// Sleep until the next deadline; returns how late the wake-up was, in ns. If a whole
    /// period or more was missed, the schedule skips ahead rather than bursting to catch up.
    pub fn wait(&mut self) -> u64 {
        let deadline = self.next_ns;
        let ts = libc::timespec {
            tv_sec: (deadline / 1_000_000_000) as libc::time_t,
            tv_nsec: (deadline % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: plain syscall on values we own. EINTR only shortens the sleep, which the
        // lateness computation below tolerates.
        unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        let now = now_ns();
        let late = now.saturating_sub(deadline);
        self.next_ns += self.period_ns;
        if now >= self.next_ns {
            let skipped = (now - self.next_ns) / self.period_ns + 1;
            self.next_ns += skipped * self.period_ns;
        }
        late
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_mode_parses_and_rejects() {
        assert_eq!("lockstep".parse(), Ok(ClockMode::Lockstep));
        assert_eq!("realtime".parse(), Ok(ClockMode::Realtime));
        let err = "fast".parse::<ClockMode>().unwrap_err();
        assert!(err.contains("unknown clock mode `fast`"));
    }

    #[test]
    fn ticker_keeps_an_absolute_schedule() {
        let mut t = Ticker::new(Duration::from_millis(2));
        let start = now_ns();
        for _ in 0..5 {
            t.wait();
        }
        let elapsed = now_ns() - start;
        // Five 2 ms periods; generous upper bound for a loaded machine.
        assert!(elapsed >= 9_000_000, "{elapsed}");
        assert!(elapsed < 500_000_000, "{elapsed}");
    }
}
