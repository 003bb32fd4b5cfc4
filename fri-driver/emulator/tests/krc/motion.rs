//! The emulated arm: following joint and Cartesian commands, limits and the reported
//! kinematics and wrench.

use fri_driver::codec::{InterfaceState, Msr};
use fri_driver::lwr::{
    forward_kinematics, jacobian, JointVector, Twist, JOINT_LIMITS_RAD, JOINT_SPEED_LIMITS_RAD_S,
};
use krc_emulator::{FallbackReason, KrcConfig, Strategy, TcpWrenchFrame};
use nalgebra::Vector3;

use crate::remote::{cycle, emulator, enter_command_mode, next_time, ScriptedRemote};

fn joints(msr: &Msr) -> JointVector {
    JointVector::from(msr.msr_jnt_pos.map(f64::from))
}

/// Largest per-joint speed between two measurements, as a fraction of the joint's cap.
fn speed_fraction(a: &Msr, b: &Msr, dt: f64) -> f64 {
    (joints(b) - joints(a))
        .iter()
        .zip(JOINT_SPEED_LIMITS_RAD_S)
        .map(|(d, cap)| d.abs() / dt / cap)
        .fold(0.0, f64::max)
}

#[test]
fn joints_follow_a_commanded_trajectory_within_the_speed_caps() {
    let mut emu = emulator(KrcConfig::default());
    let dt = emu.config().cycle_time_s();
    let mut remote = ScriptedRemote::joint_position();
    let start = enter_command_mode(&mut emu, &mut remote);
    let q0 = joints(&start);

    // Each joint swings at 90 % of its speed cap at the peak.
    let omega = 2.0 * std::f64::consts::PI;
    let target = |k: usize| -> [f32; 7] {
        let t = k as f64 * dt;
        std::array::from_fn(|i| {
            let amplitude = 0.9 * JOINT_SPEED_LIMITS_RAD_S[i] / omega;
            (q0[i] + amplitude * (omega * t).sin()) as f32
        })
    };
    let mut previous = start;
    let mut worst = 0.0f64;
    for k in 0..600 {
        remote.joints = Some(target(k));
        let msr = cycle(&mut emu, &mut remote, true);
        if k > 0 {
            // Measured now: the command sent one cycle ago.
            let expected = target(k - 1);
            for (i, (measured, wanted)) in msr.msr_jnt_pos.iter().zip(expected).enumerate() {
                assert!((measured - wanted).abs() < 1e-5, "cycle {k} joint {i}");
            }
        }
        worst = worst.max(speed_fraction(&previous, &msr, dt));
        previous = msr;
    }
    assert!(emu.fallbacks().is_empty(), "{:?}", emu.last_fallback());
    assert!(worst > 0.85 && worst <= 1.0, "peak speed fraction {worst}");
}

#[test]
fn a_command_beyond_the_speed_cap_stops_the_robot() {
    let mut emu = emulator(KrcConfig::default());
    let dt = emu.config().cycle_time_s();
    let mut remote = ScriptedRemote::joint_position();
    let start = enter_command_mode(&mut emu, &mut remote);
    let mut q = start.joint_setpoint();
    q[4] += (2.0 * JOINT_SPEED_LIMITS_RAD_S[4] * dt) as f32;
    remote.joints = Some(q);
    cycle(&mut emu, &mut remote, true);
    let msr = cycle(&mut emu, &mut remote, true);

    assert_eq!(msr.intf.state, InterfaceState::Monitor);
    match emu.last_fallback().map(|f| f.reason) {
        Some(FallbackReason::JointSpeed {
            joint: 5,
            speed_rad_s,
            cap_rad_s,
        }) => assert!((speed_rad_s / cap_rad_s - 2.0).abs() < 1e-3),
        other => panic!("unexpected {other:?}"),
    }
    assert_eq!(msr.msr_jnt_pos, start.msr_jnt_pos, "the arm did not move");
}

#[test]
fn a_joint_limit_violating_command_stops_the_robot() {
    let mut initial = KrcConfig::default().initial_joints;
    initial[0] = JOINT_LIMITS_RAD[0] - 0.005;
    let mut emu = emulator(KrcConfig {
        initial_joints: initial,
        ..KrcConfig::default()
    });
    let mut remote = ScriptedRemote::joint_position();
    let start = enter_command_mode(&mut emu, &mut remote);
    let mut q = start.joint_setpoint();
    let mut last = start;
    for _ in 0..20 {
        q[0] += 0.001;
        remote.joints = Some(q);
        last = cycle(&mut emu, &mut remote, true);
        if last.intf.state == InterfaceState::Monitor {
            break;
        }
    }
    let fallback = emu.last_fallback().expect("limit fault");
    match fallback.reason {
        FallbackReason::JointLimit {
            joint: 1,
            commanded_rad,
            limit_rad,
        } => {
            assert!(commanded_rad > limit_rad);
            assert_eq!(limit_rad, JOINT_LIMITS_RAD[0]);
        }
        other => panic!("unexpected {other:?}"),
    }
    assert!(fallback
        .reason
        .to_string()
        .contains("position limit of joint 1"));
    assert_eq!(last.robot.power, 0);
    let stopped_at = last.msr_jnt_pos;
    assert!(f64::from(stopped_at[0]) <= JOINT_LIMITS_RAD[0]);
    // Stopped: further commands are ignored until the fault is acknowledged.
    for _ in 0..5 {
        q[0] += 0.001;
        remote.joints = Some(q);
        assert_eq!(cycle(&mut emu, &mut remote, true).msr_jnt_pos, stopped_at);
    }
}

