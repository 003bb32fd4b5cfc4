//! Latency histograms: exact percentiles from every sample (a bench run holds at most a few
//! hundred thousand, so sorting them costs nothing and no bucket rounds a tail value).

use serde::Serialize;

/// The thresholds counted in every histogram, µs.
pub const THRESHOLDS_US: [u64; 4] = [100, 250, 500, 1000];

/// Summary of one latency distribution, µs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Histogram {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest sample.
    pub max_us: f64,
    /// Samples over 100, 250, 500 and 1000 µs ([`THRESHOLDS_US`]).
    pub over_us: [u64; 4],
}

/// The nearest-rank percentile `p` (0..=1) of sorted samples.
fn percentile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

impl Histogram {
    /// The histogram of samples given in ns.
    pub fn from_ns(mut samples: Vec<u64>) -> Self {
        samples.sort_unstable();
        let us = |ns: u64| ns as f64 / 1000.0;
        let mut over_us = [0; 4];
        for (count, limit) in over_us.iter_mut().zip(THRESHOLDS_US) {
            *count = samples.iter().filter(|s| **s > limit * 1000).count() as u64;
        }
        Self {
            count: samples.len() as u64,
            p50_us: us(percentile(&samples, 0.50)),
            p90_us: us(percentile(&samples, 0.90)),
            p99_us: us(percentile(&samples, 0.99)),
            p999_us: us(percentile(&samples, 0.999)),
            max_us: us(samples.last().copied().unwrap_or(0)),
            over_us,
        }
    }

    /// Whether it holds any sample.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let h = Histogram::from_ns((1..=1000).rev().map(|us| us * 1000).collect());
        assert_eq!(h.count, 1000);
        assert_eq!(h.p50_us, 500.0);
        assert_eq!(h.p90_us, 900.0);
        assert_eq!(h.p99_us, 990.0);
        assert_eq!(h.p999_us, 999.0);
        assert_eq!(h.max_us, 1000.0);
        assert_eq!(h.over_us, [900, 750, 500, 0]);
    }

    #[test]
    fn an_empty_histogram_is_all_zero() {
        let h = Histogram::from_ns(Vec::new());
        assert!(h.is_empty());
        assert_eq!(h.max_us, 0.0);
    }

    #[test]
    fn one_tail_sample_shows_in_max_and_counts() {
        let mut samples = vec![10_000; 9999];
        samples.push(2_500_000);
        let h = Histogram::from_ns(samples);
        assert_eq!(h.p999_us, 10.0);
        assert_eq!(h.max_us, 2500.0);
        assert_eq!(h.over_us, [1, 1, 1, 1]);
    }
}
