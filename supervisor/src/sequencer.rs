//! The action sequencer: the phase state machine of a task. The controller's action reports
//! go in one by one; out comes the action to send next, or the verdict on the sequence. It
//! knows nothing of processes or topics, so that its rules are tested on their own.
//!
//! The rules: the first action is sent at the start; an action done sends the one after it;
//! the last one done completes the sequence; any action failed fails it. Reports on actions
//! not in the sequence, and every report after the verdict, change nothing.

use shared_types::schema::ResolvedTask;
use shared_types::{ActionOutcome, ActionStatus, EndReason, UnknownCode};

use crate::summary::PhaseRecord;

/// How the sequence ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Every action was done.
    Completed,
    /// An action failed; the text says which and why, as the summary gives it.
    Failed(String),
}

/// What follows a step of the sequence.
#[derive(Debug, Clone, PartialEq)]
pub enum Then {
    /// Send the action at this index of the sequence.
    Send(usize),
    /// Nothing to send yet.
    Wait,
    /// The sequence is over.
    Verdict(Verdict),
}

/// What one report changed.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// Nothing: the report is on no action of the sequence, or comes after the verdict.
    Ignored,
    /// The action at `index` started at plant time `at`, s.
    Started {
        /// Index in the sequence.
        index: usize,
        /// Plant time, s.
        at: f64,
    },
    /// The action at `index` ended as `record` says; `then` is what follows.
    Ended {
        /// Index in the sequence.
        index: usize,
        /// The phase as it happened.
        record: PhaseRecord,
        /// What follows.
        then: Then,
    },
}

/// The state of one task's action sequence.
#[derive(Debug, Clone)]
pub struct Sequencer {
    names: Vec<String>,
    dt: f64,
    sent: usize,
    started_at: Option<f64>,
    phases: Vec<PhaseRecord>,
    verdict: Option<Verdict>,
}

impl Sequencer {
    /// A sequence of actions with these names, on a plant whose state `seq` counts cycles of
    /// `dt` seconds.
    pub fn new(names: Vec<String>, dt: f64) -> Self {
        Self {
            names,
            dt,
            sent: 0,
            started_at: None,
            phases: Vec::new(),
            verdict: None,
        }
    }

    /// The sequence of a task.
    pub fn for_task(task: &ResolvedTask) -> Self {
        let names = task.task.actions.iter().map(|a| a.name().to_string());
        Self::new(names.collect(), task.scene().physics.dt)
    }

    /// Number of actions.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the sequence has no action.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The name of the action at `index`.
    pub fn name(&self, index: usize) -> &str {
        self.names.get(index).map_or("", String::as_str)
    }

    /// The start: send the first action (an empty sequence is complete at once).
    pub fn start(&mut self) -> Then {
        if self.verdict.is_some() || self.sent > 0 {
            return Then::Wait;
        }
        if self.names.is_empty() {
            return self.conclude(Verdict::Completed);
        }
        self.sent = 1;
        Then::Send(0)
    }

    /// Take in one action report. A report whose outcome code is unknown is an error and
    /// changes nothing.
    pub fn on_report(&mut self, report: &ActionStatus) -> Result<Step, UnknownCode> {
        if self.verdict.is_some() {
            return Ok(Step::Ignored);
        }
        let Some(index) = (report.action_seq as usize)
            .checked_sub(1)
            .filter(|i| *i < self.names.len())
        else {
            return Ok(Step::Ignored);
        };
        let at = report.state_seq as f64 * self.dt;
        match ActionOutcome::try_from(report.outcome)? {
            ActionOutcome::Started => {
                self.started_at = Some(at);
                Ok(Step::Started { index, at })
            }
            ended => {
                let done = ended == ActionOutcome::Done;
                let record = self.record(index, at, done, report);
                self.phases.push(record.clone());
                let then = self.after(index, done, report);
                Ok(Step::Ended {
                    index,
                    record,
                    then,
                })
            }
        }
    }

    /// The phases ended so far, in order.
    pub fn phases(&self) -> &[PhaseRecord] {
        &self.phases
    }

