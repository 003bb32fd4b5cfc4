//! Launching the services as child processes, and reaping them on every exit path.
//!
//! The supervisor is a multi-call executable: it re-executes itself with a hidden subcommand
//! (`plant`, `controller`, ...: [`crate::children`]), so `cargo run -p supervisor` needs
//! nothing else built. Each child is told the supervisor's pid and asks the kernel for SIGTERM
//! when the supervisor dies, so no service outlives it.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::children;

/// The executable that provides the services: this one.
pub fn own_executable() -> Result<PathBuf> {
    std::env::current_exe().context("cannot find the supervisor's own executable")
}

/// One launched service.
pub struct Service {
    /// Its subcommand: `plant`, `controller`, ...
    pub name: &'static str,
    child: Child,
    exited: Option<ExitStatus>,
}

/// How long the recorder may take to finish its file after SIGTERM: it drains its buffers and
/// writes the MCAP summary, which a loaded machine can stretch to seconds. Killed sooner, the
/// recording would be cut short.
pub const RECORDER_GRACE: Duration = Duration::from_secs(15);

/// All launched services. Dropping it terminates whatever still runs.
#[derive(Default)]
pub struct Services {
    list: Vec<Service>,
}

impl Services {
    /// Start a child: this executable with the child's subcommand and its arguments.
    pub fn launch<C: children::Child>(&mut self, exe: &Path, child: &C) -> Result<()> {
        let name = C::NAME;
        let mut command = Command::new(exe);
        command.arg(name).args(child.args());
        // Services log warnings and errors unless the user asks for more.
        if std::env::var_os("RUST_LOG").is_none() {
            command.env("RUST_LOG", "warn");
        }
        let process = command
            .spawn()
            .with_context(|| format!("cannot start the {name} ({})", exe.display()))?;
        tracing::debug!(name, pid = process.id(), "launched");
        self.list.push(Service {
            name,
            child: process,
            exited: None,
        });
        Ok(())
    }

    /// The first service found to have exited since the last call, with its status.
    pub fn poll_exited(&mut self) -> Option<(&'static str, ExitStatus)> {
        for service in &mut self.list {
            if service.exited.is_none() {
                if let Ok(Some(status)) = service.child.try_wait() {
                    service.exited = Some(status);
                    return Some((service.name, status));
                }
            }
        }
        None
    }

    /// The first exit since the last call, as the cause to name: a service that ended
    /// cleanly did so because the plant announced its last state, so the plant's own exit,
    /// if it follows within `grace` (once its logs are written), is named instead.
    pub fn poll_exit_cause(
        &mut self,
        plant: &'static str,
        grace: Duration,
    ) -> Option<(&'static str, ExitStatus)> {
        let (service, status) = self.poll_exited()?;
        if service != plant && status.success() {
            if let Some(plant_status) = self.wait_for_exit(plant, grace) {
                return Some((plant, plant_status));
            }
        }
        Some((service, status))
    }

    /// The exit status of the service `name`, if it has exited since the last look.
    pub fn poll_exited_service(&mut self, name: &str) -> Option<ExitStatus> {
        let service = self
            .list
            .iter_mut()
            .find(|s| s.name == name && s.exited.is_none())?;
        let status = service.child.try_wait().ok().flatten()?;
        service.exited = Some(status);
        Some(status)
    }

    /// Waits up to `within` for the running service `name` to exit; its status if it did.
    fn wait_for_exit(&mut self, name: &str, within: Duration) -> Option<ExitStatus> {
        let service = self
            .list
            .iter_mut()
            .find(|s| s.name == name && s.exited.is_none())?;
        let until = Instant::now() + within;
        loop {
            if let Ok(Some(status)) = service.child.try_wait() {
                service.exited = Some(status);
                return Some(status);
            }
            if Instant::now() >= until {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Pid of a running service.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.list
            .iter()
            .find(|s| s.name == name && s.exited.is_none())
            .map(|s| s.child.id())
    }

    /// Ask every service to stop (SIGTERM), wait up to `grace` (the recorder up to
    /// [`RECORDER_GRACE`]), then kill what is left. Returns the names of services that had to
    /// be killed.
    pub fn stop_all(&mut self, grace: Duration) -> Vec<&'static str> {
        for service in &self.list {
            if service.exited.is_none() {
                // SAFETY: plain kill(2) on our own child's pid.
                unsafe { libc::kill(service.child.id() as libc::pid_t, libc::SIGTERM) };
            }
        }
        let asked = Instant::now();
        let mut killed = Vec::new();
        for service in &mut self.list {
            let deadline = asked
                + match service.name {
                    "recorder" => grace.max(RECORDER_GRACE),
                    _ => grace,
                };
            while service.exited.is_none() {
                match service.child.try_wait() {
                    Ok(Some(status)) => service.exited = Some(status),
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(2))
                    }
                    _ => {
                        let _ = service.child.kill();
                        service.exited = service.child.wait().ok();
                        killed.push(service.name);
                        break;
                    }
                }
            }
        }
        killed
    }
}

impl Drop for Services {
    fn drop(&mut self) {
        let killed = self.stop_all(Duration::from_secs(2));
        if !killed.is_empty() {
            tracing::warn!(?killed, "services did not stop in time and were killed");
        }
    }
}

/// A fresh instance name: unique per process and per start on this machine.
pub fn fresh_instance() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("{}-{:08x}", std::process::id(), nanos)
}

/// Pids of live processes (this one aside) whose command line, its arguments joined by
/// spaces, contains `needle`: how the services of an instance are found from outside it.
pub fn processes_with(needle: &str) -> Vec<i32> {
    let own = std::process::id() as i32;
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|entry| entry.file_name().to_str()?.parse::<i32>().ok())
        // Zombies have an empty command line and are not running.
        .filter(|&pid| pid != own && command_line(pid).contains(needle))
        .collect()
}

/// The command line of a process, its arguments joined by spaces ("" once it is gone).
pub fn command_line(pid: i32) -> String {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .map(|c| String::from_utf8_lossy(&c).replace('\0', " "))
        .unwrap_or_default()
}
