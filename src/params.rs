//! Every parameter of a world ([`Params`]) and every option enum, each with its name as the
//! Python API spells it, its parsing and its validation, in one place.

use crate::error::SphError;
use crate::kernel::{self, for_each_kernel, Kernel};

/// An option chosen by name: its argument's name, its values and their names.
pub trait Choice: Copy + PartialEq + Sized + 'static {
    /// The argument's name in the Python API (and in error messages).
    const ARG: &'static str;
    /// Every value, in the order error messages list them.
    const ALL: &'static [Self];

    /// The value's name.
    fn name(self) -> &'static str;

    /// Other names accepted for the value.
    fn aliases(self) -> &'static [&'static str] {
        &[]
    }

    /// The value called `name` (or one of its aliases); the error lists the names.
    fn parse(name: &str) -> Result<Self, SphError> {
        Self::ALL
            .iter()
            .copied()
            .find(|c| c.name() == name || c.aliases().contains(&name))
            .ok_or_else(|| {
                let names: Vec<String> = Self::ALL
                    .iter()
                    .map(|c| format!("\"{}\"", c.name()))
                    .collect();
                let list = match names.split_last() {
                    Some((last, [])) => last.clone(),
                    Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
                    None => String::new(),
                };
                SphError::invalid(Self::ARG, format!("must be {list}, got {name:?}"))
            })
    }
}

