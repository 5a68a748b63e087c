//! The [`World`]: particle arrays (structure of arrays), parameters, the step loop and the
//! diagnostics.

use crate::aabb::Aabb;
use crate::boundary::{unbounded_along, wrap, Boundary};
use crate::error::SphError;
use crate::grid::{to_insertion_order, CellGrid};
use crate::kernel::{CubicSpline, Kernel, KernelKind, SmoothingKernel};
use crate::real::{vec_from, vec_to, Real, Vector};
use crate::solver::dfsph;
use crate::solver::wcsph::{
    self, Diffusion, Fault, FluidView, ForceMode, NeighborLists, Tait, ViscosityForm,
};
use crate::solver::Solver;
use crate::stability::{self, Condition, Finding, StepLimits, RECOMMENDED};
use rayon::prelude::*;
use std::ops::Range;

/// DFSPH's density solve runs at least this many iterations per step.
const MIN_DENSITY_ITERATIONS: u32 = 2;

/// Most particles (fluid or boundary) a world holds.
pub const MAX_PARTICLES: usize = 1 << 28;

/// Physical and numerical parameters of a world; units are any consistent set (SI in the
/// docs). [`Params::default`] gives the seed's values.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// Smoothing length h (length); the kernel support radius is 2h. Seed: 0.5.
    pub h: f64,
    /// Initial particle spacing dx (length), which sets the particle mass m0 = rho0 dx^2.
    /// None: dx = h (the seed).
    pub spacing: Option<f64>,
    /// Rest density rho0 (mass / length^2). Seed: 1000.
    pub rest_density: f64,
    /// Body acceleration g (length / time^2). Seed: (0, -9.8).
    pub gravity: [f64; 2],
    /// Kinematic viscosity nu (length^2 / time); 0 turns the viscosity phase off. Seed: 0.08.
    pub viscosity: f64,
    /// Tait exponent gamma. Seed: 7.
    pub gamma: f64,
    /// Numerical sound speed c0 (length / time). None: c0 = |g| / eta (the seed).
    pub sound_speed: Option<f64>,
    /// Allowed relative density variation eta, used only for the default c0. Seed: 0.01.
    pub eta: f64,
    /// Time step dt (time). Seed: 5e-4.
    pub dt: f64,
    /// Box that fluid particles must stay in: (lower corner, upper corner). None: unbounded.
    pub domain: Option<([f64; 2], [f64; 2])>,
    /// Clamp negative pressures to zero (no tension at free surfaces and walls). Default on:
    /// without it the seed's dam break blows up within 0.2 s (free-surface and wall
    /// particles, whose summation density is below rho0, pull fluid through the walls).
    pub clamp_pressure: bool,
    /// Density used in the viscous term of a pair.
    pub viscosity_form: ViscosityForm,
    /// Record each particle's neighbours in the density pass and reuse them in the force pass:
    /// about 12 % faster per step, about 4 bytes more per particle and expected neighbour
    /// (docs/performance.md). Results are bitwise the same either way.
    pub neighbor_lists: bool,
    /// Periodic axes (x, y): the domain's extent along a periodic axis is the period (at least
    /// three support radii); particles leaving one side re-enter at the other and interact
    /// across the seam. Needs `domain`.
    pub periodic: [bool; 2],
    /// An extra body acceleration (length / time^2), e.g. the driving force of a channel flow.
    pub body_force: [f64; 2],
    /// Time (time unit) over which gravity and the body force ramp up linearly from 0; 0: no
    /// ramp.
    pub ramp_time: f64,
    /// How wall particles get their pressure.
    pub wall_model: WallModel,
    /// Whether walls exert viscous (no-slip) stress on the fluid.
    pub wall_slip: WallSlip,
    /// Background pressure p_b added to the equation of state (pressure unit); 0: none.
    pub background_pressure: f64,
    /// Particle shifting coefficient A (Lind et al. 2012): each step particles move by
    /// -A h |v| dt grad C, which keeps their distribution even in strained flows (vortices,
    /// stagnation points). 0: off (the seed). For flows without a free surface.
    pub particle_shifting: f64,
    /// The smoothing kernel; must match the world's kernel type `K`.
    pub kernel: KernelKind,
    /// The pressure solver.
    pub solver: Solver,
    /// Fixed dt, or adaptive from the stability conditions (then `dt` is the largest step).
    pub time_step: TimeStep,
    /// Safety factor of the adaptive time step: dt = dt_safety times the smallest
    /// recommended limit (0.4 h / (c0 + |v|), 0.125 h^2 / nu, 0.25 sqrt(h / |a|)). Default 1.
    pub dt_safety: f64,
    /// Density-diffusion coefficient delta of delta-SPH. Default 0.2, twice Molteni &
    /// Colagrossi's 0.1, measured: at 0.1 the seed's dam break (h = dx, Courant number 0.5)
    /// ends with 75 times the kinetic energy of WCSPH's and the lid-driven cavity (Re 100)
    /// diverges; at 0.2 both run, and the hydrostatic error halves (0.88 % -> 0.44 %).
    pub density_diffusion: f64,
    /// DFSPH: the relative density error tolerated: the density solve corrects each
    /// particle's predicted compression beyond it until their mean is below it (and the
    /// divergence solve the mean density change per step). Default 1e-3 (0.1 %).
    pub density_tolerance: f64,
    /// DFSPH: iterations per solve at most (a solve that does not converge stops there and
    /// the step goes on; [`World::solver_stats`] reports it).
    pub max_iterations: u32,
}

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TimeStep {
    /// The given dt, every step (the seed).
    #[default]
    Fixed,
    /// Each step, dt_safety times the smallest recommended stability limit of the current
    /// state, capped by the given dt.
    Adaptive,
}

impl TimeStep {
    /// "fixed" or "adaptive".
    pub fn name(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::Adaptive => "adaptive",
        }
    }
}

/// What the last step's pressure solve did (DFSPH; zeros for the explicit solvers).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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

/// How wall (boundary) particles get their density and pressure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WallModel {
    /// The seed's: summation density over fluid and wall neighbours, Tait pressure.
    #[default]
    Summation,
    /// Adami, Hu & Adams 2012 ("A generalized wall boundary condition for smoothed particle
    /// hydrodynamics", J. Comput. Phys. 231): wall pressure extrapolated from the fluid,
    /// p_w = (sum_f p_f W_wf + (g - a_w) . sum_f rho_f r_wf W_wf) / sum_f W_wf, density from the
    /// inverse equation of state.
    Adami,
}

/// Tangential condition at walls.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WallSlip {
    /// Viscous stress with the wall's velocity (the seed: the wall particles' own velocity;
    /// with the Adami model: 2 v_wall - v_fluid extrapolated, Adami et al. 2012 eq. 23).
    #[default]
    NoSlip,
    /// No viscous interaction with walls.
    FreeSlip,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            h: 0.5,
            spacing: None,
            rest_density: 1000.0,
            gravity: [0.0, -9.8],
            viscosity: 0.08,
            gamma: 7.0,
            sound_speed: None,
            eta: 0.01,
            dt: 5e-4,
            domain: None,
            clamp_pressure: true,
            viscosity_form: ViscosityForm::Symmetric,
            neighbor_lists: false,
            periodic: [false, false],
            body_force: [0.0, 0.0],
            ramp_time: 0.0,
            wall_model: WallModel::Summation,
            wall_slip: WallSlip::NoSlip,
            background_pressure: 0.0,
            particle_shifting: 0.0,
            kernel: KernelKind::CubicSpline,
            solver: Solver::Wcsph,
            time_step: TimeStep::Fixed,
            dt_safety: 1.0,
            density_diffusion: 0.2,
            density_tolerance: 1e-3,
            max_iterations: 100,
        }
    }
}

fn positive(name: &'static str, x: f64) -> Result<f64, SphError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(SphError::invalid(
            name,
            format!("must be positive and finite, got {x}"),
        ))
    }
}

impl Params {
    /// The spacing dx in use.
    pub fn resolved_spacing(&self) -> f64 {
        self.spacing.unwrap_or(self.h)
    }

    /// The sound speed c0 in use (|g| / eta unless given).
    pub fn resolved_sound_speed(&self) -> f64 {
        self.sound_speed
            .unwrap_or_else(|| self.gravity[0].hypot(self.gravity[1]) / self.eta)
    }

