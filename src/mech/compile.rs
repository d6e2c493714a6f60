//! One call from a .mod path to a lowered [`Mechanism`]: load → parse (INCLUDE, DEFINE) → check →
//! lower. Used by `sinew compile` and by the simulator.
//!
//! ```no_run
//! use sinew::mech::compile::load_mechanism;
//! use sinew::nmodl::diag::render;
//! match load_mechanism(std::path::Path::new("mechanisms/hh.mod"), &[]) {
//!     Ok(loaded) => println!("{} kernels", loaded.mechanism.kernels.len()),
//!     Err(failed) => eprint!("{}", render(&failed.sources, &failed.diagnostics, false)),
//! }
//! ```
//! On success the diagnostics are warnings/notes only; on failure they include at least one error.
//! Either way the [`SourceMap`] comes back so they can be rendered with
//! [`crate::nmodl::diag::render`].

use super::ir::Mechanism;
use super::lower::{LowerOptions, lower_with_sources};
use crate::nmodl::ast::{ItemKind, Module};
use crate::nmodl::check::{CheckOptions, check};
use crate::nmodl::diag::Diagnostic;
use crate::nmodl::parse::{ParseOptions, parse};
use crate::nmodl::source::SourceMap;
use std::path::{Path, PathBuf};

/// How a mechanism is compiled beyond lowering.
#[derive(Clone, Debug)]
pub struct CompileOptions {
    pub lower: LowerOptions,
    /// Run the bit-identical IR optimisation ([`super::opt`]: CSE, loop-invariant code motion).
    /// On by default; off gives the IR exactly as lowered.
    pub optimize: bool,
}

impl Default for CompileOptions {
    fn default() -> CompileOptions {
        CompileOptions {
            lower: LowerOptions::default(),
            optimize: true,
        }
    }
}

/// A compiled mechanism with its sources and the non-error diagnostics.
pub struct Loaded {
    pub mechanism: Mechanism,
    pub diagnostics: Vec<Diagnostic>,
    pub sources: SourceMap,
}

/// Why a file did not compile: the sources (for rendering) and every diagnostic.
pub struct Failed {
    pub sources: SourceMap,
    pub diagnostics: Vec<Diagnostic>,
}

/// Parses, checks and lowers the .mod file at `path`. INCLUDE looks in the file's folder, then in
/// `include_paths`. The mechanism's default name (no SUFFIX) is the file stem, as in NEURON.
pub fn load_mechanism(path: &Path, include_paths: &[PathBuf]) -> Result<Loaded, Failed> {
    load_mechanism_with(path, include_paths, &CompileOptions::default())
}

/// [`load_mechanism`] with non-default options (e.g. without the IR optimisation).
pub fn load_mechanism_with(
    path: &Path,
    include_paths: &[PathBuf],
    options: &CompileOptions,
) -> Result<Loaded, Failed> {
    let mut sources = SourceMap::new();
    let file = match sources.load(path) {
        Ok(f) => f,
        Err(msg) => {
            return Err(Failed {
                sources,
                diagnostics: vec![Diagnostic::error("io", msg)],
            });
        }
    };
    let parse_options = ParseOptions {
        include_paths: include_paths.to_vec(),
    };
    let module = match parse(&mut sources, file, &parse_options) {
        Ok(m) => m,
        Err(diagnostics) => {
            return Err(Failed {
                sources,
                diagnostics,
            });
        }
    };
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mechanism".into());
    lower_module(sources, &module, &stem, options)
}

/// Compiles .mod text held in memory (tests, tools); `name` is the file name used in diagnostics.
pub fn compile_str(name: &str, text: &str) -> Result<Loaded, Failed> {
    compile_str_with(name, text, &LowerOptions::default())
}

/// [`compile_str`] with non-default lowering options (e.g. CONDUCTANCE hints).
pub fn compile_str_with(name: &str, text: &str, options: &LowerOptions) -> Result<Loaded, Failed> {
    compile_str_opts(
        name,
        text,
        &CompileOptions {
            lower: options.clone(),
            optimize: true,
        },
    )
}

/// [`compile_str`] with every compile option.
pub fn compile_str_opts(
    name: &str,
    text: &str,
    options: &CompileOptions,
) -> Result<Loaded, Failed> {
    let mut sources = SourceMap::new();
    let file = sources.add(name, text);
    let module = match parse(&mut sources, file, &ParseOptions::default()) {
        Ok(m) => m,
        Err(diagnostics) => {
            return Err(Failed {
                sources,
                diagnostics,
            });
        }
    };
    let stem = Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    lower_module(sources, &module, &stem, options)
}

fn lower_module(
    sources: SourceMap,
    module: &Module,
    stem: &str,
    options: &CompileOptions,
) -> Result<Loaded, Failed> {
    let checked = check(
        &sources,
        module,
        &CheckOptions {
            units: false,
            default_name: Some(stem.to_string()),
        },
    );
    let mut diagnostics: Vec<Diagnostic> = checked.diagnostics;
    if diagnostics.iter().any(|d| d.is_error()) {
        return Err(Failed {
            sources,
            diagnostics,
        });
    }
    // The checker reports what nocmodl would reject; lowering adds what sinew cannot compile. Both
    // may mention VERBATIM (the checker as a note): keep the lowering's error only.
    // with the sources, so the lowering sees parentheses the AST drops (a net_send delay's)
    match lower_with_sources(module, stem, &options.lower, Some(&sources)) {
        Ok((mut mechanism, more)) => {
            if options.optimize {
                super::opt::optimize(&mut mechanism);
            }
            // After the optimiser, so the guard stays exactly as written.
            super::recursion::guard(&mut mechanism, &|name| {
                definition_site(&sources, module, name)
            });
            diagnostics.extend(more);
            Ok(Loaded {
                mechanism,
                diagnostics,
                sources,
            })
        }
        Err(more) => {
            diagnostics.extend(more);
            Err(Failed {
                sources,
                diagnostics,
            })
        }
    }
}

/// Where the FUNCTION or PROCEDURE `name` is defined: `file:line:col` of its name.
fn definition_site(sources: &SourceMap, module: &Module, name: &str) -> Option<String> {
    module
        .flat_items()
        .into_iter()
        .find_map(|item| match &item.kind {
            ItemKind::Function(f) | ItemKind::Procedure(f) if f.name.name == name => {
                let file = sources.files().get(f.name.span.file.0 as usize)?;
                let (line, col) = file.line_col(f.name.span.start as usize);
                Some(format!("{}:{line}:{col}", file.path.display()))
            }
            _ => None,
        })
}
