//! Field probes: the fluid's fields at query points, as Shepard-normalised kernel interpolants
//! over the fluid particles,
//!
//!   f(x) = sum_j V_j f_j W(x - x_j) / sum_j V_j W(x - x_j),   V_j = m_j / rho_j,
//!
//! the SPH interpolant (Monaghan 1992, "Smoothed particle hydrodynamics", section 2) divided by
//! the interpolant of 1 (Shepard 1968), which reproduces a constant field exactly also where the
//! support is not full (near a free surface or a wall). Walls do not enter: a probe reports the fluid. A point with no fluid
//! particle strictly within the support radius has no interpolant and gets NaN. Sums run in
//! the fluid grid's fixed neighbour order and accumulate in f64, so the values are bitwise the
//! same for any thread count. They read the world; the step never depends on them.

use crate::error::SphError;
use crate::kernel::{Kernel, SmoothingKernel};
use crate::neighbors::{for_each_neighbor_any, CellGrid};
use crate::par::Chunked;
use crate::params::Choice;
use crate::particles::{Fluid, MIN_LEN};
use crate::real::{Real, Vector};
use rayon::prelude::*;

/// A field a probe can sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// Pressure p = (p / rho^2) rho^2 (pressure unit), one value per point.
    Pressure,
    /// Velocity (length / time), two values (x, y) per point.
    Velocity,
    /// Density rho (mass / length^2), one value per point.
    Density,
}

impl Choice for Field {
    const ARG: &'static str = "fields";
    const ALL: &'static [Self] = &[Field::Pressure, Field::Velocity, Field::Density];

    fn name(self) -> &'static str {
        match self {
            Field::Pressure => "pressure",
            Field::Velocity => "velocity",
            Field::Density => "density",
        }
    }
}

impl Field {
    /// Values per point: 2 for the velocity, 1 for the scalars.
    pub fn components(self) -> usize {
        match self {
            Field::Velocity => 2,
            Field::Pressure | Field::Density => 1,
        }
    }
}

/// What [`sample`] reads: the world's kernel, particle mass and fluid, with the grid the fluid
/// is sorted by (densities and pressures current for its positions).
pub struct Probe<'a, T: Real, K: Kernel> {
    /// The kernel at the world's h.
    pub kernel: &'a SmoothingKernel<T, K>,
    /// Particle mass m0 (every fluid particle's).
    pub mass: T,
    /// The fluid, in grid order.
    pub fluid: &'a Fluid<T>,
    /// The fluid's grid.
    pub grid: &'a CellGrid<T>,
}

/// The interpolants at `points` (local coordinates, wrapped into the period along periodic
/// axes) of each of `fields`: one vector per field, in the order of `fields`, with
/// `points.len() * field.components()` values (velocity: x and y of each point in turn). NaN
/// where no fluid particle is strictly within the support radius.
pub fn sample<T: Real, K: Kernel>(
    probe: &Probe<'_, T, K>,
    points: &[T::V],
    fields: &[Field],
) -> Vec<Vec<f64>> {
    let at: Vec<[f64; 4]> = points
        .par_iter()
        .chunked(MIN_LEN)
        .map(|&x| interpolate(probe, x))
        .collect();
    fields
        .iter()
        .map(|&field| match field {
            Field::Pressure => at.iter().map(|v| v[0]).collect(),
            Field::Velocity => at.iter().flat_map(|v| [v[1], v[2]]).collect(),
            Field::Density => at.iter().map(|v| v[3]).collect(),
        })
        .collect()
}

