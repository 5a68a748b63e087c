//! Divergence-free SPH (Bender & Koschier 2015, "Divergence-free smoothed particle
//! hydrodynamics", Proc. ACM SIGGRAPH/Eurographics SCA; 2017, IEEE TVCG 23): an implicit
//! incompressible solver. Two pressure solves per step keep the density error and the velocity
//! divergence below a tolerance, so the time step is bounded by the flow speed (CFL with |v|
//! instead of the sound speed) rather than a numerical sound speed.
//!
//! With kappa_i the stiffness of particle i and k_i = kappa_i / rho_i, the pressure
//! acceleration is
//!
//!   a_i = -m0 sum_j (k_i + k_j) grad W_ij - m0 sum_b (k_i + k_b) grad W_ib,
//!
//! the walls' stiffness extrapolated from their fluid neighbours as Adami, Hu & Adams (2012,
//! eq. 27) extrapolate pressure,
//!
//!   k_b = sum_f w_bf k_f + max(g . sum_f w_bf rho_f (x_b - x_f), 0) / rho0^2,
//!   w_bf = W_bf / sum_f' W_bf',
//!
//! the hydrostatic offset applied once per density solve (the iterations add increments; a wall
//! pushes, never pulls). The walls used to mirror each fluid particle's own stiffness, k_b = k_i
//! (Akinci et al. 2012): a particle beside a vertical wall then feels no vertical pressure
//! gradient from the wall's side, so the fluid along side walls sinks against the bulk and a
//! tank at rest kept circulating (measured, 48 particles, summation walls: kinetic energy 5e-3
//! m g H per particle for good; a layer periodic in x on a floor stayed at rest). With the
//! extrapolation it settles (below 1e-12 after 50 s). One Jacobi-style update sets
//!
//!   kappa_i = (rho*_i - rho0) / dt^2 alpha_i      (density solve, rho* = rho + dt Drho/Dt)
//!   kappa_i = (Drho_i/Dt) / dt alpha_i            (divergence solve),
//!   alpha_i = rho_i / ((S_f + S_b) . (S_f + S_b + S_w) + sum_(j fluid) |m0 grad W_ij|^2),
//!
//! S_f and S_b the sums of m0 grad W_ij over fluid and wall neighbours and S_w = sum_b w_bi m0
//! grad W_ib (k_i's share of the k_b it pushes against; the mirror had S_w = S_b), which makes
//! the update exact for particle i when its neighbours' stiffness is held fixed (Bender &
//! Koschier 2017, eq. 8-10).
//! Only compression is corrected (kappa >= 0), so free surfaces need no special treatment.
//! Each iteration is a relaxed Jacobi step towards rho0: the update above times
//! [`RELAXATION`] = 1/2, as the relaxed Jacobi of implicit incompressible SPH (Ihmsen et al.
//! 2014, "Implicit incompressible SPH", IEEE TVCG 20, omega = 0.5); the density solve iterates
//! until the mean compression of the prediction, mean max(rho*_i - rho0, 0) / rho0, is within
//! density_tolerance (what solver_stats reports). The full update over-corrects where a
//! particle has many neighbours: a 6 x 6 tank filled 3 deep at h = 1.3 dx (36 particles, each
//! within reach of a wall) diverged within 0.8 s, and the Wendland kernel at h = 1.5 dx within
//! 1.1 s; relaxed, both settle (kinetic energy below 1e-13 m g H per particle after 50 s).
//! Each particle used to be corrected only to rho0 (1 + density_tolerance), a dead band kept
//! against the channel flows' summation-density scatter (DFSPH now refuses those: they need
//! tension). At rest under gravity every particle then sat at the band's edge, the mean
//! compression reached the tolerance only from above, and without the warm start's overshoot
//! every step ran to max_iterations; with the full update towards rho0 instead, the tanks
//! above diverged sooner. Relaxed and towards rho0, the small tank converges in the
//! two-iteration minimum with 1e-5 mean compression, and the built-in tank (24 x 16, 8 deep,
//! 20 s) is 4.6 to 14 % RMS off the hydrostatic pressure (it was 20 to 42 %). (Earlier still
//! the solve stopped on the mean excess over the band, or when an iteration gained under 1 %:
//! that left 0.17 % mean compression in the seed's dam break.)
//! The density solve starts from half the previous step's pressure (warm start, Bender &
//! Koschier 2017; the half as in their implementation, measured here: the full pressure
//! over-corrects and oscillates): a resting column then keeps most of its hydrostatic pressure
//! from step to step instead of rebuilding it by Jacobi iterations, which converge slowly for
//! long-range modes.
//! Every function here is gather-style and deterministic for any thread count.

