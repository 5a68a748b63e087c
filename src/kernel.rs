//! Smoothing kernels W(r, h) in 2D.
//!
//! A kernel is a zero-sized type implementing [`Kernel`]: a dimensionless shape f(q) of
//! q = r / h with compact support q < [`Kernel::SUPPORT`]. [`SmoothingKernel`] binds a shape to a
//! smoothing length and precomputes the constants, so W = sigma f(q) with sigma = C / h^2.

use crate::real::{Real, Vector};
use std::marker::PhantomData;

/// The dimensionless shape of a 2D smoothing kernel.
pub trait Kernel: Copy + Default + Send + Sync + std::fmt::Debug + 'static {
    /// Name used in diagnostics.
    const NAME: &'static str;
    /// Support radius in units of h: W = 0 for r >= SUPPORT * h.
    const SUPPORT: f64;
    /// 2D normalisation: sigma = NORM_2D / h^2 makes the integral of W over the plane 1.
    const NORM_2D: f64;
    /// Shape f(q) for q >= 0.
    fn f<T: Real>(q: T) -> T;
    /// Derivative df/dq for q >= 0.
    fn df<T: Real>(q: T) -> T;
}

/// The cubic B-spline of Monaghan & Lattanzio (1985), 2D normalisation 10 / (7 pi h^2):
/// f(q) = 1 - 1.5 q^2 + 0.75 q^3 for q < 1, 0.25 (2 - q)^3 for 1 <= q < 2, 0 beyond
/// (the seed's kernel).
#[derive(Clone, Copy, Debug, Default)]
pub struct CubicSpline;

impl Kernel for CubicSpline {
    const NAME: &'static str = "cubic_spline";
    const SUPPORT: f64 = 2.0;
    const NORM_2D: f64 = 10.0 / (7.0 * std::f64::consts::PI);

    #[inline(always)]
    fn f<T: Real>(q: T) -> T {
        // branch-free: 0.25 (2 - q)^3 - (1 - q)^3 for q < 1 equals 1 - 1.5 q^2 + 0.75 q^3
        let t = (T::from_f64(2.0) - q).max_fast(T::ZERO);
        let u = (T::ONE - q).max_fast(T::ZERO);
        T::from_f64(0.25) * t * t * t - u * u * u
    }

    #[inline(always)]
    fn df<T: Real>(q: T) -> T {
        let t = (T::from_f64(2.0) - q).max_fast(T::ZERO);
        let u = (T::ONE - q).max_fast(T::ZERO);
        T::from_f64(3.0) * u * u - T::from_f64(0.75) * t * t
    }
}

/// The Wendland C2 kernel (Wendland 1995, in 2D; Dehnen & Aly 2012, MNRAS 425, for its use
/// in SPH), support 2h, 2D normalisation 7 / (4 pi h^2): f(q) = (1 - q/2)^4 (1 + 2q) for
/// q < 2. Positive-definite Fourier transform, so no pairing instability at many neighbours;
/// wants h of about 1.3 dx or more.
#[derive(Clone, Copy, Debug, Default)]
pub struct WendlandC2;

impl Kernel for WendlandC2 {
    const NAME: &'static str = "wendland_c2";
    const SUPPORT: f64 = 2.0;
    const NORM_2D: f64 = 7.0 / (4.0 * std::f64::consts::PI);

    #[inline(always)]
    fn f<T: Real>(q: T) -> T {
        let t = (T::ONE - T::from_f64(0.5) * q).max_fast(T::ZERO);
        let t2 = t * t;
        t2 * t2 * (T::ONE + T::from_f64(2.0) * q)
    }

    #[inline(always)]
    fn df<T: Real>(q: T) -> T {
        // d/dq (1 - q/2)^4 (1 + 2q) = -5 q (1 - q/2)^3
        let t = (T::ONE - T::from_f64(0.5) * q).max_fast(T::ZERO);
        T::from_f64(-5.0) * q * t * t * t
    }
}

/// The quintic spline of Morris, Fox & Zhu (1997, J. Comput. Phys. 136), support 3h, 2D
/// normalisation 7 / (478 pi h^2): f(q) = (3 - q)^5 - 6 (2 - q)^5 + 15 (1 - q)^5, each term
/// only where its base is positive. Smoother and more accurate than the cubic spline at the
/// same h, at 2.25 times the neighbours.
#[derive(Clone, Copy, Debug, Default)]
pub struct QuinticSpline;

