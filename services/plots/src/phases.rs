//! The action phases of a run, from the controller's reports.

use recorder::Run;
use shared_types::{ActionKind, ActionOutcome};

use crate::series::{seconds, time_of_seq};

/// How a phase ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhaseEnd {
    /// The action reached its sub-goal.
    Done,
    /// The action failed.
    Failed,
    /// No end was reported (the next action took over, or the recording ended).
    Open,
}

/// One action, from its start to its end, in plant time.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    /// The action's `seq`.
    pub action_seq: u64,
    /// Its kind, if the action command was recorded and its code is known.
    pub kind: Option<ActionKind>,
    /// Plant time of the start, s.
    pub start_s: f64,
    /// Plant time of the end, s.
    pub end_s: f64,
    /// How it ended.
    pub end: PhaseEnd,
}

impl Phase {
    /// The action's name (`reach`, ...), or `action N` when its kind is unknown.
    pub fn name(&self) -> String {
        match self.kind {
            Some(kind) => kind.name().to_string(),
            None => format!("action {}", self.action_seq),
        }
    }

    /// The label drawn on the figure.
    pub fn label(&self) -> String {
        match self.end {
            PhaseEnd::Failed => format!("{} (failed)", self.name()),
            _ => self.name(),
        }
    }
}

/// The phases of `run` in the order they started. A phase starts at its `Started` report and
/// ends at its `Done` or `Failed` report; without one, where the next phase starts or the
/// recording ends. Idle actions (holding between tasks) are left out.
pub fn phases_of(run: &Run) -> Vec<Phase> {
    let last_time = run.states.last().map(|s| seconds(s.stamp_ns));
    let mut phases: Vec<Phase> = Vec::new();
    for status in &run.statuses {
        let Some(time) = time_of_seq(run, status.state_seq) else {
            continue;
        };
        match ActionOutcome::try_from(status.outcome) {
            Ok(ActionOutcome::Started) => {
                if let Some(open) = phases.last_mut().filter(|p| p.end == PhaseEnd::Open) {
                    open.end_s = open.end_s.min(time);
                }
                phases.push(Phase {
                    action_seq: status.action_seq,
                    kind: run
                        .action(status.action_seq)
                        .and_then(|a| ActionKind::try_from(a.kind).ok()),
                    start_s: time,
                    end_s: last_time.unwrap_or(time).max(time),
                    end: PhaseEnd::Open,
                });
            }
            Ok(outcome @ (ActionOutcome::Done | ActionOutcome::Failed)) => {
                if let Some(phase) = phases
                    .iter_mut()
                    .rev()
                    .find(|p| p.action_seq == status.action_seq && p.end == PhaseEnd::Open)
                {
                    phase.end_s = time.max(phase.start_s);
                    phase.end = if outcome == ActionOutcome::Done {
                        PhaseEnd::Done
                    } else {
                        PhaseEnd::Failed
                    };
                }
            }
            Err(_) => {}
        }
    }
    phases.retain(|p| p.kind != Some(ActionKind::Idle));
    phases
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{ActionCommand, ActionStatus, RobotState};

    fn run_with(statuses: &[(u64, u64, ActionOutcome)]) -> Run {
        Run {
            states: (0..100)
                .map(|seq| RobotState {
                    seq,
                    stamp_ns: seq * 1_000_000,
                    ..Default::default()
                })
                .collect(),
            actions: [ActionKind::Reach, ActionKind::Push, ActionKind::Idle]
                .into_iter()
                .enumerate()
                .map(|(i, kind)| ActionCommand {
                    seq: i as u64 + 1,
                    kind: kind as u32,
                    ..Default::default()
                })
                .collect(),
            statuses: statuses
                .iter()
                .map(|&(action_seq, state_seq, outcome)| ActionStatus {
                    action_seq,
                    state_seq,
                    outcome: outcome as u32,
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn phases_run_from_start_to_end_report() {
        use ActionOutcome::*;
        let run = run_with(&[
            (1, 0, Started),
            (1, 20, Done),
            (2, 20, Started),
            (2, 80, Failed),
            (3, 80, Started),
        ]);
        let phases = phases_of(&run);
        assert_eq!(phases.len(), 2, "{phases:?}");
        assert_eq!(phases[0].label(), "reach");
        assert_eq!((phases[0].start_s, phases[0].end_s), (0.0, 0.02));
        assert_eq!(phases[1].label(), "push (failed)");
        assert_eq!(phases[1].end, PhaseEnd::Failed);
        assert!((phases[1].end_s - 0.08).abs() < 1e-12);
    }

    #[test]
    fn an_unfinished_phase_lasts_until_the_next_or_the_end() {
        use ActionOutcome::*;
        let run = run_with(&[(1, 0, Started), (2, 30, Started), (9, 50, Done)]);
        let phases = phases_of(&run);
        assert_eq!(phases.len(), 2);
        assert_eq!(phases[0].end, PhaseEnd::Open);
        assert!((phases[0].end_s - 0.03).abs() < 1e-12);
        assert!((phases[1].end_s - 0.099).abs() < 1e-12);
        assert_eq!(phases[1].name(), "push");
        // A report on a state that was not recorded lands on the nearest one.
        let late = run_with(&[(1, 500, Started)]);
        assert_eq!(phases_of(&late)[0].start_s, 0.099);
    }
}