use super::method::{restore_field, Method, Phase, SolverStats, STABILITY};
use crate::aabb::Aabb;
use crate::error::SphError;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{
    for_each_neighbor_any, for_each_strip_point, for_each_upper_neighbor, Add, CellGrid, Colour,
    NeighborLists, Sum,
};
use crate::par::{Chunked, SERIAL_LEN};
use crate::params::{Params, WallModel};
use crate::particles::{to_insertion_order, Fluid, WallView, MIN_LEN};
use crate::real::{Real, Vector};
use rayon::prelude::*;
use std::ops::Range;

/// DFSPH's density solve runs at least this many iterations per step.
const MIN_DENSITY_ITERATIONS: u32 = 2;

/// The relaxation omega of both solves' Jacobi iterations (module docs).
const RELAXATION: f64 = 0.5;

/// DFSPH's per-particle state and scratch (grid order). The stiffness it carries from step to
/// step (k = kappa / rho, the warm start) is kept in the fluid's `pr`.
#[derive(Clone, Debug, Default)]
pub struct Dfsph<T: Real> {
    /// The factor alpha_i of the current positions.
    alpha: Vec<T>,
    /// k_i = kappa_i / rho_i of the current iteration.
    k: Vec<T>,
    /// Density rates.
    rate: Vec<T>,
    /// The divergence solve's acceleration.
    acc_div: Vec<T::V>,
    /// The carried stiffness in the new order while the fluid is re-sorted.
    pr_next: Vec<T>,
    /// What the last step's solves did.
    stats: SolverStats,
    /// The step's neighbours with their kernel gradients.
    pairs: Pairs<T>,
    /// Per-chunk partial sums of the solves' error means (kept, so no step allocates).
    partial: Vec<f64>,
    /// alpha's fluid sums of m grad W and |m grad W|^2 (scratch).
    grad_sum: Vec<T::V>,
    grad_sq: Vec<T>,
    /// The walls' stiffness of the current iteration (one per wall particle).
    k_wall: Vec<T>,
}

impl<T: Real, K: Kernel> Method<T, K> for Dfsph<T> {
    fn follow_sort(&mut self, grid: &CellGrid<T>, fluid: &mut Fluid<T>) {
        grid.permute(&fluid.pr, &mut self.pr_next);
        std::mem::swap(&mut fluid.pr, &mut self.pr_next);
    }

    /// Summation density, then the factor alpha of the solves.
    fn density(&mut self, ph: &mut Phase<'_, T, K>) {
        ph.summation_density();
        self.pairs.build(
            ph.kernel,
            ph.fluid,
            ph.grid,
            ph.lists,
            ph.fluid_reach,
            ph.walls.view(),
            ph.gravity,
            T::from_f64(ph.lattice_density),
        );
        self.alpha.resize(ph.fluid.len(), T::ZERO);
        alpha(
            &self.pairs,
            ph.grid,
            ph.mass,
            &ph.fluid.rho,
            &mut self.grad_sum,
            &mut self.grad_sq,
            &mut self.alpha,
        );
    }

    /// DFSPH's pressure comes from its solve, the walls' from the fluid's; the Adami model
    /// still extrapolates the walls' velocity for the no-slip viscous term.
    fn pressure(&mut self, ph: &mut Phase<'_, T, K>) {
        if ph.params.wall_model == WallModel::Adami {
            ph.wall_pressure();
        }
    }

    /// The non-pressure forces; the pressure acceleration comes from the solves.
    fn forces(&mut self, ph: &mut Phase<'_, T, K>) {
        ph.force_pass(crate::sph::ForceMode::NoPressure, &mut []);
    }

    fn solve_pressure(&mut self, ph: &mut Phase<'_, T, K>) {
        self.pressure_solve(ph);
    }

    fn state(&self, fluid: &Fluid<T>) -> Vec<(&'static str, Vec<f64>)> {
        vec![(
            "stiffness",
            to_insertion_order(&fluid.id, &fluid.pr, |r| r.to_f64()),
        )]
    }

    fn set_state(
        &mut self,
        fluid: &mut Fluid<T>,
        state: &[(&str, Vec<f64>)],
    ) -> Result<(), SphError> {
        restore_field(
            state,
            "stiffness",
            &fluid.id,
            &mut fluid.pr,
            f64::is_finite,
            "finite",
        )
    }

