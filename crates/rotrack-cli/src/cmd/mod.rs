//! One module per subcommand.

#[cfg(feature = "ablation")]
pub mod ablate;
#[cfg(feature = "ablation")]
pub mod calibrate;
pub mod check;
pub mod demo;
pub mod eval;
pub mod list;
pub mod models;
pub mod run;
pub mod sim;
