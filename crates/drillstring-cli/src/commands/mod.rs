//! One module per subcommand; each turns parsed flags into a library call and writes results.

mod config;
mod modes;
pub mod rig;
mod simulate;

use crate::args::{Cli, Command};
use anyhow::Result;

/// Runs the chosen subcommand.
pub fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(args) => modes::run_placeholder(&args),
        Command::Config(args) => config::run(&args),
        Command::Modes(args) => modes::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Rig(args) => rig::run(&args),
    }
}
