//! `sinew bench`. (In progress.)
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct BenchArgs {}

pub fn bench(_args: BenchArgs) -> ExitCode {
    eprintln!("sinew bench: not implemented yet");
    ExitCode::from(2)
}
