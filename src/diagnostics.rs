//! Diagnostics: what a world reports about itself (describe(), energy, momentum, the largest
//! compression, the neighbour graph). They read the world; the step never depends on them.

use crate::kernel::Kernel;
use crate::neighbors::{for_each_neighbor_any, CellGrid};
use crate::open::{Emitter, Ids, Outlet};
use crate::params::{
    Choice, DtSource, Outside, Params, ParticleMass, SoundSpeedSource, TimeStep, ViscosityModel,
};
use crate::particles::{Fluid, Walls};
use crate::real::{vec_to, Real, Vector};
use crate::solver::Method;
use crate::timestep::{describe_condition, Condition, StepLimits, RECOMMENDED};
use rayon::prelude::*;

/// What [`describe`] reads.
pub struct Report<'a, T: Real, K: Kernel> {
    /// The parameters as given.
    pub params: &'a Params,
    /// The method.
    pub method: &'a dyn Method<T, K>,
    /// The fluid.
    pub fluid: &'a Fluid<T>,
    /// The walls.
    pub walls: &'a Walls<T>,
    /// The time-step limits of the current state.
    pub limits: StepLimits,
    /// The last step's length (before the first step: the given dt).
    pub dt_now: f64,
    /// Particle mass m0.
    pub mass: f64,
    /// Where the sound speed came from.
    pub sound_speed: SoundSpeedSource,
    /// Where dt came from.
    pub dt: DtSource,
    /// The emitters.
    pub emitters: &'a [Emitter],
    /// The outlets.
    pub outlets: &'a [Outlet],
    /// The fluid ids and the emitted and removed counts.
    pub ids: &'a Ids,
}

/// The sound speed and where it came from.
fn sound_speed_line(p: &Params, source: SoundSpeedSource, compressible: bool) -> String {
    let c0 = num(p.resolved_sound_speed());
    let from = match source {
        SoundSpeedSource::Given => "given".to_string(),
        SoundSpeedSource::Seed => format!("the seed's |g| / eta with eta = {}", num(p.eta)),
        SoundSpeedSource::Pending => {
            "derived from the scene when fluid is added; until then as for a fluid h high"
                .to_string()
        }
        SoundSpeedSource::Scene { height, speed } => {
            let g = p.body_acceleration(f64::INFINITY);
            let fall = (2.0 * g[0].hypot(g[1]) * height).sqrt();
            format!(
                "derived from the scene: 10 x max(free-fall speed sqrt(2 |a| H) = {}, fastest \
                 particle {}), H = {} the fluid's height along the body acceleration a; fixed \
                 from the first step",
                num(fall),
                num(speed),
                num(height)
            )
        }
    };
    if compressible {
        format!("sound speed: c0 = {c0} ({from})")
    } else {
        format!("sound speed: not used by this incompressible solver (c0 = {c0}, {from})")
    }
}

