//! What a run tells its user while it happens: one line per phase, a live status line on a
//! terminal (phase, elapsed plant time, force, torque, distance to goal), plain lines when the
//! output is not a terminal, and quiet or JSON modes for scripts.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use shared_types::{ObjectPoses, RobotState};

/// How much to print.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verbosity {
    /// Phase lines, a live status line on a terminal, the summary.
    Normal,
    /// The summary only.
    Quiet,
    /// Nothing but the summary as JSON on stdout.
    Json,
    /// Nothing at all (library use).
    Silent,
}

/// Prints a run's progress.
pub struct Reporter {
    verbosity: Verbosity,
    live: bool,
    status_shown: bool,
    last_status: Instant,
    phase: String,
}

const STATUS_PERIOD: Duration = Duration::from_millis(100);

impl Reporter {
    /// A reporter; the live status line only appears when stdout is a terminal.
    pub fn new(verbosity: Verbosity) -> Self {
        Self {
            verbosity,
            live: verbosity == Verbosity::Normal && std::io::stdout().is_terminal(),
            status_shown: false,
            last_status: Instant::now(),
            phase: String::new(),
        }
    }

    fn lines(&self) -> bool {
        self.verbosity == Verbosity::Normal
    }

    /// Print a line, first clearing the live status line.
    pub fn line(&mut self, text: &str) {
        if !self.lines() {
            return;
        }
        let mut out = std::io::stdout().lock();
        if self.status_shown {
            let _ = write!(out, "\r\x1b[2K");
            self.status_shown = false;
        }
        let _ = writeln!(out, "{text}");
    }

    /// A phase started.
    pub fn phase_started(&mut self, at: f64, index: usize, count: usize, name: &str) {
        self.phase = format!("{}/{count} {name}", index + 1);
        self.line(&format!("[{at:8.3} s] phase {}/{count}: {name}", index + 1));
    }

    /// Refresh the live status line (at most every 100 ms). `goal` is the goal position and
    /// the index of the goal object, if known.
    pub fn status(
        &mut self,
        state: Option<&RobotState>,
        truth: Option<&ObjectPoses>,
        goal: Option<([f64; 2], usize)>,
    ) {
        if !self.live || self.last_status.elapsed() < STATUS_PERIOD {
            return;
        }
        let Some(state) = state else { return };
        self.last_status = Instant::now();
        let f = state.wrench.force;
        let force = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        let distance = match (truth, goal) {
            (Some(t), Some((g, i))) if (t.count as usize) > i => {
                let p = t.poses[i].position;
                format!(
                    "{:6.1} mm",
                    ((p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2)).sqrt() * 1000.0
                )
            }
            _ => "     —".to_string(),
        };
        let mut out = std::io::stdout().lock();
        let _ = write!(
            out,
            "\r\x1b[2K  {:<16} t {:8.3} s  |F| {:6.2} N  tau_z {:+7.3} N·m  to goal {distance}",
            self.phase,
            state.stamp_ns as f64 * 1e-9,
            force,
            state.wrench.torque[2],
        );
        let _ = out.flush();
        self.status_shown = true;
    }

    /// The run is over: clear the status line.
    pub fn finish(&mut self) {
        if self.status_shown {
            let mut out = std::io::stdout().lock();
            let _ = write!(out, "\r\x1b[2K");
            let _ = out.flush();
            self.status_shown = false;
        }
    }
}
