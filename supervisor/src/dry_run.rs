//! `supervisor run --plant fri --dry-run`: the FRI link through the real processes, without
//! the task's actions.
//!
//! The supervisor launches the stack as for a run (the FRI driver, the KRC emulator when no
//! `--krc` is given, the controller) but sends no action. A controller without an action
//! answers every state with a zero twist, so once the driver has entered command mode through
//! the normal handshake the robot is commanded to hold still. After the dry run's seconds the
//! driver alone is asked to stop, and leaves command mode as at the end of a run; then the
//! rest of the stack is stopped.
//!
//! Over the commanded period the supervisor follows the measured TCP (the robot states) and
//! the commanded one (`LinkDiagnostics::commanded_tcp`), each against its first commanded
//! sample, and the link diagnostics. The judgement ([`DryRunReport::judge`]) is pure.

use std::fmt;
use std::time::{Duration, Instant};

use anyhow::Result;
use fri_driver::codec::{InterfaceState, Quality};
use fri_driver::protocol::{describe_fault_code, quality_name};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use runtime::ipc::{Inbox, TopicKind, MAX_BUFFER};
use runtime::{signals, ClockMode};
use serde::Serialize;
use shared_types::schema::ResolvedTask;
use shared_types::{LinkDiagnostics, Pose, RobotState, Topics};

use crate::claim::claim_instance;
use crate::launch::{fresh_instance, own_executable};
use crate::run::{self, PlantChoice, RunOptions};
use crate::stack::Stack;
use crate::terminal::Reporter;

/// The default length of the commanded period, s.
pub const DEFAULT_SECONDS: f64 = 3.0;
/// Largest drift of the commanded frame under a zero twist: none is expected at all.
const COMMANDED_DRIFT: Drift = Drift {
    max_translation_mm: 0.1,
    max_rotation_deg: 0.1,
};
/// Largest drift of the measured frame while holding still.
const MEASURED_DRIFT: Drift = Drift {
    max_translation_mm: 2.0,
    max_rotation_deg: 1.0,
};
/// How long the driver may take to leave command mode and exit once asked to stop.
const STOP_BOUND: Duration = Duration::from_secs(5);
/// Beyond the start-up step (the driver's first state): how long the KRC may take to grant
/// command mode (the driver's own bound is 10 s; this only backs it up).
const GRANT_BOUND: Duration = Duration::from_secs(15);
/// How often the supervisor looks at the streams.
const POLL: Duration = Duration::from_millis(5);

/// The largest distance of a frame from where it started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Drift {
    /// Largest translation, mm.
    pub max_translation_mm: f64,
    /// Largest rotation, degrees.
    pub max_rotation_deg: f64,
}

impl Drift {
    fn within(&self, bound: &Drift) -> bool {
        self.max_translation_mm <= bound.max_translation_mm
            && self.max_rotation_deg <= bound.max_rotation_deg
    }
}

impl fmt::Display for Drift {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "max {:.3} mm, max {:.3}°",
            self.max_translation_mm, self.max_rotation_deg
        )
    }
}

/// Translation (mm) and rotation (degrees) from `from` to `to`.
pub fn displacement(from: &Pose, to: &Pose) -> (f64, f64) {
    let translation = Vector3::from(to.position) - Vector3::from(from.position);
    let rotation = |p: &Pose| {
        let [x, y, z, w] = p.orientation;
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
    };
    let angle = rotation(from).angle_to(&rotation(to));
    (translation.norm() * 1e3, angle.to_degrees())
}

/// The drift of a stream of poses from its first one.
#[derive(Debug, Clone, Default)]
pub struct DriftTracker {
    reference: Option<Pose>,
    drift: Drift,
    samples: u64,
}

impl DriftTracker {
    /// One more pose.
    pub fn add(&mut self, pose: &Pose) {
        let reference = *self.reference.get_or_insert(*pose);
        let (mm, deg) = displacement(&reference, pose);
        // A non-finite pose counts as an infinite drift.
        let worst = |a: f64, b: f64| if b.is_nan() { f64::INFINITY } else { a.max(b) };
        self.drift.max_translation_mm = worst(self.drift.max_translation_mm, mm);
        self.drift.max_rotation_deg = worst(self.drift.max_rotation_deg, deg);
        self.samples += 1;
    }

    /// The drift so far.
    pub fn drift(&self) -> Drift {
        self.drift
    }

