//! The particles: fluid and wall arrays (structure of arrays, each stored in the order of its
//! cell grid) and the read-only views the phases take. Insertion order is kept by an id
//! permutation: slot s holds the particle with insertion index `id[s]`.

use crate::aabb::{unbounded_along, wrap, Aabb};
use crate::motion::Motion;
use crate::neighbors::{for_each_neighbor, CellGrid, NeighborLists};
use crate::real::{Real, Vector};
use std::ops::Range;

/// Parallel loops over particles hand out at least this many per task (the phases' chunk
/// size; the cheap per-particle loops use multiples of it).
pub const MIN_LEN: usize = 256;

/// Most particles (fluid or wall) a world holds.
pub const MAX_PARTICLES: usize = 1 << 28;

/// Cells the walls' grid may always use densely (5 bytes each: offset and block flag);
/// beyond, up to 16 per particle (fluid and walls), and sparse past that.
const DENSE_WALL_CELLS: usize = 1 << 22;

/// `out[id[s]] = f(a[s])`: values stored in grid order (slot s holds the point with insertion
/// index `id[s]`, a permutation) back in insertion order.
pub fn to_insertion_order<X: Copy, Y: Copy + Default>(
    id: &[u32],
    a: &[X],
    f: impl Fn(X) -> Y,
) -> Vec<Y> {
    let mut out = vec![Y::default(); a.len()];
    for (&i, &v) in id.iter().zip(a) {
        out[i as usize] = f(v);
    }
    out
}

/// Pressures p = pr rho^2 from p / rho^2 and rho in grid order, in insertion order.
fn pressures_in_insertion_order<T: Real>(id: &[u32], pr: &[T], rho: &[T]) -> Vec<f64> {
    let p: Vec<T> = pr.iter().zip(rho).map(|(&pr, &r)| pr * r * r).collect();
    to_insertion_order(id, &p, |r| r.to_f64())
}

/// Fluid particles, structure of arrays, in grid order (slot s).
#[derive(Clone, Debug, Default)]
pub struct Fluid<T: Real> {
    /// Positions.
    pub x: Vec<T::V>,
    /// Velocities.
    pub v: Vec<T::V>,
    /// Densities.
    pub rho: Vec<T>,
    /// p / rho^2, what the pressure force sums (pressures are reported as pr rho^2).
    pub pr: Vec<T>,
    /// Insertion index of the particle at each slot.
    pub id: Vec<u32>,
}

impl<T: Real> Fluid<T> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True without particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The read-only view the phases use, with the grid the fluid is sorted by.
    pub fn view<'a>(&'a self, grid: &'a CellGrid<T>) -> FluidView<'a, T> {
        FluidView {
            x: &self.x,
            v: &self.v,
            rho: &self.rho,
            pr: &self.pr,
            grid,
        }
    }

    /// Pressures p = pr rho^2, in insertion order.
    pub fn pressures(&self) -> Vec<f64> {
        pressures_in_insertion_order(&self.id, &self.pr, &self.rho)
    }
}

/// Fluid state as the force phase reads it (all in fluid grid order).
#[derive(Clone, Copy)]
pub struct FluidView<'a, T: Real> {
    /// Positions.
    pub x: &'a [T::V],
    /// Velocities.
    pub v: &'a [T::V],
    /// Densities.
    pub rho: &'a [T],
    /// Pressure over density squared, p / rho^2.
    pub pr: &'a [T],
    /// The grid the fluid is sorted by.
    pub grid: &'a CellGrid<T>,
}

