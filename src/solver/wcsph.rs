//! Weakly-compressible SPH, the seed's method: summation density, the Tait equation of state
//! (Monaghan 1994, "Simulating free surface flows with SPH", J. Comput. Phys. 110), the
//! symmetric pressure force (Monaghan 1992, "Smoothed particle hydrodynamics", Annu. Rev.
//! Astron. Astrophys. 30), laminar viscosity (Morris, Fox & Zhu 1997, "Modeling low Reynolds
//! number incompressible flows using SPH", J. Comput. Phys. 136) and symplectic Euler. Each
//! step is the seed's phases in order, from `sph`; this method carries no state of its own.

use super::method::{Method, Phase, STABILITY};
use crate::kernel::Kernel;
use crate::params::Params;
use crate::real::Real;
use crate::sph::ForceMode;
use std::marker::PhantomData;

/// The seed's WCSPH (no per-particle state beyond the fluid's).
#[derive(Clone, Debug, Default)]
pub struct Wcsph<T: Real>(PhantomData<T>);

impl<T: Real, K: Kernel> Method<T, K> for Wcsph<T> {
    fn density(&mut self, ph: &mut Phase<'_, T, K>) {
        ph.summation_density();
    }

    fn pressure(&mut self, ph: &mut Phase<'_, T, K>) {
        ph.tait_pressure();
    }

    fn forces(&mut self, ph: &mut Phase<'_, T, K>) {
        // summation density leaves nothing to dissipate what Adami walls' extrapolated
        // pressure pumps into a fluid at rest: their pairs carry the acoustic contact pressure
        ph.force_pass(
            ForceMode::Pressure {
                wall_impedance: true,
            },
            &mut [],
        );
    }

    /// Courant number 1, diffusion number 1/4, force displacement h / 2 (the general
    /// stability limits; the seed's dam break was measured stable to a Courant number of 2.0).
    fn stability_coefficients(&self, _: &Params) -> [f64; 3] {
        STABILITY
    }

    fn describe(&self, p: &Params) -> String {
        format!(
            "wcsph (summation density, Tait equation of state, gamma = {}, c0 = {:.4})",
            p.gamma,
            p.resolved_sound_speed()
        )
    }
}
