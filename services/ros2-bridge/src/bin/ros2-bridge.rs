use clap::Parser;

fn main() -> std::process::ExitCode {
    runtime::service::exit_code(ros2_bridge::main_with(ros2_bridge::BridgeArgs::parse()))
}
