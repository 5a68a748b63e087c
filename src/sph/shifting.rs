//! Particle shifting (Lind, Xu, Stansby & Rogers 2012, "Incompressible smoothed particle
//! hydrodynamics for free-surface flows", J. Comput. Phys. 231): particles move a little
//! against the gradient of their concentration, which keeps their distribution even where the
//! flow stretches it. For flows without a free surface.

use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_neighbor_any, CellGrid};
use crate::par::Chunked;
use crate::particles::{WallView, MIN_LEN};
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// Particle-concentration gradient, grad C_i = sum_j (m0 / rho_j) grad W_ij over fluid and
/// wall neighbours: the direction particle shifting moves particles against (Lind, Xu, Stansby
/// & Rogers 2012, "Incompressible smoothed particle hydrodynamics for free-surface flows",
/// J. Comput. Phys. 231, eq. 7).
pub fn concentration_gradient<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    rho: &[T],
    grid: &CellGrid<T>,
    boundary: Option<WallView<'_, T>>,
    out: &mut [T::V],
) {
    let r2max = kernel.support_sq();
    out.par_iter_mut()
        .zip(x.par_iter())
        .chunked(MIN_LEN)
        .for_each(|(g, &xi)| {
            let mut sum = T::V::ZERO;
            for_each_neighbor_any(grid, x, xi, r2max, |j, xij, r2| {
                sum += kernel.grad(xij, r2.sqrt()) * (mass / rho[j]);
            });
            if let Some(b) = boundary.filter(|b| b.near(xi)) {
                for_each_neighbor_any(b.grid, b.x, xi, r2max, |j, xij, r2| {
                    sum += kernel.grad(xij, r2.sqrt()) * (mass / b.rho[j]);
                });
            }
            *g = sum;
        });
}

/// Particle shifting for [`super::integrate`]: each particle moves by dr = -A h |v| dt grad C
/// (Lind et al. 2012, eq. 10, with D = A h |v| dt), at most 0.1 h per step, which evens out the
/// particle distribution where the flow stretches it (stagnation points) without transporting
/// mass. Only for flows without a free surface, where grad C is not zero by construction.
#[derive(Clone, Copy)]
pub struct Shifting<'a, T: Real> {
    /// grad C per particle (from [`concentration_gradient`]).
    pub gradient: &'a [T::V],
    /// A h.
    pub scale: T,
    /// 0.1 h.
    pub max_step: T,
}

impl<T: Real> Shifting<'_, T> {
    /// The shift of a particle with concentration gradient `grad` and new velocity `v`.
    #[inline(always)]
    pub fn displacement(&self, grad: T::V, v: T::V, dt: T) -> T::V {
        let d = grad * (-(self.scale * v.length_squared().sqrt() * dt));
        let len2 = d.length_squared();
        if len2 > self.max_step * self.max_step {
            d * (self.max_step / len2.sqrt())
        } else {
            d
        }
    }
}
