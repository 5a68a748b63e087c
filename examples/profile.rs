//! Time each phase of a step on the benchmark dam break (see benches/common):
//!
//!     cargo run --release --example profile -- [N [f32|f64 [THREADS [STEPS [lists|cells]]]]]
//!
//! Prints the median time of each phase over STEPS steps, and of the whole step. ADVANCE=K
//! steps the world K times first (a later state of the collapse); FAR_WALLS=F adds F times its
//! wall particles far from the fluid.

#[path = "../benches/common/mod.rs"]
mod common;

use common::{median, timed_step, PHASES};
use sloshy::{Params, Real, World};

fn profile<T: Real>(n: usize, steps: usize, lists: bool) {
    let params = Params {
        neighbor_lists: lists,
        ..Params::default()
    };
    let mut w: World<T> = common::dam_break(n, params);
    if let Some(f) = std::env::var("FAR_WALLS").ok().and_then(|s| s.parse().ok()) {
        common::add_far_walls(&mut w, f);
    }
    if let Some(k) = std::env::var("ADVANCE").ok().and_then(|s| s.parse().ok()) {
        w.step_n(k).expect("advance");
    }
    let mut time = |phase| {
        median(
            (0..steps)
                .map(|_| timed_step(&mut w, phase).as_secs_f64())
                .collect(),
        )
    };
    let phases: Vec<f64> = (0..PHASES.len()).map(|k| time(Some(k))).collect();
    let step = time(None);
    let nf = w.n_fluid() as f64;
    println!(
        "{} fluid particles, {}, {} threads",
        w.n_fluid(),
        T::NAME,
        rayon::current_num_threads()
    );
    for (name, m) in PHASES.iter().zip(phases) {
        println!(
            "  {name:10} {:9.3} ms {:5.1} % {:7.1} ns/particle",
            m * 1e3,
            100.0 * m / step,
            m / nf * 1e9
        );
    }
    println!(
        "  step       {:9.3} ms  {:.2} M particle-steps/s",
        step * 1e3,
        nf / step / 1e6
    );
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let threads = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let steps = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(20);
    // the default: Verlet neighbour lists; "cells" searches the cells every step
    let lists = a.get(5).is_none_or(|s| s != "cells");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| match a.get(2).map(String::as_str) {
        Some("f32") => profile::<f32>(n, steps, lists),
        _ => profile::<f64>(n, steps, lists),
    });
}
