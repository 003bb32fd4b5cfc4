//! The simulated plant: a Rapier world built from a scene file, its simulated force/torque
//! sensor, and the plant process loop that publishes robot state and applies twist commands.

pub mod plant;
pub mod sensor;
pub mod trace;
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
}

/// The plant process: start-up, then the loop until told to stop.
pub fn main_with(args: PlantArgs) -> Result<()> {
    let started = runtime::service::start("plant", &args.service)?;
    let mut options = plant::PlantOptions::new(&args.service.instance, args.service.clock);
    options.trace = args.trace;
    plant::run(&started.task, &options)?;
    Ok(())
}