    /// Poses seen.
    pub fn samples(&self) -> u64 {
        self.samples
    }
}

/// The link over the commanded period.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkTracker {
    first: Option<LinkDiagnostics>,
    last: Option<LinkDiagnostics>,
    worst_quality: Option<u32>,
    min_answer_rate: f64,
    max_latency: f64,
    max_jitter: f64,
}

impl LinkTracker {
    /// One more cycle's diagnostics.
    pub fn add(&mut self, d: &LinkDiagnostics) {
        if self.first.is_none() {
            self.min_answer_rate = d.answer_rate;
        }
        self.first.get_or_insert(*d);
        self.last = Some(*d);
        self.worst_quality = Some(self.worst_quality.map_or(d.quality, |q| q.min(d.quality)));
        self.min_answer_rate = self.min_answer_rate.min(d.answer_rate);
        self.max_latency = self.max_latency.max(d.latency);
        self.max_jitter = self.max_jitter.max(d.jitter);
    }
}

/// What the dry run saw.
#[derive(Debug, Clone, Default)]
pub struct Observed {
    /// Seconds in command mode before the stop request.
    pub commanded_s: f64,
    /// The measured TCP over the commanded period.
    pub measured: DriftTracker,
    /// The commanded TCP over the commanded period.
    pub commanded: DriftTracker,
    /// The link over the commanded period.
    pub link: LinkTracker,
    /// The interface state in the driver's last diagnostics (wire value).
    pub final_state: Option<u32>,
    /// The driver's fallback code at the end.
    pub final_fallback: u32,
    /// Whether the driver exited successfully after the stop request.
    pub driver_stopped_cleanly: bool,
    /// Why the dry run ended early, if it did.
    pub failure: Option<String>,
}

/// The report of a dry run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DryRunReport {
    /// Instance name.
    pub instance: String,
    /// The KRC: its address, or the emulator.
    pub krc: String,
    /// Whether everything was as it should be.
    pub success: bool,
    /// Actions of the task, none of which was sent.
    pub task_actions: usize,
    /// Actions run: always 0.
    pub actions_run: usize,
    /// Seconds commanded.
    pub commanded_s: f64,
    /// Robot states over the commanded period.
    pub commanded_cycles: u64,
    /// Drift of the commanded TCP.
    pub commanded_drift: Drift,
    /// Drift of the measured TCP.
    pub measured_drift: Drift,
    /// Worst quality over the commanded period.
    pub worst_quality: String,
    /// Quality at the end of it.
    pub final_quality: String,
    /// Lowest answer rate the KRC reported.
    pub min_answer_rate: f64,
    /// Highest latency the KRC reported, ms.
    pub max_latency_ms: f64,
    /// Highest jitter the KRC reported, ms.
    pub max_jitter_ms: f64,
    /// Answers the KRC counted as missed over the period.
    pub misses: u64,
    /// Cycles the driver held for want of a fresh command over the period.
    pub commands_missed: u64,
    /// Whether the driver left command mode at the stop request and exited cleanly.
    pub left_command_mode_cleanly: bool,
    /// What went wrong, each with what to look at.
    pub problems: Vec<String>,
}

fn quality_text(wire: Option<u32>) -> String {
    wire.and_then(|q| u16::try_from(q).ok())
        .and_then(Quality::from_wire)
        .map_or("none".into(), |q| quality_name(q).into())
}

