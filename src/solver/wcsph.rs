//! Weakly-compressible SPH, the seed's method: summation density, the Tait equation of state
//! (Monaghan 1994, "Simulating free surface flows with SPH", J. Comput. Phys. 110), the
//! symmetric pressure force (Monaghan 1992, "Smoothed particle hydrodynamics", Annu. Rev.
//! Astron. Astrophys. 30), laminar viscosity (Morris, Fox & Zhu 1997, "Modeling low Reynolds
//! number incompressible flows using SPH", J. Comput. Phys. 136) and symplectic Euler.
//!
//! Every phase is a function over slices and gather-style: particle i writes only its own
//! outputs and sums its neighbours in the grid's fixed order, so the results are bitwise
//! identical for any number of threads. Fluid arrays are indexed by grid slot (the fluid is
//! stored in grid order), boundary arrays likewise by their own grid's slot.
//!
//! Two measured choices (benches, examples/profile.rs, docs/performance.md):
//! - body force, pressure force and viscosity share one neighbour pass ([`forces`]): a pair's
//!   distance, kernel derivative and densities are loaded and computed once, not twice;
//! - the equation of state stores p / rho^2, the quantity the pressure force sums, so a pair
//!   costs one division instead of three;
//! - optionally ([`NeighborLists`]), the density pass records each particle's neighbours and
//!   the force pass reads them instead of testing every candidate again: faster, more memory.

use crate::aabb::Aabb;
use crate::grid::CellGrid;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// Parallel loops hand out at least this many particles per task.
const MIN_LEN: usize = 256;

/// Calls `f(j, x_ij, r_ij^2)` for every point j of `grid` (positions `x`, in grid order)
/// strictly within `radius_sq` of `xi`, x_ij = xi - x_j (the minimum image across periodic
/// axes); includes xi itself if it is binned.
/// `PERIODIC` as in [`CellGrid::for_each_block_range`]; [`for_each_neighbor_any`] decides it at
/// run time.
#[inline(always)]
pub fn for_each_neighbor<T: Real, const PERIODIC: bool>(
    grid: &CellGrid<T>,
    x: &[T::V],
    xi: T::V,
    radius_sq: T,
    mut f: impl FnMut(usize, T::V, T),
) {
    grid.for_each_block_range::<PERIODIC>(xi, |s, e, image| {
        for (j, &xj) in x[s..e].iter().enumerate() {
            let xij = image - xj;
            let r2 = xij.length_squared();
            if r2 < radius_sq {
                f(s + j, xij, r2);
            }
        }
    });
}

/// [`for_each_neighbor`] with the periodic choice made per call (for code off the hot path).
#[inline]
pub fn for_each_neighbor_any<T: Real>(
    grid: &CellGrid<T>,
    x: &[T::V],
    xi: T::V,
    radius_sq: T,
    f: impl FnMut(usize, T::V, T),
) {
    if grid.is_periodic() {
        for_each_neighbor::<T, true>(grid, x, xi, radius_sq, f)
    } else {
        for_each_neighbor::<T, false>(grid, x, xi, radius_sq, f)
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

/// Fluid neighbour lists, recorded by the density pass and read by the force pass: for slot
/// i, the slots j != i (r_ij > 0) within the support, in the order cell iteration visits them,
/// so forces from lists are bitwise equal to forces from cells. Fixed capacity `stride` per
/// particle; a particle with more neighbours is marked overflowed and iterates cells.
#[derive(Clone, Debug, Default)]
pub struct NeighborLists {
    /// Capacity per particle.
    pub stride: usize,
    /// `stride` slots per particle.
    pub slots: Vec<u32>,
    /// Neighbours recorded per particle, or `OVERFLOW`.
    pub counts: Vec<u16>,
}

/// `NeighborLists::counts` value of a particle whose neighbours did not fit.
pub const OVERFLOW: u16 = u16::MAX;

impl NeighborLists {
    /// Lists for `n` particles, `stride` neighbours each.
    pub fn resize(&mut self, n: usize, stride: usize) {
        self.stride = stride;
        self.slots.resize(n * stride, 0);
        self.counts.resize(n, 0);
    }

    /// The recorded neighbours of slot i (None when it overflowed).
    #[inline(always)]
    pub fn of(&self, i: usize) -> Option<&[u32]> {
        let c = self.counts[i];
        (c != OVERFLOW).then(|| &self.slots[i * self.stride..i * self.stride + c as usize])
    }
}

/// Fixed boundary particles as the fluid phases read them (in boundary grid order).
#[derive(Clone, Copy)]
pub struct BoundaryView<'a, T: Real> {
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
    /// The boundary's own grid.
    pub grid: &'a CellGrid<T>,
    /// The boundary's bounding box grown by the support radius: a fluid particle outside it
    /// has no boundary neighbour.
    pub reach: Aabb<T>,
}

impl<T: Real> BoundaryView<'_, T> {
    /// False when no boundary particle can be within the support radius of `xi` (a fluid
    /// particle away from the walls pays two comparisons and one load).
    #[inline(always)]
    pub fn near(&self, xi: T::V) -> bool {
        self.reach.contains(xi) && self.grid.block_has_points(xi)
    }
}

