//! Property tests: encode/decode round trips and robustness against arbitrary bytes.

use fri_driver::codec::{
    Cmd, CmdFlags, CodecError, Header, InterfaceInfo, InterfaceState, KrlData, Msr, Quality,
    RobotInfo, Statistics, CMD_SIZE, MSR_SIZE,
};
use proptest::prelude::*;

/// Any finite f32, every bit pattern equally likely (including -0.0 and subnormals).
fn finite() -> impl Strategy<Value = f32> {
    any::<u32>()
        .prop_map(f32::from_bits)
        .prop_filter("finite", |x| x.is_finite())
}

fn floats<const N: usize>() -> impl Strategy<Value = [f32; N]> {
    prop::collection::vec(finite(), N).prop_map(|v| std::array::from_fn(|i| v[i]))
}

fn header() -> impl Strategy<Value = Header> {
    (any::<u16>(), any::<u16>()).prop_map(|(send_seq_count, refl_seq_count)| Header {
        send_seq_count,
        refl_seq_count,
    })
}

fn krl() -> impl Strategy<Value = KrlData> {
    (floats::<16>(), any::<[i32; 16]>(), any::<u16>()).prop_map(|(real, int, bools)| KrlData {
        real,
        int,
        bools,
    })
}

fn intf() -> impl Strategy<Value = InterfaceInfo> {
    let state = prop_oneof![Just(InterfaceState::Monitor), Just(InterfaceState::Command)];
    let quality = prop_oneof![
        Just(Quality::Unacceptable),
        Just(Quality::Bad),
        Just(Quality::Ok),
        Just(Quality::Perfect)
    ];
    let stat = (finite(), finite(), finite(), finite(), any::<u32>()).prop_map(
        |(answer_rate, latency, jitter, miss_rate, miss_counter)| Statistics {
            answer_rate,
            latency,
            jitter,
            miss_rate,
            miss_counter,
        },
    );
    (state, quality, floats::<4>(), stat).prop_map(|(state, quality, f, stat)| InterfaceInfo {
        timestamp: f[0],
        state,
        quality,
        desired_msr_sample_time: f[1],
        desired_cmd_sample_time: f[2],
        safety_limits: f[3],
        stat,
    })
}

fn robot() -> impl Strategy<Value = RobotInfo> {
    (any::<[u16; 4]>(), floats::<7>()).prop_map(|(w, temperature)| RobotInfo {
        power: w[0],
        control: w[1],
        error: w[2],
        warning: w[3],
        temperature,
    })
}

fn msr() -> impl Strategy<Value = Msr> {
    let positions = (
        floats::<7>(),
        floats::<12>(),
        floats::<7>(),
        floats::<7>(),
        floats::<12>(),
        floats::<12>(),
    );
    let dynamics = (
        floats::<7>(),
        floats::<7>(),
        floats::<6>(),
        floats::<42>(),
        floats::<49>(),
        floats::<7>(),
    );
    (header(), krl(), intf(), robot(), positions, dynamics).prop_map(
        |(header, krl, intf, robot, p, d)| Msr {
            header,
            krl,
            intf,
            robot,
            msr_jnt_pos: p.0,
            msr_cart_pos: p.1,
            cmd_jnt_pos: p.2,
            cmd_jnt_pos_fri_offset: p.3,
            cmd_cart_pos: p.4,
            cmd_cart_pos_fri_offset: p.5,
            msr_jnt_trq: d.0,
            est_ext_jnt_trq: d.1,
            est_ext_tcp_ft: d.2,
            jacobian: d.3,
            mass_matrix: d.4,
            gravity: d.5,
        },
    )
}

fn cmd() -> impl Strategy<Value = Cmd> {
    let arrays = (
        floats::<7>(),
        floats::<12>(),
        floats::<7>(),
        floats::<6>(),
        floats::<7>(),
        floats::<7>(),
        floats::<6>(),
        floats::<6>(),
    );
    (header(), krl(), any::<u32>(), arrays).prop_map(|(header, krl, flags, a)| Cmd {
        header,
        krl,
        cmd_flags: CmdFlags(flags),
        jnt_pos: a.0,
        cart_pos: a.1,
        add_jnt_trq: a.2,
        add_tcp_ft: a.3,
        jnt_stiffness: a.4,
        jnt_damping: a.5,
        cart_stiffness: a.6,
        cart_damping: a.7,
    })
}

/// Bytes 138..140 are padding the decoder ignores and the encoder zeroes.
const FILL: std::ops::Range<usize> = 138..140;

fn without_fill(bytes: &[u8]) -> Vec<u8> {
    let mut v = bytes.to_vec();
    v[FILL].fill(0);
    v
}

