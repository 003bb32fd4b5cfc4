//! One owner per instance and a clean start every time, through the real processes: a second
//! stack under a name in use is refused at once, a second controller cannot publish into a
//! running stack, a killed supervisor's run directory goes at the next start, another user
//! can start a stack beside root's, and a slow recorder no longer fails the start.

mod common;

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{alone_on_the_machine, no_services_left, scratch, signal, supervisor_exe, LiveRun};

const STARTUP: Duration = Duration::from_secs(30);

/// The run directories of the user running the tests, as the supervisor picks them.
fn run_root() -> PathBuf {
    runtime::paths::instances_dir().expect("run directories")
}

/// `supervisor run` under `instance` with `args`; its exit code, stdout and stderr.
fn run_under(instance: &str, args: &[&str]) -> (Option<i32>, String, String) {
    let output = Command::new(supervisor_exe())
        .arg("run")
        .arg(format!("--instance={instance}"))
        .args(args)
        .output()
        .expect("run supervisor");
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn a_second_stack_under_a_name_in_use_is_refused_on_both_clocks() {
    let _one = alone_on_the_machine();
    let mut first = LiveRun::start("owned", &["--clock", "realtime"]);
    first
        .wait_for_line("phase 1/", STARTUP)
        .unwrap_or_else(|| panic!("first stack started:\n{}", first.transcript()));
    let owner = first.child.id();
    for clock in ["lockstep", "realtime"] {
        let started = Instant::now();
        let (code, stdout, stderr) = run_under(&first.instance, &["--clock", clock]);
        assert_eq!(code, Some(3), "{clock}: {stdout}\n{stderr}");
        let expected = format!(
            "instance `{}` is in use by the stack of process {owner}",
            first.instance
        );
        assert!(stderr.contains(&expected), "{clock}: {stderr}");
        // Refused at once: nothing was launched, so no start-up wait was spent.
        assert!(
            started.elapsed() < Duration::from_secs(5),
            "{clock}: slow refusal"
        );
        assert!(!stdout.contains("phase"), "{clock}: it ran: {stdout}");
    }
    let (code, out) = first.finish();
    assert_eq!(code, Some(0), "the first stack was disturbed:\n{out}");
}

#[test]
fn a_second_controller_started_by_hand_cannot_publish_into_a_running_stack() {
    let _one = alone_on_the_machine();
    let mut run = LiveRun::start("intruder", &["--clock", "realtime"]);
    run.wait_for_line("phase 1/", STARTUP)
        .unwrap_or_else(|| panic!("stack started:\n{}", run.transcript()));
    let task = run_root().join(&run.instance).join("task.toml");
    assert!(
        task.exists(),
        "the stack's task file is at {}",
        task.display()
    );
    let started = Instant::now();
    let intruder = Command::new(supervisor_exe())
        .arg("controller")
        .arg(format!("--instance={}", run.instance))
        .arg(format!("--task={}", task.display()))
        .arg("--clock=realtime")
        .output()
        .expect("start a second controller");
    let stderr = String::from_utf8_lossy(&intruder.stderr);
    assert!(
        !intruder.status.success(),
        "the second controller ran: {stderr}"
    );
    assert!(
        stderr.contains("cannot create a publisher on topic")
            && stderr.contains("a topic admits one publisher"),
        "{stderr}"
    );
    assert!(started.elapsed() < Duration::from_secs(20));
    let (code, out) = run.finish();
    assert_eq!(code, Some(0), "the stack was disturbed:\n{out}");
}

/// Start a realtime stack, SIGKILL its supervisor once it runs, and wait for its services to
/// go. Returns its instance, its supervisor's pid and the run directory it left.
fn killed_supervisor(tag: &str) -> (String, u32, PathBuf) {
    let mut run = LiveRun::start(tag, &["--clock", "realtime"]);
    run.wait_for_line("phase 1/", STARTUP)
        .unwrap_or_else(|| panic!("stack started:\n{}", run.transcript()));
    let dir = run_root().join(&run.instance);
    assert!(dir.is_dir(), "no run directory at {}", dir.display());
    let pid = run.child.id();
    signal(pid as i32, libc::SIGKILL);
    let instance = run.instance.clone();
    let _ = run.finish();
    assert!(
        no_services_left(&instance),
        "services outlived the supervisor"
    );
    assert!(
        dir.is_dir(),
        "a SIGKILL leaves the directory: nothing to test"
    );
    (instance, pid, dir)
}

#[test]
fn a_killed_supervisors_run_directory_is_gone_after_the_next_start() {
    let _one = alone_on_the_machine();
    // The next start under another name sweeps the directory away.
    let (instance, _, dir) = killed_supervisor("killed-sup");
    let (code, stdout, stderr) = run_under(&format!("after-{instance}"), &[]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(!dir.exists(), "{} is still there", dir.display());

    // A start under the same name takes the stale claim over, and says so.
    let (instance, pid, dir) = killed_supervisor("taken-over");
    let (code, stdout, stderr) = run_under(&instance, &[]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(
        stderr.contains(&format!(
            "instance `{instance}`: taking over the claim of process {pid}, which is no longer running"
        )),
        "{stderr}"
    );
    assert!(!dir.exists(), "{} is still there", dir.display());
}

/// A copy of the executable that `nobody` may run: the build's own folder may be closed to it.
fn executable_for_everyone(dir: &Path) -> PathBuf {
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    let mut up = dir.parent();
    while let Some(parent) = up {
        let mode = std::fs::metadata(parent).unwrap().mode();
        assert!(
            mode & 0o001 != 0,
            "{} is closed to other users (mode {mode:o})",
            parent.display()
        );
        up = parent.parent();
    }
    let exe = dir.join("pushstack");
    std::fs::copy(supervisor_exe(), &exe).unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    exe
}

#[test]
fn another_user_starts_a_stack_beside_roots() {
    let _one = alone_on_the_machine();
    // SAFETY: geteuid(2) cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        panic!("this test runs a stack as `nobody` and needs root to do so");
    }
    // Root's folders exist (as a first stack would leave them) before the other user starts,
    // iceoryx2's among them.
    let root_dir = runtime::paths::user_root().unwrap();
    runtime::ipc::node("probe", "nobody-test").unwrap();
    assert_eq!(std::fs::metadata(&root_dir).unwrap().mode() & 0o777, 0o700);
    let dir = scratch("nobody");
    let exe = executable_for_everyone(&dir);
    let (nobody_uid, nobody_gid) = (65534, 65534);
    let summary = dir.join("summary.json");
    std::fs::write(&summary, "").unwrap();
    std::fs::set_permissions(&summary, std::fs::Permissions::from_mode(0o666)).unwrap();
    let output = Command::new(&exe)
        .arg("run")
        .arg("--summary")
        .arg(&summary)
        .env_remove("XDG_RUNTIME_DIR")
        .env("HOME", "/nonexistent")
        .current_dir(&dir)
        .uid(nobody_uid)
        .gid(nobody_gid)
        .output()
        .expect("run as nobody");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(stdout.contains("SUCCESS"), "{stdout}");
    let theirs = std::env::temp_dir().join(format!("pushstack-{nobody_uid}"));
    let meta = std::fs::metadata(&theirs).expect("nobody's run root");
    assert_eq!(meta.uid(), nobody_uid);
    assert_eq!(meta.mode() & 0o777, 0o700, "nobody's run root is private");
    // Root's own run root is untouched and still works.
    assert_eq!(std::fs::metadata(&root_dir).unwrap().uid(), 0);
}

#[test]
fn a_slow_recorder_no_longer_fails_the_start_and_a_stuck_one_is_named() {
    let _one = alone_on_the_machine();
    let dir = scratch("slow-recorder");
    let recording = dir.join("run.mcap");
    let recording = recording.to_str().unwrap();
    // The recorder takes 2.5 s to come up; each start step may take 3 s. The plant's wait
    // for its first state starts at its own launch, so the recorder's time is not its. (The
    // lockstep clock: this is about the start, and a wall-clock push on a loaded machine may
    // fail for reasons of its own.)
    let output = Command::new(supervisor_exe())
        .args(["run", "--clock", "lockstep", "--start-timeout", "3"])
        .args(["--record", recording])
        .env(recorder::START_DELAY_VAR, "2500")
        .output()
        .expect("run supervisor");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(Path::new(recording).exists());

    let output = Command::new(supervisor_exe())
        .args(["run", "--clock", "lockstep", "--start-timeout", "1"])
        .args(["--record", recording])
        .env(recorder::START_DELAY_VAR, "4000")
        .output()
        .expect("run supervisor");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("the recorder did not come up within 1 s"),
        "{stderr}"
    );
}

#[test]
fn a_start_timeout_out_of_range_is_refused() {
    for bad in ["0", "-1", "nan", "abc", "4000"] {
        let output = Command::new(supervisor_exe())
            .arg("run")
            .arg(format!("--start-timeout={bad}"))
            .output()
            .expect("run supervisor");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{bad}: {stderr}");
        assert!(stderr.contains("--start-timeout"), "{bad}: {stderr}");
    }
}
