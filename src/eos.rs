//! The equation of state: the Tait equation (Monaghan 1994, "Simulating free surface flows
//! with SPH", J. Comput. Phys. 110), optionally clamped at p >= 0, plus a background pressure.

use crate::par::Chunked;
use crate::real::Real;
use rayon::prelude::*;

/// Particles per parallel task of the equation-of-state pass.
const MIN_LEN: usize = 1024;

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

    /// The sound speed c0 = sqrt(gamma k / rho0).
    pub fn sound_speed(&self) -> T {
        (self.gamma * self.stiffness * self.inv_rest_density).sqrt()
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

/// Equation of state: pr_i = p(rho_i) / rho_i^2, the pressure term of the momentum equation.
pub fn equation_of_state<T: Real>(eos: &Tait<T>, rho: &[T], pr: &mut [T]) {
    pr.par_iter_mut()
        .zip(rho.par_iter())
        .chunked(MIN_LEN)
        .for_each(|(pr, &r)| *pr = eos.pressure(r) / (r * r));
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
