//! `supervisor soak`: pushes back to back, on both clocks, with random faults injected into
//! the real processes, and after every trial the checks a long unattended session needs: the
//! fault was named, the robot stopped, nothing outlived the run, nothing piled up in shared
//! memory or in the run directories, and the next run succeeds.
//!
//! Every trial is a `supervisor run` of the default task as a user would start it, this
//! executable run as a child process; faults are real signals to the real services.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::launch::own_executable;

/// Arguments of `supervisor soak`.
#[derive(Debug, Clone, clap::Args)]
pub struct SoakArgs {
    /// Start trials for this many minutes (the last one runs to its end).
    #[arg(long, default_value_t = 1.0)]
    pub minutes: f64,
    /// Seed of the draws of faults, clocks and moments.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write every trial and the table as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Where the trials' traces, summaries and logs go while they are checked (default: a
    /// fresh folder under the temp directory, removed at the end).
    #[arg(long)]
    pub scratch: Option<PathBuf>,
}

/// A fault the soak injects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fault {
    /// Nothing: an undisturbed run.
    None,
    /// SIGKILL of the simulated plant.
    KillPlant,
    /// SIGKILL of the controller.
    KillController,
    /// SIGKILL of the recorder.
    KillRecorder,
    /// SIGKILL of the supervisor itself.
    KillSupervisor,
    /// SIGSTOP of the controller (a process that hangs).
    StopController,
    /// A recorder that takes 1.5 s to come up.
    SlowRecorder,
}

/// The slow recorder's delay: longer than any state-silence limit, shorter than a start step.
const SLOW_RECORDER_MS: u64 = 1500;
/// The plant's stale-command limit (cycles); a held plant moves at most this many after the
/// controller's last command.
const HOLD_CYCLES: usize = 3;
/// A run that has not ended this long after its fault has hung.
const RUN_BOUND: Duration = Duration::from_secs(90);

impl Fault {
    const ALL: [Fault; 7] = [
        Fault::None,
        Fault::KillPlant,
        Fault::KillController,
        Fault::KillRecorder,
        Fault::KillSupervisor,
        Fault::StopController,
        Fault::SlowRecorder,
    ];

    /// As the table shows it.
    pub fn label(self) -> &'static str {
        match self {
            Fault::None => "none",
            Fault::KillPlant => "kill -9 plant",
            Fault::KillController => "kill -9 controller",
            Fault::KillRecorder => "kill -9 recorder",
            Fault::KillSupervisor => "kill -9 supervisor",
            Fault::StopController => "SIGSTOP controller",
            Fault::SlowRecorder => "slow recorder",
        }
    }

    /// The service signalled, by its subcommand; `None` for the supervisor or no signal.
    fn target(self) -> Option<&'static str> {
        match self {
            Fault::KillPlant => Some("plant"),
            Fault::KillController | Fault::StopController => Some("controller"),
            Fault::KillRecorder => Some("recorder"),
            Fault::None | Fault::KillSupervisor | Fault::SlowRecorder => None,
        }
    }

    fn signal(self) -> Option<libc::c_int> {
        match self {
            Fault::StopController => Some(libc::SIGSTOP),
            Fault::KillPlant
            | Fault::KillController
            | Fault::KillRecorder
            | Fault::KillSupervisor => Some(libc::SIGKILL),
            Fault::None | Fault::SlowRecorder => None,
        }
    }

    fn records(self) -> bool {
        matches!(self, Fault::KillRecorder | Fault::SlowRecorder)
    }

    /// The run must succeed despite it.
    fn harmless(self) -> bool {
        matches!(self, Fault::None | Fault::SlowRecorder)
    }
}