    /// Incompressible: no sound speed bounds the step, only the flow.
    fn compressible(&self) -> bool {
        false
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }

    /// The acoustic coefficient is 0.8: with the free-fall speed as its signal speed, the
    /// small dam break ran stable at a Courant number of 1.2 and diverged at 1.03 in another
    /// start, so 1 is no margin (tests/test_stability.py).
    fn stability_coefficients(&self, _: &Params) -> [f64; 3] {
        [0.8, STABILITY[1], STABILITY[2]]
    }

    fn describe(&self, p: &Params) -> String {
        format!(
            "dfsph (implicit, incompressible: density and divergence solves to a mean density \
             error of {}, at most {} iterations each)",
            p.density_tolerance, p.max_iterations
        )
    }

    fn pressure_phase(&self, _: &Params) -> &'static str {
        "pressure solve"
    }

    fn wall_phase(&self, p: &Params) -> &'static str {
        match p.wall_model {
            WallModel::Summation => "extrapolated-pressure",
            WallModel::Adami => "extrapolated-pressure, adami velocity",
        }
    }
}

impl<T: Real> Dfsph<T> {
    /// DFSPH's two solves: the divergence solve on the velocities at the start of the step,
    /// then the density solve on the predicted ones; both add their pressure acceleration to
    /// `acc` (which holds the non-pressure forces). The density solve's accumulated stiffness
    /// is the reported pressure.
    fn pressure_solve<K: Kernel>(&mut self, ph: &mut Phase<'_, T, K>) {
        let n = ph.fluid.len();
        // incompressible means "at the density a full lattice sums to": rho0 itself is off
        // by the kernel's lattice error (cubic spline: +0.34 % at h = 1.5 dx, +0.09 % at
        // h = dx), which a closed box could never reach, so the solve would push forever
        let rho0 = T::from_f64(ph.lattice_density);
        let tol = ph.params.density_tolerance;
        let max_it = ph.params.max_iterations;
        let dt = ph.dt;
        let st = self;
        st.k.resize(n, T::ZERO);
        st.rate.resize(n, T::ZERO);
        st.acc_div.clear();
        st.acc_div.resize(n, T::V::ZERO);
        let f = &mut *ph.fluid;
        let wall_v: &[T::V] = ph.walls.view().map_or(&[], |b| b.vel);
        let mut stats = SolverStats::default();
        // divergence solve: Drho/Dt -> 0 for v + dt acc_div
        loop {
            density_rate(
                &st.pairs,
                ph.grid,
                ph.mass,
                &f.v,
                &st.acc_div,
                dt,
                wall_v,
                &mut st.rate,
            );
            let err = divergence_stiffness(
                rho0,
                dt,
                &f.rho,
                &st.alpha,
                &st.rate,
                &mut st.k,
                &mut st.partial,
            );
            if err <= tol {
                break;
            }
            if stats.divergence_iterations >= max_it {
                stats.converged = false;
                break;
            }
            st.pairs.wall_stiffness(&st.k, false, &mut st.k_wall);
            add_pressure_acceleration(
                &st.pairs,
                ph.grid,
                ph.mass,
                &st.k,
                &st.k_wall,
                &mut st.acc_div,
            );
            stats.divergence_iterations += 1;
        }
        if stats.divergence_iterations > 0 {
            ph.acc
                .par_iter_mut()
                .zip(st.acc_div.par_iter())
                .chunked(1024)
                .for_each(|(a, &d)| *a += d);
        }
        // density solve: rho + dt Drho/Dt -> rho0 for v + dt acc, warm-started from the last
        // step's pressure (kept in pr, which moves with the particles)
        f.pr.resize(n, T::ZERO);
        let half = T::from_f64(0.5);
        f.pr.par_iter_mut().chunked(1024).for_each(|p| *p *= half);
        // the walls' hydrostatic offset enters here, once: the iterations add increments
        st.pairs.wall_stiffness(&f.pr, true, &mut st.k_wall);
        add_pressure_acceleration(&st.pairs, ph.grid, ph.mass, &f.pr, &st.k_wall, &mut *ph.acc);
        loop {
            density_rate(
                &st.pairs,
                ph.grid,
                ph.mass,
                &f.v,
                &*ph.acc,
                dt,
                wall_v,
                &mut st.rate,
            );
            // what is reported, what the solve iterates on and what "converged" means: the
            // mean compression of the predicted density against rho0
            stats.density_error = density_stiffness(
                rho0,
                dt,
                &f.rho,
                &st.alpha,
                &st.rate,
                &mut st.k,
                &mut f.pr,
                &mut st.partial,
            );
            // at least MIN_DENSITY_ITERATIONS (Bender & Koschier 2017, Algorithm 3): with none
            // whenever the mean error is under the tolerance, a resting column gets no
            // pressure for a few steps, sinks, and is kicked up again (measured)
            let min_done = stats.density_iterations >= MIN_DENSITY_ITERATIONS;
            let stop = min_done && stats.density_error <= tol || stats.density_iterations >= max_it;
            if stop {
                stats.converged &= stats.density_error <= tol;
                // the correction just computed is not applied: take it back out of pr
                f.pr.par_iter_mut()
                    .zip(st.k.par_iter())
                    .chunked(1024)
                    .for_each(|(p, &k)| *p -= k);
                break;
            }
            st.pairs.wall_stiffness(&st.k, false, &mut st.k_wall);
            add_pressure_acceleration(&st.pairs, ph.grid, ph.mass, &st.k, &st.k_wall, &mut *ph.acc);
            stats.density_iterations += 1;
        }
        st.stats = stats;
    }
}

