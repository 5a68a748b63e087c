//! The `SphWorld` class: a core [`World`] of the precision and kernel chosen at construction,
//! with its thread pool. Every method converts its arguments, calls the core on the pool
//! without the GIL, and converts the result.

use super::convert::{
    array2, bool_arg, choice_arg, float_arg, index_range, int_arg, numbers_arg, opt_float_arg,
    pair_arg, pairs_array, points_arg,
};
use super::errors::{guarded, preflight_error, preflight_warnings, to_py_err};
use crate::error::SphError;
use crate::kernel::{self, for_each_kernel};
use crate::params::{
    Choice, DtSource, KernelKind, Params, Precision, PreflightMode, SoundSpeedRule,
    SoundSpeedSource,
};
use crate::probes::{parse_fields, Field};
use crate::real::Real;
use crate::timestep::{Condition, RECOMMENDED};
use crate::world::{Progress, World};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::borrow::Cow;
use std::sync::{Arc, Mutex, MutexGuard, OnceLock, TryLockError};
use std::time::{Duration, Instant};

/// How long `step(n)` runs without the GIL before it checks for Ctrl-C.
const SIGNAL_CHECK: Duration = Duration::from_millis(50);

/// Defines the worlds of every precision x kernel from the kernel list: `AnyWorld` (one
/// variant per precision) of `KernelWorld` (one per kernel), and `KernelWorld::new`.
macro_rules! worlds {
    ([$($k:ident),*]) => {
        /// A world of one kernel, in precision `T`.
        enum KernelWorld<T: Real> {
            $($k(World<T, kernel::$k>)),*
        }

        impl<T: Real> KernelWorld<T> {
            fn new(params: Params) -> Result<Self, SphError> {
                Ok(match params.kernel {
                    $(KernelKind::$k => Self::$k(World::new(params)?)),*
                })
            }
        }
    };
}
for_each_kernel!(worlds);

/// A world in the precision and with the kernel chosen at construction.
enum AnyWorld {
    F32(KernelWorld<f32>),
    F64(KernelWorld<f64>),
}

/// The match arms of [`with!`] from the kernel list.
macro_rules! with_kernels {
    ([$($k:ident),*], $world:expr, $w:ident, $body:expr) => {
        match $world {
            $(
                AnyWorld::F32(KernelWorld::$k($w)) => $body,
                AnyWorld::F64(KernelWorld::$k($w)) => $body,
            )*
        }
    };
}

/// `with!(self.world, w => expr)` evaluates `expr` with `w` bound to the concrete world: one
/// branch per call, then monomorphized code (precision and kernel never branch per pair).
macro_rules! with {
    ($world:expr, $w:ident => $body:expr) => {
        for_each_kernel!(with_kernels, $world, $w, $body)
    };
}

fn default_pool() -> Arc<rayon::ThreadPool> {
    static POOL: OnceLock<Arc<rayon::ThreadPool>> = OnceLock::new();
    POOL.get_or_init(|| {
        Arc::new(
            rayon::ThreadPoolBuilder::new()
                .thread_name(|i| format!("sloshy-{i}"))
                .build()
                .expect("sloshy could not start its thread pool"),
        )
    })
    .clone()
}

/// Below this many fluid particles, a world not given `threads` runs on one thread: measured
/// on the benchmark dam break (2 threads against 1, docs/performance.md), handing work to a
/// second thread cost more than it saved at 1,024 and 1,600 fluid particles (167 against 148
/// and 241 against 222 us per step) and paid from 2,500 on (283-423 against 337).
const SMALL_WORLD: usize = 2048;

/// The one-thread pool of small worlds: the calling thread itself (rayon's
/// `use_current_thread`, one pool per Python thread that steps a small world), so that a
/// small world's step runs where it is called instead of being handed to a pool thread that
/// must be woken for it. Measured on the default dam break (1,024 fluid particles), step(1)
/// from Python took 380 us against 236 us per step inside step(2000) with a separate pool
/// thread (benches/python_overhead.py). A thread already in a rayon pool (it cannot join a
/// second) falls back to one shared pool thread.
fn serial_pool() -> Arc<rayon::ThreadPool> {
    thread_local! {
        static OWN: Option<Arc<rayon::ThreadPool>> = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .use_current_thread()
            .build()
            .ok()
            .map(Arc::new);
    }
    static SHARED: OnceLock<Arc<rayon::ThreadPool>> = OnceLock::new();
    OWN.with(|own| own.clone()).unwrap_or_else(|| {
        SHARED
            .get_or_init(|| {
                Arc::new(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(1)
                        .thread_name(|_| "sloshy-serial".to_string())
                        .build()
                        .expect("sloshy could not start its thread pool"),
                )
            })
            .clone()
    })
}

/// A 2D SPH world: fluid particles, fixed boundary particles and the solver (by default the
/// seed's weakly-compressible SPH). All arguments are keyword-only; the defaults are the seed's.
///
/// Parameters (units: any consistent set, SI in the docs):
///   h: smoothing length (length); the support radius is 2h (quintic: 3h). Default 0.5, or,
///     when only the spacing is given, the kernel's recommended h / dx times it (cubic spline
///     1.3, Wendland C2 1.5, quintic spline 1.0).
///   spacing: initial particle spacing dx (length); it sets the particle mass m0 (by default
///     rest_density / sum_k W(|k| dx), see particle_mass). Default: h.
///   rest_density: rho0 (mass / length^2). Default 1000.
///   gravity: body acceleration (length / time^2), 2 numbers. Default (0, -9.8).
///   viscosity: kinematic viscosity nu (length^2 / time); 0 turns viscosity off. Default 0.08.
///   gamma: Tait exponent. Default 7.
///   sound_speed: numerical sound speed c0 (length / time), or "seed" for the seed's
///     |gravity| / eta. Default None: derived from the scene, 10 x the largest expected speed,
///     at least the free-fall speed sqrt(2 |a| H) of the fluid's height H along the body
///     acceleration a (Mach 0.1: density variations near 1 %), re-derived as fluid and walls
///     are added and fixed from the first step; describe() says which.
///   dt: time step (time): every step's with time_step="fixed", the largest with "adaptive".
///     Default None: 5e-4 (the seed's) for a fixed step; for an adaptive one derived from the
///     scene, 0.4 h / U with U the scene's speed (the free-fall speed sqrt(2 |a| H), at least
///     the fastest particle's; the U whose 10 x is the derived sound speed), re-derived as
///     fluid and walls are added and fixed from the first step (dt_source says which).
///   precision: "f64" or "f32", the float type of the whole solver. Default "f64".
///   domain: (xmin, ymin, xmax, ymax) box the fluid must stay in (see outside), or None.
///     Default None.
///   outside: what becomes of fluid leaving the domain: "error" (a DivergenceError) or
///     "remove" (removed at the end of the step, counted in removed: an open domain).
///     Default "error".
///   eta: allowed relative density variation of the seed's sound speed |g| / eta. Default 0.01.
///   clamp_pressure: clamp negative pressures to 0. Default True.
///   viscosity_form: "symmetric" (rho_ij = (rho_i + rho_j) / 2, conserves momentum) or
///     "seed" (rho_ij = rho_j). Default "symmetric".
///   viscosity_model: "laminar" (the viscous term of `viscosity`) or "artificial"
///     (Monaghan 1992: Pi_ij = -alpha c0 h mu_ij / rho_ij for approaching pairs, alpha =
///     artificial_viscosity; `viscosity` then unused; wcsph and delta_sph). Default "laminar".
///   artificial_viscosity: alpha, in [0, 1]. Default 0.01 (DualSPHysics').
///   threads: worker threads for this world, or None for all cores (one while the world has
///     fewer than 2,048 fluid particles, where a second thread costs more than it saves).
///     Results are bitwise identical for any thread count.
///   periodic: (x, y) periodic axes; the domain's extent along a periodic axis is the period
///     (at least three support radii). Default (False, False).
///   body_force: extra body acceleration (length / time^2), e.g. to drive a channel flow.
///     Default (0, 0).
///   ramp_time: gravity and body force ramp in linearly over this time. Default 0 (no ramp).
///   wall_model: "summation" (the seed's: wall density by summation, Tait pressure) or
///     "adami" (pressure extrapolated from the fluid, Adami et al. 2012). Default "summation".
///   wall_slip: "no-slip" (walls exert viscous stress with their velocity) or "free-slip".
///   background_pressure: constant added to the equation of state (pressure unit), which keeps
///     particles ordered in flows with low pressure (the Taylor-Green vortex). Default 0.
///   particle_shifting: coefficient A of particle shifting (Lind et al. 2012), which keeps the
///     particle distribution even in strained flows without a free surface. Default 0 (off).
///   surface_tension: coefficient gamma of Akinci et al.'s (2013) surface tension (cohesion
///     and curvature minimisation between fluid particles). Default 0 (off).
///   kernel: "cubic_spline" (the seed's, support 2h), "wendland_c2" (support 2h; Wendland 1995,
///     Dehnen & Aly 2012) or "quintic_spline" (support 3h; Morris et al. 1997). Default
///     "cubic_spline".
///   solver: "wcsph" (the seed's), "delta_sph" (continuity density with diffusion, Molteni &
///     Colagrossi 2009, Fourtakas et al. 2019's hydrostatic correction) or "dfsph" (implicit, incompressible; Bender &
///     Koschier 2015). Default "wcsph".
///   time_step: "fixed" (dt every step) or "adaptive" (each step dt_safety times the smallest
///     of 0.4 h / (c0 + |v|max), 0.125 h^2 / nu and 0.25 sqrt(h / |a|max), at most dt).
///     Default "fixed".
///   dt_safety: safety factor of the adaptive time step, in (0, 10]. Default 1.
///   density_diffusion: delta of delta_sph, in [0, 1]. Default 0.1 (Molteni & Colagrossi 2009).
///   density_tolerance: dfsph's tolerated relative compression: the density solve iterates
///     until the mean compression, mean max(rho* - rho0, 0) / rho0, is below it. Default 0.001.
///   max_iterations: dfsph's iterations per solve at most. Default 100.
///   preflight: what the checks before the first step (after any change) do with a problem
///     (close or coincident particles, fluid in walls, a fixed dt above a stability limit):
///     "warn" (PreflightWarning), "error" (PreflightError) or "off". Default "warn".
///   particle_mass: "lattice" (m0 = rest_density / sum_k W(|k| dx): a full lattice at rest
///     sums to rest_density exactly, so scenes start at rest) or "seed" (m0 = rest_density
///     dx^2, the seed's, whose lattice error (+0.086 % with the cubic spline at h = dx) starts
///     every scene with a pressure kick). Default "lattice".
///   neighbor_lists: Verlet neighbour lists: each particle's neighbours within the support
///     radius plus a skin, built with the grid and read by every fluid pass until some particle
///     has moved half the skin (the grid is not rebuilt in between). 1.5-1.8x faster per WCSPH
///     step (2 threads, 10k to 1M particles), about 60 bytes more per particle (h = dx).
///     False: every step rebuilds the grid and searches its cells (the same pairs, so results
///     differ by round-off). Default True.
///   neighbor_skin: the lists' skin in units of h, 0 to 2 (0: rebuilt every step). Default 0.25.
///
/// Threads: a world takes one call at a time. step() and step_until() release the GIL while
/// they work, and a call on the same world from another thread meanwhile raises RuntimeError
/// ("this SphWorld is busy in another thread: ...") at once instead of waiting; separate
/// worlds step in parallel.
#[pyclass(module = "sloshy._core", name = "SphWorld", frozen)]
pub struct SphWorld {
    /// The world, locked by the call using it. A call from another thread meanwhile gets the
    /// BUSY error: waiting for the lock with the GIL held would deadlock with a step, which
    /// takes the GIL back between chunks to check for Ctrl-C.
    state: Mutex<State>,
    pool: Arc<rayon::ThreadPool>,
    threads: Option<usize>,
}

