//! sloshy: fast 2D weakly-compressible SPH (smoothed particle hydrodynamics).
//!
//! The core is pure Rust: [`World`] owns fluid and fixed boundary particles and advances them
//! with the seed's method (see [`solver::wcsph`]); [`grid::CellGrid`] is the neighbour search;
//! [`kernel`] holds the smoothing kernels. The optional `python` feature adds the pyo3 bindings
//! (module `sloshy._core`), which hold no physics.

pub mod aabb;
pub mod boundary;
pub mod error;
pub mod grid;
pub mod kernel;
pub mod real;
pub mod sampling;
pub mod solver;
pub mod stability;
pub mod world;

#[cfg(feature = "python")]
mod python;

#[cfg(test)]
mod testutil;

pub use error::SphError;
pub use kernel::{CubicSpline, Kernel, KernelKind, QuinticSpline, SmoothingKernel, WendlandC2};
pub use real::Real;
pub use solver::wcsph::ViscosityForm;
pub use stability::{Condition, Finding, StepLimits};
pub use world::{Params, TimeStep, WallModel, WallSlip, World};