/// Defines an option enum with a name per value and implements [`Choice`] for it.
macro_rules! choice {
    (
        $(#[$meta:meta])*
        $enum:ident, $arg:literal {
            $( $(#[$vmeta:meta])* $variant:ident = $name:literal $(| $alias:literal)* ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
        pub enum $enum {
            $( $(#[$vmeta])* $variant ),*
        }

        impl Choice for $enum {
            const ARG: &'static str = $arg;
            const ALL: &'static [Self] = &[$(Self::$variant),*];

            fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $name),*
                }
            }

            fn aliases(self) -> &'static [&'static str] {
                match self {
                    $(Self::$variant => &[$($alias),*]),*
                }
            }
        }
    };
}

choice! {
    /// The pressure solver of a world, chosen once at construction and dispatched once per
    /// step.
    Solver, "solver" {
        /// The seed's weakly-compressible SPH: summation density, Tait equation of state.
        #[default]
        Wcsph = "wcsph",
        /// Weakly-compressible SPH with the continuity equation and density diffusion
        /// (delta-SPH, Molteni & Colagrossi 2009, with Fourtakas et al. 2019's hydrostatic
        /// correction): smooth pressure fields, full density at free surfaces.
        DeltaSph = "delta_sph",
        /// Divergence-free SPH (Bender & Koschier 2015), implicit and incompressible: density
        /// error below a tolerance at time steps bounded by the flow speed, not the sound
        /// speed.
        Dfsph = "dfsph",
    }
}

choice! {
    /// How wall (boundary) particles get their density and pressure.
    WallModel, "wall_model" {
        /// The seed's: summation density over fluid and wall neighbours, Tait pressure.
        #[default]
        Summation = "summation",
        /// Adami, Hu & Adams 2012 ("A generalized wall boundary condition for smoothed
        /// particle hydrodynamics", J. Comput. Phys. 231): wall pressure extrapolated from the
        /// fluid, density from the inverse equation of state.
        Adami = "adami",
    }
}

choice! {
    /// Tangential condition at walls.
    WallSlip, "wall_slip" {
        /// Viscous stress with the wall's velocity (the seed: the wall particles' own
        /// velocity; with the Adami model: 2 v_wall - v_fluid extrapolated, Adami et al. 2012
        /// eq. 23).
        #[default]
        NoSlip = "no-slip",
        /// No viscous interaction with walls.
        FreeSlip = "free-slip",
    }
}

choice! {
    /// What happens to a fluid particle that leaves the domain (along a non-periodic axis).
    Outside, "outside" {
        /// The step fails with a DivergenceError naming it (the world keeps its state).
        #[default]
        Error = "error",
        /// It is removed at the end of the step (counted with the outlets' removals), an
        /// open domain: fluid may pour out of it.
        Remove = "remove",
    }
}

choice! {
    /// How the time step is chosen.
    TimeStep, "time_step" {
        /// The given dt, every step (the seed).
        #[default]
        Fixed = "fixed",
        /// Each step, dt_safety times the smallest recommended stability limit of the current
        /// state, capped by the given dt.
        Adaptive = "adaptive",
    }
}

choice! {
    /// Which density divides the viscous term of a pair.
    ViscosityForm, "viscosity_form" {
        /// rho_ij = (rho_i + rho_j) / 2: pairwise antisymmetric, conserves momentum.
        #[default]
        Symmetric = "symmetric",
        /// rho_ij = rho_j, as in the seed: not antisymmetric when densities differ.
        Seed = "seed",
    }
}

choice! {
    /// The viscosity model of the momentum equation.
    ViscosityModel, "viscosity_model" {
        /// The laminar viscous term of Morris et al. (1997) with the kinematic viscosity
        /// `viscosity` (in the form `viscosity_form`).
        #[default]
        Laminar = "laminar",
        /// Monaghan's (1992) artificial viscosity: for approaching pairs (v_ij . x_ij < 0),
        /// Pi_ij = -alpha c0 h mu_ij / rho_ij with mu_ij = v_ij . x_ij / (r^2 + 0.01 h^2) and
        /// rho_ij = (rho_i + rho_j) / 2, added to the pair's pressure term; alpha is
        /// `artificial_viscosity`. Its kinematic viscosity is alpha h c0 / 8 in 2D (Monaghan
        /// 2005, Rep. Prog. Phys. 68), which the viscous time-step limit uses; `viscosity`
        /// is not used. Needs a sound speed: WCSPH and delta-SPH.
        Artificial = "artificial",
    }
}

choice! {
    /// Where the sound speed comes from when it is not given.
    SoundSpeedRule, "sound_speed" {
        /// From the scene (DESIGN.md section 1): c0 = 10 U with U the largest expected speed,
        /// at least the free-fall speed sqrt(2 |a| H) of the fluid's height H along the body
        /// acceleration a (gravity plus body force), and at least the fastest fluid or wall
        /// particle: a Mach number of at most 0.1, which keeps density variations near 1 %
        /// (Monaghan 1994, "Simulating free surface flows with SPH", J. Comput. Phys. 110;
        /// DualSPHysics' coefsound x sqrt(g h_swl) is the same rule with the still-water
        /// depth). Derived when fluid or walls are added before the first step, from all of
        /// them; fixed from the first step on.
        #[default]
        Scene = "scene",
        /// The seed's c0 = |g| / eta (the course framework's; its units are not a speed's:
        /// 980 for g = 9.8 and eta = 0.01 in any scene).
        Seed = "seed",
    }
}

/// The scene's speed U: the largest of the free-fall speed sqrt(2 |a| height) and `speed`
/// (the fastest particle's).
pub fn scene_speed(acceleration: f64, height: f64, speed: f64) -> f64 {
    (2.0 * acceleration.abs() * height.max(0.0))
        .sqrt()
        .max(speed)
}

/// The sound speed [`SoundSpeedRule::Scene`] gives: 10 [`scene_speed`].
pub fn scene_sound_speed(acceleration: f64, height: f64, speed: f64) -> f64 {
    10.0 * scene_speed(acceleration, height, speed)
}

/// Where a world's dt (an adaptive step's cap) came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DtSource {
    /// Given as `dt` (or the seed's, for a fixed step or [`Params::dt_from_scene`] off).
    Given,
    /// Derived from the scene ([`crate::timestep::scene_dt`]) at the scene's speed U; before any fluid was
    /// added, as for a fluid one smoothing length high at rest. With U = 0, the seed's dt.
    Scene {
        /// The scene's speed U (length / time).
        speed: f64,
        /// Whether fluid had been added (else the fluid one smoothing length high).
        pending: bool,
    },
}

/// Where a world's sound speed came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SoundSpeedSource {
    /// Given as `sound_speed`.
    Given,
    /// The seed's |g| / eta (`SoundSpeedRule::Seed`).
    Seed,
    /// Derived from the scene (`SoundSpeedRule::Scene`) before any particle was added: as for
    /// a fluid one smoothing length high at rest.
    Pending,
    /// Derived from the scene: 10 x max(sqrt(2 |a| height), speed), `height` the fluid's
    /// extent along the body acceleration a plus one spacing, `speed` the fastest fluid or
    /// wall particle's.
    Scene {
        /// The fluid's height along a (length).
        height: f64,
        /// The fastest particle's speed (length / time).
        speed: f64,
    },
}

