//! Density by summation (the seed's): rho_i = m0 sum_j W_ij over fluid and wall neighbours.

use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{
    for_each_neighbor, for_each_strip_point, CellGrid, Colour, NeighborLists, Rows, Sum, Window,
    OVERFLOW,
};
use crate::particles::{WallView, MIN_LEN};
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// Density by summation: rho_i = m0 sum_j W_ij over fluid and boundary neighbours, j = i
/// included; the fluid pairs in half shells ([`crate::neighbors::for_each_strip`]), each W_ij evaluated once for
/// both particles. `x` are the points `grid` was built from. With `lists`, also records each
/// particle's half-shell fluid neighbours (see [`NeighborLists`]).
pub fn density<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<WallView<'_, T>>,
    rho: &mut [T],
    lists: Option<&mut NeighborLists>,
) {
    if grid.is_periodic() {
        density_impl::<T, K, true>(kernel, mass, x, grid, boundary, rho, lists)
    } else {
        density_impl::<T, K, false>(kernel, mass, x, grid, boundary, rho, lists)
    }
}

/// Where the density pass writes: the sums of W, and with lists each point's half-shell
/// neighbours (its own row of the lists, which only it writes).
trait Sink<T> {
    /// Adds `w` to the sum of slot `j`.
    fn add(&mut self, j: usize, w: T);
    /// Records neighbour number `k` of slot `i`, slot `j` (no-op without lists).
    fn record(&mut self, i: usize, k: usize, j: usize);
    /// Records that slot `i` has `k` neighbours.
    fn count(&mut self, i: usize, k: usize);
    const RECORDS: bool;
}

type ListSlab<'a, T> = (Sum<'a, T>, (Rows<'a, u32>, Rows<'a, u16>));

impl<T: Real> Sink<T> for Window<Sum<'_, T>> {
    #[inline(always)]
    fn add(&mut self, j: usize, w: T) {
        *self.at(j) += w;
    }
    #[inline(always)]
    fn record(&mut self, _: usize, _: usize, _: usize) {}
    #[inline(always)]
    fn count(&mut self, _: usize, _: usize) {}
    const RECORDS: bool = false;
}

impl<T: Real> Sink<T> for Window<ListSlab<'_, T>> {
    #[inline(always)]
    fn add(&mut self, j: usize, w: T) {
        *self.at(j).0 += w;
    }
    #[inline(always)]
    fn record(&mut self, i: usize, k: usize, j: usize) {
        let list = self.at(i).1 .0;
        if k < list.len() {
            list[k] = j as u32;
        }
    }
    #[inline(always)]
    fn count(&mut self, i: usize, k: usize) {
        let stride = self.at(i).1 .0.len();
        self.at(i).1 .1[0] = if k <= stride { k as u16 } else { OVERFLOW };
    }
    const RECORDS: bool = true;
}

/// Point i of the half-shell density pass: W_ii, its walls, and its upper half shell, each pair's
/// W_ij added to i and to j.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn visit<T: Real, K: Kernel, O: Sink<T>, const P: bool>(
    kernel: &SmoothingKernel<T, K>,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<WallView<'_, T>>,
    cell: (usize, usize),
    i: usize,
    out: &mut O,
) {
    let r2max = kernel.support_sq();
    let xi = x[i];
    let mut sum = kernel.w(T::ZERO);
    if let Some(b) = boundary.filter(|b| b.near(xi)) {
        for_each_neighbor::<T, P>(b.grid, b.x, xi, r2max, |_, _, r2| {
            sum += kernel.w(r2.sqrt())
        });
    }
    let mut k = 0usize;
    grid.for_each_upper_range::<P>(xi, cell, i, |s, e, image| {
        for (j, &xj) in x[s..e].iter().enumerate() {
            let r2 = (image - xj).length_squared();
            if r2 < r2max {
                let w = kernel.w(r2.sqrt());
                sum += w;
                out.add(s + j, w);
                if O::RECORDS && r2 > T::ZERO {
                    out.record(i, k, s + j);
                    k += 1;
                }
            }
        }
    });
    out.count(i, k);
    out.add(i, sum);
}

fn density_impl<T: Real, K: Kernel, const P: bool>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<WallView<'_, T>>,
    rho: &mut [T],
    mut lists: Option<&mut NeighborLists>,
) {
    debug_assert_eq!(x.len(), grid.len());
    for colour in Colour::BOTH {
        match lists.as_deref_mut() {
            None => for_each_strip_point(grid, colour, Sum(&mut *rho), &|i, cell, w| {
                visit::<T, K, _, P>(kernel, x, grid, boundary, cell, i, w)
            }),
            Some(l) => {
                let out = (
                    Sum(&mut *rho),
                    (
                        Rows {
                            data: &mut l.slots[..],
                            stride: l.stride,
                        },
                        Rows {
                            data: &mut l.counts[..],
                            stride: 1,
                        },
                    ),
                );
                for_each_strip_point(grid, colour, out, &|i, cell, w| {
                    visit::<T, K, _, P>(kernel, x, grid, boundary, cell, i, w)
                })
            }
        }
    }
    rho.par_iter_mut()
        .with_min_len(MIN_LEN)
        .for_each(|r| *r *= mass);
}
