//! Cluster pairs against the neighbour lists, for the density pass alone: does SIMD over
//! clusters of particles pay here? (Pall & Hess 2013, "A flexible algorithm for calculating
//! pair interactions on SIMD architectures", Comput. Phys. Commun. 184: clusters of 4
//! particles against clusters of 4, the i cluster's sums in the lanes of a register, each j's
//! sum reduced across the lanes and written once per cluster pair.) A measurement, not a
//! pass the library uses (docs/performance.md, what was tried). On its jittered lattice the
//! scalar pass's support test mispredicts, which flatters the clusters: built into the
//! library and measured in the seed's scene, they did not pay (docs/performance.md).
//!
//!     cargo run --release --example cluster_pairs -- [N [f32|f64 [REPS]]]
//!     CLUSTERS=columns cargo run --release --example cluster_pairs -- 100000 f32
//!     cargo run --release --example cluster_pairs -- 100000 forces
//!
//! The points: a lattice of spacing 1 jittered by up to 0.1 per axis, h = 1.3, the cubic
//! spline, reach 2.25 h (support 2h plus the lists' default skin of 0.25 h). Clusters: runs of
//! 4 consecutive slots of a grid cell as wide as the reach (the last of a cell padded with
//! far-away lanes), or with CLUSTERS=columns GROMACS' shape, columns 2 wide sorted along y and cut
//! into runs of 4 (2 x 2 blocks on the lattice). A cluster's pair list holds the clusters of
//! its upper half shell whose bounding boxes come closer than the reach. One thread; prints
//! ns per point of the library's density pass over its lists, of the cluster pass in plain
//! Rust (4-lane arrays, what the compiler vectorises of them, for x86-64 and for AVX), and in
//! AVX intrinsics (f64: 4 lanes; f32: 8 lanes, the i cluster against two j lanes at a time),
//! each with its largest relative difference from the lists' densities, and the share of the
//! lane evaluations that are listed pairs.

use sloshy::kernel::{CubicSpline, Kernel, SmoothingKernel};
use sloshy::neighbors::{CellGrid, NeighborLists};
use sloshy::real::Vector;
use sloshy::{sph, Real};
use std::time::Instant;

/// Lanes of a cluster.
const L: usize = 4;

/// Clusters of up to L slots of one cell, in slot order, with their pair lists.
struct Clusters<T: Real> {
    x: Vec<[T; L]>,
    y: Vec<[T; L]>,
    /// The lanes' slots (padding: slot n, a sink).
    slot: Vec<[u32; L]>,
    start: Vec<u32>,
    pairs: Vec<u32>,
}

impl<T: Real> Clusters<T> {
    /// No clusters yet.
    fn new() -> Self {
        Clusters {
            x: Vec::new(),
            y: Vec::new(),
            slot: Vec::new(),
            start: vec![0],
            pairs: Vec::new(),
        }
    }

    /// Adds the cluster of slots `chunk` (at most L; the lanes beyond it far away, their slot
    /// the sink `x.len()`) and returns its bounding box (x lo, x hi, y lo, y hi).
    fn push(&mut self, chunk: &[usize], x: &[T::V]) -> [T; 4] {
        let far = T::from_f64(1e15);
        let (mut px, mut py, mut sl) = ([far; L], [far; L], [x.len() as u32; L]);
        let mut b = [far, -far, far, -far];
        for (a, &i) in chunk.iter().enumerate() {
            let (u, v) = (x[i].x(), x[i].y());
            (px[a], py[a], sl[a]) = (u, v, i as u32);
            b = [
                -((-b[0]).max_fast(-u)),
                b[1].max_fast(u),
                -((-b[2]).max_fast(-v)),
                b[3].max_fast(v),
            ];
        }
        self.x.push(px);
        self.y.push(py);
        self.slot.push(sl);
        b
    }
}

fn clusters<T: Real>(grid: &CellGrid<T>, x: &[T::V], reach: T) -> Clusters<T> {
    let mut cl = Clusters::new();
    // clusters of each cell, and each cell's cluster range
    let mut cells = std::collections::HashMap::new();
    let mut bbox: Vec<[T; 4]> = Vec::new();
    for s in grid.strips() {
        grid.for_each_cell(s.rows, |cx, cy, slots| {
            let first = cl.x.len();
            for chunk in slots.collect::<Vec<_>>().chunks(L) {
                bbox.push(cl.push(chunk, x));
            }
            cells.insert((cx, cy), first..cl.x.len());
        });
    }
    let near = |a: &[T; 4], b: &[T; 4]| {
        let gap =
            |lo1: T, hi1: T, lo2: T, hi2: T| (lo2 - hi1).max_fast(lo1 - hi2).max_fast(T::ZERO);
        let (gx, gy) = (gap(a[0], a[1], b[0], b[1]), gap(a[2], a[3], b[2], b[3]));
        gx * gx + gy * gy < reach * reach
    };
    let mut keys: Vec<_> = cells.keys().copied().collect();
    keys.sort_by_key(|&(cx, cy)| (cy, cx));
    let mut order: Vec<(usize, (usize, usize))> = Vec::new();
    for &(cx, cy) in &keys {
        for c in cells[&(cx, cy)].clone() {
            order.push((c, (cx, cy)));
        }
    }
    for &(c, (cx, cy)) in &order {
        let own = cells[&(cx, cy)].clone();
        let mut cand: Vec<usize> = (c..own.end).collect();
        let mut add = |k: (usize, usize)| {
            if let Some(r) = cells.get(&k) {
                cand.extend(r.clone());
            }
        };
        add((cx + 1, cy));
        for dx in 0..3 {
            if cx + dx >= 1 {
                add((cx + dx - 1, cy + 1));
            }
        }
        for j in cand {
            if near(&bbox[c], &bbox[j]) {
                cl.pairs.push(j as u32);
            }
        }
        cl.start.push(cl.pairs.len() as u32);
    }
    cl
}

