//! Pre-flight checks: problems of a scene found before its first step, each a [`Finding`] with
//! a code and a message that names the numbers and what to do. They read the world; the step
//! never depends on them.

use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_neighbor_any, CellGrid};
use crate::par::Chunked;
use crate::params::{Choice, Params, Solver, TimeStep};
use crate::particles::{Fluid, WallView, Walls};
use crate::real::Real;
use crate::timestep::{describe_condition, Condition, StepLimits, RECOMMENDED};
use rayon::prelude::*;

/// What the checks read: the world's constants and particles, the limits of the current state
/// (for a fixed dt) and the solver's stability coefficients.
pub struct Checks<'a, T: Real, K: Kernel> {
    /// The parameters as given.
    pub params: &'a Params,
    /// The kernel at the world's h.
    pub kernel: &'a SmoothingKernel<T, K>,
    /// Particle mass m0.
    pub mass: T,
    /// The density a full lattice at rest sums to.
    pub lattice_density: f64,
    /// sum_k W(|k| dx) over a full lattice (1 / dx^2 for an exact kernel).
    pub kernel_lattice_sum: f64,
    /// The fluid, in grid order.
    pub fluid: &'a Fluid<T>,
    /// The fluid's grid.
    pub grid: &'a CellGrid<T>,
    /// The walls.
    pub walls: &'a Walls<T>,
    /// The solver's stability-limit coefficients.
    pub coefficients: [f64; 3],
    /// The time-step limits of the current state (None without fluid or with an adaptive dt).
    pub limits: Option<StepLimits>,
}

/// Pre-flight checks of the current state: fluid particles closer than half the spacing (or
/// coincident), fluid inside walls, a kernel too narrow for its spacing, DFSPH asked for
/// tension (clamp_pressure=False), and a dt (or an
/// adaptive dt_safety) above the solver's stability limit, naming the binding condition and the
/// largest safe dt. Empty when all is well.
pub fn check<T: Real, K: Kernel>(c: &Checks<'_, T, K>) -> Vec<Finding> {
    let mut out = check_particles(
        &c.fluid.x,
        &c.fluid.id,
        c.grid,
        c.walls,
        c.params.resolved_spacing(),
    );
    // the kernel must sum a full lattice to about 1 / dx^2 at this h / dx, whatever the
    // particle mass makes of it: a kernel this far off resolves the fluid badly
    let dx = c.params.resolved_spacing();
    let lattice = dx * dx * c.kernel_lattice_sum - 1.0;
    if lattice.abs() > 0.01 {
        out.push(Finding {
            code: "kernel_resolution",
            message: format!(
                "kernel {} at h = {:.3} dx sums a full lattice to {:+.2} % of 1 / dx^2 (it \
                 resolves the fluid that badly, and with particle_mass=\"seed\" the fluid \
                 starts that far from rest; more than 1 % makes violent starts); use a larger \
                 h / spacing (wendland_c2: h >= 1.5 dx)",
                K::NAME,
                c.params.h / c.params.resolved_spacing(),
                100.0 * lattice
            ),
        });
    }
    if !out.iter().any(|f| f.code == "fluid_in_wall") {
        out.extend(fluid_inside_walls(c));
    }
    if c.params.solver == Solver::Dfsph && !c.params.clamp_pressure {
        out.push(Finding {
            code: "dfsph_tension",
            message: "dfsph's pressure solve corrects compression only (its pressures are >= 0, \
                      as Bender & Koschier's), so it cannot give the tension that \
                      clamp_pressure=False asks for (measured: the Taylor-Green vortex diverges \
                      within 35 steps, start-up Poiseuille and Couette flows end 11 to 49 % \
                      off); use solver=\"wcsph\" or \"delta_sph\", or clamp_pressure=True"
                .to_string(),
        });
    }
    if c.params.surface_tension > 0.0 && !c.walls.is_empty() {
        out.push(Finding {
            code: "surface_tension_walls",
            message: "surface_tension (Akinci et al. 2013) is checked for free drops only (a \
                      square drop relaxes to a circle, momentum to round-off): it has no \
                      adhesion to walls, and its cohesion gives the fluid an internal pressure \
                      of its own, not Laplace's sigma / R (measured in free drops at gamma = 1, \
                      dx = 0.01: 1,075 +- 17 and 1,016 +- 289 Pa for radii 0.11 and 0.23), \
                      which nothing has checked against a tank's hydrostatic pressure; use it \
                      without walls, or surface_tension=0"
                .to_string(),
        });
    }
    out.extend(check_dt(c));
    out
}

/// The time-step checks alone: a fixed dt (or an adaptive dt_safety) above the solver's
/// stability limit. What a dt change re-runs in a world that has already stepped, whose
/// particles (a splash, say) the start-up placement checks no longer apply to.
pub fn check_dt<T: Real, K: Kernel>(c: &Checks<'_, T, K>) -> Vec<Finding> {
    let mut out = Vec::new();
    if c.params.time_step == TimeStep::Adaptive {
        let coef = c.coefficients;
        let over: Vec<&str> = [Condition::Acoustic, Condition::Viscous, Condition::Force]
            .into_iter()
            .filter(|&cond| {
                c.params.dt_safety * RECOMMENDED[cond as usize] > coef[cond as usize] * 1.000001
            })
            .map(|cond| cond.name())
            .collect();
        if !over.is_empty() {
            out.push(Finding {
                code: "dt_above_limit",
                message: format!(
                    "dt_safety = {} puts the adaptive step above the {} stability limit of \
                         solver {} (the recommended coefficients 0.4, 0.125, 0.25 times \
                         dt_safety against {:?}); use dt_safety <= {:.3}",
                    c.params.dt_safety,
                    over.join(" and "),
                    c.params.solver.name(),
                    coef,
                    (0..3)
                        .map(|k| coef[k] / RECOMMENDED[k])
                        .fold(f64::INFINITY, f64::min)
                ),
            });
        }
    }
    if let Some(limits) = c.limits.filter(|_| c.params.time_step == TimeStep::Fixed) {
        let coef = c.coefficients;
        let (limit, condition) = limits.binding(&coef);
        if c.params.dt > limit {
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
                    c.params.dt,
                    condition.name(),
                    c.params.solver.name(),
                    coef[condition as usize],
                    describe_condition(condition, &limits),
                    limits.max_speed,
                ),
            });
        }
    }
    out
}