/// (pressure, velocity x, velocity y, density) interpolated at `x`, all NaN where the weights
/// sum to zero. All four are summed in the same pass (they share every weight); accumulating in
/// f64 keeps an f32 world's interpolant at its inputs' precision.
fn interpolate<T: Real, K: Kernel>(probe: &Probe<'_, T, K>, x: T::V) -> [f64; 4] {
    let Probe {
        kernel,
        mass,
        fluid,
        grid,
    } = probe;
    let m = mass.to_f64();
    let (mut den, mut num) = (0.0f64, [0.0f64; 4]);
    for_each_neighbor_any(grid, &fluid.x, x, kernel.support_sq(), |j, _, r2| {
        let rho = fluid.rho[j];
        // V_j W(x - x_j), with V_j = m0 / rho_j
        let w = m / rho.to_f64() * kernel.w(r2.sqrt()).to_f64();
        // the pressure as the world reports it: (p / rho^2) rho^2 in the world's precision
        let p = (fluid.pr[j] * rho * rho).to_f64();
        let v = fluid.v[j];
        den += w;
        num[0] += w * p;
        num[1] += w * v.x().to_f64();
        num[2] += w * v.y().to_f64();
        num[3] += w * rho.to_f64();
    });
    if den > 0.0 {
        num.map(|n| n / den)
    } else {
        [f64::NAN; 4]
    }
}