/// Which density divides the viscous term of a pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ViscosityForm {
    /// rho_ij = (rho_i + rho_j) / 2: pairwise antisymmetric, conserves momentum.
    #[default]
    Symmetric,
    /// rho_ij = rho_j, as in the seed: not antisymmetric when densities differ.
    Seed,
}

/// The Tait equation of state p = k ((rho / rho0)^gamma - 1), k = rho0 c0^2 / gamma
/// (Monaghan 1994), optionally clamped at p >= 0, plus an optional constant background
/// pressure p_b (Morris, Fox & Zhu 1997; Adami, Hu & Adams 2013), which keeps particle
/// distributions regular in flows with low-pressure regions.
#[derive(Clone, Copy, Debug)]
pub struct Tait<T: Real> {
    /// Stiffness k (pressure unit).
    pub stiffness: T,
    /// 1 / rho0.
    pub inv_rest_density: T,
    /// gamma, when it is a small integer (evaluated by multiplication).
    pub gamma_int: Option<u32>,
    /// gamma.
    pub gamma: T,
    /// 1 / gamma.
    pub inv_gamma: T,
    /// Background pressure p_b added to the Tait pressure.
    pub background: T,
    /// rho0.
    pub rest_density: T,
    /// Clamp negative pressures to 0.
    pub clamp: bool,
}

/// x^n by repeated squaring (n >= 1), inlined: gamma = 7 is four multiplications.
#[inline(always)]
fn powu<T: Real>(x: T, n: u32) -> T {
    let (mut base, mut n, mut out) = (x, n, T::ONE);
    while n > 0 {
        if n & 1 == 1 {
            out *= base;
        }
        base *= base;
        n >>= 1;
    }
    out
}

impl<T: Real> Tait<T> {
    /// The equation of state for rest density `rho0`, sound speed `c0` and exponent `gamma`.
    pub fn new(rho0: f64, c0: f64, gamma: f64, clamp: bool) -> Self {
        Self::with_background(rho0, c0, gamma, clamp, 0.0)
    }

    /// The same with a background pressure `background` added to the (clamped) Tait pressure.
    pub fn with_background(rho0: f64, c0: f64, gamma: f64, clamp: bool, background: f64) -> Self {
        let gamma_int =
            (gamma.fract() == 0.0 && (1.0..=16.0).contains(&gamma)).then_some(gamma as u32);
        Self {
            stiffness: T::from_f64(rho0 * c0 * c0 / gamma),
            inv_rest_density: T::from_f64(1.0 / rho0),
            gamma_int,
            gamma: T::from_f64(gamma),
            inv_gamma: T::from_f64(1.0 / gamma),
            background: T::from_f64(background),
            rest_density: T::from_f64(rho0),
            clamp,
        }
    }

