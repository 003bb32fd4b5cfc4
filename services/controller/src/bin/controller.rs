use clap::Parser;

fn main() -> std::process::ExitCode {
    runtime::service::exit_code(controller::main_with(controller::ControllerArgs::parse()))
}