/// The fields named in `names`, in order (duplicates kept); the error names the argument
/// `fields` and lists the known names.
pub fn parse_fields<S: AsRef<str>>(names: &[S]) -> Result<Vec<Field>, SphError> {
    names.iter().map(|n| Field::parse(n.as_ref())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use crate::neighbors::SERIAL_LEN;
    use crate::sampling::lattice;
    use crate::sph;
    use crate::testutil::uniform;

    const H: f64 = 0.5;

    /// A fluid at `x` with velocities `v` and p / rho^2 values `pr`, sorted by its grid (of
    /// the cubic spline's support at h = 0.5, periodic along x with `period` if given), with
    /// summation densities for mass `m`.
    fn fluid<T: Real>(
        x: &[[f64; 2]],
        v: &[[f64; 2]],
        pr: &[f64],
        m: f64,
        period: Option<(f64, f64)>,
    ) -> (Fluid<T>, CellGrid<T>, SmoothingKernel<T, CubicSpline>) {
        let kernel = SmoothingKernel::<T, CubicSpline>::new(H);
        let mut grid = CellGrid::new(kernel.support());
        if let Some((lo, p)) = period {
            grid.set_periodic(0, lo, p);
        }
        let xs: Vec<T::V> = x.iter().map(|&p| crate::real::vec_from::<T>(p)).collect();
        let id: Vec<u32> = (0..x.len() as u32).collect();
        grid.build(&xs, &id);
        let mut f = Fluid::<T>::default();
        grid.permute(&xs, &mut f.x);
        let vs: Vec<T::V> = v.iter().map(|&p| crate::real::vec_from::<T>(p)).collect();
        grid.permute(&vs, &mut f.v);
        let prs: Vec<T> = pr.iter().map(|&p| T::from_f64(p)).collect();
        grid.permute(&prs, &mut f.pr);
        grid.permute(&id, &mut f.id);
        f.rho = vec![T::ZERO; x.len()];
        sph::density(&kernel, T::from_f64(m), &f.x, &grid, None, &mut f.rho, None);
        (f, grid, kernel)
    }

    /// A jittered 20 x 20 block of spacing 0.5 from the origin with random velocities and
    /// p / rho^2 values.
    fn blob(seed: u64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<f64>) {
        let mut s = seed;
        let x: Vec<[f64; 2]> = lattice([0.0, 0.0], [10.0, 10.0], 0.5)
            .unwrap()
            .into_iter()
            .map(|p| {
                [
                    p[0] + uniform(&mut s, -0.1, 0.1),
                    p[1] + uniform(&mut s, -0.1, 0.1),
                ]
            })
            .collect();
        let v = (0..x.len())
            .map(|_| [uniform(&mut s, -1.0, 1.0), uniform(&mut s, -1.0, 1.0)])
            .collect();
        let pr = (0..x.len()).map(|_| uniform(&mut s, -1e-3, 1e-2)).collect();
        (x, v, pr)
    }

    /// The interpolants at `x` by brute force over every particle, with distances along x
    /// taken to the nearest image when `period` is given.
    fn brute(f: &Fluid<f64>, m: f64, x: [f64; 2], period: Option<f64>) -> [f64; 4] {
        let kernel = SmoothingKernel::<f64, CubicSpline>::new(H);
        let (mut den, mut num) = (0.0, [0.0; 4]);
        for (((xj, vj), &rho), &pr) in f.x.iter().zip(&f.v).zip(&f.rho).zip(&f.pr) {
            let mut dx = x[0] - xj.x;
            if let Some(p) = period {
                dx -= p * (dx / p).round();
            }
            let r = dx.hypot(x[1] - xj.y);
            if r < kernel.support() {
                let wj = m / rho * kernel.w(r);
                den += wj;
                for (n, v) in num.iter_mut().zip([pr * rho * rho, vj.x, vj.y, rho]) {
                    *n += wj * v;
                }
            }
        }
        num.map(|n| n / den)
    }

    /// (pressure, velocity x, velocity y, density) of point k from [`sample`]'s output.
    fn at(got: &[Vec<f64>], k: usize) -> [f64; 4] {
        [got[0][k], got[1][2 * k], got[1][2 * k + 1], got[2][k]]
    }

    /// Asserts that `have` matches `want` up to the round-off of summing about 30 terms in
    /// another order (1e-13 of the fields' magnitudes: |p_j| <= 1e-2, |v_j| <= 1, rho ~ 1).
    /// Both NaN (no particle within reach) also match.
    fn assert_close(have: [f64; 4], want: [f64; 4], k: usize) {
        for (c, (h, w)) in have.into_iter().zip(want).enumerate() {
            if h.is_nan() && w.is_nan() {
                continue;
            }
            let scale = w.abs().max(if c == 0 { 1e-2 } else { 1.0 });
            assert!(
                (h - w).abs() <= 1e-13 * scale,
                "point {k} component {c}: {h} vs {w}"
            );
        }
    }

    #[test]
    fn sample_matches_brute_force() {
        let m = 0.25;
        let (x, v, pr) = blob(5);
        let (f, grid, kernel) = fluid::<f64>(&x, &v, &pr, m, None);
        let probe = Probe {
            kernel: &kernel,
            mass: m,
            fluid: &f,
            grid: &grid,
        };
        let mut s = 11u64;
        // the block and a margin of half a support around it
        let pts: Vec<[f64; 2]> = (0..300)
            .map(|_| [uniform(&mut s, -0.5, 10.5), uniform(&mut s, -0.5, 10.5)])
            .collect();
        let local: Vec<glam::DVec2> = pts.iter().map(|&p| p.into()).collect();
        let got = sample(&probe, &local, Field::ALL);
        for (k, &p) in pts.iter().enumerate() {
            assert_close(at(&got, k), brute(&f, m, p, None), k);
        }
    }

    #[test]
    fn a_periodic_probe_sees_across_the_seam() {
        // period [0, 10) along x, the block filling it: a probe at x = 0.1 has neighbours
        // near x = 9.8, across the seam
        let m = 0.25;
        let (x, v, pr) = blob(8);
        let (f, grid, kernel) = fluid::<f64>(&x, &v, &pr, m, Some((0.0, 10.0)));
        let probe = Probe {
            kernel: &kernel,
            mass: m,
            fluid: &f,
            grid: &grid,
        };
        let pts = [[0.1, 5.0], [9.95, 3.3], [0.0, 0.2], [5.0, 5.0]];
        let local: Vec<glam::DVec2> = pts.iter().map(|&p| p.into()).collect();
        let got = sample(&probe, &local, Field::ALL);
        for (k, &p) in pts.iter().enumerate() {
            assert_close(at(&got, k), brute(&f, m, p, Some(10.0)), k);
            if k < 3 {
                // without the images the velocity would differ: the seam matters here
                let open = brute(&f, m, p, None);
                assert!((open[1] - at(&got, k)[1]).abs() > 1e-6, "point {k}");
            }
        }
    }

    #[test]
    fn a_constant_field_is_reproduced_and_far_points_are_nan() {
        // every particle at velocity (0.3, -1.7): the interpolant is that wherever a particle
        // is within reach, edges included (Shepard normalisation), up to round-off
        let x = lattice([0.0, 0.0], [5.0, 5.0], 0.5).unwrap();
        let v = vec![[0.3, -1.7]; x.len()];
        let (f, grid, kernel) = fluid::<f64>(&x, &v, &vec![0.0; x.len()], 0.25, None);
        let probe = Probe {
            kernel: &kernel,
            mass: 0.25,
            fluid: &f,
            grid: &grid,
        };
        // (7, 7) is 3.2 from the nearest particle (4.75, 4.75), beyond the support 1.0
        let pts = [[2.5, 2.5], [0.0, 0.0], [5.6, 1.0], [-0.7, 4.0], [7.0, 7.0]];
        let local: Vec<glam::DVec2> = pts.iter().map(|&p| p.into()).collect();
        let got = sample(&probe, &local, &[Field::Velocity, Field::Pressure]);
        // about 13 terms: relative round-off below 2 * 13 * 1.1e-16 < 3e-15 of the value
        for (k, (v, &p)) in got[0].chunks(2).zip(&got[1]).enumerate().take(4) {
            assert!((v[0] - 0.3).abs() < 3e-15 * 0.3, "{k}: {v:?}");
            assert!((v[1] + 1.7).abs() < 3e-15 * 1.7, "{k}: {v:?}");
            assert_eq!(p, 0.0);
        }
        assert!(got[0][8].is_nan() && got[0][9].is_nan() && got[1][4].is_nan());
    }

    #[test]
    fn bitwise_equal_for_1_and_2_threads() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let (x, v, pr) = blob(3);
                let (f, grid, kernel) = fluid::<f32>(&x, &v, &pr, 0.25, None);
                let probe = Probe {
                    kernel: &kernel,
                    mass: 0.25,
                    fluid: &f,
                    grid: &grid,
                };
                let mut s = 1u64;
                // more than 2 x MIN_LEN points, and over SERIAL_LEN: the parallel loop splits
                let pts: Vec<glam::Vec2> = (0..(4 * MIN_LEN).max(2 * SERIAL_LEN))
                    .map(|_| {
                        glam::Vec2::new(
                            uniform(&mut s, -1.0, 11.0) as f32,
                            uniform(&mut s, -1.0, 11.0) as f32,
                        )
                    })
                    .collect();
                sample(&probe, &pts, Field::ALL)
            })
        };
        let bits =
            |v: Vec<Vec<f64>>| -> Vec<u64> { v.into_iter().flatten().map(f64::to_bits).collect() };
        assert_eq!(bits(run(1)), bits(run(2)));
    }

    #[test]
    fn field_names_parse_and_unknown_ones_are_named() {
        assert_eq!(
            parse_fields(&["density", "velocity"]).unwrap(),
            vec![Field::Density, Field::Velocity]
        );
        match parse_fields(&["pressure", "vorticity"]) {
            Err(e @ SphError::InvalidArgument { name: "fields", .. }) => {
                let text = e.to_string();
                assert!(text.starts_with("fields: "), "{text}");
                assert!(
                    text.contains("\"pressure\", \"velocity\" or \"density\""),
                    "{text}"
                );
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_empty_fluid_gives_nan() {
        let (f, grid, kernel) = fluid::<f64>(&[], &[], &[], 0.25, None);
        let probe = Probe {
            kernel: &kernel,
            mass: 0.25,
            fluid: &f,
            grid: &grid,
        };
        let got = sample(&probe, &[glam::DVec2::ZERO], &[Field::Density]);
        assert!(got[0][0].is_nan());
    }
}
