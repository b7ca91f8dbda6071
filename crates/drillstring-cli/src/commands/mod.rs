//! One module per subcommand; each turns parsed flags into a library call and writes results.

mod config;
pub mod grid_runner;
pub mod identify;
pub mod map;
pub mod mc;
pub(crate) mod modes;
pub mod rig;
pub mod run;
mod simulate;
pub mod sweep;
pub mod verify;

use crate::args::{Cli, Command};
use anyhow::Result;

/// Runs the chosen subcommand.
pub fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Config(args) => config::run(&args),
        Command::Modes(args) => modes::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Mc(args) => mc::run(&args),
        Command::Verify(args) => verify::run(&args),
        Command::Rig(args) => rig::run(&args),
        Command::Identify(args) => identify::run(&args),
        Command::Map(args) => map::run(&args),
        Command::Sweep(args) => sweep::run(&args),
    }
}
