//! AST → NMODL text. (In progress.)
use super::ast::Module;

pub fn print(module: &Module) -> String {
    let _ = module;
    String::new()
}
