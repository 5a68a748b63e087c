//! The [`World`]: it owns the state (parameters, fluid and wall particles, neighbours, the
//! solver's state, the clock) and runs [`World::step`], the seed's phases in order. The
//! phases themselves are in `sph`, `boundary` and `solver`; the checks and reports that read
//! the world are in `preflight`, `timestep` and `diagnostics`.

use crate::aabb::{unbounded_along, wrap, Aabb};
use crate::boundary;
use crate::diagnostics::{self, Report};
use crate::eos::Tait;
use crate::error::SphError;
use crate::kernel::{CubicSpline, Kernel, SmoothingKernel};
use crate::motion::Motion;
use crate::neighbors::{CellGrid, NeighborLists};
use crate::open::{retain_flagged, Emitter, Ids, Outlet, Row};
use crate::par::Chunked;
use crate::params::{
    positive, scene_sound_speed, scene_speed, Choice, DtSource, Outside, Params, ParticleMass,
    PreflightMode, SoundSpeedRule, SoundSpeedSource, TimeStep, WallModel, WallSlip,
};
use crate::particles::{to_insertion_order, Fluid, Walls, MAX_PARTICLES, MIN_LEN};
use crate::preflight::{self, Checks, Finding};
use crate::probes::{self, Field, Probe};
use crate::real::{vec_from, vec_to, Real, Vector};
use crate::solver::{Methods, Phase, SolverStats};
use crate::sph::{self, Fault, Shifting};
use crate::timestep::{self, scene_dt, StepLimits};
use rayon::prelude::*;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

/// A 2D SPH world: fluid particles, fixed boundary particles and the solver state, in
/// precision `T` with kernel `K`.
/// Bit t set for each rayon worker t that took part in a pass (a copy keeps the bits).
#[derive(Debug, Default)]
struct ThreadMask(AtomicU64);

impl Clone for ThreadMask {
    fn clone(&self) -> Self {
        Self(AtomicU64::new(self.0.load(Ordering::Relaxed)))
    }
}

#[derive(Clone, Debug)]
pub struct World<T: Real, K: Kernel = CubicSpline> {
    params: Params,
    kernel: SmoothingKernel<T, K>,
    /// Particle mass m0 (see `ParticleMass`).
    mass: T,
    /// The density a particle inside a full lattice at rest sums to, m0 sum_k W(|k| dx).
    lattice_density: f64,
    /// sum_k W(|k| dx) over a full lattice (1 / dx^2 for an exact kernel).
    lattice_sum: f64,
    eos: Tait<T>,
    /// Where the sound speed in `params` came from.
    sound_speed_source: SoundSpeedSource,
    /// Where dt in `params` came from.
    dt_source: DtSource,
    /// The walls' motion laws, as given (world coordinates).
    motions: Vec<Motion>,
    nu: T,
    /// The time step of the next (adaptive: the last) step, in precision T and in f64.
    dt: T,
    dt_now: f64,
    domain: Option<Aabb<T>>,
    /// Where local coordinates are 0: in f32 the domain's lower corner, else (0, 0).
    /// Positions are stored as x - origin and reported as local + origin, in f64.
    origin: [f64; 2],
    /// Periodic axes: (lower edge, period), in local coordinates.
    periods: [Option<(f64, f64)>; 2],
    fluid: Fluid<T>,
    /// Fluid accelerations of the step in progress (rewritten by every force pass; between the
    /// integration and the next force pass, the new positions and then the old ones).
    acc: Vec<T::V>,
    /// Bit t set for each rayon worker t that computed part of the last force pass.
    force_threads: ThreadMask,
    /// Scratch of one vector a particle: a re-sorted array, then the integrated velocities,
    /// until a swap makes it current. (The integrated positions go over the spent
    /// accelerations in `acc`, which then hold the positions before the step.)
    next: Vec<T::V>,
    /// Concentration gradients for particle shifting (empty when off).
    shift: Vec<T::V>,
    /// Surface normals for the surface tension (empty when off).
    normals: Vec<T::V>,
    grid: CellGrid<T>,
    /// The fluid's Verlet neighbour lists (with `params.neighbor_lists`; see [`Verlet`]).
    verlet: Verlet<T>,
    walls: Walls<T>,
    /// The solver and its state.
    method: Methods<T>,
    /// Grid, densities and pressures match the current positions.
    fresh: bool,
    /// The pre-flight checks due before the next step.
    due: Due,
    steps: u64,
    time: f64,
    /// Round-off lost from `time` so far (Kahan summation), so that 2000 steps of 5e-4 are
    /// t = 1 and not 0.9999999999999453.
    time_carry: f64,
    /// The fluid particles' stable ids (by insertion rank) and the counts of particles removed
    /// and emitted.
    ids: Ids,
    /// Emitting lines (open inflow).
    emitters: Vec<Emitter>,
    /// Boxes that remove the fluid entering them (open outflow).
    outlets: Vec<Outlet>,
}

/// The Verlet neighbour lists and what they were built from: the grid (cells of the support
/// radius plus the skin) and the lists are rebuilt only once some particle has moved half the
/// skin from where it was at the build. Every grid query stays exact in between: two particles
/// within the support radius now were within support + skin at the build, so each lies in the
/// other's 3 x 3 block of cells and in the listed half shell.
#[derive(Clone, Debug, Default)]
struct Verlet<T: Real> {
    lists: NeighborLists,
    /// The fluid's positions at the build (grid order).
    x_build: Vec<T::V>,
    /// The lists hold the current slots' pairs (false: the next neighbour phase builds).
    built: bool,
    /// `x_build` holds restored build positions (a checkpoint's): the next build sorts by
    /// them, so that a resumed run lists what the saved one had listed.
    restored: bool,
    /// Builds so far.
    builds: u64,
    /// The lists' reach and the displacement past which they are rebuilt ([`list_reach`]).
    reach: f64,
    half_skin: f64,
}

/// Which pre-flight checks are due before the next step (ordered: a later one includes the
/// earlier).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Due {
    /// None: they ran (or were not wanted) since the last change.
    Nothing,
    /// The time-step checks only: dt changed in a run in progress.
    TimeStep,
    /// All of them: particles added, or dt set before the first step.
    All,
}

