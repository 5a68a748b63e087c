//! The half-shell passes against direct O(N^2) sums of the same formulas (every pair from both
//! sides, the gather the passes replace), on jittered blobs that span many strips, with and
//! without periodic axes and in a sparse grid; and their bitwise independence of the thread
//! count.

use super::{density, forces, Diffusion, ForceMode, Viscosity};
use crate::kernel::{CubicSpline, SmoothingKernel};
use crate::neighbors::{CellGrid, NeighborLists};
use crate::params::ViscosityForm;
use crate::particles::FluidView;
use crate::testutil::uniform;
use glam::DVec2;
use std::sync::atomic::{AtomicU64, Ordering};

const H: f64 = 0.65;
const DX: f64 = 0.5;

struct Blob {
    x: Vec<DVec2>,
    v: Vec<DVec2>,
    rho: Vec<f64>,
    pr: Vec<f64>,
    grid: CellGrid<f64>,
    /// Periods along x and y (None: open).
    period: [Option<f64>; 2],
}

/// A jittered lattice of `nx` x `ny` points (with two coincident pairs and, with `outlier`, a
/// far point that makes the grid sparse), random velocities, densities and p / rho^2, in a grid
/// of cells of the support radius.
fn blob(nx: usize, ny: usize, period: [bool; 2], outlier: bool, seed: u64) -> Blob {
    blob_in(nx, ny, period, outlier, seed, 2.0 * H)
}

/// [`blob`] in a grid of cells of `cell` (at least the support radius).
fn blob_in(nx: usize, ny: usize, period: [bool; 2], outlier: bool, seed: u64, cell: f64) -> Blob {
    let mut s = seed;
    let mut x = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            x.push(DVec2::new(
                (i as f64 + 0.5 + uniform(&mut s, -0.3, 0.3)) * DX,
                (j as f64 + 0.5 + uniform(&mut s, -0.3, 0.3)) * DX,
            ));
        }
    }
    x.push(x[7]);
    x.push(x[nx * ny / 2]);
    if outlier {
        x.push(DVec2::new(1e5, -3e4));
        x.push(DVec2::new(1e5 + 0.3, -3e4));
    }
    let n = x.len();
    let v: Vec<DVec2> = (0..n)
        .map(|_| DVec2::new(uniform(&mut s, -1.0, 1.0), uniform(&mut s, -1.0, 1.0)))
        .collect();
    let rho: Vec<f64> = (0..n).map(|_| uniform(&mut s, 950.0, 1050.0)).collect();
    let pr: Vec<f64> = (0..n).map(|_| uniform(&mut s, 0.0, 2e-3)).collect();
    let mut grid = CellGrid::new(cell);
    let size = [nx as f64 * DX, ny as f64 * DX];
    let mut p = [None, None];
    for a in 0..2 {
        if period[a] {
            grid.set_periodic(a, 0.0, size[a]);
            p[a] = Some(size[a]);
        }
    }
    let id: Vec<u32> = (0..n as u32).collect();
    grid.build(&x, &id);
    let mut b = Blob {
        x: vec![],
        v: vec![],
        rho: vec![],
        pr: vec![],
        grid,
        period: p,
    };
    b.grid.permute(&x, &mut b.x);
    b.grid.permute(&v, &mut b.v);
    b.grid.permute(&rho, &mut b.rho);
    b.grid.permute(&pr, &mut b.pr);
    b
}

const MASS: f64 = 250.0;
const NU: f64 = 0.08;
const G: DVec2 = DVec2::new(0.0, -9.8);

/// Every force mode, with the seed's viscosity form once.
const MODES: [(ForceMode<f64>, ViscosityForm); 4] = [
    (
        ForceMode::Pressure {
            wall_impedance: false,
        },
        ViscosityForm::Symmetric,
    ),
    (
        ForceMode::Pressure {
            wall_impedance: false,
        },
        ViscosityForm::Seed,
    ),
    (
        ForceMode::Continuity(Diffusion {
            scale: 2.0 * 0.1 * H * 50.0 * MASS,
            hydrostatic: DVec2::new(0.0, -1000.0 * 9.8 / 2500.0),
        }),
        ViscosityForm::Symmetric,
    ),
    (ForceMode::NoPressure, ViscosityForm::Symmetric),
];