/// One kind of neighbour of every particle of a set, compressed: particle i's neighbours are
/// `index[start[i]..start[i + 1]]` (slots r > 0 within the support, in the order cell
/// iteration visits them) with a payload each in `data` (a fluid pair's kernel gradient
/// grad W_ij; a fluid-wall pair's gradient and W; a wall particle's fluid sources' weights).
#[derive(Clone, Debug, Default)]
struct PairList<G> {
    start: Vec<usize>,
    index: Vec<u32>,
    data: Vec<G>,
}

/// The neighbours of one kind of every particle of a set, walked twice by
/// [`PairList::build`] (count, then fill): a trait rather than a closure, so that each walk is
/// compiled with its own callback inlined (a `dyn` callback cost an indirect call per pair).
trait Neighbours<T: Real>: Sync {
    /// Calls `f(j, x_ij, r_ij^2)` for each neighbour j of particle i, in a fixed order.
    fn each(&self, i: usize, f: impl FnMut(usize, T::V, T));
}

impl<G: Copy + Default + Send + Sync> PairList<G> {
    /// The lists of `n` particles: the neighbours `nb` gives each particle i, counted in one
    /// parallel pass, then written with their payloads `payload(i, j, x_ij, r_ij^2)` in a
    /// second into the particle's own range (blocks of MIN_LEN particles, each its range of
    /// the arrays, so the lists do not depend on the thread count).
    fn build<T: Real>(
        &mut self,
        n: usize,
        nb: &impl Neighbours<T>,
        payload: impl Fn(usize, usize, T::V, T) -> G + Sync,
    ) {
        // counts into start[i + 1], then their prefix sums in place (no per-step buffer)
        self.start.resize(n + 1, 0);
        self.start[0] = 0;
        self.start[1..]
            .par_iter_mut()
            .enumerate()
            .chunked(MIN_LEN)
            .for_each(|(i, c)| {
                let mut k = 0;
                nb.each(i, |_, _, _| k += 1);
                *c = k;
            });
        for i in 1..=n {
            self.start[i] += self.start[i - 1];
        }
        let total = self.start[n];
        self.index.resize(total, 0);
        self.data.resize(total, G::default());
        // each block of MIN_LEN particles fills its own range of the arrays
        let fill = |range: Range<usize>, bi: &mut [u32], bg: &mut [G]| {
            let mut k = 0;
            for i in range {
                nb.each(i, |j, xij, r2| {
                    bi[k] = j as u32;
                    bg[k] = payload(i, j, xij, r2);
                    k += 1;
                });
            }
        };
        if n < SERIAL_LEN {
            // a small world's lists in one go on this thread (the same arrays: each particle
            // writes its own range), as every other loop below SERIAL_LEN
            fill(0..n, &mut self.index, &mut self.data);
        } else {
            let blocks = 0..n.div_ceil(MIN_LEN);
            fill_blocks(
                &self.start,
                blocks,
                n,
                &mut self.index,
                &mut self.data,
                &fill,
            );
        }
    }

    /// No neighbours for any of `n` particles (a world without walls: no pass over the fluid).
    fn empty(&mut self, n: usize) {
        self.start.clear();
        self.start.resize(n + 1, 0);
        self.index.clear();
        self.data.clear();
    }