choice! {
    /// How the particle mass m0 follows from the spacing dx.
    ParticleMass, "particle_mass" {
        /// m0 = rho0 / sum_k W(|k| dx) over the offsets k of a full square lattice: a lattice
        /// at rest sums to rho0 exactly, so a scene starts at rest instead of with the
        /// kernel's lattice error as a pressure kick (cubic spline at h = dx: +8.6e-4, 830 kPa
        /// at the seed's c0).
        #[default]
        Lattice = "lattice",
        /// m0 = rho0 dx^2, the seed's (the kernel's lattice error stays in the start).
        Seed = "seed",
    }
}

choice! {
    /// The float type of the whole solver (the world's type parameter, chosen once).
    Precision, "precision" {
        /// 64-bit floats.
        #[default]
        F64 = "f64" | "float64",
        /// 32-bit floats (positions relative to the domain's corner).
        F32 = "f32" | "float32",
    }
}

choice! {
    /// What the checks before the first step after a change do with a problem.
    PreflightMode, "preflight" {
        /// Report the findings as warnings and step.
        #[default]
        Warn = "warn",
        /// Refuse to step while there are findings.
        Error = "error",
        /// Do not check.
        Off = "off",
    }
}

/// Defines [`KernelKind`] from the kernel list of [`for_each_kernel!`].
macro_rules! kernel_kind {
    ([$($k:ident),*]) => {
        /// The smoothing kernel of a world, chosen once at construction (the world's type
        /// parameter `K`).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
        pub enum KernelKind {
            /// [`kernel::CubicSpline`], the seed's.
            #[default]
            $(
                #[doc = concat!("[`kernel::", stringify!($k), "`]")]
                $k
            ),*
        }

        impl KernelKind {
            /// Support radius in units of h.
            pub fn support(self) -> f64 {
                match self {
                    $(Self::$k => kernel::$k::SUPPORT),*
                }
            }

            /// The kernel's recommended h / dx ([`kernel::Kernel::H_OVER_DX`]).
            pub fn h_over_dx(self) -> f64 {
                match self {
                    $(Self::$k => kernel::$k::H_OVER_DX),*
                }
            }
        }

        impl Choice for KernelKind {
            const ARG: &'static str = "kernel";
            const ALL: &'static [Self] = &[$(Self::$k),*];

            fn name(self) -> &'static str {
                match self {
                    $(Self::$k => kernel::$k::NAME),*
                }
            }
        }
    };
}
for_each_kernel!(kernel_kind);