    /// `p`, clamped at 0 when the equation of state clamps.
    #[inline(always)]
    pub fn clamped(&self, p: T) -> T {
        if self.clamp {
            p.max(T::ZERO)
        } else {
            p
        }
    }

    /// The density of pressure `p`, the inverse of [`Tait::pressure`]:
    /// rho0 ((p - p_b) / k + 1)^(1 / gamma), the base kept positive under strong tension.
    #[inline(always)]
    pub fn density(&self, p: T) -> T {
        let base = ((p - self.background) / self.stiffness + T::ONE).max(T::from_f64(1e-12));
        self.rest_density * base.powf(self.inv_gamma)
    }

    /// Pressure at density `rho`.
    #[inline(always)]
    pub fn pressure(&self, rho: T) -> T {
        let ratio = rho * self.inv_rest_density;
        let pow = match self.gamma_int {
            Some(7) => {
                let r2 = ratio * ratio;
                r2 * r2 * r2 * ratio
            }
            Some(n) => powu(ratio, n),
            None => ratio.powf(self.gamma),
        };
        self.clamped(self.stiffness * (pow - T::ONE)) + self.background
    }
}

/// Density by summation: rho_i = m0 sum_j W_ij over fluid and boundary neighbours, j = i
/// included. With `lists`, also records each particle's fluid neighbours (see
/// [`NeighborLists`]).
pub fn density<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<BoundaryView<'_, T>>,
    rho: &mut [T],
    lists: Option<&mut NeighborLists>,
) {
    if grid.is_periodic() {
        density_impl::<T, K, true>(kernel, mass, x, grid, boundary, rho, lists)
    } else {
        density_impl::<T, K, false>(kernel, mass, x, grid, boundary, rho, lists)
    }
}

fn density_impl<T: Real, K: Kernel, const P: bool>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    grid: &CellGrid<T>,
    boundary: Option<BoundaryView<'_, T>>,
    rho: &mut [T],
    lists: Option<&mut NeighborLists>,
) {
    let r2max = kernel.support_sq();
    let gather = |xi: T::V, mut record: Option<(&mut [u32], &mut u16)>| {
        let mut sum = T::ZERO;
        let mut k = 0usize;
        for_each_neighbor::<T, P>(grid, x, xi, r2max, |j, _, r2| {
            sum += kernel.w(r2.sqrt());
            if let Some((list, _)) = record.as_mut() {
                if r2 > T::ZERO {
                    if k < list.len() {
                        list[k] = j as u32;
                    }
                    k += 1;
                }
            }
        });
        if let Some((list, count)) = record {
            *count = if k <= list.len() { k as u16 } else { OVERFLOW };
        }
        if let Some(b) = boundary.filter(|b| b.near(xi)) {
            for_each_neighbor::<T, P>(b.grid, b.x, xi, r2max, |_, _, r2| {
                sum += kernel.w(r2.sqrt())
            });
        }
        mass * sum
    };
    match lists {
        None => rho
            .par_iter_mut()
            .zip(x.par_iter())
            .with_min_len(MIN_LEN)
            .for_each(|(rho_i, &xi)| *rho_i = gather(xi, None)),
        Some(l) => {
            let stride = l.stride;
            rho.par_iter_mut()
                .zip(x.par_iter())
                .zip(l.slots.par_chunks_mut(stride).zip(l.counts.par_iter_mut()))
                .with_min_len(MIN_LEN)
                .for_each(|((rho_i, &xi), (list, count))| *rho_i = gather(xi, Some((list, count))))
        }
    }
}

/// Density of boundary particles: rho_b = rho_static_b + m0 sum_i W_bi over fluid neighbours
/// i for those inside `reach` (the fluid's bounding box grown by the support radius), and the
/// constant boundary-boundary sum rho_static_b for the others, which no fluid particle sees.
#[allow(clippy::too_many_arguments)]
pub fn boundary_density<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    bx: &[T::V],
    rho_static: &[T],
    fluid_x: &[T::V],
    fluid_grid: &CellGrid<T>,
    reach: Option<Aabb<T>>,
    rho: &mut [T],
) {
    let args = (bx, rho_static, fluid_x, fluid_grid, reach);
    if fluid_grid.is_periodic() {
        boundary_density_impl::<T, K, true>(kernel, mass, args, rho)
    } else {
        boundary_density_impl::<T, K, false>(kernel, mass, args, rho)
    }
}