/// One trial and what its checks found.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    /// Its number, from 1.
    pub index: usize,
    /// `lockstep` or `realtime`.
    pub clock: &'static str,
    /// The fault drawn.
    pub fault: Fault,
    /// Whether the fault was injected: a run may end before its moment comes.
    pub injected: bool,
    /// "success", or the failure the supervisor reported.
    pub outcome: String,
    /// From the signal to the supervisor's FAULT line (to the last service gone, when the
    /// supervisor itself was killed), ms.
    pub detection_ms: Option<f64>,
    /// Cycles the plant moved after the controller's last command (none when the plant was
    /// killed).
    pub moved_cycles: Option<usize>,
    /// Processes of the run still alive after it.
    pub orphans: usize,
    /// Entries in shared memory and iceoryx2's folder, after the trial (and its check run)
    /// less before.
    pub shm_growth: i64,
    /// Entries in the user's folder of run directories, after less before.
    pub run_dir_growth: i64,
    /// After a fault: whether the undisturbed run that followed succeeded.
    pub next_run_ok: Option<bool>,
    /// Every check that failed, in words.
    pub problems: Vec<String>,
}

/// The soak's result.
#[derive(Debug, Serialize)]
pub struct SoakReport {
    /// The seed.
    pub seed: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Every trial.
    pub trials: Vec<Trial>,
}

impl SoakReport {
    /// Trials with at least one failed check.
    pub fn failed(&self) -> usize {
        self.trials
            .iter()
            .filter(|t| !t.problems.is_empty())
            .count()
    }

    /// The table: one line per trial, then per fault the count and detection times.
    pub fn table(&self) -> String {
        let mut out = String::new();
        out.push_str(
            "| # | clock | fault | injected | outcome | detected (ms) | moved (cycles) | orphans | shm Δ | run dir Δ | next run | checks |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for t in &self.trials {
            let outcome: String = t.outcome.chars().take(70).collect();
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                t.index,
                t.clock,
                t.fault.label(),
                if t.injected {
                    "yes"
                } else {
                    "no (ended first)"
                },
                outcome,
                t.detection_ms.map_or("–".into(), |ms| format!("{ms:.0}")),
                t.moved_cycles.map_or("–".into(), |c| c.to_string()),
                t.orphans,
                t.shm_growth,
                t.run_dir_growth,
                match t.next_run_ok {
                    Some(true) => "ok",
                    Some(false) => "FAILED",
                    None => "–",
                },
                if t.problems.is_empty() {
                    "pass".to_string()
                } else {
                    format!("FAIL: {}", t.problems.join("; "))
                }
            ));
        }
        out.push_str(
            "\n| fault | trials | injected | passed | detection median (ms) | detection max (ms) |\n\
             |---|---|---|---|---|---|\n",
        );
        for fault in Fault::ALL {
            let of: Vec<&Trial> = self.trials.iter().filter(|t| t.fault == fault).collect();
            if of.is_empty() {
                continue;
            }
            let mut times: Vec<f64> = of.iter().filter_map(|t| t.detection_ms).collect();
            times.sort_by(f64::total_cmp);
            let median = (!times.is_empty()).then(|| times[times.len() / 2]);
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} |\n",
                fault.label(),
                of.len(),
                of.iter().filter(|t| t.injected).count(),
                of.iter().filter(|t| t.problems.is_empty()).count(),
                median.map_or("–".into(), |ms| format!("{ms:.0}")),
                times.last().map_or("–".into(), |ms| format!("{ms:.0}")),
            ));
        }
        out.push_str(&format!(
            "\n{} trials in {:.0} s (seed {}), {} with a failed check.\n",
            self.trials.len(),
            self.wall_s,
            self.seed,
            self.failed()
        ));
        out
    }
}

/// `supervisor soak`.
pub fn main_with(args: SoakArgs) -> ExitCode {
    runtime::logging::init("supervisor");
    runtime::signals::install();
    match soak(&args) {
        Ok(report) => {
            print!("{}", report.table());
            if let Some(path) = &args.json {
                let json = serde_json::to_string_pretty(&report).unwrap_or_default();
                if let Err(e) = std::fs::write(path, json) {
                    eprintln!("error: cannot write {}: {e}", path.display());
                    return ExitCode::from(crate::EXIT_STARTUP);
                }
            }
            if report.failed() == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(crate::EXIT_TASK_FAILED)
            }
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(crate::EXIT_STARTUP)
        }
    }
}

