//! The loopback UDP runner, against a remote on another thread.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use fri_driver::codec::{InterfaceState, Msr, MSR_SIZE};
use krc_emulator::udp::{run_loopback, LoopbackRunner, UdpConfig, UdpError};
use krc_emulator::{KrcConfig, KrcEmulator, QualityLevel, QualityThresholds};

use crate::remote::ScriptedRemote;

/// Thresholds a shared, loaded test machine can meet: this test checks the plumbing, the
/// deterministic tests check the quality logic.
fn lenient() -> QualityThresholds {
    let level = QualityLevel {
        min_answer_rate: 0.5,
        max_latency_cycles: 1.0,
        max_jitter_cycles: 1.0,
        max_consecutive_misses: 20,
    };
    QualityThresholds {
        perfect: level,
        ok: level,
        bad: level,
    }
}

/// Answers every measurement until `stop`; returns how many it received.
fn remote(socket: UdpSocket, stop: &AtomicBool) -> usize {
    socket
        .set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let mut script = ScriptedRemote::joint_position();
    let mut buf = [0u8; 2048];
    let mut received = 0;
    while !stop.load(Ordering::Relaxed) {
        let Ok((len, from)) = socket.recv_from(&mut buf) else {
            continue;
        };
        let Ok(msr) = Msr::decode(&buf[..len]) else {
            continue;
        };
        received += 1;
        let _ = socket.send_to(&script.answer_bytes(&msr), from);
    }
    received
}

#[test]
fn loopback_smoke_test() {
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind remote");
    let remote_addr = socket.local_addr().expect("address");
    let done = AtomicBool::new(false);
    let never = AtomicBool::new(false);
    let mut emu = KrcEmulator::new(KrcConfig {
        quality: lenient(),
        good_cycles_to_command: 10,
        ..KrcConfig::default()
    })
    .expect("valid configuration");

    let (summary, received) = thread::scope(|s| {
        let remote = s.spawn(|| remote(socket, &done));
        let runner = LoopbackRunner::bind(UdpConfig {
            remote: remote_addr,
            max_cycles: Some(300),
            ..UdpConfig::default()
        })
        .expect("bind emulator");
        let mut sizes_ok = true;
        let summary = runner
            .run(&mut emu, &never, |_, d| {
                sizes_ok &= d.as_bytes().len() == MSR_SIZE
            })
            .expect("run");
        done.store(true, Ordering::Relaxed);
        assert!(sizes_ok);
        (summary, remote.join().expect("remote thread"))
    });

    assert_eq!(summary.cycles, 300);
    let c = emu.counters();
    assert_eq!(c.measurements, 300);
    assert!(received >= 250, "remote received {received}");
    assert!(c.answers >= 200, "{c:?}");
    assert_eq!(c.malformed, 0);
    assert!(c.command_entries >= 1, "{c:?} {:?}", emu.last_fallback());
    assert_eq!(emu.state(), InterfaceState::Command);
}

#[test]
fn a_set_stop_flag_ends_the_run_at_once() {
    let mut emu = KrcEmulator::new(KrcConfig::default()).expect("valid configuration");
    let stop = AtomicBool::new(true);
    let summary = run_loopback(&mut emu, UdpConfig::default(), &stop).expect("run");
    assert_eq!(summary.cycles, 0);
}

#[test]
fn only_loopback_and_test_network_addresses_are_accepted() {
    use krc_emulator::udp::is_test_address;
    for ok in [
        "127.0.0.1",
        "127.3.2.1",
        "::1",
        "198.18.0.1",
        "198.19.255.254",
    ] {
        assert!(is_test_address(ok.parse().unwrap()), "{ok} refused");
    }
    for outside in [
        "192.0.2.1",
        "198.17.255.255",
        "198.20.0.1",
        "10.0.0.1",
        "0.0.0.0",
    ] {
        assert!(
            !is_test_address(outside.parse().unwrap()),
            "{outside} accepted"
        );
    }
    let outside: SocketAddr = "192.0.2.1:49938".parse().expect("address");
    let any: SocketAddr = "0.0.0.0:0".parse().expect("address");
    let err = LoopbackRunner::bind(UdpConfig {
        remote: outside,
        ..UdpConfig::default()
    })
    .expect_err("refused");
    assert!(matches!(err, UdpError::NotLoopback { role: "remote", .. }));
    let err = LoopbackRunner::bind(UdpConfig {
        bind: any,
        ..UdpConfig::default()
    })
    .expect_err("refused");
    assert!(matches!(err, UdpError::NotLoopback { role: "bind", .. }));
}
