//! Density by summation (the seed's): rho_i = m0 sum_j W_ij over fluid and wall neighbours.

use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_strip_point, CellGrid, Colour, NeighborLists, Sum, Window};
use crate::par::Chunked;
use crate::particles::{WallView, MIN_LEN};
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// Density by summation: rho_i = m0 sum_j W_ij over fluid and boundary neighbours, j = i
/// included; the fluid pairs in half shells ([`crate::neighbors::for_each_strip`]), each W_ij evaluated once for
/// both particles. `x` are the points `grid` was built from, or have moved less than the lists'
/// skin since; with `lists` (built with the grid, see [`NeighborLists`]) the fluid pairs are
/// the listed ones, else those of the cells.
pub fn density<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<WallView<'_, T>>,
    rho: &mut [T],
    lists: Option<&NeighborLists>,
) {
    if grid.is_periodic() {
        density_impl::<T, K, true>(kernel, mass, x, grid, boundary, rho, lists)
    } else {
        density_impl::<T, K, false>(kernel, mass, x, grid, boundary, rho, lists)
    }
}

/// Point i of the half-shell density pass: W_ii, its walls, and its upper half shell (from
/// the cells, or from the neighbour lists), each pair's W_ij added to i and to j.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn visit<T: Real, K: Kernel, const P: bool>(
    kernel: &SmoothingKernel<T, K>,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<WallView<'_, T>>,
    lists: Option<&NeighborLists>,
    cell: (usize, usize),
    i: usize,
    out: &mut Window<Sum<'_, T>>,
) {
    let r2max = kernel.support_sq();
    let xi = x[i];
    let mut sum = kernel.w(T::ZERO);
    if let Some(b) = boundary {
        b.for_each_neighbor_of::<P>(
            i,
            xi,
            r2max,
            #[inline(always)]
            |_, _, r2| sum += kernel.w(r2.sqrt()),
        );
    }
    match lists {
        // the listed half shell, in the order cell iteration visited it at the build
        Some(l) => l.for_each_within::<T, P>(i, xi, x, grid, r2max, |j, _, r2| {
            let w = kernel.w(r2.sqrt());
            sum += w;
            *out.at(j) += w;
        }),
        None => grid.for_each_upper_range::<P>(xi, cell, i, |s, e, image| {
            for (j, &xj) in x[s..e].iter().enumerate() {
                let r2 = (image - xj).length_squared();
                if r2 < r2max {
                    let w = kernel.w(r2.sqrt());
                    sum += w;
                    *out.at(s + j) += w;
                }
            }
        }),
    }
    *out.at(i) += sum;
}

fn density_impl<T: Real, K: Kernel, const P: bool>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<WallView<'_, T>>,
    rho: &mut [T],
    lists: Option<&NeighborLists>,
) {
    debug_assert_eq!(x.len(), grid.len());
    for colour in Colour::BOTH {
        for_each_strip_point(grid, colour, Sum(&mut *rho), &|i, cell, w| {
            visit::<T, K, P>(kernel, x, grid, boundary, lists, cell, i, w)
        });
    }
    rho.par_iter_mut().chunked(MIN_LEN).for_each(|r| *r *= mass);
}