/// Run trials until the time is up (or a termination signal comes).
pub fn soak(args: &SoakArgs) -> Result<SoakReport> {
    if !(args.minutes.is_finite() && args.minutes > 0.0 && args.minutes <= 24.0 * 60.0) {
        anyhow::bail!("--minutes must be in (0, 1440], not {}", args.minutes);
    }
    let exe = own_executable()?;
    let (scratch, owned) = match &args.scratch {
        Some(dir) => (dir.clone(), false),
        None => (
            std::env::temp_dir().join(format!("pushstack-soak-{}", std::process::id())),
            true,
        ),
    };
    std::fs::create_dir_all(&scratch)
        .with_context(|| format!("cannot create {}", scratch.display()))?;
    let run_root = runtime::paths::instances_dir()?;
    let iceoryx2_dir = runtime::paths::iceoryx2_dir()?;
    let mut rng = StdRng::seed_from_u64(args.seed);
    let started = Instant::now();
    let budget = Duration::from_secs_f64(args.minutes * 60.0);
    let mut trials = Vec::new();
    while started.elapsed() < budget && !runtime::signals::stop_requested() {
        let index = trials.len() + 1;
        let fault = Fault::ALL[rng.random_range(0..Fault::ALL.len())];
        let clock = if rng.random_bool(0.5) {
            "lockstep"
        } else {
            "realtime"
        };
        // Lockstep finishes the default task in about a second of wall time, realtime in its
        // plant time: the moment is drawn within the run's likely span.
        let window = if clock == "lockstep" { 1.0 } else { 8.0 };
        let moment = Duration::from_secs_f64(rng.random_range(0.0..window));
        let trial = run_trial(
            &exe,
            &scratch,
            (&run_root, &iceoryx2_dir),
            index,
            clock,
            fault,
            moment,
        )?;
        let line = format!(
            "trial {index}: {clock}, {}: {}{}",
            fault.label(),
            trial.outcome,
            if trial.problems.is_empty() {
                String::new()
            } else {
                format!(" -- FAIL: {}", trial.problems.join("; "))
            }
        );
        eprintln!("{line}");
        trials.push(trial);
    }
    if owned {
        std::fs::remove_dir_all(&scratch).ok();
    }
    Ok(SoakReport {
        seed: args.seed,
        wall_s: started.elapsed().as_secs_f64(),
        trials,
    })
}

/// One `supervisor run` under way.
struct RunningStack {
    child: Child,
    lines: Receiver<(Instant, String)>,
    seen: Vec<(Instant, String)>,
    summary: PathBuf,
    trace: PathBuf,
}

