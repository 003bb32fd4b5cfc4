//! `krc-sim`: the KRC emulator on loopback UDP, for running a remote against without a
//! robot (see [`fri_driver::krc_sim`]).

use clap::Parser;

fn main() -> std::process::ExitCode {
    runtime::service::exit_code(fri_driver::krc_sim::main_with(
        fri_driver::krc_sim::KrcSimArgs::parse(),
    ))
}
