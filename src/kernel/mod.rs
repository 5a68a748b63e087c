//! Smoothing kernels W(r, h) in 2D, one file per kernel.
//!
//! A kernel is a zero-sized type implementing [`Kernel`]: a dimensionless shape f(q) of
//! q = r / h with compact support q < [`Kernel::SUPPORT`]. [`SmoothingKernel`] binds a shape to a
//! smoothing length and precomputes the constants, so W = sigma f(q) with sigma = C / h^2.
//!
//! Adding a kernel: a new file with its zero-sized type and `Kernel` impl, its `mod` and `pub use`
//! lines here, and its name in [`for_each_kernel!`]; the option enum (`params::KernelKind`), the
//! precision x kernel worlds of the bindings and the tests below follow from that list.

mod cubic_spline;
mod quintic_spline;
mod smoothing;
mod wendland_c2;

pub use cubic_spline::CubicSpline;
pub use quintic_spline::QuinticSpline;
pub use smoothing::{Kernel, SmoothingKernel};
pub use wendland_c2::WendlandC2;

/// Calls `$callback!([CubicSpline, WendlandC2, QuinticSpline] $(, args)*)`: the one list of
/// kernels, from which the kernel option enum and the bindings' worlds are generated.
macro_rules! for_each_kernel {
    ($callback:ident $(, $args:tt)*) => {
        $callback! { [CubicSpline, WendlandC2, QuinticSpline] $(, $args)* }
    };
}
pub(crate) use for_each_kernel;

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    /// Runs `check::<K>()` for every kernel of [`for_each_kernel!`].
    macro_rules! check_all {
        ([$($k:ident),*], $check:ident) => {
            $($check::<$k>();)*
        };
    }
    macro_rules! for_each_kernel_check {
        ($check:ident) => {
            super::for_each_kernel!(check_all, $check)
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
        for_each_kernel_check!(check);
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
        for_each_kernel_check!(check);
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
        for_each_kernel_check!(check);
    }

    #[test]
    fn every_lattice_sum_gives_rest_density() {
        // On a full square lattice of spacing dx, dx^2 sum_j W_ij = 1 (m0 = rho0 dx^2 sums to
        // rho0) within 1 % at the resolutions each kernel is meant for: a direct sum over a
        // lattice one row wider than the support, against lattice_sum.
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
                assert!((kern.lattice_sum(dx) - sum).abs() < 1e-12 * sum);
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
    fn every_gradient_matches_finite_differences_in_2d() {
        fn check<K: Kernel>() {
            let kern = SmoothingKernel::<f64, K>::new(0.5);
            let e = 1e-6;
            let w_at = |p: DVec2| kern.w(p.length());
            let mut state = 0x9e37_79b9_7f4a_7c15u64;
            let reach = K::SUPPORT * 0.5;
            for _ in 0..500 {
                let p = DVec2::new(
                    crate::testutil::uniform(&mut state, -reach, reach),
                    crate::testutil::uniform(&mut state, -reach, reach),
                );
                let r = p.length();
                // away from the origin, the support's edge and the spline joints (q = 1, 2)
                let q = r / 0.5;
                if r < 1e-3 || r > reach - 1e-3 || (q - 1.0).abs() < 2e-4 || (q - 2.0).abs() < 2e-4
                {
                    continue;
                }
                let g = kern.grad(p, r);
                let fx = (w_at(p + DVec2::X * e) - w_at(p - DVec2::X * e)) / (2.0 * e);
                let fy = (w_at(p + DVec2::Y * e) - w_at(p - DVec2::Y * e)) / (2.0 * e);
                assert!(
                    (g.x - fx).abs() < 1e-5 && (g.y - fy).abs() < 1e-5,
                    "{}: p = {p}: {g} vs ({fx}, {fy})",
                    K::NAME
                );
            }
        }
        for_each_kernel_check!(check);
    }

    #[test]
    fn every_gradient_is_zero_at_origin_odd_and_sums_to_zero() {
        fn check<K: Kernel>() {
            let kern = SmoothingKernel::<f64, K>::new(0.5);
            assert_eq!(kern.grad(DVec2::ZERO, 0.0), DVec2::ZERO);
            let p = DVec2::new(0.3, -0.2);
            let r = p.length();
            assert_eq!(kern.grad(-p, r), -kern.grad(p, r));
            // the integral of grad W over the plane vanishes: so does its sum over a symmetric
            // lattice (a particle inside a lattice at rest feels no net gradient)
            let mut s = DVec2::ZERO;
            for i in -8..=8 {
                for j in -8..=8 {
                    let q = DVec2::new(i as f64 * 0.25, j as f64 * 0.25);
                    s += kern.grad(q, q.length());
                }
            }
            assert!(s.length() < 1e-12, "{}: {s}", K::NAME);
        }
        for_each_kernel_check!(check);
    }

    #[test]
    fn every_kernel_in_f32_matches_f64() {
        fn check<K: Kernel>() {
            let k64 = SmoothingKernel::<f64, K>::new(0.5);
            let k32 = SmoothingKernel::<f32, K>::new(0.5);
            for i in 0..150 {
                let r = i as f64 * 0.011;
                let (a, b) = (k64.w(r), k32.w(r as f32) as f64);
                assert!((a - b).abs() <= 1e-6 * k64.w(0.0), "{}: r = {r}", K::NAME);
            }
        }
        for_each_kernel_check!(check);
    }
}
