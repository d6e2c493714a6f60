//! pest grammar → AST. (In progress.)
use super::ast::Module;
use super::diag::Diagnostic;
use super::source::{FileId, SourceMap};
use std::path::PathBuf;

/// Where INCLUDE looks after the including file's folder (in order): the folders of `MODL_INCLUDES`.
#[derive(Clone, Debug, Default)]
pub struct ParseOptions {
    pub include_paths: Vec<PathBuf>,
}

/// Parses one loaded file. Included files are loaded into `sources` too.
pub fn parse(sources: &mut SourceMap, file: FileId, options: &ParseOptions) -> Result<Module, Vec<Diagnostic>> {
    let _ = (sources, file, options);
    Err(vec![Diagnostic::error("unimplemented", "the parser is not written yet")])
}