/// What a `SphWorld` locks: the world, and whether an internal error may have left it
/// inconsistent.
struct State {
    world: AnyWorld,
    /// Set when an internal error (a caught panic) may have left the world inconsistent.
    poisoned: bool,
}

/// The error of a call on a world that another thread's call is using.
const BUSY: &str = "this SphWorld is busy in another thread: a world takes one call at a \
                    time, and step() or step_until() holds it until it returns; wait for that \
                    call (join its thread) or give each thread its own world";

impl SphWorld {
    /// The world, locked for this call, or the BUSY error.
    fn lock(&self) -> PyResult<MutexGuard<'_, State>> {
        match self.state.try_lock() {
            Ok(state) => Ok(state),
            Err(TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(BUSY)),
            // a panic is caught inside the lock (`guarded`) and sets `poisoned` instead
            Err(TryLockError::Poisoned(e)) => Ok(e.into_inner()),
        }
    }

    /// `f` on the world, with the GIL held: for the quick reads and writes.
    fn with_world<R>(&self, f: impl FnOnce(&mut AnyWorld) -> R) -> PyResult<R> {
        Ok(f(&mut self.lock()?.world))
    }

    /// The pre-flight checks due before stepping (the core decides when and keeps the mode):
    /// warnings (PreflightWarning) or, with preflight="error", a PreflightError.
    fn run_preflight(&self, py: Python<'_>) -> PyResult<()> {
        let found = self.run(py, |world| with!(world, w => w.preflight_due()))?;
        if found.is_empty() {
            return Ok(());
        }
        match self.with_world(|world| with!(world, w => w.params().preflight))? {
            PreflightMode::Error => Err(preflight_error(py, found)),
            _ => preflight_warnings(py, found),
        }
    }

    /// Runs `f` on this world's thread pool without the GIL, panics turned into errors (after
    /// which the world refuses further work rather than compute from a broken state).
    fn run<R: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut AnyWorld) -> R + Send,
    ) -> PyResult<R> {
        let mut state = self.lock()?;
        self.run_on(&mut state, py, f)
    }

    /// [`SphWorld::run`] on a world this call has locked already (a step loop holds the lock
    /// from its first chunk to its last).
    fn run_on<R: Send>(
        &self,
        state: &mut State,
        py: Python<'_>,
        f: impl FnOnce(&mut AnyWorld) -> R + Send,
    ) -> PyResult<R> {
        if state.poisoned {
            return Err(PyRuntimeError::new_err(
                "this world was left inconsistent by an earlier internal error; build a new one",
            ));
        }
        let world = &mut state.world;
        let small = with!(world, w => w.n_fluid()) < SMALL_WORLD;
        let pool = if small && self.threads.is_none() {
            serial_pool()
        } else {
            self.pool.clone()
        };
        let result = py.detach(|| guarded(|| pool.install(|| f(world))));
        state.poisoned = result.is_err();
        result
    }
}

/// Boundary indices from an array-like (None: all), named `indices` in errors.
fn indices_arg(py: Python<'_>, indices: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Vec<usize>>> {
    let Some(obj) = indices else {
        return Ok(None);
    };
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|e| PyValueError::new_err(format!("indices: cannot be read as an array: {e}")))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u") && arr.getattr("size")?.extract::<usize>()? > 0 {
        return Err(PyTypeError::new_err("indices: must be integers"));
    }
    let flat: Vec<i64> = arr
        .call_method1("astype", ("int64",))?
        .call_method0("ravel")?
        .call_method0("tolist")?
        .extract()?;
    if let Some(bad) = flat.iter().find(|&&i| i < 0) {
        return Err(PyValueError::new_err(format!("indices: {bad} is negative")));
    }
    Ok(Some(flat.into_iter().map(|i| i as usize).collect()))
}

