use clap::Parser;

fn main() -> std::process::ExitCode {
    runtime::service::exit_code(recorder::main_with(recorder::RecorderArgs::parse()))
}