type BoundaryDensityArgs<'a, T> = (
    &'a [<T as Real>::V],
    &'a [T],
    &'a [<T as Real>::V],
    &'a CellGrid<T>,
    Option<Aabb<T>>,
);

fn boundary_density_impl<T: Real, K: Kernel, const P: bool>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    (bx, rho_static, fluid_x, fluid_grid, reach): BoundaryDensityArgs<'_, T>,
    rho: &mut [T],
) {
    let r2max = kernel.support_sq();
    rho.par_iter_mut()
        .zip(bx.par_iter().zip(rho_static.par_iter()))
        .with_min_len(MIN_LEN)
        .for_each(|(rho_b, (&xb, &rs))| {
            let mut sum = T::ZERO;
            if reach.is_some_and(|r| r.contains(xb)) {
                for_each_neighbor::<T, P>(fluid_grid, fluid_x, xb, r2max, |_, _, r2| {
                    sum += kernel.w(r2.sqrt())
                });
            }
            *rho_b = rs + mass * sum;
        });
}

/// Equation of state: pr_i = p(rho_i) / rho_i^2, the pressure term of the momentum equation.
pub fn equation_of_state<T: Real>(eos: &Tait<T>, rho: &[T], pr: &mut [T]) {
    pr.par_iter_mut()
        .zip(rho.par_iter())
        .with_min_len(4 * MIN_LEN)
        .for_each(|(pr, &r)| *pr = eos.pressure(r) / (r * r));
}

/// What the force pass computes besides the body force and viscosity.
#[derive(Clone, Copy, Debug)]
pub enum ForceMode<T: Real> {
    /// The pressure force (WCSPH with summation density).
    Pressure,
    /// The pressure force, and the density rate of the continuity equation with density
    /// diffusion (delta-SPH).
    Continuity(Diffusion<T>),
    /// No pressure force: an incompressible solver adds it afterwards (DFSPH).
    NoPressure,
}

/// The density-diffusion term of delta-SPH (Molteni & Colagrossi 2009, "A simple procedure
/// to improve the pressure evaluation in hydrodynamic context using the SPH", Comput. Phys.
/// Commun. 180; Antuono, Colagrossi, Marrone & Molteni 2010, Comput. Phys. Commun. 181),
///
///   D_i = delta h c0 sum_j 2 psi_ij (x_ij . grad W_ij) / (r_ij^2 + 0.01 h^2) m0 / rho_j,
///   psi_ij = (rho_i - rho_j) - rho0 g . x_ij / c0^2,
///
/// over fluid neighbours. The second part of psi removes the hydrostatic density difference,
/// which the plain Molteni-Colagrossi term would diffuse (Fourtakas, Dominguez, Vacondio &
/// Rogers 2019, "Local uniform stencil (LUST) boundary condition for arbitrary 3-D boundaries
/// in parallel smoothed particle hydrodynamics (SPH) models", Comput. Fluids 190, eq. 12).
#[derive(Clone, Copy, Debug)]
pub struct Diffusion<T: Real> {
    /// 2 delta h c0 m0.
    pub scale: T,
    /// rho0 g / c0^2 (density per length).
    pub hydrostatic: T::V,
}

