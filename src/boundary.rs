//! Wall (boundary) particles (seed section 7): sampled along walls, they enter the density sum
//! and get a pressure, so they push fluid away; no force or integration work is done for them.
//!
//! Each wall particle has a prescribed velocity: walls that stay in place with a velocity (a
//! lid, a moving plate) and walls that move on a straight path at that velocity. The velocity
//! enters the viscous term (no-slip). Two wall models give the pressure:
//! - [`WallModel::Summation`] (the seed's): summation density over fluid and wall neighbours and
//!   the Tait pressure of it. The wall-wall part of the sum is computed when the walls change
//!   and stored; per step only the wall particles within reach of the fluid are updated, so a
//!   wall far from the fluid costs nothing.
//! - [`WallModel::Adami`] (Adami, Hu & Adams 2012, J. Comput. Phys. 231, 7057-7075): the
//!   pressure is extrapolated from the fluid neighbours, hydrostatic term included,
//!   p_w = (sum_f p_f W_wf + (g - a_w) . sum_f rho_f r_wf W_wf) / sum_f W_wf (eq. 27), the
//!   density follows from the inverse equation of state (eq. 28), and the no-slip velocity is
//!   2 v_w - sum_f v_f W_wf / sum_f W_wf (eq. 22-23).
//!
//! Walls that stay in place keep their own grid, built once; moving walls rebuild it each step.

use crate::aabb::Aabb;
use crate::grid::{to_insertion_order, CellGrid};
use crate::kernel::{Kernel, SmoothingKernel};
use crate::real::{Real, Vector};
use crate::solver::wcsph::{self, BoundaryView, FluidView, Tait};
use crate::world::{WallModel, WallSlip};
use rayon::prelude::*;
use std::ops::Range;

/// Cells the boundary grid may always use densely (5 bytes each: offset and block flag);
/// beyond, up to 16 per particle (fluid and boundary), and sparse past that.
const DENSE_WALL_CELLS: usize = 1 << 22;

/// Wall particles of a world, stored in the order of their grid.
#[derive(Clone, Debug)]
pub struct Boundary<T: Real> {
    x: Vec<T::V>,
    id: Vec<u32>,
    /// Prescribed velocity.
    velocity: Vec<T::V>,
    /// Whether the particle moves with its velocity (else it stays in place).
    moving: Vec<bool>,
    n_moving: usize,
    /// The velocity the viscous term sees (the prescribed one, or the Adami no-slip one).
    v_visc: Vec<T::V>,
    /// The velocity the particle moves with: the prescribed one if it moves, else zero (a lid
    /// in place slides tangentially but compresses nothing). The continuity equation sees it.
    v_motion: Vec<T::V>,
    grid: CellGrid<T>,
    rho_static: Vec<T>,
    pr_static: Vec<T>,
    rho: Vec<T>,
    pr: Vec<T>,
    reach: Aabb<T>,
    periods: [Option<(f64, f64)>; 2],
    model: WallModel,
    slip: WallSlip,
    rest_density: T,
    /// Slots whose state currently depends on the fluid.
    touched: Range<usize>,
    /// Slots updated by the last density or extrapolation pass.
    updated: Range<usize>,
}

/// Infinite extent along the periodic axes (a periodic axis has no far side).
pub(crate) fn unbounded_along<T: Real>(b: Aabb<T>, periods: &[Option<(f64, f64)>; 2]) -> Aabb<T> {
    let big = T::from_f64(f64::MAX);
    let (mut lo, mut hi) = ([b.lo.x(), b.lo.y()], [b.hi.x(), b.hi.y()]);
    for axis in 0..2 {
        if periods[axis].is_some() {
            lo[axis] = -big;
            hi[axis] = big;
        }
    }
    Aabb::new(T::V::new(lo[0], lo[1]), T::V::new(hi[0], hi[1]))
}

