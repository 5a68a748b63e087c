//! Time-step limits and the adaptive time step.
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
//! rest by at most h / 2 (a dt^2 / 2 <= h / 2, so dt <= sqrt(h / a)); each solver states its own
//! (`solver::Method::stability_coefficients`). A fixed dt above a stability limit is reported
//! before the first step (`preflight`). The seed's dam break runs at a Courant
//! number of 0.98 (2.45 times the recommended CFL limit) and was measured stable up to 2.0
//! (tests/test_stability.py sweeps dt across the limit for each solver; see
//! the solvers' files for their measured limits).

use crate::error::SphError;
use crate::par::Chunked;
use crate::params::Params;
use crate::real::{vec_to, Real, Vector};
use rayon::prelude::*;

pub use crate::solver::STABILITY;

/// Recommended coefficients (Monaghan 1992, Morris et al. 1997): acoustic, viscous, force.
pub const RECOMMENDED: [f64; 3] = [0.4, 0.125, 0.25];
/// The cap of an adaptive step derived from the scene ([`Params::dt_from_scene`](crate::params::Params::dt_from_scene)): the
/// recommended acoustic limit 0.4 h / U at the scene's speed U, the step an incompressible
/// solver's first step takes (its signal speed is the flow's, at least the free-fall speed).
/// A compressible solver's acoustic limit 0.4 h / (c0 + U) is below it (with the derived
/// c0 = 10 U: by 11x), so then it binds only an incompressible solver, once the flow is
/// slower than the scene's start.
/// None for U = 0 (no body acceleration and nothing moving).
pub fn scene_dt(h: f64, scene_speed: f64) -> Option<f64> {
    (scene_speed > 0.0).then(|| RECOMMENDED[0] * h / scene_speed)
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
        .chunked(4096)
        .map(|v| v.length_squared().to_f64().sqrt())
        .reduce(|| 0.0, f64::max)
}

/// The formula of a stability condition with its numbers.
pub fn describe_condition(c: Condition, l: &StepLimits) -> String {
    match c {
        Condition::Acoustic if l.signal_speed > l.max_speed => format!(
            "C h / (c0 + |v|max) with h = {}, c0 + |v|max = {:.4}",
            l.h, l.signal_speed
        ),
        Condition::Acoustic => format!(
            "C h / |v|max with h = {}, |v|max = {:.4} (no sound speed)",
            l.h, l.signal_speed
        ),
        Condition::Viscous => format!("C h^2 / nu with nu = {}", l.viscosity),
        Condition::Force => format!("C sqrt(h / |a|max) with |a|max = {:.4}", l.max_acceleration),
    }
}

/// The limits of a state: the fastest particle of `v` (at least the free-fall speed of the
/// fluid at `x` along the body acceleration), the largest acceleration in `acc`, the sound
/// speed (for a `compressible` method) and the viscosity.
pub fn limits<T: Real>(
    params: &Params,
    compressible: bool,
    x: &[T::V],
    v: &[T::V],
    acc: &[T::V],
) -> StepLimits {
    // the flow to come: at least the free-fall speed of the fluid's height along g, so
    // that a fluid at rest is not given a step only its first moments could take (DFSPH
    // at rest would otherwise be bound by the force condition alone)
    let max_speed = max_norm::<T>(v).max(free_fall_speed::<T>(params, x));
    let c0 = if compressible {
        params.resolved_sound_speed()
    } else {
        0.0
    };
    StepLimits {
        h: params.h,
        signal_speed: c0 + max_speed,
        viscosity: params.effective_viscosity(),
        max_speed,
        // DFSPH: the non-pressure forces (its pressure acceleration needs dt to be known;
        // taking the last step's instead was measured worse: dam break front 0.05 a ->
        // 0.62 a at 15 particles per width, from steps half as long)
        max_acceleration: max_norm::<T>(acc),
    }
}

/// sqrt(2 |g| H), H the extent of the fluid at `x` along the body acceleration (0 without
/// either).
pub fn free_fall_speed<T: Real>(params: &Params, x: &[T::V]) -> f64 {
    let g = params.body_acceleration(f64::INFINITY);
    (2.0 * g[0].hypot(g[1]) * extent_along::<T>(g, x)).sqrt()
}

/// The extent of the points `x` along the direction of `g` (0 for a zero `g` or no points).
pub fn extent_along<T: Real>(g: [f64; 2], x: &[T::V]) -> f64 {
    let gn = g[0].hypot(g[1]);
    if gn == 0.0 || x.is_empty() {
        return 0.0;
    }
    let (lo, hi) = x
        .par_iter()
        .map(|x| {
            let p = vec_to::<T>(*x);
            let d = -(p[0] * g[0] + p[1] * g[1]) / gn;
            (d, d)
        })
        .reduce(
            || (f64::INFINITY, f64::NEG_INFINITY),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        );
    hi - lo
}

