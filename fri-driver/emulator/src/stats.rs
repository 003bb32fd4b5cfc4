//! Link statistics over the last 100 packets, and the quality they earn.

use fri_driver::codec::{Quality, Statistics};

use super::config::{QualityLevel, QualityThresholds};

/// Number of packets the averages cover.
pub const STATS_WINDOW: usize = 100;

/// Averages of the window, in f64 before they are narrowed for the wire.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Averages {
    answer_rate: f64,
    latency_s: f64,
    jitter_s: f64,
}

/// Outcome of every measurement whose answer deadline has passed.
///
/// Each slot holds the answer latency in seconds, or `None` for a miss. An empty window
/// earns no quality: the KRC has no evidence that the remote is there.
#[derive(Clone, Debug)]
pub(crate) struct LinkStats {
    window: [Option<f64>; STATS_WINDOW],
    len: usize,
    next: usize,
    miss_counter: u32,
    consecutive_misses: u32,
}

impl LinkStats {
    pub(crate) fn new() -> Self {
        LinkStats {
            window: [None; STATS_WINDOW],
            len: 0,
            next: 0,
            miss_counter: 0,
            consecutive_misses: 0,
        }
    }

    fn push(&mut self, slot: Option<f64>) {
        self.window[self.next] = slot;
        self.next = (self.next + 1) % STATS_WINDOW;
        self.len = (self.len + 1).min(STATS_WINDOW);
    }

    /// The measurement was answered in time, `latency_s` after it was sent.
    pub(crate) fn record_answer(&mut self, latency_s: f64) {
        self.consecutive_misses = 0;
        self.push(Some(latency_s));
    }

    /// The measurement was not answered in time.
    pub(crate) fn record_miss(&mut self) {
        self.consecutive_misses = self.consecutive_misses.saturating_add(1);
        self.miss_counter = self.miss_counter.saturating_add(1);
        self.push(None);
    }

    /// Slots from oldest to newest.
    fn chronological(&self) -> impl Iterator<Item = Option<f64>> + '_ {
        let start = if self.len < STATS_WINDOW {
            0
        } else {
            self.next
        };
        (0..self.len).map(move |i| self.window[(start + i) % STATS_WINDOW])
    }

    /// Latency is the mean over answered packets. Jitter is the mean absolute change of
    /// latency between consecutive answered packets: it measures how steady the remote is,
    /// independent of how slow it is.
    fn averages(&self) -> Averages {
        if self.len == 0 {
            return Averages::default();
        }
        let mut answered = 0usize;
        let mut latency_sum = 0.0;
        let mut jitter_sum = 0.0;
        let mut previous: Option<f64> = None;
        for latency in self.chronological().flatten() {
            answered += 1;
            latency_sum += latency;
            if let Some(p) = previous {
                jitter_sum += (latency - p).abs();
            }
            previous = Some(latency);
        }
        Averages {
            answer_rate: answered as f64 / self.len as f64,
            latency_s: if answered > 0 {
                latency_sum / answered as f64
            } else {
                0.0
            },
            jitter_s: if answered > 1 {
                jitter_sum / (answered - 1) as f64
            } else {
                0.0
            },
        }
    }

    /// The statistics block of the next measurement.
    pub(crate) fn statistics(&self) -> Statistics {
        let a = self.averages();
        let miss_rate = if self.len == 0 {
            0.0
        } else {
            1.0 - a.answer_rate
        };
        Statistics {
            answer_rate: a.answer_rate as f32,
            latency: a.latency_s as f32,
            jitter: a.jitter_s as f32,
            miss_rate: miss_rate as f32,
            miss_counter: self.miss_counter,
        }
    }

    fn meets(&self, a: &Averages, level: &QualityLevel, cycle_s: f64) -> bool {
        a.answer_rate >= level.min_answer_rate
            && a.latency_s <= level.max_latency_cycles * cycle_s
            && a.jitter_s <= level.max_jitter_cycles * cycle_s
            && self.consecutive_misses <= level.max_consecutive_misses
    }

    /// The best level whose thresholds the window meets.
    pub(crate) fn quality(&self, thresholds: &QualityThresholds, cycle_s: f64) -> Quality {
        if self.len == 0 {
            return Quality::Unacceptable;
        }
        let a = self.averages();
        [
            (Quality::Perfect, &thresholds.perfect),
            (Quality::Ok, &thresholds.ok),
            (Quality::Bad, &thresholds.bad),
        ]
        .into_iter()
        .find(|(_, level)| self.meets(&a, level, cycle_s))
        .map_or(Quality::Unacceptable, |(q, _)| q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_forgets_packets_older_than_100() {
        let mut s = LinkStats::new();
        for _ in 0..50 {
            s.record_miss();
        }
        for _ in 0..100 {
            s.record_answer(1e-4);
        }
        let st = s.statistics();
        assert_eq!(st.answer_rate, 1.0);
        assert_eq!(st.miss_rate, 0.0);
        assert_eq!(st.miss_counter, 50);
    }

    #[test]
    fn jitter_is_mean_change_between_answers() {
        let mut s = LinkStats::new();
        for l in [1e-4, 3e-4, 1e-4, 3e-4] {
            s.record_answer(l);
            s.record_miss();
        }
        let st = s.statistics();
        assert!((f64::from(st.jitter) - 2e-4).abs() < 1e-9);
        assert!((f64::from(st.latency) - 2e-4).abs() < 1e-9);
        assert_eq!(st.answer_rate, 0.5);
    }
}
