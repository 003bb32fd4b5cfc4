//! A bounded fuzz run inside the normal test suite: 100 000 random and mutated datagrams,
//! each decoded as both MSR and CMD. Every one must come back as a value or a typed error;
//! a panic fails the test. (The open-ended run is `cargo fuzz run decode_datagram` in
//! `fri-driver/fuzz`.)

use fri_driver::codec::{Cmd, Msr, CMD_SIZE, MSR_SIZE};

struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn mutate(rng: &mut XorShift, valid: &[u8]) -> Vec<u8> {
    let mut bytes = valid.to_vec();
    match rng.below(5) {
        // Flip a few bits.
        0 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(bytes.len());
                bytes[i] ^= 1 << rng.below(8);
            }
        }
        // Overwrite a run of bytes (lands in headers, enums and floats alike).
        1 => {
            let start = rng.below(bytes.len());
            let end = (start + 1 + rng.below(16)).min(bytes.len());
            for b in &mut bytes[start..end] {
                *b = rng.next() as u8;
            }
        }
        // Truncate.
        2 => bytes.truncate(rng.below(bytes.len())),
        // Extend.
        3 => bytes.extend((0..1 + rng.below(64)).map(|_| rng.next() as u8)),
        // Write a NaN or infinity into some float slot.
        _ => {
            let i = 4 * rng.below(bytes.len() / 4);
            let special: [f32; 3] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
            bytes[i..i + 4].copy_from_slice(&special[rng.below(3)].to_le_bytes());
        }
    }
    bytes
}

#[test]
fn a_hundred_thousand_bad_datagrams_are_rejected_without_a_panic() {
    let mut rng = XorShift(0xf1f0_2006_1005_0001);
    let msr = Msr::default().to_bytes().expect("default MSR encodes");
    let cmd = Cmd::default().to_bytes().expect("default CMD encodes");
    let (mut accepted, mut rejected) = (0u64, 0u64);
    let mut tally = |ok: bool| if ok { accepted += 1 } else { rejected += 1 };
    for i in 0..100_000 {
        let bytes = match i % 3 {
            0 => (0..rng.below(MSR_SIZE + 64))
                .map(|_| rng.next() as u8)
                .collect(),
            1 => mutate(&mut rng, &msr),
            _ => mutate(&mut rng, &cmd),
        };
        tally(Msr::decode(&bytes).is_ok());
        tally(Cmd::decode(&bytes).is_ok());
    }
    assert_eq!(accepted + rejected, 200_000);
    // Most mutations must be caught (size, id, enum and finiteness checks)...
    assert!(rejected > 150_000, "only {rejected} rejected");
    // ...while a flipped bit in a plain float still decodes.
    assert!(accepted > 0);
    assert_eq!(msr.len(), MSR_SIZE);
    assert_eq!(cmd.len(), CMD_SIZE);
}