impl<T: Real> Boundary<T> {
    /// No wall particles, for neighbour queries of radius `support`.
    pub fn new(
        support: T,
        periods: [Option<(f64, f64)>; 2],
        model: WallModel,
        slip: WallSlip,
        rest_density: T,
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
            moving: Vec::new(),
            n_moving: 0,
            v_visc: Vec::new(),
            v_motion: Vec::new(),
            grid,
            rho_static: Vec::new(),
            pr_static: Vec::new(),
            rho: Vec::new(),
            pr: Vec::new(),
            reach: Aabb::new(T::V::ZERO, T::V::ZERO),
            periods,
            model,
            slip,
            rest_density,
            touched: 0..0,
            updated: 0..0,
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

    /// Adds particles at `points` with velocity `velocity` (moving with it when `moving`), all
    /// already validated. Insertion indices continue from the current count.
    #[allow(clippy::too_many_arguments)]
    pub fn extend<K: Kernel>(
        &mut self,
        points: &[T::V],
        velocity: &[T::V],
        moving: &[bool],
        kernel: &SmoothingKernel<T, K>,
        mass: T,
        eos: &Tait<T>,
        n_fluid: usize,
    ) {
        debug_assert!(velocity.len() == points.len() && moving.len() == points.len());
        let n0 = self.x.len() as u32;
        self.x.extend_from_slice(points);
        self.id.extend(n0..n0 + points.len() as u32);
        self.velocity.extend_from_slice(velocity);
        self.moving.extend_from_slice(moving);
        self.n_moving += moving.iter().filter(|&&m| m).count();
        self.rebuild(kernel, mass, eos, n_fluid);
    }

    /// Whether each particle moves, in insertion order.
    pub fn moving(&self) -> Vec<bool> {
        to_insertion_order(&self.id, &self.moving, |m| m)
    }

    /// Sorts the particles into their grid and recomputes what depends on their positions
    /// only: the wall-wall density (summation model) and the reach box.
    fn rebuild<K: Kernel>(
        &mut self,
        kernel: &SmoothingKernel<T, K>,
        mass: T,
        eos: &Tait<T>,
        n_fluid: usize,
    ) {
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
        self.grid.permute_ids(&mut self.id);
        let n = self.x.len();
        self.rho_static.resize(n, T::ZERO);
        self.pr_static.resize(n, T::ZERO);
        match self.model {
            WallModel::Summation => {
                wcsph::density(
                    kernel,
                    mass,
                    &self.x,
                    &self.grid,
                    None,
                    &mut self.rho_static,
                    None,
                );
                wcsph::equation_of_state(eos, &self.rho_static, &mut self.pr_static);
            }
            WallModel::Adami => {
                // without fluid around, a wall particle is at rest density and zero pressure
                self.rho_static.fill(self.rest_density);
                self.pr_static.fill(T::ZERO);
            }
        }
        self.rho.clone_from(&self.rho_static);
        self.pr.clone_from(&self.pr_static);
        self.v_visc.clone_from(&self.velocity);
        self.update_motion();
        let (lo, hi) = self.grid.bounds();
        self.reach = unbounded_along(Aabb::new(lo, hi).grown(kernel.support()), &self.periods);
        self.touched = 0..0;
        self.updated = 0..0;
    }

    fn dense_floor(n_boundary: usize, n_fluid: usize) -> usize {
        DENSE_WALL_CELLS.max(16 * (n_boundary + n_fluid))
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

    /// Moves the moving particles by dt times their velocity (wrapped along periodic axes) and
    /// rebuilds what depends on positions. No-op without moving particles.
    pub fn advance<K: Kernel>(
        &mut self,
        dt: T,
        kernel: &SmoothingKernel<T, K>,
        mass: T,
        eos: &Tait<T>,
        n_fluid: usize,
    ) {
        if self.n_moving == 0 {
            return;
        }
        let periods = self.periods;
        for ((x, &v), &m) in self.x.iter_mut().zip(&self.velocity).zip(&self.moving) {
            if m {
                *x = wrap::<T>(*x + v * dt, &periods);
            }
        }
        self.rebuild(kernel, mass, eos, n_fluid);
    }

    /// The read-only view the fluid phases use (None without wall particles).
    pub fn view(&self) -> Option<BoundaryView<'_, T>> {
        (!self.x.is_empty()).then_some(BoundaryView {
            x: &self.x,
            rho: &self.rho,
            pr: &self.pr,
            v: &self.v_visc,
            vel: &self.v_motion,
            viscous: self.slip == WallSlip::NoSlip,
            grid: &self.grid,
            reach: self.reach,
        })
    }

    /// The span of slots to update for fluid within `fluid_reach`, merged with the slots updated
    /// last time (which must be reset if the fluid left them).
    fn span(&mut self, fluid_reach: Option<Aabb<T>>) -> Range<usize> {
        let span = match fluid_reach {
            Some(r) => self.grid.rows_span(r.lo, r.hi),
            None => 0..0,
        };
        let updated = union(&self.touched, &span);
        self.touched = span;
        self.updated = updated.clone();
        updated
    }

    /// Density phase for the walls (summation model; the Adami model extrapolates in
    /// [`Boundary::update_pressure`] instead): updates the particles within `fluid_reach` (None:
    /// no fluid) and resets those updated before but out of reach now.
    pub fn update_density<K: Kernel>(
        &mut self,
        kernel: &SmoothingKernel<T, K>,
        mass: T,
        fluid_x: &[T::V],
        fluid_grid: &CellGrid<T>,
        fluid_reach: Option<Aabb<T>>,
    ) {
        if self.model != WallModel::Summation {
            return;
        }
        let r = self.span(fluid_reach);
        wcsph::boundary_density(
            kernel,
            mass,
            &self.x[r.clone()],
            &self.rho_static[r.clone()],
            fluid_x,
            fluid_grid,
            fluid_reach,
            &mut self.rho[r],
        );
    }

    /// Pressure phase for the walls: the equation of state of the updated densities
    /// (summation model), or the Adami extrapolation from the fluid (`fluid`, with its
    /// pressures already computed) under the body acceleration `g`.
    #[allow(clippy::too_many_arguments)]
    pub fn update_pressure<K: Kernel>(
        &mut self,
        kernel: &SmoothingKernel<T, K>,
        eos: &Tait<T>,
        fluid: FluidView<'_, T>,
        fluid_reach: Option<Aabb<T>>,
        g: T::V,
    ) {
        match self.model {
            WallModel::Summation => {
                let r = self.updated.clone();
                wcsph::equation_of_state(eos, &self.rho[r.clone()], &mut self.pr[r]);
            }
            WallModel::Adami => {
                let r = self.span(fluid_reach);
                let no_slip = self.slip == WallSlip::NoSlip;
                let (rho0, r2max) = (self.rest_density, kernel.support_sq());
                self.rho[r.clone()]
                    .par_iter_mut()
                    .zip(self.pr[r.clone()].par_iter_mut())
                    .zip(self.v_visc[r.clone()].par_iter_mut())
                    .zip(
                        self.x[r.clone()]
                            .par_iter()
                            .zip(self.velocity[r].par_iter()),
                    )
                    .with_min_len(256)
                    .for_each(|(((rho_w, pr_w), vv), (&xw, &vw))| {
                        let (mut sw, mut sp, mut sr, mut sv) =
                            (T::ZERO, T::ZERO, T::V::ZERO, T::V::ZERO);
                        if fluid_reach.is_some_and(|b| b.contains(xw)) {
                            wcsph::for_each_neighbor_any(
                                fluid.grid,
                                fluid.x,
                                xw,
                                r2max,
                                |j, xwj, r2| {
                                    let w = kernel.w(r2.sqrt());
                                    let rho_f = fluid.rho[j];
                                    sw += w;
                                    sp += fluid.pr[j] * rho_f * rho_f * w;
                                    sr += xwj * (rho_f * w);
                                    sv += fluid.v[j] * w;
                                },
                            );
                        }
                        if sw > T::ZERO {
                            // walls move at constant velocity: a_w = 0
                            let p = eos.clamped((sp + g.dot(sr)) / sw);
                            let rho = eos.density(p).max(T::from_f64(1e-3) * rho0);
                            *rho_w = rho;
                            *pr_w = p / (rho * rho);
                            *vv = if no_slip {
                                vw * T::from_f64(2.0) - sv * (T::ONE / sw)
                            } else {
                                vw
                            };
                        } else {
                            *rho_w = rho0;
                            *pr_w = T::ZERO;
                            *vv = vw;
                        }
                    });
            }
        }
    }

    /// Number of particles the last density or extrapolation pass updated.
    pub fn updated_count(&self) -> usize {
        self.updated.len()
    }

    /// Positions in insertion order.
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
        let p: Vec<T> = self
            .pr
            .iter()
            .zip(&self.rho)
            .map(|(&pr, &r)| pr * r * r)
            .collect();
        to_insertion_order(&self.id, &p, |r| r.to_f64())
    }