/// Fixed boundary particles as the fluid phases read them (in boundary grid order).
#[derive(Clone, Copy)]
pub struct WallView<'a, T: Real> {
    /// Positions.
    pub x: &'a [T::V],
    /// Densities.
    pub rho: &'a [T],
    /// Pressure over density squared, p / rho^2.
    pub pr: &'a [T],
    /// The velocity the viscous term sees.
    pub v: &'a [T::V],
    /// The velocity the wall particle moves with (zero for walls in place, whatever velocity
    /// they show the viscous term), which the continuity equation sees.
    pub vel: &'a [T::V],
    /// False for free-slip walls: no viscous interaction.
    pub viscous: bool,
    /// Whether the walls' density mirrors the fluid's (the Adami model's, extrapolated from
    /// the fluid): density diffusion then runs over fluid-wall pairs too.
    pub mirrored: bool,
    /// The acoustic wall pressure of the pressure force (the Adami model's; None here, set by
    /// the force phase, which knows the equation of state): see [`WallImpedance`].
    pub impedance: Option<WallImpedance<T>>,
    /// The boundary's own grid.
    pub grid: &'a CellGrid<T>,
    /// The boundary's bounding box grown by the support radius: a fluid particle outside it
    /// has no boundary neighbour.
    pub reach: Aabb<T>,
    /// Each fluid particle's wall neighbours within the support and a skin (by fluid slot),
    /// built with the fluid's neighbour lists and valid until the walls are re-sorted (they
    /// move): read instead of querying `grid` (None: query it).
    pub lists: Option<&'a NeighborLists>,
}

/// The pressure a fluid particle moving at u towards a rigid wall meets there, beyond the
/// extrapolated one: the linearised Riemann problem between the fluid's state and its mirror
/// image behind the wall (normal velocity reversed) has the contact pressure
/// p* = (p_i + p_b) / 2 + rho_i rho_b c0 (2 u) / (rho_i + rho_b) (Toro 2009, "Riemann Solvers
/// and Numerical Methods for Fluid Dynamics", section 9.3; the wall state of Zhang, Hu & Adams
/// 2017, "A weakly compressible SPH method based on a low-dissipation Riemann solver",
/// J. Comput. Phys. 335), the water-hammer pressure rho c0 u of Joukowsky for a fluid at rest
/// on either side. Its part beyond p_i and p_b is dissipative (it opposes the normal
/// velocity), and dissipation is what the extrapolated wall pressure needs: it is not the
/// gradient of an energy, and on its own it pumps energy into a tank at rest. u is taken
/// along the wall's normal at i (the direction of sum_b grad_i W_ib), so that tangential
/// motion is not damped (along each pair's direction it acted as a viscosity). As an explicit
/// damping its rate times dt is about 1 over a flat wall at WCSPH's sound-speed limit
/// (Courant number 1; explicit damping is stable below 2), so it holds wherever the time step
/// does.
#[derive(Clone, Copy, Debug)]
pub struct WallImpedance<T: Real> {
    /// The sound speed c0.
    pub sound_speed: T,
    /// Whether the pair's pressure is clamped at >= 0 (the equation of state clamps: a wall
    /// then never pulls the fluid, however fast it leaves).
    pub clamp: bool,
}

impl<T: Real> WallView<'_, T> {
    /// False when no boundary particle can be within the support radius of `xi` (a fluid
    /// particle away from the walls pays two comparisons and one load).
    #[inline(always)]
    pub fn near(&self, xi: T::V) -> bool {
        self.reach.contains(xi) && self.grid.block_has_points(xi)
    }

    /// Calls `f(k, x_ik, r^2)` for every wall particle k within `radius_sq` (at most the
    /// support's square) of fluid particle `i` at `xi`: from its wall list when the walls
    /// hold one, else from a query of the walls' grid (none where it is not [`Self::near`]).
    /// `PERIODIC` as in [`for_each_neighbor`]. Both visit the hits in wall-slot order along each
    /// cell row, the same order without periodic axes.
    #[inline(always)]
    pub fn for_each_neighbor_of<const PERIODIC: bool>(
        &self,
        i: usize,
        xi: T::V,
        radius_sq: T,
        f: impl FnMut(usize, T::V, T),
    ) {
        match self.lists {
            Some(l) => l.for_each_within::<T, PERIODIC>(i, xi, self.x, self.grid, radius_sq, f),
            None if self.near(xi) => {
                for_each_neighbor::<T, PERIODIC>(self.grid, self.x, xi, radius_sq, f)
            }
            None => {}
        }
    }

    /// Whether fluid particle `i` at `xi` may have wall neighbours: a non-empty wall list, or
    /// (without lists) [`Self::near`].
    #[inline(always)]
    pub fn near_particle(&self, i: usize, xi: T::V) -> bool {
        match self.lists {
            Some(l) => !l.of(i).is_empty(),
            None => self.near(xi),
        }
    }
}

