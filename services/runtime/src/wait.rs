//! How a real-time loop waits for the message it needs: the wait strategies.
//!
//! A receiver that sleeps is woken by its sender through the kernel; on a VM that costs tens
//! of µs when the receiver sleeps on another core. A receiver that busy-polls sees a message
//! within a µs or two, but owns its core while it does, and on a shared core it starves the
//! very sender it waits for. Which one is fastest depends on the core layout, so it is chosen
//! per process (`--wait`) and defended with the numbers of `supervisor bench`:
//!
//! | strategy | waits by | costs |
//! |---|---|---|
//! | `event` | sleeping on the topic's event until the message or the deadline | one wake-up per message |
//! | `spin` | busy-polling until the message or the deadline | the core, for the whole wait |
//! | `spin-event` | busy-polling within a short window where the message is expected, sleeping on the event before and after it | the core for the window; a wake-up only when the message falls outside it |
//! | `poll` | waking at a fixed time of the cycle and taking what is there (time-triggered) | no wake-up by the sender at all; the latency is the schedule's |
//!
//! Lockstep runs always wait on events: there the two processes take turns on one core.

use std::fmt;
use std::time::Duration;

use anyhow::Result;

use crate::clock::{now_ns, sleep_until};
use crate::signals;

/// How a receiver waits. See the module documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Sleep on the event.
    Event,
    /// Busy-poll.
    Spin,
    /// Busy-poll within the window where the message is expected, sleep on the event outside.
    SpinEvent,
    /// Time-triggered: read at a fixed time of the cycle.
    Poll,
}

impl WaitStrategy {
    /// Every strategy, in the order the bench compares them.
    pub const ALL: [WaitStrategy; 4] = [
        WaitStrategy::Event,
        WaitStrategy::Spin,
        WaitStrategy::SpinEvent,
        WaitStrategy::Poll,
    ];

    /// The name used on command lines.
    pub fn name(self) -> &'static str {
        match self {
            WaitStrategy::Event => "event",
            WaitStrategy::Spin => "spin",
            WaitStrategy::SpinEvent => "spin-event",
            WaitStrategy::Poll => "poll",
        }
    }
}

impl fmt::Display for WaitStrategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for WaitStrategy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        WaitStrategy::ALL
            .into_iter()
            .find(|w| w.name() == s)
            .ok_or_else(|| {
                format!("unknown wait strategy `{s}` (expected event, spin, spin-event or poll)")
            })
    }
}

/// A process's waiting, as its command line sets it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WaitSettings {
    /// The strategy.
    pub strategy: WaitStrategy,
    /// `spin-event`: how long the busy-poll window lasts.
    pub spin: Duration,
    /// `poll`: when, after the plant's tick, the controller reads the state.
    pub poll_offset: Duration,
}

impl Default for WaitSettings {
    fn default() -> Self {
        Self {
            strategy: WaitStrategy::SpinEvent,
            spin: Duration::from_micros(DEFAULT_SPIN_US),
            poll_offset: Duration::from_micros(DEFAULT_POLL_OFFSET_US),
        }
    }
}

/// Default `spin-event` window, µs: covers the usual arrival jitter of a message (the timer
/// wake-up lateness of sender and receiver, 20–100 µs on a VM, plus one hop) so that the
/// event fallback is rare, while leaving the core idle for 80 % of the 1 ms cycle.
pub const DEFAULT_SPIN_US: u64 = 200;
/// Default `poll` offset of the controller after the plant's tick, µs: later than the
/// plant's wake-up plus publishing in all but its stalls.
pub const DEFAULT_POLL_OFFSET_US: u64 = 250;

