//! The interface every solver implements ([`Method`]) and what its phases see of the world
//! ([`Phase`]), with the pieces several methods share (summation density, the Tait pressure,
//! the force pass) as methods of [`Phase`].

use crate::aabb::Aabb;
use crate::boundary;
use crate::eos::{equation_of_state, Tait};
use crate::error::SphError;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{CellGrid, NeighborLists};
use crate::params::{Params, ViscosityModel, WallModel};
use crate::particles::{Fluid, WallImpedance, WallView, Walls};
use crate::real::{Real, Vector};
use crate::sph::{self, ForceMode, Shifting, Viscosity};
use std::sync::atomic::AtomicU64;

/// The general stability-limit coefficients (acoustic, viscous, force): a Courant number of 1
/// (Courant, Friedrichs & Lewy 1928; 1.0 h / (c0 + |v|)), the explicit diffusion bound
/// nu dt / h^2 <= 1/4 of forward Euler in 2D, and a force step that moves a particle at rest by
/// at most h / 2 (a dt^2 / 2 <= h / 2, so dt <= sqrt(h / a)). A method whose measured limits
/// differ says so in [`Method::stability_coefficients`].
pub const STABILITY: [f64; 3] = [1.0, 0.25, 1.0];

/// What the last step's pressure solve did (DFSPH; zeros for the explicit solvers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverStats {
    /// Iterations of the density solve.
    pub density_iterations: u32,
    /// Iterations of the divergence solve.
    pub divergence_iterations: u32,
    /// Mean relative density error left after the density solve.
    pub density_error: f64,
    /// Whether both solves reached the tolerance.
    pub converged: bool,
}

impl Default for SolverStats {
    fn default() -> Self {
        Self {
            density_iterations: 0,
            divergence_iterations: 0,
            density_error: 0.0,
            converged: true,
        }
    }
}

/// The world's state as a phase sees it: constants, particles, neighbours, accelerations.
pub struct Phase<'a, T: Real, K: Kernel> {
    /// The parameters as given.
    pub params: &'a Params,
    /// The kernel at the world's h.
    pub kernel: &'a SmoothingKernel<T, K>,
    /// Particle mass m0.
    pub mass: T,
    /// The density a particle inside a full lattice at rest sums to (m0 sum_k W(|k| dx)).
    pub lattice_density: f64,
    /// The equation of state.
    pub eos: &'a Tait<T>,
    /// Kinematic viscosity nu.
    pub nu: T,
    /// The time step of this step.
    pub dt: T,
    /// Simulated time at the start of the step.
    pub time: f64,
    /// Body acceleration now (gravity and body force, ramped).
    pub gravity: T::V,
    /// The fluid, in grid order.
    pub fluid: &'a mut Fluid<T>,
    /// The fluid's grid.
    pub grid: &'a CellGrid<T>,
    /// The fluid's bounding box grown by the support radius (unbounded along periodic axes):
    /// where walls can have fluid neighbours. None without fluid.
    pub fluid_reach: Option<Aabb<T>>,
    /// The walls.
    pub walls: &'a mut Walls<T>,
    /// The fluid's Verlet neighbour lists, built with the grid (with `params.neighbor_lists`).
    pub lists: Option<&'a NeighborLists>,
    /// Fluid accelerations of the step in progress, from the force pass until the
    /// integration, which writes the new positions over them (so in [`Method::advance`] it
    /// holds those, not accelerations).
    pub acc: &'a mut Vec<T::V>,
    /// Surface normals (scratch of the surface tension, when on).
    pub normals: &'a mut Vec<T::V>,
    /// Bit t set for each rayon worker t that took part in the last force pass.
    pub threads: &'a AtomicU64,
}

