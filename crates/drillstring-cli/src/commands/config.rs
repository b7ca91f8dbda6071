//! `drillstring config`: print the default case file, or validate one and print it resolved.

use crate::args::{BadInput, ConfigArgs};
use anyhow::Result;
use drillstring::config::{Case, DEFAULT_CASE_TOML};
use drillstring::rig::{RIG_DEFAULT_TOML, RigCase};

/// Runs the command.
pub fn run(args: &ConfigArgs) -> Result<()> {
    match &args.check {
        None if args.rig => print!("{RIG_DEFAULT_TOML}"),
        None => print!("{DEFAULT_CASE_TOML}"),
        Some(path) if args.rig => {
            let text = std::fs::read_to_string(path).map_err(|e| {
                BadInput(format!("cannot read rig case file {}: {e}", path.display()))
            })?;
            let case = RigCase::from_toml(&text).map_err(|e| {
                anyhow::Error::new(e).context(format!("in rig case file {}", path.display()))
            })?;
            println!("# {} is valid. Resolved values (SI units):", path.display());
            println!("{case:#?}");
        }
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| BadInput(format!("cannot read case file {}: {e}", path.display())))?;
            let context = || format!("in case file {}", path.display());
            let table =
                Case::merged_table(&text).map_err(|e| anyhow::Error::new(e).context(context()))?;
            Case::from_table(table.clone())
                .map_err(|e| anyhow::Error::new(e).context(context()))?;
            // The complete case as it will run: the file merged over the defaults.
            println!(
                "# {} is valid. The complete case it describes:",
                path.display()
            );
            print!("{}", toml::to_string(&table)?);
        }
    }
    Ok(())
}
