//! Wall models, one file each, behind one interface: the walls' rest state when they are
//! built or moved ([`rebuild`]), their density ([`update_density`]) and their pressure and
//! no-slip velocity ([`update_pressure`]) for the current fluid.
//!
//! - [`summation`] (the seed's): summation density over fluid and wall neighbours and the
//!   Tait pressure of it;
//! - [`adami`] (Adami, Hu & Adams 2012): pressure extrapolated from the fluid.
//!
//! Each wall particle has a prescribed velocity (a lid, a moving plate, a translating wall),
//! which enters the viscous term (no-slip). Walls that stay in place keep their own grid,
//! built once; moving walls rebuild it each step.

pub mod adami;
pub mod summation;

use crate::aabb::Aabb;
use crate::eos::Tait;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::CellGrid;
use crate::params::{WallModel, WallSlip};
use crate::particles::{FluidView, Walls};
use crate::real::Real;

/// Sorts the walls into their grid (dense enough for `n_fluid` fluid particles' queries) and
/// puts every wall particle in the model's state without fluid.
pub fn rebuild<T: Real, K: Kernel>(
    model: WallModel,
    walls: &mut Walls<T>,
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    eos: &Tait<T>,
    n_fluid: usize,
) {
    walls.sort(kernel.support(), n_fluid);
    match model {
        WallModel::Summation => summation::rest_state(walls, kernel, mass, eos),
        WallModel::Adami => adami::rest_state(walls, eos.rest_density),
    }
    walls.reset_to_static();
}

/// Density phase for the walls within `fluid_reach` (the summation model; the Adami model
/// extrapolates in [`update_pressure`] instead).
pub fn update_density<T: Real, K: Kernel>(
    model: WallModel,
    walls: &mut Walls<T>,
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    fluid_x: &[T::V],
    fluid_grid: &CellGrid<T>,
    fluid_reach: Option<Aabb<T>>,
) {
    if model == WallModel::Summation {
        summation::update_density(walls, kernel, mass, fluid_x, fluid_grid, fluid_reach);
    }
}

/// Pressure phase for the walls: the equation of state of the updated densities (summation
/// model), or the Adami extrapolation from `fluid` (its pressures already computed) under the
/// body acceleration `g`, with the no-slip velocity unless `slip` is free.
#[allow(clippy::too_many_arguments)]
pub fn update_pressure<T: Real, K: Kernel>(
    model: WallModel,
    slip: WallSlip,
    walls: &mut Walls<T>,
    kernel: &SmoothingKernel<T, K>,
    eos: &Tait<T>,
    fluid: FluidView<'_, T>,
    fluid_reach: Option<Aabb<T>>,
    g: T::V,
) {
    match model {
        WallModel::Summation => summation::update_pressure(walls, eos),
        WallModel::Adami => adami::update_pressure(
            walls,
            kernel,
            eos,
            fluid,
            fluid_reach,
            g,
            slip == WallSlip::NoSlip,
        ),
    }
}