/// One force pass over the blob in `mode` and `form`: accelerations and density rates.
fn run_forces(
    k: &SmoothingKernel<f64, CubicSpline>,
    b: &Blob,
    (mode, form): (ForceMode<f64>, ViscosityForm),
    lists: Option<&NeighborLists>,
    used: Option<&AtomicU64>,
) -> (Vec<DVec2>, Vec<f64>) {
    let n = b.x.len();
    let view = FluidView {
        x: &b.x,
        v: &b.v,
        rho: &b.rho,
        pr: &b.pr,
        grid: &b.grid,
    };
    let (mut acc, mut drho) = (vec![DVec2::ZERO; n], vec![0.0; n]);
    forces(
        k,
        MASS,
        G,
        Viscosity::Laminar { nu: NU, form },
        mode,
        view,
        None,
        lists,
        &mut acc,
        &mut drho,
        used,
    );
    (acc, drho)
}

/// Moves every point of `b` by a random displacement shorter than `max` (one that would cross
/// a periodic seam is not made: the world rebuilds its lists when a particle wraps), the grid
/// left as it was, as between two builds of Verlet lists.
fn displace(b: &mut Blob, max: f64, seed: u64) {
    let mut s = seed;
    for x in b.x.iter_mut() {
        let (r, a) = (
            uniform(&mut s, 0.0, max),
            uniform(&mut s, 0.0, std::f64::consts::TAU),
        );
        let y = *x + DVec2::new(r * a.cos(), r * a.sin());
        let inside = (0..2).all(|k| b.period[k].is_none_or(|p| (0.0..p).contains(&y[k])));
        if inside {
            *x = y;
        }
    }
}

fn min_image(b: &Blob, mut d: DVec2) -> DVec2 {
    for a in 0..2 {
        if let Some(p) = b.period[a] {
            d[a] -= p * (d[a] / p).round();
        }
    }
    d
}

#[test]
fn density_and_forces_equal_direct_sums() {
    let k = SmoothingKernel::<f64, CubicSpline>::new(H);
    let (mass, g, nu, eps) = (MASS, G, NU, 0.01 * H * H);
    let cases = [
        ([false, false], false),
        ([true, false], false),
        ([false, true], false),
        ([true, true], false),
        ([false, false], true),
    ];
    // skin 0: lists of the support radius, bitwise the cells' pairs; skin 0.3: lists and cells
    // of 1.3 support radii, the points then moved by up to 0.49 of the skin (a Verlet list
    // between builds): both must still find every pair within the support
    let runs = cases.iter().flat_map(|&c| [(c, 0.0), (c, 0.3)]).enumerate();
    for (c, ((period, outlier), skin)) in runs {
        let reach = 2.0 * H * (1.0 + skin);
        let mut b = blob_in(40, 37, period, outlier, 17 + c as u64, reach);
        let mut lists = NeighborLists::default();
        assert!(
            lists.build(&b.grid, &b.x, reach),
            "lists fit their u32 starts"
        );
        if skin > 0.0 {
            displace(&mut b, 0.49 * skin * 2.0 * H, 99 + c as u64);
        }
        let n = b.x.len();
        assert!(
            b.grid.strips().len() >= 4,
            "case {c}: the blob spans several strips"
        );
        let r2max = k.support_sq();
        let pairs = |i: usize| -> Vec<(usize, DVec2)> {
            (0..n)
                .filter(|&j| j != i)
                .map(|j| (j, min_image(&b, b.x[i] - b.x[j])))
                .filter(|(_, d)| d.length_squared() < r2max)
                .collect()
        };
        // density, with and without lists
        let reference: Vec<f64> = (0..n)
            .map(|i| mass * (k.w(0.0) + pairs(i).iter().map(|(_, d)| k.w(d.length())).sum::<f64>()))
            .collect();
        let mut rho = vec![0.0; n];
        density(&k, mass, &b.x, &b.grid, None, &mut rho, None);
        let mut rho_l = vec![0.0; n];
        density(&k, mass, &b.x, &b.grid, None, &mut rho_l, Some(&lists));
        if skin == 0.0 {
            // the lists hold the pairs in the order the cells give them
            assert_eq!(rho, rho_l, "case {c}: lists change the density");
        }
        // positive terms: the sums agree to (m + 4) u of the value (see the forces below)
        for i in 0..n {
            let m = pairs(i).len() as f64 + 1.0;
            let tol = 4.0 * (m + 4.0) * f64::EPSILON / 2.0 * reference[i];
            assert!((rho[i] - reference[i]).abs() <= tol, "case {c}, rho {i}");
            assert!(
                (rho_l[i] - reference[i]).abs() <= tol,
                "case {c}, lists' rho {i}"
            );
        }
        if skin == 0.0 {
            // every pair once: the lists hold half of all pairs (coincident ones included)
            let listed = lists.pairs();
            let all: usize = (0..n).map(|i| pairs(i).len()).sum();
            assert_eq!(2 * listed, all, "case {c}");
        }
        // forces in each mode and viscosity form
        for (mode, form) in MODES {
            let (acc, drho) = run_forces(&k, &b, (mode, form), None, None);
            let (acc_l, drho_l) = run_forces(&k, &b, (mode, form), Some(&lists), None);
            if skin == 0.0 {
                assert_eq!(acc, acc_l, "case {c}: lists change the forces");
                assert_eq!(drho, drho_l, "case {c}: lists change the density rate");
            }
            // recursive summation of m terms errs by at most (m - 1) u sum |t| (Higham 2002,
            // eq. 4.4); the pass and the direct sum add the same terms in different orders, each
            // term rounded a few u apart: 4 (m + 4) u sum |t| bounds the difference
            let u = f64::EPSILON / 2.0;
            for i in 0..n {
                let (mut a, mut abs_a, mut d, mut abs_d, mut m) = (g, g.length(), 0.0, 0.0, 1.0);
                for (j, xij) in pairs(i) {
                    let r2 = xij.length_squared();
                    if r2 == 0.0 {
                        continue;
                    }
                    m += 1.0;
                    let r = r2.sqrt();
                    let dw_r = k.dw_dr(r) / r;
                    let vij = b.v[i] - b.v[j];
                    let rho_ij = match form {
                        ViscosityForm::Symmetric => 0.5 * (b.rho[i] + b.rho[j]),
                        ViscosityForm::Seed => b.rho[j],
                    };
                    let visc = vij * (2.0 * nu * mass * r2 * dw_r / (rho_ij * (r2 + eps)));
                    a += visc;
                    abs_a += visc.length();
                    match mode {
                        ForceMode::Pressure { .. } => {
                            let fp = xij * (mass * (b.pr[i] + b.pr[j]) * dw_r);
                            a -= fp;
                            abs_a += fp.length();
                        }
                        ForceMode::Continuity(df) => {
                            let psi = b.rho[i] - b.rho[j] - df.hydrostatic.dot(xij);
                            let div = mass * dw_r * vij.dot(xij);
                            let diff = df.scale * psi * r2 * dw_r / (b.rho[j] * (r2 + eps));
                            d += div + diff;
                            abs_d += div.abs() + diff.abs();
                        }
                        ForceMode::NoPressure => {}
                    }
                }
                let bound = |abs: f64| 4.0 * (m + 4.0) * u * abs;
                for (acc, drho, how) in [(&acc, &drho, "cells"), (&acc_l, &drho_l, "lists")] {
                    assert!(
                        (acc[i] - a).length() <= bound(abs_a),
                        "case {c} {mode:?} {form:?} {how}: acc {i}: {} vs {a}",
                        acc[i]
                    );
                    if matches!(mode, ForceMode::Continuity(_)) {
                        assert!(
                            (drho[i] - d).abs() <= bound(abs_d),
                            "case {c} {how}: drho {i}: {} vs {d}",
                            drho[i]
                        );
                    } else {
                        assert!(drho.iter().all(|&d| d == 0.0), "drho untouched");
                    }
                }
            }
        }
    }
}

