//! Symplectic Euler (the seed's integrator): v' = v + dt a, x' = x + dt v'.

use super::shifting::Shifting;
use crate::aabb::{wrap, Aabb};
use crate::par::Chunked;
use crate::particles::MIN_LEN;
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// Why a particle failed the step's check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// Its new velocity is not finite.
    Velocity,
    /// Its new position is not finite.
    Position,
    /// Its new position is outside the domain.
    OutsideDomain,
}

/// Symplectic Euler, v' = v + dt a, x' = x + dt v' (+ the shift, wrapped along the periodic
/// axes): the new velocities into `v_out`, the new positions over the accelerations in
/// `acc_to_x` (each particle's acceleration is read, then its slot takes the new position: the
/// accelerations are spent, and a buffer of positions, 16 bytes a particle in f64, is saved).
/// Returns the smallest `id` among particles whose new state is not finite or (with `domain`)
/// outside the domain box, with the reason; `x` and `v` are never written, so the caller keeps
/// the old state by not committing (the next force pass rewrites the accelerations).
#[allow(clippy::too_many_arguments)]
pub fn integrate<T: Real>(
    dt: T,
    x: &[T::V],
    v: &[T::V],
    id: &[u32],
    domain: Option<Aabb<T>>,
    periods: &[Option<(f64, f64)>; 2],
    shifting: Option<Shifting<'_, T>>,
    acc_to_x: &mut [T::V],
    v_out: &mut [T::V],
) -> Option<(u32, Fault)> {
    let periodic = periods[0].is_some() || periods[1].is_some();
    v_out
        .par_iter_mut()
        .zip(acc_to_x.par_iter_mut())
        .enumerate()
        .chunked(4 * MIN_LEN)
        .filter_map(|(i, (vo, ax))| {
            let vn = v[i] + *ax * dt;
            let mut xn = x[i] + vn * dt;
            if let Some(sh) = shifting {
                xn += sh.displacement(sh.gradient[i], vn, dt);
            }
            if periodic && xn.is_finite() {
                xn = wrap::<T>(xn, periods);
            }
            *vo = vn;
            *ax = xn;
            let fault = if !vn.is_finite() {
                Some(Fault::Velocity)
            } else if !xn.is_finite() {
                Some(Fault::Position)
            } else if domain.is_some_and(|d| !d.contains(xn)) {
                Some(Fault::OutsideDomain)
            } else {
                None
            };
            fault.map(|f| (id[i], f))
        })
        .min_by_key(|&(pid, _)| pid)
}
