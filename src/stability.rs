//! Time-step limits and pre-flight checks.
//!
//! Explicit SPH is stable only for a small enough time step. Three conditions bound it
//! (Monaghan 1992, Annu. Rev. Astron. Astrophys. 30; Morris, Fox & Zhu 1997, J. Comput.
//! Phys. 136), with h the smoothing length:
//!
//! - acoustic (CFL): dt <= C_cfl h / (c0 + |v|max),
//! - viscous: dt <= C_visc h^2 / nu,
//! - force: dt <= C_force sqrt(h / |a|max).
//!
//! Two sets of coefficients are used. The *recommended* ones are the published, conservative
//! values (0.4, 0.125, 0.25); the adaptive time step takes the smallest recommended limit times
//! a safety factor. The *stability* limits are where a step is expected to fail: a Courant
//! number of 1 (Courant, Friedrichs & Lewy 1928; 1.0 h / (c0 + |v|)), the explicit diffusion
//! bound nu dt / h^2 <= 1/4 of forward Euler in 2D, and a force step that moves a particle at
//! rest by at most h / 2 (a dt^2 / 2 <= h / 2, so dt <= sqrt(h / a)). A fixed dt above a
//! stability limit is reported before the first step. The seed's dam break runs at a Courant
//! number of 0.98 (2.45 times the recommended CFL limit) and was measured stable up to 2.0
//! (tests/test_stability.py sweeps dt across the limit for each solver; see
//! [`stability_coefficients`] for the solvers' measured limits).

use crate::boundary::Boundary;
use crate::grid::CellGrid;
use crate::real::{Real, Vector};
use crate::solver::wcsph::{for_each_neighbor_any, BoundaryView};
use crate::solver::Solver;
use rayon::prelude::*;

/// Recommended coefficients (Monaghan 1992, Morris et al. 1997): acoustic, viscous, force.
pub const RECOMMENDED: [f64; 3] = [0.4, 0.125, 0.25];
/// Stability-limit coefficients: Courant number 1, diffusion number 1/4, force displacement
/// h / 2.
pub const STABILITY: [f64; 3] = [1.0, 0.25, 1.0];

/// The stability-limit coefficients of `solver`: [`STABILITY`], except delta-SPH's acoustic
/// one, 0.6: its density diffusion (an explicit diffusion with coefficient delta h c0) fails
/// first, measured stable at a Courant number of 0.8 (diverging at 0.9) in the seed's dam break
/// and at 0.6 (erratic from 0.7) in a smaller one (WCSPH: stable to 2.0, diverging at 2.4);
/// and DFSPH's, 0.8: with the free-fall speed as its signal speed, the small dam break ran
/// stable at a Courant number of 1.2 and diverged at 1.03 in another start, so 1 is no margin
/// (tests/test_stability.py).
pub fn stability_coefficients(solver: Solver) -> [f64; 3] {
    match solver {
        Solver::DeltaSph => [0.6, STABILITY[1], STABILITY[2]],
        Solver::Dfsph => [0.8, STABILITY[1], STABILITY[2]],
        Solver::Wcsph => STABILITY,
    }
}

/// Which condition a limit comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Condition {
    /// Sound (and flow) speed: dt <= C h / (c0 + |v|max).
    Acoustic,
    /// Viscous diffusion: dt <= C h^2 / nu.
    Viscous,
    /// Acceleration: dt <= C sqrt(h / |a|max).
    Force,
}

impl Condition {
    /// "cfl", "viscous" or "force".
    pub fn name(self) -> &'static str {
        match self {
            Self::Acoustic => "cfl",
            Self::Viscous => "viscous",
            Self::Force => "force",
        }
    }
}

