//! The push controller: the paper's control laws as pure functions ([`laws`]), the execution of
//! one atomic action with its end condition ([`actions`]), the wrench low-pass ([`filter`]),
//! and the controller process ([`process`]).

pub mod actions;
pub mod filter;
pub mod laws;
pub mod process;

use std::time::Duration;

use anyhow::Result;
use runtime::service::ServiceArgs;

/// Command line of the controller process.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "controller", about = "Push controller of the push stack")]
pub struct ControllerArgs {
    #[command(flatten)]
    pub service: ServiceArgs,
}

impl ControllerArgs {
    /// The command line these arguments are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        self.service.to_args()
    }
}

/// The controller process.
pub fn main_with(args: ControllerArgs) -> Result<()> {
    let started = runtime::service::start("controller", &args.service)?;
    process::run(
        &started.task,
        &process::ControllerOptions {
            instance: args.service.instance.clone(),
            clock: args.service.clock,
            action_timeout: Duration::from_secs(10),
            wait: args.service.wait_settings(),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn controller_arguments_survive_their_command_line() {
        let line = ["controller"]
            .into_iter()
            .chain(runtime::service::EVERY_SERVICE_FLAG);
        let sample = ControllerArgs::parse_from(line);
        runtime::service::check_round_trip(&[sample], ControllerArgs::to_args).unwrap();
    }
}
