//! delta-SPH: weakly-compressible SPH whose density is state, advanced by the continuity
//! equation with a density-diffusion term (Molteni & Colagrossi 2009, "A simple procedure to
//! improve the pressure evaluation in hydrodynamic context using the SPH", Comput. Phys.
//! Commun. 180, with the hydrostatic correction of Fourtakas, Dominguez, Vacondio & Rogers
//! 2019, Comput. Fluids 190, eq. 12; see `sph::continuity`). Pressure from the Tait equation,
//! forces and integration as WCSPH; the density rate is summed by the same force pass.
//!
//! Under particle shifting a particle's evolved density moves with it through the density
//! field (rho += grad rho . dr; Sun, Colagrossi, Marrone & Zhang 2017, "The delta-plus-SPH
//! model", Comput. Methods Appl. Mech. Engrg. 315, eq. 12).

use super::method::{restore_field, Method, Phase, STABILITY};
use crate::error::SphError;
use crate::kernel::Kernel;
use crate::neighbors::CellGrid;
use crate::params::Params;
use crate::particles::{to_insertion_order, Fluid};
use crate::real::{vec_from, Real, Vector};
use crate::sph::{self, Diffusion, ForceMode, Shifting};

/// delta-SPH's per-particle work arrays (grid order); the density itself is the fluid's.
#[derive(Clone, Debug, Default)]
pub struct DeltaSph<T: Real> {
    /// drho/dt of the step in progress.
    rate: Vec<T>,
    /// The next densities: the sorted ones, then the integrated ones, until committed.
    rho_next: Vec<T>,
    /// Density gradients, with particle shifting only.
    grad_rho: Vec<T::V>,
}

impl<T: Real, K: Kernel> Method<T, K> for DeltaSph<T> {
    /// A full lattice's summation density (what the walls see, so that fluid and walls start
    /// in balance).
    fn initial_density(&self, lattice_density: f64) -> Option<T> {
        Some(T::from_f64(lattice_density))
    }

    fn follow_sort(&mut self, grid: &CellGrid<T>, fluid: &mut Fluid<T>) {
        grid.permute(&fluid.rho, &mut self.rho_next);
        std::mem::swap(&mut fluid.rho, &mut self.rho_next);
    }

    /// The fluid's density is state; only the walls need theirs.
    fn density(&mut self, ph: &mut Phase<'_, T, K>) {
        ph.wall_density();
    }

    fn pressure(&mut self, ph: &mut Phase<'_, T, K>) {
        ph.tait_pressure();
    }

    fn forces(&mut self, ph: &mut Phase<'_, T, K>) {
        let p = ph.params;
        let c0 = p.resolved_sound_speed();
        self.rate.resize(ph.fluid.len(), T::ZERO);
        // the hydrostatic density difference is gravity's alone: a driving body force (a
        // channel flow) is balanced by viscous stress, not by a density gradient
        let ga = p.ramped_gravity(ph.time);
        let s = p.rest_density / (c0 * c0);
        let diffusion = Diffusion {
            scale: T::from_f64(2.0 * p.density_diffusion * p.h * c0 * ph.mass.to_f64()),
            hydrostatic: vec_from::<T>([s * ga[0], s * ga[1]]),
        };
        ph.force_pass(ForceMode::Continuity(diffusion), &mut self.rate, false);
        if p.particle_shifting > 0.0 {
            self.grad_rho.resize(ph.fluid.len(), T::V::ZERO);
            sph::density_gradient(
                ph.kernel,
                ph.mass,
                &ph.fluid.x,
                &ph.fluid.rho,
                ph.grid,
                &mut self.grad_rho,
            );
        }
    }

    fn advance(
        &mut self,
        ph: &mut Phase<'_, T, K>,
        shifting: Option<Shifting<'_, T>>,
        v_new: &[T::V],
    ) -> Option<u32> {
        sph::advance_density(
            ph.dt,
            &ph.fluid.rho,
            &self.rate,
            shifting.map(|s| (s, &self.grad_rho[..])),
            v_new,
            &ph.fluid.id,
            &mut self.rho_next,
        )
    }

    fn commit(&mut self, fluid: &mut Fluid<T>) {
        std::mem::swap(&mut fluid.rho, &mut self.rho_next);
    }

    fn state(&self, fluid: &Fluid<T>) -> Vec<(&'static str, Vec<f64>)> {
        vec![(
            "densities",
            to_insertion_order(&fluid.id, &fluid.rho, |r| r.to_f64()),
        )]
    }

    fn set_state(
        &mut self,
        fluid: &mut Fluid<T>,
        state: &[(&str, Vec<f64>)],
    ) -> Result<(), SphError> {
        restore_field(
            state,
            "densities",
            &fluid.id,
            &mut fluid.rho,
            |r| r.is_finite() && r > 0.0,
            "positive and finite",
        )
    }

    /// The acoustic coefficient is 0.6, not 1: the density diffusion (an explicit diffusion
    /// with coefficient delta h c0) fails first, measured stable at a Courant number of 0.8
    /// (diverging at 0.9) in the seed's dam break and at 0.6 (erratic from 0.7) in a smaller
    /// one (tests/test_stability.py).
    fn stability_coefficients(&self) -> [f64; 3] {
        [0.6, STABILITY[1], STABILITY[2]]
    }

    fn describe(&self, p: &Params) -> String {
        format!(
            "delta_sph (continuity density with diffusion delta = {}, Tait equation of state, \
             gamma = {}, c0 = {:.4})",
            p.density_diffusion,
            p.gamma,
            p.resolved_sound_speed()
        )
    }

    fn density_phase(&self) -> &'static str {
        "continuity + diffusion"
    }

    fn records_lists(&self) -> bool {
        false
    }
}
