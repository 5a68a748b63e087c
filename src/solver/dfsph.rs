//! Divergence-free SPH (Bender & Koschier 2015, "Divergence-free smoothed particle
//! hydrodynamics", Proc. ACM SIGGRAPH/Eurographics SCA; 2017, IEEE TVCG 23): an implicit
//! incompressible solver. Two pressure solves per step keep the density error and the velocity
//! divergence below a tolerance, so the time step is bounded by the flow speed (CFL with |v|
//! instead of the sound speed) rather than a numerical sound speed.
//!
//! With kappa_i the stiffness of particle i and k_i = kappa_i / rho_i, the pressure
//! acceleration is
//!
//!   a_i = -m0 sum_j (k_i + k_j) grad W_ij - m0 sum_b 2 k_i grad W_ib
//!
//! (walls mirror the fluid particle's pressure, k_b = k_i, as in Akinci et al. 2012 with wall
//! mass m0; with k_i alone a resting column's bottom row carries twice the hydrostatic
//! pressure, measured), and
//! one Jacobi-style update sets
//!
//!   kappa_i = (rho*_i - rho0) / dt^2 alpha_i      (density solve, rho* = rho + dt Drho/Dt)
//!   kappa_i = (Drho_i/Dt) / dt alpha_i            (divergence solve),
//!   alpha_i = rho_i / ((S_f + S_b) . (S_f + 2 S_b) + sum_(j fluid) |m0 grad W_ij|^2),
//!
//! S_f and S_b the sums of m0 grad W_ij over fluid and wall neighbours, which makes the update
//! exact for
//! particle i when its neighbours' stiffness is held fixed (Bender & Koschier 2017, eq. 8-10).
//! Only compression is corrected (kappa >= 0), so free surfaces need no special treatment.
//! The density solve starts from half the previous step's pressure (warm start, Bender &
//! Koschier 2017; the half as in their implementation, measured here: the full pressure
//! over-corrects and oscillates): a resting column then keeps most of its hydrostatic pressure
//! from step to step instead of rebuilding it by Jacobi iterations, which converge slowly for
//! long-range modes.
//! Every function here is gather-style and deterministic for any thread count.

use crate::grid::CellGrid;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::real::{Real, Vector};
use crate::solver::wcsph::{for_each_neighbor_any, BoundaryView};
use rayon::prelude::*;

const MIN_LEN: usize = 256;

/// The DFSPH factor alpha_i (module docs) for every fluid particle; 0 for a particle without
/// neighbours (nothing can compress it).
pub fn alpha<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    rho: &[T],
    grid: &CellGrid<T>,
    boundary: Option<BoundaryView<'_, T>>,
    out: &mut [T],
) {
    let r2max = kernel.support_sq();
    out.par_iter_mut()
        .enumerate()
        .with_min_len(MIN_LEN)
        .for_each(|(i, a)| {
            let xi = x[i];
            let mut fluid = T::V::ZERO;
            let mut sum_sq = T::ZERO;
            for_each_neighbor_any(grid, x, xi, r2max, |_, xij, r2| {
                if r2 > T::ZERO {
                    let g = kernel.grad(xij, r2.sqrt()) * mass;
                    fluid += g;
                    sum_sq += g.length_squared();
                }
            });
            let mut wall = T::V::ZERO;
            if let Some(b) = boundary.filter(|b| b.near(xi)) {
                for_each_neighbor_any(b.grid, b.x, xi, r2max, |_, xij, r2| {
                    if r2 > T::ZERO {
                        wall += kernel.grad(xij, r2.sqrt()) * mass;
                    }
                });
            }
            // the walls push with 2 k_i (the mirrored pair term k_i + k_b, k_b = k_i)
            let denom = (fluid + wall).dot(fluid + wall * T::from_f64(2.0)) + sum_sq;
            *a = if denom > T::ZERO && denom.is_finite() {
                rho[i] / denom
            } else {
                T::ZERO
            };
        });
}

/// The density rate Drho_i/Dt = m0 sum_j (v*_i - v*_j) . grad W_ij for the predicted
/// velocities v* = v + dt acc (walls: their prescribed velocity), written to `out`.
#[allow(clippy::too_many_arguments)]
pub fn density_rate<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    v: &[T::V],
    acc: &[T::V],
    dt: T,
    grid: &CellGrid<T>,
    boundary: Option<BoundaryView<'_, T>>,
    out: &mut [T],
) {
    let r2max = kernel.support_sq();
    out.par_iter_mut()
        .enumerate()
        .with_min_len(MIN_LEN)
        .for_each(|(i, d)| {
            let xi = x[i];
            let vi = v[i] + acc[i] * dt;
            let mut sum = T::ZERO;
            for_each_neighbor_any(grid, x, xi, r2max, |j, xij, r2| {
                if r2 > T::ZERO {
                    let vj = v[j] + acc[j] * dt;
                    sum += (vi - vj).dot(kernel.grad(xij, r2.sqrt()));
                }
            });
            if let Some(b) = boundary.filter(|b| b.near(xi)) {
                for_each_neighbor_any(b.grid, b.x, xi, r2max, |j, xij, r2| {
                    if r2 > T::ZERO {
                        sum += (vi - b.vel[j]).dot(kernel.grad(xij, r2.sqrt()));
                    }
                });
            }
            *d = mass * sum;
        });
}

