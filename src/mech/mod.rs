//! The middle: a checked mechanism becomes kernels in a small IR (`ir`), lowered from the AST
//! (`lower`, with the solvers and TABLEs), executed by the reference interpreter (`interp`) or by the
//! Cranelift back end (`crate::jit`), both through the ABI in `runtime`.

pub mod interp;
pub mod ir;
pub mod lower;
pub mod runtime;

pub use runtime::{Executable, KernelData, Runtime, solve_dense};
