//! `sinew check` and `sinew parse`.
//!
//! `check` parses and checks each file and prints the diagnostics rustc-style on stderr (or as JSON lines
//! on stdout with `--format json`), then a one-line summary. Exit status: 0 when every file is valid
//! (warnings and notes allowed), 1 when any file has an error, 2 on a usage or I/O error.

use crate::nmodl::check::{CheckOptions, check as check_module};
use crate::nmodl::diag::{self, Diagnostic, Severity};
use crate::nmodl::parse::{ParseOptions, parse as parse_file};
use crate::nmodl::source::SourceMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// How diagnostics are printed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// rustc-style text on stderr: severity, message, file:line:col, the source line underlined, help.
    Human,
    /// One JSON object per diagnostic and line on stdout (fields in docs/diagnostics.md).
    Json,
}

#[derive(clap::Args)]
pub struct CheckArgs {
    /// The .mod files to check.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Also check that the units of assignments and equations conform, where all are known (warnings).
    #[arg(long)]
    pub units: bool,
    /// Output format of the diagnostics.
    #[arg(long, value_enum, default_value_t = Format::Human)]
    pub format: Format,
    /// Measure parse + check speed over the files instead (files/s and MB/s).
    #[arg(long)]
    pub bench: bool,
    /// Colour the human output: auto (when stderr is a terminal and NO_COLOR is unset), always, never.
    #[arg(long, default_value = "auto", value_parser = ["auto", "always", "never"])]
    pub color: String,
}

/// What `sinew parse` prints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Emit {
    /// The AST as JSON (serde of `nmodl::ast::Module`, spans as byte offsets).
    Ast,
    /// The file printed back as NMODL by `nmodl::print`.
    Nmodl,
}

#[derive(clap::Args)]
pub struct ParseArgs {
    /// The .mod file to parse.
    pub file: PathBuf,
    /// What to print.
    #[arg(long, value_enum, default_value_t = Emit::Ast)]
    pub emit: Emit,
}

/// INCLUDE folders from the colon-separated `MODL_INCLUDES`.
pub fn parse_options() -> ParseOptions {
    let value = std::env::var("MODL_INCLUDES").unwrap_or_default();
    ParseOptions {
        include_paths: value
            .split(':')
            .filter(|s| !s.is_empty())
            .map(PathBuf::from)
            .collect(),
    }
}

/// The outcome of checking one file.
pub struct FileReport {
    pub sources: SourceMap,
    pub diagnostics: Vec<Diagnostic>,
}

impl FileReport {
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(|d| d.is_error())
    }
}

/// Loads, parses and checks one file. `Err` is an I/O error message.
pub fn check_file(path: &Path, units: bool) -> Result<FileReport, String> {
    let mut sources = SourceMap::new();
    let id = sources.load(path)?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let diagnostics = match parse_file(&mut sources, id, &parse_options()) {
        Ok(module) => {
            let options = CheckOptions {
                units,
                default_name: Some(stem),
            };
            check_module(&sources, &module, &options).diagnostics
        }
        Err(diags) => diags,
    };
    Ok(FileReport {
        sources,
        diagnostics,
    })
}

fn use_color(choice: &str) -> bool {
    match choice {
        "always" => true,
        "never" => false,
        _ => std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none(),
    }
}

pub fn check(args: CheckArgs) -> ExitCode {
    if args.bench {
        return bench(&args.files);
    }
    let color = use_color(&args.color);
    let mut unreadable = 0usize;
    let (mut checked, mut invalid, mut errors, mut warnings) = (0usize, 0usize, 0usize, 0usize);
    let stdout = std::io::stdout();
    let stderr = std::io::stderr();
    for path in &args.files {
        let report = match check_file(path, args.units) {
            Ok(r) => r,
            Err(msg) => {
                let _ = writeln!(stderr.lock(), "error: {msg}");
                unreadable += 1;
                continue;
            }
        };
        checked += 1;
        errors += report
            .diagnostics
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .count();
        warnings += report
            .diagnostics
            .iter()
            .filter(|d| d.severity == Severity::Warning)
            .count();
        if report.has_errors() {
            invalid += 1;
        }
        match args.format {
            Format::Human => {
                let text = diag::render(&report.sources, &report.diagnostics, color);
                let _ = stderr.lock().write_all(text.as_bytes());
            }
            Format::Json => {
                let mut out = stdout.lock();
                for d in &report.diagnostics {
                    let _ = writeln!(out, "{}", diag::to_json(&report.sources, d));
                }
            }
        }
    }
    let summary = match (checked, unreadable) {
        (_, 0) => summary(checked, invalid, errors, warnings),
        (0, n) => format!("checked no file: {n} could not be read"),
        (_, n) => format!(
            "{}; {n} more could not be read",
            summary(checked, invalid, errors, warnings)
        ),
    };
    match args.format {
        Format::Human => println!("{summary}"),
        Format::Json => eprintln!("{summary}"),
    }
    if unreadable > 0 {
        ExitCode::from(2)
    } else if invalid > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// "checked 3 files: all valid" or "checked 3 files: 1 with errors (2 errors, 1 warning)".
pub fn summary(checked: usize, invalid: usize, errors: usize, warnings: usize) -> String {
    let files = if checked == 1 { "file" } else { "files" };
    let w = if warnings == 0 {
        String::new()
    } else {
        format!(
            ", {warnings} warning{}",
            if warnings == 1 { "" } else { "s" }
        )
    };
    if invalid == 0 {
        if warnings == 0 {
            format!("checked {checked} {files}: all valid")
        } else {
            format!("checked {checked} {files}: all valid ({})", &w[2..])
        }
    } else {
        format!(
            "checked {checked} {files}: {invalid} with errors ({errors} error{}{w})",
            if errors == 1 { "" } else { "s" }
        )
    }
}

fn bench(files: &[PathBuf]) -> ExitCode {
    if let Some(missing) = files.iter().find(|p| !p.is_file()) {
        eprintln!("error: cannot read {}", missing.display());
        return ExitCode::from(2);
    }
    let b = crate::nmodl::bench::bench_frontend(files);
    println!(
        "parse + check: {} files, {} bytes in {:.4} s: {:.1} files/s, {:.2} MB/s",
        b.files, b.bytes, b.seconds, b.files_per_s, b.mb_per_s
    );
    ExitCode::SUCCESS
}

pub fn parse(args: ParseArgs) -> ExitCode {
    let mut sources = SourceMap::new();
    let id = match sources.load(&args.file) {
        Ok(id) => id,
        Err(msg) => {
            eprintln!("error: {msg}");
            return ExitCode::from(2);
        }
    };
    match parse_file(&mut sources, id, &parse_options()) {
        Ok(module) => {
            match args.emit {
                Emit::Ast => match serde_json::to_string_pretty(&module) {
                    Ok(s) => println!("{s}"),
                    Err(e) => {
                        eprintln!("error: cannot serialise the AST: {e}");
                        return ExitCode::from(2);
                    }
                },
                Emit::Nmodl => print!("{}", crate::nmodl::print::print(&module)),
            }
            ExitCode::SUCCESS
        }
        Err(diags) => {
            let text = diag::render(&sources, &diags, use_color("auto"));
            eprint!("{text}");
            ExitCode::from(1)
        }
    }
}
