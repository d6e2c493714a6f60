//! `sinew compile`. (In progress.)
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct CompileArgs {}

pub fn compile(_args: CompileArgs) -> ExitCode {
    eprintln!("sinew compile: not implemented yet");
    ExitCode::from(2)
}
