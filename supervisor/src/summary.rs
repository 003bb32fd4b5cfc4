//! The verdict on a finished task: where the object ended versus the goal, and what it cost.

use runtime::ClockMode;
use serde::{Deserialize, Serialize};
use shared_types::schema::ResolvedTask;
use shared_types::{EndReason, ObjectPoses, Pose, RobotState};

/// One phase as it happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseRecord {
    /// Action name.
    pub action: String,
    /// Plant time at the start, s.
    pub start_s: f64,
    /// Plant time at the end, s.
    pub end_s: f64,
    /// `done` or `failed`.
    pub outcome: String,
    /// The end reason.
    pub reason: String,
    /// Largest |F| during the phase, N.
    pub max_force: f64,
    /// Largest |tau_z| during the phase, N·m.
    pub max_torque_z: f64,
    /// Times a push's alignment switched between resting and sliding.
    #[serde(default)]
    pub align_switches: u32,
}

/// Where one goal object ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectResult {
    /// Object name.
    pub name: String,
    /// Final position in the plane, m.
    pub position: [f64; 2],
    /// Distance from the goal, m.
    pub position_error: f64,
    /// Yaw change, degrees.
    pub yaw_change_deg: f64,
    /// Yaw off the goal's yaw in the world, degrees (None: the goal gives no yaw).
    #[serde(default)]
    pub yaw_error_deg: Option<f64>,
    /// Within the position and yaw tolerances.
    pub delivered: bool,
}

/// The summary of a run, printed at the end and optionally written as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Task label.
    pub task: String,
    /// Instance name.
    pub instance: String,
    /// `lockstep` or `realtime`.
    pub clock: String,
    /// Whether every action completed and the goal was met.
    pub success: bool,
    /// Why not, if not.
    pub failure: Option<String>,
    /// The phases in order.
    pub phases: Vec<PhaseRecord>,
    /// Largest |F| over the whole run, N.
    pub max_force: f64,
    /// Largest |tau_z| over the whole run, N·m.
    pub max_torque_z: f64,
    /// Plant time at which a push lost object contact, if one did, s.
    pub contact_lost_s: Option<f64>,
    /// Every goal object, judged on its own.
    pub objects: Vec<ObjectResult>,
    /// Goal objects that arrived.
    pub delivered: usize,
    /// Goal objects that had to arrive.
    pub required: usize,
    /// Final position in the plane of the (first) goal object, m.
    pub object_position: [f64; 2],
    /// Goal position, m.
    pub goal_position: [f64; 2],
    /// Distance from the goal, m.
    pub position_error: f64,
    /// Yaw change of the object, degrees.
    pub yaw_change_deg: f64,
    /// Yaw of the (first) goal object off the goal's yaw, degrees (None: not judged).
    #[serde(default)]
    pub yaw_error_deg: Option<f64>,
    /// Times the pushes' alignment switched between resting and sliding, over the run.
    #[serde(default)]
    pub align_switches: u32,
    /// Whether position and yaw are within the tolerances.
    pub goal_met: bool,
    /// Plant time simulated (or run), s.
    pub simulated_s: f64,
    /// Wall time from launch to the end, s.
    pub wall_s: f64,
    /// Simulated seconds per wall second.
    pub speed_ratio: f64,
    /// Wall time per cycle between the first state the supervisor saw and the last, µs: the
    /// loop's pace without the start-up and shutdown that `wall_s` includes.
    #[serde(default)]
    pub cycle_wall_us: Option<f64>,
    /// The MCAP recording, if one was made.
    pub recording: Option<String>,
    /// Robot states in the recording (None: no recording, or none that could be counted).
    #[serde(default)]
    pub recorded_states: Option<u64>,
    /// States the plant published, up to the last one the supervisor saw, that the recording
    /// misses (the recorder fell behind); 0 for a complete recording.
    #[serde(default)]
    pub recording_states_missing: Option<u64>,
    /// Plant cycles.
    pub cycles: u64,
    /// Cycles the plant held for want of a fresh command.
    pub missed_commands: u64,
    /// Commands the plant clamped to the limits.
    pub clamped_commands: u64,
    /// Commands the plant rejected.
    pub rejected_commands: u64,
    /// Commands the plant clamped to the robot file's workspace box.
    pub workspace_clamped: u64,
}