/// The time-step limits of a state: what bounds dt, from the fastest particle, the largest
/// acceleration, the sound speed and the viscosity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepLimits {
    /// Smoothing length h.
    pub h: f64,
    /// Signal speed of the acoustic condition: c0 + |v|max for WCSPH; |v|max for an
    /// incompressible solver (which has no sound waves).
    pub signal_speed: f64,
    /// Kinematic viscosity nu.
    pub viscosity: f64,
    /// Largest fluid speed |v|max.
    pub max_speed: f64,
    /// Largest fluid acceleration |a|max (all forces).
    pub max_acceleration: f64,
}

impl StepLimits {
    /// The limit of `condition` with coefficients `coef` ([`RECOMMENDED`] or [`STABILITY`]);
    /// infinite when the condition does not bind (no viscosity, no acceleration, nothing
    /// moving).
    pub fn limit(&self, condition: Condition, coef: &[f64; 3]) -> f64 {
        let inf = f64::INFINITY;
        match condition {
            Condition::Acoustic if self.signal_speed > 0.0 => coef[0] * self.h / self.signal_speed,
            Condition::Viscous if self.viscosity > 0.0 => {
                coef[1] * self.h * self.h / self.viscosity
            }
            Condition::Force if self.max_acceleration > 0.0 => {
                coef[2] * (self.h / self.max_acceleration).sqrt()
            }
            _ => inf,
        }
    }

    /// The smallest limit with coefficients `coef`, and its condition.
    pub fn binding(&self, coef: &[f64; 3]) -> (f64, Condition) {
        [Condition::Acoustic, Condition::Viscous, Condition::Force]
            .into_iter()
            .map(|c| (self.limit(c, coef), c))
            .fold((f64::INFINITY, Condition::Acoustic), |a, b| {
                if b.0 < a.0 {
                    b
                } else {
                    a
                }
            })
    }
}

/// The largest |x| over `xs`, as f64 (0 for none); order-independent, so deterministic.
pub fn max_norm<T: Real>(xs: &[T::V]) -> f64 {
    xs.par_iter()
        .with_min_len(4096)
        .map(|v| v.length_squared().to_f64().sqrt())
        .reduce(|| 0.0, f64::max)
}

/// A problem found before the first step.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// "coincident_particles", "close_particles", "fluid_in_wall", "kernel_resolution" or
    /// "dt_above_limit".
    pub code: &'static str,
    /// What is wrong, with numbers and what to do.
    pub message: String,
}

/// The closest pair found by [`closest`]: distance, and the insertion indices (or the
/// boundary index, for fluid-wall pairs).
#[derive(Clone, Copy, Debug)]
struct Close {
    count: usize,
    dist: f64,
    pair: (usize, usize),
}

impl Close {
    const NONE: Close = Close {
        count: 0,
        dist: f64::INFINITY,
        pair: (0, 0),
    };

    fn merge(a: Close, b: Close) -> Close {
        let (near, _) = if (b.dist, b.pair) < (a.dist, a.pair) {
            (b, a)
        } else {
            (a, b)
        };
        Close {
            count: a.count + b.count,
            ..near
        }
    }
}

/// Pairs of fluid particles closer than `radius`: how many (each pair once) and the closest,
/// with `source(slot)` giving insertion indices.
fn fluid_pairs<T: Real>(x: &[T::V], grid: &CellGrid<T>, ids: &[u32], radius: T) -> Close {
    let r2 = radius * radius;
    (0..x.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| {
            let mut c = Close::NONE;
            for_each_neighbor_any(grid, x, x[i], r2, |j, _, d2| {
                if j > i {
                    let (a, b) = (ids[i] as usize, ids[j] as usize);
                    let one = Close {
                        count: 1,
                        dist: d2.to_f64().sqrt(),
                        pair: (a.min(b), a.max(b)),
                    };
                    c = Close::merge(c, one);
                }
            });
            c
        })
        .reduce(|| Close::NONE, Close::merge)
}

