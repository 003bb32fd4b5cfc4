//! Helpers shared by the end-to-end tests: the executable under test, task variants, running
//! the CLI, watching a live run, reading traces.
#![allow(dead_code)] // each test file uses a different subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The stack's multi-call executable, as cargo built it for these tests.
pub fn supervisor_exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_stack-under-test"))
}

/// A scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join("pushstack-tests")
        .join(format!("{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// The default task text with textual replacements applied (each must match).
pub fn default_task_with(replacements: &[(&str, &str)]) -> String {
    let mut text = shared_types::schema::DEFAULT_TASK_TOML.to_string();
    for (from, to) in replacements {
        assert!(text.contains(from), "default task has no `{from}`");
        text = text.replacen(from, to, 1);
    }
    text
}

/// Result of one CLI run.
pub struct CliRun {
    /// Process output.
    pub output: Output,
    /// Parsed `--summary` JSON, if written.
    pub summary: Option<serde_json::Value>,
}

impl CliRun {
    /// Standard output as text.
    pub fn stdout(&self) -> String {
        String::from_utf8_lossy(&self.output.stdout).into_owned()
    }
    /// Standard error as text.
    pub fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.stderr).into_owned()
    }
    /// Exit code.
    pub fn code(&self) -> Option<i32> {
        self.output.status.code()
    }
    /// A numeric summary field.
    pub fn number(&self, field: &str) -> f64 {
        self.summary
            .as_ref()
            .and_then(|s| s[field].as_f64())
            .unwrap_or_else(|| {
                panic!(
                    "summary has no number `{field}`:\n{}\n{}",
                    self.stdout(),
                    self.stderr()
                )
            })
    }
}

/// Run `supervisor run [task] args...` writing the summary JSON into `dir`.
pub fn run_cli(dir: &Path, task: Option<&Path>, args: &[&str]) -> CliRun {
    let summary_path = dir.join(format!("summary-{}.json", unique()));
    let mut command = Command::new(supervisor_exe());
    command.arg("run");
    if let Some(task) = task {
        command.arg(task);
    }
    command.arg("--summary").arg(&summary_path).args(args);
    let output = command.output().expect("run supervisor");
    let summary = std::fs::read_to_string(&summary_path)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok());
    CliRun { output, summary }
}

fn unique() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::SeqCst)
}

/// Pids of live processes whose command line contains `needle`.
pub fn processes_with(needle: &str) -> Vec<i32> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return found;
    };
    for entry in entries.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<i32>().ok())
        else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let text = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        // Zombies have an empty command line and are not running.
        if text.contains(needle) && pid != std::process::id() as i32 {
            found.push(pid);
        }
    }
    found
}

/// A supervisor started in the background, its stdout lines timestamped as they arrive.
pub struct LiveRun {
    /// The supervisor process.
    pub child: std::process::Child,
    /// The instance name it runs under.
    pub instance: String,
    lines: std::sync::mpsc::Receiver<(std::time::Instant, String)>,
    /// Every line seen so far, with its arrival time.
    pub seen: Vec<(std::time::Instant, String)>,
}

impl LiveRun {
    /// Start `supervisor run <args>` under a fresh instance name.
    pub fn start(tag: &str, args: &[&str]) -> Self {
        let instance = format!("{tag}-{}-{}", std::process::id(), unique());
        let mut child = Command::new(supervisor_exe())
            .arg("run")
            .args(["--instance", &instance])
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("start supervisor");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                if tx.send((std::time::Instant::now(), line)).is_err() {
                    break;
                }
            }
        });
        Self {
            child,
            instance,
            lines,
            seen: Vec::new(),
        }
    }

    /// Wait for a stdout line containing `needle`; returns its arrival time.
    pub fn wait_for_line(
        &mut self,
        needle: &str,
        timeout: std::time::Duration,
    ) -> Option<std::time::Instant> {
        if let Some((t, _)) = self.seen.iter().find(|(_, l)| l.contains(needle)) {
            return Some(*t);
        }
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.lines.recv_timeout(left) {
                Ok((t, line)) => {
                    let hit = line.contains(needle);
                    self.seen.push((t, line));
                    if hit {
                        return Some(t);
                    }
                }
                Err(_) => return None,
            }
        }
    }

    /// Pid of one of this run's services (`plant` or `controller`).
    pub fn service_pid(&self, service: &str) -> Option<i32> {
        processes_with(&format!("{service} --instance {} ", self.instance))
            .into_iter()
            .next()
    }

    /// Wait for the supervisor to exit; returns its exit code and all of stdout.
    pub fn finish(mut self) -> (Option<i32>, String) {
        let status = self.child.wait().expect("wait supervisor");
        while let Ok(line) = self.lines.recv_timeout(std::time::Duration::from_secs(2)) {
            self.seen.push(line);
        }
        let text = self
            .seen
            .iter()
            .map(|(_, l)| l.as_str())
            .collect::<Vec<_>>()
            .join("\n");
        (status.code(), text)
    }
}

/// Send a signal.
pub fn signal(pid: i32, signal: i32) {
    // SAFETY: plain kill(2).
    unsafe { libc::kill(pid, signal) };
}

/// One row of a plant trace, as far as the fault tests need it.
#[derive(Debug, Clone, Copy)]
pub struct TraceRow {
    /// Plant cycle.
    pub cycle: u64,
    /// Status bits.
    pub status: u32,
    /// Applied command's seq (None: held).
    pub command_seq: Option<u64>,
    /// Commanded linear velocity.
    pub command: [f64; 3],
}

/// Read a plant trace CSV.
pub fn read_trace(path: &Path) -> Vec<TraceRow> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (c_cycle, c_status, c_seq, c_vx) = (
        col("cycle"),
        col("status"),
        col("command_seq"),
        col("cmd_vx"),
    );
    lines
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let seq: i64 = f[c_seq].parse().expect("command_seq");
            TraceRow {
                cycle: f[c_cycle].parse().expect("cycle"),
                status: f[c_status].parse().expect("status"),
                command_seq: (seq >= 0).then_some(seq as u64),
                command: [
                    f[c_vx].parse().expect("vx"),
                    f[c_vx + 1].parse().expect("vy"),
                    f[c_vx + 2].parse().expect("vz"),
                ],
            }
        })
        .collect()
}

/// After the controller's last command, how many cycles still moved before the plant held, and
/// whether it held from then on to the end. None if the trace has no command at all.
pub fn cycles_to_hold(rows: &[TraceRow]) -> Option<(usize, bool)> {
    let last_seq = rows.iter().filter_map(|r| r.command_seq).max()?;
    let first = rows.iter().position(|r| r.command_seq == Some(last_seq))?;
    let after = &rows[first + 1..];
    let still_moving = after
        .iter()
        .take_while(|r| r.status & shared_types::status::HOLDING == 0)
        .count();
    let held_after = after[still_moving..]
        .iter()
        .all(|r| r.status & shared_types::status::HOLDING != 0 && r.command == [0.0; 3]);
    Some((still_moving, held_after))
}
