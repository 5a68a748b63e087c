//! Memory per particle of a world: peak and resident memory of the process (Linux
//! /proc/self/status, VmHWM and VmRSS) minus what the process held before the world was built,
//! divided by the number of fluid particles, after a few steps of the benchmark dam break.
//!
//!     cargo run --release --example memory -- [N [f32|f64 [STEPS [lists|cells]]]]

#[path = "../benches/common/mod.rs"]
mod common;

use sloshy::{Params, Real, World};
use std::time::Instant;

/// (VmHWM, VmRSS) in bytes.
fn memory() -> (f64, f64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb * 1024.0)
    };
    (field("VmHWM:"), field("VmRSS:"))
}

fn run<T: Real>(n: usize, steps: u64, lists: bool) {
    let (_, before) = memory();
    let t0 = Instant::now();
    let params = Params {
        neighbor_lists: lists,
        ..Params::default()
    };
    let mut w: World<T> = common::dam_break(n, params);
    let built = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    w.step_n(steps).expect("steps");
    let per_step = t1.elapsed().as_secs_f64() / steps as f64;
    let (peak, rss) = memory();
    let nf = w.n_fluid() as f64;
    println!(
        "{} fluid + {} boundary particles, {}{}: peak {:.1} B/particle, resident {:.1} B/particle \
         (process before: {:.1} MB); built in {built:.2} s, {per_step:.3} s per step ({:.2} M particle-steps/s)",
        w.n_fluid(),
        w.n_boundary(),
        T::NAME,
        if lists { "" } else { ", cells (no neighbour lists)" },
        (peak - before) / nf,
        (rss - before) / nf,
        before / 1e6,
        nf / per_step / 1e6,
    );
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let steps = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(5);
    // the default: Verlet neighbour lists; "cells" searches the cells every step
    let lists = a.get(4).is_none_or(|s| s != "cells");
    match a.get(2).map(String::as_str) {
        Some("f32") => run::<f32>(n, steps, lists),
        _ => run::<f64>(n, steps, lists),
    }
}