    /// The phases ended, in order.
    pub fn into_phases(self) -> Vec<PhaseRecord> {
        self.phases
    }

    /// The verdict, once there is one.
    pub fn verdict(&self) -> Option<&Verdict> {
        self.verdict.as_ref()
    }

    fn record(&self, index: usize, at: f64, done: bool, report: &ActionStatus) -> PhaseRecord {
        PhaseRecord {
            action: self.name(index).to_string(),
            start_s: self.started_at.unwrap_or(at),
            end_s: at,
            outcome: if done { "done" } else { "failed" }.to_string(),
            reason: reason_of(report).describe().to_string(),
            max_force: report.max_force,
            max_torque_z: report.max_torque_z,
            align_switches: report.align_switches,
        }
    }

    /// What follows the end of the action at `index`.
    fn after(&mut self, index: usize, done: bool, report: &ActionStatus) -> Then {
        if !done {
            let detail = match report.detail() {
                "" => String::new(),
                d => format!(" (`{d}`)"),
            };
            let why = format!(
                "action {} ({}) failed: {}{detail}",
                index + 1,
                self.name(index),
                reason_of(report).describe()
            );
            return self.conclude(Verdict::Failed(why));
        }
        if index + 1 == self.names.len() {
            return self.conclude(Verdict::Completed);
        }
        // Only the end of the newest action sent moves the sequence on: a repeated report
        // must not send an action twice.
        if self.sent == index + 1 {
            self.sent += 1;
            return Then::Send(index + 1);
        }
        Then::Wait
    }

    fn conclude(&mut self, verdict: Verdict) -> Then {
        self.verdict = Some(verdict.clone());
        Then::Verdict(verdict)
    }
}

