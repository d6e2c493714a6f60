//! `sinew compile FILE... [--emit ir|clif] [--conductance difference|symbolic]`: parse, check, lower
//! and JIT-compile each .mod file.
//!
//! Diagnostics go to stderr, then one summary line per file ("hh.mod: 6 kernels, 3 functions,
//! 1.2 ms (f64x2: State)"). `--emit ir` prints the kernel IR, `--emit clif` the Cranelift IR, on
//! stdout. Exit status: 0 when every file compiles to machine code, 1 when any does not, 2 on a usage
//! or I/O error (a file that cannot be read).

use crate::jit::{JitOptions, VectorMode, compile as jit_compile};
use crate::mech::compile::{CompileOptions, load_mechanism_with};
use crate::mech::lower::{Conductance, LowerOptions};
use crate::nmodl::diag;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// What `sinew compile` prints besides the summary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Emit {
    /// The kernel IR (`mech::print`).
    Ir,
    /// The Cranelift IR of every function and kernel, before optimisation.
    Clif,
}

#[derive(clap::Args)]
pub struct CompileArgs {
    /// The .mod files to compile.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print the kernel IR or the Cranelift IR on stdout.
    #[arg(long, value_enum)]
    pub emit: Option<Emit>,
    /// Generate scalar code only (no f64x2 loops).
    #[arg(long)]
    pub scalar: bool,
    /// How the Current kernel computes the conductance di/dv: `difference` (NEURON's finite
    /// difference, BREAKPOINT evaluated at v + 0.001 and at v) or `symbolic` (one evaluation and
    /// the derivative of the current expressions; falls back to the difference, with a warning,
    /// where a current depends on v through a FUNCTION call).
    #[arg(long, value_enum, default_value_t = ConductanceArg::Difference)]
    pub conductance: ConductanceArg,
}

/// `--conductance`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ConductanceArg {
    Difference,
    Symbolic,
}

pub fn compile(args: CompileArgs) -> ExitCode {
    let includes: Vec<PathBuf> = super::check::parse_options().include_paths;
    let color = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    let mut failed = false;
    let mut io_error = false;
    let compile_options = CompileOptions {
        lower: LowerOptions {
            conductance: match args.conductance {
                ConductanceArg::Difference => Conductance::Difference,
                ConductanceArg::Symbolic => Conductance::Symbolic,
            },
            ..Default::default()
        },
        ..Default::default()
    };
    for path in &args.files {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string());
        if !path.is_file() {
            eprintln!("error: cannot read {}: no such file", path.display());
            io_error = true;
            continue;
        }
        let loaded = match load_mechanism_with(path, &includes, &compile_options) {
            Ok(l) => l,
            Err(f) => {
                eprint!("{}", diag::render(&f.sources, &f.diagnostics, color));
                eprintln!("{name}: not compiled");
                failed = true;
                continue;
            }
        };
        if !loaded.diagnostics.is_empty() {
            eprint!(
                "{}",
                diag::render(&loaded.sources, &loaded.diagnostics, color)
            );
        }
        let m = &loaded.mechanism;
        if args.emit == Some(Emit::Ir) {
            print!("{}", crate::mech::print::print_mechanism(m));
        }
        let options = JitOptions {
            vector: if args.scalar {
                VectorMode::ScalarOnly
            } else {
                VectorMode::Auto
            },
            emit_clif: args.emit == Some(Emit::Clif),
        };
        match jit_compile(m, &options) {
            Ok(jit) => {
                if args.emit == Some(Emit::Clif) {
                    print!("{}", jit.clif);
                }
                let vector = if jit.vectorised.is_empty() {
                    String::new()
                } else {
                    let kinds: Vec<String> =
                        jit.vectorised.iter().map(|k| format!("{k:?}")).collect();
                    format!(" (f64x2: {})", kinds.join(", "))
                };
                eprintln!(
                    "{name}: {} kernels, {} functions, {:.1} ms{vector}",
                    jit.kernel_count(),
                    jit.function_count(),
                    jit.compile_time.as_secs_f64() * 1e3
                );
            }
            Err(e) => {
                eprintln!("error: {}: {e}", path.display());
                eprintln!("{name}: not compiled");
                failed = true;
            }
        }
    }
    if io_error {
        ExitCode::from(2)
    } else if failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