/// Physical and numerical parameters of a world; units are any consistent set (SI in the
/// docs). [`Params::default`] gives the seed's values.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// Smoothing length h (length); the kernel support radius is 2h. Seed: 0.5.
    pub h: f64,
    /// Initial particle spacing dx (length), which sets the particle mass (see
    /// [`ParticleMass`]). None: dx = h (the seed).
    pub spacing: Option<f64>,
    /// Whether `h` was derived from the spacing (the kernel's recommended h / dx, as the Python
    /// constructor does when it is given only the spacing) rather than given; describe() says
    /// which.
    pub h_from_spacing: bool,
    /// Rest density rho0 (mass / length^2). Seed: 1000.
    pub rest_density: f64,
    /// Body acceleration g (length / time^2). Seed: (0, -9.8).
    pub gravity: [f64; 2],
    /// Kinematic viscosity nu (length^2 / time); 0 turns the viscosity phase off. Seed: 0.08.
    pub viscosity: f64,
    /// Tait exponent gamma. Seed: 7.
    pub gamma: f64,
    /// Numerical sound speed c0 (length / time). None: by `sound_speed_rule`.
    pub sound_speed: Option<f64>,
    /// Where c0 comes from when `sound_speed` is None: derived from the scene (the default) or
    /// the seed's |g| / eta.
    pub sound_speed_rule: SoundSpeedRule,
    /// Allowed relative density variation eta, used only by the seed's c0 = |g| / eta. Seed:
    /// 0.01.
    pub eta: f64,
    /// Time step dt (time): the step of a fixed time step, the largest step of an adaptive
    /// one. Seed: 5e-4.
    pub dt: f64,
    /// With an adaptive time step, whether `dt` (its cap) is derived from the scene (as the
    /// Python constructor does when dt is not given): 0.4 h / U, the acoustic limit at the
    /// scene's speed U (see [`scene_speed`]), set when fluid or walls are added before the
    /// first step and fixed from then on. Ignored by a fixed time step.
    pub dt_from_scene: bool,
    /// Box that fluid particles must stay in: (lower corner, upper corner). None: unbounded.
    pub domain: Option<([f64; 2], [f64; 2])>,
    /// Clamp negative pressures to zero (no tension at free surfaces and walls). Default on:
    /// without it the seed's dam break blows up within 0.2 s (free-surface and wall
    /// particles, whose summation density is below rho0, pull fluid through the walls).
    pub clamp_pressure: bool,
    /// Density used in the viscous term of a pair.
    pub viscosity_form: ViscosityForm,
    /// The viscosity model: laminar (`viscosity`) or artificial (`artificial_viscosity`).
    pub viscosity_model: ViscosityModel,
    /// alpha of the artificial viscosity, in [0, 1]. Default 0.01 (DualSPHysics' default,
    /// Crespo et al. 2015, Comput. Phys. Commun. 187; 0.01-0.1 in Monaghan 1992).
    pub artificial_viscosity: f64,
    /// Verlet neighbour lists: each particle's neighbours within the support radius plus a
    /// skin of `neighbor_skin` h, built with the grid and read by the fluid passes of every
    /// step until some particle has moved half the skin (docs/performance.md measures the
    /// trade: 1.5-1.8x faster per WCSPH step, about 60 bytes more per particle). Off: every step
    /// rebuilds the grid and the passes search its cells. Default on.
    pub neighbor_lists: bool,
    /// The neighbour lists' skin, in units of h (>= 0): a larger skin lists more pairs and
    /// rebuilds less often. 0 rebuilds every step.
    pub neighbor_skin: f64,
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
    /// Surface tension coefficient gamma of Akinci et al. (2013): cohesion and curvature
    /// minimisation between fluid particles ([`crate::sph::surface_tension`]). 0: off.
    pub surface_tension: f64,
    /// The smoothing kernel; must match the world's kernel type `K`.
    pub kernel: KernelKind,
    /// The pressure solver.
    pub solver: Solver,
    /// Fixed dt, or adaptive from the stability conditions (then `dt` is the largest step).
    pub time_step: TimeStep,
    /// Safety factor of the adaptive time step: dt = dt_safety times the smallest
    /// recommended limit (0.4 h / (c0 + |v|), 0.125 h^2 / nu, 0.25 sqrt(h / |a|)). Default 1.
    pub dt_safety: f64,
    /// Density-diffusion coefficient delta of delta-SPH. Default 0.1, Molteni & Colagrossi's
    /// (2009). With the symplectic (rho, v) update the small dam break is stable at it to a
    /// Courant number of 2.0, as WCSPH; larger values add an explicit-diffusion limit,
    /// delta c0 dt / h <= 1/4 (see the solver's stability coefficients).
    pub density_diffusion: f64,
    /// DFSPH: the relative density error tolerated: the density solve corrects each
    /// particle's predicted compression beyond it until their mean is below it (and the
    /// divergence solve the mean density change per step). Default 1e-3 (0.1 %).
    pub density_tolerance: f64,
    /// DFSPH: iterations per solve at most (a solve that does not converge stops there and
    /// the step goes on; `World::solver_stats` reports it).
    pub max_iterations: u32,
    /// What the checks before the first step after a change do with a problem.
    pub preflight: PreflightMode,
    /// How the particle mass follows from the spacing.
    pub particle_mass: ParticleMass,
    /// What happens to fluid that leaves the domain.
    pub outside: Outside,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            h: 0.5,
            spacing: None,
            h_from_spacing: false,
            rest_density: 1000.0,
            gravity: [0.0, -9.8],
            viscosity: 0.08,
            gamma: 7.0,
            sound_speed: None,
            sound_speed_rule: SoundSpeedRule::Scene,
            eta: 0.01,
            dt: 5e-4,
            dt_from_scene: false,
            domain: None,
            clamp_pressure: true,
            viscosity_form: ViscosityForm::Symmetric,
            viscosity_model: ViscosityModel::Laminar,
            artificial_viscosity: 0.01,
            neighbor_lists: true,
            neighbor_skin: 0.25,
            periodic: [false, false],
            body_force: [0.0, 0.0],
            ramp_time: 0.0,
            wall_model: WallModel::Summation,
            wall_slip: WallSlip::NoSlip,
            background_pressure: 0.0,
            particle_shifting: 0.0,
            surface_tension: 0.0,
            kernel: KernelKind::CubicSpline,
            solver: Solver::Wcsph,
            time_step: TimeStep::Fixed,
            dt_safety: 1.0,
            density_diffusion: 0.1,
            density_tolerance: 1e-3,
            max_iterations: 100,
            preflight: PreflightMode::Warn,
            particle_mass: ParticleMass::Lattice,
            outside: Outside::Error,
        }
    }
}

