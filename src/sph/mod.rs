//! The phases of a step as free functions over views and slices. The two hot passes over
//! fluid pairs, density and forces, are half shells ([`crate::neighbors::for_each_strip`]):
//! each pair is evaluated once and added to both particles, strip by strip in two colours, so
//! every sum is formed in an order fixed by the grid and results are bitwise identical for any
//! number of threads. The other phases are gather-style: particle i writes only its own outputs
//! and sums its neighbours in the grid's fixed order. No phase knows which solver called it.
//! Fluid arrays are indexed by grid slot (the fluid is stored in grid order), wall arrays
//! likewise by their own grid's slot.

pub mod continuity;
pub mod density;
pub mod forces;
pub mod integrate;
pub mod shifting;
pub mod surface_tension;

#[cfg(test)]
mod halfshell_tests;
#[cfg(test)]
mod impedance_tests;

pub use continuity::{advance_density, density_gradient, Diffusion};
pub use density::density;
pub use forces::{forces, ForceMode, Viscosity};
pub use integrate::{integrate, Fault};
pub use shifting::{concentration_gradient, Shifting};