/// A wall particle without a motion law.
const NO_LAW: u32 = u32::MAX;

/// Wall particles of a world, stored in the order of their grid.
#[derive(Clone, Debug)]
pub struct Walls<T: Real> {
    /// Positions.
    pub x: Vec<T::V>,
    id: Vec<u32>,
    /// Prescribed velocity.
    pub velocity: Vec<T::V>,
    /// Acceleration: a motion law's for the moving particles that follow one, else zero
    /// (constant velocities; a velocity set between steps is a jump, not an acceleration).
    /// The Adami wall pressure sees it.
    pub acc: Vec<T::V>,
    /// Whether the particle moves with its velocity (else it stays in place).
    moving: Vec<bool>,
    n_moving: usize,
    /// The motion laws (in local coordinates), indexed by `law`.
    laws: Vec<Motion>,
    /// Each particle's law (`NO_LAW`: none).
    law: Vec<u32>,
    /// Each particle's position at its law's time 0 (for particles with a law).
    anchor: Vec<T::V>,
    /// The laws' states at the time they were last applied (scratch).
    frames: Vec<crate::motion::Frame>,
    /// The velocity the viscous term sees (the prescribed one, or the Adami no-slip one).
    pub v_visc: Vec<T::V>,
    /// The velocity the particle moves with: the prescribed one if it moves, else zero (a lid
    /// in place slides tangentially but compresses nothing). The continuity equation sees it.
    v_motion: Vec<T::V>,
    pub(crate) grid: CellGrid<T>,
    /// Density without fluid around (the wall model's; summation: the wall-wall sum).
    pub rho_static: Vec<T>,
    /// p / rho^2 without fluid around.
    pub pr_static: Vec<T>,
    /// Densities.
    pub rho: Vec<T>,
    /// p / rho^2.
    pub pr: Vec<T>,
    reach: Aabb<T>,
    periods: [Option<(f64, f64)>; 2],
    /// False for free-slip walls: no viscous interaction with the fluid.
    viscous: bool,
    /// Whether the wall density mirrors the fluid's (see [`WallView::mirrored`]).
    mirrored: bool,
    /// Slots whose state currently depends on the fluid.
    touched: Range<usize>,
    /// Slots updated by the last density or extrapolation pass.
    updated: Range<usize>,
    /// Each fluid particle's wall neighbours (see [`WallView::lists`]), and whether they hold
    /// for the current wall slots and fluid slots.
    fluid_lists: NeighborLists,
    fluid_lists_valid: bool,
}

impl<T: Real> Walls<T> {
    /// No wall particles, for neighbour queries of radius `support`; `viscous` false for
    /// free-slip walls, `mirrored` for a wall density extrapolated from the fluid.
    pub fn new(
        support: T,
        periods: [Option<(f64, f64)>; 2],
        viscous: bool,
        mirrored: bool,
    ) -> Self {
        // walls enclose empty space, so their grid is sparse by nature; it is queried by every
        // fluid particle each step, where dense cells are much faster
        let mut grid = CellGrid::with_dense_floor(support, DENSE_WALL_CELLS);
        for (axis, p) in periods.iter().enumerate() {
            if let Some((lo, period)) = p {
                grid.set_periodic(axis, *lo, *period);
            }
        }
        Self {
            x: Vec::new(),
            id: Vec::new(),
            velocity: Vec::new(),
            acc: Vec::new(),
            moving: Vec::new(),
            n_moving: 0,
            laws: Vec::new(),
            law: Vec::new(),
            anchor: Vec::new(),
            frames: Vec::new(),
            v_visc: Vec::new(),
            v_motion: Vec::new(),
            grid,
            rho_static: Vec::new(),
            pr_static: Vec::new(),
            rho: Vec::new(),
            pr: Vec::new(),
            reach: Aabb::new(T::V::ZERO, T::V::ZERO),
            periods,
            viscous,
            mirrored,
            touched: 0..0,
            updated: 0..0,
            fluid_lists: NeighborLists::default(),
            fluid_lists_valid: false,
        }
    }