fn yaw_of(pose: &Pose) -> f64 {
    let [x, y, z, w] = pose.orientation;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// Wrap an angle to (-pi, pi].
fn wrap(angle: f64) -> f64 {
    let a = angle.rem_euclid(std::f64::consts::TAU);
    if a > std::f64::consts::PI {
        a - std::f64::consts::TAU
    } else {
        a
    }
}

/// How one object's final pose meets the goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalMeasure {
    /// Distance from the goal position, m.
    pub position_error: f64,
    /// Yaw change from the start, degrees.
    pub yaw_change_deg: f64,
    /// Yaw off the goal's yaw in the world, degrees (None: the goal gives none).
    pub yaw_error_deg: Option<f64>,
    /// Within the tolerances: the position's, and the yaw's if the goal gives a yaw.
    pub met: bool,
}

/// Goal measures for one object's final pose. The goal's yaw is a yaw in the world: an
/// object that starts turned and ends square meets a goal yaw of 0.
pub fn judge_goal(task: &ResolvedTask, object: &str, final_pose: &Pose) -> GoalMeasure {
    let goal = &task.task.goal;
    let initial_yaw = task
        .scene()
        .objects
        .iter()
        .find(|o| o.name == object)
        .map_or(0.0, |o| o.yaw_deg.to_radians());
    let dx = final_pose.position[0] - goal.position[0];
    let dy = final_pose.position[1] - goal.position[1];
    let position_error = (dx * dx + dy * dy).sqrt();
    let yaw = yaw_of(final_pose);
    let yaw_change_deg = wrap(yaw - initial_yaw).to_degrees();
    let yaw_error_deg = goal
        .yaw_deg
        .map(|target| wrap(yaw - target.to_radians()).to_degrees());
    let met = position_error <= goal.position_tolerance
        && yaw_error_deg.is_none_or(|e| e.abs() <= goal.yaw_tolerance_deg);
    GoalMeasure {
        position_error,
        yaw_change_deg,
        yaw_error_deg,
        met,
    }
}

/// Judge every goal object on the ground truth (the scene's objects in order).
pub fn judge_objects(task: &ResolvedTask, truth: &ObjectPoses) -> Vec<ObjectResult> {
    task.task
        .goal
        .targets()
        .into_iter()
        .filter_map(|name| {
            let index = task.scene().objects.iter().position(|o| o.name == name)?;
            if index >= truth.count as usize {
                return None;
            }
            let pose = truth.poses[index];
            let measure = judge_goal(task, name, &pose);
            Some(ObjectResult {
                name: name.to_string(),
                position: [pose.position[0], pose.position[1]],
                position_error: measure.position_error,
                yaw_change_deg: measure.yaw_change_deg,
                yaw_error_deg: measure.yaw_error_deg,
                delivered: measure.met,
            })
        })
        .collect()
}

/// What a finished run leaves to be judged.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// Instance name.
    pub instance: String,
    /// Clock mode.
    pub clock: ClockMode,
    /// The phases that ended, in order.
    pub phases: Vec<PhaseRecord>,
    /// Why the run stopped early (a fault, a failed action), if it did.
    pub failure: Option<String>,
    /// The plant's last state.
    pub final_state: Option<RobotState>,
    /// The last ground truth.
    pub final_truth: Option<ObjectPoses>,
    /// Whether the goal is judged on ground truth. A real robot has none: there the task
    /// succeeds when its actions do.
    pub judge_goal: bool,
    /// Wall time from launch to the end, s.
    pub wall_s: f64,
    /// Wall time per cycle of the loop itself, µs (see [`Watch::wall_per_cycle_us`]).
    ///
    /// [`Watch::wall_per_cycle_us`]: crate::health::Watch::wall_per_cycle_us
    pub cycle_wall_us: Option<f64>,
    /// The MCAP recording, if one was made.
    pub recording: Option<String>,
    /// The robot states it holds, if it was finished and could be counted.
    pub recorded_states: Option<u64>,
}

