//! How much a figure moved between the runs of one bench: the loops run in interleaved
//! blocks, so a host stall falls on one block of one loop, and the spread shows it.

use std::fmt::Write as _;

use serde::Serialize;

/// One figure's value in each run, and its range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSpread {
    /// What it is, with its unit.
    pub figure: String,
    /// Its value in each run, in order.
    pub per_run: Vec<f64>,
    /// The smallest.
    pub min: f64,
    /// The largest.
    pub max: f64,
}

impl RunSpread {
    /// The spread of `per_run` (min and max 0 without any run).
    pub fn new(figure: &str, per_run: Vec<f64>) -> Self {
        let min = per_run.iter().copied().fold(f64::INFINITY, f64::min);
        let max = per_run.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (min, max) = if per_run.is_empty() {
            (0.0, 0.0)
        } else {
            (min, max)
        };
        Self {
            figure: figure.to_string(),
            per_run,
            min,
            max,
        }
    }
}

/// The spreads as lines of a report's table.
pub(crate) fn spread_lines(out: &mut String, runs: u64, spreads: &[RunSpread]) {
    let _ = writeln!(out, "spread over {runs} runs (min – max, then each run):");
    for s in spreads {
        let each: Vec<String> = s.per_run.iter().map(|v| format!("{v:.1}")).collect();
        let _ = writeln!(
            out,
            "  {:<46} {:>8.1} – {:<8.1} [{}]",
            s.figure,
            s.min,
            s.max,
            each.join(", ")
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spread_is_the_range_of_the_runs() {
        let s = RunSpread::new("x (µs)", vec![3.0, 1.5, 2.0]);
        assert_eq!((s.min, s.max), (1.5, 3.0));
        let mut out = String::new();
        spread_lines(&mut out, 3, &[s]);
        assert!(out.contains("1.5 – 3.0"), "{out}");
        assert!(out.contains("[3.0, 1.5, 2.0]"), "{out}");
        assert_eq!(RunSpread::new("none", vec![]).max, 0.0);
    }
}
