//! Bad input reaching the real service processes: non-finite and over-limit commands at the
//! plant, non-finite states at the controller, a stranger's message types on a topic, and task
//! files the supervisor must refuse at once.

mod common;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{default_task_with, scratch, signal, supervisor_exe};
use iceoryx2::prelude::ZeroCopySend;
use runtime::ipc::{node, Inbox, Outbox, TopicKind};
use shared_types::{
    command_flags, status, ActionCommand, ActionKind, ActionOutcome, ActionStatus, EndReason,
    Frame, RobotState, Topics, Twist, TwistCommand,
};

fn write_default_task(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("task.toml");
    std::fs::write(&path, shared_types::schema::DEFAULT_TASK_TOML).unwrap();
    path
}

fn start_service(service: &str, instance: &str, task: &std::path::Path, clock: &str) -> Child {
    Command::new(supervisor_exe())
        .args([service, "--instance", instance, "--clock", clock, "--task"])
        .arg(task)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start service")
}

fn stop(mut child: Child) -> String {
    signal(child.id() as i32, libc::SIGTERM);
    let deadline = Instant::now() + Duration::from_secs(5);
    while child.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "service did not stop on SIGTERM");
        std::thread::sleep(Duration::from_millis(10));
    }
    let output = child.wait_with_output().unwrap();
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn wait_state(states: &Inbox<RobotState>, accept: impl Fn(&RobotState) -> bool) -> RobotState {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        assert!(Instant::now() < deadline, "no matching robot state");
        if let Some(s) = states.latest().unwrap() {
            if accept(&s) {
                return s;
            }
        }
        states.wait(Duration::from_millis(10)).unwrap();
    }
}

#[test]
fn the_plant_rejects_non_finite_commands_and_clamps_fast_ones() {
    let dir = scratch("plant-bad-commands");
    let task = write_default_task(&dir);
    let instance = format!("bad-cmd-{}", std::process::id());
    let topics = Topics::new(&instance);
    let probe = node("probe", &instance).unwrap();
    let states =
        Inbox::<RobotState>::open(&probe, &topics.robot_state(), TopicKind::Cyclic).unwrap();
    let commands =
        Outbox::<TwistCommand>::open(&probe, &topics.twist_command(), TopicKind::Cyclic).unwrap();
    let plant = start_service("plant", &instance, &task, "realtime");

    let first = wait_state(&states, |_| true);
    let mut nan = TwistCommand {
        seq: 1,
        answers_state: first.seq,
        frame: Frame::Tool as u32,
        ..Default::default()
    };
    nan.twist.linear[1] = f64::NAN;
    // Keep answering with the bad command until the plant has seen it.
    let rejected = loop {
        let s = wait_state(&states, |_| true);
        nan.answers_state = s.seq;
        commands.send(nan).unwrap();
        if s.commands_rejected > 0 {
            break s;
        }
    };
    assert_ne!(rejected.status & status::HOLDING, 0);

    let mut fast = TwistCommand {
        seq: 2,
        frame: Frame::Tool as u32,
        twist: Twist {
            linear: [0.0, 5.0, 0.0],
            angular: [0.0; 3],
        },
        ..Default::default()
    };
    let clamped = loop {
        let s = wait_state(&states, |_| true);
        fast.answers_state = s.seq;
        commands.send(fast).unwrap();
        if s.commands_clamped > 0 && s.status & status::COMMAND_CLAMPED != 0 {
            break s;
        }
    };
    let speed = clamped.tcp_twist.linear[1];
    assert!(speed > 0.0 && speed <= 0.1 + 1e-12, "applied {speed} m/s");
    let log = stop(plant);
    assert!(
        log.contains("twist.linear.y"),
        "the plant's log names the field:\n{log}"
    );
}

