use clap::Parser;

fn main() -> std::process::ExitCode {
    runtime::service::exit_code(sim_plant::main_with(sim_plant::PlantArgs::parse()))
}