impl RunningStack {
    fn start(
        exe: &Path,
        scratch: &Path,
        instance: &str,
        clock: &str,
        fault: Fault,
    ) -> Result<Self> {
        let summary = scratch.join(format!("{instance}.json"));
        let trace = scratch.join(format!("{instance}.csv"));
        let mut command = Command::new(exe);
        command
            .arg("run")
            .arg(format!("--instance={instance}"))
            .arg(format!("--clock={clock}"))
            .arg("--trace")
            .arg(&trace)
            .arg("--summary")
            .arg(&summary)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(
                std::fs::File::create(scratch.join(format!("{instance}.log")))
                    .context("cannot create a trial's log")?,
            ));
        if fault.records() {
            command
                .arg("--record")
                .arg(scratch.join(format!("{instance}.mcap")));
        }
        if fault == Fault::SlowRecorder {
            command.env(recorder::START_DELAY_VAR, SLOW_RECORDER_MS.to_string());
        }
        let mut child = command
            .spawn()
            .context("cannot start a trial's supervisor")?;
        let stdout = child.stdout.take().expect("piped");
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send((Instant::now(), line)).is_err() {
                    break;
                }
            }
        });
        Ok(Self {
            child,
            lines,
            seen: Vec::new(),
            summary,
            trace,
        })
    }

    /// Wait for a line containing `needle`; false if the run ended or `bound` passed first.
    fn wait_for(&mut self, needle: &str, bound: Duration) -> bool {
        let deadline = Instant::now() + bound;
        loop {
            if self.seen.iter().any(|(_, l)| l.contains(needle)) {
                return true;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left.min(Duration::from_millis(50))) {
                Ok(line) => self.seen.push(line),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) if !left.is_zero() => {}
                Err(_) => return false,
            }
        }
    }

    fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// Wait for the supervisor to exit (killing it past `bound`), with every line it printed.
    fn finish(&mut self, bound: Duration) -> bool {
        let deadline = Instant::now() + bound;
        let ended = loop {
            if let Ok(Some(_)) = self.child.try_wait() {
                break true;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                break false;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        // The reader thread ends with the pipe; take what it still holds.
        while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
            self.seen.push(line);
        }
        ended
    }

    /// "success", or the reported failure.
    fn outcome(&self) -> (Option<bool>, String) {
        let summary = std::fs::read_to_string(&self.summary)
            .ok()
            .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok());
        match summary {
            Some(s) if s["success"].as_bool() == Some(true) => (Some(true), "success".into()),
            Some(s) => (
                Some(false),
                s["failure"].as_str().unwrap_or("failed").to_string(),
            ),
            None => (None, "no summary".into()),
        }
    }
}

/// Pids of live processes of `instance` (the services, given `--instance=NAME`).
fn processes_of(instance: &str) -> Vec<i32> {
    crate::launch::processes_with(&format!("--instance={instance} "))
}

/// The pid of service `name` of `instance`.
fn service_pid(instance: &str, name: &str) -> Option<i32> {
    let word = format!(" {name} ");
    processes_of(instance)
        .into_iter()
        .find(|pid| crate::launch::command_line(*pid).contains(&word))
}

/// Entries under `dir`, recursively (0 if it does not exist).
fn entries(dir: &Path) -> i64 {
    let Ok(list) = std::fs::read_dir(dir) else {
        return 0;
    };
    list.flatten()
        .map(|e| {
            1 + if e.file_type().is_ok_and(|t| t.is_dir()) {
                entries(&e.path())
            } else {
                0
            }
        })
        .sum()
}

/// What iceoryx2 keeps on the machine: shared memory and its folder of node and service files.
fn shared_memory_entries(iceoryx2_dir: &Path) -> i64 {
    entries(Path::new("/dev/shm")) + entries(iceoryx2_dir)
}

/// Cycles the plant moved after the controller's last command took effect, from its trace.
fn moved_after_last_command(trace: &Path) -> Result<usize> {
    let text = std::fs::read_to_string(trace)
        .with_context(|| format!("cannot read {}", trace.display()))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().context("empty trace")?.split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("the trace has no column {name}"))
    };
    let seq_col = col("command_seq")?;
    let command_cols = sim_plant::trace::APPLIED_TWIST_COLUMNS
        .map(col)
        .into_iter()
        .collect::<Result<Vec<_>>>()?;
    let rows: Vec<(i64, bool)> = lines
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let seq = f.get(seq_col).and_then(|s| s.parse().ok()).unwrap_or(-1);
            let moving = command_cols
                .iter()
                .any(|&c| f.get(c).and_then(|v| v.parse::<f64>().ok()) != Some(0.0));
            (seq, moving)
        })
        .collect();
    let Some(last_seq) = rows.iter().map(|r| r.0).max().filter(|s| *s >= 0) else {
        return Ok(0);
    };
    let first = rows.iter().position(|r| r.0 == last_seq).unwrap_or(0);
    Ok(rows[first + 1..].iter().filter(|r| r.1).count())
}

