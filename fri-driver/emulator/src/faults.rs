//! Fault injection: lost answers, added latency, and damaged outgoing measurements.
//!
//! Faults are decided per cycle by a [`Schedule`]. Random schedules draw from a seeded
//! [`XorShift64`], so a faulty run is reproducible from its seed.

use fri_driver::codec::layout::{msr, DATAGRAM_ID, PACKET_SIZE};
use fri_driver::codec::MSR_SIZE;

use super::config::{check_fraction, check_non_negative, ConfigError};

/// Marsaglia's xorshift64 generator: tiny, fast and good enough to pick faults.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct XorShift64 {
    state: u64,
}

impl XorShift64 {
    /// A generator from a seed. Any seed works, including 0.
    pub fn new(seed: u64) -> Self {
        // xorshift never leaves the all-zero state, so mix the seed with a fixed odd
        // constant and make sure the result is nonzero.
        let state = seed ^ 0x9E37_79B9_7F4A_7C15;
        XorShift64 {
            state: if state == 0 { 1 } else { state },
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.state = x;
        x
    }

    /// A uniform sample in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        // The top 53 bits fill an f64 mantissa exactly.
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// When a fault happens, by cycle number (0 = the first measurement).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Schedule {
    /// Never.
    #[default]
    Never,
    /// In `count` consecutive cycles starting at `start_cycle`.
    Burst {
        /// First faulty cycle.
        start_cycle: u64,
        /// Number of faulty cycles.
        count: u64,
    },
    /// In each cycle independently with this probability.
    Random {
        /// Probability in [0, 1].
        probability: f64,
    },
}

impl Schedule {
    /// Whether the fault happens in `cycle`. Draws from `rng` only for random schedules, so
    /// adding a burst to a configuration does not change the random pattern of another.
    pub fn fires(&self, cycle: u64, rng: &mut XorShift64) -> bool {
        match *self {
            Schedule::Never => false,
            Schedule::Burst { start_cycle, count } => {
                cycle >= start_cycle && cycle - start_cycle < count
            }
            Schedule::Random { probability } => rng.next_f64() < probability,
        }
    }

    fn validate(&self, field: &'static str) -> Result<(), ConfigError> {
        match *self {
            Schedule::Random { probability } => check_fraction(field, probability),
            Schedule::Never | Schedule::Burst { .. } => Ok(()),
        }
    }
}

/// How an outgoing measurement datagram is damaged. Each makes the datagram one that a
/// correct remote must reject.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Corruption {
    /// `datagramId` replaced by a value of no FRI datagram.
    #[default]
    DatagramId,
    /// `packetSize` disagrees with the datagram's length.
    PacketSize,
    /// `msrJntPos[0]` is NaN.
    NonFiniteJoint,
}

/// `datagramId` written by [`Corruption::DatagramId`].
pub const CORRUPT_DATAGRAM_ID: u16 = 0xDEAD;
/// `packetSize` written by [`Corruption::PacketSize`].
pub const CORRUPT_PACKET_SIZE: u16 = 900;

impl Corruption {
    /// Damages an encoded measurement datagram in place.
    pub fn apply(self, datagram: &mut [u8; MSR_SIZE]) {
        let (offset, bytes): (usize, &[u8]) = match self {
            Corruption::DatagramId => (DATAGRAM_ID.offset, &CORRUPT_DATAGRAM_ID.to_le_bytes()),
            Corruption::PacketSize => (PACKET_SIZE.offset, &CORRUPT_PACKET_SIZE.to_le_bytes()),
            Corruption::NonFiniteJoint => (msr::MSR_JNT_POS.offset, &NAN_BYTES),
        };
        datagram[offset..offset + bytes.len()].copy_from_slice(bytes);
    }
}

const NAN_BYTES: [u8; 4] = f32::NAN.to_le_bytes();

/// Faults to inject. The default injects none.
#[derive(Clone, Debug, PartialEq)]
pub struct FaultConfig {
    /// Seed of the generator behind every random schedule and the latency jitter.
    pub seed: u64,
    /// Answers (commands) lost on the way in, by the cycle they answer.
    pub drop_answers: Schedule,
    /// Latency added to every answer, s. An answer whose latency reaches the cycle time
    /// arrives too late to be used.
    pub added_latency_s: f64,
    /// Extra latency, uniform in [0, this), drawn per answer, s.
    pub latency_jitter_s: f64,
    /// Outgoing measurements damaged.
    pub corrupt_msr: Schedule,
    /// How they are damaged.
    pub corruption: Corruption,
    /// Outgoing measurements cut short.
    pub truncate_msr: Schedule,
    /// Length of a cut-short measurement, bytes (less than the full 916).
    pub truncated_len: usize,
    /// The drives switched off for a while, the interface staying where it is.
    pub drives_off: Option<PowerCut>,
}

/// The drives switched off for `cycles` cycles from `start_cycle` on, then on again, while the
/// interface keeps its state: an enabling switch let go in command mode. The KRC then reports
/// `robot.power` 0 in the command state, the arm stands on its brakes, and commands are not
/// executed until the power returns; a remote that kept integrating meanwhile would make the
/// arm jump to where it had integrated to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PowerCut {
    /// First cycle without power.
    pub start_cycle: u64,
    /// How many cycles it lasts.
    pub cycles: u64,
}

impl PowerCut {
    /// Whether the drives are off in `cycle`.
    pub fn covers(&self, cycle: u64) -> bool {
        cycle >= self.start_cycle && cycle - self.start_cycle < self.cycles
    }
}

impl Default for FaultConfig {
    fn default() -> Self {
        FaultConfig {
            seed: 1,
            drop_answers: Schedule::Never,
            added_latency_s: 0.0,
            latency_jitter_s: 0.0,
            corrupt_msr: Schedule::Never,
            corruption: Corruption::DatagramId,
            truncate_msr: Schedule::Never,
            truncated_len: MSR_SIZE / 2,
            drives_off: None,
        }
    }
}

impl FaultConfig {
    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        self.drop_answers
            .validate("faults.drop_answers.probability")?;
        self.corrupt_msr
            .validate("faults.corrupt_msr.probability")?;
        self.truncate_msr
            .validate("faults.truncate_msr.probability")?;
        check_non_negative("faults.added_latency_s", self.added_latency_s)?;
        check_non_negative("faults.latency_jitter_s", self.latency_jitter_s)?;
        if self.truncated_len >= MSR_SIZE {
            return Err(ConfigError::OutOfRange {
                field: "faults.truncated_len",
                value: self.truncated_len as f64,
                allowed: "less than the 916-byte datagram",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xorshift_is_reproducible_and_uniform_enough() {
        let mut a = XorShift64::new(42);
        let mut b = XorShift64::new(42);
        let samples: Vec<f64> = (0..10_000).map(|_| a.next_f64()).collect();
        assert!(samples.iter().all(|&x| x == b.next_f64()));
        assert!(samples.iter().all(|x| (0.0..1.0).contains(x)));
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        assert!((mean - 0.5).abs() < 0.02, "mean {mean}");
        // Seed 0 must not get stuck at zero.
        let mut z = XorShift64::new(0);
        assert_ne!(z.next_u64(), z.next_u64());
    }

    #[test]
    fn burst_covers_exactly_its_cycles() {
        let mut rng = XorShift64::new(1);
        let s = Schedule::Burst {
            start_cycle: 5,
            count: 3,
        };
        let hits: Vec<u64> = (0..20).filter(|&c| s.fires(c, &mut rng)).collect();
        assert_eq!(hits, [5, 6, 7]);
    }
}