/// A description of the world: solver, kernel, precision, the phases that run and those
/// that are off, walls, and the time-step limits of the current state with the binding one.
pub fn describe<T: Real, K: Kernel>(r: &Report<'_, T, K>) -> String {
    let p = r.params;
    let dx = p.resolved_spacing();
    let support = K::SUPPORT * p.h;
    // lattice points strictly inside the support (the kernel is 0 on its edge)
    let reach = (support / dx).ceil() as i64;
    let neighbours = (-reach..=reach)
        .flat_map(|a| (-reach..=reach).map(move |b| (a, b)))
        .filter(|&(a, b)| (a, b) != (0, 0) && ((a * a + b * b) as f64).sqrt() * dx < support)
        .count();
    let mut out = String::new();
    let mut line = |s: String| {
        out.push_str(&s);
        out.push('\n');
    };
    line(format!(
        "SphWorld: {} fluid and {} wall particles, precision {}",
        r.fluid.len(),
        r.walls.len(),
        T::NAME
    ));
    line(format!("solver: {}", r.method.describe(p)));
    line(format!(
        "kernel: {}, h = {}{}, support {} ({} h), spacing dx = {} ({} neighbours on the lattice)",
        K::NAME,
        num(p.h),
        if p.h_from_spacing {
            format!(
                " ({} x spacing, the kernel's recommended ratio)",
                num(K::H_OVER_DX)
            )
        } else {
            String::new()
        },
        num(support),
        K::SUPPORT,
        num(dx),
        neighbours
    ));
    line(format!(
        "particle mass: m0 = {} ({})",
        num(r.mass),
        match p.particle_mass {
            ParticleMass::Lattice => "lattice: a full lattice at rest sums to rest_density",
            ParticleMass::Seed => "seed: rest_density dx^2",
        }
    ));
    line(sound_speed_line(p, r.sound_speed, r.method.compressible()));
    let on_off = |b: bool| if b { "on" } else { "off" };
    let g = p.body_acceleration(f64::INFINITY);
    line(format!(
        "phases: neighbours (cell grid{}), density ({}), {}, body force g = ({}, {}){}, \
         viscosity {}, particle shifting {}, surface tension {}, integration (symplectic \
         Euler)",
        if p.neighbor_lists {
            format!(
                ", Verlet neighbour lists with a skin of {} h",
                num(p.neighbor_skin)
            )
        } else {
            String::new()
        },
        r.method.density_phase(),
        r.method.pressure_phase(p),
        num(g[0]),
        num(g[1]),
        if p.ramp_time > 0.0 {
            format!(" ramped over {}", num(p.ramp_time))
        } else {
            String::new()
        },
        match p.viscosity_model {
            ViscosityModel::Artificial => format!(
                "artificial (Monaghan 1992), alpha = {}, as a kinematic viscosity alpha h c0 / 8 \
                 = {}",
                num(p.artificial_viscosity),
                num(p.effective_viscosity())
            ),
            ViscosityModel::Laminar if p.viscosity > 0.0 => {
                format!("nu = {} ({})", num(p.viscosity), p.viscosity_form.name())
            }
            ViscosityModel::Laminar => "off".to_string(),
        },
        if p.particle_shifting > 0.0 {
            format!("A = {}", num(p.particle_shifting))
        } else {
            "off".to_string()
        },
        if p.surface_tension > 0.0 {
            format!(
                "gamma = {} (Akinci et al. 2013, fluid pairs)",
                num(p.surface_tension)
            )
        } else {
            "off".to_string()
        },
    ));
    line(format!(
        "walls: {}",
        if r.walls.is_empty() {
            "none".to_string()
        } else {
            format!(
                "{} particles ({} moving), {} model, {}",
                r.walls.len(),
                r.walls.n_moving(),
                r.method.wall_phase(p),
                p.wall_slip.name()
            )
        }
    ));
    line(format!(
        "domain: {}; periodic: x {}, y {}; fluid leaving it: {}",
        match p.domain {
            Some((lo, hi)) => format!(
                "({}, {}) .. ({}, {})",
                num(lo[0]),
                num(lo[1]),
                num(hi[0]),
                num(hi[1])
            ),
            None => "unbounded".to_string(),
        },
        on_off(p.periodic[0]),
        on_off(p.periodic[1]),
        match p.outside {
            Outside::Error => "an error",
            Outside::Remove => "removed",
        }
    ));
    if !r.emitters.is_empty() || !r.outlets.is_empty() {
        let inflow: f64 = r
            .emitters
            .iter()
            .map(|e| e.points().len() as f64 * e.speed_across() / e.spacing)
            .sum();
        line(format!(
            "open boundaries: {} emitter(s) feeding {} particles/s, {} outlet(s); {} emitted, \
             {} removed so far",
            r.emitters.len(),
            num(inflow),
            r.outlets.len(),
            r.ids.emitted,
            r.ids.removed
        ));
    }
    line(match p.time_step {
        TimeStep::Fixed => format!("time step: fixed, dt = {:e}", p.dt),
        TimeStep::Adaptive => format!(
            "time step: adaptive, {} x the smallest recommended limit, at most {:e} ({}; last \
             step: {:e})",
            num(p.dt_safety),
            p.dt,
            match r.dt {
                DtSource::Given => "given".to_string(),
                DtSource::Scene { speed: 0.0, .. } => {
                    "the seed's: the scene has no speed to derive it from".to_string()
                }
                DtSource::Scene { speed, pending } => format!(
                    "derived from the scene: 0.4 h / U, U = {} the scene's speed, max(free-fall \
                     speed, fastest particle){}",
                    num(speed),
                    if pending {
                        ", as for a fluid h high until fluid is added"
                    } else {
                        "; fixed from the first step"
                    }
                ),
            },
            r.dt_now
        ),
    });
    let limits = r.limits;
    let coef = r.method.stability_coefficients(p);
    let (rec, rec_c) = limits.binding(&RECOMMENDED);
    let (stab, stab_c) = limits.binding(&coef);
    let mut parts = Vec::new();
    for c in [Condition::Acoustic, Condition::Viscous, Condition::Force] {
        let r = limits.limit(c, &RECOMMENDED);
        if r.is_finite() {
            parts.push(format!(
                "{} {r:.3e} (stability {:.3e}; {})",
                c.name(),
                limits.limit(c, &coef),
                describe_condition(c, &limits)
            ));
        }
    }
    line(format!(
        "time-step limits now (|v|max = {:.4}, at least the free-fall speed; |a|max = {:.4}): {}",
        limits.max_speed,
        limits.max_acceleration,
        if parts.is_empty() {
            "none binds".to_string()
        } else {
            parts.join("; ")
        }
    ));
    if rec.is_finite() {
        // the step the next step takes: a fixed dt, or the adaptive one of this state
        let next = match p.time_step {
            TimeStep::Fixed => p.dt,
            TimeStep::Adaptive => (p.dt_safety * rec).min(p.dt),
        };
        line(format!(
            "binding: {} (recommended dt {rec:.3e}); {}: next dt / stability limit = {:.2}",
            rec_c.name(),
            stab_c.name(),
            next / stab
        ));
    }
    out
}