/// Judge a finished run: the goal on the ground truth, the cost over the phases, the plant's
/// counts; a missed goal fails a run that nothing else failed.
pub fn judge(task: &ResolvedTask, run: RunRecord) -> Summary {
    let objects = run
        .final_truth
        .map_or_else(Vec::new, |truth| judge_objects(task, &truth));
    let delivered = objects.iter().filter(|o| o.delivered).count();
    let required = task.task.goal.required();
    let goal_met = !objects.is_empty() && delivered >= required;
    let (position_error, yaw_change_deg, yaw_error_deg, object_position) = match objects.first() {
        Some(first) => (
            first.position_error,
            first.yaw_change_deg,
            first.yaw_error_deg,
            first.position,
        ),
        None => (f64::NAN, f64::NAN, None, [f64::NAN; 2]),
    };
    let failure = match run.failure {
        None if run.judge_goal && !goal_met => Some(goal_missed(task, &objects, delivered)),
        failure => failure,
    };
    let contact_lost = EndReason::ContactLost.describe();
    let contact_lost_s = run
        .phases
        .iter()
        .find(|p| p.reason == contact_lost)
        .map(|p| p.end_s);
    let final_state = run.final_state;
    let simulated_s = final_state.map_or(0.0, |s| s.stamp_ns as f64 * 1e-9);
    Summary {
        task: task.task.name.clone(),
        instance: run.instance,
        clock: run.clock.name().to_string(),
        success: failure.is_none(),
        failure,
        max_force: run.phases.iter().map(|p| p.max_force).fold(0.0, f64::max),
        max_torque_z: run
            .phases
            .iter()
            .map(|p| p.max_torque_z)
            .fold(0.0, f64::max),
        align_switches: run.phases.iter().map(|p| p.align_switches).sum(),
        contact_lost_s,
        phases: run.phases,
        objects,
        delivered,
        required,
        object_position,
        goal_position: task.task.goal.position,
        position_error,
        yaw_change_deg,
        yaw_error_deg,
        goal_met,
        simulated_s,
        wall_s: run.wall_s,
        speed_ratio: if run.wall_s > 0.0 {
            simulated_s / run.wall_s
        } else {
            0.0
        },
        cycle_wall_us: run.cycle_wall_us,
        recording: run.recording,
        recorded_states: run.recorded_states,
        recording_states_missing: run
            .recorded_states
            .map(|recorded| states_missing(final_state.as_ref(), recorded)),
        cycles: final_state.map_or(0, |s| s.seq),
        missed_commands: final_state.map_or(0, |s| s.commands_missed),
        clamped_commands: final_state.map_or(0, |s| s.commands_clamped),
        rejected_commands: final_state.map_or(0, |s| s.commands_rejected),
        workspace_clamped: final_state.map_or(0, |s| s.workspace_clamped),
    }
}

/// The states up to `last` (numbered from 0) that a recording of `recorded` states misses. A
/// recording may hold a few more, from after the last state the supervisor saw; those cannot
/// stand in for missing ones, so this is a lower bound by at most that tail.
fn states_missing(last: Option<&RobotState>, recorded: u64) -> u64 {
    last.map_or(0, |s| s.seq + 1).saturating_sub(recorded)
}

