//! `krc-sim`: the KRC emulator on loopback UDP, for running a remote against without a
//! robot (see [`krc_emulator::sim`]).

use clap::Parser;

fn main() -> std::process::ExitCode {
    runtime::service::exit_code(krc_emulator::sim::main_with(
        krc_emulator::sim::KrcSimArgs::parse(),
    ))
}
