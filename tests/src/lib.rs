//! Helpers for the end-to-end tests: find (or build) the supervisor executable, write task
//! variants, run the CLI and read its summary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The supervisor executable of this build profile, built on first use if it is missing (for
/// `cargo test -p tests` without the rest of the workspace).
pub fn supervisor_exe() -> PathBuf {
    static EXE: OnceLock<PathBuf> = OnceLock::new();
    EXE.get_or_init(|| {
        // The test binary lives in target/<profile>/deps/.
        let test_exe = std::env::current_exe().expect("test executable path");
        let profile_dir = test_exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile>/deps layout")
            .to_path_buf();
        let exe = profile_dir.join("supervisor");
        let profile = profile_dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("debug");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut build = Command::new(cargo);
        build.args(["build", "-q", "-p", "supervisor"]);
        if profile == "release" {
            build.arg("--release");
        }
        // Always ask cargo: it is a no-op when the binary is up to date, and it never leaves
        // the tests running against a stale build.
        let status = build.status().expect("cargo build -p supervisor");
        assert!(status.success(), "building the supervisor failed");
        assert!(exe.exists(), "{} missing after build", exe.display());
        exe
    })
    .clone()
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
