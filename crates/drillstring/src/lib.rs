//! drillstring: coupled axial–torsional vibration of oil-well drill-strings.
//!
//! The library owns the numerics only — no file I/O, no command-line parsing. Data flows one way:
//! configuration → string model → modal reduction → bit–rock law and stochastic process →
//! system → integrator → ensemble → statistics. Equation numbers refer to the dissertation
//! "Stochastic modeling and simulation of the coupled axial-torsional vibration of a drill-string".
pub mod process;
pub mod rng;
pub mod sde;
pub mod stats;
pub mod verify;
