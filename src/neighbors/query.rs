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

/// Width of the chunks [`scan`] tests at once (32 measured faster than 16 and 64 in the
/// neighbour lists' build: docs/performance.md).
const CHUNK: usize = 32;
const _: () = assert!(CHUNK <= 32, "a chunk's mask is a u32");

/// The mask of the points of `chunk` (at most 32) strictly closer to `p` than
/// sqrt(`radius_sq`), bit b for point b, every test made without a branch.
#[inline(always)]
fn mask<T: Real>(chunk: &[T::V], p: T::V, radius_sq: T) -> u32 {
    chunk.iter().enumerate().fold(0u32, |m, (b, &xj)| {
        m | (u32::from((p - xj).length_squared() < radius_sq) << b)
    })
}

/// Calls `f(k)` for each point `x[k]` strictly closer to `p` than sqrt(`radius_sq`), in
/// order: the test [`for_each_neighbor`] makes of each candidate, made a chunk at a time
/// without branches, into a bit mask whose set bits are then visited. In a disordered flow
/// about a third of a row's candidates are neighbours, in no pattern a branch predictor
/// learns, and a branch per candidate was mispredicted often: the neighbour lists' build
/// measured 2.1-2.4x faster this way in f64 and 3.1x in f32, 1.4-1.5x slower on a perfect
/// lattice, whose pattern repeats (docs/performance.md). The passes' cell searches, which do
/// real work per neighbour, measured slower this way and keep their branch.
#[inline(always)]
pub(super) fn scan<T: Real>(x: &[T::V], p: T::V, radius_sq: T, mut f: impl FnMut(usize)) {
    for (c, chunk) in x.chunks(CHUNK).enumerate() {
        let mut m = mask(chunk, p, radius_sq);
        while m != 0 {
            f(c * CHUNK + m.trailing_zeros() as usize);
            m &= m - 1;
        }
    }
}

/// How many points [`scan`] visits (saturating at `u32::MAX`).
#[inline(always)]
pub(super) fn count_within<T: Real>(x: &[T::V], p: T::V, radius_sq: T) -> u32 {
    x.chunks(CHUNK).fold(0u32, |n, chunk| {
        n.saturating_add(mask::<T>(chunk, p, radius_sq).count_ones())
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    #[test]
    fn scan_visits_the_points_a_test_of_each_keeps_in_order() {
        // rows of every length around the chunk width, points scattered on both sides of
        // the radius, some within rounding of it
        let p = DVec2::new(0.25, -0.5);
        for len in [0, 1, 2, 31, 32, 33, 63, 64, 65, 100] {
            let x: Vec<DVec2> = (0..len)
                .map(|k| {
                    let a = k as f64 * 2.399_963; // golden angle: no two the same
                    let r = [0.3, 0.99, 1.0, 1.01, 1.7][k % 5];
                    p + r * DVec2::new(a.cos(), a.sin())
                })
                .collect();
            let r2 = 1.0;
            // each point tested in turn, with a branch, as for_each_neighbor tests them
            let naive: Vec<usize> = (0..len)
                .filter(|&k| (p - x[k]).length_squared() < r2)
                .collect();
            let mut scanned = Vec::new();
            scan::<f64>(&x, p, r2, |k| scanned.push(k));
            assert_eq!(scanned, naive, "{len} points");
            assert_eq!(count_within::<f64>(&x, p, r2) as usize, naive.len());
            assert!(len < 5 || (!naive.is_empty() && naive.len() < len));
        }
    }
}
