//! Two settings of the benchmark dam break (benches/common: the seed's scene scaled up), stepped
//! in alternation in one process: the machine's speed drifts between runs (on this project's
//! VM by up to 2.6x in a day), so two settings are compared only within one run.
//!
//!     cargo run --release --example alternate -- N "SETTING A" "SETTING B" [ROUNDS [THREADS]]
//!
//! A setting is a comma-separated list of `f32` or `f64`, `solver=NAME`, `skin=S` (the lists'
//! skin in h), `lists=off`, `h=X` (h over the spacing; the spacing stays the seed's 0.5), e.g.
//! `"f64,skin=0.25"` against `"f64,skin=0.1"`. ADVANCE=K steps each world K times first (a later
//! state of the collapse; default 200). Each round steps each world 100 steps; prints each
//! setting's median ms per step and B's time over A's.

#[path = "../benches/common/mod.rs"]
mod common;

use sloshy::params::Choice;
use sloshy::{Params, Real, Solver, World};
use std::time::Instant;

/// A world of either precision, stepped `k` steps at a time.
type Stepper = Box<dyn FnMut(usize) -> f64>;

fn world<T: Real>(n: usize, params: Params, advance: usize) -> Stepper {
    let mut w: World<T> = common::dam_break(n, params);
    w.step_n(advance as u64).expect("advance");
    Box::new(move |k| {
        let t = Instant::now();
        w.step_n(k as u64).expect("step");
        t.elapsed().as_secs_f64()
    })
}

fn setting(n: usize, spec: &str, advance: usize) -> Stepper {
    let mut params = Params::default();
    let mut f32 = false;
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (key, value) = item.split_once('=').unwrap_or((item, ""));
        let number = || -> f64 {
            value
                .parse()
                .unwrap_or_else(|_| panic!("{key}: a number, got {value:?}"))
        };
        match key {
            "f32" => f32 = true,
            "f64" => f32 = false,
            "solver" => params.solver = Solver::parse(value).expect("solver"),
            "skin" => params.neighbor_skin = number(),
            "lists" => params.neighbor_lists = value != "off",
            "h" => params.h = number() * params.resolved_spacing(),
            _ => panic!("unknown setting {item:?}"),
        }
    }
    if f32 {
        world::<f32>(n, params, advance)
    } else {
        world::<f64>(n, params, advance)
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: alternate N \"SETTING A\" \"SETTING B\" [ROUNDS [THREADS]]");
        std::process::exit(2);
    }
    let n: usize = args[1].parse().expect("N");
    let rounds: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(15);
    let threads: usize = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(2);
    let advance = std::env::var("ADVANCE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut worlds = [setting(n, &args[2], advance), setting(n, &args[3], advance)];
        let mut times = [Vec::new(), Vec::new()];
        for _ in 0..rounds {
            for (w, t) in worlds.iter_mut().zip(&mut times) {
                t.push(w(100) / 100.0 * 1e3);
            }
        }
        let [a, b] = times.map(median);
        println!(
            "{n} fluid, {threads} threads, {rounds} rounds of 100 steps: A ({}) {a:.4} ms/step, \
             B ({}) {b:.4} ms/step, B / A = {:.3}",
            args[2],
            args[3],
            b / a
        );
    });
}
