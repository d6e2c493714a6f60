//! The subcommands of the `sinew` binary, one module each. `main.rs` only parses arguments.

pub mod bench;
pub mod check;
pub mod compile;
pub mod run;
