//! The `drillstring` command-line program.

mod plot;
mod table;

fn main() {}
