//! Helpers shared by the end-to-end tests: the executable under test, task variants, running
//! the CLI, watching a live run, reading traces.
#![allow(dead_code)] // each test file uses a different subset

pub mod netns;
pub mod python;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Output};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The stack's multi-call executable, as cargo built it for these tests.
pub fn supervisor_exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_stack-under-test"))
}

/// A fresh scratch directory, of its own for every call: tests of one file run at once and
/// may share a name.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join("pushstack-tests").join(format!(
        "{name}-{}-{}",
        std::process::id(),
        unique()
    ));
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

/// One realtime stack (or emulated KRC) of a test file at a time. Each runs on 1- to 2-ms
/// deadlines; where real-time scheduling is refused, two side by side on a 2-core machine miss
/// them and the emulated KRC rightly aborts the link. A failed test does not block the others.
pub fn alone_on_the_machine() -> std::sync::MutexGuard<'static, ()> {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A UDP port free on loopback right now.
pub fn free_udp_port() -> u16 {
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("a free port");
    socket.local_addr().expect("address").port()
}

fn unique() -> u64 {
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::SeqCst)
}

/// Pids of live processes whose command line contains `needle`.
pub fn processes_with(needle: &str) -> Vec<i32> {
    supervisor::launch::processes_with(needle)
}

/// The command line of a process, its arguments separated by spaces ("" once it is gone).
pub fn command_line(pid: i32) -> String {
    supervisor::launch::command_line(pid)
}

/// A supervisor started in the background, its stdout lines timestamped as they arrive.
pub struct LiveRun {
    /// The supervisor process.
    pub child: std::process::Child,
    /// The instance name it runs under.
    pub instance: String,
    /// Where the supervisor's and the services' standard error goes.
    pub stderr_path: PathBuf,
    lines: std::sync::mpsc::Receiver<(Instant, String)>,
    /// Every line seen so far, with its arrival time.
    pub seen: Vec<(Instant, String)>,
}

impl LiveRun {
    /// Start `supervisor run <args>` under a fresh instance name.
    pub fn start(tag: &str, args: &[&str]) -> Self {
        Self::start_with(tag, args, |_| {})
    }

    /// [`LiveRun::start`] with the command adjusted by `configure` before it is spawned.
    pub fn start_with(tag: &str, args: &[&str], configure: impl FnOnce(&mut Command)) -> Self {
        Self::start_from(Command::new(supervisor_exe()), tag, args, configure)
    }

    /// [`LiveRun::start_with`] in the test host `ns` (see [`netns`]).
    pub fn start_in_host(
        ns: &str,
        tag: &str,
        args: &[&str],
        configure: impl FnOnce(&mut Command),
    ) -> Self {
        Self::start_from(netns::in_host(ns, &supervisor_exe()), tag, args, configure)
    }

