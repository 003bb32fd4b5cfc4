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

/// Sleep until `CLOCK_MONOTONIC` reads `deadline_ns` (at once if it already has). A signal
/// may cut the sleep short; callers re-check the time or the stop flag.
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: plain syscall on values we own.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// The first point of the grid `n * period + offset` that is at least `after_ns`.
pub fn next_on_grid(after_ns: u64, period_ns: u64, offset_ns: u64) -> u64 {
    let offset_ns = offset_ns % period_ns;
    let base = after_ns.saturating_sub(offset_ns);
    let n = base.div_ceil(period_ns);
    n * period_ns + offset_ns
}

/// One wake-up of a [`Ticker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The deadline slept to, `CLOCK_MONOTONIC` ns.
    pub deadline_ns: u64,
    /// When the sleep ended, `CLOCK_MONOTONIC` ns.
    pub woke_ns: u64,
}

impl Tick {
    /// How late the wake-up was, ns.
    pub fn late_ns(&self) -> u64 {
        self.woke_ns.saturating_sub(self.deadline_ns)
    }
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

    /// A ticker on the machine-wide grid `n * period + offset` of `CLOCK_MONOTONIC`, first
    /// deadline at least one period from now. Processes that tick on the same grid know each
    /// other's phase without exchanging it: the plant ticks at offset 0, and a time-triggered
    /// controller polls at a fixed offset after it.
    pub fn on_grid(period: Duration, offset: Duration) -> Self {
        let period_ns = (period.as_nanos() as u64).max(1);
        Self {
            period_ns,
            next_ns: next_on_grid(now_ns() + period_ns, period_ns, offset.as_nanos() as u64),
        }
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Sleep until the next deadline; returns how late the wake-up was, in ns. If a whole
    /// period or more was missed, the schedule skips ahead rather than bursting to catch up.
    pub fn wait(&mut self) -> u64 {
        self.tick().late_ns()
    }

    /// Like [`Ticker::wait`], returning the deadline and the wake-up time.
    pub fn tick(&mut self) -> Tick {
        let deadline = self.next_ns;
        // EINTR only shortens the sleep, which the lateness computation below tolerates.
        sleep_until(deadline);
        let now = now_ns();
        self.next_ns += self.period_ns;
        if now >= self.next_ns {
            let skipped = (now - self.next_ns) / self.period_ns + 1;
            self.next_ns += skipped * self.period_ns;
        }
        Tick {
            deadline_ns: deadline,
            woke_ns: now,
        }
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
    fn grid_points_are_aligned_and_not_before() {
        assert_eq!(next_on_grid(0, 1000, 0), 0);
        assert_eq!(next_on_grid(1, 1000, 0), 1000);
        assert_eq!(next_on_grid(1000, 1000, 0), 1000);
        assert_eq!(next_on_grid(1001, 1000, 250), 1250);
        assert_eq!(next_on_grid(1251, 1000, 250), 2250);
        assert_eq!(next_on_grid(100, 1000, 250), 250);
        // An offset of a whole period or more wraps.
        assert_eq!(next_on_grid(1001, 1000, 1250), 1250);
    }

    #[test]
    fn a_grid_ticker_wakes_on_its_grid() {
        let mut t = Ticker::on_grid(Duration::from_millis(1), Duration::from_micros(300));
        let tick = t.tick();
        assert_eq!(tick.deadline_ns % 1_000_000, 300_000);
        assert!(tick.woke_ns >= tick.deadline_ns);
        let next = t.tick();
        assert!(next.deadline_ns > tick.deadline_ns);
        assert_eq!(next.deadline_ns % 1_000_000, 300_000);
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