    /// Number of wall particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Insertion index of the wall particle at grid slot `slot`.
    pub fn insertion_index(&self, slot: usize) -> usize {
        self.id[slot] as usize
    }

    /// Number of wall particles that move.
    pub fn n_moving(&self) -> usize {
        self.n_moving
    }

    /// Appends particles at `points` with velocity `velocity` (moving with it when `moving`),
    /// all already validated; insertion indices continue from the current count. The caller
    /// then re-sorts ([`Walls::sort`]) and sets the wall model's rest state.
    pub fn append(&mut self, points: &[T::V], velocity: &[T::V], moving: &[bool]) {
        debug_assert!(velocity.len() == points.len() && moving.len() == points.len());
        let n0 = self.x.len() as u32;
        self.x.extend_from_slice(points);
        self.id.extend(n0..n0 + points.len() as u32);
        self.velocity.extend_from_slice(velocity);
        self.acc.resize(self.x.len(), T::V::ZERO);
        self.moving.extend_from_slice(moving);
        self.n_moving += moving.iter().filter(|&&m| m).count();
        self.law.resize(self.x.len(), NO_LAW);
        self.anchor.resize(self.x.len(), T::V::ZERO);
    }

    /// Appends particles at `points` that follow `law` (in local coordinates), with
    /// `anchors` their positions at the law's time 0 (for particles in place, their
    /// positions); with `moving` false they stay where they are and take only the law's
    /// velocity there. Velocities are the law's at time `t`. The caller re-sorts.
    pub fn append_with_law(
        &mut self,
        points: &[T::V],
        anchors: &[T::V],
        law: Motion,
        moving: bool,
        t: f64,
    ) {
        let k = self.laws.len() as u32;
        self.laws.push(law);
        let n0 = self.x.len();
        let zero = vec![T::V::ZERO; points.len()];
        self.append(points, &zero, &vec![moving; points.len()]);
        self.law[n0..].fill(k);
        self.anchor[n0..].copy_from_slice(anchors);
        // moving walls at once where their law puts them (to round-off where given): the
        // state a checkpoint restores
        self.apply_laws(t, true);
    }

    /// Makes the particles with insertion index in `ids` (all when None) follow `law` (in
    /// local coordinates) from time `t` on, from where they are: a moving particle's anchor
    /// becomes the point the law takes to its position at `t`, one in place keeps its
    /// position as its anchor. With None they follow no law from now on and stand still
    /// where they are (velocity zero). The caller re-sorts (the law recomputes the moving
    /// ones' positions, to round-off).
    pub fn set_law(&mut self, ids: Option<&[usize]>, law: Option<Motion>, t: f64) {
        let mut pick = vec![ids.is_none(); self.x.len()];
        for &i in ids.unwrap_or(&[]) {
            pick[i] = true;
        }
        let k = law.as_ref().map(|_| self.laws.len() as u32);
        for slot in 0..self.x.len() {
            if !pick[self.id[slot] as usize] {
                continue;
            }
            match (&law, k) {
                (Some(m), Some(k)) => {
                    self.law[slot] = k;
                    self.anchor[slot] = if self.moving[slot] {
                        let x = crate::real::vec_to::<T>(self.x[slot]);
                        crate::real::vec_from::<T>(m.anchor_of(x, t))
                    } else {
                        self.x[slot]
                    };
                }
                _ => {
                    self.law[slot] = NO_LAW;
                    self.velocity[slot] = T::V::ZERO;
                    self.acc[slot] = T::V::ZERO;
                }
            }
        }
        if let Some(m) = law {
            self.laws.push(m);
        }
        self.apply_laws(t, true);
    }

    /// Whether any particle follows a motion law.
    pub fn has_laws(&self) -> bool {
        !self.laws.is_empty()
    }