impl Kernel for QuinticSpline {
    const NAME: &'static str = "quintic_spline";
    const SUPPORT: f64 = 3.0;
    const NORM_2D: f64 = 7.0 / (478.0 * std::f64::consts::PI);

    #[inline(always)]
    fn f<T: Real>(q: T) -> T {
        let p5 = |x: T| {
            let x = x.max_fast(T::ZERO);
            let x2 = x * x;
            x2 * x2 * x
        };
        p5(T::from_f64(3.0) - q) - T::from_f64(6.0) * p5(T::from_f64(2.0) - q)
            + T::from_f64(15.0) * p5(T::ONE - q)
    }

    #[inline(always)]
    fn df<T: Real>(q: T) -> T {
        let p4 = |x: T| {
            let x = x.max_fast(T::ZERO);
            let x2 = x * x;
            x2 * x2
        };
        T::from_f64(-5.0) * p4(T::from_f64(3.0) - q) + T::from_f64(30.0) * p4(T::from_f64(2.0) - q)
            - T::from_f64(75.0) * p4(T::ONE - q)
    }
}

/// The kernels a world can use, chosen once at construction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum KernelKind {
    /// [`CubicSpline`], the seed's.
    #[default]
    CubicSpline,
    /// [`WendlandC2`].
    WendlandC2,
    /// [`QuinticSpline`].
    QuinticSpline,
}

impl KernelKind {
    /// Support radius in units of h.
    pub fn support(self) -> f64 {
        match self {
            Self::CubicSpline => CubicSpline::SUPPORT,
            Self::WendlandC2 => WendlandC2::SUPPORT,
            Self::QuinticSpline => QuinticSpline::SUPPORT,
        }
    }

    /// The kernel's name ("cubic_spline", "wendland_c2", "quintic_spline").
    pub fn name(self) -> &'static str {
        match self {
            Self::CubicSpline => CubicSpline::NAME,
            Self::WendlandC2 => WendlandC2::NAME,
            Self::QuinticSpline => QuinticSpline::NAME,
        }
    }

    /// The kernel called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::CubicSpline, Self::WendlandC2, Self::QuinticSpline]
            .into_iter()
            .find(|k| k.name() == name)
    }
}

/// A kernel shape bound to a smoothing length h, with its constants precomputed.
#[derive(Clone, Copy, Debug)]
pub struct SmoothingKernel<T: Real, K: Kernel = CubicSpline> {
    h: T,
    inv_h: T,
    support: T,
    support_sq: T,
    sigma: T,
    sigma_over_h: T,
    _shape: PhantomData<K>,
}

impl<T: Real, K: Kernel> SmoothingKernel<T, K> {
    /// The kernel K with smoothing length `h` (> 0, length unit).
    pub fn new(h: f64) -> Self {
        let sigma = K::NORM_2D / (h * h);
        Self {
            h: T::from_f64(h),
            inv_h: T::from_f64(1.0 / h),
            support: T::from_f64(K::SUPPORT * h),
            support_sq: T::from_f64(K::SUPPORT * h * K::SUPPORT * h),
            sigma: T::from_f64(sigma),
            sigma_over_h: T::from_f64(sigma / h),
            _shape: PhantomData,
        }
    }

    /// Smoothing length h.
    #[inline(always)]
    pub fn h(&self) -> T {
        self.h
    }

    /// Support radius (W = 0 at and beyond it).
    #[inline(always)]
    pub fn support(&self) -> T {
        self.support
    }

    /// Squared support radius.
    #[inline(always)]
    pub fn support_sq(&self) -> T {
        self.support_sq
    }

    /// W(r), unit 1 / length^2.
    #[inline(always)]
    pub fn w(&self, r: T) -> T {
        self.sigma * K::f(r * self.inv_h)
    }

    /// dW/dr(r), unit 1 / length^3.
    #[inline(always)]
    pub fn dw_dr(&self, r: T) -> T {
        self.sigma_over_h * K::df(r * self.inv_h)
    }

