//! The link's failures: lost answers, damaged datagrams, a KRC that is not there or never
//! grants command mode. Each must end in a message that says what happened.

use std::net::UdpSocket;
use std::time::Duration;

use fri_driver::codec::{Msr, MSR_SIZE};
use fri_driver::driver::{DriverOptions, Timeouts};
use krc_emulator::{FallbackReason, FaultConfig, KrcConfig, Schedule};

use shared_types::status;

use crate::harness::{
    distance, driver_options, instance, lenient_config, realtime, Probe, Sample, Stack,
};

/// 5 cm/s along the tool's y axis (world +y with the default mounting).
const PUSH: [f64; 3] = [0.0, 0.05, 0.0];

/// The largest distance of any sample from `from`.
fn farthest(samples: &[Sample], from: [f64; 3]) -> f64 {
    samples
        .iter()
        .map(|s| distance(s.position(), from))
        .fold(0.0, f64::max)
}

#[test]
fn a_drop_burst_makes_the_krc_fall_back_the_tcp_stop_and_the_driver_report_why() {
    let _slot = realtime();
    let name = instance("burst");
    let mut probe = Probe::open(&name);
    // 60 answers lost in a row from cycle 400: more than the 40 the thresholds allow.
    let config = KrcConfig {
        faults: FaultConfig {
            drop_answers: Schedule::Burst {
                start_cycle: 400,
                count: 60,
            },
            ..FaultConfig::default()
        },
        ..lenient_config()
    };
    let stack = Stack::start(driver_options(&name), config, 20_000);
    probe.until_commanding();
    // The controller keeps asking for 5 cm/s all through the burst and after it.
    let samples = probe.drive_recorded(PUSH, Duration::from_secs(5));
    let fallen_at = samples
        .iter()
        .position(|s| s.diagnostics.is_some_and(|d| d.last_fallback != 0))
        .unwrap_or_else(|| panic!("no fallback reported: {:?}", samples.last()));
    let fallen = samples[fallen_at].diagnostics.expect("diagnostics");
    assert_eq!(fallen.last_fallback, 1, "{fallen:?}");
    assert_eq!(fallen.state, 1, "monitor mode: {fallen:?}");
    let last = samples.last().expect("samples");
    assert_ne!(
        last.state.status & status::SHUTTING_DOWN,
        0,
        "the driver did not end: {last:?}"
    );

    // Before the burst the TCP followed the push...
    let burst_seq = samples[fallen_at].state.seq.saturating_sub(50);
    let before: Vec<_> = samples
        .iter()
        .take_while(|s| s.state.seq <= burst_seq)
        .collect();
    let pushed =
        before.last().expect("states before the burst").position()[1] - samples[0].position()[1];
    assert!(pushed > 0.008, "moved {pushed} m before the burst");
    // ...and from well inside the burst on it stands, while the push is still asked for: no
    // answer reaches the KRC, which then leaves command mode, and the driver commands nothing
    // more.
    let in_burst = samples
        .iter()
        .position(|s| s.state.seq >= samples[fallen_at].state.seq.saturating_sub(20))
        .expect("states in the burst");
    let standing = &samples[in_burst..];
    let moved = farthest(standing, standing[0].position());
    assert!(
        moved < 0.001,
        "the TCP moved {moved} m after the burst began"
    );
    let after = &samples[fallen_at + 1..];
    eprintln!(
        "pushed {pushed:.4} m before the burst, then moved {moved:.6} m over {} states",
        standing.len()
    );
    assert!(
        after.len() > 50,
        "only {} states after the fallback",
        after.len()
    );
    assert!(
        after
            .iter()
            .all(|s| s.state.status & status::HOLDING != 0
                && s.state.tcp_twist.linear == [0.0; 3]),
        "a state after the fallback reports motion: {:?}",
        after
            .iter()
            .find(|s| s.state.status & status::HOLDING == 0 || s.state.tcp_twist.linear != [0.0; 3])
    );

    let ended = stack.wait_for_driver(Duration::from_secs(3));
    let err = ended.driver.expect_err("the driver must fail").to_string();
    assert!(
        err.starts_with("KRC left command mode: communication quality fell below BAD (fault 1)"),
        "{err}"
    );
    assert!(err.contains("quality UNACCEPTABLE"), "{err}");
    let fallbacks = ended.emulator.fallbacks();
    assert_eq!(fallbacks.len(), 1, "{fallbacks:?}");
    assert!(matches!(
        fallbacks[0].reason,
        FallbackReason::QualityTooLow { .. }
    ));
    // The driver lowered its start request before leaving: the fault is acknowledged and the
    // drives are back on, in monitor mode.
    assert!(ended.emulator.drives_powered(), "fault still pending");
    assert!(ended.emulator.counters().dropped_by_fault >= 1);
}