/// Body force, pressure force and viscosity, in one neighbour pass:
///
///   a_i = g - m0 sum_j (p_i / rho_i^2 + p_j / rho_j^2) grad W_ij
///           + 2 nu m0 sum_j (v_ij / rho_ij) (x_ij . grad W_ij) / (r_ij^2 + 0.01 h^2),
///
/// the sums over fluid and boundary neighbours j != i. The pressure term is pairwise
/// antisymmetric (Monaghan 1992), and so is the viscous term with rho_ij = (rho_i + rho_j) / 2,
/// so momentum is conserved. With [`ForceMode::Continuity`] the same pass also writes the
/// density rate to `drho`,
///
///   drho_i/dt = m0 sum_j v_ij . grad W_ij + D_i
///
/// (walls with their prescribed velocity; D_i from [`Diffusion`]); `drho` is not touched
/// otherwise. The viscous sum is compiled out when nu = 0, and the viscosity form and the mode
/// are chosen here, once, not per pair.
#[allow(clippy::too_many_arguments)]
pub fn forces<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    gravity: T::V,
    nu: T,
    form: ViscosityForm,
    mode: ForceMode<T>,
    fluid: FluidView<'_, T>,
    boundary: Option<BoundaryView<'_, T>>,
    lists: Option<&NeighborLists>,
    acc: &mut [T::V],
    drho: &mut [T],
) {
    let diffusion = match mode {
        ForceMode::Continuity(d) => d,
        _ => Diffusion {
            scale: T::ZERO,
            hydrostatic: T::V::ZERO,
        },
    };
    let c = Constants {
        r2max: kernel.support_sq(),
        eps: T::from_f64(0.01) * kernel.h() * kernel.h(),
        mass,
        gravity,
        visc_scale: T::from_f64(2.0) * nu * mass,
        diffusion,
    };
    // every choice made here, once, and compiled: no per-pair branches on it
    let args = (fluid, boundary, lists);
    macro_rules! go {
        ($v:literal, $s:literal, $p:literal, $pr:literal, $ct:literal) => {
            forces_impl::<T, K, $v, $s, $p, $pr, $ct>(kernel, c, args, acc, drho)
        };
    }
    macro_rules! by_mode {
        ($v:literal, $s:literal, $p:literal) => {
            match mode {
                ForceMode::Pressure => go!($v, $s, $p, true, false),
                ForceMode::Continuity(_) => go!($v, $s, $p, true, true),
                ForceMode::NoPressure => go!($v, $s, $p, false, false),
            }
        };
    }
    macro_rules! by_periodic {
        ($v:literal, $s:literal) => {
            if fluid.grid.is_periodic() {
                by_mode!($v, $s, true)
            } else {
                by_mode!($v, $s, false)
            }
        };
    }
    match (nu == T::ZERO, form) {
        (true, _) => by_periodic!(false, true),
        (false, ViscosityForm::Symmetric) => by_periodic!(true, true),
        (false, ViscosityForm::Seed) => by_periodic!(true, false),
    }
}

/// Per-step constants of [`forces`].
#[derive(Clone, Copy)]
struct Constants<T: Real> {
    r2max: T,
    eps: T,
    mass: T,
    gravity: T::V,
    visc_scale: T,
    diffusion: Diffusion<T>,
}

/// A neighbour as the force pass sees it.
#[derive(Clone, Copy)]
struct Neighbor<T: Real> {
    pr: T,
    rho: T,
    /// The velocity the viscous term sees.
    v: T::V,
    /// The velocity the continuity equation sees (a wall's prescribed velocity).
    v_real: T::V,
}

/// Sums of the force pass for one particle.
#[derive(Clone, Copy)]
struct Sums<T: Real> {
    /// sum (pr_i + pr_j) dW/dr x_ij / r.
    fp: T::V,
    /// sum v_ij r dW/dr / (rho_ij (r^2 + eps)).
    fv: T::V,
    /// sum dW/dr v_ij . x_ij / r (continuity, times m0 later).
    div: T,
    /// sum psi_ij r dW/dr / (rho_j (r^2 + eps)) (diffusion, times 2 delta h c0 m0 later).
    diff: T,
}

type ForceViews<'a, T> = (
    FluidView<'a, T>,
    Option<BoundaryView<'a, T>>,
    Option<&'a NeighborLists>,
);

#[allow(clippy::too_many_arguments)]
fn forces_impl<
    T: Real,
    K: Kernel,
    const VISCOUS: bool,
    const SYMMETRIC: bool,
    const P: bool,
    const PRESSURE: bool,
    const CONT: bool,