/// Clusters of GROMACS' shape (Pall & Hess 2013): columns 2 apart along x, each sorted along
/// y and cut into runs of L (on a lattice of spacing 1, blocks of 2 x 2); each cluster's pair
/// list holds the clusters of higher index (and itself) whose bounding boxes come closer than
/// the reach (found through a grid of the clusters' centres).
fn clusters_columns<T: Real>(x: &[T::V], reach: T) -> Clusters<T> {
    let mut cols: std::collections::BTreeMap<i64, Vec<usize>> = Default::default();
    for (i, p) in x.iter().enumerate() {
        cols.entry((p.x().to_f64() / 2.0).floor() as i64)
            .or_default()
            .push(i);
    }
    let mut cl = Clusters::new();
    let mut bbox: Vec<[T; 4]> = Vec::new();
    for (_, mut col) in cols {
        col.sort_by(|&a, &b| x[a].y().to_f64().total_cmp(&x[b].y().to_f64()));
        for chunk in col.chunks(L) {
            bbox.push(cl.push(chunk, x));
        }
    }
    // centres of clusters within the reach of each other are at most the reach plus the
    // largest extent apart along each axis
    let ext = bbox
        .iter()
        .map(|b| (b[1] - b[0]).max_fast(b[3] - b[2]).to_f64())
        .fold(0.0, f64::max);
    let width = reach.to_f64() + ext;
    let key = |b: &[T; 4]| {
        let (mx, my) = ((b[0] + b[1]).to_f64() / 2.0, (b[2] + b[3]).to_f64() / 2.0);
        ((mx / width).floor() as i64, (my / width).floor() as i64)
    };
    let mut cells: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for (c, b) in bbox.iter().enumerate() {
        cells.entry(key(b)).or_default().push(c);
    }
    for c in 0..bbox.len() {
        let (kx, ky) = key(&bbox[c]);
        let mut cand = Vec::new();
        for dy in -1..=1 {
            for dx in -1..=1 {
                if let Some(v) = cells.get(&(kx + dx, ky + dy)) {
                    cand.extend(v.iter().copied().filter(|&j| j >= c));
                }
            }
        }
        cand.sort_unstable();
        for j in cand {
            let (a, b) = (&bbox[c], &bbox[j]);
            let gap =
                |lo1: T, hi1: T, lo2: T, hi2: T| (lo2 - hi1).max_fast(lo1 - hi2).max_fast(T::ZERO);
            let (gx, gy) = (gap(a[0], a[1], b[0], b[1]), gap(a[2], a[3], b[2], b[3]));
            if gx * gx + gy * gy < reach * reach {
                cl.pairs.push(j as u32);
            }
        }
        cl.start.push(cl.pairs.len() as u32);
    }
    cl
}

/// W of each lane's distance, 0 where `keep` is false: the library's branch-free cubic spline
/// (sigma (0.25 max(2 - q, 0)^3 - max(1 - q, 0)^3)).
#[inline(always)]
fn w_lanes<T: Real>(r2: [T; L], keep: [bool; L], s2: T, inv_h: T, sigma: T) -> [T; L] {
    let mut w = [T::ZERO; L];
    for a in 0..L {
        let q = r2[a].sqrt() * inv_h;
        let t = (T::from_f64(2.0) - q).max_fast(T::ZERO);
        let u = (T::ONE - q).max_fast(T::ZERO);
        let v = sigma * (T::from_f64(0.25) * t * t * t - u * u * u);
        w[a] = if keep[a] && r2[a] < s2 { v } else { T::ZERO };
    }
    w
}

#[inline(always)]
fn density_clusters<T: Real>(cl: &Clusters<T>, h: f64, mass: T, rho: &mut [T]) {
    let s2 = T::from_f64(4.0 * h * h);
    let inv_h = T::from_f64(1.0 / h);
    let sigma = T::from_f64(CubicSpline::NORM_2D / (h * h));
    let w0 = sigma * T::from_f64(0.25 * 8.0 - 1.0);
    rho.fill(T::ZERO);
    for c in 0..cl.x.len() {
        let (xi, yi) = (cl.x[c], cl.y[c]);
        let mut acc = [T::ZERO; L];
        for &j in &cl.pairs[cl.start[c] as usize..cl.start[c + 1] as usize] {
            let j = j as usize;
            let (xj, yj, sj) = (cl.x[j], cl.y[j], cl.slot[j]);
            for b in 0..L {
                let mut r2 = [T::ZERO; L];
                let mut keep = [true; L];
                for a in 0..L {
                    let (dx, dy) = (xi[a] - xj[b], yi[a] - yj[b]);
                    r2[a] = dx * dx + dy * dy;
                    // within a cluster, each pair once (lane a < lane b)
                    keep[a] = j != c || a < b;
                }
                let w = w_lanes(r2, keep, s2, inv_h, sigma);
                for a in 0..L {
                    acc[a] += w[a];
                }
                rho[sj[b] as usize] += (w[0] + w[1]) + (w[2] + w[3]);
            }
        }
        for a in 0..L {
            rho[cl.slot[c][a] as usize] += acc[a] + w0;
        }
    }
    for r in rho.iter_mut() {
        *r *= mass;
    }
}

