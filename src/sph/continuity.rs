//! The continuity equation of delta-SPH: density as state, advanced by its rate
//! drho_i/dt = m0 sum_j v_ij . grad W_ij + D_i (summed by the force pass, `super::forces`),
//! with the density-diffusion term D_i; and the density gradient that moves a shifted
//! particle's density with it.

use super::shifting::Shifting;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_neighbor_any, CellGrid};
use crate::par::Chunked;
use crate::particles::MIN_LEN;
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// The density-diffusion term of delta-SPH (Molteni & Colagrossi 2009, "A simple procedure
/// to improve the pressure evaluation in hydrodynamic context using the SPH", Comput. Phys.
/// Commun. 180),
///
///   D_i = delta h c0 sum_j 2 psi_ij (x_ij . grad W_ij) / (r_ij^2 + 0.01 h^2) m0 / rho_j,
///   psi_ij = (rho_i - rho_j) - rho0 g . x_ij / c0^2,
///
/// over fluid neighbours, and over wall neighbours whose density mirrors the fluid's (the Adami
/// model's, extrapolated with the hydrostatic term: `WallView::mirrored`), as Marrone et al.
/// apply the term to their ghost particles' mirrored density (2011, "delta-SPH model for
/// simulating violent impact flows", Comput. Methods Appl. Mech. Engrg. 200, section 3.3).
/// Over fluid neighbours alone, the term is cut off at a wall: it diffused away into the
/// fluid the compression a particle builds up as it approaches a wall, which is all the
/// continuity equation has to push it back (measured: in the dam break against the far wall
/// of `validation::cases::dam_break_impact`, H / dx = 40, floor particles sank through the
/// three Adami wall layers and left the domain at t sqrt(g / H) = 3.7; with the wall pairs the
/// run completes). The walls of the summation model carry their own summation density, not a
/// mirror of the fluid's, and stay out of the term. The second part of psi removes the
/// hydrostatic density difference,
/// which the plain Molteni-Colagrossi term would diffuse (Fourtakas, Dominguez, Vacondio &
/// Rogers 2019, "Local uniform stencil (LUST) boundary condition for arbitrary 3-D boundaries
/// in parallel smoothed particle hydrodynamics (SPH) models", Comput. Fluids 190, eq. 12).
#[derive(Clone, Copy, Debug)]
pub struct Diffusion<T: Real> {
    /// 2 delta h c0 m0.
    pub scale: T,
    /// rho0 g / c0^2 (density per length).
    pub hydrostatic: T::V,
}

/// Density gradient, grad rho_i = sum_j (rho_j - rho_i) (m0 / rho_j) grad W_ij over fluid
/// neighbours: what a shifted particle's evolved density is corrected by, rho += grad rho . dr
/// (a first-order Taylor step to its new place; Sun, Colagrossi, Marrone & Zhang 2017, "The
/// delta-plus-SPH model", Comput. Methods Appl. Mech. Engrg. 315, eq. 12), so that shifting
/// moves particles through the density field instead of carrying density with them.
pub fn density_gradient<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    rho: &[T],
    grid: &CellGrid<T>,
    out: &mut [T::V],
) {
    let r2max = kernel.support_sq();
    out.par_iter_mut()
        .enumerate()
        .chunked(MIN_LEN)
        .for_each(|(i, g)| {
            let (xi, rho_i) = (x[i], rho[i]);
            let mut sum = T::V::ZERO;
            for_each_neighbor_any(grid, x, xi, r2max, |j, xij, r2| {
                if r2 > T::ZERO {
                    sum += kernel.grad(xij, r2.sqrt()) * ((rho[j] - rho_i) * mass / rho[j]);
                }
            });
            *g = sum;
        });
}

/// The new densities rho'_i = rho_i + dt drho_i/dt (+ grad rho_i . dr_i for a particle
/// shifted by dr_i, whose new velocity is `v_new`), written to `rho_new`. Returns the smallest
/// insertion index (`id`) of a particle whose new density is not positive and finite.
#[allow(clippy::too_many_arguments)]
pub fn advance_density<T: Real>(
    dt: T,
    rho: &[T],
    rate: &[T],
    shifting: Option<(Shifting<'_, T>, &[T::V])>,
    v_new: &[T::V],
    id: &[u32],
    rho_new: &mut Vec<T>,
) -> Option<u32> {
    rho_new.resize(rho.len(), T::ZERO);
    rho_new
        .par_iter_mut()
        .zip(rho.par_iter().zip(rate.par_iter()))
        .enumerate()
        .chunked(4 * MIN_LEN)
        .filter_map(|(i, (d, (&r, &rate)))| {
            *d = r + dt * rate;
            if let Some((sh, grad_rho)) = shifting {
                *d += grad_rho[i].dot(sh.displacement(sh.gradient[i], v_new[i], dt));
            }
            (!(d.is_finite() && *d > T::ZERO)).then_some(id[i])
        })
        .min()
}
