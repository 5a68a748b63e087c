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
use crate::particles::{to_insertion_order, Fluid, FluidView};
use crate::real::{vec_from, Real, Vector};
use crate::sph::{self, Diffusion, ForceMode, Shifting, Viscosity};

/// delta-SPH's per-particle work arrays (grid order); the density itself is the fluid's.
#[derive(Clone, Debug, Default)]
pub struct DeltaSph<T: Real> {
    /// drho/dt of the step in progress.
    rate: Vec<T>,
    /// The next densities: the sorted ones, then the integrated ones, until committed.
    rho_next: Vec<T>,
    /// Density gradients, with particle shifting only.
    grad_rho: Vec<T::V>,
    /// The accelerations the continuity pass computes on its way (not used).
    scratch: Vec<T::V>,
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

    /// The pressure force and viscosity; the density rate follows once the new velocities
    /// are known ([`Method::advance`]).
    fn forces(&mut self, ph: &mut Phase<'_, T, K>) {
        // no wall impedance: the density diffusion over fluid-wall pairs already dissipates
        // (see Phase::force_pass)
        ph.force_pass(
            ForceMode::Pressure {
                wall_impedance: false,
            },
            &mut [],
        );
        if ph.params.particle_shifting > 0.0 {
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

    /// Symplectic in (rho, v) as symplectic Euler is in (x, v): the density rate is summed
    /// with the new velocities v' at the old positions, drho/dt = m0 sum_j v'_ij . grad W_ij
    /// plus D_i(rho), so that rho' = rho + dt drho/dt pairs with v' = v + dt a(rho) as
    /// x' = x + dt v' does. Summing it with the old velocities, as the force pass could, is
    /// forward Euler in (rho, v), which amplifies acoustic modes: measured, the small dam break
    /// at delta = 0.1 then failed at a Courant number of 1.0 (now: stable to 2.0, as WCSPH).
    fn advance(
        &mut self,
        ph: &mut Phase<'_, T, K>,
        shifting: Option<Shifting<'_, T>>,
        v_new: &[T::V],
    ) -> Option<u32> {
        let p = ph.params;
        let c0 = p.resolved_sound_speed();
        let n = ph.fluid.len();
        self.rate.resize(n, T::ZERO);
        self.scratch.resize(n, T::V::ZERO);
        // the hydrostatic density difference is gravity's alone: a driving body force (a
        // channel flow) is balanced by viscous stress, not by a density gradient
        let ga = p.ramped_gravity(ph.time);
        let s = p.rest_density / (c0 * c0);
        let diffusion = Diffusion {
            scale: T::from_f64(2.0 * p.density_diffusion * p.h * c0 * ph.mass.to_f64()),
            hydrostatic: vec_from::<T>([s * ga[0], s * ga[1]]),
        };
        let fluid = FluidView {
            v: v_new,
            ..ph.fluid.view(ph.grid)
        };
        sph::forces(
            ph.kernel,
            ph.mass,
            T::V::ZERO,
            Viscosity::Laminar {
                nu: T::ZERO,
                form: p.viscosity_form,
            },
            ForceMode::Continuity(diffusion),
            fluid,
            ph.walls.view(),
            ph.lists,
            &mut self.scratch,
            &mut self.rate,
            None,
        );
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

    /// WCSPH's, and the explicit-diffusion bound of the density diffusion, an explicit
    /// diffusion with coefficient delta h c0: its number delta c0 dt / h <= 1/4 caps the
    /// Courant number at 0.25 / delta. Measured on the small dam break of
    /// tests/test_stability.py: delta = 0.1 stable to a Courant number of 2.0 and failing at
    /// 2.4 (WCSPH: the same); delta = 0.2 stable to 1.2, failing at 1.6 (0.25 / 0.2 = 1.25).
    fn stability_coefficients(&self, params: &Params) -> [f64; 3] {
        let diffusion = if params.density_diffusion > 0.0 {
            0.25 / params.density_diffusion
        } else {
            f64::INFINITY
        };
        [STABILITY[0].min(diffusion), STABILITY[1], STABILITY[2]]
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
}