    /// Particle i's neighbours and their payloads.
    #[inline(always)]
    fn of(&self, i: usize) -> (&[u32], &[G]) {
        let r = self.start[i]..self.start[i + 1];
        (&self.index[r.clone()], &self.data[r])
    }

    /// The number of particles the lists are of.
    fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }
}

/// The step's pair geometry, computed once per step (positions do not change during the
/// solves) and read by alpha and by every iteration of both solves, each iteration then a
/// sparse product over the lists instead of a neighbour search with a kernel gradient per
/// pair: each fluid particle's upper half shell (each fluid pair once, applied to both sides
/// in the strips' two colours, [`for_each_strip`]), its wall neighbours (its own, with the
/// weight it has in each wall particle's extrapolation), and each wall particle's fluid
/// sources (the extrapolation's Shepard weights) with its hydrostatic offset.
#[derive(Clone, Debug, Default)]
struct Pairs<T: Real> {
    /// Per fluid particle i: fluid j (upper half shell) and grad W_ij.
    fluid: PairList<T::V>,
    /// Per fluid particle i: wall particle b, grad W_ib and w_bi = W_ib / sum_f W_bf.
    walls: PairList<(T::V, T)>,
    /// The wall slots that can have fluid neighbours: the walls' cell rows that meet the
    /// fluid's reach ([`CellGrid::rows_span`], as the wall passes use); every list below is
    /// over them, wall particle b at `b - span.start`.
    span: Range<usize>,
    /// Per wall particle b: fluid f and w_bf = W_bf / sum_f' W_bf'.
    sources: PairList<T>,
    /// Per wall particle b: the hydrostatic stiffness g . sum_f w_bf rho_f (x_b - x_f) /
    /// rho0^2, at least 0 (a wall pushes, never pulls).
    offset: Vec<T>,
    /// Per wall particle b: 1 / sum_f W_bf (0 without fluid sources; scratch of the build).
    inv_sum: Vec<T>,
}

/// Each fluid particle's upper half shell, r > 0: from the Verlet lists (the grid may be older
/// than the positions), else from the cells.
struct Upper<'a, T: Real> {
    x: &'a [T::V],
    grid: &'a CellGrid<T>,
    lists: Option<&'a NeighborLists>,
    r2max: T,
}

impl<T: Real> Neighbours<T> for Upper<'_, T> {
    #[inline(always)]
    fn each(&self, i: usize, mut f: impl FnMut(usize, T::V, T)) {
        let (x, grid, r2max) = (self.x, self.grid, self.r2max);
        // one closure per walk: a closure shared by several call sites is not inlined
        macro_rules! hit {
            () => {
                |j, xij, r2: T| {
                    if r2 > T::ZERO {
                        f(j, xij, r2)
                    }
                }
            };
        }
        match self.lists {
            Some(l) if grid.is_periodic() => {
                l.for_each_within::<T, true>(i, x[i], x, grid, r2max, hit!())
            }
            Some(l) => l.for_each_within::<T, false>(i, x[i], x, grid, r2max, hit!()),
            None => for_each_upper_neighbor(grid, x, i, r2max, hit!()),
        }
    }
}

/// Each wall particle's fluid sources, r > 0 (wall particle `s0 + w`, in reach of the fluid).
struct Sources<'a, T: Real> {
    x: &'a [T::V],
    grid: &'a CellGrid<T>,
    walls: &'a [T::V],
    s0: usize,
    reach: Option<Aabb<T>>,
    r2max: T,
}

impl<T: Real> Neighbours<T> for Sources<'_, T> {
    #[inline(always)]
    fn each(&self, w: usize, mut f: impl FnMut(usize, T::V, T)) {
        let xb = self.walls[self.s0 + w];
        if self.reach.is_some_and(|r| r.contains(xb)) {
            for_each_neighbor_any(self.grid, self.x, xb, self.r2max, |j, xbj, r2| {
                if r2 > T::ZERO {
                    f(j, xbj, r2)
                }
            });
        }
    }
}

/// Each fluid particle's wall neighbours, r > 0 (from its wall list when there is one).
struct FluidWalls<'a, T: Real> {
    x: &'a [T::V],
    walls: WallView<'a, T>,
    r2max: T,
}

