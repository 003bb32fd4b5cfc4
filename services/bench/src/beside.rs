//! What a service beside the loop (the Foxglove live view, the ROS 2 bridge) costs it: the
//! stack alone and the stack with the service run in alternate blocks of one bench, so that
//! the machine's noise falls on both, and the difference is judged against that noise.

use serde::Serialize;

use crate::analysis::{analyse, analyse_runs, LoopStats};
use crate::report::{fmt_ratio, rate, ratio};
use crate::spread::RunSpread;
use runtime::timing::CycleTiming;

/// The stack alone against the stack with a service beside it, measured side by side.
#[derive(Debug, Clone, Serialize)]
pub struct Beside {
    /// The service beside the loop, e.g. "the Foxglove live view on ws://127.0.0.1:8765".
    pub service: String,
    /// The stack alone, pooled over its runs.
    pub alone: LoopStats,
    /// The stack with the service, pooled over its runs.
    pub with: LoopStats,
    /// Sense → command p50 of each run alone, µs, in order.
    pub alone_p50_per_run_us: Vec<f64>,
    /// Sense → command p50 of each run with the service, µs, in order.
    pub with_p50_per_run_us: Vec<f64>,
    /// Pooled sense → command p50, with over alone.
    pub p50_ratio: Option<f64>,
    /// Pooled sense → command p99, with over alone.
    pub p99_ratio: Option<f64>,
    /// Late commands per 10k cycles, alone and with.
    pub late_per_10k: (f64, f64),
    /// Whether the runs with the service stay within the noise of the runs without it: the
    /// median of their p50s lies within the range of the alone runs' p50s. None with fewer
    /// than two runs of each, which cannot show a noise.
    pub within_noise: Option<bool>,
}

impl Beside {
    /// Compare the runs alone with the runs with the service (each run's records).
    pub fn new(service: &str, alone: &[Vec<CycleTiming>], with: &[Vec<CycleTiming>]) -> Self {
        let p50s = |runs: &[Vec<CycleTiming>]| -> Vec<f64> {
            runs.iter().map(|r| analyse(r).round_trip.p50_us).collect()
        };
        let (alone_p50, with_p50) = (p50s(alone), p50s(with));
        let (alone_stats, with_stats) = (analyse_runs(alone), analyse_runs(with));
        let per_10k = |l: &LoopStats| rate(l.deadline_misses, l.cycles) * 1e4;
        Self {
            service: service.to_string(),
            p50_ratio: ratio(with_stats.round_trip.p50_us, alone_stats.round_trip.p50_us),
            p99_ratio: ratio(with_stats.round_trip.p99_us, alone_stats.round_trip.p99_us),
            late_per_10k: (per_10k(&alone_stats), per_10k(&with_stats)),
            within_noise: within_noise(&alone_p50, &with_p50),
            alone: alone_stats,
            with: with_stats,
            alone_p50_per_run_us: alone_p50,
            with_p50_per_run_us: with_p50,
        }
    }

    /// The comparison as lines of the bench's table.
    pub fn lines(&self) -> String {
        let each = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let verdict = match self.within_noise {
            Some(true) => "within the noise of the runs alone",
            Some(false) => "OUTSIDE the noise of the runs alone",
            None => "not judged (needs at least 2 runs)",
        };
        format!(
            "beside the loop: {}, in alternate runs\n  \
             sense → command p50 alone {:.1} µs [{}], with it {:.1} µs [{}]: {}; {verdict}\n  \
             sense → command p99 alone {:.1} µs, with it {:.1} µs: {}; late commands per 10k \
             alone {:.1}, with it {:.1}\n",
            self.service,
            self.alone.round_trip.p50_us,
            each(&self.alone_p50_per_run_us),
            self.with.round_trip.p50_us,
            each(&self.with_p50_per_run_us),
            fmt_ratio(self.p50_ratio),
            self.alone.round_trip.p99_us,
            self.with.round_trip.p99_us,
            fmt_ratio(self.p99_ratio),
            self.late_per_10k.0,
            self.late_per_10k.1,
        )
    }
}

/// The median of `with` within the range of `alone` (both need two runs or more).
fn within_noise(alone: &[f64], with: &[f64]) -> Option<bool> {
    if alone.len() < 2 || with.len() < 2 {
        return None;
    }
    let range = RunSpread::new("sense → command p50 alone (µs)", alone.to_vec());
    let mut sorted = with.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let median = if n % 2 == 1 {
        sorted[n / 2]
    } else {
        (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
    };
    Some((range.min..=range.max).contains(&median))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run whose every sense → command takes `hop_ns` there and back.
    fn run(hop_ns: u64) -> Vec<CycleTiming> {
        (0..200)
            .map(|i| {
                let tick = (i + 1) * 1_000_000;
                CycleTiming {
                    tick_ns: tick,
                    woke_ns: tick + 5_000,
                    state_sent_ns: tick + 5_000,
                    state_received_ns: tick + 5_000 + hop_ns,
                    command_sent_ns: tick + 5_000 + hop_ns,
                    command_received_ns: tick + 5_000 + 2 * hop_ns,
                    deadline_ns: tick + 900_000,
                }
            })
            .collect()
    }

    #[test]
    fn a_service_that_costs_nothing_is_within_the_noise() {
        let alone = [run(10_000), run(12_000), run(11_000)];
        let with = [run(11_000), run(10_500), run(12_500)];
        let b = Beside::new("a view", &alone, &with);
        assert_eq!(b.within_noise, Some(true));
        assert_eq!(b.alone_p50_per_run_us.len(), 3);
        assert!(b.lines().contains("within the noise"), "{}", b.lines());
    }

    #[test]
    fn a_service_that_slows_every_run_is_outside_the_noise() {
        let alone = [run(10_000), run(11_000)];
        let with = [run(15_000), run(16_000)];
        let b = Beside::new("a view", &alone, &with);
        assert_eq!(b.within_noise, Some(false));
        assert!(
            (b.p50_ratio.unwrap() - 1.5).abs() < 0.1,
            "{:?}",
            b.p50_ratio
        );
        assert!(b.lines().contains("OUTSIDE"), "{}", b.lines());
    }

    #[test]
    fn one_run_each_shows_no_noise_to_judge_by() {
        let b = Beside::new("a view", &[run(10_000)], &[run(10_000)]);
        assert_eq!(b.within_noise, None);
    }
}