    /// Checks every parameter; the error names the first bad one.
    pub fn validate(&self) -> Result<(), SphError> {
        positive("h", self.h)?;
        if let Some(dx) = self.spacing {
            positive("spacing", dx)?;
        }
        positive("rest_density", self.rest_density)?;
        if !(self.gravity[0].is_finite() && self.gravity[1].is_finite()) {
            return Err(SphError::invalid(
                "gravity",
                format!("must be finite, got {:?}", self.gravity),
            ));
        }
        if !(self.viscosity.is_finite() && self.viscosity >= 0.0) {
            return Err(SphError::invalid(
                "viscosity",
                format!("must be non-negative and finite, got {}", self.viscosity),
            ));
        }
        positive("gamma", self.gamma)?;
        positive("eta", self.eta)?;
        match self.sound_speed {
            Some(c) => {
                positive("sound_speed", c)?;
            }
            None => {
                if self.gravity == [0.0, 0.0] {
                    return Err(SphError::invalid(
                        "sound_speed",
                        "must be given when gravity is zero (the default |g| / eta would be 0)",
                    ));
                }
            }
        }
        positive("dt", self.dt)?;
        if let Some((lo, hi)) = self.domain {
            let ok = lo.iter().chain(&hi).all(|v| v.is_finite()) && lo[0] < hi[0] && lo[1] < hi[1];
            if !ok {
                return Err(SphError::invalid(
                    "domain",
                    format!("must be finite (xmin, ymin, xmax, ymax) with xmin < xmax and ymin < ymax, got {lo:?}, {hi:?}"),
                ));
            }
        }
        for axis in 0..2 {
            if !self.periodic[axis] {
                continue;
            }
            let Some((lo, hi)) = self.domain else {
                return Err(SphError::invalid(
                    "periodic",
                    "needs a domain, whose extent is the period",
                ));
            };
            let support = self.kernel.support() * self.h;
            if hi[axis] - lo[axis] < 3.0 * support {
                return Err(SphError::invalid(
                    "periodic",
                    format!(
                        "the period along {} ({}) must be at least three support radii ({})",
                        ["x", "y"][axis],
                        hi[axis] - lo[axis],
                        3.0 * support
                    ),
                ));
            }
        }
        if !(self.body_force[0].is_finite() && self.body_force[1].is_finite()) {
            return Err(SphError::invalid(
                "body_force",
                format!("must be finite, got {:?}", self.body_force),
            ));
        }
        if !self.background_pressure.is_finite() {
            return Err(SphError::invalid(
                "background_pressure",
                format!("must be finite, got {}", self.background_pressure),
            ));
        }
        if !(self.particle_shifting.is_finite() && self.particle_shifting >= 0.0) {
            return Err(SphError::invalid(
                "particle_shifting",
                format!(
                    "must be non-negative and finite, got {}",
                    self.particle_shifting
                ),
            ));
        }
        if !(self.dt_safety.is_finite() && self.dt_safety > 0.0 && self.dt_safety <= 10.0) {
            return Err(SphError::invalid(
                "dt_safety",
                format!("must be in (0, 10], got {}", self.dt_safety),
            ));
        }
        if !(self.density_diffusion.is_finite() && (0.0..=1.0).contains(&self.density_diffusion)) {
            return Err(SphError::invalid(
                "density_diffusion",
                format!("must be in [0, 1], got {}", self.density_diffusion),
            ));
        }
        if !(self.density_tolerance.is_finite()
            && self.density_tolerance > 0.0
            && self.density_tolerance <= 0.1)
        {
            return Err(SphError::invalid(
                "density_tolerance",
                format!("must be in (0, 0.1], got {}", self.density_tolerance),
            ));
        }
        if !(1..=100_000).contains(&self.max_iterations) {
            return Err(SphError::invalid(
                "max_iterations",
                format!("must be in 1 ..= 100000, got {}", self.max_iterations),
            ));
        }
        if !(self.ramp_time.is_finite() && self.ramp_time >= 0.0) {
            return Err(SphError::invalid(
                "ramp_time",
                format!("must be non-negative and finite, got {}", self.ramp_time),
            ));
        }
        Ok(())
    }

    /// The periodic axes as (lower edge, period), from the domain.
    pub fn periods(&self) -> [Option<(f64, f64)>; 2] {
        let mut out = [None, None];
        if let Some((lo, hi)) = self.domain {
            for (axis, o) in out.iter_mut().enumerate() {
                if self.periodic[axis] {
                    *o = Some((lo[axis], hi[axis] - lo[axis]));
                }
            }
        }
        out
    }

    /// The body acceleration at time t: (gravity + body force), ramped over `ramp_time`.
    pub fn body_acceleration(&self, t: f64) -> [f64; 2] {
        let ramp = if self.ramp_time > 0.0 {
            (t / self.ramp_time).clamp(0.0, 1.0)
        } else {
            1.0
        };
        [
            ramp * (self.gravity[0] + self.body_force[0]),
            ramp * (self.gravity[1] + self.body_force[1]),
        ]
    }
}

/// Fluid particles, structure of arrays, stored in grid order (slot s); `id[s]` is the
/// insertion index of the particle at slot s.
#[derive(Clone, Debug, Default)]
struct Fluid<T: Real> {
    x: Vec<T::V>,
    v: Vec<T::V>,
    rho: Vec<T>,
    /// p / rho^2, what the pressure force sums (pressures are reported as pr rho^2).
    pr: Vec<T>,
    id: Vec<u32>,
    /// Scratch: the reordered positions, then the integrated ones.
    x_new: Vec<T::V>,
}

impl<T: Real> Fluid<T> {
    /// The read-only view the force phases use.
    fn view<'a>(&'a self, grid: &'a CellGrid<T>) -> FluidView<'a, T> {
        FluidView {
            x: &self.x,
            v: &self.v,
            rho: &self.rho,
            pr: &self.pr,
            grid,
        }
    }
}

/// Per-particle scratch of the DFSPH solver (grid order).
#[derive(Clone, Debug, Default)]
struct DfsphState<T: Real> {
    alpha: Vec<T>,
    /// kappa_i / rho_i of the current iteration.
    k: Vec<T>,
    /// Density rates.
    rate: Vec<T>,
    /// The divergence solve's acceleration.
    acc_div: Vec<T::V>,
}

/// A 2D SPH world: fluid particles, fixed boundary particles and the solver state, in
/// precision `T` with kernel `K`.
#[derive(Clone, Debug)]
pub struct World<T: Real, K: Kernel = CubicSpline> {
    params: Params,
    kernel: SmoothingKernel<T, K>,
    mass: T,
    eos: Tait<T>,
    nu: T,
    dt: T,
    domain: Option<Aabb<T>>,
    fluid: Fluid<T>,
    /// Where local coordinates are 0: in f32 the domain's lower corner, else (0, 0).
    /// Positions are stored as x - origin and reported as local + origin, in f64.
    origin: [f64; 2],
    /// The time step of the next (adaptive: the last) step, in f64.
    dt_now: f64,
    /// Density rates of the continuity equation (delta-SPH; empty otherwise), then the new
    /// densities.
    drho: Vec<T>,
    /// DFSPH scratch (empty otherwise).
    dfsph: DfsphState<T>,
    /// What the last step's pressure solve did.
    stats: SolverStats,
    /// Fluid neighbour lists (empty unless `params.neighbor_lists`).
    lists: NeighborLists,
    /// Concentration gradients for particle shifting (empty when off).
    shift: Vec<T::V>,
    /// Density gradients for delta-SPH with shifting (empty otherwise).
    grad_rho: Vec<T::V>,
    /// Fluid accelerations of the step in progress, then the new velocities; between steps,
    /// scratch for reordering (grid order).
    acc: Vec<T::V>,
    grid: CellGrid<T>,
    boundary: Boundary<T>,
    /// Periodic axes: (lower edge, period).
    periods: [Option<(f64, f64)>; 2],
    /// Grid, densities and pressures match the current positions.
    fresh: bool,
    steps: u64,
    time: f64,
    /// Round-off lost from `time` so far (Kahan summation), so that 2000 steps of 5e-4 are
    /// t = 1 and not 0.9999999999999453.
    time_carry: f64,
}

impl<T: Real, K: Kernel> World<T, K> {
    /// An empty world with `params` (checked).
    pub fn new(params: Params) -> Result<Self, SphError> {
        params.validate()?;
        if params.kernel.name() != K::NAME {
            return Err(SphError::invalid(
                "kernel",
                format!(
                    "the parameters ask for {} but this world is built with {}",
                    params.kernel.name(),
                    K::NAME
                ),
            ));
        }
        let dx = params.resolved_spacing();
        let c0 = params.resolved_sound_speed();
        let kernel = SmoothingKernel::<T, K>::new(params.h);
        let mass = params.rest_density * dx * dx;
        let eos = Tait::with_background(
            params.rest_density,
            c0,
            params.gamma,
            params.clamp_pressure,
            params.background_pressure,
        );
        // every constant must be representable in T: finite, and non-zero unless it is zero
        let representable = |x: f64| {
            let t = T::from_f64(x);
            t.is_finite() && (x == 0.0 || t != T::ZERO)
        };
        for (name, value) in [
            ("sound_speed", params.rest_density * c0 * c0 / params.gamma),
            ("spacing", mass),
            ("h", K::NORM_2D / (params.h * params.h * params.h)),
            ("dt", params.dt),
            ("gravity", params.gravity[0]),
            ("gravity", params.gravity[1]),
            ("viscosity", params.viscosity),
            ("body_force", params.body_force[0]),
            ("body_force", params.body_force[1]),
            // rho^2 appears in the pressure force; leave room for 1000-fold compression
            ("rest_density", (1e3 * params.rest_density).powi(2)),
        ] {
            if !representable(value) {
                return Err(SphError::invalid(
                    name,
                    format!(
                        "gives a value ({value:e}) that precision {} cannot represent",
                        T::NAME
                    ),
                ));
            }
        }
        let support = kernel.support();
        // f32 positions are stored relative to the domain's lower corner, so that precision
        // is spent on the scene and not on its offset (24 bits at 1e6 from 0 would resolve
        // only 0.06). f64 keeps absolute coordinates: 53 bits resolve 1e-10 at 1e6, and
        // positions then come back bitwise as given (and checkpoints resume bitwise).
        let origin = match params.domain {
            Some((lo, _)) if T::NAME == "f32" => lo,
            _ => [0.0, 0.0],
        };
        let mut periods = params.periods();
        for (axis, p) in periods.iter_mut().enumerate() {
            if let Some((lo, _)) = p {
                *lo -= origin[axis];
            }
        }
        let mut grid = CellGrid::new(support);
        for (axis, p) in periods.iter().enumerate() {
            if let Some((lo, period)) = p {
                grid.set_periodic(axis, *lo, *period);
            }
        }
        let boundary = Boundary::new(
            support,
            periods,
            params.wall_model,
            params.wall_slip,
            T::from_f64(params.rest_density),
        );
        Ok(Self {
            kernel,
            mass: T::from_f64(mass),
            eos,
            nu: T::from_f64(params.viscosity),
            dt: T::from_f64(params.dt),
            dt_now: params.dt,
            drho: Vec::new(),
            dfsph: DfsphState::default(),
            stats: SolverStats {
                converged: true,
                ..SolverStats::default()
            },
            domain: params
                .domain
                .map(|(lo, hi)| Aabb::new(local::<T>(lo, origin), local::<T>(hi, origin))),
            origin,
            fluid: Fluid::default(),
            acc: Vec::new(),
            shift: Vec::new(),
            grad_rho: Vec::new(),
            lists: NeighborLists::default(),
            grid,
            boundary,
            periods,
            fresh: false,
            steps: 0,
            time: 0.0,
            time_carry: 0.0,
            params,
        })
    }

    /// `p` in local coordinates.
    fn local(&self, p: [f64; 2]) -> T::V {
        local::<T>(p, self.origin)
    }

    /// Local `x` in global coordinates (f64).
    fn global(&self, x: T::V) -> [f64; 2] {
        let l = vec_to::<T>(x);
        [l[0] + self.origin[0], l[1] + self.origin[1]]
    }