>(
    kernel: &SmoothingKernel<T, K>,
    c: Constants<T>,
    (fluid, boundary, lists): ForceViews<'_, T>,
    acc: &mut [T::V],
    drho: &mut [T],
) {
    // pair (i, j): one square root, one kernel derivative, one division per term kind.
    // Coincident particles (r = 0) exert no force on each other.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn pair<
        T: Real,
        K: Kernel,
        const VISCOUS: bool,
        const SYMMETRIC: bool,
        const PRESSURE: bool,
        const CONT: bool,
        const DIFFUSE: bool,
    >(
        kernel: &SmoothingKernel<T, K>,
        c: &Constants<T>,
        xij: T::V,
        r2: T,
        pr_i: T,
        rho_i: T,
        vi: T::V,
        j: Neighbor<T>,
        s: &mut Sums<T>,
    ) {
        if r2 <= T::ZERO {
            return;
        }
        let r = r2.sqrt();
        let dw = kernel.dw_dr(r);
        let dw_r = if VISCOUS {
            let rho_ij = if SYMMETRIC {
                T::from_f64(0.5) * (rho_i + j.rho)
            } else {
                j.rho
            };
            let d = rho_ij * (r2 + c.eps);
            let inv = T::ONE / (r * d); // one division for both terms
            s.fv += (vi - j.v) * (r2 * dw * inv);
            dw * d * inv
        } else {
            dw / r
        };
        if PRESSURE {
            s.fp += xij * ((pr_i + j.pr) * dw_r);
        }
        if CONT {
            s.div += dw_r * (vi - j.v_real).dot(xij);
            if DIFFUSE {
                let psi = rho_i - j.rho - c.diffusion.hydrostatic.dot(xij);
                s.diff += psi * r2 * dw_r / (j.rho * (r2 + c.eps));
            }
        }
    }
    let body = |i: usize| -> (T::V, T) {
        let (xi, vi, rho_i, pr_i) = (fluid.x[i], fluid.v[i], fluid.rho[i], fluid.pr[i]);
        let mut s = Sums {
            fp: T::V::ZERO,
            fv: T::V::ZERO,
            div: T::ZERO,
            diff: T::ZERO,
        };
        let fluid_pair = |xij: T::V, r2: T, j: usize, s: &mut Sums<T>| {
            let n = Neighbor {
                pr: fluid.pr[j],
                rho: fluid.rho[j],
                v: fluid.v[j],
                v_real: fluid.v[j],
            };
            pair::<T, K, VISCOUS, SYMMETRIC, PRESSURE, CONT, CONT>(
                kernel, &c, xij, r2, pr_i, rho_i, vi, n, s,
            );
        };
        match lists.and_then(|l| l.of(i)) {
            // the recorded neighbours, in the order cell iteration would visit them
            Some(list) => {
                for &j in list {
                    let j = j as usize;
                    let xij = fluid.grid.min_image(xi - fluid.x[j]);
                    fluid_pair(xij, xij.length_squared(), j, &mut s);
                }
            }
            // a row of candidates as zipped slices: one bounds check per row, none per pair
            None => fluid.grid.for_each_block_range::<P>(xi, |st, e, image| {
                let row = fluid.x[st..e]
                    .iter()
                    .zip(&fluid.pr[st..e])
                    .zip(&fluid.rho[st..e])
                    .zip(&fluid.v[st..e]);
                for (((&xj, &pr), &rho), &v) in row {
                    let xij = image - xj;
                    let r2 = xij.length_squared();
                    if r2 < c.r2max {
                        let n = Neighbor {
                            pr,
                            rho,
                            v,
                            v_real: v,
                        };
                        pair::<T, K, VISCOUS, SYMMETRIC, PRESSURE, CONT, CONT>(
                            kernel, &c, xij, r2, pr_i, rho_i, vi, n, &mut s,
                        );
                    }
                }
            }),
        }
        if let Some(b) = boundary.filter(|b| b.near(xi)) {
            let fv_fluid = s.fv;
            s.fv = T::V::ZERO;
            b.grid.for_each_block_range::<P>(xi, |st, e, image| {
                for (j, &xj) in b.x[st..e].iter().enumerate() {
                    let xij = image - xj;
                    let r2 = xij.length_squared();
                    if r2 < c.r2max {
                        let k = st + j;
                        let n = Neighbor {
                            pr: b.pr[k],
                            rho: b.rho[k],
                            v: b.v[k],
                            v_real: b.vel[k],
                        };
                        pair::<T, K, VISCOUS, SYMMETRIC, PRESSURE, CONT, false>(
                            kernel, &c, xij, r2, pr_i, rho_i, vi, n, &mut s,
                        );
                    }
                }
            });
            s.fv = if b.viscous { fv_fluid + s.fv } else { fv_fluid };
        }
        let mut a = c.gravity;
        if PRESSURE {
            a += s.fp * (-c.mass);
        }
        if VISCOUS {
            a += s.fv * c.visc_scale;
        }
        let d = if CONT {
            c.mass * s.div + c.diffusion.scale * s.diff
        } else {
            T::ZERO
        };
        (a, d)
    };
    if CONT {
        acc.par_iter_mut()
            .zip(drho.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(i, (a, d))| (*a, *d) = body(i));
    } else {
        acc.par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(i, a)| *a = body(i).0);
    }
}

