//! The `sinew` command line: argument parsing only; the work is done by `sinew::cli::*`.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "sinew",
    version,
    about = "NEURON-style .mod mechanisms, JIT-compiled, simulated NEURON-exactly and coupled to MuJoCo bodies",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check .mod files: parse them and report what NEURON's translator would reject.
    ///
    /// Exit status: 0 when every file is valid, 1 when any has an error, 2 on a usage or I/O error.
    /// INCLUDE files are searched in the including file's folder, then in the colon-separated
    /// folders of MODL_INCLUDES.
    Check(sinew::cli::check::CheckArgs),
    /// Parse one .mod file and print its AST or the file as NMODL again.
    Parse(sinew::cli::check::ParseArgs),
    /// Compile .mod files to machine code and optionally print the kernel IR or the Cranelift IR.
    Compile(sinew::cli::compile::CompileArgs),
    /// Run a model (a folder with model.toml, and link.toml for a MuJoCo body, or a model file; --link couples any model file to a body).
    Run(sinew::cli::run::RunArgs),
    /// Run the benchmarks and print ratios measured side by side.
    ///
    /// Each comparison (front end vs nocmodl, JIT vs hand-written Rust, f64x2 vs scalar, simulator vs
    /// NEURON 9.0.2, closed loop vs MuJoCo alone and the Python loop) alternates repetitions of both
    /// sides in one run and compares medians. `--quick` is a short smoke run that asserts nothing;
    /// `--only sim` (a name or group) selects; `--list` names them. See docs/performance.md.
    ///
    /// Exit status: 0 when every selected benchmark ran, 1 when one could not (missing NEURON venv,
    /// model, …), 2 on a usage error. Timings never affect it.
    Bench(sinew::cli::bench::BenchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // The front end and the lowering walk trees recursively; a big stack keeps pathological but
    // legal inputs (deeply nested blocks, long else-if chains) from overflowing it.
    let worker = std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(move || dispatch(cli));
    match worker.map(|w| w.join()) {
        Ok(Ok(code)) => code,
        Ok(Err(_)) => ExitCode::from(101),
        Err(e) => {
            eprintln!("sinew: cannot start the worker thread: {e}");
            ExitCode::from(2)
        }
    }
}

fn dispatch(cli: Cli) -> ExitCode {
    match cli.command {
        Command::Check(args) => sinew::cli::check::check(args),
        Command::Parse(args) => sinew::cli::check::parse(args),
        Command::Compile(args) => sinew::cli::compile::compile(args),
        Command::Run(args) => sinew::cli::run::run(args),
        Command::Bench(args) => sinew::cli::bench::bench(args),
    }
}
