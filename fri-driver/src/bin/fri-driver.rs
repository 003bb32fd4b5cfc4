//! `fri-driver`: the push stack's plant on a KUKA LWR 4+ over FRI 1.x.

use clap::Parser;

fn main() -> std::process::ExitCode {
    runtime::service::exit_code(fri_driver::driver::main_with(
        fri_driver::driver::DriverArgs::parse(),
    ))
}