/// The share of a full lattice's density above which a fluid particle counts as inside a
/// wall, for this kernel at spacing `dx`: halfway between the most a correctly placed particle
/// gets from walls, dx / 2 from both walls of a right-angle corner, and the least a particle in
/// a wall's first row gets, midway between two of its particles (both with walls deeper than
/// the support). Never below a half: a particle on a flat wall's face gets half. At h = dx the
/// cubic spline's corner share is 30 % and the first row's 84 % (limit 57 %); the Wendland C2
/// kernel at h = 2 dx has 53 % and 68 % (limit 61 %), which a fixed half would have called inside.
fn wall_share_limit<T: Real, K: Kernel>(kernel: &SmoothingKernel<T, K>, dx: f64) -> f64 {
    let reach = (kernel.support().to_f64() / dx).ceil() as i64 + 1;
    // lattice points (a + 1/2, b + 1/2) dx; walls where either coordinate is negative (the
    // corner) or where the first is (a flat wall, its first row at -dx / 2)
    let share = |at: (f64, f64), wall: &dyn Fn(f64, f64) -> bool| {
        let (mut in_wall, mut all) = (0.0, 0.0);
        for a in -reach..reach {
            for b in -reach..reach {
                let (x, y) = (a as f64 + 0.5, b as f64 + 0.5);
                let r = dx * ((x - at.0).powi(2) + (y - at.1).powi(2)).sqrt();
                let w = kernel.w(T::from_f64(r)).to_f64();
                all += w;
                if wall(x, y) {
                    in_wall += w;
                }
            }
        }
        in_wall / all
    };
    let corner = share((0.5, 0.5), &|x, y| x < 0.0 || y < 0.0);
    let first_row = share((-0.5, 0.0), &|x, _| x < 0.0);
    (0.5 * (corner + first_row)).max(0.5)
}

/// Fluid particles inside walls: more of their summation density from wall particles than
/// [`wall_share_limit`] allows (a particle on a wall's face gets about a quarter; one among
/// wall particles, at any offset, nearly all), reported with the count and the deepest one.
fn fluid_inside_walls<T: Real, K: Kernel>(c: &Checks<'_, T, K>) -> Option<Finding> {
    let b = c.walls.view()?;
    let r2 = c.kernel.support_sq();
    let limit = wall_share_limit(c.kernel, c.params.resolved_spacing());
    let threshold = limit * c.lattice_density;
    let (count, worst) = (0..c.fluid.x.len())
        .into_par_iter()
        .chunked(1024)
        .map(|i| {
            let xi = c.fluid.x[i];
            let mut sum = T::ZERO;
            if b.near(xi) {
                for_each_neighbor_any(b.grid, b.x, xi, r2, |_, _, d2| {
                    sum += c.kernel.w(d2.sqrt());
                });
            }
            let share = (c.mass * sum).to_f64();
            if share > threshold {
                (1usize, (share, c.fluid.id[i]))
            } else {
                (0, (0.0, u32::MAX))
            }
        })
        .reduce(
            || (0, (0.0, u32::MAX)),
            |a, b| {
                let w = if (b.1 .0, std::cmp::Reverse(b.1 .1)) > (a.1 .0, std::cmp::Reverse(a.1 .1))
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
            "{count} fluid particle(s) are inside a wall: more than {:.0} % of their density \
             comes from wall particles (a particle dx / 2 from both walls of a corner gets \
             less); the deepest, fluid {}, has {:.0} % of a full lattice's density from \
             walls. Leave about dx between fluid and walls",
            100.0 * limit,
            worst.1,
            100.0 * worst.0 / c.lattice_density
        ),
    })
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
        .chunked(1024)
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
    b: WallView<'_, T>,
    b_ids: impl Fn(usize) -> usize + Sync,
    radius: T,
) -> Close {
    let r2 = radius * radius;
    (0..x.len())
        .into_par_iter()
        .chunked(1024)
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
fn check_particles<T: Real>(
    x: &[T::V],
    ids: &[u32],
    grid: &CellGrid<T>,
    boundary: &Walls<T>,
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
    use crate::kernel::{CubicSpline, WendlandC2};

    /// The inside-a-wall limit of each kernel and h / dx, from its corner and first-row shares
    /// (the numbers wall_share_limit's docs give): a particle in the corner of a tank built
    /// dx / 2 from both walls stays below it, and one among a wall's first row above it.
    #[test]
    fn wall_share_limit_sits_between_a_corner_particle_and_one_in_the_wall() {
        let dx = 0.1;
        let cubic = wall_share_limit(&SmoothingKernel::<f64, CubicSpline>::new(dx), dx);
        let wendland = wall_share_limit(&SmoothingKernel::<f64, WendlandC2>::new(2.0 * dx), dx);
        assert!((cubic - 0.57).abs() < 0.005, "{cubic}");
        assert!((wendland - 0.61).abs() < 0.005, "{wendland}");
    }
}
