//! Percentiles of the answer latency over a whole run, in constant memory: the KRC's own
//! statistics average over the last 100 packets only, which hides the tail.

use std::fmt;

/// Width of a bin, s.
const BIN_S: f64 = 1e-6;
/// Bins up to 10 ms; later answers land in the last one.
const BINS: usize = 10_000;

/// A histogram of latencies in 1 µs bins.
#[derive(Clone)]
pub struct LatencyHistogram {
    counts: Box<[u64; BINS]>,
    total: u64,
    max_s: f64,
}

impl fmt::Debug for LatencyHistogram {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "LatencyHistogram({} samples)", self.total)
    }
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            counts: Box::new([0; BINS]),
            total: 0,
            max_s: 0.0,
        }
    }
}

impl LatencyHistogram {
    /// An empty histogram.
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts one latency, s. Non-finite or negative values count as zero.
    pub fn record(&mut self, latency_s: f64) {
        let latency_s = if latency_s.is_finite() {
            latency_s.max(0.0)
        } else {
            0.0
        };
        // Truncation picks the bin; the cast saturates for huge values.
        let bin = ((latency_s / BIN_S) as usize).min(BINS - 1);
        self.counts[bin] += 1;
        self.total += 1;
        self.max_s = self.max_s.max(latency_s);
    }

    /// Samples counted.
    pub fn count(&self) -> u64 {
        self.total
    }

    /// Largest latency seen, s.
    pub fn max_s(&self) -> f64 {
        self.max_s
    }

    /// The latency below which a fraction `p` of the samples lie (upper edge of its bin), s;
    /// `None` without samples.
    pub fn percentile(&self, p: f64) -> Option<f64> {
        if self.total == 0 {
            return None;
        }
        let rank = ((p.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (bin, &count) in self.counts.iter().enumerate() {
            seen += count;
            if seen >= rank {
                return Some((bin + 1) as f64 * BIN_S);
            }
        }
        Some(self.max_s)
    }

    /// One line for the log: p50, p90, p99, max.
    pub fn summary(&self) -> String {
        let us = |p: f64| self.percentile(p).map_or(f64::NAN, |s| s * 1e6);
        format!(
            "answer latency over {} answers: p50 {:.0} µs, p90 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
            self.total,
            us(0.5),
            us(0.9),
            us(0.99),
            self.max_s * 1e6
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_come_from_the_bins() {
        let mut h = LatencyHistogram::new();
        assert_eq!(h.percentile(0.5), None);
        for i in 0..100 {
            h.record(f64::from(i) * 1e-5 + 5e-7);
        }
        assert_eq!(h.count(), 100);
        let p50 = h.percentile(0.5).expect("samples");
        assert!((p50 - 491e-6).abs() < 1e-9, "{p50}");
        let p99 = h.percentile(0.99).expect("samples");
        assert!((p99 - 981e-6).abs() < 1e-9, "{p99}");
        assert!((h.max_s() - 990.5e-6).abs() < 1e-12);
        // Beyond the range: the last bin, and the true maximum.
        h.record(1.0);
        h.record(f64::NAN);
        assert_eq!(h.count(), 102);
        assert_eq!(h.max_s(), 1.0);
        assert!(h.summary().contains("102 answers"), "{}", h.summary());
    }
}
