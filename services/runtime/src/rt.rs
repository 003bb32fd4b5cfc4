//! Real-time setup: each measure is attempted, and every refusal falls back with one clear
//! warning. The report says which measures are in force.

use std::fmt;

/// What a process would like.
#[derive(Debug, Clone, Default)]
pub struct RtRequest {
    /// SCHED_FIFO priority (1..=99), if any.
    pub fifo_priority: Option<i32>,
    /// Pin to this CPU, if any.
    pub cpu: Option<usize>,
    /// Lock all current and future memory (no page faults on the cyclic path).
    pub lock_memory: bool,
}

/// One measure and whether it took effect.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Measure {
    /// e.g. `SCHED_FIFO 80`.
    pub name: String,
    /// `None` if in force, otherwise why not.
    pub refused: Option<String>,
}

/// Which measures are in force.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtReport {
    /// Every measure that was attempted.
    pub measures: Vec<Measure>,
}

impl fmt::Display for RtReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.measures.is_empty() {
            return write!(f, "no real-time measures requested");
        }
        let parts: Vec<String> = self
            .measures
            .iter()
            .map(|m| match &m.refused {
                None => format!("{}: on", m.name),
                Some(why) => format!("{}: off ({why})", m.name),
            })
            .collect();
        write!(f, "{}", parts.join(", "))
    }
}

/// The CPUs this process may run on.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: cpu_set_t is plain data filled by the kernel.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return vec![0];
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|cpu| libc::CPU_ISSET(*cpu, &set))
            .collect()
    }
}

fn last_os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Attempt each requested measure, then log one line: info if all took effect, one warning
/// naming the refused ones otherwise.
pub fn apply(role: &str, request: &RtRequest) -> RtReport {
    let mut report = RtReport::default();
    if let Some(cpu) = request.cpu {
        // SAFETY: cpu_set_t is plain data; sched_setaffinity(0) applies to this thread, which
        // is the process's only real-time thread.
        let refused = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_ZERO(&mut set);
            libc::CPU_SET(cpu, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
                None
            } else {
                Some(last_os_error())
            }
        };
        report.measures.push(Measure {
            name: format!("cpu {cpu}"),
            refused,
        });
    }
    if request.lock_memory {
        // SAFETY: plain syscall.
        let refused = if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            None
        } else {
            Some(last_os_error())
        };
        report.measures.push(Measure {
            name: "mlockall".into(),
            refused,
        });
    }
    if let Some(priority) = request.fifo_priority {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: plain syscall on a value we own.
        let refused = if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            None
        } else {
            Some(last_os_error())
        };
        report.measures.push(Measure {
            name: format!("SCHED_FIFO {priority}"),
            refused,
        });
    }
    // Timer slack: the default 50 µs would blur every wake-up of the 1 kHz loop.
    if request.fifo_priority.is_some() || request.cpu.is_some() {
        // SAFETY: plain prctl.
        let refused = if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1) } == 0 {
            None
        } else {
            Some(last_os_error())
        };
        report.measures.push(Measure {
            name: "timer slack 1 ns".into(),
            refused,
        });
    }
    if report.measures.iter().any(|m| m.refused.is_some()) {
        tracing::warn!(
            role,
            "real-time setup incomplete, running without the refused measures: {report}"
        );
    } else if !report.measures.is_empty() {
        tracing::info!(role, "real-time setup: {report}");
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_lists_every_measure() {
        let report = apply(
            "test",
            &RtRequest {
                fifo_priority: None,
                cpu: Some(0),
                lock_memory: false,
            },
        );
        let text = report.to_string();
        assert!(text.contains("cpu 0"), "{text}");
        assert!(text.contains("timer slack"), "{text}");
    }

    #[test]
    fn this_process_may_run_somewhere() {
        assert!(!allowed_cpus().is_empty());
    }

    #[test]
    fn an_impossible_cpu_is_refused_not_fatal() {
        let report = apply(
            "test",
            &RtRequest {
                cpu: Some(1000),
                ..Default::default()
            },
        );
        assert!(report.measures[0].refused.is_some());
        assert!(report.to_string().contains("off"));
    }
}