/// Adds the pressure acceleration of stiffnesses `k` (k_i = kappa_i / rho_i, module docs) to
/// `acc`.
pub fn add_pressure_acceleration<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    k: &[T],
    grid: &CellGrid<T>,
    boundary: Option<BoundaryView<'_, T>>,
    acc: &mut [T::V],
) {
    let r2max = kernel.support_sq();
    acc.par_iter_mut()
        .enumerate()
        .with_min_len(MIN_LEN)
        .for_each(|(i, a)| {
            let (xi, ki) = (x[i], k[i]);
            let mut sum = T::V::ZERO;
            for_each_neighbor_any(grid, x, xi, r2max, |j, xij, r2| {
                if r2 > T::ZERO && ki + k[j] != T::ZERO {
                    sum += kernel.grad(xij, r2.sqrt()) * (ki + k[j]);
                }
            });
            if ki != T::ZERO {
                if let Some(b) = boundary.filter(|b| b.near(xi)) {
                    for_each_neighbor_any(b.grid, b.x, xi, r2max, |_, xij, r2| {
                        if r2 > T::ZERO {
                            sum += kernel.grad(xij, r2.sqrt()) * (ki + ki);
                        }
                    });
                }
            }
            *a += sum * (-mass);
        });
}

/// The divergence solve's stiffness for one iteration: from the density rates `rate`, sets
/// k_i = kappa_i / rho_i with kappa_i = max(rate_i, 0) / dt alpha_i (only compression is
/// corrected) and returns the mean of max(rate_i, 0) dt / rho0, the relative density change
/// per step the velocity divergence causes. Deterministic (fixed-order sum).
pub fn divergence_stiffness<T: Real>(
    rho0: T,
    dt: T,
    rho: &[T],
    alpha: &[T],
    rate: &[T],
    k: &mut [T],
) -> f64 {
    let err_of = |i: usize| (dt * rate[i]).max(T::ZERO);
    let inv_dt2 = T::ONE / (dt * dt);
    k.par_iter_mut()
        .enumerate()
        .with_min_len(4 * MIN_LEN)
        .for_each(|(i, ki)| *ki = err_of(i) * inv_dt2 * alpha[i] / rho[i]);
    mean_relative(rho.len(), rho0, err_of)
}

/// The density solve's stiffness for one iteration: each particle whose predicted density
/// rho*_i = rho_i + dt rate_i exceeds `target` is corrected back to it,
/// k_i = (rho*_i - target) / dt^2 alpha_i / rho_i (only compression is corrected), written to
/// `k` and added to `total` (the pressure this step applies, which warm-starts the next one).
/// Returns the mean of max(rho*_i - target, 0) / rho0 before this correction.
#[allow(clippy::too_many_arguments)]
pub fn density_stiffness<T: Real>(
    rho0: T,
    target: T,
    dt: T,
    rho: &[T],
    alpha: &[T],
    rate: &[T],
    k: &mut [T],
    total: &mut [T],
) -> f64 {
    let err_of = |i: usize| (rho[i] + dt * rate[i] - target).max(T::ZERO);
    let inv_dt2 = T::ONE / (dt * dt);
    k.par_iter_mut()
        .zip(total.par_iter_mut())
        .enumerate()
        .with_min_len(4 * MIN_LEN)
        .for_each(|(i, (ki, ti))| {
            *ki = err_of(i) * inv_dt2 * alpha[i] / rho[i];
            *ti += *ki;
        });
    mean_relative(rho.len(), rho0, err_of)
}

/// mean_i err(i) / rho0 over n particles, summed in fixed-size chunks (deterministic).
fn mean_relative<T: Real>(n: usize, rho0: T, err_of: impl Fn(usize) -> T + Sync) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let partial: Vec<f64> = (0..n.div_ceil(4096))
        .into_par_iter()
        .map(|c| {
            (c * 4096..((c + 1) * 4096).min(n))
                .map(|i| err_of(i).to_f64())
                .sum::<f64>()
        })
        .collect();
    partial.iter().sum::<f64>() / (n as f64 * rho0.to_f64())
}
