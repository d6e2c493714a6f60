//! AST → kernel IR. (In progress.)
