//! The `drillstring` command-line program: reads case files and flags, calls the library, writes
//! results (JSON, Parquet, CSV, PNG/SVG plots, the HTML report). All numerics live in the
//! `drillstring` library.
//!
//! Exit codes: 0 success, 1 a run that failed, 2 bad input (case file, flags, data files).

// The arrows point one way: main → commands → {report, figures, output, input, ...} → plot,
// table; tests/module_graph.rs fails on any import cycle.
mod commands;
mod figures;
mod input;
mod measured;
mod outcome;
mod output;
mod plot;
mod progress;
mod report;
mod shard;
mod table;
#[cfg(test)]
mod test_support;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match commands::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            // clap prints its own usage/help text.
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match commands::dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::from(if input::is_bad_input(&err) { 2 } else { 1 })
        }
    }
}
