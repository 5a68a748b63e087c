//! Density by summation (the seed's): rho_i = m0 sum_j W_ij over fluid and wall neighbours.

use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_neighbor, CellGrid, NeighborLists, OVERFLOW};
use crate::particles::{WallView, MIN_LEN};
use crate::real::Real;
use rayon::prelude::*;

/// Density by summation: rho_i = m0 sum_j W_ij over fluid and boundary neighbours, j = i
/// included. With `lists`, also records each particle's fluid neighbours (see
/// [`NeighborLists`]).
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

fn density_impl<T: Real, K: Kernel, const P: bool>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<WallView<'_, T>>,
    rho: &mut [T],
    lists: Option<&mut NeighborLists>,
) {
    let r2max = kernel.support_sq();
    let gather = |xi: T::V, mut record: Option<(&mut [u32], &mut u16)>| {
        let mut sum = T::ZERO;
        let mut k = 0usize;
        for_each_neighbor::<T, P>(grid, x, xi, r2max, |j, _, r2| {
            sum += kernel.w(r2.sqrt());
            if let Some((list, _)) = record.as_mut() {
                if r2 > T::ZERO {
                    if k < list.len() {
                        list[k] = j as u32;
                    }
                    k += 1;
                }
            }
        });
        if let Some((list, count)) = record {
            *count = if k <= list.len() { k as u16 } else { OVERFLOW };
        }
        if let Some(b) = boundary.filter(|b| b.near(xi)) {
            for_each_neighbor::<T, P>(b.grid, b.x, xi, r2max, |_, _, r2| {
                sum += kernel.w(r2.sqrt())
            });
        }
        mass * sum
    };
    match lists {
        None => rho
            .par_iter_mut()
            .zip(x.par_iter())
            .with_min_len(MIN_LEN)
            .for_each(|(rho_i, &xi)| *rho_i = gather(xi, None)),
        Some(l) => {
            let stride = l.stride;
            rho.par_iter_mut()
                .zip(x.par_iter())
                .zip(l.slots.par_chunks_mut(stride).zip(l.counts.par_iter_mut()))
                .with_min_len(MIN_LEN)
                .for_each(|((rho_i, &xi), (list, count))| *rho_i = gather(xi, Some((list, count))))
        }
    }
}
