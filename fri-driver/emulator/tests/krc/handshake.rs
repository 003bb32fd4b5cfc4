//! The KRL handshake and the rules for entering and leaving command mode.

use fri_driver::codec::{CmdFlags, ControlMode, InterfaceState, Quality};
use krc_emulator::{FallbackReason, Grant, KrcConfig, Request, Strategy, DRIVES_POWERED};

use crate::remote::{cycle, cycle_with, emulator, enter_command_mode, run, ScriptedRemote};

#[test]
fn mirroring_remote_reaches_command_mode_after_the_good_cycles() {
    let config = KrcConfig::default();
    let needed = config.good_cycles_to_command as usize;
    let mut emu = emulator(config);
    let mut remote = ScriptedRemote::joint_position();

    // Cycle k closes cycle k-1, so the k-th good cycle is judged in measurement k.
    let before = run(&mut emu, &mut remote, needed);
    assert_eq!(before.intf.state, InterfaceState::Monitor);
    assert_eq!(before.intf.quality, Quality::Perfect);
    assert_eq!(Grant::read(&before.krl), Grant::default());

    let msr = cycle(&mut emu, &mut remote, true);
    assert_eq!(msr.intf.state, InterfaceState::Command);
    assert_eq!(
        Grant::read(&msr.krl),
        Grant {
            strategy: 10,
            started: true,
            fault_code: 0
        }
    );
    assert_eq!(msr.robot.control_mode(), Some(ControlMode::JointPosition));
    assert_eq!(msr.robot.power, DRIVES_POWERED);
    assert_eq!(emu.counters().command_entries, 1);
    assert!(emu.fallbacks().is_empty());
}

#[test]
fn no_start_request_keeps_monitor_mode() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    remote.request.start = false;
    let msr = run(&mut emu, &mut remote, 100);
    assert_eq!(msr.intf.state, InterfaceState::Monitor);
    assert_eq!(msr.intf.quality, Quality::Perfect);
}

#[test]
fn stop_request_returns_to_monitor_without_a_fault() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    enter_command_mode(&mut emu, &mut remote);
    remote.request.start = false;
    cycle(&mut emu, &mut remote, true);
    let msr = cycle(&mut emu, &mut remote, true);
    assert_eq!(msr.intf.state, InterfaceState::Monitor);
    assert!(!Grant::read(&msr.krl).started);
    assert_eq!(msr.robot.power, DRIVES_POWERED);
    assert!(emu.fallbacks().is_empty());
}

#[test]
fn unmirrored_setpoint_on_entry_is_rejected() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    let first = cycle(&mut emu, &mut remote, true);
    let mut off = first.joint_setpoint();
    off[2] += 0.01;
    remote.joints = Some(off);

    let msr = run(&mut emu, &mut remote, 40);
    assert_eq!(msr.intf.state, InterfaceState::Monitor);
    let fallback = emu.last_fallback().expect("entry refused");
    assert!(matches!(
        fallback.reason,
        FallbackReason::UnmirroredJointSetpoint { joint: 3, .. }
    ));
    assert!(fallback.reason.to_string().contains("interpolation error"));
    assert_eq!(msr.robot.power, 0, "drives stopped");
    assert_eq!(msr.robot.error, fallback.reason.code());
    assert_eq!(Grant::read(&msr.krl).fault_code, fallback.reason.code());
    // The refusal is latched: one fault, not one per cycle.
    assert_eq!(emu.fallbacks().len(), 1);
}

#[test]
fn mirroring_cmd_jnt_pos_without_the_fri_offset_is_rejected() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    let start = enter_command_mode(&mut emu, &mut remote);
    // Move joint 1 away, then stop: the FRI offset is now nonzero.
    let mut q = start.joint_setpoint();
    for _ in 0..50 {
        q[0] += 0.001;
        remote.joints = Some(q);
        cycle(&mut emu, &mut remote, true);
    }
    remote.request.start = false;
    remote.joints = None;
    let msr = run(&mut emu, &mut remote, 3);
    assert_eq!(msr.intf.state, InterfaceState::Monitor);
    assert!(msr.cmd_jnt_pos_fri_offset[0] > 0.04);

    // A remote that echoes only cmdJntPos asks for a jump back to the start pose.
    remote.request.start = true;
    for _ in 0..30 {
        cycle_with(&mut emu, &mut remote, |msr, cmd| {
            cmd.jnt_pos = msr.cmd_jnt_pos
        });
    }
    let fallback = emu.last_fallback().expect("entry refused");
    assert!(matches!(
        fallback.reason,
        FallbackReason::UnmirroredJointSetpoint { joint: 1, .. }
    ));
}

