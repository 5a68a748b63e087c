//! The force pass: body force, pressure force (Monaghan 1992, "Smoothed particle
//! hydrodynamics", Annu. Rev. Astron. Astrophys. 30) and laminar viscosity (Morris, Fox & Zhu
//! 1997, "Modeling low Reynolds number incompressible flows using SPH", J. Comput. Phys. 136)
//! or Monaghan's (1992) artificial viscosity in one neighbour pass, which with delta-SPH also sums the continuity equation's density rate.
//!
//! Measured (docs/performance.md): one fused pass loads a pair's distance, kernel derivative
//! and densities once, not three times; and the pressure term reads p / rho^2, stored by the
//! equation of state, so a pair costs one division instead of three. The viscous and
//! diffusion terms divide by densities inside that one division too (see `pair_terms`): no
//! fluid pair divides by a density on its own.

use super::continuity::Diffusion;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_strip, Colour, NeighborLists, Sum, Window};
use crate::params::ViscosityForm;
use crate::particles::{FluidView, WallImpedance, WallView};
use crate::real::{Real, Vector};
use std::sync::atomic::{AtomicU64, Ordering};

/// The viscous term of a force pass.
#[derive(Clone, Copy, Debug)]
pub enum Viscosity<T: Real> {
    /// Laminar viscosity of kinematic viscosity `nu` (0: none) in `form`.
    Laminar {
        /// Kinematic viscosity.
        nu: T,
        /// The pair density of the term.
        form: ViscosityForm,
    },
    /// Monaghan's artificial viscosity, alpha c0 h given (see
    /// [`crate::params::ViscosityModel::Artificial`]); applied with the pressure force only.
    Artificial {
        /// alpha c0 h.
        alpha_c_h: T,
    },
}

/// The viscous terms a pass is compiled for (`VISC`): none, laminar in the symmetric or the
/// seed's form, artificial.
const NONE: u8 = 0;
const SYMMETRIC: u8 = 1;
const SEED: u8 = 2;
const ARTIFICIAL: u8 = 3;

/// What the force pass computes besides the body force and viscosity.
#[derive(Clone, Copy, Debug)]
pub enum ForceMode<T: Real> {
    /// The pressure force; with `wall_impedance`, the walls' pairs carry the acoustic contact
    /// pressure of the walls' view's [`crate::particles::WallImpedance`], if it holds one
    /// ([`crate::solver::Phase::force_pass`] puts it there for Adami walls); without, the
    /// view's impedance is ignored.
    Pressure {
        /// Whether the walls' view's impedance is applied.
        wall_impedance: bool,
    },
    /// No pressure force: only the density rate of the continuity equation with density
    /// diffusion (delta-SPH's pass after the velocity update; pass nu = 0 and g = 0 for it
    /// to compute nothing else).
    Continuity(Diffusion<T>),
    /// No pressure force: an incompressible solver adds it afterwards (DFSPH).
    NoPressure,
}