pub(crate) fn positive(name: &'static str, x: f64) -> Result<f64, SphError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(SphError::invalid(
            name,
            format!("must be positive and finite, got {x}"),
        ))
    }
}

/// `x` if it is finite and >= 0, else the error naming `name`.
fn non_negative(name: &'static str, x: f64) -> Result<f64, SphError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(SphError::invalid(
            name,
            format!("must be non-negative and finite, got {x}"),
        ))
    }
}

impl Params {
    /// The spacing dx in use.
    pub fn resolved_spacing(&self) -> f64 {
        self.spacing.unwrap_or(self.h)
    }

    /// The sound speed c0 these parameters give on their own: the given one, else the seed's
    /// |g| / eta (a world derives the scene's from its particles and records it in its
    /// parameters, see [`SoundSpeedRule::Scene`]).
    pub fn resolved_sound_speed(&self) -> f64 {
        self.sound_speed.unwrap_or_else(|| self.seed_sound_speed())
    }

    /// The kinematic viscosity the momentum equation has: `viscosity` (laminar), or the
    /// artificial viscosity's alpha h c0 / 8 (2D; Monaghan 2005).
    pub fn effective_viscosity(&self) -> f64 {
        match self.viscosity_model {
            ViscosityModel::Laminar => self.viscosity,
            ViscosityModel::Artificial => {
                self.artificial_viscosity * self.h * self.resolved_sound_speed() / 8.0
            }
        }
    }