/// The adaptive time step: dt_safety times the smallest recommended limit, capped by
/// params.dt and `cap`. A step driven below 1e-6 dt is a blow-up: the error names the step
/// (`steps + 1`), the time and the particle at fault, the fastest (cfl) or the most accelerated
/// (force) of `v` and `acc`, by insertion index `id`.
#[allow(clippy::too_many_arguments)]
pub fn adaptive_dt<T: Real>(
    params: &Params,
    limits: &StepLimits,
    cap: f64,
    v: &[T::V],
    acc: &[T::V],
    id: &[u32],
    steps: u64,
    time: f64,
) -> Result<f64, SphError> {
    let (limit, condition) = limits.binding(&RECOMMENDED);
    let dt = (params.dt_safety * limit).min(params.dt);
    if dt.is_nan() || dt < 1e-6 * params.dt {
        let field = match condition {
            Condition::Acoustic => v,
            _ => acc,
        };
        let slot = (0..field.len())
            .max_by(|&a, &b| {
                let (x, y) = (field[a].length_squared(), field[b].length_squared());
                x.partial_cmp(&y).unwrap_or(std::cmp::Ordering::Less)
            })
            .unwrap_or(0);
        return Err(SphError::Divergence {
            step: steps + 1,
            time,
            particle: id.get(slot).map_or(0, |&i| i as usize),
            reason: match condition {
                Condition::Force => {
                    "drove the time step below 1e-6 dt (force condition: an acceleration exploded)"
                }
                Condition::Acoustic => {
                    "drove the time step below 1e-6 dt (cfl condition: a velocity exploded)"
                }
                Condition::Viscous => "drove the time step below 1e-6 dt (viscous condition)",
            },
        });
    }
    Ok(split(dt, cap))
}

/// The step that reaches the time `cap` ahead in equal steps of at most `dt`: `cap / n` for
/// the fewest steps n that do (n = 1 when `cap <= dt`). Taking `dt` and then the remainder
/// would end a stretch on a step of any length down to round-off, and a step much shorter
/// than the one before is what DFSPH's warm start and the density's rate of change handle
/// worst: measured, SPlisHSPlasH's dam break at 256 fluid particles (DFSPH, summation walls,
/// frames every 0.01 s, steps of 9.0e-3 then 1.0e-3) threw a particle out of the domain at
/// t = 0.11; in steps of 5e-3 it runs to the end (benches/time_to_result.py). `cap / dt`
/// within 1e-9 of a whole number counts as that number (no extra step for round-off). No end
/// (`cap` infinite, a single `step`): `dt`.
pub fn split(dt: f64, cap: f64) -> f64 {
    if cap <= dt || !cap.is_finite() {
        return dt.min(cap);
    }
    let n = (cap / dt - 1e-9).ceil().max(1.0);
    cap / n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stretch_is_reached_in_equal_steps() {
        // no end: the step itself
        assert_eq!(split(0.0075, f64::INFINITY), 0.0075);
        // a cap within one step: taken whole
        assert_eq!(split(0.0075, 0.005), 0.005);
        assert_eq!(split(0.0075, 0.0075), 0.0075);
        // 0.0075 then 0.0025 before; now two of 0.005, and the second is the rest
        assert_eq!(split(0.0075, 0.01), 0.005);
        assert_eq!(split(0.0075, 0.01 - 0.005), 0.005);
        // a whole number of steps up to round-off takes that many, not one more
        for (dt, n) in [
            (0.005, 2.0),
            (0.1, 3.0),
            (1e-3, 10_000.0),
            (0.01 / 7.0, 7.0),
        ] {
            let cap = dt * n;
            let s = split(dt, cap);
            assert!((cap / s - n).abs() < 1e-6, "dt {dt}, n {n}: {s}");
            assert!(s <= dt * (1.0 + 1e-9));
        }
        // n equal steps: never longer than dt, and with n > 1 longer than dt (n - 1) / n
        // (n - 1 steps of dt would not have reached the cap)
        for k in 1..2000 {
            let (dt, cap) = (1e-3, k as f64 * 3.7e-4);
            let s = split(dt, cap);
            let n = (cap / s).round();
            assert!(s <= dt * (1.0 + 1e-12), "{cap}: {s}");
            assert!(n == 1.0 || s > dt * (n - 1.0) / n, "{cap}: {s}");
            assert!((n * s - cap).abs() <= 1e-12 * cap);
        }
    }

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