    /// Insertion index of the particle at grid slot `slot`.
    pub fn id(&self, slot: usize) -> u32 {
        self.id[slot]
    }
}

/// `x` wrapped into the period along the periodic axes.
#[inline(always)]
pub fn wrap<T: Real>(x: T::V, periods: &[Option<(f64, f64)>; 2]) -> T::V {
    let w = |v: T, p: Option<(f64, f64)>| match p {
        None => v,
        Some((lo, period)) => {
            let (lo, period) = (T::from_f64(lo), T::from_f64(period));
            let d = v - lo;
            if d >= T::ZERO && d < period {
                v
            } else {
                let k = (d / period).floor();
                let r = d - k * period;
                // rounding can leave r == period; the period's upper edge is its lower one
                lo + if r >= period || r < T::ZERO {
                    T::ZERO
                } else {
                    r
                }
            }
        }
    };
    T::V::new(w(x.x(), periods[0]), w(x.y(), periods[1]))
}

/// The smallest range covering both (empty ranges ignored).
fn union(a: &Range<usize>, b: &Range<usize>) -> Range<usize> {
    match (a.is_empty(), b.is_empty()) {
        (true, _) => b.clone(),
        (_, true) => a.clone(),
        _ => a.start.min(b.start)..a.end.max(b.end),
    }
}