    /// grad_i W(x_i - x_j) = dW/dr x_ij / r, given x_ij and r = |x_ij|; the zero vector at
    /// r = 0 (never NaN).
    #[inline(always)]
    pub fn grad(&self, x_ij: T::V, r: T) -> T::V {
        if r > T::ZERO {
            x_ij * (self.dw_dr(r) / r)
        } else {
            T::V::ZERO
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    fn k(h: f64) -> SmoothingKernel<f64, CubicSpline> {
        SmoothingKernel::new(h)
    }

    /// Runs `check::<K>()` for every kernel.
    macro_rules! for_each_kernel {
        ($check:ident) => {
            $check::<CubicSpline>();
            $check::<WendlandC2>();
            $check::<QuinticSpline>();
        };
    }

    fn integral_of<K: Kernel>(h: f64) -> f64 {
        // int_0^{support} W(r) 2 pi r dr, by composite Simpson
        let kern = SmoothingKernel::<f64, K>::new(h);
        let n = 20_000;
        let b = K::SUPPORT * h;
        let step = b / n as f64;
        let g = |r: f64| kern.w(r) * 2.0 * std::f64::consts::PI * r;
        let mut s = g(0.0) + g(b);
        for i in 1..n {
            s += g(i as f64 * step) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * step / 3.0
    }

    #[test]
    fn integral_over_plane_is_one() {
        fn check<K: Kernel>() {
            for h in [0.01, 0.5, 3.0] {
                let integral = integral_of::<K>(h);
                assert!(
                    (integral - 1.0).abs() < 1e-9,
                    "{}: h = {h}: integral {integral}",
                    K::NAME
                );
            }
        }
        for_each_kernel!(check);
    }

    #[test]
    fn every_kernel_is_non_negative_compact_and_decreasing() {
        fn check<K: Kernel>() {
            let kern = SmoothingKernel::<f64, K>::new(0.5);
            let support = K::SUPPORT * 0.5;
            assert_eq!(kern.support(), support);
            let mut last = f64::INFINITY;
            for i in 0..=4000 {
                let r = i as f64 * 1e-3;
                let w = kern.w(r);
                assert!(w >= 0.0 && w <= last, "{}: W({r}) = {w}", K::NAME);
                assert!(kern.dw_dr(r) <= 0.0, "{}: dW/dr({r}) > 0", K::NAME);
                last = w;
                if r >= support {
                    assert_eq!(w, 0.0);
                    assert_eq!(kern.dw_dr(r), 0.0);
                }
            }
            assert_eq!(kern.dw_dr(0.0), 0.0, "{}: smooth at the origin", K::NAME);
        }
        for_each_kernel!(check);
    }

    #[test]
    fn every_derivative_matches_finite_differences() {
        fn check<K: Kernel>() {
            let kern = SmoothingKernel::<f64, K>::new(0.5);
            let e = 1e-6;
            for i in 1..300 {
                let r = i as f64 * 0.005;
                let fd = (kern.w(r + e) - kern.w(r - e)) / (2.0 * e);
                let an = kern.dw_dr(r);
                assert!(
                    (fd - an).abs() < 1e-5 * (1.0 + an.abs()),
                    "{}: r = {r}: {fd} vs {an}",
                    K::NAME
                );
            }
        }
        for_each_kernel!(check);
    }

    #[test]
    fn every_lattice_sum_gives_rest_density() {
        // On a full square lattice of spacing dx, m0 sum_j W_ij = rho0 (m0 = rho0 dx^2) within
        // 1 % at the resolutions each kernel is meant for.
        fn check<K: Kernel>(cases: &[(f64, f64)]) {
            for &(h, dx) in cases {
                let kern = SmoothingKernel::<f64, K>::new(h);
                let reach = (K::SUPPORT * h / dx).ceil() as i64 + 1;
                let mut sum = 0.0;
                for i in -reach..=reach {
                    for j in -reach..=reach {
                        sum += kern.w(DVec2::new(i as f64 * dx, j as f64 * dx).length());
                    }
                }
                let rho = dx * dx * sum;
                assert!(
                    (rho - 1.0).abs() < 0.01,
                    "{}: h = {h}, dx = {dx}: rho / rho0 = {rho}",
                    K::NAME
                );
            }
        }
        check::<CubicSpline>(&[(0.5, 0.5), (0.65, 0.5), (1.0, 0.5), (0.02, 0.01)]);
        // Wendland C2 overestimates by its self-contribution at few neighbours: 3.8 % at
        // h = dx, 1.05 % at 1.3 dx, 0.5 % at 1.5 dx (Dehnen & Aly 2012 discuss the bias)
        check::<WendlandC2>(&[(0.75, 0.5), (1.0, 0.5), (0.03, 0.01)]);
        check::<QuinticSpline>(&[(0.5, 0.5), (0.65, 0.5), (0.01, 0.01)]);
    }

    #[test]
    fn kernel_kinds_name_their_kernels() {
        for kind in [
            KernelKind::CubicSpline,
            KernelKind::WendlandC2,
            KernelKind::QuinticSpline,
        ] {
            assert_eq!(KernelKind::from_name(kind.name()), Some(kind));
        }
        assert_eq!(KernelKind::QuinticSpline.support(), 3.0);
        assert_eq!(KernelKind::from_name("gaussian"), None);
    }

    #[test]
    fn kernel_is_non_negative_and_compact() {
        let kern = k(0.5);
        for i in 0..=3000 {
            let r = i as f64 * 1e-3;
            let w = kern.w(r);
            assert!(w >= 0.0, "W({r}) = {w}");
            if r >= 1.0 {
                assert_eq!(w, 0.0);
                assert_eq!(kern.dw_dr(r), 0.0);
            }
        }
    }

    #[test]
    fn kernel_and_derivative_are_continuous_at_q_equal_one() {
        let kern = k(1.0);
        let e = 1e-12;
        assert!((kern.w(1.0 - e) - kern.w(1.0 + e)).abs() < 1e-10);
        assert!((kern.dw_dr(1.0 - e) - kern.dw_dr(1.0 + e)).abs() < 1e-10);
    }

    #[test]
    fn derivative_matches_finite_differences() {
        let kern = k(0.5);
        let e = 1e-6;
        for i in 1..200 {
            let r = i as f64 * 0.005;
            if (r - 0.5).abs() < 2.0 * e || (r - 1.0).abs() < 2.0 * e {
                continue; // the second derivative jumps at q = 1 and q = 2
            }
            let fd = (kern.w(r + e) - kern.w(r - e)) / (2.0 * e);
            let an = kern.dw_dr(r);
            assert!(
                (fd - an).abs() < 1e-6 * (1.0 + an.abs()),
                "r = {r}: {fd} vs {an}"
            );
        }
    }

    #[test]
    fn gradient_matches_finite_differences_in_2d() {
        let kern = k(0.5);
        let e = 1e-6;
        let w_at = |p: DVec2| kern.w(p.length());
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..500 {
            let p = DVec2::new(
                crate::testutil::uniform(&mut state, -1.0, 1.0),
                crate::testutil::uniform(&mut state, -1.0, 1.0),
            );
            let r = p.length();
            if r < 1e-3 || (r - 0.5).abs() < 1e-4 || r > 0.999 {
                continue;
            }
            let g = kern.grad(p, r);
            let fx = (w_at(p + DVec2::X * e) - w_at(p - DVec2::X * e)) / (2.0 * e);
            let fy = (w_at(p + DVec2::Y * e) - w_at(p - DVec2::Y * e)) / (2.0 * e);
            assert!(
                (g.x - fx).abs() < 1e-5 && (g.y - fy).abs() < 1e-5,
                "p = {p}: {g} vs ({fx}, {fy})"
            );
        }
    }

    #[test]
    fn gradient_is_zero_at_origin_and_odd() {
        let kern = k(0.5);
        assert_eq!(kern.grad(DVec2::ZERO, 0.0), DVec2::ZERO);
        let p = DVec2::new(0.3, -0.2);
        let r = p.length();
        assert_eq!(kern.grad(-p, r), -kern.grad(p, r));
        // The integral of grad W over the plane vanishes: sum over a symmetric lattice is 0.
        let mut s = DVec2::ZERO;
        for i in -4..=4 {
            for j in -4..=4 {
                let q = DVec2::new(i as f64 * 0.25 + 0.01, j as f64 * 0.25 + 0.01);
                s += kern.grad(q - DVec2::splat(0.01), (q - DVec2::splat(0.01)).length());
            }
        }
        assert!(s.length() < 1e-12, "{s}");
    }

    #[test]
    fn f32_matches_f64() {
        let k64 = k(0.5);
        let k32: SmoothingKernel<f32, CubicSpline> = SmoothingKernel::new(0.5);
        for i in 0..100 {
            let r = i as f64 * 0.011;
            let a = k64.w(r);
            let b = k32.w(r as f32) as f64;
            assert!((a - b).abs() <= 1e-6 * k64.w(0.0), "r = {r}");
        }
    }
}