/// Fluid particles with a wall particle closer than `radius`: how many, and the closest pair
/// (fluid insertion index, boundary index).
fn fluid_wall_pairs<T: Real>(
    x: &[T::V],
    ids: &[u32],
    b: BoundaryView<'_, T>,
    b_ids: impl Fn(usize) -> usize + Sync,
    radius: T,
) -> Close {
    let r2 = radius * radius;
    (0..x.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| {
            let mut c = Close::NONE;
            for_each_neighbor_any(b.grid, b.x, x[i], r2, |j, _, d2| {
                let one = Close {
                    count: 0,
                    dist: d2.to_f64().sqrt(),
                    pair: (ids[i] as usize, b_ids(j)),
                };
                c = Close::merge(c, one);
            });
            if c.dist.is_finite() {
                c.count = 1;
            }
            c
        })
        .reduce(|| Close::NONE, Close::merge)
}

/// The geometric pre-flight checks: coincident or close fluid particles, fluid inside walls.
/// `x`, `ids` are the fluid in grid order (`grid` built over them); `dx` the spacing.
pub fn check_particles<T: Real>(
    x: &[T::V],
    ids: &[u32],
    grid: &CellGrid<T>,
    boundary: &Boundary<T>,
    dx: f64,
) -> Vec<Finding> {
    let mut out = Vec::new();
    if x.is_empty() {
        return out;
    }
    let close = fluid_pairs(x, grid, ids, T::from_f64(0.5 * dx));
    if close.count > 0 {
        let coincident = close.dist <= 1e-6 * dx;
        let (a, b) = close.pair;
        out.push(Finding {
            code: if coincident {
                "coincident_particles"
            } else {
                "close_particles"
            },
            message: format!(
                "{} pair(s) of fluid particles are closer than half the spacing (dx = {dx}); \
                 the closest, {a} and {b}, are {:.3e} apart{}: they get a large repulsive \
                 pressure on the first step. Place particles about dx apart",
                close.count,
                close.dist,
                if coincident {
                    " (coincident: the kernel gradient is zero there, so they never separate)"
                } else {
                    ""
                }
            ),
        });
    }
    if let Some(view) = boundary.view() {
        let inside = fluid_wall_pairs(
            x,
            ids,
            view,
            |slot| boundary.insertion_index(slot),
            T::from_f64(0.5 * dx),
        );
        if inside.count > 0 {
            let (a, b) = inside.pair;
            out.push(Finding {
                code: "fluid_in_wall",
                message: format!(
                    "{} fluid particle(s) are within half a spacing of a wall particle (inside \
                     a wall); the closest, fluid {a}, is {:.3e} from wall particle {b}. Leave \
                     about dx between fluid and walls",
                    inside.count, inside.dist
                ),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(c: f64, nu: f64, v: f64, a: f64) -> StepLimits {
        StepLimits {
            h: 0.5,
            signal_speed: c + v,
            viscosity: nu,
            max_speed: v,
            max_acceleration: a,
        }
    }

    #[test]
    fn the_smallest_limit_binds() {
        // the seed: h = 0.5, c0 = 980, nu = 0.08, g = 9.8, at rest
        let l = limits(980.0, 0.08, 0.0, 9.8);
        let (dt, c) = l.binding(&RECOMMENDED);
        assert_eq!(c, Condition::Acoustic);
        assert!((dt - 0.4 * 0.5 / 980.0).abs() < 1e-15);
        assert!((l.limit(Condition::Viscous, &RECOMMENDED) - 0.125 * 0.25 / 0.08).abs() < 1e-12);
        assert!((l.limit(Condition::Force, &STABILITY) - (0.5f64 / 9.8).sqrt()).abs() < 1e-12);
        // the seed's dt is under the stability limit (Courant number 0.98)
        assert!(5e-4 < l.binding(&STABILITY).0);
        // large viscosity binds
        let l = limits(10.0, 10.0, 1.0, 9.8);
        assert_eq!(l.binding(&RECOMMENDED).1, Condition::Viscous);
        // nothing binds without sound, viscosity and acceleration
        let l = limits(0.0, 0.0, 0.0, 0.0);
        assert_eq!(l.binding(&RECOMMENDED).0, f64::INFINITY);
    }
}