/// How far [`World::step_until_paused`] got.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// The clock reached the end time.
    Done,
    /// `pause` asked to stop first; call again to go on.
    Paused,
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
        let mut params = params;
        let sound_speed_source = match (params.sound_speed, params.sound_speed_rule) {
            (Some(_), _) => SoundSpeedSource::Given,
            (None, SoundSpeedRule::Seed) => SoundSpeedSource::Seed,
            (None, SoundSpeedRule::Scene) => SoundSpeedSource::Pending,
        };
        params.sound_speed = Some(match sound_speed_source {
            SoundSpeedSource::Pending => {
                scene_sound_speed(norm(params.body_acceleration(f64::INFINITY)), params.h, 0.0)
            }
            _ => params.resolved_sound_speed(),
        });
        let c0 = params.resolved_sound_speed();
        let dt_source = if params.dt_from_scene && params.time_step == TimeStep::Adaptive {
            let speed = scene_speed(norm(params.body_acceleration(f64::INFINITY)), params.h, 0.0);
            params.dt = scene_dt(params.h, speed).unwrap_or(Params::default().dt);
            DtSource::Scene {
                speed,
                pending: true,
            }
        } else {
            DtSource::Given
        };
        let kernel = SmoothingKernel::<T, K>::new(params.h);
        // what a particle inside a full lattice at rest sums, sum_k W(|k| dx)
        let lattice_sum = SmoothingKernel::<f64, K>::new(params.h).lattice_sum(dx);
        let mass = match params.particle_mass {
            ParticleMass::Lattice => params.rest_density / lattice_sum,
            ParticleMass::Seed => params.rest_density * dx * dx,
        };
        let eos = Tait::with_background(
            params.rest_density,
            c0,
            params.gamma,
            params.clamp_pressure,
            params.background_pressure,
        );
        representable::<T>(&[
            ("sound_speed", params.rest_density * c0 * c0 / params.gamma),
            ("spacing", mass),
            ("h", K::NORM_2D / (params.h * params.h * params.h)),
            ("dt", params.dt),
            // rho^2 appears in the pressure force; leave room for 1000-fold compression
            ("rest_density", (1e3 * params.rest_density).powi(2)),
        ])?;
        representable::<T>(&live_constants(&params))?;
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
        // with neighbour lists, cells as wide as the lists' reach (support + skin): the grid
        // then stays valid while the lists do
        let (reach, half_skin) = list_reach(&params, support.to_f64());
        let mut grid = CellGrid::new(T::from_f64(reach));
        for (axis, p) in periods.iter().enumerate() {
            if let Some((lo, period)) = p {
                grid.set_periodic(axis, *lo, *period);
            }
        }
        // the walls' cells as wide as the lists' reach too (each fluid particle's wall
        // neighbours are listed at a build)
        let walls = Walls::new(
            T::from_f64(reach),
            periods,
            params.wall_slip == WallSlip::NoSlip,
            params.wall_model == WallModel::Adami,
        );
        let mass = T::from_f64(mass);
        let lattice_density = mass.to_f64() * lattice_sum;
        Ok(Self {
            kernel,
            mass,
            lattice_density,
            lattice_sum,
            eos,
            sound_speed_source,
            dt_source,
            motions: Vec::new(),
            nu: T::from_f64(params.viscosity),
            dt: T::from_f64(params.dt),
            dt_now: params.dt,
            method: Methods::new(params.solver),
            domain: params
                .domain
                .map(|(lo, hi)| Aabb::new(local::<T>(lo, origin), local::<T>(hi, origin))),
            origin,
            fluid: Fluid::default(),
            acc: Vec::new(),
            force_threads: ThreadMask::default(),
            next: Vec::new(),
            shift: Vec::new(),
            normals: Vec::new(),
            verlet: Verlet {
                reach,
                half_skin,
                ..Verlet::default()
            },
            grid,
            walls,
            periods,
            fresh: false,
            due: Due::All,
            steps: 0,
            time: 0.0,
            time_carry: 0.0,
            ids: Ids::default(),
            emitters: Vec::new(),
            outlets: Vec::new(),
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
        let (periods, origin) = (self.periods, self.origin);
        let x = positions
            .iter()
            .map(|&p| wrap::<T>(local::<T>(p, origin), &periods));
        let r = match velocities {
            Some(v) => self.push_fluid(x, v.iter().map(|&p| vec_from::<T>(p))),
            None => self.push_fluid(x, std::iter::repeat(T::V::ZERO)),
        };
        self.changed();
        self.derive_from_scene();
        Ok(r)
    }

    /// Appends fluid particles at local positions `x` with velocities `v` (the first as many
    /// as `x` has), all checked, with the next ids; returns their ranks.
    fn push_fluid(
        &mut self,
        x: impl ExactSizeIterator<Item = T::V>,
        v: impl Iterator<Item = T::V>,
    ) -> Range<usize> {
        let n0 = self.n_fluid();
        let n = n0 + x.len();
        let rho_new = self
            .method
            .get_ref::<K>()
            .initial_density(self.lattice_density)
            .unwrap_or(T::ZERO);
        let f = &mut self.fluid;
        f.x.extend(x);
        f.v.extend(v.take(n - n0));
        f.id.extend(n0 as u32..n as u32);
        self.ids.push(n - n0);
        self.walls.fit_grid(n);
        // a density that is state starts where the method says; a summed one is recomputed
        f.rho.resize(n, rho_new);
        f.pr.resize(n, T::ZERO);
        self.acc.resize(n, T::V::ZERO);
        n0..n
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
        self.check_new_walls(positions)?;
        let n0 = self.n_boundary();
        if !positions.is_empty() {
            let (periods, origin) = (self.periods, self.origin);
            let pts: Vec<T::V> = positions
                .iter()
                .map(|&p| wrap::<T>(local::<T>(p, origin), &periods))
                .collect();
            let vel: Vec<T::V> = velocities.iter().map(|&v| vec_from::<T>(v)).collect();
            self.walls.append(&pts, &vel, moving);
            self.rebuild_walls();
            self.changed();
            self.derive_from_scene();
        }
        Ok(n0..self.n_boundary())
    }

    /// Adds wall particles at `positions` (now, at the world's time) that follow `motion`:
    /// their velocity is the law's at every step and, with `moving`, so is their position
    /// (else they stay where they are, a wall in place whose velocity the viscous term sees:
    /// a lid with a varying speed, a cylinder spinning in place). Returns their insertion
    /// indices; on error nothing is added.
    pub fn add_walls_with_motion(
        &mut self,
        positions: &[[f64; 2]],
        motion: Motion,
        moving: bool,
    ) -> Result<Range<usize>, SphError> {
        self.check_law(&motion)?;
        self.check_new_walls(positions)?;
        let n0 = self.n_boundary();
        if positions.is_empty() {
            return Ok(n0..n0);
        }
        let (periods, origin) = (self.periods, self.origin);
        let local_law = self.local_law(&motion);
        let pts: Vec<T::V> = positions
            .iter()
            .map(|&p| wrap::<T>(local::<T>(p, origin), &periods))
            .collect();
        // where the law puts them at its time 0 (a wall in place stays where it is), from the
        // positions as given: not wrapped, so that a checkpoint's anchors come back bitwise
        let anchors: Vec<T::V> = positions
            .iter()
            .zip(&pts)
            .map(|(&p, &wrapped)| {
                let p = local::<T>(p, origin);
                if moving {
                    vec_from::<T>(local_law.anchor_of(vec_to::<T>(p), self.time))
                } else {
                    wrapped
                }
            })
            .collect();
        self.walls
            .append_with_law(&pts, &anchors, local_law, moving, self.time);
        self.motions.push(motion);
        self.rebuild_walls();
        self.changed();
        self.derive_from_scene();
        Ok(n0..self.n_boundary())
    }

    /// Checks a motion law: its numbers, and no rotation in a periodic world.
    fn check_law(&self, motion: &Motion) -> Result<(), SphError> {
        motion.validate()?;
        if matches!(motion, Motion::Rotate { .. }) && self.periods.iter().any(Option::is_some) {
            return Err(SphError::invalid(
                "motion",
                "a rotation is not supported in a periodic world (a body across the seam has \
                 no one centre to turn about); translations are",
            ));
        }
        Ok(())
    }

    /// A law in the walls' local coordinates (f32 positions are relative to `origin`).
    fn local_law(&self, motion: &Motion) -> Motion {
        let origin = self.origin;
        match motion {
            Motion::Rotate { centre, turn } => Motion::Rotate {
                centre: [centre[0] - origin[0], centre[1] - origin[1]],
                turn: turn.clone(),
            },
            m => m.clone(),
        }
    }

    /// Checks boundary insertion indices (None: all).
    fn check_wall_ids(&self, ids: Option<&[usize]>) -> Result<(), SphError> {
        match ids.and_then(|ids| ids.iter().find(|&&i| i >= self.n_boundary())) {
            Some(bad) => Err(SphError::invalid(
                "indices",
                format!(
                    "{bad} is not a boundary particle (there are {})",
                    self.n_boundary()
                ),
            )),
            None => Ok(()),
        }
    }

    /// Checks the positions of new wall particles: within the particle limit and valid
    /// positions (walls need not lie in the domain).
    fn check_new_walls(&self, positions: &[[f64; 2]]) -> Result<(), SphError> {
        if self.n_boundary() + positions.len() > MAX_PARTICLES {
            return Err(SphError::invalid(
                "positions",
                format!("a world holds at most {MAX_PARTICLES} boundary particles"),
            ));
        }
        self.check_points("positions", positions, true, false)
    }

    /// The motion laws of the walls (as given), each wall particle's law (an index into them,
    /// None without), and each one's anchor: where its law puts it at time 0 (world
    /// coordinates), in insertion order. A world rebuilt from them (a checkpoint) follows
    /// the same laws bitwise.
    pub fn boundary_motions(&self) -> (Vec<Motion>, Vec<Option<u32>>, Vec<[f64; 2]>) {
        let (_, law, anchor) = self.walls.laws();
        let anchor = anchor.iter().map(|&a| self.global(a)).collect();
        (self.motions.clone(), law, anchor)
    }

    /// Whether each wall particle moves, in insertion order.
    pub fn boundary_moving(&self) -> Vec<bool> {
        self.walls.moving()
    }

    /// Sets the step count, the simulated time and the round-off carried in the time sum
    /// ([`World::time_carry`]; 0 for a fresh clock), as when restoring a checkpoint. A clock
    /// past step 0 is a run in progress: its start passed the pre-flight checks (and a splash
    /// may well hold particles closer than half a spacing), so they are not run again until
    /// the next change.
    pub fn set_clock(&mut self, steps: u64, time: f64, carry: f64) -> Result<(), SphError> {
        for (name, x) in [("time", time), ("carry", carry)] {
            if !x.is_finite() {
                return Err(SphError::invalid(name, format!("must be finite, got {x}")));
            }
        }
        self.steps = steps;
        self.time = time;
        self.time_carry = carry;
        if self.walls.has_laws() {
            // walls that follow a law are where it puts them at this time
            self.walls.apply_laws(time, true);
            self.rebuild_walls();
            self.fresh = false;
        }
        if steps > 0 {
            self.due = Due::Nothing;
        }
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
        self.check_wall_ids(ids)?;
        let all: Vec<usize>;
        let chosen = match ids {
            Some(ids) => ids,
            None => {
                all = (0..self.n_boundary()).collect();
                &all
            }
        };
        if let Some(i) = self.walls.follows_law(chosen) {
            return Err(SphError::invalid(
                "indices",
                format!(
                    "wall particle {i} follows a motion law, which sets its velocity (give \
                     the indices of the others)"
                ),
            ));
        }
        self.walls.set_velocity(ids, vec_from::<T>(velocity));
        self.fresh = false;
        self.derive_from_scene();
        Ok(())
    }

    /// Makes the wall particles with insertion indices `ids` (all when None) follow `motion`
    /// from now on, from where they are (a live world: a wave maker that starts, a stirrer
    /// that changes its law), or with None no law (they stand still where they are). Checked
    /// as [`World::add_walls_with_motion`] checks a law; on an error nothing changes. The
    /// walls' velocity (and a moving wall's position) is the law's from the next step; the
    /// time-step checks run again before it, all the pre-flight checks before the first step.
    pub fn set_wall_motion(
        &mut self,
        ids: Option<&[usize]>,
        motion: Option<Motion>,
    ) -> Result<(), SphError> {
        if let Some(m) = &motion {
            self.check_law(m)?;
        }
        self.check_wall_ids(ids)?;
        let local_law = motion.as_ref().map(|m| self.local_law(m));
        self.walls.set_law(ids, local_law, self.time);
        if let Some(m) = motion {
            self.motions.push(m);
        }
        self.rebuild_walls();
        self.walls.drop_fluid_lists();
        self.fresh = false;
        self.recheck_time_step();
        self.derive_from_scene();
        Ok(())
    }

    /// Before the first step, a sound speed ([`SoundSpeedRule::Scene`]) and an adaptive step's
    /// cap ([`Params::dt_from_scene`]) derived from the scene follow the particles present:
    /// called whenever fluid or walls are added or a wall's velocity is set. From the first
    /// step on (and for a given or the seed's value) nothing changes.
    fn derive_from_scene(&mut self) {
        let c0_derived = matches!(
            self.sound_speed_source,
            SoundSpeedSource::Pending | SoundSpeedSource::Scene { .. }
        );
        let dt_derived = matches!(self.dt_source, DtSource::Scene { .. });
        if !(c0_derived || dt_derived) || self.steps > 0 {
            return;
        }
        let a = self.params.body_acceleration(f64::INFINITY);
        // without fluid, as for a fluid one smoothing length high at rest
        let pending = self.fluid.is_empty();
        let (height, speed) = if pending {
            (self.params.h, 0.0)
        } else {
            // fluid an emitter feeds in may fall as far as the walls reach
            let extent = if self.emitters.is_empty() {
                timestep::extent_along::<T>(a, &self.fluid.x)
            } else {
                let all: Vec<T::V> = self.fluid.x.iter().chain(&self.walls.x).copied().collect();
                timestep::extent_along::<T>(a, &all)
            };
            (
                extent + self.params.resolved_spacing(),
                timestep::max_norm::<T>(&self.fluid.v)
                    .max(timestep::max_norm::<T>(&self.walls.velocity))
                    .max(self.walls.peak_law_speed()),
            )
        };
        if dt_derived {
            let u = scene_speed(norm(a), height, speed);
            self.dt_source = DtSource::Scene { speed: u, pending };
            // without a speed (no body acceleration, nothing moving) the seed's dt; a derived
            // one is positive and finite, and one that T cannot hold keeps the last
            let dt = scene_dt(self.params.h, u).unwrap_or(Params::default().dt);
            if dt != self.params.dt {
                let _ = self.set_dt_value(dt);
            }
        }
        if !c0_derived {
            return;
        }
        let c0 = scene_sound_speed(norm(a), height, speed);
        self.sound_speed_source = if pending {
            SoundSpeedSource::Pending
        } else {
            SoundSpeedSource::Scene { height, speed }
        };
        if self.params.sound_speed == Some(c0) {
            return;
        }
        self.params.sound_speed = Some(c0);
        self.eos = Tait::with_background(
            self.params.rest_density,
            c0,
            self.params.gamma,
            self.params.clamp_pressure,
            self.params.background_pressure,
        );
        self.rebuild_walls();
        self.changed();
    }

    /// Where dt (an adaptive step's cap) came from.
    pub fn dt_source(&self) -> DtSource {
        self.dt_source
    }

    /// Where the sound speed came from.
    pub fn sound_speed_source(&self) -> SoundSpeedSource {
        self.sound_speed_source
    }

    /// Advances one time step, in the seed's order. On a blow-up the world keeps its state from
    /// before the step and the error names the step and the particle.
    pub fn step(&mut self) -> Result<(), SphError> {
        self.step_capped(f64::INFINITY)
    }

    /// One step of at most `cap` (adaptive time stepping; a fixed step ignores it).
    fn step_capped(&mut self, cap: f64) -> Result<(), SphError> {
        self.refresh(); // 1-3: neighbours, density, equation of state (unless current)
        self.compute_forces(); // 4-6: body force, pressure force, viscosity
        if self.params.time_step == TimeStep::Adaptive {
            self.choose_dt(cap)?;
        }
        self.solve_pressure(); // implicit solvers only
        self.integrate()?; // 7: symplectic Euler, committed only if valid
        self.open_boundaries(); // outlets remove, emitters emit
        Ok(())
    }

    // ----------------------------------------------------------------- open boundaries

    /// Adds an emitter (see [`crate::open`]): a line from `start` to `end` that emits a row of
    /// fluid particles moving at `velocity`, `spacing` apart (None: the world's spacing), now
    /// and each time the last row has moved one spacing on across the line. Returns its
    /// index. On error nothing changes.
    pub fn add_emitter(
        &mut self,
        start: [f64; 2],
        end: [f64; 2],
        velocity: [f64; 2],
        spacing: Option<f64>,
    ) -> Result<usize, SphError> {
        if self.periods.iter().any(Option::is_some) {
            return Err(SphError::invalid(
                "start",
                "an emitter needs a world without periodic axes (the fluid it feeds in would \
                 come round the seam onto its own rows); use outlets and a domain instead",
            ));
        }
        if self.params.solver == crate::params::Solver::Dfsph {
            // measured: a channel fed by an emitter threw a particle out at 5.5 m/s (dx = 0.1,
            // U = 1 m/s) within 2.7 s
            return Err(SphError::invalid(
                "solver",
                "dfsph cannot take an emitter: its pressure solve moves every fluid particle \
                 to remove the compression, and the emitter's buffer rows, which keep their \
                 velocity, do not move, so the solve pushes the fluid beside them ever harder; \
                 use solver=\"wcsph\" or \"delta_sph\"",
            ));
        }
        let e = Emitter::new(
            start,
            end,
            velocity,
            spacing.unwrap_or(self.params.resolved_spacing()),
            self.support_radius(),
        )?;
        self.check_points("start", &[start], true, true)?;
        self.check_points("end", &[end], true, true)?;
        self.check_points("velocity", &[velocity], false, false)?;
        if self.n_fluid() + e.points().len() > MAX_PARTICLES {
            return Err(SphError::invalid(
                "start",
                format!("a world holds at most {MAX_PARTICLES} fluid particles"),
            ));
        }
        self.emitters.push(e);
        let k = self.emitters.len() - 1;
        self.emit_rows(k);
        self.changed();
        self.derive_from_scene();
        Ok(k)
    }

    /// Adds an outlet: fluid particles inside the box `lower`..`upper` at the end of a step are
    /// removed. Returns its index. On error nothing changes.
    pub fn add_outlet(&mut self, lower: [f64; 2], upper: [f64; 2]) -> Result<usize, SphError> {
        let o = Outlet::new(lower, upper)?;
        self.check_points("lower", &[lower], true, false)?;
        self.check_points("upper", &[upper], true, false)?;
        self.outlets.push(o);
        Ok(self.outlets.len() - 1)
    }

    /// The emitters, with the ids of each one's last row.
    pub fn emitters(&self) -> &[Emitter] {
        &self.emitters
    }

    /// The outlets, with what each has removed.
    pub fn outlets(&self) -> &[Outlet] {
        &self.outlets
    }

    /// The live fluid particles' stable ids, in the order of every fluid array (ascending).
    pub fn fluid_ids(&self) -> std::borrow::Cow<'_, [u64]> {
        self.ids.as_slice()
    }

    /// Fluid particles removed so far (by outlets and, with `outside = "remove"`, the
    /// domain).
    pub fn removed(&self) -> u64 {
        self.ids.removed
    }

    /// Fluid particles emitted so far.
    pub fn emitted(&self) -> u64 {
        self.ids.emitted
    }

    /// The id the next fluid particle gets.
    pub fn next_id(&self) -> u64 {
        self.ids.next()
    }

    /// Restores the open boundaries' state of a checkpoint: the live particles' ids (one per
    /// fluid particle, ascending, below `next_id`), the counts, the emitters (with their last
    /// rows) and the outlets (with their counts), on a world that has none yet. On error
    /// nothing changes.
    pub fn restore_open(
        &mut self,
        ids: &[u64],
        next_id: u64,
        removed: u64,
        emitted: u64,
        emitters: Vec<Emitter>,
        outlets: Vec<Outlet>,
    ) -> Result<(), SphError> {
        if !(self.emitters.is_empty() && self.outlets.is_empty()) {
            return Err(SphError::invalid(
                "state",
                "open boundaries are restored on a world without emitters and outlets",
            ));
        }
        if !emitters.is_empty() && self.periods.iter().any(Option::is_some) {
            return Err(SphError::invalid(
                "state",
                "an emitter needs a world without periodic axes",
            ));
        }
        let mut emitters = emitters;
        for e in &mut emitters {
            e.depth = self.support_radius();
            Emitter::new(e.start, e.end, e.velocity, e.spacing, e.depth)?;
            for r in &e.rows {
                if r.ids.start > r.ids.end || r.ids.end > next_id || !r.across.is_finite() {
                    return Err(SphError::invalid(
                        "state",
                        format!(
                            "an emitter's row {:?} is not below next_id {next_id} or its \
                             position across the line {} is not finite",
                            r.ids, r.across
                        ),
                    ));
                }
            }
        }
        for o in &outlets {
            Outlet::new(o.lower, o.upper)?;
        }
        let mut restored = self.ids.clone();
        restored.restore(ids, next_id, removed, emitted, self.n_fluid())?;
        self.ids = restored;
        self.emitters = emitters;
        self.outlets = outlets;
        Ok(())
    }

    /// At the end of a step: the outlets (and, with `outside = "remove"`, the domain) remove
    /// the fluid in them, then each emitter emits the rows due. Nothing without them.
    fn open_boundaries(&mut self) {
        if !self.emitters.is_empty() {
            self.hold_buffers();
        }
        if !self.outlets.is_empty() || self.params.outside == Outside::Remove {
            self.drain();
        }
        for k in 0..self.emitters.len() {
            self.emit_rows(k);
        }
    }

    /// Removes the fluid particles inside an outlet (or, with `outside = "remove"`, outside
    /// the domain along its non-periodic axes), counting them by outlet.
    fn drain(&mut self) {
        let boxes: Vec<Aabb<T>> = self
            .outlets
            .iter()
            .map(|o| Aabb::new(self.local(o.lower), self.local(o.upper)))
            .collect();
        let domain = self
            .domain
            .filter(|_| self.params.outside == Outside::Remove)
            .map(|d| unbounded_along(d, &self.periods));
        let nb = boxes.len() as u32;
        // the outlet that takes a particle (nb: outside the domain), None to keep it
        let taker = |p: T::V| -> Option<u32> {
            match boxes.iter().position(|b| b.contains(p)) {
                Some(k) => Some(k as u32),
                None => domain.is_some_and(|d| !d.contains(p)).then_some(nb),
            }
        };
        let x = &self.fluid.x;
        if !x
            .par_iter()
            .chunked(4 * MIN_LEN)
            .any(|&p| taker(p).is_some())
        {
            return;
        }
        let taken: Vec<Option<u32>> = x
            .par_iter()
            .chunked(4 * MIN_LEN)
            .map(|&p| taker(p))
            .collect();
        let n = x.len();
        let mut dead = vec![false; n];
        for (slot, t) in taken.iter().enumerate() {
            if let Some(k) = *t {
                dead[self.fluid.id[slot] as usize] = true;
                if k < nb {
                    self.outlets[k as usize].removed += 1;
                }
            }
        }
        let keep: Vec<bool> = taken.iter().map(Option::is_none).collect();
        let new_rank = self.ids.remove(&dead);
        let f = &mut self.fluid;
        retain_flagged(&mut f.x, &keep);
        retain_flagged(&mut f.v, &keep);
        retain_flagged(&mut f.rho, &keep);
        retain_flagged(&mut f.pr, &keep);
        retain_flagged(&mut f.id, &keep);
        for r in f.id.iter_mut() {
            *r = new_rank[*r as usize];
        }
        self.acc.truncate(f.x.len());
        self.particles_came_and_went();
    }

    /// The emitters' buffer rows moved over the step at their emitter's velocity, whatever
    /// force they felt: from where they were before the step (the integration's previous
    /// positions, left in `acc` by the commit), with that velocity; rows one depth past the
    /// line are let go as free fluid.
    fn hold_buffers(&mut self) {
        let dt = self.dt_now;
        let mut held: Vec<(Range<usize>, T::V)> = Vec::new();
        for e in &mut self.emitters {
            let v = vec_from::<T>(e.velocity);
            held.extend(e.rows.iter().map(|r| (self.ids.ranks(&r.ids), v)));
            e.advance(dt);
        }
        let Some(lowest) = held.iter().map(|(r, _)| r.start).min() else {
            return;
        };
        let dt = self.dt;
        let f = &mut self.fluid;
        for (slot, &rank) in f.id.iter().enumerate() {
            let rank = rank as usize;
            if rank < lowest {
                continue;
            }
            if let Some((_, v)) = held.iter().find(|(r, _)| r.contains(&rank)) {
                f.x[slot] = self.acc[slot] + *v * dt;
                f.v[slot] = *v;
            }
        }
    }

    /// Emits the rows emitter `k` has due (see [`Emitter::offsets`]).
    fn emit_rows(&mut self, k: usize) {
        let e = &self.emitters[k];
        let offsets = e.offsets();
        let points = e.points();
        let total = offsets.len() * points.len();
        if total == 0 || self.n_fluid() + total > MAX_PARTICLES {
            return;
        }
        let (normal, v) = (e.normal(), vec_from::<T>(e.velocity));
        let origin = self.origin;
        let x: Vec<T::V> = offsets
            .iter()
            .flat_map(|&d| {
                points
                    .iter()
                    .map(move |p| local::<T>([p[0] + d * normal[0], p[1] + d * normal[1]], origin))
            })
            .collect();
        let mut first = self.ids.next();
        for &d in &offsets {
            let ids = first..first + points.len() as u64;
            first = ids.end;
            self.emitters[k].rows.push(Row { ids, across: d });
        }
        self.push_fluid(x.into_iter(), std::iter::repeat(v));
        self.ids.emitted += total as u64;
        self.particles_came_and_went();
    }

    /// Particles were removed or emitted: the neighbours, densities and pressures are stale
    /// (the pre-flight checks are not due: the emitted rows are the emitter's, checked when it
    /// was added).
    fn particles_came_and_went(&mut self) {
        self.fresh = false;
        self.verlet.built = false;
        self.verlet.restored = false;
        self.walls.drop_fluid_lists();
    }

    /// Advances `n` steps, stopping at the first error.
    pub fn step_n(&mut self, n: u64) -> Result<(), SphError> {
        self.step_n_paused(n, || false).map(|_| ())
    }

    /// Advances up to `n` steps, asking `pause()` after each whether to stop early (to let a
    /// caller check for Ctrl-C). Returns the steps taken.
    pub fn step_n_paused(
        &mut self,
        n: u64,
        mut pause: impl FnMut() -> bool,
    ) -> Result<u64, SphError> {
        let mut done = 0;
        while done < n {
            self.step()?;
            done += 1;
            if pause() {
                break;
            }
        }
        Ok(done)
    }

    /// Steps until the clock reaches `t_end`. A fixed step takes round((t_end - t) / dt)
    /// steps; an adaptive one takes each step as the rest over the fewest steps of its size
    /// that reach t_end ([`crate::timestep::split`]), so it lands on t_end in equal steps
    /// rather than full ones and a remainder. Returns the steps taken.
    pub fn step_until(&mut self, t_end: f64) -> Result<u64, SphError> {
        let start = self.steps;
        self.step_until_paused(t_end, || false)?;
        Ok(self.steps - start)
    }

    /// [`World::step_until`], asking `pause()` after each step whether to stop early; call
    /// again with the same `t_end` to go on.
    pub fn step_until_paused(
        &mut self,
        t_end: f64,
        mut pause: impl FnMut() -> bool,
    ) -> Result<Progress, SphError> {
        if !t_end.is_finite() {
            return Err(SphError::invalid(
                "time",
                format!("must be finite, got {t_end}"),
            ));
        }
        match self.params.time_step {
            TimeStep::Fixed => {
                let n = ((t_end - self.time) / self.params.dt).round().max(0.0) as u64;
                let done = self.step_n_paused(n, &mut pause)?;
                Ok(if done < n {
                    Progress::Paused
                } else {
                    Progress::Done
                })
            }
            TimeStep::Adaptive => {
                while t_end - self.time > 1e-9 * self.params.dt {
                    self.step_capped(t_end - self.time)?;
                    if pause() && t_end - self.time > 1e-9 * self.params.dt {
                        return Ok(Progress::Paused);
                    }
                }
                Ok(Progress::Done)
            }
        }
    }

    /// Runs `f` with the solver and the phase state (disjoint borrows of the world).
    fn with_method<R>(
        &mut self,
        f: impl FnOnce(&mut dyn crate::solver::Method<T, K>, &mut Phase<'_, T, K>) -> R,
    ) -> R {
        let reach = self.fluid_reach();
        let gravity = self.body_acceleration();
        let mut ph = Phase {
            params: &self.params,
            kernel: &self.kernel,
            mass: self.mass,
            lattice_density: self.lattice_density,
            eos: &self.eos,
            nu: self.nu,
            dt: self.dt,
            time: self.time,
            gravity,
            fluid: &mut self.fluid,
            grid: &self.grid,
            fluid_reach: reach,
            walls: &mut self.walls,
            lists: (self.params.neighbor_lists && self.verlet.built).then_some(&self.verlet.lists),
            acc: &mut self.acc,
            normals: &mut self.normals,
            threads: &self.force_threads.0,
        };
        f(self.method.get::<K>(), &mut ph)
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

    /// Phase 1, neighbours: rebuilds the fluid grid and stores the fluid in grid order (the
    /// solver's carried state moves with it). (The phases are public for benchmarks;
    /// [`World::step`] runs them in order.)
    pub fn update_neighbors(&mut self) {
        self.fresh = false;
        if !self.params.neighbor_lists {
            self.sort_fluid(false);
            self.walls.drop_fluid_lists();
            return;
        }
        if self.verlet.restored {
            // the saved run's build, from its positions then
            self.sort_fluid(true);
            self.build_lists();
        }
        if self.verlet.built && self.within_skin() {
            return;
        }
        self.sort_fluid(false);
        self.verlet.x_build.clone_from(&self.fluid.x);
        self.build_lists();
    }

    /// Rebuilds the fluid grid from the current positions (or, with `from_build`, from the
    /// lists' build positions) and stores the fluid in grid order (the solver's carried state
    /// and the build positions move with it).
    fn sort_fluid(&mut self, from_build: bool) {
        let f = &mut self.fluid;
        let x = if from_build {
            &self.verlet.x_build
        } else {
            &f.x
        };
        self.grid.build(x, &f.id);
        self.grid.permute(&f.x, &mut self.next);
        std::mem::swap(&mut f.x, &mut self.next);
        if from_build {
            self.grid.permute(&self.verlet.x_build, &mut self.next);
            std::mem::swap(&mut self.verlet.x_build, &mut self.next);
        }
        self.grid.permute(&f.v, &mut self.next);
        std::mem::swap(&mut f.v, &mut self.next);
        self.grid.permute_ids(&mut f.id);
        self.method.get::<K>().follow_sort(&self.grid, f);
    }

    /// Lists the pairs within the support plus the skin at the build positions: fluid pairs,
    /// and each fluid particle's wall neighbours (kept by the walls, valid until they move).
    /// Lists too large for their `u32` row starts are not built: the passes then search the
    /// cells, with the same results, and the next step tries again.
    fn build_lists(&mut self) {
        self.verlet.built = self.list_pairs(true);
        self.verlet.restored = false;
        self.verlet.builds += 1;
    }

    /// [`World::build_lists`]'s builds, from the build positions and the grid built from them:
    /// the fluid's lists, and with `walls` the walls' lists of the fluid; whether the fluid's
    /// lists were built.
    fn list_pairs(&mut self, walls: bool) -> bool {
        let radius = T::from_f64(self.verlet.reach);
        let built = self
            .verlet
            .lists
            .build(&self.grid, &self.verlet.x_build, radius);
        if walls {
            self.walls
                .build_fluid_lists(&self.grid, &self.verlet.x_build, radius);
        }
        built
    }

    /// How many times the neighbour lists were built (0 without them).
    pub fn neighbor_builds(&self) -> u64 {
        self.verlet.builds
    }

    /// No fluid particle has moved half the skin since the build (a particle wrapped across a
    /// periodic seam has moved a period: the grid's cells no longer hold it).
    fn within_skin(&self) -> bool {
        let half = T::from_f64(self.verlet.half_skin);
        let limit = half * half;
        let (x, x0) = (&self.fluid.x, &self.verlet.x_build);
        x.len() == x0.len()
            && x.par_iter()
                .zip(x0.par_iter())
                .chunked(4 * MIN_LEN)
                .all(|(&a, &b)| (a - b).length_squared() <= limit)
    }

    /// Phase 2, density: the solver's (summation, or only the walls' when density is state),
    /// for the fluid and the walls within reach of it. Needs [`World::update_neighbors`] first.
    pub fn compute_density(&mut self) {
        self.with_method(|m, ph| m.density(ph));
    }

    /// Phase 3, the equation of state for the fluid, then the walls' pressures (from their
    /// densities, or extrapolated from the fluid with the Adami model).
    pub fn compute_pressure(&mut self) {
        self.with_method(|m, ph| m.pressure(ph));
    }

    /// Phases 4 to 6, body force, pressure force and viscosity, in one neighbour pass (the
    /// viscous term compiled out when nu = 0); then the concentration gradient of particle
    /// shifting, when on.
    pub fn compute_forces(&mut self) {
        self.force_threads.0.store(0, Ordering::Relaxed);
        self.with_method(|m, ph| m.forces(ph));
        if self.params.particle_shifting > 0.0 {
            self.shift.resize(self.fluid.len(), T::V::ZERO);
            sph::concentration_gradient(
                &self.kernel,
                self.mass,
                &self.fluid.x,
                &self.fluid.rho,
                &self.grid,
                self.walls.view(),
                &mut self.shift,
            );
        }
    }

    /// The adaptive time step for this step: dt_safety times the smallest recommended limit,
    /// capped by params.dt and `cap`.
    fn choose_dt(&mut self, cap: f64) -> Result<(), SphError> {
        let limits = self.current_limits();
        let dt = timestep::adaptive_dt::<T>(
            &self.params,
            &limits,
            cap,
            &self.fluid.v,
            &self.acc,
            &self.fluid.id,
            self.steps,
            self.time,
        )
        .map_err(|e| match e {
            SphError::Divergence {
                step,
                time,
                particle,
                reason,
            } => SphError::Divergence {
                step,
                time,
                particle: self.ids.id(particle as u32) as usize,
                reason,
            },
            other => other,
        })?;
        self.dt_now = dt;
        self.dt = T::from_f64(dt);
        Ok(())
    }

    /// An implicit solver's pressure, once dt is known (DFSPH's two solves).
    fn solve_pressure(&mut self) {
        self.with_method(|m, ph| m.solve_pressure(ph));
    }

    /// Phase 7, symplectic Euler (with the shift, and the solver's own state), committed only
    /// when every new position, velocity and solver value is valid and inside the domain.
    pub fn integrate(&mut self) -> Result<(), SphError> {
        let n = self.fluid.len();
        self.next.resize(n, T::V::ZERO);
        // the domain bounds the fluid along the non-periodic axes only (where it is open,
        // the fluid leaving it is removed at the end of the step)
        let domain = self
            .domain
            .filter(|_| self.params.outside == Outside::Error)
            .map(|d| unbounded_along(d, &self.periods));
        let h = self.params.h;
        let shift_scale = (self.params.particle_shifting > 0.0).then(|| {
            (
                T::from_f64(self.params.particle_shifting * h),
                T::from_f64(0.1 * h),
            )
        });
        fn shifting<T: Real>(s: Option<(T, T)>, gradient: &[T::V]) -> Option<Shifting<'_, T>> {
            s.map(|(scale, max_step)| Shifting {
                gradient,
                scale,
                max_step,
            })
        }
        let f = &self.fluid;
        let fault = sph::integrate(
            self.dt,
            &f.x,
            &f.v,
            &f.id,
            domain,
            &self.periods,
            shifting(shift_scale, &self.shift),
            &mut self.acc,
            &mut self.next,
        );
        if let Some((particle, fault)) = fault {
            return Err(self.divergence(
                particle,
                match fault {
                    Fault::Velocity => "got a non-finite velocity",
                    Fault::Position => "got a non-finite position",
                    Fault::OutsideDomain => "left the domain",
                },
            ));
        }
        let next_v = std::mem::take(&mut self.next);
        let shift = std::mem::take(&mut self.shift);
        let bad = self.with_method(|m, ph| m.advance(ph, shifting(shift_scale, &shift), &next_v));
        self.next = next_v;
        self.shift = shift;
        if let Some(particle) = bad {
            return Err(self.divergence(particle, "got a non-positive or non-finite density"));
        }
        // commit: the new positions from acc, which keeps the old ones until the next force
        // pass (the emitters' buffer rows move from them)
        let f = &mut self.fluid;
        std::mem::swap(&mut f.x, &mut self.acc);
        std::mem::swap(&mut f.v, &mut self.next);
        self.method.get::<K>().commit(f);
        self.steps += 1;
        self.advance_clock(self.dt_now);
        // walls with a velocity move by it, those with a law to its state at the new time
        if self.walls.advance(self.dt, self.time) {
            self.rebuild_walls();
        }
        self.fresh = false;
        Ok(())
    }

    /// The blow-up of this step at fluid particle `particle` (insertion rank), named by its
    /// stable id.
    fn divergence(&self, particle: u32, reason: &'static str) -> SphError {
        SphError::Divergence {
            step: self.steps + 1,
            time: self.time,
            particle: self.ids.id(particle) as usize,
            reason,
        }
    }

    /// time += dt with Kahan compensation: the time after n equal steps is n dt rounded once,
    /// not n rounding errors.
    fn advance_clock(&mut self, dt: f64) {
        let y = dt - self.time_carry;
        let t = self.time + y;
        self.time_carry = (t - self.time) - y;
        self.time = t;
    }

    /// Re-sorts the walls and puts them in their model's state without fluid.
    fn rebuild_walls(&mut self) {
        boundary::rebuild(
            self.params.wall_model,
            &mut self.walls,
            &self.kernel,
            self.mass,
            &self.eos,
            self.fluid.len(),
        );
    }

    /// Something changed (particles added, dt set): densities are stale and the pre-flight
    /// checks are due again.
    fn changed(&mut self) {
        self.fresh = false;
        self.verlet.built = false;
        self.verlet.restored = false;
        self.walls.drop_fluid_lists();
        self.due = Due::All;
    }

    /// The box within which the fluid can have wall neighbours: its bounding box grown by the
    /// support radius, unbounded along periodic axes (None without fluid).
    fn fluid_reach(&self) -> Option<Aabb<T>> {
        (!self.fluid.is_empty()).then(|| {
            // the grid's bounds are the build's: grown by the lists' reach, which covers the
            // support and the displacement since
            let (lo, hi) = self.grid.bounds();
            let reach = T::from_f64(self.verlet.reach);
            unbounded_along(Aabb::new(lo, hi).grown(reach), &self.periods)
        })
    }

    /// The body acceleration now: gravity plus the body force, ramped in over `ramp_time`.
    fn body_acceleration(&self) -> T::V {
        vec_from::<T>(self.params.body_acceleration(self.time))
    }

    /// The floor a step is measured against: a bare pass over the fluid's pairs that only sums
    /// W_ij (no walls, no mass, no pressure), in half shells like the density pass, written to
    /// `out`. For benchmarks.
    pub fn gather_pass(&self, out: &mut Vec<T>) {
        out.resize(self.fluid.len(), T::ZERO);
        sph::density(
            &self.kernel,
            T::ONE,
            &self.fluid.x,
            &self.grid,
            None,
            out,
            None,
        );
    }

    /// Builds the neighbour lists again from the positions of their last build: the fluid's
    /// pairs, and the walls' lists of the fluid where they are kept (moving walls drop theirs
    /// when they are re-sorted, and the wall passes then search the cells until the next
    /// build). The same lists, so the state is unchanged. For benchmarks of the build, which a
    /// step runs only once some particle has moved half the skin. Returns false, doing
    /// nothing, without built lists.
    pub fn rebuild_lists_pass(&mut self) -> bool {
        if !(self.params.neighbor_lists && self.verlet.built) {
            return false;
        }
        let walls = self.walls.has_fluid_lists();
        self.list_pairs(walls)
    }

    // ----------------------------------------------------------------- checks and reports

    /// The stability limits of the current state: max speed, max acceleration (from a force
    /// pass; DFSPH: the non-pressure forces), sound speed and viscosity.
    pub fn step_limits(&mut self) -> StepLimits {
        self.refresh();
        self.compute_forces();
        self.current_limits()
    }

    /// Limits from the accelerations in `acc` (after [`World::compute_forces`]).
    fn current_limits(&self) -> StepLimits {
        timestep::limits::<T>(
            &self.params,
            self.method.get_ref::<K>().compressible(),
            &self.fluid.x,
            &self.fluid.v,
            &self.acc,
        )
    }

    /// The solver's stability-limit coefficients (acoustic, viscous, force).
    pub fn stability_coefficients(&self) -> [f64; 3] {
        self.method
            .get_ref::<K>()
            .stability_coefficients(&self.params)
    }

    /// Pre-flight checks of the current state (see [`preflight::check`]). Empty when all is
    /// well.
    pub fn preflight(&mut self) -> Vec<Finding> {
        self.run_checks(preflight::check)
    }

    /// Runs `check` (all pre-flight checks, or the time-step ones) on the current state.
    fn run_checks(&mut self, check: fn(&Checks<'_, T, K>) -> Vec<Finding>) -> Vec<Finding> {
        self.refresh();
        let limits = (self.params.time_step == TimeStep::Fixed && !self.fluid.is_empty())
            .then(|| self.step_limits());
        check(&Checks {
            params: &self.params,
            kernel: &self.kernel,
            mass: self.mass,
            lattice_density: self.lattice_density,
            kernel_lattice_sum: self.lattice_sum,
            fluid: &self.fluid,
            grid: &self.grid,
            walls: &self.walls,
            coefficients: self.stability_coefficients(),
            limits,
        })
    }

    /// The pre-flight findings due before the next step: the checks run once after each change
    /// unless `params.preflight` is off (after a dt change in a run in progress, the time-step
    /// checks only). With "warn" they then count as done (the caller reports them); with
    /// "error" they stay due until the problem is gone.
    pub fn preflight_due(&mut self) -> Vec<Finding> {
        if self.params.preflight == PreflightMode::Off {
            return Vec::new();
        }
        let found = match self.due {
            Due::Nothing => return Vec::new(),
            Due::TimeStep => self.run_checks(preflight::check_dt),
            Due::All => self.preflight(),
        };
        if found.is_empty() || self.params.preflight == PreflightMode::Warn {
            self.due = Due::Nothing;
        }
        found
    }

    /// Marks the pre-flight checks as done until the next change (for a caller that ran
    /// [`World::preflight`] itself).
    pub fn skip_preflight(&mut self) {
        self.due = Due::Nothing;
    }

    /// A description of the world: solver, kernel, precision, the phases that run and those
    /// that are off, walls, and the time-step limits of the current state with the binding one.
    pub fn describe(&mut self) -> String {
        let limits = self.step_limits();
        diagnostics::describe(&Report {
            params: &self.params,
            method: self.method.get_ref::<K>(),
            fluid: &self.fluid,
            walls: &self.walls,
            limits,
            dt_now: self.dt_now,
            mass: self.mass.to_f64(),
            sound_speed: self.sound_speed_source,
            dt: self.dt_source,
            emitters: &self.emitters,
            outlets: &self.outlets,
            ids: &self.ids,
        })
    }

    /// What the last step's pressure solve did (DFSPH).
    pub fn solver_stats(&self) -> SolverStats {
        self.method.get_ref::<K>().stats()
    }

    /// The per-particle state the solver carries across steps, by name, in insertion order
    /// (delta_sph: "densities"; dfsph: "stiffness", its warm start; wcsph: none).
    pub fn solver_state(&self) -> Vec<(&'static str, Vec<f64>)> {
        self.method.get_ref::<K>().state(&self.fluid)
    }

    /// Where the fluid particles were when the neighbour lists were built (local coordinates,
    /// insertion order; None without lists or before their first build): with
    /// [`World::set_neighbor_state`], what a checkpoint needs so that a resumed run rebuilds the
    /// grid and the lists the saved one had, and continues bitwise identically.
    pub fn neighbor_state(&self) -> Option<Vec<[f64; 2]>> {
        // built, or restored and not yet rebuilt (a loaded world saved again before it steps)
        let held = self.verlet.built || self.verlet.restored;
        (self.params.neighbor_lists && held)
            .then(|| to_insertion_order(&self.fluid.id, &self.verlet.x_build, vec_to::<T>))
    }

    /// Restores [`World::solver_state`] (as when loading a checkpoint). On error nothing
    /// changes.
    pub fn set_solver_state(&mut self, state: &[(&str, Vec<f64>)]) -> Result<(), SphError> {
        self.method.get::<K>().set_state(&mut self.fluid, state)?;
        self.fresh = false;
        Ok(())
    }

    /// Restores [`World::neighbor_state`]: the next step builds the grid and the lists from
    /// these positions (one finite point per fluid particle, insertion order) and then goes on
    /// as a run whose lists were built there. On error nothing changes.
    pub fn set_neighbor_state(&mut self, build: &[[f64; 2]]) -> Result<(), SphError> {
        if !self.params.neighbor_lists {
            return Err(SphError::invalid(
                "state",
                "neighbour-list build positions need a world with neighbor_lists",
            ));
        }
        if build.len() != self.fluid.len() {
            return Err(SphError::invalid(
                "state",
                format!(
                    "has {} build positions for {} fluid particles",
                    build.len(),
                    self.fluid.len()
                ),
            ));
        }
        if let Some(p) = build
            .iter()
            .find(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(SphError::invalid(
                "state",
                format!("build positions must be finite, got {p:?}"),
            ));
        }
        let x0: Vec<T::V> = self
            .fluid
            .id
            .iter()
            .map(|&i| vec_from::<T>(build[i as usize]))
            .collect();
        self.verlet.x_build = x0;
        self.verlet.built = false;
        self.verlet.restored = true;
        self.fresh = false;
        Ok(())
    }

    /// The density a particle inside a full square lattice of spacing dx sums to,
    /// m0 sum W(|k| dx) over integer offsets k: rho0 up to the kernel's lattice error (0.09 %
    /// for the cubic spline at h = dx).
    pub fn lattice_density(&self) -> f64 {
        self.lattice_density
    }

    /// "f64" or "f32".
    pub fn precision(&self) -> &'static str {
        T::NAME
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
        self.walls.len()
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

    /// How many rayon workers computed part of the last step's force pass (0 before the
    /// first step): whether the work really split across threads, for determinism tests.
    pub fn force_pass_threads(&self) -> u32 {
        self.force_threads.0.load(Ordering::Relaxed).count_ones()
    }

    /// The length of the last step taken (before the first step: [`World::dt`]).
    pub fn last_dt(&self) -> f64 {
        self.dt_now
    }

    /// Changes the time step for the following steps. The pre-flight checks run again before
    /// the next step: all of them before the first step, the time-step checks only in a run
    /// in progress (the placement checks are for a scene's start).
    pub fn set_dt(&mut self, dt: f64) -> Result<(), SphError> {
        self.set_dt_value(dt)?;
        self.dt_source = DtSource::Given;
        Ok(())
    }

    /// [`World::set_dt`] without recording dt as given.
    fn set_dt_value(&mut self, dt: f64) -> Result<(), SphError> {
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
        self.recheck_time_step();
        Ok(())
    }

    /// After a change of the time step or what bounds it, the pre-flight checks due: all of
    /// them before the first step, the time-step checks only in a run in progress (the
    /// placement checks are for a scene's start).
    fn recheck_time_step(&mut self) {
        let due = if self.steps > 0 {
            Due::TimeStep
        } else {
            Due::All
        };
        self.due = self.due.max(due);
    }

    /// Changes gravity on a live world (a tilting tank: one call per frame). Validated as the
    /// constructor does; on an error nothing changes. Before the first step a sound speed or
    /// dt derived from the scene follows; from the first step on they stay. The pre-flight
    /// checks run again before the next step: all of them before the first step, the
    /// time-step checks (the free-fall speed and the force limit move with it) after.
    pub fn set_gravity(&mut self, gravity: [f64; 2]) -> Result<(), SphError> {
        self.change_params("gravity", |p| p.gravity = gravity)
    }

    /// Changes the body force on a live world, as [`World::set_gravity`].
    pub fn set_body_force(&mut self, body_force: [f64; 2]) -> Result<(), SphError> {
        self.change_params("body_force", |p| p.body_force = body_force)
    }

    /// Changes the kinematic viscosity on a live world (0 turns the viscosity phase off), as
    /// [`World::set_gravity`] (the viscous limit of the time step moves with it).
    pub fn set_viscosity(&mut self, viscosity: f64) -> Result<(), SphError> {
        self.change_params("viscosity", |p| p.viscosity = viscosity)
    }

    /// Applies `change` (of parameter `name`) to the parameters if they stay valid (the world
    /// is untouched otherwise; the error names `name`), then re-derives what follows from the
    /// scene before the first step and marks the pre-flight checks due.
    fn change_params(
        &mut self,
        name: &'static str,
        change: impl FnOnce(&mut Params),
    ) -> Result<(), SphError> {
        let mut p = self.params.clone();
        change(&mut p);
        // a sound speed still to be derived from the scene is checked as not given (it
        // needs a body acceleration, or it would be 0)
        let mut check = p.clone();
        let derived_c0 = matches!(
            self.sound_speed_source,
            SoundSpeedSource::Pending | SoundSpeedSource::Scene { .. }
        );
        if derived_c0 && self.steps == 0 {
            check.sound_speed = None;
        }
        check.validate().map_err(|e| match e {
            SphError::InvalidArgument { name: n, message } if n != name => {
                SphError::invalid(name, format!("cannot be set to this value: {n}: {message}"))
            }
            e => e,
        })?;
        representable::<T>(&live_constants(&p))?;
        self.nu = T::from_f64(p.viscosity);
        self.params = p;
        // (Adami walls' extrapolated pressure reads gravity: nothing computed before stays)
        self.fresh = false;
        self.derive_from_scene();
        self.recheck_time_step();
        Ok(())
    }

    /// Particle mass m0 (mass per unit depth): rho0 / sum_k W(|k| dx) by default, rho0 dx^2
    /// with `ParticleMass::Seed`.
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
        self.walls.updated_count()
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
        self.fluid.pressures()
    }

    /// Boundary positions, in insertion order.
    pub fn boundary_positions(&self) -> Vec<[f64; 2]> {
        let o = self.origin;
        self.walls
            .positions()
            .into_iter()
            .map(|p| [p[0] + o[0], p[1] + o[1]])
            .collect()
    }

    /// Prescribed wall velocities, in insertion order.
    pub fn boundary_velocities(&self) -> Vec<[f64; 2]> {
        self.walls.velocities()
    }

    /// Boundary densities for the current fluid positions, in insertion order.
    pub fn boundary_densities(&mut self) -> Vec<f64> {
        self.refresh();
        self.walls.densities()
    }

    /// Boundary pressures for the current fluid positions, in insertion order.
    pub fn boundary_pressures(&mut self) -> Vec<f64> {
        self.refresh();
        self.walls.pressures()
    }

    /// The fluid's `fields` at `points` (global coordinates, anywhere), as Shepard-normalised
    /// kernel interpolants for the current positions (see [`probes`]): one vector per field, in
    /// the order of `fields`, with one value per point (velocity: x and y of each point in
    /// turn); NaN where no fluid particle is strictly within the support radius. A non-finite
    /// point is rejected and nothing is computed.
    pub fn sample(
        &mut self,
        points: &[[f64; 2]],
        fields: &[Field],
    ) -> Result<Vec<Vec<f64>>, SphError> {
        self.check_points("points", points, true, false)?;
        self.refresh();
        let local: Vec<T::V> = points
            .iter()
            .map(|&p| wrap::<T>(self.local(p), &self.periods))
            .collect();
        let probe = Probe {
            kernel: &self.kernel,
            mass: self.mass,
            fluid: &self.fluid,
            grid: &self.grid,
        };
        Ok(probes::sample(&probe, &local, fields))
    }

    /// All ordered pairs (i, j), i != j, of fluid particles closer than the support radius,
    /// as insertion indices, sorted.
    pub fn fluid_pairs(&mut self) -> Vec<[u32; 2]> {
        self.refresh();
        diagnostics::fluid_pairs(&self.fluid, &self.grid, self.kernel.support_sq())
    }

    /// All pairs (fluid i, boundary b) closer than the support radius, as insertion indices,
    /// sorted.
    pub fn boundary_pairs(&mut self) -> Vec<[u32; 2]> {
        self.refresh();
        diagnostics::wall_pairs(&self.fluid, &self.walls, self.kernel.support_sq())
    }

    // ----------------------------------------------------------------- diagnostics

    /// Total fluid mass, m0 N.
    pub fn total_mass(&self) -> f64 {
        self.mass.to_f64() * self.n_fluid() as f64
    }

    /// Kinetic energy of the fluid, sum of m0 |v|^2 / 2.
    pub fn kinetic_energy(&self) -> f64 {
        diagnostics::kinetic_energy(self.mass, &self.fluid.v)
    }

    /// Linear momentum of the fluid, sum of m0 v.
    pub fn linear_momentum(&self) -> [f64; 2] {
        diagnostics::linear_momentum(self.mass, &self.fluid.v)
    }

    /// Largest compression of the fluid, max_i (rho_i / rho0 - 1) (0 without fluid).
    pub fn max_density_error(&mut self) -> f64 {
        self.refresh();
        diagnostics::max_density_error(&self.fluid.rho, self.params.rest_density)
    }
}

