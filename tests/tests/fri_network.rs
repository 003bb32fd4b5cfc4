//! The FRI path over a real network rather than loopback: the emulator plays a KRC on a host
//! of its own, and `supervisor run --plant fri --krc ADDR` pushes the default task through
//! it, while a third host sends well-formed measurements that must be ignored and counted.
//!
//! The hosts are network namespaces this test makes and always removes, joined by veth pairs
//! with addresses from the benchmarking range 198.18.0.0/15; nothing is sent anywhere else.
//!
//! ```text
//!   krc  198.18.0.2 ──veth── 198.18.0.1  lab (supervisor, driver)  198.18.1.1 ──veth── 198.18.1.2  rogue
//! ```

mod common;

use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use common::netns::{in_host, ip, Hosts};
use common::{scratch, supervisor_exe};

/// Build the three hosts: the lab PC, the KRC and a rogue host behind the lab PC.
fn build_hosts() -> (Hosts, [String; 3]) {
    let mut hosts = Hosts::new();
    let (lab, krc, rogue) = (hosts.add("lab"), hosts.add("krc"), hosts.add("rogue"));
    let pid = std::process::id() % 100_000;
    Hosts::link(
        &lab,
        &format!("lk{pid}"),
        "198.18.0.1/24",
        &krc,
        &format!("kl{pid}"),
        "198.18.0.2/24",
    );
    Hosts::link(
        &lab,
        &format!("lr{pid}"),
        "198.18.1.1/24",
        &rogue,
        &format!("rl{pid}"),
        "198.18.1.2/24",
    );
    // The rogue host reaches the lab PC's robot-side address through the lab PC.
    ip(&[
        "-n",
        &rogue,
        "route",
        "add",
        "198.18.0.0/24",
        "via",
        "198.18.1.1",
    ]);
    (hosts, [lab, krc, rogue])
}

fn stop(mut child: Child) -> Output {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    child.wait_with_output().expect("wait")
}

#[test]
fn the_default_push_runs_through_an_emulated_krc_on_another_host_and_a_third_is_ignored() {
    let (hosts, [lab, krc, rogue]) = build_hosts();
    let dir = scratch("fri-network");
    let task = dir.join("task.toml");
    std::fs::write(&task, shared_types::schema::DEFAULT_TASK_TOML).unwrap();
    let instance = format!("netfri-{}", std::process::id());
    let exe = supervisor_exe();
    let port = "49938";

    // The KRC, with the simulated physics as its world, sends to the lab PC.
    let krc_log = std::fs::File::create(dir.join("krc.log")).unwrap();
    let emulator = in_host(&krc, &exe)
        .arg("krc-sim")
        .arg(format!("--instance={instance}"))
        .arg(format!("--task={}", task.display()))
        .args(["--remote=198.18.0.1", "--local-ip=198.18.0.2"])
        .arg(format!("--port={port}"))
        .arg("--lenient-quality")
        .stdout(Stdio::null())
        .stderr(krc_log)
        .spawn()
        .expect("start the emulated KRC");
    // A host that is not the KRC sends well-formed measurements to the same port.
    let rogue_log = std::fs::File::create(dir.join("rogue.log")).unwrap();
    let intruder = in_host(&rogue, &exe)
        .arg("krc-sim")
        .args(["--remote=198.18.0.1", "--local-ip=198.18.1.2"])
        .arg(format!("--port={port}"))
        .args(["--lenient-quality", "--cycle-ms=5"])
        .stdout(Stdio::null())
        .stderr(rogue_log)
        .spawn()
        .expect("start the rogue sender");

    let output = in_host(&lab, &exe)
        .arg("run")
        .arg(&task)
        .args(["--plant", "fri", "--krc"])
        .arg(format!("198.18.0.2:{port}"))
        .arg(format!("--instance={instance}"))
        .env("RUST_LOG", "warn")
        .output()
        .expect("run the supervisor");
    let emulator = stop(emulator);
    let intruder = stop(intruder);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let krc_log = std::fs::read_to_string(dir.join("krc.log")).unwrap_or_default();
    let context = format!(
        "{stdout}\n--- stderr ---\n{stderr}\n--- krc ---\n{krc_log}\n(emulator {:?}, rogue {:?})",
        emulator.status, intruder.status
    );
    assert_eq!(output.status.code(), Some(0), "{context}");
    assert!(stdout.contains("SUCCESS"), "{context}");
    // Every phase of the default task ran through the network link.
    for phase in ["reach", "translate", "push", "disconnect"] {
        assert!(stdout.contains(phase), "no {phase}:\n{context}");
    }
    // The third host was heard, named once, and never answered.
    let named = stderr
        .matches("ignoring datagrams from 198.18.1.2:")
        .count();
    assert_eq!(named, 1, "{context}");
    assert!(
        stderr.contains("only the KRC at 198.18.0.2 is listened to"),
        "{context}"
    );
    drop(hosts);
    for name in [&lab, &krc, &rogue] {
        assert!(!Hosts::exists(name), "{name} was not removed");
    }
}
