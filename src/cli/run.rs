//! `sinew run`. (In progress.)
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct RunArgs {}

pub fn run(_args: RunArgs) -> ExitCode {
    eprintln!("sinew run: not implemented yet");
    ExitCode::from(2)
}
