//! sloshy: fast 2D weakly-compressible SPH (smoothed particle hydrodynamics).
//!
//! The core is pure Rust: [`World`] owns fluid and fixed boundary particles and advances them
//! with the seed's method ([`solver::wcsph`]) or another [`solver`]. Modules, each owning one
//! thing, in layer order (a module imports only from modules above it; `tests/layers.rs`
//! enforces it): [`real`], [`error`]; [`aabb`]; [`kernel`]; [`neighbors`]; [`particles`];
//! [`sampling`]; [`params`]; [`eos`]; [`sph`]; [`boundary`]; [`solver`]; [`timestep`];
//! [`preflight`], [`diagnostics`], [`probes`]; [`world`]. The optional `python` feature adds
//! the pyo3 bindings (module `sloshy._core`), which hold no physics.

pub mod aabb;
pub mod boundary;
pub mod diagnostics;
pub mod eos;
pub mod error;
pub mod kernel;
pub mod motion;
pub mod neighbors;
pub mod open;
pub mod par;
pub mod params;
pub mod particles;
pub mod preflight;
pub mod probes;
pub mod real;
pub mod sampling;
pub mod solver;
pub mod sph;
pub mod timestep;
pub mod world;

#[cfg(feature = "python")]
mod python;

#[cfg(test)]
mod testutil;

pub use error::SphError;
pub use kernel::{CubicSpline, Kernel, QuinticSpline, SmoothingKernel, WendlandC2};
pub use params::{
    scene_sound_speed, scene_speed, Choice, DtSource, KernelKind, Params, ParticleMass, Precision,
    PreflightMode, Solver, SoundSpeedRule, SoundSpeedSource, TimeStep, ViscosityForm,
    ViscosityModel, WallModel, WallSlip,
};
pub use preflight::Finding;
pub use probes::Field;
pub use real::Real;
pub use solver::SolverStats;
pub use timestep::{scene_dt, Condition, StepLimits};
pub use world::{Progress, World};
