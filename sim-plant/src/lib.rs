//! The simulated plant: a Rapier world built from a scene file, its simulated force/torque
//! sensor, and the plant process loop that publishes robot state and applies twist commands.

pub mod friction;
pub mod plant;
pub mod replay;
pub mod sensor;
pub mod trace;
pub mod validation;
pub mod world;

use anyhow::Result;
use runtime::service::ServiceArgs;

/// Command line of the plant process.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "sim-plant",
    about = "Simulated robot plant (Rapier physics) of the push stack"
)]
pub struct PlantArgs {
    #[command(flatten)]
    pub service: ServiceArgs,
    /// Write a per-cycle CSV trace here when stopping.
    #[arg(long)]
    pub trace: Option<std::path::PathBuf>,
    /// Realtime: write every cycle's timestamps (CSV) here when stopping.
    #[arg(long)]
    pub timing: Option<std::path::PathBuf>,
    /// Stop after this many cycles.
    #[arg(long)]
    pub cycles: Option<u64>,
    /// Realtime: the command deadline after each tick, µs.
    #[arg(long, default_value_t = plant::DEFAULT_COMMAND_DEADLINE_US)]
    pub deadline_us: u64,
    /// The robot file whose protective limits the plant enforces (default: the defaults of
    /// a robot file).
    #[arg(long)]
    pub robot: Option<std::path::PathBuf>,
}

impl PlantArgs {
    /// The command line these arguments are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        runtime::service::CommandLine::default()
            .with(self.service.to_args())
            .option("trace", self.trace.as_ref().map(|p| p.display()))
            .option("timing", self.timing.as_ref().map(|p| p.display()))
            .option("cycles", self.cycles)
            .value("deadline-us", self.deadline_us)
            .option("robot", self.robot.as_ref().map(|p| p.display()))
            .into_args()
    }
}

/// The plant process: start-up, then the loop until told to stop.
pub fn main_with(args: PlantArgs) -> Result<()> {
    let started = runtime::service::start("plant", &args.service)?;
    let mut options = plant::PlantOptions::new(&args.service.instance, args.service.clock);
    options.trace = args.trace;
    options.timing = args.timing;
    options.max_cycles = args.cycles;
    options.wait = args.service.wait_settings();
    options.command_deadline = std::time::Duration::from_micros(args.deadline_us);
    if let Some(path) = &args.robot {
        options.protective = shared_types::robot::load_robot_file(path)?.protective;
    }
    plant::run(&started.task, &options)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn plant_arguments_survive_their_command_line() {
        let own = [
            "--trace=/tmp/trace.csv",
            "--timing=/tmp/timing.csv",
            "--cycles=1234",
            "--deadline-us=321",
            "--robot=/tmp/robot.toml",
        ];
        let line = ["plant"]
            .into_iter()
            .chain(runtime::service::EVERY_SERVICE_FLAG);
        let every_flag = PlantArgs::parse_from(line.chain(own));
        runtime::service::check_round_trip(&[every_flag], PlantArgs::to_args).unwrap();
    }
}