fn reason_of(report: &ActionStatus) -> EndReason {
    EndReason::try_from(report.reason).unwrap_or(EndReason::None)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.001;

    fn sequencer() -> Sequencer {
        let names = ["reach", "push", "retract"].map(String::from);
        Sequencer::new(names.to_vec(), DT)
    }

    fn report(seq: u64, state_seq: u64, outcome: ActionOutcome, reason: EndReason) -> ActionStatus {
        ActionStatus {
            action_seq: seq,
            state_seq,
            outcome: outcome as u32,
            reason: reason as u32,
            max_force: seq as f64,
            max_torque_z: seq as f64 / 10.0,
            ..Default::default()
        }
    }

    fn started(seq: u64, state_seq: u64) -> ActionStatus {
        report(seq, state_seq, ActionOutcome::Started, EndReason::None)
    }

    fn done(seq: u64, state_seq: u64) -> ActionStatus {
        report(
            seq,
            state_seq,
            ActionOutcome::Done,
            EndReason::DistanceReached,
        )
    }

    fn then_of(step: Step) -> Then {
        match step {
            Step::Ended { then, .. } => then,
            other => panic!("expected an end, got {other:?}"),
        }
    }

    #[test]
    fn each_action_done_sends_the_next_and_the_last_completes() {
        let mut s = sequencer();
        assert_eq!(s.start(), Then::Send(0));
        assert_eq!(
            s.on_report(&started(1, 10)).unwrap(),
            Step::Started {
                index: 0,
                at: 10.0 * DT
            }
        );
        assert_eq!(then_of(s.on_report(&done(1, 500)).unwrap()), Then::Send(1));
        s.on_report(&started(2, 501)).unwrap();
        assert_eq!(then_of(s.on_report(&done(2, 900)).unwrap()), Then::Send(2));
        s.on_report(&started(3, 901)).unwrap();
        assert_eq!(
            then_of(s.on_report(&done(3, 1200)).unwrap()),
            Then::Verdict(Verdict::Completed)
        );
        assert_eq!(s.verdict(), Some(&Verdict::Completed));
        let phases = s.phases();
        assert_eq!(phases.len(), 3);
        assert_eq!(phases[1].action, "push");
        assert_eq!(
            (phases[1].start_s, phases[1].end_s),
            (501.0 * DT, 900.0 * DT)
        );
        assert_eq!(phases[1].outcome, "done");
        assert_eq!(phases[1].reason, "push distance reached");
        assert_eq!((phases[1].max_force, phases[1].max_torque_z), (2.0, 0.2));
    }

    #[test]
    fn a_failed_action_fails_the_sequence_with_its_reason_and_detail() {
        let mut s = sequencer();
        s.start();
        s.on_report(&done(1, 100)).unwrap();
        let mut failed = report(2, 300, ActionOutcome::Failed, EndReason::BadInput);
        failed.set_detail("wrench.force[2]");
        let step = s.on_report(&failed).unwrap();
        let Step::Ended {
            index,
            record,
            then,
        } = step
        else {
            panic!("expected an end, got {step:?}");
        };
        assert_eq!((index, record.outcome.as_str()), (1, "failed"));
        assert_eq!(
            then,
            Then::Verdict(Verdict::Failed(
                "action 2 (push) failed: invalid or stale state input (`wrench.force[2]`)".into()
            ))
        );
        // Nothing moves after the verdict.
        assert_eq!(s.on_report(&done(3, 400)).unwrap(), Step::Ignored);
        assert_eq!(s.start(), Then::Wait);
        assert_eq!(s.phases().len(), 2);
    }

    #[test]
    fn a_failure_without_detail_says_only_the_reason() {
        let mut s = sequencer();
        s.start();
        let failed = report(1, 50, ActionOutcome::Failed, EndReason::Timeout);
        assert_eq!(
            then_of(s.on_report(&failed).unwrap()),
            Then::Verdict(Verdict::Failed("action 1 (reach) failed: timeout".into()))
        );
    }

    #[test]
    fn reports_on_actions_outside_the_sequence_change_nothing() {
        let mut s = sequencer();
        s.start();
        for seq in [0, 4, u64::MAX] {
            assert_eq!(s.on_report(&done(seq, 10)).unwrap(), Step::Ignored);
            let failed = report(seq, 10, ActionOutcome::Failed, EndReason::Timeout);
            assert_eq!(s.on_report(&failed).unwrap(), Step::Ignored);
        }
        assert!(s.phases().is_empty() && s.verdict().is_none());
    }

    #[test]
    fn a_repeated_end_sends_nothing_twice() {
        let mut s = sequencer();
        s.start();
        assert_eq!(then_of(s.on_report(&done(1, 100)).unwrap()), Then::Send(1));
        assert_eq!(then_of(s.on_report(&done(1, 101)).unwrap()), Then::Wait);
        assert_eq!(then_of(s.on_report(&done(2, 200)).unwrap()), Then::Send(2));
    }

    #[test]
    fn an_unknown_outcome_is_an_error_that_changes_nothing() {
        let mut s = sequencer();
        s.start();
        let mut odd = done(1, 100);
        odd.outcome = 77;
        assert!(s.on_report(&odd).is_err());
        assert!(s.phases().is_empty());
        assert_eq!(then_of(s.on_report(&done(1, 100)).unwrap()), Then::Send(1));
    }

    #[test]
    fn an_end_without_a_start_starts_where_it_ends_and_unknown_reasons_read_not_ended() {
        let mut s = sequencer();
        s.start();
        let mut odd_reason = done(1, 250);
        odd_reason.reason = 999;
        s.on_report(&odd_reason).unwrap();
        let phase = &s.phases()[0];
        assert_eq!((phase.start_s, phase.end_s), (250.0 * DT, 250.0 * DT));
        assert_eq!(phase.reason, "not ended");
    }

    #[test]
    fn an_empty_sequence_is_complete_at_the_start() {
        let mut s = Sequencer::new(Vec::new(), DT);
        assert_eq!(s.start(), Then::Verdict(Verdict::Completed));
        assert_eq!(s.on_report(&done(1, 1)).unwrap(), Step::Ignored);
    }

    #[test]
    fn a_task_gives_its_action_names_and_cycle() {
        let task = shared_types::schema::default_task();
        let s = Sequencer::for_task(&task);
        assert_eq!(s.len(), task.task.actions.len());
        assert_eq!(s.name(0), task.task.actions[0].name());
        assert_eq!(s.name(s.len()), "");
    }
}
