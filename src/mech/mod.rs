//! The middle: a checked mechanism becomes kernels in a small IR (`ir`), lowered from the AST
//! (`lower`, with the solvers and TABLEs), executed by the reference interpreter (`interp`) or by the
//! Cranelift back end (`crate::jit`), both through the ABI in `runtime`.

pub mod compile;
pub mod ftable;
pub mod interp;
pub mod ir;
pub mod lower;
pub mod opt;
pub mod print;
pub mod random123;
pub mod recursion;
pub mod runtime;
pub mod scoprand;
pub mod solve;
pub mod table;
pub mod writes;

pub use runtime::{Executable, KernelData, Runtime, solve_dense};