/// Bitwise the same on 1, 2, 3 and 16 threads, on a blob of 160 x 120 points (at least 40
/// strips of at least 256 points): the work must split, and the test checks it did. Which
/// workers steal a piece is up to the scheduler (on 2 cores, 16 fresh workers may all still be
/// asleep for one pass), so each pool is started first and the passes are repeated, each
/// repetition checked bitwise, until more than one worker has taken part (at most 20 times).
#[test]
fn half_shell_passes_are_bitwise_independent_of_threads() {
    let k = SmoothingKernel::<f64, CubicSpline>::new(H);
    for period in [[false, false], [true, true]] {
        let b = blob(160, 120, period, false, 5);
        let n = b.x.len();
        assert!(b.grid.strips().len() >= 40);
        let passes = |used: &AtomicU64| {
            let mut rho = vec![0.0; n];
            density(&k, MASS, &b.x, &b.grid, None, &mut rho, None);
            let out: Vec<_> = MODES
                .iter()
                .map(|&m| run_forces(&k, &b, m, None, Some(used)))
                .collect();
            (rho, out)
        };
        let one = passes(&AtomicU64::new(0));
        for threads in [2, 3, 16] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.broadcast(|_| ());
            let used = AtomicU64::new(0);
            for _ in 0..20 {
                let many = pool.install(|| passes(&used));
                assert!(one == many, "{period:?}: {threads} threads differ");
                if used.load(Ordering::Relaxed).count_ones() > 1 {
                    break;
                }
            }
            let workers = used.load(Ordering::Relaxed).count_ones();
            assert!(
                workers > 1,
                "{period:?}: 20 repetitions ran on one of {threads} threads"
            );
        }
    }
}
