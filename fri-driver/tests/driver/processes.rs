//! The two binaries as the supervisor would launch them: `krc-sim` with the task's physics
//! world, then `fri-driver`; the driver stops cleanly on SIGTERM.

use std::io::Read;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use runtime::ipc::{Inbox, Service, TopicKind};
use shared_types::schema::DEFAULT_TASK_TOML;
use shared_types::{ObjectPoses, Topics};

use crate::harness::{distance, instance, realtime, Probe};

/// A child that is killed if the test fails before it ends.
struct Spawned(Option<Child>);

impl Spawned {
    fn start(command: &mut Command) -> Spawned {
        Spawned(Some(
            command
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("spawn"),
        ))
    }

    fn pid(&self) -> u32 {
        self.0.as_ref().map_or(0, Child::id)
    }

    fn terminate(&self) {
        let status = Command::new("kill")
            .args(["-TERM", &self.pid().to_string()])
            .status()
            .expect("kill");
        assert!(status.success());
    }

    /// Waits for the exit; returns the status and everything printed.
    fn wait(&mut self, timeout: Duration) -> (ExitStatus, String, String) {
        let mut child = self.0.take().expect("running");
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(status) = child.try_wait().expect("wait") {
                break status;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("pid {} did not exit within {timeout:?}", child.id());
            }
            thread::sleep(Duration::from_millis(10));
        };
        let mut out = String::new();
        let mut err = String::new();
        if let Some(mut s) = child.stdout.take() {
            let _ = s.read_to_string(&mut out);
        }
        if let Some(mut s) = child.stderr.take() {
            let _ = s.read_to_string(&mut err);
        }
        (status, out, err)
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        if let Some(mut child) = self.0.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn free_udp_port() -> u16 {
    // Bound and released at once; the driver binds it a moment later.
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// `krc-sim` belongs to the emulator's package, so cargo names no path for it here; it is
/// built beside this package's binaries by a workspace build (`cargo build -p krc-emulator`).
fn krc_sim() -> PathBuf {
    let path = Path::new(env!("CARGO_BIN_EXE_fri-driver")).with_file_name("krc-sim");
    assert!(
        path.is_file(),
        "{} is missing: build it with `cargo build -p krc-emulator`",
        path.display()
    );
    path
}

fn task_file(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join("fri-driver-tests");
    std::fs::create_dir_all(&dir).expect("scratch directory");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, DEFAULT_TASK_TOML).expect("task file");
    path
}

#[test]
fn the_processes_start_in_the_scene_and_the_driver_stops_cleanly_on_sigterm() {
    let _slot = realtime();
    let name = instance("processes");
    let task = task_file(&name);
    let port = free_udp_port().to_string();
    let task_arg = task.to_str().expect("utf-8 path");
    let mut krc = Spawned::start(
        Command::new(krc_sim())
            .args([
                "--port",
                &port,
                "--task",
                task_arg,
                "--instance",
                &name,
                "--lenient-quality",
                "--cycles",
                "30000",
            ])
            .env("RUST_LOG", "info"),
    );
    let mut driver = Spawned::start(
        Command::new(env!("CARGO_BIN_EXE_fri-driver"))
            .args([
                "--instance",
                &name,
                "--task",
                task_arg,
                "--clock",
                "realtime",
                "--port",
                &port,
            ])
            .env("RUST_LOG", "info"),
    );

    let mut probe = Probe::open(&name);
    let node: Node<Service> = runtime::ipc::node("truth-probe", &name).expect("node");
    let truth: Inbox<ObjectPoses> =
        Inbox::open(&node, &Topics::new(&name).object_poses(), TopicKind::Cyclic).expect("truth");
    probe.until_diagnostics(Duration::from_secs(10), "command mode", |d| d.state == 2);
    probe.listen(Duration::from_millis(100));

    // The emulated arm starts where the scene puts the end-effector, and the driver
    // reports it there with the same mounting.
    let tcp = probe.last_state.expect("a state").tcp_pose;
    assert!(
        distance(tcp.position, [0.04, -0.125, 0.03]) < 1e-3,
        "TCP at {:?}",
        tcp.position
    );
    let [x, y, z, w] = tcp.orientation;
    assert!(
        (w.abs() - 1.0).abs() < 1e-4 && x.abs() + y.abs() + z.abs() < 1e-3,
        "{tcp:?}"
    );
    let poses = truth
        .latest()
        .expect("receive truth")
        .expect("ground truth published");
    assert_eq!(poses.count, 1);
    // The block rests where the scene puts it (its origin is on the table top).
    assert!(
        distance(poses.poses[0].position, [0.0, 0.0, 0.0]) < 2e-3,
        "{:?}",
        poses.poses[0]
    );

    driver.terminate();
    let (status, _, err) = driver.wait(Duration::from_secs(5));
    assert!(status.success(), "driver exit {status}:\n{err}");
    assert!(
        err.contains("stop requested: asking the KRC to leave command mode"),
        "{err}"
    );
    assert!(err.contains("KRC in monitor mode"), "{err}");
    krc.terminate();
    let (status, out, err) = krc.wait(Duration::from_secs(5));
    assert!(status.success(), "krc-sim exit {status}:\n{err}");
    // Reports go to the log; standard output stays free for a launcher.
    assert!(out.is_empty(), "{out}");
    assert!(err.contains("interface now Command"), "{err}");
    assert!(err.contains("interface now Monitor"), "{err}");
    assert!(!err.contains("fallback"), "{err}");
    assert!(err.contains("answer latency over"), "{err}");
    let _ = std::fs::remove_file(task);
}
