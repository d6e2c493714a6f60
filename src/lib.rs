//! sinew: NMODL mechanisms compiled to machine code, a NEURON-exact cable solver, and a MuJoCo body.
//!
//! The modules follow the data flow: `nmodl` (text → checked AST), `mech` (AST → kernel IR, reference
//! interpreter), `jit` (IR → machine code), `sim` (model file → cells → fixed-step simulation), `body`
//! (MuJoCo and the linking file), `out` (traces, summaries, figures).

pub mod bench;
pub mod body;
pub mod cli;
pub mod clock;
pub mod jit;
pub mod mech;
pub mod names;
pub mod nmodl;
pub mod out;
pub mod sim;