impl<T: Real> Neighbours<T> for FluidWalls<'_, T> {
    #[inline(always)]
    fn each(&self, i: usize, mut f: impl FnMut(usize, T::V, T)) {
        macro_rules! hit {
            () => {
                |k, xik, r2: T| {
                    if r2 > T::ZERO {
                        f(k, xik, r2)
                    }
                }
            };
        }
        let (walls, xi, r2max) = (&self.walls, self.x[i], self.r2max);
        if walls.grid.is_periodic() {
            walls.for_each_neighbor_of::<true>(i, xi, r2max, hit!())
        } else {
            walls.for_each_neighbor_of::<false>(i, xi, r2max, hit!())
        }
    }
}

impl<T: Real> Pairs<T> {
    #[allow(clippy::too_many_arguments)]
    fn build<K: Kernel>(
        &mut self,
        kernel: &SmoothingKernel<T, K>,
        fluid: &Fluid<T>,
        grid: &CellGrid<T>,
        lists: Option<&NeighborLists>,
        fluid_reach: Option<Aabb<T>>,
        boundary: Option<WallView<'_, T>>,
        gravity: T::V,
        rho0: T,
    ) {
        let x = &fluid.x[..];
        let r2max = kernel.support_sq();
        let upper = Upper {
            x,
            grid,
            lists,
            r2max,
        };
        self.fluid
            .build(x.len(), &upper, |_, _, xij, r2| kernel.grad(xij, r2.sqrt()));
        let Some(b) = boundary else {
            self.walls.empty(x.len());
            self.span = 0..0;
            self.sources.empty(0);
            self.offset.clear();
            return;
        };
        // a fluid particle's wall neighbours lie in its reach, so in these rows
        self.span = fluid_reach.map_or(0..0, |r| b.grid.rows_span(r.lo, r.hi));
        let sources = Sources {
            x,
            grid,
            walls: b.x,
            s0: self.span.start,
            reach: fluid_reach,
            r2max,
        };
        let nb = self.span.len();
        self.inv_sum.resize(nb, T::ZERO);
        self.offset.resize(nb, T::ZERO);
        let rho = &fluid.rho[..];
        let inv_rho0_sq = T::ONE / (rho0 * rho0);
        self.inv_sum
            .par_iter_mut()
            .zip(self.offset.par_iter_mut())
            .enumerate()
            .chunked(MIN_LEN)
            .for_each(|(w, (inv, off))| {
                let (mut sw, mut sr) = (T::ZERO, T::V::ZERO);
                sources.each(w, |j, xbj, r2| {
                    let wt = kernel.w(r2.sqrt());
                    sw += wt;
                    sr += xbj * (rho[j] * wt);
                });
                *inv = if sw > T::ZERO { T::ONE / sw } else { T::ZERO };
                *off = (gravity.dot(sr) * *inv * inv_rho0_sq).max(T::ZERO);
            });
        let inv_sum = &self.inv_sum[..];
        self.sources
            .build(nb, &sources, |w, _, _, r2| kernel.w(r2.sqrt()) * inv_sum[w]);
        // each fluid particle's wall neighbours, r > 0 (from its wall list when there is one)
        let s0 = self.span.start;
        let walls = FluidWalls { x, walls: b, r2max };
        self.walls.build(x.len(), &walls, |_, k, xik, r2| {
            let r = r2.sqrt();
            (kernel.grad(xik, r), kernel.w(r) * inv_sum[k - s0])
        });
    }

    /// The walls' stiffness extrapolated from the fluid's `k`, k_b = sum_f w_bf k_f, plus the
    /// hydrostatic offset when `offset` (applied once per solve: the iterations add increments),
    /// into `out` (one per wall particle of the span, b at `b - span.start`).
    fn wall_stiffness(&self, k: &[T], offset: bool, out: &mut Vec<T>) {
        out.resize(self.sources.len(), T::ZERO);
        out.par_iter_mut()
            .enumerate()
            .chunked(MIN_LEN)
            .for_each(|(w, kb)| {
                let (fs, ws) = self.sources.of(w);
                let mut sum = if offset { self.offset[w] } else { T::ZERO };
                for (&f, &wt) in fs.iter().zip(ws) {
                    sum += wt * k[f as usize];
                }
                *kb = sum;
            });
    }
}

