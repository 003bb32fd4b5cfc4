//! Any bytes at all, as either datagram: decoding must return a value or a typed error, never
//! panic; whatever decodes must encode again and decode to the same value.
//!
//! The first byte picks how the rest is used: as the datagram itself, or XOR-ed over a valid
//! MSR or CMD (so that the fuzzer reaches the field checks behind the size and id checks;
//! noise longer than the datagram extends it).
#![no_main]

use fri_driver::codec::{Cmd, Msr};
use libfuzzer_sys::fuzz_target;

fn over(valid: &[u8], noise: &[u8]) -> Vec<u8> {
    let mut bytes = valid.to_vec();
    bytes.resize(valid.len().max(noise.len()), 0);
    for (b, n) in bytes.iter_mut().zip(noise) {
        *b ^= n;
    }
    bytes
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let bytes = match mode % 3 {
        0 => rest.to_vec(),
        1 => over(&Msr::default().to_bytes().expect("default MSR encodes"), rest),
        _ => over(&Cmd::default().to_bytes().expect("default CMD encodes"), rest),
    };
    if let Ok(msr) = Msr::decode(&bytes) {
        let again = msr.to_bytes().expect("a decoded MSR encodes");
        assert_eq!(Msr::decode(&again).expect("and decodes again"), msr);
    }
    if let Ok(cmd) = Cmd::decode(&bytes) {
        let again = cmd.to_bytes().expect("a decoded CMD encodes");
        assert_eq!(Cmd::decode(&again).expect("and decodes again"), cmd);
    }
});
