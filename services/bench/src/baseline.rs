//! The bare loops the stack is measured against. They have the stack's loop shape and
//! nothing else: the same ticker, the same wait strategies, the same messages and (for
//! iceoryx2) the same ports, but no physics, no control law, no supervisor listening.

use std::time::Duration;

use anyhow::Result;
use runtime::clock::{now_ns, Ticker};
use runtime::timing::TimingLog;
use runtime::wait::{
    await_message, plan_for_answer, plan_for_next_cycle, Receive, WaitSettings, WaitStrategy,
};
use runtime::{ipc, signals};
use shared_types::{status, RobotState, TwistCommand};

/// Something a loop sends its messages through.
pub trait Transmit<T> {
    /// Send one message (and wake the receiver, where the transport needs it).
    fn transmit(&mut self, message: T) -> Result<()>;
}

impl<T> Transmit<T> for ipc::Outbox<T>
where
    T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static,
{
    fn transmit(&mut self, message: T) -> Result<()> {
        self.send(message)
    }
}

/// The bare timer loop: `cycles` ticks on the 1 kHz grid, nothing else. Its lateness is the
/// best the plant's loop can do on this machine with these real-time settings.
pub fn timer_loop(cycles: u64, period: Duration) -> TimingLog {
    let mut log = TimingLog::with_capacity(cycles as usize);
    let mut ticker = Ticker::on_grid(period, Duration::ZERO);
    for cycle in 0..cycles {
        let tick = ticker.tick();
        if let Some(record) = log.cycle(cycle) {
            record.tick_ns = tick.deadline_ns;
            record.woke_ns = tick.woke_ns;
        }
        if signals::stop_requested() {
            break;
        }
    }
    log
}

/// The plant's side of a bare loop: on each tick send a state, wait (by `wait`) for its
/// answer until `deadline` after the tick, record. Runs until `cycles` cycles have been
/// answered after the first answer, or `startup` passes without any answer. The last state
/// says `SHUTTING_DOWN`, which stops the responder. Returns the log and the cycles run.
pub fn initiator<Tx, Rx>(
    tx: &mut Tx,
    rx: &mut Rx,
    cycles: u64,
    wait: &WaitSettings,
    period: Duration,
    deadline: Duration,
    startup: Duration,
) -> Result<(TimingLog, u64)>
where
    Tx: Transmit<RobotState>,
    Rx: Receive<TwistCommand>,
{
    let startup_cycles = (startup.as_nanos() / period.as_nanos().max(1)) as u64;
    let mut log = TimingLog::with_capacity((cycles + startup_cycles) as usize + 1);
    let mut ticker = Ticker::on_grid(period, Duration::ZERO);
    let mut first_answered: Option<u64> = None;
    let mut cycle = 0u64;
    while !signals::stop_requested() {
        let done = match first_answered {
            Some(first) => cycle >= first + cycles,
            None => cycle >= startup_cycles,
        };
        if done {
            break;
        }
        let tick = ticker.tick();
        let sent_ns = now_ns();
        tx.transmit(RobotState {
            seq: cycle,
            sent_ns,
            ..Default::default()
        })?;
        if let Some(record) = log.cycle(cycle) {
            record.tick_ns = tick.deadline_ns;
            record.woke_ns = tick.woke_ns;
            record.state_sent_ns = sent_ns;
            record.deadline_ns = tick.deadline_ns + deadline.as_nanos() as u64;
        }
        let plan = plan_for_answer(
            wait,
            now_ns(),
            tick.deadline_ns + deadline.as_nanos() as u64,
        );
        await_message(rx, wait.strategy, &plan, |c: TwistCommand| {
            log.answer(c.answers_state, c.state_received_ns, c.sent_ns, now_ns());
            if first_answered.is_none() {
                first_answered = Some(c.answers_state);
            }
            c.answers_state >= cycle
        })?;
        if wait.strategy == WaitStrategy::Poll {
            // A time-triggered read is the deadline: what it finds is on time.
            if let Some(record) = log.cycle(cycle) {
                record.deadline_ns = record.deadline_ns.max(now_ns());
            }
        }
        if wait.strategy != WaitStrategy::Event {
            rx.drop_wake_ups()?;
        }
        cycle += 1;
    }
    tx.transmit(RobotState {
        seq: cycle,
        status: status::SHUTTING_DOWN,
        ..Default::default()
    })?;
    Ok((log, cycle))
}