/// Particle-concentration gradient, grad C_i = sum_j (m0 / rho_j) grad W_ij over fluid and
/// wall neighbours: the direction particle shifting moves particles against (Lind, Xu, Stansby
/// & Rogers 2012, "Incompressible smoothed particle hydrodynamics for free-surface flows",
/// J. Comput. Phys. 231, eq. 7).
pub fn concentration_gradient<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    rho: &[T],
    grid: &CellGrid<T>,
    boundary: Option<BoundaryView<'_, T>>,
    out: &mut [T::V],
) {
    let r2max = kernel.support_sq();
    out.par_iter_mut()
        .zip(x.par_iter())
        .with_min_len(MIN_LEN)
        .for_each(|(g, &xi)| {
            let mut sum = T::V::ZERO;
            for_each_neighbor_any(grid, x, xi, r2max, |j, xij, r2| {
                sum += kernel.grad(xij, r2.sqrt()) * (mass / rho[j]);
            });
            if let Some(b) = boundary.filter(|b| b.near(xi)) {
                for_each_neighbor_any(b.grid, b.x, xi, r2max, |j, xij, r2| {
                    sum += kernel.grad(xij, r2.sqrt()) * (mass / b.rho[j]);
                });
            }
            *g = sum;
        });
}

/// Density gradient, grad rho_i = sum_j (rho_j - rho_i) (m0 / rho_j) grad W_ij over fluid
/// neighbours: what a shifted particle's evolved density is corrected by, rho += grad rho . dr
/// (a first-order Taylor step to its new place; Sun, Colagrossi, Marrone & Zhang 2017, "The
/// delta-plus-SPH model", Comput. Methods Appl. Mech. Engrg. 315, eq. 12), so that shifting
/// moves particles through the density field instead of carrying density with them.
pub fn density_gradient<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    x: &[T::V],
    rho: &[T],
    grid: &CellGrid<T>,
    out: &mut [T::V],
) {
    let r2max = kernel.support_sq();
    out.par_iter_mut()
        .enumerate()
        .with_min_len(MIN_LEN)
        .for_each(|(i, g)| {
            let (xi, rho_i) = (x[i], rho[i]);
            let mut sum = T::V::ZERO;
            for_each_neighbor_any(grid, x, xi, r2max, |j, xij, r2| {
                if r2 > T::ZERO {
                    sum += kernel.grad(xij, r2.sqrt()) * ((rho[j] - rho_i) * mass / rho[j]);
                }
            });
            *g = sum;
        });
}

/// Why a particle failed the step's check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// Its new velocity is not finite.
    Velocity,
    /// Its new position is not finite.
    Position,
    /// Its new position is outside the domain.
    OutsideDomain,
}

