//! Fixed-radius neighbour queries over a [`CellGrid`]: the one loop that visits the points of
//! the 3 x 3 cell block around a query point and keeps those within the radius.

use super::grid::CellGrid;
use crate::real::{Real, Vector};

/// Calls `f(j, x_ij, r_ij^2)` for every point j of `grid` (positions `x`, in grid order)
/// strictly within `radius_sq` of `xi`, x_ij = xi - x_j (the minimum image across periodic
/// axes); includes xi itself if it is binned.
/// `PERIODIC` as in [`CellGrid::for_each_block_range`]; [`for_each_neighbor_any`] decides it at
/// run time.
#[inline(always)]
pub fn for_each_neighbor<T: Real, const PERIODIC: bool>(
    grid: &CellGrid<T>,
    x: &[T::V],
    xi: T::V,
    radius_sq: T,
    mut f: impl FnMut(usize, T::V, T),
) {
    grid.for_each_block_range::<PERIODIC>(xi, |s, e, image| {
        for (j, &xj) in x[s..e].iter().enumerate() {
            let xij = image - xj;
            let r2 = xij.length_squared();
            if r2 < radius_sq {
                f(s + j, xij, r2);
            }
        }
    });
}

/// [`for_each_neighbor`] with the periodic choice made per call (for code off the hot path).
#[inline]
pub fn for_each_neighbor_any<T: Real>(
    grid: &CellGrid<T>,
    x: &[T::V],
    xi: T::V,
    radius_sq: T,
    f: impl FnMut(usize, T::V, T),
) {
    if grid.is_periodic() {
        for_each_neighbor::<T, true>(grid, x, xi, radius_sq, f)
    } else {
        for_each_neighbor::<T, false>(grid, x, xi, radius_sq, f)
    }
}

/// Calls `f(j, x_ij, r_ij^2)` for every point j of the upper half shell of point `i` of `grid`
/// (positions `x`, the points the grid was built from, in grid order) within `radius_sq`, j != i
/// and r_ij > 0: over all i, each pair of distinct points once (see
/// [`CellGrid::for_each_upper_range`]). The periodic choice is made per call. Point i's cell is
/// that of its position, so the grid must have been built from `x` itself (not from earlier
/// positions, as with Verlet lists: read the lists then).
#[inline]
pub fn for_each_upper_neighbor<T: Real>(
    grid: &CellGrid<T>,
    x: &[T::V],
    i: usize,
    radius_sq: T,
    mut f: impl FnMut(usize, T::V, T),
) {
    let xi = x[i];
    let cell = grid.cell_coords(xi);
    let mut scan = |s: usize, e: usize, image: T::V| {
        for (k, &xj) in x[s..e].iter().enumerate() {
            let xij = image - xj;
            let r2 = xij.length_squared();
            if r2 < radius_sq && r2 > T::ZERO {
                f(s + k, xij, r2);
            }
        }
    };
    if grid.is_periodic() {
        grid.for_each_upper_range::<true>(xi, cell, i, &mut scan)
    } else {
        grid.for_each_upper_range::<false>(xi, cell, i, &mut scan)
    }
}
