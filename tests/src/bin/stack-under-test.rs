//! The supervisor's multi-call executable, built inside this package so that the end-to-end
//! tests run exactly the build cargo made for them (same profile, same features).

use clap::Parser;

fn main() -> std::process::ExitCode {
    supervisor::main_with(supervisor::Cli::parse())
}
