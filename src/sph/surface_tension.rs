//! Surface tension by cohesion and curvature minimisation (Akinci, Akinci & Teschner 2013,
//! "Versatile surface tension and adhesion for SPH fluids", ACM Trans. Graph. 32(6), 182):
//! between fluid neighbours i and j, with c the support radius,
//!
//!   a_i = -gamma sum_j K_ij [ m0 C(r_ij) x_ij / r_ij + (n_i - n_j) ],
//!   K_ij = 2 rho0 / (rho_i + rho_j),   n_i = c sum_j (m0 / rho_j) grad W_ij,
//!
//! the first term a cohesion that attracts neighbours beyond 0.27 c (where the spline C, eq.
//! 2 of the paper, changes sign) and repels closer ones, the second a force against curvature: n is the
//! surface normal scaled by the kernel's deficit (zero inside the fluid), and a particle whose
//! normal differs from its neighbours' is pulled towards them, which flattens the surface.
//! K_ij corrects for the particle deficit at the surface. Both terms are pairwise
//! antisymmetric, so momentum is conserved; walls take no part (no adhesion).
//!
//! In 2D the spline keeps the paper's shape with the normalisation that gives it the same
//! integral over the support disc as the 3D one has over the support ball:
//! 32 / (pi c^9) x int_ball s = k / c^8 x int_disc s, k = (25280 / 627) / pi = 12.83 (the
//! shape's moments, int_0^1 s(u) u du = 209 / 71680 and int_0^1 s(u) u^2 du = 79 / 43008).
//! gamma is the paper's coefficient, not a physical surface tension: the pressure jump it
//! gives across a drop's surface is measured in tests/test_surface_tension.py.

use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_neighbor_any, CellGrid};
use crate::par::Chunked;
use crate::particles::MIN_LEN;
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// The cohesion spline C(r) over support radius `c` (module docs), `norm` = k / c^8.
#[inline(always)]
fn cohesion<T: Real>(r: T, c: T, norm: T) -> T {
    let s = (c - r) * (c - r) * (c - r) * r * r * r;
    let half = T::from_f64(0.5) * c;
    if r > half {
        norm * s
    } else {
        let c3 = c * c * c;
        norm * (T::from_f64(2.0) * s - c3 * c3 * T::from_f64(1.0 / 64.0))
    }
}

/// The 2D normalisation constant k of [`cohesion`]'s spline (module docs).
const NORM_2D: f64 = 25280.0 / 627.0 / std::f64::consts::PI;

/// Surface normals n_i = c sum_j (m0 / rho_j) grad W_ij over the fluid neighbours (c the
/// support radius), in place: `n` holds the fluid's concentration gradient
/// ([`super::concentration_gradient`] without walls), which this scales by c.
pub fn scale_to_normals<T: Real, K: Kernel>(kernel: &SmoothingKernel<T, K>, n: &mut [T::V]) {
    let c = kernel.support();
    n.par_iter_mut().chunked(MIN_LEN).for_each(|v| *v = *v * c);
}

/// Adds the surface tension acceleration of coefficient `gamma` (module docs) to `acc`, from
/// the `normals` of [`scale_to_normals`].
#[allow(clippy::too_many_arguments)]
pub fn add_surface_tension<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    rest_density: T,
    gamma: T,
    x: &[T::V],
    rho: &[T],
    normals: &[T::V],
    grid: &CellGrid<T>,
    acc: &mut [T::V],
) {
    let (r2max, c) = (kernel.support_sq(), kernel.support());
    let c4 = c * c * c * c;
    let norm = T::from_f64(NORM_2D) / (c4 * c4);
    let two_rho0 = T::from_f64(2.0) * rest_density;
    acc.par_iter_mut()
        .zip(x.par_iter().zip(rho.par_iter().zip(normals.par_iter())))
        .chunked(MIN_LEN)
        .for_each(|(a, (&xi, (&rho_i, &n_i)))| {
            let mut sum = T::V::ZERO;
            for_each_neighbor_any(grid, x, xi, r2max, |j, xij, r2| {
                if r2 > T::ZERO {
                    let r = r2.sqrt();
                    let k = two_rho0 / (rho_i + rho[j]);
                    let pull = xij * (mass * cohesion(r, c, norm) / r);
                    sum += (pull + (n_i - normals[j])) * k;
                }
            });
            *a -= sum * gamma;
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spline_is_the_papers_shape_and_the_2d_norm_keeps_its_integral() {
        let c = 1.0f64;
        // C(c) = 0, C(c / 2) continuous from both sides, negative near 0 (repulsion)
        assert_eq!(cohesion(c, c, 1.0), 0.0);
        let inner = 2.0 * (0.5f64).powi(6) - 1.0 / 64.0;
        assert!((cohesion(0.5, c, 1.0) - inner).abs() < 1e-15);
        assert!((cohesion(0.5 + 1e-12, c, 1.0) - (0.5f64).powi(6)).abs() < 1e-9);
        assert!(cohesion(0.1, c, 1.0) < 0.0 && cohesion(0.75, c, 1.0) > 0.0);
        // it changes sign where 2 u^3 (1 - u)^3 = 1 / 64: u (1 - u) = 2^(-7/3), u = 0.2728
        assert!(cohesion(0.2725, c, 1.0) < 0.0 && cohesion(0.2731, c, 1.0) > 0.0);
        // int_disc C dA = int_ball C_3D dV (midpoint rule)
        let n = 200_000;
        let (mut disc, mut ball) = (0.0, 0.0);
        for k in 0..n {
            let r = (k as f64 + 0.5) / n as f64;
            disc += cohesion(r, c, NORM_2D) * 2.0 * std::f64::consts::PI * r / n as f64;
            ball +=
                cohesion(r, c, 32.0 / std::f64::consts::PI) * 4.0 * std::f64::consts::PI * r * r
                    / n as f64;
        }
        assert!(
            (disc - ball).abs() < 1e-9 * ball.abs().max(1.0),
            "{disc} {ball}"
        );
    }
}