/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn density_clusters_avx<T: Real>(cl: &Clusters<T>, h: f64, mass: T, rho: &mut [T]) {
    density_clusters(cl, h, mass, rho)
}

/// [`density_clusters`] for f64 in AVX intrinsics (the same operations in the same order,
/// lane by lane).
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn density_clusters_avx_f64(cl: &Clusters<f64>, h: f64, mass: f64, rho: &mut [f64]) {
    use std::arch::x86_64::*;
    let sigma = CubicSpline::NORM_2D / (h * h);
    let w0 = sigma * (0.25 * 8.0 - 1.0);
    rho.fill(0.0);
    let (s2, inv_h, sig) = (
        _mm256_set1_pd(4.0 * h * h),
        _mm256_set1_pd(1.0 / h),
        _mm256_set1_pd(sigma),
    );
    let (two, one, quarter, zero) = (
        _mm256_set1_pd(2.0),
        _mm256_set1_pd(1.0),
        _mm256_set1_pd(0.25),
        _mm256_setzero_pd(),
    );
    // within a cluster, lane a against lane b only for a < b
    let lower: [__m256d; L] = std::array::from_fn(|b| {
        let m: [f64; L] = std::array::from_fn(|a| if a < b { f64::from_bits(!0) } else { 0.0 });
        _mm256_loadu_pd(m.as_ptr()) // 4 f64
    });
    let all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    for c in 0..cl.x.len() {
        // each load and store: arrays of 4 f64
        let xi = _mm256_loadu_pd(cl.x[c].as_ptr());
        let yi = _mm256_loadu_pd(cl.y[c].as_ptr());
        let mut acc = zero;
        for &j in &cl.pairs[cl.start[c] as usize..cl.start[c + 1] as usize] {
            let j = j as usize;
            let (xj, yj, sj) = (&cl.x[j], &cl.y[j], &cl.slot[j]);
            for b in 0..L {
                let dx = _mm256_sub_pd(xi, _mm256_set1_pd(xj[b]));
                let dy = _mm256_sub_pd(yi, _mm256_set1_pd(yj[b]));
                let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                let keep = if j == c { lower[b] } else { all };
                let m = _mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, s2), keep);
                let q = _mm256_mul_pd(_mm256_sqrt_pd(r2), inv_h);
                let t = _mm256_max_pd(_mm256_sub_pd(two, q), zero);
                let u = _mm256_max_pd(_mm256_sub_pd(one, q), zero);
                let t3 = _mm256_mul_pd(_mm256_mul_pd(t, t), t);
                let u3 = _mm256_mul_pd(_mm256_mul_pd(u, u), u);
                let v = _mm256_mul_pd(sig, _mm256_sub_pd(_mm256_mul_pd(quarter, t3), u3));
                let w = _mm256_and_pd(m, v);
                acc = _mm256_add_pd(acc, w);
                let mut l = [0.0; L];
                _mm256_storeu_pd(l.as_mut_ptr(), w);
                rho[sj[b] as usize] += (l[0] + l[1]) + (l[2] + l[3]);
            }
        }
        let mut l = [0.0; L];
        _mm256_storeu_pd(l.as_mut_ptr(), acc);
        for a in 0..L {
            rho[cl.slot[c][a] as usize] += l[a] + w0;
        }
    }
    for r in rho.iter_mut() {
        *r *= mass;
    }
}

