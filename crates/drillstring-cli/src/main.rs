//! The `drillstring` command-line program.

mod table;

fn main() {}
