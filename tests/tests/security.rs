//! What a running stack leaves in shared memory must not be writable by other local users.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::time::Duration;

use common::LiveRun;

fn files_in(dir: &str) -> Vec<(String, u32)> {
    let mut found = Vec::new();
    let mut stack = vec![std::path::PathBuf::from(dir)];
    while let Some(path) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&path) else {
            continue;
        };
        for entry in entries.flatten() {
            let Ok(meta) = entry.metadata() else { continue };
            let name = entry.path().display().to_string();
            if meta.is_dir() {
                stack.push(entry.path());
            }
            found.push((name, meta.permissions().mode()));
        }
    }
    found
}

#[test]
fn shared_memory_of_a_running_stack_is_private_to_its_user() {
    // Under umask 0 every file is created as its creator asks, with nothing masked off: the
    // modes checked below are then iceoryx2's own choice, not the test environment's.
    let mut run = LiveRun::start_with("permissions", &["--clock", "realtime"], |command| {
        use std::os::unix::process::CommandExt;
        // SAFETY: umask(2) is async-signal-safe and touches no memory.
        unsafe {
            command.pre_exec(|| {
                libc::umask(0);
                Ok(())
            })
        };
    });
    run.wait_for_line("phase 2/4", Duration::from_secs(30))
        .expect("stack running");
    for service in ["plant", "controller"] {
        let pid = run.service_pid(service).expect("service running");
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
        assert!(
            status.lines().any(|l| l == "Umask:\t0000"),
            "the {service} does not run under umask 0:\n{status}"
        );
    }
    let mut checked = 0;
    for (name, mode) in files_in("/dev/shm").into_iter().chain(files_in(
        runtime::paths::iceoryx2_dir().unwrap().to_str().unwrap(),
    )) {
        let base = name.rsplit('/').next().unwrap_or("");
        if !base.starts_with("iox2_") || base.ends_with(".global_mgmt") {
            // The one global management file is iceoryx2's own, shared by every user on
            // purpose; it holds no data of ours (see the README's threat model).
            continue;
        }
        checked += 1;
        assert_eq!(
            mode & 0o022,
            0,
            "{name} is writable by group or others ({mode:o})"
        );
    }
    assert!(checked > 10, "only {checked} iceoryx2 files found");
    common::signal(run.child.id() as i32, libc::SIGTERM);
    let _ = run.finish();
}
