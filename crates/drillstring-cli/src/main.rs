//! The `drillstring` command-line program.

fn main() {}