#[pymethods]
impl SphWorld {
    #[new]
    #[pyo3(signature = (*, h=None, spacing=None, rest_density=None, gravity=None, viscosity=None,
                        gamma=None, sound_speed=None, dt=None, precision=None, domain=None,
                        eta=None, clamp_pressure=None, viscosity_form=None, threads=None,
                        neighbor_lists=None, neighbor_skin=None, periodic=None, body_force=None, ramp_time=None,
                        wall_model=None, wall_slip=None, background_pressure=None,
                        particle_shifting=None, kernel=None, solver=None, time_step=None,
                        dt_safety=None, density_diffusion=None, density_tolerance=None,
                        max_iterations=None, preflight=None, particle_mass=None,
                        viscosity_model=None, artificial_viscosity=None, outside=None,
                        surface_tension=None),
           text_signature = "(*, h=0.5, spacing=None, rest_density=1000.0, gravity=(0.0, -9.8), \
                             viscosity=0.08, gamma=7.0, sound_speed=None, dt=None, precision='f64', \
                             domain=None, eta=0.01, clamp_pressure=True, viscosity_form='symmetric', \
                             threads=None, neighbor_lists=True, neighbor_skin=0.25, \
                             periodic=(False, False), \
                             body_force=(0.0, 0.0), ramp_time=0.0, wall_model='summation', \
                             wall_slip='no-slip', background_pressure=0.0, particle_shifting=0.0, \
                             kernel='cubic_spline', solver='wcsph', time_step='fixed', \
                             dt_safety=1.0, density_diffusion=0.1, density_tolerance=0.001, \
                             max_iterations=100, preflight='warn', particle_mass='lattice', \
                             viscosity_model='laminar', artificial_viscosity=0.01, outside='error', \
                             surface_tension=0.0)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        h: Option<&Bound<'_, PyAny>>,
        spacing: Option<&Bound<'_, PyAny>>,
        rest_density: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
        viscosity: Option<&Bound<'_, PyAny>>,
        gamma: Option<&Bound<'_, PyAny>>,
        sound_speed: Option<&Bound<'_, PyAny>>,
        dt: Option<&Bound<'_, PyAny>>,
        precision: Option<&Bound<'_, PyAny>>,
        domain: Option<&Bound<'_, PyAny>>,
        eta: Option<&Bound<'_, PyAny>>,
        clamp_pressure: Option<&Bound<'_, PyAny>>,
        viscosity_form: Option<&Bound<'_, PyAny>>,
        threads: Option<&Bound<'_, PyAny>>,
        neighbor_lists: Option<&Bound<'_, PyAny>>,
        neighbor_skin: Option<&Bound<'_, PyAny>>,
        periodic: Option<&Bound<'_, PyAny>>,
        body_force: Option<&Bound<'_, PyAny>>,
        ramp_time: Option<&Bound<'_, PyAny>>,
        wall_model: Option<&Bound<'_, PyAny>>,
        wall_slip: Option<&Bound<'_, PyAny>>,
        background_pressure: Option<&Bound<'_, PyAny>>,
        particle_shifting: Option<&Bound<'_, PyAny>>,
        kernel: Option<&Bound<'_, PyAny>>,
        solver: Option<&Bound<'_, PyAny>>,
        time_step: Option<&Bound<'_, PyAny>>,
        dt_safety: Option<&Bound<'_, PyAny>>,
        density_diffusion: Option<&Bound<'_, PyAny>>,
        density_tolerance: Option<&Bound<'_, PyAny>>,
        max_iterations: Option<&Bound<'_, PyAny>>,
        preflight: Option<&Bound<'_, PyAny>>,
        particle_mass: Option<&Bound<'_, PyAny>>,
        viscosity_model: Option<&Bound<'_, PyAny>>,
        artificial_viscosity: Option<&Bound<'_, PyAny>>,
        outside: Option<&Bound<'_, PyAny>>,
        surface_tension: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        // None means the default everywhere; the defaults are Params::default() (the seed's).
        let d = Params::default();
        let threads = threads
            .map(|t| int_arg("threads", t, 1, 4096))
            .transpose()?;
        let periodic = match periodic {
            None => d.periodic,
            Some(p) => {
                let err = || PyTypeError::new_err("periodic: must be two booleans (x, y)");
                let v: Vec<bool> = p.extract().map_err(|_| err())?;
                if v.len() != 2 {
                    return Err(err());
                }
                [v[0], v[1]]
            }
        };
        let domain = match domain {
            Some(d) => {
                let v = numbers_arg(py, "domain", d, 4)?;
                Some(([v[0], v[1]], [v[2], v[3]]))
            }
            None => None,
        };
        let precision: Precision = choice_arg(precision)?;
        let kernel_kind: KernelKind = choice_arg(kernel)?;
        let spacing = opt_float_arg("spacing", spacing)?;
        // given only the spacing, h is the kernel's recommended h / dx times it
        let h_from_spacing = spacing.is_some() && h.is_none_or(|h| h.is_none());
        let params = Params {
            h: match spacing {
                // (a bad spacing keeps the default h, so that the error names the spacing)
                Some(dx) if h_from_spacing && dx.is_finite() && dx > 0.0 => {
                    kernel_kind.h_over_dx() * dx
                }
                _ => float_arg("h", h, d.h)?,
            },
            spacing,
            h_from_spacing,
            rest_density: float_arg("rest_density", rest_density, d.rest_density)?,
            gravity: pair_arg(py, "gravity", gravity, d.gravity)?,
            viscosity: float_arg("viscosity", viscosity, d.viscosity)?,
            gamma: float_arg("gamma", gamma, d.gamma)?,
            sound_speed: match sound_speed {
                Some(o) if o.is_instance_of::<pyo3::types::PyString>() => None,
                other => opt_float_arg("sound_speed", other)?,
            },
            sound_speed_rule: match sound_speed {
                Some(o) if o.is_instance_of::<pyo3::types::PyString>() => choice_arg(Some(o))?,
                _ => SoundSpeedRule::Scene,
            },
            eta: float_arg("eta", eta, d.eta)?,
            dt: float_arg("dt", dt, d.dt)?,
            dt_from_scene: dt.is_none_or(|d| d.is_none()),
            domain,
            clamp_pressure: bool_arg("clamp_pressure", clamp_pressure, d.clamp_pressure)?,
            viscosity_form: choice_arg(viscosity_form)?,
            neighbor_lists: bool_arg("neighbor_lists", neighbor_lists, d.neighbor_lists)?,
            neighbor_skin: float_arg("neighbor_skin", neighbor_skin, d.neighbor_skin)?,
            periodic,
            body_force: pair_arg(py, "body_force", body_force, d.body_force)?,
            ramp_time: float_arg("ramp_time", ramp_time, d.ramp_time)?,
            wall_model: choice_arg(wall_model)?,
            wall_slip: choice_arg(wall_slip)?,
            background_pressure: float_arg(
                "background_pressure",
                background_pressure,
                d.background_pressure,
            )?,
            particle_shifting: float_arg(
                "particle_shifting",
                particle_shifting,
                d.particle_shifting,
            )?,
            surface_tension: float_arg("surface_tension", surface_tension, d.surface_tension)?,
            kernel: kernel_kind,
            solver: choice_arg(solver)?,
            time_step: choice_arg(time_step)?,
            dt_safety: float_arg("dt_safety", dt_safety, d.dt_safety)?,
            density_diffusion: float_arg(
                "density_diffusion",
                density_diffusion,
                d.density_diffusion,
            )?,
            density_tolerance: float_arg(
                "density_tolerance",
                density_tolerance,
                d.density_tolerance,
            )?,
            max_iterations: max_iterations
                .map(|m| int_arg("max_iterations", m, 1, 100_000))
                .transpose()?
                .map_or(d.max_iterations, |m| m as u32),
            preflight: choice_arg(preflight)?,
            particle_mass: choice_arg(particle_mass)?,
            viscosity_model: choice_arg(viscosity_model)?,
            artificial_viscosity: float_arg(
                "artificial_viscosity",
                artificial_viscosity,
                d.artificial_viscosity,
            )?,
            outside: choice_arg(outside)?,
        };
        let world = match precision {
            Precision::F64 => KernelWorld::new(params).map(AnyWorld::F64),
            Precision::F32 => KernelWorld::new(params).map(AnyWorld::F32),
        }
        .map_err(|e| to_py_err(py, e))?;
        let pool = match threads {
            None => default_pool(),
            Some(t) => Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t as usize)
                    .thread_name(|i| format!("sloshy-{i}"))
                    .build()
                    .map_err(|e| {
                        PyRuntimeError::new_err(format!("threads: cannot start {t} threads: {e}"))
                    })?,
            ),
        };
        Ok(Self {
            state: Mutex::new(State {
                world,
                poisoned: false,
            }),
            pool,
            threads: threads.map(|t| t as usize),
        })
    }

    /// Adds fluid particles. positions: (N, 2) array-like; velocities: (N, 2) array-like or
    /// None (at rest). Returns the new particles' indices (rows of the fluid arrays). Rejected
    /// input raises ValueError or TypeError and adds nothing.
    #[pyo3(signature = (positions, velocities=None))]
    fn add_fluid<'py>(
        &self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
        velocities: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let pos = points_arg(py, "positions", positions)?;
        let vel = velocities
            .map(|v| points_arg(py, "velocities", v))
            .transpose()?;
        let r = self
            .run(
                py,
                |world| with!(world, w => w.add_fluid(&pos, vel.as_deref())),
            )?
            .map_err(|e| to_py_err(py, e))?;
        Ok(index_range(py, r))
    }

    /// Adds wall (boundary) particles. positions: (M, 2) array-like. velocity: the walls'
    /// velocity, 2 numbers for all or (M, 2) (default at rest): with moving=False they stay in
    /// place and the velocity enters the viscous term only (a lid, a sliding plate); with
    /// moving=True they move at that velocity (moving may also be an (M,) bool array). Returns
    /// their indices (rows of the boundary arrays). Rejected input raises and adds nothing.
    /// motion: a motion law (a dict, see the user guide: {"sine": {"amplitude": (ax, ay),
    /// "period": T, "phase": phi}}, {"table": [[t, vx, vy], ...]} or {"rotate": {"centre":
    /// (x, y), "omega": w}}), evaluated in the core each step: the walls' velocity is the
    /// law's and, with moving (then True by default), so is their position, positions being
    /// where they are now; velocity is then not given.
    #[pyo3(signature = (positions, velocity=None, moving=None, motion=None), text_signature = "(self, positions, velocity=(0.0, 0.0), moving=False, motion=None)")]
    fn add_boundary<'py>(
        &self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
        velocity: Option<&Bound<'py, PyAny>>,
        moving: Option<&Bound<'py, PyAny>>,
        motion: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let pos = points_arg(py, "positions", positions)?;
        if let Some(m) = motion.filter(|m| !m.is_none()) {
            let law = super::motion::motion_arg(py, m)?;
            if velocity.is_some_and(|v| !v.is_none()) {
                return Err(PyValueError::new_err(
                    "velocity: a wall with a motion law takes its velocity from the law",
                ));
            }
            let moving = match moving.filter(|m| !m.is_none()) {
                None => true,
                Some(m) if m.is_instance_of::<pyo3::types::PyBool>() => m.extract()?,
                Some(_) => {
                    return Err(PyTypeError::new_err(
                        "moving: with a motion law, one flag for all (True or False)",
                    ))
                }
            };
            let r = self
                .run(
                    py,
                    |world| with!(world, w => w.add_walls_with_motion(&pos, law, moving)),
                )?
                .map_err(|e| to_py_err(py, e))?;
            return Ok(index_range(py, r));
        }
        let n = pos.len();
        // one velocity for all (2 numbers) or one per particle ((M, 2))
        let velocities = match velocity {
            None => vec![[0.0, 0.0]; n],
            Some(v) => {
                let shape: Vec<usize> = py
                    .import("numpy")?
                    .call_method1("shape", (v,))
                    .and_then(|s| s.extract())
                    .unwrap_or_default();
                if shape.len() == 2 {
                    let rows = points_arg(py, "velocity", v)?;
                    if rows.len() != n {
                        return Err(PyValueError::new_err(format!(
                            "velocity: has {} rows but positions has {n}",
                            rows.len()
                        )));
                    }
                    rows
                } else {
                    let v = numbers_arg(py, "velocity", v, 2)?;
                    vec![[v[0], v[1]]; n]
                }
            }
        };
        // one flag for all or one per particle
        let flags = match moving {
            None => vec![false; n],
            Some(m) if m.is_instance_of::<pyo3::types::PyBool>() => vec![m.extract::<bool>()?; n],
            Some(m) => {
                let arr = py.import("numpy")?.call_method1("asarray", (m,))?;
                if arr.getattr("ndim")?.extract::<usize>()? == 0 {
                    vec![bool_arg("moving", Some(m), false)?; n]
                } else {
                    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
                    if kind != "b" {
                        return Err(PyTypeError::new_err(
                            "moving: must be True, False or an array of booleans",
                        ));
                    }
                    let v: Vec<bool> = arr.call_method0("tolist")?.extract()?;
                    if v.len() != n {
                        return Err(PyValueError::new_err(format!(
                            "moving: has {} flags but positions has {n}",
                            v.len()
                        )));
                    }
                    v
                }
            }
        };
        let r = self
            .run(
                py,
                |world| with!(world, w => w.add_walls(&pos, &velocities, &flags)),
            )?
            .map_err(|e| to_py_err(py, e))?;
        Ok(index_range(py, r))
    }

    /// The walls' motion laws: {"motions": [the laws' dicts, as given], "law": (M,) int64,
    /// each wall particle's law (an index into motions; -1: none), "anchors": (M, 2) float64,
    /// where its law puts it at time 0}, in insertion order (checkpoints keep them).
    fn boundary_motions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (laws, law, anchors) = self.run(py, |world| with!(world, w => w.boundary_motions()))?;
        let d = PyDict::new(py);
        let dicts = laws
            .iter()
            .map(|m| super::motion::motion_dict(py, m))
            .collect::<PyResult<Vec<_>>>()?;
        d.set_item("motions", dicts)?;
        let law: Vec<i64> = law.iter().map(|k| k.map_or(-1, i64::from)).collect();
        d.set_item("law", law.into_pyarray(py))?;
        d.set_item("anchors", array2(py, anchors))?;
        Ok(d)
    }

    /// Whether each wall particle moves, (M,) bool, in insertion order.
    #[getter]
    fn boundary_moving<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let v = self.run(py, |world| with!(world, w => w.boundary_moving()))?;
        Ok(v.into_pyarray(py))
    }

    /// The clock as (steps, time, carry): the steps taken, the simulated time and the round-off
    /// its compensated sum carries to the next step (for checkpoints: a restored clock then
    /// ticks bitwise as the original).
    #[getter]
    fn clock(&self) -> PyResult<(u64, f64, f64)> {
        self.with_world(|world| with!(world, w => (w.steps(), w.time(), w.time_carry())))
    }

    /// Sets the clock (see `clock`), as when restoring a checkpoint. A clock past step 0 is a
    /// run in progress: the pre-flight checks (which are for a scene's start) are then not run
    /// again until the next change.
    #[pyo3(signature = (steps, time, carry = 0.0))]
    fn set_clock(&self, py: Python<'_>, steps: u64, time: f64, carry: f64) -> PyResult<()> {
        self.with_world(|world| with!(world, w => w.set_clock(steps, time, carry)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// The per-particle state the solver carries from step to step, as a dict from field name
    /// to a float64 array in insertion order: delta_sph {"densities"}, dfsph {"stiffness"}
    /// (its warm start), wcsph {}. With set_solver_state (and, with neighbor_lists,
    /// neighbor_state), what a checkpoint needs beyond the particles and the clock.
    fn solver_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, values) in self.with_world(|world| with!(world, w => w.solver_state()))? {
            d.set_item(name, values.into_pyarray(py))?;
        }
        Ok(d)
    }

    /// Restores solver_state(): a dict with exactly the fields this solver carries. Rejected
    /// input raises ValueError and changes nothing.
    fn set_solver_state(&self, py: Python<'_>, state: &Bound<'_, PyDict>) -> PyResult<()> {
        let mut fields: Vec<(String, Vec<f64>)> = Vec::new();
        for (k, v) in state.iter() {
            let name: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err("state: keys must be field names (str)"))?;
            let values: Vec<f64> = py
                .import("numpy")?
                .call_method1("asarray", (v, "float64"))?
                .call_method0("ravel")?
                .call_method0("tolist")?
                .extract()?;
            fields.push((name, values));
        }
        let fields: Vec<(&str, Vec<f64>)> = fields
            .iter_mut()
            .map(|(k, v)| (k.as_str(), std::mem::take(v)))
            .collect();
        self.run(py, |world| with!(world, w => w.set_solver_state(&fields)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// Where the fluid particles were when the neighbour lists were last built, an (n, 2)
    /// float64 array in insertion order (coordinates as the core stores them), or None
    /// without neighbor_lists or before the first step. With set_neighbor_state, what lets a
    /// checkpoint's run rebuild the lists the saved run had and continue bitwise identically.
    fn neighbor_state<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let build = self.with_world(|world| with!(world, w => w.neighbor_state()))?;
        Ok(build.map(|rows| array2(py, rows)))
    }

    /// Restores neighbor_state() (an (n, 2) array, one finite point per fluid particle): the
    /// next step builds the neighbour lists from these positions. Rejected input raises
    /// ValueError and changes nothing.
    fn set_neighbor_state(&self, py: Python<'_>, build: &Bound<'_, PyAny>) -> PyResult<()> {
        let rows = points_arg(py, "state", build)?;
        self.run(py, |world| with!(world, w => w.set_neighbor_state(&rows)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// Marks the pre-flight checks as done until the next change (for a caller that ran
    /// check() itself and reported its findings).
    fn skip_preflight(&self) -> PyResult<()> {
        self.with_world(|world| with!(world, w => w.skip_preflight()))
    }

    /// Every constructor argument of this world, as a dict (with dt as it is now).
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        let p = self.with_world(|world| with!(world, w => w.params().clone()))?;
        d.set_item("h", p.h)?;
        d.set_item("spacing", p.resolved_spacing())?;
        d.set_item("rest_density", p.rest_density)?;
        d.set_item("gravity", (p.gravity[0], p.gravity[1]))?;
        d.set_item("viscosity", p.viscosity)?;
        d.set_item("gamma", p.gamma)?;
        d.set_item("sound_speed", p.resolved_sound_speed())?;
        d.set_item("dt", p.dt)?;
        d.set_item("precision", self.precision()?)?;
        d.set_item(
            "domain",
            p.domain.map(|(lo, hi)| (lo[0], lo[1], hi[0], hi[1])),
        )?;
        d.set_item("eta", p.eta)?;
        d.set_item("clamp_pressure", p.clamp_pressure)?;
        d.set_item("viscosity_form", self.viscosity_form()?)?;
        d.set_item("threads", self.threads)?;
        d.set_item("neighbor_lists", p.neighbor_lists)?;
        d.set_item("neighbor_skin", p.neighbor_skin)?;
        d.set_item("periodic", (p.periodic[0], p.periodic[1]))?;
        d.set_item("body_force", (p.body_force[0], p.body_force[1]))?;
        d.set_item("ramp_time", p.ramp_time)?;
        d.set_item("wall_model", self.wall_model()?)?;
        d.set_item("wall_slip", self.wall_slip()?)?;
        d.set_item("background_pressure", p.background_pressure)?;
        d.set_item("particle_shifting", p.particle_shifting)?;
        d.set_item("surface_tension", p.surface_tension)?;
        d.set_item("kernel", p.kernel.name())?;
        d.set_item("solver", p.solver.name())?;
        d.set_item("time_step", p.time_step.name())?;
        d.set_item("dt_safety", p.dt_safety)?;
        d.set_item("density_diffusion", p.density_diffusion)?;
        d.set_item("density_tolerance", p.density_tolerance)?;
        d.set_item("max_iterations", p.max_iterations)?;
        d.set_item("preflight", p.preflight.name())?;
        d.set_item("particle_mass", p.particle_mass.name())?;
        d.set_item("viscosity_model", p.viscosity_model.name())?;
        d.set_item("artificial_viscosity", p.artificial_viscosity)?;
        d.set_item("outside", p.outside.name())?;
        Ok(d)
    }

    /// Adds an emitter, an open inflow: the line from `start` to `end` (2 numbers each) emits
    /// a row of fluid particles moving at `velocity` (2 numbers, crossing the line), `spacing`
    /// apart along it (None: the world's spacing; floor(length / spacing) particles, centred),
    /// now and each time the last row has moved one spacing on across the line, one spacing
    /// behind it. Returns the emitter's index. Not in a periodic world. Rejected input raises
    /// and changes nothing.
    #[pyo3(signature = (start, end, velocity, spacing=None))]
    fn add_emitter(
        &self,
        py: Python<'_>,
        start: &Bound<'_, PyAny>,
        end: &Bound<'_, PyAny>,
        velocity: &Bound<'_, PyAny>,
        spacing: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<usize> {
        let a = pair_arg(py, "start", Some(start), [0.0, 0.0])?;
        let b = pair_arg(py, "end", Some(end), [0.0, 0.0])?;
        let v = pair_arg(py, "velocity", Some(velocity), [0.0, 0.0])?;
        let dx = opt_float_arg("spacing", spacing)?;
        self.run(py, |world| with!(world, w => w.add_emitter(a, b, v, dx)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// Adds an outlet, an open outflow: the fluid particles inside the box lower..upper (2
    /// numbers each) at the end of each step are removed (counted in `removed`). Returns the
    /// outlet's index. Rejected input raises and changes nothing.
    fn add_outlet(
        &self,
        py: Python<'_>,
        lower: &Bound<'_, PyAny>,
        upper: &Bound<'_, PyAny>,
    ) -> PyResult<usize> {
        let lo = pair_arg(py, "lower", Some(lower), [0.0, 0.0])?;
        let hi = pair_arg(py, "upper", Some(upper), [0.0, 0.0])?;
        self.with_world(|world| with!(world, w => w.add_outlet(lo, hi)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// The emitters, each a dict: start, end, velocity, spacing, and rows, the rows in its
    /// buffer (which move at its velocity until one support radius past the line), oldest
    /// first, each (first id, end id, distance past the line).
    fn emitters<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let es = self.with_world(|world| with!(world, w => w.emitters().to_vec()))?;
        es.iter()
            .map(|e| {
                let d = PyDict::new(py);
                d.set_item("start", (e.start[0], e.start[1]))?;
                d.set_item("end", (e.end[0], e.end[1]))?;
                d.set_item("velocity", (e.velocity[0], e.velocity[1]))?;
                d.set_item("spacing", e.spacing)?;
                let rows: Vec<(u64, u64, f64)> = e
                    .rows
                    .iter()
                    .map(|r| (r.ids.start, r.ids.end, r.across))
                    .collect();
                d.set_item("rows", rows)?;
                Ok(d)
            })
            .collect()
    }

    /// The outlets, each a dict: lower, upper, and removed, the particles it has removed.
    fn outlets<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let os = self.with_world(|world| with!(world, w => w.outlets().to_vec()))?;
        os.iter()
            .map(|o| {
                let d = PyDict::new(py);
                d.set_item("lower", (o.lower[0], o.lower[1]))?;
                d.set_item("upper", (o.upper[0], o.upper[1]))?;
                d.set_item("removed", o.removed)?;
                Ok(d)
            })
            .collect()
    }

    /// The stable id of each fluid particle, (N,) int64, ascending: the order of every fluid
    /// array. Ids are handed out as particles are added or emitted and never reused, so a
    /// particle keeps its id while others come and go.
    #[getter]
    fn fluid_ids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let ids = self.with_world(|world| {
            with!(world, w => match w.fluid_ids() {
                Cow::Borrowed(ids) => ids.iter().map(|&i| i as i64).collect::<Vec<_>>(),
                // the ids of a world that never removed a particle, made for this call: turned
                // into i64 in their own buffer (the same size), not copied into another
                Cow::Owned(ids) => ids.into_iter().map(|i| i as i64).collect(),
            })
        })?;
        Ok(ids.into_pyarray(py))
    }

    /// Fluid particles removed so far (by the outlets and, with outside="remove", the domain).
    #[getter]
    fn removed(&self) -> PyResult<u64> {
        self.with_world(|world| with!(world, w => w.removed()))
    }

    /// Fluid particles emitted so far.
    #[getter]
    fn emitted(&self) -> PyResult<u64> {
        self.with_world(|world| with!(world, w => w.emitted()))
    }

    /// "error" (a fluid particle leaving the domain is a DivergenceError) or "remove" (it is
    /// removed at the end of the step).
    #[getter]
    fn outside(&self) -> PyResult<&'static str> {
        self.with_world(|world| with!(world, w => w.params().outside.name()))
    }

    /// The open boundaries' state, for checkpoints: a dict of fluid_ids, next_id, removed,
    /// emitted, emitters and outlets (as `emitters()` and `outlets()` give them).
    fn open_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("fluid_ids", self.fluid_ids(py)?)?;
        let (next, removed, emitted) =
            self.with_world(|world| with!(world, w => (w.next_id(), w.removed(), w.emitted())))?;
        d.set_item("next_id", next)?;
        d.set_item("removed", removed)?;
        d.set_item("emitted", emitted)?;
        d.set_item("emitters", self.emitters(py)?)?;
        d.set_item("outlets", self.outlets(py)?)?;
        Ok(d)
    }

    /// Restores `open_state()` on a world with its fluid (in id order) and no emitters or
    /// outlets yet. Rejected input raises and changes nothing.
    fn set_open_state(&self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let d = state
            .cast::<PyDict>()
            .map_err(|_| PyTypeError::new_err("state: must be a dict, as open_state() gives"))?;
        let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
            d.get_item(k)?
                .ok_or_else(|| PyValueError::new_err(format!("state: no {k:?}")))
        };
        let ids: Vec<u64> = get("fluid_ids")?
            .extract::<Vec<i64>>()
            .map_err(|_| PyTypeError::new_err("state.fluid_ids: must be integers"))?
            .into_iter()
            .map(|i| {
                u64::try_from(i).map_err(|_| PyValueError::new_err("state.fluid_ids: must be >= 0"))
            })
            .collect::<PyResult<_>>()?;
        let count = |k: &str| -> PyResult<u64> {
            get(k)?
                .extract::<u64>()
                .map_err(|_| PyTypeError::new_err(format!("state.{k}: must be an integer >= 0")))
        };
        let (next, removed, emitted) = (count("next_id")?, count("removed")?, count("emitted")?);
        let mut emitters = Vec::new();
        for e in get("emitters")?.try_iter()? {
            let e = e?;
            let item = |k: &str| -> PyResult<Bound<'_, PyAny>> {
                e.get_item(k)
                    .map_err(|_| PyValueError::new_err(format!("state.emitters: no {k:?}")))
            };
            let pair = |k: &str| -> PyResult<[f64; 2]> {
                pair_arg(
                    py,
                    &format!("state.emitters.{k}"),
                    Some(&item(k)?),
                    [0.0, 0.0],
                )
            };
            let rows: Vec<(u64, u64, f64)> = item("rows")?.extract().map_err(|_| {
                PyTypeError::new_err("state.emitters.rows: must be (first id, end id, across) rows")
            })?;
            emitters.push(crate::open::Emitter {
                start: pair("start")?,
                end: pair("end")?,
                velocity: pair("velocity")?,
                spacing: float_arg("state.emitters.spacing", Some(&item("spacing")?), 0.0)?,
                depth: 0.0,
                rows: rows
                    .into_iter()
                    .map(|(a, b, across)| crate::open::Row { ids: a..b, across })
                    .collect(),
            });
        }
        let mut outlets = Vec::new();
        for o in get("outlets")?.try_iter()? {
            let o = o?;
            let item = |k: &str| -> PyResult<Bound<'_, PyAny>> {
                o.get_item(k)
                    .map_err(|_| PyValueError::new_err(format!("state.outlets: no {k:?}")))
            };
            let pair = |k: &str| -> PyResult<[f64; 2]> {
                pair_arg(
                    py,
                    &format!("state.outlets.{k}"),
                    Some(&item(k)?),
                    [0.0, 0.0],
                )
            };
            outlets.push(crate::open::Outlet {
                lower: pair("lower")?,
                upper: pair("upper")?,
                removed: item("removed")?.extract().map_err(|_| {
                    PyTypeError::new_err("state.outlets.removed: must be an integer")
                })?,
            });
        }
        self.with_world(|world| {
            with!(world, w => w.restore_open(&ids, next, removed, emitted, emitters, outlets))
        })?
        .map_err(|e| to_py_err(py, e))
    }

    /// Sets the prescribed velocity of wall particles: indices (array-like of boundary indices,
    /// None: all) get `velocity` (2 numbers). Moving walls then move at it; walls in place show
    /// it to the viscous term. A path of any shape is followed piecewise by calling this between
    /// steps. Rejected input raises and changes nothing.
    #[pyo3(signature = (velocity, indices=None))]
    fn set_boundary_velocity(
        &self,
        py: Python<'_>,
        velocity: &Bound<'_, PyAny>,
        indices: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let v = numbers_arg(py, "velocity", velocity, 2)?;
        let ids = indices_arg(py, indices)?;
        self.run(
            py,
            |world| with!(world, w => w.set_wall_velocity(ids.as_deref(), [v[0], v[1]])),
        )?
        .map_err(|e| to_py_err(py, e))
    }

    /// Makes wall particles follow a motion law from now on: indices (array-like of boundary
    /// indices, None: all) follow `motion` (a dict, as add_boundary takes it) from where they
    /// are, or with None no law (they stand still where they are). A wave maker that starts
    /// or changes its stroke, a stirrer that changes speed. Walls added with moving=False
    /// stay in place under the law and only show its velocity (as with add_boundary). Rejected
    /// input raises and changes nothing.
    #[pyo3(signature = (motion, indices=None))]
    fn set_boundary_motion(
        &self,
        py: Python<'_>,
        motion: Option<&Bound<'_, PyAny>>,
        indices: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let law = match motion {
            Some(m) if !m.is_none() => Some(super::motion::motion_arg(py, m)?),
            _ => None,
        };
        let ids = indices_arg(py, indices)?;
        self.run(
            py,
            |world| with!(world, w => w.set_wall_motion(ids.as_deref(), law.clone())),
        )?
        .map_err(|e| to_py_err(py, e))
    }

    /// Advances n time steps (default 1) with the GIL released. Raises DivergenceError on a
    /// blow-up (the world keeps its state from before the failed step) and stops cleanly on
    /// Ctrl-C (KeyboardInterrupt) between two steps.
    #[pyo3(signature = (n=None), text_signature = "(self, n=1)")]
    fn step(&self, py: Python<'_>, n: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let n = n.map_or(Ok(1), |n| int_arg("n", n, 0, i64::MAX))?;
        if n > 0 {
            self.run_preflight(py)?;
        }
        let mut remaining = n as u64;
        let mut state = self.lock()?;
        while remaining > 0 {
            let done = self.run_on(&mut state, py, |world| {
                let start = Instant::now();
                with!(world, w => w.step_n_paused(remaining, || start.elapsed() > SIGNAL_CHECK))
            })?;
            remaining -= done.map_err(|e| to_py_err(py, e))?;
            py.check_signals()?;
        }
        Ok(())
    }

    /// Advances until the simulated time reaches `time` and returns the steps taken: with a
    /// fixed dt, round((time - t) / dt) steps; with time_step="adaptive", the fewest steps of at
    /// most the adaptive size that land on `time`, of equal length (each step re-chooses: the
    /// rest over the steps it still needs). GIL released; DivergenceError and
    /// Ctrl-C as for step().
    #[pyo3(signature = (time))]
    fn step_until(&self, py: Python<'_>, time: &Bound<'_, PyAny>) -> PyResult<u64> {
        let t_end = float_arg("time", Some(time), f64::NAN)?;
        if !t_end.is_finite() {
            return Err(PyValueError::new_err(format!(
                "time: must be finite, got {t_end}"
            )));
        }
        let start = self.with_world(|world| with!(world, w => w.steps()))?;
        if t_end > self.with_world(|world| with!(world, w => w.time()))? {
            self.run_preflight(py)?;
        }
        let mut state = self.lock()?;
        loop {
            let progress = self.run_on(&mut state, py, |world| {
                let start = Instant::now();
                with!(world, w => w.step_until_paused(t_end, || start.elapsed() > SIGNAL_CHECK))
            })?;
            let progress = progress.map_err(|e| to_py_err(py, e))?;
            py.check_signals()?;
            if progress == Progress::Done {
                break;
            }
        }
        Ok(with!(&state.world, w => w.steps()) - start)
    }

    /// Fluid positions, (N, 2) float64, in insertion order (a copy).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = self.run(py, |world| with!(world, w => w.positions()))?;
        Ok(array2(py, rows))
    }

    /// Fluid velocities, (N, 2) float64, in insertion order (a copy).
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = self.run(py, |world| with!(world, w => w.velocities()))?;
        Ok(array2(py, rows))
    }

    /// Fluid densities for the current positions, (N,) float64, in insertion order (a copy).
    #[getter]
    fn densities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self.run(py, |world| with!(world, w => w.densities()))?;
        Ok(v.into_pyarray(py))
    }

    /// Fluid pressures for the current positions, (N,) float64, in insertion order (a copy).
    #[getter]
    fn pressures<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self.run(py, |world| with!(world, w => w.pressures()))?;
        Ok(v.into_pyarray(py))
    }

    /// Boundary positions, (M, 2) float64, in insertion order (a copy).
    #[getter]
    fn boundary_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = self.run(py, |world| with!(world, w => w.boundary_positions()))?;
        Ok(array2(py, rows))
    }

    /// Boundary densities for the current fluid positions, (M,) float64 (a copy).
    #[getter]
    fn boundary_densities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self.run(py, |world| with!(world, w => w.boundary_densities()))?;
        Ok(v.into_pyarray(py))
    }

    /// Boundary pressures for the current fluid positions, (M,) float64 (a copy).
    #[getter]
    fn boundary_pressures<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self.run(py, |world| with!(world, w => w.boundary_pressures()))?;
        Ok(v.into_pyarray(py))
    }

    /// The fluid's fields at `points` ((P, 2) array-like, anywhere), as Shepard-normalised
    /// kernel interpolants over the fluid particles for the current positions: a dict from
    /// each name in `fields` ("pressure", "velocity", "density"; one name or a sequence) to a
    /// float64 array, (P,) for the scalars and (P, 2) for the velocity. NaN where no fluid
    /// particle is strictly within the support radius. Rejected input raises ValueError or
    /// TypeError naming the argument and changes nothing.
    #[pyo3(signature = (points, fields=None), text_signature = "(self, points, fields=('pressure', 'velocity', 'density'))")]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        fields: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let names: Vec<String> = match fields {
            None => Field::ALL.iter().map(|f| f.name().to_string()).collect(),
            Some(f) if f.is_instance_of::<pyo3::types::PyString>() => vec![f.extract()?],
            Some(f) => f
                .try_iter()
                .and_then(|it| it.map(|n| n.and_then(|n| n.extract::<String>())).collect())
                .map_err(|_| {
                    PyTypeError::new_err("fields: must be a field name or a sequence of them (str)")
                })?,
        };
        let fields = parse_fields(&names).map_err(|e| to_py_err(py, e))?;
        let pts = points_arg(py, "points", points)?;
        let values = self
            .run(py, |world| with!(world, w => w.sample(&pts, &fields)))?
            .map_err(|e| to_py_err(py, e))?;
        let d = PyDict::new(py);
        for (field, v) in fields.iter().zip(values) {
            if field.components() == 2 {
                let rows = v.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
                d.set_item(field.name(), array2(py, rows))?;
            } else {
                d.set_item(field.name(), v.into_pyarray(py))?;
            }
        }
        Ok(d)
    }

    /// Number of fluid particles.
    #[getter]
    fn n_fluid(&self) -> PyResult<usize> {
        self.with_world(|world| with!(world, w => w.n_fluid()))
    }

    /// Number of boundary particles.
    #[getter]
    fn n_boundary(&self) -> PyResult<usize> {
        self.with_world(|world| with!(world, w => w.n_boundary()))
    }

    /// Simulated time (sum of the steps' dt).
    #[getter]
    fn time(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.time()))
    }

    /// Number of steps taken.
    #[getter]
    fn steps(&self) -> PyResult<u64> {
        self.with_world(|world| with!(world, w => w.steps()))
    }

    /// Time step; may be changed between steps. With time_step="adaptive", the largest step
    /// allowed (last_dt is the step actually taken).
    #[getter]
    fn get_dt(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.dt()))
    }

    /// How many worker threads computed part of the last step's force pass (0 before the
    /// first step; at most `threads`): whether the work really split across threads.
    #[getter]
    fn force_pass_threads(&self) -> PyResult<u32> {
        self.with_world(|world| with!(world, w => w.force_pass_threads()))
    }

    /// The length of the last step taken (the adaptive step, or a fixed dt).
    #[getter]
    fn last_dt(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.last_dt()))
    }

    #[setter]
    fn set_dt(&self, py: Python<'_>, dt: &Bound<'_, PyAny>) -> PyResult<()> {
        let dt = float_arg("dt", Some(dt), f64::NAN)?;
        self.with_world(|world| with!(world, w => w.set_dt(dt)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// Smoothing length h.
    #[getter]
    fn h(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().h))
    }

    /// Particle spacing dx.
    #[getter]
    fn spacing(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().resolved_spacing()))
    }

    /// Rest density rho0.
    #[getter]
    fn rest_density(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().rest_density))
    }

    /// Body acceleration g as (gx, gy). Can be set on a live world (a tilting tank: one
    /// assignment per frame), validated as by the constructor (nothing changes on an error);
    /// before the first step a sound speed or dt derived from the scene follows, afterwards
    /// they stay; the pre-flight checks that the change affects run again before the next step.
    #[getter]
    fn gravity(&self) -> PyResult<(f64, f64)> {
        let g = self.with_world(|world| with!(world, w => w.params().gravity))?;
        Ok((g[0], g[1]))
    }

    #[setter]
    fn set_gravity(&self, py: Python<'_>, gravity: &Bound<'_, PyAny>) -> PyResult<()> {
        let g = pair_arg(py, "gravity", Some(gravity), [0.0, 0.0])?;
        self.with_world(|world| with!(world, w => w.set_gravity(g)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// Kinematic viscosity nu. Can be set on a live world, as gravity.
    #[getter]
    fn viscosity(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().viscosity))
    }

    #[setter]
    fn set_viscosity(&self, py: Python<'_>, viscosity: &Bound<'_, PyAny>) -> PyResult<()> {
        let nu = float_arg("viscosity", Some(viscosity), f64::NAN)?;
        self.with_world(|world| with!(world, w => w.set_viscosity(nu)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// Tait exponent gamma.
    #[getter]
    fn gamma(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().gamma))
    }

    /// Sound speed c0 in use.
    #[getter]
    fn sound_speed(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.sound_speed()))
    }

    /// Where the sound speed came from: "given", "seed" (|g| / eta) or "scene" (derived from
    /// the scene; see the constructor's sound_speed and describe()).
    #[getter]
    fn sound_speed_source(&self) -> PyResult<&'static str> {
        self.with_world(|world| {
            with!(world, w => match w.sound_speed_source() {
                SoundSpeedSource::Given => "given",
                SoundSpeedSource::Seed => "seed",
                SoundSpeedSource::Pending | SoundSpeedSource::Scene { .. } => "scene",
            })
        })
    }

    /// Where dt came from: "given" (or the seed's 5e-4 for a fixed step) or "scene" (an
    /// adaptive step's cap derived from the scene; see the constructor's dt and describe()).
    #[getter]
    fn dt_source(&self) -> PyResult<&'static str> {
        self.with_world(|world| {
            with!(world, w => match w.dt_source() {
                DtSource::Given => "given",
                DtSource::Scene { .. } => "scene",
            })
        })
    }

    /// Tait stiffness k = rho0 c0^2 / gamma.
    #[getter]
    fn stiffness(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.stiffness()))
    }

    /// Particle mass m0 (see particle_mass).
    #[getter]
    fn mass(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.mass()))
    }

    /// Kernel support radius (2h; quintic spline 3h).
    #[getter]
    fn support_radius(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.support_radius()))
    }

    /// "f64" or "f32".
    #[getter]
    fn precision(&self) -> PyResult<&'static str> {
        self.with_world(|world| with!(world, w => w.precision()))
    }

    /// The smoothing kernel: "cubic_spline", "wendland_c2" or "quintic_spline".
    #[getter]
    fn kernel(&self) -> PyResult<&'static str> {
        self.with_world(|world| with!(world, w => w.params().kernel.name()))
    }

    /// The pressure solver: "wcsph", "delta_sph" or "dfsph".
    #[getter]
    fn solver(&self) -> PyResult<&'static str> {
        self.with_world(|world| with!(world, w => w.params().solver.name()))
    }

    /// "lattice" or "seed": how the particle mass follows from the spacing.
    #[getter]
    fn particle_mass(&self) -> PyResult<&'static str> {
        self.with_world(|world| with!(world, w => w.params().particle_mass.name()))
    }

    /// "fixed" or "adaptive".
    #[getter]
    fn time_step(&self) -> PyResult<&'static str> {
        self.with_world(|world| with!(world, w => w.params().time_step.name()))
    }

    /// What the last step's pressure solve did, as a dict: density_iterations,
    /// divergence_iterations, density_error (the mean over the fluid of max(rho* - rho_lattice,
    /// 0) / rho0 of the densities the step predicts, after the solve) and converged (that
    /// error within density_tolerance, and both solves within max_iterations).
    /// DFSPH only; zeros for the explicit solvers.
    fn solver_stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let st = self.with_world(|world| with!(world, w => w.solver_stats()))?;
        let d = pyo3::types::PyDict::new(py);
        d.set_item("density_iterations", st.density_iterations)?;
        d.set_item("divergence_iterations", st.divergence_iterations)?;
        d.set_item("density_error", st.density_error)?;
        d.set_item("converged", st.converged)?;
        Ok(d)
    }

    /// The time-step limits of the current state, as a dict: for each condition ("cfl",
    /// "viscous", "force") its recommended and stability-limit dt (inf when it does not bind),
    /// "binding" (the condition with the smallest limit), "recommended_dt", "stable_dt",
    /// "max_speed" and "max_acceleration".
    fn step_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (l, stab) = self.run(
            py,
            |world| with!(world, w => (w.step_limits(), w.stability_coefficients())),
        )?;
        let d = pyo3::types::PyDict::new(py);
        for c in [Condition::Acoustic, Condition::Viscous, Condition::Force] {
            d.set_item(c.name(), (l.limit(c, &RECOMMENDED), l.limit(c, &stab)))?;
        }
        let (rec, cond) = l.binding(&RECOMMENDED);
        d.set_item("binding", cond.name())?;
        d.set_item("recommended_dt", rec)?;
        d.set_item("stable_dt", l.binding(&stab).0)?;
        d.set_item("max_speed", l.max_speed)?;
        d.set_item("max_acceleration", l.max_acceleration)?;
        Ok(d)
    }

    /// Runs the pre-flight checks now and returns their findings as (code, message) pairs
    /// (empty when all is well). Codes: "coincident_particles", "close_particles",
    /// "fluid_in_wall", "kernel_resolution" (the kernel sums a lattice more than 1 % off rest
    /// density at this h / dx), "dt_above_limit" (a fixed dt, or an adaptive dt_safety, above
    /// the solver's stability limit).
    fn check(&self, py: Python<'_>) -> PyResult<Vec<(&'static str, String)>> {
        let found = self.run(py, |world| with!(world, w => w.preflight()))?;
        Ok(found.into_iter().map(|f| (f.code, f.message)).collect())
    }

    /// A description of the world: solver, kernel, precision, the phases that run and those
    /// that are off, walls, and the time-step limits of the current state with the binding
    /// one.
    fn describe(&self, py: Python<'_>) -> PyResult<String> {
        self.run(py, |world| with!(world, w => w.describe()))
    }

    /// (xmin, ymin, xmax, ymax) or None.
    #[getter]
    fn domain(&self) -> PyResult<Option<(f64, f64, f64, f64)>> {
        Ok(self
            .with_world(|world| with!(world, w => w.params().domain))?
            .map(|(lo, hi)| (lo[0], lo[1], hi[0], hi[1])))
    }

    /// Whether negative pressures are clamped to 0.
    #[getter]
    fn clamp_pressure(&self) -> PyResult<bool> {
        self.with_world(|world| with!(world, w => w.params().clamp_pressure))
    }

    /// "laminar" or "artificial".
    #[getter]
    fn viscosity_model(&self) -> PyResult<&'static str> {
        Ok(self
            .with_world(|world| with!(world, w => w.params().viscosity_model))?
            .name())
    }

    /// alpha of the artificial viscosity.
    #[getter]
    fn artificial_viscosity(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().artificial_viscosity))
    }

    /// "symmetric" or "seed".
    #[getter]
    fn viscosity_form(&self) -> PyResult<&'static str> {
        Ok(self
            .with_world(|world| with!(world, w => w.params().viscosity_form))?
            .name())
    }

    /// Periodic axes (x, y).
    #[getter]
    fn periodic(&self) -> PyResult<(bool, bool)> {
        let p = self.with_world(|world| with!(world, w => w.params().periodic))?;
        Ok((p[0], p[1]))
    }

    /// The extra body acceleration (fx, fy). Can be set on a live world, as gravity.
    #[getter]
    fn body_force(&self) -> PyResult<(f64, f64)> {
        let b = self.with_world(|world| with!(world, w => w.params().body_force))?;
        Ok((b[0], b[1]))
    }

    #[setter]
    fn set_body_force(&self, py: Python<'_>, body_force: &Bound<'_, PyAny>) -> PyResult<()> {
        let f = pair_arg(py, "body_force", Some(body_force), [0.0, 0.0])?;
        self.with_world(|world| with!(world, w => w.set_body_force(f)))?
            .map_err(|e| to_py_err(py, e))
    }

    /// Time over which gravity and the body force ramp in (0: none).
    #[getter]
    fn ramp_time(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().ramp_time))
    }

    /// Background pressure added to the equation of state.
    #[getter]
    fn background_pressure(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().background_pressure))
    }

    /// Particle shifting coefficient (0: off).
    #[getter]
    fn particle_shifting(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().particle_shifting))
    }

    /// Surface tension coefficient gamma (Akinci et al. 2013; 0: off).
    #[getter]
    fn surface_tension(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().surface_tension))
    }

    /// "summation" or "adami".
    #[getter]
    fn wall_model(&self) -> PyResult<&'static str> {
        Ok(self
            .with_world(|world| with!(world, w => w.params().wall_model))?
            .name())
    }

    /// "no-slip" or "free-slip".
    #[getter]
    fn wall_slip(&self) -> PyResult<&'static str> {
        Ok(self
            .with_world(|world| with!(world, w => w.params().wall_slip))?
            .name())
    }

    /// Prescribed wall velocities, (M, 2) float64, in insertion order (a copy).
    #[getter]
    fn boundary_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = self.run(py, |world| with!(world, w => w.boundary_velocities()))?;
        Ok(array2(py, rows))
    }

    /// Whether the fluid passes read Verlet neighbour lists (see the class docstring).
    #[getter]
    fn neighbor_lists(&self) -> PyResult<bool> {
        self.with_world(|world| with!(world, w => w.params().neighbor_lists))
    }

    /// The neighbour lists' skin, in units of h.
    #[getter]
    fn neighbor_skin(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.params().neighbor_skin))
    }

    /// How many times the neighbour lists were built so far (0 without them).
    #[getter]
    fn neighbor_builds(&self) -> PyResult<u64> {
        self.with_world(|world| with!(world, w => w.neighbor_builds()))
    }

    /// Worker threads of this world (None: the shared pool of all cores).
    #[getter]
    fn threads(&self) -> Option<usize> {
        self.threads
    }

    /// Total fluid mass, m0 N (conserved exactly).
    fn total_mass(&self) -> PyResult<f64> {
        self.with_world(|world| with!(world, w => w.total_mass()))
    }

    /// Kinetic energy of the fluid, sum of m0 |v|^2 / 2.
    fn kinetic_energy(&self, py: Python<'_>) -> PyResult<f64> {
        self.run(py, |world| with!(world, w => w.kinetic_energy()))
    }

    /// Linear momentum of the fluid, sum of m0 v, as a (2,) float64 array.
    fn linear_momentum<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let m = self.run(py, |world| with!(world, w => w.linear_momentum()))?;
        Ok(m.to_vec().into_pyarray(py))
    }

    /// Largest fluid compression, max_i (rho_i / rho0 - 1), for the current positions.
    fn max_density_error(&self, py: Python<'_>) -> PyResult<f64> {
        self.run(py, |world| with!(world, w => w.max_density_error()))
    }

    /// Ordered pairs (i, j), i != j, of fluid particles closer than the support radius, as
    /// a (P, 2) int64 array of fluid indices, sorted.
    fn neighbor_pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let p = self.run(py, |world| with!(world, w => w.fluid_pairs()))?;
        Ok(pairs_array(py, p))
    }

    /// Pairs (fluid i, boundary b) closer than the support radius, as a (P, 2) int64 array,
    /// sorted.
    fn boundary_neighbor_pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let p = self.run(py, |world| with!(world, w => w.boundary_pairs()))?;
        Ok(pairs_array(py, p))
    }

    /// Writes a checkpoint of this world to `path` (.npz, written atomically); see
    /// sloshy.checkpoint. Returns the path.
    fn save<'py>(slf: &Bound<'py, Self>, path: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        py.import("sloshy.checkpoint")?
            .call_method1("save", (slf, path))
    }

    /// The world saved at `path` by save().
    #[staticmethod]
    fn load<'py>(py: Python<'py>, path: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        py.import("sloshy.checkpoint")?
            .call_method1("load", (path,))
    }

    /// Pickling goes through the checkpoint state.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let m = py.import("sloshy.checkpoint")?;
        let state = m.call_method1("state", (slf,))?;
        (m.getattr("from_state")?, (state,))
            .into_pyobject(py)
            .map(|t| t.into_any())
    }

    /// Draws the particles with matplotlib (fluid coloured by `color`: "speed", "pressure" or
    /// "density"; walls in grey) on `ax` (default: a new figure). The colour scale spans
    /// vmin..vmax, by default the fluid's 1st to 99th percentile (speed: 0 to the 99th), so
    /// that a few extreme particles do not wash out the rest. Returns the axes.
    #[pyo3(signature = (ax=None, color="speed", size=None, vmin=None, vmax=None))]
    fn plot<'py>(
        slf: &Bound<'py, Self>,
        ax: Option<&Bound<'py, PyAny>>,
        color: &str,
        size: Option<f64>,
        vmin: Option<f64>,
        vmax: Option<f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        py.import("sloshy.plotting")?
            .call_method1("plot", (slf, ax, color, size, vmin, vmax))
    }

    /// The world's size, clock and main parameters (without waiting for a busy world).
    fn __repr__(&self) -> String {
        self.with_world(|world| with!(world, w => format!(
            "SphWorld(n_fluid={}, n_boundary={}, steps={}, time={}, h={}, dt={}, precision={:?})",
            w.n_fluid(), w.n_boundary(), w.steps(), w.time(), w.params().h, w.dt(), w.precision()
        )))
        .unwrap_or_else(|_| "SphWorld(<busy in another thread>)".to_string())
    }
}
