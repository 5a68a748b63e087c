//! The wall model of Adami, Hu & Adams 2012 ("A generalized wall boundary condition for
//! smoothed particle hydrodynamics", J. Comput. Phys. 231, 7057-7075): the wall pressure is
//! extrapolated from the fluid neighbours, hydrostatic term included,
//! p_w = (sum_f p_f W_wf + (g - a_w) . sum_f rho_f r_wf W_wf) / sum_f W_wf (eq. 27), the
//! density follows from the inverse equation of state (eq. 28), and the no-slip velocity is
//! 2 v_w - sum_f v_f W_wf / sum_f W_wf (eq. 22-23).

use crate::aabb::Aabb;
use crate::eos::Tait;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::for_each_neighbor_any;
use crate::par::Chunked;
use crate::particles::{FluidView, Walls};
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// Without fluid around, a wall particle is at rest density and zero pressure.
pub fn rest_state<T: Real>(walls: &mut Walls<T>, rest_density: T) {
    walls.rho_static.fill(rest_density);
    walls.pr_static.fill(T::ZERO);
}

/// Pressure, density and (no-slip) viscous velocity of the wall particles within
/// `fluid_reach`, extrapolated from `fluid` (pressures already computed) under the body
/// acceleration `g`; those out of reach get rest density, zero pressure, their own velocity.
#[allow(clippy::too_many_arguments)]
pub fn update_pressure<T: Real, K: Kernel>(
    walls: &mut Walls<T>,
    kernel: &SmoothingKernel<T, K>,
    eos: &Tait<T>,
    fluid: FluidView<'_, T>,
    fluid_reach: Option<Aabb<T>>,
    g: T::V,
    no_slip: bool,
) {
    let r = walls.span(fluid_reach);
    let (rho0, r2max) = (eos.rest_density, kernel.support_sq());
    walls.rho[r.clone()]
        .par_iter_mut()
        .zip(walls.pr[r.clone()].par_iter_mut())
        .zip(walls.v_visc[r.clone()].par_iter_mut())
        .zip(
            walls.x[r.clone()].par_iter().zip(
                walls.velocity[r.clone()]
                    .par_iter()
                    .zip(walls.acc[r].par_iter()),
            ),
        )
        .chunked(256)
        .for_each(|(((rho_w, pr_w), vv), (&xw, (&vw, &aw)))| {
            let (mut sw, mut sp, mut sr, mut sv) = (T::ZERO, T::ZERO, T::V::ZERO, T::V::ZERO);
            if fluid_reach.is_some_and(|b| b.contains(xw)) {
                for_each_neighbor_any(fluid.grid, fluid.x, xw, r2max, |j, xwj, r2| {
                    let w = kernel.w(r2.sqrt());
                    let rho_f = fluid.rho[j];
                    sw += w;
                    sp += fluid.pr[j] * rho_f * rho_f * w;
                    sr += xwj * (rho_f * w);
                    sv += fluid.v[j] * w;
                });
            }
            if sw > T::ZERO {
                // (g - a_w): an accelerating wall pushes the fluid (a_w = 0 at a constant
                // velocity: then bitwise g)
                let p = eos.clamped((sp + (g - aw).dot(sr)) / sw);
                let rho = eos.density(p).max(T::from_f64(1e-3) * rho0);
                *rho_w = rho;
                *pr_w = p / (rho * rho);
                *vv = if no_slip {
                    vw * T::from_f64(2.0) - sv * (T::ONE / sw)
                } else {
                    vw
                };
            } else {
                *rho_w = rho0;
                *pr_w = T::ZERO;
                *vv = vw;
            }
        });
}