/// Something a loop can wait on: a topic inbox, a socket.
pub trait Receive<T> {
    /// The next unread message, if any, without blocking.
    fn try_next(&mut self) -> Result<Option<T>>;
    /// Sleep until something may be readable or `deadline_ns` (`CLOCK_MONOTONIC`) passes.
    /// Returns whether it was woken by the sender.
    fn wait_readable(&mut self, deadline_ns: u64) -> Result<bool>;
    /// Drop pending wake-ups that busy-polling left unconsumed, so that they neither pile up
    /// nor end a later sleep early. Called off the critical path.
    fn drop_wake_ups(&mut self) -> Result<()>;
}

/// When one wait may do what, all `CLOCK_MONOTONIC` ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WaitPlan {
    /// `spin-event`: start of the busy-poll window.
    pub spin_from_ns: u64,
    /// `spin-event`: end of the busy-poll window.
    pub spin_until_ns: u64,
    /// `poll`: when to read.
    pub poll_at_ns: u64,
    /// Give up at this time.
    pub deadline_ns: u64,
}

impl WaitPlan {
    /// A plan for a message expected about `expected_ns`: the `spin-event` window is centred
    /// a quarter before it (arrivals scatter late more than early), `poll` reads at
    /// `poll_at_ns`, and the wait ends at `deadline_ns`.
    pub fn around(expected_ns: u64, spin: Duration, poll_at_ns: u64, deadline_ns: u64) -> Self {
        let spin_ns = spin.as_nanos() as u64;
        let spin_from_ns = expected_ns.saturating_sub(spin_ns / 4);
        Self {
            spin_from_ns,
            spin_until_ns: spin_from_ns + spin_ns,
            poll_at_ns,
            deadline_ns,
        }
    }
}

/// The plan of a receiver that answers a cyclic sender (the controller, a bench responder).
/// The sender ticks on the `CLOCK_MONOTONIC` grid `n * period` ([`crate::clock::Ticker::on_grid`]
/// with offset 0) and publishes right after its tick, so the next message is due just after
/// the next grid point: `spin-event` busy-polls from a quarter of its window before that
/// point (covering this process's own timer wake-up lateness) to three quarters after it
/// (covering the sender's). `poll` reads at the grid point plus `poll_offset`. Other waits are
/// bounded to 20 ms, so that the loop still checks for signals and silence.
pub fn plan_for_next_cycle(wait: &WaitSettings, now_ns: u64, period_ns: u64) -> WaitPlan {
    let bound = now_ns + 20_000_000;
    match wait.strategy {
        WaitStrategy::Poll => {
            let at =
                crate::clock::next_on_grid(now_ns, period_ns, wait.poll_offset.as_nanos() as u64);
            WaitPlan::around(at, Duration::ZERO, at, at)
        }
        _ => {
            let tick = crate::clock::next_on_grid(now_ns, period_ns, 0);
            WaitPlan::around(tick, wait.spin, bound, bound)
        }
    }
}

/// The plan of a cyclic sender waiting for the answer to what it just sent (the plant, a
/// bench initiator): the answer is due within a hop or two, so `spin-event` busy-polls from
/// `now_ns`; `poll` reads at the deadline; every wait ends there.
pub fn plan_for_answer(wait: &WaitSettings, now_ns: u64, deadline_ns: u64) -> WaitPlan {
    WaitPlan {
        spin_from_ns: now_ns,
        spin_until_ns: now_ns + wait.spin.as_nanos() as u64,
        poll_at_ns: deadline_ns,
        deadline_ns,
    }
}