fn run_trial(
    exe: &Path,
    scratch: &Path,
    (run_root, iceoryx2_dir): (&Path, &Path),
    index: usize,
    clock: &'static str,
    fault: Fault,
    moment: Duration,
) -> Result<Trial> {
    let shm_before = shared_memory_entries(iceoryx2_dir);
    let dirs_before = entries(run_root);
    let instance = format!("soak-{}-{index}", std::process::id());
    let mut problems = Vec::new();
    let mut stack = RunningStack::start(exe, scratch, &instance, clock, fault)?;
    let started = stack.wait_for("phase 1/", Duration::from_secs(30));
    if !started {
        problems.push("the stack did not start its first phase within 30 s".to_string());
    }

    // The fault, at its moment.
    let mut injected_at = None;
    if started {
        if let Some(signal) = fault.signal() {
            let until = Instant::now() + moment;
            while Instant::now() < until && stack.running() {
                stack.wait_for("\u{0}never", Duration::from_millis(20));
            }
            let pid = match fault.target() {
                Some(service) => service_pid(&instance, service),
                None => Some(stack.child.id() as i32),
            };
            if let Some(pid) = pid.filter(|_| stack.running()) {
                // SAFETY: kill(2) on a process of this trial's run.
                unsafe { libc::kill(pid, signal) };
                injected_at = Some(Instant::now());
            }
        }
    }
    let injected = injected_at.is_some() || fault.signal().is_none();

    let ended = stack.finish(RUN_BOUND);
    if !ended {
        problems.push(format!(
            "the run did not end within {} s",
            RUN_BOUND.as_secs()
        ));
    }
    let mut detection_ms = None;
    if let Some(at) = injected_at {
        if fault == Fault::KillSupervisor {
            // Nobody is left to name it: the services must go by themselves.
            let deadline = at + Duration::from_secs(5);
            while !processes_of(&instance).is_empty() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            if processes_of(&instance).is_empty() {
                detection_ms = Some(at.elapsed().as_secs_f64() * 1e3);
            } else {
                problems.push("services outlived the killed supervisor by 5 s".to_string());
            }
        } else {
            detection_ms = stack
                .seen
                .iter()
                .find(|(_, l)| l.contains("FAULT:"))
                .map(|(t, _)| t.saturating_duration_since(at).as_secs_f64() * 1e3);
        }
    }

    // Nothing of the run may outlive it (a stopped controller included).
    let deadline = Instant::now() + Duration::from_secs(3);
    while !processes_of(&instance).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    let orphans = processes_of(&instance);
    if !orphans.is_empty() {
        problems.push(format!("{} processes outlived the run", orphans.len()));
        for pid in &orphans {
            // SAFETY: kill(2) on a leftover of this trial, so the soak can go on.
            unsafe {
                libc::kill(*pid, libc::SIGCONT);
                libc::kill(*pid, libc::SIGKILL);
            }
        }
    }

    let (success, mut outcome) = stack.outcome();
    if fault == Fault::KillSupervisor && injected_at.is_some() {
        outcome = "supervisor killed; services gone".into();
    } else if fault.harmless() || injected_at.is_none() {
        if success != Some(true) {
            problems.push(format!("an undisturbed run failed: {outcome}"));
        }
    } else if let Some(service) = fault.target() {
        let fault_line = stack.seen.iter().find(|(_, l)| l.contains("FAULT:"));
        if success != Some(false) || !outcome.contains(service) {
            problems.push(format!("the {service}'s fault was not named: {outcome}"));
        }
        if fault_line.is_none() {
            problems.push("no FAULT line".to_string());
        }
    }

    // The robot stopped: the plant moved at most the stale limit after the last command.
    let mut moved_cycles = None;
    if fault != Fault::KillPlant || injected_at.is_none() {
        match moved_after_last_command(&stack.trace) {
            Ok(moved) => {
                if moved > HOLD_CYCLES {
                    problems.push(format!(
                        "the plant moved {moved} cycles after the last command"
                    ));
                }
                moved_cycles = Some(moved);
            }
            Err(e) => problems.push(format!("no plant trace: {e:#}")),
        }
    }

    // After a fault, an undisturbed run must succeed; it also sweeps what the fault left.
    let next_run_ok = if injected_at.is_some() {
        let next = format!("{instance}-next");
        let mut check = RunningStack::start(exe, scratch, &next, "lockstep", Fault::None)?;
        let ended = check.finish(RUN_BOUND);
        let ok = ended && check.outcome().0 == Some(true);
        if !ok {
            problems.push(format!("the next run failed: {}", check.outcome().1));
        }
        for file in [&check.summary, &check.trace] {
            std::fs::remove_file(file).ok();
        }
        std::fs::remove_file(scratch.join(format!("{next}.log"))).ok();
        Some(ok)
    } else {
        None
    };
    let shm_growth = shared_memory_entries(iceoryx2_dir) - shm_before;
    let run_dir_growth = entries(run_root) - dirs_before;
    if shm_growth > 0 {
        problems.push(format!("{shm_growth} more entries in shared memory"));
    }
    if run_dir_growth > 0 {
        problems.push(format!("{run_dir_growth} more entries in the run root"));
    }
    // A trial's files are checked; what a failed one left stays for a look.
    if problems.is_empty() {
        for ext in ["json", "csv", "log", "mcap"] {
            std::fs::remove_file(scratch.join(format!("{instance}.{ext}"))).ok();
        }
    }
    Ok(Trial {
        index,
        clock,
        fault,
        injected,
        outcome,
        detection_ms,
        moved_cycles,
        orphans: orphans.len(),
        shm_growth,
        run_dir_growth,
        next_run_ok,
        problems,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plants_moves_after_the_last_command_are_counted_from_its_trace() {
        let dir = std::env::temp_dir().join(format!("soak-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let trace = dir.join("t.csv");
        let header = "seq,status,command_seq,applied_twist.linear.x,applied_twist.linear.y,\
                      applied_twist.linear.z,applied_twist.angular.x,applied_twist.angular.y,\
                      applied_twist.angular.z";
        let rows = [
            "0,0,1,0,0.05,0,0,0,0",
            "1,0,2,0,0.05,0,0,0,0",
            // The last command, then two stale cycles that still apply it, then the hold.
            "2,0,3,0,0.05,0,0,0,0",
            "3,0,3,0,0.05,0,0,0,0",
            "4,0,3,0,0.05,0,0,0,0",
            "5,1,-1,0,0,0,0,0,0",
        ];
        std::fs::write(
            &trace,
            format!("# comment\n{header}\n{}\n", rows.join("\n")),
        )
        .unwrap();
        assert_eq!(moved_after_last_command(&trace).unwrap(), 2);
        std::fs::write(&trace, "seq,status\n0,0\n").unwrap();
        assert!(moved_after_last_command(&trace)
            .unwrap_err()
            .to_string()
            .contains("command_seq"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_table_counts_per_fault() {
        let trial = |fault, problems: Vec<String>, detection_ms| Trial {
            index: 1,
            clock: "lockstep",
            fault,
            injected: true,
            outcome: "x".into(),
            detection_ms,
            moved_cycles: Some(0),
            orphans: 0,
            shm_growth: 0,
            run_dir_growth: 0,
            next_run_ok: Some(true),
            problems,
        };
        let report = SoakReport {
            seed: 3,
            wall_s: 60.0,
            trials: vec![
                trial(Fault::KillPlant, vec![], Some(4.0)),
                trial(Fault::KillPlant, vec!["bad".into()], Some(9.0)),
                trial(Fault::None, vec![], None),
            ],
        };
        assert_eq!(report.failed(), 1);
        let table = report.table();
        assert!(
            table.contains("| kill -9 plant | 2 | 2 | 1 | 9 | 9 |"),
            "{table}"
        );
        assert!(table.contains("FAIL: bad"), "{table}");
        assert!(table.contains("3 trials in 60 s (seed 3), 1 with a failed check."));
    }
}
