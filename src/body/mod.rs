//! The body: MuJoCo models ([`mujoco`]), the linking file that joins mechanism variables to actuators,
//! tendons, joints and sensors ([`link`]), and the co-simulation loop ([`cosim`]).
//! See docs/link-format.md.

pub mod analysis;
pub use crate::clock;
pub mod cosim;
pub mod link;
pub mod mujoco;
pub mod names;
mod plan;

pub use cosim::{CosimError, NeuralSide, RunOptions, Summary, TimeSplit};
pub use link::{Link, LinkError};
pub use mujoco::{Body, BodyError, ObjectKind};