/// Wait by `strategy` until `accept` returns true for a message, the plan's deadline passes,
/// or a stop is requested. Every message read on the way is handed to `accept` (in order), so
/// the caller sees each one. Returns whether an accepted message came.
pub fn await_message<T, R: Receive<T>>(
    rx: &mut R,
    strategy: WaitStrategy,
    plan: &WaitPlan,
    mut accept: impl FnMut(T) -> bool,
) -> Result<bool> {
    let mut drain = |rx: &mut R| -> Result<bool> {
        let mut accepted = false;
        while let Some(message) = rx.try_next()? {
            accepted |= accept(message);
        }
        Ok(accepted)
    };
    if strategy == WaitStrategy::Poll {
        sleep_until(plan.poll_at_ns.min(plan.deadline_ns));
        return drain(rx);
    }
    loop {
        if drain(rx)? {
            return Ok(true);
        }
        let now = now_ns();
        if now >= plan.deadline_ns || signals::stop_requested() {
            return Ok(false);
        }
        match strategy {
            WaitStrategy::Spin => std::hint::spin_loop(),
            WaitStrategy::SpinEvent if now < plan.spin_from_ns => {
                rx.wait_readable(plan.spin_from_ns.min(plan.deadline_ns))?;
            }
            WaitStrategy::SpinEvent if now < plan.spin_until_ns => std::hint::spin_loop(),
            _ => {
                rx.wait_readable(plan.deadline_ns)?;
            }
        }
    }
}