#[test]
fn cartesian_target_is_reached_within_the_speed_caps() {
    let mut emu = emulator(KrcConfig {
        strategy: Strategy::CartesianImpedance,
        ..KrcConfig::default()
    });
    let dt = emu.config().cycle_time_s();
    let mut remote = ScriptedRemote::new(Strategy::CartesianImpedance);
    let start = enter_command_mode(&mut emu, &mut remote);
    let mut target = start.msr_cart_frame();
    target.translation.vector += Vector3::new(0.10, -0.05, 0.05);
    remote.frame = Some(target);

    // Speeds from the emulator's own f64 joints: the wire's f32 rounding alone is worth
    // 1e-4 of a cap at 1 ms.
    let mut previous = JointVector::from(emu.joint_positions());
    let mut worst = 0.0f64;
    let mut last = start;
    for _ in 0..400 {
        last = cycle(&mut emu, &mut remote, true);
        let q = JointVector::from(emu.joint_positions());
        let fraction = (q - previous)
            .iter()
            .zip(JOINT_SPEED_LIMITS_RAD_S)
            .map(|(d, cap)| d.abs() / dt / cap)
            .fold(0.0, f64::max);
        worst = worst.max(fraction);
        previous = q;
    }
    assert!(emu.fallbacks().is_empty(), "{:?}", emu.last_fallback());
    let reached = last.msr_cart_frame();
    let position_error = (reached.translation.vector - target.translation.vector).norm();
    let rotation_error = (reached.rotation * target.rotation.inverse()).angle();
    assert!(position_error < 1e-5, "position error {position_error}");
    assert!(rotation_error < 1e-4, "rotation error {rotation_error}");
    // A 12 cm move in 0.4 s needs speed, and the caps held it back.
    assert!(
        worst > 0.9 && worst <= 1.0 + 1e-9,
        "peak speed fraction {worst}"
    );
}

#[test]
fn reported_kinematics_match_the_model() {
    let mut emu = emulator(KrcConfig::default());
    let msr = emu.make_measurement(0.0);
    let q = joints(&msr);
    let j = jacobian(&q);
    assert!((msr.jacobian_natural() - j).amax() < 1e-6);
    // Wire rows are X Y Z Rz Ry Rx: wire row 3 is the model's wz row.
    for c in 0..7 {
        assert!((f64::from(msr.jacobian[3 * 7 + c]) - j[(5, c)]).abs() < 1e-6);
    }
    let fk = forward_kinematics(&q);
    assert!((msr.msr_cart_frame().translation.vector - fk.translation.vector).norm() < 1e-6);
    assert_eq!(msr.joint_setpoint(), msr.msr_jnt_pos);
}

#[test]
fn external_wrench_maps_through_the_jacobian_transpose() {
    let wrench = [10.0, -5.0, 20.0, 1.0, 2.0, -0.5];
    for frame in [TcpWrenchFrame::Base, TcpWrenchFrame::Flange] {
        let mut emu = emulator(KrcConfig {
            tcp_wrench_frame: frame,
            ..KrcConfig::default()
        });
        emu.set_external_wrench(wrench).expect("valid wrench");
        let msr = emu.make_measurement(next_time(&emu));
        let q = joints(&msr);
        let torques = jacobian(&q).transpose() * Twist::from(wrench);
        for i in 0..7 {
            assert!((f64::from(msr.est_ext_jnt_trq[i]) - torques[i]).abs() < 1e-4);
        }
        let reported = msr.est_ext_tcp_ft_natural();
        let expected = match frame {
            TcpWrenchFrame::Base => wrench,
            TcpWrenchFrame::Flange => {
                let r = forward_kinematics(&q).rotation.inverse();
                let f = r * Vector3::new(wrench[0], wrench[1], wrench[2]);
                let t = r * Vector3::new(wrench[3], wrench[4], wrench[5]);
                [f.x, f.y, f.z, t.x, t.y, t.z]
            }
        };
        for i in 0..6 {
            assert!((reported[i] - expected[i]).abs() < 1e-4, "{frame:?} {i}");
        }
        // Wire order is Fx Fy Fz Tz Ty Tx.
        assert!((f64::from(msr.est_ext_tcp_ft[3]) - expected[5]).abs() < 1e-4);
    }
}

#[test]
fn invalid_wrenches_are_refused() {
    let mut emu = emulator(KrcConfig::default());
    assert!(emu
        .set_external_wrench([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])
        .is_err());
    assert!(emu
        .set_external_wrench([0.0, 0.0, 1e9, 0.0, 0.0, 0.0])
        .is_err());
    let msr = emu.make_measurement(0.0);
    assert_eq!(msr.est_ext_tcp_ft, [0.0; 6]);
}