/// How far the neighbour lists reach, and how far a particle may move from its build position
/// before they are rebuilt: the support radius plus the skin (and 1e-5 of the support, so that
/// rounding in f32 never drops a pair at the support's edge), and half the skin. Along a
/// periodic axis the period must hold three cells of that reach (else the minimum image is not
/// unique), so a short one cuts the skin. Without lists: the support, and no skin.
fn list_reach(params: &Params, support: f64) -> (f64, f64) {
    if !params.neighbor_lists {
        return (support, 0.0);
    }
    let margin = 1e-5 * support;
    let mut skin = params.neighbor_skin * params.h;
    for (_, period) in params.periods().into_iter().flatten() {
        // the grid's cells are the reach times (1 + 1e-6); three of them must fit
        let most = period / (3.0 * (1.0 + 2e-6)) - support - margin;
        if most < 0.0 {
            return (support, 0.0);
        }
        skin = skin.min(most);
    }
    (support + margin + skin, 0.5 * skin)
}

/// `p` in local coordinates (relative to `origin`), rounded to precision T once.
fn local<T: Real>(p: [f64; 2], origin: [f64; 2]) -> T::V {
    vec_from::<T>([p[0] - origin[0], p[1] - origin[1]])
}

/// |a|.
fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// Checks that every (name, value) is representable in T: finite, and non-zero unless it is
/// zero; the error names the first that is not.
fn representable<T: Real>(values: &[(&'static str, f64)]) -> Result<(), SphError> {
    for &(name, value) in values {
        let t = T::from_f64(value);
        if !(t.is_finite() && (value == 0.0 || t != T::ZERO)) {
            return Err(SphError::invalid(
                name,
                format!(
                    "gives a value ({value:e}) that precision {} cannot represent",
                    T::NAME
                ),
            ));
        }
    }
    Ok(())
}

/// The constants a live world's setters change ([`World::set_gravity`] and its siblings).
fn live_constants(p: &Params) -> [(&'static str, f64); 5] {
    [
        ("gravity", p.gravity[0]),
        ("gravity", p.gravity[1]),
        ("viscosity", p.viscosity),
        ("body_force", p.body_force[0]),
        ("body_force", p.body_force[1]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Solver;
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
    fn a_derived_sound_speed_is_the_one_a_world_given_it_would_use() {
        // walls first, then a 16-row column: c0 = 10 sqrt(2 g 8), and everything the sound
        // speed enters (the Tait stiffness, the walls' summation pressure, the step) is what a
        // world given that c0 computes, bitwise
        let walls = box_walls([-1.0, -1.0], [12.0, 12.0], 0.5, 2).unwrap();
        let fluid = lattice([0.0, 0.0], [4.0, 8.0], 0.5).unwrap();
        let mut derived = World::<f64>::new(Params::default()).unwrap();
        assert_eq!(derived.sound_speed_source(), SoundSpeedSource::Pending);
        derived.add_boundary(&walls).unwrap();
        derived.add_fluid(&fluid, None).unwrap();
        let c0 = 10.0 * (2.0f64 * 9.8 * 8.0).sqrt();
        assert!((derived.sound_speed() - c0).abs() < 1e-12 * c0);
        assert_eq!(
            derived.sound_speed_source(),
            SoundSpeedSource::Scene {
                height: 8.0,
                speed: 0.0
            }
        );
        let mut given = World::<f64>::new(Params {
            sound_speed: Some(derived.sound_speed()),
            ..Params::default()
        })
        .unwrap();
        given.add_boundary(&walls).unwrap();
        given.add_fluid(&fluid, None).unwrap();
        assert_eq!(given.stiffness(), derived.stiffness());
        assert_eq!(given.boundary_pressures(), derived.boundary_pressures());
        derived.step_n(20).unwrap();
        given.step_n(20).unwrap();
        assert_eq!(given.positions(), derived.positions());
        // fixed from the first step: a fast particle added now changes nothing
        derived
            .add_fluid(&[[8.0, 1.0]], Some(&[[500.0, 0.0]]))
            .unwrap();
        assert_eq!(derived.sound_speed(), given.sound_speed());
        // the seed's rule: |g| / eta
        let seed = World::<f64>::new(Params {
            sound_speed_rule: SoundSpeedRule::Seed,
            ..Params::default()
        })
        .unwrap();
        assert_eq!(seed.sound_speed(), 9.8 / 0.01);
    }

    /// Largest distance between two runs' positions.
    fn largest_gap(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(p, q)| norm([p[0] - q[0], p[1] - q[1]]))
            .fold(0.0, f64::max)
    }

    #[test]
    fn neighbour_lists_follow_the_cells_and_rebuild_past_half_the_skin() {
        // the same pairs, summed in the order of the lists' build instead of this step's
        // cells: the runs differ by round-off only, for every solver. 200 steps of a jittered
        // blob moving at up to 1.4 (dx = 0.5) in a box: the lists are reused, and rebuilt once
        // some particle has moved half the skin (0.25 h / 2 = 0.0625)
        let run = |solver: Solver, lists: bool| {
            let params = Params {
                neighbor_lists: lists,
                gravity: [0.0, -9.8],
                solver,
                ..no_gravity()
            };
            let mut w = blob::<f64>(params, 30, 9);
            w.add_boundary(&box_walls([-2.0, -2.0], [19.0, 19.0], 0.5, 2).unwrap())
                .unwrap();
            let mut builds = Vec::new();
            for _ in 0..200 {
                w.step().unwrap();
                builds.push(w.neighbor_builds());
                if lists {
                    // the invariant the lists rest on, where the passes read them: after the
                    // neighbour phase (which the next step runs first, so this changes nothing)
                    w.update_neighbors();
                    let half = 0.5 * w.params.neighbor_skin * w.params.h;
                    let moved = w
                        .fluid
                        .x
                        .iter()
                        .zip(&w.verlet.x_build)
                        .map(|(a, b)| (*a - *b).length())
                        .fold(0.0, f64::max);
                    assert!(moved <= half, "moved {moved} > {half}");
                }
            }
            (w.positions(), w.densities(), builds)
        };
        for solver in [Solver::Wcsph, Solver::DeltaSph, Solver::Dfsph] {
            let (x_cells, rho_cells, none) = run(solver, false);
            let (x_lists, rho_lists, builds) = run(solver, true);
            assert!(none.iter().all(|&b| b == 0), "no lists, no builds");
            let gap = largest_gap(&x_cells, &x_lists);
            let drho = rho_cells
                .iter()
                .zip(&rho_lists)
                .map(|(a, b)| (a - b).abs() / a)
                .fold(0.0, f64::max);
            assert!(gap < 1e-9, "{solver:?}: positions {gap}");
            assert!(drho < 1e-9, "{solver:?}: densities {drho}");
            // built at the first step, reused, rebuilt as the blob moves (DFSPH's blob, whose
            // jitter its pressure removes at once, moves fastest: about 90 builds)
            assert_eq!(builds[0], 1);
            let last = *builds.last().unwrap();
            assert!(
                (2..200).contains(&last),
                "{solver:?}: {last} builds in 200 steps"
            );
        }
    }

    #[test]
    fn listed_wall_neighbours_give_the_bits_of_the_walls_grid() {
        // each fluid particle's wall list against a query of the walls' grid every step, the
        // fluid's lists the same: bitwise equal, for every solver and wall model, in a box and
        // in a channel periodic along x
        let box_walls_ = box_walls([-1.0, -1.0], [17.0, 17.0], 0.5, 2).unwrap();
        let channel: Vec<[f64; 2]> = (0..40)
            .flat_map(|c| {
                (0..3).flat_map(move |r| {
                    let x = -2.0 + 0.5 * c as f64 + 0.25;
                    [[x, -0.25 - 0.5 * r as f64], [x, 15.25 + 0.5 * r as f64]]
                })
            })
            .collect();
        let cases = [
            (Solver::Wcsph, WallModel::Summation, false),
            (Solver::Wcsph, WallModel::Adami, false),
            (Solver::DeltaSph, WallModel::Adami, false),
            (Solver::Dfsph, WallModel::Summation, false),
            (Solver::Wcsph, WallModel::Adami, true),
        ];
        for (solver, wall_model, periodic) in cases {
            let run = |query_walls: bool| {
                let params = Params {
                    gravity: [0.0, -9.8],
                    solver,
                    wall_model,
                    periodic: [periodic, false],
                    domain: periodic.then_some(([-2.0, -5.0], [18.0, 20.0])),
                    ..no_gravity()
                };
                let mut w = blob::<f64>(params, 30, 4);
                w.add_boundary(if periodic { &channel } else { &box_walls_ })
                    .unwrap();
                for _ in 0..60 {
                    if query_walls {
                        w.update_neighbors();
                        w.walls.drop_fluid_lists();
                        assert!(w.walls.view().unwrap().lists.is_none());
                    }
                    w.step().unwrap();
                }
                if !query_walls {
                    // in use, and not empty: the fluid touches the walls
                    let pairs = w.walls.view().unwrap().lists.map(|l| l.pairs());
                    assert!(pairs.is_some_and(|p| p > 30), "{pairs:?} wall pairs");
                }
                (w.positions(), w.velocities(), w.densities())
            };
            let what = format!("{solver:?} {wall_model:?} periodic {periodic}");
            assert!(run(true) == run(false), "{what}");
        }
    }

    #[test]
    fn rebuilding_the_lists_for_a_benchmark_changes_nothing() {
        // a world whose lists are rebuilt before every step (and whose walls' lists are
        // dropped now and then, as moving walls drop them) steps bitwise as one left alone,
        // with as many builds counted, and dropped wall lists stay dropped
        let walls = box_walls([-1.0, -1.0], [17.0, 17.0], 0.5, 2).unwrap();
        let params = Params {
            gravity: [0.0, -9.8],
            ..no_gravity()
        };
        let run = |rebuild: bool| {
            let mut w = blob::<f64>(params.clone(), 30, 4);
            w.add_boundary(&walls).unwrap();
            for k in 0..40 {
                w.update_neighbors();
                if k % 10 == 5 {
                    w.walls.drop_fluid_lists();
                }
                if rebuild {
                    let had = w.walls.has_fluid_lists();
                    assert!(w.rebuild_lists_pass());
                    assert_eq!(w.walls.has_fluid_lists(), had, "step {k}");
                }
                w.step().unwrap();
            }
            let builds = w.neighbor_builds();
            (w.positions(), w.velocities(), w.densities(), builds)
        };
        let (a, b) = (run(true), run(false));
        assert!(a.3 > 1, "{} builds", a.3);
        assert!(a == b);
        // without lists there is nothing to rebuild
        let mut cells = blob::<f64>(
            Params {
                neighbor_lists: false,
                ..params
            },
            10,
            1,
        );
        cells.step().unwrap();
        assert!(!cells.rebuild_lists_pass());
    }

    #[test]
    fn a_short_period_cuts_the_skin_and_misses_no_pair() {
        // x periodic with a period of 3.2 support radii, less than three cells of support +
        // skin (3.375): the skin is cut to fit (three cells per period), and the lists' run
        // follows the cells' run to round-off (with cells narrower than the reach, pairs
        // across the middle column were measured through the seam and missed)
        let (reach, half) = list_reach(
            &Params {
                domain: Some(([0.0, -2.0], [3.2, 6.0])),
                periodic: [true, false],
                ..Params::default()
            },
            1.0,
        );
        assert!(reach * 3.0 * (1.0 + 1e-6) <= 3.2 && reach > 1.0 && half > 0.0);
        let run = |lists: bool| {
            let mut w = World::<f64>::new(Params {
                neighbor_lists: lists,
                domain: Some(([0.0, -2.0], [3.2, 6.0])),
                periodic: [true, false],
                ..no_gravity()
            })
            .unwrap();
            let mut s = 11u64;
            let pts: Vec<[f64; 2]> = lattice([0.0, 0.0], [3.0, 3.0], 0.5)
                .unwrap()
                .into_iter()
                .map(|p| [p[0] + uniform(&mut s, -0.1, 0.1), p[1]])
                .collect();
            let vel: Vec<[f64; 2]> = (0..pts.len())
                .map(|_| [uniform(&mut s, -1.0, 1.0), uniform(&mut s, -0.2, 0.2)])
                .collect();
            w.add_fluid(&pts, Some(&vel)).unwrap();
            w.step_n(100).unwrap();
            (w.positions(), w.neighbor_builds())
        };
        let ((cells, _), (lists, builds)) = (run(false), run(true));
        assert!(builds > 1, "{builds} builds");
        assert!(largest_gap(&cells, &lists) < 1e-9);
    }

    #[test]
    fn neighbour_lists_hold_any_number_of_neighbours() {
        // 40 particles within one support radius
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
        assert!(largest_gap(&run(true), &run(false)) < 1e-12);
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
        let eos = crate::eos::Tait::<f64>::new(1000.0, 980.0, 7.0, true);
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

    #[test]
    fn a_dt_change_in_a_run_in_progress_rechecks_the_time_step_only() {
        let params = Params {
            preflight: PreflightMode::Error,
            ..no_gravity()
        };
        let mut w = World::<f64>::new(params).unwrap();
        // two coincident particles: the placement checks fail
        w.add_fluid(&[[0.0, 0.0], [0.0, 0.0], [0.5, 0.0]], None)
            .unwrap();
        let codes = |found: Vec<Finding>| found.iter().map(|f| f.code).collect::<Vec<_>>();
        assert_eq!(codes(w.preflight_due()), ["coincident_particles"]);
        // before the first step a dt change is a change of the scene: all checks again
        w.set_dt(1e-4).unwrap();
        assert_eq!(codes(w.preflight_due()), ["coincident_particles"]);
        // in a run in progress the placement checks are done; a dt change rechecks dt only
        w.set_clock(10, 1e-3, 0.0).unwrap();
        assert!(w.preflight_due().is_empty());
        w.set_dt(2e-4).unwrap();
        assert!(w.preflight_due().is_empty());
        w.set_dt(1.0).unwrap();
        assert_eq!(codes(w.preflight_due()), ["dt_above_limit"]);
        assert_eq!(codes(w.preflight_due()), ["dt_above_limit"]); // due until fixed
        w.set_dt(2e-4).unwrap();
        assert!(w.preflight_due().is_empty());
        // particles added mid-run are a change: all checks again
        w.add_fluid(&[[3.0, 0.0]], None).unwrap();
        assert_eq!(codes(w.preflight_due()), ["coincident_particles"]);
    }
}