/// Body force, pressure force and viscosity, in one neighbour pass:
///
///   a_i = g - m0 sum_j (p_i / rho_i^2 + p_j / rho_j^2) grad W_ij
///           + 2 nu m0 sum_j (v_ij / rho_ij) (x_ij . grad W_ij) / (r_ij^2 + 0.01 h^2),
///
/// the sums over fluid and boundary neighbours j != i. The pressure term is pairwise
/// antisymmetric (Monaghan 1992), and so is the viscous term with rho_ij = (rho_i + rho_j) / 2,
/// so momentum is conserved. With [`ForceMode::Continuity`] the pass writes the density rate to
/// `drho` instead of the pressure force,
///
///   drho_i/dt = m0 sum_j v_ij . grad W_ij + D_i
///
/// (walls with their prescribed velocity; D_i from [`Diffusion`]); `drho` is not touched
/// otherwise. The viscous sum is compiled out when nu = 0, and the viscosity form and the mode
/// are chosen here, once, not per pair. With `threads`, the pass sets bit t of it for every
/// rayon worker t that computed part of it.
#[allow(clippy::too_many_arguments)]
pub fn forces<T: Real, K: Kernel>(
    kernel: &SmoothingKernel<T, K>,
    mass: T,
    gravity: T::V,
    viscosity: Viscosity<T>,
    mode: ForceMode<T>,
    fluid: FluidView<'_, T>,
    boundary: Option<WallView<'_, T>>,
    lists: Option<&NeighborLists>,
    acc: &mut [T::V],
    drho: &mut [T],
    threads: Option<&AtomicU64>,
) {
    // the walls' impedance only where the mode asks for it
    let wants = matches!(
        mode,
        ForceMode::Pressure {
            wall_impedance: true
        }
    );
    let boundary = boundary.map(|b| WallView {
        impedance: b.impedance.filter(|_| wants),
        ..b
    });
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
        visc_scale: match viscosity {
            Viscosity::Laminar { nu, .. } => T::from_f64(2.0) * nu * mass,
            Viscosity::Artificial { .. } => T::ZERO,
        },
        alpha_c_h: match viscosity {
            Viscosity::Artificial { alpha_c_h } => alpha_c_h,
            Viscosity::Laminar { .. } => T::ZERO,
        },
        diffusion,
    };
    // every choice made here, once, and compiled: no per-pair branches on it
    let args = (fluid, boundary, lists);
    macro_rules! go {
        ($v:expr, $p:literal, $pr:literal, $ct:literal) => {
            forces_impl::<T, K, { $v }, $p, $pr, $ct>(kernel, c, args, acc, drho, threads)
        };
    }
    macro_rules! by_mode {
        ($v:expr, $p:literal) => {
            match mode {
                ForceMode::Pressure { .. } => go!($v, $p, true, false),
                ForceMode::Continuity(_) => go!($v, $p, false, true),
                ForceMode::NoPressure => go!($v, $p, false, false),
            }
        };
    }
    macro_rules! by_periodic {
        ($v:expr) => {
            if fluid.grid.is_periodic() {
                by_mode!($v, true)
            } else {
                by_mode!($v, false)
            }
        };
    }
    // artificial viscosity rides on the pressure term: only the pressure mode has it
    let pressure = matches!(mode, ForceMode::Pressure { .. });
    match viscosity {
        Viscosity::Laminar { nu, .. } if nu == T::ZERO => by_periodic!(NONE),
        Viscosity::Laminar {
            form: ViscosityForm::Symmetric,
            ..
        } => by_periodic!(SYMMETRIC),
        Viscosity::Laminar {
            form: ViscosityForm::Seed,
            ..
        } => by_periodic!(SEED),
        Viscosity::Artificial { alpha_c_h } if alpha_c_h > T::ZERO && pressure => {
            if fluid.grid.is_periodic() {
                go!(ARTIFICIAL, true, true, false)
            } else {
                go!(ARTIFICIAL, false, true, false)
            }
        }
        Viscosity::Artificial { .. } => by_periodic!(NONE),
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
    /// alpha c0 h of the artificial viscosity.
    alpha_c_h: T,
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

/// What [`forces`]' wall sum of one fluid particle reads: kernel, constants, walls, i (its
/// slot), x_i and i's (p / rho^2, rho, v).
type WallArgs<'a, T, K> = (
    &'a SmoothingKernel<T, K>,
    &'a Constants<T>,
    &'a WallView<'a, T>,
    usize,
    <T as Real>::V,
    (T, T, <T as Real>::V),
);

type ForceViews<'a, T> = (
    FluidView<'a, T>,
    Option<WallView<'a, T>>,
    Option<&'a NeighborLists>,
);

/// What the force pass writes: accelerations, and density rates with the continuity equation.
type Out<'a, T> = Window<(Sum<'a, <T as Real>::V>, Option<Sum<'a, T>>)>;

/// The terms a fluid pair (i, j) adds: acceleration and density rate, to i and to j.
#[derive(Clone, Copy)]
struct PairTerms<T: Real> {
    acc_i: T::V,
    acc_j: T::V,
    drho_i: T,
    drho_j: T,
}

