//! The phases of a step as free functions over views and slices, gather-style: particle i
//! writes only its own outputs and sums its neighbours in the grid's fixed order, so results
//! are bitwise identical for any number of threads. No phase knows which solver called it.
//! Fluid arrays are indexed by grid slot (the fluid is stored in grid order), wall arrays
//! likewise by their own grid's slot.

pub mod continuity;
pub mod density;
pub mod forces;
pub mod integrate;
pub mod shifting;

pub use continuity::{advance_density, density_gradient, Diffusion};
pub use density::density;
pub use forces::{forces, ForceMode};
pub use integrate::{integrate, Fault};
pub use shifting::{concentration_gradient, Shifting};
