//! Real-time setup: each measure is attempted, and every refusal falls back with one clear
//! warning. The report says which measures are in force.

use std::fmt;

/// What a process would like.
///
/// A SCHED_FIFO request also holds `/dev/cpu_dma_latency` at 0 for the life of the process
/// (no deep idle states, whose exit latency would add to every wake-up), and a memory lock
/// also pre-faults the stack. Any request sets the timer slack to its minimum.
#[derive(Debug, Clone, Default)]
pub struct RtRequest {
    /// SCHED_FIFO priority (1..=99), if any.
    pub fifo_priority: Option<i32>,
    /// Pin to this CPU, if any.
    pub cpu: Option<usize>,
    /// Lock all current and future memory (no page faults on the cyclic path).
    pub lock_memory: bool,
    /// With SCHED_FIFO: hold `/dev/cpu_dma_latency` at 0 (no deep idle states) while running.
    pub hold_dma_latency: bool,
}

/// SCHED_FIFO priority of an emulated robot controller (`krc-sim`): the real KRC is a machine
/// of its own, so its emulation outranks everything of the stack.
pub const KRC_PRIORITY: i32 = 90;
/// SCHED_FIFO priority of the plant, simulated or the FRI driver: it is the clock.
pub const PLANT_PRIORITY: i32 = 80;
/// SCHED_FIFO priority of the controller, which answers the plant.
pub const CONTROLLER_PRIORITY: i32 = 70;
/// SCHED_FIFO priority of any other real-time role.
pub const OTHER_PRIORITY: i32 = 60;

/// SCHED_FIFO priority of each real-time role. The plant is the clock and outranks the
/// controller, which answers it; a FRI link's emulated robot outranks both.
pub fn priority_for(role: &str) -> i32 {
    match role {
        "krc-sim" => KRC_PRIORITY,
        "plant" | "fri-driver" => PLANT_PRIORITY,
        "controller" => CONTROLLER_PRIORITY,
        _ => OTHER_PRIORITY,
    }
}

/// How much stack is touched before the loop starts, so that its pages are resident (and,
/// with the memory lock, stay so): far more than any loop of the stack uses.
pub const PREFAULT_STACK_BYTES: usize = 512 * 1024;

/// Which CPU each real-time service runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoreMap {
    /// The plant's CPU (None: not pinned).
    pub plant: Option<usize>,
    /// The controller's CPU (None: not pinned).
    pub controller: Option<usize>,
}

impl CoreMap {
    /// The default layout for the CPUs this process may use: with two or more, the plant and
    /// the controller each get one of their own (the last two, leaving CPU 0 to whatever the
    /// machine runs there when it has more); with one, they share it.
    pub fn default_for(cpus: &[usize]) -> Self {
        match cpus {
            [] => Self::unpinned(),
            [only] => Self::shared(*only),
            [.., a, b] => Self {
                plant: Some(*a),
                controller: Some(*b),
            },
        }
    }

    /// Both on one CPU.
    pub fn shared(cpu: usize) -> Self {
        Self {
            plant: Some(cpu),
            controller: Some(cpu),
        }
    }

    /// Neither pinned: the scheduler places them.
    pub fn unpinned() -> Self {
        Self {
            plant: None,
            controller: None,
        }
    }