/// Whatever decodes must re-encode to the same bytes: no information is silently dropped.
fn check_msr_decode(bytes: &[u8]) -> Result<(), TestCaseError> {
    match Msr::decode(bytes) {
        Ok(m) => {
            let again = m.to_bytes();
            prop_assert!(
                again.is_ok(),
                "decoded datagram failed to encode: {again:?}"
            );
            if let Ok(again) = again {
                prop_assert_eq!(again.to_vec(), without_fill(bytes));
            }
        }
        Err(e) => prop_assert!(!e.to_string().is_empty()),
    }
    Ok(())
}

fn check_cmd_decode(bytes: &[u8]) -> Result<(), TestCaseError> {
    match Cmd::decode(bytes) {
        Ok(c) => {
            let again = c.to_bytes();
            prop_assert!(
                again.is_ok(),
                "decoded datagram failed to encode: {again:?}"
            );
            if let Ok(again) = again {
                prop_assert_eq!(again.to_vec(), without_fill(bytes));
            }
        }
        Err(e) => prop_assert!(!e.to_string().is_empty()),
    }
    Ok(())
}

/// A random MSR body with a valid header and valid state/quality words, so that decoding
/// gets past the early checks and exercises the float checks.
fn plausible_msr_bytes() -> impl Strategy<Value = Vec<u8>> {
    (
        prop::collection::vec(any::<u8>(), MSR_SIZE),
        1u16..=2,
        0u16..=3,
    )
        .prop_map(|(mut b, state, quality)| {
            b[4..6].copy_from_slice(&(MSR_SIZE as u16).to_le_bytes());
            b[6..8].copy_from_slice(&0x2006u16.to_le_bytes());
            b[144..146].copy_from_slice(&state.to_le_bytes());
            b[146..148].copy_from_slice(&quality.to_le_bytes());
            b
        })
}

fn plausible_cmd_bytes() -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(any::<u8>(), CMD_SIZE).prop_map(|mut b| {
        b[4..6].copy_from_slice(&(CMD_SIZE as u16).to_le_bytes());
        b[6..8].copy_from_slice(&0x1005u16.to_le_bytes());
        b
    })
}

proptest! {
    #[test]
    fn msr_round_trips(m in msr()) {
        let bytes = m.to_bytes();
        prop_assert!(bytes.is_ok());
        if let Ok(bytes) = bytes {
            let back = Msr::decode(&bytes);
            prop_assert_eq!(back, Ok(m));
        }
    }

    #[test]
    fn cmd_round_trips(c in cmd()) {
        let bytes = c.to_bytes();
        prop_assert!(bytes.is_ok());
        if let Ok(bytes) = bytes {
            let back = Cmd::decode(&bytes);
            prop_assert_eq!(back, Ok(c));
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..1200)) {
        check_msr_decode(&bytes)?;
        check_cmd_decode(&bytes)?;
    }

    #[test]
    fn plausible_random_datagrams_decode_or_fail_cleanly(
        msr_bytes in plausible_msr_bytes(),
        cmd_bytes in plausible_cmd_bytes(),
    ) {
        check_msr_decode(&msr_bytes)?;
        check_cmd_decode(&cmd_bytes)?;
    }

    #[test]
    fn mutated_msr_never_panics(m in msr(), index in 0..MSR_SIZE, value in any::<u8>()) {
        if let Ok(mut bytes) = m.to_bytes() {
            bytes[index] = value;
            check_msr_decode(&bytes)?;
        }
    }

    #[test]
    fn mutated_cmd_never_panics(c in cmd(), index in 0..CMD_SIZE, value in any::<u8>()) {
        if let Ok(mut bytes) = c.to_bytes() {
            bytes[index] = value;
            check_cmd_decode(&bytes)?;
        }
    }

    #[test]
    fn truncated_or_extended_datagrams_are_rejected(
        m in msr(),
        c in cmd(),
        cut in 0..MSR_SIZE,
        extra in 1..64usize,
    ) {
        if let (Ok(mb), Ok(cb)) = (m.to_bytes(), c.to_bytes()) {
            let is_length_error =
                |r: Result<(), CodecError>| matches!(r, Err(CodecError::WrongLength { .. }));
            prop_assert!(is_length_error(Msr::decode(&mb[..cut]).map(|_| ())));
            prop_assert!(is_length_error(Cmd::decode(&cb[..cut % CMD_SIZE]).map(|_| ())));
            let mut longer = mb.to_vec();
            longer.resize(MSR_SIZE + extra, 0);
            prop_assert!(is_length_error(Msr::decode(&longer).map(|_| ())));
            let mut longer = cb.to_vec();
            longer.resize(CMD_SIZE + extra, 0);
            prop_assert!(is_length_error(Cmd::decode(&longer).map(|_| ())));
        }
    }
}