#[test]
fn lowering_the_start_flag_acknowledges_a_fault() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    remote.request.strategy = 30;
    let msr = run(&mut emu, &mut remote, 30);
    assert!(matches!(
        emu.last_fallback().map(|f| f.reason),
        Some(FallbackReason::UnsupportedStrategy { requested: 30 })
    ));
    assert_eq!(msr.robot.power, 0);

    remote.request = Request {
        strategy: 10,
        start: false,
    };
    let msr = run(&mut emu, &mut remote, 2);
    assert_eq!(msr.robot.power, DRIVES_POWERED);
    assert_eq!(msr.robot.error, 0);
    assert_eq!(Grant::read(&msr.krl).fault_code, 0);

    remote.request.start = true;
    let msr = enter_command_mode(&mut emu, &mut remote);
    assert_eq!(Grant::read(&msr.krl).strategy, 10);
}

#[test]
fn flags_must_fit_the_strategy() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    remote.flags = CmdFlags::JNTPOS | CmdFlags::JNTVEL;
    run(&mut emu, &mut remote, 30);
    assert!(matches!(
        emu.last_fallback().map(|f| f.reason),
        Some(FallbackReason::UnsuitableCmdFlags {
            strategy: Strategy::JointPosition,
            ..
        })
    ));
}

#[test]
fn changing_cmd_flags_in_command_mode_falls_back() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    enter_command_mode(&mut emu, &mut remote);
    run(&mut emu, &mut remote, 10);
    remote.flags = CmdFlags::JOINT_IMPEDANCE;
    cycle(&mut emu, &mut remote, true);
    let msr = cycle(&mut emu, &mut remote, true);

    assert_eq!(msr.intf.state, InterfaceState::Monitor);
    let fallback = emu.last_fallback().expect("fallback");
    assert_eq!(
        fallback.reason,
        FallbackReason::CmdFlagsChanged {
            from: CmdFlags::JOINT_POSITION,
            to: CmdFlags::JOINT_IMPEDANCE,
        }
    );
    assert_eq!(
        fallback.reason.to_string(),
        "FRI cmdFlags changed in command mode from 0x0001 to 0x0035: flags may only change \
         in monitor mode; drives stopped"
    );
    assert_eq!(msr.robot.power, 0);
}

#[test]
fn changing_the_strategy_in_command_mode_falls_back() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    enter_command_mode(&mut emu, &mut remote);
    remote.request.strategy = 20;
    run(&mut emu, &mut remote, 2);
    assert_eq!(
        emu.last_fallback().map(|f| f.reason),
        Some(FallbackReason::StrategyChanged { from: 10, to: 20 })
    );
    assert_eq!(emu.strategy(), Strategy::JointPosition);
}

#[test]
fn cartesian_remote_mirroring_the_frame_enters_cartesian_mode() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::new(Strategy::CartesianImpedance);
    let msr = enter_command_mode(&mut emu, &mut remote);
    assert_eq!(Grant::read(&msr.krl).strategy, 20);
    assert_eq!(
        msr.robot.control_mode(),
        Some(ControlMode::CartesianImpedance)
    );
}

#[test]
fn cartesian_remote_with_a_wrong_frame_is_rejected() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::new(Strategy::CartesianImpedance);
    let first = cycle(&mut emu, &mut remote, true);
    let mut frame = first.msr_cart_frame();
    frame.translation.vector.z += 0.01;
    remote.frame = Some(frame);
    run(&mut emu, &mut remote, 30);
    match emu.last_fallback().map(|f| f.reason) {
        Some(FallbackReason::UnmirroredCartesianFrame {
            position_error_m, ..
        }) => assert!((position_error_m - 0.01).abs() < 1e-5),
        other => panic!("unexpected {other:?}"),
    }
}
