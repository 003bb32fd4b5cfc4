//! Logging setup: `tracing` to stderr, with iceoryx2's own log routed into it.

use tracing_subscriber::EnvFilter;

/// Initialise logging for a process with the given role (plant, controller, supervisor).
/// Colours only when stderr is a terminal.
/// `RUST_LOG` overrides the default filter (`info`). iceoryx2 reports through `tracing`
/// (feature `tracing`) and is kept at warnings and above unless `RUST_LOG` asks for more.
pub fn init(role: &str) {
    use std::io::IsTerminal;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, never in a log file or a pipe.
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .try_init();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
    tracing::debug!(role, "logging initialised");
}