    /// The laws (local coordinates), each particle's law (None: none) and anchor, in
    /// insertion order.
    pub fn laws(&self) -> (&[Motion], Vec<Option<u32>>, Vec<T::V>) {
        let law = to_insertion_order(&self.id, &self.law, |k| (k != NO_LAW).then_some(k));
        (
            &self.laws,
            law,
            to_insertion_order(&self.id, &self.anchor, |a| a),
        )
    }

    /// The first of the particles with insertion indices `ids` that follows a law.
    pub fn follows_law(&self, ids: &[usize]) -> Option<usize> {
        if self.laws.is_empty() {
            return None;
        }
        let law = to_insertion_order(&self.id, &self.law, |k| k);
        ids.iter().copied().find(|&i| law[i] != NO_LAW)
    }

    /// The largest speed any law gives its particles.
    pub fn peak_law_speed(&self) -> f64 {
        // per law, the largest radius of a particle that follows it (None: no particle does,
        // as a law replaced or released on a live world)
        let mut radius: Vec<Option<f64>> = vec![None; self.laws.len()];
        for (&k, a) in self.law.iter().zip(&self.anchor) {
            if k != NO_LAW {
                let r = match self.laws[k as usize] {
                    Motion::Rotate { centre, .. } => {
                        let a = crate::real::vec_to::<T>(*a);
                        (a[0] - centre[0]).hypot(a[1] - centre[1])
                    }
                    _ => 0.0,
                };
                let slot = &mut radius[k as usize];
                *slot = Some(slot.unwrap_or(0.0).max(r));
            }
        }
        self.laws
            .iter()
            .zip(radius)
            .filter_map(|(law, r)| r.map(|r| law.peak_speed(r)))
            .fold(0.0, f64::max)
    }

    /// Puts the particles that follow a law at its state at time `t`: their velocity, and
    /// with `move_them` the moving ones' positions. The caller re-sorts.
    pub fn apply_laws(&mut self, t: f64, move_them: bool) {
        if self.laws.is_empty() {
            return;
        }
        // each law's state at t, in a buffer kept between steps
        let mut frames = std::mem::take(&mut self.frames);
        frames.clear();
        frames.extend(self.laws.iter().map(|l| l.frame(t)));
        let periods = self.periods;
        for slot in 0..self.x.len() {
            let k = self.law[slot];
            if k == NO_LAW {
                continue;
            }
            let (law, frame) = (&self.laws[k as usize], &frames[k as usize]);
            let v = if self.moving[slot] {
                let a = crate::real::vec_to::<T>(self.anchor[slot]);
                let (x, v) = law.apply(frame, a);
                if move_them {
                    self.x[slot] = wrap::<T>(crate::real::vec_from::<T>(x), &periods);
                }
                self.acc[slot] = crate::real::vec_from::<T>(law.acceleration_at(frame, x));
                v
            } else {
                // in place: the law's velocity where the particle is
                law.velocity_at(frame, crate::real::vec_to::<T>(self.x[slot]))
            };
            self.velocity[slot] = crate::real::vec_from::<T>(v);
        }
        self.frames = frames;
    }

    /// Whether each particle moves, in insertion order.
    pub fn moving(&self) -> Vec<bool> {
        to_insertion_order(&self.id, &self.moving, |m| m)
    }

