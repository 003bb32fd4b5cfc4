//! Sequence counters, statistics and the handling of datagrams that are not answers.

use fri_driver::codec::{Cmd, InterfaceState, Msr, Quality, CMD_SIZE};
use krc_emulator::{KrcConfig, RejectedCommand, STATS_WINDOW};

use crate::remote::{cycle, emulator, enter_command_mode, next_time, ScriptedRemote, LATENCY_S};

#[test]
fn sequence_counters_follow_the_spec() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    remote.seq = 65_530;
    let first = cycle(&mut emu, &mut remote, true);
    assert_eq!(first.header.send_seq_count, 1);
    assert_eq!(first.header.refl_seq_count, 0, "nothing received yet");
    let mut previous = first;
    for _ in 0..20 {
        let msr = cycle(&mut emu, &mut remote, true);
        assert_eq!(
            msr.header.send_seq_count,
            previous.header.send_seq_count.wrapping_add(1)
        );
        // The remote's counter, one packet behind, across its wrap.
        assert_eq!(msr.header.refl_seq_count, remote.seq.wrapping_sub(1));
        previous = msr;
    }
    assert!(remote.seq < 100, "the remote's counter wrapped");
}

#[test]
fn statistics_match_a_known_answer_pattern() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    remote.request.start = false;
    // Every fourth measurement goes unanswered.
    let mut last = None;
    for k in 0..=200 {
        last = Some(cycle(&mut emu, &mut remote, k % 4 != 3));
    }
    let msr = last.expect("ran");
    // Measurement 200 covers cycles 100..=199, of which 25 were missed; 50 since the start.
    let stat = msr.intf.stat;
    assert_eq!(STATS_WINDOW, 100);
    assert_eq!(stat.answer_rate, 0.75);
    assert_eq!(stat.miss_rate, 0.25);
    assert_eq!(stat.miss_counter, 50);
    assert!((f64::from(stat.latency) - LATENCY_S).abs() < 1e-9);
    assert!(f64::from(stat.jitter).abs() < 1e-9);
    assert_eq!(stat, emu.statistics());
    assert_eq!(msr.intf.quality, Quality::Unacceptable);
}

#[test]
fn jitter_is_the_mean_latency_change() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    let mut msr = None;
    for k in 0..=100 {
        let t = next_time(&emu);
        let m = emu.make_measurement(t);
        let latency = if k % 2 == 0 { 0.0001 } else { 0.0003 };
        let bytes = remote.answer_bytes(&m);
        emu.receive_command(&bytes, t + latency).expect("accepted");
        msr = Some(m);
    }
    let stat = msr.expect("ran").intf.stat;
    assert!((f64::from(stat.jitter) - 0.0002).abs() < 1e-8);
    assert!((f64::from(stat.latency) - 0.0002).abs() < 1e-8);
    assert_eq!(stat.answer_rate, 1.0);
    // 0.2 cycles of jitter is too much for PERFECT (0.1), fine for OK (0.25).
    assert_eq!(emu.quality(), Quality::Ok);
}

fn garbage(msr: &Msr, remote: &mut ScriptedRemote) -> Vec<Vec<u8>> {
    let valid = remote.answer_bytes(msr);
    let mut wrong_id = valid;
    wrong_id[6] = 0x06;
    wrong_id[7] = 0x20;
    let mut nan = valid;
    nan[144..148].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut oversized = valid.to_vec();
    oversized.push(0);
    vec![
        valid[..CMD_SIZE - 1].to_vec(),
        valid[..8].to_vec(),
        Vec::new(),
        wrong_id.to_vec(),
        nan.to_vec(),
        oversized,
        msr.to_bytes().expect("encodes").to_vec(),
    ]
}

#[test]
fn malformed_and_truncated_datagrams_are_counted_and_ignored() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    enter_command_mode(&mut emu, &mut remote);
    let answers_before = emu.counters().answers;
    let mut rejected = 0;
    for _ in 0..50 {
        let t = next_time(&emu);
        let msr = emu.make_measurement(t);
        for bad in garbage(&msr, &mut remote) {
            let result = emu.receive_command(&bad, t + LATENCY_S / 2.0);
            assert!(matches!(result, Err(RejectedCommand::Malformed(_))));
            rejected += 1;
        }
        let good = remote.answer_bytes(&msr);
        emu.receive_command(&good, t + LATENCY_S)
            .expect("valid answer");
    }
    let c = emu.counters();
    assert_eq!(c.malformed, rejected);
    assert_eq!(c.answers - answers_before, 50);
    assert_eq!(emu.state(), InterfaceState::Command);
    assert_eq!(emu.quality(), Quality::Perfect);
    assert!(emu.fallbacks().is_empty());
}

#[test]
fn a_malformed_answer_is_a_miss() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    remote.request.start = false;
    for _ in 0..10 {
        let t = next_time(&emu);
        let msr = emu.make_measurement(t);
        let bytes = remote.answer_bytes(&msr);
        let _ = emu.receive_command(&bytes[..100], t + LATENCY_S);
    }
    let msr = emu.make_measurement(next_time(&emu));
    assert_eq!(msr.intf.stat.miss_counter, 10);
    assert_eq!(emu.counters().malformed, 10);
}

#[test]
fn duplicate_and_stale_answers_are_ignored() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    let early = remote.answer(&Msr::default()).to_bytes().expect("encodes");
    assert!(matches!(
        emu.receive_command(&early, 0.0),
        Err(RejectedCommand::NotAwaited { .. })
    ));

    let first = emu.make_measurement(0.0);
    let answer = remote.answer_bytes(&first);
    emu.receive_command(&answer, LATENCY_S).expect("accepted");
    assert!(matches!(
        emu.receive_command(&answer, 2.0 * LATENCY_S),
        Err(RejectedCommand::NotAwaited { refl_seq_count: 1 })
    ));
    let _second = emu.make_measurement(0.001);
    let stale: [u8; CMD_SIZE] = {
        let mut cmd: Cmd = remote.answer(&first);
        cmd.header.refl_seq_count = first.header.send_seq_count;
        cmd.to_bytes().expect("encodes")
    };
    assert!(matches!(
        emu.receive_command(&stale, 0.0012),
        Err(RejectedCommand::NotAwaited { refl_seq_count: 1 })
    ));
    assert_eq!(emu.counters().not_awaited, 3);
    assert_eq!(emu.counters().answers, 1);
}
