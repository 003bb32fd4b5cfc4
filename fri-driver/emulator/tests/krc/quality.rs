//! Quality levels and the fallback they cause.

use fri_driver::codec::{InterfaceState, Quality};
use krc_emulator::{FallbackReason, FaultConfig, KrcConfig, RejectedCommand, Schedule};

use crate::remote::{
    cycle, emulator, enter_command_mode, next_time, run, ScriptedRemote, LATENCY_S,
};

fn with_faults(faults: FaultConfig) -> KrcConfig {
    KrcConfig {
        faults,
        ..KrcConfig::default()
    }
}

#[test]
fn drop_burst_degrades_quality_and_falls_back() {
    let mut emu = emulator(with_faults(FaultConfig {
        drop_answers: Schedule::Burst {
            start_cycle: 100,
            count: 10,
        },
        ..FaultConfig::default()
    }));
    let mut remote = ScriptedRemote::joint_position();
    enter_command_mode(&mut emu, &mut remote);
    while emu.cycle() <= 100 {
        cycle(&mut emu, &mut remote, true);
    }

    // Measurement k judges the answer to k-1: the first loss shows in measurement 101.
    let qualities: Vec<(Quality, InterfaceState)> = (0..4)
        .map(|_| {
            let msr = cycle(&mut emu, &mut remote, true);
            (msr.intf.quality, msr.intf.state)
        })
        .collect();
    assert_eq!(
        qualities,
        [
            (Quality::Ok, InterfaceState::Command),
            (Quality::Bad, InterfaceState::Command),
            (Quality::Bad, InterfaceState::Command),
            (Quality::Unacceptable, InterfaceState::Monitor),
        ]
    );
    let fallback = *emu.last_fallback().expect("fallback");
    assert_eq!(
        fallback.reason,
        FallbackReason::QualityTooLow {
            quality: Quality::Unacceptable
        }
    );
    assert_eq!(fallback.cycle, 104);
    assert_eq!(
        fallback.reason.to_string(),
        "FRI communication quality UNACCEPTABLE is below BAD: command mode aborted, drives stopped"
    );

    let msr = run(&mut emu, &mut remote, 20);
    assert_eq!(emu.counters().dropped_by_fault, 10);
    assert_eq!(msr.intf.stat.miss_counter, 10);
    // Still faulted: the remote has not lowered its start flag.
    assert_eq!(msr.robot.power, 0);
    assert_eq!(emu.fallbacks().len(), 1);
}

#[test]
fn a_single_dropout_is_bridged_by_extrapolation() {
    let mut emu = emulator(with_faults(FaultConfig {
        drop_answers: Schedule::Burst {
            start_cycle: 60,
            count: 1,
        },
        ..FaultConfig::default()
    }));
    let mut remote = ScriptedRemote::joint_position();
    let start = enter_command_mode(&mut emu, &mut remote);
    let mut q = start.joint_setpoint();
    let step = 0.001f32;
    for _ in 0..60 {
        q[1] += step;
        remote.joints = Some(q);
        cycle(&mut emu, &mut remote, true);
    }
    // The last command is applied by the next measurement.
    emu.make_measurement(next_time(&emu));
    assert!(emu.fallbacks().is_empty(), "{:?}", emu.last_fallback());
    assert_eq!(emu.state(), InterfaceState::Command);
    assert_eq!(emu.counters().dropped_by_fault, 1);
    // The lost command was replaced by one at the same velocity: no gap in the motion.
    let commanded = f64::from(q[1]);
    assert!((emu.joint_setpoint()[1] - commanded).abs() < 1e-5);
}

#[test]
fn high_latency_lowers_quality_and_prevents_command_mode() {
    // 0.2 ms scripted + 0.5 ms added = 0.7 cycles: above OK's 0.6, within BAD's 0.9.
    let mut emu = emulator(with_faults(FaultConfig {
        added_latency_s: 0.0005,
        ..FaultConfig::default()
    }));
    let mut remote = ScriptedRemote::joint_position();
    let msr = run(&mut emu, &mut remote, 100);
    assert_eq!(msr.intf.quality, Quality::Bad);
    assert_eq!(msr.intf.state, InterfaceState::Monitor);
    assert!((f64::from(msr.intf.stat.latency) - (LATENCY_S + 0.0005)).abs() < 1e-7);
}

#[test]
fn answers_later_than_one_cycle_are_misses() {
    let mut emu = emulator(with_faults(FaultConfig {
        added_latency_s: 0.001,
        ..FaultConfig::default()
    }));
    let mut remote = ScriptedRemote::joint_position();
    let msr = emu.make_measurement(0.0);
    let bytes = remote.answer_bytes(&msr);
    assert!(matches!(
        emu.receive_command(&bytes, LATENCY_S),
        Err(RejectedCommand::TooLate { .. })
    ));
    let msr = run(&mut emu, &mut remote, 50);
    assert_eq!(msr.intf.quality, Quality::Unacceptable);
    assert_eq!(emu.counters().too_late, 51);
    assert_eq!(msr.intf.stat.answer_rate, 0.0);
}

#[test]
fn latency_jitter_is_reported() {
    let mut emu = emulator(with_faults(FaultConfig {
        latency_jitter_s: 0.0004,
        seed: 7,
        ..FaultConfig::default()
    }));
    let mut remote = ScriptedRemote::joint_position();
    let msr = run(&mut emu, &mut remote, 200);
    // Uniform jitter of width w: mean |difference| of two samples is w / 3.
    let jitter = f64::from(msr.intf.stat.jitter);
    assert!((jitter - 0.0004 / 3.0).abs() < 0.00004, "jitter {jitter}");
    assert_eq!(msr.intf.quality, Quality::Ok);
}