/// Why the goal was missed, given the judged goal objects.
fn goal_missed(task: &ResolvedTask, objects: &[ObjectResult], delivered: usize) -> String {
    let goal = &task.task.goal;
    match objects {
        [] => "no ground truth received from the plant".to_string(),
        [only] => match only.yaw_error_deg {
            Some(yaw_error) => format!(
                "goal missed: {:.1} mm from the goal (tolerance {:.1}), yaw {:.2}° off the goal's \
                 (tolerance {:.1})",
                only.position_error * 1000.0,
                goal.position_tolerance * 1000.0,
                yaw_error,
                goal.yaw_tolerance_deg
            ),
            None => format!(
                "goal missed: {:.1} mm from the goal (tolerance {:.1}), yaw changed {:.2}° (not \
                 judged)",
                only.position_error * 1000.0,
                goal.position_tolerance * 1000.0,
                only.yaw_change_deg,
            ),
        },
        _ => format!(
            "goal missed: {delivered} of {} objects delivered, {} needed",
            objects.len(),
            goal.required()
        ),
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "summary: {}",
            if self.success { "SUCCESS" } else { "FAILED" }
        )?;
        if let Some(why) = &self.failure {
            writeln!(f, "  reason:          {why}")?;
        }
        writeln!(
            f,
            "  object:          ({:.4}, {:.4}) m, goal ({:.4}, {:.4}) m, error {:.1} mm",
            self.object_position[0],
            self.object_position[1],
            self.goal_position[0],
            self.goal_position[1],
            self.position_error * 1000.0
        )?;
        match self.yaw_error_deg {
            Some(error) => writeln!(
                f,
                "  yaw:             changed {:.2}°, {:.2}° off the goal's",
                self.yaw_change_deg, error
            )?,
            None => writeln!(
                f,
                "  yaw change:      {:.2}° (not judged)",
                self.yaw_change_deg
            )?,
        }
        if self.align_switches > 0 {
            writeln!(
                f,
                "  alignment:       {} switches between resting and sliding",
                self.align_switches
            )?;
        }
        if self.objects.len() > 1 {
            writeln!(
                f,
                "  delivered:       {} of {} ({} needed)",
                self.delivered,
                self.objects.len(),
                self.required
            )?;
        }
        writeln!(
            f,
            "  contact:         max |F| {:.2} N, max |tau_z| {:.3} N·m{}",
            self.max_force,
            self.max_torque_z,
            match self.contact_lost_s {
                Some(t) => format!(", object contact lost at {t:.2} s"),
                None => String::new(),
            }
        )?;
        writeln!(
            f,
            "  duration:        {:.3} s simulated, {:.3} s wall ({:.1}x real time, {} clock)",
            self.simulated_s, self.wall_s, self.speed_ratio, self.clock
        )?;
        write!(
            f,
            "  cycles:          {} ({} missed commands, {} clamped, {} rejected, {} held at \
             the workspace boundary)",
            self.cycles,
            self.missed_commands,
            self.clamped_commands,
            self.rejected_commands,
            self.workspace_clamped
        )?;
        if let Some(path) = &self.recording {
            write!(f, "\n  recording:       {path}")?;
            match (self.recorded_states, self.recording_states_missing) {
                (Some(n), Some(0)) => write!(f, " ({n} robot states, none missing)")?,
                (Some(n), Some(missing)) => write!(
                    f,
                    " ({n} robot states; {missing} MISSING: the recorder fell behind)"
                )?,
                _ => {}
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::schema::default_task;

    fn pose(x: f64, y: f64, yaw_deg: f64) -> Pose {
        let h = yaw_deg.to_radians() / 2.0;
        Pose {
            position: [x, y, 0.0],
            orientation: [0.0, 0.0, h.sin(), h.cos()],
        }
    }

    #[test]
    fn goal_is_judged_on_distance_and_yaw() {
        let task = default_task();
        let m = judge_goal(&task, "block", &pose(0.0, 0.3, 0.0));
        assert!(m.position_error < 1e-12 && m.yaw_change_deg.abs() < 1e-9 && m.met);
        let m = judge_goal(&task, "block", &pose(0.0, 0.27, 0.0));
        assert!((m.position_error - 0.03).abs() < 1e-9 && !m.met);
        let m = judge_goal(&task, "block", &pose(0.0, 0.3, -7.0));
        assert!((m.yaw_change_deg + 7.0).abs() < 1e-9 && !m.met);
    }

    #[test]
    fn the_goal_yaw_is_a_yaw_in_the_world() {
        // The block starts turned 5° and ends square, 4 mm from the goal: delivered.
        let mut task = default_task();
        task.task.scene.as_mut().unwrap().objects[0].yaw_deg = 5.0;
        let m = judge_goal(&task, "block", &pose(0.004, 0.3, 0.0));
        assert!((m.yaw_change_deg + 5.0).abs() < 1e-9, "{m:?}");
        assert!(m.yaw_error_deg.unwrap().abs() < 1e-9 && m.met, "{m:?}");
        // Kept near its start (4.5°) it is within 5° of a square goal; at 8° it is not.
        assert!(judge_goal(&task, "block", &pose(0.0, 0.3, 4.5)).met);
        assert!(!judge_goal(&task, "block", &pose(0.0, 0.3, 8.0)).met);
        // A goal without a yaw judges the position only and reports the change.
        task.task.goal.yaw_deg = None;
        let m = judge_goal(&task, "block", &pose(0.0, 0.3, 40.0));
        assert!(m.met && m.yaw_error_deg.is_none() && (m.yaw_change_deg - 35.0).abs() < 1e-9);
    }

    fn truth(x: f64, y: f64, yaw_deg: f64) -> ObjectPoses {
        let mut truth = ObjectPoses {
            count: 1,
            ..Default::default()
        };
        truth.poses[0] = pose(x, y, yaw_deg);
        truth
    }

    fn record(final_truth: Option<ObjectPoses>) -> RunRecord {
        let phase = |action: &str, end_s: f64, reason: EndReason, max_force: f64| PhaseRecord {
            action: action.into(),
            start_s: end_s - 1.0,
            end_s,
            outcome: "done".into(),
            reason: reason.describe().into(),
            max_force,
            max_torque_z: max_force / 100.0,
            align_switches: 7,
        };
        RunRecord {
            instance: "i".into(),
            clock: ClockMode::Lockstep,
            phases: vec![
                phase("reach", 1.0, EndReason::ObjectContact, 3.0),
                phase("push", 4.0, EndReason::ContactLost, 9.0),
                phase("retract", 5.0, EndReason::ContactReleased, 1.0),
            ],
            failure: None,
            final_state: Some(RobotState {
                seq: 5000,
                stamp_ns: 5_000_000_000,
                commands_missed: 2,
                commands_clamped: 3,
                commands_rejected: 0,
                ..Default::default()
            }),
            final_truth,
            judge_goal: true,
            wall_s: 2.0,
            cycle_wall_us: None,
            recording: None,
            recorded_states: None,
        }
    }

    #[test]
    fn a_run_that_ends_at_the_goal_succeeds_with_its_costs() {
        let task = default_task();
        let summary = judge(&task, record(Some(truth(0.001, 0.3, 0.5))));
        assert!(summary.success && summary.goal_met, "{summary}");
        assert_eq!((summary.delivered, summary.required), (1, 1));
        assert!((summary.position_error - 0.001).abs() < 1e-12);
        assert_eq!((summary.max_force, summary.max_torque_z), (9.0, 0.09));
        assert_eq!(summary.contact_lost_s, Some(4.0));
        assert_eq!((summary.simulated_s, summary.speed_ratio), (5.0, 2.5));
        assert_eq!((summary.cycles, summary.missed_commands), (5000, 2));
        assert_eq!(summary.clock, "lockstep");
        assert_eq!(summary.align_switches, 21);
    }

    #[test]
    fn a_missed_goal_fails_a_run_whose_actions_succeeded() {
        let task = default_task();
        let summary = judge(&task, record(Some(truth(0.0, 0.27, 0.0))));
        assert!(!summary.success && !summary.goal_met);
        let why = summary.failure.unwrap_or_default();
        assert!(
            why.starts_with("goal missed: 30.0 mm from the goal"),
            "{why}"
        );
    }

    #[test]
    fn the_first_failure_is_kept_over_a_missed_goal() {
        let task = default_task();
        let mut run = record(Some(truth(0.0, 0.27, 0.0)));
        run.failure = Some("action 2 (push) failed: timeout".into());
        let summary = judge(&task, run);
        assert_eq!(
            summary.failure.as_deref(),
            Some("action 2 (push) failed: timeout")
        );
    }

    #[test]
    fn without_ground_truth_the_goal_fails_unless_it_is_not_judged() {
        let task = default_task();
        let summary = judge(&task, record(None));
        assert_eq!(
            summary.failure.as_deref(),
            Some("no ground truth received from the plant")
        );
        assert!(summary.position_error.is_nan());
        let mut run = record(None);
        run.judge_goal = false;
        let summary = judge(&task, run);
        assert!(summary.success && !summary.goal_met);
    }

    #[test]
    fn a_recording_that_misses_states_says_how_many() {
        let task = default_task();
        let mut run = record(Some(truth(0.0, 0.3, 0.0)));
        run.recording = Some("run.mcap".into());
        // States 0..=5000 were published; the recording holds 5001 of them, or 4001.
        run.recorded_states = Some(5001);
        let complete = judge(&task, run.clone());
        assert_eq!(complete.recording_states_missing, Some(0));
        assert!(
            complete
                .to_string()
                .contains("recording:       run.mcap (5001 robot states, none missing)"),
            "{complete}"
        );
        run.recorded_states = Some(4001);
        let short = judge(&task, run.clone());
        assert_eq!(short.recording_states_missing, Some(1000));
        assert!(
            short
                .to_string()
                .contains("(4001 robot states; 1000 MISSING: the recorder fell behind)"),
            "{short}"
        );
        // Uncounted (the file could not be read), nothing is claimed either way.
        run.recorded_states = None;
        let uncounted = judge(&task, run);
        assert_eq!(uncounted.recording_states_missing, None);
        assert!(uncounted.to_string().ends_with("recording:       run.mcap"));
    }

    #[test]
    fn a_run_without_state_or_wall_time_has_no_speed() {
        let task = default_task();
        let mut run = record(Some(truth(0.0, 0.3, 0.0)));
        run.final_state = None;
        run.wall_s = 0.0;
        let summary = judge(&task, run);
        assert_eq!((summary.simulated_s, summary.speed_ratio), (0.0, 0.0));
        assert_eq!(summary.cycles, 0);
    }

    #[test]
    fn yaw_change_wraps() {
        assert!((wrap(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap(-0.1) + 0.1).abs() < 1e-12);
    }
}