/// The controller's side of a bare loop: wait (by `wait`) for each state, answer it at once
/// with the two stamps the controller puts in its commands. Ends on a `SHUTTING_DOWN` state
/// or a signal. Returns how many states it answered.
pub fn responder<Tx, Rx>(
    tx: &mut Tx,
    rx: &mut Rx,
    wait: &WaitSettings,
    period: Duration,
) -> Result<u64>
where
    Tx: Transmit<TwistCommand>,
    Rx: Receive<RobotState>,
{
    let period_ns = period.as_nanos() as u64;
    let mut last: Option<RobotState> = None;
    let mut answered = 0;
    while !signals::stop_requested() {
        let plan = plan_for_next_cycle(wait, now_ns(), period_ns);
        let mut newest: Option<(RobotState, u64)> = None;
        await_message(rx, wait.strategy, &plan, |s: RobotState| {
            if last.is_some_and(|l| s.seq <= l.seq) {
                return false;
            }
            newest = Some((s, now_ns()));
            true
        })?;
        let Some((state, received_ns)) = newest else {
            continue;
        };
        if state.status & status::SHUTTING_DOWN != 0 {
            break;
        }
        tx.transmit(TwistCommand {
            seq: answered + 1,
            answers_state: state.seq,
            state_received_ns: received_ns,
            sent_ns: now_ns(),
            ..Default::default()
        })?;
        answered += 1;
        last = Some(state);
        if wait.strategy != WaitStrategy::Event {
            rx.drop_wake_ups()?;
        }
    }
    Ok(answered)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::collections::VecDeque;
    use std::rc::Rc;

    /// An in-process channel: what one end transmits, the other receives.
    #[derive(Clone, Default)]
    struct Pipe<T>(Rc<RefCell<VecDeque<T>>>);

    impl<T> Transmit<T> for Pipe<T> {
        fn transmit(&mut self, message: T) -> Result<()> {
            self.0.borrow_mut().push_back(message);
            Ok(())
        }
    }

    impl<T> Receive<T> for Pipe<T> {
        fn try_next(&mut self) -> Result<Option<T>> {
            Ok(self.0.borrow_mut().pop_front())
        }
        fn wait_readable(&mut self, deadline_ns: u64) -> Result<bool> {
            runtime::clock::sleep_until(deadline_ns);
            Ok(false)
        }
        fn drop_wake_ups(&mut self) -> Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_timer_loop_records_every_tick() {
        let log = timer_loop(20, Duration::from_millis(1));
        let records = log.records(20);
        assert!(records
            .iter()
            .all(|r| r.woke_ns >= r.tick_ns && r.tick_ns > 0));
        assert!(records.windows(2).all(|w| w[1].tick_ns > w[0].tick_ns));
    }

    #[test]
    fn an_initiator_without_a_responder_gives_up_after_the_startup_time() {
        let mut states = Pipe::<RobotState>::default();
        let mut commands = Pipe::<TwistCommand>::default();
        let wait = WaitSettings {
            strategy: WaitStrategy::Poll,
            ..Default::default()
        };
        let (log, cycles) = initiator(
            &mut states,
            &mut commands,
            1000,
            &wait,
            Duration::from_millis(1),
            Duration::from_micros(500),
            Duration::from_millis(10),
        )
        .unwrap();
        assert_eq!(cycles, 10);
        assert!(log
            .records(cycles)
            .iter()
            .all(|r| r.command_received_ns == 0));
        // Ten states and the last one.
        let sent: Vec<_> = states.0.borrow().iter().map(|s| s.status).collect();
        assert_eq!(sent.len(), 11);
        assert_eq!(sent[10], status::SHUTTING_DOWN);
    }

    /// Hands out one message per drain, as a receiver woken once per message sees them.
    struct Drip<T> {
        queue: VecDeque<T>,
        gave: bool,
    }

    impl<T> Receive<T> for Drip<T> {
        fn try_next(&mut self) -> Result<Option<T>> {
            self.gave = !self.gave;
            Ok(if self.gave {
                self.queue.pop_front()
            } else {
                None
            })
        }
        fn wait_readable(&mut self, _deadline_ns: u64) -> Result<bool> {
            Ok(true)
        }
        fn drop_wake_ups(&mut self) -> Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_responder_answers_each_new_state_once_and_stops_on_the_last() {
        let state = |seq, status| RobotState {
            seq,
            status,
            sent_ns: now_ns(),
            ..Default::default()
        };
        for strategy in WaitStrategy::ALL {
            // State 1 arrives twice; state 3 is the last.
            let mut states = Drip {
                queue: [0, 1, 1, 2]
                    .into_iter()
                    .map(|seq| state(seq, 0))
                    .chain([state(3, status::SHUTTING_DOWN)])
                    .collect(),
                gave: false,
            };
            let mut commands = Pipe::<TwistCommand>::default();
            let wait = WaitSettings {
                strategy,
                ..Default::default()
            };
            let answered =
                responder(&mut commands, &mut states, &wait, Duration::from_millis(1)).unwrap();
            let sent = commands.0.borrow();
            assert_eq!(answered, 3, "{strategy:?}");
            let answers: Vec<_> = sent.iter().map(|c| (c.seq, c.answers_state)).collect();
            assert_eq!(answers, vec![(1, 0), (2, 1), (3, 2)], "{strategy:?}");
            assert!(
                sent.iter()
                    .all(|c| c.sent_ns >= c.state_received_ns && c.state_received_ns > 0),
                "{strategy:?}: {sent:?}"
            );
            assert!(states.queue.is_empty(), "{strategy:?}: states left unread");
        }
    }
}