/// The f32 cluster pass in AVX's 8 lanes: the 4 i lanes twice, against two j lanes at a
/// time (lanes 0-3 j lane b, lanes 4-7 j lane b + 1).
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn density_clusters_avx_f32(cl: &Clusters<f32>, h: f32, mass: f32, rho: &mut [f32]) {
    use std::arch::x86_64::*;
    let sigma = (CubicSpline::NORM_2D / (h as f64 * h as f64)) as f32;
    let w0 = sigma * (0.25 * 8.0 - 1.0);
    rho.fill(0.0);
    let (s2, inv_h, sig) = (
        _mm256_set1_ps(4.0 * h * h),
        _mm256_set1_ps(1.0 / h),
        _mm256_set1_ps(sigma),
    );
    let (two, one, quarter, zero) = (
        _mm256_set1_ps(2.0),
        _mm256_set1_ps(1.0),
        _mm256_set1_ps(0.25),
        _mm256_setzero_ps(),
    );
    // within a cluster: lane a against j lanes b and b + 1 only where a < b (a < b + 1)
    let lower: [__m256; 2] = std::array::from_fn(|k| {
        let b = 2 * k;
        let m: [f32; 8] = std::array::from_fn(|l| {
            let (a, bb) = (l % 4, b + l / 4);
            if a < bb {
                f32::from_bits(!0)
            } else {
                0.0
            }
        });
        _mm256_loadu_ps(m.as_ptr()) // 8 f32
    });
    let all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    for c in 0..cl.x.len() {
        let (x4, y4) = (cl.x[c], cl.y[c]);
        let xi = _mm256_setr_ps(x4[0], x4[1], x4[2], x4[3], x4[0], x4[1], x4[2], x4[3]);
        let yi = _mm256_setr_ps(y4[0], y4[1], y4[2], y4[3], y4[0], y4[1], y4[2], y4[3]);
        let mut acc = zero;
        for &j in &cl.pairs[cl.start[c] as usize..cl.start[c + 1] as usize] {
            let j = j as usize;
            let (xj, yj, sj) = (&cl.x[j], &cl.y[j], &cl.slot[j]);
            for (k, &low) in lower.iter().enumerate() {
                let b = 2 * k;
                let xb = _mm256_setr_ps(
                    xj[b],
                    xj[b],
                    xj[b],
                    xj[b],
                    xj[b + 1],
                    xj[b + 1],
                    xj[b + 1],
                    xj[b + 1],
                );
                let yb = _mm256_setr_ps(
                    yj[b],
                    yj[b],
                    yj[b],
                    yj[b],
                    yj[b + 1],
                    yj[b + 1],
                    yj[b + 1],
                    yj[b + 1],
                );
                let dx = _mm256_sub_ps(xi, xb);
                let dy = _mm256_sub_ps(yi, yb);
                let r2 = _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy));
                let keep = if j == c { low } else { all };
                let m = _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(r2, s2), keep);
                let q = _mm256_mul_ps(_mm256_sqrt_ps(r2), inv_h);
                let t = _mm256_max_ps(_mm256_sub_ps(two, q), zero);
                let u = _mm256_max_ps(_mm256_sub_ps(one, q), zero);
                let t3 = _mm256_mul_ps(_mm256_mul_ps(t, t), t);
                let u3 = _mm256_mul_ps(_mm256_mul_ps(u, u), u);
                let v = _mm256_mul_ps(sig, _mm256_sub_ps(_mm256_mul_ps(quarter, t3), u3));
                let w = _mm256_and_ps(m, v);
                acc = _mm256_add_ps(acc, w);
                let mut l = [0.0f32; 8];
                _mm256_storeu_ps(l.as_mut_ptr(), w); // 8 f32
                rho[sj[b] as usize] += (l[0] + l[1]) + (l[2] + l[3]);
                rho[sj[b + 1] as usize] += (l[4] + l[5]) + (l[6] + l[7]);
            }
        }
        let mut l = [0.0f32; 8];
        _mm256_storeu_ps(l.as_mut_ptr(), acc); // 8 f32
        for a in 0..L {
            rho[cl.slot[c][a] as usize] += (l[a] + l[a + 4]) + w0;
        }
    }
    for r in rho.iter_mut() {
        *r *= mass;
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn run<T: Real>(n: usize, reps: usize) {
    let side = (n as f64).sqrt().round() as usize;
    let h = 1.3;
    let reach = 2.25 * h;
    let mut s = 1u64;
    let mut jitter = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.2
    };
    let raw: Vec<T::V> = (0..side * side)
        .map(|k| {
            let (x, y) = ((k % side) as f64 + jitter(), (k / side) as f64 + jitter());
            T::V::new(T::from_f64(x), T::from_f64(y))
        })
        .collect();
    let mut grid = CellGrid::<T>::new(T::from_f64(reach));
    grid.build(&raw, &(0..raw.len() as u32).collect::<Vec<_>>());
    let mut x = Vec::new();
    grid.permute(&raw, &mut x);
    let n = x.len();
    let mut lists = NeighborLists::default();
    assert!(lists.build(&grid, &x, T::from_f64(reach)));
    let kernel = SmoothingKernel::<T, CubicSpline>::new(h);
    let mass = T::ONE;
    let mut base = vec![T::ZERO; n];
    // the library's pass on one thread, as the cluster passes run (it would split across
    // rayon's global pool otherwise)
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a thread pool");
    let t_base = median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                one.install(|| {
                    sph::density(&kernel, mass, &x, &grid, None, &mut base, Some(&lists))
                });
                t.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let cl = if std::env::var("CLUSTERS").as_deref() == Ok("columns") {
        clusters_columns(&x, T::from_f64(reach))
    } else {
        clusters(&grid, &x, T::from_f64(reach))
    };
    let mut rho = vec![T::ZERO; n + 1];
    let t_sse = median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                density_clusters(&cl, h, mass, &mut rho);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let diff = |rho: &[T]| {
        base.iter()
            .zip(rho)
            .map(|(a, b)| ((a.to_f64() - b.to_f64()) / a.to_f64()).abs())
            .fold(0.0, f64::max)
    };
    let d_sse = diff(&rho);
    #[cfg(target_arch = "x86_64")]
    let avx = is_x86_feature_detected!("avx").then(|| {
        let t = median(
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    // SAFETY: the CPU has AVX (checked above)
                    unsafe { density_clusters_avx(&cl, h, mass, &mut rho) };
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        (t, diff(&rho))
    });
    #[cfg(not(target_arch = "x86_64"))]
    let avx: Option<(f64, f64)> = None;
    #[cfg(target_arch = "x86_64")]
    if T::NAME == "f32" && is_x86_feature_detected!("avx") {
        let cl32 = Clusters::<f32> {
            x: cl.x.iter().map(|a| a.map(|v| v.to_f64() as f32)).collect(),
            y: cl.y.iter().map(|a| a.map(|v| v.to_f64() as f32)).collect(),
            slot: cl.slot.clone(),
            start: cl.start.clone(),
            pairs: cl.pairs.clone(),
        };
        let mut r32 = vec![0.0f32; n + 1];
        let t = median(
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    // SAFETY: the CPU has AVX (checked above)
                    unsafe { density_clusters_avx_f32(&cl32, h as f32, 1.0, &mut r32) };
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let d = base
            .iter()
            .zip(&r32)
            .map(|(a, &b)| ((a.to_f64() - b as f64) / a.to_f64()).abs())
            .fold(0.0, f64::max);
        println!(
            "AVX intrinsics (f32, 8 lanes): {:.1} ns/point (diff {d:.1e})",
            t / n as f64 * 1e9
        );
    }
    #[cfg(target_arch = "x86_64")]
    if T::NAME == "f64" && is_x86_feature_detected!("avx") {
        // the intrinsics, on the same points as f64
        let cl64 = Clusters::<f64> {
            x: cl.x.iter().map(|a| a.map(|v| v.to_f64())).collect(),
            y: cl.y.iter().map(|a| a.map(|v| v.to_f64())).collect(),
            slot: cl.slot.clone(),
            start: cl.start.clone(),
            pairs: cl.pairs.clone(),
        };
        let mut r64 = vec![0.0; n + 1];
        let t = median(
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    // SAFETY: the CPU has AVX (checked above)
                    unsafe { density_clusters_avx_f64(&cl64, h, 1.0, &mut r64) };
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let d = base
            .iter()
            .zip(&r64)
            .map(|(a, b)| ((a.to_f64() - b) / a.to_f64()).abs())
            .fold(0.0, f64::max);
        println!(
            "AVX intrinsics (f64): {:.1} ns/point (diff {d:.1e})",
            t / n as f64 * 1e9
        );
    }
    // lane evaluations against pairs within the support
    let lanes = cl.pairs.len() * L * L;
    let ns = |t: f64| t / n as f64 * 1e9;
    println!(
        "{n} points, {}, 1 thread: lists {:.1} ns/point ({} listed pairs); clusters {:.1} ns/point \
         (diff {d_sse:.1e}){}; {} cluster pairs, {} lane evaluations, {:.0} % within the lists",
        T::NAME,
        ns(t_base),
        lists.pairs(),
        ns(t_sse),
        avx.map_or(String::new(), |(t, d)| format!(", AVX {:.1} ns/point (diff {d:.1e})", ns(t))),
        cl.pairs.len(),
        lanes,
        100.0 * lists.pairs() as f64 / lanes as f64,
    );
}

/// The default WCSPH force pair term (the pressure term with p / rho^2 per particle, the
/// symmetric viscous form), f64: a scalar half-shell pass over the lists, one thread, against
/// the same arithmetic over 2 x 2 clusters in AVX intrinsics. Random densities near 1,
/// pressures and velocities. Prints ns per particle and the largest difference, relative to
/// the largest acceleration.
fn forces_f64(n: usize, reps: usize) {
    let side = (n as f64).sqrt().round() as usize;
    let (h, reach) = (1.3, 2.25 * 1.3);
    let mut s = 7u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 33) as f64 / (1u64 << 31) as f64 - 0.5
    };
    let raw: Vec<glam::DVec2> = (0..side * side)
        .map(|k| {
            glam::DVec2::new(
                (k % side) as f64 + 0.2 * rnd(),
                (k / side) as f64 + 0.2 * rnd(),
            )
        })
        .collect();
    let mut grid = CellGrid::<f64>::new(reach);
    grid.build(&raw, &(0..raw.len() as u32).collect::<Vec<_>>());
    let mut x = Vec::new();
    grid.permute(&raw, &mut x);
    let n = x.len();
    let v: Vec<glam::DVec2> = (0..n).map(|_| glam::DVec2::new(rnd(), rnd())).collect();
    let rho: Vec<f64> = (0..n).map(|_| 1.0 + 0.01 * rnd()).collect();
    let pr: Vec<f64> = (0..n)
        .map(|k| (0.5 + 0.1 * rnd()) / (rho[k] * rho[k]))
        .collect();
    let mut lists = NeighborLists::default();
    assert!(lists.build(&grid, &x, reach));
    let sigma_h = CubicSpline::NORM_2D / (h * h) / h;
    let (s2, eps, visc, mass) = (4.0 * h * h, 0.01 * h * h, 0.08, 1.0);
    let dw = |r: f64| {
        let q = r / h;
        let t = (2.0 - q).max(0.0);
        let u = (1.0 - q).max(0.0);
        sigma_h * (3.0 * u * u - 0.75 * t * t)
    };
    // scalar, over the lists
    let mut acc = vec![glam::DVec2::ZERO; n];
    let t_lists = median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                acc.fill(glam::DVec2::ZERO);
                for i in 0..n {
                    let (xi, vi, ri, pi) = (x[i], v[i], rho[i], pr[i]);
                    let mut ai = glam::DVec2::ZERO;
                    lists.for_each_within::<f64, false>(i, xi, &x, &grid, s2, |j, xij, r2| {
                        if r2 <= 0.0 {
                            return;
                        }
                        let r = r2.sqrt();
                        let d = dw(r);
                        let g = r2 + eps;
                        let dd = 0.5 * (ri + rho[j]) * g;
                        let inv = 1.0 / (r * dd);
                        let f = (vi - v[j]) * (visc * r2 * d * inv)
                            + xij * (-mass * (pi + pr[j]) * (d * dd * inv));
                        ai += f;
                        acc[j] -= f;
                    });
                    acc[i] += ai;
                }
                t.elapsed().as_secs_f64()
            })
            .collect(),
    );
    // 2 x 2 clusters, AVX
    let cl = clusters_columns(&x, reach);
    let lane = |f: &dyn Fn(usize) -> f64| -> Vec<[f64; L]> {
        cl.slot
            .iter()
            .map(|sl| sl.map(|k| if (k as usize) < n { f(k as usize) } else { 0.0 }))
            .collect()
    };
    let (vx, vy) = (lane(&|k| v[k].x), lane(&|k| v[k].y));
    let (rl, pl) = (lane(&|k| rho[k]), lane(&|k| pr[k]));
    let mut out = vec![[0.0f64; 2]; n + 1];
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx") {
        let t_cl = median(
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    // SAFETY: the CPU has AVX (checked above)
                    unsafe {
                        forces_clusters_avx(
                            &cl,
                            [&vx, &vy, &rl, &pl],
                            [h, s2, eps, visc, mass, sigma_h],
                            &mut out,
                        )
                    };
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let top = acc.iter().map(|a| a.length()).fold(0.0, f64::max);
        let d = (0..n)
            .map(|i| (acc[i] - glam::DVec2::from(out[i])).length() / top)
            .fold(0.0, f64::max);
        println!(
            "forces, {n} points, f64, 1 thread: lists {:.1} ns/point; 2 x 2 clusters, AVX \
             intrinsics {:.1} ns/point (largest difference {d:.1e} of the largest acceleration)",
            t_lists / n as f64 * 1e9,
            t_cl / n as f64 * 1e9
        );
        // the same in f32, against the same scalar pass in f32
        let f =
            |a: &[[f64; L]]| -> Vec<[f32; L]> { a.iter().map(|l| l.map(|v| v as f32)).collect() };
        let cl32 = Clusters::<f32> {
            x: f(&cl.x),
            y: f(&cl.y),
            slot: cl.slot.clone(),
            start: cl.start.clone(),
            pairs: cl.pairs.clone(),
        };
        let (vx32, vy32, rl32, pl32) = (f(&vx), f(&vy), f(&rl), f(&pl));
        let x32: Vec<glam::Vec2> = x.iter().map(|p| p.as_vec2()).collect();
        let v32: Vec<glam::Vec2> = v.iter().map(|p| p.as_vec2()).collect();
        let rho32: Vec<f32> = rho.iter().map(|&r| r as f32).collect();
        let pr32: Vec<f32> = pr.iter().map(|&r| r as f32).collect();
        let (h32, s2_32, eps32, visc32, m32, sh32) = (
            h as f32,
            s2 as f32,
            eps as f32,
            visc as f32,
            mass as f32,
            sigma_h as f32,
        );
        let dw32 = |r: f32| {
            let q = r / h32;
            let t = (2.0 - q).max(0.0);
            let u = (1.0 - q).max(0.0);
            sh32 * (3.0 * u * u - 0.75 * t * t)
        };
        // the f64 lists' pairs, tested in f32 (the grid is only for periodic images: unused)
        let grid32 = CellGrid::<f32>::new(reach as f32);
        let mut acc32 = vec![glam::Vec2::ZERO; n];
        let t_l32 = median(
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    acc32.fill(glam::Vec2::ZERO);
                    for i in 0..n {
                        let (xi, vi, ri, pi) = (x32[i], v32[i], rho32[i], pr32[i]);
                        let mut ai = glam::Vec2::ZERO;
                        lists.for_each_within::<f32, false>(
                            i,
                            xi,
                            &x32,
                            &grid32,
                            s2_32,
                            |j, xij, r2| {
                                if r2 <= 0.0 {
                                    return;
                                }
                                let r = r2.sqrt();
                                let d = dw32(r);
                                let dd = 0.5 * (ri + rho32[j]) * (r2 + eps32);
                                let inv = 1.0 / (r * dd);
                                let f = (vi - v32[j]) * (visc32 * r2 * d * inv)
                                    + xij * (-m32 * (pi + pr32[j]) * (d * dd * inv));
                                ai += f;
                                acc32[j] -= f;
                            },
                        );
                        acc32[i] += ai;
                    }
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let mut out32 = vec![[0.0f32; 2]; n + 1];
        let t_c32 = median(
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    // SAFETY: the CPU has AVX (checked above)
                    unsafe {
                        forces_clusters_avx_f32(
                            &cl32,
                            [&vx32, &vy32, &rl32, &pl32],
                            [h32, s2_32, eps32, visc32, m32, sh32],
                            &mut out32,
                        )
                    };
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let d32 = (0..n)
            .map(|i| {
                (acc[i] - glam::DVec2::new(out32[i][0] as f64, out32[i][1] as f64)).length() / top
            })
            .fold(0.0, f64::max);
        println!(
            "forces, f32: lists {:.1} ns/point; 2 x 2 clusters, AVX intrinsics (8 lanes) {:.1} \
             ns/point (largest difference from f64 {d32:.1e} of the largest acceleration)",
            t_l32 / n as f64 * 1e9,
            t_c32 / n as f64 * 1e9
        );
    }
}

/// [`forces_f64`]'s cluster pass: `lanes` the clusters' vx, vy, rho and p / rho^2, `k` the
/// constants (h, support^2, eps, nu, mass, sigma / h).
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn forces_clusters_avx(
    cl: &Clusters<f64>,
    lanes: [&[[f64; L]]; 4],
    k: [f64; 6],
    out: &mut [[f64; 2]],
) {
    use std::arch::x86_64::*;
    let [vx, vy, rl, pl] = lanes;
    let [h, s2, eps, visc, mass, sigma_h] = k;
    for o in out.iter_mut() {
        *o = [0.0; 2];
    }
    let set = _mm256_set1_pd;
    let (s2, inv_h, sh, eps, visc, nm) = (
        set(s2),
        set(1.0 / h),
        set(sigma_h),
        set(eps),
        set(visc),
        set(-mass),
    );
    let (two, one, three, q75, half, zero) = (
        set(2.0),
        set(1.0),
        set(3.0),
        set(0.75),
        set(0.5),
        _mm256_setzero_pd(),
    );
    let lower: [__m256d; L] = std::array::from_fn(|b| {
        let m: [f64; L] = std::array::from_fn(|a| if a < b { f64::from_bits(!0) } else { 0.0 });
        _mm256_loadu_pd(m.as_ptr())
    });
    let all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    let ld = |a: &[f64; L]| _mm256_loadu_pd(a.as_ptr());
    for c in 0..cl.x.len() {
        let (xi, yi, vxi, vyi, ri, pi) = (
            ld(&cl.x[c]),
            ld(&cl.y[c]),
            ld(&vx[c]),
            ld(&vy[c]),
            ld(&rl[c]),
            ld(&pl[c]),
        );
        let (mut ax, mut ay) = (zero, zero);
        for &j in &cl.pairs[cl.start[c] as usize..cl.start[c + 1] as usize] {
            let j = j as usize;
            for b in 0..L {
                let dx = _mm256_sub_pd(xi, set(cl.x[j][b]));
                let dy = _mm256_sub_pd(yi, set(cl.y[j][b]));
                let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                let keep = if j == c { lower[b] } else { all };
                let m = _mm256_and_pd(
                    _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_LT_OQ>(r2, s2),
                        _mm256_cmp_pd::<_CMP_GT_OQ>(r2, zero),
                    ),
                    keep,
                );
                let r = _mm256_sqrt_pd(r2);
                let q = _mm256_mul_pd(r, inv_h);
                let t = _mm256_max_pd(_mm256_sub_pd(two, q), zero);
                let u = _mm256_max_pd(_mm256_sub_pd(one, q), zero);
                let dw = _mm256_mul_pd(
                    sh,
                    _mm256_sub_pd(
                        _mm256_mul_pd(three, _mm256_mul_pd(u, u)),
                        _mm256_mul_pd(q75, _mm256_mul_pd(t, t)),
                    ),
                );
                let g = _mm256_add_pd(r2, eps);
                let dd = _mm256_mul_pd(_mm256_mul_pd(half, _mm256_add_pd(ri, set(rl[j][b]))), g);
                let inv = _mm256_div_pd(one, _mm256_mul_pd(r, dd));
                let sv = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(visc, r2), dw), inv);
                let sp = _mm256_mul_pd(
                    _mm256_mul_pd(nm, _mm256_add_pd(pi, set(pl[j][b]))),
                    _mm256_mul_pd(_mm256_mul_pd(dw, dd), inv),
                );
                let fx = _mm256_add_pd(
                    _mm256_mul_pd(_mm256_sub_pd(vxi, set(vx[j][b])), sv),
                    _mm256_mul_pd(dx, sp),
                );
                let fy = _mm256_add_pd(
                    _mm256_mul_pd(_mm256_sub_pd(vyi, set(vy[j][b])), sv),
                    _mm256_mul_pd(dy, sp),
                );
                let (fx, fy) = (_mm256_and_pd(m, fx), _mm256_and_pd(m, fy));
                ax = _mm256_add_pd(ax, fx);
                ay = _mm256_add_pd(ay, fy);
                let (mut lx, mut ly) = ([0.0; L], [0.0; L]);
                _mm256_storeu_pd(lx.as_mut_ptr(), fx);
                _mm256_storeu_pd(ly.as_mut_ptr(), fy);
                let o = &mut out[cl.slot[j][b] as usize];
                o[0] -= (lx[0] + lx[1]) + (lx[2] + lx[3]);
                o[1] -= (ly[0] + ly[1]) + (ly[2] + ly[3]);
            }
        }
        let (mut lx, mut ly) = ([0.0; L], [0.0; L]);
        _mm256_storeu_pd(lx.as_mut_ptr(), ax);
        _mm256_storeu_pd(ly.as_mut_ptr(), ay);
        for a in 0..L {
            let o = &mut out[cl.slot[c][a] as usize];
            o[0] += lx[a];
            o[1] += ly[a];
        }
    }
}

