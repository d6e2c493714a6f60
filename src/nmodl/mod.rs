//! The language front end: .mod text → AST (with spans) → checked mechanism, and back to text.
//!
//! `parse` turns a file into a [`ast::Module`] (INCLUDE resolved, DEFINE substituted), `print` writes a
//! module back as NMODL, `check` builds the symbol table with NEURON's variable classes and reports what
//! nocmodl would reject, `units` knows the unit library, and `diag` renders what went wrong.

pub mod ast;
pub mod bench;
pub mod check;
pub mod diag;
pub mod parse;
pub mod print;
pub mod source;
pub mod units;

pub use diag::{Diagnostic, Severity};
pub use source::{FileId, SourceMap, Span};
