//! The seed's wall model: wall particles get a summation density over fluid and wall
//! neighbours and the Tait pressure of it, so they push fluid away (seed section 7).
//!
//! The wall-wall part of the sum is computed when the walls change and stored
//! (`rho_static`); per step only the wall particles within reach of the fluid are updated, so a
//! wall far from the fluid costs nothing.

use crate::aabb::Aabb;
use crate::eos::{equation_of_state, Tait};
use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_neighbor, CellGrid};
use crate::par::Chunked;
use crate::particles::{Walls, MIN_LEN};
use crate::real::Real;
use crate::sph;
use rayon::prelude::*;

/// The walls' state without fluid: density summed over the walls alone, its pressure.
pub fn rest_state<T: Real, K: Kernel>(
    walls: &mut Walls<T>,
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    eos: &Tait<T>,
) {
    sph::density(
        kernel,
        mass,
        &walls.x,
        &walls.grid,
        None,
        &mut walls.rho_static,
        None,
    );
    equation_of_state(eos, &walls.rho_static, &mut walls.pr_static);
}

/// Density phase for the walls: updates the particles within `fluid_reach` (None: no fluid)
/// and resets those updated before but out of reach now.
pub fn update_density<T: Real, K: Kernel>(
    walls: &mut Walls<T>,
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    fluid_x: &[T::V],
    fluid_grid: &CellGrid<T>,
    fluid_reach: Option<Aabb<T>>,
) {
    let r = walls.span(fluid_reach);
    boundary_density(
        kernel,
        mass,
        &walls.x[r.clone()],
        &walls.rho_static[r.clone()],
        fluid_x,
        fluid_grid,
        fluid_reach,
        &mut walls.rho[r],
    );
}

/// Pressure phase for the walls: the equation of state of the densities just updated.
pub fn update_pressure<T: Real>(walls: &mut Walls<T>, eos: &Tait<T>) {
    let r = walls.updated();
    equation_of_state(eos, &walls.rho[r.clone()], &mut walls.pr[r]);
}

/// Density of boundary particles: rho_b = rho_static_b + m0 sum_i W_bi over fluid neighbours
/// i for those inside `reach` (the fluid's bounding box grown by the support radius), and the
/// constant boundary-boundary sum rho_static_b for the others, which no fluid particle sees.
#[allow(clippy::too_many_arguments)]
fn boundary_density<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    bx: &[T::V],
    rho_static: &[T],
    fluid_x: &[T::V],
    fluid_grid: &CellGrid<T>,
    reach: Option<Aabb<T>>,
    rho: &mut [T],
) {
    let args = (bx, rho_static, fluid_x, fluid_grid, reach);
    if fluid_grid.is_periodic() {
        boundary_density_impl::<T, K, true>(kernel, mass, args, rho)
    } else {
        boundary_density_impl::<T, K, false>(kernel, mass, args, rho)
    }
}

type BoundaryDensityArgs<'a, T> = (
    &'a [<T as Real>::V],
    &'a [T],
    &'a [<T as Real>::V],
    &'a CellGrid<T>,
    Option<Aabb<T>>,
);

fn boundary_density_impl<T: Real, K: Kernel, const P: bool>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    (bx, rho_static, fluid_x, fluid_grid, reach): BoundaryDensityArgs<'_, T>,
    rho: &mut [T],
) {
    let r2max = kernel.support_sq();
    rho.par_iter_mut()
        .zip(bx.par_iter().zip(rho_static.par_iter()))
        .chunked(MIN_LEN)
        .for_each(|(rho_b, (&xb, &rs))| {
            let mut sum = T::ZERO;
            if reach.is_some_and(|r| r.contains(xb)) {
                for_each_neighbor::<T, P>(fluid_grid, fluid_x, xb, r2max, |_, _, r2| {
                    sum += kernel.w(r2.sqrt())
                });
            }
            *rho_b = rs + mass * sum;
        });
}