/// Sleep until `fd` is readable or `CLOCK_MONOTONIC` reaches `deadline_ns`. Returns whether
/// it is readable; a signal or the deadline count as not.
pub fn poll_readable(fd: i32, deadline_ns: u64) -> bool {
    let left = deadline_ns.saturating_sub(now_ns());
    let timeout = libc::timespec {
        tv_sec: (left / 1_000_000_000) as libc::time_t,
        tv_nsec: (left % 1_000_000_000) as libc::c_long,
    };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one pollfd we own, a timeout we own, no signal mask change.
    let n = unsafe { libc::ppoll(&mut pfd, 1, &timeout, std::ptr::null()) };
    n > 0 && pfd.revents & libc::POLLIN != 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    /// A scripted receiver: messages become readable at given times.
    struct Script {
        pending: VecDeque<(u64, u32)>,
        waits: u32,
    }

    impl Script {
        fn new(arrivals: &[(u64, u32)]) -> Self {
            Self {
                pending: arrivals.iter().copied().collect(),
                waits: 0,
            }
        }
    }

    impl Receive<u32> for Script {
        fn try_next(&mut self) -> Result<Option<u32>> {
            match self.pending.front() {
                Some((at, m)) if *at <= now_ns() => {
                    let m = *m;
                    self.pending.pop_front();
                    Ok(Some(m))
                }
                _ => Ok(None),
            }
        }
        fn wait_readable(&mut self, deadline_ns: u64) -> Result<bool> {
            self.waits += 1;
            let until = self
                .pending
                .front()
                .map_or(deadline_ns, |(at, _)| (*at).min(deadline_ns));
            sleep_until(until);
            Ok(until < deadline_ns)
        }
        fn drop_wake_ups(&mut self) -> Result<()> {
            Ok(())
        }
    }

    #[test]
    fn strategies_parse_and_reject() {
        for w in WaitStrategy::ALL {
            assert_eq!(w.name().parse(), Ok(w));
        }
        let err = "busy".parse::<WaitStrategy>().unwrap_err();
        assert!(err.contains("unknown wait strategy `busy`"), "{err}");
    }

    #[test]
    fn every_strategy_but_poll_returns_the_accepted_message() {
        for strategy in [
            WaitStrategy::Event,
            WaitStrategy::Spin,
            WaitStrategy::SpinEvent,
        ] {
            let t0 = now_ns();
            let mut rx = Script::new(&[(t0 + 1_000_000, 1), (t0 + 2_000_000, 2)]);
            let mut seen = Vec::new();
            let plan = WaitPlan::around(
                t0 + 2_000_000,
                Duration::from_micros(200),
                t0,
                t0 + 1_000_000_000,
            );
            let got = await_message(&mut rx, strategy, &plan, |m| {
                seen.push(m);
                m == 2
            })
            .unwrap();
            assert!(got, "{strategy}");
            assert_eq!(seen, vec![1, 2], "{strategy}");
            assert!(now_ns() >= t0 + 2_000_000, "{strategy}");
            match strategy {
                WaitStrategy::Spin => assert_eq!(rx.waits, 0),
                _ => assert!(rx.waits > 0, "{strategy}"),
            }
        }
    }

    #[test]
    fn a_missing_message_ends_the_wait_at_the_deadline() {
        for strategy in WaitStrategy::ALL {
            let t0 = now_ns();
            let mut rx = Script::new(&[]);
            let deadline = t0 + 3_000_000;
            let plan = WaitPlan::around(t0, Duration::from_micros(100), deadline, deadline);
            assert!(!await_message(&mut rx, strategy, &plan, |_| true).unwrap());
            let now = now_ns();
            assert!(now >= deadline, "{strategy}");
            // Generous: a loaded machine may oversleep, never by a whole second.
            assert!(now < deadline + 1_000_000_000, "{strategy}");
        }
    }

    #[test]
    fn poll_reads_once_at_its_time_and_takes_what_is_there() {
        let t0 = now_ns();
        let mut rx = Script::new(&[(t0, 1), (t0 + 500_000_000, 2)]);
        let plan = WaitPlan::around(t0, Duration::ZERO, t0 + 2_000_000, t0 + 1_000_000_000);
        let mut seen = Vec::new();
        let got = await_message(&mut rx, WaitStrategy::Poll, &plan, |m| {
            seen.push(m);
            true
        })
        .unwrap();
        assert!(got);
        assert_eq!(seen, vec![1]);
        assert!(now_ns() >= t0 + 2_000_000);
        assert!(now_ns() < t0 + 500_000_000);
    }

    #[test]
    fn cyclic_plans_follow_the_strategy() {
        let mut wait = WaitSettings {
            strategy: WaitStrategy::Poll,
            spin: Duration::from_micros(100),
            poll_offset: Duration::from_micros(250),
        };
        let poll = plan_for_next_cycle(&wait, 1_300_000, 1_000_000);
        assert_eq!(poll.poll_at_ns, 2_250_000);
        assert_eq!(poll.deadline_ns, 2_250_000);
        wait.strategy = WaitStrategy::SpinEvent;
        let spin = plan_for_next_cycle(&wait, 1_300_000, 1_000_000);
        assert_eq!(spin.spin_from_ns, 1_975_000);
        assert_eq!(spin.spin_until_ns, 2_075_000);
        assert_eq!(spin.deadline_ns, 21_300_000);
        let answer = plan_for_answer(&wait, 1_000, 900_000);
        assert_eq!(
            (answer.spin_from_ns, answer.spin_until_ns),
            (1_000, 101_000)
        );
        assert_eq!((answer.poll_at_ns, answer.deadline_ns), (900_000, 900_000));
    }

    #[test]
    fn the_spin_window_sits_around_the_expected_time() {
        let plan = WaitPlan::around(10_000, Duration::from_nanos(400), 20_000, 30_000);
        assert_eq!(plan.spin_from_ns, 9_900);
        assert_eq!(plan.spin_until_ns, 10_300);
        assert_eq!(plan.poll_at_ns, 20_000);
        assert_eq!(plan.deadline_ns, 30_000);
    }

    #[test]
    fn readable_descriptors_are_seen_and_silence_times_out() {
        let mut fds = [0; 2];
        // SAFETY: a pipe we own and close below.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
        let t0 = now_ns();
        assert!(!poll_readable(fds[0], t0 + 2_000_000));
        assert!(now_ns() >= t0 + 2_000_000);
        // SAFETY: writing one byte from a buffer we own.
        assert_eq!(unsafe { libc::write(fds[1], [1u8].as_ptr().cast(), 1) }, 1);
        assert!(poll_readable(fds[0], now_ns() + 1_000_000_000));
        // SAFETY: closing our own descriptors.
        unsafe {
            libc::close(fds[0]);
            libc::close(fds[1]);
        }
    }
}
