//! Times the neighbour lists' build alone: a lattice of spacing 1 jittered by up to JITTER / 2
//! on each axis (default 0.2), h = H (default 1.3), cells and lists as wide as the default
//! reach (support 2h plus a skin of 0.25 h), the grid built once and the lists rebuilt REPS
//! times; prints the median build.
//!
//!     H=1 JITTER=0 cargo run --release --example lists_build -- [N [f32|f64 [REPS]]]
use sloshy::neighbors::{CellGrid, NeighborLists};
use sloshy::real::Vector;
use sloshy::Real;
use std::time::Instant;

fn run<T: Real>(n: usize, reps: usize) {
    let side = (n as f64).sqrt().round() as usize;
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (ratio, amp) = (env("H", 1.3), env("JITTER", 0.2));
    let reach = 2.25 * ratio;
    let mut raw = Vec::with_capacity(side * side);
    let mut s = 1u64;
    let mut jitter = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * amp
    };
    for k in 0..side * side {
        let (x, y) = ((k % side) as f64 + jitter(), (k / side) as f64 + jitter());
        raw.push(T::V::new(T::from_f64(x), T::from_f64(y)));
    }
    let mut grid = CellGrid::<T>::new(T::from_f64(reach));
    let ids: Vec<u32> = (0..raw.len() as u32).collect();
    grid.build(&raw, &ids);
    let mut x = Vec::new();
    grid.permute(&raw, &mut x);
    let mut lists = NeighborLists::default();
    let mut times: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            assert!(lists.build(&grid, &x, T::from_f64(reach)));
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let m = times[times.len() / 2];
    println!(
        "{} points, {}, {} threads: build {:.3} ms, {:.1} ns/point, {:.2} pairs/point",
        x.len(),
        T::NAME,
        rayon::current_num_threads(),
        m * 1e3,
        m / x.len() as f64 * 1e9,
        lists.pairs() as f64 / x.len() as f64
    );
}

fn main() {
    let arg = |k: usize| std::env::args().nth(k);
    let n = arg(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let reps = arg(3).and_then(|s| s.parse().ok()).unwrap_or(50);
    match arg(2).as_deref() {
        Some("f32") => run::<f32>(n, reps),
        _ => run::<f64>(n, reps),
    }
}
