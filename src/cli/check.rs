//! `sinew check` and `sinew parse`. (In progress.)
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct CheckArgs {
    /// The .mod files to check.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

#[derive(clap::Args)]
pub struct ParseArgs {
    /// The .mod file to parse.
    pub file: PathBuf,
}

pub fn check(_args: CheckArgs) -> ExitCode {
    eprintln!("sinew check: not implemented yet");
    ExitCode::from(2)
}

pub fn parse(_args: ParseArgs) -> ExitCode {
    eprintln!("sinew parse: not implemented yet");
    ExitCode::from(2)
}