    /// `command` (the supervisor, or a wrapper that runs it) given `run <args>`.
    fn start_from(
        mut command: Command,
        tag: &str,
        args: &[&str],
        configure: impl FnOnce(&mut Command),
    ) -> Self {
        let instance = format!("{tag}-{}-{}", std::process::id(), unique());
        // Standard error goes to a file, not a pipe: the services inherit it, and a pipe whose
        // reader is gone would end them by SIGPIPE at their next log line, standing in for
        // the shutdown a test checks.
        let stderr_path = scratch("live-run").join(format!("{instance}.stderr"));
        let stderr = std::fs::File::create(&stderr_path).expect("stderr file");
        command
            .arg("run")
            .args(["--instance", &instance])
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(stderr);
        configure(&mut command);
        let mut child = command.spawn().expect("start supervisor");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                if tx.send((Instant::now(), line)).is_err() {
                    break;
                }
            }
        });
        Self {
            child,
            instance,
            stderr_path,
            lines,
            seen: Vec::new(),
        }
    }

    /// Wait for a stdout line containing `needle`; returns its arrival time and its text.
    pub fn wait_for(&mut self, needle: &str, timeout: Duration) -> Option<(Instant, String)> {
        if let Some(hit) = self.seen.iter().find(|(_, l)| l.contains(needle)) {
            return Some(hit.clone());
        }
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok((t, line)) => {
                    let hit = line.contains(needle);
                    self.seen.push((t, line.clone()));
                    if hit {
                        return Some((t, line));
                    }
                }
                Err(_) => return None,
            }
        }
    }

    /// Wait for a stdout line containing `needle`; returns its arrival time.
    pub fn wait_for_line(&mut self, needle: &str, timeout: Duration) -> Option<Instant> {
        self.wait_for(needle, timeout).map(|(t, _)| t)
    }

    /// Every stdout line seen so far and the standard error, for a failure message.
    pub fn transcript(&self) -> String {
        let stdout = self
            .seen
            .iter()
            .map(|(_, l)| l.as_str())
            .collect::<Vec<_>>()
            .join("\n");
        let stderr = std::fs::read_to_string(&self.stderr_path).unwrap_or_default();
        format!("{stdout}\n--- stderr ---\n{stderr}")
    }

    /// Pid of one of this run's services (`plant`, `controller`, `fri-driver`, `krc-sim`,
    /// `recorder`): matched on the service's own command line, never the supervisor's.
    pub fn service_pid(&self, service: &str) -> Option<i32> {
        let instance = format!("--instance={} ", self.instance);
        processes_with(&instance)
            .into_iter()
            .find(|pid| command_line(*pid).contains(&format!(" {service} ")))
    }

    /// Wait for the supervisor to exit; returns how it ended and all of stdout.
    pub fn finish_status(mut self) -> (ExitStatus, String) {
        let status = self.child.wait().expect("wait supervisor");
        while let Ok(line) = self.lines.recv_timeout(Duration::from_secs(2)) {
            self.seen.push(line);
        }
        let text = self
            .seen
            .iter()
            .map(|(_, l)| l.as_str())
            .collect::<Vec<_>>()
            .join("\n");
        (status, text)
    }

    /// Wait for the supervisor to exit; returns its exit code and all of stdout.
    pub fn finish(self) -> (Option<i32>, String) {
        let (status, text) = self.finish_status();
        (status.code(), text)
    }
}

/// Wait for the supervisor to name the death of `service`, killed by SIGKILL: as the exit
/// of its child process or, should the registry notice first, as its dead iceoryx2 node.
/// Returns when the line came.
pub fn wait_for_death(service: &str, run: &mut LiveRun, label: &str) -> Instant {
    let (at, line) = run
        .wait_for(&format!("FAULT: the {service}"), Duration::from_secs(10))
        .unwrap_or_else(|| panic!("{label}: no fault named:\n{}", run.transcript()));
    let exited = format!("FAULT: the {service} exited unexpectedly (signal: 9 (SIGKILL))");
    let dead = format!("FAULT: the {service}'s iceoryx2 node is dead (its process died)");
    assert!(
        line.ends_with(&exited) || line.ends_with(&dead),
        "{label}: the fault does not name the {service}'s death: {line}"
    );
    at
}

/// The plant time a supervisor line starts with (`[   1.234 s] ...`), s.
pub fn plant_time_of(line: &str) -> f64 {
    line.trim_start_matches('[')
        .split(" s]")
        .next()
        .and_then(|t| t.trim().parse().ok())
        .unwrap_or_else(|| panic!("no plant time in `{line}`"))
}

/// Send a signal.
pub fn signal(pid: i32, signal: i32) {
    // SAFETY: plain kill(2).
    unsafe { libc::kill(pid, signal) };
}