    /// Sorts the particles into their grid (dense enough for `n_fluid` fluid particles'
    /// queries), sizes the static arrays and sets the reach box; the wall model fills
    /// `rho_static` and `pr_static` next, then [`Walls::reset_to_static`].
    pub fn sort(&mut self, support: T, n_fluid: usize) {
        self.fluid_lists_valid = false;
        self.grid
            .set_dense_floor(Self::dense_floor(self.x.len(), n_fluid));
        self.grid.build(&self.x, &self.id);
        self.grid.mark_blocks();
        let mut tmp = Vec::with_capacity(self.x.len());
        self.grid.permute(&self.x, &mut tmp);
        std::mem::swap(&mut self.x, &mut tmp);
        let mut tmp = Vec::with_capacity(self.x.len());
        self.grid.permute(&self.velocity, &mut tmp);
        std::mem::swap(&mut self.velocity, &mut tmp);
        let mut tmp = Vec::with_capacity(self.x.len());
        self.grid.permute(&self.moving, &mut tmp);
        std::mem::swap(&mut self.moving, &mut tmp);
        if !self.laws.is_empty() {
            let mut tmp = Vec::with_capacity(self.x.len());
            self.grid.permute(&self.law, &mut tmp);
            std::mem::swap(&mut self.law, &mut tmp);
            let mut tmp = Vec::with_capacity(self.x.len());
            self.grid.permute(&self.anchor, &mut tmp);
            std::mem::swap(&mut self.anchor, &mut tmp);
            let mut tmp = Vec::with_capacity(self.x.len());
            self.grid.permute(&self.acc, &mut tmp);
            std::mem::swap(&mut self.acc, &mut tmp);
        }
        self.grid.permute_ids(&mut self.id);
        let n = self.x.len();
        self.rho_static.resize(n, T::ZERO);
        self.pr_static.resize(n, T::ZERO);
        let (lo, hi) = self.grid.bounds();
        self.reach = unbounded_along(Aabb::new(lo, hi).grown(support), &self.periods);
    }

    /// Every particle at its static state: no fluid around, the prescribed velocity.
    pub fn reset_to_static(&mut self) {
        self.rho.clone_from(&self.rho_static);
        self.pr.clone_from(&self.pr_static);
        self.v_visc.clone_from(&self.velocity);
        self.update_motion();
        self.touched = 0..0;
        self.updated = 0..0;
    }

    fn dense_floor(n_walls: usize, n_fluid: usize) -> usize {
        DENSE_WALL_CELLS.max(16 * (n_walls + n_fluid))
    }

    /// Every fluid particle queries the walls' grid each step, and sparse queries cost binary
    /// searches: once the fluid is large enough to afford dense cells for the walls' box, the
    /// grid is rebuilt dense. (The sorted order is the same in both layouts.)
    pub fn fit_grid(&mut self, n_fluid: usize) {
        let floor = Self::dense_floor(self.x.len(), n_fluid);
        if self.grid.is_sparse() && self.grid.box_cells() <= floor as f64 {
            self.grid.set_dense_floor(floor);
            self.grid.build(&self.x, &self.id);
            self.grid.mark_blocks();
        }
    }

    /// Sets the prescribed velocity of the particles with insertion index in `ids` (all when
    /// None); a path of any shape is then followed piecewise by changing it between steps.
    pub fn set_velocity(&mut self, ids: Option<&[usize]>, velocity: T::V) {
        let mut pick = vec![ids.is_none(); self.x.len()];
        if let Some(ids) = ids {
            for &i in ids {
                pick[i] = true;
            }
        }
        for (slot, &id) in self.id.iter().enumerate() {
            if pick[id as usize] {
                self.velocity[slot] = velocity;
                self.v_visc[slot] = velocity;
            }
        }
        self.update_motion();
    }

    /// v_motion from the prescribed velocities and the moving flags.
    fn update_motion(&mut self) {
        self.v_motion.clear();
        self.v_motion
            .extend(
                self.velocity
                    .iter()
                    .zip(&self.moving)
                    .map(|(&v, &m)| if m { v } else { T::V::ZERO }),
            );
    }

    /// Moves the moving particles by dt times their velocity (wrapped along periodic axes),
    /// and those that follow a law to its state at `t` (the time after the step); true when
    /// some particle moved, which the caller then re-sorts. Walls in place that follow a law
    /// only take its new velocity (the viscous term's too): nothing to re-sort.
    pub fn advance(&mut self, dt: T, t: f64) -> bool {
        if self.n_moving == 0 {
            if !self.laws.is_empty() {
                self.apply_laws(t, true);
                // as reset_to_static would set them (the wall model's no-slip velocity, where
                // it has one, is extrapolated from these in its pressure phase)
                for (slot, &k) in self.law.iter().enumerate() {
                    if k != NO_LAW {
                        self.v_visc[slot] = self.velocity[slot];
                    }
                }
            }
            return false;
        }
        let periods = self.periods;
        for (((x, &v), &m), &k) in self
            .x
            .iter_mut()
            .zip(&self.velocity)
            .zip(&self.moving)
            .zip(&self.law)
        {
            if m && k == NO_LAW {
                *x = wrap::<T>(*x + v * dt, &periods);
            }
        }
        self.apply_laws(t, true);
        true
    }

