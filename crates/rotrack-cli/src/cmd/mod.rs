//! One module per subcommand.

pub mod ablate;
pub mod calibrate;
pub mod check;
pub mod eval;
pub mod list;
pub mod run;
pub mod demo;
pub mod sim;