impl<T: Real, K: Kernel> Phase<'_, T, K> {
    /// Summation density of the fluid (over the neighbour lists when the world has them) and
    /// of the walls within reach of it.
    pub fn summation_density(&mut self) {
        sph::density(
            self.kernel,
            self.mass,
            &self.fluid.x,
            self.grid,
            self.walls.view(),
            &mut self.fluid.rho,
            self.lists,
        );
        self.wall_density();
    }

    /// Density phase of the walls within reach of the fluid (the summation wall model).
    pub fn wall_density(&mut self) {
        boundary::update_density(
            self.params.wall_model,
            self.walls,
            self.kernel,
            self.mass,
            &self.fluid.x,
            self.grid,
            self.fluid_reach,
        );
    }

    /// The equation of state for the fluid, then the walls' pressures.
    pub fn tait_pressure(&mut self) {
        equation_of_state(self.eos, &self.fluid.rho, &mut self.fluid.pr);
        self.wall_pressure();
    }

    /// The walls' pressures (and no-slip velocities) for the current fluid.
    pub fn wall_pressure(&mut self) {
        boundary::update_pressure(
            self.params.wall_model,
            self.params.wall_slip,
            self.walls,
            self.kernel,
            self.eos,
            self.fluid.view(self.grid),
            self.fluid_reach,
            self.gravity,
        );
    }

    /// The force pass in `mode`, into `acc` (and the density rate into `rate` with
    /// [`ForceMode::Continuity`]), over the neighbour lists when the world has them.
    pub fn force_pass(&mut self, mode: ForceMode<T>, rate: &mut [T]) {
        // Adami walls' pressure is extrapolated from the fluid's, a force that is not the
        // gradient of an energy: in WCSPH's tank at rest it pumped the kinetic energy from
        // 1.5e-5 to 7e-2 m g H per particle in 10 s. Where the mode asks, their pairs carry
        // the acoustic contact pressure (`WallImpedance`), which dissipates it. Summation
        // walls' pressure is their own state's (conservative); delta-SPH's density diffusion
        // runs over Adami walls' pairs and dissipates there (measured stable without it, and
        // with it the impact case's wall pressure error rose from 0.104 to 0.268: the damper
        // stops the wave that the fluid's compression should). The pass applies it only in
        // a mode that asks for it.
        let adami = self.params.wall_model == WallModel::Adami;
        let impedance = adami.then(|| WallImpedance {
            sound_speed: self.eos.sound_speed(),
            clamp: self.eos.clamp,
        });
        let walls = self.walls.view().map(|w| WallView { impedance, ..w });
        let p = self.params;
        let viscosity = match p.viscosity_model {
            ViscosityModel::Laminar => Viscosity::Laminar {
                nu: self.nu,
                form: p.viscosity_form,
            },
            ViscosityModel::Artificial => Viscosity::Artificial {
                alpha_c_h: T::from_f64(p.artificial_viscosity * p.resolved_sound_speed() * p.h),
            },
        };
        sph::forces(
            self.kernel,
            self.mass,
            self.gravity,
            viscosity,
            mode,
            self.fluid.view(self.grid),
            walls,
            self.lists,
            self.acc,
            rate,
            Some(self.threads),
        );
        if p.surface_tension > 0.0 {
            self.surface_tension();
        }
    }

    /// Adds the surface tension (Akinci et al. 2013) to `acc`: the normals pass, then the
    /// cohesion and curvature pass ([`sph::surface_tension`]).
    fn surface_tension(&mut self) {
        let n = self.fluid.x.len();
        self.normals.resize(n, T::V::ZERO);
        sph::concentration_gradient(
            self.kernel,
            self.mass,
            &self.fluid.x,
            &self.fluid.rho,
            self.grid,
            None,
            self.normals,
        );
        sph::surface_tension::scale_to_normals(self.kernel, self.normals);
        sph::surface_tension::add_surface_tension(
            self.kernel,
            self.mass,
            T::from_f64(self.params.rest_density),
            T::from_f64(self.params.surface_tension),
            &self.fluid.x,
            &self.fluid.rho,
            self.normals,
            self.grid,
            self.acc,
        );
    }
}

/// The one field `name` of a method's carried state, checked to hold a value per fluid particle
/// (n) and each value to pass `valid` (described by `what`), then written, in insertion order,
/// into `slots` (grid order, slot s holding insertion index `id[s]`) with `T::from_f64`.
pub fn restore_field<T: Real>(
    state: &[(&str, Vec<f64>)],
    name: &str,
    id: &[u32],
    slots: &mut [T],
    valid: impl Fn(f64) -> bool,
    what: &str,
) -> Result<(), SphError> {
    let values = match state {
        [(n, v)] if *n == name => v,
        _ => {
            let got: Vec<&str> = state.iter().map(|(n, _)| *n).collect();
            return Err(SphError::invalid(
                "state",
                format!("this solver carries one field, {name:?}; got {got:?}"),
            ));
        }
    };
    if values.len() != id.len() {
        return Err(SphError::invalid(
            "state",
            format!(
                "{name} has {} values for {} fluid particles",
                values.len(),
                id.len()
            ),
        ));
    }
    if let Some(bad) = values.iter().find(|&&v| !valid(v)) {
        return Err(SphError::invalid(
            "state",
            format!("{name} must be {what}, got {bad}"),
        ));
    }
    for (slot, &i) in id.iter().enumerate() {
        slots[slot] = T::from_f64(values[i as usize]);
    }
    Ok(())
}