    /// Parse `split`, `shared`, `none`, or `plant=N,controller=M`, given the allowed CPUs.
    pub fn parse(text: &str, cpus: &[usize]) -> Result<Self, String> {
        match text {
            "split" => {
                if cpus.len() < 2 {
                    return Err(format!(
                        "core map `split` needs two CPUs, this process may use {cpus:?}"
                    ));
                }
                Ok(Self::default_for(cpus))
            }
            "shared" => Ok(Self::shared(*cpus.last().unwrap_or(&0))),
            "none" => Ok(Self::unpinned()),
            explicit => {
                let mut map = Self::unpinned();
                for part in explicit.split(',') {
                    let (role, cpu) = part.split_once('=').ok_or_else(|| {
                        format!(
                            "bad core map `{text}` (expected split, shared, none or \
                             plant=N,controller=M)"
                        )
                    })?;
                    let cpu: usize = cpu
                        .trim()
                        .parse()
                        .map_err(|_| format!("bad CPU `{cpu}` in core map `{text}`"))?;
                    if !cpus.contains(&cpu) {
                        return Err(format!(
                            "CPU {cpu} in core map `{text}` is not one this process may use \
                             ({cpus:?})"
                        ));
                    }
                    match role.trim() {
                        "plant" => map.plant = Some(cpu),
                        "controller" => map.controller = Some(cpu),
                        other => {
                            return Err(format!(
                                "unknown role `{other}` in core map `{text}` (plant, controller)"
                            ))
                        }
                    }
                }
                Ok(map)
            }
        }
    }

    /// Whether both are pinned to the same CPU.
    pub fn is_shared(&self) -> bool {
        self.plant.is_some() && self.plant == self.controller
    }
}

impl fmt::Display for CoreMap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let cpu = |c: Option<usize>| c.map_or("any".to_string(), |c| c.to_string());
        write!(
            f,
            "plant={},controller={}",
            cpu(self.plant),
            cpu(self.controller)
        )
    }
}

/// The open `/dev/cpu_dma_latency`: the kernel keeps the latency request while it is open.
static DMA_LATENCY: std::sync::OnceLock<std::fs::File> = std::sync::OnceLock::new();

fn hold_cpu_dma_latency() -> Option<String> {
    use std::io::Write;
    if DMA_LATENCY.get().is_some() {
        return None;
    }
    let mut file = match std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
    {
        Ok(file) => file,
        Err(e) => return Some(e.to_string()),
    };
    // The kernel reads a binary i32: the longest tolerated wake-up latency, µs.
    if let Err(e) = file.write_all(&0i32.to_ne_bytes()) {
        return Some(e.to_string());
    }
    let _ = DMA_LATENCY.set(file);
    None
}