    /// The seed's sound speed |g| / eta.
    pub fn seed_sound_speed(&self) -> f64 {
        self.gravity[0].hypot(self.gravity[1]) / self.eta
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
        non_negative("viscosity", self.viscosity)?;
        positive("gamma", self.gamma)?;
        positive("eta", self.eta)?;
        match self.sound_speed {
            Some(c) => {
                positive("sound_speed", c)?;
            }
            None => match self.sound_speed_rule {
                SoundSpeedRule::Seed if self.gravity == [0.0, 0.0] => {
                    return Err(SphError::invalid(
                        "sound_speed",
                        "must be given when gravity is zero (the seed's |g| / eta would be 0)",
                    ));
                }
                SoundSpeedRule::Scene if self.body_acceleration(f64::INFINITY) == [0.0, 0.0] => {
                    return Err(SphError::invalid(
                        "sound_speed",
                        "must be given when gravity and body force are zero (it is derived \
                         from the free-fall speed of the fluid's height, which would be 0)",
                    ));
                }
                _ => {}
            },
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
        if self.outside == Outside::Remove && self.domain.is_none() {
            return Err(SphError::invalid(
                "outside",
                "\"remove\" needs a domain, which fluid leaving it leaves; give domain=(xmin, \
                 ymin, xmax, ymax), or keep outside=\"error\" (fluid in a world without a \
                 domain never leaves it)",
            ));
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
        if !(self.neighbor_skin.is_finite() && (0.0..=2.0).contains(&self.neighbor_skin)) {
            return Err(SphError::invalid(
                "neighbor_skin",
                format!(
                    "must be between 0 and 2 (units of h), got {}",
                    self.neighbor_skin
                ),
            ));
        }
        non_negative("particle_shifting", self.particle_shifting)?;
        non_negative("surface_tension", self.surface_tension)?;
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
        if !(self.artificial_viscosity.is_finite()
            && (0.0..=1.0).contains(&self.artificial_viscosity))
        {
            return Err(SphError::invalid(
                "artificial_viscosity",
                format!("must be in [0, 1], got {}", self.artificial_viscosity),
            ));
        }
        if self.viscosity_model == ViscosityModel::Artificial && self.solver == Solver::Dfsph {
            return Err(SphError::invalid(
                "viscosity_model",
                "artificial viscosity scales with a sound speed, which dfsph (incompressible) \
                 does not have: use it with wcsph or delta_sph, or dfsph with the laminar \
                 viscosity",
            ));
        }
        non_negative("ramp_time", self.ramp_time)?;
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

    /// Gravity alone at time t, ramped over `ramp_time` like the body acceleration.
    pub fn ramped_gravity(&self, t: f64) -> [f64; 2] {
        let ramp = self.ramp(t);
        [ramp * self.gravity[0], ramp * self.gravity[1]]
    }

    /// The ramp factor at time t: t / ramp_time up to 1 (1 without a ramp).
    fn ramp(&self, t: f64) -> f64 {
        if self.ramp_time > 0.0 {
            (t / self.ramp_time).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }

    /// The body acceleration at time t: (gravity + body force), ramped over `ramp_time`.
    pub fn body_acceleration(&self, t: f64) -> [f64; 2] {
        let ramp = self.ramp(t);
        [
            ramp * (self.gravity[0] + self.body_force[0]),
            ramp * (self.gravity[1] + self.body_force[1]),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<C: Choice + std::fmt::Debug>() {
        for &c in C::ALL {
            assert_eq!(C::parse(c.name()), Ok(c));
            for a in c.aliases() {
                assert_eq!(C::parse(a), Ok(c));
            }
        }
        match C::parse("nonsense") {
            Err(SphError::InvalidArgument { name, message }) => {
                assert_eq!(name, C::ARG);
                for &c in C::ALL {
                    assert!(message.contains(&format!("\"{}\"", c.name())), "{message}");
                }
                assert!(message.ends_with("got \"nonsense\""), "{message}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn every_choice_parses_its_names_and_lists_them_when_wrong() {
        round_trip::<Solver>();
        round_trip::<WallModel>();
        round_trip::<WallSlip>();
        round_trip::<Outside>();
        round_trip::<TimeStep>();
        round_trip::<ViscosityForm>();
        round_trip::<ViscosityModel>();
        round_trip::<Precision>();
        round_trip::<PreflightMode>();
        round_trip::<ParticleMass>();
        round_trip::<SoundSpeedRule>();
        round_trip::<KernelKind>();
        assert_eq!(
            WallModel::parse("x").unwrap_err().to_string(),
            "wall_model: must be \"summation\" or \"adami\", got \"x\""
        );
        assert_eq!(
            Solver::parse("x").unwrap_err().to_string(),
            "solver: must be \"wcsph\", \"delta_sph\" or \"dfsph\", got \"x\""
        );
    }

    #[test]
    fn kernel_kinds_name_their_kernels() {
        assert_eq!(
            KernelKind::parse("quintic_spline"),
            Ok(KernelKind::QuinticSpline)
        );
        assert_eq!(KernelKind::QuinticSpline.support(), 3.0);
        assert_eq!(KernelKind::default().name(), kernel::CubicSpline::NAME);
        assert!(KernelKind::parse("gaussian").is_err());
    }
}