/// One method's part in a step. Phases 2 and 3 run for the current positions when a step (or
/// a getter) needs them; phase 4 every step; then, once dt is known, the pressure solve; then
/// the integration of the method's own state.
pub trait Method<T: Real, K: Kernel>: Send + Sync {
    /// The density of particles added to the world, for a method whose density is state
    /// (None: the density phase computes it).
    fn initial_density(&self, lattice_density: f64) -> Option<T> {
        let _ = lattice_density;
        None
    }

    /// The per-particle state the method carries moves with the particles when the
    /// neighbour search re-sorts the fluid (`grid` holds the new order).
    fn follow_sort(&mut self, grid: &CellGrid<T>, fluid: &mut Fluid<T>) {
        let _ = (grid, fluid);
    }

    /// Phase 2: the fluid's and the walls' densities.
    fn density(&mut self, ph: &mut Phase<'_, T, K>);

    /// Phase 3: pressures (the equation of state), for the fluid and the walls.
    fn pressure(&mut self, ph: &mut Phase<'_, T, K>);

    /// Phases 4 to 6: body force, pressure force and viscosity into `ph.acc` (and whatever
    /// rates the method integrates).
    fn forces(&mut self, ph: &mut Phase<'_, T, K>);

    /// After the time step is known: an implicit method's pressure accelerations, added to
    /// `ph.acc`. Nothing for the explicit methods.
    fn solve_pressure(&mut self, ph: &mut Phase<'_, T, K>) {
        let _ = ph;
    }

    /// Integrates the method's own state over the step (v_new: the new velocities; `ph.acc`
    /// now holds the new positions, `ph.fluid` still the old state), into scratch that
    /// [`Method::commit`] makes current; returns the smallest insertion index of a particle
    /// whose new state is invalid.
    fn advance(
        &mut self,
        ph: &mut Phase<'_, T, K>,
        shifting: Option<Shifting<'_, T>>,
        v_new: &[T::V],
    ) -> Option<u32> {
        let _ = (ph, shifting, v_new);
        None
    }

    /// Makes the state [`Method::advance`] computed current (the step is committed).
    fn commit(&mut self, fluid: &mut Fluid<T>) {
        let _ = fluid;
    }

    /// The per-particle state carried across steps, by name, in insertion order (for
    /// checkpoints); empty for a method that carries none.
    fn state(&self, fluid: &Fluid<T>) -> Vec<(&'static str, Vec<f64>)> {
        let _ = fluid;
        Vec::new()
    }

    /// Restores [`Method::state`]: every field the method carries, each checked; on error
    /// nothing changes.
    fn set_state(
        &mut self,
        fluid: &mut Fluid<T>,
        state: &[(&str, Vec<f64>)],
    ) -> Result<(), SphError> {
        let _ = fluid;
        match state.first() {
            None => Ok(()),
            Some((name, _)) => Err(SphError::invalid(
                "state",
                format!("this solver carries no state, got {name:?}"),
            )),
        }
    }

    /// What the last step's pressure solve did.
    fn stats(&self) -> SolverStats {
        SolverStats::default()
    }

    /// Stability-limit coefficients (acoustic, viscous, force) of the method, see
    /// `timestep::STABILITY`.
    fn stability_coefficients(&self, params: &Params) -> [f64; 3];

    /// One line for `describe()`: the method and its constants.
    fn describe(&self, params: &Params) -> String;

    /// The density phase's name for `describe()`.
    fn density_phase(&self) -> &'static str {
        "summation"
    }

    /// The pressure phase's description for `describe()`.
    fn pressure_phase(&self, params: &Params) -> &'static str {
        if params.clamp_pressure {
            "equation of state (clamped at p >= 0), pressure force"
        } else {
            "equation of state, pressure force"
        }
    }

    /// How walls get their pressure, for `describe()`.
    fn wall_phase(&self, params: &Params) -> &'static str {
        match params.wall_model {
            WallModel::Summation => "summation",
            WallModel::Adami => "adami",
        }
    }

    /// Whether the method has sound waves (a numerical sound speed bounds its time step).
    fn compressible(&self) -> bool {
        true
    }
}
