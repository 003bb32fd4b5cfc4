use clap::Parser;

fn main() -> std::process::ExitCode {
    supervisor::main_with(supervisor::Cli::parse())
}