/// Whether no process of `instance` (any service: its command line carries `--instance
/// <instance> `) is left, waiting up to 5 s for them to go.
pub fn no_services_left(instance: &str) -> bool {
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if processes_with(&format!("--instance={instance} ")).is_empty() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Every robot state an instance's plant publishes, as a subscriber of the stack's own topic
/// sees them: read on a thread of its own while the test drives the run.
pub struct StateWatch {
    stop: Arc<AtomicBool>,
    /// The newest seq seen plus one (0: none yet).
    newest: Arc<AtomicU64>,
    /// Signals to send once a state of a cycle is seen: see [`StateWatch::signal_at`].
    trigger: Arc<Trigger>,
    thread: Option<std::thread::JoinHandle<Vec<shared_types::RobotState>>>,
}

impl StateWatch {
    /// Subscribe to `instance`'s robot states; returns once subscribed.
    pub fn start(instance: &str) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let newest = Arc::new(AtomicU64::new(0));
        let trigger = Arc::new(Trigger::default());
        let (ready_tx, ready) = std::sync::mpsc::channel();
        let thread = {
            let (stop, newest, instance) = (stop.clone(), newest.clone(), instance.to_string());
            let trigger = trigger.clone();
            std::thread::spawn(move || {
                // A loaded machine may leave this thread unscheduled for hundreds of
                // milliseconds, thousands of lockstep cycles: a real-time priority, where the
                // machine grants it, keeps its reading (and the signals it sends) close to the
                // plant. Below the stack's own services (70 and up).
                let param = libc::sched_param { sched_priority: 50 };
                // SAFETY: plain syscall on this thread with a value we own; a refusal only
                // leaves the thread at its normal priority.
                unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
                let topic = shared_types::Topics::new(&instance).robot_state();
                let node = runtime::ipc::node("test-watch", &instance).expect("watch node");
                let states = runtime::ipc::Inbox::<shared_types::RobotState>::open_with_buffer(
                    &node,
                    &topic,
                    runtime::ipc::TopicKind::Cyclic,
                    runtime::ipc::MAX_BUFFER,
                )
                .expect("subscribe to the robot states");
                ready_tx.send(()).expect("test waiting");
                let mut seen = Vec::new();
                loop {
                    // Checked before the drain, so that the drain after a stop request reads
                    // what arrived up to it.
                    let stopping = stop.load(Ordering::SeqCst);
                    while let Some(state) = states.next().expect("receive a state") {
                        newest.fetch_max(state.seq + 1, Ordering::SeqCst);
                        trigger.fire_at(state.seq);
                        seen.push(state);
                    }
                    if stopping {
                        return seen;
                    }
                    let _ = states.wait_until(runtime::clock::now_ns() + 1_000_000);
                }
            })
        };
        ready.recv().expect("the watch subscribed");
        Self {
            stop,
            newest,
            trigger,
            thread: Some(thread),
        }
    }

    /// Send each `(pid, signal)`, in order, from the watching thread the moment it reads a
    /// state of cycle `seq` or later: the nearest a test comes to acting at a given plant
    /// time, however fast the plant runs.
    pub fn signal_at(&self, seq: u64, signals: &[(i32, i32)]) {
        *self.trigger.signals.lock().expect("trigger") = signals.to_vec();
        self.trigger.at.store(seq + 1, Ordering::SeqCst);
    }

    /// Wait for the signals of [`StateWatch::signal_at`] to go out; returns the seq of the
    /// state that set them off, and when they went.
    pub fn wait_signalled(&self, timeout: Duration) -> Option<(u64, Instant)> {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Some(seq) = self.trigger.fired.load(Ordering::SeqCst).checked_sub(1) {
                let sent_at = self.trigger.sent_at.lock().expect("trigger").expect("sent");
                return Some((seq, sent_at));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }

    /// The newest state's seq (its plant cycle), if any came.
    pub fn newest_seq(&self) -> Option<u64> {
        self.newest.load(Ordering::SeqCst).checked_sub(1)
    }

    /// Wait until a state of cycle `seq` or later has been published; returns the newest seq.
    pub fn wait_for_seq(&self, seq: u64, timeout: Duration) -> Option<u64> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.newest_seq() {
                Some(newest) if newest >= seq => return Some(newest),
                _ if Instant::now() >= deadline => return None,
                _ => std::thread::sleep(Duration::from_micros(200)),
            }
        }
    }

    /// Stop watching; every state seen, in arrival order.
    pub fn stop(mut self) -> Vec<shared_types::RobotState> {
        self.stop.store(true, Ordering::SeqCst);
        self.thread
            .take()
            .expect("watch thread")
            .join()
            .expect("watch thread")
    }
}

