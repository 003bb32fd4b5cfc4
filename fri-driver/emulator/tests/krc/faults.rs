//! Injected faults: random drops and damaged outgoing measurements.

use fri_driver::codec::{CodecError, Msr, MSR_SIZE};
use krc_emulator::{
    Corruption, Counters, FaultConfig, KrcConfig, KrcEmulator, Schedule, CORRUPT_DATAGRAM_ID,
    CORRUPT_PACKET_SIZE,
};

use crate::remote::{emulator, next_time, run, ScriptedRemote};

fn random_drops(seed: u64, probability: f64, cycles: usize) -> (Counters, Vec<u32>) {
    let mut emu = emulator(KrcConfig {
        faults: FaultConfig {
            seed,
            drop_answers: Schedule::Random { probability },
            ..FaultConfig::default()
        },
        ..KrcConfig::default()
    });
    let mut remote = ScriptedRemote::joint_position();
    remote.request.start = false;
    let misses = (0..cycles)
        .map(|_| run(&mut emu, &mut remote, 1).intf.stat.miss_counter)
        .collect();
    (emu.counters(), misses)
}

#[test]
fn random_drops_are_reproducible_from_the_seed() {
    let (a, pattern_a) = random_drops(11, 0.1, 1000);
    let (b, pattern_b) = random_drops(11, 0.1, 1000);
    let (_, pattern_c) = random_drops(12, 0.1, 1000);
    assert_eq!(a, b);
    assert_eq!(pattern_a, pattern_b);
    assert_ne!(pattern_a, pattern_c);
    assert!(
        (60..=140).contains(&a.dropped_by_fault),
        "{} drops",
        a.dropped_by_fault
    );
    assert_eq!(a.dropped_by_fault + a.answers, 1000);
}

fn damaged_run(faults: FaultConfig) -> (KrcEmulator, Vec<(Vec<u8>, Msr)>) {
    let mut emu = emulator(KrcConfig {
        faults,
        ..KrcConfig::default()
    });
    let sent = (0..6)
        .map(|_| {
            let d = emu.make_datagram(next_time(&emu)).expect("encodes");
            (d.as_bytes().to_vec(), d.msr)
        })
        .collect();
    (emu, sent)
}

#[test]
fn corrupted_measurements_are_rejected_by_a_correct_decoder() {
    let burst = Schedule::Burst {
        start_cycle: 3,
        count: 2,
    };
    for corruption in [
        Corruption::DatagramId,
        Corruption::PacketSize,
        Corruption::NonFiniteJoint,
    ] {
        let (emu, sent) = damaged_run(FaultConfig {
            corrupt_msr: burst,
            corruption,
            ..FaultConfig::default()
        });
        for (k, (bytes, msr)) in sent.iter().enumerate() {
            let decoded = Msr::decode(bytes);
            if (3..5).contains(&k) {
                let err = decoded.expect_err("damaged datagram must not decode");
                let expected = match corruption {
                    Corruption::DatagramId => matches!(
                        err,
                        CodecError::WrongDatagramId {
                            actual: CORRUPT_DATAGRAM_ID,
                            ..
                        }
                    ),
                    Corruption::PacketSize => matches!(
                        err,
                        CodecError::WrongPacketSize {
                            actual: CORRUPT_PACKET_SIZE,
                            ..
                        }
                    ),
                    Corruption::NonFiniteJoint => matches!(err, CodecError::NonFinite { .. }),
                };
                assert!(expected, "{corruption:?}: {err}");
            } else {
                assert_eq!(decoded.as_ref(), Ok(msr));
            }
        }
        assert_eq!(emu.counters().corrupted_sent, 2);
    }
}

#[test]
fn truncated_measurements_have_the_configured_length() {
    let (emu, sent) = damaged_run(FaultConfig {
        truncate_msr: Schedule::Burst {
            start_cycle: 1,
            count: 1,
        },
        truncated_len: 200,
        ..FaultConfig::default()
    });
    assert_eq!(sent[1].0.len(), 200);
    assert!(matches!(
        Msr::decode(&sent[1].0),
        Err(CodecError::WrongLength {
            actual: 200,
            expected: MSR_SIZE,
            ..
        })
    ));
    assert_eq!(sent[2].0.len(), MSR_SIZE);
    assert_eq!(emu.counters().truncated_sent, 1);
}