/// Touch `bytes` of stack below the caller, page by page, so that a deeper call on the
/// cyclic path never faults a page in.
#[inline(never)]
fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 16 * 1024;
    fn touch(depth: usize) {
        let mut chunk = [0u8; CHUNK];
        for i in (0..CHUNK).step_by(4096) {
            // SAFETY: a write within our own array; volatile so it is not optimised away.
            unsafe { std::ptr::write_volatile(chunk.as_mut_ptr().add(i), 1) };
        }
        if depth > 1 {
            touch(depth - 1);
        }
        std::hint::black_box(&chunk);
    }
    touch(bytes.div_ceil(CHUNK));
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
    if request.lock_memory && report.measures.last().is_some_and(|m| m.refused.is_none()) {
        prefault_stack(PREFAULT_STACK_BYTES);
        report.measures.push(Measure {
            name: format!("stack pre-faulted ({} KiB)", PREFAULT_STACK_BYTES / 1024),
            refused: None,
        });
    }
    if request.fifo_priority.is_some() && request.hold_dma_latency {
        report.measures.push(Measure {
            name: "cpu_dma_latency 0".into(),
            refused: hold_cpu_dma_latency(),
        });
    }
    // Timer slack: the default 50 µs would blur every wake-up of the 1 kHz loop.
    if request.fifo_priority.is_some() || request.cpu.is_some() || request.lock_memory {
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
    // One warning per refused measure, saying what the process does instead.
    for measure in &report.measures {
        if let Some(why) = &measure.refused {
            tracing::warn!(
                role,
                "real-time measure `{}` refused ({why}); running without it",
                measure.name
            );
        }
    }
    if !report.measures.is_empty() {
        tracing::info!(role, "real-time setup: {report}");
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Applies `request` on a thread of its own (every measure but the memory lock and the
    /// latency hold is per thread), and returns the report.
    fn apply_on_a_thread(request: RtRequest) -> RtReport {
        std::thread::spawn(move || apply("test", &request))
            .join()
            .expect("thread")
    }

    /// Every measure is listed under its name, in force or refused with a reason.
    fn assert_lists(report: &RtReport, names: &[String]) {
        let listed: Vec<&str> = report.measures.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(listed, names, "{report}");
        let text = report.to_string();
        for measure in &report.measures {
            let shown = match &measure.refused {
                None => format!("{}: on", measure.name),
                Some(why) => {
                    assert!(!why.is_empty(), "{measure:?}");
                    format!("{}: off ({why})", measure.name)
                }
            };
            assert!(text.contains(&shown), "{text} lacks `{shown}`");
        }
    }

    #[test]
    fn report_lists_every_measure() {
        let cpu = allowed_cpus()[0];
        // The memory lock, with the stack pre-faulted once it holds.
        let locked = apply_on_a_thread(RtRequest {
            fifo_priority: None,
            cpu: Some(cpu),
            lock_memory: true,
            hold_dma_latency: false,
        });
        let mut names = vec![format!("cpu {cpu}"), "mlockall".to_string()];
        if locked.measures[1].refused.is_none() {
            names.push(format!(
                "stack pre-faulted ({} KiB)",
                PREFAULT_STACK_BYTES / 1024
            ));
        }
        names.push("timer slack 1 ns".to_string());
        // SAFETY: plain syscall; the test process needs no locked memory.
        unsafe { libc::munlockall() };
        assert_lists(&locked, &names);
        // The real-time priority, with idle states held off.
        let fifo = apply_on_a_thread(RtRequest {
            fifo_priority: Some(1),
            cpu: None,
            lock_memory: false,
            hold_dma_latency: true,
        });
        assert_lists(
            &fifo,
            &[
                "SCHED_FIFO 1".to_string(),
                "cpu_dma_latency 0".to_string(),
                "timer slack 1 ns".to_string(),
            ],
        );
        assert_eq!(
            apply_on_a_thread(RtRequest::default()).to_string(),
            "no real-time measures requested"
        );
    }

    #[test]
    fn core_maps_parse_and_default_by_cpu_count() {
        let two = [0, 1];
        assert_eq!(
            CoreMap::default_for(&two),
            CoreMap {
                plant: Some(0),
                controller: Some(1)
            }
        );
        assert_eq!(CoreMap::default_for(&[3]), CoreMap::shared(3));
        assert_eq!(
            CoreMap::default_for(&[0, 1, 2, 3]),
            CoreMap {
                plant: Some(2),
                controller: Some(3)
            }
        );
        assert_eq!(
            CoreMap::parse("split", &two),
            Ok(CoreMap::default_for(&two))
        );
        assert!(CoreMap::parse("shared", &two).unwrap().is_shared());
        assert_eq!(CoreMap::parse("none", &two), Ok(CoreMap::unpinned()));
        let explicit = CoreMap::parse("plant=1,controller=0", &two).unwrap();
        assert_eq!((explicit.plant, explicit.controller), (Some(1), Some(0)));
        assert_eq!(explicit.to_string(), "plant=1,controller=0");
        assert!(CoreMap::parse("split", &[0])
            .unwrap_err()
            .contains("two CPUs"));
        assert!(CoreMap::parse("plant=7", &two)
            .unwrap_err()
            .contains("CPU 7"));
        assert!(CoreMap::parse("robot=0", &two)
            .unwrap_err()
            .contains("role"));
        assert!(CoreMap::parse("fast", &two)
            .unwrap_err()
            .contains("bad core map"));
    }

    #[test]
    fn roles_are_ranked() {
        assert!(priority_for("plant") > priority_for("controller"));
        assert!(priority_for("krc-sim") > priority_for("fri-driver"));
    }

    #[test]
    fn prefaulting_the_stack_returns() {
        prefault_stack(PREFAULT_STACK_BYTES);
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