impl DryRunReport {
    /// Judges what the dry run saw.
    pub fn judge(instance: &str, krc: String, task_actions: usize, seen: &Observed) -> Self {
        let link = &seen.link;
        let mut problems = Vec::new();
        if let Some(why) = &seen.failure {
            problems.push(why.clone());
        }
        let commanded_drift = seen.commanded.drift();
        let measured_drift = seen.measured.drift();
        if seen.commanded.samples() == 0 || seen.measured.samples() == 0 {
            problems.push("no cycle was commanded".into());
        }
        if !commanded_drift.within(&COMMANDED_DRIFT) {
            problems.push(format!(
                "the commanded frame drifted ({commanded_drift}) under a zero twist: the \
                 driver's integration of the command is wrong"
            ));
        }
        if !measured_drift.within(&MEASURED_DRIFT) {
            problems.push(format!(
                "the measured frame drifted ({measured_drift}, allowed {} mm, {}°) while held \
                 still: check the tool's load data on the KRC and the Cartesian stiffness",
                MEASURED_DRIFT.max_translation_mm, MEASURED_DRIFT.max_rotation_deg
            ));
        }
        let monitor = u32::from(InterfaceState::Monitor.to_wire());
        let left_cleanly = seen.driver_stopped_cleanly
            && seen.final_state == Some(monitor)
            && seen.final_fallback == 0;
        if seen.failure.is_none() && !left_cleanly {
            let fallback = match seen.final_fallback {
                0 => String::new(),
                code => format!(
                    "; the KRC left command mode: {}",
                    describe_fault_code(code as u16)
                ),
            };
            problems.push(format!(
                "the driver did not leave command mode cleanly at the stop request{fallback}"
            ));
        }
        let (first, last) = (
            link.first.unwrap_or_default(),
            link.last.unwrap_or_default(),
        );
        DryRunReport {
            instance: instance.to_string(),
            krc,
            success: problems.is_empty(),
            task_actions,
            actions_run: 0,
            commanded_s: seen.commanded_s,
            commanded_cycles: seen.measured.samples(),
            commanded_drift,
            measured_drift,
            worst_quality: quality_text(link.worst_quality),
            final_quality: quality_text(link.last.map(|l| l.quality)),
            min_answer_rate: link.min_answer_rate,
            max_latency_ms: link.max_latency * 1e3,
            max_jitter_ms: link.max_jitter * 1e3,
            misses: last.misses.saturating_sub(first.misses),
            commands_missed: last.commands_missed.saturating_sub(first.commands_missed),
            left_command_mode_cleanly: left_cleanly,
            problems,
        }
    }
}

impl fmt::Display for DryRunReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let verdict = if self.success { "SUCCESS" } else { "FAILED" };
        writeln!(f, "dry run: {verdict}")?;
        writeln!(f, "  krc:             {}", self.krc)?;
        writeln!(
            f,
            "  actions:         none run (the task's {} actions were not sent)",
            self.task_actions
        )?;
        writeln!(
            f,
            "  commanded:       zero twist for {:.3} s ({} cycles)",
            self.commanded_s, self.commanded_cycles
        )?;
        writeln!(f, "  commanded drift: {}", self.commanded_drift)?;
        writeln!(f, "  measured drift:  {}", self.measured_drift)?;
        writeln!(
            f,
            "  link:            quality {} at worst, {} at the end; answer rate >= {:.2}, latency <= \
             {:.3} ms, jitter <= {:.3} ms, {} missed answers, {} cycles without a fresh command",
            self.worst_quality,
            self.final_quality,
            self.min_answer_rate,
            self.max_latency_ms,
            self.max_jitter_ms,
            self.misses,
            self.commands_missed
        )?;
        write!(
            f,
            "  left command mode: {}",
            if self.left_command_mode_cleanly {
                "cleanly, at the stop request"
            } else {
                "NOT cleanly"
            }
        )?;
        for problem in &self.problems {
            write!(f, "\n  problem: {problem}")?;
        }
        Ok(())
    }
}

/// Where the dry run is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Waiting for command mode.
    Waiting,
    /// Commanding since then.
    Commanding(Instant),
    /// The driver was asked to stop then.
    Stopping(Instant),
}

/// Runs the dry run: `Ok` with the report also when it failed; `Err` only when the stack
/// could not be brought up.
pub fn dry_run(task: &ResolvedTask, options: &RunOptions, seconds: f64) -> Result<DryRunReport> {
    let instance = options.instance.clone().unwrap_or_else(fresh_instance);
    let claim = claim_instance(&instance)?;
    run::remove_dead_nodes();
    let mut stack = Stack::open(
        task,
        &options.robot,
        &instance,
        claim.dir(),
        ClockMode::Realtime,
    )?;
    stack.watch.set_start_step(options.start_step);
    // The supervisor's own subscriptions with deep buffers: every cycle counts for the drift.
    let node = runtime::ipc::node("dry-run", &instance)?;
    let topics = Topics::new(&instance);
    let states = Inbox::<RobotState>::open_with_buffer(
        &node,
        &topics.robot_state(),
        TopicKind::Cyclic,
        MAX_BUFFER,
    )?;
    let links = Inbox::<LinkDiagnostics>::open_with_buffer(
        &node,
        &topics.link_diagnostics(),
        TopicKind::Cyclic,
        MAX_BUFFER,
    )?;
    let exe = match &options.service_exe {
        Some(exe) => exe.clone(),
        None => own_executable()?,
    };
    let krc = match &options.plant {
        PlantChoice::Fri(Some(addr)) => format!("{addr}"),
        _ => "the KRC emulator on loopback".into(),
    };
    run::launch(&mut stack, options, &exe)?;
    let mut reporter = Reporter::new(options.verbosity);
    reporter.line(&format!(
        "dry run: {krc}, a zero twist for {seconds} s in command mode, none of the task's \
         actions (instance {instance})"
    ));
    let grant_bound = options.start_step + GRANT_BOUND;
    let seen = observe(
        &mut stack,
        &states,
        &links,
        seconds,
        grant_bound,
        &mut reporter,
    )?;
    reporter.finish();
    let killed = stack.services.stop_all(Duration::from_secs(3));
    if !killed.is_empty() {
        tracing::warn!(?killed, "services had to be killed");
    }
    let report = DryRunReport::judge(&instance, krc, task.task.actions.len(), &seen);
    drop(stack);
    drop(claim);
    Ok(report)
}

