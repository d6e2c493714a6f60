//! `sinew bench`: runs the benchmarks of `sinew::bench` and prints the table of measured ratios.

use crate::bench::{self, Options, Row};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// A short smoke run of every benchmark (small models, few repetitions); numbers are not
    /// meaningful and nothing is asserted about them.
    #[arg(long)]
    pub quick: bool,
    /// Run only these benchmarks (a name, or a group prefix such as `sim` or `jit`); repeatable or
    /// comma-separated. `--list` shows the names.
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// List the benchmarks and exit.
    #[arg(long)]
    pub list: bool,
    /// Repetitions of each side (default: per benchmark, 3–9; 1–3 with --quick).
    #[arg(long)]
    pub reps: Option<usize>,
    /// The Python with NEURON 9.0.2 and MuJoCo 3.17.0 (default: .venv/bin/python of the repository).
    #[arg(long)]
    pub python: Option<PathBuf>,
    /// The repository folder (models/, mechanisms/, bench/); default: the current folder when it
    /// holds models/bench, else the folder sinew was built from.
    #[arg(long)]
    pub root: Option<PathBuf>,
    /// No progress lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Exit status: 0 when every selected benchmark ran, 1 when any could not (the table lists why), 2 for
/// an unknown `--only` name. Timings never change the status.
pub fn bench(args: BenchArgs) -> ExitCode {
    let all = bench::all();
    if args.list {
        for b in &all {
            println!("{:<16} {}", b.name, b.about);
        }
        return ExitCode::SUCCESS;
    }
    let unknown: Vec<&String> = args
        .only
        .iter()
        .filter(|o| {
            !all.iter()
                .any(|b| bench::selected(b.name, std::slice::from_ref(o)))
        })
        .collect();
    if !unknown.is_empty() {
        let names: Vec<&str> = all.iter().map(|b| b.name).collect();
        eprintln!(
            "sinew bench: --only {}: no such benchmark (known: {})",
            unknown
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            names.join(", ")
        );
        return ExitCode::from(2);
    }
    let root = args.root.unwrap_or_else(bench::default_root);
    let python = args.python.unwrap_or_else(|| bench::default_python(&root));
    let opts = Options {
        quick: args.quick,
        reps: args.reps,
        root,
        python,
        verbose: !args.quiet,
    };

    let mut rows: Vec<Row> = Vec::new();
    let mut skipped: Vec<(String, String)> = Vec::new();
    for b in all.iter().filter(|b| bench::selected(b.name, &args.only)) {
        if opts.verbose {
            eprintln!("{}: {}", b.name, b.about);
        }
        match (b.run)(&opts) {
            Ok(r) => {
                if opts.verbose {
                    eprint!("{}", bench::table::render(&r, &[]));
                }
                rows.extend(r);
            }
            Err(why) => {
                if opts.verbose {
                    eprintln!("  skipped: {why}");
                }
                skipped.push((b.name.to_string(), why));
            }
        }
    }
    println!(
        "sinew bench{}: ratios from interleaved repetitions in one process, medians compared",
        if opts.quick {
            " --quick (smoke run: the numbers are not meaningful)"
        } else {
            ""
        }
    );
    print!("{}", bench::table::render(&rows, &skipped));
    // a benchmark that could not run is a failure (CI runs --quick to find out); slow ones are not
    if skipped.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