    /// Checks that `points` (positions, in local coordinates, or velocities) are finite,
    /// representable and (with `in_domain`) inside the domain.
    fn check_points(
        &self,
        name: &'static str,
        points: &[[f64; 2]],
        is_position: bool,
        in_domain: bool,
    ) -> Result<(), SphError> {
        for (k, p) in points.iter().enumerate() {
            let q = if is_position {
                self.local(*p)
            } else {
                vec_from::<T>(*p)
            };
            if !(p[0].is_finite() && p[1].is_finite() && q.is_finite()) {
                return Err(SphError::invalid(
                    name,
                    format!("row {k} is not finite in precision {}: {p:?}", T::NAME),
                ));
            }
            if in_domain {
                if let Some(d) = self.domain.filter(|d| !d.contains(q)) {
                    return Err(SphError::invalid(
                        name,
                        format!(
                            "row {k} = {p:?} is outside the domain {:?} .. {:?}",
                            self.global(d.lo),
                            self.global(d.hi)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Adds fluid particles at `positions` with `velocities` (None: at rest). Returns their
    /// insertion indices. On error nothing is added.
    pub fn add_fluid(
        &mut self,
        positions: &[[f64; 2]],
        velocities: Option<&[[f64; 2]]>,
    ) -> Result<Range<usize>, SphError> {
        if let Some(v) = velocities {
            if v.len() != positions.len() {
                return Err(SphError::invalid(
                    "velocities",
                    format!("has {} rows but positions has {}", v.len(), positions.len()),
                ));
            }
        }
        if self.n_fluid() + positions.len() > MAX_PARTICLES {
            return Err(SphError::invalid(
                "positions",
                format!("a world holds at most {MAX_PARTICLES} fluid particles"),
            ));
        }
        self.check_points("positions", positions, true, true)?;
        if let Some(v) = velocities {
            self.check_points("velocities", v, false, false)?;
        }
        let n0 = self.n_fluid();
        let n = n0 + positions.len();
        let rho_new = if self.params.solver.evolves_density() {
            T::from_f64(self.lattice_density())
        } else {
            T::ZERO
        };
        let (periods, origin) = (self.periods, self.origin);
        let f = &mut self.fluid;
        f.x.extend(
            positions
                .iter()
                .map(|&p| wrap::<T>(local::<T>(p, origin), &periods)),
        );
        match velocities {
            Some(v) => f.v.extend(v.iter().map(|&p| vec_from::<T>(p))),
            None => f.v.resize(n, T::V::ZERO),
        }
        f.id.extend(n0 as u32..n as u32);
        self.boundary.fit_grid(n);
        // an evolved density starts at the density summation gives inside a full lattice
        // (what the walls see, so that fluid and walls start in balance); a summed one is
        // recomputed

        f.rho.resize(n, rho_new);
        f.pr.resize(n, T::ZERO);
        self.acc.resize(n, T::V::ZERO);
        self.fresh = false;
        Ok(n0..n)
    }

    /// Adds wall particles at rest at `positions`. Returns their insertion indices. On error
    /// nothing is added. Wall particles may lie outside the domain.
    pub fn add_boundary(&mut self, positions: &[[f64; 2]]) -> Result<Range<usize>, SphError> {
        self.add_wall(positions, [0.0, 0.0], false)
    }

    /// Adds wall particles at `positions` with velocity `velocity`: with `moving`, they move at
    /// that velocity (a translating wall); otherwise they stay in place and the velocity only
    /// enters the viscous term (a lid, a sliding plate). Returns their insertion indices; on
    /// error nothing is added.
    pub fn add_wall(
        &mut self,
        positions: &[[f64; 2]],
        velocity: [f64; 2],
        moving: bool,
    ) -> Result<Range<usize>, SphError> {
        let n = positions.len();
        self.add_walls(positions, &vec![velocity; n], &vec![moving; n])
    }

    /// Adds wall particles with a velocity and a moving flag each (see
    /// [`World::add_wall`]). On error nothing is added.
    pub fn add_walls(
        &mut self,
        positions: &[[f64; 2]],
        velocities: &[[f64; 2]],
        moving: &[bool],
    ) -> Result<Range<usize>, SphError> {
        if velocities.len() != positions.len() || moving.len() != positions.len() {
            return Err(SphError::invalid(
                "velocity",
                format!(
                    "needs one velocity and one moving flag per position ({} positions, {} velocities, {} flags)",
                    positions.len(),
                    velocities.len(),
                    moving.len()
                ),
            ));
        }
        self.check_points("velocity", velocities, false, false)?;
        if self.n_boundary() + positions.len() > MAX_PARTICLES {
            return Err(SphError::invalid(
                "positions",
                format!("a world holds at most {MAX_PARTICLES} boundary particles"),
            ));
        }
        self.check_points("positions", positions, true, false)?;
        let n0 = self.n_boundary();
        if !positions.is_empty() {
            let (periods, origin) = (self.periods, self.origin);
            let pts: Vec<T::V> = positions
                .iter()
                .map(|&p| wrap::<T>(local::<T>(p, origin), &periods))
                .collect();
            let vel: Vec<T::V> = velocities.iter().map(|&v| vec_from::<T>(v)).collect();
            self.boundary.extend(
                &pts,
                &vel,
                moving,
                &self.kernel,
                self.mass,
                &self.eos,
                self.fluid.x.len(),
            );
            self.fresh = false;
        }
        Ok(n0..self.n_boundary())
    }

    /// Whether each wall particle moves, in insertion order.
    pub fn boundary_moving(&self) -> Vec<bool> {
        self.boundary.moving()
    }

    /// Sets the step count, the simulated time and the round-off carried in the time sum
    /// ([`World::time_carry`]; 0 for a fresh clock), as when restoring a checkpoint.
    pub fn set_clock(&mut self, steps: u64, time: f64, carry: f64) -> Result<(), SphError> {
        for (name, x) in [("time", time), ("carry", carry)] {
            if !x.is_finite() {
                return Err(SphError::invalid(name, format!("must be finite, got {x}")));
            }
        }
        self.steps = steps;
        self.time = time;
        self.time_carry = carry;
        Ok(())
    }

    /// The round-off the compensated time sum carries to the next step (for checkpoints: a
    /// resumed clock then ticks bitwise as the original).
    pub fn time_carry(&self) -> f64 {
        self.time_carry
    }

    /// Sets the prescribed velocity of the wall particles with insertion indices `ids` (all when
    /// None). Moving walls then move at it; walls in place show it to the viscous term. On error
    /// (an index out of range, a non-finite velocity) nothing changes.
    pub fn set_wall_velocity(
        &mut self,
        ids: Option<&[usize]>,
        velocity: [f64; 2],
    ) -> Result<(), SphError> {
        self.check_points("velocity", &[velocity], false, false)?;
        if let Some(bad) = ids.and_then(|ids| ids.iter().find(|&&i| i >= self.n_boundary())) {
            return Err(SphError::invalid(
                "indices",
                format!(
                    "{bad} is not a boundary particle (there are {})",
                    self.n_boundary()
                ),
            ));
        }
        self.boundary.set_velocity(ids, vec_from::<T>(velocity));
        self.fresh = false;
        Ok(())
    }

    /// Advances one time step, in the seed's order: neighbours, density, equation of state,
    /// then body force, pressure force and viscosity (one fused pass), symplectic Euler. On a
    /// blow-up the world keeps its state from before the step and the error names the step and
    /// the particle.
    pub fn step(&mut self) -> Result<(), SphError> {
        self.step_capped(f64::INFINITY)
    }

    /// One step of at most `cap` (adaptive time stepping; a fixed step ignores it).
    fn step_capped(&mut self, cap: f64) -> Result<(), SphError> {
        self.refresh();
        self.compute_forces();
        if self.params.time_step == TimeStep::Adaptive {
            self.choose_dt(cap)?;
        }
        if self.params.solver == Solver::Dfsph {
            self.pressure_solve();
        }
        self.integrate()
    }

    /// One step of at most `cap` time (adaptive time stepping; a fixed step ignores it).
    pub fn step_capped_public(&mut self, cap: f64) -> Result<(), SphError> {
        self.step_capped(cap)
    }

    /// Replaces the fluid densities (insertion order) of a world whose density is state
    /// (delta-SPH), as when restoring a checkpoint. On error nothing changes.
    pub fn set_densities(&mut self, values: &[f64]) -> Result<(), SphError> {
        if !self.density_is_state() {
            return Err(SphError::invalid(
                "densities",
                format!(
                    "solver {:?} computes densities from positions; only delta_sph keeps them as state",
                    self.params.solver.name()
                ),
            ));
        }
        if values.len() != self.n_fluid() {
            return Err(SphError::invalid(
                "densities",
                format!(
                    "has {} values for {} fluid particles",
                    values.len(),
                    self.n_fluid()
                ),
            ));
        }
        if let Some(bad) = values.iter().find(|&&r| !(r.is_finite() && r > 0.0)) {
            return Err(SphError::invalid(
                "densities",
                format!("must be positive and finite, got {bad}"),
            ));
        }
        for (slot, &id) in self.fluid.id.iter().enumerate() {
            self.fluid.rho[slot] = T::from_f64(values[id as usize]);
        }
        self.fresh = false;
        Ok(())
    }

    /// The summation density of a particle inside a full square lattice of spacing dx,
    /// m0 sum W(|k| dx) over integer offsets k: rho0 up to the kernel's lattice error (0.09 %
    /// for the cubic spline at h = dx). Delta-SPH starts its fluid at this density.
    pub fn lattice_density(&self) -> f64 {
        let dx = self.params.resolved_spacing();
        let kernel = SmoothingKernel::<f64, K>::new(self.params.h);
        let reach = (self.support_radius() / dx).ceil() as i64;
        let mut sum = 0.0;
        for a in -reach..=reach {
            for b in -reach..=reach {
                sum += kernel.w(dx * ((a * a + b * b) as f64).sqrt());
            }
        }
        self.mass.to_f64() * sum
    }

    /// DFSPH's state carried from step to step (for checkpoints): the last step's stiffness
    /// k = p / rho^2 per particle, in insertion order, which warm-starts the next solve.
    pub fn dfsph_state(&self) -> Vec<f64> {
        to_insertion_order(&self.fluid.id, &self.fluid.pr, |r| r.to_f64())
    }

    /// Restores [`World::dfsph_state`]. On error nothing changes.
    pub fn set_dfsph_state(&mut self, k: &[f64]) -> Result<(), SphError> {
        if self.params.solver != Solver::Dfsph {
            return Err(SphError::invalid(
                "state",
                "only a dfsph world has a DFSPH state",
            ));
        }
        if k.len() != self.n_fluid() {
            return Err(SphError::invalid(
                "state",
                format!(
                    "has {} values for {} fluid particles",
                    k.len(),
                    self.n_fluid()
                ),
            ));
        }
        if !k.iter().all(|v| v.is_finite()) {
            return Err(SphError::invalid("state", "must be finite"));
        }
        for (slot, &id) in self.fluid.id.iter().enumerate() {
            self.fluid.pr[slot] = T::from_f64(k[id as usize]);
        }
        Ok(())
    }

    /// "f64" or "f32".
    pub fn precision(&self) -> &'static str {
        T::NAME
    }

    /// Steps until the clock reaches `t_end`. A fixed step takes round((t_end - t) / dt)
    /// steps; an adaptive one shortens its last step to land on t_end. Returns the steps taken.
    pub fn step_until(&mut self, t_end: f64) -> Result<u64, SphError> {
        if !t_end.is_finite() {
            return Err(SphError::invalid(
                "time",
                format!("must be finite, got {t_end}"),
            ));
        }
        let start = self.steps;
        match self.params.time_step {
            TimeStep::Fixed => {
                let n = ((t_end - self.time) / self.params.dt).round().max(0.0) as u64;
                self.step_n(n)?;
            }
            TimeStep::Adaptive => {
                while t_end - self.time > 1e-9 * self.params.dt {
                    self.step_capped(t_end - self.time)?;
                }
            }
        }
        Ok(self.steps - start)
    }

    /// The stability limits of the current state: max speed, max acceleration (from a force
    /// pass; DFSPH: the non-pressure forces), sound speed and viscosity.
    pub fn step_limits(&mut self) -> StepLimits {
        self.refresh();
        self.compute_forces();
        self.current_limits()
    }

    /// Limits from the accelerations in `acc` (after [`World::compute_forces`]).
    fn current_limits(&self) -> StepLimits {
        // the flow to come: at least the free-fall speed of the fluid's height along g, so
        // that a fluid at rest is not given a step only its first moments could take (DFSPH
        // at rest would otherwise be bound by the force condition alone)
        let max_speed = stability::max_norm::<T>(&self.fluid.v).max(self.free_fall_speed());
        let c0 = if self.params.solver.compressible() {
            self.params.resolved_sound_speed()
        } else {
            0.0
        };
        StepLimits {
            h: self.params.h,
            signal_speed: c0 + max_speed,
            viscosity: self.params.viscosity,
            max_speed,
            // DFSPH: the non-pressure forces (its pressure acceleration needs dt to be known;
            // taking the last step's instead was measured worse: dam break front 0.05 a ->
            // 0.62 a at 15 particles per width, from steps half as long)
            max_acceleration: stability::max_norm::<T>(&self.acc),
        }
    }

    /// The adaptive time step for this step: dt_safety times the smallest recommended limit,
    /// capped by params.dt and `cap`.
    fn choose_dt(&mut self, cap: f64) -> Result<(), SphError> {
        let limits = self.current_limits();
        let (limit, condition) = limits.binding(&RECOMMENDED);
        let dt = (self.params.dt_safety * limit).min(self.params.dt);
        if dt.is_nan() || dt < 1e-6 * self.params.dt {
            // the particle at fault: the fastest (cfl) or the most accelerated (force)
            let field = match condition {
                Condition::Acoustic => &self.fluid.v,
                _ => &self.acc,
            };
            let slot = (0..field.len())
                .max_by(|&a, &b| {
                    let (x, y) = (field[a].length_squared(), field[b].length_squared());
                    x.partial_cmp(&y).unwrap_or(std::cmp::Ordering::Less)
                })
                .unwrap_or(0);
            return Err(SphError::Divergence {
                step: self.steps + 1,
                time: self.time,
                particle: self.fluid.id.get(slot).map_or(0, |&i| i as usize),
                reason: match condition {
                    Condition::Force => "drove the time step below 1e-6 dt (force condition: an acceleration exploded)",
                    Condition::Acoustic => "drove the time step below 1e-6 dt (cfl condition: a velocity exploded)",
                    Condition::Viscous => "drove the time step below 1e-6 dt (viscous condition)",
                },
            });
        }
        let dt = dt.min(cap);
        self.dt_now = dt;
        self.dt = T::from_f64(dt);
        Ok(())
    }

    /// DFSPH's two solves (module [`dfsph`]): the divergence solve on the velocities at the
    /// start of the step, then the density solve on the predicted ones; both add their
    /// pressure acceleration to `acc` (which holds the non-pressure forces). The density
    /// solve's accumulated stiffness is the reported pressure.
    fn pressure_solve(&mut self) {
        let n = self.fluid.x.len();
        // incompressible means "at the density a full lattice sums to": rho0 itself is off
        // by the kernel's lattice error (cubic spline: +0.34 % at h = 1.5 dx, +0.09 % at
        // h = dx), which a closed box could never reach, so the solve would push forever
        let rho0 = T::from_f64(self.lattice_density());
        let tol = self.params.density_tolerance;
        let max_it = self.params.max_iterations;
        // the density solve corrects only what exceeds the tolerance: a sheared lattice's
        // summation density wanders by ~0.1 % with no compression at all, and fighting that
        // with kappa ~ 1 / dt^2 drove spurious flow in the channel cases (measured: Poiseuille
        // 51 % -> 12 % error at 10 rows, adaptive dt)
        let target = rho0 * T::from_f64(1.0 + tol);
        let dt = self.dt;
        let st = &mut self.dfsph;
        st.k.resize(n, T::ZERO);
        st.rate.resize(n, T::ZERO);
        st.acc_div.clear();
        st.acc_div.resize(n, T::V::ZERO);
        let f = &mut self.fluid;
        let bview = self.boundary.view();
        let mut stats = SolverStats {
            converged: true,
            ..SolverStats::default()
        };
        // divergence solve: Drho/Dt -> 0 for v + dt acc_div
        loop {
            dfsph::density_rate(
                &self.kernel,
                self.mass,
                &f.x,
                &f.v,
                &st.acc_div,
                dt,
                &self.grid,
                bview,
                &mut st.rate,
            );
            let err = dfsph::divergence_stiffness(rho0, dt, &f.rho, &st.alpha, &st.rate, &mut st.k);
            if err <= tol {
                break;
            }
            if stats.divergence_iterations >= max_it {
                stats.converged = false;
                break;
            }
            dfsph::add_pressure_acceleration(
                &self.kernel,
                self.mass,
                &f.x,
                &st.k,
                &self.grid,
                bview,
                &mut st.acc_div,
            );
            stats.divergence_iterations += 1;
        }
        if stats.divergence_iterations > 0 {
            self.acc
                .par_iter_mut()
                .zip(st.acc_div.par_iter())
                .with_min_len(1024)
                .for_each(|(a, &d)| *a += d);
        }
        // density solve: rho + dt Drho/Dt -> rho0 for v + dt acc, warm-started from the last
        // step's pressure (kept in pr, which moves with the particles)
        f.pr.resize(n, T::ZERO);
        let half = T::from_f64(0.5);
        f.pr.par_iter_mut()
            .with_min_len(1024)
            .for_each(|p| *p *= half);
        if f.pr.iter().any(|&p| p != T::ZERO) {
            dfsph::add_pressure_acceleration(
                &self.kernel,
                self.mass,
                &f.x,
                &f.pr,
                &self.grid,
                bview,
                &mut self.acc,
            );
        }
        let mut last_err = f64::INFINITY;
        loop {
            dfsph::density_rate(
                &self.kernel,
                self.mass,
                &f.x,
                &f.v,
                &self.acc,
                dt,
                &self.grid,
                bview,
                &mut st.rate,
            );
            let err = dfsph::density_stiffness(
                rho0, target, dt, &f.rho, &st.alpha, &st.rate, &mut st.k, &mut f.pr,
            );
            stats.density_error = err;
            // stagnation: an error the pressure cannot remove (the summation density of a
            // sheared lattice varies by ~0.1 % with no compression at all) would otherwise
            // build pressure for max_iterations and wreck the flow
            let stalled = err > 0.99 * last_err;
            last_err = err;
            // at least MIN_DENSITY_ITERATIONS (Bender & Koschier 2017, Algorithm 3): with none
            // whenever the mean error is under the tolerance, a resting column gets no
            // pressure for a few steps, sinks, and is kicked up again (measured)
            let min_done = stats.density_iterations >= MIN_DENSITY_ITERATIONS;
            let stop = min_done && (err <= tol || stalled) || stats.density_iterations >= max_it;
            if stop {
                stats.converged &= err <= tol;
                // the correction just computed is not applied: take it back out of pr
                f.pr.par_iter_mut()
                    .zip(st.k.par_iter())
                    .with_min_len(1024)
                    .for_each(|(p, &k)| *p -= k);
                break;
            }
            dfsph::add_pressure_acceleration(
                &self.kernel,
                self.mass,
                &f.x,
                &st.k,
                &self.grid,
                bview,
                &mut self.acc,
            );
            stats.density_iterations += 1;
        }
        self.stats = stats;
    }

    /// Pre-flight checks of the current state: fluid particles closer than half the spacing
    /// (or coincident), fluid inside walls (within half a spacing of a wall particle), and a
    /// fixed dt above a stability limit (naming the binding condition and the largest safe
    /// dt). Empty when all is well.
    pub fn preflight(&mut self) -> Vec<Finding> {
        self.refresh();
        let mut out = stability::check_particles(
            &self.fluid.x,
            &self.fluid.id,
            &self.grid,
            &self.boundary,
            self.params.resolved_spacing(),
        );
        // the kernel must sum a full lattice to about rho0 at this h / dx
        let lattice = self.lattice_density() / self.params.rest_density - 1.0;
        if lattice.abs() > 0.01 {
            out.push(Finding {
                code: "kernel_resolution",
                message: format!(
                    "kernel {} at h = {:.3} dx sums a full lattice to {:+.2} % of rest_density \
                     (the fluid starts that far from rest; more than 1 % makes violent \
                     starts); use a larger h / spacing (wendland_c2: h >= 1.5 dx)",
                    K::NAME,
                    self.params.h / self.params.resolved_spacing(),
                    100.0 * lattice
                ),
            });
        }
        if !out.iter().any(|f| f.code == "fluid_in_wall") {
            out.extend(self.fluid_inside_walls());
        }
        if self.params.time_step == TimeStep::Adaptive {
            let coef = stability::stability_coefficients(self.params.solver);
            let over: Vec<&str> = [Condition::Acoustic, Condition::Viscous, Condition::Force]
                .into_iter()
                .filter(|&c| {
                    self.params.dt_safety * RECOMMENDED[c as usize] > coef[c as usize] * 1.000001
                })
                .map(|c| c.name())
                .collect();
            if !over.is_empty() {
                out.push(Finding {
                    code: "dt_above_limit",
                    message: format!(
                        "dt_safety = {} puts the adaptive step above the {} stability limit of \
                         solver {} (the recommended coefficients 0.4, 0.125, 0.25 times \
                         dt_safety against {:?}); use dt_safety <= {:.3}",
                        self.params.dt_safety,
                        over.join(" and "),
                        self.params.solver.name(),
                        coef,
                        (0..3)
                            .map(|k| coef[k] / RECOMMENDED[k])
                            .fold(f64::INFINITY, f64::min)
                    ),
                });
            }
        }
        if self.params.time_step == TimeStep::Fixed && !self.fluid.x.is_empty() {
            let limits = self.step_limits();
            let coef = stability::stability_coefficients(self.params.solver);
            let (limit, condition) = limits.binding(&coef);
            if self.params.dt > limit {
                let (recommended, _) = limits.binding(&RECOMMENDED);
                // printed to 4 digits, rounded down: the suggestion must itself pass
                let (limit, recommended) = (floor_digits(limit, 4), floor_digits(recommended, 4));
                out.push(Finding {
                    code: "dt_above_limit",
                    message: format!(
                        "dt = {:e} is above the {} stability limit of solver {} ({limit:.3e} = \
                         {} x {}, with |v|max = {:.4}, at least the free-fall speed \
                         sqrt(2 |g| H) of the fluid's height); the largest safe dt is about \
                         {limit:.3e}, the recommended one {recommended:.3e}; or pass \
                         time_step=\"adaptive\"",
                        self.params.dt,
                        condition.name(),
                        self.params.solver.name(),
                        coef[condition as usize],
                        describe_condition(condition, &limits),
                        limits.max_speed,
                    ),
                });
            }
        }
        out
    }

    /// Fluid particles inside walls: more than half of their summation density from wall
    /// particles (a particle on a wall's face gets about a quarter; one among wall particles,
    /// at any offset, nearly all), reported with the count and the deepest one.
    fn fluid_inside_walls(&self) -> Option<Finding> {
        let b = self.boundary.view()?;
        let r2 = self.kernel.support_sq();
        let half = 0.5 * self.lattice_density();
        let (count, worst) = (0..self.fluid.x.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|i| {
                let xi = self.fluid.x[i];
                let mut sum = T::ZERO;
                if b.near(xi) {
                    wcsph::for_each_neighbor_any(b.grid, b.x, xi, r2, |_, _, d2| {
                        sum += self.kernel.w(d2.sqrt());
                    });
                }
                let share = (self.mass * sum).to_f64();
                if share > half {
                    (1usize, (share, self.fluid.id[i]))
                } else {
                    (0, (0.0, u32::MAX))
                }
            })
            .reduce(
                || (0, (0.0, u32::MAX)),
                |a, b| {
                    let w = if (b.1 .0, std::cmp::Reverse(b.1 .1))
                        > (a.1 .0, std::cmp::Reverse(a.1 .1))
                    {
                        b.1
                    } else {
                        a.1
                    };
                    (a.0 + b.0, w)
                },
            );
        (count > 0).then(|| Finding {
            code: "fluid_in_wall",
            message: format!(
                "{count} fluid particle(s) are inside a wall: more than half of their density \
                 comes from wall particles; the deepest, fluid {}, has {:.0} % of a full \
                 lattice's density from walls. Leave about dx between fluid and walls",
                worst.1,
                100.0 * worst.0 / self.lattice_density()
            ),
        })
    }

    /// sqrt(2 |g| H), H the fluid's extent along the body acceleration (0 without either).
    fn free_fall_speed(&self) -> f64 {
        let g = self.params.body_acceleration(f64::INFINITY);
        let gn = g[0].hypot(g[1]);
        if gn == 0.0 || self.fluid.x.is_empty() {
            return 0.0;
        }
        let (lo, hi) = self
            .fluid
            .x
            .par_iter()
            .map(|x| {
                let p = vec_to::<T>(*x);
                let d = -(p[0] * g[0] + p[1] * g[1]) / gn;
                (d, d)
            })
            .reduce(
                || (f64::INFINITY, f64::NEG_INFINITY),
                |a, b| (a.0.min(b.0), a.1.max(b.1)),
            );
        (2.0 * gn * (hi - lo)).sqrt()
    }

    /// A description of the world: solver, kernel, precision, the phases that run and those
    /// that are off, walls, and the time-step limits of the current state with the binding one.
    pub fn describe(&mut self) -> String {
        let p = self.params.clone();
        let dx = p.resolved_spacing();
        let support = self.support_radius();
        // lattice points strictly inside the support (the kernel is 0 on its edge)
        let reach = (support / dx).ceil() as i64;
        let neighbours = (-reach..=reach)
            .flat_map(|a| (-reach..=reach).map(move |b| (a, b)))
            .filter(|&(a, b)| (a, b) != (0, 0) && ((a * a + b * b) as f64).sqrt() * dx < support)
            .count();
        let mut out = String::new();
        let mut line = |s: String| {
            out.push_str(&s);
            out.push('\n');
        };
        line(format!(
            "SphWorld: {} fluid and {} wall particles, precision {}",
            self.n_fluid(),
            self.n_boundary(),
            T::NAME
        ));
        line(format!(
            "solver: {}",
            match p.solver {
                Solver::Wcsph => format!(
                    "wcsph (summation density, Tait equation of state, gamma = {}, c0 = {:.4})",
                    p.gamma,
                    p.resolved_sound_speed()
                ),
                Solver::DeltaSph => format!(
                    "delta_sph (continuity density with diffusion delta = {}, Tait equation of \
                     state, gamma = {}, c0 = {:.4})",
                    p.density_diffusion,
                    p.gamma,
                    p.resolved_sound_speed()
                ),
                Solver::Dfsph => format!(
                    "dfsph (implicit, incompressible: density and divergence solves to a mean \
                     density error of {}, at most {} iterations each)",
                    p.density_tolerance, p.max_iterations
                ),
            }
        ));
        line(format!(
            "kernel: {}, h = {}, support {} ({} h), spacing dx = {} ({} neighbours on the lattice)",
            K::NAME,
            p.h,
            support,
            K::SUPPORT,
            dx,
            neighbours
        ));
        let on_off = |b: bool| if b { "on" } else { "off" };
        let g = p.body_acceleration(f64::INFINITY);
        line(format!(
            "phases: neighbours (cell grid{}), density ({}), {}, body force g = ({}, {}){}, \
             viscosity {}, particle shifting {}, integration (symplectic Euler)",
            if p.neighbor_lists {
                ", neighbour lists"
            } else {
                ""
            },
            match p.solver {
                Solver::DeltaSph => "continuity + diffusion",
                _ => "summation",
            },
            match p.solver {
                Solver::Dfsph => "pressure solve",
                _ =>
                    if p.clamp_pressure {
                        "equation of state (clamped at p >= 0), pressure force"
                    } else {
                        "equation of state, pressure force"
                    },
            },
            g[0],
            g[1],
            if p.ramp_time > 0.0 {
                format!(" ramped over {}", p.ramp_time)
            } else {
                String::new()
            },
            if p.viscosity > 0.0 {
                format!(
                    "nu = {} ({})",
                    p.viscosity,
                    match p.viscosity_form {
                        ViscosityForm::Symmetric => "symmetric",
                        ViscosityForm::Seed => "seed",
                    }
                )
            } else {
                "off".to_string()
            },
            if p.particle_shifting > 0.0 {
                format!("A = {}", p.particle_shifting)
            } else {
                "off".to_string()
            },
        ));
        line(format!(
            "walls: {}",
            if self.n_boundary() == 0 {
                "none".to_string()
            } else {
                format!(
                    "{} particles ({} moving), {} model, {}",
                    self.n_boundary(),
                    self.boundary.n_moving(),
                    match (p.wall_model, p.solver) {
                        (WallModel::Summation, Solver::Dfsph) => "mirrored-pressure",
                        (WallModel::Adami, Solver::Dfsph) => "mirrored-pressure, adami velocity",
                        (WallModel::Summation, _) => "summation",
                        (WallModel::Adami, _) => "adami",
                    },
                    match p.wall_slip {
                        WallSlip::NoSlip => "no-slip",
                        WallSlip::FreeSlip => "free-slip",
                    }
                )
            }
        ));
        line(format!(
            "domain: {}; periodic: x {}, y {}",
            match p.domain {
                Some((lo, hi)) => format!("({}, {}) .. ({}, {})", lo[0], lo[1], hi[0], hi[1]),
                None => "unbounded".to_string(),
            },
            on_off(p.periodic[0]),
            on_off(p.periodic[1])
        ));
        line(match p.time_step {
            TimeStep::Fixed => format!("time step: fixed, dt = {:e}", p.dt),
            TimeStep::Adaptive => format!(
                "time step: adaptive, {} x the smallest recommended limit, at most {:e} (last \
                 step: {:e})",
                p.dt_safety, p.dt, self.dt_now
            ),
        });
        let limits = self.step_limits();
        let coef = stability::stability_coefficients(p.solver);
        let (rec, rec_c) = limits.binding(&RECOMMENDED);
        let (stab, stab_c) = limits.binding(&coef);
        let mut parts = Vec::new();
        for c in [Condition::Acoustic, Condition::Viscous, Condition::Force] {
            let r = limits.limit(c, &RECOMMENDED);
            if r.is_finite() {
                parts.push(format!(
                    "{} {r:.3e} (stability {:.3e}; {})",
                    c.name(),
                    limits.limit(c, &coef),
                    describe_condition(c, &limits)
                ));
            }
        }
        line(format!(
            "time-step limits now (|v|max = {:.4}, at least the free-fall speed; |a|max = {:.4}): {}",
            limits.max_speed,
            limits.max_acceleration,
            if parts.is_empty() {
                "none binds".to_string()
            } else {
                parts.join("; ")
            }
        ));
        if rec.is_finite() {
            line(format!(
                "binding: {} (recommended dt {rec:.3e}); {}: dt / stability limit = {:.2}",
                rec_c.name(),
                stab_c.name(),
                self.dt_now / stab
            ));
        }
        out
    }

    /// What the last step's pressure solve did (DFSPH).
    pub fn solver_stats(&self) -> SolverStats {
        self.stats
    }

    /// Advances `n` steps, stopping at the first error.
    pub fn step_n(&mut self, n: u64) -> Result<(), SphError> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// Neighbours, density and pressure for the current positions, unless already done.
    fn refresh(&mut self) {
        if !self.fresh {
            self.update_neighbors();
            self.compute_density();
            self.compute_pressure();
            self.fresh = true;
        }
    }

    /// Whether fluid densities are state carried across steps (delta-SPH) rather than
    /// summed from positions.
    fn density_is_state(&self) -> bool {
        self.params.solver.evolves_density()
    }

    /// Phase 1, neighbours: rebuilds the fluid grid and stores the fluid in grid order.
    /// (Phases are public for benchmarks; [`World::step`] runs them in order.)
    pub fn update_neighbors(&mut self) {
        let f = &mut self.fluid;
        self.grid.build(&f.x, &f.id);
        self.grid.permute(&f.x, &mut f.x_new);
        std::mem::swap(&mut f.x, &mut f.x_new);
        self.grid.permute(&f.v, &mut self.acc); // acc is free between steps
        std::mem::swap(&mut f.v, &mut self.acc);
        self.grid.permute_ids(&mut f.id);
        // state that lives with the particle: delta-SPH's density, DFSPH's pressure
        let scratch = &mut self.drho;
        match self.params.solver {
            Solver::DeltaSph => {
                self.grid.permute(&f.rho, scratch);
                std::mem::swap(&mut f.rho, scratch);
            }
            Solver::Dfsph => {
                self.grid.permute(&f.pr, scratch);
                std::mem::swap(&mut f.pr, scratch);
            }
            Solver::Wcsph => {}
        }
        self.fresh = false;
    }

    /// Phase 2, density by summation, for the fluid and for the boundary particles within
    /// reach of it. Needs [`World::update_neighbors`] first.
    pub fn compute_density(&mut self) {
        if self.density_is_state() {
            // delta-SPH: the fluid's density is state; only the walls need theirs
            let reach = self.fluid_reach();
            self.boundary
                .update_density(&self.kernel, self.mass, &self.fluid.x, &self.grid, reach);
            return;
        }
        let lists = if self.params.neighbor_lists {
            let stride = self.list_stride();
            self.lists.resize(self.fluid.x.len(), stride);
            Some(&mut self.lists)
        } else {
            None
        };
        wcsph::density(
            &self.kernel,
            self.mass,
            &self.fluid.x,
            &self.grid,
            self.boundary.view(),
            &mut self.fluid.rho,
            lists,
        );
        let reach = self.fluid_reach();
        self.boundary
            .update_density(&self.kernel, self.mass, &self.fluid.x, &self.grid, reach);
        if self.params.solver == Solver::Dfsph {
            self.dfsph.alpha.resize(self.fluid.x.len(), T::ZERO);
            dfsph::alpha(
                &self.kernel,
                self.mass,
                &self.fluid.x,
                &self.fluid.rho,
                &self.grid,
                self.boundary.view(),
                &mut self.dfsph.alpha,
            );
        }
    }

    /// The box within which the fluid can have wall neighbours: its bounding box grown by the
    /// support radius, unbounded along periodic axes (None without fluid).
    fn fluid_reach(&self) -> Option<Aabb<T>> {
        (!self.fluid.x.is_empty()).then(|| {
            let (lo, hi) = self.grid.bounds();
            unbounded_along(
                Aabb::new(lo, hi).grown(self.kernel.support()),
                &self.periods,
            )
        })
    }

    /// The body acceleration now: gravity plus the body force, ramped in over `ramp_time`.
    fn body_acceleration(&self) -> T::V {
        vec_from::<T>(self.params.body_acceleration(self.time))
    }

    /// Phase 3, the equation of state for the fluid, then the walls' pressures (from their
    /// densities, or extrapolated from the fluid with the Adami model).
    pub fn compute_pressure(&mut self) {
        if self.params.solver == Solver::Dfsph {
            // DFSPH's pressure comes from its solve and walls mirror the fluid's; the Adami
            // model still extrapolates the walls' velocity for the no-slip viscous term
            if self.params.wall_model == WallModel::Adami {
                let (reach, g) = (self.fluid_reach(), self.body_acceleration());
                let fluid = self.fluid.view(&self.grid);
                self.boundary
                    .update_pressure(&self.kernel, &self.eos, fluid, reach, g);
            }
            return;
        }
        wcsph::equation_of_state(&self.eos, &self.fluid.rho, &mut self.fluid.pr);
        let (reach, g) = (self.fluid_reach(), self.body_acceleration());
        let fluid = self.fluid.view(&self.grid);
        self.boundary
            .update_pressure(&self.kernel, &self.eos, fluid, reach, g);
    }

    /// The floor a step is measured against: a bare pass over the fluid's neighbours that only
    /// sums W_ij (no boundary, no mass, no pressure), written to `out`. For benchmarks.
    pub fn gather_pass(&self, out: &mut Vec<T>) {
        out.resize(self.fluid.x.len(), T::ZERO);
        wcsph::density(
            &self.kernel,
            T::ONE,
            &self.fluid.x,
            &self.grid,
            None,
            out,
            None,
        );
    }

    /// Phases 4 to 6, body force, pressure force and viscosity, in one neighbour pass (the
    /// viscous term compiled out when nu = 0).
    pub fn compute_forces(&mut self) {
        let g = self.body_acceleration();
        let mode = match self.params.solver {
            Solver::Wcsph => ForceMode::Pressure,
            Solver::Dfsph => ForceMode::NoPressure,
            Solver::DeltaSph => {
                let p = &self.params;
                let c0 = p.resolved_sound_speed();
                self.drho.resize(self.fluid.x.len(), T::ZERO);
                let ga = p.body_acceleration(self.time);
                let s = p.rest_density / (c0 * c0);
                ForceMode::Continuity(Diffusion {
                    scale: T::from_f64(2.0 * p.density_diffusion * p.h * c0 * self.mass.to_f64()),
                    hydrostatic: vec_from::<T>([s * ga[0], s * ga[1]]),
                })
            }
        };
        wcsph::forces(
            &self.kernel,
            self.mass,
            g,
            self.nu,
            self.params.viscosity_form,
            mode,
            self.fluid.view(&self.grid),
            self.boundary.view(),
            self.params.neighbor_lists.then_some(&self.lists),
            &mut self.acc,
            &mut self.drho,
        );
        if self.params.particle_shifting > 0.0 {
            self.shift.resize(self.fluid.x.len(), T::V::ZERO);
            wcsph::concentration_gradient(
                &self.kernel,
                self.mass,
                &self.fluid.x,
                &self.fluid.rho,
                &self.grid,
                self.boundary.view(),
                &mut self.shift,
            );
            if self.density_is_state() {
                self.grad_rho.resize(self.fluid.x.len(), T::V::ZERO);
                wcsph::density_gradient(
                    &self.kernel,
                    self.mass,
                    &self.fluid.x,
                    &self.fluid.rho,
                    &self.grid,
                    &mut self.grad_rho,
                );
            }
        }
    }

    /// Neighbour-list capacity per particle: 1.25 times the neighbours of a particle in a full
    /// lattice, pi (support / dx)^2 (a particle with more iterates cells instead).
    fn list_stride(&self) -> usize {
        let ratio = self.support_radius() / self.params.resolved_spacing();
        ((1.25 * std::f64::consts::PI * ratio * ratio).ceil() as usize).clamp(8, 4096)
    }

    /// Phase 7, symplectic Euler, committed only when every new position and velocity is
    /// finite and inside the domain.
    pub fn integrate(&mut self) -> Result<(), SphError> {
        let f = &mut self.fluid;
        f.x_new.resize(f.x.len(), T::V::ZERO);
        // the domain bounds the fluid along the non-periodic axes only
        let domain = self.domain.map(|d| unbounded_along(d, &self.periods));
        let h = self.params.h;
        let shifting = (self.params.particle_shifting > 0.0).then(|| wcsph::Shifting {
            gradient: &self.shift,
            scale: T::from_f64(self.params.particle_shifting * h),
            max_step: T::from_f64(0.1 * h),
        });
        let fault = wcsph::integrate(
            self.dt,
            &f.x,
            &f.v,
            &f.id,
            domain,
            &self.periods,
            shifting,
            &mut self.acc,
            &mut f.x_new,
        );
        if let Some((particle, fault)) = fault {
            return Err(SphError::Divergence {
                step: self.steps + 1,
                time: self.time,
                particle: particle as usize,
                reason: match fault {
                    Fault::Velocity => "got a non-finite velocity",
                    Fault::Position => "got a non-finite position",
                    Fault::OutsideDomain => "left the domain",
                },
            });
        }
        if self.params.solver.evolves_density() {
            // rho' = rho + dt drho/dt (+ grad rho . dr for a shifted particle), committed with
            // the rest only if every density is valid
            let dt = self.dt;
            let (grad_rho, vn) = (&self.grad_rho, &self.acc);
            let bad = self
                .drho
                .par_iter_mut()
                .zip(f.rho.par_iter())
                .enumerate()
                .with_min_len(1024)
                .filter_map(|(i, (d, &r))| {
                    *d = r + dt * *d;
                    if let Some(sh) = shifting {
                        *d += grad_rho[i].dot(sh.displacement(sh.gradient[i], vn[i], dt));
                    }
                    (!(d.is_finite() && *d > T::ZERO)).then_some(f.id[i])
                })
                .min();
            if let Some(particle) = bad {
                return Err(SphError::Divergence {
                    step: self.steps + 1,
                    time: self.time,
                    particle: particle as usize,
                    reason: "got a non-positive or non-finite density",
                });
            }
            std::mem::swap(&mut f.rho, &mut self.drho);
        }
        std::mem::swap(&mut f.x, &mut f.x_new);
        std::mem::swap(&mut f.v, &mut self.acc);
        let n = f.x.len();
        self.boundary
            .advance(self.dt, &self.kernel, self.mass, &self.eos, n);
        self.fresh = false;
        self.steps += 1;
        self.advance_clock(self.dt_now);
        Ok(())
    }

    /// time += dt with Kahan compensation: the time after n equal steps is n dt rounded once,
    /// not n rounding errors.
    fn advance_clock(&mut self, dt: f64) {
        let y = dt - self.time_carry;
        let t = self.time + y;
        self.time_carry = (t - self.time) - y;
        self.time = t;
    }

    // ----------------------------------------------------------------- accessors

    /// The parameters as given.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Number of fluid particles.
    pub fn n_fluid(&self) -> usize {
        self.fluid.x.len()
    }

    /// Number of boundary particles.
    pub fn n_boundary(&self) -> usize {
        self.boundary.len()
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time (sum of the time steps taken).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The time step: the fixed one, or (adaptive) the largest allowed, which
    /// [`World::set_dt`] sets.
    pub fn dt(&self) -> f64 {
        self.params.dt
    }

    /// The length of the last step taken (before the first step: [`World::dt`]).
    pub fn last_dt(&self) -> f64 {
        self.dt_now
    }

    /// Changes the time step for the following steps.
    pub fn set_dt(&mut self, dt: f64) -> Result<(), SphError> {
        positive("dt", dt)?;
        let t = T::from_f64(dt);
        if !(t.is_finite() && t > T::ZERO) {
            return Err(SphError::invalid(
                "dt",
                format!("{dt} is not representable in {}", T::NAME),
            ));
        }
        self.params.dt = dt;
        self.dt = t;
        self.dt_now = dt;
        Ok(())
    }

    /// Particle mass m0 = rho0 dx^2 (mass per unit depth).
    pub fn mass(&self) -> f64 {
        self.mass.to_f64()
    }

    /// Sound speed c0 in use.
    pub fn sound_speed(&self) -> f64 {
        self.params.resolved_sound_speed()
    }

    /// Tait stiffness k = rho0 c0^2 / gamma.
    pub fn stiffness(&self) -> f64 {
        self.eos.stiffness.to_f64()
    }

    /// The kernel's support radius, K::SUPPORT h, in f64 (not rounded to the precision).
    pub fn support_radius(&self) -> f64 {
        K::SUPPORT * self.params.h
    }

    /// Number of boundary particles the last density phase updated (those within reach of
    /// the fluid, plus those that just left it).
    pub fn active_boundary_count(&self) -> usize {
        self.boundary.updated_count()
    }

    /// Fluid positions, in insertion order.
    pub fn positions(&self) -> Vec<[f64; 2]> {
        to_insertion_order(&self.fluid.id, &self.fluid.x, |x| self.global(x))
    }

    /// Fluid velocities, in insertion order.
    pub fn velocities(&self) -> Vec<[f64; 2]> {
        to_insertion_order(&self.fluid.id, &self.fluid.v, vec_to::<T>)
    }

    /// Fluid densities for the current positions, in insertion order.
    pub fn densities(&mut self) -> Vec<f64> {
        self.refresh();
        to_insertion_order(&self.fluid.id, &self.fluid.rho, |r| r.to_f64())
    }

    /// Fluid pressures for the current positions, in insertion order.
    pub fn pressures(&mut self) -> Vec<f64> {
        self.refresh();
        let f = &self.fluid;
        let p: Vec<T> =
            f.pr.iter()
                .zip(&f.rho)
                .map(|(&pr, &r)| pr * r * r)
                .collect();
        to_insertion_order(&f.id, &p, |r| r.to_f64())
    }

    /// Boundary positions, in insertion order.
    pub fn boundary_positions(&self) -> Vec<[f64; 2]> {
        let o = self.origin;
        self.boundary
            .positions()
            .into_iter()
            .map(|p| [p[0] + o[0], p[1] + o[1]])
            .collect()
    }

    /// Prescribed wall velocities, in insertion order.
    pub fn boundary_velocities(&self) -> Vec<[f64; 2]> {
        self.boundary.velocities()
    }

    /// Boundary densities for the current fluid positions, in insertion order.
    pub fn boundary_densities(&mut self) -> Vec<f64> {
        self.refresh();
        self.boundary.densities()
    }

    /// Boundary pressures for the current fluid positions, in insertion order.
    pub fn boundary_pressures(&mut self) -> Vec<f64> {
        self.refresh();
        self.boundary.pressures()
    }

    /// All ordered pairs (i, j), i != j, of fluid particles closer than the support radius,
    /// as insertion indices, sorted.
    pub fn fluid_pairs(&mut self) -> Vec<[u32; 2]> {
        self.refresh();
        let (x, id, r2) = (&self.fluid.x, &self.fluid.id, self.kernel.support_sq());
        let mut out = Vec::new();
        for (i, &xi) in x.iter().enumerate() {
            wcsph::for_each_neighbor_any(&self.grid, x, xi, r2, |j, _, _| {
                if j != i {
                    out.push([id[i], id[j]]);
                }
            });
        }
        out.sort_unstable();
        out
    }

    /// All pairs (fluid i, boundary b) closer than the support radius, as insertion indices,
    /// sorted.
    pub fn boundary_pairs(&mut self) -> Vec<[u32; 2]> {
        self.refresh();
        let mut out = Vec::new();
        if let Some(b) = self.boundary.view() {
            let r2 = self.kernel.support_sq();
            for (i, &xi) in self.fluid.x.iter().enumerate() {
                wcsph::for_each_neighbor_any(b.grid, b.x, xi, r2, |j, _, _| {
                    out.push([self.fluid.id[i], self.boundary.id(j)]);
                });
            }
        }
        out.sort_unstable();
        out
    }

    // ----------------------------------------------------------------- diagnostics

    /// Total fluid mass, m0 N.
    pub fn total_mass(&self) -> f64 {
        self.mass.to_f64() * self.n_fluid() as f64
    }

    /// Kinetic energy of the fluid, sum of m0 |v|^2 / 2.
    pub fn kinetic_energy(&self) -> f64 {
        let s = chunked_sum(&self.fluid.v, |v| {
            let (x, y) = (v.x().to_f64(), v.y().to_f64());
            [x * x + y * y, 0.0]
        });
        0.5 * self.mass.to_f64() * s[0]
    }

    /// Linear momentum of the fluid, sum of m0 v.
    pub fn linear_momentum(&self) -> [f64; 2] {
        let s = chunked_sum(&self.fluid.v, |v| vec_to::<T>(v));
        let m = self.mass.to_f64();
        [m * s[0], m * s[1]]
    }

    /// Largest compression of the fluid, max_i (rho_i / rho0 - 1) (0 without fluid).
    pub fn max_density_error(&mut self) -> f64 {
        self.refresh();
        let rho0 = self.params.rest_density;
        self.fluid
            .rho
            .par_iter()
            .map(|r| r.to_f64() / rho0 - 1.0)
            .reduce(|| f64::NEG_INFINITY, f64::max)
            .max(if self.fluid.rho.is_empty() {
                0.0
            } else {
                f64::NEG_INFINITY
            })
    }
}

/// `x` > 0 rounded down to `digits` significant digits (what a message may print of a limit
/// without the printed value exceeding it).
fn floor_digits(x: f64, digits: i32) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let unit = 10f64.powi(x.log10().floor() as i32 - (digits - 1));
    let mut y = (x / unit).floor() * unit;
    if y > x {
        y -= unit;
    }
    y
}

/// `p` in local coordinates (relative to `origin`), rounded to precision T once.
fn local<T: Real>(p: [f64; 2], origin: [f64; 2]) -> T::V {
    vec_from::<T>([p[0] - origin[0], p[1] - origin[1]])
}

/// The formula of a stability condition with its numbers.
fn describe_condition(c: Condition, l: &StepLimits) -> String {
    match c {
        Condition::Acoustic if l.signal_speed > l.max_speed => format!(
            "C h / (c0 + |v|max) with h = {}, c0 + |v|max = {:.4}",
            l.h, l.signal_speed
        ),
        Condition::Acoustic => format!(
            "C h / |v|max with h = {}, |v|max = {:.4} (no sound speed)",
            l.h, l.signal_speed
        ),
        Condition::Viscous => format!("C h^2 / nu with nu = {}", l.viscosity),
        Condition::Force => format!("C sqrt(h / |a|max) with |a|max = {:.4}", l.max_acceleration),
    }
}

/// Sum of `f` over `a` in a fixed order: fixed-size chunks summed in parallel, then the
/// partial sums added in order, so the result does not depend on the thread count.
fn chunked_sum<X: Copy + Sync>(a: &[X], f: impl Fn(X) -> [f64; 2] + Sync) -> [f64; 2] {
    let partial: Vec<[f64; 2]> = a
        .par_chunks(4096)
        .map(|c| {
            c.iter().fold([0.0, 0.0], |s, &x| {
                let v = f(x);
                [s[0] + v[0], s[1] + v[1]]
            })
        })
        .collect();
    partial
        .iter()
        .fold([0.0, 0.0], |s, v| [s[0] + v[0], s[1] + v[1]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{box_walls, lattice};
    use crate::testutil::uniform;

    /// A jittered block of fluid with random velocities, no gravity.
    fn blob<T: Real>(params: Params, n: usize, seed: u64) -> World<T> {
        let mut s = seed;
        let dx = params.resolved_spacing();
        let mut w = World::<T>::new(params).unwrap();
        let pts: Vec<[f64; 2]> = lattice([0.0, 0.0], [n as f64 * dx, n as f64 * dx], dx)
            .unwrap()
            .into_iter()
            .map(|p| {
                [
                    p[0] + uniform(&mut s, -0.2, 0.2) * dx,
                    p[1] + uniform(&mut s, -0.2, 0.2) * dx,
                ]
            })
            .collect();
        let vel: Vec<[f64; 2]> = (0..pts.len())
            .map(|_| [uniform(&mut s, -1.0, 1.0), uniform(&mut s, -1.0, 1.0)])
            .collect();
        w.add_fluid(&pts, Some(&vel)).unwrap();
        w
    }

    fn no_gravity() -> Params {
        Params {
            gravity: [0.0, 0.0],
            sound_speed: Some(30.0),
            ..Params::default()
        }
    }

    #[test]
    fn neighbour_lists_give_bitwise_equal_results() {
        let run = |lists: bool| {
            let params = Params {
                neighbor_lists: lists,
                gravity: [0.0, -9.8],
                ..no_gravity()
            };
            let mut w = blob::<f64>(params, 30, 9);
            w.add_boundary(&box_walls([-2.0, -2.0], [19.0, 19.0], 0.5, 2).unwrap())
                .unwrap();
            w.step_n(40).unwrap();
            (w.positions(), w.velocities(), w.densities())
        };
        assert_eq!(run(true), run(false));
    }

    #[test]
    fn neighbour_lists_overflow_falls_back_to_cells() {
        // 40 particles within one support radius: more than the lists' capacity
        let mut s = 3u64;
        let pts: Vec<[f64; 2]> = (0..40)
            .map(|_| [uniform(&mut s, 0.0, 0.3), uniform(&mut s, 0.0, 0.3)])
            .collect();
        let run = |lists: bool| {
            let mut w = World::<f64>::new(Params {
                neighbor_lists: lists,
                ..no_gravity()
            })
            .unwrap();
            w.add_fluid(&pts, None).unwrap();
            w.step_n(3).unwrap();
            w.positions()
        };
        assert_eq!(run(true), run(false));
    }

    #[test]
    fn momentum_is_conserved_without_gravity_and_walls() {
        let mut w = blob::<f64>(no_gravity(), 12, 7);
        let p0 = w.linear_momentum();
        let mut impulse = 0.0; // sum over steps and particles of m |dv|
        for _ in 0..50 {
            let v0 = w.velocities();
            w.step().unwrap();
            let v1 = w.velocities();
            impulse += v0
                .iter()
                .zip(&v1)
                .map(|(a, b)| w.mass() * (a[0] - b[0]).hypot(a[1] - b[1]))
                .sum::<f64>();
        }
        let p1 = w.linear_momentum();
        let drift = (p1[0] - p0[0]).hypot(p1[1] - p0[1]);
        assert!(impulse > 1.0, "the test must exercise forces ({impulse})");
        assert!(
            drift < 1e-12 * impulse,
            "momentum drift {drift} vs impulse {impulse}"
        );
    }

    #[test]
    fn results_are_bitwise_equal_for_1_and_2_threads() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut w = blob::<f32>(
                    Params {
                        gravity: [0.0, -9.8],
                        ..no_gravity()
                    },
                    40,
                    3,
                );
                w.add_boundary(&box_walls([-2.0, -2.0], [24.0, 24.0], 0.5, 2).unwrap())
                    .unwrap();
                w.step_n(30).unwrap();
                (
                    w.positions(),
                    w.velocities(),
                    w.densities(),
                    w.boundary_pressures(),
                )
            })
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn boundary_particles_never_move_and_get_density_and_pressure() {
        let params = Params {
            domain: Some(([0.0, 0.0], [12.0, 12.0])),
            ..Params::default()
        };
        let mut w = World::<f64>::new(params).unwrap();
        let walls = box_walls([0.0, 0.0], [12.0, 12.0], 0.5, 2).unwrap();
        w.add_boundary(&walls).unwrap();
        w.add_fluid(&lattice([1.0, 1.0], [10.0, 4.0], 0.5).unwrap(), None)
            .unwrap();
        // brute-force summation densities: boundary + fluid neighbours, self included
        let kernel = SmoothingKernel::<f64, CubicSpline>::new(0.5);
        let all: Vec<[f64; 2]> = walls.iter().chain(w.positions().iter()).copied().collect();
        let rho = |p: [f64; 2]| {
            w.mass()
                * all
                    .iter()
                    .map(|q| kernel.w((p[0] - q[0]).hypot(p[1] - q[1])))
                    .sum::<f64>()
        };
        let want: Vec<f64> = walls.iter().map(|&p| rho(p)).collect();
        let eos = Tait::<f64>::new(1000.0, 980.0, 7.0, true);
        let (got_rho, got_p) = (w.boundary_densities(), w.boundary_pressures());
        for k in 0..walls.len() {
            assert!(
                (got_rho[k] - want[k]).abs() < 1e-9 * want[k],
                "boundary {k}: {} vs {}",
                got_rho[k],
                want[k]
            );
            assert!((got_p[k] - eos.pressure(want[k])).abs() < 1e-6 * (1.0 + got_p[k]));
        }
        // the inner floor layer under the fluid is on a full lattice: rho > rho0, p > 0
        assert!(walls
            .iter()
            .zip(&got_p)
            .any(|(x, &p)| x[1] == 0.75 && p > 0.0));
        w.step_n(200).unwrap();
        assert_eq!(w.boundary_positions(), walls);
        // boundary particles beyond the fluid's reach are not updated at all
        assert!(w.active_boundary_count() < w.n_boundary());
    }

    #[test]
    fn far_away_walls_cost_no_boundary_work() {
        let build = |extra: bool| {
            let mut w = World::<f64>::new(Params::default()).unwrap();
            w.add_boundary(&box_walls([0.0, 0.0], [12.0, 12.0], 0.5, 2).unwrap())
                .unwrap();
            if extra {
                // ten times more wall particles, 100 units away from the tank
                w.add_boundary(&box_walls([100.0, 100.0], [300.0, 300.0], 0.5, 2).unwrap())
                    .unwrap();
            }
            w.add_fluid(&lattice([1.0, 1.0], [10.0, 4.0], 0.5).unwrap(), None)
                .unwrap();
            w.step_n(20).unwrap();
            w
        };
        let (near, far) = (build(false), build(true));
        assert!(far.n_boundary() > 10 * near.n_boundary());
        assert_eq!(far.active_boundary_count(), near.active_boundary_count());
        assert_eq!(far.positions(), near.positions());
    }

    #[test]
    fn divergence_keeps_the_last_finite_state() {
        let params = Params {
            dt: 0.05,
            domain: Some(([0.0, 0.0], [12.0, 12.0])),
            ..Params::default()
        };
        let mut w = World::<f64>::new(params).unwrap();
        w.add_boundary(&box_walls([0.0, 0.0], [12.0, 12.0], 0.5, 2).unwrap())
            .unwrap();
        w.add_fluid(&lattice([1.0, 1.0], [10.0, 4.0], 0.5).unwrap(), None)
            .unwrap();
        let mut before = (w.positions(), w.velocities(), w.steps());
        let err = loop {
            match w.step() {
                Ok(()) => before = (w.positions(), w.velocities(), w.steps()),
                Err(e) => break e,
            }
            assert!(w.steps() < 1000, "dt = 0.05 must blow up");
        };
        match err {
            SphError::Divergence { step, .. } => assert_eq!(step, before.2 + 1),
            e => panic!("{e}"),
        }
        assert_eq!((w.positions(), w.velocities(), w.steps()), before);
    }

    #[test]
    fn free_fall_follows_the_symplectic_euler_recurrence() {
        // A lone particle: v_n = v0 + n g dt, x_n = x0 + n dt v0 + n (n + 1) / 2 g dt^2.
        let mut w = World::<f64>::new(Params {
            viscosity: 0.0,
            ..Params::default()
        })
        .unwrap();
        w.add_fluid(&[[1.0, 2.0]], Some(&[[0.5, 3.0]])).unwrap();
        let n = 1000.0;
        w.step_n(1000).unwrap();
        let dt = 5e-4;
        let x = w.positions()[0];
        let want = [
            1.0 + n * dt * 0.5,
            2.0 + n * dt * 3.0 - 9.8 * dt * dt * n * (n + 1.0) / 2.0,
        ];
        assert!(
            (x[0] - want[0]).abs() < 1e-12 && (x[1] - want[1]).abs() < 1e-10,
            "{x:?} vs {want:?}"
        );
    }

    #[test]
    fn rejected_input_changes_nothing() {
        let params = Params {
            domain: Some(([0.0, 0.0], [4.0, 4.0])),
            ..Params::default()
        };
        let mut w = World::<f64>::new(params).unwrap();
        w.add_fluid(&[[1.0, 1.0], [1.4, 1.0]], None).unwrap();
        let snapshot =
            |w: &mut World<f64>| (w.positions(), w.velocities(), w.densities(), w.n_boundary());
        let before = snapshot(&mut w);
        assert!(w.add_fluid(&[[1.0, 1.0], [5.0, 1.0]], None).is_err());
        assert!(w.add_fluid(&[[1.0, f64::NAN]], None).is_err());
        assert!(w
            .add_fluid(&[[1.0, 1.0]], Some(&[[0.0, 0.0], [0.0, 0.0]]))
            .is_err());
        assert!(w.add_boundary(&[[0.0, f64::INFINITY]]).is_err());
        assert!(w.set_dt(-1.0).is_err());
        assert_eq!(snapshot(&mut w), before);
    }

    #[test]
    fn bad_parameters_are_named() {
        let name = |p: Params| match World::<f64>::new(p) {
            Err(SphError::InvalidArgument { name, .. }) => name,
            _ => "accepted",
        };
        let d = Params::default;
        assert_eq!(name(Params { h: 0.0, ..d() }), "h");
        assert_eq!(
            name(Params {
                dt: f64::NAN,
                ..d()
            }),
            "dt"
        );
        assert_eq!(
            name(Params {
                rest_density: -1.0,
                ..d()
            }),
            "rest_density"
        );
        assert_eq!(
            name(Params {
                spacing: Some(0.0),
                ..d()
            }),
            "spacing"
        );
        assert_eq!(
            name(Params {
                gravity: [0.0, 0.0],
                ..d()
            }),
            "sound_speed"
        );
        assert_eq!(
            name(Params {
                viscosity: -0.1,
                ..d()
            }),
            "viscosity"
        );
        assert_eq!(
            name(Params {
                domain: Some(([1.0, 0.0], [0.0, 1.0])),
                ..d()
            }),
            "domain"
        );
        assert_eq!(
            name(Params {
                sound_speed: Some(1e30),
                ..d()
            }),
            "accepted"
        );
        assert!(matches!(
            World::<f32>::new(Params {
                sound_speed: Some(1e30),
                ..d()
            }),
            Err(SphError::InvalidArgument {
                name: "sound_speed",
                ..
            })
        ));
    }
}