/// Follows the stack from its launch to the driver's exit after the stop request, or to the
/// first fault.
fn observe(
    stack: &mut Stack,
    states: &Inbox<RobotState>,
    links: &Inbox<LinkDiagnostics>,
    seconds: f64,
    grant_bound: Duration,
    reporter: &mut Reporter,
) -> Result<Observed> {
    let commanding = u32::from(InterfaceState::Command.to_wire());
    let launched = Instant::now();
    let stamp = || format!("[{:8.3} s]", launched.elapsed().as_secs_f64());
    let period = Duration::from_secs_f64(seconds);
    let mut seen = Observed::default();
    let mut phase = Phase::Waiting;
    let mut first_seq = u64::MAX;
    let fail = |seen: &mut Observed, reporter: &mut Reporter, why: String| {
        reporter.line(&format!(
            "[{:8.3} s] FAULT: {why}",
            launched.elapsed().as_secs_f64()
        ));
        seen.failure = Some(why);
    };
    loop {
        if signals::stop_requested() {
            fail(
                &mut seen,
                reporter,
                format!("interrupted by signal {}", signals::stop_signal()),
            );
            return Ok(seen);
        }
        while let Some(d) = links.next()? {
            seen.final_state = Some(d.state);
            seen.final_fallback = d.last_fallback;
            match phase {
                Phase::Waiting if d.state == commanding => {
                    phase = Phase::Commanding(Instant::now());
                    first_seq = d.seq;
                    reporter.line(&format!(
                        "{} KRC in command mode: holding a zero twist for {seconds} s",
                        stamp()
                    ));
                }
                Phase::Commanding(_) if d.state != commanding => {
                    let why = match d.last_fallback {
                        0 => "the KRC left command mode before the stop request".to_string(),
                        code => format!(
                            "the KRC left command mode: {}",
                            describe_fault_code(code as u16)
                        ),
                    };
                    fail(&mut seen, reporter, why);
                    return Ok(seen);
                }
                _ => {}
            }
            if matches!(phase, Phase::Commanding(_)) {
                seen.commanded.add(&d.commanded_tcp);
                seen.link.add(&d);
            }
        }
        if matches!(phase, Phase::Commanding(_)) {
            while let Some(state) = states.next()? {
                if state.seq >= first_seq {
                    seen.measured.add(&state.tcp_pose);
                }
            }
        } else {
            while states.next()?.is_some() {}
        }
        if let Some((service, status)) = stack.services.poll_exited() {
            match phase {
                Phase::Stopping(_) if service == "fri-driver" => {
                    seen.driver_stopped_cleanly = status.success();
                    // The driver's last diagnostics, published before it exited.
                    while let Some(d) = links.next()? {
                        seen.final_state = Some(d.state);
                        seen.final_fallback = d.last_fallback;
                    }
                    let how = if status.success() {
                        "the driver left command mode and exited".to_string()
                    } else {
                        format!("the driver exited with {status}")
                    };
                    reporter.line(&format!("{} {how}", stamp()));
                    return Ok(seen);
                }
                // The controller ends with the plant's last state.
                Phase::Stopping(_) if service == "controller" && status.success() => {}
                _ => {
                    let why = match seen.final_fallback {
                        code if code != 0 && service == "fri-driver" => format!(
                            "; the KRC left command mode: {}",
                            describe_fault_code(code as u16)
                        ),
                        _ => String::new(),
                    };
                    let why = format!("the {service} exited unexpectedly ({status}{why})");
                    fail(&mut seen, reporter, why);
                    return Ok(seen);
                }
            }
        }
        match phase {
            Phase::Waiting | Phase::Commanding(_) => {
                if let Some(fault) = stack.watch.check(&["fri-driver", "controller"])? {
                    fail(&mut seen, reporter, fault.to_string());
                    return Ok(seen);
                }
            }
            Phase::Stopping(_) => {}
        }
        match phase {
            Phase::Waiting if launched.elapsed() > grant_bound => {
                fail(
                    &mut seen,
                    reporter,
                    format!(
                        "the KRC did not enter command mode within {:.0} s",
                        grant_bound.as_secs_f64()
                    ),
                );
                return Ok(seen);
            }
            Phase::Commanding(since) if since.elapsed() >= period => {
                seen.commanded_s = since.elapsed().as_secs_f64();
                reporter.line(&format!(
                    "{} stop: asking the driver to leave command mode",
                    stamp()
                ));
                if let Some(pid) = stack.services.pid("fri-driver") {
                    // SAFETY: plain kill(2) on our own child's pid.
                    unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) };
                }
                phase = Phase::Stopping(Instant::now());
            }
            Phase::Stopping(since) if since.elapsed() > STOP_BOUND => {
                fail(
                    &mut seen,
                    reporter,
                    format!(
                        "the driver did not exit within {} s of the stop request",
                        STOP_BOUND.as_secs()
                    ),
                );
                return Ok(seen);
            }
            _ => {}
        }
        std::thread::sleep(POLL);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, yaw_deg: f64) -> Pose {
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians());
        Pose {
            position: [x, 0.2, 0.1],
            orientation: [q.i, q.j, q.k, q.w],
        }
    }

    #[test]
    fn drift_is_the_largest_distance_from_the_first_pose() {
        let mut tracker = DriftTracker::default();
        for (x, yaw) in [(0.0, 10.0), (0.0003, 10.2), (-0.0001, 9.9), (0.0, 10.0)] {
            tracker.add(&pose(x, yaw));
        }
        let drift = tracker.drift();
        assert!((drift.max_translation_mm - 0.3).abs() < 1e-9, "{drift}");
        assert!((drift.max_rotation_deg - 0.2).abs() < 1e-6, "{drift}");
        assert_eq!(tracker.samples(), 4);
        let mut broken = DriftTracker::default();
        broken.add(&pose(0.0, 0.0));
        broken.add(&pose(f64::NAN, 0.0));
        assert!(broken.drift().max_translation_mm.is_infinite());
    }

    fn commanded_quietly() -> Observed {
        let mut seen = Observed {
            commanded_s: 3.0,
            final_state: Some(1),
            driver_stopped_cleanly: true,
            ..Observed::default()
        };
        for i in 0..3000 {
            seen.measured.add(&pose(1e-7 * f64::from(i), 0.0));
            seen.commanded.add(&pose(0.0, 0.0));
            seen.link.add(&LinkDiagnostics {
                state: 2,
                quality: 3,
                answer_rate: 1.0,
                misses: 7,
                ..LinkDiagnostics::default()
            });
        }
        seen
    }

    #[test]
    fn a_quiet_hold_that_ends_in_monitor_mode_succeeds() {
        let report = DryRunReport::judge("i", "emulator".into(), 4, &commanded_quietly());
        assert!(report.success, "{report}");
        let text = report.to_string();
        assert!(
            text.contains("none run (the task's 4 actions were not sent)"),
            "{text}"
        );
        assert!(text.contains("quality PERFECT at worst"), "{text}");
        assert_eq!(report.misses, 0);
    }

    #[test]
    fn a_drift_or_an_unclean_exit_fails_the_dry_run() {
        let mut seen = commanded_quietly();
        seen.measured.add(&pose(0.005, 0.0));
        seen.final_fallback = 1;
        let report = DryRunReport::judge("i", "emulator".into(), 4, &seen);
        assert!(!report.success);
        assert_eq!(report.problems.len(), 2, "{report}");
        assert!(report.problems[0].contains("measured frame drifted"));
        assert!(report.problems[1].contains("communication quality fell below BAD"));
    }
}
