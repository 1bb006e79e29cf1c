//! One module per subcommand.

pub mod ablate;
pub mod calibrate;
pub mod check;
pub mod demo;
pub mod eval;
pub mod list;
pub mod models;
pub mod run;
pub mod sim;