/// Particle shifting for [`integrate`]: each particle moves by dr = -A h |v| dt grad C
/// (Lind et al. 2012, eq. 10, with D = A h |v| dt), at most 0.1 h per step, which evens out the
/// particle distribution where the flow stretches it (stagnation points) without transporting
/// mass. Only for flows without a free surface, where grad C is not zero by construction.
#[derive(Clone, Copy)]
pub struct Shifting<'a, T: Real> {
    /// grad C per particle (from [`concentration_gradient`]).
    pub gradient: &'a [T::V],
    /// A h.
    pub scale: T,
    /// 0.1 h.
    pub max_step: T,
}

impl<T: Real> Shifting<'_, T> {
    /// The shift of a particle with concentration gradient `grad` and new velocity `v`.
    #[inline(always)]
    pub fn displacement(&self, grad: T::V, v: T::V, dt: T) -> T::V {
        let d = grad * (-(self.scale * v.length_squared().sqrt() * dt));
        let len2 = d.length_squared();
        if len2 > self.max_step * self.max_step {
            d * (self.max_step / len2.sqrt())
        } else {
            d
        }
    }
}

/// Symplectic Euler, v' = v + dt a, x' = x + dt v' (wrapped along the periodic axes): `acc`
/// holds a on entry and v' on return, `x_out` receives x'. Returns the smallest `id` among particles whose new state is not finite
/// or (with `domain`) outside the domain box, with the reason; `x` and `v` are never written, so
/// the caller keeps the old state by not committing.
#[allow(clippy::too_many_arguments)]
pub fn integrate<T: Real>(
    dt: T,
    x: &[T::V],
    v: &[T::V],
    id: &[u32],
    domain: Option<Aabb<T>>,
    periods: &[Option<(f64, f64)>; 2],
    shifting: Option<Shifting<'_, T>>,
    acc: &mut [T::V],
    x_out: &mut [T::V],
) -> Option<(u32, Fault)> {
    let periodic = periods[0].is_some() || periods[1].is_some();
    acc.par_iter_mut()
        .zip(x_out.par_iter_mut())
        .enumerate()
        .with_min_len(4 * MIN_LEN)
        .filter_map(|(i, (a, xo))| {
            let vn = v[i] + *a * dt;
            let mut xn = x[i] + vn * dt;
            if let Some(sh) = shifting {
                xn += sh.displacement(sh.gradient[i], vn, dt);
            }
            if periodic && xn.is_finite() {
                xn = crate::boundary::wrap::<T>(xn, periods);
            }
            *a = vn;
            *xo = xn;
            let fault = if !vn.is_finite() {
                Some(Fault::Velocity)
            } else if !xn.is_finite() {
                Some(Fault::Position)
            } else if domain.is_some_and(|d| !d.contains(xn)) {
                Some(Fault::OutsideDomain)
            } else {
                None
            };
            fault.map(|f| (id[i], f))
        })
        .min_by_key(|&(pid, _)| pid)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tait_pressure_by_multiplication_matches_powf() {
        for gamma in [1.0, 2.0, 3.0, 7.0, 11.0] {
            let eos = Tait::<f64>::new(1000.0, 20.0, gamma, false);
            for rho in [500.0, 999.0, 1000.0, 1003.7, 1500.0] {
                let want = 1000.0 * 400.0 / gamma * ((rho / 1000.0f64).powf(gamma) - 1.0);
                let got = eos.pressure(rho);
                assert!(
                    (got - want).abs() <= 1e-9 * want.abs().max(1.0),
                    "{gamma} {rho}"
                );
            }
        }
        let clamped = Tait::<f64>::new(1000.0, 20.0, 7.0, true);
        assert_eq!(clamped.pressure(900.0), 0.0);
        let real = Tait::<f64>::new(1000.0, 20.0, 1.5, false);
        assert!(
            (real.pressure(1100.0) - 1000.0 * 400.0 / 1.5 * (1.1f64.powf(1.5) - 1.0)).abs() < 1e-6
        );
    }
}