/// The armed signals of a [`StateWatch`]; nothing armed while `at` is 0.
#[derive(Default)]
struct Trigger {
    /// The cycle plus one.
    at: AtomicU64,
    /// What to send to whom.
    signals: std::sync::Mutex<Vec<(i32, i32)>>,
    /// The seq that set it off, plus one.
    fired: AtomicU64,
    /// When the signal went out.
    sent_at: std::sync::Mutex<Option<Instant>>,
}

impl Trigger {
    fn fire_at(&self, seq: u64) {
        let at = self.at.load(Ordering::SeqCst);
        if at == 0 || seq + 1 < at || self.fired.load(Ordering::SeqCst) != 0 {
            return;
        }
        for (pid, sig) in self.signals.lock().expect("trigger").iter() {
            signal(*pid, *sig);
        }
        *self.sent_at.lock().expect("trigger") = Some(Instant::now());
        self.fired.store(seq + 1, Ordering::SeqCst);
    }
}

impl Drop for StateWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// One row of a plant trace, as far as the fault tests need it.
#[derive(Debug, Clone, Copy)]
pub struct TraceRow {
    /// Plant cycle.
    pub cycle: u64,
    /// TCP position and yaw.
    pub tcp: [f64; 4],
    /// Status bits.
    pub status: u32,
    /// Applied command's seq (None: held).
    pub command_seq: Option<u64>,
    /// Applied twist: linear then angular.
    pub command: [f64; 6],
    /// Measured force (tool frame), N.
    pub force: [f64; 3],
}

impl TraceRow {
    /// Held still: the hold bit, and nothing applied on any of the six axes.
    pub fn is_hold(&self) -> bool {
        self.status & shared_types::status::HOLDING != 0 && self.command == [0.0; 6]
    }
}

/// The trace's columns of the applied twist, linear then angular.
pub const TRACE_APPLIED_TWIST: [&str; 6] = sim_plant::trace::APPLIED_TWIST_COLUMNS;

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
    let tcp = [
        "tcp_pose.position.x",
        "tcp_pose.position.y",
        "tcp_pose.position.z",
        "tcp_pose.yaw",
    ]
    .map(col);
    let command = TRACE_APPLIED_TWIST.map(col);
    let force = ["wrench.force.x", "wrench.force.y", "wrench.force.z"].map(col);
    let (c_cycle, c_status, c_seq) = (col("seq"), col("status"), col("command_seq"));
    lines
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let number = |c: usize| -> f64 { f[c].parse().expect("a number") };
            let seq: i64 = f[c_seq].parse().expect("command_seq");
            TraceRow {
                cycle: f[c_cycle].parse().expect("cycle"),
                tcp: tcp.map(number),
                status: f[c_status].parse().expect("status"),
                command_seq: (seq >= 0).then_some(seq as u64),
                command: command.map(number),
                force: force.map(number),
            }
        })
        .collect()
}

/// Where the controller's last command first took effect, and the rows after it.
pub fn after_last_command(rows: &[TraceRow]) -> Option<(TraceRow, &[TraceRow])> {
    let last_seq = rows.iter().filter_map(|r| r.command_seq).max()?;
    let first = rows.iter().position(|r| r.command_seq == Some(last_seq))?;
    Some((rows[first], &rows[first + 1..]))
}
