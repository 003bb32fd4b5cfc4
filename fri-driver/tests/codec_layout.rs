//! Byte-level checks of the codec against the FRI 1.x offset table.
//!
//! The expected bytes are written with literal offsets copied from the protocol's offset
//! table, independently of `fri_driver::codec::layout`, so a wrong constant there shows up.

use fri_driver::codec::layout::{cmd as cmd_layout, msr as msr_layout, Field};
use fri_driver::codec::{
    Cmd, CmdFlags, CodecError, ControlMode, DatagramKind, FieldRef, Header, InterfaceInfo,
    InterfaceState, KrlBoolIndexError, KrlData, Msr, Quality, RobotInfo, Statistics, CMD_SIZE,
    MSR_SIZE,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn put_u16(b: &mut [u8], off: usize, v: u16) {
    b[off..off + 2].copy_from_slice(&v.to_le_bytes());
}
fn put_u32(b: &mut [u8], off: usize, v: u32) {
    b[off..off + 4].copy_from_slice(&v.to_le_bytes());
}
fn put_i32(b: &mut [u8], off: usize, v: i32) {
    b[off..off + 4].copy_from_slice(&v.to_le_bytes());
}
fn put_f32(b: &mut [u8], off: usize, v: f32) {
    b[off..off + 4].copy_from_slice(&v.to_le_bytes());
}

/// A value unique to the float at byte offset `off`, exact in f32.
fn fval(off: usize) -> f32 {
    off as f32 + 0.25
}
/// A value unique to the int at byte offset `off`, negative to exercise the sign.
fn ival(off: usize) -> i32 {
    -(off as i32) * 1000 - 7
}

/// Fills `n` floats starting at `off` with their `fval`s.
fn put_f32s(b: &mut [u8], off: usize, n: usize) {
    for i in 0..n {
        put_f32(b, off + 4 * i, fval(off + 4 * i));
    }
}
/// The array a decoder must produce for `put_f32s(.., off, N)`.
fn fvals<const N: usize>(off: usize) -> [f32; N] {
    std::array::from_fn(|i| fval(off + 4 * i))
}

const BOOLS: u16 = 0b1000_0000_0000_0101;

fn put_header_krl(b: &mut [u8], size: u16, id: u16) {
    put_u16(b, 0, 0x1234);
    put_u16(b, 2, 0xABCD);
    put_u16(b, 4, size);
    put_u16(b, 6, id);
    put_f32s(b, 8, 16);
    for i in 0..16 {
        put_i32(b, 72 + 4 * i, ival(72 + 4 * i));
    }
    put_u16(b, 136, BOOLS);
}

fn expected_header_krl() -> (Header, KrlData) {
    (
        Header {
            send_seq_count: 0x1234,
            refl_seq_count: 0xABCD,
        },
        KrlData {
            real: fvals(8),
            int: std::array::from_fn(|i| ival(72 + 4 * i)),
            bools: BOOLS,
        },
    )
}

fn hand_msr() -> [u8; 916] {
    let mut b = [0u8; 916];
    put_header_krl(&mut b, 916, 0x2006);
    put_f32(&mut b, 140, fval(140));
    put_u16(&mut b, 144, 2); // command
    put_u16(&mut b, 146, 1); // bad
    put_f32s(&mut b, 148, 3);
    put_f32s(&mut b, 160, 4);
    put_u32(&mut b, 176, 0xDEAD_BEEF);
    put_u16(&mut b, 180, 0x007F);
    put_u16(&mut b, 182, 3);
    put_u16(&mut b, 184, 0x1111);
    put_u16(&mut b, 186, 0x2222);
    for (off, n) in [
        (188, 7),
        (216, 7),
        (244, 12),
        (292, 7),
        (320, 7),
        (348, 12),
        (396, 12),
        (444, 7),
        (472, 7),
        (500, 6),
        (524, 42),
        (692, 49),
        (888, 7),
    ] {
        put_f32s(&mut b, off, n);
    }
    b
}

fn expected_msr() -> Msr {
    let (header, krl) = expected_header_krl();
    Msr {
        header,
        krl,
        intf: InterfaceInfo {
            timestamp: fval(140),
            state: InterfaceState::Command,
            quality: Quality::Bad,
            desired_msr_sample_time: fval(148),
            desired_cmd_sample_time: fval(152),
            safety_limits: fval(156),
            stat: Statistics {
                answer_rate: fval(160),
                latency: fval(164),
                jitter: fval(168),
                miss_rate: fval(172),
                miss_counter: 0xDEAD_BEEF,
            },
        },
        robot: RobotInfo {
            power: 0x007F,
            control: 3,
            error: 0x1111,
            warning: 0x2222,
            temperature: fvals(188),
        },
        msr_jnt_pos: fvals(216),
        msr_cart_pos: fvals(244),
        cmd_jnt_pos: fvals(292),
        cmd_jnt_pos_fri_offset: fvals(320),
        cmd_cart_pos: fvals(348),
        cmd_cart_pos_fri_offset: fvals(396),
        msr_jnt_trq: fvals(444),
        est_ext_jnt_trq: fvals(472),
        est_ext_tcp_ft: fvals(500),
        jacobian: fvals(524),
        mass_matrix: fvals(692),
        gravity: fvals(888),
    }
}

fn hand_cmd() -> [u8; 376] {
    let mut b = [0u8; 376];
    put_header_krl(&mut b, 376, 0x1005);
    put_u32(&mut b, 140, 0x3535);
    for (off, n) in [
        (144, 7),
        (172, 12),
        (220, 7),
        (248, 6),
        (272, 7),
        (300, 7),
        (328, 6),
        (352, 6),
    ] {
        put_f32s(&mut b, off, n);
    }
    b
}

fn expected_cmd() -> Cmd {
    let (header, krl) = expected_header_krl();
    Cmd {
        header,
        krl,
        cmd_flags: CmdFlags(0x3535),
        jnt_pos: fvals(144),
        cart_pos: fvals(172),
        add_jnt_trq: fvals(220),
        add_tcp_ft: fvals(248),
        jnt_stiffness: fvals(272),
        jnt_damping: fvals(300),
        cart_stiffness: fvals(328),
        cart_damping: fvals(352),
    }
}

// ---- layout table ----

fn assert_tiles(fields: &[Field], size: usize) {
    assert_eq!(fields[0].offset, 0);
    for pair in fields.windows(2) {
        assert_eq!(
            pair[0].end(),
            pair[1].offset,
            "gap or overlap after {}",
            pair[0].name
        );
    }
    assert_eq!(fields[fields.len() - 1].end(), size);
    for f in fields {
        assert_eq!(f.offset % f.ty.size(), 0, "{} misaligned", f.name);
    }
}

#[test]
fn layout_tables_tile_both_datagrams() {
    assert_tiles(msr_layout::FIELDS, MSR_SIZE);
    assert_tiles(cmd_layout::FIELDS, CMD_SIZE);
    assert_eq!((MSR_SIZE, CMD_SIZE), (916, 376));
}

// ---- decode and encode against hand-built bytes ----

#[test]
fn msr_decodes_every_field_from_its_offset() {
    assert_eq!(Msr::decode(&hand_msr()), Ok(expected_msr()));
}

#[test]
fn msr_encodes_every_field_at_its_offset() {
    let bytes = expected_msr().to_bytes().expect("finite datagram encodes");
    assert_eq!(bytes, hand_msr());
}

#[test]
fn cmd_decodes_every_field_from_its_offset() {
    assert_eq!(Cmd::decode(&hand_cmd()), Ok(expected_cmd()));
}

#[test]
fn cmd_encodes_every_field_at_its_offset() {
    let bytes = expected_cmd().to_bytes().expect("finite datagram encodes");
    assert_eq!(bytes, hand_cmd());
}

#[test]
fn encode_variants_agree() {
    let cmd = expected_cmd();
    let mut fixed = [0u8; CMD_SIZE];
    cmd.encode(&mut fixed).expect("encodes");
    let mut longer = [0xEEu8; 400];
    assert_eq!(cmd.encode_to_slice(&mut longer), Ok(CMD_SIZE));
    assert_eq!(fixed, hand_cmd());
    assert_eq!(&longer[..CMD_SIZE], &fixed[..]);
    assert!(longer[CMD_SIZE..].iter().all(|&b| b == 0xEE));

    let msr = expected_msr();
    let mut fixed = [0u8; MSR_SIZE];
    msr.encode(&mut fixed).expect("encodes");
    assert_eq!(fixed, hand_msr());
    let mut exact = [0u8; MSR_SIZE];
    assert_eq!(msr.encode_to_slice(&mut exact), Ok(MSR_SIZE));
    assert_eq!(exact, fixed);
}

#[test]
fn fill_word_is_ignored_on_decode_and_zero_on_encode() {
    let mut b = hand_msr();
    put_u16(&mut b, 138, 0xFFFF);
    let msr = Msr::decode(&b).expect("fill is not checked");
    assert_eq!(msr, expected_msr());
    assert_eq!(&msr.to_bytes().expect("encodes")[138..140], &[0, 0]);
}

// ---- small value types ----

#[test]
fn krl_bools_use_one_based_krl_indices() {
    let krl = expected_header_krl().1;
    assert_eq!(krl.krl_bool(1), Some(true));
    assert_eq!(krl.krl_bool(2), Some(false));
    assert_eq!(krl.krl_bool(3), Some(true));
    assert_eq!(krl.krl_bool(16), Some(true));
    assert_eq!(krl.krl_bool(0), None);
    assert_eq!(krl.krl_bool(17), None);

    let mut krl = KrlData::default();
    assert_eq!(krl.set_krl_bool(2, true), Ok(()));
    assert_eq!(krl.set_krl_bool(16, true), Ok(()));
    assert_eq!(krl.bools, 0x8002);
    assert_eq!(krl.set_krl_bool(2, false), Ok(()));
    assert_eq!(krl.bools, 0x8000);
    assert_eq!(krl.set_krl_bool(0, true), Err(KrlBoolIndexError(0)));
    assert_eq!(krl.bools, 0x8000);
}

#[test]
fn enums_map_to_their_wire_values() {
    for (v, s) in [(1, InterfaceState::Monitor), (2, InterfaceState::Command)] {
        assert_eq!(InterfaceState::from_wire(v), Some(s));
        assert_eq!(s.to_wire(), v);
    }
    assert_eq!(InterfaceState::from_wire(0), None);
    let qualities = [
        Quality::Unacceptable,
        Quality::Bad,
        Quality::Ok,
        Quality::Perfect,
    ];
    for (v, q) in (0u16..).zip(qualities) {
        assert_eq!(Quality::from_wire(v), Some(q));
        assert_eq!(q.to_wire(), v);
        assert_eq!(q.allows_command(), v >= 1);
    }
    assert_eq!(Quality::from_wire(4), None);
    let modes = [
        ControlMode::Other,
        ControlMode::JointPosition,
        ControlMode::CartesianImpedance,
        ControlMode::JointImpedance,
    ];
    for (v, m) in (0u16..).zip(modes) {
        assert_eq!(ControlMode::from_wire(v), Some(m));
        assert_eq!(m.to_wire(), v);
    }
    assert_eq!(ControlMode::from_wire(4), None);
    assert_eq!(
        expected_msr().robot.control_mode(),
        Some(ControlMode::JointImpedance)
    );
    assert_eq!(ControlMode::JointPosition.krl_strategy(), Some(10));
    assert_eq!(ControlMode::CartesianImpedance.krl_strategy(), Some(20));
    assert_eq!(ControlMode::JointImpedance.krl_strategy(), Some(30));
}

#[test]
fn cmd_flag_sets_match_the_protocol() {
    assert_eq!(CmdFlags::JOINT_POSITION, CmdFlags(0x0001));
    assert_eq!(CmdFlags::JOINT_IMPEDANCE, CmdFlags(0x0035));
    assert_eq!(CmdFlags::CARTESIAN_IMPEDANCE, CmdFlags(0x3500));
    assert_eq!(CmdFlags::SUPPORTED, CmdFlags(0x3535));
    assert!(!CmdFlags::JNTVEL.is_supported());
    assert!(!(CmdFlags::CARTESIAN_IMPEDANCE | CmdFlags::CARTVEL).is_supported());
    assert!((CmdFlags::CARTESIAN_IMPEDANCE | CmdFlags::JNTPOS).is_supported());
    assert!(CmdFlags::JOINT_IMPEDANCE.contains(CmdFlags::JNTSTIFF));
    assert!(!CmdFlags::JOINT_IMPEDANCE.contains(CmdFlags::CARTPOS));
    assert_eq!(
        CmdFlags::for_mode(ControlMode::CartesianImpedance),
        Some(CmdFlags::CARTESIAN_IMPEDANCE)
    );
    assert_eq!(CmdFlags::for_mode(ControlMode::Other), None);
}

#[test]
fn joint_setpoint_adds_the_fri_offset() {
    let msr = expected_msr();
    let setpoint = msr.joint_setpoint();
    for (i, s) in setpoint.iter().enumerate() {
        assert_eq!(*s, fval(292 + 4 * i) + fval(320 + 4 * i));
    }
}

// ---- natural-order helpers ----

#[test]
fn est_ext_tcp_ft_comes_out_in_natural_order() {
    // Wire order Fx Fy Fz Tz Ty Tx.
    let mut msr = Msr {
        est_ext_tcp_ft: [1.0, 2.0, 3.0, 30.0, 20.0, 10.0],
        ..Msr::default()
    };
    assert_eq!(
        msr.est_ext_tcp_ft_natural(),
        [1.0, 2.0, 3.0, 10.0, 20.0, 30.0]
    );
    msr.set_est_ext_tcp_ft_natural(&[4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    assert_eq!(msr.est_ext_tcp_ft, [4.0, 5.0, 6.0, 9.0, 8.0, 7.0]);
}

#[test]
fn jacobian_rows_come_out_in_natural_order() {
    // Wire row r, column c holds 10 r + c; wire rows are X Y Z Rz Ry Rx.
    let mut msr = Msr {
        jacobian: std::array::from_fn(|i| (10 * (i / 7) + i % 7) as f32),
        ..Msr::default()
    };
    let j = msr.jacobian_natural();
    let wire_row_of_natural = [0, 1, 2, 5, 4, 3]; // X Y Z Rx Ry Rz
    for (r, &w) in wire_row_of_natural.iter().enumerate() {
        for c in 0..7 {
            assert_eq!(
                j[(r, c)],
                (10 * w + c) as f64,
                "natural row {r}, column {c}"
            );
        }
    }
    let wire = msr.jacobian;
    msr.set_jacobian_natural(&j);
    assert_eq!(msr.jacobian, wire);
}

#[test]
fn mass_matrix_is_row_major() {
    let mut msr = Msr {
        mass_matrix: std::array::from_fn(|i| i as f32),
        ..Msr::default()
    };
    let m = msr.mass_matrix_natural();
    assert_eq!(m[(0, 1)], 1.0);
    assert_eq!(m[(1, 0)], 7.0);
    assert_eq!(m[(6, 5)], 47.0);
    let wire = msr.mass_matrix;
    msr.set_mass_matrix_natural(&m);
    assert_eq!(msr.mass_matrix, wire);
}

#[test]
fn cmd_six_vectors_are_written_in_wire_order() {
    let mut cmd = Cmd::default();
    cmd.set_add_tcp_ft_natural(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    cmd.set_cart_stiffness_natural(&[1000.0, 1100.0, 1200.0, 100.0, 110.0, 120.0]);
    cmd.set_cart_damping_natural(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    assert_eq!(cmd.add_tcp_ft, [1.0, 2.0, 3.0, 6.0, 5.0, 4.0]);
    assert_eq!(
        cmd.cart_stiffness,
        [1000.0, 1100.0, 1200.0, 120.0, 110.0, 100.0]
    );
    assert_eq!(cmd.cart_damping, [0.1, 0.2, 0.3, 0.6, 0.5, 0.4]);
    assert_eq!(cmd.add_tcp_ft_natural(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    assert_eq!(
        cmd.cart_stiffness_natural(),
        [1000.0, 1100.0, 1200.0, 100.0, 110.0, 120.0]
    );
    let damping = cmd.cart_damping_natural();
    for (got, want) in damping.iter().zip([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]) {
        assert!((got - want).abs() < 1e-7);
    }

    // Torque about x (natural index 3) lands at the last wire slot, byte offset 248 + 20.
    let bytes = cmd.to_bytes().expect("encodes");
    assert_eq!(&bytes[268..272], &4.0f32.to_le_bytes());
    // Rotational stiffness about z lands right after the translational ones, at 328 + 12.
    assert_eq!(&bytes[340..344], &120.0f32.to_le_bytes());
}

fn sample_pose() -> Isometry3<f64> {
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
    Isometry3::from_parts(Translation3::new(0.5, -0.25, 0.75), rotation)
}

#[test]
fn frames_are_row_major_rotation_then_translation() {
    let mut cmd = Cmd::default();
    cmd.set_cart_frame(&sample_pose());
    // Rotation by +90° about y maps x to -z and z to x.
    #[rustfmt::skip]
    let expected = [
        0.0, 0.0, 1.0, 0.5,
        0.0, 1.0, 0.0, -0.25,
        -1.0, 0.0, 0.0, 0.75,
    ];
    for (got, want) in cmd.cart_pos.iter().zip(expected) {
        assert!((got - want).abs() < 1e-7, "{:?}", cmd.cart_pos);
    }
    let back = cmd.cart_frame();
    assert!((back.translation.vector - sample_pose().translation.vector).norm() < 1e-7);
    assert!(back.rotation.angle_to(&sample_pose().rotation) < 1e-6);

    let mut msr = Msr::default();
    msr.set_msr_cart_frame(&sample_pose());
    msr.set_cmd_cart_frame(&Isometry3::identity());
    assert!(
        msr.msr_cart_frame()
            .rotation
            .angle_to(&sample_pose().rotation)
            < 1e-6
    );
    assert_eq!(msr.cmd_cart_pos[0..4], [1.0, 0.0, 0.0, 0.0]);
    assert!(msr.cmd_cart_frame().rotation.angle() < 1e-12);
}

#[test]
fn degenerate_frame_still_converts() {
    // An all-zero frame (e.g. an uninitialised command) must not stall or panic.
    let iso = fri_driver::codec::frame_to_isometry(&[0.0; 12]);
    assert!(iso.translation.vector.norm() == 0.0);
    assert!(iso.rotation.coords.iter().all(|x| x.is_finite()));
}

// ---- rejections ----

#[test]
fn wrong_length_is_rejected() {
    for len in [0, 1, 915, 917, 2000] {
        let bytes = vec![0u8; len];
        assert_eq!(
            Msr::decode(&bytes),
            Err(CodecError::WrongLength {
                kind: DatagramKind::Msr,
                expected: 916,
                actual: len
            })
        );
    }
    // A command datagram fed to the measurement decoder.
    assert!(matches!(
        Msr::decode(&hand_cmd()),
        Err(CodecError::WrongLength { actual: 376, .. })
    ));
    assert!(matches!(
        Cmd::decode(&hand_msr()[..375]),
        Err(CodecError::WrongLength {
            kind: DatagramKind::Cmd,
            expected: 376,
            actual: 375
        })
    ));
}

#[test]
fn wrong_datagram_id_is_rejected() {
    let mut b = hand_msr();
    put_u16(&mut b, 6, 0x1005);
    assert_eq!(
        Msr::decode(&b),
        Err(CodecError::WrongDatagramId {
            kind: DatagramKind::Msr,
            expected: 0x2006,
            actual: 0x1005
        })
    );
    let mut b = hand_cmd();
    put_u16(&mut b, 6, 0x2006);
    assert!(matches!(
        Cmd::decode(&b),
        Err(CodecError::WrongDatagramId { actual: 0x2006, .. })
    ));
}

#[test]
fn wrong_packet_size_is_rejected() {
    let mut b = hand_msr();
    put_u16(&mut b, 4, 376);
    assert_eq!(
        Msr::decode(&b),
        Err(CodecError::WrongPacketSize {
            kind: DatagramKind::Msr,
            expected: 916,
            actual: 376
        })
    );
    let mut b = hand_cmd();
    put_u16(&mut b, 4, 0);
    assert!(matches!(
        Cmd::decode(&b),
        Err(CodecError::WrongPacketSize {
            expected: 376,
            actual: 0,
            ..
        })
    ));
}

fn non_finite_field(err: Result<impl std::fmt::Debug, CodecError>) -> (FieldRef, f32) {
    match err {
        Err(CodecError::NonFinite { field, value, .. }) => (field, value),
        other => panic!("expected NonFinite, got {other:?}"),
    }
}

#[test]
fn non_finite_floats_are_rejected_with_the_field_named() {
    let cases = [
        (216 + 3 * 4, f32::NAN, "msrJntPos", Some(3)),
        (140, f32::INFINITY, "intf.timestamp", None),
        (524 + 41 * 4, f32::NEG_INFINITY, "jacobian", Some(41)),
        (8, f32::NAN, "krl.realData", Some(0)),
        (888 + 6 * 4, f32::INFINITY, "gravity", Some(6)),
        (176 - 4, f32::NAN, "intf.stat.missRate", None),
    ];
    for (off, bad, name, index) in cases {
        let mut b = hand_msr();
        put_f32(&mut b, off, bad);
        let (field, value) = non_finite_field(Msr::decode(&b));
        assert_eq!(field, FieldRef { name, index });
        assert_eq!(value.to_bits(), bad.to_bits());
    }
    let mut b = hand_cmd();
    put_f32(&mut b, 352 + 5 * 4, f32::NAN);
    let (field, _) = non_finite_field(Cmd::decode(&b));
    assert_eq!(field.name, "cartDamping");
    assert_eq!(field.index, Some(5));
}

#[test]
fn unknown_state_and_quality_are_rejected() {
    for state in [0u16, 3, 0xFFFF] {
        let mut b = hand_msr();
        put_u16(&mut b, 144, state);
        assert_eq!(Msr::decode(&b), Err(CodecError::UnknownState(state)));
    }
    for quality in [4u16, 0x8000] {
        let mut b = hand_msr();
        put_u16(&mut b, 146, quality);
        assert_eq!(Msr::decode(&b), Err(CodecError::UnknownQuality(quality)));
    }
}

#[test]
fn encode_rejects_non_finite_and_leaves_the_buffer_alone() {
    let mut cmd = expected_cmd();
    cmd.jnt_pos[2] = f32::NAN;
    let mut out = [0xAAu8; CMD_SIZE];
    let err = cmd.encode(&mut out);
    assert!(matches!(
        err,
        Err(CodecError::NonFinite {
            kind: DatagramKind::Cmd,
            field: FieldRef {
                name: "jntPos",
                index: Some(2)
            },
            ..
        })
    ));
    assert!(out.iter().all(|&b| b == 0xAA));

    // Natural-order setters narrow to f32; an out-of-range value must not slip through.
    let mut cmd = Cmd::default();
    cmd.set_cart_stiffness_natural(&[0.0, 0.0, 0.0, 0.0, 0.0, 1e300]);
    let (field, _) = non_finite_field(cmd.to_bytes());
    assert_eq!(
        field,
        FieldRef {
            name: "cartStiffness",
            index: Some(3)
        }
    );

    let mut msr = expected_msr();
    msr.intf.stat.latency = f32::INFINITY;
    let (field, _) = non_finite_field(msr.to_bytes());
    assert_eq!(
        field,
        FieldRef {
            name: "intf.stat.latency",
            index: None
        }
    );
}

#[test]
fn encode_rejects_a_short_buffer() {
    let mut short = [0u8; 100];
    assert_eq!(
        expected_msr().encode_to_slice(&mut short),
        Err(CodecError::BufferTooSmall {
            kind: DatagramKind::Msr,
            expected: 916,
            actual: 100
        })
    );
    assert!(short.iter().all(|&b| b == 0));
}

#[test]
fn error_messages_are_readable() {
    let mut b = hand_msr();
    put_f32(&mut b, 216 + 12, f32::NAN);
    let msg = Msr::decode(&b).map(|_| ()).unwrap_err().to_string();
    assert_eq!(
        msg,
        "measurement (MSR) datagram field msrJntPos[3] is not finite (NaN)"
    );

    let msg = Msr::decode(&[0u8; 10]).map(|_| ()).unwrap_err().to_string();
    assert_eq!(
        msg,
        "measurement (MSR) datagram is 10 bytes long, expected 916"
    );

    let mut b = hand_cmd();
    put_u16(&mut b, 6, 0x2006);
    let msg = Cmd::decode(&b).map(|_| ()).unwrap_err().to_string();
    assert_eq!(
        msg,
        "command (CMD) datagram has datagramId 0x2006, expected 0x1005"
    );

    assert_eq!(
        CodecError::UnknownQuality(7).to_string(),
        "unknown interface quality 7 in intf.quality (expected 0..=3)"
    );
    assert_eq!(
        KrlBoolIndexError(17).to_string(),
        "KRL boolean index 17 is out of range 1..=16"
    );
}