#[test]
fn the_controller_holds_and_reports_a_non_finite_state_with_its_field() {
    let dir = scratch("controller-bad-state");
    let task = write_default_task(&dir);
    let instance = format!("bad-state-{}", std::process::id());
    let topics = Topics::new(&instance);
    let probe = node("probe", &instance).unwrap();
    let states =
        Outbox::<RobotState>::open(&probe, &topics.robot_state(), TopicKind::Cyclic).unwrap();
    let commands =
        Inbox::<TwistCommand>::open(&probe, &topics.twist_command(), TopicKind::Cyclic).unwrap();
    let actions =
        Outbox::<ActionCommand>::open(&probe, &topics.action_command(), TopicKind::Ordered)
            .unwrap();
    let reports =
        Inbox::<ActionStatus>::open(&probe, &topics.action_status(), TopicKind::Ordered).unwrap();
    let controller = start_service("controller", &instance, &task, "lockstep");

    actions
        .send(ActionCommand {
            seq: 1,
            kind: ActionKind::Reach as u32,
            params: shared_types::ActionParams {
                speed: 0.02,
                end_force: 2.0,
                timeout: 10.0,
                ..Default::default()
            },
            ..Default::default()
        })
        .unwrap();
    let good = RobotState {
        seq: 0,
        wrench_frame: Frame::Tool as u32,
        ..Default::default()
    };
    let mut bad = RobotState { seq: 1, ..good };
    bad.wrench.torque[2] = f64::INFINITY;

    let deadline = Instant::now() + Duration::from_secs(20);
    let mut answered_good = false;
    let mut hold = None;
    while hold.is_none() {
        assert!(Instant::now() < deadline, "the controller never answered");
        states.send(if answered_good { bad } else { good }).unwrap();
        actions.refresh().unwrap();
        states.refresh().unwrap();
        commands.wait(Duration::from_millis(20)).unwrap();
        while let Some(c) = commands.next().unwrap() {
            if c.answers_state == 0 {
                answered_good = true;
                assert_eq!(c.twist.linear[2], -0.02, "reach descends");
            }
            if c.answers_state == 1 {
                hold = Some(c);
            }
        }
    }
    let hold = hold.unwrap();
    assert_ne!(hold.flags & command_flags::HOLD, 0);
    assert_eq!(hold.twist, Twist::default());
    let failure = std::iter::from_fn(|| reports.next().unwrap())
        .find(|r| r.outcome == ActionOutcome::Failed as u32)
        .expect("a failure report");
    assert_eq!(failure.reason, EndReason::BadInput as u32);
    assert_eq!(failure.detail(), "wrench.torque");
    stop(controller);
}

/// Same layout, different type name: what another revision of the message types looks like
/// to iceoryx2.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("pushstack.RobotState.v0")]
struct OldRobotState {
    seq: u64,
    stamp_ns: u64,
}

#[test]
fn a_topic_held_by_another_revision_of_the_types_is_a_clear_error_at_start() {
    let dir = scratch("foreign-types");
    let task = write_default_task(&dir);
    let instance = format!("foreign-{}", std::process::id());
    let topics = Topics::new(&instance);
    let stranger = node("stranger", &instance).unwrap();
    let name = iceoryx2::prelude::ServiceName::new(&topics.robot_state()).unwrap();
    let _service = stranger
        .service_builder(&name)
        .publish_subscribe::<OldRobotState>()
        .open_or_create()
        .unwrap();
    let plant = start_service("plant", &instance, &task, "lockstep");
    let output = plant.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("robot_state"), "{stderr}");
    assert!(stderr.contains("another revision"), "{stderr}");
}

/// `supervisor run TASK`, killed after `limit`: a task file that must be refused is refused
/// before anything starts, and a loader that blocks fails the test instead of hanging the
/// suite. Gives the exit code, the standard error and the time taken.
fn run_refused(task: &std::path::Path, limit: Duration) -> (Option<i32>, String, Duration) {
    let start = Instant::now();
    let mut child = Command::new(supervisor_exe())
        .arg("run")
        .arg(task)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start supervisor");
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            child.kill().ok();
            let output = child.wait_with_output().unwrap();
            panic!(
                "`supervisor run {}` still ran after {limit:?}:\n{}",
                task.display(),
                String::from_utf8_lossy(&output.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    (output.status.code(), stderr, start.elapsed())
}

#[test]
fn a_fifo_given_as_the_task_file_is_refused_without_blocking() {
    let dir = scratch("fifo-task");
    let fifo = dir.join("task.toml");
    let path = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: `path` is a valid NUL-terminated path that outlives the call.
    assert_eq!(unsafe { libc::mkfifo(path.as_ptr(), 0o600) }, 0, "mkfifo");
    let (code, stderr, took) = run_refused(&fifo, Duration::from_secs(10));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "{}: is a FIFO, not a regular file",
            fifo.display()
        )),
        "{stderr}"
    );
    assert!(took < Duration::from_secs(5), "refused only after {took:?}");
}

#[test]
fn an_over_long_array_in_the_task_file_is_refused_with_file_line_and_field() {
    let dir = scratch("over-long-array");
    let task = dir.join("bad.toml");
    let text = default_task_with(&[("position = [0.0, 0.3]", "position = [0.0, 0.0, 0.3]")]);
    std::fs::write(&task, &text).unwrap();
    let line = text
        .lines()
        .position(|l| l == "position = [0.0, 0.0, 0.3]")
        .unwrap()
        + 1;
    let (code, stderr, _) = run_refused(&task, Duration::from_secs(30));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "bad.toml:{line}: field `position`: expected exactly 2 numbers, found 3"
        )),
        "{stderr}"
    );
}