    /// The read-only view the fluid phases use (None without wall particles).
    pub fn view(&self) -> Option<WallView<'_, T>> {
        (!self.x.is_empty()).then_some(WallView {
            x: &self.x,
            rho: &self.rho,
            pr: &self.pr,
            v: &self.v_visc,
            vel: &self.v_motion,
            viscous: self.viscous,
            mirrored: self.mirrored,
            impedance: None,
            grid: &self.grid,
            reach: self.reach,
            lists: self.fluid_lists_valid.then_some(&self.fluid_lists),
        })
    }

    /// Lists each fluid particle's wall neighbours closer than `radius` (at most the wall
    /// grid's cell size) at the fluid positions `x` of grid `fluid` (built from them): valid
    /// for these fluid slots until the walls are re-sorted, and while the fluid stays within
    /// `radius - support` of `x` (the caller's skin).
    pub fn build_fluid_lists(&mut self, fluid: &CellGrid<T>, x: &[T::V], radius: T) {
        if self.x.is_empty() {
            self.fluid_lists_valid = false;
            return;
        }
        // lists too large for their u32 row starts are not kept: the sweeps search the cells
        self.fluid_lists_valid = self
            .fluid_lists
            .build_across(fluid, x, &self.grid, &self.x, radius);
    }

    /// Whether the fluid's wall lists are kept (built and still valid).
    pub fn has_fluid_lists(&self) -> bool {
        self.fluid_lists_valid
    }

    /// Forgets the fluid's wall lists (the fluid was re-sorted without them).
    pub fn drop_fluid_lists(&mut self) {
        self.fluid_lists_valid = false;
    }

    /// The span of slots to update for fluid within `fluid_reach`, merged with the slots updated
    /// last time (which must be reset if the fluid left them).
    pub fn span(&mut self, fluid_reach: Option<Aabb<T>>) -> Range<usize> {
        let span = match fluid_reach {
            Some(r) => self.grid.rows_span(r.lo, r.hi),
            None => 0..0,
        };
        let updated = union(&self.touched, &span);
        self.touched = span;
        self.updated = updated.clone();
        updated
    }

    /// The slots the last [`Walls::span`] returned.
    pub fn updated(&self) -> Range<usize> {
        self.updated.clone()
    }

    /// Number of particles the last density or extrapolation pass updated.
    pub fn updated_count(&self) -> usize {
        self.updated.len()
    }

    /// The walls' own grid.
    pub fn grid(&self) -> &CellGrid<T> {
        &self.grid
    }

    /// Positions in insertion order (local coordinates).
    pub fn positions(&self) -> Vec<[f64; 2]> {
        to_insertion_order(&self.id, &self.x, |v| [v.x().to_f64(), v.y().to_f64()])
    }

    /// Prescribed velocities in insertion order.
    pub fn velocities(&self) -> Vec<[f64; 2]> {
        to_insertion_order(&self.id, &self.velocity, |v| {
            [v.x().to_f64(), v.y().to_f64()]
        })
    }

    /// Densities in insertion order.
    pub fn densities(&self) -> Vec<f64> {
        to_insertion_order(&self.id, &self.rho, |r| r.to_f64())
    }

    /// Pressures in insertion order (p = pr rho^2).
    pub fn pressures(&self) -> Vec<f64> {
        pressures_in_insertion_order(&self.id, &self.pr, &self.rho)
    }
}

/// The smallest range covering both (empty ranges ignored).
fn union(a: &Range<usize>, b: &Range<usize>) -> Range<usize> {
    match (a.is_empty(), b.is_empty()) {
        (true, _) => b.clone(),
        (_, true) => a.clone(),
        _ => a.start.min(b.start)..a.end.max(b.end),
    }
}
