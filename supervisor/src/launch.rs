//! Launching the services as child processes, and reaping them on every exit path.
//!
//! The supervisor is a multi-call executable: it re-executes itself with the hidden `plant`
//! or `controller` subcommand, so `cargo run -p supervisor` needs nothing else built. Each child
//! is told the supervisor's pid and asks the kernel for SIGTERM when the supervisor dies, so no
//! service outlives it.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

/// The executable that provides the services: this one.
pub fn own_executable() -> Result<PathBuf> {
    std::env::current_exe().context("cannot find the supervisor's own executable")
}
use runtime::ClockMode;

/// One launched service.
pub struct Service {
    /// `plant` or `controller`.
    pub name: &'static str,
    child: Child,
    exited: Option<ExitStatus>,
}

/// All launched services. Dropping it terminates whatever still runs.
#[derive(Default)]
pub struct Services {
    list: Vec<Service>,
}

/// What every service is started with.
pub struct LaunchSpec<'a> {
    /// Instance name.
    pub instance: &'a str,
    /// The resolved task file.
    pub task_file: &'a Path,
    /// Clock mode.
    pub clock: ClockMode,
    /// The multi-call executable that provides the services (normally this one).
    pub exe: &'a Path,
}

impl Services {
    /// Start `name` (`plant` or `controller`) with the common arguments plus `extra`.
    pub fn launch(
        &mut self,
        name: &'static str,
        spec: &LaunchSpec,
        extra: &[String],
    ) -> Result<()> {
        let mut args: Vec<String> = vec![
            "--task".into(),
            spec.task_file.display().to_string(),
            "--clock".into(),
            spec.clock.name().into(),
        ];
        args.extend_from_slice(extra);
        self.launch_with(name, spec, &args)
    }

    /// Start `name` with only the instance and the parent pid, plus `args`: for services that
    /// need no task (the recorder).
    pub fn launch_with(
        &mut self,
        name: &'static str,
        spec: &LaunchSpec,
        args: &[String],
    ) -> Result<()> {
        let mut command = Command::new(spec.exe);
        command
            .arg(name)
            .arg("--instance")
            .arg(spec.instance)
            .arg("--parent-pid")
            .arg(std::process::id().to_string())
            .args(args);
        // Services log warnings and errors unless the user asks for more.
        if std::env::var_os("RUST_LOG").is_none() {
            command.env("RUST_LOG", "warn");
        }
        let child = command
            .spawn()
            .with_context(|| format!("cannot start the {name} ({})", spec.exe.display()))?;
        tracing::debug!(name, pid = child.id(), "launched");
        self.list.push(Service {
            name,
            child,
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

    /// Pid of a running service.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.list
            .iter()
            .find(|s| s.name == name && s.exited.is_none())
            .map(|s| s.child.id())
    }

    /// Ask every service to stop (SIGTERM), wait up to `grace`, then kill what is left.
    /// Returns the names of services that had to be killed.
    pub fn stop_all(&mut self, grace: Duration) -> Vec<&'static str> {
        for service in &self.list {
            if service.exited.is_none() {
                // SAFETY: plain kill(2) on our own child's pid.
                unsafe { libc::kill(service.child.id() as libc::pid_t, libc::SIGTERM) };
            }
        }
        let deadline = Instant::now() + grace;
        let mut killed = Vec::new();
        for service in &mut self.list {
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

/// The run directory of an instance (resolved task file, traces).
pub fn run_dir(instance: &str) -> PathBuf {
    std::env::temp_dir().join("pushstack").join(instance)
}