/// [`forces_clusters_avx`] in f32's 8 lanes: the 4 i lanes twice, against two j lanes at a
/// time.
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn forces_clusters_avx_f32(
    cl: &Clusters<f32>,
    lanes: [&[[f32; L]]; 4],
    k: [f32; 6],
    out: &mut [[f32; 2]],
) {
    use std::arch::x86_64::*;
    let [vx, vy, rl, pl] = lanes;
    let [h, s2, eps, visc, mass, sigma_h] = k;
    for o in out.iter_mut() {
        *o = [0.0; 2];
    }
    let set = _mm256_set1_ps;
    let (s2, inv_h, sh, eps, visc, nm) = (
        set(s2),
        set(1.0 / h),
        set(sigma_h),
        set(eps),
        set(visc),
        set(-mass),
    );
    let (two, one, three, q75, half, zero) = (
        set(2.0),
        set(1.0),
        set(3.0),
        set(0.75),
        set(0.5),
        _mm256_setzero_ps(),
    );
    let lower: [__m256; 2] = std::array::from_fn(|k| {
        let m: [f32; 8] = std::array::from_fn(|l| {
            if l % 4 < 2 * k + l / 4 {
                f32::from_bits(!0)
            } else {
                0.0
            }
        });
        _mm256_loadu_ps(m.as_ptr())
    });
    let all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    let twice = |a: &[f32; L]| _mm256_setr_ps(a[0], a[1], a[2], a[3], a[0], a[1], a[2], a[3]);
    let pair = |a: &[f32; L], b: usize| {
        _mm256_setr_ps(
            a[b],
            a[b],
            a[b],
            a[b],
            a[b + 1],
            a[b + 1],
            a[b + 1],
            a[b + 1],
        )
    };
    for c in 0..cl.x.len() {
        let (xi, yi, vxi, vyi, ri, pi) = (
            twice(&cl.x[c]),
            twice(&cl.y[c]),
            twice(&vx[c]),
            twice(&vy[c]),
            twice(&rl[c]),
            twice(&pl[c]),
        );
        let (mut ax, mut ay) = (zero, zero);
        for &j in &cl.pairs[cl.start[c] as usize..cl.start[c + 1] as usize] {
            let j = j as usize;
            for (kk, &low) in lower.iter().enumerate() {
                let b = 2 * kk;
                let dx = _mm256_sub_ps(xi, pair(&cl.x[j], b));
                let dy = _mm256_sub_ps(yi, pair(&cl.y[j], b));
                let r2 = _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy));
                let keep = if j == c { low } else { all };
                let m = _mm256_and_ps(
                    _mm256_and_ps(
                        _mm256_cmp_ps::<_CMP_LT_OQ>(r2, s2),
                        _mm256_cmp_ps::<_CMP_GT_OQ>(r2, zero),
                    ),
                    keep,
                );
                let r = _mm256_sqrt_ps(r2);
                let q = _mm256_mul_ps(r, inv_h);
                let t = _mm256_max_ps(_mm256_sub_ps(two, q), zero);
                let u = _mm256_max_ps(_mm256_sub_ps(one, q), zero);
                let dw = _mm256_mul_ps(
                    sh,
                    _mm256_sub_ps(
                        _mm256_mul_ps(three, _mm256_mul_ps(u, u)),
                        _mm256_mul_ps(q75, _mm256_mul_ps(t, t)),
                    ),
                );
                let g = _mm256_add_ps(r2, eps);
                let dd = _mm256_mul_ps(_mm256_mul_ps(half, _mm256_add_ps(ri, pair(&rl[j], b))), g);
                let inv = _mm256_div_ps(one, _mm256_mul_ps(r, dd));
                let sv = _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(visc, r2), dw), inv);
                let sp = _mm256_mul_ps(
                    _mm256_mul_ps(nm, _mm256_add_ps(pi, pair(&pl[j], b))),
                    _mm256_mul_ps(_mm256_mul_ps(dw, dd), inv),
                );
                let fx = _mm256_add_ps(
                    _mm256_mul_ps(_mm256_sub_ps(vxi, pair(&vx[j], b)), sv),
                    _mm256_mul_ps(dx, sp),
                );
                let fy = _mm256_add_ps(
                    _mm256_mul_ps(_mm256_sub_ps(vyi, pair(&vy[j], b)), sv),
                    _mm256_mul_ps(dy, sp),
                );
                let (fx, fy) = (_mm256_and_ps(m, fx), _mm256_and_ps(m, fy));
                ax = _mm256_add_ps(ax, fx);
                ay = _mm256_add_ps(ay, fy);
                let (mut lx, mut ly) = ([0.0f32; 8], [0.0f32; 8]);
                _mm256_storeu_ps(lx.as_mut_ptr(), fx);
                _mm256_storeu_ps(ly.as_mut_ptr(), fy);
                for (h2, jb) in [(0, b), (4, b + 1)] {
                    let o = &mut out[cl.slot[j][jb] as usize];
                    o[0] -= (lx[h2] + lx[h2 + 1]) + (lx[h2 + 2] + lx[h2 + 3]);
                    o[1] -= (ly[h2] + ly[h2 + 1]) + (ly[h2 + 2] + ly[h2 + 3]);
                }
            }
        }
        let (mut lx, mut ly) = ([0.0f32; 8], [0.0f32; 8]);
        _mm256_storeu_ps(lx.as_mut_ptr(), ax);
        _mm256_storeu_ps(ly.as_mut_ptr(), ay);
        for a in 0..L {
            let o = &mut out[cl.slot[c][a] as usize];
            o[0] += lx[a] + lx[a + 4];
            o[1] += ly[a] + ly[a + 4];
        }
    }
}

fn main() {
    let arg = |k: usize| std::env::args().nth(k);
    let n = arg(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let reps = arg(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    match arg(2).as_deref() {
        Some("f32") => run::<f32>(n, reps),
        Some("forces") => forces_f64(n, reps),
        _ => run::<f64>(n, reps),
    }
}
