//! The emulator in an environment: the wrench reported with a pose is the one for that pose,
//! and latencies count from the actual send.

use fri_driver::codec::Msr;
use fri_driver::lwr::{forward_kinematics, JointVector};
use krc_emulator::KrcConfig;

use crate::remote::{emulator, enter_command_mode, next_time, ScriptedRemote, LATENCY_S};

#[test]
fn the_environment_sees_the_moved_arm_and_its_wrench_is_reported_with_it() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    let start = enter_command_mode(&mut emu, &mut remote);
    // Command joint 1 forward by 1 mrad.
    let mut target = start.joint_setpoint();
    target[0] += 1e-3;
    remote.joints = Some(target);
    let t = next_time(&emu);
    let msr = emu.make_measurement(t);
    emu.receive_command(&remote.answer_bytes(&msr), t + LATENCY_S)
        .expect("accepted");

    let mut seen = None;
    let msr: Msr = emu.make_measurement_in(next_time(&emu), |q| {
        seen = Some(*q);
        // A push up along base z proportional to the joint that moved.
        Some([0.0, 0.0, 1000.0 * q[0], 0.0, 0.0, 0.0])
    });
    let q = seen.expect("the environment was asked");
    assert_eq!(
        q,
        emu.joint_positions(),
        "the environment sees the moved arm"
    );
    assert!((q[0] - f64::from(target[0])).abs() < 1e-6, "{q:?}");
    // Flange frame: the reported force is the base-frame push turned into the flange.
    let flange = forward_kinematics(&JointVector::from(q));
    let f = msr.est_ext_tcp_ft_natural();
    let in_base = flange.rotation * nalgebra::Vector3::new(f[0], f[1], f[2]);
    assert!((in_base.z - 1000.0 * q[0]).abs() < 1e-3, "{in_base:?}");

    // An unreportable wrench keeps the last one.
    let msr = emu.make_measurement_in(next_time(&emu), |_| Some([f64::NAN; 6]));
    let again = msr.est_ext_tcp_ft_natural();
    let in_base_again = flange.rotation * nalgebra::Vector3::new(again[0], again[1], again[2]);
    assert!((in_base_again.z - in_base.z).abs() < 1e-3);
}

#[test]
fn latency_counts_from_the_send() {
    let mut emu = emulator(KrcConfig::default());
    let mut remote = ScriptedRemote::joint_position();
    let t = next_time(&emu);
    let msr = emu.make_measurement(t);
    // 0.4 ms went into work before the measurement left.
    emu.mark_sent(t + 0.0004);
    emu.receive_command(&remote.answer_bytes(&msr), t + 0.0005)
        .expect("accepted");
    emu.make_measurement(next_time(&emu));
    let latency = emu.last_answer_latency_s().expect("answered");
    assert!((latency - 0.0001).abs() < 1e-9, "{latency}");
    // A send time before the measurement's own changes nothing.
    let t = next_time(&emu);
    let msr = emu.make_measurement(t);
    emu.mark_sent(t - 1.0);
    emu.receive_command(&remote.answer_bytes(&msr), t + 0.0002)
        .expect("accepted");
    emu.make_measurement(next_time(&emu));
    assert!((emu.last_answer_latency_s().expect("answered") - 0.0002).abs() < 1e-9);
    // A missed answer has no latency.
    emu.make_measurement(next_time(&emu));
    assert_eq!(emu.last_answer_latency_s(), None);
}