#[allow(clippy::too_many_arguments)]
fn forces_impl<
    T: Real,
    K: Kernel,
    const VISC: u8,
    const P: bool,
    const PRESSURE: bool,
    const CONT: bool,
>(
    kernel: &SmoothingKernel<T, K>,
    c: Constants<T>,
    (fluid, boundary, lists): ForceViews<'_, T>,
    acc: &mut [T::V],
    drho: &mut [T],
    threads: Option<&AtomicU64>,
) {
    // a pair (i, j), evaluated once for both sides: the pressure and the symmetric viscous
    // terms are antisymmetric (j gets minus i's), the continuity term symmetric; the seed's
    // viscous form and the diffusion weigh each side by the other particle's density.
    // For a wall neighbour only i's side is used (and compiled): its viscous term sees the
    // wall's no-slip velocity `v`, its continuity term the velocity it moves with, `v_real`.
    // One square root, one kernel derivative and one division: the terms that divide by
    // r^2 + 0.01 h^2 and by densities share the division by r (grad W = x_ij dW/dr / r) as
    // one reciprocal, 1 / (r (r^2 + 0.01 h^2) D), D the densities they divide by (the pair's
    // mean, their sum or their product), multiplied back where a term does not divide by
    // all of it. Coincident particles (r = 0) exert no force on each other.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn pair_terms<
        T: Real,
        K: Kernel,
        const VISC: u8,
        const PRESSURE: bool,
        const CONT: bool,
        const DIFFUSE: bool,
        const IMPEDANCE: bool,
    >(
        kernel: &SmoothingKernel<T, K>,
        c: &Constants<T>,
        xij: T::V,
        r2: T,
        (pr_i, rho_i, vi): (T, T, T::V),
        j: Neighbor<T>,
        wall: Option<(WallImpedance<T>, T::V)>,
    ) -> PairTerms<T> {
        let mut t = PairTerms {
            acc_i: T::V::ZERO,
            acc_j: T::V::ZERO,
            drho_i: T::ZERO,
            drho_j: T::ZERO,
        };
        if r2 <= T::ZERO {
            return t;
        }
        let r = r2.sqrt();
        let dw = kernel.dw_dr(r);
        let (rho_j, vij) = (j.rho, vi - j.v);
        let g = r2 + c.eps;
        // 1 / (r g rho_i rho_j) where no viscous term took the division (compile-time)
        let diffusion_shares =
            !(VISC == SYMMETRIC || VISC == SEED || VISC == ARTIFICIAL && PRESSURE);
        let mut diffusion_inv = T::ZERO;
        // 1 / (r g (rho_i + rho_j)) with the artificial viscosity
        let mut artificial_inv = T::ZERO;
        let dw_r = if VISC == SYMMETRIC {
            let d = T::from_f64(0.5) * (rho_i + rho_j) * g;
            let inv = T::ONE / (r * d);
            let fv = vij * (c.visc_scale * r2 * dw * inv);
            t.acc_i += fv;
            t.acc_j -= fv;
            dw * d * inv
        } else if VISC == SEED {
            // i's term divides by rho_j, j's by rho_i
            let d = g * (rho_i * rho_j);
            let inv = T::ONE / (r * d);
            let q = c.visc_scale * r2 * dw * inv;
            t.acc_i += vij * (q * rho_i);
            t.acc_j -= vij * (q * rho_j);
            dw * d * inv
        } else if VISC == ARTIFICIAL && PRESSURE {
            let d = g * (rho_i + rho_j);
            artificial_inv = T::ONE / (r * d);
            dw * d * artificial_inv
        } else if DIFFUSE && CONT && diffusion_shares {
            let d = g * (rho_i * rho_j);
            diffusion_inv = T::ONE / (r * d);
            dw * d * diffusion_inv
        } else {
            dw / r
        };
        if PRESSURE {
            let mut ps = pr_i + j.pr;
            if VISC == ARTIFICIAL {
                // Monaghan (1992): Pi_ij = -alpha c0 h (v_ij . x_ij) / ((r^2 + 0.01 h^2)
                // rho_ij) for approaching pairs, part of the pair's pressure term
                let vx = vij.dot(xij);
                if vx < T::ZERO {
                    ps -= T::from_f64(2.0) * c.alpha_c_h * vx * r * artificial_inv;
                }
            }
            if let Some((z, n)) = wall.filter(|_| IMPEDANCE) {
                // 2 (p* - (p_i + p_b) / 2) / (rho_i rho_b), u the speed into the wall
                let u = (vi - j.v_real).dot(n);
                ps += T::from_f64(4.0) * z.sound_speed * u / (rho_i + rho_j);
                if z.clamp {
                    ps = ps.max(T::ZERO);
                }
            }
            let fp = xij * (-c.mass * ps * dw_r);
            t.acc_i += fp;
            t.acc_j -= fp;
        }
        if CONT {
            let div = c.mass * dw_r * (vi - j.v_real).dot(xij);
            t.drho_i = div;
            t.drho_j = div;
            if DIFFUSE {
                // i's term divides by rho_j, j's by rho_i; a division of its own only beside
                // a viscous term (no solver's pass has both)
                if !diffusion_shares {
                    diffusion_inv = T::ONE / (r * g * (rho_i * rho_j));
                }
                let psi = rho_i - rho_j - c.diffusion.hydrostatic.dot(xij);
                let q = c.diffusion.scale * psi * r2 * dw * diffusion_inv;
                t.drho_i += q * rho_i;
                t.drho_j -= q * rho_j;
            }
        }
        t
    }
    // the terms of fluid particle i's wall neighbours (i's side of each pair)
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn walls<
        T: Real,
        K: Kernel,
        const VISC: u8,
        const P: bool,
        const PRESSURE: bool,
        const CONT: bool,
        const DIFFUSE: bool,
    >(
        (kernel, c, b, i, xi, own): WallArgs<'_, T, K>,
    ) -> (T::V, T) {
        let (mut a, mut d) = (T::V::ZERO, T::ZERO);
        // the wall's normal at i, into the wall: the direction of sum_b grad_i W_ib; none
        // where that sum cancels to round-off against sum_b |grad_i W_ib| (a particle midway
        // between two walls has no one wall to move into)
        let impedance = b.impedance.filter(|_| PRESSURE).and_then(|z| {
            let (mut g, mut size) = (T::V::ZERO, T::ZERO);
            b.for_each_neighbor_of::<P>(
                i,
                xi,
                c.r2max,
                #[inline(always)]
                |_, xij, r2| {
                    if r2 > T::ZERO {
                        let r = r2.sqrt();
                        let dw = kernel.dw_dr(r);
                        g += xij * (dw / r);
                        size -= dw;
                    }
                },
            );
            let len = g.length_squared().sqrt();
            (len > T::from_f64(1e-6) * size).then(|| (z, g * (T::ONE / len)))
        });
        let nb = |k: usize| Neighbor {
            pr: b.pr[k],
            rho: b.rho[k],
            v: b.v[k],
            v_real: b.vel[k],
        };
        let mut add = |t: PairTerms<T>| {
            a += t.acc_i;
            d += t.drho_i;
        };
        // the impedance chosen once per particle, each loop compiled for its case
        macro_rules! sweep {
            ($imp:literal, $z:expr) => {
                b.for_each_neighbor_of::<P>(
                    i,
                    xi,
                    c.r2max,
                    #[inline(always)]
                    |k, xij, r2| {
                        add(pair_terms::<T, K, VISC, PRESSURE, CONT, DIFFUSE, $imp>(
                            kernel,
                            c,
                            xij,
                            r2,
                            own,
                            nb(k),
                            $z,
                        ))
                    },
                )
            };
        }
        match impedance {
            Some(z) => sweep!(true, Some(z)),
            None => sweep!(false, None),
        }
        (a, d)
    }
    // particle i: gravity, its walls, and its upper half shell, each pair's terms added to i
    // and to j
    let visit = |i: usize, cell: (usize, usize), w: &mut Out<'_, T>| {
        let (xi, vi, rho_i, pr_i) = (fluid.x[i], fluid.v[i], fluid.rho[i], fluid.pr[i]);
        let own = (pr_i, rho_i, vi);
        let mut a = c.gravity;
        let mut d = T::ZERO;
        // a fluid pair's terms, added to i's sums and to j: a function forced inline, since a
        // closure called from the two walks below was called per pair (measured: docs/
        // performance.md)
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn fluid_pair<
            T: Real,
            K: Kernel,
            const VISC: u8,
            const PRESSURE: bool,
            const CONT: bool,
        >(
            kernel: &SmoothingKernel<T, K>,
            c: &Constants<T>,
            fluid: &FluidView<'_, T>,
            own: (T, T, T::V),
            (j, xij, r2): (usize, T::V, T),
            a: &mut T::V,
            d: &mut T,
            w: &mut Out<'_, T>,
        ) {
            let nb = Neighbor {
                pr: fluid.pr[j],
                rho: fluid.rho[j],
                v: fluid.v[j],
                v_real: fluid.v[j],
            };
            let t = pair_terms::<T, K, VISC, PRESSURE, CONT, CONT, false>(
                kernel, c, xij, r2, own, nb, None,
            );
            *a += t.acc_i;
            let (aj, dj) = w.at(j);
            *aj += t.acc_j;
            if let Some(dj) = dj {
                *d += t.drho_i;
                *dj += t.drho_j;
            }
        }
        let add = |j: usize, xij: T::V, r2: T, a: &mut T::V, d: &mut T, w: &mut Out<'_, T>| {
            fluid_pair::<T, K, VISC, PRESSURE, CONT>(kernel, &c, &fluid, own, (j, xij, r2), a, d, w)
        };
        match lists {
            // the listed half shell (within the support and a skin at the build), in the
            // order cell iteration visited it then
            Some(l) => {
                l.for_each_within::<T, P>(i, xi, fluid.x, fluid.grid, c.r2max, |j, xij, r2| {
                    add(j, xij, r2, &mut a, &mut d, w)
                })
            }
            None => fluid
                .grid
                .for_each_upper_range::<P>(xi, cell, i, |st, e, image| {
                    for (k, &xj) in fluid.x[st..e].iter().enumerate() {
                        let xij = image - xj;
                        let r2 = xij.length_squared();
                        if r2 < c.r2max {
                            add(st + k, xij, r2, &mut a, &mut d, w);
                        }
                    }
                }),
        }
        if let Some(b) = boundary.filter(|b| b.near_particle(i, xi)) {
            // the walls' viscous term (no-slip walls only) and density diffusion (walls whose
            // density mirrors the fluid's) are chosen once per particle, not per pair
            let args = (kernel, &c, &b, i, xi, own);
            let (wa, wd) = match (VISC != NONE && b.viscous, CONT && b.mirrored) {
                (true, true) => walls::<T, K, VISC, P, PRESSURE, CONT, true>(args),
                (true, false) => walls::<T, K, VISC, P, PRESSURE, CONT, false>(args),
                (false, true) => walls::<T, K, NONE, P, PRESSURE, CONT, true>(args),
                (false, false) => walls::<T, K, NONE, P, PRESSURE, CONT, false>(args),
            };
            a += wa;
            d += wd;
        }
        let (ai, di) = w.at(i);
        *ai += a;
        if let Some(di) = di {
            *di += d;
        }
    };
    for colour in Colour::BOTH {
        let out = (Sum(&mut *acc), CONT.then_some(Sum(&mut *drho)));
        for_each_strip(fluid.grid, colour, out, &|strip, w| {
            note_thread(threads);
            fluid.grid.for_each_cell(strip.rows, |cx, cy, slots| {
                for i in slots {
                    visit(i, (cx, cy), w);
                }
            })
        });
    }
}

/// Sets bit `t % 64` of `threads` for the rayon worker `t` running this piece of a parallel
/// loop (called once per piece, not per particle): which workers took part in a pass.
fn note_thread(threads: Option<&AtomicU64>) {
    if let Some(t) = threads {
        let bit = rayon::current_thread_index().unwrap_or(0) % 64;
        t.fetch_or(1 << bit, Ordering::Relaxed);
    }
}