/// `x` rounded to 12 significant digits, in the shortest form that reads back as that value:
/// the round-off of a computed input (0.1 + 0.05 = 0.15000000000000002) is not printed, while
/// any value a person would type stays as typed.
fn num(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    format!("{rounded}")
}

/// Kinetic energy of fluid of particle mass `mass` and velocities `v`, sum of m0 |v|^2 / 2,
/// in a fixed order.
pub fn kinetic_energy<T: Real>(mass: T, v: &[T::V]) -> f64 {
    let s = chunked_sum(v, |v| {
        let (x, y) = (v.x().to_f64(), v.y().to_f64());
        [x * x + y * y, 0.0]
    });
    0.5 * mass.to_f64() * s[0]
}

/// Linear momentum, sum of m0 v, in a fixed order.
pub fn linear_momentum<T: Real>(mass: T, v: &[T::V]) -> [f64; 2] {
    let s = chunked_sum(v, |v| vec_to::<T>(v));
    let m = mass.to_f64();
    [m * s[0], m * s[1]]
}

/// Largest compression max_i (rho_i / rho0 - 1) (0 without fluid).
pub fn max_density_error<T: Real>(rho: &[T], rho0: f64) -> f64 {
    rho.par_iter()
        .map(|r| r.to_f64() / rho0 - 1.0)
        .reduce(|| f64::NEG_INFINITY, f64::max)
        .max(if rho.is_empty() {
            0.0
        } else {
            f64::NEG_INFINITY
        })
}

/// All ordered pairs (i, j), i != j, of fluid particles closer than `radius_sq`'s root, as
/// insertion indices, sorted.
pub fn fluid_pairs<T: Real>(fluid: &Fluid<T>, grid: &CellGrid<T>, radius_sq: T) -> Vec<[u32; 2]> {
    let (x, id) = (&fluid.x, &fluid.id);
    let mut out = Vec::new();
    for (i, &xi) in x.iter().enumerate() {
        for_each_neighbor_any(grid, x, xi, radius_sq, |j, _, _| {
            if j != i {
                out.push([id[i], id[j]]);
            }
        });
    }
    out.sort_unstable();
    out
}

/// All pairs (fluid i, wall b) closer than `radius_sq`'s root, as insertion indices, sorted.
pub fn wall_pairs<T: Real>(fluid: &Fluid<T>, walls: &Walls<T>, radius_sq: T) -> Vec<[u32; 2]> {
    let mut out = Vec::new();
    if let Some(b) = walls.view() {
        for (i, &xi) in fluid.x.iter().enumerate() {
            for_each_neighbor_any(b.grid, b.x, xi, radius_sq, |j, _, _| {
                out.push([fluid.id[i], walls.insertion_index(j) as u32]);
            });
        }
    }
    out.sort_unstable();
    out
}

/// Sum of `f` over `a` in a fixed order: fixed-size chunks summed in parallel, then the
/// partial sums added in order, so the result does not depend on the thread count.
fn chunked_sum<X: Copy + Sync>(a: &[X], f: impl Fn(X) -> [f64; 2] + Sync) -> [f64; 2] {
    let partial: Vec<[f64; 2]> = a
        .par_chunks(4096)
        .map(|c| {
            c.iter().fold([0.0, 0.0], |s, &x| {
                let v = f(x);
                [s[0] + v[0], s[1] + v[1]]
            })
        })
        .collect();
    partial
        .iter()
        .fold([0.0, 0.0], |s, v| [s[0] + v[0], s[1] + v[1]])
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn numbers_print_without_round_off() {
        assert_eq!(format!("{}", -(0.1 + 0.05)), "-0.15000000000000002");
        assert_eq!(num(-(0.1 + 0.05)), "-0.15");
        assert_eq!(num(3.0 * 0.1), "0.3");
        assert_eq!(num(1.0 / 3.0), "0.333333333333");
        for (x, typed) in [
            (0.5, "0.5"),
            (-9.8, "-9.8"),
            (48.0, "48"),
            (0.0, "0"),
            (1e-7, "0.0000001"),
        ] {
            assert_eq!(num(x), typed);
        }
        assert_eq!(num(123_456.789_012_49), "123456.789012");
        assert_eq!(num(f64::INFINITY), "inf");
    }
}