/// The DFSPH factor alpha_i (module docs) for every fluid particle; 0 for a particle without
/// neighbours (nothing can compress it). `grad_sum` and `grad_sq` are scratch (the fluid
/// pairs' sums of m grad W_ij and |m grad W_ij|^2, formed in half shells).
#[allow(clippy::too_many_arguments)]
fn alpha<T: Real>(
    pairs: &Pairs<T>,
    grid: &CellGrid<T>,
    mass: T,
    rho: &[T],
    grad_sum: &mut Vec<T::V>,
    grad_sq: &mut Vec<T>,
    out: &mut [T],
) {
    let n = rho.len();
    grad_sum.resize(n, T::V::ZERO);
    grad_sq.resize(n, T::ZERO);
    for colour in Colour::BOTH {
        let out = (Sum(&mut grad_sum[..]), Sum(&mut grad_sq[..]));
        for_each_strip_point(grid, colour, out, &|i, _, w| {
            let (mut gi, mut qi) = (T::V::ZERO, T::ZERO);
            let (js, gs) = pairs.fluid.of(i);
            for (&j, &gw) in js.iter().zip(gs) {
                // grad W_ji = -grad W_ij
                let g = gw * mass;
                let q = g.length_squared();
                gi += g;
                qi += q;
                let (gj, qj) = w.at(j as usize);
                *gj -= g;
                *qj += q;
            }
            let (g, q) = w.at(i);
            *g += gi;
            *q += qi;
        });
    }
    let (grad_sum, grad_sq) = (&grad_sum[..], &grad_sq[..]);
    out.par_iter_mut()
        .enumerate()
        .chunked(MIN_LEN)
        .for_each(|(i, a)| {
            let fluid = grad_sum[i];
            let (mut wall, mut own) = (T::V::ZERO, T::V::ZERO);
            for &(gw, w_bi) in pairs.walls.of(i).1 {
                wall += gw * mass;
                own += gw * (mass * w_bi);
            }
            // the wall pair term k_i + k_b carries k_i once and again with the weight w_bi
            // it has in k_b's extrapolation (module docs)
            let denom = (fluid + wall).dot(fluid + wall + own) + grad_sq[i];
            *a = if denom > T::ZERO && denom.is_finite() {
                rho[i] / denom
            } else {
                T::ZERO
            };
        });
}

/// The density rate Drho_i/Dt = m0 sum_j (v*_i - v*_j) . grad W_ij for the predicted
/// velocities v* = v + dt acc (walls: their prescribed velocity `wall_v`), written to `out`;
/// the fluid pairs' term is symmetric in i and j.
#[allow(clippy::too_many_arguments)]
fn density_rate<T: Real>(
    pairs: &Pairs<T>,
    grid: &CellGrid<T>,
    mass: T,
    v: &[T::V],
    acc: &[T::V],
    dt: T,
    wall_v: &[T::V],
    out: &mut [T],
) {
    for colour in Colour::BOTH {
        for_each_strip_point(grid, colour, Sum(&mut out[..]), &|i, _, w| {
            let vi = v[i] + acc[i] * dt;
            let mut sum = T::ZERO;
            let (js, gs) = pairs.fluid.of(i);
            for (&j, &g) in js.iter().zip(gs) {
                let j = j as usize;
                let t = mass * (vi - (v[j] + acc[j] * dt)).dot(g);
                sum += t;
                *w.at(j) += t;
            }
            let (bs, gs) = pairs.walls.of(i);
            let mut walls = T::ZERO;
            for (&b, &(g, _)) in bs.iter().zip(gs) {
                walls += (vi - wall_v[b as usize]).dot(g);
            }
            *w.at(i) += sum + mass * walls;
        });
    }
}

/// Adds the pressure acceleration of stiffnesses `k` (k_i = kappa_i / rho_i, module docs) and
/// the walls' `k_wall` ([`Pairs::wall_stiffness`]) to `acc`: -m0 sum_j (k_i + k_j) grad W_ij (antisymmetric in i and j)
/// - m0 sum_b (k_i + k_b) grad W_ib.
fn add_pressure_acceleration<T: Real>(
    pairs: &Pairs<T>,
    grid: &CellGrid<T>,
    mass: T,
    k: &[T],
    k_wall: &[T],
    acc: &mut [T::V],
) {
    for colour in Colour::BOTH {
        for_each_strip_point(grid, colour, Add(&mut acc[..]), &|i, _, w| {
            let ki = k[i];
            let mut sum = T::V::ZERO;
            let (js, gs) = pairs.fluid.of(i);
            for (&j, &g) in js.iter().zip(gs) {
                let kj = k[j as usize];
                if ki + kj != T::ZERO {
                    let t = g * (-mass * (ki + kj));
                    sum += t;
                    *w.at(j as usize) -= t;
                }
            }
            let (bs, gs) = pairs.walls.of(i);
            let mut walls = T::V::ZERO;
            for (&b, &(g, _)) in bs.iter().zip(gs) {
                walls += g * (ki + k_wall[b as usize - pairs.span.start]);
            }
            sum += walls * (-mass);
            *w.at(i) += sum;
        });
    }
}