#[test]
fn malformed_datagrams_are_counted_and_ignored_and_the_tcp_does_not_jump() {
    let _slot = realtime();
    let name = instance("malformed");
    let mut probe = Probe::open(&name);
    // One measurement in 50 damaged on the way out.
    let config = KrcConfig {
        faults: FaultConfig {
            corrupt_msr: Schedule::Random { probability: 0.02 },
            seed: 7,
            ..FaultConfig::default()
        },
        ..lenient_config()
    };
    let stack = Stack::start(driver_options(&name), config, 20_000);
    probe.until_commanding();
    // And junk from elsewhere: too short, too long, the right size with a wrong id, and a
    // measurement with a NaN in it (a zero pose otherwise), all while pushing at 5 cm/s.
    let junk = UdpSocket::bind("127.0.0.1:0").expect("junk socket");
    let mut nan = Msr::default().to_bytes().expect("encodes");
    nan[216..220].copy_from_slice(&f32::NAN.to_le_bytes());
    let datagrams: [Vec<u8>; 4] = [
        vec![0x06, 0x20],
        vec![0; 1500],
        vec![0xAB; MSR_SIZE],
        nan.to_vec(),
    ];
    let mut samples = Vec::new();
    for round in 0..5 {
        for d in &datagrams {
            junk.send_to(d, stack.driver_addr).expect("send junk");
        }
        samples.extend(probe.drive_recorded(PUSH, Duration::from_millis(40 + round)));
    }
    samples.extend(probe.drive_recorded(PUSH, Duration::from_millis(200)));
    // The TCP went along the push, state by state, never elsewhere.
    let largest = samples
        .windows(2)
        .map(|p| distance(p[0].position(), p[1].position()))
        .fold(0.0, f64::max);
    eprintln!("largest step between states {largest:.6} m");
    for pair in samples.windows(2) {
        let cycles = pair[1].state.seq.saturating_sub(pair[0].state.seq).max(1) as f64;
        let step = distance(pair[0].position(), pair[1].position());
        assert!(
            step <= 2e-4 * cycles,
            "the TCP jumped {step} m in {cycles} cycle(s): {:?} -> {:?}",
            pair[0].state.tcp_pose,
            pair[1].state.tcp_pose
        );
    }
    let (first, last) = (samples[0].position(), samples[samples.len() - 1].position());
    assert!(last[1] - first[1] > 0.01, "pushed {first:?} -> {last:?}");
    let diagnostics = probe.last_diagnostics.expect("diagnostics");
    assert_eq!(diagnostics.state, 2, "still commanding: {diagnostics:?}");
    let before_stop = stack.snapshot().counters;
    let ended = stack.stop(Duration::from_secs(3));
    let summary = ended.driver.expect("a clean stop");
    let counters = ended.emulator.counters();
    assert!(before_stop.corrupted_sent > 0, "{before_stop:?}");
    // Every damaged datagram was counted, and none was answered. (The emulator runs on for a
    // few cycles after the driver stops; those it damages reach no one.)
    let expected = before_stop.corrupted_sent + 20..=counters.corrupted_sent + 20;
    assert!(
        expected.contains(&summary.malformed),
        "{summary:?} {before_stop:?} {counters:?}"
    );
    assert_eq!(
        counters.malformed, 0,
        "the driver sent a bad datagram: {counters:?}"
    );
    assert!(diagnostics.malformed >= 20, "{diagnostics:?}");
    assert!(
        ended.emulator.fallbacks().is_empty(),
        "{:?}",
        ended.emulator.fallbacks()
    );
}

#[test]
fn without_a_krc_the_driver_gives_up_with_a_clear_message() {
    let name = instance("no-krc");
    let options = DriverOptions {
        timeouts: Timeouts {
            first_measurement: Duration::from_millis(300),
            ..Timeouts::DEFAULT
        },
        ..driver_options(&name)
    };
    let driver = fri_driver::driver::Driver::bind(options).expect("binds");
    let port = driver.local_addr().expect("address").port();
    let err = driver.run(&|| false).expect_err("times out").to_string();
    assert!(err.starts_with("no FRI measurement on 127.0.0.1:"), "{err}");
    assert!(err.contains(&format!("port {port}")), "{err}");
}

#[test]
fn datagrams_that_came_and_were_refused_are_named_when_no_measurement_comes() {
    let name = instance("refused");
    let options = DriverOptions {
        timeouts: Timeouts {
            first_measurement: Duration::from_millis(400),
            ..Timeouts::DEFAULT
        },
        ..driver_options(&name)
    };
    let driver = fri_driver::driver::Driver::bind(options).expect("binds");
    let port = driver.local_addr().expect("address").port();
    let sender = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let from = sender.local_addr().unwrap();
    let noise = std::thread::spawn(move || {
        for _ in 0..3 {
            sender
                .send_to(b"not a measurement", ("127.0.0.1", port))
                .unwrap();
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    let err = driver.run(&|| false).expect_err("times out").to_string();
    noise.join().unwrap();
    assert!(
        err.starts_with("no valid FRI measurement on 127.0.0.1:"),
        "{err}"
    );
    assert!(
        err.contains(&format!(
            "3 datagram(s) arrived and were refused, the latest from {from}: "
        )),
        "{err}"
    );
}

#[test]
fn a_krc_that_never_grants_command_mode_is_named() {
    let _slot = realtime();
    let name = instance("no-grant");
    let options = DriverOptions {
        timeouts: Timeouts {
            command: Duration::from_millis(400),
            ..Timeouts::DEFAULT
        },
        ..driver_options(&name)
    };
    // A KRL program that never gets round to friStart.
    let config = KrcConfig {
        good_cycles_to_command: 1_000_000,
        ..lenient_config()
    };
    let stack = Stack::start(options, config, 20_000);
    let ended = stack.wait_for_driver(Duration::from_secs(3));
    let err = ended.driver.expect_err("times out").to_string();
    assert!(
        err.starts_with("KRC never reached command mode within 0.4 s: quality "),
        "{err}"
    );
    assert!(err.contains("answer rate"), "{err}");
    assert!(
        err.contains("is the KRL program pushstack_fri running"),
        "{err}"
    );
    assert_eq!(ended.emulator.counters().command_entries, 0);
}