/// The divergence solve's stiffness for one iteration: from the density rates `rate`, sets
/// k_i = kappa_i / rho_i with kappa_i = omega max(rate_i, 0) / dt alpha_i (only compression is
/// corrected) and returns the mean of max(rate_i, 0) dt / rho0, the relative density change
/// per step the velocity divergence causes. Deterministic (fixed-order sum; `partial` is
/// scratch).
#[allow(clippy::too_many_arguments)]
pub fn divergence_stiffness<T: Real>(
    rho0: T,
    dt: T,
    rho: &[T],
    alpha: &[T],
    rate: &[T],
    k: &mut [T],
    partial: &mut Vec<f64>,
) -> f64 {
    let err_of = |i: usize| (dt * rate[i]).max(T::ZERO);
    let scale = T::from_f64(RELAXATION) / (dt * dt);
    k.par_iter_mut()
        .enumerate()
        .chunked(4 * MIN_LEN)
        .for_each(|(i, ki)| *ki = err_of(i) * scale * alpha[i] / rho[i]);
    mean_relative(rho.len(), rho0, partial, err_of)
}

/// The density solve's stiffness for one iteration: each particle whose predicted density
/// rho*_i = rho_i + dt rate_i exceeds rho0 is corrected towards it, relaxed,
/// k_i = omega (rho*_i - rho0) / dt^2 alpha_i / rho_i (only compression is corrected), written
/// to `k` and added to `total` (the pressure this step applies, which warm-starts the next
/// one). Returns the mean compression before this correction, the mean of
/// max(rho*_i - rho0, 0) / rho0.
#[allow(clippy::too_many_arguments)]
pub fn density_stiffness<T: Real>(
    rho0: T,
    dt: T,
    rho: &[T],
    alpha: &[T],
    rate: &[T],
    k: &mut [T],
    total: &mut [T],
    partial: &mut Vec<f64>,
) -> f64 {
    let excess = |i: usize| (rho[i] + dt * rate[i] - rho0).max(T::ZERO);
    let scale = T::from_f64(RELAXATION) / (dt * dt);
    k.par_iter_mut()
        .zip(total.par_iter_mut())
        .enumerate()
        .chunked(4 * MIN_LEN)
        .for_each(|(i, (ki, ti))| {
            *ki = excess(i) * scale * alpha[i] / rho[i];
            *ti += *ki;
        });
    mean_relative(rho.len(), rho0, partial, excess)
}

/// mean_i err(i) / rho0 over n particles, summed in fixed-size chunks (deterministic), the
/// chunks' sums kept in `partial`.
fn mean_relative<T: Real>(
    n: usize,
    rho0: T,
    partial: &mut Vec<f64>,
    err_of: impl Fn(usize) -> T + Sync,
) -> f64 {
    if n == 0 {
        return 0.0;
    }
    partial.resize(n.div_ceil(4096), 0.0);
    partial.par_iter_mut().enumerate().for_each(|(c, p)| {
        *p = (c * 4096..((c + 1) * 4096).min(n))
            .map(|i| err_of(i).to_f64())
            .sum::<f64>()
    });
    partial.iter().sum::<f64>() / (n as f64 * rho0.to_f64())
}

/// Runs `fill(particles, index, data)` for the blocks `blocks` of MIN_LEN particles (of `n`),
/// each on its own range of the pair arrays (`start`: the particles' offsets), halving the
/// blocks with `rayon::join`: no list of blocks to allocate.
fn fill_blocks<G: Send>(
    start: &[usize],
    blocks: Range<usize>,
    n: usize,
    index: &mut [u32],
    data: &mut [G],
    fill: &(impl Fn(Range<usize>, &mut [u32], &mut [G]) + Sync),
) {
    if blocks.len() <= 1 {
        let b = blocks.start * MIN_LEN;
        fill(b..(b + MIN_LEN).min(n), index, data);
        return;
    }
    let mid = blocks.start + blocks.len() / 2;
    let cut = start[mid * MIN_LEN] - start[blocks.start * MIN_LEN];
    let (il, ir) = index.split_at_mut(cut);
    let (gl, gr) = data.split_at_mut(cut);
    rayon::join(
        || fill_blocks(start, blocks.start..mid, n, il, gl, fill),
        || fill_blocks(start, mid..blocks.end, n, ir, gr, fill),
    );
}
